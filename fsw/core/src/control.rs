//! The controller: Eq. 10 at a fixed rate, with modes, limits, state checks and housekeeping.
//!
//! This module owns the flight behaviour: what the FSW commands for every state
//! it is handed (or not handed) and why. It never reads a clock, never
//! allocates and never panics; the runner hands it the state and the time.
//!
//! - **Standby**: before the first good state, and throughout when control is
//!   disabled (the paper's uncontrolled case): commands mu_bar, as a permanent
//!   magnet would.
//! - **Regulate**: mu_FP = mu_bar - K (x - x_bar) (Eq. 10), clamped to
//!   [mu_min, mu_max]. A rejected or missing state holds the last command.
//! - **SafeHold**: after `safehold_after_bad_cycles` consecutive cycles without a
//!   good state: commands mu_bar (the near equilibrium is passively stable with it).
//!   Back to Regulate after `regulate_after_good_cycles` consecutive good states.
//!   The runner also forces it at once with [`Controller::enter_safehold`] when
//!   it declares the plant lost (lockstep: no state within `lockstep_timeout_s`;
//!   real time: no new state for 3 control periods), whatever the count.
//!
//! Waiting for a plant that has not published yet is not a fault: cycles
//! without any state before the first one ever seen are counted as stale but
//! keep Standby (so the start order of the two processes changes nothing).
//! Once any state has been seen, Standby goes to SafeHold like Regulate does.
//!
//! A state is rejected, and counted by reason, when it is non-finite, built for
//! another parameter set, stamped in the future or the far past, a duplicate,
//! out of order, a sequence jump, or physically impossible (spheres in contact,
//! or surface separation beyond `s_max_m`).
//!
//! # One law, in the scalar the board computes in
//!
//! [`Controller<S>`] is generic over the scalar the per-cycle law runs in
//! ([`Scalar`]: `f64`, the default, or `f32` for a single-precision FPU such as
//! the Cortex-M4F's). It holds the **only** Eq. 10, clamp and state checks of
//! the project. The gain set (K, x_bar, mu_bar) is kept in f64, in one place
//! ([`Controller::gains`]), and rounded to `S` where the law reads it, every
//! cycle: a manoeuvre re-design, a gain swap (`activate-gains`) or a new
//! target (`set-target`) reaches the law in use at the next cycle boundary,
//! in f32 as in f64. The design itself (equilibria, linearization, CARE) is
//! always f64 (see [`crate::scalar`] for why). The state checks are made on the
//! state as received (f64, integer time and sequence); the clamp is in `S`.
//! `Controller<f64>` commands bit for bit what the f64 core always did.
//!
//! ```
//! use fsw_core::control::{Controller, ControllerConfig};
//! use interfaces::{FormationParams, PlantState, FswMode};
//! let cfg = ControllerConfig::paper(FormationParams::default(), fsw_core::design::TargetRoot::Far);
//! let mut c = Controller::new(&cfg)?;
//! let mut s = PlantState::default();
//! s.set_state_array(c.x_bar());
//! s.rho_m += 0.005;
//! s.param_hash = cfg.params.hash();
//! let cmd = c.step(Some(&s), 0);
//! assert_eq!(cmd.mode(), Ok(FswMode::Regulate));
//! assert!(cmd.mu_fp_am2 > 0.2212); // pull the formation back in
//!
//! // The same controller flying its law in f32 (design still f64).
//! let mut c32 = Controller::new(&cfg)?.into_law::<f32>();
//! s.seq += 1;
//! assert!(c32.step(Some(&s), 0).mu_fp_am2 > 0.2212);
//! # Ok::<(), fsw_core::control::ConfigError>(())
//! ```

use crate::design::{
    gain_point, integral_design, target_equilibrium, DesignError, IntegralDesign, TargetRoot,
};
use crate::lqr::LqrWeights;
use crate::model::{mu_bar_am2, omega_rad_s};
pub use crate::scalar::Scalar;
use core::fmt;
use interfaces::{
    check_range, DipoleCommand, FormationParams, FswMode, Housekeeping, ParamError, PlantState,
    RejectReason,
};

/// Controller configuration (the `[control]` section of a scenario, plus timing).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerConfig {
    /// The nominal formation the gains are designed for.
    pub params: FormationParams,
    /// false: command mu_bar every cycle (the paper's uncontrolled case).
    pub enabled: bool,
    /// Which equilibrium to hold.
    pub target: TargetRoot,
    /// LQR weights; `None`: the paper's at the target.
    pub weights: Option<LqrWeights>,
    /// Control period, in nanoseconds.
    pub period_ns: u64,
    /// Smallest commandable dipole, in A m^2 (>= 0).
    pub mu_min_am2: f64,
    /// Largest commandable dipole, in A m^2.
    pub mu_max_am2: f64,
    /// Consecutive cycles without a good state before SafeHold.
    pub safehold_after_bad_cycles: u32,
    /// Consecutive good states before SafeHold returns to Regulate.
    pub regulate_after_good_cycles: u32,
    /// A state stamped more than this before `now` is from the far past, in ns.
    pub max_state_age_ns: u64,
    /// A state stamped more than this after `now` is from the future, in ns.
    pub max_future_ns: u64,
    /// Largest accepted forward jump of the sequence counter (1 in lockstep).
    pub max_seq_step: u64,
    /// A SafeHold entered without a good state flies Eq. 10 on the prediction of the last
    /// good state this long before the capture, in ns (0: capture at once).
    pub safehold_predict_ns: u64,
    /// The integral trim on rho (`None`: Eq. 10 alone, the paper's law).
    pub integral: Option<IntegralConfig>,
}

/// The integral trim's configuration (`[control] integral_time_s`, `integral_limit_am2`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IntegralConfig {
    /// The integrator pole's time constant on the design model, in s.
    pub time_s: f64,
    /// Largest |trim| added to Eq. 10, in A m^2.
    pub limit_am2: f64,
}

impl ControllerConfig {
    /// The paper's design at `target`, 10 Hz lockstep, Table 1 limits.
    pub fn paper(params: FormationParams, target: TargetRoot) -> Self {
        Self {
            params,
            enabled: true,
            target,
            weights: None,
            period_ns: 100_000_000,
            mu_min_am2: 0.0,
            mu_max_am2: 10.0,
            safehold_after_bad_cycles: 5,
            regulate_after_good_cycles: 3,
            max_state_age_ns: 300_000_000,
            max_future_ns: 1_000_000,
            max_seq_step: 1,
            safehold_predict_ns: (crate::safe::PREDICT_DEFAULT_S * 1e9) as u64,
            integral: None,
        }
    }

