//! The control law in the scalar the board computes in: f64, or f32 on a
//! single-precision FPU such as the Cortex-M4F's.
//!
//! This module owns what of the flight path runs per cycle in floating point:
//! Eq. 10, mu_FP = mu_bar - K (x - x_bar), the clamp to [mu_min, mu_max], and
//! the physical state checks (finite, no contact, s <= s_max). It does **not**
//! own the design: the equilibrium residual (near-cancelling tide and
//! flux-pinning terms, resolved to ~1e-15 m/s^2), the near-equilibrium B and the
//! CARE need f64, so gains are always designed in f64 (on the ground with
//! `fsw-design --gains`, or on board by [`crate::design`] in f64 software
//! arithmetic, once) and handed to [`Law::from_gains`], which rounds them to `S`.
//!
//! Precision of an f32 law (far root, rho ~ 0.70 m, u2 = Omega rho ~ 7.6e-4 m/s):
//! the error x - x_bar is formed **in f64** by [`Law::command`] and only then
//! rounded, so it keeps ~7 significant digits of a 1e-5 m offset.
//! [`Law::command_in_s`] forms it in `S` from an `S` state (for a sensor
//! pipeline that is f32 end to end): rho is then quantised to its f32 spacing
//! (6e-8 m at 0.7 m) and u2 to 6e-11 m/s, a floor the closed loop carries as a
//! noise of that size (the test `tests/tests/embedded_f32.rs` measures both).
//!
//! [`ScalarController`] flies a `Law<S>` with the [`Controller`]'s mode machine,
//! sequence/time checks and housekeeping (integer logic, the same code).
//! `ScalarController<f64>` commands bit for bit what `Controller` does.
//!
//! ```
//! use fsw::control::{Controller, ControllerConfig};
//! use fsw::scalar::ScalarController;
//! use interfaces::{FormationParams, PlantState};
//! let cfg = ControllerConfig::paper(FormationParams::default(), fsw::design::TargetRoot::Far);
//! let mut c32 = ScalarController::<f32>::new(Controller::new(&cfg)?);
//! let mut s = PlantState { param_hash: cfg.params.hash(), ..PlantState::default() };
//! s.set_state_array(c32.controller().x_bar());
//! s.rho_m += 0.005;
//! let cmd = c32.step(Some(&s), 0);
//! assert!(cmd.mu_fp_am2 > 0.2212);
//! # Ok::<(), fsw::control::ConfigError>(())
//! ```

use crate::control::{Controller, ControllerConfig, GainSet};
use core::fmt::{Debug, Display};
use core::iter::Sum;
use core::ops::{Add, Mul, Neg, Sub};
use interfaces::{DipoleCommand, FormationParams, FswMode, Housekeeping, PlantState, RejectReason};

/// A floating-point type the law can run in (f32 and f64).
pub trait Scalar:
    Copy
    + PartialOrd
    + Debug
    + Display
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Neg<Output = Self>
    + Sum
    + 'static
{
    /// 0.
    const ZERO: Self;
    /// "f32" or "f64".
    const NAME: &'static str;
    /// Rounds an f64 to this type (round to nearest; beyond range: +-inf).
    fn from_f64(v: f64) -> Self;
    /// Widens to f64 (exact for f32 and f64).
    fn to_f64(self) -> f64;
    /// Neither NaN nor infinite.
    fn is_finite(self) -> bool;
}

impl Scalar for f64 {
    const ZERO: Self = 0.0;
    const NAME: &'static str = "f64";
    #[inline]
    fn from_f64(v: f64) -> Self {
        v
    }
    #[inline]
    fn to_f64(self) -> f64 {
        self
    }
    #[inline]
    fn is_finite(self) -> bool {
        f64::is_finite(self)
    }
}

impl Scalar for f32 {
    const ZERO: Self = 0.0;
    const NAME: &'static str = "f32";
    #[inline]
    fn from_f64(v: f64) -> Self {
        v as f32
    }
    #[inline]
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
    #[inline]
    fn is_finite(self) -> bool {
        f32::is_finite(self)
    }
}

/// Eq. 10 with its clamp and the physical state checks, evaluated in `S`,
/// from gains designed in f64.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Law<S: Scalar> {
    /// The reference state x_bar, kept in f64 so that x - x_bar is formed exactly.
    x_bar_f64: [f64; 6],
    /// x_bar rounded to `S`, for [`Law::command_in_s`].
    x_bar: [S; 6],
    k: [S; 6],
    mu_bar_am2: S,
    mu_min_am2: S,
    mu_max_am2: S,
    contact_rho_m: S,
    s_max_m: S,
}

impl<S: Scalar> Law<S> {
    /// The law of `gains` (designed in f64) within the limits of `cfg`, rounded to `S`.
    pub fn from_gains(gains: &GainSet, cfg: &ControllerConfig) -> Self {
        Self::from_parts(gains, cfg.mu_min_am2, cfg.mu_max_am2, &cfg.params)
    }

