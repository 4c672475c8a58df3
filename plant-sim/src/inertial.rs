//! The inertial cross-check model: two point masses under Newtonian central
//! gravity plus the internal flux-pinning force, in an inertial frame.
//!
//! This module owns a second, independent route to the relative motion, to test
//! Eqs. 5-7 against (no rotating frame, no generalized speeds, no Kane). The
//! force of Eq. 1 acts on P1 along +**b1** and on P2 along -**b1**, **b1** the
//! unit vector from P1 to P2, so a positive f pulls the spacecraft together, as
//! the "- M/(m1 m2) f" of Eq. 5 says.
//!
//! State `y: [f64; 12]` = [relative position rho = P2 - P1 (m, 3), its inertial
//! velocity (m/s, 3), centre-of-mass position (m, 3), centre-of-mass velocity
//! (m/s, 3)], components on the inertial axes **n1, n2, n3**, which coincide with
//! **r, s, w** at t = 0. Relative and centre-of-mass motion are separate
//! variables because absolute positions at 7e6 m carry only ~1e-9 m of
//! resolution; the relative acceleration is the gravity *difference*, formed
//! without cancellation:
//! g(R2) - g(R1) = -mu (rho / r2^3 + R1 (1/r2^3 - 1/r1^3)), with
//! r1^2 - r2^2 = -rho . (R1 + R2) = -rho . (2 R + (m1 - m2)/M rho).
//! The centre of mass is started on the circular orbit and then moves under
//! the true (mass-weighted) gravity of the two points, which differs from the
//! circular orbit only by tidal terms of order mu rho^2 / r^4 (~1e-14 m/s^2).
//!
//! ```
//! use interfaces::FormationParams;
//! use plant_sim::inertial::Inertial;
//! let model = Inertial::new(FormationParams::default())?;
//! let x = [0.01, 0.02, 0.65, 1e-5, 7e-4, -1e-5];
//! let y = model.from_rotating(&x, 123.0)?;
//! let back = model.to_rotating(&y, 123.0)?;
//! for i in 0..6 { assert!((back[i] - x[i]).abs() < 1e-12); }
//! # Ok::<(), plant_sim::PlantError>(())
//! ```

use crate::error::PlantError;
use crate::truth::{diff_inv_cubes, Truth};
use interfaces::FormationParams;

/// The inertial two-point-mass model for one parameter set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertial {
    truth: Truth,
}

fn dot(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Rotates RSW components to inertial ones: RSW is turned by `phi_rad` about **w**.
fn rot_z(v: [f64; 3], phi_rad: f64) -> [f64; 3] {
    let (s, c) = libm::sincos(phi_rad);
    [c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]]
}

/// The A5 direction-cosine rows **b1, b2, b3** in RSW components.
fn b_frame(theta1_rad: f64, theta2_rad: f64) -> [[f64; 3]; 3] {
    let (s1, c1) = libm::sincos(theta1_rad);
    let (s2, c2) = libm::sincos(theta2_rad);
    [
        [c1 * c2, s1 * c2, s2],
        [-s1, c1, 0.0],
        [-c1 * s2, -s1 * s2, c2],
    ]
}

impl Inertial {
    /// The model for `params` (refused with the offending field if invalid).
    pub fn new(params: FormationParams) -> Result<Self, PlantError> {
        Ok(Self {
            truth: Truth::new(params)?,
        })
    }

    /// The truth model this cross-check shares parameters (and Eq. 1) with.
    pub fn truth(&self) -> &Truth {
        &self.truth
    }

