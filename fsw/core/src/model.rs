//! The design model: the paper's nonlinear equations as the flight software
//! sees them, and the equilibrium family they define.
//!
//! This module owns Eq. 1 (the flux-pinning force and its partials), the orbit
//! rate, the gravity terms of Eqs. 5-7 evaluated without cancellation, the full
//! right-hand side of Eqs. 4-7, the equilibrium separations of Fig. 4 and the
//! dipole map mu_bar(rho) of Fig. 3. State order everywhere is
//! `[q1, q2, q3, u1, u2, u3] = [theta1 rad, theta2 rad, rho m, u1 m/s, u2 m/s, u3 m/s]`.
//!
//! Everything here is `no_std`, allocation-free and panic-free.
//!
//! ```
//! use fsw_core::model::{equilibria, omega_rad_s};
//! let p = interfaces::FormationParams::default();
//! let eq = equilibria(&p)?;
//! assert_eq!(eq.len(), 2);
//! assert!((eq.as_slice()[0].rho_m - 0.6201).abs() < 5e-5);
//! assert!((eq.as_slice()[1].rho_m - 0.7000).abs() < 5e-5);
//! assert!(omega_rad_s(&p) > 1e-3);
//! # Ok::<(), fsw_core::model::ModelError>(())
//! ```

use core::fmt;
use interfaces::{FormationParams, MU0_H_M};

/// A state vector `[theta1, theta2, rho, u1, u2, u3]` in rad, rad, m, m/s, m/s, m/s.
pub type State = [f64; 6];

/// What went wrong in the design model.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum ModelError {
    /// A parameter failed validation.
    Param(interfaces::ParamError),
    /// The surface separation s = rho - delta1 - delta2 is not positive: the spheres touch.
    Contact {
        /// The separation between centres that was asked about, in metres.
        rho_m: f64,
        /// The surface separation, in metres.
        s_m: f64,
    },
    /// No equilibrium separation exists in 0 < s <= s_max_m for this parameter set.
    NoEquilibrium {
        /// The largest surface separation searched, in metres.
        s_max_m: f64,
        /// The surface separation where u1_dot at rest comes closest to zero, in metres.
        s_min_m: f64,
        /// u1_dot at rest there (positive: nothing holds the formation), in m/s^2.
        u1_dot_min_m_s2: f64,
    },
    /// The equilibrium solver could not prove that u1_dot at rest has a single minimum
    /// (the tide's curvature beats the flux-pinning bracket's, which needs rho comparable
    /// with r_cm), so it does not guess at the roots.
    ShapeUncertified {
        /// Smallest second derivative of the tide T(rho) on the search range, in 1/(m s^2).
        tide_curvature_per_m_s2: f64,
        /// Smallest curvature of the flux-pinning term there, in 1/(m s^2).
        fp_curvature_per_m_s2: f64,
    },
    /// mu_bar(rho) does not exist at this separation (s <= d0, or the tide and the
    /// flux-pinning force point the same way).
    NoHoldingDipole {
        /// The separation between centres, in metres.
        rho_m: f64,
        /// The surface separation, in metres.
        s_m: f64,
        /// The field-cooled separation d0, in metres (mu_bar needs s > d0).
        d0_m: f64,
    },
    /// The state holds a NaN or infinity.
    NotFinite,
}

impl fmt::Display for ModelError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            ModelError::Param(e) => write!(f, "{e}"),
            ModelError::Contact { rho_m, s_m } => write!(
                f,
                "rho = {rho_m} m puts the spheres in contact (surface separation {s_m} m <= 0)"
            ),
            ModelError::NoEquilibrium {
                s_max_m,
                s_min_m,
                u1_dot_min_m_s2,
            } => {
                write!(
                    f,
                    "no equilibrium separation with 0 < s <= s_max_m = {s_max_m} m for this parameter set: \
                     u1_dot at rest stays positive, smallest {u1_dot_min_m_s2:e} m/s^2 at s = {s_min_m} m"
                )?;
                if s_min_m < s_max_m {
                    write!(f, " (mu_bar is too weak to hold any separation against the tide)")
                } else {
                    write!(f, " (it is still falling there: the range ends before the near root; raise s_max_m)")
                }
            }
            ModelError::ShapeUncertified {
                tide_curvature_per_m_s2,
                fp_curvature_per_m_s2,
            } => write!(
                f,
                "the equilibrium solver cannot prove u1_dot at rest has a single minimum: the tide's \
                 curvature {tide_curvature_per_m_s2:e} 1/(m s^2) outweighs the flux-pinning curvature \
                 {fp_curvature_per_m_s2:e} 1/(m s^2) (separations comparable with the orbit radius)"
            ),
            ModelError::NoHoldingDipole { rho_m, s_m, d0_m } => write!(
                f,
                "no dipole holds rho = {rho_m} m (surface separation {s_m} m): mu_bar exists only for s > d0 = {d0_m} m"
            ),
            ModelError::NotFinite => write!(f, "the state holds a NaN or infinite value"),
        }
    }
}

impl core::error::Error for ModelError {}

impl From<interfaces::ParamError> for ModelError {
    fn from(e: interfaces::ParamError) -> Self {
        ModelError::Param(e)
    }
}

/// Orbital mean motion Omega = sqrt(mu / r_cm^3) of the centre of mass, in rad/s.
pub fn omega_rad_s(p: &FormationParams) -> f64 {
    let r = p.r_cm_m();
    libm::sqrt(p.mu_central_m3_s2 / (r * r * r))
}

/// Reduced-mass factor M / (m1 m2) that scales the internal force in Eq. 5, in 1/kg.
pub fn inv_reduced_mass_per_kg(p: &FormationParams) -> f64 {
    p.total_mass_kg() / (p.m1_kg * p.m2_kg)
}

/// The bracket of Eq. 1, `1/(s + d0)^4 - 1/(16 s^4)`, in 1/m^4.
///
/// Written as `(s - d0)(3s + d0)(4s^2 + (s + d0)^2) / (16 s^4 (s + d0)^4)`: the
/// two terms of the printed form cancel at s = d0, a tenth of a millimetre from
/// the near equilibrium, where the printed form loses most of its digits;
/// `s - d0` itself is exact in binary floating point there (Sterbenz).
pub fn fp_bracket_per_m4(s_m: f64, d0_m: f64) -> f64 {
    let a = s_m + d0_m;
    let a2 = a * a;
    let s2 = s_m * s_m;
    (s_m - d0_m) * (3.0 * s_m + d0_m) * (4.0 * s2 + a2) / (16.0 * s2 * s2 * a2 * a2)
}

