//! The structured equilibrium solver (`fsw_core::model::equilibria`) against the 20 000-point
//! scan it replaced (tests/support/scan_oracle.rs), on the paper's Table 1, on a seeded,
//! dispersed set of 1000 formations, and on odd parameter sets the scan could not resolve
//! (two roots inside one of its grid cells), with one root, and with none.
// Test code: a failed expectation is the test failing (the core's no-panic lints are for flight code).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

#[path = "support/scan_oracle.rs"]
mod scan_oracle;

use fsw_core::model::{equilibria, mu_bar_am2, u1_dot_at_rest_m_s2, Equilibrium, ModelError};
use interfaces::FormationParams;
use scan_oracle::scan_equilibria;

/// The acceptance bound of the closed-form equilibrium solve, in metres.
const TOL_M: f64 = 1e-12;

/// SplitMix64: a seeded, dependency-free stream for the dispersion.
struct Rng(u64);
impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    /// Uniform in [lo, hi).
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
    }
    /// Log-uniform in [lo, hi).
    fn log_uniform(&mut self, lo: f64, hi: f64) -> f64 {
        (self.uniform(lo.ln(), hi.ln())).exp()
    }
}

/// A formation dispersed about Table 1: masses, radii, d0, mu_bar, damping, orbit and range.
fn dispersed(rng: &mut Rng) -> FormationParams {
    let t1 = FormationParams::default();
    FormationParams {
        m1_kg: rng.log_uniform(20.0, 500.0),
        m2_kg: rng.log_uniform(20.0, 500.0),
        delta1_m: rng.uniform(0.1, 1.0),
        delta2_m: rng.uniform(0.1, 1.0),
        d0_m: rng.log_uniform(0.005, 0.08),
        mu_bar_am2: t1.mu_bar_am2 * rng.log_uniform(0.5, 4.0),
        damping_n_s_m: rng.uniform(0.0, 5.0),
        altitude_m: rng.log_uniform(3.0e5, 3.6e7),
        s_max_m: rng.log_uniform(0.2, 3.0),
        ..t1
    }
}

/// Compares the solver with the oracle on one formation; returns (roots, roots bit-equal).
fn compare(p: &FormationParams, what: &str) -> (usize, usize) {
    let want = scan_equilibria(p);
    let got = match equilibria(p) {
        Ok(v) => v.to_vec(),
        Err(ModelError::NoEquilibrium { .. }) => Vec::new(),
        Err(e) => panic!("{what}: {e} for {p:?}"),
    };
    assert_eq!(
        got.len(),
        want.len(),
        "{what}: solver {got:?} vs scan {want:?} for {p:?}"
    );
    let mut bit_equal = 0;
    for (g, w) in got.iter().zip(&want) {
        assert!(
            (g.rho_m - w.rho_m).abs() <= TOL_M,
            "{what}: rho {} vs scan {} ({:e} m) for {p:?}",
            g.rho_m,
            w.rho_m,
            g.rho_m - w.rho_m
        );
        assert_eq!(g.mu_bar_am2, w.mu_bar_am2);
        assert!((g.s_m - w.s_m).abs() <= TOL_M && (g.u2_m_s - w.u2_m_s).abs() <= 1e-15);
        if g.rho_m.to_bits() == w.rho_m.to_bits() {
            bit_equal += 1;
        }
    }
    (want.len(), bit_equal)
}

/// A root is a sign change of the exact residual between its float neighbours (or a zero).
fn is_sign_change(p: &FormationParams, e: &Equilibrium) -> bool {
    let g = |rho: f64| u1_dot_at_rest_m_s2(p, rho, p.mu_bar_am2);
    let below = f64::from_bits(e.rho_m.to_bits() - 1);
    let above = f64::from_bits(e.rho_m.to_bits() + 1);
    let (gb, g0, ga) = (g(below), g(e.rho_m), g(above));
    g0 == 0.0 || (gb > 0.0) != (g0 > 0.0) || (g0 > 0.0) != (ga > 0.0)
}

