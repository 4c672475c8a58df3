//! The continuous algebraic Riccati equation (CARE) and the LQR gain of Eqs. 12 and 14.
//!
//! This module owns the solver and the mapping between the full 6-state model
//! and the in-plane subspace it is solved on. The out-of-plane pair (theta2, u3)
//! is decoupled, uncontrollable by mu_FP and undamped (eigenvalues +-2 Omega i),
//! so the 6-state CARE has no stabilizing solution; the gain is designed on the
//! in-plane states `[theta1, rho, u1, u2]` (indices 0, 2, 3, 4) and carries zeros
//! for theta2 and u3, as Eqs. 12 and 14 show.
//!
//! No maintained Rust crate solves the CARE, so this is ours, `no_std` and
//! allocation-free: the matrix sign function of the Hamiltonian with
//! determinant scaling (Byers 1987), on a problem scaled so that the quadratic
//! and constant terms have equal norms, polished by Newton-Kleinman steps. The
//! answer is checked before it is returned (residual and closed-loop stability):
//! a problem with no stabilizing solution gives an error, never a wrong gain.
//!
//! ```
//! use fsw_core::lqr::{lqr_in_plane, LqrWeights};
//! use fsw_core::{linear::linearize_equilibrium, model::equilibria};
//! let p = interfaces::FormationParams::default();
//! let far = equilibria(&p)?.as_slice()[1];
//! let lin = linearize_equilibrium(&p, &far)?;
//! let w = LqrWeights { q_diag: [0.0, 0.0, 1e3, 0.0, 0.0, 0.0], r: 1.0 };
//! let g = lqr_in_plane(&lin, &w)?;
//! assert!((g.k[3] - -1097.0).abs() < 1.5); // Eq. 14
//! # Ok::<(), Box<dyn core::error::Error>>(())
//! ```

use crate::linear::{Linear, Mat6};
use core::fmt;
use nalgebra::{Complex, SMatrix, SVector};

type Mat4 = SMatrix<f64, 4, 4>;
type Mat8 = SMatrix<f64, 8, 8>;
type Mat16 = SMatrix<f64, 16, 16>;

/// Indices of the in-plane states [theta1, rho, u1, u2] in the 6-state vector.
pub const IN_PLANE: [usize; 4] = [0, 2, 3, 4];
/// Indices of the out-of-plane states [theta2, u3], uncontrollable by mu_FP.
pub const OUT_OF_PLANE: [usize; 2] = [1, 5];

/// Six complex eigenvalues as (re, im) pairs.
pub type Eigenvalues6 = [Complex<f64>; 6];

/// LQR weights: a diagonal state weight Q and a scalar input weight R.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LqrWeights {
    /// Diagonal of Q in the order [theta1, theta2, rho, u1, u2, u3]; entries 1 and 5 must be 0.
    pub q_diag: [f64; 6],
    /// Input weight R (> 0), per (A m^2)^2.
    pub r: f64,
}

impl LqrWeights {
    /// The weights that reproduce Eq. 14 at the far equilibrium.
    pub const PAPER_FAR: LqrWeights = LqrWeights {
        q_diag: [0.0, 0.0, 1e3, 0.0, 0.0, 0.0],
        r: 1.0,
    };
    /// The weights that reproduce Eq. 12 at the paper's near point (0.6201 m, 0.2212 held).
    pub const PAPER_NEAR: LqrWeights = LqrWeights {
        q_diag: [0.0, 0.0, 1e3, 1e6, 0.0, 0.0],
        r: 1.0,
    };

    /// Checks the weights: Q diagonal, finite and >= 0 (positive semidefinite), zero on the
    /// uncontrollable out-of-plane states; R finite and > 0.
    pub fn validate(&self) -> Result<(), LqrError> {
        for (i, &q) in self.q_diag.iter().enumerate() {
            if !q.is_finite() || q < 0.0 {
                return Err(LqrError::QNotPsd { index: i, value: q });
            }
            if OUT_OF_PLANE.contains(&i) && q != 0.0 {
                return Err(LqrError::QOutOfPlane { index: i, value: q });
            }
        }
        if !self.r.is_finite() || self.r <= 0.0 {
            return Err(LqrError::RNotPositive { value: self.r });
        }
        Ok(())
    }
}

