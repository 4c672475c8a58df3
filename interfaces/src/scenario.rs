//! Scenario files: the one TOML document that every Fluxpin binary reads.
//!
//! This module owns the scenario contract (section and key names, defaults, and
//! one `validate` per section that checks it against the range table in
//! [`ranges`](crate::ranges)) and turns a bad file into one line that names the file,
//! the key, the value and the allowed range. Every key has a default; unknown
//! keys are refused, so a typo never silently falls back to a default.
//!
//! ```
//! use interfaces::scenario::Scenario;
//! let s = Scenario::from_toml_str("[run]\nduration_s = 100\n", "inline.toml")?;
//! assert_eq!(s.run.duration_s, 100.0);
//! assert_eq!(s.formation.d0_m, 0.02);
//! # Ok::<(), interfaces::scenario::ScenarioError>(())
//! ```

use crate::params::{FormationParams, ParamError};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::Path;
use std::string::{String, ToString};
use std::vec::Vec;

/// Which exact equilibrium root of Fig. 4 the run is about (the one type the scenario,
/// the design and the tools share; defined with the parameters, which need no std).
pub use crate::params::Target;

/// How the two processes share time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RunMode {
    /// Plant and FSW take turns on simulated time: deterministic, faster than real time.
    Lockstep,
    /// Both run on the wall clock.
    Realtime,
}

/// `[run] realtime_policy`: the scheduling class both processes ask for in
/// `mode = "realtime"` (lockstep never changes it: a spinning FIFO pair could
/// lock a 2-core machine). See `runtime::rt`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RealtimePolicy {
    /// SCHED_FIFO when the kernel permits it, else SCHED_OTHER with a one-line warning.
    #[default]
    Auto,
    /// SCHED_FIFO or refuse to start.
    Fifo,
    /// SCHED_OTHER (memory locking, timer slack and pinning still apply).
    Other,
}

impl RealtimePolicy {
    /// The scenario value: `auto`, `fifo` or `other`.
    pub const fn as_str(self) -> &'static str {
        match self {
            RealtimePolicy::Auto => "auto",
            RealtimePolicy::Fifo => "fifo",
            RealtimePolicy::Other => "other",
        }
    }
}

/// `[sensor] mode`: what the plant's sensors send the fsw.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SensorMode {
    /// The whole state theta1, theta2, rho, u1, u2, u3, each with its noise (today's default).
    #[default]
    State,
    /// Bearing (theta1, theta2) and range (rho) only, plus the coil's measured dipole; the
    /// speeds are sent absent (NaN, with `PlantState::FLAG_SPEEDS_ABSENT`).
    Relative,
}

impl SensorMode {
    /// The name used in scenario files: "state" or "relative".
    pub fn as_str(self) -> &'static str {
        match self {
            SensorMode::State => "state",
            SensorMode::Relative => "relative",
        }
    }
}

/// `[nav] filter`: how the fsw gets the state Eq. 10 acts on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum NavFilterKind {
    /// Eq. 10 acts on the received state as it is (today's path).
    #[default]
    None,
    /// Eq. 10 acts on the estimate of the navigation filter (`fsw_core::nav`), which uses only
    /// theta1, theta2 and rho of each sample.
    Kalman,
}

/// The electromagnet model the plant applies commands through.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CoilModel {
    /// The applied dipole equals the commanded one exactly (the paper's assumption).
    Ideal,
    /// Voltage-driven R-L coil with current and voltage limits.
    Rl,
}

/// The scalar the flight software's per-cycle law (Eq. 10, clamp) runs in. The gain
/// design is f64 either way.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LawScalar {
    /// Double precision (the default; bit-identical to every earlier run).
    #[default]
    F64,
    /// Single precision, as a Cortex-M4F's FPU computes it.
    F32,
}

impl LawScalar {
    /// The name used in scenario files: "f64" or "f32".
    pub fn as_str(self) -> &'static str {
        match self {
            LawScalar::F64 => "f64",
            LawScalar::F32 => "f32",
        }
    }
}

/// `[truth] model`: which truth the plant flies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TruthModel {
    /// The paper's Eqs. 4-7 with Eq. 1, the design model itself (the default; today's bytes).
    #[default]
    Paper,
    /// Two rigid bodies in 3-D with attitude, Kordyuk's frozen-image force and torque,
    /// and the `[environment]` perturbations.
    FrozenImage,
}

impl TruthModel {
    /// The name used in scenario files: "paper" or "frozen-image".
    pub fn as_str(self) -> &'static str {
        match self {
            TruthModel::Paper => "paper",
            TruthModel::FrozenImage => "frozen-image",
        }
    }

    fn is_paper(&self) -> bool {
        *self == TruthModel::Paper
    }
}

/// `[truth] frozen_dipole` (frozen-image): the dipole the superconductor was field-cooled with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FrozenDipoleKind {
    /// The paper's reading: the frozen image has the present dipole's strength (the default).
    #[default]
    Commanded,
    /// Kordyuk's: the frozen image is the magnet at cooling, `truth.mu_fc_am2`
    /// (default the formation's mu_bar).
    Fixed,
}

impl FrozenDipoleKind {
    /// The name used in scenario files.
    pub fn as_str(self) -> &'static str {
        match self {
            FrozenDipoleKind::Commanded => "commanded",
            FrozenDipoleKind::Fixed => "fixed",
        }
    }
}

/// `[truth] attitude` (frozen-image): whether the attitudes move.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AttitudeKind {
    /// Both attitudes integrated (the default).
    #[default]
    Free,
    /// Both body frames held on the b frame (the paper's assumption).
    Locked,
}

impl AttitudeKind {
    /// The name used in scenario files.
    pub fn as_str(self) -> &'static str {
        match self {
            AttitudeKind::Free => "free",
            AttitudeKind::Locked => "locked",
        }
    }
}

/// `[control]`: the flight software's law and limits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ControlConfig {
    /// false: the paper's uncontrolled case, the FSW commands mu_bar every cycle.
    pub enabled: bool,
    /// Which equilibrium to hold.
    pub target: Target,
    /// Control rate, in hertz.
    pub rate_hz: f64,
    /// Diagonal of the LQR state weight Q, order [theta1, theta2, rho, u1, u2, u3];
    /// absent: the weights that reproduce the paper at the chosen target.
    pub q_diag: Option<[f64; 6]>,
    /// LQR input weight R (> 0).
    pub r: f64,
    /// Smallest dipole the FSW may command, in A m^2 (>= 0).
    pub mu_min_am2: f64,
    /// Largest dipole the FSW may command, in A m^2.
    pub mu_max_am2: f64,
    /// Consecutive cycles without a good state before SafeHold.
    pub safehold_after_bad_cycles: u32,
    /// Optional gain file written by `fsw-design --gains`, relative to the scenario file.
    pub gain_file: Option<String>,
    /// The scalar of the per-cycle law: "f64" (default) or "f32".
    pub law_scalar: LawScalar,
    /// SafeHold entered without a good state first flies Eq. 10 on the prediction of the
    /// last good state for this long before it captures the formation, in seconds.
    pub safehold_predict_s: f64,
    /// Integral trim on rho added to Eq. 10 (absent: none, the paper's law): the time
    /// constant its integrator pole has on the design model, in seconds. It removes the
    /// steady offset a truth other than the design model leaves (a field-cooled dipole
    /// other than mu_bar, a dispersed d0).
    pub integral_time_s: Option<f64>,
    /// Largest |trim| the integral may add, in A m^2 (absent: half of mu_bar_am2); needs
    /// `integral_time_s`.
    pub integral_limit_am2: Option<f64>,
}

