//! Consistency of the navigation filter (fsw_core::nav) against an independent prediction.
//!
//! The prediction is solved apart from the filter's code: A is a central-difference
//! Jacobian of Eqs. 4-7 at the equilibrium (not the closed form of fsw_core::linear), Phi and
//! the held-acceleration input Gamma come from an RK4 integration of the matrix ODE (not
//! the filter's scaled series), and the steady-state a-priori covariance is the stabilizing
//! solution of the filter DARE by the structure-preserving doubling algorithm (not the
//! filter's recursion). The truth is a test-side simulation of the nonlinear Eqs. 4-7 in
//! ten RK4 steps per period, with a random relative acceleration along b1, b2, b3 drawn
//! once per control period and held over it, closed by Eq. 10 on the estimate.
//!
//! Run `cargo test --release -p fluxpin-fsw-core --test nav -- --nocapture` to see the figures.
// Test code: a failed expectation is the test failing (the core's no-panic lints are for flight code).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use fsw_core::control::GainSet;
use fsw_core::design::TargetRoot;
use fsw_core::model::{equilibria, rhs, State};
use fsw_core::nav::{Measurement, NavConfig, NavFilter, Outcome};
use interfaces::FormationParams;
use nalgebra::{SMatrix, SVector};

type M6 = SMatrix<f64, 6, 6>;
type M3 = SMatrix<f64, 3, 3>;
type M36 = SMatrix<f64, 3, 6>;
type M63 = SMatrix<f64, 6, 3>;

const PERIOD_S: f64 = 0.1;
/// Sensor and disturbance of the consistency runs: a 10 um / 10 urad bearing-range sensor
/// and a 1e-6 m/s^2 relative acceleration (half the tide of Table 1). The filter's time
/// constant is then a few seconds, so 20 000 cycles hold many independent error samples.
const ANGLE_SD_RAD: f64 = 1e-5;
const RHO_SD_M: f64 = 1e-5;
const ACCEL_SD_M_S2: f64 = 1e-6;

