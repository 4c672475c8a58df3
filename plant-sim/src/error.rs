//! The one error type of the plant library.
//!
//! This module owns [`PlantError`]: every fallible function of the truth model,
//! the integrators, the coil and the sensor returns it. Each variant carries the
//! offending value (and the allowed range where there is one) so that the
//! message names what was wrong; nothing in the library panics on bad input.

use core::fmt;
use interfaces::ParamError;

/// What went wrong in the plant library, with the value that was refused.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum PlantError {
    /// A state component is NaN or infinite.
    NonFiniteState {
        /// Which model the state belongs to ("truth" or "inertial").
        model: &'static str,
        /// Index of the component in the state vector.
        index: usize,
        /// The value found.
        value: f64,
    },
    /// The dipole handed to the model or commanded to the coil is NaN or infinite.
    NonFiniteDipole {
        /// The dipole given, in A m^2.
        value_am2: f64,
    },
    /// The spheres touch or overlap: surface separation s = rho - delta1 - delta2 <= 0.
    Contact {
        /// Centre separation rho, in metres.
        rho_m: f64,
        /// rho at contact, delta1 + delta2, in metres.
        contact_rho_m: f64,
    },
    /// The surface separation lies beyond the force model's range `s_max_m`.
    OutOfModelRange {
        /// Surface separation s, in metres.
        s_m: f64,
        /// Largest allowed s, in metres.
        s_max_m: f64,
    },
    /// theta2 is at (or numerically next to) +-pi/2, where Eqs. 4-7 are singular (1/cos theta2).
    Theta2Singular {
        /// theta2, in radians.
        theta2_rad: f64,
    },
    /// The adaptive integrator needed a step smaller than time resolution allows.
    StepSizeUnderflow {
        /// Time reached, in seconds.
        t_s: f64,
        /// The step size that was refused, in seconds.
        h_s: f64,
    },
    /// The adaptive integrator took more steps than its limit in one interval.
    TooManySteps {
        /// Time reached, in seconds.
        t_s: f64,
        /// The step limit.
        max_steps: u32,
    },
    /// An integration interval with t1 < t0 or non-finite ends.
    BadInterval {
        /// Start, in seconds.
        t0_s: f64,
        /// End, in seconds.
        t1_s: f64,
    },
    /// A configuration value refused by the scenario's range table
    /// ([`interfaces::ranges`]): names the key, the value and the allowed range.
    Config(ParamError),
    /// A time stamp went backwards (coil or plant clock).
    TimeWentBackwards {
        /// The previous time, in nanoseconds.
        last_ns: u64,
        /// The time given, in nanoseconds.
        given_ns: u64,
    },
}

impl fmt::Display for PlantError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            PlantError::NonFiniteState {
                model,
                index,
                value,
            } => write!(f, "{model} state x[{index}] = {value} is not finite"),
            PlantError::NonFiniteDipole { value_am2 } => {
                write!(f, "dipole mu_fp = {value_am2} A m^2 is not finite")
            }
            PlantError::Contact {
                rho_m,
                contact_rho_m,
            } => write!(
                f,
                "spacecraft in contact: rho = {rho_m} m <= delta1 + delta2 = {contact_rho_m} m (surface separation s <= 0)"
            ),
            PlantError::OutOfModelRange { s_m, s_max_m } => write!(
                f,
                "surface separation s = {s_m} m is beyond the force model range s_max_m = {s_max_m} m"
            ),
            PlantError::Theta2Singular { theta2_rad } => write!(
                f,
                "theta2 = {theta2_rad} rad is at the +-pi/2 singularity of Eqs. 4-7"
            ),
            PlantError::StepSizeUnderflow { t_s, h_s } => write!(
                f,
                "integrator step size underflow at t = {t_s} s (h = {h_s:e} s)"
            ),
            PlantError::TooManySteps { t_s, max_steps } => write!(
                f,
                "integrator exceeded {max_steps} steps in one interval at t = {t_s} s"
            ),
            PlantError::BadInterval { t0_s, t1_s } => write!(
                f,
                "bad integration interval [{t0_s}, {t1_s}] s (need finite t0 <= t1)"
            ),
            PlantError::Config(e) => write!(f, "{e}"),
            PlantError::TimeWentBackwards { last_ns, given_ns } => write!(
                f,
                "time went backwards: {given_ns} ns after {last_ns} ns"
            ),
        }
    }
}

impl std::error::Error for PlantError {}

impl From<ParamError> for PlantError {
    fn from(e: ParamError) -> Self {
        PlantError::Config(e)
    }
}
