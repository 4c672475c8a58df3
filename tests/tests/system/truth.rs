//! The frozen-image truth through the real processes: `sil run` with `plant-sim` and
//! `fsw`, each pair on its own iceoryx2 instance (the launcher's instance id).
//!
//! - With the attitude locked, the frozen dipole commanded and no perturbation, the
//!   richer truth is the paper's model in other coordinates: the far-controlled run's
//!   rho must agree with the paper model's run to 1e-8 m over 3000 s, through the
//!   sensors' derivation, the fsw's Eq. 10 and the telemetry;
//! - its telemetry carries the frozen-image columns and its summary the truth's keys;
//! - bad input for the new keys is refused at start by `fsw`, `plant-sim` and `sil`
//!   alike, with one line naming the key, and nothing runs.

use super::range_table::refused_alike;
use fluxpin_tests::{out_dir, repo_root, sil_run, write_scenario, Telemetry};
use interfaces::files::telemetry::FROZEN_IMAGE_COLUMNS;
use interfaces::scenario::Scenario;

/// far-controlled.toml with a `[truth]` section added (the file has none).
fn far_controlled_with(truth: &str) -> String {
    let base = std::fs::read_to_string(repo_root().join("deploy/scenarios/far-controlled.toml"))
        .expect("far-controlled.toml");
    assert!(
        !base.contains("[truth]"),
        "the canonical file gained a [truth] section"
    );
    format!("{base}\n[truth]\n{truth}\n")
}

#[test]
fn locked_commanded_frozen_image_flies_the_papers_far_controlled_run_to_1e_8_m() {
    let dir = out_dir("truth-reduction");
    let paper = write_scenario(&dir, "paper", &far_controlled_with("model = \"paper\""));
    let frozen = write_scenario(
        &dir,
        "frozen",
        &far_controlled_with(
            "model = \"frozen-image\"\nattitude = \"locked\"\nfrozen_dipole = \"commanded\"",
        ),
    );
    let (out_p, out_f) = (dir.join("out-paper"), dir.join("out-frozen"));
    sil_run(&paper, &out_p);
    sil_run(&frozen, &out_f);
    let (tp, tf) = (Telemetry::read(&out_p), Telemetry::read(&out_f));
    assert_eq!(tp.rows, 30_000, "3000 s at 10 Hz");
    assert_eq!(tp.rows, tf.rows);
    let mut worst = [0.0f64; 6];
    for (k, c) in [
        "theta1_rad",
        "theta2_rad",
        "rho_m",
        "u1_m_s",
        "u2_m_s",
        "u3_m_s",
    ]
    .into_iter()
    .enumerate()
    {
        for (a, b) in tp.col(c).iter().zip(tf.col(c)) {
            assert!(b.is_finite(), "{c}: {b}");
            worst[k] = worst[k].max((a - b).abs());
        }
    }
    let dmu = tp
        .col("mu_cmd_am2")
        .iter()
        .zip(tf.col("mu_cmd_am2"))
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    println!(
        "MEASURED frozen-image locked/commanded vs paper, far-controlled 3000 s through sil: \
         max |d rho| = {:.3e} m, |d theta1| = {:.3e} rad, |d theta2| = {:.3e} rad, \
         |d u1| = {:.3e} m/s, |d mu_cmd| = {dmu:.3e} A m^2",
        worst[2], worst[0], worst[1], worst[3]
    );
    assert!(worst[2] < 1e-8, "rho differs by {:e} m", worst[2]);
    // The paper's file has exactly the paper's columns; the frozen-image one adds its own.
    let header = |d: &std::path::Path| {
        std::fs::read_to_string(d.join("telemetry.csv"))
            .unwrap()
            .lines()
            .next()
            .unwrap()
            .to_string()
    };
    assert_eq!(header(&out_p), interfaces::files::telemetry::HEADER);
    for c in FROZEN_IMAGE_COLUMNS {
        assert!(header(&out_f).contains(c.name), "no column {}", c.name);
    }
    // Locked: no attitude excursion; the gap is rho - delta1 - delta2 on the axis.
    assert!(tf.col("att1_x_rad").iter().all(|v| *v == 0.0));
    let gap_err = tf
        .col("gap_m")
        .iter()
        .zip(tf.col("rho_m"))
        .fold(0.0f64, |m, (g, r)| m.max((g - (r - 0.6)).abs()));
    assert!(gap_err < 1e-12, "gap vs rho - 0.6: {gap_err:e}");
    let summary = |d: &std::path::Path| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(d.join("summary.json")).unwrap()).unwrap()
    };
    let (sp, sf) = (summary(&out_p), summary(&out_f));
    assert_eq!(sp["truth_model"], "paper");
    assert!(sp["environment"].is_null());
    assert_eq!(sf["truth_model"], "frozen-image");
    assert_eq!(sf["truth"]["attitude"], "locked");
    assert_eq!(sf["environment"]["j2"], false);
    assert_eq!(sf["max_attitude_excursion_rad"]["craft1"], 0.0);
    assert!(out_f.join("attitude.svg").exists() && !out_p.join("attitude.svg").exists());
}