impl Default for ControlConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            target: Target::Far,
            rate_hz: 10.0,
            q_diag: None,
            r: 1.0,
            mu_min_am2: 0.0,
            mu_max_am2: 10.0,
            safehold_after_bad_cycles: 5,
            gain_file: None,
            law_scalar: LawScalar::F64,
            safehold_predict_s: 30.0,
            integral_time_s: None,
            integral_limit_am2: None,
        }
    }
}

/// `[initial]`: offsets of the initial state from the target equilibrium
/// x_bar = [0, 0, rho0, 0, Omega rho0, 0].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InitialOffsets {
    /// Offset of theta1, in radians.
    pub d_theta1_rad: f64,
    /// Offset of theta2, in radians.
    pub d_theta2_rad: f64,
    /// Offset of rho, in metres.
    pub d_rho_m: f64,
    /// Offset of u1 (along b1), in m/s.
    pub d_u1_m_s: f64,
    /// Offset of u2 (along b2), in m/s.
    pub d_u2_m_s: f64,
    /// Offset of u3 (along b3), in m/s.
    pub d_u3_m_s: f64,
    /// Craft 1's attitude offset from the b frame, a rotation vector on the b axes, in
    /// rad (frozen-image); absent: none.
    pub d_att1_rad: Option<[f64; 3]>,
    /// Craft 2's attitude offset from the b frame, in rad (frozen-image); absent: none.
    pub d_att2_rad: Option<[f64; 3]>,
    /// Craft 1's body rates added to Omega w, on its body axes, in rad/s (frozen-image).
    pub d_omega1_rad_s: Option<[f64; 3]>,
    /// Craft 2's body rates added to Omega w, in rad/s (frozen-image).
    pub d_omega2_rad_s: Option<[f64; 3]>,
}

impl InitialOffsets {
    /// The offsets as a state vector in the order [theta1, theta2, rho, u1, u2, u3].
    pub fn as_array(&self) -> [f64; 6] {
        [
            self.d_theta1_rad,
            self.d_theta2_rad,
            self.d_rho_m,
            self.d_u1_m_s,
            self.d_u2_m_s,
            self.d_u3_m_s,
        ]
    }
}

pub use crate::params::COIL_CURRENT_MAX_A_DEFAULT;

/// `[coil]`: the electromagnet and its driver.
///
/// Defaults describe a 200-turn air-core loop of 0.126 m radius (area 0.05 m^2)
/// wound with 0.5 mm^2 copper: R = rho_cu * length / section = 5.4 ohm, and
/// L from the thin-loop formula mu0 N^2 a (ln(8a/b) - 2) = 16.5 mH, so L/R = 3 ms.
/// 2 A through 200 turns of 0.05 m^2 gives 20 A m^2, twice the default command limit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CoilConfig {
    /// Which model the plant applies commands through.
    pub model: CoilModel,
    /// Number of turns.
    pub turns: f64,
    /// Loop area, in m^2.
    pub area_m2: f64,
    /// Inductance, in henries.
    pub inductance_h: f64,
    /// Resistance, in ohms.
    pub resistance_ohm: f64,
    /// Largest coil current the driver allows, in amperes.
    pub current_max_a: f64,
    /// Largest driver output voltage, in volts.
    pub voltage_max_v: f64,
    /// Standard deviation of additive current noise, in amperes (0 = off).
    pub current_noise_a: f64,
    /// Driver current quantization step, in amperes (0 = off).
    pub current_quantum_a: f64,
    /// No fresh command within this time and the driver ramps to its safe dipole, in seconds.
    pub watchdog_timeout_s: f64,
    /// Rate at which the watchdog ramps the commanded dipole to the safe value, in A m^2/s.
    pub watchdog_ramp_am2_s: f64,
    /// The safe dipole, in A m^2; absent: the formation's mu_bar.
    pub safe_dipole_am2: Option<f64>,
}

impl Default for CoilConfig {
    fn default() -> Self {
        Self {
            model: CoilModel::Ideal,
            turns: 200.0,
            area_m2: 0.05,
            inductance_h: 0.0165,
            resistance_ohm: 5.4,
            current_max_a: COIL_CURRENT_MAX_A_DEFAULT,
            voltage_max_v: 24.0,
            current_noise_a: 0.0,
            current_quantum_a: 0.0,
            watchdog_timeout_s: 1.0,
            watchdog_ramp_am2_s: 1.0,
            safe_dipole_am2: None,
        }
    }
}

/// `[sensor]`: what the FSW reads. Noise is off unless set, and then seeded.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SensorConfig {
    /// What the sensors send: the whole state, or bearing and range only.
    pub mode: SensorMode,
    /// Standard deviation of the angle noise on theta1, theta2, in radians.
    pub angle_noise_rad: f64,
    /// Standard deviation of the range noise on rho, in metres.
    pub rho_noise_m: f64,
    /// Standard deviation of the velocity noise on u1..u3, in m/s.
    pub velocity_noise_m_s: f64,
    /// Standard deviation of the measured coil dipole noise, in A m^2.
    pub dipole_noise_am2: f64,
    /// Fault injection: from this plant time on every state the plant sends is flagged
    /// invalid while the physics goes on, in seconds; absent: never.
    pub fail_after_s: Option<f64>,
}

/// `[plant]`: the truth integrator.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlantConfig {
    /// Relative tolerance of the adaptive Runge-Kutta integrator.
    pub rtol: f64,
    /// Absolute tolerance of the adaptive Runge-Kutta integrator (state units).
    pub atol: f64,
    /// Sensor publication rate in real-time mode, in hertz.
    pub sensor_rate_hz: f64,
}

impl Default for PlantConfig {
    fn default() -> Self {
        Self {
            rtol: 1e-12,
            atol: 1e-15,
            sensor_rate_hz: 100.0,
        }
    }
}

/// `[run]`: how long and on which clock.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RunConfig {
    /// Simulated (lockstep) or wall-clock (real time) duration, in seconds.
    pub duration_s: f64,
    /// Lockstep or real time.
    pub mode: RunMode,
    /// A lockstep peer silent for this long on the wall clock is declared dead, in seconds.
    pub lockstep_timeout_s: f64,
    /// Master seed for every noise source of the run.
    pub seed: u64,
    /// Scheduling of both loops in `mode = "realtime"`: `auto` (default), `fifo` or
    /// `other`; unused in lockstep.
    pub realtime_policy: RealtimePolicy,
}

impl Default for RunConfig {
    fn default() -> Self {
        Self {
            duration_s: 3000.0,
            mode: RunMode::Lockstep,
            lockstep_timeout_s: 5.0,
            seed: 1,
            realtime_policy: RealtimePolicy::Auto,
        }
    }
}

