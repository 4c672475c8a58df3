//! The orbit's own perturbations, each switchable: central point-mass gravity, J2,
//! an exponential atmosphere turning with the Earth, and the initial orbit
//! (eccentricity, inclination).
//!
//! This module owns the external accelerations on each spacecraft and where the
//! centre of mass starts. Conventions, so that another propagator can fly the
//! same case:
//! - the inertial frame N is Earth-centred; its z axis is the Earth's spin axis
//!   (no precession, no nutation) and its x axis points to the orbit's ascending
//!   node (RAAN 0);
//! - the centre of mass starts at perigee, at the ascending node, at
//!   `r_p = r_central_m + altitude_m` on +x, with the Keplerian perigee speed
//!   `sqrt(mu (1 + e) / r_p)` along `(0, cos i, sin i)` (not a J2 mean-element
//!   value); so at t = 0 the RSW axes are r = x, s = (0, cos i, sin i),
//!   w = (0, -sin i, cos i), and with i = 0 they are the inertial axes, as in
//!   [`crate::inertial`];
//! - J2 (EGM96 1.08262668e-3) uses `r_central_m` (WGS-84 6378137 m by default) and
//!   `mu_central_m3_s2` of the formation; it acts on the translation only (its
//!   torque on a 1 m body is 1e-3 of a gravity-gradient torque that is itself
//!   zero for spheres);
//! - the atmosphere turns with the Earth at 7.2921159e-5 rad/s about z; its density
//!   is `rho_ref exp(-(|r| - R - h_ref) / H)` at each spacecraft's own spherical
//!   altitude `|r| - R`; the drag on craft i is `-1/2 rho Cd_i A_i |v_rel| v_rel`
//!   through its centre of mass (no drag torque: spheres), evaluated continuously
//!   inside the integrator.
//!
//! ```
//! use interfaces::FormationParams;
//! use plant_sim::frozen_image::environment::{Environment, EnvironmentConfig};
//! let p = FormationParams::default();
//! let env = Environment::new(&EnvironmentConfig { j2: true, ..Default::default() }, &p)?;
//! let orbit = env.initial_orbit();
//! assert!((orbit.com_m[0] - p.r_cm_m()).abs() < 1e-6);
//! // The oblate Earth pulls harder over the equator and less over the pole, by ~1e-3.
//! let r = p.r_cm_m();
//! let (a_eq, a_pole) = (env.j2_accel_m_s2([r, 0.0, 0.0]), env.j2_accel_m_s2([0.0, 0.0, r]));
//! let central = env.central_accel_m_s2([r, 0.0, 0.0])[0];
//! assert!(a_eq[0] < 0.0 && a_pole[2] > 0.0);
//! assert!((a_eq[0] / central - 1.35e-3).abs() < 0.01e-3);
//! # Ok::<(), plant_sim::PlantError>(())
//! ```

use super::geom::{dot, norm, scale, V3};
use crate::error::PlantError;
use interfaces::{FormationParams, ParamError};

/// The Earth's J2 (EGM96, unnormalized), dimensionless.
pub const J2_EGM96: f64 = 1.08262668e-3;
/// The Earth's rotation rate about the inertial z axis, in rad/s (the atmosphere turns with it).
pub const EARTH_RATE_RAD_S: f64 = 7.2921159e-5;
/// Default orbit inclination to the Earth's spin axis, in degrees (the ISS's).
pub const INCLINATION_DEFAULT_DEG: f64 = 51.6;
/// Default density scale height of the exponential atmosphere, in metres.
pub const SCALE_HEIGHT_DEFAULT_M: f64 = 70_000.0;
/// Default drag coefficient of each sphere.
pub const CD_DEFAULT: f64 = 2.2;

/// The environment keys' ranges: the scenario's one table.
use interfaces::ranges::environment as range;

/// The drag settings as a scenario gives them; `None` fields take their defaults.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DragConfig {
    /// Atmospheric density at the reference altitude, in kg/m^3 (no default: drag needs it).
    pub density_kg_m3: f64,
    /// Reference altitude of `density_kg_m3`, in metres; `None`: the formation's altitude.
    pub ref_altitude_m: Option<f64>,
    /// Density scale height, in metres.
    pub scale_height_m: f64,
    /// Drag coefficient of craft 1.
    pub cd1: f64,
    /// Drag coefficient of craft 2.
    pub cd2: f64,
    /// Drag area of craft 1, in m^2; `None`: pi delta1^2.
    pub area1_m2: Option<f64>,
    /// Drag area of craft 2, in m^2; `None`: pi delta2^2.
    pub area2_m2: Option<f64>,
}

