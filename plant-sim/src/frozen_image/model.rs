//! Two rigid spacecraft in an inertial frame, flux-pinned through the frozen-image
//! interaction of [`super::pin`], under the environment of [`super::environment`].
//!
//! This module owns the richer truth's state, its right-hand side for the
//! plant's DOP853 ([`crate::integrator::Integrator`] with `N =` [`STATE_LEN`]),
//! its initial state built from the paper's equilibrium, the sensor derivation
//! back to the paper's (theta1, theta2, rho, u1, u2, u3), and the extra
//! telemetry quantities (attitudes relative to the b frame, gap, lateral offset).
//!
//! State `y: [f64; 26]`, inertial components (axes of [`super::environment`]):
//!
//! | index | quantity | unit |
//! |---|---|---|
//! | 0..3 | rho = P2 - P1 | m |
//! | 3..6 | inertial d rho / dt | m/s |
//! | 6..9 | centre of mass R | m |
//! | 9..12 | its velocity | m/s |
//! | 12..16 | q1, craft 1 body to inertial, scalar first | - |
//! | 16..19 | omega1, craft 1 inertial angular velocity on its body axes | rad/s |
//! | 19..23 | q2 | - |
//! | 23..26 | omega2 on craft 2's body axes | rad/s |
//!
//! Why relative and centre-of-mass coordinates: at 7e6 m an absolute position
//! resolves ~1e-9 m, which a step would add to rho; the relative acceleration is
//! instead the gravity *difference*, formed without cancellation as
//! [`crate::inertial`] does (g(R2) - g(R1) = -mu (rho / r2^3 + R1 (1/r2^3 - 1/r1^3))
//! with r1^2 - r2^2 from its terms). The J2 and drag differences are formed
//! directly: they are 1e-3 and 1e-8 of the central term, so their rounding
//! (1e-18 m/s^2 and below) stays far under the ~1e-15 m/s^2 the trick saves.
//!
//! The bodies. Craft 1 carries the magnet at the body point delta1 x1 from P1,
//! moment mu x1; craft 2 the superconductor plane through -delta2 x2 from P2 with
//! normal n = -x2, field-cooled with the magnet at height d0 on that normal and
//! moment mu_fc along -n, both fixed in craft 2's body. The images' force F acts on
//! craft 1 at the magnet, -F on craft 2 at the same point; the couple m x B acts on
//! craft 1 and its opposite on craft 2, so the pair's momentum and angular momentum
//! are conserved by construction (and tested). The damping force is -C times the
//! velocity of the magnet point relative to craft 2's body point at the same place
//! (on the axis the paper's C rho_dot), the rotational damping -C_rot (omega1 - omega2).
//! Euler's equations with diagonal inertias carry the couples, the lever arms and
//! the gravity-gradient torque 3 mu / r^5 (r_B x I r_B) about each centre of mass.
//!
//! Quaternions: the right-hand side builds each rotation from q / |q| (the norm
//! never reaches the physics) and integrates q_dot = q (0, omega) / 2, whose exact
//! flow keeps |q|; the integrator's error drifts |q| by ~3e-15 over 600 s of
//! tumbling at rtol 1e-12 (measured in the tests). [`renormalize_quaternions`] resets it; a
//! caller may apply it at a control tick (between calls to `advance`), never
//! inside a step.
//!
//! Attitude "locked" holds both body frames on the b frame (x1 = x2 = rho / |rho|,
//! both turning with the angular velocity rho x rho_dot / rho^2 that keeps rho on
//! x): the paper's assumption. The attitude entries of the state are then not
//! integrated (their derivatives are zero) and no torque is computed.
//!
//! ```
//! use interfaces::FormationParams;
//! use plant_sim::frozen_image::{AttitudeOffsets, EnvironmentConfig, FrozenImageConfig, FrozenImageTruth};
//! let p = FormationParams::default();
//! let truth = FrozenImageTruth::new(p, &FrozenImageConfig::default(), &EnvironmentConfig::default())?;
//! let x0 = truth.equilibrium_relative_state(0.7, &[0.0, 0.0, -1e-3, 0.0, 0.0, 0.0]);
//! let y0 = truth.initial_state(&x0, &AttitudeOffsets::default())?;
//! let back = plant_sim::frozen_image::relative_state(&y0)?;
//! assert!((back[2] - 0.699).abs() < 1e-15);
//! let dy = truth.deriv(&y0, p.mu_bar_am2)?;
//! assert!(dy.iter().all(|v| v.is_finite()));
//! # Ok::<(), plant_sim::PlantError>(())
//! ```

use super::environment::{Environment, EnvironmentConfig};
use super::geom::{
    add, axpy, cross, dot, norm, quat_conj, quat_from_rotvec, quat_mul, quat_normalized,
    rotvec_from_quat, scale, sub, Frame, Quat, V3,
};
use super::pin;
use crate::error::PlantError;
use interfaces::ranges::{self, Range};
use interfaces::{FormationParams, ParamError};

/// Length of the state vector.
pub const STATE_LEN: usize = 26;

/// Where each part of the state starts (see the module doc's table).
pub mod idx {
    /// rho = P2 - P1, m.
    pub const REL: usize = 0;
    /// d rho / dt (inertial), m/s.
    pub const REL_V: usize = 3;
    /// Centre of mass, m.
    pub const COM: usize = 6;
    /// Centre-of-mass velocity, m/s.
    pub const COM_V: usize = 9;
    /// Craft 1 quaternion.
    pub const Q1: usize = 12;
    /// Craft 1 body rates, rad/s.
    pub const W1: usize = 16;
    /// Craft 2 quaternion.
    pub const Q2: usize = 19;
    /// Craft 2 body rates, rad/s.
    pub const W2: usize = 23;
}

/// The model name errors carry.
const MODEL: &str = "frozen-image";

/// Which dipole the superconductor was field-cooled with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FrozenDipole {
    /// The paper's reading: the frozen image has the present dipole's strength (mu_fc = mu).
    Commanded,
    /// Kordyuk's: the frozen image is the magnet as it was at cooling, of this strength.
    Fixed {
        /// The field-cooled moment, in A m^2.
        mu_fc_am2: f64,
    },
}

/// Whether the attitudes are integrated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AttitudeMode {
    /// Both attitudes integrated (quaternion, body rates, Euler's equations).
    Free,
    /// Both body frames held on the b frame (the paper's assumption).
    Locked,
}