/// `1/(s + d0)^5 - 1/(16 s^5)`, in 1/m^5 (the bracket of df/drho, Appendix).
pub fn fp_bracket5_per_m5(s_m: f64, d0_m: f64) -> f64 {
    let a = s_m + d0_m;
    let a5 = a * a * a * a * a;
    let s5 = s_m * s_m * s_m * s_m * s_m;
    1.0 / a5 - 1.0 / (16.0 * s5)
}

/// Eq. 1: the flux-pinning force f(rho, rho_dot) between the spacecraft, in newtons.
///
/// Positive f pulls the two together (it acts on P1 along +b1, from P1 to P2).
pub fn fp_force_n(p: &FormationParams, rho_m: f64, rho_dot_m_s: f64, mu_fp_am2: f64) -> f64 {
    let s = rho_m - p.contact_rho_m();
    3.0 * MU0_H_M * mu_fp_am2 * mu_fp_am2 / (2.0 * core::f64::consts::PI)
        * fp_bracket_per_m4(s, p.d0_m)
        + p.damping_n_s_m * rho_dot_m_s
}

/// Partial of Eq. 1 in rho, df/drho = -6 mu0 mu^2 / pi (1/(s+d0)^5 - 1/(16 s^5)), in N/m.
pub fn fp_dforce_drho_n_m(p: &FormationParams, rho_m: f64, mu_fp_am2: f64) -> f64 {
    let s = rho_m - p.contact_rho_m();
    -6.0 * MU0_H_M * mu_fp_am2 * mu_fp_am2 / core::f64::consts::PI * fp_bracket5_per_m5(s, p.d0_m)
}

/// Partial of Eq. 1 in rho_dot: the damping coefficient C, in N s/m.
pub fn fp_dforce_drhodot_n_s_m(p: &FormationParams) -> f64 {
    p.damping_n_s_m
}

/// Partial of Eq. 1 in mu_FP, df/dmu = 3 mu0 mu / pi (bracket), in N/(A m^2).
pub fn fp_dforce_dmu_n_per_am2(p: &FormationParams, rho_m: f64, mu_fp_am2: f64) -> f64 {
    let s = rho_m - p.contact_rho_m();
    3.0 * MU0_H_M * mu_fp_am2 / core::f64::consts::PI * fp_bracket_per_m4(s, p.d0_m)
}

/// Inverse cubes of the distances of P1 and P2 to the central body, and their difference.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InverseCubes {
    /// 1 / r1^3, in 1/m^3.
    pub r1_inv3: f64,
    /// 1 / r2^3, in 1/m^3.
    pub r2_inv3: f64,
    /// 1/r2^3 - 1/r1^3, in 1/m^3, evaluated without cancellation.
    pub diff_inv3: f64,
}

/// r1^-3, r2^-3 and their difference at generalized coordinates (q1, q2, q3) (Eqs. A20-A21,
/// with the square the paper drops restored).
///
/// r1^2 = r_cm^2 - 2 r_cm (m2/M) c1 c2 q3 + (m2 q3 / M)^2, r2^2 likewise with +m1. The
/// difference 1/r2^3 - 1/r1^3 is formed from r1^2 - r2^2 = -2 r_cm c1 c2 q3 + (m2 - m1) q3^2 / M,
/// which has no cancelling terms: the naive difference of two numbers near 3e-21 loses
/// about seven digits at r_cm = 7e6 m, rho = 0.6 m.
pub fn inverse_cubes(p: &FormationParams, q1_rad: f64, q2_rad: f64, q3_m: f64) -> InverseCubes {
    let m = p.total_mass_kg();
    let r_cm = p.r_cm_m();
    let c12 = libm::cos(q1_rad) * libm::cos(q2_rad);
    let a1 = p.m2_kg / m * q3_m;
    let a2 = p.m1_kg / m * q3_m;
    let r1_sq = r_cm * r_cm - 2.0 * r_cm * a1 * c12 + a1 * a1;
    let r2_sq = r_cm * r_cm + 2.0 * r_cm * a2 * c12 + a2 * a2;
    let r1 = libm::sqrt(r1_sq);
    let r2 = libm::sqrt(r2_sq);
    // r1^2 - r2^2 without cancellation.
    let d_sq = -2.0 * r_cm * c12 * q3_m + (p.m2_kg - p.m1_kg) / m * q3_m * q3_m;
    // 1/r2^3 - 1/r1^3 = (r1^3 - r2^3) / (r1 r2)^3 = (r1 - r2)(r1^2 + r1 r2 + r2^2) / (r1 r2)^3
    let d = d_sq / (r1 + r2);
    let r1r2 = r1 * r2;
    let diff = d * (r1_sq + r1r2 + r2_sq) / (r1r2 * r1r2 * r1r2);
    InverseCubes {
        r1_inv3: 1.0 / (r1 * r1_sq),
        r2_inv3: 1.0 / (r2 * r2_sq),
        diff_inv3: diff,
    }
}

/// The surface separation s = rho - (delta1 + delta2) of a state the model can evaluate,
/// in m: the one input check of [`rhs`] and [`energy_j`] (a non-finite state or dipole,
/// or contact, s <= 0, is an error).
#[inline]
fn surface_gap_m(p: &FormationParams, x: &State, mu_fp_am2: f64) -> Result<f64, ModelError> {
    if x.iter().any(|v| !v.is_finite()) || !mu_fp_am2.is_finite() {
        return Err(ModelError::NotFinite);
    }
    let s = x[2] - p.contact_rho_m();
    if s <= 0.0 {
        return Err(ModelError::Contact {
            rho_m: x[2],
            s_m: s,
        });
    }
    Ok(s)
}

