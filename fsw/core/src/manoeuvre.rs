//! The reconfiguration manoeuvre: moving the held separation along the family of
//! equilibria, on board.
//!
//! This module owns the reference rho_ref(t): on a new target it moves toward
//! it at a limited rate; the controller then flies Eq. 10 about
//! x_bar(rho_ref) = [0, 0, rho_ref, 0, Omega rho_ref, 0] with the feedforward
//! mu_bar(rho_ref) of Fig. 3 (never computed from the measured rho) and, when
//! scheduling is on, the gain K(rho_ref) re-designed on board as the reference
//! moves (`no_std`, no allocation: the CARE is ours and fixed-size).
//!
//! Targets are allowed only at surface separations s >= d0 + [`TARGET_MARGIN_M`]
//! and s <= s_max_m. Why 50 um: mu_bar(rho) has a pole at s = d0, and the input
//! matrix B (proportional to mu_bar times the flux-pinning bracket, which
//! vanishes like s - d0) shrinks like sqrt(s - d0) toward it. The near root of
//! Table 1 sits 97 um above d0; at d0 + 50 um B keeps 72 % of its value there
//! and mu_bar stays below 1.4 times it, so the formation remains as controllable
//! as at the paper's own near equilibrium, while a target closer to the pole
//! would ask for a dipole that grows without bound for a vanishing lever.

use crate::design::DesignError;
use crate::model::{mu_bar_am2, ModelError};
use core::fmt;
use interfaces::FormationParams;

/// Smallest allowed distance of a target's surface separation above d0, in metres.
pub const TARGET_MARGIN_M: f64 = 50e-6;

/// Default reference rate, in m/s (0.08 m in about 2800 s).
///
/// Why so slow: moving outward, the damping force C rho_dot opposes the tide, the only
/// outward push (the dipole can only attract). At Table 1 the two balance at 1.09e-4 m/s
/// near the close root, so no dipole at all could drive the formation out faster; 3e-5 m/s
/// uses about a quarter of that and leaves the feedback room to correct.
pub const DEFAULT_RATE_M_S: f64 = 3e-5;

/// Largest allowed reference rate, in m/s.
pub const MAX_RATE_M_S: f64 = 1e-2;

/// Default reference acceleration limit, in m/s^2: half the tidal acceleration
/// 3 Omega^2 rho (2.2e-6 m/s^2 at Table 1), the only outward push left when the
/// dipole saturates at mu_min = 0, so the formation can follow the reference's
/// starts and stops without the command saturating.
pub const DEFAULT_ACCEL_M_S2: f64 = 1e-6;

/// Re-design K when the reference has moved this far since the last design, in metres.
pub const SCHEDULE_STEP_M: f64 = 1e-5;

/// Why a target or a rate was refused (nothing changes).
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum TargetError {
    /// The value is NaN or infinite.
    NotFinite {
        /// The value given, in metres or m/s.
        value: f64,
    },
    /// The target's surface separation is outside d0 + margin ..= s_max.
    OutOfRange {
        /// The target separation, in metres.
        rho_m: f64,
        /// Smallest allowed rho, in metres.
        min_rho_m: f64,
        /// Largest allowed rho, in metres.
        max_rho_m: f64,
    },
    /// The feedforward dipole there is beyond the command limits.
    DipoleBeyondLimits {
        /// mu_bar at the target, in A m^2.
        mu_bar_am2: f64,
        /// Largest commandable dipole, in A m^2.
        mu_max_am2: f64,
    },
    /// The rate is not in 0 < rate <= MAX_RATE_M_S.
    BadRate {
        /// The value given, in m/s.
        rate_m_s: f64,
        /// The largest allowed, in m/s (half the damping-limited outward speed).
        max_m_s: f64,
    },
    /// No gain could be designed at the target.
    Design(DesignError),
}

