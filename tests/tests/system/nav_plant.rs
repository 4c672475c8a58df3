//! The relative sensor suite and the truth's held acceleration in plant-sim,
//! and the scenario keys that select them.

use interfaces::scenario::{CoilConfig, PlantConfig, Scenario, SensorConfig, SensorMode};
use interfaces::FormationParams;
use plant_sim::disturbance::Disturbance;
use plant_sim::plant::Plant;
use plant_sim::Truth;

const PERIOD_NS: u64 = 100_000_000;

fn plant(sensor: &SensorConfig, accel: f64, x0: [f64; 6]) -> Plant {
    Plant::new(
        FormationParams::default(),
        &CoilConfig::default(),
        sensor,
        &PlantConfig::default(),
        5,
        x0,
    )
    .unwrap()
    .with_disturbance(accel, PERIOD_NS, 5)
    .unwrap()
}

fn far_state() -> [f64; 6] {
    let t = Truth::new(FormationParams::default()).unwrap();
    t.equilibrium_state(0.7)
}

#[test]
fn a_zero_disturbance_changes_nothing_bit_for_bit() {
    let x0 = far_state();
    let mut a = Plant::new(
        FormationParams::default(),
        &CoilConfig::default(),
        &SensorConfig::default(),
        &PlantConfig::default(),
        5,
        x0,
    )
    .unwrap();
    let mut b = plant(&SensorConfig::default(), 0.0, x0);
    for k in 1..=200 {
        a.command(0.2212).unwrap();
        b.command(0.2212).unwrap();
        a.advance_to(k * PERIOD_NS).unwrap();
        b.advance_to(k * PERIOD_NS).unwrap();
        assert_eq!(a.state(), b.state());
    }
}

#[test]
fn the_acceleration_is_held_over_each_control_period_and_enters_u_dot() {
    // Against the undisturbed truth from the same state, one period later the speeds differ
    // by a T (to first order in T: the coupling terms act over 0.1 s on a 1e-7 m/s change).
    let sigma = 1e-5;
    let x0 = far_state();
    let d = Disturbance::new(sigma, PERIOD_NS, plant_sim::rng::derive_seed(5, 0xACCE1)).unwrap();
    let mut noisy = plant(&SensorConfig::default(), sigma, x0);
    for k in 0..5u64 {
        noisy.command(0.2212).unwrap();
        // The undisturbed truth over one period from the same state (autonomous: t0 = 0).
        let mut q = plant(&SensorConfig::default(), 0.0, *noisy.state());
        q.command(0.2212).unwrap();
        q.advance_to(PERIOD_NS).unwrap();
        noisy.advance_to((k + 1) * PERIOD_NS).unwrap();
        let a = d.accel_m_s2(k);
        for (i, a_i) in a.iter().enumerate() {
            let du = noisy.state()[3 + i] - q.state()[3 + i];
            let want = a_i * 0.1;
            assert!(
                (du - want).abs() < 0.02 * want.abs() + 1e-12,
                "period {k} axis {i}: du {du:e} vs a T {want:e}"
            );
        }
    }
}

#[test]
fn the_draws_do_not_depend_on_how_the_plant_slices_time() {
    // Lockstep advances one control period at a time; real time one 10 ms sensor tick at a
    // time. The held acceleration follows the control-period grid either way.
    let x0 = far_state();
    let mut coarse = plant(&SensorConfig::default(), 2e-6, x0);
    let mut fine = plant(&SensorConfig::default(), 2e-6, x0);
    for k in 1..=50u64 {
        coarse.command(0.2212).unwrap();
        coarse.advance_to(k * PERIOD_NS).unwrap();
    }
    fine.command(0.2212).unwrap();
    for j in 1..=500u64 {
        fine.advance_to(j * PERIOD_NS / 10).unwrap();
    }
    for i in 0..6 {
        let (a, b) = (coarse.state()[i], fine.state()[i]);
        assert!(
            (a - b).abs() <= 1e-12 * (1.0 + a.abs()),
            "state {i}: {a} vs {b}"
        );
    }
    // And the draw itself is a function of the period index only.
    let d = Disturbance::new(2e-6, PERIOD_NS, 9).unwrap();
    assert_eq!(
        d.accel_m_s2(7),
        Disturbance::new(2e-6, PERIOD_NS, 9).unwrap().accel_m_s2(7)
    );
}

#[test]
fn relative_mode_sends_bearing_and_range_only() {
    let x0 = far_state();
    let cfg = SensorConfig {
        mode: SensorMode::Relative,
        angle_noise_rad: 1e-5,
        rho_noise_m: 1e-5,
        ..SensorConfig::default()
    };
    let mut p = plant(&cfg, 0.0, x0);
    let m = p.measure();
    assert!(m.state[3..].iter().all(|v| v.is_nan()), "{:?}", m.state);
    assert!((m.state[2] - x0[2]).abs() < 1e-4);
    // State mode (the default) is untouched: exact without noise.
    let mut q = plant(&SensorConfig::default(), 0.0, x0);
    assert_eq!(q.measure().state, x0);
}

fn refused(text: &str) -> String {
    Scenario::from_toml_str(text, "t.toml")
        .unwrap_err()
        .to_string()
}

