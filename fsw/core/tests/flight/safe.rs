//! The far-safe SafeHold: the ladder and its certificate against independent numbers (a
//! numeric root of the force balance, the Python study's values), the energy integral
//! against the motion, and the mode machine closed around the core's own RK4 plant.
// Test code: a failed expectation is the test failing (the core's no-panic lints are for flight code).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use fsw_core::control::{ConfigError, Controller, ControllerConfig};
use fsw_core::design::TargetRoot;
use fsw_core::model::{energy_j, equilibria, omega_rad_s, State};
use fsw_core::ports_sim::{rk4, ModelPlant};
use fsw_core::safe::{certificate, Phase, SafeDesign, KAPPAS};
use interfaces::{FormationParams, FswMode, ParamError, MU0_H_M};

fn design() -> (FormationParams, SafeDesign) {
    let p = FormationParams::default();
    (
        p,
        SafeDesign::new(&p, 10.0, 30_000_000_000).unwrap().unwrap(),
    )
}

fn at_rest(p: &FormationParams, rho_m: f64) -> State {
    [0.0, 0.0, rho_m, 0.0, omega_rad_s(p) * rho_m, 0.0]
}

/// u1_dot at rest with the printed (unfactored) Eq. 1 bracket and the tide taken as a
/// numeric derivative-free difference of gravity: the force balance written a second way.
fn residual_printed(p: &FormationParams, rho_m: f64, mu_am2: f64) -> f64 {
    let s = rho_m - p.contact_rho_m();
    let bracket = 1.0 / (s + p.d0_m).powi(4) - 1.0 / (16.0 * s.powi(4));
    let f = 3.0 * MU0_H_M * mu_am2 * mu_am2 / (2.0 * std::f64::consts::PI) * bracket;
    let m = p.total_mass_kg();
    // Tide from the two bodies' own accelerations (point masses on the radial line).
    let r_cm = p.r_cm_m();
    let om2 = p.mu_central_m3_s2 / (r_cm * r_cm * r_cm);
    let r1 = r_cm - p.m2_kg / m * rho_m;
    let r2 = r_cm + p.m1_kg / m * rho_m;
    let a_rel =
        (-p.mu_central_m3_s2 / (r2 * r2) + om2 * r2) - (-p.mu_central_m3_s2 / (r1 * r1) + om2 * r1);
    a_rel - m / (p.m1_kg * p.m2_kg) * f
}

#[test]
fn each_rung_is_the_far_root_of_its_own_dipole_and_matches_the_study() {
    let (p, d) = design();
    // The Python study (docs/safe-mode-design.md, section 4.1): mu_s and T_hold per rung.
    let study = [
        (0.4527, 885.3),
        (0.7780, 751.0),
        (1.7358, 665.0),
        (3.1435, 636.0),
    ];
    assert_eq!(d.n_rungs, 4);
    for (r, (mu, t_hold)) in d.ladder().iter().zip(study) {
        assert!(
            (r.mu_s_am2 - mu).abs() < 5e-5,
            "kappa {}: mu_s {}",
            r.kappa,
            r.mu_s_am2
        );
        assert!(
            (r.t_hold_s - t_hold).abs() < 1.0,
            "kappa {}: T_hold {}",
            r.kappa,
            r.t_hold_s
        );
        // Bisection of the printed force balance between the nominal far root and beyond.
        let (mut lo, mut hi) = (d.rho_far_m + 1e-3, r.rho_b_m + 0.2);
        assert!(
            residual_printed(&p, lo, r.mu_s_am2) < 0.0
                && residual_printed(&p, hi, r.mu_s_am2) > 0.0
        );
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if residual_printed(&p, mid, r.mu_s_am2) < 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        println!(
            "MEASURED rung kappa {}: mu_s {:.6} A m^2, own far root {:.9} m (numeric {:.9} m), T_hold {:.2} s, barrier {:.3e} J",
            r.kappa, r.mu_s_am2, r.rho_b_m, lo, r.t_hold_s, r.u_b_j - r.u_f_j
        );
        assert!(
            (lo - r.rho_b_m).abs() < 1e-6,
            "kappa {}: {lo} vs {}",
            r.kappa,
            r.rho_b_m
        );
    }
    assert_eq!(d.ladder()[0].kappa, KAPPAS[0]);
    assert!((d.t_ramp_s - 200.0).abs() < 1e-9);
    assert!((d.sigma_per_s - 0.01).abs() < 1e-15);
    assert!(!d.hold_forever);
    // Energies of the study (section 2): the near well, its saddle, each rung's barrier.
    assert!((d.u_near_j - -1.1028e-4).abs() < 1e-8, "{}", d.u_near_j);
    assert!((d.u_far_j - -4.8161e-5).abs() < 1e-9, "{}", d.u_far_j);
    for (r, barrier) in d.ladder().iter().zip([7.19e-6, 3.89e-5, 2.66e-4, 9.50e-4]) {
        let got = r.u_b_j - r.u_f_j;
        assert!(
            (got / barrier - 1.0).abs() < 5e-3,
            "kappa {}: {got:e} vs {barrier:e}",
            r.kappa
        );
    }
}

