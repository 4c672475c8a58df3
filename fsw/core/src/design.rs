//! Gain design about an equilibrium: the chain equilibrium -> linearization -> CARE -> K.
//!
//! This module owns the choice of weights (the paper's, unless the scenario
//! gives its own) and the bundle of everything the ground tool reports and the
//! controller needs, for one equilibrium. `no_std`, allocation-free; it runs on
//! board when the target separation changes.
//!
//! ```
//! use fsw_core::design::{design_target, TargetRoot};
//! let p = interfaces::FormationParams::default();
//! let d = design_target(&p, TargetRoot::Far, None)?;
//! assert!(!d.open_loop_stable);
//! assert!(fsw_core::lqr::is_stable(&d.eig_a_bk));
//! # Ok::<(), fsw_core::design::DesignError>(())
//! ```

use crate::linear::{linearize, linearize_equilibrium, Linear};
use crate::lqr::{
    eigenvalues5, eigenvalues6, is_stable, lqr_in_plane, Eigenvalues6, Gain, LqrError, LqrWeights,
    IN_PLANE,
};
use crate::model::{equilibria, omega_rad_s, Equilibrium, ModelError};
use core::fmt;
use interfaces::FormationParams;
use nalgebra::{Complex, SMatrix, SVector};

/// Which root of Fig. 4 to design about: the scenario's own `control.target` type
/// (one enum from the file to the design, no conversions), named for the design here.
pub use interfaces::Target as TargetRoot;

/// Why a design failed.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum DesignError {
    /// The model could not be evaluated or has no equilibrium.
    Model(ModelError),
    /// The LQR design failed.
    Lqr(LqrError),
    /// The eigenvalue iteration did not converge.
    Eigenvalues,
    /// A constant dipole offset does not move rho in the closed loop, so no integral
    /// trim on rho can act.
    IntegralNoAuthority,
    /// The integral trim at this time constant leaves the closed loop unstable.
    IntegralUnstable {
        /// The time constant asked for, in s.
        time_s: f64,
        /// The largest real part of the closed loop's eigenvalues, in 1/s.
        max_re_per_s: f64,
    },
}

impl fmt::Display for DesignError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DesignError::Model(e) => write!(f, "{e}"),
            DesignError::Lqr(e) => write!(f, "{e}"),
            DesignError::Eigenvalues => write!(f, "the eigenvalue iteration did not converge"),
            DesignError::IntegralNoAuthority => write!(
                f,
                "control.integral_time_s: a constant dipole offset does not move rho in the closed loop, no integral trim can act"
            ),
            DesignError::IntegralUnstable { time_s, max_re_per_s } => write!(
                f,
                "control.integral_time_s = {time_s} s leaves the closed loop unstable (largest real part {max_re_per_s:.3e} 1/s): choose a slower integral"
            ),
        }
    }
}

impl core::error::Error for DesignError {}

impl From<ModelError> for DesignError {
    fn from(e: ModelError) -> Self {
        DesignError::Model(e)
    }
}
impl From<LqrError> for DesignError {
    fn from(e: LqrError) -> Self {
        DesignError::Lqr(e)
    }
}

/// Everything designed about one linearization point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointDesign {
    /// Separation rho the linearization is about, in metres.
    pub rho_m: f64,
    /// u2 at that point (Omega rho), in m/s.
    pub u2_m_s: f64,
    /// Dipole held there, in A m^2.
    pub mu_am2: f64,
    /// A and B.
    pub lin: Linear,
    /// Eigenvalues of A.
    pub eig_a: Eigenvalues6,
    /// The weights used.
    pub weights: LqrWeights,
    /// K and its CARE solution.
    pub gain: Gain,
    /// Eigenvalues of A - BK.
    pub eig_a_bk: Eigenvalues6,
}