/// Eqs. 4-7: the full nonlinear right-hand side dx/dt of the design model, with the dipole held.
///
/// Returns [`ModelError::NotFinite`] for a non-finite state and [`ModelError::Contact`]
/// when the spheres touch; never panics.
pub fn rhs(p: &FormationParams, x: &State, mu_fp_am2: f64) -> Result<State, ModelError> {
    surface_gap_m(p, x, mu_fp_am2)?;
    let [q1, q2, q3, u1, u2, u3] = *x;
    let om = omega_rad_s(p);
    let mu = p.mu_central_m3_s2;
    let m = p.total_mass_kg();
    let r_cm = p.r_cm_m();
    let (s1, c1) = (libm::sin(q1), libm::cos(q1));
    let (s2, c2) = (libm::sin(q2), libm::cos(q2));
    let t2 = s2 / c2;
    let ic = inverse_cubes(p, q1, q2, q3);
    let f = fp_force_n(p, q3, u1, mu_fp_am2);
    // Eq. 4
    let q1d = u2 / (c2 * q3) - om;
    let q2d = u3 / q3;
    let q3d = u1;
    // Eqs. 5-7
    let u1d = (u2 * u2 + u3 * u3) / q3
        - mu * (r_cm * c1 * c2 * ic.diff_inv3
            + q3 / m * (p.m1_kg * ic.r2_inv3 + p.m2_kg * ic.r1_inv3))
        - inv_reduced_mass_per_kg(p) * f;
    let u2d = -(u1 - t2 * u3) * u2 / q3 + mu * r_cm * s1 * ic.diff_inv3;
    let u3d = -(u1 * u3 + t2 * u2 * u2) / q3 + mu * r_cm * c1 * s2 * ic.diff_inv3;
    Ok([q1d, q2d, q3d, u1d, u2d, u3d])
}

/// The tidal (gravity-gradient plus centrifugal) specific force on the separation at
/// q1 = q2 = 0, u = [0, Omega rho, 0], in m/s^2: Eq. 5 without the flux-pinning term.
pub fn tidal_accel_m_s2(p: &FormationParams, rho_m: f64) -> f64 {
    let om = omega_rad_s(p);
    let ic = inverse_cubes(p, 0.0, 0.0, rho_m);
    let m = p.total_mass_kg();
    om * om * rho_m
        - p.mu_central_m3_s2
            * (p.r_cm_m() * ic.diff_inv3
                + rho_m / m * (p.m1_kg * ic.r2_inv3 + p.m2_kg * ic.r1_inv3))
}

/// u1_dot of Eq. 5 at the equilibrium-type point q1 = q2 = 0, u = [0, Omega rho, 0] with
/// dipole `mu_fp_am2`, in m/s^2: the curve of Fig. 4, whose zeros are the equilibria.
pub fn u1_dot_at_rest_m_s2(p: &FormationParams, rho_m: f64, mu_fp_am2: f64) -> f64 {
    tidal_accel_m_s2(p, rho_m) - inv_reduced_mass_per_kg(p) * fp_force_n(p, rho_m, 0.0, mu_fp_am2)
}

/// Fig. 3: the dipole mu_bar that makes rho an equilibrium separation, in A m^2.
///
/// It exists only where the flux-pinning bracket and the tide have the same sign,
/// i.e. for s > d0 (the bracket has a zero, and mu_bar a pole, at s = d0).
pub fn mu_bar_am2(p: &FormationParams, rho_m: f64) -> Result<f64, ModelError> {
    holding_dipole_am2(p, rho_m, 0.0)
}

/// The dipole that keeps u1_dot = 0 at separation rho while it changes at `rho_dot_m_s`
/// (q1 = q2 = 0, u2 = Omega rho), in A m^2: mu_bar of Fig. 3 when rho_dot = 0. Moving
/// outward the damping C rho_dot takes over part of the tide's work, so less dipole is
/// needed; none at all once C rho_dot reaches the tidal force (then an error).
pub fn holding_dipole_am2(
    p: &FormationParams,
    rho_m: f64,
    rho_dot_m_s: f64,
) -> Result<f64, ModelError> {
    let s = rho_m - p.contact_rho_m();
    if !(rho_m.is_finite() && rho_dot_m_s.is_finite()) {
        return Err(ModelError::NotFinite);
    }
    if s <= 0.0 {
        return Err(ModelError::Contact { rho_m, s_m: s });
    }
    let k = 3.0 * MU0_H_M / (2.0 * core::f64::consts::PI) * fp_bracket_per_m4(s, p.d0_m);
    let force_n =
        tidal_accel_m_s2(p, rho_m) / inv_reduced_mass_per_kg(p) - p.damping_n_s_m * rho_dot_m_s;
    let mu2 = force_n / k;
    if mu2.is_nan() || mu2 <= 0.0 || !mu2.is_finite() {
        return Err(ModelError::NoHoldingDipole {
            rho_m,
            s_m: s,
            d0_m: p.d0_m,
        });
    }
    Ok(libm::sqrt(mu2))
}

/// Potential of the conservative part of Eq. 1, V_fp(s) with dV_fp/ds = f_cons, in joules:
/// 3 mu0 mu^2 / (2 pi) (1/(48 s^3) - 1/(3 (s + d0)^3)).
pub fn fp_potential_j(p: &FormationParams, s_m: f64, mu_fp_am2: f64) -> f64 {
    let k = 3.0 * MU0_H_M * mu_fp_am2 * mu_fp_am2 / (2.0 * core::f64::consts::PI);
    let sd = s_m + p.d0_m;
    k * (1.0 / (48.0 * s_m * s_m * s_m) - 1.0 / (3.0 * sd * sd * sd))
}

/// `(1 + x)^(-1/2) - 1 + x/2`, without the cancellation of the printed form for small x
/// (it is second order in x, and x ~ 1e-7 here).
fn inv_sqrt_second_order(x: f64) -> f64 {
    let y = libm::sqrt(1.0 + x);
    x * x * (y + 2.0) / (2.0 * y * (1.0 + y) * (1.0 + y))
}