#[test]
fn table1_roots_are_the_scans_bit_for_bit() {
    let p = FormationParams::default();
    let got = equilibria(&p).unwrap();
    let want = scan_equilibria(&p);
    assert_eq!(got.len(), 2);
    assert_eq!(want.len(), 2);
    for (g, w) in got.iter().zip(&want) {
        // Bit-equal: the telemetry of every canonical scenario is pinned on these numbers.
        assert_eq!(
            g.rho_m.to_bits(),
            w.rho_m.to_bits(),
            "{} vs {}",
            g.rho_m,
            w.rho_m
        );
        assert_eq!(g, w);
        assert!(is_sign_change(&p, g));
    }
    // Fig. 4 / Eqs. 11 and 13.
    assert!((got[0].rho_m - 0.6201).abs() < 5e-5 && (got[1].rho_m - 0.7000).abs() < 5e-5);
    // The paper-radius variant of the same set.
    let p = FormationParams {
        r_central_m: 6_377_400.0,
        ..FormationParams::default()
    };
    assert_eq!(compare(&p, "paper radius"), (2, 2));
}

#[test]
fn a_thousand_dispersed_formations_match_the_scan() {
    let mut rng = Rng(0x5eed_0012_0005);
    let (mut roots, mut bit_equal, mut two, mut one, mut none) = (0, 0, 0, 0, 0);
    for i in 0..1000 {
        let p = dispersed(&mut rng);
        let (n, b) = compare(&p, &format!("formation {i}"));
        roots += n;
        bit_equal += b;
        match n {
            0 => none += 1,
            1 => one += 1,
            _ => two += 1,
        }
    }
    println!(
        "1000 formations: {two} with two roots, {one} with one, {none} with none; \
         {bit_equal} of {roots} roots bit-equal to the scan"
    );
    // The dispersion must exercise the interesting cases, not only the easy one.
    assert!(two > 500 && one > 20 && none > 5, "{two} {one} {none}");
    assert_eq!(
        bit_equal, roots,
        "roots that differ from the scan in the last bits"
    );
}

/// The dipole of Fig. 3 at its minimum over rho (the weakest that holds any separation),
/// found by golden-section search on `mu_bar_am2`, independent of the solver.
fn weakest_holding_dipole(p: &FormationParams) -> (f64, f64) {
    let c = p.contact_rho_m();
    let (mut a, mut b) = (c + p.d0_m * 1.0001, c + p.d0_m * 3.0);
    let phi = 0.5 * (5f64.sqrt() - 1.0);
    let f = |rho: f64| mu_bar_am2(p, rho).unwrap();
    for _ in 0..200 {
        let x1 = b - phi * (b - a);
        let x2 = a + phi * (b - a);
        if f(x1) < f(x2) {
            b = x2;
        } else {
            a = x1;
        }
    }
    let rho = 0.5 * (a + b);
    (f(rho), rho)
}

