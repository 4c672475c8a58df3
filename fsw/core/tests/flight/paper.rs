//! The paper's numbers (Tables 2-3, Eqs. 11-14) against the flight math, and the flight
//! math against independent methods: a Ridders-extrapolated central-difference Jacobian of
//! the full nonlinear Eqs. 4-7, and a double-double evaluation of the cancelling terms.
// Test code: a failed expectation is the test failing (the core's no-panic lints are for flight code).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use fsw_core::design::{design_paper_point, design_target, paper_weights, TargetRoot};
use fsw_core::linear::{linearize, linearize_equilibrium, Linear};
use fsw_core::lqr::{cabs, eigenvalues6, is_stable, lqr_in_plane, Eigenvalues6, LqrWeights};
use fsw_core::model::{
    equilibria, fp_bracket_per_m4, inverse_cubes, omega_rad_s, rhs, Equilibrium, State,
};
use interfaces::FormationParams;
use nalgebra::Complex;

fn eqs() -> (FormationParams, Equilibrium, Equilibrium) {
    let p = FormationParams::default();
    let e = equilibria(&p).unwrap();
    (p, e[0], e[1])
}

/// Each expected eigenvalue has a computed one within `rel` of its modulus.
fn assert_eigs(got: &Eigenvalues6, want: &[(f64, f64)], rel: f64, what: &str) {
    for &(re, im) in want {
        let w = Complex::new(re, im);
        let best = got
            .iter()
            .map(|g| cabs(&(g - w)))
            .fold(f64::INFINITY, f64::min);
        assert!(
            best <= rel * cabs(&w),
            "{what}: no eigenvalue near {w} (closest off by {best:e}); got {got:?}"
        );
    }
}

const TABLE2_A: [(f64, f64); 6] = [
    (-3.379e-10, 0.001876),
    (-3.379e-10, -0.001876),
    (-0.01000, 0.1483),
    (-0.01000, -0.1483),
    (0.0, 0.002166),
    (0.0, -0.002166),
];
const TABLE2_ABK: [(f64, f64); 6] = [
    (-5.826e-9, 0.001876),
    (-5.826e-9, -0.001876),
    (-0.01443, 0.1479),
    (-0.01443, -0.1479),
    (0.0, 0.002166),
    (0.0, -0.002166),
];
const TABLE3_A: [(f64, f64); 6] = [
    (-0.02336, 0.0),
    (0.003403, 0.0),
    (-1.988e-5, 0.001920),
    (-1.988e-5, -0.001920),
    (0.0, 0.002166),
    (0.0, -0.002166),
];
const TABLE3_ABK: [(f64, f64); 6] = [
    (-0.02486, 0.009544),
    (-0.02486, -0.009544),
    (-6.144e-6, 0.001877),
    (-6.144e-6, -0.001877),
    (0.0, 0.002166),
    (0.0, -0.002166),
];
const EQ12: [f64; 6] = [0.003317, 0.0, -0.4607, -435.4, -0.03819, 0.0];
const EQ14: [f64; 6] = [0.1277, 0.0, -35.47, -1097.0, -97.37, 0.0];

fn assert_gain(k: &[f64; 6], want: &[f64; 6], rel: f64, what: &str) {
    for i in 0..6 {
        if want[i] == 0.0 {
            assert_eq!(k[i], 0.0, "{what}: K[{i}] must be exactly 0");
        } else {
            let e = ((k[i] - want[i]) / want[i]).abs();
            assert!(
                e <= rel,
                "{what}: K[{i}] = {} vs paper {} ({e:e})",
                k[i],
                want[i]
            );
        }
    }
}

