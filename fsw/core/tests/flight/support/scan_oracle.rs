//! The equilibrium scan the flight code used until the closed-form solve replaced it, kept verbatim as the
//! oracle the new solver is tested against (fsw/core/tests/flight/equilibria.rs) and the baseline it
//! is timed against (fsw/core/benches/equilibria.rs). Not flight code: it costs 20 000
//! residuals and 20 000 `pow` calls (386 M instructions on a Cortex-M4F).
//!
//! Each sign change on a grid of [`EQUILIBRIUM_GRID_POINTS`] points, geometric in s from
//! 1e-6 s_max to s_max, is bracketed and then bisected to adjacent floating-point
//! numbers. Roots closer together than one grid cell are missed.

use fsw_core::model::{omega_rad_s, u1_dot_at_rest_m_s2, Equilibrium};
use interfaces::FormationParams;

/// Grid points used to bracket sign changes of u1_dot.
pub const EQUILIBRIUM_GRID_POINTS: usize = 20_000;

/// Every sign change of u1_dot at rest on the grid, bisected; empty when there is none
/// (or the parameters are invalid).
pub fn scan_equilibria(p: &FormationParams) -> Vec<Equilibrium> {
    let mut out = Vec::new();
    if p.validate().is_err() {
        return out;
    }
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
            out.push(Equilibrium {
                rho_m: rho,
                s_m: rho - p.contact_rho_m(),
                u2_m_s: omega_rad_s(p) * rho,
                mu_bar_am2: p.mu_bar_am2,
            });
        }
        s_prev = s_i;
        g_prev = g_i;
    }
    out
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
