//! SIL test helpers: find the real binaries, run scenarios through `sil`, read telemetry.
//!
//! Binaries are looked up beside the running test executable (its `deps/`
//! parent is the cargo profile directory, wherever `CARGO_TARGET_DIR` put it),
//! with `FLUXPIN_BIN_DIR` as an override; never a hard-coded `./target`.
//!
//! [`procs`] starts the children through deploy's one launcher.
#![deny(missing_docs)]

pub mod ground;
pub mod procs;

use interfaces::files::telemetry::Table;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::atomic::{AtomicU32, Ordering};

/// Says on the terminal that a test skips and why: `SKIPPED: <reason>`, written to
/// stderr directly (not through `eprintln!`, which the test harness captures and shows
/// only for a failed test), so a `cargo test` user sees it among the results.
pub fn skipped(reason: &str) {
    use std::io::Write;
    let _ = writeln!(std::io::stderr(), "SKIPPED: {reason}");
}

/// The directory holding `sil`, `plant-sim` and `fsw`.
pub fn bin_dir() -> PathBuf {
    if let Ok(d) = std::env::var("FLUXPIN_BIN_DIR") {
        return PathBuf::from(d);
    }
    let exe = std::env::current_exe().expect("the test executable has a path");
    let mut dir = exe.parent().expect("executable directory").to_path_buf();
    if dir.ends_with("deps") {
        dir.pop();
    }
    dir
}

/// Path of a project binary, with a clear message when it was not built.
pub fn bin(name: &str) -> PathBuf {
    let p = bin_dir().join(name);
    assert!(
        p.exists(),
        "{} not found: build the workspace first (`cargo build --release --workspace`, or run the tests with `cargo test --workspace --release`)",
        p.display()
    );
    p
}

/// The repository root.
pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

static N: AtomicU32 = AtomicU32::new(0);

const OUT_PREFIX: &str = "fluxpin-sil-";

/// Removes the output directories of test processes that are gone (their pid no longer
/// in `/proc`): a run of the system tests writes several hundred MB under the temp dir,
/// kept for inspection until the next run, never piling up run after run. A test
/// process still running (another clone's, in parallel) keeps its own.
fn remove_outputs_of_finished_runs() {
    let Ok(entries) = std::fs::read_dir(std::env::temp_dir()) else {
        return;
    };
    let me = std::process::id();
    for e in entries.flatten() {
        let name = e.file_name();
        let Some(pid) = name
            .to_str()
            .and_then(|n| n.strip_prefix(OUT_PREFIX))
            .and_then(|rest| rest.split('-').next())
            .and_then(|p| p.parse::<u32>().ok())
        else {
            continue;
        };
        if pid != me && !Path::new(&format!("/proc/{pid}")).exists() {
            let _ = std::fs::remove_dir_all(e.path());
        }
    }
}

/// A fresh, empty output directory for one test, `<temp>/fluxpin-sil-<pid>-<test>-<n>`;
/// the first call of a process removes those of finished processes.
pub fn out_dir(test: &str) -> PathBuf {
    static CLEANED: std::sync::Once = std::sync::Once::new();
    CLEANED.call_once(remove_outputs_of_finished_runs);
    let n = N.fetch_add(1, Ordering::Relaxed);
    let d = std::env::temp_dir().join(format!("{OUT_PREFIX}{}-{test}-{n}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

/// Writes `text` as a scenario file in `dir` and returns its path.
pub fn write_scenario(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, text).expect("scenario written");
    p
}

/// Runs `sil run SCENARIO --out DIR` with the real binaries.
pub fn sil_run(scenario: &Path, out: &Path) -> Output {
    let o = Command::new(bin("sil"))
        .arg("run")
        .arg(scenario)
        .arg("--out")
        .arg(out)
        .env("FLUXPIN_PLANT_SIM_BIN", bin("plant-sim"))
        .env("FLUXPIN_FSW_BIN", bin("fsw"))
        .output()
        .expect("sil starts");
    if !o.status.success() {
        panic!(
            "sil run {} failed ({}):\nstdout:\n{}\nstderr:\n{}",
            scenario.display(),
            o.status,
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        );
    }
    o
}

/// `sil cmd INSTANCE WORDS...`: its exit code (-1 if killed) and its stdout and stderr.
pub fn sil_cmd(inst: &str, words: &[&str]) -> (i32, String) {
    let o = Command::new(bin("sil"))
        .arg("cmd")
        .arg(inst)
        .args(words)
        .output()
        .expect("sil starts");
    let text = String::from_utf8_lossy(&o.stdout).to_string() + &String::from_utf8_lossy(&o.stderr);
    (o.status.code().unwrap_or(-1), text)
}

/// A telemetry file: columns by header name, read by the file's own reader
/// (`interfaces::files::telemetry::Table`), as `sil` reads it.
pub struct Telemetry {
    /// Column name -> values (every column; NaN where a cell is not a number, so `mode`
    /// is kept apart).
    pub cols: BTreeMap<String, Vec<f64>>,
    /// The `mode` column.
    pub mode: Vec<String>,
    /// Number of rows.
    pub rows: usize,
}

impl Telemetry {
    /// Reads DIR/telemetry.csv (panics, naming the file and what was wrong).
    pub fn read(dir: &Path) -> Telemetry {
        let t = Table::read(&dir.join("telemetry.csv")).unwrap_or_else(|e| panic!("{e}"));
        Telemetry {
            rows: t.rows(),
            cols: t.numeric,
            mode: t.mode,
        }
    }

    /// One numeric column.
    pub fn col(&self, name: &str) -> &[f64] {
        self.cols
            .get(name)
            .map(|v| v.as_slice())
            .unwrap_or_else(|| panic!("no column {name}"))
    }
}

/// Scenario text for the paper's case at `target`, controlled or not, `d_rho_m` offset.
pub fn paper_scenario(target: &str, enabled: bool, d_rho_m: f64, duration_s: f64) -> String {
    format!(
        "[control]\nenabled = {enabled}\ntarget = \"{target}\"\nrate_hz = 10.0\n\n[initial]\nd_rho_m = {d_rho_m}\n\n[coil]\nmodel = \"ideal\"\n\n[run]\nduration_s = {duration_s}\nmode = \"lockstep\"\n"
    )
}
