//! Navigation through the real processes: `sil run` of plant-sim with the
//! relative sensor suite and the held random acceleration, and fsw flying Eq. 10 on its
//! Kalman filter's estimate, checked against a prediction made apart from both.
//!
//! The prediction: A is a central-difference Jacobian of plant-sim's truth model
//! (`plant_sim::Truth::deriv`, written independently of the fsw's model) at the truth's
//! equilibrium; Phi = exp(A T) and the held-acceleration input Gamma come from an RK4
//! integration of the matrix ODE; the steady-state covariance comes from iterating the
//! Riccati difference equation of the discretized model to convergence (neither the
//! filter's code nor the doubling solver of `fsw/core/tests/flight/nav.rs`). Matrices are plain
//! arrays here, so not even nalgebra is shared with the filter.
//!
//! The figures are read from the files a run leaves: `estimate.csv` (fsw) against the
//! truth in `telemetry.csv` (plant-sim), joined on `seq`.
//!
//! Run `cargo test --release -p fluxpin-tests --test nav_sil -- --nocapture` for the numbers.

use fluxpin_tests::{out_dir, sil_run, write_scenario};
use interfaces::files::estimate;
use interfaces::files::telemetry::Table;
use interfaces::FormationParams;
use plant_sim::equilibria::near_far_roots;
use plant_sim::Truth;
use std::collections::HashMap;
use std::path::Path;

type M<const R: usize, const C: usize> = [[f64; C]; R];

const PERIOD_S: f64 = 0.1;
const ANGLE_SD_RAD: f64 = 1e-5;
const RHO_SD_M: f64 = 1e-5;
const ACCEL_SD_M_S2: f64 = 1e-6;
const WARMUP: usize = 1_000;
const N_CYCLES: usize = 20_000;
/// The paper's far gain brings the canonical 5 mm start in within about 180 s: the hold is
/// judged from here on.
const SETTLED: u64 = 2_500;

fn mul<const R: usize, const K: usize, const C: usize>(a: &M<R, K>, b: &M<K, C>) -> M<R, C> {
    let mut out = [[0.0; C]; R];
    for (i, row) in out.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = (0..K).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    out
}

fn tr<const R: usize, const C: usize>(a: &M<R, C>) -> M<C, R> {
    let mut out = [[0.0; R]; C];
    for (i, row) in a.iter().enumerate() {
        for (j, v) in row.iter().enumerate() {
            out[j][i] = *v;
        }
    }
    out
}

fn add<const R: usize, const C: usize>(a: &M<R, C>, b: &M<R, C>, s: f64) -> M<R, C> {
    let mut out = *a;
    for (o, r) in out.iter_mut().zip(b) {
        for (v, w) in o.iter_mut().zip(r) {
            *v += s * w;
        }
    }
    out
}

/// Inverse of a 3x3 by its adjugate (S is symmetric positive definite here).
fn inv3(m: &M<3, 3>) -> M<3, 3> {
    let c = |i: usize, j: usize| {
        let (r0, r1) = ((i + 1) % 3, (i + 2) % 3);
        let (c0, c1) = ((j + 1) % 3, (j + 2) % 3);
        m[r0][c0] * m[r1][c1] - m[r0][c1] * m[r1][c0]
    };
    let det = m[0][0] * c(0, 0) + m[0][1] * c(0, 1) + m[0][2] * c(0, 2);
    let mut out = [[0.0; 3]; 3];
    for (i, row) in out.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            // The cyclic cofactors carry their sign; the inverse is the transposed adjugate.
            *v = c(j, i) / det;
        }
    }
    out
}

/// Central-difference Jacobian of plant-sim's truth in the state, at `x` with `mu` held.
fn jacobian(truth: &Truth, x: &[f64; 6], mu: f64) -> M<6, 6> {
    let steps = [1e-6, 1e-6, 1e-6, 1e-8, 1e-8, 1e-8];
    let mut a = [[0.0; 6]; 6];
    for j in 0..6 {
        let (mut xp, mut xm) = (*x, *x);
        xp[j] += steps[j];
        xm[j] -= steps[j];
        let (fp, fm) = (truth.deriv(&xp, mu).unwrap(), truth.deriv(&xm, mu).unwrap());
        for i in 0..6 {
            a[i][j] = (fp[i] - fm[i]) / (2.0 * steps[j]);
        }
    }
    a
}