/// The Jacobi-like energy integral J of the relative motion of Eqs. 4-7 with the dipole
/// `mu_fp_am2` held, in joules: constant along the motion when C = 0, and dJ/dt = -C u1^2
/// otherwise, so a formation below a saddle of J stays on its side while the dipole is
/// held (the safe mode's certificate rests on this).
///
/// J = mu_red |v_rel|^2 / 2 - mu_red (Omega rho c2)^2 / 2 + V_g + V_fp, with
/// v_rel = u1 b1 + (u2 - Omega rho c2) b2 + u3 b3 and V_g = -mu m1/r1 - mu m2/r2 less its
/// constant -mu M / r_cm, formed without cancellation through `x_i = r_i^2 / r_cm^2 - 1`.
/// The same formula as the plant's truth model (written there independently).
///
/// Errors: a non-finite state or dipole, contact (s <= 0).
pub fn energy_j(p: &FormationParams, x: &State, mu_fp_am2: f64) -> Result<f64, ModelError> {
    let s = surface_gap_m(p, x, mu_fp_am2)?;
    let [q1, q2, q3, u1, u2, u3] = *x;
    let m = p.total_mass_kg();
    let mu_red = p.m1_kg * p.m2_kg / m;
    let (a, b) = (p.m1_kg / m, p.m2_kg / m);
    let omega = omega_rad_s(p);
    let r_cm = p.r_cm_m();
    let c2 = libm::cos(q2);
    let c = libm::cos(q1) * c2;
    let w2 = u2 - omega * q3 * c2;
    let kinetic = 0.5 * mu_red * (u1 * u1 + w2 * w2 + u3 * u3);
    let centrifugal = 0.5 * mu_red * (omega * q3 * c2) * (omega * q3 * c2);
    let x1 = (-2.0 * r_cm * b * c * q3 + (b * q3) * (b * q3)) / (r_cm * r_cm);
    let x2 = (2.0 * r_cm * a * c * q3 + (a * q3) * (a * q3)) / (r_cm * r_cm);
    let v_g = -(p.mu_central_m3_s2 / r_cm)
        * (p.m1_kg * inv_sqrt_second_order(x1) + p.m2_kg * inv_sqrt_second_order(x2)
            - 0.5 * mu_red * q3 * q3 / (r_cm * r_cm));
    Ok(kinetic - centrifugal + v_g + fp_potential_j(p, s, mu_fp_am2))
}

/// Capacity of [`Equilibria`]. The solver proves there are at most two roots (see
/// [`equilibria`]); the capacity is the API's, unchanged.
pub const MAX_EQUILIBRIA: usize = 8;

/// One equilibrium separation of Fig. 4 with the nominal dipole held.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Equilibrium {
    /// Separation between the centres of mass rho0, in metres.
    pub rho_m: f64,
    /// Surface separation rho0 - delta1 - delta2, in metres.
    pub s_m: f64,
    /// u2_bar = Omega rho0, in m/s.
    pub u2_m_s: f64,
    /// The dipole held there, in A m^2 (the parameter set's mu_bar).
    pub mu_bar_am2: f64,
}

impl Equilibrium {
    /// The equilibrium state x_bar = [0, 0, rho0, 0, Omega rho0, 0].
    pub fn state(&self) -> State {
        [0.0, 0.0, self.rho_m, 0.0, self.u2_m_s, 0.0]
    }
}

/// Every equilibrium separation with 0 < s <= s_max_m, sorted by rho ascending.
pub type Equilibria = heapless::Vec<Equilibrium, MAX_EQUILIBRIA>;

/// 1 / (16^(1/5) - 1): the flux-pinning bracket b(s) peaks at s = d0 times this
/// (b'(s) = 0 where (s + d0)^5 = 16 s^5). A literal, so that no `pow` runs on board;
/// a test checks it against `powf`.
const PEAK_OVER_D0: f64 = 1.349_343_516_178_726_8;
/// 16^(1/5), the ratio (s + d0) / s at the peak of b.
const FIFTH_ROOT_16: f64 = 1.741_101_126_592_248;
/// 1 / (16^(1/6) - 1): b''(s) = 0 at s = d0 times this; b is concave below it (it holds
/// the near root and the minimum of u1_dot), convex above (the far root).
const INFLECTION_OVER_D0: f64 = 1.702_414_383_919_315;

/// Newton steps (each safeguarded by bisection) before the estimate is handed to the
/// bit-exact stage; convergence takes 5-12, bisection alone at most ~64.
const MAX_NEWTON_STEPS: usize = 200;

/// u1_dot of the equilibrium condition in closed forms built for root finding: the tide
/// without square roots or cancellation, and the flux-pinning bracket with its first two
/// derivatives. Every f64 operation is software on a Cortex-M4F, so these cost a few
/// divisions where the general [`u1_dot_at_rest_m_s2`] costs three square roots.
#[derive(Debug, Clone, Copy)]
struct Shape {
    contact_m: f64,
    d0_m: f64,
    /// M/(m1 m2) 3 mu0 mu_bar^2 / (2 pi): u1_dot = T(rho) - kf b(s), in m^5/s^2.
    kf_m5_s2: f64,
    /// Omega^2, in 1/s^2.
    om2_per_s2: f64,
    mu_m3_s2: f64,
    r_cm_m: f64,
    /// m2 / M and m1 / M: P1 and P2 sit at r_cm - alpha1 rho and r_cm + alpha2 rho.
    alpha1: f64,
    alpha2: f64,
}

impl Shape {
    fn new(p: &FormationParams) -> Self {
        let m = p.total_mass_kg();
        let r = p.r_cm_m();
        Shape {
            contact_m: p.contact_rho_m(),
            d0_m: p.d0_m,
            kf_m5_s2: inv_reduced_mass_per_kg(p) * 3.0 * MU0_H_M * p.mu_bar_am2 * p.mu_bar_am2
                / (2.0 * core::f64::consts::PI),
            om2_per_s2: p.mu_central_m3_s2 / (r * r * r),
            mu_m3_s2: p.mu_central_m3_s2,
            r_cm_m: r,
            alpha1: p.m2_kg / m,
            alpha2: p.m1_kg / m,
        }
    }