#[test]
fn the_limit_drops_rungs_and_a_far_target_below_the_first_is_refused() {
    let p = FormationParams::default();
    let d = SafeDesign::new(&p, 1.0, 0).unwrap().unwrap();
    assert_eq!(d.n_rungs, 2, "0.4527 and 0.7780 under 1 A m^2");
    let cfg = ControllerConfig {
        mu_max_am2: 0.45,
        ..ControllerConfig::paper(p, TargetRoot::Far)
    };
    let e = Controller::new(&cfg).unwrap_err();
    let ConfigError::Param(ParamError::Relation {
        key,
        value,
        other_value,
        ..
    }) = e
    else {
        panic!("{e:?}");
    };
    assert_eq!((key, value), ("control.mu_max_am2", 0.45));
    assert!((other_value - 0.4527).abs() < 5e-5, "{other_value}");
    let msg = e.to_string();
    assert!(
        msg.contains("control.mu_max_am2") && msg.contains("0.45") && msg.contains("0.4526"),
        "{msg}"
    );
    // The near target flies today's SafeHold wherever it is: no refusal.
    let near = ControllerConfig {
        mu_max_am2: 0.45,
        ..ControllerConfig::paper(p, TargetRoot::Near)
    };
    assert!(Controller::new(&near).is_ok());
    let bad = ControllerConfig {
        safehold_predict_ns: 61_000_000_000,
        ..ControllerConfig::paper(p, TargetRoot::Far)
    };
    let e = Controller::new(&bad).unwrap_err().to_string();
    assert!(
        e.contains("control.safehold_predict_s") && e.contains("61"),
        "{e}"
    );
}

/// J is the integral of the motion with C = 0 (RK4 drift only), and only falls with C > 0.
#[test]
fn energy_integral_is_conserved_undamped_and_falls_damped() {
    let eq = equilibria(&FormationParams::default()).unwrap();
    let far = eq.as_slice()[1];
    for c in [0.0, 1.0] {
        let p = FormationParams {
            damping_n_s_m: c,
            ..FormationParams::default()
        };
        let mut x = at_rest(&p, far.rho_m - 2e-3);
        x[0] = 0.05;
        let mu = 0.4527;
        let j0 = energy_j(&p, &x, mu).unwrap();
        let mut last = j0;
        let mut worst: f64 = 0.0;
        for _ in 0..20_000 {
            x = rk4(&p, &x, mu, 0.05).unwrap();
            let j = energy_j(&p, &x, mu).unwrap();
            worst = worst.max((j - j0).abs());
            if c > 0.0 {
                assert!(j <= last + 1e-15, "J rose: {last:e} -> {j:e}");
            }
            last = j;
        }
        if c == 0.0 {
            assert!(
                worst < 1e-10,
                "undamped J drifted by {worst:e} J (well depth 6e-5 J)"
            );
        } else {
            assert!(j0 - last > 1e-6, "damped J fell by only {:e}", j0 - last);
        }
    }
}