/// Phi = exp(A T), Gamma = integral_0^T exp(A s) ds [0; I3], by RK4 on
/// d/dt [Phi, Gamma] = [A Phi, Phi [0; I3]] in 1000 steps.
fn discretize(a: &M<6, 6>, t: f64) -> (M<6, 6>, M<6, 3>) {
    let mut g = [[0.0; 3]; 6];
    for i in 0..3 {
        g[3 + i][i] = 1.0;
    }
    let mut phi = [[0.0; 6]; 6];
    for (i, row) in phi.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    let mut gam = [[0.0; 3]; 6];
    let n = 1000;
    let h = t / n as f64;
    for _ in 0..n {
        let f = |p: &M<6, 6>| (mul(a, p), mul(p, &g));
        let (k1p, k1g) = f(&phi);
        let (k2p, k2g) = f(&add(&phi, &k1p, h / 2.0));
        let (k3p, k3g) = f(&add(&phi, &k2p, h / 2.0));
        let (k4p, k4g) = f(&add(&phi, &k3p, h));
        // k1 + 2 k2 + 2 k3 + k4.
        let dp = add(&add(&k1p, &k2p, 2.0), &add(&k4p, &k3p, 2.0), 1.0);
        let dg = add(&add(&k1g, &k2g, 2.0), &add(&k4g, &k3g, 2.0), 1.0);
        phi = add(&phi, &dp, h / 6.0);
        gam = add(&gam, &dg, h / 6.0);
    }
    (phi, gam)
}

/// The steady-state posterior covariance of the filter on the linear model at `x_bar`:
/// the Riccati difference equation iterated until it stops changing.
fn predicted_posterior(truth: &Truth, x_bar: &[f64; 6], mu: f64) -> M<6, 6> {
    let a = jacobian(truth, x_bar, mu);
    let (phi, gam) = discretize(&a, PERIOD_S);
    let qd = {
        let gg = mul(&gam, &tr(&gam));
        add(&[[0.0; 6]; 6], &gg, ACCEL_SD_M_S2 * ACCEL_SD_M_S2)
    };
    let r = [
        [ANGLE_SD_RAD * ANGLE_SD_RAD, 0.0, 0.0],
        [0.0, ANGLE_SD_RAD * ANGLE_SD_RAD, 0.0],
        [0.0, 0.0, RHO_SD_M * RHO_SD_M],
    ];
    let mut h = [[0.0; 6]; 3];
    for (i, row) in h.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    let mut p = [[0.0; 6]; 6];
    for (i, row) in p.iter_mut().enumerate() {
        row[i] = 1e-6;
    }
    let mut post = p;
    for it in 0..200_000 {
        // Update: P+ = P- - P- H' (H P- H' + R)^-1 H P-.
        let pht = mul(&p, &tr(&h));
        let s = add(&mul(&h, &pht), &r, 1.0);
        let k = mul(&pht, &inv3(&s));
        let new_post = add(&p, &mul(&k, &mul(&h, &p)), -1.0);
        // Predict: P- = Phi P+ Phi' + Qd.
        let next = add(&mul(&phi, &mul(&new_post, &tr(&phi))), &qd, 1.0);
        let change = (0..6)
            .map(|i| ((next[i][i] - p[i][i]) / next[i][i]).abs())
            .fold(0.0, f64::max);
        p = next;
        post = new_post;
        if it > 100 && change < 1e-13 {
            break;
        }
    }
    post
}

/// The chi-square 95 % interval of the mean of `n` chi2_3 samples (mean 3, variance 6/n).
fn nis_interval(n: usize) -> (f64, f64) {
    let half = 1.96 * (6.0 / n as f64).sqrt();
    (3.0 - half, 3.0 + half)
}

fn scenario(target: &str, seed: u64, nav_extra: &str) -> String {
    let duration_s = (WARMUP + N_CYCLES) as f64 * PERIOD_S;
    format!(
        "[control]\ntarget = \"{target}\"\nrate_hz = 10.0\n\n[initial]\nd_rho_m = 0.005\n\n[coil]\nmodel = \"ideal\"\n\n[sensor]\nmode = \"relative\"\nangle_noise_rad = {ANGLE_SD_RAD:e}\nrho_noise_m = {RHO_SD_M:e}\n\n[truth]\naccel_noise_m_s2 = {ACCEL_SD_M_S2:e}\n\n[nav]\nfilter = \"kalman\"\n{nav_extra}\n[run]\nduration_s = {duration_s:?}\nmode = \"lockstep\"\nseed = {seed}\n"
    )
}