    /// Maps an Eqs. 4-7 state at time `t_s` to the inertial state: the centre of
    /// mass on its circular orbit at angle Omega t, rho along **b1** from A5, and the
    /// relative inertial velocity u1 **b1** + u2 **b2** + u3 **b3** (Eq. A9-A10).
    pub fn from_rotating(&self, x: &[f64; 6], t_s: f64) -> Result<[f64; 12], PlantError> {
        if let Some((index, &value)) = x.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(PlantError::NonFiniteState {
                model: "truth",
                index,
                value,
            });
        }
        let b = b_frame(x[0], x[1]);
        let phi = self.truth.omega_rad_s() * t_s;
        let mut rel = [0.0; 3];
        let mut vel = [0.0; 3];
        for i in 0..3 {
            rel[i] = x[2] * b[0][i];
            vel[i] = x[3] * b[0][i] + x[4] * b[1][i] + x[5] * b[2][i];
        }
        let rel = rot_z(rel, phi);
        let vel = rot_z(vel, phi);
        let r_cm = self.truth.params().r_cm_m();
        let v_cm = self.truth.omega_rad_s() * r_cm;
        let (sp, cp) = libm::sincos(phi);
        Ok([
            rel[0],
            rel[1],
            rel[2],
            vel[0],
            vel[1],
            vel[2],
            r_cm * cp,
            r_cm * sp,
            0.0,
            -v_cm * sp,
            v_cm * cp,
            0.0,
        ])
    }

    /// Separation rho = |P2 - P1|, in metres.
    pub fn rho_m(y: &[f64; 12]) -> f64 {
        let r = [y[0], y[1], y[2]];
        dot(&r, &r).sqrt()
    }

    /// Maps an inertial state back to [theta1, theta2, rho, u1, u2, u3] in the RSW
    /// frame of the ideal circular orbit at `t_s` (theta2 in (-pi/2, pi/2)).
    pub fn to_rotating(&self, y: &[f64; 12], t_s: f64) -> Result<[f64; 6], PlantError> {
        if let Some((index, &value)) = y.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(PlantError::NonFiniteState {
                model: "inertial",
                index,
                value,
            });
        }
        let phi = self.truth.omega_rad_s() * t_s;
        let rel = rot_z([y[0], y[1], y[2]], -phi);
        let vel = rot_z([y[3], y[4], y[5]], -phi);
        let rho = dot(&rel, &rel).sqrt();
        if rho <= 0.0 {
            return Err(PlantError::Contact {
                rho_m: rho,
                contact_rho_m: self.truth.params().contact_rho_m(),
            });
        }
        let theta2 = libm::asin((rel[2] / rho).clamp(-1.0, 1.0));
        let theta1 = libm::atan2(rel[1], rel[0]);
        let b = b_frame(theta1, theta2);
        Ok([
            theta1,
            theta2,
            rho,
            dot(&vel, &b[0]),
            dot(&vel, &b[1]),
            dot(&vel, &b[2]),
        ])
    }

    /// dy/dt with dipole `mu_fp_am2` held; errors as [`Truth::deriv`] (contact, range, non-finite).
    pub fn deriv(&self, y: &[f64; 12], mu_fp_am2: f64) -> Result<[f64; 12], PlantError> {
        if let Some((index, &value)) = y.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(PlantError::NonFiniteState {
                model: "inertial",
                index,
                value,
            });
        }
        if !mu_fp_am2.is_finite() {
            return Err(PlantError::NonFiniteDipole {
                value_am2: mu_fp_am2,
            });
        }
        let p = self.truth.params();
        let mu = p.mu_central_m3_s2;
        let (a, b) = self.truth.mass_fractions();
        let rel = [y[0], y[1], y[2]];
        let vel = [y[3], y[4], y[5]];
        let com = [y[6], y[7], y[8]];
        let rho = dot(&rel, &rel).sqrt();
        let s = self.truth.surface_separation_m(rho)?;
        let b1 = [rel[0] / rho, rel[1] / rho, rel[2] / rho];
        let rho_dot = dot(&b1, &vel);
        let f = self.truth.flux_force_conservative_n(s, mu_fp_am2) + p.damping_n_s_m * rho_dot;
        let mut r1v = [0.0; 3];
        let mut r2v = [0.0; 3];
        let mut sum = [0.0; 3];
        for i in 0..3 {
            r1v[i] = com[i] - b * rel[i];
            r2v[i] = com[i] + a * rel[i];
            sum[i] = 2.0 * com[i] + (a - b) * rel[i];
        }
        let r1_sq = dot(&r1v, &r1v);
        let r2_sq = dot(&r2v, &r2v);
        let d12 = -dot(&rel, &sum);
        let (inv_r1_3, inv_r2_3, diff) = diff_inv_cubes(r1_sq, r2_sq, d12);
        let f_over_mred = f / self.truth.reduced_mass_kg();
        let mut out = [0.0; 12];
        for i in 0..3 {
            out[i] = vel[i];
            // Gravity difference g(R2) - g(R1) plus the internal force on the relative coordinate.
            out[3 + i] = -mu * (rel[i] * inv_r2_3 + r1v[i] * diff) - f_over_mred * b1[i];
            out[6 + i] = y[9 + i];
            // Mass-weighted gravity on the two points (the internal force cancels).
            out[9 + i] = -mu * (a * r1v[i] * inv_r1_3 + b * r2v[i] * inv_r2_3);
        }
        Ok(out)
    }
}
