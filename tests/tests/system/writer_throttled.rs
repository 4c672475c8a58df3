//! plant-sim's telemetry rows go through a writer thread (`runtime::writer`); a slow
//! disk must never cost a row silently.
//!
//! The disk is slowed by plant-sim's test hooks (`FLUXPIN_TEST_WRITER_DELAY_US`, a sleep
//! per row on the writer thread; `FLUXPIN_TEST_WRITER_QUEUE_ROWS`, a short queue):
//!
//! - Lockstep behind a throttled writer: back-pressure, nothing dropped, rows == the
//!   fsw's cycles, and telemetry.csv byte-identical to the unthrottled run's (whose
//!   hash `telemetry_hashes.rs` pins).
//! - Real time behind a writer far slower than the rows come: the loop does not wait
//!   (rows are dropped, which a waiting loop never does), every row is either in the
//!   file or counted in plant.json and summary.json, and the file holds whole rows in
//!   time order.
//! - A bad hook value is refused by name.

use fluxpin_tests::procs::run_to_end_with;
use fluxpin_tests::{out_dir, paper_scenario, write_scenario, Telemetry};
use std::ffi::OsStr;
use std::path::Path;
use std::time::Duration;

fn sil_run(scenario: &Path, out: &Path, env: &[(&str, Option<&str>)]) {
    let args = [
        OsStr::new("run"),
        scenario.as_os_str(),
        OsStr::new("--out"),
        out.as_os_str(),
    ];
    let (status, stdout, stderr) = run_to_end_with("sil", &args, env, Duration::from_secs(120));
    assert!(
        status.success(),
        "sil run {} {env:?} failed ({status}):\n{stdout}\n{stderr}",
        scenario.display()
    );
}

fn json(dir: &Path, name: &str) -> serde_json::Value {
    let p = dir.join(name);
    let t = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    serde_json::from_str(&t).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn file_rows(dir: &Path) -> u64 {
    let bytes = std::fs::read(dir.join("telemetry.csv")).expect("telemetry.csv");
    assert_eq!(bytes.last(), Some(&b'\n'), "whole rows only");
    bytes.iter().filter(|&&b| b == b'\n').count() as u64 - 1
}

#[test]
fn lockstep_behind_a_slow_disk_loses_nothing_and_writes_the_same_bytes() {
    let dir = out_dir("writer-lockstep");
    // 600 cycles; 200 us a row against a 16-row queue: the plant waits on the writer.
    let sc = write_scenario(&dir, "far", &paper_scenario("far", true, 0.005, 60.0));
    let fast = dir.join("fast");
    let slow = dir.join("slow");
    sil_run(&sc, &fast, &[]);
    sil_run(
        &sc,
        &slow,
        &[
            ("FLUXPIN_TEST_WRITER_DELAY_US", Some("200")),
            ("FLUXPIN_TEST_WRITER_QUEUE_ROWS", Some("16")),
        ],
    );
    let a = std::fs::read(fast.join("telemetry.csv")).unwrap();
    let b = std::fs::read(slow.join("telemetry.csv")).unwrap();
    assert!(a == b, "a throttled writer changed telemetry.csv");
    for d in [&fast, &slow] {
        let rows = file_rows(d);
        let plant = json(d, "plant.json");
        let summary = json(d, "summary.json");
        assert_eq!(rows, 600, "{}", d.display());
        assert_eq!(plant["telemetry_rows"], rows);
        assert_eq!(plant["telemetry_rows_dropped"], 0);
        assert_eq!(summary["telemetry_rows_dropped"], 0);
        assert_eq!(summary["cycles"], rows, "rows == cycles");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn real_time_behind_a_stalled_disk_drops_and_counts_never_silently() {
    let dir = out_dir("writer-realtime");
    // 100 rows a second for 3 s into a writer that takes 50 ms a row behind an
    // 8-row queue: about 60 rows fit, the rest must be dropped and counted.
    let text = paper_scenario("far", true, 0.0, 3.0)
        .replace("rate_hz = 10.0", "rate_hz = 100.0")
        .replace("mode = \"lockstep\"", "mode = \"realtime\"");
    let sc = write_scenario(&dir, "rt", &text);
    let out = dir.join("out");
    sil_run(
        &sc,
        &out,
        &[
            ("FLUXPIN_TEST_WRITER_DELAY_US", Some("50000")),
            ("FLUXPIN_TEST_WRITER_QUEUE_ROWS", Some("8")),
        ],
    );
    let rows = file_rows(&out);
    let plant = json(&out, "plant.json");
    let summary = json(&out, "summary.json");
    let dropped = plant["telemetry_rows_dropped"].as_u64().expect("a count");
    assert_eq!(plant["telemetry_rows"], rows, "written == rows in the file");
    assert_eq!(
        summary["telemetry_rows_dropped"], dropped,
        "summary.json reports the drops"
    );
    assert!(
        dropped > 100,
        "a loop that waited on the writer drops nothing: dropped {dropped}, written {rows}"
    );
    // One row per control period of simulated time from t = 0 to 3 s.
    let total = rows + dropped;
    assert!(
        (300..=301).contains(&total),
        "every row written or counted: {rows} + {dropped}"
    );
    let t = Telemetry::read(&out);
    let ts = t.col("t_s");
    assert_eq!(ts.len() as u64, rows);
    assert!(ts.windows(2).all(|w| w[1] > w[0]), "rows in time order");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_bad_writer_hook_is_refused_by_name() {
    let dir = out_dir("writer-bad");
    let sc = write_scenario(&dir, "far", &paper_scenario("far", true, 0.0, 1.0));
    let inst = fluxpin_tests::procs::instance("writer-bad");
    let args = [
        OsStr::new("--scenario"),
        sc.as_os_str(),
        OsStr::new("--instance"),
        OsStr::new(&inst),
        OsStr::new("--out"),
        dir.as_os_str(),
    ];
    let (status, _, err) = run_to_end_with(
        "plant-sim",
        &args,
        &[("FLUXPIN_TEST_WRITER_QUEUE_ROWS", Some("2"))],
        Duration::from_secs(20),
    );
    assert_eq!(status.code(), Some(2), "{err}");
    assert!(
        err.contains("FLUXPIN_TEST_WRITER_QUEUE_ROWS = \"2\" refused")
            && err.contains("4 ..= 4096"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
