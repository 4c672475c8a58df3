//! The f32 law (Eq. 10 and its clamp in single precision, as a Cortex-M4F's FPU runs
//! it; `fsw_core::control::Controller<f32>`, the same controller as the f64 one) flies the
//! paper's far scenario and the reconfiguration manoeuvre against the f64 truth plant
//! as well as the f64 law does; a stale f32 law (the removed wrapper's bug) is caught;
//! `[control] law_scalar` selects the law in the fsw process; and the design stays f64.
//!
//! Gains are designed in f64 (`Controller::new`) and rounded to f32 where the law reads
//! them, every cycle. Run with `--nocapture` for the figures.

use fluxpin_tests::{out_dir, repo_root, sil_run, write_scenario, Telemetry};
use fsw_core::commands::{execute, CommandCounters};
use fsw_core::control::{Controller, ErrorIn, Scalar};
use fsw_linux::ground::parse_timeline;
use interfaces::scenario::{LawScalar, Scenario};
use interfaces::FormationParams;
use plant_sim::cycle::PlantCycle;

const SCENARIO: &str = "[control]\nenabled = true\ntarget = \"far\"\nrate_hz = 10.0\n\n[initial]\nd_rho_m = 0.005\n\n[coil]\nmodel = \"ideal\"\n\n[run]\nduration_s = 3000.0\nmode = \"lockstep\"\n";

/// What one in-process flight of a scenario gives, per cycle.
#[derive(Default)]
struct Flight {
    /// Truth rho at each state sent, in metres.
    rho_m: Vec<f64>,
    /// The command answering it, in A m^2.
    mu_am2: Vec<f64>,
    /// The reference the fsw flew that cycle (as reference.csv logs it), in metres.
    rho_ref_m: Vec<f64>,
    /// Scheduled re-designs seen (the reference's design point moved).
    redesigns: u64,
}

impl Flight {
    /// max |rho - rho_ref| over the run, in metres.
    fn worst_track_err_m(&self) -> f64 {
        max_abs_diff(&self.rho_m, &self.rho_ref_m)
    }
}

