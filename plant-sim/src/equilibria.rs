//! The Fig. 4 equilibrium separations of the truth model, and the run's initial state.
//!
//! This module owns how the plant process finds the equilibrium it starts
//! next to: the zeros in rho of the along-**b1** acceleration at the
//! equilibrium configuration of Eq. 8 ([`Truth::equilibrium_residual_m_s2`]),
//! found with the plant's own truth model (never the FSW's design model, so
//! that agreement between the two stays a test). The zeros are bracketed on a
//! log-spaced grid of surface separations from a small fraction of `d0` up to
//! `s_max_m`, then bisected in rho to the last bit.
//!
//! ```
//! use interfaces::FormationParams;
//! use plant_sim::{equilibria, truth::Truth};
//! let truth = Truth::new(FormationParams::default())?;
//! let (near, far) = equilibria::near_far_roots(&truth, 0.2212).expect("two roots");
//! assert!((near - 0.6201).abs() < 0.5e-4 && (far - 0.7000).abs() < 0.5e-4);
//! # Ok::<(), plant_sim::PlantError>(())
//! ```

use crate::error::PlantError;
use crate::truth::Truth;
use interfaces::scenario::{Scenario, Target};

/// Grid cells of the bracketing scan (log-spaced in the surface separation).
const SCAN_CELLS: usize = 20_000;

/// Bisection of the residual between `lo` and `hi` (residuals `flo`, `fhi` of opposite signs), in rho.
fn bisect(truth: &Truth, mu_am2: f64, mut lo: f64, mut flo: f64, mut hi: f64) -> f64 {
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        let Ok(fm) = truth.equilibrium_residual_m_s2(mid, mu_am2) else {
            break;
        };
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

/// Every zero of the Fig. 4 residual for dipole `mu_am2`, in rho (metres), ascending,
/// between a surface separation of `min(d0, s_max) / 100` and `s_max_m`.
///
/// Two zeros closer than one grid cell (relative width about 4e-4) are missed.
pub fn fig4_roots(truth: &Truth, mu_am2: f64) -> Vec<f64> {
    let p = truth.params();
    let contact = p.delta1_m + p.delta2_m;
    let s_hi = p.s_max_m;
    let s_lo = (p.d0_m.min(s_hi) * 1e-2).max(f64::MIN_POSITIVE);
    let ratio = s_hi / s_lo;
    let mut roots = Vec::new();
    let mut prev: Option<(f64, f64)> = None;
    for i in 0..=SCAN_CELLS {
        let s = if i == SCAN_CELLS {
            s_hi
        } else {
            s_lo * libm::pow(ratio, i as f64 / SCAN_CELLS as f64)
        };
        let rho = contact + s;
        let Ok(v) = truth.equilibrium_residual_m_s2(rho, mu_am2) else {
            prev = None;
            continue;
        };
        if v == 0.0 {
            roots.push(rho);
        } else if let Some((r0, v0)) = prev {
            if v0 != 0.0 && (v0 < 0.0) != (v < 0.0) {
                roots.push(bisect(truth, mu_am2, r0, v0, rho));
            }
        }
        prev = Some((rho, v));
    }
    roots
}

/// The smallest (near) and largest (far) zero of the Fig. 4 residual, or `None`
/// when there is none. With a single zero both are that zero.
pub fn near_far_roots(truth: &Truth, mu_am2: f64) -> Option<(f64, f64)> {
    let roots = fig4_roots(truth, mu_am2);
    Some((*roots.first()?, *roots.last()?))
}

/// Why the initial state of a scenario could not be formed.
#[derive(Debug, Clone, PartialEq)]
pub enum InitialStateError {
    /// The formation parameters were refused by the truth model.
    Plant(PlantError),
    /// The residual has no zero in the model's range for this mu_bar.
    NoEquilibrium {
        /// formation.mu_bar_am2, in A m^2.
        mu_bar_am2: f64,
        /// formation.s_max_m, in metres.
        s_max_m: f64,
    },
    /// `target = "far"` but there is only one equilibrium.
    NoFarRoot {
        /// The only zero, in metres.
        rho_m: f64,
    },
}

impl core::fmt::Display for InitialStateError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            InitialStateError::Plant(e) => write!(f, "{e}"),
            InitialStateError::NoEquilibrium {
                mu_bar_am2,
                s_max_m,
            } => write!(
                f,
                "formation.mu_bar_am2 = {mu_bar_am2}: the truth model has no equilibrium (Fig. 4 zero) with surface separation up to formation.s_max_m = {s_max_m} m"
            ),
            InitialStateError::NoFarRoot { rho_m } => write!(
                f,
                "control.target = \"far\": the truth model has only one equilibrium, rho = {rho_m} m"
            ),
        }
    }
}

impl std::error::Error for InitialStateError {}

/// The equilibrium separation rho0 the scenario targets (`control.target`), in metres,
/// for the nominal `formation.mu_bar_am2`.
pub fn target_rho_m(truth: &Truth, scenario: &Scenario) -> Result<f64, InitialStateError> {
    let mu = scenario.formation.mu_bar_am2;
    let roots = fig4_roots(truth, mu);
    let (Some(&near), Some(&far)) = (roots.first(), roots.last()) else {
        return Err(InitialStateError::NoEquilibrium {
            mu_bar_am2: mu,
            s_max_m: scenario.formation.s_max_m,
        });
    };
    match scenario.control.target {
        Target::Near => Ok(near),
        Target::Far if roots.len() >= 2 => Ok(far),
        Target::Far => Err(InitialStateError::NoFarRoot { rho_m: far }),
    }
}

/// The run's initial state x0 = x_bar + `scenario.initial`, x_bar =
/// [0, 0, rho0, 0, Omega rho0, 0] at the target root; also returns rho0.
pub fn initial_state(scenario: &Scenario) -> Result<([f64; 6], f64), InitialStateError> {
    let truth = Truth::new(scenario.formation).map_err(InitialStateError::Plant)?;
    let rho0 = target_rho_m(&truth, scenario)?;
    let mut x0 = truth.equilibrium_state(rho0);
    for (x, d) in x0.iter_mut().zip(scenario.initial.as_array()) {
        *x += d;
    }
    Ok((x0, rho0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use interfaces::FormationParams;

    #[test]
    fn matches_the_truth_module_roots_for_table1() {
        let truth = Truth::new(FormationParams::default()).unwrap();
        let roots = fig4_roots(&truth, 0.2212);
        assert_eq!(roots.len(), 2, "{roots:?}");
        let (near, far) = crate::truth::tests::table1_roots(&truth);
        assert!((roots[0] - near).abs() < 1e-13, "{} vs {near}", roots[0]);
        assert!((roots[1] - far).abs() < 1e-13, "{} vs {far}", roots[1]);
        for r in roots {
            let v = truth.equilibrium_residual_m_s2(r, 0.2212).unwrap();
            assert!(v.abs() < 1e-15, "{v:e}");
        }
    }

    #[test]
    fn initial_state_adds_offsets_to_the_target_root() {
        let mut sc = Scenario::default();
        sc.control.target = Target::Near;
        sc.initial.d_rho_m = 0.005;
        let (x0, rho0) = initial_state(&sc).unwrap();
        assert!((rho0 - 0.6201).abs() < 0.5e-4);
        assert_eq!(x0[2], rho0 + 0.005);
        let truth = Truth::new(sc.formation).unwrap();
        assert_eq!(x0[4], truth.omega_rad_s() * rho0);
        sc.control.target = Target::Far;
        let (_, far) = initial_state(&sc).unwrap();
        assert!((far - 0.7).abs() < 0.5e-4);
    }
}