    /// The tide T(rho) = Omega^2 rho + mu (1/r1^2 - 1/r2^2) and its first two derivatives.
    ///
    /// At q1 = q2 = 0 the gravity group of Eq. 5 telescopes to mu (1/r1^2 - 1/r2^2), and
    /// 1/r1^2 - 1/r2^2 = rho (2 r_cm + a2 - a1) / (r1 r2)^2 exactly (a1 + a2 = rho), which
    /// has no difference of near-equal terms. T > 0, T' > 0 and T'' increasing for all
    /// rho > 0 with r1 > 0: the facts the root count rests on.
    fn tide(&self, rho_m: f64) -> (f64, f64, f64) {
        let (a1, a2) = (self.alpha1 * rho_m, self.alpha2 * rho_m);
        let (r1, r2) = (self.r_cm_m - a1, self.r_cm_m + a2);
        let (r1_2, r2_2) = (r1 * r1, r2 * r2);
        let (r1_3, r2_3) = (r1_2 * r1, r2_2 * r2);
        let t = self.om2_per_s2 * rho_m
            + self.mu_m3_s2 * rho_m * (2.0 * self.r_cm_m + a2 - a1) / (r1_2 * r2_2);
        let t1 = self.om2_per_s2 + 2.0 * self.mu_m3_s2 * (self.alpha1 / r1_3 + self.alpha2 / r2_3);
        let t2 = 6.0
            * self.mu_m3_s2
            * (self.alpha1 * self.alpha1 / (r1_3 * r1) - self.alpha2 * self.alpha2 / (r2_3 * r2));
        (t, t1, t2)
    }

    /// The bracket b(s) of Eq. 1 and b'(s), b''(s), in 1/m^4, 1/m^5, 1/m^6.
    ///
    /// b' = 1/(4 s^5) - 4/(s + d0)^5 cancels at its zero, the minimum of u1_dot; written as
    /// (16^(1/5) - 1)(s_peak - s)(x^4 + x^3 y + x^2 y^2 + x y^3 + y^4) / (4 s^5 x^5) with
    /// x = s + d0, y = 16^(1/5) s it does not.
    fn bracket(&self, s_m: f64) -> (f64, f64, f64) {
        let d0 = self.d0_m;
        let b = fp_bracket_per_m4(s_m, d0);
        let x = s_m + d0;
        let y = FIFTH_ROOT_16 * s_m;
        let (x2, y2) = (x * x, y * y);
        let x5 = x2 * x2 * x;
        let s2 = s_m * s_m;
        let s5 = s2 * s2 * s_m;
        let b1 = (FIFTH_ROOT_16 - 1.0)
            * (PEAK_OVER_D0 * d0 - s_m)
            * (x2 * x2 + x2 * x * y + x2 * y2 + x * y2 * y + y2 * y2)
            / (4.0 * s5 * x5);
        let b2 = 20.0 / (x5 * x) - 5.0 / (4.0 * s5 * s_m);
        (b, b1, b2)
    }

    /// u1_dot at rest as a function of the surface separation, with its first and second
    /// derivatives in s.
    fn u1_dot(&self, s_m: f64) -> (f64, f64, f64) {
        let (t, t1, t2) = self.tide(self.contact_m + s_m);
        let (b, b1, b2) = self.bracket(s_m);
        (
            t - self.kf_m5_s2 * b,
            t1 - self.kf_m5_s2 * b1,
            t2 - self.kf_m5_s2 * b2,
        )
    }
}

/// The zeros of u1_dot at q1 = q2 = 0, u = [0, Omega rho, 0] with mu = mu_bar (Fig. 4).
///
/// The shape of u1_dot(s) = T(rho) - kf b(s) (s = rho - delta1 - delta2, T the tide,
/// b the bracket of Eq. 1) gives the brackets, so nothing is scanned:
/// - for 0 < s <= d0, b <= 0 < T, so u1_dot > 0: no root below d0;
/// - b rises to its peak at s_peak = 1.349 d0 and falls after, so for s > s_peak
///   u1_dot' = T' - kf b' > 0;
/// - on [d0, s_peak] u1_dot is convex (kf |b''| beats the tide's curvature T'': checked,
///   else [`ModelError::ShapeUncertified`]), so u1_dot' vanishes once there, at s_min.
///
/// Hence u1_dot falls to a single minimum at s_min and rises after: at most two roots, the
/// near one in [d0, s_min] and the far one in [s_min, s_max], however close together.
/// Each is found by Newton's method safeguarded by bisection on the closed forms of
/// `Shape`, then settled on the exact residual [`u1_dot_at_rest_m_s2`]: bisected to two
/// adjacent floating-point numbers of rho with a sign change between them, and the one of
/// the two with the smaller |residual| is returned (ties to the smaller rho). That is the
/// rule the earlier 20 000-point scan ended with, so the roots are the same numbers bit for
/// bit wherever the residual changes sign once between neighbouring floats (every root of
/// the paper's set and of the dispersed test set). Two roots closer than two floats of rho
/// are one tangent root and are reported once.
///
/// About 30 residual evaluations in all, no `pow`, no allocation, no panic; a parameter set
/// without a root in range gives [`ModelError::NoEquilibrium`] with where u1_dot came
/// closest to zero.
pub fn equilibria(p: &FormationParams) -> Result<Equilibria, ModelError> {
    p.validate()?;
    solve_equilibria(p, &|rho_m: f64| u1_dot_at_rest_m_s2(p, rho_m, p.mu_bar_am2))
}

