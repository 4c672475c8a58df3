//! The reconfiguration manoeuvre near -> far -> near, flown by the fsw core against the
//! plant with the R-L coil in lockstep (in process: the lockstep SIL equals the
//! in-process loop to 1e-12 m, see inprocess.rs), with and without gain scheduling.

use fsw_core::control::{Controller, ControllerConfig};
use fsw_core::design::TargetRoot;
use interfaces::scenario::{CoilConfig, CoilModel, PlantConfig, SensorConfig};
use interfaces::FormationParams;
use plant_sim::cycle::PlantCycle;
use plant_sim::plant::Plant;

#[derive(Debug, Default)]
struct Figures {
    t_arrive_far_s: f64,
    t_back_near_s: f64,
    max_track_err_m: f64,
    max_mu_am2: f64,
    min_s_m: f64,
    final_err_m: f64,
    max_current_a: f64,
    diverged: bool,
}

/// Flies 0.6201 -> 0.7000 -> 0.6201 m at `rate_m_s`; `schedule` re-designs K along the way.
fn fly(schedule: bool, rate_m_s: f64) -> Figures {
    fly_with(schedule, rate_m_s, fsw_core::lqr::LqrWeights::PAPER_NEAR)
}

/// As [`fly`]; without scheduling, holds the gain designed at the far root with `far_w`.
fn fly_with(schedule: bool, rate_m_s: f64, far_w: fsw_core::lqr::LqrWeights) -> Figures {
    let p = FormationParams::default();
    let mut cfg = ControllerConfig::paper(p, TargetRoot::Near);
    cfg.weights = Some(fsw_core::lqr::LqrWeights::PAPER_NEAR);
    let mut c = Controller::new(&cfg).unwrap();
    c.set_gain_scheduling(schedule);
    if !schedule {
        // The ablation: the far design's gain held throughout (feedforward still follows).
        let far = fsw_core::control::GainSet::design(&p, TargetRoot::Far, Some(&far_w)).unwrap();
        let near = *c.gains();
        let fixed = fsw_core::control::GainSet { k: far.k, ..near };
        c = Controller::with_gains(&cfg, fixed).unwrap();
        c.set_gain_scheduling(false);
    }
    let coil = CoilConfig {
        model: CoilModel::Rl,
        ..CoilConfig::default()
    };
    let x0 = c.x_bar();
    let plant = Plant::new(
        p,
        &coil,
        &SensorConfig::default(),
        &PlantConfig::default(),
        1,
        x0,
    )
    .unwrap();
    let period = cfg.period_ns;
    let mut cycle = PlantCycle::lockstep(plant, period, p.hash());
    let n = 80_000u64; // 8000 s
    let mut f = Figures {
        min_s_m: f64::INFINITY,
        ..Figures::default()
    };
    let (far_t, near_t) = (0.7000, 0.6201);
    for k in 0..n {
        let t_s = k as f64 * period as f64 * 1e-9;
        if k == 100 {
            c.command_target(far_t, rate_m_s).unwrap();
        }
        if k == 40_000 {
            c.command_target(near_t, rate_m_s).unwrap();
        }
        let current_a = cycle.plant().coil().current_a();
        let rho = cycle.plant().state()[2];
        let done = cycle
            .step(k, |st| Ok::<_, ()>(c.step(Some(st), k * period)))
            .unwrap();
        assert!(done.refused.is_none(), "cycle {k}: {:?}", done.refused);
        let cmd = done.cmd;
        let err = (rho - c.reference().rho_ref_m).abs();
        f.max_track_err_m = f.max_track_err_m.max(err);
        f.max_mu_am2 = f.max_mu_am2.max(cmd.mu_fp_am2);
        f.max_current_a = f.max_current_a.max(current_a.abs());
        f.min_s_m = f.min_s_m.min(rho - p.contact_rho_m());
        if f.t_arrive_far_s == 0.0
            && k > 100
            && (rho - far_t).abs() < 1e-4
            && !c.reference().moving()
        {
            f.t_arrive_far_s = t_s - 10.0;
        }
        if f.t_back_near_s == 0.0
            && k > 40_000
            && (rho - near_t).abs() < 1e-4
            && !c.reference().moving()
        {
            f.t_back_near_s = t_s - 4000.0;
        }
        if std::env::var("MDEBUG").is_ok() && k % 1000 == 0 {
            eprintln!(
                "t {t_s:.0} rho {rho:.6} ref {:.6} mu {:.4} mode {:?}",
                c.reference().rho_ref_m,
                cmd.mu_fp_am2,
                cmd.mode()
            );
        }
        if done.advanced.is_err() {
            f.diverged = true;
            break;
        }
        f.final_err_m = (cycle.plant().state()[2] - near_t).abs();
    }
    f
}

