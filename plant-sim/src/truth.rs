//! The truth model: the paper's nonlinear relative dynamics, Eqs. 4-7 with Eq. 1.
//!
//! This module owns the right-hand side the plant integrates, the flux-pinning
//! force of Eq. 1 and its potential, and the rotating-frame energy integral J
//! used to check the integration. It is written from the paper independently of
//! the FSW's design model; agreement between the two is tested elsewhere.
//!
//! State order: `x = [q1, q2, q3, u1, u2, u3] = [theta1 rad, theta2 rad, rho m,
//! u1 m/s, u2 m/s, u3 m/s]`, u_i being the measure numbers on **b1, b2, b3** of
//! the inertial derivative of the vector rho from P1 to P2 (Eq. 3).
//!
//! Numerics. With r_cm = 7e6 m and rho = 0.6 m, 1/r2^3 - 1/r1^3 computed naively
//! loses about 7 of 16 digits. We instead form r1^2 - r2^2 = -2 r_cm c1 c2 q3 +
//! (m2 - m1)/M q3^2 exactly from its terms (the r_cm^2 cancels algebraically) and
//! use a^-3 - b^-3 = (b - a)(a^2 + ab + b^2)/(a^3 b^3) with b - a = (b^2 - a^2)/(a + b).
//! r1 and r2 are the exact distances (the squared (m q3/M)^2 term that the printed
//! A20-A21 drop is kept). The Eq. 1 bracket is evaluated factored,
//! 16 s^4 - (s + d0)^4 = (s - d0)(3 s + d0)(4 s^2 + (s + d0)^2), so its zero at
//! s = d0 is exact instead of a difference of two numbers 100 times larger.
//!
//! ```
//! use interfaces::FormationParams;
//! use plant_sim::truth::Truth;
//! let truth = Truth::new(FormationParams::default())?;
//! // u1_dot at the equilibrium configuration changes sign across the near root (Fig. 4).
//! let below = truth.equilibrium_residual_m_s2(0.615, 0.2212)?;
//! let above = truth.equilibrium_residual_m_s2(0.625, 0.2212)?;
//! assert!(below > 0.0 && above < 0.0);
//! let dx = truth.deriv(&truth.equilibrium_state(0.6201), 0.2212)?;
//! assert!(dx[3].abs() < 2e-7);
//! # Ok::<(), plant_sim::PlantError>(())
//! ```

use crate::error::PlantError;
use interfaces::{FormationParams, MU0_H_M};

/// cos(theta2) below which Eqs. 4-7 are treated as singular.
const COS_THETA2_MIN: f64 = 1e-9;

/// The truth dynamics for one formation parameter set, with derived constants cached.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Truth {
    params: FormationParams,
    /// Mean motion of the centre-of-mass circular orbit, in rad/s.
    omega_rad_s: f64,
    /// Reduced mass m1 m2 / M, in kilograms.
    mu_red_kg: f64,
    /// m1 / M (P2 sits at +m1/M rho from the centre of mass).
    frac1: f64,
    /// m2 / M (P1 sits at -m2/M rho from the centre of mass).
    frac2: f64,
}

/// Squared distances of P1 and P2 from the central body and their exact difference.
#[derive(Debug, Clone, Copy)]
struct Radii {
    /// r1^2, in m^2.
    r1_sq: f64,
    /// r2^2, in m^2.
    r2_sq: f64,
    /// 1/r1^3, in m^-3.
    inv_r1_3: f64,
    /// 1/r2^3, in m^-3.
    inv_r2_3: f64,
    /// 1/r2^3 - 1/r1^3 without cancellation, in m^-3.
    diff_inv3: f64,
}