/// The frozen-image truth's own settings (the scenario's `[truth]` keys to come).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrozenImageConfig {
    /// Field-cooled dipole: commanded (mu_fc = mu) or fixed.
    pub frozen_dipole: FrozenDipole,
    /// Free or locked attitudes.
    pub attitude: AttitudeMode,
    /// Rotational damping on the relative angular velocity, in N m s/rad.
    pub damping_rot_n_m_s_rad: f64,
    /// Principal moments of craft 1 on its body axes, in kg m^2; `None`: a uniform
    /// solid sphere, 2/5 m1 delta1^2.
    pub inertia1_kg_m2: Option<V3>,
    /// Principal moments of craft 2, in kg m^2; `None`: 2/5 m2 delta2^2.
    pub inertia2_kg_m2: Option<V3>,
    /// The flux-pinning force and torque; false: the orbit alone.
    pub flux_pinning: bool,
}

impl Default for FrozenImageConfig {
    fn default() -> Self {
        Self {
            frozen_dipole: FrozenDipole::Commanded,
            attitude: AttitudeMode::Free,
            damping_rot_n_m_s_rad: 0.0,
            inertia1_kg_m2: None,
            inertia2_kg_m2: None,
            flux_pinning: true,
        }
    }
}

/// Initial attitude and rate offsets from the b frame (the scenario's `[initial]` keys to come).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AttitudeOffsets {
    /// Craft 1's rotation from the b frame, a rotation vector on the b axes, in rad.
    pub d_att1_rad: V3,
    /// Craft 2's rotation from the b frame, in rad.
    pub d_att2_rad: V3,
    /// Craft 1's body rates added to Omega w, on its body axes, in rad/s.
    pub d_omega1_rad_s: V3,
    /// Craft 2's body rates added to Omega w, in rad/s.
    pub d_omega2_rad_s: V3,
}

/// The internal force and couple on craft 1 (craft 2 takes their opposites).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wrench {
    /// Force on craft 1 at the magnet (images and damping), inertial, in newtons.
    pub force_n: V3,
    /// Couple on craft 1 (m x B and rotational damping), inertial, in N m.
    pub couple_n_m: V3,
    /// The magnet's height above the plane along n, in metres.
    pub gap_m: f64,
    /// The magnet's offset along the plane, in metres (NaN inside the right-hand side,
    /// which has no use for it).
    pub lateral_m: f64,
}

/// What the frozen-image truth adds to telemetry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outputs {
    /// Craft 1's attitude relative to the b frame, rotation vector on the b axes, in rad.
    pub att1_rad: V3,
    /// Craft 2's attitude relative to the b frame, in rad.
    pub att2_rad: V3,
    /// Magnet to plane along n, in metres.
    pub gap_m: f64,
    /// The magnet's offset along the plane, in metres.
    pub lateral_m: f64,
    /// Inertial centre of mass, in metres.
    pub com_m: V3,
    /// Inertial rho = P2 - P1, in metres.
    pub rel_m: V3,
}

/// The frozen-image truth for one formation, configuration and environment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrozenImageTruth {
    params: FormationParams,
    env: Environment,
    frozen: FrozenDipole,
    locked: bool,
    flux: bool,
    c_rot: f64,
    inertia: [V3; 2],
    /// 1 / inertia, component by component, in 1/(kg m^2).
    inv_inertia: [V3; 2],
    /// m1 / M (P2 sits at +m1/M rho from the centre of mass).
    frac1: f64,
    /// m2 / M (P1 sits at -m2/M rho).
    frac2: f64,
    mu_red_kg: f64,
    /// 1 / mu_red, in 1/kg.
    inv_mu_red: f64,
}

#[inline]
fn v3(y: &[f64; STATE_LEN], i: usize) -> V3 {
    [y[i], y[i + 1], y[i + 2]]
}

#[inline]
fn q4(y: &[f64; STATE_LEN], i: usize) -> Quat {
    [y[i], y[i + 1], y[i + 2], y[i + 3]]
}

#[inline]
fn put3(y: &mut [f64; STATE_LEN], i: usize, v: V3) {
    y[i..i + 3].copy_from_slice(&v);
}

/// A degenerate state (zero orbit-plane normal, zero rho, zero quaternion): the value
/// must be positive. Reported through the range-check error (key, value, relation),
/// so that the message names what was wrong; [`PlantError`] has no variant of its own
/// for a degenerate state.
fn degenerate(key: &'static str, value: f64, why: &'static str) -> PlantError {
    ParamError::Relation {
        key,
        value,
        op: ">",
        other_key: "zero",
        other_value: 0.0,
        why,
    }
    .into()
}

fn zero_quaternion(qi: usize) -> PlantError {
    let key = if qi == idx::Q1 {
        "frozen-image |q1| (state 12..16)"
    } else {
        "frozen-image |q2| (state 19..23)"
    };
    degenerate(
        key,
        0.0,
        "an attitude quaternion cannot be normalized from zero",
    )
}

fn check_inertia(r: Range, i: V3) -> Result<V3, PlantError> {
    let key = r.key;
    for v in i {
        r.check(v)?;
    }
    for k in 0..3 {
        let others = i[(k + 1) % 3] + i[(k + 2) % 3];
        if i[k] > others {
            return Err(ParamError::Relation {
                key,
                value: i[k],
                op: "<=",
                other_key: "the sum of the other two principal moments",
                other_value: others,
                why: "a rigid body's principal moments meet the triangle inequality",
            }
            .into());
        }
    }
    Ok(i)
}

/// 1/r1^3, 1/r2^3 and 1/r2^3 - 1/r1^3 without cancellation, from r1, r2 and
/// `d12 = r1^2 - r2^2` formed from its terms: truth.rs's formula, with the norms
/// given because the rest of the right-hand side needs them too.
#[inline]
fn inv_cubes(r1_sq: f64, r2_sq: f64, r1: f64, r2: f64, d12: f64) -> (f64, f64, f64) {
    let inv_r1_3 = 1.0 / (r1_sq * r1);
    let inv_r2_3 = 1.0 / (r2_sq * r2);
    let r1_minus_r2 = d12 / (r1 + r2);
    let diff = r1_minus_r2 * (r1_sq + r1 * r2 + r2_sq) * inv_r1_3 * inv_r2_3;
    (inv_r1_3, inv_r2_3, diff)
}

/// The centre of mass's RSW axes from its position and velocity: r along the
/// position, w along r x v, s = w x r.
fn rsw(com_m: V3, com_m_s: V3) -> Result<[V3; 3], PlantError> {
    let r = norm(com_m);
    let h = cross(com_m, com_m_s);
    let hn = norm(h);
    if !(r > 0.0 && hn > 0.0) {
        return Err(degenerate(
            "frozen-image |R x V| (state 6..12)",
            hn,
            "a radial or zero centre-of-mass motion has no orbit plane for RSW",
        ));
    }
    let e_r = scale(com_m, 1.0 / r);
    let e_w = scale(h, 1.0 / hn);
    Ok([e_r, cross(e_w, e_r), e_w])
}

