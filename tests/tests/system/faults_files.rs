//! Bad files are refused at start with the file, the key, the
//! value and the allowed range; non-zero exit, no panic, no backtrace. Every
//! scenario key is mistyped, pushed out of range and misspelt; every gain-file
//! key is removed, mistyped and pushed out of range; truncated files; a gain
//! file designed for another parameter set. In process for every case, and
//! through `fsw`, `plant-sim` and `sil run` for every case too (they refuse
//! before touching iceoryx2, so each costs a few milliseconds).

use std::ffi::OsStr;
use std::path::{Path, PathBuf};

use fluxpin_tests::out_dir;
use fluxpin_tests::procs::{panicked, run_to_end};
use fsw_core::design::TargetRoot;
use interfaces::scenario::Scenario;
use interfaces::FormationParams;

/// Every scenario key: (section, key, a valid value, an out-of-range value or None when
/// the type admits no out-of-range value).
fn scenario_keys() -> Vec<(
    &'static str,
    &'static str,
    &'static str,
    Option<&'static str>,
)> {
    vec![
        ("formation", "m1_kg", "100.0", Some("-1.0")),
        ("formation", "m2_kg", "100.0", Some("1e30")),
        ("formation", "delta1_m", "0.3", Some("-0.3")),
        ("formation", "delta2_m", "0.3", Some("1e30")),
        ("formation", "d0_m", "0.02", Some("-1.0")),
        ("formation", "mu_bar_am2", "0.2212", Some("-1.0")),
        ("formation", "damping_n_s_m", "0.01", Some("-1.0")),
        ("formation", "altitude_m", "400000.0", Some("-1e9")),
        (
            "formation",
            "mu_central_m3_s2",
            "3.986004418e14",
            Some("-1.0"),
        ),
        ("formation", "r_central_m", "6378137.0", Some("-1.0")),
        ("formation", "s_max_m", "0.4", Some("-1.0")),
        ("control", "enabled", "true", None),
        ("control", "target", "\"far\"", Some("\"middle\"")),
        ("control", "rate_hz", "10.0", Some("1e9")),
        (
            "control",
            "q_diag",
            "[0.0, 0.0, 1000.0, 0.0, 0.0, 0.0]",
            Some("[0.0, 0.0, -1.0, 0.0, 0.0, 0.0]"),
        ),
        ("control", "r", "1.0", Some("0.0")),
        ("control", "mu_min_am2", "0.0", Some("-1.0")),
        ("control", "mu_max_am2", "10.0", Some("1e9")),
        ("control", "safehold_after_bad_cycles", "5", Some("0")),
        ("control", "gain_file", "\"g.toml\"", None),
        ("truth", "m1_kg", "100.0", Some("-1.0")),
        ("truth", "m2_kg", "100.0", Some("-1.0")),
        ("truth", "delta1_m", "0.3", Some("-1.0")),
        ("truth", "delta2_m", "0.3", Some("-1.0")),
        ("truth", "d0_m", "0.02", Some("-1.0")),
        ("truth", "damping_n_s_m", "0.01", Some("-1.0")),
        ("truth", "altitude_m", "400000.0", Some("-1e9")),
        ("initial", "d_theta1_rad", "0.0", Some("2.0")),
        ("initial", "d_theta2_rad", "0.0", Some("2.0")),
        ("initial", "d_rho_m", "0.0", Some("2.0")),
        ("initial", "d_u1_m_s", "0.0", Some("5.0")),
        ("initial", "d_u2_m_s", "0.0", Some("5.0")),
        ("initial", "d_u3_m_s", "0.0", Some("5.0")),
        ("coil", "model", "\"ideal\"", Some("\"superconducting\"")),
        ("coil", "turns", "200.0", Some("0.0")),
        ("coil", "area_m2", "0.05", Some("0.0")),
        ("coil", "inductance_h", "0.0165", Some("0.0")),
        ("coil", "resistance_ohm", "5.4", Some("0.0")),
        ("coil", "current_max_a", "2.0", Some("0.0")),
        ("coil", "voltage_max_v", "24.0", Some("0.0")),
        ("coil", "current_noise_a", "0.0", Some("-1.0")),
        ("coil", "current_quantum_a", "0.0", Some("-1.0")),
        ("coil", "watchdog_timeout_s", "1.0", Some("0.0")),
        ("coil", "watchdog_ramp_am2_s", "1.0", Some("0.0")),
        ("coil", "safe_dipole_am2", "0.2212", Some("-1.0")),
        ("sensor", "angle_noise_rad", "0.0", Some("-1.0")),
        ("sensor", "rho_noise_m", "0.0", Some("-1.0")),
        ("sensor", "velocity_noise_m_s", "0.0", Some("-1.0")),
        ("sensor", "dipole_noise_am2", "0.0", Some("-1.0")),
        ("plant", "rtol", "1e-12", Some("1.0")),
        ("plant", "atol", "1e-15", Some("1.0")),
        ("plant", "sensor_rate_hz", "100.0", Some("0.0")),
        ("run", "duration_s", "10.0", Some("0.0")),
        ("run", "mode", "\"lockstep\"", Some("\"sometimes\"")),
        ("run", "lockstep_timeout_s", "5.0", Some("0.0")),
        ("run", "seed", "1", Some("-1")),
    ]
}