#[test]
fn near_far_near_with_scheduled_gains_tracks_within_its_bound() {
    let f = fly(true, fsw_core::manoeuvre::DEFAULT_RATE_M_S);
    eprintln!("scheduled: {f:?}");
    // Bound: 1 mm of tracking error, 1.25 % of the 80 mm excursion. Without the ramp's
    // speed in x_bar and the damping term in the feedforward the lag was 3-8 mm (the large
    // u1 gain brakes the motion, and C rho_dot cancels most of the tide); with them the
    // residue is the transient at the reference's starts and stops.
    assert!(!f.diverged);
    assert!(
        f.max_track_err_m < 1e-3,
        "tracking error {} m",
        f.max_track_err_m
    );
    assert!(f.max_mu_am2 <= 10.0);
    assert!(f.max_current_a <= CoilConfig::default().current_max_a);
    assert!(f.t_arrive_far_s > 0.0 && f.t_back_near_s > 0.0, "{f:?}");
    assert!(f.final_err_m < 1e-4, "{f:?}");
    // Never closer than 1 mm below the field-cooled separation (contact is s = 0).
    assert!(f.min_s_m > FormationParams::default().d0_m - 1e-3, "{f:?}");
}

#[test]
fn the_same_manoeuvre_with_far_gains_held_fixed() {
    let rate = fsw_core::manoeuvre::DEFAULT_RATE_M_S;
    let s = fly(true, rate);
    let f = fly(false, rate);
    let f14 = fly_with(false, rate, fsw_core::lqr::LqrWeights::PAPER_FAR);
    eprintln!("scheduled:                 {s:?}");
    eprintln!("far gain (near weights):   {f:?}");
    eprintln!("Eq. 14 far gain held:      {f14:?}");
    // The comparison is the result (see the issue note); what must hold: none diverges,
    // and holding a gain never improves on scheduling by more than 1 %.
    for x in [&f, &f14] {
        assert!(!x.diverged);
        assert!(x.max_track_err_m >= 0.99 * s.max_track_err_m, "{x:?}");
    }
}

/// The shipped manoeuvre scenario through the real processes: the fsw executes the
/// `[[events]]` timeline at fixed cycles, the plant flies the R-L coil.
#[test]
fn manoeuvre_scenario_in_lockstep_sil() {
    use fluxpin_tests::{out_dir, repo_root, sil_run, Telemetry};
    let out = out_dir("manoeuvre-sil");
    sil_run(
        &repo_root().join("deploy/scenarios/manoeuvre-near-far-near.toml"),
        &out,
    );
    let t = Telemetry::read(&out);
    let reference = std::fs::read_to_string(out.join("reference.csv")).unwrap();
    let rho_ref: Vec<f64> = reference
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(1).unwrap().parse().unwrap())
        .collect();
    assert_eq!(rho_ref.len(), t.rows);
    let p = FormationParams::default();
    let rho = t.col("rho_m");
    let err = rho
        .iter()
        .zip(&rho_ref)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    let max_mu = t.col("mu_applied_am2").iter().cloned().fold(0.0, f64::max);
    let min_s = rho.iter().cloned().fold(f64::INFINITY, f64::min) - p.contact_rho_m();
    let max_i = t
        .col("coil_current_a")
        .iter()
        .map(|v| v.abs())
        .fold(0.0, f64::max);
    eprintln!("SIL manoeuvre: max |rho - rho_ref| {err:e} m, max mu {max_mu} A m^2, min s {min_s} m, max |I| {max_i} A");
    assert!(err < 1e-3, "tracking error {err} m");
    assert!(max_mu <= 10.0 && max_i <= CoilConfig::default().current_max_a);
    assert!(min_s > p.d0_m - 1e-3);
    // It went out and came back.
    let far_reached = rho.iter().any(|r| (r - 0.7).abs() < 2e-4);
    assert!(far_reached);
    assert!((rho[rho.len() - 1] - 0.6201).abs() < 1e-4);
}