/// The b frame of Eq. A5 for angles theta1, theta2 on the RSW axes `e`.
fn b_frame(e: &[V3; 3], theta1_rad: f64, theta2_rad: f64) -> Frame {
    let (s1, c1) = libm::sincos(theta1_rad);
    let (s2, c2) = libm::sincos(theta2_rad);
    let comb = |a: f64, b: f64, c: f64| add(add(scale(e[0], a), scale(e[1], b)), scale(e[2], c));
    Frame {
        axes: [
            comb(c1 * c2, s1 * c2, s2),
            comb(-s1, c1, 0.0),
            comb(-c1 * s2, -s1 * s2, c2),
        ],
    }
}

/// (theta1, theta2, rho) of rho in the centre of mass's RSW frame, and the b frame.
fn angles_and_b(y: &[f64; STATE_LEN]) -> Result<(f64, f64, f64, Frame), PlantError> {
    let rel = v3(y, idx::REL);
    let e = rsw(v3(y, idx::COM), v3(y, idx::COM_V))?;
    let rho = norm(rel);
    if rho.is_nan() || rho <= 0.0 {
        return Err(degenerate(
            "frozen-image |rho| (state 0..3)",
            rho,
            "the b frame is along rho",
        ));
    }
    let (pr, ps, pw) = (dot(rel, e[0]), dot(rel, e[1]), dot(rel, e[2]));
    let theta2 = libm::asin((pw / rho).clamp(-1.0, 1.0));
    let theta1 = libm::atan2(ps, pr);
    Ok((theta1, theta2, rho, b_frame(&e, theta1, theta2)))
}

fn check_finite(y: &[f64; STATE_LEN]) -> Result<(), PlantError> {
    // One sum first: a NaN or an infinity makes it non-finite (the right-hand side runs
    // ~12 times a period, so the search for the index waits until there is one).
    if y.iter().sum::<f64>().is_finite() {
        return Ok(());
    }
    match y.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        Some((index, &value)) => Err(PlantError::NonFiniteState {
            model: MODEL,
            index,
            value,
        }),
        None => Ok(()),
    }
}

/// The sensors' view of a 3-D state: [theta1 rad, theta2 rad, rho m, u1, u2, u3 m/s],
/// the angles of rho = P2 - P1 in the centre of mass's own RSW frame (r along its
/// position, w along its angular momentum; Eq. A5) and u1..u3 the inertial rho_dot on
/// b1..b3 (Eq. A10), so the paper's relative mode and navigation apply unchanged.
pub fn relative_state(y: &[f64; STATE_LEN]) -> Result<[f64; 6], PlantError> {
    check_finite(y)?;
    let (theta1, theta2, rho, b) = angles_and_b(y)?;
    let v = b.to_frame(v3(y, idx::REL_V));
    Ok([theta1, theta2, rho, v[0], v[1], v[2]])
}

/// Sets both quaternions of `y` to unit length (a zero quaternion is left as it is,
/// for the right-hand side to refuse by index).
pub fn renormalize_quaternions(y: &mut [f64; STATE_LEN]) {
    for i in [idx::Q1, idx::Q2] {
        if let Some(q) = quat_normalized(q4(y, i)) {
            y[i..i + 4].copy_from_slice(&q);
        }
    }
}

/// A body's attitude, evaluated once per right-hand side.
struct Body {
    frame: Frame,
    w_b: V3,
    w_n: V3,
}

impl FrozenImageTruth {
    /// The model for `params`, `cfg` and `env`; each bad value refused by key.
    pub fn new(
        params: FormationParams,
        cfg: &FrozenImageConfig,
        env: &EnvironmentConfig,
    ) -> Result<Self, PlantError> {
        params.validate()?;
        let env = Environment::new(env, &params)?;
        if let FrozenDipole::Fixed { mu_fc_am2 } = cfg.frozen_dipole {
            ranges::truth::MU_FC_AM2.check(mu_fc_am2)?;
        }
        ranges::truth::DAMPING_ROT_N_M_S_RAD.check(cfg.damping_rot_n_m_s_rad)?;
        let sphere = |m: f64, d: f64| {
            let i = 0.4 * m * d * d;
            [i, i, i]
        };
        let i1 = check_inertia(
            ranges::truth::INERTIA1_KG_M2,
            cfg.inertia1_kg_m2
                .unwrap_or(sphere(params.m1_kg, params.delta1_m)),
        )?;
        let i2 = check_inertia(
            ranges::truth::INERTIA2_KG_M2,
            cfg.inertia2_kg_m2
                .unwrap_or(sphere(params.m2_kg, params.delta2_m)),
        )?;
        let m = params.total_mass_kg();
        Ok(Self {
            params,
            env,
            frozen: cfg.frozen_dipole,
            locked: cfg.attitude == AttitudeMode::Locked,
            flux: cfg.flux_pinning,
            c_rot: cfg.damping_rot_n_m_s_rad,
            inertia: [i1, i2],
            inv_inertia: [
                [1.0 / i1[0], 1.0 / i1[1], 1.0 / i1[2]],
                [1.0 / i2[0], 1.0 / i2[1], 1.0 / i2[2]],
            ],
            frac1: params.m1_kg / m,
            frac2: params.m2_kg / m,
            mu_red_kg: params.m1_kg * params.m2_kg / m,
            inv_mu_red: m / (params.m1_kg * params.m2_kg),
        })
    }

    /// The formation parameters.
    pub fn params(&self) -> &FormationParams {
        &self.params
    }

    /// The environment.
    pub fn environment(&self) -> &Environment {
        &self.env
    }

    /// The principal moments of craft 1 and 2, in kg m^2.
    pub fn inertia_kg_m2(&self) -> [V3; 2] {
        self.inertia
    }

    /// Reduced mass m1 m2 / M, in kilograms.
    pub fn reduced_mass_kg(&self) -> f64 {
        self.mu_red_kg
    }

    /// Omega, the centre of mass's angular rate at t = 0, in rad/s (the initial b frame
    /// and bodies turn at it about w).
    pub fn omega0_rad_s(&self) -> f64 {
        self.env.initial_orbit().omega_rad_s
    }

    /// The paper's equilibrium (Eq. 8) at separation `rho0_m` with Omega = [`Self::omega0_rad_s`],
    /// plus `offsets` [d_theta1, d_theta2, d_rho, d_u1, d_u2, d_u3]; as the plant's
    /// `equilibria::initial_state` forms it.
    pub fn equilibrium_relative_state(&self, rho0_m: f64, offsets: &[f64; 6]) -> [f64; 6] {
        let x = [0.0, 0.0, rho0_m, 0.0, self.omega0_rad_s() * rho0_m, 0.0];
        core::array::from_fn(|i| x[i] + offsets[i])
    }