#[test]
fn table2_and_table3_open_loop_eigenvalues() {
    let (p, near, far) = eqs();
    let ea = eigenvalues6(&linearize_equilibrium(&p, &near).unwrap(), None).unwrap();
    assert_eigs(&ea, &TABLE2_A, 1e-3, "Table 2 A");
    // The near libration pair's tiny damping to within 1 %.
    let lib = ea.iter().find(|c| (c.im - 0.001876).abs() < 1e-5).unwrap();
    assert!(
        ((lib.re - -3.379e-10) / 3.379e-10).abs() < 0.01,
        "{}",
        lib.re
    );
    let ea = eigenvalues6(&linearize_equilibrium(&p, &far).unwrap(), None).unwrap();
    assert_eigs(&ea, &TABLE3_A, 1e-3, "Table 3 A");
    // Verdicts.
    let dn = design_target(&p, TargetRoot::Near, None).unwrap();
    let df = design_target(&p, TargetRoot::Far, None).unwrap();
    assert!(dn.open_loop_stable);
    assert!(!df.open_loop_stable);
    assert!(is_stable(&dn.eig_a_bk) && is_stable(&df.eig_a_bk));
}

#[test]
fn eq14_far_gain_at_the_exact_root() {
    let d = design_target(&FormationParams::default(), TargetRoot::Far, None).unwrap();
    assert_gain(&d.at_root.gain.k, &EQ14, 1e-3, "Eq. 14");
}

#[test]
fn eq12_near_gain_at_the_paper_point_and_at_the_root() {
    let p = FormationParams::default();
    let (_, near, _) = eqs();
    assert_eq!(fsw_core::design::paper_rho_m(&near), 0.6201);
    let pp = design_paper_point(&p, &near, &paper_weights(TargetRoot::Near)).unwrap();
    assert_gain(&pp.gain.k, &EQ12, 1e-3, "Eq. 12 at 0.6201 m");
    // Table 2's A-BK column follows from Eq. 12.
    assert_eigs(&pp.eig_a_bk, &TABLE2_ABK, 1e-3, "Table 2 A-BK");
    let lin = linearize(&p, 0.6201, omega_rad_s(&p) * 0.6201, 0.2212).unwrap();
    assert_eigs(
        &eigenvalues6(&lin, Some(&EQ12)).unwrap(),
        &TABLE2_ABK,
        1e-3,
        "Table 2 A-BK from the printed Eq. 12",
    );
    // At the exact root the same weights give a u1 gain a few percent off: B there is a
    // difference of two nearly equal terms, and 0.6201 is 3.1e-6 m from the root.
    let d = design_target(&p, TargetRoot::Near, None).unwrap();
    let off = ((d.at_root.gain.k[3] - EQ12[3]) / EQ12[3]).abs();
    assert!(
        off > 0.01 && off < 0.05,
        "K[u1] at the root {} ({off})",
        d.at_root.gain.k[3]
    );
}

#[test]
fn table3_closed_loop_column_matches_the_near_weights_not_eq14() {
    // A paper inconsistency: Table 3's A-BK does not follow from Eq. 14 ...
    let (p, _, far) = eqs();
    let lin = linearize_equilibrium(&p, &far).unwrap();
    let from_eq14 = eigenvalues6(&lin, Some(&EQ14)).unwrap();
    let worst = TABLE3_ABK
        .iter()
        .map(|&(re, im)| {
            let w = Complex::new(re, im);
            from_eq14
                .iter()
                .map(|g| cabs(&(g - w)) / cabs(&w))
                .fold(f64::INFINITY, f64::min)
        })
        .fold(0.0, f64::max);
    assert!(worst > 0.1, "Eq. 14 reproduces Table 3 after all ({worst})");
    // ... it follows from the near weights Q = diag(0, 0, 1e3, 1e6, 0, 0) at the far root.
    let g = lqr_in_plane(&lin, &paper_weights(TargetRoot::Near)).unwrap();
    assert_eigs(
        &eigenvalues6(&lin, Some(&g.k)).unwrap(),
        &TABLE3_ABK,
        1e-3,
        "Table 3 A-BK from the near weights",
    );
}