/// Why no gain could be designed.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum LqrError {
    /// A Q entry is negative or not finite, so Q is not positive semidefinite.
    QNotPsd {
        /// Index in [theta1, theta2, rho, u1, u2, u3].
        index: usize,
        /// The value given.
        value: f64,
    },
    /// A Q entry weights theta2 or u3, which mu_FP cannot move.
    QOutOfPlane {
        /// Index 1 (theta2) or 5 (u3).
        index: usize,
        /// The value given.
        value: f64,
    },
    /// R is not a finite positive number.
    RNotPositive {
        /// The value given.
        value: f64,
    },
    /// The matrices hold a NaN or infinity.
    NotFinite,
    /// The sign iteration did not converge: the Hamiltonian has eigenvalues on or near the
    /// imaginary axis, i.e. (A, B) is not stabilizable or (Q, A) not detectable.
    NoConvergence {
        /// Iterations run.
        iterations: u32,
    },
    /// A matrix that must be inverted is singular.
    Singular,
    /// The candidate solution does not satisfy the CARE to the required accuracy.
    Residual {
        /// ||A'P + PA - P B R^-1 B' P + Q|| / ||Q||.
        relative: f64,
    },
    /// The candidate solution does not stabilize A - BK: no stabilizing solution exists.
    NotStabilizing {
        /// The largest closed-loop real part, in 1/s.
        max_real: f64,
    },
}

impl fmt::Display for LqrError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        const NAMES: [&str; 6] = ["theta1", "theta2", "rho", "u1", "u2", "u3"];
        match *self {
            LqrError::QNotPsd { index, value } => write!(
                f,
                "control.q_diag[{index}] ({}) = {value}: Q must be positive semidefinite, allowed 0 ..= 1e15",
                NAMES.get(index).copied().unwrap_or("?")
            ),
            LqrError::QOutOfPlane { index, value } => write!(
                f,
                "control.q_diag[{index}] ({}) = {value} must be 0: the out-of-plane pair theta2/u3 is uncontrollable by mu_FP, so weighting it leaves the CARE without a stabilizing solution",
                NAMES.get(index).copied().unwrap_or("?")
            ),
            LqrError::RNotPositive { value } => {
                write!(f, "control.r = {value} must be a finite number > 0")
            }
            LqrError::NotFinite => write!(f, "the linear system holds a NaN or infinity"),
            LqrError::NoConvergence { iterations } => write!(
                f,
                "CARE: the sign iteration did not converge in {iterations} iterations: (A, B) is not stabilizable or (Q, A) not detectable"
            ),
            LqrError::Singular => write!(f, "CARE: a matrix to invert is singular"),
            LqrError::Residual { relative } => write!(
                f,
                "CARE: no accurate stabilizing solution (relative residual {relative:e} > 1e-9)"
            ),
            LqrError::NotStabilizing { max_real } => write!(
                f,
                "CARE: the solution does not stabilize A - BK (largest real part {max_real:e} 1/s): no stabilizing solution exists"
            ),
        }
    }
}

impl core::error::Error for LqrError {}

/// The solution of the in-plane CARE.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CareSolution {
    /// The stabilizing solution P (4x4, symmetric), in-plane order [theta1, rho, u1, u2].
    pub p: Mat4,
    /// ||A'P + PA - P B R^-1 B' P + Q||_F / ||Q||_F (absolute when Q = 0).
    pub residual_rel: f64,
    /// Sign iterations used.
    pub iterations: u32,
}

/// An LQR design on the full 6-state model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gain {
    /// Gain K (1x6) of Eq. 10, order [theta1, theta2, rho, u1, u2, u3], zeros at theta2 and u3.
    pub k: [f64; 6],
    /// The CARE it came from.
    pub care: CareSolution,
}

/// Largest relative CARE residual accepted.
pub const CARE_RESIDUAL_TOL: f64 = 1e-9;