impl DragConfig {
    /// Drag with density `density_kg_m3` at the formation's altitude and every other default.
    pub fn with_density(density_kg_m3: f64) -> Self {
        Self {
            density_kg_m3,
            ref_altitude_m: None,
            scale_height_m: SCALE_HEIGHT_DEFAULT_M,
            cd1: CD_DEFAULT,
            cd2: CD_DEFAULT,
            area1_m2: None,
            area2_m2: None,
        }
    }
}

/// Which perturbations act, as a scenario's `[environment]` gives them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnvironmentConfig {
    /// The central body's point-mass gravity (and its gravity-gradient torque);
    /// false: free space, where the pair's momentum is conserved.
    pub central_gravity: bool,
    /// J2 of the central body (needs `central_gravity`).
    pub j2: bool,
    /// Inclination of the orbit to the Earth's spin axis (inertial z), in degrees.
    pub inclination_deg: f64,
    /// Eccentricity of the centre of mass's initial osculating orbit (starts at perigee).
    pub eccentricity: f64,
    /// Atmospheric drag on each craft; `None`: off.
    pub drag: Option<DragConfig>,
}

impl Default for EnvironmentConfig {
    fn default() -> Self {
        Self {
            central_gravity: true,
            j2: false,
            inclination_deg: INCLINATION_DEFAULT_DEG,
            eccentricity: 0.0,
            drag: None,
        }
    }
}

/// The resolved atmosphere: defaults filled in, the ballistic factors formed.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Drag {
    density_ref_kg_m3: f64,
    /// Radius of the reference altitude, R + h_ref, in metres.
    r_ref_m: f64,
    scale_height_m: f64,
    /// 1/2 Cd A / m of each craft, in m^2/kg.
    ballistic_m2_kg: [f64; 2],
}

/// Where the centre of mass starts and how fast the RSW frame turns then.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InitialOrbit {
    /// Centre-of-mass position, inertial, in metres.
    pub com_m: V3,
    /// Centre-of-mass velocity, inertial, in m/s.
    pub com_m_s: V3,
    /// The centre of mass's angular rate |r x v| / |r|^2 at t = 0, in rad/s.
    pub omega_rad_s: f64,
    /// Orbit normal w at t = 0 (unit, inertial).
    pub normal: V3,
}

/// The validated environment, ready to evaluate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Environment {
    mu_m3_s2: f64,
    r_eq_m: f64,
    r_p_m: f64,
    central: bool,
    j2: f64,
    j2_on: bool,
    inclination_rad: f64,
    eccentricity: f64,
    drag: Option<Drag>,
}

impl Environment {
    /// The environment `cfg` for formation `params`; each out-of-range or
    /// contradictory key refused by name.
    pub fn new(cfg: &EnvironmentConfig, params: &FormationParams) -> Result<Self, PlantError> {
        params.validate()?;
        range::INCLINATION_DEG.check(cfg.inclination_deg)?;
        range::ECCENTRICITY.check(cfg.eccentricity)?;
        if cfg.j2 && !cfg.central_gravity {
            return Err(ParamError::Choice {
                key: "environment.j2",
                value: "true",
                allowed: "false with environment.central_gravity = false",
                why: "J2 is a term of the central body's field",
            }
            .into());
        }
        let drag = match cfg.drag {
            None => None,
            Some(d) => {
                range::DENSITY_KG_M3.check(d.density_kg_m3)?;
                range::SCALE_HEIGHT_M.check(d.scale_height_m)?;
                range::CD1.check(d.cd1)?;
                range::CD2.check(d.cd2)?;
                let h_ref = d.ref_altitude_m.unwrap_or(params.altitude_m);
                range::REF_ALTITUDE_M.check(h_ref)?;
                let pi = core::f64::consts::PI;
                let a1 = d.area1_m2.unwrap_or(pi * params.delta1_m * params.delta1_m);
                let a2 = d.area2_m2.unwrap_or(pi * params.delta2_m * params.delta2_m);
                range::AREA1_M2.check(a1)?;
                range::AREA2_M2.check(a2)?;
                Some(Drag {
                    density_ref_kg_m3: d.density_kg_m3,
                    r_ref_m: params.r_central_m + h_ref,
                    scale_height_m: d.scale_height_m,
                    ballistic_m2_kg: [
                        0.5 * d.cd1 * a1 / params.m1_kg,
                        0.5 * d.cd2 * a2 / params.m2_kg,
                    ],
                })
            }
        };
        Ok(Self {
            mu_m3_s2: params.mu_central_m3_s2,
            r_eq_m: params.r_central_m,
            r_p_m: params.r_cm_m(),
            central: cfg.central_gravity,
            j2: if cfg.j2 { J2_EGM96 } else { 0.0 },
            j2_on: cfg.j2,
            inclination_rad: cfg.inclination_deg * (core::f64::consts::PI / 180.0),
            eccentricity: cfg.eccentricity,
            drag,
        })
    }

