//! The IPC adds nothing but time: a lockstep SIL run (two processes over iceoryx2)
//! equals an in-process loop of the same fsw core and plant code. And the FSW's
//! design model agrees with the plant's independently written truth model.

use fluxpin_tests::{out_dir, paper_scenario, sil_run, write_scenario, Telemetry};
use fsw_core::control::Controller;
use interfaces::scenario::Scenario;
use plant_sim::cycle::PlantCycle;

/// The closed loop in one process: state k -> fsw step -> command over [t_k, t_k+1).
fn in_process(s: &Scenario) -> Vec<(f64, f64, f64)> {
    let cfg = fsw_linux::config::controller_config(s).unwrap();
    let mut c = Controller::new(&cfg).unwrap();
    // plant-sim's own cycle: the same state message, row and integration as the process.
    let mut cycle = PlantCycle::from_scenario(s).unwrap();
    let n = (s.run.duration_s * s.control.rate_hz).round() as u64;
    let mut rows = Vec::new();
    for k in 0..n {
        let t_ns = k * cfg.period_ns;
        let truth_rho = cycle.plant().state()[2];
        let done = cycle
            .step(k, |st| Ok::<_, ()>(c.step(Some(st), t_ns)))
            .unwrap();
        assert!(done.refused.is_none(), "cycle {k}: {:?}", done.refused);
        rows.push((t_ns as f64 * 1e-9, truth_rho, done.cmd.mu_fp_am2));
        done.advanced.unwrap();
    }
    rows
}

#[test]
fn lockstep_sil_equals_the_in_process_loop() {
    for (target, enabled) in [("far", true), ("near", true), ("far", false)] {
        let text = paper_scenario(target, enabled, 0.005, 400.0);
        let dir = out_dir(&format!("inproc-{target}-{enabled}"));
        let sc = write_scenario(&dir, "s", &text);
        let out = dir.join("out");
        sil_run(&sc, &out);
        let t = Telemetry::read(&out);
        let s = Scenario::from_file(&sc).unwrap();
        let rows = in_process(&s);
        assert_eq!(rows.len(), t.rows);
        let mut worst = 0.0_f64;
        for (i, (_, rho, mu)) in rows.iter().enumerate() {
            worst = worst.max((rho - t.col("rho_m")[i]).abs());
            assert_eq!(*mu, t.col("mu_cmd_am2")[i], "command {i} differs");
        }
        assert!(
            worst <= 1e-12,
            "{target}/{enabled}: SIL and in-process rho differ by {worst:e} m"
        );
    }
}

#[test]
fn design_model_agrees_with_the_plant_truth_model() {
    let p = interfaces::FormationParams::default();
    let truth = plant_sim::truth::Truth::new(p).unwrap();
    let mut worst = 0.0_f64;
    let mut seed = 12345u64;
    let mut rnd = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    for _ in 0..2000 {
        let x = [
            0.2 * rnd(),
            0.2 * rnd(),
            0.62 + 0.2 * (rnd() + 0.5),
            1e-3 * rnd(),
            7e-4 + 1e-3 * rnd(),
            1e-3 * rnd(),
        ];
        let mu = 0.5 * (rnd() + 0.5);
        let a = fsw_core::model::rhs(&p, &x, mu).unwrap();
        let b = truth.deriv(&x, mu).unwrap();
        for i in 0..6 {
            let scale = a[i].abs().max(b[i].abs()).max(1e-300);
            worst = worst.max((a[i] - b[i]).abs() / scale);
        }
    }
    assert!(
        worst < 1e-9,
        "design and truth models differ by {worst:e} (relative)"
    );
}