/// Free attitudes, the fixed frozen dipole, J2 and drag: the run completes, the fsw
/// holds the far root within 1 mm at the end, and the attitudes moved (the truth is not
/// the design model any more).
#[test]
fn free_fixed_frozen_image_with_j2_and_drag_runs_and_the_attitudes_move() {
    let dir = out_dir("truth-free");
    let text = far_controlled_with(
        "model = \"frozen-image\"\nattitude = \"free\"\nfrozen_dipole = \"fixed\"",
    )
    .replace("duration_s = 3000.0", "duration_s = 600.0")
        + "\n[environment]\nj2 = true\ndrag = true\ndensity_kg_m3 = 1e-12\n";
    let sc = write_scenario(&dir, "free", &text);
    let out = dir.join("out");
    sil_run(&sc, &out);
    let t = Telemetry::read(&out);
    assert_eq!(t.rows, 6000);
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let rho0 = s["rho0_m"].as_f64().unwrap();
    let last = *t.col("rho_m").last().unwrap();
    let att = s["max_attitude_excursion_rad"]["craft1"].as_f64().unwrap();
    println!(
        "MEASURED free/fixed + J2 + drag, 600 s: final |rho - rho0| = {:.3e} m, max attitude excursion craft1 {att:.3e} rad, craft2 {}",
        (last - rho0).abs(),
        s["max_attitude_excursion_rad"]["craft2"]
    );
    assert!((last - rho0).abs() < 1e-3, "rho {last} vs {rho0}");
    assert!(att > 0.0 && att < 0.5, "{att}");
    assert!(s["environment"]["drag"]["density_kg_m3"].as_f64() == Some(1e-12));
}

/// The rung Eq. 10 alone misses: a field-cooled dipole of 0.20 A m^2 (the dispersed
/// campaign's low end, mu_bar 0.2212) moves the truth's far root, and the proportional law
/// settles more than 1 mm off its target. With `[control] integral_time_s` the same fsw,
/// same gain, same seam, holds it to a fraction of that.
#[test]
fn the_integral_trim_holds_the_far_root_where_a_field_cooled_dipole_moves_it() {
    let dir = out_dir("truth-integral");
    let truth = "model = \"frozen-image\"\nattitude = \"free\"\nfrozen_dipole = \"fixed\"\nmu_fc_am2 = 0.20";
    let plain = far_controlled_with(truth);
    let trimmed = plain.replace(
        "mu_max_am2 = 10.0\n",
        "mu_max_am2 = 10.0\nintegral_time_s = 200.0\n",
    );
    assert_ne!(plain, trimmed);
    let worst_last_1000_s = |name: &str, text: &str| -> (f64, serde_json::Value) {
        let sc = write_scenario(&dir, name, text);
        let out = dir.join(format!("out-{name}"));
        sil_run(&sc, &out);
        let t = Telemetry::read(&out);
        assert_eq!(t.rows, 30_000);
        let rho0 = serde_json::from_str::<serde_json::Value>(
            &std::fs::read_to_string(out.join("summary.json")).unwrap(),
        )
        .unwrap()["rho0_m"]
            .as_f64()
            .unwrap();
        let hk: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("housekeeping.json")).unwrap())
                .unwrap();
        let rho = t.col("rho_m");
        let worst = rho[rho.len() - 10_000..]
            .iter()
            .map(|r| (r - rho0).abs())
            .fold(0.0, f64::max);
        (worst, hk)
    };
    let (alone, hk_alone) = worst_last_1000_s("alone", &plain);
    let (with, hk_with) = worst_last_1000_s("integral", &trimmed);
    let trim = hk_with["integral_trim_am2"].as_f64().unwrap();
    println!(
        "MEASURED free/fixed, mu_fc 0.20 A m^2, last 1000 s: max |rho - rho0| = {alone:.3e} m with Eq. 10 alone, {with:.3e} m with the integral trim (200 s; trim at the end {trim:+.6} A m^2)"
    );
    assert!(hk_alone["integral_trim_am2"].is_null(), "{hk_alone}");
    assert!(
        alone > 1e-3,
        "Eq. 10 alone was expected to miss the 1 mm band: {alone}"
    );
    assert!(with < 1e-4, "{with}");
    // The trim supplies the dipole the truth lacks: more attraction for a weaker image.
    assert!(trim > 0.0, "{trim}");
}

