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
//! use fsw::model::{equilibria, omega_rad_s};
//! let p = interfaces::FormationParams::default();
//! let eq = equilibria(&p)?;
//! assert_eq!(eq.len(), 2);
//! assert!((eq.as_slice()[0].rho_m - 0.6201).abs() < 5e-5);
//! assert!((eq.as_slice()[1].rho_m - 0.7000).abs() < 5e-5);
//! assert!(omega_rad_s(&p) > 1e-3);
//! # Ok::<(), fsw::model::ModelError>(())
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
            ModelError::NoEquilibrium { s_max_m } => write!(
                f,
                "no equilibrium separation with 0 < s <= s_max_m = {s_max_m} m for this parameter set"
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

/// Eqs. 4-7: the full nonlinear right-hand side dx/dt of the design model, with the dipole held.
///
/// Returns [`ModelError::NotFinite`] for a non-finite state and [`ModelError::Contact`]
/// when the spheres touch; never panics.
pub fn rhs(p: &FormationParams, x: &State, mu_fp_am2: f64) -> Result<State, ModelError> {
    if x.iter().any(|v| !v.is_finite()) || !mu_fp_am2.is_finite() {
        return Err(ModelError::NotFinite);
    }
    let [q1, q2, q3, u1, u2, u3] = *x;
    let s = q3 - p.contact_rho_m();
    if s <= 0.0 {
        return Err(ModelError::Contact { rho_m: q3, s_m: s });
    }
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

/// Maximum number of equilibria reported (the model has two for Table 1).
pub const MAX_EQUILIBRIA: usize = 8;

/// Grid points used to bracket sign changes of u1_dot.
pub const EQUILIBRIUM_GRID_POINTS: usize = 20_000;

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

/// The zeros of u1_dot at q1 = q2 = 0, u = [0, Omega rho, 0] with mu = mu_bar (Fig. 4).
///
/// Each sign change on a grid of [`EQUILIBRIUM_GRID_POINTS`] points, geometric in s from
/// 1e-6 s_max to s_max (fine where the force varies fastest), is bracketed and then
/// bisected to adjacent floating-point numbers. Roots closer together than one grid cell
/// would be missed; at s = 0.02 m the cell is about 1.4e-5 m wide.
pub fn equilibria(p: &FormationParams) -> Result<Equilibria, ModelError> {
    p.validate()?;
    let mut out = Equilibria::new();
    let s_lo = p.s_max_m * 1e-6;
    let ratio = libm::pow(p.s_max_m / s_lo, 1.0 / (EQUILIBRIUM_GRID_POINTS - 1) as f64);
    let g = |s: f64| u1_dot_at_rest_m_s2(p, p.contact_rho_m() + s, p.mu_bar_am2);
    let mut s_prev = s_lo;
    let mut g_prev = g(s_prev);
    for i in 1..EQUILIBRIUM_GRID_POINTS {
        let s_i = if i == EQUILIBRIUM_GRID_POINTS - 1 {
            p.s_max_m
        } else {
            s_lo * libm::pow(ratio, i as f64)
        };
        let g_i = g(s_i);
        if g_i == 0.0 || (g_prev > 0.0) != (g_i > 0.0) {
            let s_root = bisect(&g, s_prev, s_i, g_prev);
            let rho = p.contact_rho_m() + s_root;
            let eq = Equilibrium {
                rho_m: rho,
                s_m: rho - p.contact_rho_m(),
                u2_m_s: omega_rad_s(p) * rho,
                mu_bar_am2: p.mu_bar_am2,
            };
            if out.push(eq).is_err() {
                break;
            }
        }
        s_prev = s_i;
        g_prev = g_i;
    }
    if out.is_empty() {
        return Err(ModelError::NoEquilibrium { s_max_m: p.s_max_m });
    }
    Ok(out)
}

/// Bisects a sign change of `g` in [lo, hi] until the bracket is two adjacent floats.
fn bisect(g: &impl Fn(f64) -> f64, mut lo: f64, mut hi: f64, g_lo: f64) -> f64 {
    let lo_positive = g_lo > 0.0;
    for _ in 0..2000 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        let gm = g(mid);
        if gm == 0.0 {
            return mid;
        }
        if (gm > 0.0) == lo_positive {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    // Return the end with the smaller residual.
    if libm::fabs(g(lo)) <= libm::fabs(g(hi)) {
        lo
    } else {
        hi
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
        // Issue 9's numbers: mu_bar(0.6201) = 0.2178, minimum about 0.046 near 0.627 m.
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