/// 1/r2^3 - 1/r1^3 from r1^2, r2^2 and their separately computed difference `d12 = r1^2 - r2^2`.
///
/// a^-3 - b^-3 with a = r2, b = r1: (b^3 - a^3)/(a^3 b^3) = (b - a)(a^2 + ab + b^2)/(a^3 b^3).
pub(crate) fn diff_inv_cubes(r1_sq: f64, r2_sq: f64, d12: f64) -> (f64, f64, f64) {
    let r1 = r1_sq.sqrt();
    let r2 = r2_sq.sqrt();
    let inv_r1_3 = 1.0 / (r1_sq * r1);
    let inv_r2_3 = 1.0 / (r2_sq * r2);
    let r1_minus_r2 = d12 / (r1 + r2);
    let diff = r1_minus_r2 * (r1_sq + r1 * r2 + r2_sq) * inv_r1_3 * inv_r2_3;
    (inv_r1_3, inv_r2_3, diff)
}

/// (1 + x)^(-1/2) - 1 + x/2 without cancellation, for |x| << 1 as well as larger x > -1.
///
/// With y = sqrt(1 + x): = x^2 (y + 2) / (2 y (1 + y)^2).
pub(crate) fn inv_sqrt_second_order(x: f64) -> f64 {
    let y = (1.0 + x).sqrt();
    x * x * (y + 2.0) / (2.0 * y * (1.0 + y) * (1.0 + y))
}

impl Truth {
    /// The truth model for `params`, refused with the offending field if they are invalid.
    pub fn new(params: FormationParams) -> Result<Self, PlantError> {
        params.validate()?;
        let m = params.total_mass_kg();
        let r_cm = params.r_cm_m();
        Ok(Self {
            params,
            omega_rad_s: (params.mu_central_m3_s2 / (r_cm * r_cm * r_cm)).sqrt(),
            mu_red_kg: params.m1_kg * params.m2_kg / m,
            frac1: params.m1_kg / m,
            frac2: params.m2_kg / m,
        })
    }

    /// The formation parameters.
    pub fn params(&self) -> &FormationParams {
        &self.params
    }

    /// Orbital mean motion Omega = sqrt(mu / r_cm^3), in rad/s.
    pub fn omega_rad_s(&self) -> f64 {
        self.omega_rad_s
    }

    /// Reduced mass m1 m2 / (m1 + m2), in kilograms.
    pub fn reduced_mass_kg(&self) -> f64 {
        self.mu_red_kg
    }

    /// u2 at the equilibrium of Eq. 8 for separation `rho_m`: Omega rho, in m/s.
    pub fn equilibrium_u2_m_s(&self, rho_m: f64) -> f64 {
        self.omega_rad_s * rho_m
    }

    /// The equilibrium state of Eq. 8, [0, 0, rho, 0, Omega rho, 0].
    pub fn equilibrium_state(&self, rho_m: f64) -> [f64; 6] {
        [0.0, 0.0, rho_m, 0.0, self.equilibrium_u2_m_s(rho_m), 0.0]
    }

    /// Surface separation s = rho - delta1 - delta2, checked against contact and `s_max_m`.
    pub fn surface_separation_m(&self, rho_m: f64) -> Result<f64, PlantError> {
        let p = &self.params;
        let s = rho_m - p.delta1_m - p.delta2_m;
        if !s.is_finite() {
            return Err(PlantError::NonFiniteState {
                model: "truth",
                index: 2,
                value: rho_m,
            });
        }
        if s <= 0.0 {
            return Err(PlantError::Contact {
                rho_m,
                contact_rho_m: p.contact_rho_m(),
            });
        }
        if s > p.s_max_m {
            return Err(PlantError::OutOfModelRange {
                s_m: s,
                s_max_m: p.s_max_m,
            });
        }
        Ok(s)
    }

    /// The conservative part of Eq. 1 at surface separation `s_m`, in newtons:
    /// 3 mu0 mu^2 / (2 pi) (1/(s + d0)^4 - 1/(16 s^4)). Positive = attractive.
    pub fn flux_force_conservative_n(&self, s_m: f64, mu_fp_am2: f64) -> f64 {
        let d0 = self.params.d0_m;
        let k = 3.0 * MU0_H_M * mu_fp_am2 * mu_fp_am2 / (2.0 * core::f64::consts::PI);
        let sd = s_m + d0;
        let s2 = s_m * s_m;
        let sd2 = sd * sd;
        // 16 s^4 - (s + d0)^4 factored: exact zero at s = d0 (see module doc).
        let num = (s_m - d0) * (3.0 * s_m + d0) * (4.0 * s2 + sd2);
        k * num / (16.0 * s2 * s2 * sd2 * sd2)
    }