    /// True when the central body's point-mass gravity acts.
    pub fn central_gravity(&self) -> bool {
        self.central
    }

    /// True when J2 acts.
    pub fn j2_on(&self) -> bool {
        self.j2_on
    }

    /// True when drag acts.
    pub fn drag_on(&self) -> bool {
        self.drag.is_some()
    }

    /// The central body's gravitational parameter, in m^3/s^2.
    pub fn mu_m3_s2(&self) -> f64 {
        self.mu_m3_s2
    }

    /// The central body's equatorial radius (J2's reference radius), in metres.
    pub fn r_eq_m(&self) -> f64 {
        self.r_eq_m
    }

    /// The orbit's inclination, in radians.
    pub fn inclination_rad(&self) -> f64 {
        self.inclination_rad
    }

    /// The initial osculating eccentricity.
    pub fn eccentricity(&self) -> f64 {
        self.eccentricity
    }

    /// The centre of mass at t = 0: perigee at the ascending node (see the module doc).
    pub fn initial_orbit(&self) -> InitialOrbit {
        let r = self.r_p_m;
        // Written as truth.rs forms its mean motion, so that e = 0 gives its Omega to the bit.
        let omega = libm::sqrt(self.mu_m3_s2 * (1.0 + self.eccentricity) / (r * r * r));
        let v = omega * r;
        let (si, ci) = libm::sincos(self.inclination_rad);
        InitialOrbit {
            com_m: [r, 0.0, 0.0],
            com_m_s: [0.0, v * ci, v * si],
            omega_rad_s: omega,
            normal: [0.0, -si, ci],
        }
    }

    /// The J2 acceleration at `r_m` (inertial), in m/s^2; zero when J2 is off:
    /// -3/2 J2 mu R^2 / r^5 [x (1 - 5 z^2/r^2), y (1 - 5 z^2/r^2), z (3 - 5 z^2/r^2)].
    #[inline]
    pub fn j2_accel_m_s2(&self, r_m: V3) -> V3 {
        let r2 = dot(r_m, r_m);
        self.j2_accel_known(r_m, r2, libm::sqrt(r2))
    }

    /// [`Self::j2_accel_m_s2`] with |r|^2 and |r| already formed (the right-hand side has them).
    #[inline]
    pub(crate) fn j2_accel_known(&self, r_m: V3, r2: f64, r_norm: f64) -> V3 {
        if !self.j2_on {
            return [0.0; 3];
        }
        let inv_r2 = 1.0 / r2;
        let inv_r5 = inv_r2 * inv_r2 / r_norm;
        let f = -1.5 * self.j2 * self.mu_m3_s2 * self.r_eq_m * self.r_eq_m * inv_r5;
        let zz = 5.0 * r_m[2] * r_m[2] * inv_r2;
        [
            f * r_m[0] * (1.0 - zz),
            f * r_m[1] * (1.0 - zz),
            f * r_m[2] * (3.0 - zz),
        ]
    }

    /// The central point-mass acceleration -mu r / |r|^3 at `r_m`, in m/s^2; zero when off.
    #[inline]
    pub fn central_accel_m_s2(&self, r_m: V3) -> V3 {
        if !self.central {
            return [0.0; 3];
        }
        let r2 = dot(r_m, r_m);
        scale(r_m, -self.mu_m3_s2 / (r2 * libm::sqrt(r2)))
    }

    /// The gravitational potential per unit mass at `r_m` (a = -grad V), in J/kg:
    /// -mu/r plus [`Environment::j2_potential_j_kg`], each term only when it acts.
    pub fn potential_j_kg(&self, r_m: V3) -> f64 {
        let central = if self.central {
            -self.mu_m3_s2 / norm(r_m)
        } else {
            0.0
        };
        central + self.j2_potential_j_kg(r_m)
    }