/// `[ground]`: the CCSDS ground link. `tm.ccsds` is always written in the run directory;
/// UDP telemetry and telecommands only where an address is given.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GroundConfig {
    /// Telemetry datagrams go to this `ip:port` (e.g. "127.0.0.1:10015"); absent: none.
    /// A text that is not an address is refused when the file is read, naming the key.
    pub tm_udp: Option<std::net::SocketAddr>,
    /// Telecommands are read on this `ip:port` (e.g. "127.0.0.1:10025"); absent: none.
    pub tc_udp: Option<std::net::SocketAddr>,
    /// One `fsw_state` packet every N control cycles.
    pub tm_every_n_cycles: u32,
    /// Send UDP telemetry in lockstep too (paced by `tm_udp_max_hz`, the rest decimated;
    /// tm.ccsds keeps every packet either way).
    pub tm_udp_lockstep: bool,
    /// Telemetry datagrams per second of wall time at most, in Hz: a faster stream is
    /// decimated rather than overflowing the receiver's socket buffer.
    pub tm_udp_max_hz: f64,
    /// The source addresses telecommands are taken from (e.g. `["127.0.0.1"]`, the
    /// default); a datagram from any other is dropped unread, counted (`hk_tc_foreign`)
    /// and reported as a `tc_foreign` event. A text that is not an IP address is refused
    /// when the file is read, naming the key; an empty list is refused too.
    pub tc_from: Vec<std::net::IpAddr>,
}

impl Default for GroundConfig {
    fn default() -> Self {
        Self {
            tm_udp: None,
            tc_udp: None,
            tm_every_n_cycles: 1,
            tm_udp_lockstep: false,
            tm_udp_max_hz: 500.0,
            tc_from: vec![std::net::IpAddr::V4(std::net::Ipv4Addr::LOCALHOST)],
        }
    }
}

/// `[board]`: the microcontroller `sil run --fsw-target qemu` flies the core on.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BoardSection {
    /// The MCU's clock, in Hz: the board judges each step (its guest instructions at one
    /// a cycle, a lower bound of a real part's time) against the control period at this
    /// clock, and reports an overrun when it does not fit. Default 168 MHz (an STM32F405).
    pub mcu_clock_hz: f64,
}

impl Default for BoardSection {
    fn default() -> Self {
        Self {
            mcu_clock_hz: 168e6,
        }
    }
}

impl BoardSection {
    fn is_default(&self) -> bool {
        *self == Self::default()
    }

    /// Checks `[board]` against [`ranges::board`](crate::ranges::board).
    pub fn validate(&self) -> Result<(), ParamError> {
        crate::ranges::board::MCU_CLOCK_HZ.check(self.mcu_clock_hz)
    }
}

impl GroundConfig {
    /// Checks `[ground]` against [`ranges::ground`](crate::ranges::ground).
    pub fn validate(&self) -> Result<(), ParamError> {
        use crate::ranges::ground as r;
        r::TM_EVERY_N_CYCLES.check_int(u64::from(self.tm_every_n_cycles))?;
        r::TM_UDP_MAX_HZ.check(self.tm_udp_max_hz)?;
        if self.tc_from.is_empty() {
            return Err(ParamError::Choice {
                key: "ground.tc_from",
                value: "[]",
                allowed: "one or more IP addresses, e.g. [\"127.0.0.1\"] (the default)",
                why: "an empty list would drop every telecommand",
            });
        }
        Ok(())
    }
}

/// `[truth]`: the formation as the plant simulates it, where it differs from the
/// nominal `[formation]` the FSW designs for (Monte Carlo dispersions). Every key is
/// optional and defaults to the `[formation]` value; the plant still announces the
/// nominal parameter hash, since that is the set the pair agreed to fly.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TruthOverrides {
    /// Truth mass of spacecraft 1, in kilograms.
    pub m1_kg: Option<f64>,
    /// Truth mass of spacecraft 2, in kilograms.
    pub m2_kg: Option<f64>,
    /// Truth radius of spacecraft 1, in metres.
    pub delta1_m: Option<f64>,
    /// Truth radius of spacecraft 2, in metres.
    pub delta2_m: Option<f64>,
    /// Truth field-cooled separation, in metres.
    pub d0_m: Option<f64>,
    /// Truth damping coefficient, in N s/m.
    pub damping_n_s_m: Option<f64>,
    /// Truth orbit altitude, in metres.
    pub altitude_m: Option<f64>,
    /// Standard deviation of a random relative acceleration along each of b1, b2, b3,
    /// drawn once per control period and held over it, added to u1_dot..u3_dot of
    /// Eqs. 5-7, in m/s^2 (0: none). Truth only: the fsw reads it only as the default of
    /// `[nav] accel_noise_m_s2`.
    pub accel_noise_m_s2: f64,
    /// Which truth the plant flies: "paper" (default) or "frozen-image".
    #[serde(skip_serializing_if = "TruthModel::is_paper")]
    pub model: TruthModel,
    /// Frozen-image: the field-cooled dipole, "commanded" (default) or "fixed".
    pub frozen_dipole: Option<FrozenDipoleKind>,
    /// Frozen-image with `frozen_dipole = "fixed"`: the field-cooled moment, in A m^2;
    /// absent: the formation's mu_bar.
    pub mu_fc_am2: Option<f64>,
    /// Frozen-image: "free" (default) or "locked" attitudes.
    pub attitude: Option<AttitudeKind>,
    /// Frozen-image: craft 1's principal moments on its body axes, in kg m^2; absent: a
    /// uniform solid sphere, 2/5 m1 delta1^2.
    pub inertia1_kg_m2: Option<[f64; 3]>,
    /// Frozen-image: craft 2's principal moments, in kg m^2; absent: 2/5 m2 delta2^2.
    pub inertia2_kg_m2: Option<[f64; 3]>,
    /// Frozen-image: damping on the relative angular velocity, in N m s/rad; absent: 0.
    pub damping_rot_n_m_s_rad: Option<f64>,
}

impl TruthOverrides {
    /// `nominal` with every given override applied.
    pub fn apply(&self, nominal: &FormationParams) -> FormationParams {
        FormationParams {
            m1_kg: self.m1_kg.unwrap_or(nominal.m1_kg),
            m2_kg: self.m2_kg.unwrap_or(nominal.m2_kg),
            delta1_m: self.delta1_m.unwrap_or(nominal.delta1_m),
            delta2_m: self.delta2_m.unwrap_or(nominal.delta2_m),
            d0_m: self.d0_m.unwrap_or(nominal.d0_m),
            damping_n_s_m: self.damping_n_s_m.unwrap_or(nominal.damping_n_s_m),
            altitude_m: self.altitude_m.unwrap_or(nominal.altitude_m),
            ..*nominal
        }
    }
}

/// `[environment]` (frozen-image truth only): the orbit's own perturbations, each off by
/// default. Every key is optional so that a key given to a truth that cannot model it
/// is refused by name, never ignored; the defaults are the frozen-image truth's.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EnvironmentSection {
    /// Inclination of the orbit to the Earth's spin axis (the inertial z axis), in
    /// degrees; absent: 51.6.
    pub inclination_deg: Option<f64>,
    /// J2 (EGM96) of the central body; absent: false.
    pub j2: Option<bool>,
    /// Drag of an exponential atmosphere turning with the Earth; absent: false.
    pub drag: Option<bool>,
    /// Atmospheric density at `ref_altitude_m`, in kg/m^3 (no default: drag needs it).
    pub density_kg_m3: Option<f64>,
    /// Reference altitude of the density, in m; absent: the formation's altitude.
    pub ref_altitude_m: Option<f64>,
    /// Density scale height, in m; absent: 70 000.
    pub scale_height_m: Option<f64>,
    /// Drag coefficient of craft 1; absent: 2.2.
    pub cd1: Option<f64>,
    /// Drag coefficient of craft 2; absent: 2.2.
    pub cd2: Option<f64>,
    /// Drag area of craft 1, in m^2; absent: pi delta1^2.
    pub area1_m2: Option<f64>,
    /// Drag area of craft 2, in m^2; absent: pi delta2^2.
    pub area2_m2: Option<f64>,
    /// Eccentricity of the centre of mass's initial orbit (it starts at perigee, perigee
    /// altitude the formation's); absent: 0.
    pub eccentricity: Option<f64>,
    /// The internal flux-pinning force and torque; false: the orbit alone. Absent: true.
    pub flux_pinning: Option<bool>,
    /// The central body's gravity; false: free space. Absent: true.
    pub central_gravity: Option<bool>,
}