/// Flies `s` in process, lockstep, its `[[events]]` timeline executed at the cycle
/// boundaries the fsw process executes them at. `freeze_after_redesigns`: freeze the law
/// (test hook) after that many scheduled re-designs.
fn fly<S: Scalar>(mut core: Controller<S>, s: &Scenario, freeze_after: Option<u64>) -> Flight {
    let cfg = fsw_linux::config::controller_config(s).unwrap();
    let timeline = parse_timeline(&s.events).unwrap();
    let mut next = 0;
    let mut counters = CommandCounters::default();
    let mut cycle = PlantCycle::from_scenario(s).unwrap();
    let n = (s.run.duration_s * s.control.rate_hz).round() as u64;
    let mut f = Flight::default();
    let mut designed_at = core.reference().designed_at_m;
    for k in 0..n {
        let t_ns = k * cfg.period_ns;
        while let Some(tc) = timeline.get(next) {
            if tc.t_s * 1e9 > t_ns as f64 {
                break;
            }
            let ack = execute(&mut core, &tc.cmd, k, &mut counters);
            assert!(ack.is_accepted(), "{}", ack.reason());
            next += 1;
        }
        let rho_m = cycle.plant().state()[2];
        let done = cycle
            .step(k, |st| Ok::<_, ()>(core.step(Some(st), t_ns)))
            .unwrap();
        let cmd = done.cmd;
        if core.reference().designed_at_m != designed_at {
            designed_at = core.reference().designed_at_m;
            f.redesigns += 1;
            if Some(f.redesigns) == freeze_after {
                core.freeze_law_for_test();
            }
        }
        f.rho_m.push(rho_m);
        f.mu_am2.push(cmd.mu_fp_am2);
        f.rho_ref_m.push(core.gains().rho_ref_m);
        assert!(done.refused.is_none(), "cycle {k}: {:?}", done.refused);
        done.advanced.unwrap();
    }
    f
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn f32_core_flies_the_far_scenario_within_1e_4_m_of_the_f64_core() {
    let s = Scenario::from_toml_str(SCENARIO, "embedded_f32").unwrap();
    let cfg = fsw_linux::config::controller_config(&s).unwrap();
    let ctl = Controller::new(&cfg).unwrap();
    let rho_ref = ctl.gains().rho_ref_m;

    let f64f = fly(ctl.clone(), &s, None);
    let f32f = fly(ctl.clone().into_law::<f32>(), &s, None);
    let f32s = fly(
        ctl.clone().into_law::<f32>().with_error_in(ErrorIn::S),
        &s,
        None,
    );
    let (rho64, rho32, rho32s) = (&f64f.rho_m, &f32f.rho_m, &f32s.rho_m);

    let d = max_abs_diff(rho32, rho64);
    let ds = max_abs_diff(rho32s, rho64);
    let last = rho64.len() - 1;
    println!(
        "far +5 mm, 3000 s: final rho - rho_ref: f64 law {:.3e} m, f32 law {:.3e} m, f32 law (error in f32) {:.3e} m",
        rho64[last] - rho_ref,
        rho32[last] - rho_ref,
        rho32s[last] - rho_ref
    );
    println!(
        "max |rho_f32 - rho_f64| = {d:.3e} m (x - x_bar in f64), {ds:.3e} m (x - x_bar in f32); \
         max |mu_f32 - mu_f64| = {:.3e} / {:.3e} A m^2",
        max_abs_diff(&f32f.mu_am2, &f64f.mu_am2),
        max_abs_diff(&f32s.mu_am2, &f64f.mu_am2)
    );
    assert!(d < 1e-4, "f32 law deviates {d:e} m from the f64 law");
    assert!(ds < 1e-4, "f32 law (error in f32) deviates {ds:e} m");
    // The f32 law is not the f64 law in disguise: its commands differ (by rounding).
    assert!(max_abs_diff(&f32f.mu_am2, &f64f.mu_am2) > 0.0);
    // Both converge to the target as the f64 law does (paper: within 0.1 mm by 3000 s).
    for r in [rho64, rho32, rho32s] {
        assert!((r[last] - rho_ref).abs() < 1e-4, "{:e}", r[last] - rho_ref);
    }
}

/// The f32 law and the f64 law agree on the manoeuvre's worst tracking error when (and
/// only when) every re-design reaches the f32 law: 1 mm, and 5 % of the f64 figure.
fn tracks_like_f64(worst_f32_m: f64, worst_f64_m: f64) -> Result<(), String> {
    if worst_f32_m >= 1e-3 {
        return Err(format!("f32 law tracks within {worst_f32_m:e} m, not 1 mm"));
    }
    let rel = (worst_f32_m - worst_f64_m).abs() / worst_f64_m;
    if rel > 0.05 {
        return Err(format!(
            "f32 worst |rho - rho_ref| {worst_f32_m:e} m is {:.1} % off the f64 law's {worst_f64_m:e} m",
            100.0 * rel
        ));
    }
    Ok(())
}

#[test]
fn f32_law_flies_the_manoeuvre_like_the_f64_law_and_a_stale_law_is_caught() {
    let path = repo_root().join("deploy/scenarios/manoeuvre-near-far-near.toml");
    let s = Scenario::from_file(&path).unwrap();
    let cfg = fsw_linux::config::controller_config(&s).unwrap();
    let ctl = Controller::new(&cfg).unwrap();
    let f64f = fly(ctl.clone(), &s, None);
    let f32f = fly(ctl.clone().into_law::<f32>(), &s, None);
    // The removed wrapper's bug: the f32 law frozen after the first re-design.
    let stale = fly(ctl.into_law::<f32>(), &s, Some(1));
    let (w64, w32, wst) = (
        f64f.worst_track_err_m(),
        f32f.worst_track_err_m(),
        stale.worst_track_err_m(),
    );
    println!(
        "manoeuvre near -> far -> near ({} re-designs): worst |rho - rho_ref|: f64 law {w64:.4e} m, \
         f32 law {w32:.4e} m ({:+.2} %), f32 law frozen after the first re-design {wst:.4e} m",
        f64f.redesigns,
        100.0 * (w32 - w64) / w64
    );
    assert!(
        f64f.redesigns > 100,
        "the manoeuvre re-designs along the way"
    );
    assert_eq!(f32f.redesigns, f64f.redesigns);
    // It went out to the far separation and came back.
    assert!(f32f.rho_m.iter().any(|r| (r - 0.7).abs() < 2e-4));
    assert!((f32f.rho_m[f32f.rho_m.len() - 1] - 0.6201).abs() < 1e-4);
    tracks_like_f64(w32, w64).unwrap();
    let caught = tracks_like_f64(wst, w64);
    assert!(
        caught.is_err(),
        "a stale f32 law passed the check (worst {wst:e} m): the test cannot catch it"
    );
    println!("stale law caught: {}", caught.unwrap_err());
}

#[test]
fn law_scalar_selects_the_law_in_the_fsw_process() {
    let dir = out_dir("law-scalar");
    let base = "[control]\ntarget = \"far\"\n{law}\n[initial]\nd_rho_m = 0.005\n\n[run]\nduration_s = 60.0\nmode = \"lockstep\"\n";
    let run = |name: &str, law: &str| {
        let sc = write_scenario(&dir, name, &base.replace("{law}", law));
        let out = dir.join(name);
        sil_run(&sc, &out);
        let hk = fluxpin_tests::procs::housekeeping(&out);
        (Telemetry::read(&out), hk.law_scalar.unwrap())
    };
    let (t64, l64) = run("default", "");
    let (t32, l32) = run("f32", "law_scalar = \"f32\"");
    assert_eq!((l64.as_str(), l32.as_str()), ("f64", "f32"));
    // The same scenario flown in process with each law gives the process's commands, bit
    // for bit: the binary flies the chosen law and nothing else.
    let s = Scenario::from_file(&dir.join("f32.toml")).unwrap();
    assert_eq!(s.control.law_scalar, LawScalar::F32);
    let ctl = Controller::new(&fsw_linux::config::controller_config(&s).unwrap()).unwrap();
    let in32 = fly(ctl.clone().into_law::<f32>(), &s, None);
    let in64 = fly(ctl, &s, None);
    assert_eq!(t32.col("mu_cmd_am2"), &in32.mu_am2[..]);
    assert_eq!(t64.col("mu_cmd_am2"), &in64.mu_am2[..]);
    assert_ne!(t32.col("mu_cmd_am2"), t64.col("mu_cmd_am2"));
}

#[test]
fn an_unknown_law_scalar_is_refused_by_name() {
    for bad in ["\"f16\"", "\"F32\"", "32", "\"double\""] {
        let text = format!("[control]\nlaw_scalar = {bad}\n");
        let e = Scenario::from_toml_str(&text, "bad.toml")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("bad.toml") && e.contains("[control]") && e.contains("law_scalar"),
            "{bad}: {e}"
        );
        if bad.starts_with('"') {
            assert!(e.contains("f64") && e.contains("f32"), "{bad}: {e}");
        }
    }
}

