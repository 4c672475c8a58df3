//! One range table: every numeric scenario key has exactly one range
//! (`interfaces::ranges`), and `fsw`, `plant-sim` and `sil` accept and refuse the
//! same values with the same message.
//!
//! The walk is driven by the table itself ([`ranges::ALL`]), so a key added there
//! is walked without touching this file; a numeric key added to a section without
//! a range fails `every_numeric_key_has_a_range`. For every range: values just
//! outside both ends (and NaN and infinity for float keys) must be refused by all
//! three binaries with exit 2 and one identical line (after the program's name),
//! the line the library gives in process; both ends themselves must be accepted by
//! the scenario and by what each program builds from it (plant-sim's plant,
//! the fsw's controller configuration): a refusal there by a range of their own
//! would be a second table.

use std::ffi::OsStr;

use fluxpin_tests::out_dir;
use fluxpin_tests::procs::{panicked, run_to_end};
use interfaces::ranges::{self, Range};
use interfaces::scenario::{Scenario, ScenarioErrorKind};
use interfaces::ParamError;

/// Numeric keys that take every value of their type on purpose.
const UNRANGED: &[&str] = &["run.seed"];

/// A scenario with every optional key present, as TOML.
fn full_scenario() -> toml::Table {
    let mut s = Scenario::default();
    s.control.q_diag = Some([0.0, 0.0, 1e3, 0.0, 0.0, 0.0]);
    s.coil.safe_dipole_am2 = Some(0.2212);
    s.sensor.fail_after_s = Some(100.0);
    let f = s.formation;
    s.truth.m1_kg = Some(f.m1_kg);
    s.truth.m2_kg = Some(f.m2_kg);
    s.truth.delta1_m = Some(f.delta1_m);
    s.truth.delta2_m = Some(f.delta2_m);
    s.truth.d0_m = Some(f.d0_m);
    s.truth.damping_n_s_m = Some(f.damping_n_s_m);
    s.truth.altitude_m = Some(f.altitude_m);
    s.truth.accel_noise_m_s2 = 1e-6;
    s.nav.angle_noise_rad = Some(1e-5);
    s.nav.rho_noise_m = Some(1e-5);
    s.nav.accel_noise_m_s2 = Some(1e-6);
    s.nav.gate_nis = Some(25.0);
    let text = toml::to_string(&s).expect("a scenario serializes");
    toml::from_str(&text).expect("and parses back")
}

/// Every (section.key, TOML value) of `t` that holds a number or an array of numbers.
fn numeric_keys(t: &toml::Table) -> Vec<(String, toml::Value)> {
    let mut out = Vec::new();
    for (section, v) in t {
        let Some(tab) = v.as_table() else { continue };
        for (key, v) in tab {
            let numeric = |v: &toml::Value| v.is_float() || v.is_integer();
            let is_num = numeric(v) || v.as_array().is_some_and(|a| a.iter().all(numeric));
            if is_num {
                out.push((format!("{section}.{key}"), v.clone()));
            }
        }
    }
    out
}

#[test]
fn every_numeric_key_has_a_range_and_every_range_a_key() {
    let full = full_scenario();
    let keys = numeric_keys(&full);
    assert!(keys.len() >= 50, "{} numeric keys", keys.len());
    for (key, _) in &keys {
        let n = ranges::ALL.iter().filter(|r| r.key == key).count();
        if UNRANGED.contains(&key.as_str()) {
            assert_eq!(n, 0, "{key} is listed as unranged but has a range");
        } else {
            assert_eq!(
                n, 1,
                "{key}: {n} ranges in interfaces::ranges (want exactly 1)"
            );
        }
    }
    for r in ranges::ALL {
        assert!(
            keys.iter().any(|(k, _)| k == r.key),
            "range {} names no scenario key",
            r.key
        );
    }
    println!(
        "MEASURED {} numeric scenario keys, {} ranges, {} unranged",
        keys.len(),
        ranges::ALL.len(),
        UNRANGED.len()
    );
}

/// How a key's value is written in TOML.
#[derive(Clone, Copy, PartialEq)]
enum Shape {
    Float,
    Int,
    /// An array of floats: the value goes into element 2, the others stay valid.
    FloatArray,
}

fn shape_of(key: &str, full: &[(String, toml::Value)]) -> Shape {
    let v = &full.iter().find(|(k, _)| k == key).expect("key exists").1;
    if v.is_array() {
        Shape::FloatArray
    } else if v.is_integer() {
        Shape::Int
    } else {
        Shape::Float
    }
}

fn toml_float(x: f64) -> String {
    if x.is_nan() {
        "nan".into()
    } else if x.is_infinite() {
        if x > 0.0 { "inf" } else { "-inf" }.into()
    } else {
        // `{:?}` keeps a `.0` or an exponent, so TOML reads a float to the same bits.
        format!("{x:?}")
    }
}