fn doc(section: &str, line: &str) -> String {
    format!("[run]\nduration_s = 10.0\nmode = \"lockstep\"\n\n[{section}]\n{line}\n").replace(
        "[run]\nduration_s = 10.0\nmode = \"lockstep\"\n\n[run]\n",
        "[run]\n",
    )
}

/// Every bad scenario: (what, text, words the message must contain).
fn bad_scenarios() -> Vec<(String, String, Vec<String>)> {
    let mut v = Vec::new();
    for (sec, key, good, out) in scenario_keys() {
        let typed = if good.starts_with('"') {
            "42"
        } else {
            "\"oops\""
        };
        v.push((
            format!("{sec}.{key} mistyped"),
            doc(sec, &format!("{key} = {typed}")),
            vec![key.to_string(), typed.to_string(), format!("[{sec}]")],
        ));
        v.push((
            format!("{sec}.{key} misspelt"),
            doc(sec, &format!("{key}x = {good}")),
            vec![
                format!("{key}x"),
                "unknown field".into(),
                format!("[{sec}]"),
            ],
        ));
        if let Some(o) = out {
            let mut want = vec![key.to_string()];
            let val = o.trim_matches('"').trim_matches(|c| c == '[' || c == ']');
            if !o.starts_with('"') && !o.starts_with('[') && key != "seed" {
                want.push("allowed".into());
                want.push(
                    val.parse::<f64>()
                        .map(|x| format!("{x}"))
                        .unwrap_or(val.into()),
                );
            } else {
                let v = val
                    .split(',')
                    .find(|x| x.trim().starts_with('-'))
                    .unwrap_or(val)
                    .trim();
                want.push(v.parse::<f64>().map_or(v.to_string(), |x| format!("{x}")));
                if o.starts_with('[') {
                    want.push("allowed".into());
                }
            }
            v.push((
                format!("{sec}.{key} = {o} out of range"),
                doc(sec, &format!("{key} = {o}")),
                want,
            ));
        }
    }
    v.push((
        "unknown section".into(),
        "[controll]\nrate_hz = 10.0\n".into(),
        vec!["controll".into(), "unknown field".into()],
    ));
    v.push((
        "truncated".into(),
        "[control]\ntarget = \"fa".into(),
        vec!["line 2".into(), "target".into()],
    ));
    v.push((
        "truncated table".into(),
        "[coil\n".into(),
        vec!["line 1".into()],
    ));
    v
}

fn check_message(what: &str, msg: &str, want: &[String]) {
    for w in want {
        assert!(
            msg.contains(w.as_str()),
            "{what}: message lacks {w:?}: {msg}"
        );
    }
}

#[test]
fn every_bad_scenario_is_refused_in_process_naming_key_value_and_range() {
    let cases = bad_scenarios();
    for (what, text, want) in &cases {
        let e = Scenario::from_toml_str(text, "bad.toml").expect_err(what);
        let msg = e.to_string();
        assert!(msg.starts_with("bad.toml: "), "{what}: {msg}");
        check_message(what, &msg, want);
    }
    println!("MEASURED {} bad scenarios refused in process", cases.len());
}

