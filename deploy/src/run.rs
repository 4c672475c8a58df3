//! The verbs put together: `run` (one or several scenarios) and `overlay`.

use crate::bins::{self, Child};
use crate::cli::{self, Command};
use crate::plots::{self, RunCurves};
use crate::report::{self, SummaryInput};
use crate::supervise::{self, Outcome, Record, Request};
use crate::telemetry::Telemetry;
use crate::{EXIT_FAILED, EXIT_INTERRUPTED, EXIT_USAGE};
use interfaces::scenario::Scenario;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::Duration;

/// Files of a run directory that a new run replaces (stale ones would be misread).
const RUN_FILES: [&str; 8] = [
    "telemetry.csv",
    "housekeeping.json",
    "timing.csv",
    "summary.json",
    "separation.svg",
    "dipole.svg",
    "plant-sim.log",
    "fsw.log",
];

/// Default grace period; `FLUXPIN_SIL_GRACE_MS` overrides it.
const DEFAULT_GRACE: Duration = Duration::from_secs(5);

/// Runs `sil` with `args` (without the program name); returns the exit code.
pub fn main_with_args(args: &[String]) -> i32 {
    let cmd = match cli::parse(args) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("sil: {e}");
            return EXIT_USAGE;
        }
    };
    match cmd {
        Command::Help => {
            print!("{}", cli::USAGE);
            0
        }
        Command::Version => {
            println!("sil {}", env!("CARGO_PKG_VERSION"));
            0
        }
        Command::Bench(o) => crate::bench::main_with_opts(&o),
        Command::BenchHelp => {
            print!("{}", crate::bench::USAGE);
            0
        }
        Command::BenchPeer(a) => crate::bench_wire::peer_main(&a),
        Command::Cmd(a) => crate::cmd::cmd_verb(&a),
        Command::Campaign(a) => crate::campaign::campaign_verb(&a),
        Command::CampaignMerge { dirs, out } => crate::campaign::merge_verb(&dirs, &out),
        Command::NotYetImplemented(v) => {
            eprintln!("sil: `{v}` is not yet implemented");
            EXIT_USAGE
        }
        Command::Run { scenarios, out } => run_verb(&scenarios, out.as_deref()),
        Command::Overlay { runs, out } => overlay_verb(&runs, &out),
    }
}

/// A fresh instance id: `sil-<pid>-<counter>-<nanos>`, only `[A-Za-z0-9_-]`, at most 40 chars.
pub fn instance_id() -> String {
    static COUNTER: AtomicU32 = AtomicU32::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() % 1_000_000_000_000);
    let mut id = format!("sil-{}-{n}-{nanos}", std::process::id());
    id.truncate(40);
    id
}

fn grace() -> Duration {
    std::env::var("FLUXPIN_SIL_GRACE_MS")
        .ok()
        .and_then(|v| v.parse::<u64>().ok())
        .map_or(DEFAULT_GRACE, Duration::from_millis)
}

fn stem(p: &Path) -> String {
    p.file_stem().map_or_else(
        || "scenario".to_string(),
        |s| s.to_string_lossy().into_owned(),
    )
}

/// Reads and validates the scenario's `control.gain_file` (relative to the scenario
/// file) against its formation, with the fsw's own checks; Ok when there is none.
fn check_gain_file(path: &Path, s: &Scenario) -> Result<(), String> {
    let Some(g) = &s.control.gain_file else {
        return Ok(());
    };
    let file = path
        .parent()
        .map_or_else(|| PathBuf::from(g), |d| d.join(g));
    let cfg =
        fsw::control::config_from_scenario(s).map_err(|e| format!("{}: {e}", path.display()))?;
    let gains = fsw::gainfile::read_gain_file(&file, &cfg.params)?;
    fsw::control::Controller::with_gains(&cfg, gains)
        .map(|_| ())
        .map_err(|e| format!("{}: {e}", file.display()))
}

/// One scenario to run.
struct Planned {
    path: PathBuf,
    name: String,
    scenario: Scenario,
    out_dir: PathBuf,
}