/// The scenario text with `key` set to `value` (TOML text), every other key at its
/// default. (A refused file never starts a run, so the default 3000 s costs nothing.)
fn doc(key: &str, shape: Shape, value: &str) -> String {
    let (section, name) = key.split_once('.').expect("section.key");
    match shape {
        Shape::FloatArray => format!("[{section}]\n{name} = [0.0, 0.0, {value}, 0.0, 0.0, 0.0]\n"),
        _ => format!("[{section}]\n{name} = {value}\n"),
    }
}

/// Values just outside `r` (refused) and its ends (accepted), as TOML text.
fn cases(r: &Range, shape: Shape) -> (Vec<String>, Vec<String>) {
    if shape == Shape::Int {
        let (lo, hi) = (r.min as i64, r.max as i64);
        let mut refuse = vec![(hi + 1).to_string()];
        if lo > 0 {
            refuse.push((lo - 1).to_string());
        }
        return (refuse, vec![lo.to_string(), hi.to_string()]);
    }
    let step = |x: f64| x.abs().max(1.0) * 1e-3;
    let below = if r.min_open {
        r.min
    } else if r.min == 0.0 {
        -1e-9
    } else if r.min > 0.0 && r.min < 1.0 {
        r.min * 0.5
    } else {
        r.min - step(r.min)
    };
    let above = if r.max.abs() < 1.0 && r.max > 0.0 {
        r.max * 2.0
    } else {
        r.max + step(r.max)
    };
    let lowest = if r.min_open {
        // The smallest allowed value above an open minimum of 0 (no range here has another).
        r.min + f64::MIN_POSITIVE.max(r.min.abs() * 1e-12)
    } else {
        r.min
    };
    let refuse = [below, above, f64::NAN, f64::INFINITY, f64::NEG_INFINITY];
    (
        refuse.into_iter().map(toml_float).collect(),
        [lowest, r.max].into_iter().map(toml_float).collect(),
    )
}

/// Everything after the program's `NAME: ` prefix of a one-line refusal.
fn message<'a>(bin: &str, err: &'a str) -> &'a str {
    let line = err.trim();
    line.strip_prefix(&format!("{bin}: ")).unwrap_or(line)
}

/// A refusal by a range of the program's own (a second table) rather than a physical one.
fn plant_refused_by_range(e: &plant_sim::process::SetupError) -> bool {
    matches!(
        e,
        plant_sim::process::SetupError::Plant {
            error: plant_sim::PlantError::Config(_),
            ..
        } | plant_sim::process::SetupError::Initial(
            plant_sim::equilibria::InitialStateError::Plant(plant_sim::PlantError::Config(_))
        )
    )
}

fn fsw_refused_by_range(e: &fsw_core::control::ConfigError) -> bool {
    matches!(
        e,
        fsw_core::control::ConfigError::Param(_) | fsw_core::control::ConfigError::Field { .. }
    )
}

/// Runs `fsw`, `plant-sim` and `sil run` on `sc` and checks that each refuses it with
/// exit 2 and the one line `want`; returns the number of refusals seen.
fn refused_alike(
    sc: &std::path::Path,
    out: &std::path::Path,
    inst: &str,
    what: &str,
    want: &str,
) -> usize {
    let (s, o) = (sc.as_os_str(), out.as_os_str());
    let child: Vec<&OsStr> = vec![
        "--scenario".as_ref(),
        s,
        "--instance".as_ref(),
        inst.as_ref(),
        "--out".as_ref(),
        o,
    ];
    let mut n = 0;
    for (bin, args) in [
        ("fsw", child.clone()),
        ("plant-sim", child.clone()),
        ("sil", vec!["run".as_ref(), s, "--out".as_ref(), o]),
    ] {
        let (st, _, err) = run_to_end(bin, &args);
        assert_eq!(st.code(), Some(2), "{bin} on {what}: {err}");
        assert!(!panicked(&err), "{bin} on {what}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{bin} on {what}: {err}");
        assert_eq!(message(bin, &err), want, "{bin} on {what}");
        n += 1;
    }
    assert!(!out.join("telemetry.csv").exists(), "{what}: nothing ran");
    n
}

