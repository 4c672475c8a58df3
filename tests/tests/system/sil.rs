//! Closed-loop SIL tests: the real `plant-sim` and `fsw` processes over iceoryx2,
//! started by the real `sil` launcher, each run on its own instance id.

use fluxpin_tests::{out_dir, paper_scenario, sil_run, write_scenario, Telemetry};

fn rho0(t: &Telemetry, dir: &std::path::Path) -> f64 {
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let _ = t;
    s["rho0_m"].as_f64().expect("summary.json has rho0_m")
}

fn max_abs_dev(t: &Telemetry, rho0: f64, from_s: f64, to_s: f64) -> f64 {
    t.col("t_s")
        .iter()
        .zip(t.col("rho_m"))
        .filter(|(ts, _)| **ts >= from_s && **ts <= to_s)
        .map(|(_, r)| (r - rho0).abs())
        .fold(0.0, f64::max)
}

fn run(name: &str, text: &str) -> (Telemetry, f64, std::path::PathBuf) {
    let dir = out_dir(name);
    let sc = write_scenario(&dir, name, text);
    let out = dir.join("out");
    sil_run(&sc, &out);
    let t = Telemetry::read(&out);
    let r0 = rho0(&t, &out);
    (t, r0, out)
}

#[test]
fn far_equilibrium_uncontrolled_leaves_and_controlled_holds() {
    let (t, r0, _) = run("far-unc", &paper_scenario("far", false, 0.005, 1000.0));
    assert!((r0 - 0.7000).abs() < 5e-5);
    let dev = max_abs_dev(&t, r0, 0.0, 1000.0);
    assert!(dev > 0.05, "uncontrolled far run only left rho0 by {dev} m");
    assert!(t.mode.iter().all(|m| m == "standby"));

    let (t, r0, out) = run("far-ctl", &paper_scenario("far", true, 0.005, 1500.0));
    assert_eq!(t.rows, 15_000);
    let dev = max_abs_dev(&t, r0, 500.0, 1500.0);
    assert!(dev < 1e-4, "controlled far run strays {dev} m after 500 s");
    assert!(t.mode.iter().skip(1).all(|m| m == "regulate"));
    for f in [
        "separation.svg",
        "dipole.svg",
        "summary.json",
        "timing.csv",
        "telemetry.csv",
    ] {
        assert!(out.join(f).exists(), "{f} missing");
    }
}

#[test]
fn near_equilibrium_is_stable_both_ways_and_control_damps_faster() {
    let (tu, r0, _) = run("near-unc", &paper_scenario("near", false, 0.005, 600.0));
    let (tc, _, _) = run("near-ctl", &paper_scenario("near", true, 0.005, 600.0));
    assert!((r0 - 0.6201).abs() < 5e-5);
    // Both stay bounded near rho0 and decay.
    for t in [&tu, &tc] {
        assert!(max_abs_dev(t, r0, 0.0, 600.0) < 0.0051);
        assert!(max_abs_dev(t, r0, 500.0, 600.0) < 5e-4);
    }
    // The radial mode decays at 0.01443 1/s with control against 0.01000 without
    // (Table 2): after 150 s the envelopes differ by exp(-0.00443 * 150) = 0.51.
    let u = max_abs_dev(&tu, r0, 150.0, 200.0);
    let c = max_abs_dev(&tc, r0, 150.0, 200.0);
    assert!(c < 0.75 * u, "controlled envelope {c} vs uncontrolled {u}");
}

#[test]
fn two_lockstep_runs_write_byte_identical_telemetry() {
    let text = paper_scenario("far", true, 0.004, 200.0);
    let (_, _, a) = run("repro-a", &text);
    let (_, _, b) = run("repro-b", &text);
    let ta = std::fs::read(a.join("telemetry.csv")).unwrap();
    let tb = std::fs::read(b.join("telemetry.csv")).unwrap();
    assert!(!ta.is_empty());
    assert!(
        ta == tb,
        "telemetry differs between two runs of one scenario"
    );
}

#[test]
fn sil_run_names_its_instance_when_up_and_writes_logs_without_colour() {
    let dir = out_dir("up-line");
    let sc = write_scenario(&dir, "up", &paper_scenario("far", true, 0.005, 20.0));
    let out = dir.join("out");
    let o = sil_run(&sc, &out);
    let stderr = String::from_utf8_lossy(&o.stderr);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let inst = summary["instance"]
        .as_str()
        .expect("summary.json names the instance");
    let want = format!("is up on instance {inst}; command it with: sil cmd {inst} ping");
    assert!(
        stderr.lines().filter(|l| l.contains(&want)).count() == 1,
        "stderr does not say once `{want}`:\n{stderr}"
    );
    for log in ["fsw.log", "plant-sim.log"] {
        let text = std::fs::read_to_string(out.join(log)).unwrap();
        assert!(text.contains("INFO"), "{log} has no log lines:\n{text}");
        assert!(
            !text.contains('\u{1b}'),
            "{log} carries terminal escape codes:\n{text}"
        );
    }
    let first = std::fs::read_to_string(out.join("fsw.log")).unwrap();
    assert!(
        first
            .lines()
            .any(|l| l.contains(&format!("fsw on instance {inst}:"))),
        "fsw.log does not name instance {inst}"
    );
}
