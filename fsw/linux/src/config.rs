//! Scenario -> flight-core configuration: the one place a scenario file's `[control]`,
//! `[nav]`, `[sensor]` and `[run]` sections become the core's `ControllerConfig` and
//! `NavConfig` (the core itself never sees a scenario: it has no TOML, no std).

use fsw_core::control::{ConfigError, ControllerConfig, IntegralConfig};
use fsw_core::lqr::LqrWeights;
use fsw_core::nav::NavConfig;
use interfaces::scenario::{NavFilterKind, RunMode, Scenario};

/// Builds the controller configuration from a scenario.
pub fn controller_config(s: &Scenario) -> Result<ControllerConfig, ConfigError> {
    let c = &s.control;
    let period_ns = libm::round(1e9 / c.rate_hz) as u64;
    let lockstep = s.run.mode == RunMode::Lockstep;
    let cfg = ControllerConfig {
        params: s.formation,
        enabled: c.enabled,
        target: c.target,
        weights: c.q_diag.map(|q| LqrWeights { q_diag: q, r: c.r }),
        period_ns,
        mu_min_am2: c.mu_min_am2,
        mu_max_am2: c.mu_max_am2,
        safehold_after_bad_cycles: c.safehold_after_bad_cycles,
        regulate_after_good_cycles: 3,
        // Real time: a state older than three periods is from the past.
        max_state_age_ns: if lockstep {
            period_ns / 2
        } else {
            3 * period_ns
        },
        max_future_ns: if lockstep { period_ns / 2 } else { period_ns },
        // Real time: the plant publishes at its sensor rate, faster than we read.
        max_seq_step: if lockstep { 1 } else { u64::MAX },
        safehold_predict_ns: libm::round(c.safehold_predict_s * 1e9) as u64,
        integral: c.integral_time_s.map(|time_s| IntegralConfig {
            time_s,
            limit_am2: c.integral_limit_am2.unwrap_or(0.5 * s.formation.mu_bar_am2),
        }),
    };
    cfg.validate()?;
    Ok(cfg)
}

/// The filter's configuration from a scenario, `None` when `[nav] filter = "none"`.
pub fn nav_config(s: &Scenario) -> Option<NavConfig> {
    if s.nav.filter == NavFilterKind::None {
        return None;
    }
    let (angle, rho, accel) = s.nav.noise(&s.sensor, &s.truth);
    let period_s = libm::round(1e9 / s.control.rate_hz) * 1e-9;
    let mut cfg = NavConfig::new(s.formation, period_s, angle, rho, accel);
    if let Some(g) = s.nav.gate_nis {
        cfg.gate_nis = g;
    }
    Some(cfg)
}