    /// The 3-D state at t = 0 from a relative state `x` = [theta1, theta2, rho, u1, u2,
    /// u3] in the initial RSW frame and the attitude offsets: the centre of mass at
    /// perigee ([`Environment::initial_orbit`]), each body frame the b frame turned by
    /// its rotation vector (on the b axes), each body's inertial angular velocity
    /// Omega w plus its body-rate offset. Refused: non-finite input, a start where the
    /// model cannot be evaluated (contact, range), or offsets under a locked attitude.
    pub fn initial_state(
        &self,
        x: &[f64; 6],
        att: &AttitudeOffsets,
    ) -> Result<[f64; STATE_LEN], PlantError> {
        if let Some((index, &value)) = x.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(PlantError::NonFiniteState {
                model: MODEL,
                index,
                value,
            });
        }
        let offsets = [
            (ranges::initial::D_ATT1_RAD, att.d_att1_rad),
            (ranges::initial::D_ATT2_RAD, att.d_att2_rad),
            (ranges::initial::D_OMEGA1_RAD_S, att.d_omega1_rad_s),
            (ranges::initial::D_OMEGA2_RAD_S, att.d_omega2_rad_s),
        ];
        for (range, v) in offsets {
            let key = range.key;
            for c in v {
                range.check(c)?;
            }
            if self.locked && v != [0.0; 3] {
                return Err(ParamError::Choice {
                    key,
                    value: "non-zero",
                    allowed: "zero with truth.attitude = \"locked\"",
                    why: "a locked attitude is the b frame itself",
                }
                .into());
            }
        }
        let orbit = self.env.initial_orbit();
        let e = rsw(orbit.com_m, orbit.com_m_s)?;
        let b = b_frame(&e, x[0], x[1]);
        let mut y = [0.0; STATE_LEN];
        put3(&mut y, idx::REL, scale(b.axes[0], x[2]));
        put3(&mut y, idx::REL_V, b.to_inertial([x[3], x[4], x[5]]));
        put3(&mut y, idx::COM, orbit.com_m);
        put3(&mut y, idx::COM_V, orbit.com_m_s);
        let q_b = b.to_quat();
        let w_n = scale(e[2], orbit.omega_rad_s);
        for (qi, wi, d_att, d_w) in [
            (idx::Q1, idx::W1, att.d_att1_rad, att.d_omega1_rad_s),
            (idx::Q2, idx::W2, att.d_att2_rad, att.d_omega2_rad_s),
        ] {
            let q = quat_mul(q_b, quat_from_rotvec(d_att));
            let frame = Frame::from_quat(q);
            y[qi..qi + 4].copy_from_slice(&q);
            put3(&mut y, wi, add(frame.to_frame(w_n), d_w));
        }
        self.deriv(&y, self.params.mu_bar_am2)?;
        Ok(y)
    }

    fn body(&self, y: &[f64; STATE_LEN], qi: usize, wi: usize) -> Result<Body, PlantError> {
        let q = quat_normalized(q4(y, qi)).ok_or_else(|| zero_quaternion(qi))?;
        let frame = Frame::from_quat(q);
        let w_b = v3(y, wi);
        Ok(Body {
            frame,
            w_b,
            w_n: frame.to_inertial(w_b),
        })
    }

    /// The body x axes and inertial angular velocities the interaction sees.
    fn pin_bodies(&self, y: &[f64; STATE_LEN]) -> Result<(V3, V3, V3, V3), PlantError> {
        let rel = v3(y, idx::REL);
        if self.locked {
            let rho = norm(rel);
            if rho.is_nan() || rho <= 0.0 {
                return Err(degenerate(
                    "frozen-image |rho| (state 0..3)",
                    rho,
                    "a locked attitude is along rho",
                ));
            }
            let x = scale(rel, 1.0 / rho);
            let w = scale(cross(x, v3(y, idx::REL_V)), 1.0 / rho);
            Ok((x, x, w, w))
        } else {
            let b1 = self.body(y, idx::Q1, idx::W1)?;
            let b2 = self.body(y, idx::Q2, idx::W2)?;
            Ok((b1.frame.axes[0], b2.frame.axes[0], b1.w_n, b2.w_n))
        }
    }

    /// The internal wrench on craft 1 with body x axes `x1`, `x2` and inertial angular
    /// velocities `w1_n`, `w2_n`, dipole `mu_am2`. Errors: the magnet at or behind the
    /// plane (reported as contact, with rho the on-axis equivalent delta1 + delta2 +
    /// gap), or a gap beyond `s_max_m`.
    #[allow(clippy::too_many_arguments)]
    fn wrench_of(
        &self,
        rel: V3,
        rel_v: V3,
        x1: V3,
        x2: V3,
        w1_n: V3,
        w2_n: V3,
        mu_am2: f64,
    ) -> Result<Wrench, PlantError> {
        let p = &self.params;
        let lever1 = scale(x1, p.delta1_m);
        // The magnet relative to the plane point P2 - delta2 x2: -rho + delta1 x1 + delta2 x2.
        let r = axpy(sub(lever1, rel), p.delta2_m, x2);
        let n = scale(x2, -1.0);
        let gap = dot(r, n);
        if gap.is_nan() || gap <= 0.0 {
            return Err(PlantError::Contact {
                rho_m: p.contact_rho_m() + gap,
                contact_rho_m: p.contact_rho_m(),
            });
        }
        if gap > p.s_max_m {
            return Err(PlantError::OutOfModelRange {
                s_m: gap,
                s_max_m: p.s_max_m,
            });
        }
        let mu_fc = match self.frozen {
            FrozenDipole::Commanded => mu_am2,
            FrozenDipole::Fixed { mu_fc_am2 } => mu_fc_am2,
        };
        let m = scale(x1, mu_am2);
        let im = pin::images(r, n, m, mu_fc, p.d0_m);
        // Velocity of the magnet point on craft 1 minus that of craft 2's body point there.
        let lever2 = sub(lever1, rel);
        let v_rel = add(
            sub(cross(w1_n, lever1), rel_v),
            scale(cross(w2_n, lever2), -1.0),
        );
        Ok(Wrench {
            force_n: axpy(im.force_n, -p.damping_n_s_m, v_rel),
            couple_n_m: axpy(im.couple_n_m, -self.c_rot, sub(w1_n, w2_n)),
            gap_m: gap,
            // Only telemetry needs it: formed by `wrench` and `outputs`, not in the right-hand side.
            lateral_m: f64::NAN,
        })
    }

    /// The internal wrench on craft 1 at state `y` with dipole `mu_am2` (craft 2 takes
    /// -F at the magnet and -couple); errors as [`Self::deriv`].
    pub fn wrench(&self, y: &[f64; STATE_LEN], mu_am2: f64) -> Result<Wrench, PlantError> {
        check_finite(y)?;
        let (x1, x2, w1, w2) = self.pin_bodies(y)?;
        let mut w = self.wrench_of(v3(y, idx::REL), v3(y, idx::REL_V), x1, x2, w1, w2, mu_am2)?;
        w.lateral_m = self.outputs(y)?.lateral_m;
        Ok(w)
    }

    /// dy/dt at state `y` with the coil's dipole `mu_am2` (A m^2) held.
    ///
    /// Errors (never panics): a non-finite state or dipole, a zero quaternion or
    /// rho, the magnet at or behind the plane, a gap beyond `s_max_m`.
    pub fn deriv(&self, y: &[f64; STATE_LEN], mu_am2: f64) -> Result<[f64; STATE_LEN], PlantError> {
        check_finite(y)?;
        if !mu_am2.is_finite() {
            return Err(PlantError::NonFiniteDipole { value_am2: mu_am2 });
        }
        let p = &self.params;
        let (a, b) = (self.frac1, self.frac2);
        let rel = v3(y, idx::REL);
        let rel_v = v3(y, idx::REL_V);
        let com = v3(y, idx::COM);
        let com_v = v3(y, idx::COM_V);
        let r1 = axpy(com, -b, rel);
        let r2 = axpy(com, a, rel);
        // |R1|, |R2| once: gravity, J2, the gravity gradient and the atmosphere all use them.
        let r_sq = [dot(r1, r1), dot(r2, r2)];
        let r_norm = [libm::sqrt(r_sq[0]), libm::sqrt(r_sq[1])];
        let mut out = [0.0; STATE_LEN];
        put3(&mut out, idx::REL, rel_v);
        put3(&mut out, idx::COM, com_v);

        // The internal force on craft 1, and (free attitude) both bodies' rotation.
        let mut f1 = [0.0; 3];
        if self.locked {
            if self.flux {
                let (x1, x2, w1, w2) = self.pin_bodies(y)?;
                f1 = self.wrench_of(rel, rel_v, x1, x2, w1, w2, mu_am2)?.force_n;
            }
        } else {
            let bodies = [
                self.body(y, idx::Q1, idx::W1)?,
                self.body(y, idx::Q2, idx::W2)?,
            ];
            let mut torque_n = [[0.0; 3]; 2];
            if self.flux {
                let w = self.wrench_of(
                    rel,
                    rel_v,
                    bodies[0].frame.axes[0],
                    bodies[1].frame.axes[0],
                    bodies[0].w_n,
                    bodies[1].w_n,
                    mu_am2,
                )?;
                f1 = w.force_n;
                let lever1 = scale(bodies[0].frame.axes[0], p.delta1_m);
                let lever2 = sub(lever1, rel);
                // Craft 1 about P1: the couple and F at the magnet; craft 2 about P2: the
                // opposites at the same point, so the pair's angular momentum is kept.
                torque_n[0] = add(w.couple_n_m, cross(lever1, f1));
                torque_n[1] = sub(scale(w.couple_n_m, -1.0), cross(lever2, f1));
            }
            let positions = [r1, r2];
            for (k, (body, (qi, wi))) in bodies
                .iter()
                .zip([(idx::Q1, idx::W1), (idx::Q2, idx::W2)])
                .enumerate()
            {
                let inertia = self.inertia[k];
                let inv_i = self.inv_inertia[k];
                let mut t_b = body.frame.to_frame(torque_n[k]);
                if self.env.central_gravity() {
                    // Gravity gradient about the centre of mass: 3 mu / r^5 (r_B x I r_B).
                    let r_b = body.frame.to_frame(positions[k]);
                    let k_gg = 3.0 * self.env.mu_m3_s2() / (r_sq[k] * r_sq[k] * r_norm[k]);
                    let ir = [
                        inertia[0] * r_b[0],
                        inertia[1] * r_b[1],
                        inertia[2] * r_b[2],
                    ];
                    t_b = axpy(t_b, k_gg, cross(r_b, ir));
                }
                let w = body.w_b;
                let iw = [inertia[0] * w[0], inertia[1] * w[1], inertia[2] * w[2]];
                let gyro = cross(w, iw);
                for j in 0..3 {
                    out[wi + j] = (t_b[j] - gyro[j]) * inv_i[j];
                }
                let q = q4(y, qi);
                let qd = quat_mul(q, [0.0, w[0], w[1], w[2]]);
                for j in 0..4 {
                    out[qi + j] = 0.5 * qd[j];
                }
            }
        }

        // Translation: the internal force on the relative coordinate, then the
        // environment's difference and mass-weighted mean.
        let mut acc_rel = scale(f1, -self.inv_mu_red);
        let mut acc_com = [0.0; 3];
        if self.env.central_gravity() {
            let mu = self.env.mu_m3_s2();
            let sum = axpy(scale(com, 2.0), a - b, rel);
            let d12 = -dot(rel, sum);
            let (inv_r1_3, inv_r2_3, diff) = inv_cubes(r_sq[0], r_sq[1], r_norm[0], r_norm[1], d12);
            acc_rel = axpy(acc_rel, -mu, axpy(scale(rel, inv_r2_3), diff, r1));
            acc_com = axpy(
                axpy(acc_com, -mu * a * inv_r1_3, r1),
                -mu * b * inv_r2_3,
                r2,
            );
        }
        if self.env.j2_on() {
            let g1 = self.env.j2_accel_known(r1, r_sq[0], r_norm[0]);
            let g2 = self.env.j2_accel_known(r2, r_sq[1], r_norm[1]);
            acc_rel = add(acc_rel, sub(g2, g1));
            acc_com = axpy(axpy(acc_com, a, g1), b, g2);
        }
        if self.env.drag_on() {
            let [d1, d2] = self.env.drag_pair_m_s2(
                [r1, r2],
                r_norm,
                [axpy(com_v, -b, rel_v), axpy(com_v, a, rel_v)],
            );
            acc_rel = add(acc_rel, sub(d2, d1));
            acc_com = axpy(axpy(acc_com, a, d1), b, d2);
        }
        put3(&mut out, idx::REL_V, acc_rel);
        put3(&mut out, idx::COM_V, acc_com);
        Ok(out)
    }

    /// The telemetry quantities at state `y` (geometry only: no dipole needed).
    pub fn outputs(&self, y: &[f64; STATE_LEN]) -> Result<Outputs, PlantError> {
        check_finite(y)?;
        let p = &self.params;
        let rel = v3(y, idx::REL);
        let (x1, x2, _, _) = self.pin_bodies(y)?;
        let r = axpy(sub(scale(x1, p.delta1_m), rel), p.delta2_m, x2);
        let (gap_m, lateral_m) = pin::gap_and_lateral_m(r, scale(x2, -1.0));
        let (att1_rad, att2_rad) = if self.locked {
            ([0.0; 3], [0.0; 3])
        } else {
            let (_, _, _, b) = angles_and_b(y)?;
            let qb_conj = quat_conj(b.to_quat());
            let rel_att = |qi: usize| -> Result<V3, PlantError> {
                let q = quat_normalized(q4(y, qi)).ok_or_else(|| zero_quaternion(qi))?;
                Ok(rotvec_from_quat(quat_mul(qb_conj, q)))
            };
            (rel_att(idx::Q1)?, rel_att(idx::Q2)?)
        };
        Ok(Outputs {
            att1_rad,
            att2_rad,
            gap_m,
            lateral_m,
            com_m: v3(y, idx::COM),
            rel_m: rel,
        })
    }

    /// The pair's angular momentum about its centre of mass, inertial, in kg m^2/s:
    /// mu_red rho x rho_dot plus each body's I omega (free attitude only: a locked
    /// body's rotation is prescribed, not a state).
    pub fn angular_momentum_about_com(&self, y: &[f64; STATE_LEN]) -> Result<V3, PlantError> {
        check_finite(y)?;
        let mut l = scale(cross(v3(y, idx::REL), v3(y, idx::REL_V)), self.mu_red_kg);
        if !self.locked {
            for (k, (qi, wi)) in [(idx::Q1, idx::W1), (idx::Q2, idx::W2)]
                .into_iter()
                .enumerate()
            {
                let body = self.body(y, qi, wi)?;
                let i = self.inertia[k];
                let w = body.w_b;
                l = add(
                    l,
                    body.frame
                        .to_inertial([i[0] * w[0], i[1] * w[1], i[2] * w[2]]),
                );
            }
        }
        Ok(l)
    }

    /// The pair's energy relative to its centre of mass's kinetic energy, in joules:
    /// mu_red |rho_dot|^2 / 2, rotation (free attitude), the images' U with dipole
    /// `mu_am2` held (when flux pinning is on) and m1 V(R1) + m2 V(R2) of the
    /// environment's gravity. Conserved with C = 0, a held dipole and no drag; the
    /// centre of mass's own M |V|^2 / 2 is left to the caller ([`Self::com_kinetic_j`])
    /// because at 1e9 J it would hide the rest's digits.
    pub fn energy_j(&self, y: &[f64; STATE_LEN], mu_am2: f64) -> Result<f64, PlantError> {
        check_finite(y)?;
        let p = &self.params;
        let rel = v3(y, idx::REL);
        let rel_v = v3(y, idx::REL_V);
        let mut e = 0.5 * self.mu_red_kg * dot(rel_v, rel_v);
        if !self.locked {
            for (k, (qi, wi)) in [(idx::Q1, idx::W1), (idx::Q2, idx::W2)]
                .into_iter()
                .enumerate()
            {
                let w = self.body(y, qi, wi)?.w_b;
                let i = self.inertia[k];
                e += 0.5 * (i[0] * w[0] * w[0] + i[1] * w[1] * w[1] + i[2] * w[2] * w[2]);
            }
        }
        if self.flux {
            let (x1, x2, _, _) = self.pin_bodies(y)?;
            let r = axpy(sub(scale(x1, p.delta1_m), rel), p.delta2_m, x2);
            let mu_fc = match self.frozen {
                FrozenDipole::Commanded => mu_am2,
                FrozenDipole::Fixed { mu_fc_am2 } => mu_fc_am2,
            };
            e += pin::potential_j(r, scale(x2, -1.0), scale(x1, mu_am2), mu_fc, p.d0_m);
        }
        let com = v3(y, idx::COM);
        let r1 = axpy(com, -self.frac2, rel);
        let r2 = axpy(com, self.frac1, rel);
        e += p.m1_kg * self.env.potential_j_kg(r1) + p.m2_kg * self.env.potential_j_kg(r2);
        Ok(e)
    }

    /// The centre of mass's kinetic energy M |V|^2 / 2, in joules.
    pub fn com_kinetic_j(&self, y: &[f64; STATE_LEN]) -> f64 {
        let v = v3(y, idx::COM_V);
        0.5 * self.params.total_mass_kg() * dot(v, v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::truth::Truth;

    fn model(cfg: FrozenImageConfig, env: EnvironmentConfig) -> FrozenImageTruth {
        FrozenImageTruth::new(FormationParams::default(), &cfg, &env).unwrap()
    }

    /// The initial state maps back through the sensor derivation, the attitude
    /// offsets come back as the outputs' rotation vectors, and the bodies turn at Omega w.
    #[test]
    fn initial_state_round_trips_through_sensors_and_outputs() {
        let m = model(FrozenImageConfig::default(), EnvironmentConfig::default());
        let x = [0.01, -0.02, 0.66, 1e-5, 7e-4, -2e-5];
        let att = AttitudeOffsets {
            d_att1_rad: [0.01, -0.02, 0.03],
            d_att2_rad: [-0.005, 0.0, 0.02],
            d_omega1_rad_s: [1e-4, 0.0, -2e-4],
            d_omega2_rad_s: [0.0, 3e-4, 0.0],
        };
        let y = m.initial_state(&x, &att).unwrap();
        let back = relative_state(&y).unwrap();
        for i in 0..6 {
            assert!(
                (back[i] - x[i]).abs() < 1e-15,
                "{i}: {} vs {}",
                back[i],
                x[i]
            );
        }
        let out = m.outputs(&y).unwrap();
        assert!(
            norm(sub(out.att1_rad, att.d_att1_rad)) < 1e-15,
            "{:?}",
            out.att1_rad
        );
        assert!(
            norm(sub(out.att2_rad, att.d_att2_rad)) < 1e-15,
            "{:?}",
            out.att2_rad
        );
        // Inertial angular velocity minus the body offset is Omega w.
        let orbit = m.environment().initial_orbit();
        let body = m.body(&y, idx::Q1, idx::W1).unwrap();
        let w_n = body.frame.to_inertial(sub(body.w_b, att.d_omega1_rad_s));
        assert!(norm(sub(w_n, scale(orbit.normal, orbit.omega_rad_s))) < 1e-18);
        // Omega is the mean motion of the paper's circular orbit, to the bit.
        let t = Truth::new(FormationParams::default()).unwrap();
        assert_eq!(m.omega0_rad_s(), t.omega_rad_s());
    }

    /// Eq. 1 of truth.rs (damping included) is the locked, commanded model's force.
    #[test]
    fn locked_commanded_force_is_eq1_with_damping() {
        let m = model(
            FrozenImageConfig {
                attitude: AttitudeMode::Locked,
                ..Default::default()
            },
            EnvironmentConfig::default(),
        );
        let t = Truth::new(FormationParams::default()).unwrap();
        for (rho, u1) in [(0.6201, 0.0), (0.63, 1e-4), (0.7, -3e-4), (0.65, 2e-3)] {
            let x = [0.02, -0.01, rho, u1, 7e-4, 1e-5];
            let y = m.initial_state(&x, &AttitudeOffsets::default()).unwrap();
            let w = m.wrench(&y, 0.2212).unwrap();
            let (_, _, _, b) = angles_and_b(&y).unwrap();
            let f = dot(w.force_n, b.axes[0]);
            let eq1 = t.flux_force_n(rho, u1, 0.2212).unwrap();
            // Relative to the repulsive term (the two terms cancel near the near root)
            // plus the damping force C |u1| (C = 1 N s/m).
            let s = rho - 0.6;
            let k = 3.0 * interfaces::MU0_H_M * 0.2212 * 0.2212 / (2.0 * core::f64::consts::PI);
            let scale_n = k / (16.0 * s * s * s * s) + u1.abs();
            assert!((f - eq1).abs() < 1e-14 * scale_n, "{f:e} vs {eq1:e}");
            assert!(norm(axpy(w.force_n, -f, b.axes[0])) < 1e-18);
            assert!((w.gap_m - (rho - 0.6)).abs() < 1e-15 && w.lateral_m < 1e-15);
        }
    }

    /// d f / d mu at the far root, fixed frozen dipole (mu_fc = mu_bar) against the
    /// paper's reading (both terms ~ mu^2): 0.43 of the design authority, by central
    /// differences of the model's own force, against the closed-form ratio
    /// (mu_bar/(s+d0)^4 - 2 mu_bar/(16 s^4)) / (2 mu_bar/(s+d0)^4 - 2 mu_bar/(16 s^4)).
    #[test]
    fn fixed_frozen_dipole_keeps_043_of_the_authority_at_far() {
        let p = FormationParams::default();
        let (_near, far) = crate::truth::tests::table1_roots(&Truth::new(p).unwrap());
        let mut slope = [0.0; 2];
        for (k, frozen) in [
            FrozenDipole::Commanded,
            FrozenDipole::Fixed {
                mu_fc_am2: p.mu_bar_am2,
            },
        ]
        .into_iter()
        .enumerate()
        {
            let m = model(
                FrozenImageConfig {
                    frozen_dipole: frozen,
                    attitude: AttitudeMode::Locked,
                    ..Default::default()
                },
                EnvironmentConfig::default(),
            );
            let y = m
                .initial_state(
                    &m.equilibrium_relative_state(far, &[0.0; 6]),
                    &AttitudeOffsets::default(),
                )
                .unwrap();
            let h = 1e-6;
            let f = |mu: f64| norm(m.wrench(&y, mu).unwrap().force_n);
            slope[k] = (f(p.mu_bar_am2 + h) - f(p.mu_bar_am2 - h)) / (2.0 * h);
        }
        let s = far - 0.6;
        let (t1, t2) = (
            1.0 / libm::pow(s + 0.02, 4.0),
            2.0 / (16.0 * libm::pow(s, 4.0)),
        );
        let closed = (t1 - t2) / (2.0 * t1 - t2);
        let ratio = slope[1] / slope[0];
        println!("df/dmu at far: fixed / commanded = {ratio:.6} (closed form {closed:.6})");
        assert!((ratio - closed).abs() < 1e-6 && (ratio - 0.43).abs() < 0.005);
    }

    /// At the field-cooled pose (gap d0 on the axis, commanded), craft 1 turned by a
    /// small angle about b2 or b3 is turned back (the couple and the lateral force's
    /// lever arm both restore), and craft 2 takes the opposite torque about P2 plus
    /// rho x F, so the pair's angular momentum rate is zero.
    #[test]
    fn turned_craft_at_the_field_cooled_pose_is_turned_back() {
        let m = model(
            FrozenImageConfig {
                damping_rot_n_m_s_rad: 0.0,
                ..Default::default()
            },
            EnvironmentConfig {
                central_gravity: false,
                ..Default::default()
            },
        );
        let rho_fc = 0.6 + 0.02;
        for (j, th) in [(1usize, 0.01), (2, -0.02)] {
            let mut d_att = [0.0; 3];
            d_att[j] = th;
            let y = m
                .initial_state(
                    &[0.0, 0.0, rho_fc, 0.0, 0.0, 0.0],
                    &AttitudeOffsets {
                        d_att1_rad: d_att,
                        ..Default::default()
                    },
                )
                .unwrap();
            // Zero rates so the derivative is the torque alone.
            let mut y0 = y;
            put3(&mut y0, idx::W1, [0.0; 3]);
            put3(&mut y0, idx::W2, [0.0; 3]);
            let dy = m.deriv(&y0, 0.2212).unwrap();
            let i1 = m.inertia_kg_m2()[0];
            // Body axis j of craft 1 is b_j turned by th about b_j itself: the same axis.
            let tau_j = dy[idx::W1 + j] * i1[j];
            println!(
                "craft 1 turned {th} rad about b{}: torque {tau_j:e} N m",
                j + 1
            );
            assert!(tau_j * th < 0.0, "not restoring: {tau_j:e}");
            // Total angular momentum rate about the CoM: mu_red rho x rho_ddot + both torques.
            let b1 = m.body(&y0, idx::Q1, idx::W1).unwrap();
            let b2 = m.body(&y0, idx::Q2, idx::W2).unwrap();
            let i2 = m.inertia_kg_m2()[1];
            let t1 = b1
                .frame
                .to_inertial(core::array::from_fn(|k| dy[idx::W1 + k] * i1[k]));
            let t2 = b2
                .frame
                .to_inertial(core::array::from_fn(|k| dy[idx::W2 + k] * i2[k]));
            let orb = scale(
                cross(v3(&y0, idx::REL), v3(&dy, idx::REL_V)),
                m.reduced_mass_kg(),
            );
            let ldot = add(add(orb, t1), t2);
            assert!(norm(ldot) < 1e-14 * tau_j.abs(), "dL/dt {ldot:?}");
        }
    }

    #[test]
    fn bad_configuration_is_refused_by_key() {
        let p = FormationParams::default();
        let env = EnvironmentConfig::default();
        let cases: [(FrozenImageConfig, &str); 4] = [
            (
                FrozenImageConfig {
                    inertia1_kg_m2: Some([1.0, -1.0, 1.0]),
                    ..Default::default()
                },
                "truth.inertia1_kg_m2",
            ),
            (
                FrozenImageConfig {
                    inertia2_kg_m2: Some([1.0, 1.0, 3.0]),
                    ..Default::default()
                },
                "truth.inertia2_kg_m2",
            ),
            (
                FrozenImageConfig {
                    frozen_dipole: FrozenDipole::Fixed { mu_fc_am2: 0.0 },
                    ..Default::default()
                },
                "truth.mu_fc_am2",
            ),
            (
                FrozenImageConfig {
                    damping_rot_n_m_s_rad: -1.0,
                    ..Default::default()
                },
                "truth.damping_rot_n_m_s_rad",
            ),
        ];
        for (cfg, key) in cases {
            let e = FrozenImageTruth::new(p, &cfg, &env).unwrap_err();
            assert!(e.to_string().contains(key), "{e}");
        }
        let locked = model(
            FrozenImageConfig {
                attitude: AttitudeMode::Locked,
                ..Default::default()
            },
            env,
        );
        let e = locked
            .initial_state(
                &[0.0, 0.0, 0.7, 0.0, 7e-4, 0.0],
                &AttitudeOffsets {
                    d_omega2_rad_s: [0.0, 1e-3, 0.0],
                    ..Default::default()
                },
            )
            .unwrap_err();
        assert!(e.to_string().contains("initial.d_omega2_rad_s"), "{e}");
        // A magnet behind the plane: contact, by name; NaN: the index.
        let free = model(FrozenImageConfig::default(), env);
        let e = free
            .initial_state(
                &[0.0, 0.0, 0.59, 0.0, 0.0, 0.0],
                &AttitudeOffsets::default(),
            )
            .unwrap_err();
        assert!(e.to_string().contains("contact"), "{e}");
        let mut y = free
            .initial_state(
                &[0.0, 0.0, 0.7, 0.0, 7e-4, 0.0],
                &AttitudeOffsets::default(),
            )
            .unwrap();
        y[idx::W2 + 1] = f64::NAN;
        let e = free.deriv(&y, 0.2212).unwrap_err();
        assert!(e.to_string().contains("x[24]"), "{e}");
        let e = free.deriv(&[0.0; STATE_LEN], 0.2212).unwrap_err();
        assert!(e.to_string().contains("frozen-image |q1|"), "{e}");
        let e = relative_state(&[0.0; STATE_LEN]).unwrap_err();
        assert!(e.to_string().contains("orbit plane"), "{e}");
    }

    /// The gravity-gradient torque against -dV/dtheta of MacCullagh's potential
    /// V = -mu / (2 r^3) (tr I - 3 r_hat^T I r_hat) under a small rotation of the body.
    #[test]
    fn gravity_gradient_torque_is_minus_gradient_of_maccullagh() {
        let inertia = [3.0, 4.5, 5.5];
        let m = model(
            FrozenImageConfig {
                inertia1_kg_m2: Some(inertia),
                inertia2_kg_m2: Some(inertia),
                flux_pinning: false,
                ..Default::default()
            },
            EnvironmentConfig::default(),
        );
        let att = AttitudeOffsets {
            d_att1_rad: [0.3, -0.2, 0.4],
            ..Default::default()
        };
        let y = m
            .initial_state(&[0.0, 0.0, 0.7, 0.0, 7e-4, 0.0], &att)
            .unwrap();
        // Zero rates: the derivative is the torque alone.
        let mut y0 = y;
        put3(&mut y0, idx::W1, [0.0; 3]);
        let dy = m.deriv(&y0, 0.2212).unwrap();
        let tau_b: V3 = core::array::from_fn(|j| dy[idx::W1 + j] * inertia[j]);
        let q = q4(&y0, idx::Q1);
        let r1 = axpy(v3(&y0, idx::COM), -0.5, v3(&y0, idx::REL));
        let mu = m.environment().mu_m3_s2();
        let v = |q: Quat| {
            let r_b = Frame::from_quat(q).to_frame(r1);
            let r = norm(r_b);
            let rh = scale(r_b, 1.0 / r);
            let rir = inertia[0] * rh[0] * rh[0]
                + inertia[1] * rh[1] * rh[1]
                + inertia[2] * rh[2] * rh[2];
            -mu / (2.0 * r * r * r) * (inertia.iter().sum::<f64>() - 3.0 * rir)
        };
        for j in 0..3 {
            // A small body-axis rotation q (1, e_j t / 2).
            let t = 1e-5;
            let mut e = [0.0; 3];
            e[j] = t;
            let g = -(v(quat_mul(q, quat_from_rotvec(e)))
                - v(quat_mul(q, quat_from_rotvec(scale(e, -1.0)))))
                / (2.0 * t);
            assert!(
                (g - tau_b[j]).abs() < 1e-6 * norm(tau_b),
                "{j}: -dV/dth {g:e} vs {:e}",
                tau_b[j]
            );
        }
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(400))]
        /// Any state and dipole, finite or not: the right-hand side, the sensors and the
        /// outputs return a value or an error, never a panic; a returned value is finite.
        #[test]
        fn never_panics(
            y in proptest::array::uniform26(proptest::prelude::prop_oneof![
                8 => -2.0f64..2.0,
                1 => proptest::prelude::Just(0.0),
                1 => proptest::prelude::Just(f64::NAN),
            ]),
            mu in proptest::prelude::prop_oneof![-20.0f64..20.0, proptest::prelude::Just(f64::INFINITY)],
            locked in proptest::bool::ANY,
        ) {
            let m = model(
                FrozenImageConfig {
                    attitude: if locked { AttitudeMode::Locked } else { AttitudeMode::Free },
                    ..Default::default()
                },
                EnvironmentConfig {
                    j2: true,
                    drag: Some(super::super::environment::DragConfig::with_density(1e-12)),
                    ..Default::default()
                },
            );
            let mut y = y;
            // Put the centre of mass in orbit half the time, so the gravity paths run too.
            if y[7] > 0.0 {
                y[idx::COM] += 7e6;
                y[idx::COM_V + 1] += 7.5e3;
            }
            if let Ok(dy) = m.deriv(&y, mu) {
                proptest::prop_assert!(dy.iter().all(|v| v.is_finite()));
            }
            if let Ok(x) = relative_state(&y) {
                proptest::prop_assert!(x.iter().all(|v| v.is_finite()));
            }
            let _ = m.outputs(&y);
            let _ = m.energy_j(&y, mu);
        }
    }
}