/// Ridders' extrapolated central difference of `f` at `x0` with initial step `h`.
fn ridders(f: &dyn Fn(f64) -> f64, x0: f64, h: f64) -> f64 {
    const N: usize = 12;
    let con = 1.4_f64;
    let mut a = [[0.0_f64; N]; N];
    let mut hh = h;
    a[0][0] = (f(x0 + hh) - f(x0 - hh)) / (2.0 * hh);
    let mut best = a[0][0];
    let mut err = f64::INFINITY;
    for i in 1..N {
        hh /= con;
        a[0][i] = (f(x0 + hh) - f(x0 - hh)) / (2.0 * hh);
        let mut fac = con * con;
        for j in 1..=i {
            a[j][i] = (a[j - 1][i] * fac - a[j - 1][i - 1]) / (fac - 1.0);
            fac *= con * con;
            let e = (a[j][i] - a[j - 1][i])
                .abs()
                .max((a[j][i] - a[j - 1][i - 1]).abs());
            if e <= err {
                err = e;
                best = a[j][i];
            }
        }
        if (a[i][i] - a[i - 1][i - 1]).abs() >= 2.0 * err {
            break;
        }
    }
    best
}

fn numerical_jacobian(p: &FormationParams, x0: &State, mu: f64) -> Linear {
    let mut lin = Linear {
        a: nalgebra::SMatrix::zeros(),
        b: nalgebra::SVector::zeros(),
    };
    let steps = [1e-3, 1e-3, 1e-3, 1e-4, 1e-4, 1e-4];
    for i in 0..6 {
        for j in 0..6 {
            let f = |v: f64| {
                let mut x = *x0;
                x[j] = v;
                rhs(p, &x, mu).unwrap()[i]
            };
            lin.a[(i, j)] = ridders(&f, x0[j], steps[j]);
        }
        let f = |m: f64| rhs(p, x0, m).unwrap()[i];
        lin.b[i] = ridders(&f, mu, 1e-3);
    }
    lin
}

#[test]
fn closed_form_linearization_matches_numerical_jacobian() {
    let (p, near, far) = eqs();
    let om = omega_rad_s(&p);
    let points = [
        (near.rho_m, near.u2_m_s, p.mu_bar_am2),
        (far.rho_m, far.u2_m_s, p.mu_bar_am2),
        (0.6201, om * 0.6201, 0.2212),
        (0.65, om * 0.65, 0.3),
    ];
    for (rho, u2, mu) in points {
        let cf = linearize(&p, rho, u2, mu).unwrap();
        let x0 = [0.0, 0.0, rho, 0.0, u2, 0.0];
        let num = numerical_jacobian(&p, &x0, mu);
        let check = |c: f64, n: f64, what: &str| {
            if c == 0.0 {
                assert!(
                    n == 0.0,
                    "{what} at rho {rho}: closed form 0, numerical {n:e}"
                );
            } else {
                let e = ((c - n) / c).abs();
                assert!(
                    e <= 1e-8,
                    "{what} at rho {rho}: {c:e} vs numerical {n:e} ({e:e})"
                );
            }
        };
        for i in 0..6 {
            for j in 0..6 {
                check(cf.a[(i, j)], num.a[(i, j)], &format!("A[{i}][{j}]"));
            }
            check(cf.b[i], num.b[i], &format!("B[{i}]"));
        }
    }
}