impl fmt::Display for TargetError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            TargetError::NotFinite { value } => write!(f, "target {value} is not a finite number"),
            TargetError::OutOfRange {
                rho_m,
                min_rho_m,
                max_rho_m,
            } => write!(
                f,
                "target rho = {rho_m} m is out of range: allowed {min_rho_m} ..= {max_rho_m} m (s >= d0 + 50 um, s <= s_max_m)"
            ),
            TargetError::DipoleBeyondLimits {
                mu_bar_am2,
                mu_max_am2,
            } => write!(
                f,
                "holding that target needs mu_bar = {mu_bar_am2} A m^2, beyond mu_max_am2 = {mu_max_am2}"
            ),
            TargetError::BadRate { rate_m_s, max_m_s } => write!(
                f,
                "rate = {rate_m_s} m/s is out of range: allowed 0 < rate <= {max_m_s} m/s (half the speed at which damping cancels the tide)"
            ),
            TargetError::Design(e) => write!(f, "no gain at the target: {e}"),
        }
    }
}

impl core::error::Error for TargetError {}

/// The allowed target range for `p`, in metres of rho.
pub fn target_range_m(p: &FormationParams) -> (f64, f64) {
    let c = p.contact_rho_m();
    (c + p.d0_m + TARGET_MARGIN_M, c + p.s_max_m)
}

/// Checks a target separation and returns its feedforward dipole mu_bar, in A m^2.
pub fn check_target(p: &FormationParams, rho_m: f64, mu_max_am2: f64) -> Result<f64, TargetError> {
    if !rho_m.is_finite() {
        return Err(TargetError::NotFinite { value: rho_m });
    }
    let (lo, hi) = target_range_m(p);
    if rho_m < lo || rho_m > hi {
        return Err(TargetError::OutOfRange {
            rho_m,
            min_rho_m: lo,
            max_rho_m: hi,
        });
    }
    let mu =
        mu_bar_am2(p, rho_m).map_err(|e: ModelError| TargetError::Design(DesignError::Model(e)))?;
    if mu > mu_max_am2 {
        return Err(TargetError::DipoleBeyondLimits {
            mu_bar_am2: mu,
            mu_max_am2,
        });
    }
    Ok(mu)
}

/// The largest speed at which the formation can be moved outward anywhere in the target
/// range: where the damping force C rho_dot equals the tidal force, in m/s
/// ([`MAX_RATE_M_S`] when undamped).
pub fn outward_speed_limit_m_s(p: &FormationParams) -> f64 {
    if p.damping_n_s_m <= 0.0 {
        return MAX_RATE_M_S;
    }
    let (lo, _) = target_range_m(p);
    let tide_n = crate::model::tidal_accel_m_s2(p, lo) / crate::model::inv_reduced_mass_per_kg(p);
    (tide_n / p.damping_n_s_m).min(MAX_RATE_M_S)
}

/// Checks a reference rate against half the outward speed limit of `p`, in m/s.
pub fn check_rate(p: &FormationParams, rate_m_s: f64) -> Result<f64, TargetError> {
    let max = 0.5 * outward_speed_limit_m_s(p);
    if !rate_m_s.is_finite() || rate_m_s <= 0.0 || rate_m_s > max {
        return Err(TargetError::BadRate {
            rate_m_s,
            max_m_s: max,
        });
    }
    Ok(rate_m_s)
}

/// The rate-limited reference separation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reference {
    /// Where the reference is now, in metres.
    pub rho_ref_m: f64,
    /// Where it is going, in metres.
    pub target_rho_m: f64,
    /// How fast it may move, in m/s.
    pub rate_m_s: f64,
    /// How fast its speed may change, in m/s^2.
    pub accel_m_s2: f64,
    /// Its speed now (signed, d rho_ref / dt), in m/s.
    pub speed_m_s: f64,
    /// The reference at which K was last designed, in metres.
    pub designed_at_m: f64,
    /// Re-design K as the reference moves (false: hold the gain designed at start).
    pub schedule_gains: bool,
}

impl Reference {
    /// A reference resting at `rho_m`.
    pub fn at_rest(rho_m: f64) -> Self {
        Self {
            rho_ref_m: rho_m,
            target_rho_m: rho_m,
            rate_m_s: DEFAULT_RATE_M_S,
            accel_m_s2: DEFAULT_ACCEL_M_S2,
            speed_m_s: 0.0,
            designed_at_m: rho_m,
            schedule_gains: true,
        }
    }

    /// True while the reference has not reached its target.
    pub fn moving(&self) -> bool {
        self.rho_ref_m != self.target_rho_m
    }