/// [`equilibria`] on a validated `p` with the exact residual `g(rho)` passed in (a test
/// counts its calls: they are the cost on board).
fn solve_equilibria(
    p: &FormationParams,
    g: &impl Fn(f64) -> f64,
) -> Result<Equilibria, ModelError> {
    let sh = Shape::new(p);
    let c = sh.contact_m;
    let d0 = sh.d0_m;
    let s_max = p.s_max_m;
    let no_root = |s_m: f64| ModelError::NoEquilibrium {
        s_max_m: s_max,
        s_min_m: s_m,
        u1_dot_min_m_s2: g(c + s_m),
    };
    if s_max <= d0 {
        // u1_dot > 0 on all of (0, s_max]: it falls toward d0, so it is closest to 0 at s_max.
        return Err(no_root(s_max));
    }
    let s_peak = PEAK_OVER_D0 * d0;
    // Convexity on [d0, s_end]: -b'' falls and T'' rises with s, so the worst case pairs
    // -b'' at s_end with T'' at d0.
    let s_end = s_peak.min(s_max);
    let (t_d0, _, t2_d0) = sh.tide(c + d0);
    let (_, _, b2_end) = sh.bracket(s_end);
    let fp_curv = -sh.kf_m5_s2 * b2_end;
    // Within the validated ranges (rho <= 210 m, r_cm >= 1001 m, d0 <= 1 m) the margin is
    // at least 2.65 r_cm / d0 > 2000: this branch is a guard, not a path.
    let margin = fp_curv + t2_d0;
    if margin.is_nan() || margin <= 0.0 {
        // Still certain without the shape: T(rho) >= T(c + d0) and b <= b(s_peak) for s >= d0.
        let (b_peak, _, _) = sh.bracket(s_peak);
        if t_d0 > sh.kf_m5_s2 * b_peak {
            return Err(no_root(s_end));
        }
        return Err(ModelError::ShapeUncertified {
            tide_curvature_per_m_s2: t2_d0,
            fp_curvature_per_m_s2: fp_curv,
        });
    }
    let tol = |s_m: f64| (c + s_m) * (4.0 * f64::EPSILON);
    // The minimum of u1_dot: where u1_dot' (increasing on [d0, s_end]) changes sign.
    let (_, d_lo, _) = sh.u1_dot(d0);
    let (_, d_end, _) = sh.u1_dot(s_end);
    let s_min = if d_lo >= 0.0 {
        d0
    } else if d_end <= 0.0 {
        s_end
    } else {
        newton_bracketed(
            |s| {
                let (_, d1, d2) = sh.u1_dot(s);
                (d1, d2)
            },
            d0,
            s_end,
            d0,
            tol(s_end),
        )
    };
    let rho_min = c + s_min;
    let g_min = g(rho_min);
    if g_min > 0.0 {
        return Err(no_root(s_min));
    }
    let mut out = Equilibria::new();
    let fval = |s: f64| {
        let (f0, f1, _) = sh.u1_dot(s);
        (f0, f1)
    };
    // Near root: u1_dot > 0 at d0 (the bracket vanishes there), <= 0 at the minimum.
    let mut rho_lo = c + d0;
    let mut g_lo = g(rho_lo);
    if g_lo.is_nan() || g_lo <= 0.0 {
        // Only the rounding of c + d0 can bring this about; below d0, b < 0 and u1_dot > T.
        rho_lo = c + 0.5 * d0;
        g_lo = g(rho_lo);
    }
    if g_lo > 0.0 && rho_lo < rho_min {
        let s_est = newton_bracketed(
            |s| {
                let (f0, f1) = fval(s);
                (-f0, -f1)
            },
            rho_lo - c,
            s_min,
            rho_lo - c,
            tol(s_min),
        );
        let rho = settle_root(g, (rho_lo, g_lo), (rho_min, g_min), c + s_est);
        push_root(&mut out, p, rho);
    }
    // Far root: u1_dot <= 0 at the minimum, > 0 at s_max (else the far root is out of range).
    let rho_top = c + s_max;
    let g_top = g(rho_top);
    if g_top > 0.0 && rho_min < rho_top {
        // Newton from the left where u1_dot is concave (beyond b's inflection) does not
        // overshoot; the safeguard covers a far root that sits before it.
        let s0 = (INFLECTION_OVER_D0 * d0).max(s_min).min(s_max);
        let s_est = newton_bracketed(fval, s_min, s_max, s0, tol(s_max));
        let rho = settle_root(g, (rho_min, g_min), (rho_top, g_top), c + s_est);
        if out.last().is_none_or(|e| e.rho_m != rho) {
            push_root(&mut out, p, rho);
        }
    }
    if out.is_empty() {
        return Err(no_root(s_min));
    }
    Ok(out)
}

fn push_root(out: &mut Equilibria, p: &FormationParams, rho_m: f64) {
    let eq = Equilibrium {
        rho_m,
        s_m: rho_m - p.contact_rho_m(),
        u2_m_s: omega_rad_s(p) * rho_m,
        mu_bar_am2: p.mu_bar_am2,
    };
    // Two roots at most (see `equilibria`), far below the capacity.
    let _ = out.push(eq);
}

/// A root of `h` (value, derivative) in [lo, hi], where h(lo) <= 0 <= h(hi), from `x0`:
/// Newton steps, and a bisection whenever a step would leave the bracket or does not at
/// least halve the one before it (the rule of Numerical Recipes' `rtsafe`). Returns when a
/// step is below `tol_m`; an estimate only, the bit-exact answer is `settle_root`'s.
fn newton_bracketed(
    h: impl Fn(f64) -> (f64, f64),
    mut lo: f64,
    mut hi: f64,
    x0: f64,
    tol_m: f64,
) -> f64 {
    let mut x = x0;
    let mut dx_old = hi - lo;
    let mut dx = dx_old;
    let (mut f, mut df) = h(x);
    for _ in 0..MAX_NEWTON_STEPS {
        if f == 0.0 {
            return x;
        }
        if f < 0.0 {
            lo = x;
        } else {
            hi = x;
        }
        // NaN (a zero or non-finite slope) counts as leaving and as slow: bisect.
        let ends = ((x - hi) * df - f) * ((x - lo) * df - f);
        let leaves = ends.is_nan() || ends >= 0.0;
        let (twice_f, expected) = (libm::fabs(2.0 * f), libm::fabs(dx_old * df));
        let slow = expected.is_nan() || twice_f > expected;
        dx_old = dx;
        if leaves || slow {
            dx = 0.5 * (hi - lo);
            x = lo + dx;
        } else {
            dx = f / df;
            x -= dx;
        }
        if dx.is_nan() || libm::fabs(dx) <= tol_m {
            return x;
        }
        (f, df) = h(x);
    }
    x
}