    /// Checks every field; the error names it.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.params.validate()?;
        if self.period_ns < 100_000 || self.period_ns > 1_000_000_000_000 {
            return Err(ConfigError::Field {
                key: "control.rate_hz",
                why: "control period must be 100 us ..= 1000 s (rate 1e-3 ..= 10000 Hz)",
            });
        }
        check_range("control.mu_min_am2", self.mu_min_am2, 0.0, 1e4)?;
        check_range("control.mu_max_am2", self.mu_max_am2, 0.0, 1e4)?;
        let mu_bar = self.params.mu_bar_am2;
        if !(self.mu_min_am2 <= mu_bar && mu_bar < self.mu_max_am2) {
            return Err(ConfigError::Field {
                key: "control.mu_max_am2",
                why: "need mu_min_am2 <= formation.mu_bar_am2 < mu_max_am2",
            });
        }
        if self.safehold_after_bad_cycles == 0 {
            return Err(ConfigError::Field {
                key: "control.safehold_after_bad_cycles",
                why: "must be >= 1",
            });
        }
        if self.regulate_after_good_cycles == 0 {
            return Err(ConfigError::Field {
                key: "control.regulate_after_good_cycles",
                why: "must be >= 1",
            });
        }
        if self.max_seq_step == 0 {
            return Err(ConfigError::Field {
                key: "max_seq_step",
                why: "must be >= 1",
            });
        }
        interfaces::ranges::control::SAFEHOLD_PREDICT_S
            .check(self.safehold_predict_ns as f64 / 1e9)?;
        if let Some(w) = &self.weights {
            w.validate()
                .map_err(|e| ConfigError::Design(DesignError::Lqr(e)))?;
        }
        if let Some(i) = &self.integral {
            interfaces::ranges::control::INTEGRAL_TIME_S.check(i.time_s)?;
            interfaces::ranges::control::INTEGRAL_LIMIT_AM2.check(i.limit_am2)?;
        }
        Ok(())
    }
}

/// A configuration or gain set the controller refuses.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum ConfigError {
    /// A parameter is out of range.
    Param(ParamError),
    /// A field is inconsistent.
    Field {
        /// The scenario key.
        key: &'static str,
        /// What is required.
        why: &'static str,
    },
    /// The gain design failed.
    Design(DesignError),
    /// A loaded gain set was designed for another parameter set.
    GainsForOtherParams {
        /// Hash the gains were designed for.
        gains_hash: u64,
        /// Hash of the controller's parameter set.
        params_hash: u64,
    },
    /// A loaded gain is not finite, or weights theta2/u3.
    BadGain {
        /// Index into K.
        index: usize,
        /// The value.
        value: f64,
    },
    /// A mode change refused while SafeHold's capture runs: it is committed, since an
    /// Eq. 10 about the far root from the near well saturates and loses the formation.
    SafeHoldCommitted {
        /// The mode that was asked for.
        requested: FswMode,
        /// When the capture ends, in ns (`u64::MAX`: mu_s is held for good).
        until_ns: u64,
    },
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ConfigError::Param(e) => write!(f, "{e}"),
            ConfigError::Field { key, why } => write!(f, "{key}: {why}"),
            ConfigError::Design(e) => write!(f, "gain design failed: {e}"),
            ConfigError::GainsForOtherParams { gains_hash, params_hash } => write!(
                f,
                "the gain set was designed for parameter set {gains_hash:#018x}, this formation is {params_hash:#018x}"
            ),
            ConfigError::BadGain { index, value } => write!(
                f,
                "k[{index}] = {value}: gains must be finite, and 0 for theta2 (1) and u3 (5)"
            ),
            ConfigError::SafeHoldCommitted { requested, until_ns } => {
                write!(
                    f,
                    "mode {} refused: SafeHold is capturing the formation into the near equilibrium (committed) ",
                    requested.as_str()
                )?;
                if *until_ns == u64::MAX {
                    write!(f, "for good (no damping: the safe dipole is held)")
                } else {
                    write!(
                        f,
                        "until t = {} s; then mu_bar, or Regulate about the near root",
                        *until_ns as f64 * 1e-9
                    )
                }
            }
        }
    }
}

impl core::error::Error for ConfigError {}

impl From<ParamError> for ConfigError {
    fn from(e: ParamError) -> Self {
        ConfigError::Param(e)
    }
}
impl From<DesignError> for ConfigError {
    fn from(e: DesignError) -> Self {
        ConfigError::Design(e)
    }
}

/// The gain set the law runs with: reference state, feedforward dipole and K.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GainSet {
    /// Hash of the parameter set the gains were designed for.
    pub param_hash: u64,
    /// The reference separation rho_ref, in metres.
    pub rho_ref_m: f64,
    /// The reference state x_bar = [0, 0, rho_ref, 0, Omega rho_ref, 0].
    pub x_bar: [f64; 6],
    /// The feedforward dipole mu_bar(rho_ref), in A m^2.
    pub mu_bar_am2: f64,
    /// The gain K of Eq. 10, per state unit.
    pub k: [f64; 6],
}

impl GainSet {
    /// Designs the gain set about the exact `target` root of `p`.
    pub fn design(
        p: &FormationParams,
        target: TargetRoot,
        w: Option<&LqrWeights>,
    ) -> Result<Self, DesignError> {
        let eq = target_equilibrium(p, target)?;
        let w = w.copied().unwrap_or(crate::design::paper_weights(target));
        Self::design_at(p, eq.rho_m, eq.mu_bar_am2, &w)
    }

    /// Designs about x = [0, 0, rho, 0, Omega rho, 0] with feedforward `mu_am2`.
    pub fn design_at(
        p: &FormationParams,
        rho_m: f64,
        mu_am2: f64,
        w: &LqrWeights,
    ) -> Result<Self, DesignError> {
        let u2 = omega_rad_s(p) * rho_m;
        let gain = gain_point(p, rho_m, u2, mu_am2, w)?;
        Ok(Self {
            param_hash: p.hash(),
            rho_ref_m: rho_m,
            x_bar: [0.0, 0.0, rho_m, 0.0, u2, 0.0],
            mu_bar_am2: mu_am2,
            k: gain.k,
        })
    }

