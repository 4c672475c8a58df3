//! Closed loop on the estimate: the fsw core's Controller behind fsw_core::nav's
//! NavStage, against plant-sim's truth (its own model and DOP853 integrator) with the
//! relative sensor suite and the held random acceleration, in process (the lockstep SIL
//! flies the same cycle, see inprocess.rs).

use fsw_core::control::{Controller, ControllerConfig};
use fsw_core::design::TargetRoot;
use fsw_core::nav::{NavConfig, NavStage};
use interfaces::scenario::{CoilConfig, CoilModel, PlantConfig, SensorConfig, SensorMode};
use interfaces::{FormationParams, FswMode, PlantState};
use plant_sim::cycle::PlantCycle;
use plant_sim::plant::Plant;

const ANGLE_SD_RAD: f64 = 1e-5;
const RHO_SD_M: f64 = 1e-5;
const ACCEL_SD_M_S2: f64 = 1e-7;

#[derive(Debug, Default)]
struct Flight {
    max_err_m: f64,
    rms_err_m: f64,
    final_rho_m: f64,
    mean_nis: f64,
    rejected: u64,
    regulate_cycles: u64,
    cycles: u64,
    diverged: bool,
}

/// Flies `n` cycles from `x0`; `events(k, ctl)` may command targets. Tracking errors
/// count from cycle `settle` on, the NIS from cycle 600 (the filter's own start is over
/// long before the loop's).
fn fly(
    mut ctl: Controller,
    coil: CoilModel,
    x0: [f64; 6],
    n: u64,
    settle: u64,
    mut events: impl FnMut(u64, &mut Controller),
) -> Flight {
    let cfg = *ctl.config();
    let p = cfg.params;
    let sensor = SensorConfig {
        mode: SensorMode::Relative,
        angle_noise_rad: ANGLE_SD_RAD,
        rho_noise_m: RHO_SD_M,
        ..SensorConfig::default()
    };
    let coil = CoilConfig {
        model: coil,
        ..CoilConfig::default()
    };
    let plant = Plant::new(p, &coil, &sensor, &PlantConfig::default(), 3, x0)
        .unwrap()
        .with_disturbance(ACCEL_SD_M_S2, cfg.period_ns, 3)
        .unwrap();
    let mut cycle = PlantCycle::lockstep(plant, cfg.period_ns, p.hash());
    let period_s = cfg.period_ns as f64 * 1e-9;
    let mut nav = NavStage::new(&NavConfig::new(
        p,
        period_s,
        ANGLE_SD_RAD,
        RHO_SD_M,
        ACCEL_SD_M_S2,
    ))
    .unwrap();
    let mut f = Flight::default();
    let (mut nis_sum, mut n_nis, mut se) = (0.0, 0u64, 0.0);
    for k in 0..n {
        events(k, &mut ctl);
        let rho = cycle.plant().state()[2];
        let done = cycle
            .step(k, |st| {
                assert!(
                    st.state_array()[3..].iter().all(|v| v.is_nan())
                        && st.flags & PlantState::FLAG_SPEEDS_ABSENT != 0,
                    "no speed reaches the fsw"
                );
                Ok::<_, ()>(nav.step(&mut ctl, Some(st), k * cfg.period_ns))
            })
            .unwrap();
        assert!(done.refused.is_none(), "cycle {k}: {:?}", done.refused);
        let cmd = done.cmd;
        if cmd.mode() == Ok(FswMode::Regulate) {
            f.regulate_cycles += 1;
        }
        if k > settle {
            let err = (rho - ctl.reference().rho_ref_m).abs();
            f.max_err_m = f.max_err_m.max(err);
            se += err * err;
        }
        if k > 600 {
            if let Some(v) = nav.record().nis {
                nis_sum += v;
                n_nis += 1;
            }
        }
        if done.advanced.is_err() {
            f.diverged = true;
            break;
        }
        f.cycles = k + 1;
    }
    f.final_rho_m = cycle.plant().state()[2];
    f.rms_err_m = (se / (f.cycles.saturating_sub(settle + 1)).max(1) as f64).sqrt();
    f.mean_nis = nis_sum / n_nis.max(1) as f64;
    f.rejected = nav.filter().rejected();
    f
}

#[test]
fn the_far_equilibrium_is_held_on_bearing_range_and_acceleration_noise() {
    let p = FormationParams::default();
    let cfg = ControllerConfig::paper(p, TargetRoot::Far);
    let ctl = Controller::new(&cfg).unwrap();
    // The canonical start: 5 mm off the unstable far root, speeds unknown to the fsw.
    let mut x0 = ctl.x_bar();
    x0[2] += 0.005;
    // The paper's far gain brings a 5 mm start in within about 180 s (1800 cycles).
    let f = fly(ctl, CoilModel::Ideal, x0, 6_000, 2_000, |_, _| {});
    eprintln!("far, relative sensors: {f:?}");
    assert!(!f.diverged, "{f:?}");
    assert_eq!(f.cycles, 6_000);
    assert!(f.regulate_cycles >= 5_990, "{f:?}");
    // Held: after the 200 s transient, within 0.1 mm of the root at every cycle (the
    // estimate's own error is near 1 um; what remains is the disturbance the loop rejects).
    assert!(f.max_err_m < 1e-4, "{f:?}");
    assert!((f.final_rho_m - 0.7).abs() < 2e-4, "{f:?}");
    // The filter stays consistent on plant-sim's truth: mean NIS near 3 (95 % interval
    // of 5400 updates is 3 +- 0.065; a little wider for the EKF on another model).
    assert!((f.mean_nis - 3.0).abs() < 0.1, "{f:?}");
}