/// The root of the exact residual `g` between `lo` and `hi` (rho, with g's value; g changes
/// sign between them), near the estimate `guess`: gallops from the guess to a sign change a
/// few floats wide, bisects it on the bit patterns down to two adjacent floats, and returns
/// the one with the smaller |g| (ties to the lower; an exact zero met on the way at once).
fn settle_root(g: &impl Fn(f64) -> f64, lo: (f64, f64), hi: (f64, f64), guess: f64) -> f64 {
    let ((mut lo, mut g_lo), (mut hi, mut g_hi)) = (lo, hi);
    let lo_pos = g_lo > 0.0;
    if guess > lo && guess < hi {
        let gg = g(guess);
        if gg == 0.0 {
            return guess;
        }
        let up = (gg > 0.0) == lo_pos;
        if up {
            (lo, g_lo) = (guess, gg);
        } else {
            (hi, g_hi) = (guess, gg);
        }
        // Gallop: 1, 4, 16 ... floats away from the guess until the sign flips.
        let mut step: u64 = 1;
        while hi.to_bits().saturating_sub(lo.to_bits()) > 1 {
            let t = if up {
                f64::from_bits(lo.to_bits().saturating_add(step))
            } else {
                f64::from_bits(hi.to_bits().saturating_sub(step))
            };
            if t <= lo || t >= hi {
                break;
            }
            let gt = g(t);
            if gt == 0.0 {
                return t;
            }
            if (gt > 0.0) == lo_pos {
                (lo, g_lo) = (t, gt);
                if !up {
                    break;
                }
            } else {
                (hi, g_hi) = (t, gt);
                if up {
                    break;
                }
            }
            step = step.saturating_mul(4);
        }
    }
    // rho > 0, so the bit patterns order as the numbers do and their midpoint is a float
    // between the two.
    while hi.to_bits().saturating_sub(lo.to_bits()) > 1 {
        let mid = f64::from_bits(lo.to_bits() + hi.to_bits().saturating_sub(lo.to_bits()) / 2);
        let gm = g(mid);
        if gm == 0.0 {
            return mid;
        }
        if (gm > 0.0) == lo_pos {
            (lo, g_lo) = (mid, gm);
        } else {
            (hi, g_hi) = (mid, gm);
        }
    }
    if libm::fabs(g_lo) <= libm::fabs(g_hi) {
        lo
    } else {
        hi
    }
}

/// Longest RK4 step of the state prediction, in seconds (the fastest mode of Table 1 is
/// 0.15 rad/s: a 0.05 s step leaves a relative error near 1e-13 per step).
pub const MAX_RK4_STEP_S: f64 = 0.05;

