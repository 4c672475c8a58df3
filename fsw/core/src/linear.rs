//! The linearization of Eqs. 4-7 (the paper's Eq. 9 / Eq. A33), in closed form.
//!
//! This module owns A (6x6) and B (6x1) about a point on the equilibrium
//! family, `x = [0, 0, rho, 0, u2, 0]` with a dipole `mu` held, state order
//! `[theta1, theta2, rho, u1, u2, u3]`. At an exact root of Fig. 4 with
//! u2 = Omega rho this is the paper's linear system; the paper itself linearized
//! at the rounded 0.6201 m with mu = 0.2212, which is not an exact equilibrium,
//! and [`linearize`] takes any such point.
//!
//! # Errata in the paper (found by deriving again and checking against a numerical Jacobian)
//!
//! Eq. 9 as printed:
//! 1. The u2_dot* row reads `-Omega u2*`; it must read `-Omega u1*`
//!    (d u2_dot / d u1 = -u2 / q3 = -Omega; d u2_dot / d u2 = (t2 u3 - u1)/q3 = 0).
//! 2. The q3* coefficient of u1_dot* has a sign error in its gravity group: as printed,
//!    `mu/M (3 r_cm^2 (m1/r2^5 + m2/r1^5) + ...) - Omega^2` is 2 Omega^2 larger than the
//!    derivative of Eq. 5 (checked in the tests to 1e-6 of Omega^2); the term written
//!    `m2 / r_3^3` is `m2 / r1^3`.
//!
//! The Appendix:
//! 3. Eqs. A20-A21: r1 and r2 drop a square: r1 = (r_cm^2 - 2 r_cm (m2/M) c1 c2 q3 +
//!    (m2 q3/M)^2)^(1/2), r2 likewise with (m1 q3/M)^2.
//! 4. d/dq3 r1^-3 is printed `3 m2/(M r1^5) (r_cm c1 c2 + (m2/M) q3)`; it is
//!    `3 m2/(M r1^5) (r_cm c1 c2 - (m2/M) q3)`. d/dq3 r2^-3 is printed
//!    `-3 m1/(M r2^5)(r_cm c1 c2 - (m1/M) q3)`; it is `-3 m1/(M r2^5)(r_cm c1 c2 + (m1/M) q3)`.
//! 5. d u2_dot / d q3 carries `r_cm s1 (d/dq1 r2^-3 - d/dq1 r1^-3)`: it is `mu r_cm s1
//!    (d/dq3 r2^-3 - d/dq3 r1^-3)` (a missing mu and q1 for q3).
//! 6. d u1_dot / d q3 is printed with `+ M/(m1 m2) df/dq3`; Eq. 5 has `- M/(m1 m2) f`, so
//!    it is `- M/(m1 m2) df/dq3` (and `d u1_dot / d u1 = - M/(m1 m2) C`).
//! 7. d u3_dot / d q3 lacks the `+` between its two groups; the last row's partials are
//!    divided by `q2` where they mean `q3`, and the third is d u3_dot / d u3, not d u2.
//! 8. Eq. A11 writes `W(q) u_dot` where it means `W(q) u`, and the paper's A1 writes
//!    `(rho1 + rho2) b2` for `b1`.
//!
//! None of these reach the paper's tables: Tables 2 and 3 (the A columns) are
//! reproduced by the corrected matrices below to four digits.
//!
//! ```
//! use fsw_core::{linear::linearize, model::{equilibria, omega_rad_s}};
//! let p = interfaces::FormationParams::default();
//! let far = equilibria(&p)?.as_slice()[1];
//! let lin = linearize(&p, far.rho_m, omega_rad_s(&p) * far.rho_m, p.mu_bar_am2)?;
//! assert_eq!(lin.a[(2, 3)], 1.0); // q3_dot = u1
//! # Ok::<(), fsw_core::model::ModelError>(())
//! ```

use crate::model::{
    fp_dforce_dmu_n_per_am2, fp_dforce_drho_n_m, inv_reduced_mass_per_kg, inverse_cubes,
    omega_rad_s, ModelError,
};
use interfaces::FormationParams;
use nalgebra::{SMatrix, SVector};

/// The 6x6 state matrix.
pub type Mat6 = SMatrix<f64, 6, 6>;
/// A 6-vector.
pub type Vec6 = SVector<f64, 6>;