    /// The J2 term of the potential per unit mass, mu J2 R^2 / (2 r^3) (3 z^2/r^2 - 1),
    /// in J/kg (zero when J2 is off).
    pub fn j2_potential_j_kg(&self, r_m: V3) -> f64 {
        if !self.j2_on {
            return 0.0;
        }
        let r2 = dot(r_m, r_m);
        let r = libm::sqrt(r2);
        self.mu_m3_s2 * self.j2 * self.r_eq_m * self.r_eq_m / (2.0 * r2 * r)
            * (3.0 * r_m[2] * r_m[2] / r2 - 1.0)
    }

    /// The atmospheric density at distance `r_m` from the centre, in kg/m^3 (0 without drag).
    pub fn density_kg_m3(&self, r_m: f64) -> f64 {
        match &self.drag {
            None => 0.0,
            Some(d) => d.density_ref_kg_m3 * libm::exp(-(r_m - d.r_ref_m) / d.scale_height_m),
        }
    }

    /// The drag acceleration on craft `craft` (0 or 1) at `r_m` with inertial velocity
    /// `v_m_s`, relative to the atmosphere turning with the Earth, in m/s^2 (zero without drag).
    #[inline]
    pub fn drag_accel_m_s2(&self, craft: usize, r_m: V3, v_m_s: V3) -> V3 {
        let Some(d) = &self.drag else {
            return [0.0; 3];
        };
        let w = EARTH_RATE_RAD_S;
        // v - omega_E z x r.
        let v_rel = [v_m_s[0] + w * r_m[1], v_m_s[1] - w * r_m[0], v_m_s[2]];
        let rho = d.density_ref_kg_m3 * libm::exp(-(norm(r_m) - d.r_ref_m) / d.scale_height_m);
        let k = d.ballistic_m2_kg[craft & 1];
        scale(v_rel, -k * rho * norm(v_rel))
    }
}