/// A design about an exact equilibrium root, with its open-loop verdict.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EquilibriumDesign {
    /// The root.
    pub eq: Equilibrium,
    /// The design at the root.
    pub at_root: PointDesign,
    /// Eigenvalues of A at the root (same as `at_root.eig_a`).
    pub eig_a: Eigenvalues6,
    /// Eigenvalues of A - BK at the root.
    pub eig_a_bk: Eigenvalues6,
    /// Open-loop stable (marginal counts as stable).
    pub open_loop_stable: bool,
}

/// Designs K about `x = [0, 0, rho, 0, u2, 0]` with `mu` held.
pub fn design_point(
    p: &FormationParams,
    rho_m: f64,
    u2_m_s: f64,
    mu_am2: f64,
    w: &LqrWeights,
) -> Result<PointDesign, DesignError> {
    let lin = linearize(p, rho_m, u2_m_s, mu_am2)?;
    finish(rho_m, u2_m_s, mu_am2, lin, w)
}

/// The gain alone about `x = [0, 0, rho, 0, u2, 0]` with `mu` held: what the flight
/// software flies. [`design_point`] adds the open- and closed-loop eigenvalues the ground
/// tool prints; the CARE already refuses a gain that does not stabilize the in-plane
/// states, so flight skips those two 6x6 Schur decompositions (a third of a re-design).
pub fn gain_point(
    p: &FormationParams,
    rho_m: f64,
    u2_m_s: f64,
    mu_am2: f64,
    w: &LqrWeights,
) -> Result<Gain, DesignError> {
    let lin = linearize(p, rho_m, u2_m_s, mu_am2)?;
    Ok(lqr_in_plane(&lin, w)?)
}

fn finish(
    rho_m: f64,
    u2_m_s: f64,
    mu_am2: f64,
    lin: Linear,
    w: &LqrWeights,
) -> Result<PointDesign, DesignError> {
    let eig_a = eigenvalues6(&lin, None).ok_or(DesignError::Eigenvalues)?;
    let gain = lqr_in_plane(&lin, w)?;
    let eig_a_bk = eigenvalues6(&lin, Some(&gain.k)).ok_or(DesignError::Eigenvalues)?;
    Ok(PointDesign {
        rho_m,
        u2_m_s,
        mu_am2,
        lin,
        eig_a,
        weights: *w,
        gain,
        eig_a_bk,
    })
}

/// Designs K about an exact equilibrium root.
pub fn design_equilibrium(
    p: &FormationParams,
    eq: &Equilibrium,
    w: &LqrWeights,
) -> Result<EquilibriumDesign, DesignError> {
    let lin = linearize_equilibrium(p, eq)?;
    let at_root = finish(eq.rho_m, eq.u2_m_s, eq.mu_bar_am2, lin, w)?;
    Ok(EquilibriumDesign {
        eq: *eq,
        eig_a: at_root.eig_a,
        eig_a_bk: at_root.eig_a_bk,
        open_loop_stable: is_stable(&at_root.eig_a),
        at_root,
    })
}

/// The weights that reproduce the paper at a root: Eq. 12's at the near (first) root,
/// Eq. 14's at every other.
pub fn paper_weights(root: TargetRoot) -> LqrWeights {
    match root {
        TargetRoot::Near => LqrWeights::PAPER_NEAR,
        TargetRoot::Far => LqrWeights::PAPER_FAR,
    }
}

/// The separation the paper linearized at: the root rounded to 0.1 mm, as Eqs. 11 and 13
/// print it (0.6201 and 0.7000 m for Table 1), in metres.
pub fn paper_rho_m(eq: &Equilibrium) -> f64 {
    libm::round(eq.rho_m * 1e4) / 1e4
}

/// The near (first) or far (last) equilibrium root.
pub fn target_equilibrium(
    p: &FormationParams,
    root: TargetRoot,
) -> Result<Equilibrium, DesignError> {
    let eqs = equilibria(p)?;
    let e = match root {
        TargetRoot::Near => eqs.first(),
        TargetRoot::Far => eqs.last(),
    };
    // `equilibria` returns at least one root or an error; this only keeps the type total.
    e.copied()
        .ok_or(DesignError::Model(ModelError::NoEquilibrium {
            s_max_m: p.s_max_m,
            s_min_m: f64::NAN,
            u1_dot_min_m_s2: f64::NAN,
        }))
}