/// A linear system dx*/dt = A x* + B mu*.
#[derive(Debug, Clone, Copy, PartialEq)]
#[allow(non_snake_case)]
pub struct Linear {
    /// State matrix A (Eq. A34), in SI units per second.
    pub a: Mat6,
    /// Input matrix B, per A m^2 per second.
    pub b: Vec6,
}

/// A and B of Eqs. 4-7 about `x = [0, 0, rho, 0, u2, 0]` with dipole `mu` held (Eq. A33).
///
/// Derived again from Eqs. 4-7; the paper's printed Eq. 9 differs in the places listed in
/// the module docs. At q1 = q2 = 0 every partial in q1 or q2 of r1, r2 vanishes, which is
/// what leaves the sparse pattern below.
pub fn linearize(
    p: &FormationParams,
    rho_m: f64,
    u2_m_s: f64,
    mu_fp_am2: f64,
) -> Result<Linear, ModelError> {
    if !(rho_m.is_finite() && u2_m_s.is_finite() && mu_fp_am2.is_finite()) {
        return Err(ModelError::NotFinite);
    }
    let s = rho_m - p.contact_rho_m();
    if s <= 0.0 {
        return Err(ModelError::Contact { rho_m, s_m: s });
    }
    let mu = p.mu_central_m3_s2;
    let m = p.total_mass_kg();
    let r_cm = p.r_cm_m();
    let k_red = inv_reduced_mass_per_kg(p);
    let ic = inverse_cubes(p, 0.0, 0.0, rho_m);
    // At q1 = q2 = 0, r1 = r_cm - (m2/M) rho and r2 = r_cm + (m1/M) rho exactly.
    let r1 = r_cm - p.m2_kg / m * rho_m;
    let r2 = r_cm + p.m1_kg / m * rho_m;
    let dr1inv3_dq3 = 3.0 * p.m2_kg / m / (r1 * r1 * r1 * r1);
    let dr2inv3_dq3 = -3.0 * p.m1_kg / m / (r2 * r2 * r2 * r2);
    let s_sum = p.m1_kg * ic.r2_inv3 + p.m2_kg * ic.r1_inv3;
    let ds_sum_dq3 = p.m1_kg * dr2inv3_dq3 + p.m2_kg * dr1inv3_dq3;
    // d/dq3 (1/r2^3 - 1/r1^3), combined so that the two near-equal parts do not cancel:
    // -3 [ (m1/M) / r2^4 + (m2/M) / r1^4 ] has no difference in it.
    let ddiff_dq3 = dr2inv3_dq3 - dr1inv3_dq3;

    let mut a = Mat6::zeros();
    // Eq. 4
    a[(0, 2)] = -u2_m_s / (rho_m * rho_m);
    a[(0, 4)] = 1.0 / rho_m;
    a[(1, 5)] = 1.0 / rho_m;
    a[(2, 3)] = 1.0;
    // Eq. 5
    a[(3, 2)] = -u2_m_s * u2_m_s / (rho_m * rho_m)
        - mu * (r_cm * ddiff_dq3 + s_sum / m + rho_m / m * ds_sum_dq3)
        - k_red * fp_dforce_drho_n_m(p, rho_m, mu_fp_am2);
    a[(3, 3)] = -k_red * p.damping_n_s_m;
    a[(3, 4)] = 2.0 * u2_m_s / rho_m;
    // Eq. 6
    a[(4, 0)] = mu * r_cm * ic.diff_inv3;
    a[(4, 3)] = -u2_m_s / rho_m;
    // Eq. 7
    a[(5, 1)] = -u2_m_s * u2_m_s / rho_m + mu * r_cm * ic.diff_inv3;

    let mut b = Vec6::zeros();
    b[3] = -k_red * fp_dforce_dmu_n_per_am2(p, rho_m, mu_fp_am2);
    Ok(Linear { a, b })
}

/// A and B about an exact equilibrium root with u2 = Omega rho0 and mu = mu_bar.
pub fn linearize_equilibrium(
    p: &FormationParams,
    eq: &crate::model::Equilibrium,
) -> Result<Linear, ModelError> {
    linearize(p, eq.rho_m, omega_rad_s(p) * eq.rho_m, eq.mu_bar_am2)
}