/// Bad input for the new keys: each refused by `fsw`, `plant-sim` and `sil` alike with
/// exit 2 and the library's one line, naming the key; nothing starts.
#[test]
fn bad_truth_and_environment_input_is_refused_alike_by_name() {
    let fi = "[truth]\nmodel = \"frozen-image\"\n";
    let cases: &[(&str, String)] = &[
        // A word no variant has: the parse error names the line, the key and every name.
        (
            "`model = \"kordyuk\"`: unknown variant",
            "[truth]\nmodel = \"kordyuk\"\n".into(),
        ),
        (
            "`attitude = \"sideways\"`: unknown variant",
            format!("{fi}attitude = \"sideways\"\n"),
        ),
        (
            "truth.inertia1_kg_m2",
            format!("{fi}inertia1_kg_m2 = [1.0, -1.0, 1.0]\n"),
        ),
        (
            "truth.inertia2_kg_m2",
            format!("{fi}inertia2_kg_m2 = [1.0, 1.0, 3.0]\n"),
        ),
        (
            "environment.eccentricity",
            format!("{fi}[environment]\neccentricity = 1.0\n"),
        ),
        (
            "environment.density_kg_m3",
            format!("{fi}[environment]\ndrag = true\n"),
        ),
        (
            "truth.mu_fc_am2",
            format!("{fi}frozen_dipole = \"fixed\"\nmu_fc_am2 = 0.0\n"),
        ),
        ("truth.mu_fc_am2", format!("{fi}mu_fc_am2 = 0.3\n")),
        ("environment.j2", "[environment]\nj2 = true\n".into()),
        ("truth.attitude", "[truth]\nattitude = \"locked\"\n".into()),
        (
            "initial.d_att1_rad",
            format!("{fi}attitude = \"locked\"\n[initial]\nd_att1_rad = [0.0, 0.01, 0.0]\n"),
        ),
        (
            "environment.j2",
            format!("{fi}[environment]\nj2 = true\ncentral_gravity = false\n"),
        ),
        (
            "truth.accel_noise_m_s2",
            format!("{fi}accel_noise_m_s2 = 1e-9\n"),
        ),
    ];
    let dir = out_dir("truth-bad");
    let mut n = 0;
    for (i, (key, text)) in cases.iter().enumerate() {
        let sc = write_scenario(&dir, &format!("bad-{i}"), text);
        let e = Scenario::from_file(&sc).expect_err("refused");
        let line = e.to_string();
        assert!(line.contains(key), "{key}: {line}");
        println!("refused: {line}");
        let out = dir.join(format!("out-{i}"));
        let inst = format!("tb-{}-{i}", std::process::id());
        n += refused_alike(&sc, &out, &inst, key, &line);
    }
    println!(
        "MEASURED {} bad truth/environment inputs: {n} refusals through fsw, plant-sim and sil",
        cases.len()
    );
}