#[test]
fn selection_near_hold_at_the_near_root_capture_at_the_far_root() {
    let (p, d) = design();
    let near = at_rest(&p, d.rho_near_m);
    let far = at_rest(&p, d.rho_far_m);
    assert!(d.e_rel(&p, &near).abs() < 1e-6, "{}", d.e_rel(&p, &near));
    assert!((d.e_rel(&p, &far) - 1.0).abs() < 1e-6);
    assert!(d.near_hold(&p, &near));
    assert!(!d.near_hold(&p, &far));
    // At the far root at rest every rung keeps its whole barrier: cert 1.
    let (i, cert, ok) = d.choose_rung(&p, &far).unwrap();
    assert_eq!(i, 0);
    assert!(ok && (cert - 1.0).abs() < 1e-9, "{cert}");
    // The certificate falls as the state climbs toward rung 1.5's saddle (50 mm out); where
    // it drops below a quarter, kappa 2 takes over (the study's fixed kappa 1.5 still
    // captured at rest to +45 mm: the certificate is sufficient, not necessary).
    let mut last = 2.0;
    let mut handover_mm = None;
    let mut last_rung = 0;
    for mm in 0..50 {
        let x = at_rest(&p, d.rho_far_m + mm as f64 * 1e-3);
        let cert = certificate(&d.ladder()[0], &p, &x);
        assert!(cert < last, "{mm} mm: {cert} after {last}");
        last = cert;
        let (i, _, ok) = d.choose_rung(&p, &x).unwrap();
        assert!(ok);
        if i == 1 && handover_mm.is_none() {
            handover_mm = Some(mm);
        }
        // Higher up, higher rungs: never back down.
        assert!(i >= last_rung, "{mm} mm: rung {i} after {last_rung}");
        last_rung = i;
    }
    println!("MEASURED rung 1.5 certified at rest to {handover_mm:?} mm outside the far root (then kappa 2)");
    let h = handover_mm.unwrap();
    assert!((10..45).contains(&h), "{h}");
    // Beyond a rung's own saddle: -1.
    assert_eq!(certificate(&d.ladder()[0], &p, &at_rest(&p, 0.76)), -1.0);
    // Outward fast beyond the largest rung: uncertified, the largest rung.
    let mut x = at_rest(&p, d.rho_far_m + 0.25);
    x[3] = 0.02;
    let (i, _, ok) = d.choose_rung(&p, &x).unwrap();
    assert!(!ok && i == 3);
}

struct Flight {
    gap_min_m: f64,
    gap_max_m: f64,
    rho_range_last_1000_m: f64,
    rho_end_m: f64,
    c: Controller,
}

/// Far-controlled from `d_rho_m`, SafeHold at 500 s (`lost`: no state from then on, else
/// `set-mode safehold`), 6000 s in all, on the core's RK4 plant (2 steps of 0.05 s, as the
/// study): the figures of the must-show cases.
fn fly(d_rho_m: f64, lost: bool, resume_at_s: Option<f64>) -> Flight {
    let p = FormationParams::default();
    let cfg = ControllerConfig::paper(p, TargetRoot::Far);
    let mut c = Controller::new(&cfg).unwrap();
    let mut x0 = c.x_bar();
    x0[2] += d_rho_m;
    let plant = ModelPlant::new(p, x0, cfg.period_ns, 2);
    let mut plant = plant;
    let (mut gap_min, mut gap_max) = (f64::INFINITY, 0.0f64);
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    let n = 60_000u64;
    for k in 0..n {
        let t_s = k as f64 * 0.1;
        let gap = plant.state()[2] - p.contact_rho_m();
        gap_min = gap_min.min(gap);
        gap_max = gap_max.max(gap);
        if t_s >= 5000.0 {
            lo = lo.min(plant.state()[2]);
            hi = hi.max(plant.state()[2]);
        }
        if k == 5000 && !lost {
            c.force_mode(FswMode::SafeHold).unwrap();
        }
        let silent = lost && t_s >= 500.0 && resume_at_s.is_none_or(|r| t_s < r);
        let s = plant.sample();
        let cmd = c.step(if silent { None } else { Some(&s) }, plant.t_ns());
        plant.command(cmd.mu_fp_am2);
        plant.advance().unwrap();
    }
    Flight {
        gap_min_m: gap_min,
        gap_max_m: gap_max,
        rho_range_last_1000_m: hi - lo,
        rho_end_m: plant.state()[2],
        c,
    }
}

