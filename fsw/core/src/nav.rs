//! Relative navigation: the Kalman filter that estimates the full state from bearing and range.
//!
//! This module owns the navigation filter the controller flies on when the plant sends only
//! relative measurements: the bearing angles theta1, theta2 and the range rho (no speed).
//! It is `no_std`, allocation-free and panic-free, and runs in f64 on the host and on the
//! board alike.
//!
//! # The filter
//! An extended Kalman filter on the paper's model, state `[theta1, theta2, rho, u1, u2, u3]`
//! (rad, rad, m, m/s, m/s, m/s, the order of Eqs. 2-3):
//!
//! - **Prediction** over one control period `T` with the dipole held (the command's
//!   zero-order hold): the state by the nonlinear Eqs. 4-7 ([`crate::model::rhs`], classic
//!   RK4 in steps of at most [`MAX_RK4_STEP_S`]); the covariance by `Phi P Phi' + Qd`,
//!   where `Phi = exp(A T)` and `A` is the closed-form Jacobian of [`crate::linear`]
//!   re-evaluated every cycle at the estimate's (rho, u2) and the held dipole. So the
//!   filter stays consistent along the reconfiguration manoeuvre, whose reference moves
//!   along the whole family of equilibria: the linearization follows the estimate, not a
//!   fixed design point.
//! - **Process noise**: a random relative acceleration along b1, b2, b3 (independent axes,
//!   standard deviation `accel_noise_m_s2`) held constant over each period and added to
//!   u1_dot, u2_dot, u3_dot (exactly the disturbance the plant's `[truth]` draws). Held
//!   over the period it enters like an input: `Qd = sigma_a^2 Gamma Gamma'` with
//!   `Gamma = (integral_0^T exp(A s) ds) [0; I3]`, exact for the linear model (no
//!   white-noise approximation).
//! - **Measurement** `z = [theta1, theta2, rho]`, `H = [I3 0]`,
//!   `R = diag(sigma_theta^2, sigma_theta^2, sigma_rho^2)`; the update is in Joseph form
//!   (the covariance stays symmetric positive semidefinite in f64 over 10^6 cycles).
//! - **Gating**: the normalized innovation squared `NIS = nu' S^-1 nu` (chi-square with 3
//!   degrees of freedom for a consistent filter, mean 3) is compared with `gate_nis`
//!   (default [`DEFAULT_GATE_NIS`] = 25, a false-reject probability of 1.5e-5 per cycle):
//!   a measurement beyond it is rejected and counted and the filter keeps predicting.
//!   After [`NavConfig::restart_after_rejections`] consecutive rejections the filter, not
//!   the sensor, is taken to be lost and restarts from the next measurement.
//! - **Start**: from the first measurement, with the family's speeds `u = [0, Omega rho, 0]`
//!   and a wide covariance (the measurement noise on the measured states,
//!   `initial_speed_sd_m_s` on each speed); again after [`NavFilter::reset`] (a plant
//!   restart) or a prediction that fails (a state the model cannot evaluate).
//!
//! Why our own rather than a crate: adskalman, the well-kept `no_std` filter on nalgebra,
//! models a linear transition without control input; this filter propagates the
//! nonlinear Eqs. 4-7 under the held dipole, re-linearizes every cycle and gates on the
//! NIS, which leaves of such a crate only the few lines of the covariance update.
//!
//! ```
//! use fsw_core::nav::{Measurement, NavConfig, NavFilter, Outcome};
//! let p = interfaces::FormationParams::default();
//! let cfg = NavConfig::new(p, 0.1, 1e-5, 1e-5, 1e-6);
//! let mut nav = NavFilter::new(&cfg)?;
//! let z = Measurement { theta1_rad: 0.0, theta2_rad: 0.0, rho_m: 0.705 };
//! assert_eq!(nav.cycle(Some(&z), 0.2212)?, Outcome::Initialized);
//! assert!((nav.state()[2] - 0.705).abs() < 1e-12);
//! assert!(matches!(nav.cycle(Some(&z), 0.2212)?, Outcome::Accepted { .. }));
//! # Ok::<(), fsw_core::nav::NavError>(())
//! ```