fn run_verb(paths: &[PathBuf], out: Option<&Path>) -> i32 {
    // Every scenario is checked before anything is spawned.
    let mut plan = Vec::new();
    for p in paths {
        let scenario = match Scenario::from_file(p) {
            Ok(s) => s,
            Err(e) => {
                eprintln!("sil: {e}");
                return EXIT_USAGE;
            }
        };
        // A gain file is refused here too, before anything is spawned, as fsw would refuse it.
        if let Err(e) = check_gain_file(p, &scenario) {
            eprintln!("sil: {e}");
            return EXIT_USAGE;
        }
        let name = stem(p);
        if plan.iter().any(|q: &Planned| q.name == name) {
            eprintln!("sil: two scenarios named `{name}` would write to the same directory");
            return EXIT_USAGE;
        }
        let out_dir = match (paths.len(), out) {
            (1, Some(o)) => o.to_path_buf(),
            (1, None) => Path::new("out").join(&name),
            (_, o) => o.unwrap_or(Path::new("out")).join(&name),
        };
        plan.push(Planned {
            path: p.clone(),
            name,
            scenario,
            out_dir,
        });
    }
    let plant_exe = bins::find(Child::PlantSim);
    let fsw_exe = bins::find(Child::Fsw);
    let (plant_exe, fsw_exe) = match (plant_exe, fsw_exe) {
        (Ok(a), Ok(b)) => (a, b),
        (Err(e), _) | (_, Err(e)) => {
            eprintln!("sil: {e}");
            return EXIT_FAILED;
        }
    };
    supervise::install_signal_handlers();

    let multi = plan.len() > 1;
    let mut curves = Vec::new();
    for (i, p) in plan.iter().enumerate() {
        if let Some(sig) = supervise::pending_signal() {
            eprintln!(
                "sil: interrupted; {} of {} scenarios not run",
                plan.len() - i,
                plan.len()
            );
            return if sig == libc::SIGINT {
                EXIT_INTERRUPTED
            } else {
                128 + sig
            };
        }
        if multi {
            eprintln!("sil: [{}/{}] {}", i + 1, plan.len(), p.path.display());
        }
        match run_one(p, &plant_exe, &fsw_exe) {
            Ok(c) => curves.push(c),
            Err(code) => return code,
        }
    }
    if multi {
        let dir = out.unwrap_or(Path::new("out"));
        if let Err(e) = plots::draw_overlay(dir, &curves) {
            eprintln!("sil: overlay: {e}");
            return EXIT_FAILED;
        }
        println!(
            "overlay of {} runs: {} and {}",
            curves.len(),
            dir.join("separation.svg").display(),
            dir.join("dipole.svg").display()
        );
    }
    0
}

/// Runs one planned scenario; on success the curves for an overlay.
fn run_one(p: &Planned, plant_exe: &Path, fsw_exe: &Path) -> Result<RunCurves, i32> {
    if let Err(e) = std::fs::create_dir_all(&p.out_dir) {
        eprintln!("sil: cannot create {}: {e}", p.out_dir.display());
        return Err(EXIT_FAILED);
    }
    for f in RUN_FILES {
        let _ = std::fs::remove_file(p.out_dir.join(f));
    }
    let req = Request {
        scenario: p.path.clone(),
        instance: instance_id(),
        out_dir: p.out_dir.clone(),
        plant_exe: plant_exe.to_path_buf(),
        fsw_exe: fsw_exe.to_path_buf(),
        label: p.name.clone(),
        grace: grace(),
    };
    let rec = supervise::run(&req);
    let at = match (rec.last_t_s, rec.duration_s) {
        (Some(t), Some(d)) => format!(" at t = {t:.1} of {d:.1} s"),
        _ => " before the first progress line".to_string(),
    };
    match &rec.outcome {
        Outcome::Completed => match finish(p, &req, &rec) {
            Ok((curves, text)) => {
                print!("{text}");
                if let Some(c) = rec.fsw_exit.filter(|c| *c != 0 && !rec.fsw_stopped_by_sil) {
                    eprintln!(
                        "sil: warning: fsw ended with code {c} as the run completed; see {}",
                        p.out_dir.join("fsw.log").display()
                    );
                }
                Ok(curves)
            }
            Err(e) => {
                eprintln!("sil: {}: the run completed but {e}", p.name);
                Err(EXIT_FAILED)
            }
        },
        Outcome::Died { who, how } => {
            let other = match who {
                Child::PlantSim => Child::Fsw,
                Child::Fsw => Child::PlantSim,
            };
            let log = p.out_dir.join(format!("{}.log", who.name()));
            eprintln!(
                "sil: {} died ({how}){at}; stopped {}; its log: {}",
                who.name(),
                other.name(),
                log.display()
            );
            for line in tail(&log, 5) {
                eprintln!("sil:   | {line}");
            }
            Err(EXIT_FAILED)
        }
        Outcome::SpawnFailed { who, error } => {
            eprintln!("sil: cannot start {}: {error}", who.name());
            Err(EXIT_FAILED)
        }
        Outcome::Interrupted { signal } => {
            let name = if *signal == libc::SIGINT {
                "SIGINT"
            } else {
                "SIGTERM"
            };
            eprintln!("sil: interrupted ({name}){at}; stopped plant-sim and fsw");
            // A partial result is still worth keeping, if the telemetry reads.
            if let Ok((_, text)) = finish(p, &req, &rec) {
                print!("{text}");
            }
            Err(if *signal == libc::SIGINT {
                EXIT_INTERRUPTED
            } else {
                128 + signal
            })
        }
    }
}