/// Solves A'P + PA - P B R^-1 B' P + Q = 0 for the stabilizing P (4 states, one input).
#[allow(non_snake_case)]
pub fn care4(a: &Mat4, b: &SVector<f64, 4>, q: &Mat4, r: f64) -> Result<CareSolution, LqrError> {
    if a.iter()
        .chain(b.iter())
        .chain(q.iter())
        .any(|v| !v.is_finite())
        || !r.is_finite()
    {
        return Err(LqrError::NotFinite);
    }
    if r <= 0.0 {
        return Err(LqrError::RNotPositive { value: r });
    }
    let g = b * b.transpose() / r;
    let q_norm = q.norm();
    let g_norm = g.norm();
    if g_norm == 0.0 {
        return Err(LqrError::NotStabilizing { max_real: f64::NAN });
    }
    // Scale so that the quadratic and constant terms have equal norms:
    // X = alpha X' solves A'X' + X'A - X'(alpha G)X' + Q/alpha = 0.
    let alpha = if q_norm > 0.0 {
        libm::sqrt(q_norm / g_norm)
    } else {
        1.0
    };
    let gs = g * alpha;
    let qs = q / alpha;

    let mut h = Mat8::zeros();
    h.fixed_view_mut::<4, 4>(0, 0).copy_from(a);
    h.fixed_view_mut::<4, 4>(0, 4).copy_from(&(-gs));
    h.fixed_view_mut::<4, 4>(4, 0).copy_from(&(-qs));
    h.fixed_view_mut::<4, 4>(4, 4).copy_from(&(-a.transpose()));

    // Newton iteration for sign(H) with determinant scaling.
    const MAX_ITER: u32 = 100;
    let mut z = h;
    let mut iterations = 0;
    let mut converged = false;
    while iterations < MAX_ITER {
        iterations += 1;
        // One LU gives both: nalgebra's `try_inverse` and `determinant` would each factor
        // Z again (the same pivoting, so the bits are the same), and the sign iteration is
        // most of the design's time.
        let lu = z.lu();
        let zi = lu.try_inverse().ok_or(LqrError::Singular)?;
        let det = lu.determinant().abs();
        let c = if det.is_finite() && det > 0.0 {
            libm::pow(det, -1.0 / 8.0)
        } else {
            1.0
        };
        let z_next = (z * c + zi / c) * 0.5;
        let delta = (z_next - z).norm();
        let scale = z_next.norm();
        z = z_next;
        if !scale.is_finite() {
            return Err(LqrError::NotFinite);
        }
        if delta <= 1e-13 * scale {
            converged = true;
            break;
        }
    }
    if !converged {
        return Err(LqrError::NoConvergence { iterations });
    }
    // The stable invariant subspace [I; X] of H satisfies (W + I)[I; X] = 0.
    let w11 = z.fixed_view::<4, 4>(0, 0).into_owned();
    let w12 = z.fixed_view::<4, 4>(0, 4).into_owned();
    let w21 = z.fixed_view::<4, 4>(4, 0).into_owned();
    let w22 = z.fixed_view::<4, 4>(4, 4).into_owned();
    let mut lhs = SMatrix::<f64, 8, 4>::zeros();
    lhs.fixed_view_mut::<4, 4>(0, 0).copy_from(&w12);
    lhs.fixed_view_mut::<4, 4>(4, 0)
        .copy_from(&(w22 + Mat4::identity()));
    let mut rhs = SMatrix::<f64, 8, 4>::zeros();
    rhs.fixed_view_mut::<4, 4>(0, 0)
        .copy_from(&(-(w11 + Mat4::identity())));
    rhs.fixed_view_mut::<4, 4>(4, 0).copy_from(&(-w21));
    // Least squares through the normal equations of a well-conditioned 8x4 system.
    let nt = lhs.transpose();
    let xs = (nt * lhs)
        .try_inverse()
        .ok_or(LqrError::NotStabilizing { max_real: f64::NAN })?
        * (nt * rhs);
    let mut xs = (xs + xs.transpose()) * 0.5;

    // Newton-Kleinman polish: each step solves a Lyapunov equation exactly (Kronecker form).
    let res = |x: &Mat4| a.transpose() * x + x * a - x * gs * x + qs;
    let mut best = res(&xs).norm();
    for _ in 0..4 {
        let ac = a - gs * xs;
        let c = qs + xs * gs * xs;
        let Some(x_new) = lyapunov4(&ac, &c) else {
            break;
        };
        let x_new = (x_new + x_new.transpose()) * 0.5;
        let r_new = res(&x_new).norm();
        if r_new.is_finite() && r_new < best {
            best = r_new;
            xs = x_new;
        } else {
            break;
        }
    }
    let p = xs * alpha;
    let residual = (a.transpose() * p + p * a - p * g * p + q).norm();
    let residual_rel = if q_norm > 0.0 {
        residual / q_norm
    } else {
        residual
    };
    // NaN fails too.
    if residual_rel.is_nan() || residual_rel > CARE_RESIDUAL_TOL {
        return Err(LqrError::Residual {
            relative: residual_rel,
        });
    }
    // Stabilizing check on A - G P.
    let ac = a - g * p;
    let eig = eigenvalues4(&ac).ok_or(LqrError::NoConvergence { iterations })?;
    let max_re = eig.iter().map(|c| c.re).fold(f64::NEG_INFINITY, f64::max);
    let max_abs = eig.iter().map(cabs).fold(0.0, f64::max);
    if max_re.is_nan() || max_re >= 0.0 || max_re > -1e-14 * max_abs {
        return Err(LqrError::NotStabilizing { max_real: max_re });
    }
    Ok(CareSolution {
        p,
        residual_rel,
        iterations,
    })
}