impl EnvironmentSection {
    fn is_default(&self) -> bool {
        *self == Self::default()
    }

    /// The keys given in the file, by name, with whether each counts as "given"
    /// (every key of the section is the frozen-image truth's).
    fn given(&self) -> [(&'static str, bool); 13] {
        [
            (
                "environment.inclination_deg",
                self.inclination_deg.is_some(),
            ),
            ("environment.j2", self.j2.is_some()),
            ("environment.drag", self.drag.is_some()),
            ("environment.density_kg_m3", self.density_kg_m3.is_some()),
            ("environment.ref_altitude_m", self.ref_altitude_m.is_some()),
            ("environment.scale_height_m", self.scale_height_m.is_some()),
            ("environment.cd1", self.cd1.is_some()),
            ("environment.cd2", self.cd2.is_some()),
            ("environment.area1_m2", self.area1_m2.is_some()),
            ("environment.area2_m2", self.area2_m2.is_some()),
            ("environment.eccentricity", self.eccentricity.is_some()),
            ("environment.flux_pinning", self.flux_pinning.is_some()),
            (
                "environment.central_gravity",
                self.central_gravity.is_some(),
            ),
        ]
    }

    /// Checks every given `[environment]` number against
    /// [`ranges::environment`](crate::ranges::environment), then the rules between its keys:
    /// J2 needs the central body, drag needs a density, and a drag setting without
    /// `drag = true` would do nothing, so it is refused.
    pub fn validate(&self) -> Result<(), ParamError> {
        use crate::ranges::environment as r;
        for (range, v) in [
            (r::INCLINATION_DEG, self.inclination_deg),
            (r::ECCENTRICITY, self.eccentricity),
            (r::DENSITY_KG_M3, self.density_kg_m3),
            (r::REF_ALTITUDE_M, self.ref_altitude_m),
            (r::SCALE_HEIGHT_M, self.scale_height_m),
            (r::CD1, self.cd1),
            (r::CD2, self.cd2),
            (r::AREA1_M2, self.area1_m2),
            (r::AREA2_M2, self.area2_m2),
        ] {
            if let Some(v) = v {
                range.check(v)?;
            }
        }
        if self.j2 == Some(true) && self.central_gravity == Some(false) {
            return Err(ParamError::Choice {
                key: "environment.j2",
                value: "true",
                allowed: "false with environment.central_gravity = false",
                why: "J2 is a term of the central body's field",
            });
        }
        let drag = self.drag == Some(true);
        if drag && self.density_kg_m3.is_none() {
            return Err(ParamError::Choice {
                key: "environment.density_kg_m3",
                value: "absent",
                allowed: "a density in kg/m^3 with environment.drag = true",
                why: "drag has no default atmosphere",
            });
        }
        if !drag {
            let drag_keys = [
                ("environment.density_kg_m3", self.density_kg_m3),
                ("environment.ref_altitude_m", self.ref_altitude_m),
                ("environment.scale_height_m", self.scale_height_m),
                ("environment.cd1", self.cd1),
                ("environment.cd2", self.cd2),
                ("environment.area1_m2", self.area1_m2),
                ("environment.area2_m2", self.area2_m2),
            ];
            if let Some((key, _)) = drag_keys.into_iter().find(|(_, v)| v.is_some()) {
                return Err(ParamError::Choice {
                    key,
                    value: "given",
                    allowed: "only with environment.drag = true",
                    why: "without drag the key would do nothing",
                });
            }
        }
        Ok(())
    }
}

/// `[nav]`: the fsw's navigation filter and its noise model.
///
/// The noise keys default to the scenario's own `[sensor]` and `[truth]` values (a filter
/// that knows its sensors); set them apart to study a mistuned filter.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NavSection {
    /// `"none"` (default) or `"kalman"`.
    pub filter: NavFilterKind,
    /// The filter's acceleration noise, in m/s^2; absent: `truth.accel_noise_m_s2`.
    pub accel_noise_m_s2: Option<f64>,
    /// The filter's range noise, in m; absent: `sensor.rho_noise_m`.
    pub rho_noise_m: Option<f64>,
    /// The filter's bearing noise, in rad; absent: `sensor.angle_noise_rad`.
    pub angle_noise_rad: Option<f64>,
    /// Innovation gate on the NIS (3 degrees of freedom); absent: 25.
    pub gate_nis: Option<f64>,
}

impl NavSection {
    /// The filter's (angle rad, rho m, accel m/s^2) noise model: its own keys, else the
    /// scenario's `[sensor]` and `[truth]` values.
    pub fn noise(&self, sensor: &SensorConfig, truth: &TruthOverrides) -> (f64, f64, f64) {
        (
            self.angle_noise_rad.unwrap_or(sensor.angle_noise_rad),
            self.rho_noise_m.unwrap_or(sensor.rho_noise_m),
            self.accel_noise_m_s2.unwrap_or(truth.accel_noise_m_s2),
        )
    }
}

/// A whole scenario file.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Scenario {
    /// `[formation]`: Table 1 by default.
    pub formation: FormationParams,
    /// `[control]`.
    pub control: ControlConfig,
    /// `[truth]`: plant-only overrides of `[formation]`, and which truth flies.
    pub truth: TruthOverrides,
    /// `[environment]`: the orbit's own perturbations (frozen-image truth only).
    #[serde(skip_serializing_if = "EnvironmentSection::is_default")]
    pub environment: EnvironmentSection,
    /// `[initial]`.
    pub initial: InitialOffsets,
    /// `[coil]`.
    pub coil: CoilConfig,
    /// `[sensor]`.
    pub sensor: SensorConfig,
    /// `[nav]`.
    pub nav: NavSection,
    /// `[plant]`.
    pub plant: PlantConfig,
    /// `[run]`.
    pub run: RunConfig,
    /// `[ground]`.
    pub ground: GroundConfig,
    /// `[board]`: the MCU of `--fsw-target qemu` (the host fsw ignores it).
    #[serde(skip_serializing_if = "BoardSection::is_default")]
    pub board: BoardSection,
    /// `[[events]]`: ground commands at times of the run, in file order.
    pub events: Vec<TimedEvent>,
}

/// The command of one `[[events]]` entry, as written in the file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EventCommand {
    /// `ping`: acknowledged, changes nothing.
    Ping,
    /// `set-target`: fly to `rho_m` at `rate_m_s`.
    SetTarget,
    /// `set-mode`: change to `mode`.
    SetMode,
    /// `activate-gains`: switch to the gain table loaded at start.
    ActivateGains,
    /// `schedule-list`: answer with the on-board schedule (the `schedule` packet).
    ScheduleList,
}