    /// As [`Law::from_gains`], with the limits and the formation given one by one.
    pub fn from_parts(
        gains: &GainSet,
        mu_min_am2: f64,
        mu_max_am2: f64,
        params: &FormationParams,
    ) -> Self {
        Self {
            x_bar_f64: gains.x_bar,
            x_bar: gains.x_bar.map(S::from_f64),
            k: gains.k.map(S::from_f64),
            mu_bar_am2: S::from_f64(gains.mu_bar_am2),
            mu_min_am2: S::from_f64(mu_min_am2),
            mu_max_am2: S::from_f64(mu_max_am2),
            contact_rho_m: S::from_f64(params.contact_rho_m()),
            s_max_m: S::from_f64(params.s_max_m),
        }
    }

    /// The feedforward dipole mu_bar in `S`, in A m^2.
    pub fn mu_bar_am2(&self) -> S {
        self.mu_bar_am2
    }

    /// The gain K in `S`.
    pub fn k(&self) -> &[S; 6] {
        &self.k
    }

    /// The physical checks on a state in `S`: non-finite, contact, beyond s_max.
    pub fn check(&self, x: &[S; 6]) -> Option<RejectReason> {
        if x.iter().any(|v| !v.is_finite()) {
            return Some(RejectReason::NonFinite);
        }
        let sep = x[2] - self.contact_rho_m;
        if sep <= S::ZERO {
            return Some(RejectReason::Contact);
        }
        if sep > self.s_max_m {
            return Some(RejectReason::BeyondSMax);
        }
        None
    }

    /// Eq. 10 on an error dx = x - x_bar already in `S`, unclamped.
    #[inline]
    pub fn eq10(&self, dx: &[S; 6]) -> S {
        let kx: S = (0..6).map(|i| self.k[i] * dx[i]).sum();
        self.mu_bar_am2 - kx
    }

    /// Clamps to [mu_min, mu_max]; a non-finite value becomes mu_bar. True when clamped.
    #[inline]
    pub fn clamp(&self, mu: S) -> (S, bool) {
        if !mu.is_finite() {
            return (self.mu_bar_am2, true);
        }
        if mu < self.mu_min_am2 {
            (self.mu_min_am2, true)
        } else if mu > self.mu_max_am2 {
            (self.mu_max_am2, true)
        } else {
            (mu, false)
        }
    }

    /// The command for an f64 state: x - x_bar in f64, rounded to `S`, then Eq. 10 and the
    /// clamp in `S`. For `S = f64` the same operations, in the same order, as
    /// [`Controller::step`].
    #[inline]
    pub fn command(&self, x: &[f64; 6]) -> (S, bool) {
        let dx: [S; 6] = core::array::from_fn(|i| S::from_f64(x[i] - self.x_bar_f64[i]));
        self.clamp(self.eq10(&dx))
    }

    /// The command for a state already in `S`: x - x_bar formed in `S` (see the module doc
    /// for what that costs in f32).
    #[inline]
    pub fn command_in_s(&self, x: &[S; 6]) -> (S, bool) {
        let dx: [S; 6] = core::array::from_fn(|i| x[i] - self.x_bar[i]);
        self.clamp(self.eq10(&dx))
    }
}

/// Where [`ScalarController`] forms the state error x - x_bar.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ErrorIn {
    /// In f64 from the f64 state, then rounded to `S` (the default: exact error).
    #[default]
    F64,
    /// The state is rounded to `S` first, then x - x_bar in `S` (an f32-only sensor path).
    S,
}

/// The [`Controller`]'s mode machine and checks with the command computed by a [`Law<S>`].
///
/// The inner controller judges every state (time, sequence, parameter set,
/// physics), counts, and switches modes exactly as it does alone; this wrapper
/// then replaces the dipole of the command by the law's, in `S`: Eq. 10 in
/// Regulate with a good state, the last command held in Regulate without one,
/// mu_bar otherwise. (The inner f64 evaluation of Eq. 10 is discarded: six f64
/// multiply-adds per cycle, a cost to drop once `Controller` itself is generic.)
#[derive(Debug, Clone)]
pub struct ScalarController<S: Scalar> {
    inner: Controller,
    law: Law<S>,
    error_in: ErrorIn,
    last_mu_am2: S,
}

impl<S: Scalar> ScalarController<S> {
    /// Flies `inner`'s gains and limits as a `Law<S>`, the error formed in f64.
    pub fn new(inner: Controller) -> Self {
        Self::with_error_in(inner, ErrorIn::F64)
    }

    /// As [`ScalarController::new`], choosing where x - x_bar is formed.
    pub fn with_error_in(inner: Controller, error_in: ErrorIn) -> Self {
        let law = Law::from_gains(inner.gains(), inner.config());
        Self {
            last_mu_am2: law.mu_bar_am2,
            inner,
            law,
            error_in,
        }
    }

