//! The scenario's `[truth]`, `[environment]` and `[initial]` keys as the frozen-image
//! truth's configuration.
//!
//! This module owns the mapping only: the scenario's `validate` has already refused
//! every out-of-range or contradictory key by name, and [`super::FrozenImageTruth::new`]
//! checks the result again through the same range table (a library caller may not
//! come through a scenario).
//!
//! ```
//! use interfaces::scenario::Scenario;
//! use plant_sim::frozen_image::{from_scenario, FrozenDipole};
//! let sc = Scenario::from_toml_str(
//!     "[truth]\nmodel = \"frozen-image\"\nfrozen_dipole = \"fixed\"\n",
//!     "inline.toml",
//! )?;
//! let (cfg, _env, _att) = from_scenario(&sc);
//! assert_eq!(cfg.frozen_dipole, FrozenDipole::Fixed { mu_fc_am2: 0.2212 });
//! # Ok::<(), interfaces::scenario::ScenarioError>(())
//! ```

use super::environment::{
    DragConfig, EnvironmentConfig, CD_DEFAULT, INCLINATION_DEFAULT_DEG, SCALE_HEIGHT_DEFAULT_M,
};
use super::model::{AttitudeMode, AttitudeOffsets, FrozenDipole, FrozenImageConfig};
use interfaces::scenario::{AttitudeKind, FrozenDipoleKind, Scenario};

/// The frozen-image configuration, environment and initial attitude offsets of a
/// (validated) scenario, every absent key at its default.
pub fn from_scenario(sc: &Scenario) -> (FrozenImageConfig, EnvironmentConfig, AttitudeOffsets) {
    let t = &sc.truth;
    let e = &sc.environment;
    let cfg = FrozenImageConfig {
        frozen_dipole: match t.frozen_dipole.unwrap_or_default() {
            FrozenDipoleKind::Commanded => FrozenDipole::Commanded,
            FrozenDipoleKind::Fixed => FrozenDipole::Fixed {
                mu_fc_am2: t.mu_fc_am2.unwrap_or(sc.formation.mu_bar_am2),
            },
        },
        attitude: match t.attitude.unwrap_or_default() {
            AttitudeKind::Free => AttitudeMode::Free,
            AttitudeKind::Locked => AttitudeMode::Locked,
        },
        damping_rot_n_m_s_rad: t.damping_rot_n_m_s_rad.unwrap_or(0.0),
        inertia1_kg_m2: t.inertia1_kg_m2,
        inertia2_kg_m2: t.inertia2_kg_m2,
        flux_pinning: e.flux_pinning.unwrap_or(true),
    };
    let drag = (e.drag == Some(true)).then(|| DragConfig {
        // The scenario refuses drag without a density; a NaN here would be refused by name.
        density_kg_m3: e.density_kg_m3.unwrap_or(f64::NAN),
        ref_altitude_m: e.ref_altitude_m,
        scale_height_m: e.scale_height_m.unwrap_or(SCALE_HEIGHT_DEFAULT_M),
        cd1: e.cd1.unwrap_or(CD_DEFAULT),
        cd2: e.cd2.unwrap_or(CD_DEFAULT),
        area1_m2: e.area1_m2,
        area2_m2: e.area2_m2,
    });
    let env = EnvironmentConfig {
        central_gravity: e.central_gravity.unwrap_or(true),
        j2: e.j2.unwrap_or(false),
        inclination_deg: e.inclination_deg.unwrap_or(INCLINATION_DEFAULT_DEG),
        eccentricity: e.eccentricity.unwrap_or(0.0),
        drag,
    };
    let i = &sc.initial;
    let att = AttitudeOffsets {
        d_att1_rad: i.d_att1_rad.unwrap_or_default(),
        d_att2_rad: i.d_att2_rad.unwrap_or_default(),
        d_omega1_rad_s: i.d_omega1_rad_s.unwrap_or_default(),
        d_omega2_rad_s: i.d_omega2_rad_s.unwrap_or_default(),
    };
    (cfg, env, att)
}
