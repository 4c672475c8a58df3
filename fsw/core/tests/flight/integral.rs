//! The integral trim on rho: its DC gain against the nonlinear model's own steady state,
//! its pole against the slow limit it is designed in, and the offset it removes from a
//! closed loop whose truth is not the design model.
// Test code: a failed expectation is the test failing (the core's no-panic lints are for flight code).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use fsw_core::control::{Controller, ControllerConfig, IntegralConfig};
use fsw_core::design::{integral_design, DesignError, TargetRoot};
use fsw_core::linear::linearize;
use fsw_core::model::{mu_bar_am2, omega_rad_s, propagate};
use interfaces::{FormationParams, FswMode, PlantState};

fn far_cfg(integral: Option<IntegralConfig>) -> ControllerConfig {
    ControllerConfig {
        integral,
        ..ControllerConfig::paper(FormationParams::default(), TargetRoot::Far)
    }
}

/// Bisection for the root of `f` in `[lo, hi]` (a sign change there).
fn bisect(f: impl Fn(f64) -> f64, mut lo: f64, mut hi: f64) -> f64 {
    let flo = f(lo);
    assert!(flo * f(hi) < 0.0, "no sign change in [{lo}, {hi}]");
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if (f(mid) > 0.0) == (flo > 0.0) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

#[test]
fn the_dc_gain_is_the_nonlinear_closed_loops_steady_state() {
    // Independent of the linearization: under Eq. 10 plus a constant offset d the loop
    // comes to rest on the equilibrium family (theta1 = u1 = 0, u2 = Omega rho), where the
    // dipole flown equals the holding dipole of the closed-form force balance. Solved by
    // bisection on the nonlinear model for d = +-1e-4 A m^2. (At the near root only a very
    // slow integral leaves the loop stable: see the refusal test.)
    for (target, time_s) in [(TargetRoot::Far, 200.0), (TargetRoot::Near, 1e5)] {
        let cfg = ControllerConfig::paper(FormationParams::default(), target);
        let c = Controller::new(&cfg).unwrap();
        let g = *c.gains();
        let p = cfg.params;
        let om = omega_rad_s(&p);
        let rho_at = |d: f64| {
            let f = |rho: f64| {
                let dr = rho - g.rho_ref_m;
                let flown = g.mu_bar_am2 - g.k[2] * dr - g.k[4] * om * dr + d;
                mu_bar_am2(&p, rho).unwrap() - flown
            };
            // Inside s > d0, where the holding dipole exists (the near root is 0.1 mm from it).
            let half_m = (0.5 * (g.rho_ref_m - p.contact_rho_m() - p.d0_m)).min(0.002);
            bisect(f, g.rho_ref_m - half_m, g.rho_ref_m + half_m)
        };
        let d = 1e-4;
        let fd = (rho_at(d) - rho_at(-d)) / (2.0 * d);
        let lin = linearize(&p, g.rho_ref_m, g.x_bar[4], g.mu_bar_am2).unwrap();
        let got = integral_design(&lin, &g.k, time_s)
            .unwrap()
            .dc_gain_m_per_am2;
        println!("{target:?}: dc gain {got:.9e} m/(A m^2), nonlinear steady state {fd:.9e}");
        assert!(((got - fd) / fd).abs() < 1e-4, "{target:?}: {got} vs {fd}");
    }
}

#[test]
fn a_slow_integral_puts_its_pole_at_minus_one_over_its_time() {
    let c = Controller::new(&far_cfg(None)).unwrap();
    let g = *c.gains();
    let p = FormationParams::default();
    let lin = linearize(&p, g.rho_ref_m, g.x_bar[4], g.mu_bar_am2).unwrap();
    for (time_s, tol) in [(1e3, 0.1), (1e4, 0.01)] {
        let d = integral_design(&lin, &g.k, time_s).unwrap();
        let pole = d
            .eig
            .iter()
            .filter(|e| e.im == 0.0)
            .map(|e| e.re)
            .min_by(|a, b| {
                (a + 1.0 / time_s)
                    .abs()
                    .total_cmp(&(b + 1.0 / time_s).abs())
            })
            .unwrap();
        println!(
            "time {time_s} s: integrator pole {pole:.6e} 1/s, slow limit {:.6e}",
            -1.0 / time_s
        );
        assert!(((pole * time_s) + 1.0).abs() < tol, "{time_s}: {pole}");
    }
}

#[test]
fn an_integral_too_fast_for_the_loop_is_refused_by_its_key() {
    let mut cfg = far_cfg(Some(IntegralConfig {
        time_s: 1.0,
        limit_am2: 0.1,
    }));
    let e = Controller::new(&cfg).unwrap_err();
    let msg = e.to_string();
    println!("{msg}");
    assert!(
        matches!(
            e,
            fsw_core::control::ConfigError::Design(DesignError::IntegralUnstable { .. })
        ) && msg.contains("control.integral_time_s = 1 s"),
        "{msg}"
    );
    cfg.integral = Some(IntegralConfig {
        time_s: 0.5,
        limit_am2: 0.1,
    });
    let msg = Controller::new(&cfg).unwrap_err().to_string();
    assert!(
        msg.contains("control.integral_time_s") && msg.contains("0.5"),
        "{msg}"
    );
    cfg.integral = Some(IntegralConfig {
        time_s: 100.0,
        limit_am2: 0.0,
    });
    let msg = Controller::new(&cfg).unwrap_err().to_string();
    assert!(msg.contains("control.integral_limit_am2"), "{msg}");
    // At the near root the trim on rho takes the last damping from the libration pair
    // (-5.6e-9 1/s under Eq. 12): refused there at any time constant a run would notice.
    let near = ControllerConfig {
        integral: Some(IntegralConfig {
            time_s: 1000.0,
            limit_am2: 0.1,
        }),
        ..ControllerConfig::paper(FormationParams::default(), TargetRoot::Near)
    };
    let msg = Controller::new(&near).unwrap_err().to_string();
    assert!(msg.contains("leaves the closed loop unstable"), "{msg}");
}

/// Flies `cfg`'s controller against the paper model with truth `truth` for `t_s` from the
/// controller's x_bar; returns rho - rho_ref at every cycle and the final trim.
fn fly(cfg: &ControllerConfig, truth: &FormationParams, t_s: f64) -> (Vec<f64>, f64) {
    let mut c = Controller::new(cfg).unwrap();
    let dt_s = cfg.period_ns as f64 * 1e-9;
    let mut x = c.x_bar();
    let mut out = Vec::new();
    let n = (t_s / dt_s) as u64;
    for k in 0..n {
        let mut s = PlantState::default();
        s.set_state_array(x);
        s.seq = k;
        s.t_ns = k * cfg.period_ns;
        s.param_hash = cfg.params.hash();
        let cmd = c.step(Some(&s), s.t_ns);
        assert_eq!(cmd.mode(), Ok(FswMode::Regulate), "cycle {k}");
        out.push(x[2] - c.gains().rho_ref_m);
        x = propagate(truth, &x, cmd.mu_fp_am2, dt_s).unwrap();
    }
    (out, c.integral_trim_am2())
}

#[test]
fn the_trim_removes_the_offset_a_truth_other_than_the_design_leaves() {
    // The truth's field-cooled separation 5 % longer than the design's: its far root
    // moves, and Eq. 10 alone settles off rho_ref by its DC gain times the dipole missing.
    let nominal = FormationParams::default();
    let truth = FormationParams {
        d0_m: nominal.d0_m * 1.05,
        ..nominal
    };
    let t_s = 3000.0;
    let last = |e: &[f64]| -> f64 {
        let tail = &e[e.len() - 5000..];
        tail.iter().map(|v| v.abs()).fold(0.0, f64::max)
    };
    let (plain, _) = fly(&far_cfg(None), &truth, t_s);
    let cfg = far_cfg(Some(IntegralConfig {
        time_s: 100.0,
        limit_am2: 0.5 * nominal.mu_bar_am2,
    }));
    let (trimmed, trim) = fly(&cfg, &truth, t_s);
    // What Eq. 10 alone should leave: the DC gain times the holding dipole's difference.
    let c = Controller::new(&cfg).unwrap();
    let g = *c.gains();
    let need = mu_bar_am2(&truth, g.rho_ref_m).unwrap() - g.mu_bar_am2;
    println!(
        "last 500 s: max |rho - rho_ref| {:.3e} m alone, {:.3e} m with the trim ({trim:.6} A m^2; the truth holds rho_ref with {need:+.6} more)",
        last(&plain),
        last(&trimmed)
    );
    assert!(
        last(&plain) > 1e-4,
        "the case must leave an offset: {}",
        last(&plain)
    );
    assert!(last(&trimmed) < 1e-6, "{}", last(&trimmed));
    assert!(((trim - need) / need).abs() < 1e-3, "{trim} vs {need}");
}

#[test]
fn a_commanded_target_redesigns_the_trim_there_and_the_near_root_flies_eq10_alone() {
    let nominal = FormationParams::default();
    let mut c = Controller::new(&far_cfg(Some(IntegralConfig {
        time_s: 200.0,
        limit_am2: 0.1,
    })))
    .unwrap();
    let far_ki = c.integral_design().unwrap().k_i_am2_per_m_s;
    let near = fsw_core::design::target_equilibrium(&nominal, TargetRoot::Near).unwrap();
    c.command_target(near.rho_m, 3e-5).unwrap();
    assert!(c.integral_design().is_none(), "no trim about the near root");
    assert_eq!(c.integral_trim_am2(), 0.0);
    let far = fsw_core::design::target_equilibrium(&nominal, TargetRoot::Far).unwrap();
    c.command_target(far.rho_m, 3e-5).unwrap();
    let back = c.integral_design().unwrap().k_i_am2_per_m_s;
    assert_eq!(back, far_ki, "the same design about the same root");
}