    /// Eq. 1: flux-pinning force along **b1** between the spacecraft, in newtons,
    /// at separation `rho_m` and separation rate `rho_dot_m_s` (= u1).
    pub fn flux_force_n(
        &self,
        rho_m: f64,
        rho_dot_m_s: f64,
        mu_fp_am2: f64,
    ) -> Result<f64, PlantError> {
        let s = self.surface_separation_m(rho_m)?;
        Ok(self.flux_force_conservative_n(s, mu_fp_am2) + self.params.damping_n_s_m * rho_dot_m_s)
    }

    /// Potential of the conservative flux-pinning force, V_fp(s) with dV/ds = f_cons, in joules:
    /// 3 mu0 mu^2 / (2 pi) (1/(48 s^3) - 1/(3 (s + d0)^3)).
    pub fn flux_potential_j(&self, s_m: f64, mu_fp_am2: f64) -> f64 {
        let d0 = self.params.d0_m;
        let k = 3.0 * MU0_H_M * mu_fp_am2 * mu_fp_am2 / (2.0 * core::f64::consts::PI);
        let sd = s_m + d0;
        k * (1.0 / (48.0 * s_m * s_m * s_m) - 1.0 / (3.0 * sd * sd * sd))
    }

    fn check_inputs(&self, x: &[f64; 6], mu_fp_am2: f64) -> Result<f64, PlantError> {
        self.check_finite(x, mu_fp_am2)?;
        self.check_domain(x, libm::cos(x[1]))
    }