#[test]
fn printed_eq9_errata_are_real() {
    // Erratum 2: the printed q3* coefficient of u1_dot* is 2 Omega^2 too large.
    let (p, near, _) = eqs();
    let lin = linearize_equilibrium(&p, &near).unwrap();
    let om = omega_rad_s(&p);
    let (m1, m2, m) = (p.m1_kg, p.m2_kg, p.total_mass_kg());
    let rho = near.rho_m;
    let r_cm = p.r_cm_m();
    let r1 = r_cm - m2 / m * rho;
    let r2 = r_cm + m1 / m * rho;
    let mu = p.mu_central_m3_s2;
    let dfdq3 = fsw_core::model::fp_dforce_drho_n_m(&p, rho, p.mu_bar_am2);
    let printed = mu / m
        * (3.0 * r_cm * r_cm * (m1 / r2.powi(5) + m2 / r1.powi(5))
            + m1 / r2.powi(3) * (1.0 + 3.0 * (m1 * rho / (m * r2)).powi(2))
            + m2 / r1.powi(3) * (1.0 + 3.0 * (m2 * rho / (m * r1)).powi(2)))
        - om * om
        - m / (m1 * m2) * dfdq3;
    let excess = (printed - lin.a[(3, 2)]) / (2.0 * om * om);
    assert!(
        (excess - 1.0).abs() < 1e-6,
        "printed - derived = {excess} x 2 Omega^2"
    );
    // Erratum 1: u2_dot* depends on u1*, not u2*.
    assert!(lin.a[(4, 4)] == 0.0 && (lin.a[(4, 3)] + om).abs() < 1e-15);
}

// ---- double-double arithmetic, for an independent extended-precision evaluation ----

#[derive(Clone, Copy)]
struct Dd(f64, f64);

fn two_sum(a: f64, b: f64) -> Dd {
    let s = a + b;
    let bb = s - a;
    Dd(s, (a - (s - bb)) + (b - bb))
}
fn add(a: Dd, b: Dd) -> Dd {
    let s = two_sum(a.0, b.0);
    let t = two_sum(a.1, b.1);
    let s2 = two_sum(s.0, s.1 + t.0);
    two_sum(s2.0, s2.1 + t.1)
}
fn neg(a: Dd) -> Dd {
    Dd(-a.0, -a.1)
}
fn mul(a: Dd, b: Dd) -> Dd {
    let p = a.0 * b.0;
    let e = a.0.mul_add(b.0, -p);
    two_sum(p, e + a.0 * b.1 + a.1 * b.0)
}
fn div(a: Dd, b: Dd) -> Dd {
    let q1 = a.0 / b.0;
    let r = add(a, neg(mul(Dd(q1, 0.0), b)));
    let q2 = r.0 / b.0;
    let r = add(r, neg(mul(Dd(q2, 0.0), b)));
    let q3 = r.0 / b.0;
    add(two_sum(q1, q2), Dd(q3, 0.0))
}
fn sqrt(a: Dd) -> Dd {
    let x = a.0.sqrt();
    // One Newton step in double-double: x + (a - x^2) / (2x).
    let r = add(a, neg(mul(Dd(x, 0.0), Dd(x, 0.0))));
    add(Dd(x, 0.0), div(r, Dd(2.0 * x, 0.0)))
}
fn d(v: f64) -> Dd {
    Dd(v, 0.0)
}