fn a(p: &Path) -> &OsStr {
    p.as_os_str()
}

#[test]
fn every_bad_scenario_is_refused_by_fsw_plant_sim_and_sil_with_exit_2() {
    let dir = out_dir("bad-scenarios");
    let mut n = 0;
    for (i, (what, text, want)) in bad_scenarios().iter().enumerate() {
        let sc = dir.join(format!("bad-{i}.toml"));
        std::fs::write(&sc, text).unwrap();
        let out = dir.join(format!("out-{i}"));
        for (bin, args) in [
            (
                "fsw",
                vec![
                    OsStr::new("--scenario"),
                    a(&sc),
                    OsStr::new("--instance"),
                    OsStr::new("bad"),
                    OsStr::new("--out"),
                    a(&out),
                ],
            ),
            (
                "plant-sim",
                vec![
                    OsStr::new("--scenario"),
                    a(&sc),
                    OsStr::new("--instance"),
                    OsStr::new("bad"),
                    OsStr::new("--out"),
                    a(&out),
                ],
            ),
            (
                "sil",
                vec![OsStr::new("run"), a(&sc), OsStr::new("--out"), a(&out)],
            ),
        ] {
            let (st, _, err) = run_to_end(bin, &args);
            assert_eq!(st.code(), Some(2), "{bin} on {what}: {err}");
            assert!(!panicked(&err), "{bin} on {what}: {err}");
            assert!(
                err.contains(&sc.display().to_string()),
                "{bin} on {what} names the file: {err}"
            );
            check_message(&format!("{bin} on {what}"), &err, want);
            assert_eq!(
                err.trim().lines().count(),
                1,
                "{bin} on {what}: one line: {err}"
            );
            n += 1;
        }
        assert!(!out.join("telemetry.csv").exists(), "nothing ran");
    }
    println!("MEASURED {n} refusals through the binaries, all exit 2, one line, no panic");
}

