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
use interfaces::scenario::{
    AttitudeKind, EnvironmentSection, EventCommand, EventMode, FrozenDipoleKind, Scenario,
    ScenarioErrorKind, TimedEvent, TruthModel,
};
use interfaces::ParamError;

/// Numeric keys that take every value of their type on purpose.
const UNRANGED: &[&str] = &["run.seed"];

/// A scenario with every optional key present, as TOML.
fn full_scenario() -> toml::Table {
    let mut s = Scenario::default();
    s.control.q_diag = Some([0.0, 0.0, 1e3, 0.0, 0.0, 0.0]);
    s.coil.safe_dipole_am2 = Some(0.2212);
    s.sensor.fail_after_s = Some(100.0);
    s.control.integral_time_s = Some(200.0);
    s.control.integral_limit_am2 = Some(0.1);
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
    // Not the default, so that the section is written (it is skipped when default).
    s.board.mcu_clock_hz = 100e6;
    s.events = vec![TimedEvent {
        t_s: 1.0,
        command: EventCommand::SetMode,
        rho_m: Some(0.7),
        rate_m_s: Some(3e-5),
        mode: Some(EventMode::Regulate),
        exec_time_s: Some(2.0),
    }];
    // The frozen-image truth's keys (each given, so that each is serialized).
    s.truth.model = TruthModel::FrozenImage;
    s.truth.frozen_dipole = Some(FrozenDipoleKind::Fixed);
    s.truth.mu_fc_am2 = Some(f.mu_bar_am2);
    s.truth.attitude = Some(AttitudeKind::Free);
    s.truth.inertia1_kg_m2 = Some([3.6; 3]);
    s.truth.inertia2_kg_m2 = Some([3.6; 3]);
    s.truth.damping_rot_n_m_s_rad = Some(0.0);
    s.initial.d_att1_rad = Some([0.0; 3]);
    s.initial.d_att2_rad = Some([0.0; 3]);
    s.initial.d_omega1_rad_s = Some([0.0; 3]);
    s.initial.d_omega2_rad_s = Some([0.0; 3]);
    s.environment = EnvironmentSection {
        inclination_deg: Some(51.6),
        j2: Some(true),
        drag: Some(true),
        density_kg_m3: Some(1e-12),
        ref_altitude_m: Some(f.altitude_m),
        scale_height_m: Some(70e3),
        cd1: Some(2.2),
        cd2: Some(2.2),
        area1_m2: Some(0.28),
        area2_m2: Some(0.28),
        eccentricity: Some(0.0),
        flux_pinning: Some(true),
        central_gravity: Some(true),
    };
    let text = toml::to_string(&s).expect("a scenario serializes");
    toml::from_str(&text).expect("and parses back")
}

/// The first table of a section: the section itself, or the first entry of an array of
/// tables (`[[events]]`).
fn section_table(v: &toml::Value) -> Option<&toml::Table> {
    v.as_table().or_else(|| v.as_array()?.first()?.as_table())
}

