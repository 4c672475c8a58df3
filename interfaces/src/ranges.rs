//! The range table: the allowed range of every numeric scenario key, written once.
//!
//! This module owns the numbers. Each section's `validate` (in
//! [`scenario`](crate::scenario), and [`FormationParams::validate`](crate::FormationParams::validate))
//! checks its fields against the constants here, and every consumer (the fsw core,
//! plant-sim's coil, sensor and integrator, the `sil` launcher) calls those same
//! `validate`s or these same constants: there is no second table to disagree with.
//! [`Range::check`] is the one range-check function; its refusal is a
//! [`ParamError`] with the key, the value and the allowed range.
//!
//! `no_std`: the flight core checks its own configuration with these constants.
//!
//! Adding a key: one line here (in its section's block) and one line in the
//! section's `validate`. `tests/tests/system/faults_files.rs` walks [`ALL`] through
//! `fsw`, `plant-sim` and `sil` and fails for a numeric key without a range.
//!
//! ```
//! use interfaces::ranges::{self, coil};
//! assert!(coil::TURNS.check(200.0).is_ok());
//! let e = coil::TURNS.check(0.0).unwrap_err();
//! assert_eq!(e.to_string(), "coil.turns = 0 is out of range: allowed 1e0 ..= 1e6");
//! assert!(ranges::ALL.iter().any(|r| r.key == "plant.rtol"));
//! ```

use crate::error::ParamError;

/// The allowed values of one key: finite, and `min ..= max` (or `min < v ..= max`
/// when `min_open`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    /// The scenario key, `section.key`.
    pub key: &'static str,
    /// Smallest allowed value (excluded when `min_open`).
    pub min: f64,
    /// Largest allowed value.
    pub max: f64,
    /// The minimum itself is refused.
    pub min_open: bool,
}

impl Range {
    /// `min ..= max`.
    pub const fn closed(key: &'static str, min: f64, max: f64) -> Self {
        Self {
            key,
            min,
            max,
            min_open: false,
        }
    }

    /// `min < v ..= max`.
    pub const fn above(key: &'static str, min: f64, max: f64) -> Self {
        Self {
            key,
            min,
            max,
            min_open: true,
        }
    }

    /// The same range under another key (e.g. `[truth]` overrides of `[formation]`).
    pub const fn renamed(self, key: &'static str) -> Self {
        Self { key, ..self }
    }

    /// True when `value` is allowed.
    pub fn contains(&self, value: f64) -> bool {
        self.check(value).is_ok()
    }

    /// The one range check: `value` is finite and within the range, or the error
    /// names the key, the value and the range.
    pub fn check(&self, value: f64) -> Result<(), ParamError> {
        let key = self.key;
        if !value.is_finite() {
            return Err(ParamError::NotFinite { key, value });
        }
        let low = if self.min_open {
            value <= self.min
        } else {
            value < self.min
        };
        if low || value > self.max {
            let (min, max) = (self.min, self.max);
            return Err(if self.min_open {
                ParamError::NotAboveMin {
                    key,
                    value,
                    min,
                    max,
                }
            } else {
                ParamError::OutOfRange {
                    key,
                    value,
                    min,
                    max,
                }
            });
        }
        Ok(())
    }

    /// [`check`](Self::check) for an integer key.
    pub fn check_int(&self, value: u64) -> Result<(), ParamError> {
        // Every integer range here is far below 2^53, so the conversion is exact
        // where it matters; a huge value stays huge.
        self.check(value as f64)
    }
}