    /// Moves the reference one step of `dt_s` toward the target on a trapezoidal speed
    /// profile (|speed| <= rate, |d speed/dt| <= accel, stopping on the target); returns
    /// the new value.
    pub fn advance(&mut self, dt_s: f64) -> f64 {
        let d = self.target_rho_m - self.rho_ref_m;
        let dv = self.accel_m_s2 * dt_s;
        if d.abs() <= (self.speed_m_s.abs() * dt_s).max(1e-12) && self.speed_m_s.abs() <= dv {
            self.rho_ref_m = self.target_rho_m;
            self.speed_m_s = 0.0;
            return self.rho_ref_m;
        }
        // The fastest speed from which the reference can still stop on the target.
        let v_stop = libm::sqrt(2.0 * self.accel_m_s2 * d.abs());
        let v_want = self.rate_m_s.min(v_stop).copysign(d);
        let change = (v_want - self.speed_m_s).clamp(-dv, dv);
        self.speed_m_s += change;
        let step = self.speed_m_s * dt_s;
        // Never overshoot the target.
        self.rho_ref_m = if (d > 0.0 && step >= d) || (d < 0.0 && step <= d) {
            self.speed_m_s = 0.0;
            self.target_rho_m
        } else {
            self.rho_ref_m + step
        };
        self.rho_ref_m
    }

    /// True when K should be re-designed at the current reference.
    pub fn needs_design(&self) -> bool {
        self.schedule_gains
            && ((self.rho_ref_m - self.designed_at_m).abs() >= SCHEDULE_STEP_M
                || (!self.moving() && self.rho_ref_m != self.designed_at_m))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::prelude::rust_2021::*;

    #[test]
    fn targets_are_checked_by_range_and_dipole() {
        let p = FormationParams::default();
        assert!(check_target(&p, 0.7, 10.0).is_ok());
        assert!(check_target(&p, 0.6201, 10.0).is_ok());
        assert!(matches!(
            check_target(&p, 0.62004, 10.0),
            Err(TargetError::OutOfRange { .. })
        ));
        assert!(matches!(
            check_target(&p, f64::NAN, 10.0),
            Err(TargetError::NotFinite { .. })
        ));
        assert!(matches!(
            check_target(&p, 1.7, 10.0),
            Err(TargetError::OutOfRange { .. })
        ));
        assert!(matches!(
            check_target(&p, 0.7, 0.1),
            Err(TargetError::DipoleBeyondLimits { .. })
        ));
        assert!(check_rate(&p, 0.0).is_err() && check_rate(&p, f64::INFINITY).is_err());
        assert!(check_rate(&p, 1e-4).is_err() && check_rate(&p, DEFAULT_RATE_M_S).is_ok());
        let v = outward_speed_limit_m_s(&p);
        assert!((v - 1.09e-4).abs() < 0.01e-4, "{v}");
        // The margin's justification: B at d0 + 50 um keeps 72 % of B at the near root.
        let near = crate::model::equilibria(&p).unwrap()[0];
        let b = |rho: f64| {
            let mu = mu_bar_am2(&p, rho).unwrap();
            crate::model::fp_dforce_dmu_n_per_am2(&p, rho, mu)
        };
        let edge = target_range_m(&p).0;
        let ratio = b(edge) / b(near.rho_m);
        assert!((ratio - 0.72).abs() < 0.02, "{ratio}");
    }

    #[test]
    fn reference_is_rate_limited_and_lands_exactly() {
        let mut r = Reference::at_rest(0.62);
        r.target_rho_m = 0.70;
        r.rate_m_s = 1e-4;
        let mut n = 0;
        let mut v_prev = 0.0;
        while r.moving() {
            let before = r.rho_ref_m;
            r.advance(0.1);
            let v = (r.rho_ref_m - before) / 0.1;
            assert!((0.0..=1e-4 * (1.0 + 1e-12)).contains(&v), "{v}");
            assert!(
                (v - v_prev).abs() <= 1e-6 * 0.1 * 1.000001 + 1e-15 || !r.moving(),
                "{v} {v_prev}"
            );
            v_prev = v;
            n += 1;
            assert!(n < 20_000);
        }
        assert_eq!(r.rho_ref_m, r.target_rho_m);
        // 0.08 m at 1e-4 m/s plus 100 s to speed up and to slow down: ~900 s.
        assert!((n as f64 * 0.1 - 900.0).abs() < 5.0, "{n}");
    }
}