#[test]
fn cancelling_terms_agree_with_double_double_to_1e12() {
    let p = FormationParams::default();
    let (m1, m2, m) = (d(p.m1_kg), d(p.m2_kg), d(p.total_mass_kg()));
    let r_cm = d(p.r_cm_m());
    let mut worst_naive: f64 = 0.0;
    for &rho in &[0.6200968858, 0.62010, 0.65, 0.7000141, 0.9] {
        for &(q1, q2) in &[(0.0, 0.0), (0.01, 0.0), (0.003, -0.02)] {
            let c12 = f64::cos(q1) * f64::cos(q2);
            let q3 = d(rho);
            let a1 = div(mul(m2, q3), m);
            let a2 = div(mul(m1, q3), m);
            let two_rcm_c = mul(d(2.0), mul(r_cm, d(c12)));
            let r1sq = add(add(mul(r_cm, r_cm), neg(mul(two_rcm_c, a1))), mul(a1, a1));
            let r2sq = add(add(mul(r_cm, r_cm), mul(two_rcm_c, a2)), mul(a2, a2));
            let r1 = sqrt(r1sq);
            let r2 = sqrt(r2sq);
            let inv1 = div(d(1.0), mul(r1sq, r1));
            let inv2 = div(d(1.0), mul(r2sq, r2));
            let exact = add(inv2, neg(inv1)).0;
            let ic = inverse_cubes(&p, q1, q2, rho);
            let rel = ((ic.diff_inv3 - exact) / exact).abs();
            assert!(rel < 1e-12, "1/r2^3 - 1/r1^3 at rho {rho}: {rel:e}");
            let naive = ic.r2_inv3 - ic.r1_inv3;
            worst_naive = worst_naive.max(((naive - exact) / exact).abs());
        }
        // The flux-pinning bracket.
        let s = rho - p.contact_rho_m();
        let a = add(d(s), d(p.d0_m));
        let a2 = mul(a, a);
        let s2 = mul(d(s), d(s));
        let exact = add(
            div(d(1.0), mul(a2, a2)),
            neg(div(d(1.0), mul(d(16.0), mul(s2, s2)))),
        )
        .0;
        let got = fp_bracket_per_m4(s, p.d0_m);
        assert!(((got - exact) / exact).abs() < 1e-12, "bracket at s {s}");
    }
    // The naive difference really does lose digits (else this test proves nothing).
    assert!(
        worst_naive > 1e-10,
        "naive difference only off by {worst_naive:e}"
    );
}

#[test]
fn care_residual_and_stability_on_the_paper_designs() {
    let p = FormationParams::default();
    for root in [TargetRoot::Near, TargetRoot::Far] {
        for w in [
            paper_weights(TargetRoot::Near),
            paper_weights(TargetRoot::Far),
        ] {
            let d = design_target(&p, root, Some(&w)).unwrap();
            let lin = d.at_root.lin;
            // Independent residual on the in-plane subspace, from P and the 6-state A, B.
            let idx = fsw_core::lqr::IN_PLANE;
            let pm = d.at_root.gain.care.p;
            let mut res_norm = 0.0;
            let mut q_norm = 0.0;
            for i in 0..4 {
                for j in 0..4 {
                    let mut v = 0.0;
                    for k in 0..4 {
                        v += lin.a[(idx[k], idx[i])] * pm[(k, j)]
                            + pm[(i, k)] * lin.a[(idx[k], idx[j])];
                    }
                    let pb_i: f64 = (0..4).map(|k| pm[(i, k)] * lin.b[idx[k]]).sum();
                    let pb_j: f64 = (0..4).map(|k| pm[(j, k)] * lin.b[idx[k]]).sum();
                    v -= pb_i * pb_j / w.r;
                    if i == j {
                        v += w.q_diag[idx[i]];
                        q_norm += w.q_diag[idx[i]] * w.q_diag[idx[i]];
                    }
                    res_norm += v * v;
                }
            }
            let rel = res_norm.sqrt() / q_norm.sqrt();
            assert!(rel <= 1e-9, "{root:?} {w:?}: residual {rel:e}");
            assert!(is_stable(&d.eig_a_bk));
        }
    }
}

#[test]
fn bad_weights_are_refused_with_the_reason() {
    let (p, _, far) = eqs();
    let lin = linearize_equilibrium(&p, &far).unwrap();
    let w = LqrWeights {
        q_diag: [0.0, 0.0, 1e3, 0.0, 0.0, 1.0],
        r: 1.0,
    };
    let e = lqr_in_plane(&lin, &w).unwrap_err().to_string();
    assert!(
        e.contains("q_diag[5]") && e.contains("uncontrollable"),
        "{e}"
    );
    let w = LqrWeights {
        q_diag: [0.0, 0.0, 1e3, 0.0, 0.0, 0.0],
        r: -1.0,
    };
    assert!(lqr_in_plane(&lin, &w)
        .unwrap_err()
        .to_string()
        .contains("control.r"));
}