/// The mode a `set-mode` entry asks for (the names of
/// [`FswMode::as_str`](crate::FswMode::as_str)).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EventMode {
    /// `standby`.
    Standby,
    /// `regulate`.
    Regulate,
    /// `safehold`.
    Safehold,
}

impl EventMode {
    /// The fsw mode of this name.
    pub fn fsw_mode(self) -> crate::FswMode {
        match self {
            EventMode::Standby => crate::FswMode::Standby,
            EventMode::Regulate => crate::FswMode::Regulate,
            EventMode::Safehold => crate::FswMode::SafeHold,
        }
    }
}

/// One `[[events]]` entry: a ground command the fsw executes at the first cycle at or
/// after `t_s`. Its numbers are in [`ranges::events`](crate::ranges::events); keys a
/// command does not use are accepted and ignored, as they always were.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimedEvent {
    /// When, in s of run time (required).
    pub t_s: f64,
    /// What (required).
    pub command: EventCommand,
    /// The `set-target` separation, in m (required by `set-target`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rho_m: Option<f64>,
    /// The `set-target` reference rate, in m/s (absent or 0: the default rate).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rate_m_s: Option<f64>,
    /// The `set-mode` mode (required by `set-mode`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mode: Option<EventMode>,
    /// A time tag, in s of fsw time: delivered at `t_s` into the on-board schedule and
    /// executed at this time (absent: executed at `t_s`). Not before `t_s`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub exec_time_s: Option<f64>,
}

impl TimedEvent {
    /// Checks one entry against [`ranges::events`](crate::ranges::events) and the keys
    /// its command needs.
    pub fn validate(&self) -> Result<(), ParamError> {
        use crate::ranges::events as r;
        r::T_S.check(self.t_s)?;
        if let Some(v) = self.rho_m {
            r::RHO_M.check(v)?;
        }
        if let Some(v) = self.rate_m_s {
            r::RATE_M_S.check(v)?;
        }
        if let Some(v) = self.exec_time_s {
            r::EXEC_TIME_S.check(v)?;
            if v < self.t_s {
                return Err(ParamError::Relation {
                    key: "events.exec_time_s",
                    value: v,
                    op: ">=",
                    other_key: "events.t_s",
                    other_value: self.t_s,
                    why: "a command cannot be scheduled for before it is delivered",
                });
            }
        }
        match self.command {
            EventCommand::SetTarget if self.rho_m.is_none() => Err(ParamError::Required {
                key: "events.rho_m",
                why: "with command = \"set-target\"",
            }),
            EventCommand::SetMode if self.mode.is_none() => Err(ParamError::Required {
                key: "events.mode",
                why: "with command = \"set-mode\" (standby, regulate or safehold)",
            }),
            _ => Ok(()),
        }
    }
}

/// Checks every `[[events]]` entry; the refusal carries the entry's index in the file.
pub fn validate_events(events: &[TimedEvent]) -> Result<(), EventError> {
    for (index, e) in events.iter().enumerate() {
        e.validate().map_err(|error| EventError { index, error })?;
    }
    Ok(())
}

/// A refused `[[events]]` entry: its index in the file (from 0) and what was wrong.
/// Displays as `events[I].key = value is out of range: ...`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EventError {
    /// The entry's index in the file, from 0.
    pub index: usize,
    /// What was wrong, with the key as `events.KEY`.
    pub error: ParamError,
}

impl fmt::Display for EventError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let text = self.error.to_string();
        let rest = text.strip_prefix("events").unwrap_or(&text);
        write!(f, "events[{}]{rest}", self.index)
    }
}

impl std::error::Error for EventError {}

/// What was wrong with a scenario file.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum ScenarioErrorKind {
    /// The file could not be read (the I/O error's text).
    Read(String),
    /// The text is not a valid scenario: TOML syntax, a mistyped value, an
    /// unknown key or section; one line naming the line, the section and the key.
    Parse(String),
    /// A value outside its range in [`ranges`](crate::ranges), or breaking a rule
    /// between keys: names the key, the value and the allowed range.
    Invalid(ParamError),
    /// An `[[events]]` entry refused by its range or its command's rule.
    Event(EventError),
}

impl fmt::Display for ScenarioErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ScenarioErrorKind::Read(e) => write!(f, "cannot read the file: {e}"),
            ScenarioErrorKind::Parse(m) => f.write_str(m),
            ScenarioErrorKind::Invalid(e) => write!(f, "{e}"),
            ScenarioErrorKind::Event(e) => write!(f, "{e}"),
        }
    }
}

/// A scenario that could not be read, parsed or validated; displays as one line
/// `FILE: what was wrong`.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioError {
    /// The file the scenario came from.
    pub file: String,
    /// What was wrong.
    pub kind: ScenarioErrorKind,
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.file, self.kind)
    }
}

impl std::error::Error for ScenarioError {}

impl ControlConfig {
    /// Checks `[control]` against [`ranges::control`](crate::ranges::control).
    pub fn validate(&self) -> Result<(), ParamError> {
        use crate::ranges::control as r;
        r::RATE_HZ.check(self.rate_hz)?;
        r::R.check(self.r)?;
        if let Some(q) = self.q_diag {
            const KEYS: [&str; 6] = [
                "control.q_diag[0]",
                "control.q_diag[1]",
                "control.q_diag[2]",
                "control.q_diag[3]",
                "control.q_diag[4]",
                "control.q_diag[5]",
            ];
            for (k, v) in KEYS.into_iter().zip(q) {
                r::Q_DIAG.renamed(k).check(v)?;
            }
        }
        r::MU_MIN_AM2.check(self.mu_min_am2)?;
        r::MU_MAX_AM2.check(self.mu_max_am2)?;
        r::SAFEHOLD_AFTER_BAD_CYCLES.check_int(u64::from(self.safehold_after_bad_cycles))?;
        r::SAFEHOLD_PREDICT_S.check(self.safehold_predict_s)?;
        if let Some(t) = self.integral_time_s {
            r::INTEGRAL_TIME_S.check(t)?;
        }
        if let Some(l) = self.integral_limit_am2 {
            r::INTEGRAL_LIMIT_AM2.check(l)?;
            if self.integral_time_s.is_none() {
                return Err(ParamError::Required {
                    key: "control.integral_time_s",
                    why: "with control.integral_limit_am2 (the limit of the integral trim)",
                });
            }
        }
        Ok(())
    }

    /// The rule between the command limits and the nominal dipole: SafeHold commands
    /// `mu_bar_am2`, so it must be commandable (`mu_min <= mu_bar < mu_max`).
    pub fn validate_limits(&self, mu_bar_am2: f64) -> Result<(), ParamError> {
        let why = "SafeHold commands mu_bar";
        if self.mu_min_am2 > mu_bar_am2 {
            return Err(ParamError::Relation {
                key: "control.mu_min_am2",
                value: self.mu_min_am2,
                op: "<=",
                other_key: "formation.mu_bar_am2",
                other_value: mu_bar_am2,
                why,
            });
        }
        if self.mu_max_am2 <= mu_bar_am2 {
            return Err(ParamError::Relation {
                key: "control.mu_max_am2",
                value: self.mu_max_am2,
                op: ">",
                other_key: "formation.mu_bar_am2",
                other_value: mu_bar_am2,
                why,
            });
        }
        Ok(())
    }
}