/// Solves Ac' X + X Ac + C = 0 for X (4x4) through the 16x16 Kronecker system.
fn lyapunov4(ac: &Mat4, c: &Mat4) -> Option<Mat4> {
    let at = ac.transpose();
    let mut m = Mat16::zeros();
    // vec(A'X + XA) = (I kron A' + A' kron I) vec(X), column-major vec.
    for i in 0..4 {
        for j in 0..4 {
            for k in 0..4 {
                // (I kron A'): block (j,j) is A'; row i + 4j, col k + 4j.
                m[(i + 4 * j, k + 4 * j)] += at[(i, k)];
                // (A' kron I): block (j, k) is A'[(j,k)] I; row i + 4j, col i + 4k.
                m[(i + 4 * j, i + 4 * k)] += at[(j, k)];
            }
        }
    }
    let mut rhs = SVector::<f64, 16>::zeros();
    for j in 0..4 {
        for i in 0..4 {
            rhs[i + 4 * j] = -c[(i, j)];
        }
    }
    let sol = m.lu().solve(&rhs)?;
    let mut x = Mat4::zeros();
    for j in 0..4 {
        for i in 0..4 {
            x[(i, j)] = sol[i + 4 * j];
        }
    }
    Some(x)
}

macro_rules! eigenvalues_n {
    ($name:ident, $n:literal) => {
        /// The eigenvalues of a square matrix through nalgebra's real Schur form, sorted by
        /// real part with each conjugate pair adjacent (positive imaginary part first);
        /// `None` if the QR iteration does not converge.
        pub fn $name(m: &SMatrix<f64, $n, $n>) -> Option<[Complex<f64>; $n]> {
            let schur = nalgebra::linalg::Schur::try_new(*m, f64::EPSILON, 10_000)?;
            let ev = schur.complex_eigenvalues();
            let mut out = [Complex::new(0.0, 0.0); $n];
            for (o, e) in out.iter_mut().zip(ev.iter()) {
                *o = *e;
            }
            sort_eigenvalues(&mut out);
            Some(out)
        }
    };
}
eigenvalues_n!(eigenvalues4, 4);
eigenvalues_n!(eigenvalues5, 5);
eigenvalues_n!(eigenvalues_6x6, 6);

/// |z| of a complex number.
pub fn cabs(c: &Complex<f64>) -> f64 {
    libm::hypot(c.re, c.im)
}

/// Sorts eigenvalues by decreasing |Im|, then by real part, with conjugate pairs
/// (positive imaginary part first) adjacent: the order of the paper's tables.
fn sort_eigenvalues(ev: &mut [Complex<f64>]) {
    // Insertion sort: no allocation, six entries.
    let key = |c: &Complex<f64>| (c.re, -c.im);
    for i in 1..ev.len() {
        let mut j = i;
        while j > 0 {
            let (a, b) = (key(&ev[j - 1]), key(&ev[j]));
            if a.0 < b.0 || (a.0 == b.0 && a.1 <= b.1) {
                break;
            }
            ev.swap(j - 1, j);
            j -= 1;
        }
    }
}

/// The 6x6 eigenvalues of A, or of A - BK when `k` is given.
pub fn eigenvalues6(lin: &Linear, k: Option<&[f64; 6]>) -> Option<Eigenvalues6> {
    let mut m: Mat6 = lin.a;
    if let Some(k) = k {
        for i in 0..6 {
            for j in 0..6 {
                m[(i, j)] -= lin.b[i] * k[j];
            }
        }
    }
    eigenvalues_6x6(&m)
}