/// The tide of Eq. 5 at the far root, transcribed operation for operation from
/// `fsw_core::model::tidal_accel_m_s2` (cancellation-free inverse cubes included) into f32.
fn tide_f32(p: &FormationParams, rho: f32) -> f32 {
    let om = fsw_core::model::omega_rad_s(p) as f32;
    let (m1, m2) = (p.m1_kg as f32, p.m2_kg as f32);
    let m = m1 + m2;
    let r_cm = p.r_cm_m() as f32;
    let mu = p.mu_central_m3_s2 as f32;
    let a1 = m2 / m * rho;
    let a2 = m1 / m * rho;
    let r1_sq = r_cm * r_cm - 2.0 * r_cm * a1 + a1 * a1;
    let r2_sq = r_cm * r_cm + 2.0 * r_cm * a2 + a2 * a2;
    let (r1, r2) = (r1_sq.sqrt(), r2_sq.sqrt());
    let d_sq = -2.0 * r_cm * rho + (m2 - m1) / m * rho * rho;
    let r1r2 = r1 * r2;
    let diff = d_sq / (r1 + r2) * (r1_sq + r1r2 + r2_sq) / (r1r2 * r1r2 * r1r2);
    let r1_inv3 = 1.0 / (r1 * r1_sq);
    let r2_inv3 = 1.0 / (r2 * r2_sq);
    om * om * rho - mu * (r_cm * diff + rho / m * (m1 * r2_inv3 + m2 * r1_inv3))
}

#[test]
fn the_design_needs_f64_the_tide_does_not_survive_f32() {
    let p = FormationParams::default();
    let eq = fsw_core::model::equilibria(&p).unwrap();
    let far = eq.as_slice()[1].rho_m;
    let t64 = fsw_core::model::tidal_accel_m_s2(&p, far);
    let t32 = f64::from(tide_f32(&p, far as f32));
    // Centrifugal and gravity terms are ~Omega^2 rho and mu/r^2 x rho/r; their sum, the
    // tide (~3 Omega^2 rho), is what holds the formation, and f32 loses it.
    let rel = ((t32 - t64) / t64).abs();
    println!(
        "tide at the far root: f64 {t64:.6e} m/s^2, f32 {t32:.6e} m/s^2 (relative error {rel:.2e})"
    );
    assert!(
        rel > 1e-3,
        "f32 tide unexpectedly accurate ({rel:e}): revisit the docs' claim"
    );
}