impl TruthOverrides {
    /// Checks every given override against [`ranges::truth`](crate::ranges::truth).
    pub fn validate(&self) -> Result<(), ParamError> {
        use crate::ranges::truth as r;
        for (range, v) in [
            (r::M1_KG, self.m1_kg),
            (r::M2_KG, self.m2_kg),
            (r::DELTA1_M, self.delta1_m),
            (r::DELTA2_M, self.delta2_m),
            (r::D0_M, self.d0_m),
            (r::DAMPING_N_S_M, self.damping_n_s_m),
            (r::ALTITUDE_M, self.altitude_m),
        ] {
            if let Some(v) = v {
                range.check(v)?;
            }
        }
        r::ACCEL_NOISE_M_S2.check(self.accel_noise_m_s2)?;
        for (range, v) in [
            (r::MU_FC_AM2, self.mu_fc_am2),
            (r::DAMPING_ROT_N_M_S_RAD, self.damping_rot_n_m_s_rad),
        ] {
            if let Some(v) = v {
                range.check(v)?;
            }
        }
        for (range, v) in [
            (r::INERTIA1_KG_M2, self.inertia1_kg_m2),
            (r::INERTIA2_KG_M2, self.inertia2_kg_m2),
        ] {
            let Some(i) = v else { continue };
            for c in i {
                range.check(c)?;
            }
            // A rigid body's principal moments meet the triangle inequality (each at
            // most the sum of the other two): otherwise no mass distribution has them.
            for k in 0..3 {
                let others = i[(k + 1) % 3] + i[(k + 2) % 3];
                if i[k] > others {
                    return Err(ParamError::Relation {
                        key: range.key,
                        value: i[k],
                        op: "<=",
                        other_key: "the sum of the other two principal moments",
                        other_value: others,
                        why: "a rigid body's principal moments meet the triangle inequality",
                    });
                }
            }
        }
        Ok(())
    }

    /// The frozen-image-only keys, by name, with whether each is given.
    fn frozen_image_given(&self) -> [(&'static str, bool); 6] {
        [
            ("truth.frozen_dipole", self.frozen_dipole.is_some()),
            ("truth.mu_fc_am2", self.mu_fc_am2.is_some()),
            ("truth.attitude", self.attitude.is_some()),
            ("truth.inertia1_kg_m2", self.inertia1_kg_m2.is_some()),
            ("truth.inertia2_kg_m2", self.inertia2_kg_m2.is_some()),
            (
                "truth.damping_rot_n_m_s_rad",
                self.damping_rot_n_m_s_rad.is_some(),
            ),
        ]
    }
}

impl InitialOffsets {
    /// Checks `[initial]` against [`ranges::initial`](crate::ranges::initial).
    pub fn validate(&self) -> Result<(), ParamError> {
        use crate::ranges::initial as r;
        let ranges = [
            r::D_THETA1_RAD,
            r::D_THETA2_RAD,
            r::D_RHO_M,
            r::D_U1_M_S,
            r::D_U2_M_S,
            r::D_U3_M_S,
        ];
        for (range, v) in ranges.into_iter().zip(self.as_array()) {
            range.check(v)?;
        }
        for (range, v) in [
            (r::D_ATT1_RAD, self.d_att1_rad),
            (r::D_ATT2_RAD, self.d_att2_rad),
            (r::D_OMEGA1_RAD_S, self.d_omega1_rad_s),
            (r::D_OMEGA2_RAD_S, self.d_omega2_rad_s),
        ] {
            for c in v.into_iter().flatten() {
                range.check(c)?;
            }
        }
        Ok(())
    }

    /// The frozen-image-only keys, by name, with whether each is given.
    fn frozen_image_given(&self) -> [(&'static str, bool); 4] {
        [
            ("initial.d_att1_rad", self.d_att1_rad.is_some()),
            ("initial.d_att2_rad", self.d_att2_rad.is_some()),
            ("initial.d_omega1_rad_s", self.d_omega1_rad_s.is_some()),
            ("initial.d_omega2_rad_s", self.d_omega2_rad_s.is_some()),
        ]
    }
}

impl CoilConfig {
    /// Checks `[coil]` against [`ranges::coil`](crate::ranges::coil).
    pub fn validate(&self) -> Result<(), ParamError> {
        use crate::ranges::coil as r;
        r::TURNS.check(self.turns)?;
        r::AREA_M2.check(self.area_m2)?;
        r::INDUCTANCE_H.check(self.inductance_h)?;
        r::RESISTANCE_OHM.check(self.resistance_ohm)?;
        r::CURRENT_MAX_A.check(self.current_max_a)?;
        r::VOLTAGE_MAX_V.check(self.voltage_max_v)?;
        r::CURRENT_NOISE_A.check(self.current_noise_a)?;
        r::CURRENT_QUANTUM_A.check(self.current_quantum_a)?;
        r::WATCHDOG_TIMEOUT_S.check(self.watchdog_timeout_s)?;
        r::WATCHDOG_RAMP_AM2_S.check(self.watchdog_ramp_am2_s)?;
        if let Some(v) = self.safe_dipole_am2 {
            r::SAFE_DIPOLE_AM2.check(v)?;
        }
        Ok(())
    }
}

impl SensorConfig {
    /// Checks `[sensor]` against [`ranges::sensor`](crate::ranges::sensor).
    pub fn validate(&self) -> Result<(), ParamError> {
        use crate::ranges::sensor as r;
        r::ANGLE_NOISE_RAD.check(self.angle_noise_rad)?;
        r::RHO_NOISE_M.check(self.rho_noise_m)?;
        r::VELOCITY_NOISE_M_S.check(self.velocity_noise_m_s)?;
        r::DIPOLE_NOISE_AM2.check(self.dipole_noise_am2)?;
        if let Some(v) = self.fail_after_s {
            r::FAIL_AFTER_S.check(v)?;
        }
        Ok(())
    }
}

impl PlantConfig {
    /// Checks `[plant]` against [`ranges::plant`](crate::ranges::plant).
    pub fn validate(&self) -> Result<(), ParamError> {
        use crate::ranges::plant as r;
        r::RTOL.check(self.rtol)?;
        r::ATOL.check(self.atol)?;
        r::SENSOR_RATE_HZ.check(self.sensor_rate_hz)?;
        Ok(())
    }
}

impl RunConfig {
    /// Checks `[run]` against [`ranges::run`](crate::ranges::run).
    pub fn validate(&self) -> Result<(), ParamError> {
        use crate::ranges::run as r;
        r::DURATION_S.check(self.duration_s)?;
        r::LOCKSTEP_TIMEOUT_S.check(self.lockstep_timeout_s)?;
        Ok(())
    }
}

impl Scenario {
    /// Reads, parses and validates a scenario file.
    pub fn from_file(path: &Path) -> Result<Self, ScenarioError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ScenarioError {
            file: file.clone(),
            kind: ScenarioErrorKind::Read(e.to_string()),
        })?;
        Self::from_toml_str(&text, &file)
    }