impl Environment {
    /// The drag accelerations on both craft at `r_m` (norms `r_norm_m` already formed)
    /// with inertial velocities `v_m_s`, as [`Self::drag_accel_m_s2`] gives them, with
    /// one exponential: craft 2's density is craft 1's times exp(-(r2 - r1)/H), by its
    /// series while |r2 - r1|/H < 1e-3 (to 4 terms: below 1e-13, relative).
    #[inline]
    pub(crate) fn drag_pair_m_s2(
        &self,
        r_m: [V3; 2],
        r_norm_m: [f64; 2],
        v_m_s: [V3; 2],
    ) -> [V3; 2] {
        let Some(d) = &self.drag else {
            return [[0.0; 3]; 2];
        };
        let rho1 = d.density_ref_kg_m3 * libm::exp(-(r_norm_m[0] - d.r_ref_m) / d.scale_height_m);
        let x = -(r_norm_m[1] - r_norm_m[0]) / d.scale_height_m;
        let ratio = if libm::fabs(x) < 1e-3 {
            1.0 + x * (1.0 + x * (0.5 + x * (1.0 / 6.0 + x / 24.0)))
        } else {
            libm::exp(x)
        };
        let w = EARTH_RATE_RAD_S;
        let mut out = [[0.0; 3]; 2];
        for (k, rho) in [rho1, rho1 * ratio].into_iter().enumerate() {
            let (r, v) = (r_m[k], v_m_s[k]);
            let v_rel = [v[0] + w * r[1], v[1] - w * r[0], v[2]];
            out[k] = scale(v_rel, -d.ballistic_m2_kg[k] * rho * norm(v_rel));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env(cfg: EnvironmentConfig) -> Environment {
        Environment::new(&cfg, &FormationParams::default()).unwrap()
    }

    /// Central + J2 acceleration against central differences of the potential.
    #[test]
    fn acceleration_is_minus_gradient_of_potential() {
        let e = env(EnvironmentConfig {
            j2: true,
            ..Default::default()
        });
        let mut worst = 0.0f64;
        for r in [
            [6.9e6, 1.2e6, 0.4e6],
            [1.0e6, -2.0e6, 6.5e6],
            [-4.0e6, 5.0e6, -3.0e6],
        ] {
            let a_j2 = e.j2_accel_m_s2(r);
            let a = [
                e.central_accel_m_s2(r)[0] + a_j2[0],
                e.central_accel_m_s2(r)[1] + a_j2[1],
                e.central_accel_m_s2(r)[2] + a_j2[2],
            ];
            for i in 0..3 {
                let h = 10.0;
                let mut rp = r;
                let mut rm = r;
                rp[i] += h;
                rm[i] -= h;
                // The J2 part alone, so the difference resolves it (the central part is 1e3 larger).
                let g = -(e.j2_potential_j_kg(rp) - e.j2_potential_j_kg(rm)) / (2.0 * h);
                let rel = (g - a_j2[i]).abs() / norm(a_j2);
                worst = worst.max(rel);
                assert!(rel < 1e-7, "{r:?} {i}: {g:e} vs {:e}", a_j2[i]);
                let g = -(e.potential_j_kg(rp) - e.potential_j_kg(rm)) / (2.0 * h);
                assert!((g - a[i]).abs() < 1e-8 * norm(a));
            }
        }
        println!("J2 acceleration vs -grad V_J2: max relative difference {worst:e}");
    }

    #[test]
    fn bad_keys_are_refused_by_name() {
        let p = FormationParams::default();
        let e = Environment::new(
            &EnvironmentConfig {
                eccentricity: 1.0,
                ..Default::default()
            },
            &p,
        )
        .unwrap_err();
        assert!(e.to_string().contains("environment.eccentricity"), "{e}");
        let e = Environment::new(
            &EnvironmentConfig {
                drag: Some(DragConfig::with_density(0.0)),
                ..Default::default()
            },
            &p,
        )
        .unwrap_err();
        assert!(e.to_string().contains("environment.density_kg_m3"), "{e}");
        let e = Environment::new(
            &EnvironmentConfig {
                central_gravity: false,
                j2: true,
                ..Default::default()
            },
            &p,
        )
        .unwrap_err();
        assert!(e.to_string().contains("environment.j2"), "{e}");
        let e = Environment::new(
            &EnvironmentConfig {
                inclination_deg: f64::NAN,
                ..Default::default()
            },
            &p,
        )
        .unwrap_err();
        assert!(e.to_string().contains("environment.inclination_deg"), "{e}");
    }

    /// The one-exponential pair equals the per-craft drag.
    #[test]
    fn drag_pair_equals_per_craft() {
        let e = env(EnvironmentConfig {
            drag: Some(DragConfig {
                cd2: 1.7,
                ..DragConfig::with_density(3e-13)
            }),
            ..Default::default()
        });
        let r = [
            [6.9e6, 1.0e5, 2.0e5],
            [6.9e6 + 0.4, 1.0e5 - 0.3, 2.0e5 + 0.2],
        ];
        let v = [[10.0, 7500.0, 300.0], [10.001, 7500.0, 299.999]];
        let pair = e.drag_pair_m_s2(r, [norm(r[0]), norm(r[1])], v);
        for k in 0..2 {
            let one = e.drag_accel_m_s2(k, r[k], v[k]);
            for j in 0..3 {
                assert!((pair[k][j] - one[j]).abs() <= 1e-14 * norm(one), "{k} {j}");
            }
        }
    }

    /// The atmosphere turns with the Earth: a craft at rest in the rotating frame feels none.
    #[test]
    fn drag_vanishes_for_corotation() {
        let e = env(EnvironmentConfig {
            drag: Some(DragConfig::with_density(1e-12)),
            ..Default::default()
        });
        let r = [5.0e6, 4.0e6, 2.0e6];
        let v = [-EARTH_RATE_RAD_S * r[1], EARTH_RATE_RAD_S * r[0], 0.0];
        assert_eq!(e.drag_accel_m_s2(0, r, v), [0.0; 3]);
        // At the reference altitude the density is the given one.
        let p = FormationParams::default();
        assert!((e.density_kg_m3(p.r_cm_m()) - 1e-12).abs() < 1e-27);
        // The drag opposes the relative velocity, with 1/2 Cd A / m rho v^2.
        let r = [p.r_cm_m(), 0.0, 0.0];
        let v = [0.0, 7500.0, 0.0];
        let a = e.drag_accel_m_s2(1, r, v);
        let v_rel = 7500.0 - EARTH_RATE_RAD_S * r[0];
        let expect = 0.5 * 2.2 * core::f64::consts::PI * 0.09 / 100.0 * 1e-12 * v_rel * v_rel;
        assert!(
            (a[1] + expect).abs() < 1e-12 * expect,
            "{a:?} vs {expect:e}"
        );
    }
}
