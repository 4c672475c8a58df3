//! The navigation filter's configuration, its error and its per-cycle record
//! (`estimate.csv`'s row): plain data, no filter. [`crate::nav`] (the filter) and
//! [`crate::frame`] (the board frame codec, which carries them to and from the board)
//! both use them; neither imports the other.

use crate::model::ModelError;
use core::fmt;
use interfaces::{FormationParams, ParamError};

/// Default innovation gate on the NIS (3 degrees of freedom): P(chi2_3 > 25) = 1.5e-5.
pub const DEFAULT_GATE_NIS: f64 = 25.0;

/// Default initial standard deviation of each generalized speed, in m/s: ten times the
/// largest speed the formation has at rest (u2 = Omega rho = 7.6e-4 m/s at the far root)
/// is more than any start can have, so the first measurements, not the prior, decide.
pub const DEFAULT_INITIAL_SPEED_SD_M_S: f64 = 1e-3;

/// Default number of consecutive rejected measurements after which the filter restarts.
pub const DEFAULT_RESTART_AFTER_REJECTIONS: u32 = 10;

/// Allowed ranges of the filter's configuration. The four scenario keys are the range
/// table's own ([`interfaces::ranges::nav`]: one table, the same refusal at start and in
/// the core); the two below are the core's, set by the runner rather than a file.
pub mod ranges {
    pub use interfaces::ranges::nav::{ACCEL_NOISE_M_S2, ANGLE_NOISE_RAD, GATE_NIS, RHO_NOISE_M};
    use interfaces::ranges::Range;
    /// The initial one-sigma of each speed, in m/s.
    pub const INITIAL_SPEED_SD_M_S: Range = Range::closed("nav.initial_speed_sd_m_s", 1e-9, 1.0);
    /// The control period the filter predicts over, in s.
    pub const PERIOD_S: Range = Range::closed("nav.period_s", 1e-4, 1000.0);
}

/// The filter's configuration: the formation it models, the period and its noise model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NavConfig {
    /// The formation the filter's model uses (the nominal `[formation]`).
    pub params: FormationParams,
    /// Control period the filter predicts over, in seconds.
    pub period_s: f64,
    /// Standard deviation of the bearing noise on theta1 and theta2, in rad.
    pub angle_noise_rad: f64,
    /// Standard deviation of the range noise on rho, in m.
    pub rho_noise_m: f64,
    /// Standard deviation of the relative acceleration along each of b1, b2, b3, held over
    /// each period, in m/s^2.
    pub accel_noise_m_s2: f64,
    /// NIS above which a measurement is rejected.
    pub gate_nis: f64,
    /// Initial standard deviation of u1, u2 and u3, in m/s.
    pub initial_speed_sd_m_s: f64,
    /// Consecutive rejections after which the filter restarts from the next measurement
    /// (0: never).
    pub restart_after_rejections: u32,
}

impl NavConfig {
    /// A configuration with the default gate, initial spread and restart count.
    pub fn new(
        params: FormationParams,
        period_s: f64,
        angle_noise_rad: f64,
        rho_noise_m: f64,
        accel_noise_m_s2: f64,
    ) -> Self {
        Self {
            params,
            period_s,
            angle_noise_rad,
            rho_noise_m,
            accel_noise_m_s2,
            gate_nis: DEFAULT_GATE_NIS,
            initial_speed_sd_m_s: DEFAULT_INITIAL_SPEED_SD_M_S,
            restart_after_rejections: DEFAULT_RESTART_AFTER_REJECTIONS,
        }
    }

    /// Checks every field against [`ranges`]; the error names the key, value and range.
    pub fn validate(&self) -> Result<(), NavError> {
        self.params.validate()?;
        ranges::PERIOD_S.check(self.period_s)?;
        ranges::ANGLE_NOISE_RAD.check(self.angle_noise_rad)?;
        ranges::RHO_NOISE_M.check(self.rho_noise_m)?;
        ranges::ACCEL_NOISE_M_S2.check(self.accel_noise_m_s2)?;
        ranges::GATE_NIS.check(self.gate_nis)?;
        ranges::INITIAL_SPEED_SD_M_S.check(self.initial_speed_sd_m_s)?;
        Ok(())
    }
}

/// What went wrong in the filter.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum NavError {
    /// A configuration value is out of range (the error names key, value and range).
    Config(ParamError),
    /// The model could not be evaluated at the estimate (the filter has restarted).
    Model(ModelError),
    /// The covariance or the estimate stopped being finite (the filter has restarted).
    NotFinite,
}

impl fmt::Display for NavError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            NavError::Config(e) => write!(f, "{e}"),
            NavError::Model(e) => write!(
                f,
                "navigation prediction failed ({e}); the filter restarts from the next measurement"
            ),
            NavError::NotFinite => write!(
                f,
                "the navigation estimate or covariance is not finite; the filter restarts from the next measurement"
            ),
        }
    }
}

impl core::error::Error for NavError {}

impl From<ParamError> for NavError {
    fn from(e: ParamError) -> Self {
        NavError::Config(e)
    }
}

/// One cycle of the filter as the controller used it: a row of `estimate.csv`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NavRecord {
    /// Time the cycle was judged at, in ns.
    pub t_ns: u64,
    /// Sequence number of the sample of this cycle (or the last one seen).
    pub seq: u64,
    /// The estimate the command of this cycle used, `[theta1, theta2, rho, u1, u2, u3]`.
    pub x: [f64; 6],
    /// One-sigma of rho, in m.
    pub rho_sd_m: f64,
    /// One-sigma of u1, in m/s.
    pub u1_sd_m_s: f64,
    /// NIS of this cycle's update (`None`: no update this cycle).
    pub nis: Option<f64>,
    /// Measurements rejected so far (gate or non-finite).
    pub rejected: u64,
    /// The filter had started (false: no estimate yet; the row is not written).
    pub valid: bool,
}