/// splitmix64 and Box-Muller: a seeded normal source for the test-side truth.
struct Rng(u64);
impl Rng {
    fn u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn uniform(&mut self) -> f64 {
        ((self.u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        let (u1, u2) = (self.uniform(), self.uniform());
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

/// Central-difference Jacobian of Eqs. 4-7 in the state, at `x` with `mu` held.
fn numeric_jacobian(p: &FormationParams, x: &State, mu: f64) -> M6 {
    let steps = [1e-6, 1e-6, 1e-6, 1e-8, 1e-8, 1e-8];
    let mut a = M6::zeros();
    for j in 0..6 {
        let (mut xp, mut xm) = (*x, *x);
        xp[j] += steps[j];
        xm[j] -= steps[j];
        let (fp, fm) = (rhs(p, &xp, mu).unwrap(), rhs(p, &xm, mu).unwrap());
        for i in 0..6 {
            a[(i, j)] = (fp[i] - fm[i]) / (2.0 * steps[j]);
        }
    }
    a
}

/// Phi = exp(A T) and Gamma = integral_0^T exp(A s) ds [0; I3] by RK4 on
/// d/dt [Phi, Gamma] = [A Phi, Phi [0; I3]] in 2000 steps.
fn discretize_by_ode(a: &M6, t: f64) -> (M6, M63) {
    let mut g = M63::zeros();
    for i in 0..3 {
        g[(3 + i, i)] = 1.0;
    }
    let n = 2000;
    let h = t / n as f64;
    let mut phi = M6::identity();
    let mut gam = M63::zeros();
    for _ in 0..n {
        // Phi is linear: the RK4 stages of Phi' = A Phi, and Gamma' = Phi G integrated on them.
        let k1 = a * phi;
        let p2 = phi + k1 * (h / 2.0);
        let k2 = a * p2;
        let p3 = phi + k2 * (h / 2.0);
        let k3 = a * p3;
        let p4 = phi + k3 * h;
        let k4 = a * p4;
        gam += (phi * g + p2 * g * 2.0 + p3 * g * 2.0 + p4 * g) * (h / 6.0);
        phi += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
    }
    (phi, gam)
}

/// The stabilizing a-priori solution of P = Phi P Phi' - Phi P H'(H P H' + R)^-1 H P Phi' + Q
/// by the structure-preserving doubling algorithm (the dual of the control DARE with
/// A = Phi', G = H' R^-1 H, H_0 = Q).
fn dare_doubling(phi: &M6, h: &M36, q: &M6, r: &M3) -> M6 {
    let mut ak = phi.transpose();
    let mut gk = h.transpose() * r.try_inverse().unwrap() * h;
    let mut hk = *q;
    let id = M6::identity();
    for it in 0..200 {
        let w = (id + gk * hk).try_inverse().expect("I + G H singular");
        let a_next = ak * w * ak;
        let g_next = gk + ak * w * gk * ak.transpose();
        let h_next = hk + ak.transpose() * hk * w * ak;
        let change = (h_next - hk).norm() / h_next.norm();
        ak = a_next;
        gk = (g_next + g_next.transpose()) * 0.5;
        hk = (h_next + h_next.transpose()) * 0.5;
        if change < 1e-15 && it > 3 {
            break;
        }
    }
    // Check that it is a solution: the DARE residual.
    let s = h * hk * h.transpose() + r;
    let res = phi * hk * phi.transpose()
        - phi * hk * h.transpose() * s.try_inverse().unwrap() * h * hk * phi.transpose()
        + q
        - hk;
    assert!(
        res.norm() < 1e-9 * hk.norm(),
        "DARE residual {}",
        res.norm()
    );
    hk
}

/// The steady-state a-posteriori covariance predicted for the filter at `target`.
fn predicted_posterior(p: &FormationParams, x_bar: &State, mu: f64, accel_sd: f64) -> M6 {
    let a = numeric_jacobian(p, x_bar, mu);
    let (phi, gam) = discretize_by_ode(&a, PERIOD_S);
    let q = gam * gam.transpose() * (accel_sd * accel_sd);
    let mut h = M36::zeros();
    for i in 0..3 {
        h[(i, i)] = 1.0;
    }
    let r = M3::from_diagonal(&SVector::<f64, 3>::new(
        ANGLE_SD_RAD * ANGLE_SD_RAD,
        ANGLE_SD_RAD * ANGLE_SD_RAD,
        RHO_SD_M * RHO_SD_M,
    ));
    let prior = dare_doubling(&phi, &h, &q, &r);
    let s = h * prior * h.transpose() + r;
    prior - prior * h.transpose() * s.try_inverse().unwrap() * h * prior
}

/// One truth period: Eqs. 4-7 plus the held acceleration `acc` on u1..u3, RK4 in 10 steps.
fn truth_step(p: &FormationParams, x: &State, mu: f64, acc: &[f64; 3]) -> State {
    let f = |x: &State| {
        let mut d = rhs(p, x, mu).unwrap();
        for i in 0..3 {
            d[3 + i] += acc[i];
        }
        d
    };
    let n = 10;
    let h = PERIOD_S / n as f64;
    let mut x = *x;
    let add = |x: &State, k: &State, c: f64| {
        let mut o = *x;
        for i in 0..6 {
            o[i] += c * k[i];
        }
        o
    };
    for _ in 0..n {
        let k1 = f(&x);
        let k2 = f(&add(&x, &k1, h / 2.0));
        let k3 = f(&add(&x, &k2, h / 2.0));
        let k4 = f(&add(&x, &k3, h));
        for i in 0..6 {
            x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
    x
}

#[derive(Debug, Default)]
struct Stats {
    /// Empirical RMS of estimate - truth, per state.
    rms_err: [f64; 6],
    /// RMS of the filter's reported one-sigma, per state.
    rms_sd: [f64; 6],
    mean_nis: f64,
    n_nis: usize,
    rejected: u64,
    max_abs_rho_offset_m: f64,
}

/// The filter's noise model, if it differs from the truth's.
#[derive(Clone, Copy)]
struct FilterNoise {
    angle_sd: f64,
    rho_sd: f64,
    accel_sd: f64,
}

const TRUE_NOISE: FilterNoise = FilterNoise {
    angle_sd: ANGLE_SD_RAD,
    rho_sd: RHO_SD_M,
    accel_sd: ACCEL_SD_M_S2,
};

/// Flies `n` cycles about `target` in closed loop on the estimate and gathers statistics
/// after `warmup` cycles. `hook(k, z)` may alter measurement `k`; `check(k, outcome, nav,
/// truth)` sees every cycle.
fn fly(
    target: TargetRoot,
    filter: FilterNoise,
    n: usize,
    warmup: usize,
    seed: u64,
    mut hook: impl FnMut(usize, &mut Measurement),
    mut check: impl FnMut(usize, &Outcome, &NavFilter, &State),
) -> Stats {
    let p = FormationParams::default();
    let g = GainSet::design(&p, target, None).unwrap();
    let cfg = NavConfig::new(p, PERIOD_S, filter.angle_sd, filter.rho_sd, filter.accel_sd);
    let mut nav = NavFilter::new(&cfg).unwrap();
    let mut rng = Rng(seed);
    let mut x = g.x_bar;
    x[2] += 5e-4;
    let mut mu_prev = g.mu_bar_am2;
    let mut st = Stats::default();
    let (mut se, mut ssd) = ([0.0; 6], [0.0; 6]);
    let mut nis_sum = 0.0;
    for k in 0..n {
        let mut z = Measurement {
            theta1_rad: x[0] + ANGLE_SD_RAD * rng.normal(),
            theta2_rad: x[1] + ANGLE_SD_RAD * rng.normal(),
            rho_m: x[2] + RHO_SD_M * rng.normal(),
        };
        hook(k, &mut z);
        let out = nav.cycle(Some(&z), mu_prev).unwrap();
        let xe = nav.state();
        check(k, &out, &nav, &x);
        if k >= warmup {
            let sd = nav.sd();
            for i in 0..6 {
                se[i] += (xe[i] - x[i]).powi(2);
                ssd[i] += sd[i] * sd[i];
            }
            if let Some(v) = out.nis() {
                nis_sum += v;
                st.n_nis += 1;
            }
            st.max_abs_rho_offset_m = st.max_abs_rho_offset_m.max((x[2] - g.x_bar[2]).abs());
        }
        // Eq. 10 on the estimate.
        let kx: f64 = (0..6).map(|i| g.k[i] * (xe[i] - g.x_bar[i])).sum();
        let mu = (g.mu_bar_am2 - kx).clamp(0.0, 10.0);
        let acc = [
            ACCEL_SD_M_S2 * rng.normal(),
            ACCEL_SD_M_S2 * rng.normal(),
            ACCEL_SD_M_S2 * rng.normal(),
        ];
        x = truth_step(&p, &x, mu, &acc);
        mu_prev = mu;
    }
    let m = (n - warmup) as f64;
    for i in 0..6 {
        st.rms_err[i] = (se[i] / m).sqrt();
        st.rms_sd[i] = (ssd[i] / m).sqrt();
    }
    st.mean_nis = nis_sum / st.n_nis as f64;
    st.rejected = nav.rejected();
    st
}

/// The chi-square 95 % interval of the mean of `n` independent chi2_3 samples (normal
/// approximation of chi2_{3n}: mean 3, variance 6 / n).
fn nis_interval(n: usize) -> (f64, f64) {
    let half = 1.96 * (6.0 / n as f64).sqrt();
    (3.0 - half, 3.0 + half)
}

const N_CYCLES: usize = 20_000;
const WARMUP: usize = 1_000;

fn consistency(target: TargetRoot, seed: u64) {
    let p = FormationParams::default();
    let eq = equilibria(&p).unwrap();
    let e = match target {
        TargetRoot::Near => eq[0],
        TargetRoot::Far => eq[1],
    };
    let post = predicted_posterior(&p, &e.state(), e.mu_bar_am2, ACCEL_SD_M_S2);
    let pred_sd: Vec<f64> = (0..6).map(|i| post[(i, i)].sqrt()).collect();
    let st = fly(
        target,
        TRUE_NOISE,
        WARMUP + N_CYCLES,
        WARMUP,
        seed,
        |_, _| {},
        |_, _, _, _| {},
    );
    let (lo, hi) = nis_interval(st.n_nis);
    eprintln!(
        "{target:?}: predicted sd rho {:.4e} m, u1 {:.4e} m/s; empirical rms rho {:.4e} ({:+.1} %), u1 {:.4e} ({:+.1} %); reported sd rho {:.4e} ({:+.1} %), u1 {:.4e} ({:+.1} %); mean NIS {:.4} over {} (interval {lo:.4} ..= {hi:.4}); rejected {}; max |rho - rho0| {:.2e} m",
        pred_sd[2],
        pred_sd[3],
        st.rms_err[2],
        100.0 * (st.rms_err[2] / pred_sd[2] - 1.0),
        st.rms_err[3],
        100.0 * (st.rms_err[3] / pred_sd[3] - 1.0),
        st.rms_sd[2],
        100.0 * (st.rms_sd[2] / pred_sd[2] - 1.0),
        st.rms_sd[3],
        100.0 * (st.rms_sd[3] / pred_sd[3] - 1.0),
        st.mean_nis,
        st.n_nis,
        st.rejected,
        st.max_abs_rho_offset_m,
    );
    for (i, name) in [(2, "rho"), (3, "u1")] {
        let e = st.rms_err[i] / pred_sd[i] - 1.0;
        assert!(
            e.abs() <= 0.15,
            "{target:?} empirical rms of {name} off by {e:+.3}"
        );
        let s = st.rms_sd[i] / pred_sd[i] - 1.0;
        assert!(
            s.abs() <= 0.10,
            "{target:?} reported sd of {name} off by {s:+.3}"
        );
    }
    assert!(
        (lo..=hi).contains(&st.mean_nis),
        "{target:?} mean NIS {} outside {lo} ..= {hi}",
        st.mean_nis
    );
    // P(chi2_3 > 25) = 1.5e-5: about 0.3 false rejections expected in 20 000 cycles.
    assert!(st.rejected <= 3, "{target:?}: {} rejected", st.rejected);
}

#[test]
fn consistent_at_the_far_equilibrium() {
    consistency(TargetRoot::Far, 11);
}

#[test]
fn consistent_at_the_near_equilibrium() {
    consistency(TargetRoot::Near, 12);
}

#[test]
fn a_filter_tuned_ten_times_too_confident_fails_the_nis_check() {
    // Same truth; the filter believes the acceleration is 10x smaller than it is.
    for (target, seed) in [(TargetRoot::Far, 21), (TargetRoot::Near, 22)] {
        let st = fly(
            target,
            FilterNoise {
                accel_sd: ACCEL_SD_M_S2 / 10.0,
                ..TRUE_NOISE
            },
            WARMUP + N_CYCLES,
            WARMUP,
            seed,
            |_, _| {},
            |_, _, _, _| {},
        );
        let (lo, hi) = nis_interval(st.n_nis.max(1));
        eprintln!(
            "{target:?} mistuned (accel 10x low): mean NIS {:.4} over {} (interval {lo:.4} ..= {hi:.4}), rejected {}",
            st.mean_nis, st.n_nis, st.rejected
        );
        assert!(
            !(lo..=hi).contains(&st.mean_nis),
            "a 10x mistuned filter passed the NIS check: {}",
            st.mean_nis
        );
        assert!(
            st.mean_nis > hi,
            "overconfident means NIS too large: {}",
            st.mean_nis
        );
    }
    // And all three noises 10x too low.
    let st = fly(
        TargetRoot::Far,
        FilterNoise {
            angle_sd: ANGLE_SD_RAD / 10.0,
            rho_sd: RHO_SD_M / 10.0,
            accel_sd: ACCEL_SD_M_S2 / 10.0,
        },
        WARMUP + 5_000,
        WARMUP,
        23,
        |_, _| {},
        |_, _, _, _| {},
    );
    eprintln!(
        "Far mistuned (all 10x low): mean NIS {:.1} over {} updates, rejected {}",
        st.mean_nis, st.n_nis, st.rejected
    );
    assert!(st.mean_nis > 10.0 || st.rejected > 100, "{st:?}");
}

#[test]
fn a_range_outlier_of_100_sigma_is_rejected_counted_and_leaves_the_estimate() {
    let k_out = 3_000;
    let mut before: Option<(f64, f64)> = None;
    let mut seen = false;
    let st = fly(
        TargetRoot::Far,
        TRUE_NOISE,
        k_out + 500,
        WARMUP,
        31,
        |k, z| {
            if k == k_out {
                z.rho_m += 100.0 * RHO_SD_M;
            }
        },
        |k, out, nav, x| {
            if k == k_out - 1 {
                before = Some((nav.state()[2], nav.rejected() as f64));
            }
            if k == k_out {
                seen = true;
                let (rho_prev, rej_prev) = before.unwrap();
                assert!(
                    matches!(out, Outcome::Rejected { nis } if *nis > 1000.0),
                    "{out:?}"
                );
                assert_eq!(nav.rejected() as f64, rej_prev + 1.0);
                let sd = nav.sd()[2];
                let jump = nav.state()[2] - rho_prev;
                // The estimate moved by its own prediction only: far below the 1 mm offset,
                // within a few sigma of the truth.
                assert!(jump.abs() < 3.0 * sd, "jump {jump} sd {sd}");
                assert!((nav.state()[2] - x[2]).abs() < 4.0 * sd);
            }
        },
    );
    assert!(seen);
    assert!(st.rejected >= 1);
    eprintln!(
        "outlier: rejected {} in {} cycles",
        st.rejected,
        k_out + 500
    );
}

#[test]
fn the_filter_restarts_from_a_measurement_after_a_plant_restart() {
    let p = FormationParams::default();
    let e = equilibria(&p).unwrap()[1];
    let cfg = NavConfig::new(p, PERIOD_S, ANGLE_SD_RAD, RHO_SD_M, ACCEL_SD_M_S2);
    let mut nav = NavFilter::new(&cfg).unwrap();
    let z = |rho: f64| Measurement {
        theta1_rad: 0.0,
        theta2_rad: 0.0,
        rho_m: rho,
    };
    assert_eq!(
        nav.cycle(Some(&z(e.rho_m)), e.mu_bar_am2).unwrap(),
        Outcome::Initialized
    );
    for _ in 0..200 {
        nav.cycle(Some(&z(e.rho_m)), e.mu_bar_am2).unwrap();
    }
    let settled_sd = nav.sd()[3];
    // The plant restarts 5 mm away: reset, then the first measurement starts it again there
    // with the wide prior, instead of being gated away.
    nav.reset();
    assert_eq!(
        nav.cycle(Some(&z(e.rho_m + 0.005)), e.mu_bar_am2).unwrap(),
        Outcome::Initialized
    );
    assert_eq!(nav.state()[2], e.rho_m + 0.005);
    assert!(
        nav.sd()[3] > 100.0 * settled_sd,
        "{} {}",
        nav.sd()[3],
        settled_sd
    );
    assert_eq!(nav.restarts(), 1);
    assert!(matches!(
        nav.cycle(Some(&z(e.rho_m + 0.005)), e.mu_bar_am2).unwrap(),
        Outcome::Accepted { .. }
    ));
}

#[test]
fn consistent_along_the_manoeuvre_flown_on_the_estimate() {
    // The controller (Eq. 10 with K re-designed along the family) flies near -> far on the
    // filter's estimate; the filter re-linearizes at its estimate every cycle, so it stays
    // consistent while the linearization point moves 80 mm.
    use fsw_core::control::{Controller, ControllerConfig};
    use interfaces::PlantState;
    let p = FormationParams::default();
    let mut cfg = ControllerConfig::paper(p, TargetRoot::Near);
    cfg.weights = Some(fsw_core::lqr::LqrWeights::PAPER_NEAR);
    let mut ctl = Controller::new(&cfg).unwrap();
    let nav_cfg = NavConfig::new(p, PERIOD_S, ANGLE_SD_RAD, RHO_SD_M, ACCEL_SD_M_S2);
    let mut nav = NavFilter::new(&nav_cfg).unwrap();
    let mut rng = Rng(42);
    let mut x = ctl.x_bar();
    let mut mu_prev = ctl.gains().mu_bar_am2;
    let n = 31_000u64;
    let (mut nis_sum, mut n_nis) = (0.0, 0usize);
    let (mut se, mut ssd, mut m) = (0.0, 0.0, 0.0);
    let mut max_track = 0.0f64;
    for k in 0..n {
        if k == 100 {
            ctl.command_target(0.7000, fsw_core::manoeuvre::DEFAULT_RATE_M_S)
                .unwrap();
        }
        let z = Measurement {
            theta1_rad: x[0] + ANGLE_SD_RAD * rng.normal(),
            theta2_rad: x[1] + ANGLE_SD_RAD * rng.normal(),
            rho_m: x[2] + RHO_SD_M * rng.normal(),
        };
        let out = nav.cycle(Some(&z), mu_prev).unwrap();
        let mut st = PlantState {
            seq: k,
            t_ns: k * cfg.period_ns,
            param_hash: p.hash(),
            ..PlantState::default()
        };
        st.set_state_array(nav.state());
        let cmd = ctl.step(Some(&st), k * cfg.period_ns);
        if k >= WARMUP as u64 {
            if let Some(v) = out.nis() {
                nis_sum += v;
                n_nis += 1;
            }
            se += (nav.state()[2] - x[2]).powi(2);
            ssd += nav.sd()[2].powi(2);
            m += 1.0;
            max_track = max_track.max((x[2] - ctl.reference().rho_ref_m).abs());
        }
        let acc = [
            ACCEL_SD_M_S2 * rng.normal(),
            ACCEL_SD_M_S2 * rng.normal(),
            ACCEL_SD_M_S2 * rng.normal(),
        ];
        x = truth_step(&p, &x, cmd.mu_fp_am2, &acc);
        mu_prev = cmd.mu_fp_am2;
    }
    let mean_nis = nis_sum / n_nis as f64;
    let (lo, hi) = nis_interval(n_nis);
    let ratio = (se / m).sqrt() / (ssd / m).sqrt();
    eprintln!(
        "manoeuvre near -> far on the estimate: final rho {:.6} m, max |rho - rho_ref| {max_track:.3e} m, rms(rho_est - rho) / rms(sd) = {ratio:.3}, mean NIS {mean_nis:.4} over {n_nis} (interval {lo:.4} ..= {hi:.4}), rejected {}",
        x[2],
        nav.rejected()
    );
    assert!((x[2] - 0.7).abs() < 2e-4, "did not arrive: {}", x[2]);
    assert!(max_track < 1e-3, "tracking error {max_track}");
    assert!((ratio - 1.0).abs() < 0.15, "rms / sd = {ratio}");
    assert!((lo..=hi).contains(&mean_nis), "mean NIS {mean_nis}");
}