#[test]
fn the_manoeuvre_is_flown_in_relative_mode_within_1_mm() {
    let p = FormationParams::default();
    let mut cfg = ControllerConfig::paper(p, TargetRoot::Near);
    cfg.weights = Some(fsw_core::lqr::LqrWeights::PAPER_NEAR);
    let ctl = Controller::new(&cfg).unwrap();
    let x0 = ctl.x_bar();
    // near -> far -> near as deploy/scenarios/manoeuvre-near-far-near.toml, R-L coil.
    let f = fly(ctl, CoilModel::Rl, x0, 80_000, 600, |k, c| {
        if k == 100 {
            c.command_target(0.7000, 3e-5).unwrap();
        }
        if k == 40_000 {
            c.command_target(0.6201, 3e-5).unwrap();
        }
    });
    eprintln!("manoeuvre, relative sensors: {f:?}");
    assert!(!f.diverged, "{f:?}");
    assert!(f.max_err_m < 1e-3, "tracking {f:?}");
    assert!((f.final_rho_m - 0.6201).abs() < 1e-4, "{f:?}");
    assert!((f.mean_nis - 3.0).abs() < 0.1, "{f:?}");
}

#[test]
fn a_100_sigma_range_outlier_is_rejected_counted_and_the_loop_does_not_jump() {
    // Through the stage the runner flies: the outlier is gated, counted in the record
    // (the `rejected` column of estimate.csv), the cycle has no NIS, the estimate moves by
    // its prediction only and the command stays in Regulate.
    let p = FormationParams::default();
    let cfg = ControllerConfig::paper(p, TargetRoot::Far);
    let mut ctl = Controller::new(&cfg).unwrap();
    let mut x0 = ctl.x_bar();
    x0[2] += 0.005;
    let sensor = SensorConfig {
        mode: SensorMode::Relative,
        angle_noise_rad: ANGLE_SD_RAD,
        rho_noise_m: RHO_SD_M,
        ..SensorConfig::default()
    };
    let plant = Plant::new(
        p,
        &CoilConfig::default(),
        &sensor,
        &PlantConfig::default(),
        4,
        x0,
    )
    .unwrap()
    .with_disturbance(ACCEL_SD_M_S2, cfg.period_ns, 4)
    .unwrap();
    let mut cycle = PlantCycle::lockstep(plant, cfg.period_ns, p.hash());
    let nav_cfg = NavConfig::new(
        p,
        cfg.period_ns as f64 * 1e-9,
        ANGLE_SD_RAD,
        RHO_SD_M,
        ACCEL_SD_M_S2,
    );
    let mut nav = NavStage::new(&nav_cfg).unwrap();
    let k_out = 3_000;
    let mut before = (0.0, 0);
    for k in 0..k_out + 200 {
        // The truth at t_k, which state k measures.
        let truth_rho = cycle.plant().state()[2];
        let done = cycle
            .step(k, |s| {
                let mut st = *s;
                if k == k_out {
                    st.rho_m += 100.0 * RHO_SD_M;
                }
                Ok::<_, ()>(nav.step(&mut ctl, Some(&st), k * cfg.period_ns))
            })
            .unwrap();
        let cmd = done.cmd;
        let r = *nav.record();
        if k == k_out - 1 {
            before = (r.x[2], r.rejected);
        }
        if k == k_out {
            assert_eq!(r.rejected, before.1 + 1, "counted");
            assert!(r.nis.is_none(), "no update on a rejected sample: {r:?}");
            let jump = r.x[2] - before.0;
            eprintln!(
                "outlier: estimate moved {jump:e} m (sd {:e} m), truth offset {:e} m",
                r.rho_sd_m,
                r.x[2] - truth_rho
            );
            assert!(
                jump.abs() < 3.0 * r.rho_sd_m,
                "jump {jump} sd {}",
                r.rho_sd_m
            );
            assert!((r.x[2] - truth_rho).abs() < 4.0 * r.rho_sd_m);
        }
        if k > 100 {
            assert_eq!(cmd.mode(), Ok(FswMode::Regulate), "cycle {k}");
        }
        assert!(done.refused.is_none(), "cycle {k}: {:?}", done.refused);
        done.advanced.unwrap();
    }
    assert_eq!(nav.filter().rejected(), before.1 + 1);
    assert!((cycle.plant().state()[2] - 0.7).abs() < 5e-4);
}