    /// Checks the set against the parameter set it will fly with.
    pub fn validate_for(&self, p: &FormationParams) -> Result<(), ConfigError> {
        if self.param_hash != p.hash() {
            return Err(ConfigError::GainsForOtherParams {
                gains_hash: self.param_hash,
                params_hash: p.hash(),
            });
        }
        for (i, &k) in self.k.iter().enumerate() {
            if !k.is_finite() || ((i == 1 || i == 5) && k != 0.0) {
                return Err(ConfigError::BadGain { index: i, value: k });
            }
        }
        check_range(
            "gains.rho_ref_m",
            self.rho_ref_m,
            p.contact_rho_m(),
            p.contact_rho_m() + p.s_max_m,
        )?;
        check_range("gains.mu_bar_am2", self.mu_bar_am2, 0.0, 1e4)?;
        for v in self.x_bar {
            if !v.is_finite() {
                return Err(ConfigError::Field {
                    key: "gains.x_bar",
                    why: "must be finite",
                });
            }
        }
        Ok(())
    }
}

/// The safe mode's design for `cfg`; refuses a far target whose `mu_max_am2` is below the
/// first rung's safe dipole (SafeHold could not capture the formation).
fn safe_design_for(cfg: &ControllerConfig) -> Result<Option<crate::safe::SafeDesign>, ConfigError> {
    let far = cfg.target == TargetRoot::Far;
    match crate::safe::SafeDesign::new(&cfg.params, cfg.mu_max_am2, cfg.safehold_predict_ns) {
        Ok(Some(d)) if far && d.n_rungs == 0 => Err(ConfigError::Param(ParamError::Relation {
            key: "control.mu_max_am2",
            value: cfg.mu_max_am2,
            op: ">=",
            other_key: "the safe dipole mu_s(kappa = 1.5)",
            other_value: d.mu_s_first_am2,
            why: "SafeHold at the far equilibrium holds mu_s to capture the formation",
        })),
        Ok(d) => Ok(d),
        Err(e) if far => Err(ConfigError::Design(DesignError::Model(e))),
        // A near target flies today's SafeHold where the capture cannot be designed.
        Err(_) => Ok(None),
    }
}

/// The integral trim's design about `g` when `cfg` asks for one (about g's own point:
/// rho_ref, u2 and the feedforward dipole).
fn integral_for(
    cfg: &ControllerConfig,
    g: &GainSet,
) -> Result<Option<IntegralDesign>, ConfigError> {
    let Some(i) = cfg.integral else {
        return Ok(None);
    };
    let lin = crate::linear::linearize(&cfg.params, g.rho_ref_m, g.x_bar[4], g.mu_bar_am2)
        .map_err(|e| ConfigError::Design(DesignError::Model(e)))?;
    Ok(Some(
        integral_design(&lin, &g.k, i.time_s).map_err(ConfigError::Design)?,
    ))
}

/// Where the law forms the state error x - x_bar before Eq. 10 (see [`crate::scalar`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ErrorIn {
    /// In f64 from the f64 state, then rounded to `S` (the default: the error is exact).
    #[default]
    F64,
    /// State and x_bar rounded to `S` first, then x - x_bar in `S` (an f32-only sensor path).
    S,
}

/// The controller state machine, its law run in `S` (f64 unless chosen). One instance per
/// coil.
#[derive(Debug, Clone)]
pub struct Controller<S: Scalar = f64> {
    cfg: ControllerConfig,
    /// The one gain set: the law reads it (rounded to `S`) every cycle.
    gains: GainSet,
    mode: FswMode,
    hk: Housekeeping,
    last_seq: Option<u64>,
    good_streak: u32,
    /// The last command, in the law's scalar (held in Regulate on a cycle without a state).
    last_mu_am2: S,
    error_in: ErrorIn,
    /// Test hook: the law flies this frozen copy instead of `gains` (the removed wrapper's bug).
    #[cfg(any(test, feature = "test-hooks"))]
    frozen_law: Option<GainSet>,
    /// The manoeuvre reference rho_ref(t) (at rest on the design target unless commanded).
    reference: crate::manoeuvre::Reference,
    /// Designs that failed while scheduling K along a manoeuvre (the last good K is kept).
    schedule_failures: u64,
    /// A gain table loaded and validated but not yet flown (the inactive buffer).
    staged: Option<GainSet>,
    /// Swap the staged table in at the next cycle boundary.
    activate_staged: bool,
    /// A ground-commanded Standby or SafeHold holds until the ground commands Regulate.
    ground_hold: bool,
    /// Some state (good or bad) has been presented since start.
    seen_state: bool,
    /// The safe mode's design (None: one equilibrium only, SafeHold is mu_bar).
    safe_design: Option<crate::safe::SafeDesign>,
    /// The safe mode's state (phase `Off` outside SafeHold).
    safe: crate::safe::SafeHold,
    /// SafeHold was entered outside `step` (ground command, lost plant): its entry work
    /// runs at the next `step`, which has the time.
    safe_pending: Option<crate::safe::Cause>,
    /// The last good state and its stamp, in ns.
    last_good: Option<(crate::model::State, u64)>,
    /// The integral trim's design about the gain set in use (None: no integral).
    integral: Option<IntegralDesign>,
    /// The trim the integral adds to Eq. 10 in Regulate, in A m^2, in the law's scalar.
    trim_am2: S,
}

impl Controller<f64> {
    /// Validates `cfg` and designs the gains at its target; the law in f64.
    pub fn new(cfg: &ControllerConfig) -> Result<Self, ConfigError> {
        Self::new_in(cfg)
    }

    /// Validates `cfg` and flies a given gain set (e.g. loaded from a gain file); the law
    /// in f64.
    pub fn with_gains(cfg: &ControllerConfig, gains: GainSet) -> Result<Self, ConfigError> {
        Self::with_gains_in(cfg, gains)
    }
}

impl<S: Scalar> Controller<S> {
    /// As [`Controller::new`], the law in `S`: `Controller::<f32>::new_in(&cfg)`. The
    /// design is f64 whatever `S` is.
    pub fn new_in(cfg: &ControllerConfig) -> Result<Self, ConfigError> {
        cfg.validate()?;
        let gains = GainSet::design(&cfg.params, cfg.target, cfg.weights.as_ref())?;
        Self::with_gains_in(cfg, gains)
    }