#[test]
fn bad_nav_input_is_refused_by_key_value_and_range() {
    let cases = [
        ("[truth]\naccel_noise_m_s2 = -1e-6\n", "truth.accel_noise_m_s2"),
        ("[truth]\naccel_noise_m_s2 = 1.0\n", "truth.accel_noise_m_s2"),
        ("[truth]\naccel_noise_m_s2 = nan\n", "truth.accel_noise_m_s2"),
        ("[sensor]\nmode = \"relative\"\nrho_noise_m = 1e-5\nangle_noise_rad = 1e-5\n", "nav.filter"),
        ("[sensor]\nmode = \"sonar\"\n", "mode"),
        ("[nav]\nfilter = \"particle\"\n", "filter"),
        // kalman with the default sensor noise (0): the filter needs a noise > 0.
        ("[nav]\nfilter = \"kalman\"\n", "nav.angle_noise_rad"),
        (
            "[sensor]\nrho_noise_m = 1e-5\nangle_noise_rad = 1e-5\n[nav]\nfilter = \"kalman\"\n",
            "nav.accel_noise_m_s2",
        ),
        (
            "[sensor]\nrho_noise_m = 1e-5\nangle_noise_rad = 1e-5\n[truth]\naccel_noise_m_s2 = 1e-6\n[nav]\nfilter = \"kalman\"\nrho_noise_m = -1.0\n",
            "nav.rho_noise_m",
        ),
        ("[nav]\nangle_noise_rad = inf\n", "nav.angle_noise_rad"),
        ("[nav]\naccel_noise_m_s2 = 5.0\n", "nav.accel_noise_m_s2"),
        ("[nav]\ngate_nis = 1.0\n", "nav.gate_nis"),
        (
            "[sensor]\nmode = \"relative\"\nvelocity_noise_m_s = 1e-6\n[nav]\nfilter = \"kalman\"\n",
            "sensor.velocity_noise_m_s",
        ),
    ];
    for (text, key) in cases {
        let e = refused(text);
        assert!(e.contains(key), "{text:?}: {e}");
        assert!(!e.contains('\n'), "one line: {e}");
    }
    // The good ones.
    let ok = "[sensor]\nmode = \"relative\"\nrho_noise_m = 1e-5\nangle_noise_rad = 1e-5\n[truth]\naccel_noise_m_s2 = 1e-6\n[nav]\nfilter = \"kalman\"\n";
    let s = Scenario::from_toml_str(ok, "t.toml").unwrap();
    assert_eq!(s.nav.noise(&s.sensor, &s.truth), (1e-5, 1e-5, 1e-6));
    // kalman on the full state is allowed: the filter uses only theta1, theta2, rho.
    let st = "[sensor]\nrho_noise_m = 1e-5\nangle_noise_rad = 1e-5\n[nav]\nfilter = \"kalman\"\naccel_noise_m_s2 = 1e-7\n";
    let s = Scenario::from_toml_str(st, "t.toml").unwrap();
    assert_eq!(s.nav.noise(&s.sensor, &s.truth).2, 1e-7);
    assert_eq!(Scenario::default().sensor.mode, SensorMode::State);
}

#[test]
fn fsw_plant_sim_and_sil_refuse_bad_nav_input_alike() {
    use fluxpin_tests::procs::{panicked, run_to_end};
    use std::ffi::OsStr;
    let dir = fluxpin_tests::out_dir("nav-bad-input");
    let cases = [
        (
            "[sensor]\nmode = \"relative\"\nrho_noise_m = 1e-5\nangle_noise_rad = 1e-5\n",
            "sensor.mode = \"relative\" is refused",
        ),
        ("[sensor]\nmode = \"sonar\"\n", "mode"),
        ("[nav]\nfilter = \"particle\"\n", "filter"),
        (
            "[nav]\nfilter = \"kalman\"\n",
            "nav.angle_noise_rad (absent: sensor.angle_noise_rad) = 0 is out of range",
        ),
        (
            "[sensor]\nmode = \"relative\"\nvelocity_noise_m_s = 1e-6\n[nav]\nfilter = \"kalman\"\n",
            "sensor.velocity_noise_m_s",
        ),
        ("[truth]\naccel_noise_m_s2 = -1e-6\n", "truth.accel_noise_m_s2 = -0.000001 is out of range"),
        ("[nav]\nrho_noise_m = nan\n", "nav.rho_noise_m = NaN is not a finite number"),
    ];
    for (i, (text, want)) in cases.iter().enumerate() {
        let sc = dir.join(format!("bad-{i}.toml"));
        std::fs::write(&sc, text).unwrap();
        let out = dir.join(format!("out-{i}"));
        let inst = format!("navbad-{}-{i}", std::process::id());
        let child: Vec<&OsStr> = vec![
            "--scenario".as_ref(),
            sc.as_os_str(),
            "--instance".as_ref(),
            inst.as_ref(),
            "--out".as_ref(),
            out.as_os_str(),
        ];
        let mut lines = Vec::new();
        for (bin, args) in [
            ("fsw", child.clone()),
            ("plant-sim", child.clone()),
            (
                "sil",
                vec![
                    "run".as_ref(),
                    sc.as_os_str(),
                    "--out".as_ref(),
                    out.as_os_str(),
                ],
            ),
        ] {
            let (st, _, err) = run_to_end(bin, &args);
            assert_eq!(st.code(), Some(2), "{bin} on {text:?}: {err}");
            assert!(!panicked(&err), "{bin}: {err}");
            let line = err.trim();
            assert_eq!(line.lines().count(), 1, "{bin}: {err}");
            assert!(line.contains(want), "{bin} on {text:?}: {line}");
            lines.push(
                line.strip_prefix(&format!("{bin}: "))
                    .unwrap_or(line)
                    .to_string(),
            );
        }
        assert!(
            lines.iter().all(|l| l == &lines[0]),
            "the same line: {lines:?}"
        );
        assert!(!out.join("telemetry.csv").exists());
    }
}
