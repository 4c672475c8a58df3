//! An f32 core (the law of Eq. 10, its clamp and checks in single precision, as
//! a Cortex-M4F's FPU runs it) flies the paper's far scenario against the f64
//! truth plant as well as the f64 core does; and why the design stays in f64.
//!
//! Scenario: far root + 5 mm, 3000 s at 10 Hz, ideal coil, noise-free sensor,
//! gains designed in f64 (`fsw::control::Controller::new`) and rounded to f32 by
//! `fsw::scalar::Law::from_gains`. Run with `--nocapture` for the figures.

use fsw::control::{config_from_scenario, Controller};
use fsw::ports::FlightCore;
use fsw::scalar::{ErrorIn, ScalarController};
use interfaces::scenario::Scenario;
use interfaces::{FormationParams, PlantState};
use plant_sim::plant::Plant;

const SCENARIO: &str = "[control]\nenabled = true\ntarget = \"far\"\nrate_hz = 10.0\n\n[initial]\nd_rho_m = 0.005\n\n[coil]\nmodel = \"ideal\"\n\n[run]\nduration_s = 3000.0\nmode = \"lockstep\"\n";

/// Truth rho and the command, per cycle.
fn fly<C: FlightCore>(core: &mut C, s: &Scenario, period_ns: u64) -> (Vec<f64>, Vec<f64>) {
    let (x0, _) = plant_sim::equilibria::initial_state(s).unwrap();
    let mut plant = Plant::new(s.formation, &s.coil, &s.sensor, &s.plant, s.run.seed, x0).unwrap();
    let n = (s.run.duration_s * s.control.rate_hz).round() as u64;
    let (mut rho, mut mu) = (Vec::new(), Vec::new());
    for k in 0..n {
        let t_ns = k * period_ns;
        let m = plant.measure();
        let mut st = PlantState {
            seq: k,
            t_ns,
            param_hash: s.formation.hash(),
            ..PlantState::default()
        };
        st.set_state_array(m.state);
        let cmd = core.step(Some(&st), t_ns);
        rho.push(plant.state()[2]);
        mu.push(cmd.mu_fp_am2);
        plant.command(cmd.mu_fp_am2).unwrap();
        plant.advance_to((k + 1) * period_ns).unwrap();
    }
    rho.push(plant.state()[2]);
    (rho, mu)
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
    let cfg = config_from_scenario(&s).unwrap();
    let ctl = Controller::new(&cfg).unwrap();
    let rho_ref = ctl.gains().rho_ref_m;

    let (rho64, mu64) = fly(&mut ctl.clone(), &s, cfg.period_ns);
    let mut c32 = ScalarController::<f32>::new(ctl.clone());
    let (rho32, mu32) = fly(&mut c32, &s, cfg.period_ns);
    let mut c32s = ScalarController::<f32>::with_error_in(ctl.clone(), ErrorIn::S);
    let (rho32s, mu32s) = fly(&mut c32s, &s, cfg.period_ns);

    let d = max_abs_diff(&rho32, &rho64);
    let ds = max_abs_diff(&rho32s, &rho64);
    let last = rho64.len() - 1;
    println!(
        "far +5 mm, 3000 s: final rho - rho_ref: f64 core {:.3e} m, f32 core {:.3e} m, f32 core (error in f32) {:.3e} m",
        rho64[last] - rho_ref,
        rho32[last] - rho_ref,
        rho32s[last] - rho_ref
    );
    println!(
        "max |rho_f32 - rho_f64| = {d:.3e} m (x - x_bar in f64), {ds:.3e} m (x - x_bar in f32); \
         max |mu_f32 - mu_f64| = {:.3e} / {:.3e} A m^2",
        max_abs_diff(&mu32, &mu64),
        max_abs_diff(&mu32s, &mu64)
    );
    assert!(d < 1e-4, "f32 core deviates {d:e} m from the f64 core");
    assert!(ds < 1e-4, "f32 core (error in f32) deviates {ds:e} m");
    // Both converge to the target as the f64 core does (paper: within 0.1 mm by 3000 s).
    for r in [&rho64, &rho32, &rho32s] {
        assert!((r[last] - rho_ref).abs() < 1e-4, "{:e}", r[last] - rho_ref);
    }
    assert_eq!(c32.housekeeping().rejects.total(), 0);
}

/// The tide of Eq. 5 at the far root, transcribed operation for operation from
/// `fsw::model::tidal_accel_m_s2` (cancellation-free inverse cubes included) into f32.
fn tide_f32(p: &FormationParams, rho: f32) -> f32 {
    let om = fsw::model::omega_rad_s(p) as f32;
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
    let eq = fsw::model::equilibria(&p).unwrap();
    let far = eq.as_slice()[1].rho_m;
    let t64 = fsw::model::tidal_accel_m_s2(&p, far);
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