    /// As [`Controller::with_gains`], the law in `S`.
    pub fn with_gains_in(cfg: &ControllerConfig, gains: GainSet) -> Result<Self, ConfigError> {
        cfg.validate()?;
        gains.validate_for(&cfg.params)?;
        let hk = Housekeeping {
            rho_target_m: gains.rho_ref_m,
            param_hash: cfg.params.hash(),
            ..Housekeeping::default()
        };
        let safe_design = safe_design_for(cfg)?;
        let integral = integral_for(cfg, &gains)?;
        Ok(Self {
            integral,
            trim_am2: S::from_f64(0.0),
            safe_design,
            safe: crate::safe::SafeHold::default(),
            safe_pending: None,
            last_good: None,
            cfg: *cfg,
            last_mu_am2: S::from_f64(gains.mu_bar_am2),
            error_in: ErrorIn::F64,
            #[cfg(any(test, feature = "test-hooks"))]
            frozen_law: None,
            reference: crate::manoeuvre::Reference::at_rest(gains.rho_ref_m),
            schedule_failures: 0,
            staged: None,
            activate_staged: false,
            ground_hold: false,
            gains,
            mode: FswMode::Standby,
            hk,
            last_seq: None,
            good_streak: 0,
            seen_state: false,
        })
    }

    /// The same controller (gains, modes, counters, reference) with its law in `T`.
    /// The command held from the last cycle is carried over, rounded to `T`.
    pub fn into_law<T: Scalar>(self) -> Controller<T> {
        Controller {
            cfg: self.cfg,
            gains: self.gains,
            mode: self.mode,
            hk: self.hk,
            last_seq: self.last_seq,
            good_streak: self.good_streak,
            last_mu_am2: T::from_f64(self.last_mu_am2.to_f64()),
            error_in: self.error_in,
            #[cfg(any(test, feature = "test-hooks"))]
            frozen_law: self.frozen_law,
            reference: self.reference,
            schedule_failures: self.schedule_failures,
            staged: self.staged,
            activate_staged: self.activate_staged,
            ground_hold: self.ground_hold,
            seen_state: self.seen_state,
            safe_design: self.safe_design,
            safe: self.safe,
            safe_pending: self.safe_pending,
            last_good: self.last_good,
            integral: self.integral,
            trim_am2: T::from_f64(self.trim_am2.to_f64()),
        }
    }

    /// Chooses where the law forms x - x_bar (default [`ErrorIn::F64`]; no effect in f64).
    pub fn with_error_in(mut self, error_in: ErrorIn) -> Self {
        self.error_in = error_in;
        self
    }