/// Eqs. 4-7 integrated over `t_s` with the dipole held, classic RK4 in equal steps of at
/// most [`MAX_RK4_STEP_S`].
pub fn propagate(
    p: &FormationParams,
    x0: &State,
    mu_am2: f64,
    t_s: f64,
) -> Result<State, ModelError> {
    let n = libm::ceil(t_s / MAX_RK4_STEP_S).max(1.0) as u32;
    let h = t_s / f64::from(n);
    let mut x = *x0;
    let add = |x: &State, k: &State, c: f64| -> State {
        let mut o = *x;
        for i in 0..6 {
            o[i] += c * k[i];
        }
        o
    };
    for _ in 0..n {
        let k1 = rhs(p, &x, mu_am2)?;
        let k2 = rhs(p, &add(&x, &k1, 0.5 * h), mu_am2)?;
        let k3 = rhs(p, &add(&x, &k2, 0.5 * h), mu_am2)?;
        let k4 = rhs(p, &add(&x, &k3, h), mu_am2)?;
        for i in 0..6 {
            x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
    Ok(x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::prelude::rust_2021::*;

    #[test]
    fn equilibria_match_fig4_and_eq11_eq13() {
        let p = FormationParams::default();
        let eq = equilibria(&p).unwrap();
        assert_eq!(eq.len(), 2, "{eq:?}");
        assert!((eq[0].rho_m - 0.6201).abs() < 5e-5, "{}", eq[0].rho_m);
        assert!((eq[1].rho_m - 0.7000).abs() < 5e-5, "{}", eq[1].rho_m);
        // u2_bar = Omega rho0: 0.0006716 / 0.0007582 with the WGS-84 radius (the paper
        // prints 0.0006717 / 0.0007583 from a slightly smaller planet; see interfaces::params).
        assert!((eq[0].u2_m_s - 0.0006716).abs() < 5e-8, "{}", eq[0].u2_m_s);
        assert!((eq[1].u2_m_s - 0.0007582).abs() < 5e-8, "{}", eq[1].u2_m_s);
        // Each root is a root: the residual is at the round-off level of its terms.
        for e in &eq {
            let r = u1_dot_at_rest_m_s2(&p, e.rho_m, p.mu_bar_am2);
            assert!(r.abs() < 1e-18, "residual {r}");
        }
    }

    #[test]
    fn paper_radius_reproduces_printed_u2_bar() {
        // With a centre-of-mass radius of 6977.4 km the printed digits come back.
        let p = FormationParams {
            r_central_m: 6_377_400.0,
            ..FormationParams::default()
        };
        let eq = equilibria(&p).unwrap();
        assert!((eq[0].u2_m_s - 0.0006717).abs() < 5e-8, "{}", eq[0].u2_m_s);
        assert!((eq[1].u2_m_s - 0.0007583).abs() < 5e-8, "{}", eq[1].u2_m_s);
    }

    #[test]
    fn mu_bar_map_holds_and_inverts_the_equilibria() {
        let p = FormationParams::default();
        for e in &equilibria(&p).unwrap() {
            let mu = mu_bar_am2(&p, e.rho_m).unwrap();
            assert!((mu - p.mu_bar_am2).abs() < 1e-9 * p.mu_bar_am2, "{mu}");
        }
        // The manoeuvre's reference numbers: mu_bar(0.6201) = 0.2178, minimum about 0.046 near 0.627 m.
        let mu = mu_bar_am2(&p, 0.6201).unwrap();
        assert!((mu - 0.2178).abs() < 5e-5, "{mu}");
        let mut min = (f64::MAX, 0.0);
        let mut rho = 0.6202;
        while rho < 0.70 {
            let m = mu_bar_am2(&p, rho).unwrap();
            if m < min.0 {
                min = (m, rho);
            }
            rho += 1e-5;
        }
        assert!(
            (min.0 - 0.046).abs() < 1e-3 && (min.1 - 0.627).abs() < 1e-3,
            "{min:?}"
        );
        // No holding dipole at or inside s = d0.
        assert!(matches!(
            mu_bar_am2(&p, 0.61),
            Err(ModelError::NoHoldingDipole { .. })
        ));
    }

    #[test]
    fn force_partials_match_finite_differences() {
        let p = FormationParams::default();
        for rho in [0.6201, 0.65, 0.70] {
            let mu = 0.2212;
            let h = 1e-7;
            let fd =
                (fp_force_n(&p, rho + h, 0.0, mu) - fp_force_n(&p, rho - h, 0.0, mu)) / (2.0 * h);
            let cf = fp_dforce_drho_n_m(&p, rho, mu);
            assert!(((fd - cf) / cf).abs() < 1e-6, "{fd} {cf}");
            let hm = 1e-6;
            let fd = (fp_force_n(&p, rho, 0.0, mu + hm) - fp_force_n(&p, rho, 0.0, mu - hm))
                / (2.0 * hm);
            let cf = fp_dforce_dmu_n_per_am2(&p, rho, mu);
            assert!(((fd - cf) / cf).abs() < 1e-7, "{fd} {cf}");
            let fd = (fp_force_n(&p, rho, 1e-3, mu) - fp_force_n(&p, rho, -1e-3, mu)) / 2e-3;
            assert!((fd - fp_dforce_drhodot_n_s_m(&p)).abs() < 1e-9);
        }
    }

    #[test]
    fn shape_constants_are_the_roots_they_name() {
        let k5 = 16f64.powf(0.2);
        let k6 = 16f64.powf(1.0 / 6.0);
        assert!((FIFTH_ROOT_16 - k5).abs() <= f64::EPSILON, "{k5}");
        assert!((PEAK_OVER_D0 - 1.0 / (k5 - 1.0)).abs() <= 4.0 * f64::EPSILON);
        assert!((INFLECTION_OVER_D0 - 1.0 / (k6 - 1.0)).abs() <= 4.0 * f64::EPSILON);
        // b' vanishes at the peak and b'' at the inflection, by the printed formulas.
        let d0 = 0.02;
        let s = PEAK_OVER_D0 * d0;
        let b1_printed = 1.0 / (4.0 * s.powi(5)) - 4.0 / (s + d0).powi(5);
        assert!(b1_printed.abs() < 1e-9 / s.powi(5), "{b1_printed}");
        let s = INFLECTION_OVER_D0 * d0;
        let b2_printed = 20.0 / (s + d0).powi(6) - 5.0 / (4.0 * s.powi(6));
        assert!(b2_printed.abs() < 1e-9 / s.powi(6), "{b2_printed}");
    }

    #[test]
    fn shape_closed_forms_match_the_residual_and_its_differences() {
        for p in [
            FormationParams::default(),
            FormationParams {
                m1_kg: 30.0,
                m2_kg: 170.0,
                d0_m: 0.031,
                altitude_m: 2.0e6,
                ..FormationParams::default()
            },
        ] {
            let sh = Shape::new(&p);
            let c = p.contact_rho_m();
            for s in [0.5 * p.d0_m, p.d0_m * 1.01, p.d0_m * 1.3, 0.05, 0.1, 0.5] {
                let (f0, f1, f2) = sh.u1_dot(s);
                let exact = u1_dot_at_rest_m_s2(&p, c + s, p.mu_bar_am2);
                let (t, _, _) = sh.tide(c + s);
                // The two forms agree to the round-off of their largest term.
                assert!(
                    (f0 - exact).abs() <= 1e-12 * t.abs().max(exact.abs()),
                    "{s}: {f0} {exact}"
                );
                let h = 1e-6 * s;
                let fd1 = (sh.u1_dot(s + h).0 - sh.u1_dot(s - h).0) / (2.0 * h);
                let fd2 = (sh.u1_dot(s + h).1 - sh.u1_dot(s - h).1) / (2.0 * h);
                assert!(
                    (fd1 - f1).abs() <= 1e-6 * f1.abs().max(t / s),
                    "{s}: f' {fd1} {f1}"
                );
                assert!(
                    (fd2 - f2).abs() <= 1e-6 * f2.abs().max(t / (s * s)),
                    "{s}: f'' {fd2} {f2}"
                );
            }
        }
    }

    #[test]
    fn the_paper_set_costs_few_residual_evaluations() {
        // On a Cortex-M4F every residual is software f64 with three square roots: the count
        // is the on-board cost (the scan this replaces made 20 000 of them plus 20 000 pow).
        let p = FormationParams::default();
        let calls = core::cell::Cell::new(0u32);
        let eq = solve_equilibria(&p, &|rho| {
            calls.set(calls.get() + 1);
            u1_dot_at_rest_m_s2(&p, rho, p.mu_bar_am2)
        })
        .unwrap();
        assert_eq!(eq.len(), 2);
        assert!(calls.get() <= 40, "{} residual evaluations", calls.get());
    }

    #[test]
    fn no_root_errors_say_where_and_why() {
        // Below the smallest holding dipole (about 0.046 A m^2 near 0.627 m, Fig. 3).
        let weak = FormationParams {
            mu_bar_am2: 0.04,
            ..FormationParams::default()
        };
        let e = equilibria(&weak).unwrap_err();
        let ModelError::NoEquilibrium {
            s_min_m,
            u1_dot_min_m_s2,
            ..
        } = e
        else {
            core::panic!("{e:?}")
        };
        assert!(u1_dot_min_m_s2 > 0.0 && s_min_m > weak.d0_m && s_min_m < PEAK_OVER_D0 * weak.d0_m);
        assert!(e.to_string().contains("too weak"), "{e}");
        // The range ends before the near root at s = 0.0201 m.
        let short = FormationParams {
            s_max_m: 0.02005,
            ..FormationParams::default()
        };
        let e = equilibria(&short).unwrap_err();
        assert!(
            matches!(e, ModelError::NoEquilibrium { s_min_m, .. } if (s_min_m - 0.02005).abs() < 1e-15),
            "{e:?}"
        );
        assert!(e.to_string().contains("raise s_max_m"), "{e}");
    }

    #[test]
    fn bad_parameters_give_errors_not_panics() {
        let p = FormationParams {
            d0_m: f64::NAN,
            ..FormationParams::default()
        };
        assert!(matches!(equilibria(&p), Err(ModelError::Param(_))));
        // A formation that can never find a root within a tiny s_max.
        let p = FormationParams {
            s_max_m: 1e-4,
            ..FormationParams::default()
        };
        assert!(matches!(
            equilibria(&p),
            Err(ModelError::NoEquilibrium { .. })
        ));
        let x = [0.0, 0.0, 0.5, 0.0, 0.0, 0.0];
        assert!(matches!(
            rhs(&FormationParams::default(), &x, 0.2),
            Err(ModelError::Contact { .. })
        ));
        let x = [f64::NAN, 0.0, 0.7, 0.0, 0.0, 0.0];
        assert!(matches!(
            rhs(&FormationParams::default(), &x, 0.2),
            Err(ModelError::NotFinite)
        ));
    }
}