#[test]
fn far_safehold_captures_into_the_near_well_from_both_sides_commanded_and_lost() {
    for (d_rho, lost) in [(2e-4, false), (-2e-4, false), (2e-4, true), (-2e-4, true)] {
        let f = fly(d_rho, lost, None);
        println!(
            "MEASURED core far {:+.1} mm {}: gap {:.2} ..= {:.2} mm, rho range over the last 1000 s {:.2} um, final gap {:.3} mm",
            d_rho * 1e3,
            if lost { "lost" } else { "commanded" },
            f.gap_min_m * 1e3,
            f.gap_max_m * 1e3,
            f.rho_range_last_1000_m * 1e6,
            (f.rho_end_m - 0.6) * 1e3
        );
        assert!(f.gap_min_m > 0.0 && f.gap_max_m < 0.2);
        assert!(f.rho_range_last_1000_m < 1e-3);
        // The study's numbers (same model, same integrator): 14.28 mm, 100.21 / 100.02 mm,
        // 7.8 um (8.6 with the Predict grace).
        assert!((f.gap_min_m - 0.01428).abs() < 5e-5, "{}", f.gap_min_m);
        let want_max = if d_rho > 0.0 { 0.10021 } else { 0.10002 };
        assert!((f.gap_max_m - want_max).abs() < 2e-5, "{}", f.gap_max_m);
        assert!(
            f.rho_range_last_1000_m < 2e-5,
            "{}",
            f.rho_range_last_1000_m
        );
        assert_eq!(f.c.mode(), FswMode::SafeHold);
        assert_eq!(f.c.safe_hold().phase, Phase::Done);
        let r = f.c.safe_hold().rung.unwrap();
        assert_eq!(r.kappa, 1.5);
        assert!(f.c.safe_hold().certified);
    }
}

#[test]
fn a_committed_capture_refuses_regulate_and_a_returning_state_regulates_about_the_near_root() {
    let p = FormationParams::default();
    let cfg = ControllerConfig::paper(p, TargetRoot::Far);
    let mut c = Controller::new(&cfg).unwrap();
    let mut plant = ModelPlant::new(p, c.x_bar(), cfg.period_ns, 2);
    let step = |c: &mut Controller, plant: &mut ModelPlant| {
        let s = plant.sample();
        let cmd = c.step(Some(&s), plant.t_ns());
        plant.command(cmd.mu_fp_am2);
        plant.advance().unwrap();
        cmd
    };
    for _ in 0..100 {
        step(&mut c, &mut plant);
    }
    c.force_mode(FswMode::SafeHold).unwrap();
    let cmd = step(&mut c, &mut plant);
    let d = *c.safe_design().unwrap();
    assert_eq!(cmd.mu_fp_am2, d.ladder()[0].mu_s_am2);
    let Phase::Capture { t0_ns, .. } = c.safe_hold().phase else {
        panic!("{:?}", c.safe_hold().phase)
    };
    assert_eq!(t0_ns, 10_000_000_000);
    let e = c.force_mode(FswMode::Regulate).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("committed") && msg.contains("until t = 1095.3"),
        "{msg}"
    );
    assert!(c.force_mode(FswMode::Standby).is_err());
    assert_eq!(c.mode(), FswMode::SafeHold);
    // The schedule: mu_s to T_hold, the ramp, then mu_bar (Done).
    let t_hold_end = 10.0 + d.ladder()[0].t_hold_s;
    let mut seen_ramp = false;
    while c.safe_hold().phase != Phase::Done {
        let t_s = plant.t_ns() as f64 * 1e-9;
        let cmd = step(&mut c, &mut plant);
        if t_s < t_hold_end {
            assert_eq!(cmd.mu_fp_am2, d.ladder()[0].mu_s_am2, "t {t_s}");
        } else if c.safe_hold().phase != Phase::Done {
            assert!(cmd.mu_fp_am2 < d.ladder()[0].mu_s_am2 && cmd.mu_fp_am2 > p.mu_bar_am2);
            seen_ramp = true;
        }
    }
    assert!(seen_ramp);
    let t_done = plant.t_ns() as f64 * 1e-9;
    assert!((t_done - (10.0 + 885.31 + 200.0)).abs() < 0.2, "{t_done}");
    // Done and the ground says regulate: about the near root, not the far one.
    c.force_mode(FswMode::Regulate).unwrap();
    for _ in 0..30_000 {
        let cmd = step(&mut c, &mut plant);
        assert_eq!(cmd.mode(), Ok(FswMode::Regulate));
    }
    assert!((c.gains().rho_ref_m - d.rho_near_m).abs() < 1e-12);
    assert!(
        (plant.state()[2] - d.rho_near_m).abs() < 1e-4,
        "{:?}",
        plant.state()
    );
}