#[derive(Debug)]
struct Figures {
    rms_err_rho_m: f64,
    rms_err_u1_m_s: f64,
    rms_sd_rho_m: f64,
    rms_sd_u1_m_s: f64,
    mean_nis: f64,
    n_nis: usize,
    rejected: f64,
    max_rho_offset_m: f64,
    rows: usize,
}

fn figures(dir: &Path, rho_bar_m: f64) -> Figures {
    let est_text = std::fs::read_to_string(dir.join(estimate::FILE_NAME)).expect("estimate.csv");
    assert_eq!(
        est_text.lines().next(),
        Some(estimate::HEADER),
        "estimate.csv has exactly the issue's columns"
    );
    let names: Vec<&str> = estimate::HEADER.split(',').collect();
    let est = Table::parse_with(&est_text, &names).unwrap();
    let tel = Table::read(&dir.join("telemetry.csv")).unwrap();
    let truth_at: HashMap<u64, usize> = tel
        .col("seq")
        .iter()
        .enumerate()
        .map(|(i, s)| (*s as u64, i))
        .collect();
    let (mut se_rho, mut se_u1, mut ss_rho, mut ss_u1, mut nis, mut n_nis, mut n) =
        (0.0, 0.0, 0.0, 0.0, 0.0, 0usize, 0usize);
    let mut max_off: f64 = 0.0;
    for i in 0..est.rows() {
        let seq = est.col("seq")[i] as u64;
        if seq < WARMUP as u64 {
            continue;
        }
        let Some(&j) = truth_at.get(&seq) else {
            continue;
        };
        let e_rho = est.col("rho_est_m")[i] - tel.col("rho_m")[j];
        let e_u1 = est.col("u1_est_m_s")[i] - tel.col("u1_m_s")[j];
        se_rho += e_rho * e_rho;
        se_u1 += e_u1 * e_u1;
        ss_rho += est.col("rho_est_sd_m")[i].powi(2);
        ss_u1 += est.col("u1_est_sd_m_s")[i].powi(2);
        let v = est.col("nis")[i];
        if v.is_finite() {
            nis += v;
            n_nis += 1;
        }
        if seq >= SETTLED {
            max_off = max_off.max((tel.col("rho_m")[j] - rho_bar_m).abs());
        }
        n += 1;
    }
    let nf = n.max(1) as f64;
    Figures {
        rms_err_rho_m: (se_rho / nf).sqrt(),
        rms_err_u1_m_s: (se_u1 / nf).sqrt(),
        rms_sd_rho_m: (ss_rho / nf).sqrt(),
        rms_sd_u1_m_s: (ss_u1 / nf).sqrt(),
        mean_nis: nis / n_nis.max(1) as f64,
        n_nis,
        rejected: est.col("rejected").last().copied().unwrap_or(f64::NAN),
        max_rho_offset_m: max_off,
        rows: n,
    }
}

/// The truth's equilibrium at `target` and the filter's predicted posterior there.
fn prediction(target: &str) -> ([f64; 6], M<6, 6>) {
    let p = FormationParams::default();
    let truth = Truth::new(p).unwrap();
    let (near, far) = near_far_roots(&truth, p.mu_bar_am2).expect("two roots");
    let rho = if target == "far" { far } else { near };
    let x_bar = truth.equilibrium_state(rho);
    (x_bar, predicted_posterior(&truth, &x_bar, p.mu_bar_am2))
}