    /// The law in use.
    pub fn law(&self) -> &Law<S> {
        &self.law
    }

    /// The inner controller (modes, gains in f64, configuration).
    pub fn controller(&self) -> &Controller {
        &self.inner
    }

    /// The inner controller, for the runner's calls (resync, record_step_time, ...).
    pub fn controller_mut(&mut self) -> &mut Controller {
        &mut self.inner
    }

    /// Housekeeping counters so far.
    pub fn housekeeping(&self) -> &Housekeeping {
        self.inner.housekeeping()
    }

    /// One control cycle, as [`Controller::step`], the dipole from the `S` law.
    pub fn step(&mut self, state: Option<&PlantState>, now_ns: u64) -> DipoleCommand {
        let mut cmd = self.inner.step(state, now_ns);
        let accepted = cmd.flags & DipoleCommand::FLAG_STATE_REJECTED == 0;
        let (mu, saturated) = match (cmd.mode(), state) {
            (Ok(FswMode::Regulate), Some(s)) if accepted => match self.error_in {
                ErrorIn::F64 => self.law.command(&s.state_array()),
                ErrorIn::S => self.law.command_in_s(&s.state_array().map(S::from_f64)),
            },
            (Ok(FswMode::Regulate), _) => self.law.clamp(self.last_mu_am2),
            _ => self.law.clamp(self.law.mu_bar_am2),
        };
        self.last_mu_am2 = mu;
        cmd.mu_fp_am2 = mu.to_f64();
        cmd.flags &= !DipoleCommand::FLAG_SATURATED;
        if saturated {
            cmd.flags |= DipoleCommand::FLAG_SATURATED;
        }
        cmd
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::design::TargetRoot;

    fn cfg() -> ControllerConfig {
        ControllerConfig::paper(FormationParams::default(), TargetRoot::Far)
    }

    fn state(c: &Controller, k: u64, d_rho: f64) -> PlantState {
        let mut s = PlantState {
            seq: k,
            t_ns: k * 100_000_000,
            param_hash: cfg().params.hash(),
            ..PlantState::default()
        };
        s.set_state_array(c.x_bar());
        s.rho_m += d_rho;
        s.u1_m_s = -1e-5 * d_rho;
        s
    }

    #[test]
    fn f64_scalar_controller_is_bitwise_the_controller() {
        let c = Controller::new(&cfg()).unwrap();
        let mut a = c.clone();
        let mut b = ScalarController::<f64>::new(c);
        for k in 0..400u64 {
            // Some good, some rejected, some missing, some saturating.
            let d = 0.01 * libm::sin(k as f64 * 0.07) + if k % 97 == 5 { 0.2 } else { 0.0 };
            let s = state(b.controller(), k, d);
            let st = if k % 53 == 7 { None } else { Some(&s) };
            let ca = a.step(st, k * 100_000_000);
            let cb = b.step(st, k * 100_000_000);
            assert_eq!(ca.mu_fp_am2.to_bits(), cb.mu_fp_am2.to_bits(), "cycle {k}");
            assert_eq!(ca, cb, "cycle {k}");
        }
    }

    #[test]
    fn f32_law_tracks_f64_law_for_small_offsets() {
        let c = Controller::new(&cfg()).unwrap();
        let l64 = Law::<f64>::from_gains(c.gains(), c.config());
        let l32 = Law::<f32>::from_gains(c.gains(), c.config());
        let mut x = c.x_bar();
        for i in 0..50 {
            x[2] = c.x_bar()[2] + 1e-6 * f64::from(i);
            x[3] = -1e-7 * f64::from(i);
            let (m64, _) = l64.command(&x);
            let (m32, _) = l32.command(&x);
            // f32 rounding of mu_bar (~1.5e-8 relative) dominates.
            assert!((m64 - f64::from(m32)).abs() < 1e-7, "{m64} vs {m32}");
        }
    }

    #[test]
    fn checks_and_clamp_in_f32() {
        let c = Controller::new(&cfg()).unwrap();
        let l = Law::<f32>::from_gains(c.gains(), c.config());
        let mut x = c.x_bar().map(|v| v as f32);
        assert_eq!(l.check(&x), None);
        x[2] = 0.01;
        assert_eq!(l.check(&x), Some(RejectReason::Contact));
        x[2] = 10.0;
        assert_eq!(l.check(&x), Some(RejectReason::BeyondSMax));
        x[2] = f32::NAN;
        assert_eq!(l.check(&x), Some(RejectReason::NonFinite));
        assert_eq!(l.clamp(f32::INFINITY), (l.mu_bar_am2(), true));
        assert_eq!(l.clamp(-1.0), (0.0, true));
        assert_eq!(l.clamp(100.0), (10.0, true));
        // A huge but finite f64 error overflows f32: the clamp falls back to mu_bar.
        let mut big = c.x_bar();
        big[3] = 1e300;
        assert_eq!(l.command(&big), (l.mu_bar_am2(), true));
    }
}