#[test]
fn lost_then_found_after_the_capture_regulates_about_the_near_root() {
    // States stop at 500 s and return at 2000 s (after Predict 30 s + capture 1085 s).
    let f = fly(2e-4, true, Some(2000.0));
    assert_eq!(f.c.mode(), FswMode::Regulate);
    let d = *f.c.safe_design().unwrap();
    assert!((f.c.gains().rho_ref_m - d.rho_near_m).abs() < 1e-12);
    assert!((f.rho_end_m - d.rho_near_m).abs() < 1e-4, "{}", f.rho_end_m);
    assert!(f.rho_range_last_1000_m < 1e-4);
    // Lost and found within the grace: back to Regulate about the far root as if nothing
    // had happened.
    let f = fly(2e-4, true, Some(510.0));
    assert_eq!(f.c.mode(), FswMode::Regulate);
    assert!((f.c.gains().rho_ref_m - d.rho_far_m).abs() < 1e-12);
    assert!((f.rho_end_m - d.rho_far_m).abs() < 1e-4, "{}", f.rho_end_m);
}

#[test]
fn near_safehold_is_todays_mu_bar_bit_for_bit() {
    let p = FormationParams::default();
    let cfg = ControllerConfig::paper(p, TargetRoot::Near);
    let mut c = Controller::new(&cfg).unwrap();
    let mut x0 = c.x_bar();
    x0[2] += 5e-3;
    let mut plant = ModelPlant::new(p, x0, cfg.period_ns, 2);
    for k in 0..20_000u64 {
        let lost = k >= 5000;
        let s = plant.sample();
        let cmd = c.step(if lost { None } else { Some(&s) }, plant.t_ns());
        if k >= 5004 {
            assert_eq!(cmd.mode(), Ok(FswMode::SafeHold));
            assert_eq!(cmd.mu_fp_am2.to_bits(), p.mu_bar_am2.to_bits());
        }
        plant.command(cmd.mu_fp_am2);
        plant.advance().unwrap();
    }
    assert_eq!(c.safe_hold().phase, Phase::NearHold);
}

/// Never a good state (only rejected ones): a far target captures as if the formation
/// rested on the far root (rung 1.5, certificate 1), a near target holds mu_bar.
#[test]
fn without_any_good_state_the_target_decides() {
    for (target, want_capture) in [(TargetRoot::Far, true), (TargetRoot::Near, false)] {
        let p = FormationParams::default();
        let cfg = ControllerConfig::paper(p, target);
        let mut c = Controller::new(&cfg).unwrap();
        let mut cmd = None;
        for k in 0..cfg.safehold_after_bad_cycles as u64 {
            let mut s = interfaces::PlantState {
                seq: k,
                t_ns: k * cfg.period_ns,
                param_hash: p.hash(),
                ..Default::default()
            };
            s.set_state_array([f64::NAN; 6]);
            cmd = Some(c.step(Some(&s), s.t_ns));
        }
        let cmd = cmd.unwrap();
        assert_eq!(cmd.mode(), Ok(FswMode::SafeHold), "{target:?}");
        let safe = c.safe_hold();
        if want_capture {
            assert!(
                matches!(safe.phase, Phase::Capture { .. }),
                "{:?}",
                safe.phase
            );
            assert_eq!(safe.rung.unwrap().kappa, 1.5);
            assert!(
                safe.certified && (safe.cert - 1.0).abs() < 1e-9,
                "{}",
                safe.cert
            );
            assert_eq!(cmd.mu_fp_am2, safe.rung.unwrap().mu_s_am2);
        } else {
            assert_eq!(safe.phase, Phase::NearHold);
            assert_eq!(cmd.mu_fp_am2, p.mu_bar_am2);
        }
    }
}
