//! Key routing: which scenario keys a campaign may disperse, and the section
//! of the run's scenario each one is written to (dispersions reach the truth
//! only; the fsw keeps the nominal design).

use super::dist::Dist;
use crate::launcher::error::{Error, Result};

/// One dispersed key.
#[derive(Debug, Clone, PartialEq)]
pub struct Dispersion {
    /// The key as the campaign names it (dots joined), e.g. `formation.d0_m`.
    pub key: String,
    /// The section of the run's scenario the value is written to (`truth` for `formation.X`).
    pub section: String,
    /// The field within `section`.
    pub field: String,
    /// Its distribution.
    pub dist: Dist,
}

/// Formation keys that a run's `[truth]` section overrides.
pub const TRUTH_KEYS: [&str; 7] = [
    "m1_kg",
    "m2_kg",
    "delta1_m",
    "delta2_m",
    "d0_m",
    "damping_n_s_m",
    "altitude_m",
];

/// The frozen-image truth's scalar `[truth]` keys (truth only: the fsw never reads them).
const FROZEN_TRUTH_KEYS: [&str; 2] = ["mu_fc_am2", "damping_rot_n_m_s_rad"];

/// The frozen-image truth's 3-vector keys, dispersed one component at a time as
/// `section.key[i]` (i = 0, 1, 2): (section, key).
const VECTOR_KEYS: [(&str, &str); 6] = [
    ("truth", "inertia1_kg_m2"),
    ("truth", "inertia2_kg_m2"),
    ("initial", "d_att1_rad"),
    ("initial", "d_att2_rad"),
    ("initial", "d_omega1_rad_s"),
    ("initial", "d_omega2_rad_s"),
];

/// `[environment]`'s numeric keys (the frozen-image truth's orbit; truth only).
const ENVIRONMENT_KEYS: [&str; 9] = [
    "inclination_deg",
    "density_kg_m3",
    "ref_altitude_m",
    "scale_height_m",
    "cd1",
    "cd2",
    "area1_m2",
    "area2_m2",
    "eccentricity",
];

/// A vector component `key[i]`: (key, i) for i in 0..3.
pub fn vector_component(field: &str) -> Option<(&str, usize)> {
    let (name, rest) = field.split_once('[')?;
    let i: usize = rest.strip_suffix(']')?.parse().ok()?;
    (i < 3).then_some((name, i))
}

const INITIAL_KEYS: [&str; 6] = [
    "d_theta1_rad",
    "d_theta2_rad",
    "d_rho_m",
    "d_u1_m_s",
    "d_u2_m_s",
    "d_u3_m_s",
];
const COIL_KEYS: [&str; 11] = [
    "turns",
    "area_m2",
    "inductance_h",
    "resistance_ohm",
    "current_max_a",
    "voltage_max_v",
    "current_noise_a",
    "current_quantum_a",
    "watchdog_timeout_s",
    "watchdog_ramp_am2_s",
    "safe_dipole_am2",
];
const SENSOR_KEYS: [&str; 5] = [
    "angle_noise_rad",
    "rho_noise_m",
    "velocity_noise_m_s",
    "dipole_noise_am2",
    // The lost-state time: a safe-mode envelope disperses when the state is lost.
    "fail_after_s",
];

/// Where a dispersed key goes in the run's scenario (section, field), or why it may not be dispersed.
pub fn target_of(key: &str) -> Result<(String, String)> {
    let at = format!("dispersions.{key}");
    let Some((section, field)) = key.split_once('.') else {
        return Err(Error::value(
            "",
            &at,
            "",
            "a scenario key named SECTION.KEY, e.g. formation.d0_m",
        ));
    };
    let ok = |s: &str| Ok((s.to_string(), field.to_string()));
    if let Some((name, _)) = vector_component(field) {
        if VECTOR_KEYS.contains(&(section, name)) {
            return ok(section);
        }
    }
    match section {
        "formation" | "truth" if TRUTH_KEYS.contains(&field) => ok("truth"),
        "truth" if FROZEN_TRUTH_KEYS.contains(&field) => ok("truth"),
        "environment" if ENVIRONMENT_KEYS.contains(&field) => ok("environment"),
        "environment" => Err(Error::unknown(
            &at,
            format!("numeric key `{field}` of [environment]"),
            ENVIRONMENT_KEYS.join(", "),
        )),
        // The truth's held random acceleration: truth only, no formation key of that name.
        "truth" if field == "accel_noise_m_s2" => ok("truth"),
        "formation" | "truth" => Err(Error::unknown(
            &at,
            format!("truth parameter (the fsw designs with formation.{field})"),
            TRUTH_KEYS.map(|k| format!("formation.{k}")).join(", "),
        )),
        "initial" if INITIAL_KEYS.contains(&field) => ok("initial"),
        "coil" if COIL_KEYS.contains(&field) => ok("coil"),
        "sensor" if SENSOR_KEYS.contains(&field) => ok("sensor"),
        "initial" | "coil" | "sensor" => {
            let keys: &[&str] = match section {
                "initial" => &INITIAL_KEYS,
                "coil" => &COIL_KEYS,
                _ => &SENSOR_KEYS,
            };
            Err(Error::unknown(
                &at,
                format!("numeric key `{field}` of [{section}]"),
                keys.join(", "),
            ))
        }
        "control" => Err(Error::conflict(
            &at,
            "[control]",
            "is the fsw, which keeps the nominal design in a campaign",
        )),
        _ => Err(Error::conflict(
            &at,
            format!("[{section}]"),
            "cannot be dispersed (allowed: formation.* truth parameters, truth.accel_noise_m_s2, truth.mu_fc_am2, truth.damping_rot_n_m_s_rad, truth.inertia1_kg_m2[i], initial.*, initial.d_att1_rad[i] and the other attitude vectors, environment.*, coil.*, sensor.*)",
        )),
    }
}