#[test]
fn every_range_is_refused_and_accepted_alike_by_fsw_plant_sim_and_sil() {
    let full = numeric_keys(&full_scenario());
    let dir = out_dir("range-table");
    let (mut refusals, mut accepts, mut notes) = (0, 0, Vec::new());
    for (i, r) in ranges::ALL.iter().enumerate() {
        let shape = shape_of(r.key, &full);
        let (refuse, accept) = cases(r, shape);
        let n_refuse = refuse.len();
        for (j, v) in refuse.iter().chain(&accept).enumerate() {
            let outside = j < n_refuse;
            let what = format!("{} = {v}", r.key);
            let sc = dir.join(format!("case-{i}-{j}.toml"));
            std::fs::write(&sc, doc(r.key, shape, v)).unwrap();
            let inst = format!("rt-{}-{i}-{j}", std::process::id());
            let out = dir.join(format!("out-{i}-{j}"));
            match Scenario::from_file(&sc) {
                Err(e) => {
                    let ScenarioErrorKind::Invalid(pe) = &e.kind else {
                        panic!("{what}: refused as {:?}, not by a range", e.kind);
                    };
                    if outside {
                        assert!(
                            pe.key().starts_with(r.key)
                                && !matches!(pe, ParamError::Relation { .. }),
                            "{what}: refused by another check: {e}"
                        );
                        // The line names the key and, for a number, the allowed range.
                        let finite = !matches!(pe, ParamError::NotFinite { .. });
                        assert!(!finite || e.to_string().contains("allowed"), "{what}: {e}");
                    } else {
                        // An end of the range can break a rule between keys
                        // (mu_max_am2 = 0 is below mu_bar): that is the rule, not a range.
                        let ParamError::Relation { key, other_key, .. } = pe else {
                            panic!("{what} is inside its range but refused: {e}");
                        };
                        assert!(*key == r.key || *other_key == r.key, "{what}: {e}");
                        notes.push(format!("rule between keys at a range end: {e}"));
                    }
                    refusals += refused_alike(&sc, &out, &inst, &what, &e.to_string());
                }
                Ok(sc) => {
                    assert!(!outside, "{what} is outside its range but accepted");
                    // What each program builds from the scenario: a refusal here must
                    // be physical (no equilibrium, a failed design), never a range of its own.
                    if let Err(e) = plant_sim::process::setup(&sc) {
                        assert!(!plant_refused_by_range(&e), "plant-sim refuses {what}: {e}");
                        notes.push(format!("plant-sim, physical, on {what}: {e}"));
                    }
                    if let Err(e) = fsw_linux::config::controller_config(&sc) {
                        assert!(!fsw_refused_by_range(&e), "fsw refuses {what}: {e}");
                        notes.push(format!("fsw, physical, on {what}: {e}"));
                    }
                    accepts += 1;
                }
            }
        }
    }
    for n in &notes {
        println!("{n}");
    }
    println!(
        "MEASURED {} ranges: {refusals} refusals through fsw, plant-sim and sil (exit 2, one identical line each), {accepts} range ends accepted by the scenario, plant-sim's setup and the fsw configuration ({} notes above)",
        ranges::ALL.len(),
        notes.len()
    );
}

/// Keys that take one of a few names (not numbers, so not in the range table):
/// (section.key, its allowed names). Each is walked like a range: an unknown name is
/// refused by all three binaries alike, naming the key, the value and every allowed
/// name; each allowed name is accepted by the scenario.
const NAMED: &[(&str, &[&str])] = &[
    ("run.realtime_policy", &["auto", "fifo", "other"]),
    ("run.mode", &["lockstep", "realtime"]),
];

#[test]
fn every_named_value_key_refuses_an_unknown_name_alike_and_accepts_its_names() {
    let dir = out_dir("named-keys");
    let defaults = full_scenario();
    let mut refusals = 0;
    for (i, (key, names)) in NAMED.iter().enumerate() {
        let (section, name) = key.split_once('.').expect("section.key");
        assert!(
            defaults
                .get(section)
                .and_then(|s| s.get(name))
                .is_some_and(toml::Value::is_str),
            "{key} is no named-value key of the scenario"
        );
        for ok in *names {
            let text = format!("[{section}]\n{name} = \"{ok}\"\n");
            Scenario::from_toml_str(&text, "case")
                .unwrap_or_else(|e| panic!("{key} = {ok:?} refused: {e}"));
        }
        let what = format!("{key} = \"fast\"");
        let sc = dir.join(format!("named-{i}.toml"));
        std::fs::write(&sc, format!("[{section}]\n{name} = \"fast\"\n")).unwrap();
        let e = Scenario::from_file(&sc).expect_err("an unknown name is refused");
        let line = e.to_string();
        assert!(
            line.contains(name) && line.contains("fast"),
            "{what}: {line}"
        );
        for ok in *names {
            assert!(line.contains(&format!("`{ok}`")), "{what}: {line}");
        }
        let inst = format!("nk-{}-{i}", std::process::id());
        let out = dir.join(format!("out-named-{i}"));
        refusals += refused_alike(&sc, &out, &inst, &what, &line);
    }
    println!(
        "MEASURED {} named-value keys: {refusals} refusals through fsw, plant-sim and sil",
        NAMED.len()
    );
}