    /// Parses and validates scenario text; `file` names it in errors.
    pub fn from_toml_str(text: &str, file: &str) -> Result<Self, ScenarioError> {
        let s: Scenario = toml::from_str(text).map_err(|e| ScenarioError {
            file: file.to_string(),
            kind: ScenarioErrorKind::Parse(describe_toml_error(text, &e)),
        })?;
        let refused = |kind| ScenarioError {
            file: file.to_string(),
            kind,
        };
        s.validate_sections()
            .map_err(|e| refused(ScenarioErrorKind::Invalid(e)))?;
        validate_events(&s.events).map_err(|e| refused(ScenarioErrorKind::Event(e)))?;
        Ok(s)
    }

    /// The formation the plant simulates: `[formation]` with `[truth]` applied.
    pub fn truth_params(&self) -> FormationParams {
        self.truth.apply(&self.formation)
    }

    /// Checks every section (each section's `validate`, in file order), the rules
    /// between sections and every `[[events]]` entry; the first refusal names the key,
    /// value and range ([`Scenario::from_toml_str`] also names an entry's index).
    pub fn validate(&self) -> Result<(), ParamError> {
        self.validate_sections()?;
        validate_events(&self.events).map_err(|e| e.error)
    }

    /// [`Scenario::validate`] without the `[[events]]`.
    fn validate_sections(&self) -> Result<(), ParamError> {
        self.formation.validate()?;
        self.truth.validate()?;
        self.control.validate()?;
        self.control.validate_limits(self.formation.mu_bar_am2)?;
        self.initial.validate()?;
        self.coil.validate()?;
        self.sensor.validate()?;
        self.nav.validate()?;
        self.validate_nav_rules()?;
        self.plant.validate()?;
        // In real time the fsw declares the plant lost after 3 control periods without a
        // new state; a plant publishing slower than the control rate would trip that.
        if self.run.mode == RunMode::Realtime && self.plant.sensor_rate_hz < self.control.rate_hz {
            return Err(ParamError::Relation {
                key: "plant.sensor_rate_hz",
                value: self.plant.sensor_rate_hz,
                op: ">=",
                other_key: "control.rate_hz",
                other_value: self.control.rate_hz,
                why: "in real time the fsw reads a fresh state every cycle",
            });
        }
        self.run.validate()?;
        if let Some(v) = self.sensor.fail_after_s {
            // A fault after the end would never fire: a key that silently does nothing.
            if v > self.run.duration_s {
                return Err(ParamError::Relation {
                    key: "sensor.fail_after_s",
                    value: v,
                    op: "<=",
                    other_key: "run.duration_s",
                    other_value: self.run.duration_s,
                    why: "the fault must start within the run",
                });
            }
        }
        self.ground.validate()?;
        self.board.validate()?;
        self.environment.validate()?;
        self.validate_truth_rules()?;
        Ok(())
    }

    /// Every key that only the frozen-image truth models (`[truth]`'s, `[initial]`'s
    /// attitude offsets and all of `[environment]`), by name, with whether it is given.
    pub fn frozen_image_keys_given(&self) -> impl Iterator<Item = (&'static str, bool)> {
        self.truth
            .frozen_image_given()
            .into_iter()
            .chain(self.initial.frozen_image_given())
            .chain(self.environment.given())
    }

    /// The rules of `[truth] model`:
    /// - "paper" refuses every frozen-image-only key by name (the paper's model cannot
    ///   represent it, and a key is never silently ignored);
    /// - "frozen-image" refuses `mu_fc_am2` without `frozen_dipole = "fixed"`, attitude
    ///   offsets, rates, inertias and rotational damping with `attitude = "locked"` (a
    ///   locked body is the b frame itself and feels no torque), and the held random
    ///   acceleration, which this truth does not fly.
    fn validate_truth_rules(&self) -> Result<(), ParamError> {
        let t = &self.truth;
        match t.model {
            TruthModel::Paper => {
                if let Some((key, _)) = self.frozen_image_keys_given().find(|(_, g)| *g) {
                    return Err(ParamError::Choice {
                        key,
                        value: "given",
                        allowed: "absent with truth.model = \"paper\"",
                        why: "only truth.model = \"frozen-image\" models it",
                    });
                }
            }
            TruthModel::FrozenImage => {
                if t.mu_fc_am2.is_some() && t.frozen_dipole != Some(FrozenDipoleKind::Fixed) {
                    return Err(ParamError::Choice {
                        key: "truth.mu_fc_am2",
                        value: "given",
                        allowed: "only with truth.frozen_dipole = \"fixed\"",
                        why: "a commanded frozen image has the present dipole's strength",
                    });
                }
                if t.attitude == Some(AttitudeKind::Locked) {
                    let moving = [
                        ("truth.inertia1_kg_m2", t.inertia1_kg_m2.is_some()),
                        ("truth.inertia2_kg_m2", t.inertia2_kg_m2.is_some()),
                        (
                            "truth.damping_rot_n_m_s_rad",
                            t.damping_rot_n_m_s_rad.is_some(),
                        ),
                    ]
                    .into_iter()
                    .chain(self.initial.frozen_image_given());
                    if let Some((key, _)) = moving.into_iter().find(|(_, g)| *g) {
                        return Err(ParamError::Choice {
                            key,
                            value: "given",
                            allowed: "absent with truth.attitude = \"locked\"",
                            why: "a locked attitude is the b frame itself and feels no torque",
                        });
                    }
                }
                if t.accel_noise_m_s2 != 0.0 {
                    return Err(ParamError::OutOfRange {
                        key: "truth.accel_noise_m_s2 (with truth.model = \"frozen-image\", which does not fly it)",
                        value: t.accel_noise_m_s2,
                        min: 0.0,
                        max: 0.0,
                    });
                }
            }
        }
        Ok(())
    }
}

impl NavSection {
    /// Checks every given `[nav]` key against [`ranges::nav`](crate::ranges::nav)
    /// (a given key is checked whatever the filter; a default only when it flies, in
    /// [`Scenario::validate`]).
    pub fn validate(&self) -> Result<(), ParamError> {
        use crate::ranges::nav as r;
        for (range, v) in [
            (r::ANGLE_NOISE_RAD, self.angle_noise_rad),
            (r::RHO_NOISE_M, self.rho_noise_m),
            (r::ACCEL_NOISE_M_S2, self.accel_noise_m_s2),
            (r::GATE_NIS, self.gate_nis),
        ] {
            if let Some(v) = v {
                range.check(v)?;
            }
        }
        Ok(())
    }
}