/// Every (section.key, TOML value) of `t` that holds a number or an array of numbers.
fn numeric_keys(t: &toml::Table) -> Vec<(String, toml::Value)> {
    let mut out = Vec::new();
    for (section, v) in t {
        let Some(tab) = section_table(v) else {
            continue;
        };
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
#[derive(Clone, PartialEq)]
enum Shape {
    Float,
    Int,
    /// An array of floats: the value goes into element 2, the others keep the full
    /// scenario's (valid) values.
    FloatArray(Vec<String>),
}

fn shape_of(key: &str, full: &[(String, toml::Value)]) -> Shape {
    let v = &full.iter().find(|(k, _)| k == key).expect("key exists").1;
    if let Some(a) = v.as_array() {
        Shape::FloatArray(
            a.iter()
                .map(|e| {
                    toml_float(
                        e.as_float()
                            .or_else(|| e.as_integer().map(|i| i as f64))
                            .unwrap_or(0.0),
                    )
                })
                .collect(),
        )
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

/// Keys of the paper's truth model that only the frozen-image truth takes (all of
/// `[environment]` too): their files say `truth.model = "frozen-image"`, or the paper
/// model's rule, not the range, would refuse them.
const FROZEN_IMAGE_ONLY: &[&str] = &[
    "truth.mu_fc_am2",
    "truth.inertia1_kg_m2",
    "truth.inertia2_kg_m2",
    "truth.damping_rot_n_m_s_rad",
    "initial.d_att1_rad",
    "initial.d_att2_rad",
    "initial.d_omega1_rad_s",
    "initial.d_omega2_rad_s",
];

/// Keys that act only with drag on (so their files turn it on, with a density).
const DRAG_ONLY: &[&str] = &[
    "environment.density_kg_m3",
    "environment.ref_altitude_m",
    "environment.scale_height_m",
    "environment.cd1",
    "environment.cd2",
    "environment.area1_m2",
    "environment.area2_m2",
];

/// The other keys `key` needs to be read at all (section.key, TOML text): the truth
/// model it belongs to, the switch it acts under.
fn context(key: &str) -> Vec<(&'static str, &'static str)> {
    let mut c = Vec::new();
    if FROZEN_IMAGE_ONLY.contains(&key) || key.starts_with("environment.") {
        c.push(("truth.model", "\"frozen-image\""));
    }
    if key == "truth.mu_fc_am2" {
        c.push(("truth.frozen_dipole", "\"fixed\""));
    }
    if key == "control.integral_limit_am2" {
        c.push(("control.integral_time_s", "200.0"));
    }
    if DRAG_ONLY.contains(&key) {
        c.push(("environment.drag", "true"));
        if key != "environment.density_kg_m3" {
            c.push(("environment.density_kg_m3", "1e-12"));
        }
    }
    c
}

/// A valid `[[events]]` entry with every numeric key, one of them replaced by `name = value`.
fn event_doc(name: &str, value: &str) -> String {
    let mut keys = vec![
        ("t_s", "1.0".to_string()),
        ("command", "\"set-target\"".into()),
        ("rho_m", "0.7".into()),
        ("rate_m_s", "3e-5".into()),
    ];
    match keys.iter_mut().find(|(k, _)| *k == name) {
        Some(kv) => kv.1 = value.to_string(),
        None => keys.push((name, value.to_string())),
    }
    let body: String = keys.iter().map(|(k, v)| format!("{k} = {v}\n")).collect();
    format!("[[events]]\n{body}")
}

/// The scenario text with `key` set to `value` (TOML text), every other key at its
/// default but the ones it needs ([`context`]). (A refused file never starts a run, so
/// the default 3000 s costs nothing.)
fn doc(key: &str, shape: &Shape, value: &str) -> String {
    let v = match shape {
        Shape::FloatArray(others) => {
            let mut a = others.clone();
            let at = 2.min(a.len() - 1);
            a[at] = value.to_string();
            format!("[{}]", a.join(", "))
        }
        _ => value.to_string(),
    };
    if let Some(name) = key.strip_prefix("events.") {
        return event_doc(name, &v);
    }
    let mut sections: std::collections::BTreeMap<&str, Vec<String>> = Default::default();
    for (k, text) in context(key).into_iter().chain([(key, v.as_str())]) {
        let (section, name) = k.split_once('.').expect("section.key");
        sections
            .entry(section)
            .or_default()
            .push(format!("{name} = {text}"));
    }
    sections
        .iter()
        .map(|(s, lines)| format!("[{s}]\n{}\n", lines.join("\n")))
        .collect()
}

/// Values just outside `r` (refused) and its ends (accepted), as TOML text.
fn cases(r: &Range, shape: &Shape) -> (Vec<String>, Vec<String>) {
    if *shape == Shape::Int {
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
pub(crate) fn refused_alike(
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
        let (refuse, accept) = cases(r, &shape);
        let n_refuse = refuse.len();
        for (j, v) in refuse.iter().chain(&accept).enumerate() {
            let outside = j < n_refuse;
            let what = format!("{} = {v}", r.key);
            let sc = dir.join(format!("case-{i}-{j}.toml"));
            std::fs::write(&sc, doc(r.key, &shape, v)).unwrap();
            let inst = format!("rt-{}-{i}-{j}", std::process::id());
            let out = dir.join(format!("out-{i}-{j}"));
            match Scenario::from_file(&sc) {
                Err(e) => {
                    let pe = match &e.kind {
                        ScenarioErrorKind::Invalid(pe) => pe,
                        ScenarioErrorKind::Event(ev) => &ev.error,
                        other => panic!("{what}: refused as {other:?}, not by a range"),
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
    ("truth.model", &["paper", "frozen-image"]),
    ("truth.frozen_dipole", &["commanded", "fixed"]),
    ("truth.attitude", &["free", "locked"]),
    (
        "events.command",
        &[
            "ping",
            "set-target",
            "set-mode",
            "activate-gains",
            "schedule-list",
        ],
    ),
    ("events.mode", &["standby", "regulate", "safehold"]),
];

/// The file of the named-value `key` set to the word `value`, with the lines it needs.
fn named_doc(key: &str, value: &str) -> String {
    let (section, name) = key.split_once('.').expect("section.key");
    if section == "events" {
        // A `set-mode` entry, so that every command and every mode is a whole entry.
        let mut e = event_doc(name, &format!("\"{value}\""));
        if name == "command" {
            e += "mode = \"safehold\"\n";
        } else {
            e = e.replace("\"set-target\"", "\"set-mode\"");
        }
        return e;
    }
    let pre = named_context(key);
    format!("[{section}]\n{pre}{name} = \"{value}\"\n")
}

/// The lines a named key's file needs in its own section before it ([`context`]).
fn named_context(key: &str) -> String {
    let own = key.split_once('.').map_or("", |(s, _)| s);
    context(key)
        .into_iter()
        .chain(
            ["truth.frozen_dipole", "truth.attitude"]
                .contains(&key)
                .then_some(("truth.model", "\"frozen-image\"")),
        )
        .filter_map(|(k, v)| {
            let (s, n) = k.split_once('.')?;
            (s == own).then(|| format!("{n} = {v}\n"))
        })
        .collect()
}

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
                .and_then(section_table)
                .and_then(|s| s.get(name))
                .is_some_and(toml::Value::is_str),
            "{key} is no named-value key of the scenario"
        );
        for ok in *names {
            let text = named_doc(key, ok);
            Scenario::from_toml_str(&text, "case")
                .unwrap_or_else(|e| panic!("{key} = {ok:?} refused: {e}"));
        }
        let what = format!("{key} = \"fast\"");
        let sc = dir.join(format!("named-{i}.toml"));
        std::fs::write(&sc, named_doc(key, "fast")).unwrap();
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