use crate::control::{Controller, Scalar};
use crate::linear::{linearize, Mat6, Vec6};
use crate::model::{omega_rad_s, State};
use interfaces::{DipoleCommand, PlantState};
use nalgebra::SMatrix;

// The configuration, its error and the per-cycle record are plain data in their own
// module, so that the board frame codec can carry them without importing the filter.
// The prediction is the model's (the controller's SafeHold predicts with it too, so it
// lives below both).
pub use crate::model::{propagate, MAX_RK4_STEP_S};
pub use crate::nav_config::{
    ranges, NavConfig, NavError, NavRecord, DEFAULT_GATE_NIS, DEFAULT_INITIAL_SPEED_SD_M_S,
    DEFAULT_RESTART_AFTER_REJECTIONS,
};

type Mat3 = SMatrix<f64, 3, 3>;
type Mat63 = SMatrix<f64, 6, 3>;

/// One relative measurement: bearing and range.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Measurement {
    /// Measured theta1, in rad.
    pub theta1_rad: f64,
    /// Measured theta2, in rad.
    pub theta2_rad: f64,
    /// Measured rho, in m.
    pub rho_m: f64,
}

impl Measurement {
    fn vector(&self) -> nalgebra::Vector3<f64> {
        nalgebra::Vector3::new(self.theta1_rad, self.theta2_rad, self.rho_m)
    }

    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        self.theta1_rad.is_finite() && self.theta2_rad.is_finite() && self.rho_m.is_finite()
    }
}

/// What a cycle did with its measurement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Outcome {
    /// No measurement: the filter predicted only (or waits for its first measurement).
    NoMeasurement,
    /// The filter (re)started from this measurement.
    Initialized,
    /// The measurement was used; its NIS.
    Accepted {
        /// Normalized innovation squared over (theta1, theta2, rho).
        nis: f64,
    },
    /// The measurement was beyond the gate, or not finite, and was not used (counted).
    Rejected {
        /// Its NIS (infinite for a non-finite measurement).
        nis: f64,
    },
}

impl Outcome {
    /// The NIS of an update, `None` on a cycle without one.
    pub fn nis(&self) -> Option<f64> {
        match *self {
            Outcome::Accepted { nis } => Some(nis),
            _ => None,
        }
    }
}

/// The discretized linear model over one period: `x+ = Phi x + Gamma a`, a held over it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Discrete {
    /// exp(A T).
    pub phi: Mat6,
    /// (integral_0^T exp(A s) ds) [0; I3]: how a held acceleration along b1..b3 enters.
    pub gamma_accel: Mat63,
}

/// `exp(A T)` and `integral_0^T exp(A s) ds [0; I3]`, by scaling and squaring on the series
/// of phi1(X) = (exp(X) - I) / X, never forming an inverse of A (which is singular on the
/// family: theta1 is a free angle in the unforced model).
pub fn discretize(a: &Mat6, period_s: f64) -> Discrete {
    let x = a * period_s;
    let norm = (0..6)
        .map(|j| (0..6).map(|i| libm::fabs(x[(i, j)])).sum::<f64>())
        .fold(0.0, f64::max);
    // Scale until ||X / 2^s||_1 <= 1/2: the series then converges to round-off in 14 terms.
    let mut s = 0u32;
    let mut scale = 1.0;
    while norm * scale > 0.5 && s < 64 {
        s += 1;
        scale *= 0.5;
    }
    let y = x * scale;
    // phi1(Y) = sum Y^k / (k+1)!, by Horner: I + Y/2 (I + Y/3 (I + ... (I + Y/15))).
    let id = Mat6::identity();
    let mut phi1 = id;
    for k in (2..=15).rev() {
        phi1 = id + y * phi1 / (k as f64);
    }
    let mut e = id + y * phi1;
    // phi1(2Y) = phi1(Y) (exp(Y) + I) / 2, exp(2Y) = exp(Y)^2.
    for _ in 0..s {
        phi1 = phi1 * (e + id) * 0.5;
        e = e * e;
    }
    let psi = phi1 * period_s;
    Discrete {
        phi: e,
        gamma_accel: psi.fixed_view::<6, 3>(0, 3).into_owned(),
    }
}