fn consistency(target: &str, seed: u64) {
    let dir = out_dir(&format!("nav-sil-{target}"));
    let sc = write_scenario(&dir, target, &scenario(target, seed, ""));
    let run = dir.join("run");
    sil_run(&sc, &run);
    // What sil made of the run: the navigation keys of summary.json and the two plots.
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("summary.json")).unwrap()).unwrap();
    for key in ["nav_rho_err_rms_m", "nav_u1_err_rms_m_s", "nav_mean_nis"] {
        assert!(
            summary[key].as_f64().is_some_and(f64::is_finite),
            "summary.json {key}: {summary}"
        );
    }
    for plot in ["estimate_rho.svg", "estimate_u1.svg"] {
        assert!(
            run.join(plot).metadata().is_ok_and(|m| m.len() > 1000),
            "{plot}"
        );
    }
    let (x_bar, post) = prediction(target);
    let (pred_rho, pred_u1) = (post[2][2].sqrt(), post[3][3].sqrt());
    let f = figures(&run, x_bar[2]);
    let (lo, hi) = nis_interval(f.n_nis);
    let pct = |a: f64, b: f64| 100.0 * (a / b - 1.0);
    println!(
        "MEASURED {target} (sil run, plant-sim truth): predicted sd rho {pred_rho:.4e} m, u1 {pred_u1:.4e} m/s; empirical rms rho {:.4e} ({:+.1} %), u1 {:.4e} ({:+.1} %); reported sd rho {:.4e} ({:+.1} %), u1 {:.4e} ({:+.1} %); mean NIS {:.4} over {} (interval {lo:.4} ..= {hi:.4}); rejected {}; max |rho - rho_bar| {:.3e} m after {SETTLED} cycles; {} rows",
        f.rms_err_rho_m,
        pct(f.rms_err_rho_m, pred_rho),
        f.rms_err_u1_m_s,
        pct(f.rms_err_u1_m_s, pred_u1),
        f.rms_sd_rho_m,
        pct(f.rms_sd_rho_m, pred_rho),
        f.rms_sd_u1_m_s,
        pct(f.rms_sd_u1_m_s, pred_u1),
        f.mean_nis,
        f.n_nis,
        f.rejected,
        f.max_rho_offset_m,
        f.rows,
    );
    assert!(f.rows >= N_CYCLES - 1, "{f:?}");
    for (name, got, pred) in [
        ("rms rho", f.rms_err_rho_m, pred_rho),
        ("rms u1", f.rms_err_u1_m_s, pred_u1),
    ] {
        assert!(
            (got / pred - 1.0).abs() <= 0.15,
            "{target} {name}: {got:e} vs {pred:e}"
        );
    }
    for (name, got, pred) in [
        ("sd rho", f.rms_sd_rho_m, pred_rho),
        ("sd u1", f.rms_sd_u1_m_s, pred_u1),
    ] {
        assert!(
            (got / pred - 1.0).abs() <= 0.10,
            "{target} {name}: {got:e} vs {pred:e}"
        );
    }
    assert!(
        (lo..=hi).contains(&f.mean_nis),
        "{target} mean NIS {} outside {lo} ..= {hi}",
        f.mean_nis
    );
    // Held on the estimate, with bearing, range and acceleration noise: within 0.5 mm of
    // the root at every cycle after the start transient.
    assert!(f.max_rho_offset_m < 5e-4, "{f:?}");
}

#[test]
fn sil_far_consistent_against_an_independent_riccati_solution_and_held() {
    consistency("far", 11);
}

#[test]
fn sil_near_consistent_against_an_independent_riccati_solution() {
    consistency("near", 12);
}

#[test]
fn sil_a_filter_told_ten_times_too_little_acceleration_fails_the_nis_check() {
    let dir = out_dir("nav-sil-mistuned");
    let extra = format!("accel_noise_m_s2 = {:e}\n", ACCEL_SD_M_S2 / 10.0);
    let sc = write_scenario(&dir, "far-mistuned", &scenario("far", 21, &extra));
    let run = dir.join("run");
    sil_run(&sc, &run);
    let (x_bar, _) = prediction("far");
    let f = figures(&run, x_bar[2]);
    let (lo, hi) = nis_interval(f.n_nis.max(1));
    println!(
        "MEASURED far mistuned (nav.accel_noise_m_s2 10x low): mean NIS {:.4} over {} (interval {lo:.4} ..= {hi:.4}), rejected {}",
        f.mean_nis, f.n_nis, f.rejected
    );
    assert!(f.mean_nis > hi, "a 10x mistuned filter passed: {f:?}");
    let hk = fluxpin_tests::procs::housekeeping(&run);
    assert!(hk.nav_mean_nis.is_some_and(|v| v > hi), "{hk}");
}