/// Open-loop (or closed-loop) stability verdict: every real part at most
/// `1e-9 max |lambda|` (marginal counts as stable).
pub fn is_stable(ev: &[Complex<f64>]) -> bool {
    let max_abs = ev.iter().map(cabs).fold(0.0, f64::max);
    ev.iter().all(|c| c.re <= MARGINAL_REL_TOL * max_abs)
}

/// Relative tolerance below which a real part counts as zero (marginal stability).
pub const MARGINAL_REL_TOL: f64 = 1e-9;

/// The LQR gain K (1x6) for the 6-state system, designed on the in-plane subspace.
pub fn lqr_in_plane(lin: &Linear, w: &LqrWeights) -> Result<Gain, LqrError> {
    w.validate()?;
    let mut a4 = Mat4::zeros();
    let mut b4 = SVector::<f64, 4>::zeros();
    let mut q4 = Mat4::zeros();
    for (i, &ii) in IN_PLANE.iter().enumerate() {
        for (j, &jj) in IN_PLANE.iter().enumerate() {
            a4[(i, j)] = lin.a[(ii, jj)];
        }
        b4[i] = lin.b[ii];
        q4[(i, i)] = w.q_diag[ii];
    }
    let care = care4(&a4, &b4, &q4, w.r)?;
    let k4 = b4.transpose() * care.p / w.r;
    let mut k = [0.0; 6];
    for (i, &ii) in IN_PLANE.iter().enumerate() {
        k[ii] = k4[i];
    }
    Ok(Gain { k, care })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::prelude::rust_2021::*;

    #[test]
    fn scalar_care_matches_closed_form() {
        // x' = a x + b u: p = (a + sqrt(a^2 + b^2 q / r)) r / b^2, in the 4x4 embedding
        // with three decoupled stable states.
        let mut a = Mat4::zeros();
        a[(0, 0)] = 0.7;
        a[(1, 1)] = -1.0;
        a[(2, 2)] = -2.0;
        a[(3, 3)] = -3.0;
        let mut b = SVector::<f64, 4>::zeros();
        b[0] = 2.0;
        let mut q = Mat4::zeros();
        q[(0, 0)] = 5.0;
        let s = care4(&a, &b, &q, 0.5).unwrap();
        let p_exact = (0.7 + libm::sqrt(0.49 + 4.0 * 5.0 / 0.5)) * 0.5 / 4.0;
        assert!(
            (s.p[(0, 0)] - p_exact).abs() < 1e-12 * p_exact,
            "{}",
            s.p[(0, 0)]
        );
        assert!(s.p[(1, 1)].abs() < 1e-12);
    }

    #[test]
    fn unstabilizable_pair_is_an_error() {
        // An unstable mode that the input cannot reach.
        let mut a = Mat4::zeros();
        a[(0, 0)] = 0.5;
        a[(1, 1)] = -1.0;
        a[(2, 2)] = -2.0;
        a[(3, 3)] = -3.0;
        let mut b = SVector::<f64, 4>::zeros();
        b[1] = 1.0;
        let q = Mat4::identity();
        assert!(care4(&a, &b, &q, 1.0).is_err());
        // An undamped mode that the input cannot reach, weighted: Hamiltonian eigenvalues on
        // the imaginary axis.
        let mut a = Mat4::zeros();
        a[(0, 1)] = 1.0;
        a[(1, 0)] = -1.0;
        a[(2, 2)] = -1.0;
        a[(3, 3)] = -1.0;
        let mut b = SVector::<f64, 4>::zeros();
        b[2] = 1.0;
        assert!(care4(&a, &b, &Mat4::identity(), 1.0).is_err());
    }

    #[test]
    fn weights_are_validated_with_reasons() {
        let w = LqrWeights {
            q_diag: [0.0, 1.0, 1e3, 0.0, 0.0, 0.0],
            r: 1.0,
        };
        let e = w.validate().unwrap_err();
        assert!(matches!(e, LqrError::QOutOfPlane { index: 1, .. }));
        let w = LqrWeights {
            q_diag: [0.0, 0.0, -1.0, 0.0, 0.0, 0.0],
            r: 1.0,
        };
        assert!(matches!(
            w.validate(),
            Err(LqrError::QNotPsd { index: 2, .. })
        ));
        let w = LqrWeights {
            q_diag: [0.0; 6],
            r: 0.0,
        };
        assert!(matches!(w.validate(), Err(LqrError::RNotPositive { .. })));
    }
}