    /// A non-finite state element or dipole: the first error of [`Truth::deriv`]'s.
    fn check_finite(&self, x: &[f64; 6], mu_fp_am2: f64) -> Result<(), PlantError> {
        if let Some((index, &value)) = x.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(PlantError::NonFiniteState {
                model: "truth",
                index,
                value,
            });
        }
        if !mu_fp_am2.is_finite() {
            return Err(PlantError::NonFiniteDipole {
                value_am2: mu_fp_am2,
            });
        }
        Ok(())
    }

    /// theta2 at +-pi/2 (`c2` = cos theta2), then contact or a separation beyond
    /// `s_max_m`; the surface separation s in metres when neither.
    fn check_domain(&self, x: &[f64; 6], c2: f64) -> Result<f64, PlantError> {
        if c2.abs() < COS_THETA2_MIN {
            return Err(PlantError::Theta2Singular { theta2_rad: x[1] });
        }
        self.surface_separation_m(x[2])
    }

    fn radii(&self, c1c2: f64, q3: f64) -> Radii {
        let r_cm = self.params.r_cm_m();
        let (a, b) = (self.frac1, self.frac2);
        // P1 at -b rho b1, P2 at +a rho b1 from the centre of mass at r_cm r_hat.
        let r1_sq = r_cm * r_cm - 2.0 * r_cm * b * c1c2 * q3 + (b * q3) * (b * q3);
        let r2_sq = r_cm * r_cm + 2.0 * r_cm * a * c1c2 * q3 + (a * q3) * (a * q3);
        // r1^2 - r2^2 from its terms: -2 r_cm c q3 (a + b) + (b^2 - a^2) q3^2, a + b = 1.
        let d12 = -2.0 * r_cm * c1c2 * q3 + (b - a) * q3 * q3;
        let (inv_r1_3, inv_r2_3, diff_inv3) = diff_inv_cubes(r1_sq, r2_sq, d12);
        Radii {
            r1_sq,
            r2_sq,
            inv_r1_3,
            inv_r2_3,
            diff_inv3,
        }
    }

    /// Eqs. 4-7: dx/dt at state `x` with flux-pinning dipole `mu_fp_am2` (A m^2) held.
    ///
    /// Errors (never panics): a non-finite state or dipole, contact (s <= 0), a
    /// surface separation beyond `s_max_m`, or theta2 at +-pi/2.
    pub fn deriv(&self, x: &[f64; 6], mu_fp_am2: f64) -> Result<[f64; 6], PlantError> {
        self.check_finite(x, mu_fp_am2)?;
        let [q1, q2, q3, u1, u2, u3] = *x;
        // libm's sincos and cos take the same path to the same bits: one call for both
        // the domain check and Eqs. 4-7 (the right-hand side runs ~13 times a period).
        let (s2, c2) = libm::sincos(q2);
        let s = self.check_domain(x, c2)?;
        let p = &self.params;
        let omega = self.omega_rad_s;
        let mu = p.mu_central_m3_s2;
        let r_cm = p.r_cm_m();
        let (s1, c1) = libm::sincos(q1);
        let t2 = s2 / c2;
        let rad = self.radii(c1 * c2, q3);
        let f = self.flux_force_conservative_n(s, mu_fp_am2) + p.damping_n_s_m * u1;

        // Eq. 4.
        let q1_dot = u2 / (c2 * q3) - omega;
        let q2_dot = u3 / q3;
        let q3_dot = u1;
        // Eq. 5: q3/M (m1/r2^3 + m2/r1^3) = q3 (a/r2^3 + b/r1^3).
        let grav1 = r_cm * c1 * c2 * rad.diff_inv3
            + q3 * (self.frac1 * rad.inv_r2_3 + self.frac2 * rad.inv_r1_3);
        let u1_dot = (u2 * u2 + u3 * u3) / q3 - mu * grav1 - f / self.mu_red_kg;
        // Eq. 6.
        let u2_dot = -(u1 - t2 * u3) * u2 / q3 + mu * r_cm * s1 * rad.diff_inv3;
        // Eq. 7.
        let u3_dot = -(u1 * u3 + t2 * u2 * u2) / q3 + mu * r_cm * c1 * s2 * rad.diff_inv3;
        Ok([q1_dot, q2_dot, q3_dot, u1_dot, u2_dot, u3_dot])
    }

    /// The Jacobi-like energy integral J of the relative motion, in joules; constant
    /// along Eqs. 4-7 when C = 0 and the dipole is held, and dJ/dt = -C u1^2 otherwise.
    ///
    /// Derivation. In RSW, rotating at constant Omega about **w** with the centre of
    /// mass held at r_cm **r** (the paper's assumption), the Lagrangian of the two
    /// points is `L = sum_i m_i |v_i + Omega x r_i|^2 / 2 - V`. Because
    /// `sum_i m_i rho_i = 0` it splits into a constant plus
    /// `mu_red |v_rel|^2 / 2 + mu_red v_rel . (Omega x rho) + mu_red |Omega x rho|^2 / 2 - V`,
    /// with no explicit time, so the Jacobi integral
    /// `J = mu_red |v_rel|^2 / 2 - mu_red |Omega x rho|^2 / 2 + V_g + V_fp` is conserved.
    /// Here v_rel (the rate of rho seen in RSW) is `u1 b1 + (u2 - Omega rho c2) b2 + u3 b3`
    /// and `|Omega x rho| = Omega rho c2`. `V_g = -mu m1/r1 - mu m2/r2` with its constant
    /// `-mu M / r_cm` removed, computed without cancellation: with
    /// `x_i = r_i^2 / r_cm^2 - 1`, `Phi(x) = (1 + x)^(-1/2) - 1 + x/2` and
    /// `m1 x1 + m2 x2 = mu_red q3^2 / r_cm^2` exactly,
    /// `V_g = -(mu / r_cm) (m1 Phi(x1) + m2 Phi(x2) - mu_red q3^2 / (2 r_cm^2))`.
    /// `V_fp(s)` has `dV_fp/ds = +f_cons` because Eq. 5 has `-M/(m1 m2) f`.
    pub fn energy_integral_j(&self, x: &[f64; 6], mu_fp_am2: f64) -> Result<f64, PlantError> {
        let s = self.check_inputs(x, mu_fp_am2)?;
        let [q1, q2, q3, u1, u2, u3] = *x;
        let p = &self.params;
        let omega = self.omega_rad_s;
        let r_cm = p.r_cm_m();
        let (a, b) = (self.frac1, self.frac2);
        let c = libm::cos(q1) * libm::cos(q2);
        let c2 = libm::cos(q2);
        let w2 = u2 - omega * q3 * c2;
        let kinetic = 0.5 * self.mu_red_kg * (u1 * u1 + w2 * w2 + u3 * u3);
        let centrifugal = 0.5 * self.mu_red_kg * (omega * q3 * c2) * (omega * q3 * c2);
        let x1 = (-2.0 * r_cm * b * c * q3 + (b * q3) * (b * q3)) / (r_cm * r_cm);
        let x2 = (2.0 * r_cm * a * c * q3 + (a * q3) * (a * q3)) / (r_cm * r_cm);
        let v_g = -(p.mu_central_m3_s2 / r_cm)
            * (p.m1_kg * inv_sqrt_second_order(x1) + p.m2_kg * inv_sqrt_second_order(x2)
                - 0.5 * self.mu_red_kg * q3 * q3 / (r_cm * r_cm));
        Ok(kinetic - centrifugal + v_g + self.flux_potential_j(s, mu_fp_am2))
    }

    /// The along-**b1** acceleration u1_dot at the equilibrium configuration of Eq. 8
    /// (q1 = q2 = 0, u = [0, Omega rho, 0]) for dipole `mu_fp_am2`; its zeros are the
    /// equilibrium separations of Fig. 4. In m/s^2.
    pub fn equilibrium_residual_m_s2(&self, rho_m: f64, mu_fp_am2: f64) -> Result<f64, PlantError> {
        Ok(self.deriv(&self.equilibrium_state(rho_m), mu_fp_am2)?[3])
    }

    /// Mass fractions (m1/M, m2/M): P2 sits at +m1/M rho, P1 at -m2/M rho from the centre of mass.
    pub fn mass_fractions(&self) -> (f64, f64) {
        (self.frac1, self.frac2)
    }

    /// Squared distances (r1^2, r2^2) of P1 and P2 from the central body at state `x`, in m^2.
    pub fn radii_sq_m2(&self, x: &[f64; 6]) -> (f64, f64) {
        let r = self.radii(libm::cos(x[0]) * libm::cos(x[1]), x[2]);
        (r.r1_sq, r.r2_sq)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// `deriv` checks the domain on sincos's cosine where `energy_integral_j` and the
    /// rest use cos: the same bits, or the two would judge a state differently.
    #[test]
    fn sincos_cosine_is_cos_to_the_bit() {
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut angles = vec![
            0.0,
            -0.0,
            1e-300,
            2e-9,
            core::f64::consts::FRAC_PI_4,
            core::f64::consts::FRAC_PI_2,
        ];
        for _ in 0..200_000 {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            // Uniform over +-4 pi, and over magnitudes 1e-12 .. 1e6.
            let u = (seed >> 11) as f64 / (1u64 << 53) as f64;
            angles.push((u - 0.5) * 8.0 * core::f64::consts::PI);
            angles.push(libm::pow(10.0, u * 18.0 - 12.0));
        }
        for a in angles {
            assert_eq!(libm::sincos(a).1.to_bits(), libm::cos(a).to_bits(), "{a:e}");
        }
    }

    /// Bisection for a zero of the Fig. 4 residual between `lo` and `hi` (signs differ).
    pub(crate) fn bisect_root(truth: &Truth, mu: f64, mut lo: f64, mut hi: f64) -> f64 {
        let f = |r: f64| truth.equilibrium_residual_m_s2(r, mu).unwrap();
        let mut flo = f(lo);
        assert!(flo * f(hi) < 0.0, "no sign change in [{lo}, {hi}]");
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if mid == lo || mid == hi {
                break;
            }
            let fm = f(mid);
            if fm == 0.0 {
                return mid;
            }
            if (fm < 0.0) == (flo < 0.0) {
                lo = mid;
                flo = fm;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    }

    /// The near and far roots of Fig. 4 for Table 1.
    pub(crate) fn table1_roots(truth: &Truth) -> (f64, f64) {
        let mu = truth.params().mu_bar_am2;
        // Scan for sign changes on a fine grid, then bisect each.
        let mut roots = Vec::new();
        let n = 4000;
        let (a, b) = (0.6005, 0.9);
        let mut prev = truth.equilibrium_residual_m_s2(a, mu).unwrap();
        for i in 1..=n {
            let r = a + (b - a) * i as f64 / n as f64;
            let v = truth.equilibrium_residual_m_s2(r, mu).unwrap();
            if v * prev < 0.0 {
                roots.push(bisect_root(truth, mu, r - (b - a) / n as f64, r));
            }
            prev = v;
        }
        assert_eq!(roots.len(), 2, "roots {roots:?}");
        (roots[0], roots[1])
    }

    #[test]
    fn fig4_roots_reproduced() {
        let truth = Truth::new(FormationParams::default()).unwrap();
        let (near, far) = table1_roots(&truth);
        println!(
            "Fig. 4 roots: near {near:.7} m, far {far:.7} m; u2_bar {:.7} {:.7} m/s",
            truth.equilibrium_u2_m_s(near),
            truth.equilibrium_u2_m_s(far)
        );
        assert!((near - 0.6201).abs() < 0.5e-4, "near {near}");
        assert!((far - 0.7000).abs() < 0.5e-4, "far {far}");
        // Eqs. 6, 7 vanish at the equilibrium too.
        let dx = truth.deriv(&truth.equilibrium_state(far), 0.2212).unwrap();
        for (i, v) in dx.iter().enumerate() {
            assert!(v.abs() < 1e-15, "dx[{i}] = {v:e}");
        }
    }

    #[test]
    fn gravity_difference_matches_extended_precision() {
        // Compare 1/r2^3 - 1/r1^3 with a double-double evaluation of the naive form.
        let truth = Truth::new(FormationParams::default()).unwrap();
        for &(q1, q2, q3) in &[(0.0, 0.0, 0.62), (0.3, -0.2, 0.7), (1.2, 0.4, 0.65)] {
            let x = [q1, q2, q3, 0.0, 0.0, 0.0];
            let rad = truth.radii(f64::cos(q1) * f64::cos(q2), q3);
            // Reference by Taylor series in eps = rho/r_cm (exact to ~1e-26 relative).
            let r_cm = truth.params().r_cm_m();
            let (a, b) = truth.mass_fractions();
            let c = f64::cos(q1) * f64::cos(q2);
            let inv3 = |sgn: f64, fr: f64| {
                // (1 + 2 sgn fr c e + (fr e)^2)^(-3/2) - 1 by series, e = q3 / r_cm.
                let e = q3 / r_cm;
                let z = 2.0 * sgn * fr * c * e + fr * fr * e * e;
                // (1+z)^(-3/2) - 1 = -3/2 z + 15/8 z^2 - 35/16 z^3 + ...
                -1.5 * z + 1.875 * z * z - 2.1875 * z * z * z
            };
            let reference = (inv3(1.0, a) - inv3(-1.0, b)) / (r_cm * r_cm * r_cm);
            let rel = (rad.diff_inv3 - reference).abs() / reference.abs();
            println!(
                "diff_inv3 at {x:?}: {:e}, rel err vs series {rel:e}",
                rad.diff_inv3
            );
            assert!(rel < 1e-12, "rel {rel:e}");
            let naive = rad.inv_r2_3 - rad.inv_r1_3;
            println!(
                "  naive 1/r2^3 - 1/r1^3 rel err {:e}",
                (naive - reference).abs() / reference.abs()
            );
        }
    }

    #[test]
    fn flux_bracket_factored_equals_direct() {
        let truth = Truth::new(FormationParams::default()).unwrap();
        let p = truth.params();
        let k = 3.0 * MU0_H_M * 0.2212f64.powi(2) / (2.0 * core::f64::consts::PI);
        for &s in &[0.005, 0.0199, 0.0201, 0.05, 0.1, 0.5] {
            let direct = k * (1.0 / (s + p.d0_m).powi(4) - 1.0 / (16.0 * s.powi(4)));
            let fact = truth.flux_force_conservative_n(s, 0.2212);
            let scale = k / (16.0 * s.powi(4));
            assert!(
                (direct - fact).abs() <= 1e-14 * scale,
                "s {s}: {direct:e} vs {fact:e}"
            );
            // dV/ds = f_cons (central difference).
            let h = 1e-6 * s;
            let dv = (truth.flux_potential_j(s + h, 0.2212)
                - truth.flux_potential_j(s - h, 0.2212))
                / (2.0 * h);
            assert!(
                (dv - fact).abs() <= 1e-6 * scale,
                "s {s}: dV/ds {dv:e} f {fact:e}"
            );
        }
        assert_eq!(truth.flux_force_conservative_n(p.d0_m, 0.2212), 0.0);
    }

    #[test]
    fn energy_integral_gradient_is_consistent_with_deriv() {
        // dJ/dt = grad J . xdot must equal -C u1^2 at arbitrary states.
        let truth = Truth::new(FormationParams::default()).unwrap();
        let x = [0.05, -0.03, 0.66, 1e-4, 7.0e-4, -2e-5];
        let dx = truth.deriv(&x, 0.2212).unwrap();
        let mut djdt = 0.0;
        for i in 0..6 {
            let h = 1e-6 * x[i].abs().max(1e-4);
            let mut xp = x;
            let mut xm = x;
            xp[i] += h;
            xm[i] -= h;
            let dj = (truth.energy_integral_j(&xp, 0.2212).unwrap()
                - truth.energy_integral_j(&xm, 0.2212).unwrap())
                / (2.0 * h);
            djdt += dj * dx[i];
        }
        let expected = -truth.params().damping_n_s_m * x[3] * x[3];
        println!("dJ/dt numeric {djdt:e}, expected -C u1^2 = {expected:e}");
        assert!(
            (djdt - expected).abs() < 1e-3 * expected.abs(),
            "{djdt:e} vs {expected:e}"
        );
    }

    #[test]
    fn bad_inputs_name_the_problem() {
        let truth = Truth::new(FormationParams::default()).unwrap();
        let x = truth.equilibrium_state(0.62);
        let e = truth.deriv(&x, f64::NAN).unwrap_err();
        assert!(matches!(e, PlantError::NonFiniteDipole { .. }));
        assert!(e.to_string().contains("dipole"), "{e}");
        let contact = [0.0, 0.0, 0.6, 0.0, 0.0, 0.0];
        let e = truth.deriv(&contact, 0.2212).unwrap_err();
        assert!(matches!(e, PlantError::Contact { .. }));
        assert!(e.to_string().contains("contact"), "{e}");
        let far = [0.0, 0.0, 5.0, 0.0, 0.0, 0.0];
        assert!(matches!(
            truth.deriv(&far, 0.2212),
            Err(PlantError::OutOfModelRange { .. })
        ));
        let nan = [0.0, 0.0, 0.62, f64::INFINITY, 0.0, 0.0];
        let e = truth.deriv(&nan, 0.2212).unwrap_err();
        assert!(e.to_string().contains("x[3]"), "{e}");
        let sing = [0.0, core::f64::consts::FRAC_PI_2, 0.62, 0.0, 0.0, 0.0];
        assert!(matches!(
            truth.deriv(&sing, 0.2212),
            Err(PlantError::Theta2Singular { .. })
        ));
        let bad = FormationParams {
            d0_m: -1.0,
            ..FormationParams::default()
        };
        let e = Truth::new(bad).unwrap_err();
        assert!(e.to_string().contains("formation.d0_m"), "{e}");
    }
}