impl Scenario {
    /// The rules of `[sensor] mode`, `[nav]` and the noise defaults between sections.
    ///
    /// - `mode = "relative"` needs `filter = "kalman"`: no speed reaches the fsw.
    /// - `mode = "relative"` with a velocity noise: that noise would never be drawn,
    ///   a key that silently does nothing, so it is refused.
    /// - `filter = "kalman"` with a noise key absent takes the `[sensor]`/`[truth]` value,
    ///   which must then lie in the filter's range (> 0): the refusal names both keys.
    /// - `filter = "kalman"` with `mode = "state"` is allowed: the filter then uses only
    ///   theta1, theta2 and rho of each full-state sample (the same truth flown once on
    ///   the measured speeds and once on the estimate).
    fn validate_nav_rules(&self) -> Result<(), ParamError> {
        use crate::ranges::nav as r;
        let sn = &self.sensor;
        let nav = &self.nav;
        if sn.mode == SensorMode::Relative && nav.filter == NavFilterKind::None {
            return Err(ParamError::Choice {
                key: "sensor.mode",
                value: sn.mode.as_str(),
                allowed: "\"state\" while nav.filter = \"none\" (or set nav.filter = \"kalman\")",
                why: "no speed reaches the fsw, so Eq. 10 would have nothing to act on",
            });
        }
        if sn.mode == SensorMode::Relative && sn.velocity_noise_m_s != 0.0 {
            return Err(ParamError::OutOfRange {
                key:
                    "sensor.velocity_noise_m_s (with sensor.mode = \"relative\", no speed is sent)",
                value: sn.velocity_noise_m_s,
                min: 0.0,
                max: 0.0,
            });
        }
        if nav.filter == NavFilterKind::Kalman {
            let defaults = [
                (
                    nav.angle_noise_rad,
                    sn.angle_noise_rad,
                    r::ANGLE_NOISE_RAD
                        .renamed("nav.angle_noise_rad (absent: sensor.angle_noise_rad)"),
                ),
                (
                    nav.rho_noise_m,
                    sn.rho_noise_m,
                    r::RHO_NOISE_M.renamed("nav.rho_noise_m (absent: sensor.rho_noise_m)"),
                ),
                (
                    nav.accel_noise_m_s2,
                    self.truth.accel_noise_m_s2,
                    r::ACCEL_NOISE_M_S2
                        .renamed("nav.accel_noise_m_s2 (absent: truth.accel_noise_m_s2)"),
                ),
            ];
            for (given, default, range) in defaults {
                if given.is_none() {
                    range.check(default)?;
                }
            }
        }
        Ok(())
    }
}

/// Turns a TOML/serde error into one line: `line N: [section] key: problem` (also used
/// for other TOML files of the project, e.g. gain files).
pub fn describe_toml_error(text: &str, e: &toml::de::Error) -> String {
    let msg = e.message().trim().replace('\n', " ");
    let Some(span) = e.span() else {
        return msg;
    };
    let start = span.start.min(text.len());
    let line_no = text[..start].matches('\n').count() + 1;
    let line_start = text[..start].rfind('\n').map_or(0, |i| i + 1);
    let line_end = text[start..].find('\n').map_or(text.len(), |i| start + i);
    let line = text[line_start..line_end].trim();
    let section = text[..line_start]
        .lines()
        .rev()
        .map(str::trim)
        .find(|l| l.starts_with('['))
        .unwrap_or("(top level)");
    format!("line {line_no}: in {section}, `{line}`: {msg}")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `[ground] tc_from`: the default is loopback; a list of addresses is taken; a text
    /// that is not an address and an empty list are refused naming the key.
    #[test]
    fn tc_from_takes_addresses_and_refuses_the_rest_by_name() {
        let d = Scenario::from_toml_str("", "x").unwrap();
        assert_eq!(
            d.ground.tc_from,
            vec!["127.0.0.1".parse::<std::net::IpAddr>().unwrap()]
        );
        let s =
            Scenario::from_toml_str("[ground]\ntc_from = [\"10.0.0.7\", \"::1\"]\n", "x").unwrap();
        assert_eq!(s.ground.tc_from.len(), 2);
        let e = Scenario::from_toml_str("[ground]\ntc_from = [\"ground-station\"]\n", "x")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("tc_from") && e.contains("invalid IP address"),
            "{e}"
        );
        let e = Scenario::from_toml_str("[ground]\ntc_from = []\n", "x")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("ground.tc_from") && e.contains("empty list"),
            "{e}"
        );
    }

    #[test]
    fn the_integral_trim_keys_are_ranged_and_the_limit_needs_the_time() {
        let s = Scenario::from_toml_str("[control]\nintegral_time_s = 200.0\n", "x").unwrap();
        assert_eq!(
            (s.control.integral_time_s, s.control.integral_limit_am2),
            (Some(200.0), None)
        );
        let e = Scenario::from_toml_str("[control]\nintegral_limit_am2 = 0.1\n", "x")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("control.integral_time_s is required")
                && e.contains("control.integral_limit_am2"),
            "{e}"
        );
        let e = Scenario::from_toml_str("[control]\nintegral_time_s = 0.5\n", "x")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("control.integral_time_s") && e.contains("0.5"),
            "{e}"
        );
    }

    /// A paper scenario serializes as it did before the frozen-image keys existed: no
    /// `model`, no `[environment]`, no frozen-image key (campaign files are made so).
    #[test]
    fn a_paper_scenario_serializes_without_the_frozen_image_keys() {
        let text = toml::to_string(&Scenario::default()).unwrap();
        for k in [
            "model = \"paper\"",
            "[environment]",
            "frozen_dipole",
            "d_att1_rad",
            "inertia1",
        ] {
            assert!(!text.contains(k), "{k} in {text}");
        }
        let back = Scenario::from_toml_str(&text, "x").unwrap();
        assert_eq!(back, Scenario::default());
    }

    /// Every frozen-image-only key is refused by the paper model by its name, and taken
    /// by the frozen-image one.
    #[test]
    fn the_paper_model_refuses_each_frozen_image_key_by_name() {
        let keys = [
            ("truth", "frozen_dipole = \"fixed\""),
            ("truth", "attitude = \"free\""),
            ("truth", "inertia1_kg_m2 = [3.0, 3.0, 3.0]"),
            ("truth", "inertia2_kg_m2 = [3.0, 3.0, 3.0]"),
            ("truth", "damping_rot_n_m_s_rad = 0.1"),
            ("initial", "d_att1_rad = [0.0, 0.01, 0.0]"),
            ("initial", "d_att2_rad = [0.0, 0.01, 0.0]"),
            ("initial", "d_omega1_rad_s = [0.0, 0.0, 1e-4]"),
            ("initial", "d_omega2_rad_s = [0.0, 0.0, 1e-4]"),
            ("environment", "inclination_deg = 97.0"),
            ("environment", "j2 = true"),
            ("environment", "eccentricity = 0.001"),
            ("environment", "flux_pinning = false"),
            ("environment", "central_gravity = true"),
        ];
        for (section, line) in keys {
            let name = line.split(' ').next().unwrap();
            let text = format!("[{section}]\n{line}\n");
            let e = Scenario::from_toml_str(&text, "x").unwrap_err().to_string();
            assert!(
                e.contains(&format!("{section}.{name}")) && e.contains("paper"),
                "{e}"
            );
            assert_eq!(e.lines().count(), 1);
            let fi = if section == "truth" {
                format!("[truth]\nmodel = \"frozen-image\"\n{line}\n")
            } else {
                format!("[truth]\nmodel = \"frozen-image\"\n[{section}]\n{line}\n")
            };
            Scenario::from_toml_str(&fi, "x").unwrap_or_else(|e| panic!("{fi}: {e}"));
        }
        // Drag: a density is required, and its keys need drag on.
        let fi = "[truth]\nmodel = \"frozen-image\"\n[environment]\n";
        let e = Scenario::from_toml_str(&format!("{fi}drag = true\n"), "x").unwrap_err();
        assert!(e.to_string().contains("environment.density_kg_m3"), "{e}");
        let e = Scenario::from_toml_str(&format!("{fi}cd1 = 2.0\n"), "x").unwrap_err();
        assert!(e.to_string().contains("environment.cd1"), "{e}");
        Scenario::from_toml_str(
            &format!("{fi}drag = true\ndensity_kg_m3 = 1e-12\ncd1 = 2.0\n"),
            "x",
        )
        .unwrap();
    }
}