/// Builds one `pub mod` per section and [`ALL`] from a single list, so that a key
/// is written once.
macro_rules! table {
    ($( $(#[$sdoc:meta])* $section:ident { $( $(#[$doc:meta])* $name:ident = $range:expr; )* } )*) => {
        $(
            $(#[$sdoc])*
            pub mod $section {
                use super::Range;
                $( $(#[$doc])* pub const $name: Range = $range; )*
            }
        )*
        /// Every range of the table, section by section.
        pub const ALL: &[Range] = &[ $( $( $section::$name, )* )* ];
    };
}

table! {
    /// `[formation]`: Table 1. Wide: they refuse what is unphysical or numerically
    /// meaningless, not what is unusual.
    formation {
        /// Mass of spacecraft 1, in kg.
        M1_KG = Range::closed("formation.m1_kg", 1e-3, 1e6);
        /// Mass of spacecraft 2, in kg.
        M2_KG = Range::closed("formation.m2_kg", 1e-3, 1e6);
        /// Radius of spacecraft 1, in m.
        DELTA1_M = Range::closed("formation.delta1_m", 1e-3, 100.0);
        /// Radius of spacecraft 2, in m.
        DELTA2_M = Range::closed("formation.delta2_m", 1e-3, 100.0);
        /// Field-cooled separation, in m.
        D0_M = Range::closed("formation.d0_m", 1e-5, 1.0);
        /// Nominal dipole, in A m^2.
        MU_BAR_AM2 = Range::closed("formation.mu_bar_am2", 1e-6, 1e4);
        /// Damping, in N s/m.
        DAMPING_N_S_M = Range::closed("formation.damping_n_s_m", 0.0, 1e4);
        /// Orbit altitude, in m.
        ALTITUDE_M = Range::closed("formation.altitude_m", 1e3, 1e9);
        /// Gravitational parameter, in m^3/s^2.
        MU_CENTRAL_M3_S2 = Range::closed("formation.mu_central_m3_s2", 1.0, 1e21);
        /// Central body radius, in m.
        R_CENTRAL_M = Range::closed("formation.r_central_m", 1.0, 1e9);
        /// Largest modelled surface separation, in m.
        S_MAX_M = Range::closed("formation.s_max_m", 1e-4, 10.0);
    }
    /// `[truth]`: the plant-only overrides, in the ranges of `[formation]`.
    truth {
        /// Truth mass of spacecraft 1, in kg.
        M1_KG = super::formation::M1_KG.renamed("truth.m1_kg");
        /// Truth mass of spacecraft 2, in kg.
        M2_KG = super::formation::M2_KG.renamed("truth.m2_kg");
        /// Truth radius of spacecraft 1, in m.
        DELTA1_M = super::formation::DELTA1_M.renamed("truth.delta1_m");
        /// Truth radius of spacecraft 2, in m.
        DELTA2_M = super::formation::DELTA2_M.renamed("truth.delta2_m");
        /// Truth field-cooled separation, in m.
        D0_M = super::formation::D0_M.renamed("truth.d0_m");
        /// Truth damping, in N s/m.
        DAMPING_N_S_M = super::formation::DAMPING_N_S_M.renamed("truth.damping_n_s_m");
        /// Truth orbit altitude, in m.
        ALTITUDE_M = super::formation::ALTITUDE_M.renamed("truth.altitude_m");
        /// Standard deviation of the held random relative acceleration per axis, in
        /// m/s^2 (0: none; 1e-3 is 500 times the tide of Table 1).
        ACCEL_NOISE_M_S2 = Range::closed("truth.accel_noise_m_s2", 0.0, 1e-3);
        /// The field-cooled dipole of `frozen_dipole = "fixed"` (frozen-image), in A m^2:
        /// the range of the dipole it stands for.
        MU_FC_AM2 = super::formation::MU_BAR_AM2.renamed("truth.mu_fc_am2");
        /// Each principal moment of craft 1 (frozen-image), in kg m^2: a body has mass.
        INERTIA1_KG_M2 = Range::above("truth.inertia1_kg_m2", 0.0, 1e12);
        /// Each principal moment of craft 2 (frozen-image), in kg m^2.
        INERTIA2_KG_M2 = Range::above("truth.inertia2_kg_m2", 0.0, 1e12);
        /// Rotational damping on the relative angular velocity (frozen-image), in N m s/rad.
        DAMPING_ROT_N_M_S_RAD = Range::closed("truth.damping_rot_n_m_s_rad", 0.0, 1e4);
    }
    /// `[control]`.
    control {
        /// Control rate, in Hz (period 100 us ..= 1000 s).
        RATE_HZ = Range::closed("control.rate_hz", 1e-3, 10_000.0);
        /// LQR input weight R (> 0).
        R = Range::closed("control.r", f64::MIN_POSITIVE, 1e12);
        /// Each element of the LQR state weight diagonal Q.
        Q_DIAG = Range::closed("control.q_diag", 0.0, 1e15);
        /// Smallest commandable dipole, in A m^2.
        MU_MIN_AM2 = Range::closed("control.mu_min_am2", 0.0, 1e4);
        /// Largest commandable dipole, in A m^2.
        MU_MAX_AM2 = Range::closed("control.mu_max_am2", 0.0, 1e4);
        /// Bad cycles before SafeHold.
        SAFEHOLD_AFTER_BAD_CYCLES = Range::closed("control.safehold_after_bad_cycles", 1.0, 1e6);
        /// Lost-state grace of SafeHold: Eq. 10 on the prediction this long before the
        /// capture, in s (beyond a minute the prediction is off by millimetres).
        SAFEHOLD_PREDICT_S = Range::closed("control.safehold_predict_s", 0.0, 60.0);
        /// Time constant of the integral trim on rho on the design model, in s: above a
        /// second (ten cycles at the default rate), at most a day.
        INTEGRAL_TIME_S = Range::closed("control.integral_time_s", 1.0, 86_400.0);
        /// Largest |trim| the integral adds to Eq. 10, in A m^2.
        INTEGRAL_LIMIT_AM2 = Range::above("control.integral_limit_am2", 0.0, 1e4);
    }
    /// `[initial]`: offsets from the target equilibrium.
    initial {
        /// theta1 offset, in rad.
        D_THETA1_RAD = Range::closed("initial.d_theta1_rad", -0.5, 0.5);
        /// theta2 offset, in rad.
        D_THETA2_RAD = Range::closed("initial.d_theta2_rad", -0.5, 0.5);
        /// rho offset, in m.
        D_RHO_M = Range::closed("initial.d_rho_m", -0.5, 0.5);
        /// u1 offset, in m/s.
        D_U1_M_S = Range::closed("initial.d_u1_m_s", -1.0, 1.0);
        /// u2 offset, in m/s.
        D_U2_M_S = Range::closed("initial.d_u2_m_s", -1.0, 1.0);
        /// u3 offset, in m/s.
        D_U3_M_S = Range::closed("initial.d_u3_m_s", -1.0, 1.0);
        /// Each component of craft 1's attitude offset from the b frame (frozen-image), a
        /// rotation vector, in rad: up to half a turn about any axis.
        D_ATT1_RAD = Range::closed("initial.d_att1_rad", -core::f64::consts::PI, core::f64::consts::PI);
        /// Each component of craft 2's attitude offset, in rad.
        D_ATT2_RAD = Range::closed("initial.d_att2_rad", -core::f64::consts::PI, core::f64::consts::PI);
        /// Each component of craft 1's body-rate offset from Omega w (frozen-image), in
        /// rad/s: 10 rad/s is a tumble far past anything a pin holds.
        D_OMEGA1_RAD_S = Range::closed("initial.d_omega1_rad_s", -10.0, 10.0);
        /// Each component of craft 2's body-rate offset, in rad/s.
        D_OMEGA2_RAD_S = Range::closed("initial.d_omega2_rad_s", -10.0, 10.0);
    }
    /// `[environment]`: the orbit's own perturbations (frozen-image truth only).
    environment {
        /// Inclination of the orbit to the Earth's spin axis, in degrees.
        INCLINATION_DEG = Range::closed("environment.inclination_deg", 0.0, 180.0);
        /// Eccentricity of the initial osculating orbit: below 1 an ellipse; 0.99 keeps the
        /// apogee finite enough to integrate.
        ECCENTRICITY = Range::closed("environment.eccentricity", 0.0, 0.99);
        /// Atmospheric density at the reference altitude, in kg/m^3 (sea level is 1.2).
        DENSITY_KG_M3 = Range::above("environment.density_kg_m3", 0.0, 10.0);
        /// Reference altitude of the density, in m.
        REF_ALTITUDE_M = Range::closed("environment.ref_altitude_m", 0.0, 1e9);
        /// Density scale height, in m.
        SCALE_HEIGHT_M = Range::above("environment.scale_height_m", 0.0, 1e9);
        /// Drag coefficient of craft 1.
        CD1 = Range::closed("environment.cd1", 0.0, 100.0);
        /// Drag coefficient of craft 2.
        CD2 = Range::closed("environment.cd2", 0.0, 100.0);
        /// Drag area of craft 1, in m^2.
        AREA1_M2 = Range::closed("environment.area1_m2", 0.0, 1e6);
        /// Drag area of craft 2, in m^2.
        AREA2_M2 = Range::closed("environment.area2_m2", 0.0, 1e6);
    }
    /// `[coil]`: the electromagnet and its driver.
    coil {
        /// Number of turns.
        TURNS = Range::closed("coil.turns", 1.0, 1e6);
        /// Loop area, in m^2.
        AREA_M2 = Range::closed("coil.area_m2", 1e-6, 100.0);
        /// Inductance, in H.
        INDUCTANCE_H = Range::closed("coil.inductance_h", 1e-9, 1e3);
        /// Resistance, in ohm.
        RESISTANCE_OHM = Range::closed("coil.resistance_ohm", 1e-6, 1e6);
        /// Current limit, in A.
        CURRENT_MAX_A = Range::closed("coil.current_max_a", 1e-6, 1e4);
        /// Driver voltage limit, in V.
        VOLTAGE_MAX_V = Range::closed("coil.voltage_max_v", 1e-6, 1e5);
        /// Current noise standard deviation, in A.
        CURRENT_NOISE_A = Range::closed("coil.current_noise_a", 0.0, 1e3);
        /// Current quantum, in A.
        CURRENT_QUANTUM_A = Range::closed("coil.current_quantum_a", 0.0, 1e3);
        /// Watchdog timeout, in s.
        WATCHDOG_TIMEOUT_S = Range::closed("coil.watchdog_timeout_s", 1e-4, 1e4);
        /// Watchdog ramp rate, in A m^2/s.
        WATCHDOG_RAMP_AM2_S = Range::closed("coil.watchdog_ramp_am2_s", 1e-9, 1e6);
        /// Safe dipole, in A m^2.
        SAFE_DIPOLE_AM2 = Range::closed("coil.safe_dipole_am2", 0.0, 1e4);
    }
    /// `[sensor]`: measurement noise.
    sensor {
        /// Angle noise, in rad.
        ANGLE_NOISE_RAD = Range::closed("sensor.angle_noise_rad", 0.0, 1.0);
        /// Range noise, in m.
        RHO_NOISE_M = Range::closed("sensor.rho_noise_m", 0.0, 1.0);
        /// Velocity noise, in m/s.
        VELOCITY_NOISE_M_S = Range::closed("sensor.velocity_noise_m_s", 0.0, 1.0);
        /// Measured dipole noise, in A m^2.
        DIPOLE_NOISE_AM2 = Range::closed("sensor.dipole_noise_am2", 0.0, 1e3);
        /// Plant time from which every state sent is flagged invalid (fault injection),
        /// in s; also at most `run.duration_s`.
        FAIL_AFTER_S = Range::closed("sensor.fail_after_s", 0.0, 1e7);
    }
    /// `[nav]`: the fsw's filter noise model. Each noise must be > 0: a filter without
    /// measurement noise divides by zero, one without process noise stops listening to
    /// its sensors. The flight core checks its own configuration with these
    /// (`fsw_core::nav::NavConfig::validate`).
    nav {
        /// The filter's bearing noise, in rad: worse than 0.1 rad (6 degrees) is no sensor.
        ANGLE_NOISE_RAD = Range::closed("nav.angle_noise_rad", 1e-12, 0.1);
        /// The filter's range noise, in m: beyond 1 cm the range says nothing about a
        /// millimetre formation.
        RHO_NOISE_M = Range::closed("nav.rho_noise_m", 1e-12, 0.01);
        /// The filter's held acceleration noise per axis, in m/s^2.
        ACCEL_NOISE_M_S2 = Range::closed("nav.accel_noise_m_s2", 1e-15, 1e-3);
        /// Innovation gate on the NIS (3 degrees of freedom): below 7.8 (the 95 % point
        /// of chi2_3) good measurements are rejected often.
        GATE_NIS = Range::closed("nav.gate_nis", 7.8, 1e6);
    }
    /// `[plant]`: the truth integrator and the real-time sensor rate.
    plant {
        /// Relative tolerance of the integrator.
        RTOL = Range::closed("plant.rtol", 1e-15, 1e-3);
        /// Absolute tolerance of the integrator (state units).
        ATOL = Range::closed("plant.atol", 1e-20, 1e-3);
        /// Real-time sensor rate, in Hz.
        SENSOR_RATE_HZ = Range::closed("plant.sensor_rate_hz", 1e-3, 100_000.0);
    }
    /// `[run]`.
    run {
        /// Run duration, in s.
        DURATION_S = Range::above("run.duration_s", 0.0, 1e7);
        /// Lockstep peer timeout, in s.
        LOCKSTEP_TIMEOUT_S = Range::closed("run.lockstep_timeout_s", 1e-3, 3600.0);
    }
    /// `[[events]]`: each entry's numbers (ground commands at a time of the run).
    events {
        /// When the command is executed, in s of run time.
        T_S = Range::closed("events.t_s", 0.0, 1e7);
        /// The `set-target` separation, in m (centre to centre: > 0). Whether it is an
        /// equilibrium the formation can reach is the command's check, at execution.
        RHO_M = Range::above("events.rho_m", 0.0, 1e3);
        /// The `set-target` reference rate, in m/s (0: the default rate). The limit
        /// that follows from the formation is the command's check, at execution.
        RATE_M_S = Range::closed("events.rate_m_s", 0.0, 1.0);
        /// When a time-tagged entry is executed, in s of fsw time (delivered at `t_s` into
        /// the on-board schedule; absent: executed at `t_s`). Not before `t_s`: the
        /// entry's check.
        EXEC_TIME_S = Range::closed("events.exec_time_s", 0.0, 1e7);
    }
    /// `[board]`: the MCU of `--fsw-target qemu`.
    board {
        /// The MCU's clock, in Hz: the step budget is the control period at this clock.
        /// From 1 kHz (a budget no step meets, for tests of the overrun path) to 10 GHz.
        MCU_CLOCK_HZ = Range::closed("board.mcu_clock_hz", 1e3, 1e10);
    }
    /// `[ground]`: the CCSDS link.
    ground {
        /// `fsw_state` decimation: one packet every N control cycles.
        TM_EVERY_N_CYCLES = Range::closed("ground.tm_every_n_cycles", 1.0, 1e6);
        /// UDP telemetry rate limit, in datagrams per second of wall time (Hz).
        TM_UDP_MAX_HZ = Range::closed("ground.tm_udp_max_hz", 1.0, 1e5);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounds_are_inclusive_except_an_open_minimum_and_keys_unique() {
        let r = Range::closed("k", 1.0, 2.0);
        assert!(r.contains(1.0) && r.contains(2.0));
        assert!(!r.contains(0.999) && !r.contains(2.001) && !r.contains(f64::NAN));
        let o = Range::above("k", 0.0, 2.0);
        assert!(!o.contains(0.0) && o.contains(1e-300));
        assert!(matches!(
            o.check(0.0),
            Err(ParamError::NotAboveMin { key: "k", .. })
        ));
        for (i, a) in ALL.iter().enumerate() {
            assert!(a.min <= a.max, "{}", a.key);
            for b in &ALL[i + 1..] {
                assert_ne!(a.key, b.key);
            }
        }
    }
}