/// Reads the results of a run and writes summary.json, timing.csv and the plots.
fn finish(p: &Planned, req: &Request, rec: &Record) -> Result<(RunCurves, String), String> {
    let tel = Telemetry::read(&p.out_dir.join("telemetry.csv"))?;
    let hk = report::read_housekeeping(&p.out_dir);
    let summary = report::summary(&SummaryInput {
        scenario_path: &p.path,
        scenario_name: &p.name,
        scenario: &p.scenario,
        instance: &req.instance,
        telemetry: &tel,
        housekeeping: hk.as_ref(),
        record: rec,
    });
    let path = p.out_dir.join("summary.json");
    let text = serde_json::to_string_pretty(&summary).map_err(|e| e.to_string())? + "\n";
    std::fs::write(&path, text).map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    report::write_timing(&p.out_dir, rec)?;
    let r = report::reference(hk.as_ref(), &p.scenario);
    let curves = RunCurves::new(&p.name, &tel, r.rho0_m, r.mu_bar_am2).with_reference(&p.out_dir);
    plots::draw_run(&p.out_dir, &curves)?;
    Ok((curves, report::stdout_text(&summary, &p.out_dir)))
}

/// The last `n` lines of a text file.
fn tail(path: &Path, n: usize) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    lines[lines.len().saturating_sub(n)..]
        .iter()
        .map(|s| s.to_string())
        .collect()
}

fn overlay_verb(runs: &[PathBuf], out: &Path) -> i32 {
    let mut curves = Vec::new();
    for dir in runs {
        let sp = dir.join("summary.json");
        let summary: serde_json::Value = match std::fs::read_to_string(&sp)
            .map_err(|e| e.to_string())
            .and_then(|t| serde_json::from_str(&t).map_err(|e| e.to_string()))
        {
            Ok(v) => v,
            Err(e) => {
                eprintln!(
                    "sil: overlay: {} is not a finished run ({}: {e})",
                    dir.display(),
                    sp.display()
                );
                return EXIT_USAGE;
            }
        };
        let tel = match Telemetry::read(&dir.join("telemetry.csv")) {
            Ok(t) => t,
            Err(e) => {
                eprintln!("sil: overlay: {e}");
                return EXIT_FAILED;
            }
        };
        let name = summary
            .get("scenario_name")
            .and_then(|v| v.as_str())
            .map_or_else(|| stem(dir), str::to_string);
        let f = |k: &str| summary.get(k).and_then(|v| v.as_f64()).unwrap_or(f64::NAN);
        curves.push(RunCurves::new(&name, &tel, f("rho0_m"), f("mu_bar_am2")));
    }
    if let Err(e) = std::fs::create_dir_all(out) {
        eprintln!("sil: overlay: cannot create {}: {e}", out.display());
        return EXIT_FAILED;
    }
    if let Err(e) = plots::draw_overlay(out, &curves) {
        eprintln!("sil: overlay: {e}");
        return EXIT_FAILED;
    }
    println!(
        "overlay of {} runs: {} and {}",
        curves.len(),
        out.join("separation.svg").display(),
        out.join("dipole.svg").display()
    );
    0
}

#[cfg(test)]
mod tests {
    #[test]
    fn instance_ids_are_fresh_and_clean() {
        let a = super::instance_id();
        let b = super::instance_id();
        assert_ne!(a, b);
        for id in [a, b] {
            assert!(id.len() <= 40, "{id}");
            assert!(
                id.chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-'),
                "{id}"
            );
        }
    }
}