/// Designs about the near or far root with the given weights (the paper's when `None`).
pub fn design_target(
    p: &FormationParams,
    root: TargetRoot,
    w: Option<&LqrWeights>,
) -> Result<EquilibriumDesign, DesignError> {
    let eq = target_equilibrium(p, root)?;
    let w = w.copied().unwrap_or(paper_weights(root));
    design_equilibrium(p, &eq, &w)
}

/// The design at the paper's rounded point (the root rounded to 0.1 mm, mu = mu_bar held,
/// u2 = Omega rho), which is not an exact equilibrium.
pub fn design_paper_point(
    p: &FormationParams,
    eq: &Equilibrium,
    w: &LqrWeights,
) -> Result<PointDesign, DesignError> {
    let rho = paper_rho_m(eq);
    design_point(p, rho, omega_rad_s(p) * rho, p.mu_bar_am2, w)
}

/// The integral trim on rho about one design point: Eq. 10 keeps its K, and a slow
/// integrator adds `trim`, with `d(trim)/dt = -k_i (rho - rho_ref)`.
///
/// Eq. 10 is proportional: when the truth's equilibrium dipole at rho_ref differs from the
/// design's mu_bar (a field-cooled dipole other than mu_bar, a dispersed d0), the law
/// settles where its feedback supplies the difference, off rho_ref by that difference
/// times the closed loop's DC gain. The integrator supplies it instead. k_i puts the
/// integrator's pole at `-1 / time_s` in the slow limit (k_i = 1 / (time_s G0), G0 the DC
/// gain); the design then checks the whole loop, not the limit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IntegralDesign {
    /// The closed loop's (in-plane A - BK) steady rho per constant dipole offset, in m
    /// per A m^2.
    pub dc_gain_m_per_am2: f64,
    /// The integral gain k_i, in A m^2 per (m s).
    pub k_i_am2_per_m_s: f64,
    /// The 5-state closed loop's eigenvalues (in-plane states and the trim), in 1/s.
    pub eig: [Complex<f64>; 5],
}

/// Designs the integral trim for gain `k` on `lin` at time constant `time_s`; refuses a
/// loop it would leave unstable.
pub fn integral_design(
    lin: &Linear,
    k: &[f64; 6],
    time_s: f64,
) -> Result<IntegralDesign, DesignError> {
    let mut acl = SMatrix::<f64, 4, 4>::zeros();
    let mut b4 = SVector::<f64, 4>::zeros();
    for (i, &ii) in IN_PLANE.iter().enumerate() {
        b4[i] = lin.b[ii];
        for (j, &jj) in IN_PLANE.iter().enumerate() {
            acl[(i, j)] = lin.a[(ii, jj)] - lin.b[ii] * k[jj];
        }
    }
    // Steady state of x' = Acl x + B d: x = -Acl^-1 B d; rho is the second in-plane state.
    let y = acl
        .lu()
        .solve(&b4)
        .ok_or(DesignError::IntegralNoAuthority)?;
    let g0 = -y[1];
    if !g0.is_finite() || g0 == 0.0 {
        return Err(DesignError::IntegralNoAuthority);
    }
    let k_i = 1.0 / (time_s * g0);
    let mut m = SMatrix::<f64, 5, 5>::zeros();
    for i in 0..4 {
        for j in 0..4 {
            m[(i, j)] = acl[(i, j)];
        }
        m[(i, 4)] = b4[i];
    }
    m[(4, 1)] = -k_i;
    let eig = eigenvalues5(&m).ok_or(DesignError::Eigenvalues)?;
    if !is_stable(&eig) {
        let max_re_per_s = eig.iter().map(|c| c.re).fold(f64::NEG_INFINITY, f64::max);
        return Err(DesignError::IntegralUnstable {
            time_s,
            max_re_per_s,
        });
    }
    Ok(IntegralDesign {
        dc_gain_m_per_am2: g0,
        k_i_am2_per_m_s: k_i,
        eig,
    })
}