    /// The scalar the law runs in: "f64" or "f32".
    pub fn law_scalar(&self) -> &'static str {
        S::NAME
    }

    /// The integral trim added to Eq. 10 now, in A m^2 (0 without an integral).
    pub fn integral_trim_am2(&self) -> f64 {
        self.trim_am2.to_f64()
    }

    /// The integral trim's design in use (None: Eq. 10 alone).
    pub fn integral_design(&self) -> Option<&IntegralDesign> {
        self.integral.as_ref()
    }

    /// The last command, in A m^2 (as the law computed it, widened to f64).
    pub fn last_command_am2(&self) -> f64 {
        self.last_mu_am2.to_f64()
    }

    /// Test hook (feature `test-hooks`): from now on the law flies a frozen copy of the
    /// gain set in use (K, x_bar, mu_bar), whatever later re-designs, gain swaps or targets
    /// do. This is the stale law of the removed `ScalarController` wrapper, kept so that a
    /// test can show its check catches one.
    #[cfg(any(test, feature = "test-hooks"))]
    pub fn freeze_law_for_test(&mut self) {
        self.frozen_law = Some(self.gains);
    }

    /// The gain set the law reads this cycle.
    #[inline]
    fn law_gains(&self) -> &GainSet {
        #[cfg(any(test, feature = "test-hooks"))]
        if let Some(g) = &self.frozen_law {
            return g;
        }
        &self.gains
    }

    /// The reference state x_bar.
    pub fn x_bar(&self) -> [f64; 6] {
        self.gains.x_bar
    }

    /// The gain set in use.
    pub fn gains(&self) -> &GainSet {
        &self.gains
    }

    /// The configuration.
    pub fn config(&self) -> &ControllerConfig {
        &self.cfg
    }

    /// The current mode.
    pub fn mode(&self) -> FswMode {
        self.mode
    }

    /// Housekeeping counters so far.
    pub fn housekeeping(&self) -> &Housekeeping {
        &self.hk
    }

    /// Records the execution time of the last step, measured by the runner, in ns.
    pub fn record_step_time(&mut self, ns: u64) {
        self.hk.last_step_ns = ns;
        self.hk.worst_step_ns = self.hk.worst_step_ns.max(ns);
    }

    /// Records one missed deadline, seen by the runner.
    pub fn record_overrun(&mut self) {
        self.hk.overruns += 1;
    }

    /// Forgets the sequence history (the plant restarted): the next state is judged afresh.
    pub fn resync(&mut self) {
        self.last_seq = None;
    }

    /// The runner declared the plant lost: SafeHold from the next command on,
    /// whatever the bad-cycle count; Regulate again after
    /// `regulate_after_good_cycles` good states. Returns true when the mode
    /// changed. Uncontrolled runs stay in Standby (they command mu_bar anyway).
    pub fn enter_safehold(&mut self) -> bool {
        if !self.cfg.enabled || self.mode == FswMode::SafeHold {
            return false;
        }
        self.mode = FswMode::SafeHold;
        self.safe_pending = Some(crate::safe::Cause::Lost);
        self.good_streak = 0;
        self.hk.mode_changes += 1;
        self.hk.set_mode(self.mode);
        true
    }

    /// The safe mode's state: phase, chosen rung, certificate, capture times.
    pub fn safe_hold(&self) -> &crate::safe::SafeHold {
        &self.safe
    }

    /// The safe mode's design (None: the set has one equilibrium; SafeHold is mu_bar).
    pub fn safe_design(&self) -> Option<&crate::safe::SafeDesign> {
        self.safe_design.as_ref()
    }

    /// The entry work of SafeHold at `now_ns`: NearHold or Capture, on the last good state
    /// (a lost one propagated to now under the held command, for the Predict phase).
    fn begin_safehold(&mut self, cause: crate::safe::Cause, now_ns: u64) {
        use crate::safe::{Cause, SafeHold, PREDICT_CATCH_UP_MAX_NS};
        let Some(d) = self.safe_design else {
            self.safe = SafeHold {
                phase: crate::safe::Phase::NearHold,
                ..SafeHold::default()
            };
            return;
        };
        let p = self.cfg.params;
        let held_am2 = self.last_mu_am2.to_f64();
        let (last, predictable) = match (cause, self.last_good) {
            (_, None) => (None, false),
            (Cause::Commanded, Some((x, _))) => (Some(x), false),
            (Cause::Lost, Some((x, t_ns))) => {
                let dt_ns = now_ns.saturating_sub(t_ns);
                if dt_ns == 0 {
                    (Some(x), true)
                } else if dt_ns <= PREDICT_CATCH_UP_MAX_NS {
                    match crate::model::propagate(&p, &x, held_am2, dt_ns as f64 * 1e-9) {
                        Ok(xp) => (Some(xp), true),
                        Err(_) => (Some(x), false),
                    }
                } else {
                    (Some(x), false)
                }
            }
        };
        let far_target = self.cfg.target == TargetRoot::Far;
        self.safe = SafeHold::enter(
            &d,
            &p,
            last.as_ref(),
            now_ns,
            cause,
            predictable,
            far_target,
        );
        self.safe.x_pred_t_ns = now_ns;
    }

    /// Moves the prediction from its stamp to `now_ns` under the dipole held since (the
    /// last command), by the clock rather than by cycles, so that cycles whose time does
    /// not advance do not run it ahead. On a model error it is kept (Predict ends on time
    /// and the capture does not need it); a gap beyond `PREDICT_CATCH_UP_MAX_NS` is not
    /// bridged.
    fn catch_up_prediction(&mut self, now_ns: u64) {
        let dt_ns = now_ns.saturating_sub(self.safe.x_pred_t_ns);
        if dt_ns == 0 {
            return;
        }
        if dt_ns <= crate::safe::PREDICT_CATCH_UP_MAX_NS {
            let p = self.cfg.params;
            let held_am2 = self.last_mu_am2.to_f64();
            if let Ok(x) =
                crate::model::propagate(&p, &self.safe.x_pred, held_am2, dt_ns as f64 * 1e-9)
            {
                self.safe.x_pred = x;
            }
        }
        self.safe.x_pred_t_ns = now_ns;
    }

    /// Leaving SafeHold for Regulate: after a finished capture the formation rests at the
    /// near root, so the law is re-designed about it first (never Eq. 10 about the far
    /// root from 80 mm away, where the command saturates). Going back out is a commanded
    /// manoeuvre. Nothing to do in the other phases.
    fn leave_capture(&mut self) -> Result<(), ConfigError> {
        if let (crate::safe::Phase::Done, Some(d)) = (self.safe.phase, self.safe_design) {
            self.set_target_rho(d.rho_near_m)?;
        }
        Ok(())
    }

    /// True once a state (good or bad) has been presented to [`Controller::step`].
    pub fn has_seen_state(&self) -> bool {
        self.seen_state
    }

    /// Re-designs the gains about a new reference separation, on board, without allocating.
    /// On error nothing changes.
    pub fn set_target_rho(&mut self, rho_m: f64) -> Result<(), ConfigError> {
        let p = &self.cfg.params;
        let mu = mu_bar_am2(p, rho_m).map_err(|e| ConfigError::Design(DesignError::Model(e)))?;
        let w = self
            .cfg
            .weights
            .unwrap_or(crate::design::paper_weights(self.cfg.target));
        let g = GainSet::design_at(p, rho_m, mu, &w)?;
        g.validate_for(p)?;
        // Where the trim cannot be designed (the near root, where SafeHold's capture ends:
        // it would undamp the libration pair) the law flies Eq. 10 alone.
        self.integral = integral_for(&self.cfg, &g).unwrap_or(None);
        self.trim_am2 = S::from_f64(0.0);
        self.gains = g;
        self.hk.rho_target_m = rho_m;
        let schedule = self.reference.schedule_gains;
        self.reference = crate::manoeuvre::Reference::at_rest(rho_m);
        self.reference.schedule_gains = schedule;
        Ok(())
    }

    /// Commands a new target separation, reached along the equilibrium family at
    /// `rate_m_s` (see [`crate::manoeuvre`]). Checked first; on error nothing changes.
    pub fn command_target(
        &mut self,
        rho_m: f64,
        rate_m_s: f64,
    ) -> Result<(), crate::manoeuvre::TargetError> {
        crate::manoeuvre::check_rate(&self.cfg.params, rate_m_s)?;
        crate::manoeuvre::check_target(&self.cfg.params, rho_m, self.cfg.mu_max_am2)?;
        // The target must also admit a gain (checked now so that a bad target is refused,
        // not discovered halfway).
        let p = self.cfg.params;
        let mu = crate::model::mu_bar_am2(&p, rho_m)
            .map_err(|e| crate::manoeuvre::TargetError::Design(DesignError::Model(e)))?;
        let at_target = GainSet::design_at(&p, rho_m, mu, &self.weights())
            .map_err(crate::manoeuvre::TargetError::Design)?;
        // The trim is designed about the target, where it will act once the reference
        // arrives, and is off where it cannot be (the near root). While it stays on, the
        // trim learned so far is kept, so that the command does not jump.
        self.integral = integral_for(&self.cfg, &at_target).unwrap_or(None);
        if self.integral.is_none() {
            self.trim_am2 = S::from_f64(0.0);
        }
        self.reference.target_rho_m = rho_m;
        self.reference.rate_m_s = rate_m_s;
        self.hk.rho_target_m = rho_m;
        Ok(())
    }

    /// Schedules K along manoeuvres (default) or holds the gain in use (an ablation).
    pub fn set_gain_scheduling(&mut self, on: bool) {
        self.reference.schedule_gains = on;
    }

    /// The manoeuvre reference.
    pub fn reference(&self) -> &crate::manoeuvre::Reference {
        &self.reference
    }

    /// Scheduled designs that failed (the previous K was kept each time).
    pub fn schedule_failures(&self) -> u64 {
        self.schedule_failures
    }

    fn weights(&self) -> LqrWeights {
        self.cfg
            .weights
            .unwrap_or(crate::design::paper_weights(self.cfg.target))
    }

    /// Moves rho_ref one period toward the target: x_bar and the feedforward mu_bar(rho_ref)
    /// follow it every cycle, K whenever it has moved by SCHEDULE_STEP_M (if scheduling).
    fn advance_reference(&mut self) {
        if !self.reference.moving() && !self.reference.needs_design() {
            return;
        }
        let p = self.cfg.params;
        let rho = self.reference.advance(self.cfg.period_ns as f64 * 1e-9);
        // Feedforward from the reference (never the measured rho), damping included.
        let mu = crate::model::holding_dipole_am2(&p, rho, self.reference.speed_m_s).unwrap_or(0.0);
        let u2 = crate::model::omega_rad_s(&p) * rho;
        // While moving, the reference state carries the ramp's own rate as u1 = rho_dot:
        // without it the large u1 gain (K[3] ~ -400 .. -1300) brakes the formation and it
        // lags the reference by millimetres.
        let u1 = self.reference.speed_m_s;
        self.gains.rho_ref_m = rho;
        self.gains.x_bar = [0.0, 0.0, rho, u1, u2, 0.0];
        self.gains.mu_bar_am2 = mu;
        if self.reference.needs_design() {
            // K is designed about the equilibrium at rho_ref (mu_bar, no ramp speed); only
            // when a re-design is due, not every cycle the reference moves.
            let design = crate::model::mu_bar_am2(&p, rho)
                .map_err(DesignError::Model)
                .and_then(|mu_design| gain_point(&p, rho, u2, mu_design, &self.weights()));
            match design {
                Ok(g) => {
                    self.gains.k = g.k;
                    self.reference.designed_at_m = rho;
                }
                Err(_) => self.schedule_failures += 1,
            }
        }
    }

    /// Loads a gain table into the inactive buffer after validating it against this
    /// formation; it flies only after [`Controller::activate_gains`]. On error nothing changes.
    pub fn stage_gains(&mut self, g: GainSet) -> Result<(), ConfigError> {
        g.validate_for(&self.cfg.params)?;
        let mu = g.mu_bar_am2;
        if !(self.cfg.mu_min_am2..=self.cfg.mu_max_am2).contains(&mu) {
            return Err(ConfigError::Field {
                key: "gains.mu_bar_am2",
                why: "the table's feedforward dipole is outside mu_min_am2 ..= mu_max_am2",
            });
        }
        integral_for(&self.cfg, &g)?;
        self.staged = Some(g);
        Ok(())
    }

    /// Activates the staged table at the next cycle boundary; false if none is staged.
    pub fn activate_gains(&mut self) -> bool {
        self.activate_staged = self.staged.is_some();
        self.activate_staged
    }

    /// The staged (loaded, not yet active) table.
    pub fn staged_gains(&self) -> Option<&GainSet> {
        self.staged.as_ref()
    }

    fn swap_in_staged(&mut self) {
        self.activate_staged = false;
        if let Some(g) = self.staged.take() {
            self.staged = Some(self.gains);
            // Designed once already when the table was staged: it cannot fail here, and
            // if it did the design in use would stay.
            if let Ok(i) = integral_for(&self.cfg, &g) {
                self.integral = i;
            }
            self.gains = g;
            let schedule = self.reference.schedule_gains;
            self.reference = crate::manoeuvre::Reference::at_rest(g.rho_ref_m);
            self.reference.schedule_gains = schedule;
            self.hk.rho_target_m = g.rho_ref_m;
        }
    }

    /// Forces a mode by ground command. Regulate needs control enabled; on error nothing
    /// changes.
    pub fn force_mode(&mut self, mode: FswMode) -> Result<(), ConfigError> {
        if mode == FswMode::Regulate && !self.cfg.enabled {
            return Err(ConfigError::Field {
                key: "mode",
                why: "regulate needs control.enabled = true",
            });
        }
        if self.mode == FswMode::SafeHold && mode != FswMode::SafeHold {
            if let Some(until_ns) = self.safe.committed_until_ns() {
                return Err(ConfigError::SafeHoldCommitted {
                    requested: mode,
                    until_ns,
                });
            }
            if mode == FswMode::Regulate {
                self.leave_capture()?;
            }
        }
        self.ground_hold = mode != FswMode::Regulate;
        if mode != self.mode {
            if mode == FswMode::SafeHold {
                self.safe_pending = Some(crate::safe::Cause::Commanded);
            } else {
                self.safe.phase = crate::safe::Phase::Off;
                self.safe_pending = None;
            }
            self.mode = mode;
            self.hk.mode_changes += 1;
            self.hk.set_mode(mode);
            self.good_streak = 0;
            self.trim_am2 = S::from_f64(0.0);
        }
        Ok(())
    }

    /// Why `state` is unusable at `now_ns`, or `None` if it is good.
    pub fn check(&self, s: &PlantState, now_ns: u64) -> Option<RejectReason> {
        let x = s.state_array();
        // A state the plant flags invalid (failed sensors) holds NaN: counted as such.
        if s.flags & PlantState::FLAG_STATE_INVALID != 0 || x.iter().any(|v| !v.is_finite()) {
            return Some(RejectReason::NonFinite);
        }
        if s.param_hash != self.hk.param_hash {
            return Some(RejectReason::ParamMismatch);
        }
        if s.t_ns > now_ns.saturating_add(self.cfg.max_future_ns) {
            return Some(RejectReason::FutureTime);
        }
        if now_ns.saturating_sub(s.t_ns) > self.cfg.max_state_age_ns {
            return Some(RejectReason::PastTime);
        }
        if let Some(last) = self.last_seq {
            if s.seq == last {
                return Some(RejectReason::Duplicate);
            }
            if s.seq < last {
                return Some(RejectReason::OutOfOrder);
            }
            if s.seq - last > self.cfg.max_seq_step {
                return Some(RejectReason::SeqJump);
            }
        }
        let sep = s.rho_m - self.cfg.params.contact_rho_m();
        if sep <= 0.0 {
            return Some(RejectReason::Contact);
        }
        if sep > self.cfg.params.s_max_m {
            return Some(RejectReason::BeyondSMax);
        }
        None
    }

    /// One control cycle. `state` is the newest sample (None: nothing new arrived, a stale
    /// cycle); `now_ns` the time it is judged at (simulated k x period in lockstep).
    pub fn step(&mut self, state: Option<&PlantState>, now_ns: u64) -> DipoleCommand {
        if self.activate_staged {
            self.swap_in_staged();
        }
        self.hk.cycles += 1;
        self.hk.t_ns = now_ns;
        self.seen_state |= state.is_some();
        let verdict = match state {
            None => Err(RejectReason::Stale),
            Some(s) => match self.check(s, now_ns) {
                None => Ok(s),
                Some(r) => Err(r),
            },
        };
        let mut flags = 0;
        let good = match verdict {
            Ok(s) => {
                self.last_seq = Some(s.seq);
                self.hk.consecutive_bad = 0;
                self.good_streak = self.good_streak.saturating_add(1);
                Some(s)
            }
            Err(r) => {
                if let Some(s) = state {
                    // A jump or a restart resynchronises on the new counter, so that one bad
                    // sample costs one cycle, not the rest of the run.
                    if r == RejectReason::SeqJump {
                        self.last_seq = Some(s.seq);
                    }
                }
                self.hk.rejects.increment(r);
                self.hk.consecutive_bad += 1;
                self.good_streak = 0;
                flags |= DipoleCommand::FLAG_STATE_REJECTED;
                None
            }
        };
        if let Some(s) = good {
            self.last_good = Some((s.state_array(), s.t_ns));
        }
        let mut next_mode = self.next_mode(good.is_some());
        if self.mode == FswMode::SafeHold
            && next_mode == FswMode::Regulate
            && self.leave_capture().is_err()
        {
            // The near root's design failed: stay on the passive mu_bar.
            next_mode = FswMode::SafeHold;
        }
        if next_mode != self.mode {
            if next_mode == FswMode::SafeHold {
                self.safe_pending = Some(crate::safe::Cause::Lost);
            } else if self.mode == FswMode::SafeHold {
                // The last capture's rung and times stay for housekeeping.
                self.safe.phase = crate::safe::Phase::Off;
                self.safe_pending = None;
            }
            self.mode = next_mode;
            self.hk.mode_changes += 1;
            // A trim learned before a Standby or a SafeHold belongs to another state of
            // affairs: every Regulate starts from Eq. 10 alone.
            self.trim_am2 = S::from_f64(0.0);
        }
        if self.mode == FswMode::SafeHold {
            if let Some(cause) = self.safe_pending.take() {
                self.begin_safehold(cause, now_ns);
            }
        }
        if self.mode == FswMode::Regulate && good.is_some() {
            self.advance_reference();
        }
        // Standby and SafeHold command the nominal mu_bar, whatever a manoeuvre was doing:
        // the near equilibrium is passively stable with it.
        let mu_bar = S::from_f64(self.cfg.params.mu_bar_am2);
        let p = self.cfg.params;
        if let crate::safe::Phase::Predict { .. } = self.safe.phase {
            self.catch_up_prediction(now_ns);
        }
        let mu = match (self.mode, good) {
            (FswMode::Regulate, Some(s)) => match self.integral {
                None => self.law(&s.state_array()),
                Some(_) => self.law(&s.state_array()) + self.trim_am2,
            },
            (FswMode::Regulate, None) => self.last_mu_am2,
            (FswMode::SafeHold, _) => match &self.safe_design {
                None => mu_bar,
                Some(d) => match self.safe.open_loop_am2(d, &p, now_ns) {
                    Some(m) => S::from_f64(m),
                    None => self.law(&self.safe.x_pred),
                },
            },
            _ => mu_bar,
        };
        let (mu, saturated) = self.clamp(mu);
        if saturated {
            flags |= DipoleCommand::FLAG_SATURATED;
        }
        if let (FswMode::Regulate, Some(s), Some(d), Some(c), false) =
            (self.mode, good, self.integral, self.cfg.integral, saturated)
        {
            // Integrated only while the command is not clamped: a saturated coil cannot
            // deliver more, and winding the trim up there would overshoot after.
            self.integrate(d.k_i_am2_per_m_s, c.limit_am2, s.rho_m);
        }
        self.last_mu_am2 = mu;
        let mu = mu.to_f64();
        self.hk.commands_sent += 1;
        self.hk.set_mode(self.mode);
        let seq = match (state, good) {
            (_, Some(s)) => s.seq,
            (Some(s), None) => s.seq,
            (None, None) => self.last_seq.unwrap_or(0),
        };
        let mut cmd = DipoleCommand {
            seq,
            t_ns: now_ns,
            mu_fp_am2: mu,
            param_hash: self.hk.param_hash,
            mode: 0,
            flags,
        };
        cmd.set_mode(self.mode);
        cmd
    }

    fn next_mode(&self, good: bool) -> FswMode {
        if self.ground_hold {
            return self.mode;
        }
        if !self.cfg.enabled {
            return FswMode::Standby;
        }
        match self.mode {
            FswMode::Standby if good => FswMode::Regulate,
            FswMode::Standby => {
                if self.seen_state
                    && self.hk.consecutive_bad >= u64::from(self.cfg.safehold_after_bad_cycles)
                {
                    FswMode::SafeHold
                } else {
                    FswMode::Standby
                }
            }
            FswMode::Regulate => {
                if self.hk.consecutive_bad >= u64::from(self.cfg.safehold_after_bad_cycles) {
                    FswMode::SafeHold
                } else {
                    FswMode::Regulate
                }
            }
            FswMode::SafeHold => {
                if good
                    && self.good_streak >= self.cfg.regulate_after_good_cycles
                    && self.safe.committed_until_ns().is_none()
                {
                    FswMode::Regulate
                } else {
                    FswMode::SafeHold
                }
            }
        }
    }

    /// Eq. 10, mu_FP = mu_bar - K (x - x_bar), in `S`, from the gain set in use now.
    /// For `S = f64` the operations and their order are those the f64 core always ran.
    #[inline]
    fn law(&self, x: &[f64; 6]) -> S {
        let g = self.law_gains();
        let dx: [S; 6] = match self.error_in {
            ErrorIn::F64 => core::array::from_fn(|i| S::from_f64(x[i] - g.x_bar[i])),
            ErrorIn::S => core::array::from_fn(|i| S::from_f64(x[i]) - S::from_f64(g.x_bar[i])),
        };
        let kx: S = (0..6).map(|i| S::from_f64(g.k[i]) * dx[i]).sum();
        S::from_f64(g.mu_bar_am2) - kx
    }

    /// One period of the integral trim on the error rho - rho_ref, held within its limit.
    fn integrate(&mut self, k_i_am2_per_m_s: f64, limit_am2: f64, rho_m: f64) {
        let e = S::from_f64(rho_m - self.law_gains().x_bar[2]);
        let gain = S::from_f64(k_i_am2_per_m_s * self.cfg.period_ns as f64 * 1e-9);
        let t = self.trim_am2 - gain * e;
        let lim = S::from_f64(limit_am2);
        self.trim_am2 = if !t.is_finite() {
            self.trim_am2
        } else if t > lim {
            lim
        } else if t < -lim {
            -lim
        } else {
            t
        };
    }

    /// Clamps to [mu_min, mu_max] (in `S`); a non-finite value becomes mu_bar. True when
    /// clamped.
    #[inline]
    fn clamp(&self, mu: S) -> (S, bool) {
        if !mu.is_finite() {
            return (S::from_f64(self.law_gains().mu_bar_am2), true);
        }
        let (lo, hi) = (
            S::from_f64(self.cfg.mu_min_am2),
            S::from_f64(self.cfg.mu_max_am2),
        );
        if mu < lo {
            (lo, true)
        } else if mu > hi {
            (hi, true)
        } else {
            (mu, false)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::prelude::rust_2021::*;

    fn cfg() -> ControllerConfig {
        ControllerConfig::paper(FormationParams::default(), TargetRoot::Far)
    }

    fn state(x: [f64; 6], k: u64) -> PlantState {
        let mut s = PlantState {
            seq: k,
            t_ns: k * 100_000_000,
            param_hash: cfg().params.hash(),
            ..PlantState::default()
        };
        s.set_state_array(x);
        s
    }

    #[test]
    fn f32_law_tracks_the_f64_law_for_small_offsets() {
        let mut c64 = Controller::new(&cfg()).unwrap();
        let mut c32 = c64.clone().into_law::<f32>();
        assert_eq!((c64.law_scalar(), c32.law_scalar()), ("f64", "f32"));
        let mut x = c64.x_bar();
        for i in 0..50u64 {
            x[2] = c64.x_bar()[2] + 1e-6 * i as f64;
            x[3] = -1e-7 * i as f64;
            let m64 = c64.step(Some(&state(x, i)), i * 100_000_000).mu_fp_am2;
            let m32 = c32.step(Some(&state(x, i)), i * 100_000_000).mu_fp_am2;
            // f32 rounding of mu_bar (~1.5e-8 relative) dominates.
            assert!((m64 - m32).abs() < 1e-7, "{m64} vs {m32}");
            assert_eq!(
                m32,
                f64::from(m32 as f32),
                "the f32 law's command is an f32"
            );
        }
    }

    #[test]
    fn f32_clamp_and_checks() {
        let mut c = Controller::new(&cfg()).unwrap().into_law::<f32>();
        let mu_bar32 = f64::from(c.gains().mu_bar_am2 as f32);
        let mut x = c.x_bar();
        let cmd = c.step(Some(&state(x, 0)), 0);
        assert_eq!(cmd.mode(), Ok(FswMode::Regulate));
        assert_eq!(cmd.mu_fp_am2, mu_bar32);
        // A huge but finite f64 error overflows f32: the clamp falls back to mu_bar.
        x[3] = 1e300;
        let cmd = c.step(Some(&state(x, 1)), 100_000_000);
        assert_eq!(cmd.mu_fp_am2, mu_bar32);
        assert_ne!(cmd.flags & DipoleCommand::FLAG_SATURATED, 0);
        // 1 cm in: the law asks for less than nothing, clamped to mu_min; in contact:
        // rejected, the last command held.
        x = c.x_bar();
        x[2] -= 0.01;
        let cmd = c.step(Some(&state(x, 2)), 200_000_000);
        assert_eq!(cmd.mu_fp_am2, 0.0);
        assert_ne!(cmd.flags & DipoleCommand::FLAG_SATURATED, 0);
        x[2] = 0.01;
        let cmd = c.step(Some(&state(x, 3)), 300_000_000);
        assert_eq!(cmd.mu_fp_am2, 0.0);
        assert_eq!(c.housekeeping().rejects.get(RejectReason::Contact), 1);
        x[2] = f64::NAN;
        c.step(Some(&state(x, 4)), 400_000_000);
        assert_eq!(c.housekeeping().rejects.get(RejectReason::NonFinite), 1);
    }

    type Trio = (Controller, Controller<f32>, Controller<f32>);

    /// One cycle of all three at 0.1 mm off their (shared) x_bar: the three commands.
    fn cycle(c: &mut Trio, k: &mut u64) -> (f64, f64, f64) {
        let mut x = c.0.gains().x_bar;
        x[2] += 1e-4;
        let s = state(x, *k);
        let t = *k * 100_000_000;
        *k += 1;
        (
            c.0.step(Some(&s), t).mu_fp_am2,
            c.1.step(Some(&s), t).mu_fp_am2,
            c.2.step(Some(&s), t).mu_fp_am2,
        )
    }

    fn check(what: &str, c: &mut Trio, k: &mut u64) {
        let (a, b, f) = cycle(c, k);
        assert!((a - b).abs() < 1e-6, "{what}: f64 {a} vs f32 {b}");
        assert!(
            (a - f).abs() > 1e-3,
            "{what}: a frozen law should differ ({a} vs {f})"
        );
    }

    /// Every way the gain set changes reaches the f32 law at the next cycle: the f32 and
    /// f64 laws agree to f32 rounding after each, and a frozen f32 law does not.
    #[test]
    fn redesigns_gain_swaps_and_targets_reach_the_f32_law_at_the_next_cycle() {
        let p = FormationParams::default();
        let near = GainSet::design(&p, TargetRoot::Near, Some(&LqrWeights::PAPER_NEAR)).unwrap();
        let c64 = Controller::new(&cfg()).unwrap();
        let c32 = c64.clone().into_law::<f32>();
        let mut frozen = c32.clone();
        frozen.freeze_law_for_test();
        let mut c: Trio = (c64, c32, frozen);
        let mut k = 0u64;
        let (a, b, f) = cycle(&mut c, &mut k);
        assert!((a - b).abs() < 1e-6 && (a - f).abs() < 1e-6);
        // 1. A new target by on-board re-design.
        c.0.set_target_rho(0.69).unwrap();
        c.1.set_target_rho(0.69).unwrap();
        c.2.set_target_rho(0.69).unwrap();
        check("set_target_rho", &mut c, &mut k);
        // 2. A staged table activated (flies from the next cycle boundary).
        c.0.stage_gains(near).unwrap();
        c.1.stage_gains(near).unwrap();
        c.2.stage_gains(near).unwrap();
        assert!(c.0.activate_gains() && c.1.activate_gains() && c.2.activate_gains());
        check("activate-gains", &mut c, &mut k);
        // 3. A commanded manoeuvre: x_bar and mu_bar move every cycle, K is re-designed.
        c.0.command_target(0.63, 1e-5).unwrap();
        c.1.command_target(0.63, 1e-5).unwrap();
        c.2.command_target(0.63, 1e-5).unwrap();
        for _ in 0..2000 {
            let (a, b, _) = cycle(&mut c, &mut k);
            assert!((a - b).abs() < 1e-5, "manoeuvre: f64 {a} vs f32 {b}");
        }
        assert_ne!(
            c.0.reference().designed_at_m,
            near.rho_ref_m,
            "K was re-designed"
        );
        assert_eq!(c.1.gains(), c.0.gains(), "one gain set, the same in both");
        check("set-target manoeuvre", &mut c, &mut k);
    }
}
