//! The wait strategy changes how fast a run goes, never what it computes.
//!
//! - The four canonical scenarios (near/far, controlled/uncontrolled, as
//!   shipped in deploy/scenarios) through the real `sil run`, under
//!   `FLUXPIN_WAIT` unset (the default), `hybrid`, `busy` and `event`:
//!   telemetry.csv byte-identical across all four, rows == the fsw's cycles,
//!   none dropped, and both processes' logs and summary.json saying which wait ran (so an ignored variable
//!   cannot pass as "identical").
//! - An unknown `FLUXPIN_WAIT` is refused by name, in plant-sim and fsw alike
//!   (exit 2, the same one-line message), before either opens a service.
//!
//! The runs go one after another: several busy-polling pairs at once would
//! fight over the 2 cores of CI.

use fluxpin_tests::procs::run_to_end_with;
use fluxpin_tests::{out_dir, repo_root};
use std::ffi::OsStr;
use std::path::Path;
use std::time::Duration;

const CANONICAL: [&str; 4] = [
    "near-controlled",
    "far-controlled",
    "near-uncontrolled",
    "far-uncontrolled",
];

/// `sil run SCENARIO --out DIR` with `FLUXPIN_WAIT` set to `wait` (None: unset),
/// started through the launcher like every other child of the tests.
fn sil_run_with(scenario: &Path, out: &Path, wait: Option<&str>) {
    let args = [
        OsStr::new("run"),
        scenario.as_os_str(),
        OsStr::new("--out"),
        out.as_os_str(),
    ];
    let (status, stdout, stderr) = run_to_end_with(
        "sil",
        &args,
        &[("FLUXPIN_WAIT", wait)],
        Duration::from_secs(120),
    );
    assert!(
        status.success(),
        "sil run {} with FLUXPIN_WAIT={wait:?} failed ({status}):\n{stdout}\n{stderr}",
        scenario.display(),
    );
}

fn json(dir: &Path, name: &str) -> serde_json::Value {
    let p = dir.join(name);
    let t = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    serde_json::from_str(&t).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn read(dir: &Path, name: &str) -> String {
    let p = dir.join(name);
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn canonical_telemetry_is_byte_identical_under_every_wait_mode() {
    let root = repo_root();
    for name in CANONICAL {
        let scenario = root.join("deploy/scenarios").join(format!("{name}.toml"));
        let mut reference: Option<(String, Vec<u8>)> = None;
        for wait in [None, Some("hybrid"), Some("busy"), Some("event")] {
            let label = wait.unwrap_or("unset");
            let out = out_dir(&format!("wait-{name}-{label}"));
            sil_run_with(&scenario, &out, wait);
            let bytes = std::fs::read(out.join("telemetry.csv")).expect("telemetry.csv");
            let ran = wait.unwrap_or("hybrid");
            // plant-sim logs the mode by its Debug name, the fsw by its env value.
            let plant_name = match ran {
                "hybrid" => "wait=Hybrid",
                "busy" => "wait=BusyPoll",
                _ => "wait=Event",
            };
            let plant_log = read(&out, "plant-sim.log");
            assert!(
                plant_log.contains(plant_name),
                "{name} {label}: plant-sim did not run {plant_name}:\n{plant_log}"
            );
            let fsw_log = read(&out, "fsw.log");
            assert!(
                fsw_log.contains(&format!(", {ran} waits")),
                "{name} {label}: the fsw did not run {ran} waits:\n{fsw_log}"
            );
            let rows = bytes.iter().filter(|&&b| b == b'\n').count() as u64 - 1;
            let summary = json(&out, "summary.json");
            assert_eq!(summary["wait_mode"], ran, "{name} {label}: summary.json");
            assert_eq!(summary["telemetry_rows_dropped"], 0, "{name} {label}");
            assert_eq!(json(&out, "plant.json")["telemetry_rows"], rows);
            assert_eq!(summary["cycles"], rows, "{name} {label}: rows == cycles");
            assert!(rows >= 29_000, "{name} {label}: a whole run ({rows} rows)");
            match &reference {
                None => reference = Some((label.to_string(), bytes)),
                Some((first, want)) => assert!(
                    *want == bytes,
                    "{name}: telemetry under FLUXPIN_WAIT={label} differs from {first}"
                ),
            }
            let _ = std::fs::remove_dir_all(&out);
        }
    }
}

#[test]
fn an_unknown_wait_mode_is_refused_by_name_in_both_processes() {
    let scenario = repo_root().join("deploy/scenarios/near-controlled.toml");
    let mut messages = Vec::new();
    for exe in ["plant-sim", "fsw"] {
        let out = out_dir(&format!("badwait-{exe}"));
        let inst = fluxpin_tests::procs::instance("badwait");
        let args = [
            OsStr::new("--scenario"),
            scenario.as_os_str(),
            OsStr::new("--instance"),
            OsStr::new(&inst),
            OsStr::new("--out"),
            out.as_os_str(),
        ];
        let (status, _, err) = run_to_end_with(
            exe,
            &args,
            &[("FLUXPIN_WAIT", Some("bsy"))],
            Duration::from_secs(20),
        );
        assert_eq!(status.code(), Some(2), "{exe}: {err}");
        let line = err
            .lines()
            .find(|l| l.contains("FLUXPIN_WAIT"))
            .unwrap_or_else(|| panic!("{exe} does not name FLUXPIN_WAIT: {err}"));
        assert!(line.contains("\"bsy\""), "{exe}: {line}");
        assert!(
            line.contains("\"hybrid\"") && line.contains("\"busy\"") && line.contains("\"event\""),
            "{exe} names the allowed values: {line}"
        );
        assert!(!out.join("telemetry.csv").exists(), "{exe} started a run");
        assert!(
            !out.join("housekeeping.json").exists(),
            "{exe} started a run"
        );
        messages.push(line.split_once(": ").map(|(_, m)| m.to_string()).unwrap());
        let _ = std::fs::remove_dir_all(&out);
    }
    assert_eq!(
        messages[0], messages[1],
        "the same refusal in both processes"
    );
}