#[test]
fn close_roots_inside_one_scan_cell_are_told_apart() {
    let t1 = FormationParams::default();
    let (mu_min, rho_c) = weakest_holding_dipole(&t1);
    for eps in [1e-4, 1e-6, 1e-8, 1e-10, 1e-12, 1e-14] {
        let p = FormationParams {
            mu_bar_am2: mu_min * (1.0 + eps),
            ..t1
        };
        let eq = equilibria(&p).unwrap_or_else(|e| panic!("eps {eps}: {e}"));
        assert_eq!(eq.len(), 2, "eps {eps}: {eq:?}");
        let (near, far) = (eq[0], eq[1]);
        assert!(
            near.rho_m < rho_c && rho_c < far.rho_m,
            "eps {eps}: {eq:?} vs {rho_c}"
        );
        for e in [near, far] {
            assert!(is_sign_change(&p, &e), "eps {eps}: {e:?} is no sign change");
            // Independent check through Fig. 3: mu_bar(root) is the dipole held.
            let mu = mu_bar_am2(&p, e.rho_m).unwrap();
            assert!((mu - p.mu_bar_am2).abs() <= 1e-9 * mu, "eps {eps}: {mu}");
        }
        // The split grows as sqrt(eps) about the minimum of Fig. 3.
        let split = far.rho_m - near.rho_m;
        println!(
            "eps {eps:e}: roots {} and {} m, {split:e} m apart",
            near.rho_m, far.rho_m
        );
        if eps <= 1e-8 {
            // Inside one scan cell (~1.9e-5 m there): the scan sees no sign change at all.
            assert!(split < 1.9e-5, "eps {eps}: {split}");
            assert!(scan_equilibria(&p).is_empty(), "eps {eps}");
        } else {
            assert_eq!(compare(&p, &format!("eps {eps}")).0, 2);
        }
    }
    // Just below the weakest holding dipole: no root, and the error says where it came closest.
    let p = FormationParams {
        mu_bar_am2: mu_min * (1.0 - 1e-6),
        ..t1
    };
    match equilibria(&p) {
        Err(ModelError::NoEquilibrium {
            s_min_m,
            u1_dot_min_m_s2,
            ..
        }) => {
            assert!(u1_dot_min_m_s2 > 0.0);
            assert!(
                (s_min_m + p.contact_rho_m() - rho_c).abs() < 1e-4,
                "{s_min_m}"
            );
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn one_root_when_the_far_root_is_out_of_range_or_pushed_away() {
    // s_max between the two roots of Table 1.
    let p = FormationParams {
        s_max_m: 0.05,
        ..FormationParams::default()
    };
    let eq = equilibria(&p).unwrap();
    assert_eq!(eq.len(), 1);
    assert!((eq[0].rho_m - 0.6201).abs() < 5e-5);
    assert_eq!(compare(&p, "s_max 0.05"), (1, 1));
    // A strong dipole pushes the far root beyond s_max = 1 m.
    let p = FormationParams {
        mu_bar_am2: 40.0,
        ..FormationParams::default()
    };
    let eq = equilibria(&p).unwrap();
    assert_eq!(eq.len(), 1, "{eq:?}");
    assert!(eq[0].s_m > p.d0_m && eq[0].s_m < 1.01 * p.d0_m);
    assert_eq!(compare(&p, "mu 40").0, 1);
    // The far root exactly at the end of the range is still found (s_max just past it).
    let far = equilibria(&FormationParams::default()).unwrap()[1];
    let p = FormationParams {
        s_max_m: far.s_m * (1.0 + 1e-12),
        ..FormationParams::default()
    };
    assert_eq!(compare(&p, "s_max at the far root"), (2, 2));
}

#[test]
fn no_root_is_a_clear_error() {
    for (p, why) in [
        (
            FormationParams {
                mu_bar_am2: 0.01,
                ..FormationParams::default()
            },
            "too weak",
        ),
        (
            FormationParams {
                s_max_m: 0.015,
                ..FormationParams::default()
            },
            "raise s_max_m",
        ),
        (
            FormationParams {
                s_max_m: 0.0201,
                mu_bar_am2: 0.2,
                ..FormationParams::default()
            },
            "raise s_max_m",
        ),
    ] {
        let e = equilibria(&p).unwrap_err();
        assert!(matches!(e, ModelError::NoEquilibrium { .. }), "{e:?}");
        let msg = e.to_string();
        assert!(msg.contains(why) && msg.contains("s_max_m"), "{msg}");
        assert!(scan_equilibria(&p).is_empty());
    }
    // Invalid parameters are refused by name before any solving.
    let p = FormationParams {
        d0_m: f64::NAN,
        ..FormationParams::default()
    };
    assert!(matches!(equilibria(&p), Err(ModelError::Param(_))));
}

#[test]
fn the_shape_certificate_holds_across_the_validated_box() {
    // Log-uniform over every range FormationParams::validate admits: the solver must never
    // fall back to "uncertified", and whatever it returns must be true sign changes.
    let mut rng = Rng(0xb0c5);
    for _ in 0..20_000 {
        let p = FormationParams {
            m1_kg: rng.log_uniform(1e-3, 1e6),
            m2_kg: rng.log_uniform(1e-3, 1e6),
            delta1_m: rng.log_uniform(1e-3, 100.0),
            delta2_m: rng.log_uniform(1e-3, 100.0),
            d0_m: rng.log_uniform(1e-5, 1.0),
            mu_bar_am2: rng.log_uniform(1e-6, 1e4),
            damping_n_s_m: rng.uniform(0.0, 1e4),
            altitude_m: rng.log_uniform(1e3, 1e9),
            mu_central_m3_s2: rng.log_uniform(1.0, 1e21),
            r_central_m: rng.log_uniform(1.0, 1e9),
            s_max_m: rng.log_uniform(1e-4, 10.0),
        };
        match equilibria(&p) {
            Ok(eq) => {
                assert!(eq.len() <= 2);
                for e in &eq {
                    assert!(is_sign_change(&p, e), "{e:?} for {p:?}");
                    // s_m is rho - contact, rounded once: allow that rounding past s_max.
                    let slack = 4.0 * f64::EPSILON * (p.contact_rho_m() + p.s_max_m);
                    assert!(e.s_m > 0.0 && e.s_m <= p.s_max_m + slack, "{e:?} for {p:?}");
                }
                if eq.len() == 2 {
                    assert!(eq[0].rho_m < eq[1].rho_m);
                }
            }
            Err(ModelError::NoEquilibrium { .. }) => {}
            Err(e) => panic!("{e} for {p:?}"),
        }
    }
}
