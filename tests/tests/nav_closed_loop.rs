//! Closed loop on the estimate (issue 15): the fsw core's Controller behind fsw::nav's
//! NavStage, against plant-sim's truth (its own model and DOP853 integrator) with the
//! relative sensor suite and the held random acceleration, in process (the lockstep SIL
//! flies the same cycle, see inprocess.rs).

use fsw::control::{Controller, ControllerConfig};
use fsw::design::TargetRoot;
use fsw::nav::{NavConfig, NavStage};
use interfaces::scenario::{CoilConfig, CoilModel, PlantConfig, SensorConfig, SensorMode};
use interfaces::{FormationParams, FswMode, PlantState};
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

/// Flies `n` cycles from `x0`; `events(k, ctl)` may command targets.
fn fly(
    mut ctl: Controller,
    coil: CoilModel,
    x0: [f64; 6],
    n: u64,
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
    let mut plant = Plant::new(p, &coil, &sensor, &PlantConfig::default(), 3, x0)
        .unwrap()
        .with_disturbance(ACCEL_SD_M_S2, cfg.period_ns, 3)
        .unwrap();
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
        let m = plant.measure();
        assert!(m.state[3..].iter().all(|v| v.is_nan()), "no speed reaches the fsw");
        let mut st = PlantState {
            seq: k,
            t_ns: k * cfg.period_ns,
            param_hash: p.hash(),
            mu_measured_am2: m.dipole_am2,
            flags: PlantState::FLAG_SPEEDS_ABSENT,
            ..PlantState::default()
        };
        st.set_state_array(m.state);
        let cmd = nav.step(&mut ctl, Some(&st), k * cfg.period_ns);
        if cmd.mode() == Ok(FswMode::Regulate) {
            f.regulate_cycles += 1;
        }
        let rho = plant.state()[2];
        if k > 600 {
            let err = (rho - ctl.reference().rho_ref_m).abs();
            f.max_err_m = f.max_err_m.max(err);
            se += err * err;
            if let Some(v) = nav.record().nis {
                nis_sum += v;
                n_nis += 1;
            }
        }
        plant.command(cmd.mu_fp_am2).unwrap();
        if plant.advance_to((k + 1) * cfg.period_ns).is_err() {
            f.diverged = true;
            break;
        }
        f.cycles = k + 1;
    }
    f.final_rho_m = plant.state()[2];
    f.rms_err_m = (se / (f.cycles.saturating_sub(601)).max(1) as f64).sqrt();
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
    let f = fly(ctl, CoilModel::Ideal, x0, 6_000, |_, _| {});
    eprintln!("far, relative sensors: {f:?}");
    assert!(!f.diverged, "{f:?}");
    assert_eq!(f.cycles, 6_000);
    assert!(f.regulate_cycles >= 5_990, "{f:?}");
    // Held: after the 60 s transient, within 0.5 mm of the root at every cycle.
    assert!(f.max_err_m < 5e-4, "{f:?}");
    assert!((f.final_rho_m - 0.7).abs() < 2e-4, "{f:?}");
    // The filter stays consistent on plant-sim's truth: mean NIS near 3 (95 % interval
    // of 5400 updates is 3 +- 0.065; a little wider for the EKF on another model).
    assert!((f.mean_nis - 3.0).abs() < 0.1, "{f:?}");
}

#[test]
fn the_manoeuvre_is_flown_in_relative_mode_within_1_mm() {
    let p = FormationParams::default();
    let mut cfg = ControllerConfig::paper(p, TargetRoot::Near);
    cfg.weights = Some(fsw::lqr::LqrWeights::PAPER_NEAR);
    let ctl = Controller::new(&cfg).unwrap();
    let x0 = ctl.x_bar();
    // near -> far -> near as deploy/scenarios/manoeuvre-near-far-near.toml, R-L coil.
    let f = fly(ctl, CoilModel::Rl, x0, 80_000, |k, c| {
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