/// Every bad gain file: (what, text, words the message must contain).
fn bad_gain_files(p: &FormationParams) -> Vec<(String, String, Vec<String>)> {
    let good = fsw_linux::gainfile::write_gain_file(p, TargetRoot::Far, None).unwrap();
    let mut v = Vec::new();
    let lines: Vec<&str> = good.lines().collect();
    // Replaces `key = ...` at the top level, or in [formation] for formation keys.
    let replace = |key: &str, value: &str| -> String {
        let formation_key = ["m1_kg", "d0_m", "s_max_m"].contains(&key);
        let mut in_formation = false;
        lines
            .iter()
            .map(|l| {
                in_formation |= l.trim() == "[formation]";
                let hit = l.split('=').next().map(str::trim) == Some(key);
                if hit && in_formation == formation_key {
                    format!("{key} = {value}")
                } else {
                    l.to_string()
                }
            })
            .collect::<Vec<_>>()
            .join("\n")
    };
    let top = [
        "version",
        "param_hash",
        "target",
        "rho_ref_m",
        "mu_bar_am2",
        "k",
        "q_diag",
        "r",
    ];
    for key in top {
        let cut: String = lines
            .iter()
            .filter(|l| l.split('=').next().map(str::trim) != Some(key))
            .cloned()
            .collect::<Vec<_>>()
            .join("\n");
        v.push((
            format!("{key} missing"),
            cut,
            vec![format!("missing field `{key}`")],
        ));
        let typed = if key == "param_hash" || key == "target" {
            "42"
        } else {
            "\"oops\""
        };
        v.push((
            format!("{key} mistyped"),
            replace(key, typed),
            vec![key.into(), typed.into()],
        ));
    }
    for (key, val, want) in [
        ("version", "2", vec!["version = 2", "allowed 1"]),
        ("target", "\"middle\"", vec!["target", "middle", "allowed"]),
        ("rho_ref_m", "5.0", vec!["rho_ref_m = 5", "allowed"]),
        ("mu_bar_am2", "-1.0", vec!["mu_bar_am2 = -1", "allowed"]),
        (
            "k",
            "[0.1, 1.0, -35.0, -1097.0, -97.0, 0.0]",
            vec!["k[1] = 1", "0 for theta2"],
        ),
        (
            "k",
            "[0.1, 0.0, nan, -1097.0, -97.0, 0.0]",
            vec!["k[2] = NaN", "finite"],
        ),
        ("q_diag", "[0.0, 0.0, -1.0, 0.0, 0.0, 0.0]", vec!["q", "-1"]),
        ("r", "0.0", vec!["r", "0"]),
        (
            "param_hash",
            "\"0x0123456789abcdef\"",
            vec!["param_hash = 0x0123456789abcdef", "does not match"],
        ),
    ] {
        v.push((
            format!("{key} = {val}"),
            replace(key, val),
            want.into_iter().map(String::from).collect(),
        ));
    }
    // Formation keys: removing one, mistyping one, editing one by hand.
    for key in ["m1_kg", "d0_m", "s_max_m"] {
        let cut: String = lines
            .iter()
            .filter(|l| l.split('=').next().map(str::trim) != Some(key))
            .cloned()
            .collect::<Vec<_>>()
            .join("\n");
        v.push((
            format!("formation.{key} missing"),
            cut,
            vec![format!("missing field `{key}`")],
        ));
        v.push((
            format!("formation.{key} mistyped"),
            replace(key, "\"oops\""),
            vec![key.into(), "oops".into()],
        ));
        v.push((
            format!("formation.{key} edited"),
            replace(key, "0.5"),
            vec![key.into(), "0.5".into()],
        ));
    }
    v.push((
        "truncated".into(),
        good[..good.len() / 2].to_string(),
        vec!["line".into()],
    ));
    v.push(("empty".into(), String::new(), vec!["missing field".into()]));
    let other = FormationParams { d0_m: 0.021, ..*p };
    let foreign = fsw_linux::gainfile::write_gain_file(&other, TargetRoot::Far, None).unwrap();
    v.push((
        "another parameter set".into(),
        foreign,
        vec![
            "another parameter set".into(),
            "formation.d0_m = 0.021".into(),
            "0.02".into(),
        ],
    ));
    v
}

#[test]
fn every_bad_gain_file_is_refused_in_process_and_by_fsw_and_sil() {
    let p = FormationParams::default();
    let dir = out_dir("bad-gains");
    let cases = bad_gain_files(&p);
    let mut n = 0;
    for (i, (what, text, want)) in cases.iter().enumerate() {
        let e = fsw_linux::gainfile::parse_gain_file(text, &p)
            .expect_err(what)
            .to_string();
        check_message(what, &e, want);
        let g = dir.join(format!("g-{i}.toml"));
        std::fs::write(&g, text).unwrap();
        let sc = dir.join(format!("s-{i}.toml"));
        std::fs::write(&sc, format!("[control]\ngain_file = \"g-{i}.toml\"\n[run]\nduration_s = 1.0\nlockstep_timeout_s = 1.0\n")).unwrap();
        let out = dir.join(format!("out-{i}"));
        let inst = format!("badg-{}-{i}", std::process::id());
        for (bin, args) in [
            (
                "fsw",
                vec![
                    OsStr::new("--scenario"),
                    a(&sc),
                    OsStr::new("--instance"),
                    OsStr::new(&inst),
                    OsStr::new("--out"),
                    a(&out),
                ],
            ),
            (
                "sil",
                vec![OsStr::new("run"), a(&sc), OsStr::new("--out"), a(&out)],
            ),
        ] {
            let (st, _, err) = run_to_end(bin, &args);
            assert_eq!(st.code(), Some(2), "{bin} on gain file {what}: {err}");
            assert!(!panicked(&err), "{bin} on {what}: {err}");
            assert!(
                err.contains(&g.display().to_string()),
                "{bin} on {what} names the file: {err}"
            );
            check_message(&format!("{bin} on gain file {what}"), &err, want);
            n += 1;
        }
    }
    println!(
        "MEASURED {} bad gain files refused in process; {n} refusals through fsw and sil, exit 2",
        cases.len()
    );
    let _: PathBuf = dir;
}