/// The navigation filter. One instance per formation; see the module docs.
#[derive(Debug, Clone)]
pub struct NavFilter {
    cfg: NavConfig,
    r: Mat3,
    x: Vec6,
    p: Mat6,
    initialized: bool,
    updates: u64,
    rejected: u64,
    consecutive_rejected: u32,
    restarts: u64,
    last: Outcome,
}

impl NavFilter {
    /// A filter waiting for its first measurement; `cfg` is validated.
    pub fn new(cfg: &NavConfig) -> Result<Self, NavError> {
        cfg.validate()?;
        let a2 = cfg.angle_noise_rad * cfg.angle_noise_rad;
        let r = Mat3::from_diagonal(&nalgebra::Vector3::new(
            a2,
            a2,
            cfg.rho_noise_m * cfg.rho_noise_m,
        ));
        Ok(Self {
            cfg: *cfg,
            r,
            x: Vec6::zeros(),
            p: Mat6::zeros(),
            initialized: false,
            updates: 0,
            rejected: 0,
            consecutive_rejected: 0,
            restarts: 0,
            last: Outcome::NoMeasurement,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &NavConfig {
        &self.cfg
    }

    /// Forgets the estimate (a plant restart): the next measurement starts the filter again.
    /// The counters are kept.
    pub fn reset(&mut self) {
        if self.initialized {
            self.restarts += 1;
        }
        self.initialized = false;
        self.consecutive_rejected = 0;
    }

    /// True once the filter has started from a measurement.
    pub fn is_initialized(&self) -> bool {
        self.initialized
    }

    /// The estimate `[theta1, theta2, rho, u1, u2, u3]` (zeros before the first measurement).
    pub fn state(&self) -> State {
        let mut out = [0.0; 6];
        out.copy_from_slice(self.x.as_slice());
        out
    }

    /// The estimate's covariance (zero before the first measurement).
    pub fn covariance(&self) -> &Mat6 {
        &self.p
    }

    /// One-sigma of each state, same order and units as [`NavFilter::state`].
    pub fn sd(&self) -> [f64; 6] {
        let mut out = [0.0; 6];
        for (i, o) in out.iter_mut().enumerate() {
            *o = libm::sqrt(self.p[(i, i)].max(0.0));
        }
        out
    }

    /// Measurements used.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// Measurements rejected (beyond the gate, or not finite).
    pub fn rejected(&self) -> u64 {
        self.rejected
    }

    /// Consecutive rejections so far (0 after a used measurement).
    pub fn consecutive_rejected(&self) -> u32 {
        self.consecutive_rejected
    }

    /// Times the filter started again after it had been running.
    pub fn restarts(&self) -> u64 {
        self.restarts
    }

    /// What the last cycle did.
    pub fn last_outcome(&self) -> Outcome {
        self.last
    }

    /// One control cycle: predict over the period just ended with the dipole that was held
    /// over it (`mu_held_am2`), then use the cycle's measurement, if any. Before the first
    /// measurement it only waits.
    ///
    /// On an error the filter has restarted (it starts again from the next measurement);
    /// the error says why.
    pub fn cycle(
        &mut self,
        z: Option<&Measurement>,
        mu_held_am2: f64,
    ) -> Result<Outcome, NavError> {
        if self.initialized {
            if let Err(e) = self.predict(mu_held_am2) {
                self.restart_from_error();
                self.last = Outcome::NoMeasurement;
                return Err(e);
            }
        }
        let out = match z {
            None => Outcome::NoMeasurement,
            Some(z) => self.update(z),
        };
        self.last = out;
        Ok(out)
    }

    fn restart_from_error(&mut self) {
        self.restarts += 1;
        self.initialized = false;
        self.consecutive_rejected = 0;
    }

    /// Propagates the estimate and covariance over one period with `mu_held_am2` held.
    /// Does nothing before the first measurement.
    pub fn predict(&mut self, mu_held_am2: f64) -> Result<(), NavError> {
        if !self.initialized {
            return Ok(());
        }
        let p = &self.cfg.params;
        let t = self.cfg.period_s;
        let lin = linearize(p, self.x[2], self.x[4], mu_held_am2).map_err(NavError::Model)?;
        let d = discretize(&lin.a, t);
        let x = propagate(p, &self.state(), mu_held_am2, t).map_err(NavError::Model)?;
        let sa2 = self.cfg.accel_noise_m_s2 * self.cfg.accel_noise_m_s2;
        let q = d.gamma_accel * d.gamma_accel.transpose() * sa2;
        let pn = d.phi * self.p * d.phi.transpose() + q;
        let pn = (pn + pn.transpose()) * 0.5;
        let xn = Vec6::from_column_slice(&x);
        if !(xn.iter().all(|v| v.is_finite()) && pn.iter().all(|v| v.is_finite())) {
            return Err(NavError::NotFinite);
        }
        self.x = xn;
        self.p = pn;
        Ok(())
    }

    /// Uses one measurement: starts the filter, updates it, or rejects the measurement.
    pub fn update(&mut self, z: &Measurement) -> Outcome {
        let out = self.use_measurement(z);
        self.last = out;
        out
    }

    fn use_measurement(&mut self, z: &Measurement) -> Outcome {
        if !z.is_finite() {
            return self.reject(f64::INFINITY);
        }
        let restart = self.cfg.restart_after_rejections > 0
            && self.consecutive_rejected >= self.cfg.restart_after_rejections;
        if !self.initialized || restart {
            if restart {
                self.restarts += 1;
            }
            self.start(z);
            return Outcome::Initialized;
        }
        let zv = z.vector();
        let nu = zv - self.x.fixed_rows::<3>(0);
        let p_xz: Mat63 = self.p.fixed_view::<6, 3>(0, 0).into_owned();
        let s = self.p.fixed_view::<3, 3>(0, 0) + self.r;
        let Some(chol) = nalgebra::Cholesky::new(s) else {
            return self.reject(f64::INFINITY);
        };
        let s_inv_nu = chol.solve(&nu);
        let nis = nu.dot(&s_inv_nu);
        if !nis.is_finite() || nis > self.cfg.gate_nis {
            return self.reject(nis);
        }
        // K = P H' S^-1, from the Cholesky factor (S is symmetric positive definite).
        let k: Mat63 = chol.solve(&p_xz.transpose()).transpose();
        let x = self.x + k * nu;
        // Joseph form: (I - K H) P (I - K H)' + K R K'.
        let mut ikh = Mat6::identity();
        ikh.fixed_view_mut::<6, 3>(0, 0).copy_from(&(-k));
        for i in 0..3 {
            ikh[(i, i)] += 1.0;
        }
        let pn = ikh * self.p * ikh.transpose() + k * self.r * k.transpose();
        let pn = (pn + pn.transpose()) * 0.5;
        if !(x.iter().all(|v| v.is_finite()) && pn.iter().all(|v| v.is_finite())) {
            return self.reject(f64::INFINITY);
        }
        self.x = x;
        self.p = pn;
        self.updates += 1;
        self.consecutive_rejected = 0;
        Outcome::Accepted { nis }
    }

    fn reject(&mut self, nis: f64) -> Outcome {
        self.rejected += 1;
        self.consecutive_rejected = self.consecutive_rejected.saturating_add(1);
        Outcome::Rejected { nis }
    }

    fn start(&mut self, z: &Measurement) {
        let u2 = omega_rad_s(&self.cfg.params) * z.rho_m;
        self.x = Vec6::new(z.theta1_rad, z.theta2_rad, z.rho_m, 0.0, u2, 0.0);
        let a2 = self.cfg.angle_noise_rad * self.cfg.angle_noise_rad;
        let v2 = self.cfg.initial_speed_sd_m_s * self.cfg.initial_speed_sd_m_s;
        self.p = Mat6::from_diagonal(&Vec6::new(
            a2,
            a2,
            self.cfg.rho_noise_m * self.cfg.rho_noise_m,
            v2,
            v2,
            v2,
        ));
        self.initialized = true;
        self.consecutive_rejected = 0;
    }
}

/// The filter between the state source and Eq. 10: each sample's theta1, theta2 and rho
/// go through [`NavFilter`], and the controller is handed the estimate in their place.
///
/// - The sample is judged first by [`Controller::check`] (time, sequence, parameter
///   hash, range) with the filter's speeds in place of the absent ones, so a duplicate or
///   stale sample is never used twice by the filter and is counted by its reason as today.
/// - A good sample updates the filter; one beyond the gate is counted by the filter and
///   the controller flies on the prediction (a good estimate, not a bad state).
/// - No sample: a stale cycle for the controller (SafeHold after
///   `safehold_after_bad_cycles`, as today); the filter predicts over the gap.
/// - A new plant epoch (a restart) restarts the filter from the next measurement.
/// - The prediction uses the command of the previous cycle: the dipole held over the period.
#[derive(Debug, Clone)]
pub struct NavStage {
    filter: NavFilter,
    epoch: Option<u64>,
    last_mu_am2: Option<f64>,
    record: NavRecord,
    errors: u64,
}

impl NavStage {
    /// A stage with a filter waiting for its first measurement.
    pub fn new(cfg: &NavConfig) -> Result<Self, NavError> {
        Ok(Self {
            filter: NavFilter::new(cfg)?,
            epoch: None,
            last_mu_am2: None,
            record: NavRecord::default(),
            errors: 0,
        })
    }

    /// The filter.
    pub fn filter(&self) -> &NavFilter {
        &self.filter
    }

    /// What the last cycle did.
    pub fn record(&self) -> &NavRecord {
        &self.record
    }

    /// Predictions that failed (each restarted the filter).
    pub fn errors(&self) -> u64 {
        self.errors
    }

    /// One control cycle: the filter, then [`Controller::step`] on the estimate.
    pub fn step<S: Scalar>(
        &mut self,
        ctl: &mut Controller<S>,
        state: Option<&PlantState>,
        now_ns: u64,
    ) -> DipoleCommand {
        if let Some(s) = state {
            if self.epoch.is_some_and(|e| e != s.epoch) {
                self.filter.reset();
            }
            self.epoch = Some(s.epoch);
        }
        let mu_held = self.last_mu_am2.unwrap_or(ctl.gains().mu_bar_am2);
        if self.filter.predict(mu_held).is_err() {
            self.errors += 1;
            self.filter.restart_from_error();
        }
        let mut nis = None;
        let cmd = match state {
            None => ctl.step(None, now_ns),
            Some(s) => {
                // The filter's speeds stand in for the absent ones while the sample is judged.
                let mut probe = *s;
                let x = if self.filter.is_initialized() {
                    self.filter.state()
                } else {
                    let u2 = omega_rad_s(&self.filter.cfg.params) * s.rho_m;
                    [s.theta1_rad, s.theta2_rad, s.rho_m, 0.0, u2, 0.0]
                };
                probe.u1_m_s = x[3];
                probe.u2_m_s = x[4];
                probe.u3_m_s = x[5];
                if ctl.check(&probe, now_ns).is_some() {
                    ctl.step(Some(&probe), now_ns)
                } else {
                    let z = Measurement {
                        theta1_rad: s.theta1_rad,
                        theta2_rad: s.theta2_rad,
                        rho_m: s.rho_m,
                    };
                    nis = self.filter.update(&z).nis();
                    probe.set_state_array(self.filter.state());
                    ctl.step(Some(&probe), now_ns)
                }
            }
        };
        self.last_mu_am2 = Some(cmd.mu_fp_am2);
        let sd = self.filter.sd();
        self.record = NavRecord {
            t_ns: now_ns,
            seq: state.map_or(self.record.seq, |s| s.seq),
            x: self.filter.state(),
            rho_sd_m: sd[2],
            u1_sd_m_s: sd[3],
            nis,
            rejected: self.filter.rejected(),
            valid: self.filter.is_initialized(),
        };
        cmd
    }
}

/// A [`Controller`] behind a [`NavStage`]: the flight core with `[nav] filter = "kalman"`,
/// flown through [`crate::ports::run_cycle`] like the bare controller (by the in-memory
/// sim, a board, or any runner written against the ports).
#[derive(Debug, Clone)]
pub struct Navigated<S: Scalar = f64> {
    /// The controller, Eq. 10 on the estimate.
    pub controller: Controller<S>,
    /// The filter in front of it.
    pub nav: NavStage,
}

impl<S: Scalar> crate::ports::FlightCore for Navigated<S> {
    fn step(&mut self, state: Option<&PlantState>, now_ns: u64) -> DipoleCommand {
        self.nav.step(&mut self.controller, state, now_ns)
    }
    fn housekeeping(&self) -> &interfaces::Housekeeping {
        self.controller.housekeeping()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::equilibria;
    use interfaces::FormationParams;
    use std::prelude::rust_2021::*;

    fn far() -> (FormationParams, crate::model::Equilibrium) {
        let p = FormationParams::default();
        let e = equilibria(&p).unwrap()[1];
        (p, e)
    }

    #[test]
    fn discretization_matches_a_fine_euler_integration() {
        // Independent of the series: integrate dPhi/dt = A Phi and dPsi/dt = Phi with a
        // midpoint rule in 20 000 steps.
        let (p, e) = far();
        let lin = linearize(&p, e.rho_m, e.u2_m_s, e.mu_bar_am2).unwrap();
        for t in [0.1, 7.3, 120.0] {
            let d = discretize(&lin.a, t);
            let n = 20_000;
            let h = t / n as f64;
            let mut phi = Mat6::identity();
            let mut psi = Mat6::zeros();
            for _ in 0..n {
                let half = phi + lin.a * phi * (0.5 * h);
                psi += half * h;
                phi += lin.a * half * h;
            }
            let g = psi.fixed_view::<6, 3>(0, 3).into_owned();
            let rel = |a: f64, b: f64| (a - b).abs() / (1e-12 + b.abs().max(1e-6));
            for i in 0..6 {
                for j in 0..6 {
                    assert!(
                        rel(d.phi[(i, j)], phi[(i, j)]) < 1e-6,
                        "t {t} phi {i}{j}: {} vs {}",
                        d.phi[(i, j)],
                        phi[(i, j)]
                    );
                }
                for j in 0..3 {
                    assert!(
                        (d.gamma_accel[(i, j)] - g[(i, j)]).abs()
                            < 1e-6 * t.max(1.0) * (1.0 + g[(i, j)].abs()),
                        "t {t} gamma {i}{j}: {} vs {}",
                        d.gamma_accel[(i, j)],
                        g[(i, j)]
                    );
                }
            }
        }
    }

    #[test]
    fn bad_configuration_names_key_value_and_range() {
        let p = FormationParams::default();
        let ok = NavConfig::new(p, 0.1, 1e-5, 1e-5, 1e-6);
        assert!(ok.validate().is_ok());
        let cases = [
            (
                NavConfig {
                    rho_noise_m: 0.0,
                    ..ok
                },
                "nav.rho_noise_m",
            ),
            (
                NavConfig {
                    rho_noise_m: -1e-3,
                    ..ok
                },
                "nav.rho_noise_m",
            ),
            (
                NavConfig {
                    angle_noise_rad: f64::NAN,
                    ..ok
                },
                "nav.angle_noise_rad",
            ),
            (
                NavConfig {
                    angle_noise_rad: 3.0,
                    ..ok
                },
                "nav.angle_noise_rad",
            ),
            (
                NavConfig {
                    accel_noise_m_s2: 0.0,
                    ..ok
                },
                "nav.accel_noise_m_s2",
            ),
            (
                NavConfig {
                    accel_noise_m_s2: f64::INFINITY,
                    ..ok
                },
                "nav.accel_noise_m_s2",
            ),
            (
                NavConfig {
                    gate_nis: 1.0,
                    ..ok
                },
                "nav.gate_nis",
            ),
            (
                NavConfig {
                    period_s: 0.0,
                    ..ok
                },
                "nav.period_s",
            ),
        ];
        for (c, key) in cases {
            let e = NavFilter::new(&c).unwrap_err();
            let msg = format!("{e}");
            assert!(msg.contains(key), "{msg}");
        }
    }

    #[test]
    fn non_finite_measurement_is_rejected_and_a_failed_prediction_restarts() {
        let (p, e) = far();
        let cfg = NavConfig::new(p, 0.1, 1e-5, 1e-5, 1e-6);
        let mut f = NavFilter::new(&cfg).unwrap();
        // Nothing before the first measurement.
        assert_eq!(f.cycle(None, e.mu_bar_am2).unwrap(), Outcome::NoMeasurement);
        assert!(!f.is_initialized());
        let z = Measurement {
            theta1_rad: 0.0,
            theta2_rad: 0.0,
            rho_m: e.rho_m,
        };
        assert_eq!(
            f.cycle(Some(&z), e.mu_bar_am2).unwrap(),
            Outcome::Initialized
        );
        let bad = Measurement {
            rho_m: f64::NAN,
            ..z
        };
        assert!(matches!(
            f.cycle(Some(&bad), e.mu_bar_am2).unwrap(),
            Outcome::Rejected { .. }
        ));
        assert_eq!(f.rejected(), 1);
        // A dipole the model cannot hold (non-finite) fails the prediction: restart.
        assert!(f.cycle(Some(&z), f64::NAN).is_err());
        assert!(!f.is_initialized());
        assert_eq!(f.restarts(), 1);
        assert_eq!(
            f.cycle(Some(&z), e.mu_bar_am2).unwrap(),
            Outcome::Initialized
        );
    }

    #[test]
    fn persistent_rejections_restart_the_filter() {
        let (p, e) = far();
        let cfg = NavConfig::new(p, 0.1, 1e-5, 1e-5, 1e-6);
        let mut f = NavFilter::new(&cfg).unwrap();
        let z = Measurement {
            theta1_rad: 0.0,
            theta2_rad: 0.0,
            rho_m: e.rho_m,
        };
        f.cycle(Some(&z), e.mu_bar_am2).unwrap();
        for _ in 0..20 {
            f.cycle(Some(&z), e.mu_bar_am2).unwrap();
        }
        // The formation "jumps" 1 cm (e.g. a sensor re-bias): rejected ten times, then a restart.
        let moved = Measurement {
            rho_m: e.rho_m + 0.01,
            ..z
        };
        for k in 0..DEFAULT_RESTART_AFTER_REJECTIONS {
            let o = f.cycle(Some(&moved), e.mu_bar_am2).unwrap();
            assert!(matches!(o, Outcome::Rejected { .. }), "{k}: {o:?}");
        }
        assert_eq!(
            f.cycle(Some(&moved), e.mu_bar_am2).unwrap(),
            Outcome::Initialized
        );
        assert_eq!(f.restarts(), 1);
        assert_eq!(f.rejected(), u64::from(DEFAULT_RESTART_AFTER_REJECTIONS));
        assert!((f.state()[2] - moved.rho_m).abs() < 1e-15);
    }

    #[test]
    fn the_navigated_core_flies_through_the_ports_on_bearing_and_range_only() {
        use crate::control::ControllerConfig;
        use crate::design::TargetRoot;
        use crate::ports::{run_cycle, NoHousekeeping, TickClock};
        use crate::ports_sim::ModelPlant;
        let (p, _) = far();
        let ccfg = ControllerConfig::paper(p, TargetRoot::Far);
        let controller = Controller::new(&ccfg).unwrap();
        let mut x0 = controller.x_bar();
        x0[2] += 0.005;
        let nav = NavStage::new(&NavConfig::new(p, 0.1, 1e-9, 1e-9, 1e-9)).unwrap();
        let mut core = Navigated { controller, nav };
        let mut plant = ModelPlant::new(p, x0, ccfg.period_ns, 10);
        let mut clock = TickClock::new(ccfg.period_ns);
        for k in 0..3000 {
            clock.set_tick(k);
            let c = run_cycle(
                &mut core,
                &mut clock,
                &mut &plant,
                &mut &plant,
                &mut NoHousekeeping,
            );
            assert!(c.fault.is_none() && c.command.is_some_and(|cmd| cmd.mu_fp_am2.is_finite()));
            plant.advance().unwrap();
        }
        // The model plant sends its speeds too; the stage used only theta1, theta2, rho,
        // and the loop closed on the estimate brought the 5 mm start onto the far root.
        assert_eq!(core.nav.filter().updates(), 2999);
        assert!((plant.state()[2] - core.controller.x_bar()[2]).abs() < 1e-5);
        assert_eq!(core.controller.mode(), interfaces::FswMode::Regulate);
    }

    #[test]
    fn the_stage_flies_the_controller_on_the_estimate_of_a_relative_sample() {
        use crate::control::ControllerConfig;
        use crate::design::TargetRoot;
        use interfaces::FswMode;
        let (p, e) = far();
        let ccfg = ControllerConfig::paper(p, TargetRoot::Far);
        let mut ctl = Controller::new(&ccfg).unwrap();
        let mut st = NavStage::new(&NavConfig::new(p, 0.1, 1e-5, 1e-5, 1e-6)).unwrap();
        let sample = |k: u64, epoch: u64| {
            let mut s = PlantState {
                seq: k,
                t_ns: k * ccfg.period_ns,
                param_hash: p.hash(),
                epoch,
                flags: PlantState::FLAG_SPEEDS_ABSENT,
                ..PlantState::default()
            };
            s.set_state_array([0.0, 0.0, e.rho_m + 1e-4, f64::NAN, f64::NAN, f64::NAN]);
            s
        };
        for k in 0..20 {
            let cmd = st.step(&mut ctl, Some(&sample(k, 1)), k * ccfg.period_ns);
            assert_eq!(cmd.mode(), Ok(FswMode::Regulate), "{k}");
            assert!(cmd.mu_fp_am2.is_finite());
        }
        assert_eq!(st.filter().updates(), 19);
        assert!(st.record().valid && st.record().nis.is_some());
        // A duplicate is counted by the controller and not used by the filter.
        let n = st.filter().updates();
        st.step(&mut ctl, Some(&sample(19, 1)), 20 * ccfg.period_ns);
        assert_eq!(st.filter().updates(), n);
        assert!(st.record().nis.is_none());
        assert_eq!(
            ctl.housekeeping()
                .rejects
                .get(interfaces::RejectReason::Duplicate),
            1
        );
        // A plant restart (new epoch) restarts the filter from its first sample.
        ctl.resync();
        let mut first = sample(0, 2);
        first.t_ns = 21 * ccfg.period_ns;
        st.step(&mut ctl, Some(&first), 21 * ccfg.period_ns);
        assert_eq!(st.filter().restarts(), 1);
        assert_eq!(st.filter().last_outcome(), Outcome::Initialized);
    }
}
