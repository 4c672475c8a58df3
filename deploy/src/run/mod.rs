//! `sil run`: one or several scenarios, each a plant-sim/fsw pair through the
//! launcher, then its summary, timing and plots; several scenarios also get an
//! overlay.
//!
//! This module owns the run plan (every scenario checked before anything is
//! spawned), the run directory and what `sil run` prints and exits with;
//! [`report`] owns `summary.json`, `timing.csv` and the stdout summary;
//! [`crate::report::nav`] the navigation figures and plots of a run with a filter
//! (shared with the campaign's judge); [`crate::launcher::board`] the
//! processor-in-the-loop pieces (`--fsw-target qemu`): its checks, the firmware, and the
//! bridge and QEMU in the fsw's place.

pub mod report;

use crate::launcher::board::{self, FswTarget};
use crate::launcher::error::{Error, FileOp, IoContext, Result};
use crate::launcher::instance::instance_id;
use crate::launcher::launch::{self, Outcome, Pair, Program, Record, Who};
use crate::launcher::programs::{self, Child};
use crate::launcher::stem;
use crate::report::nav;
use crate::report::plots::{self, RunCurves};
use crate::report::telemetry::Telemetry;
use crate::{EXIT_FAILED, EXIT_INTERRUPTED, EXIT_USAGE};
use interfaces::files::estimate;
use interfaces::scenario::{NavFilterKind, Scenario, TruthModel};
use interfaces::ChildArgs;
use report::SummaryInput;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Files of a run directory that a new run replaces (stale ones would be misread).
const RUN_FILES: [&str; 15] = [
    "telemetry.csv",
    "plant.json",
    "estimate.csv",
    "estimate_rho.svg",
    "estimate_u1.svg",
    "housekeeping.json",
    "timing.csv",
    "summary.json",
    "separation.svg",
    "dipole.svg",
    "plant-sim.log",
    "fsw.log",
    "board.log",
    "board.csv",
    "reference.csv",
];

fn grace() -> Duration {
    std::env::var("FLUXPIN_SIL_GRACE_MS")
        .ok()
        .and_then(|v| v.parse::<u64>().ok())
        .map_or(launch::DEFAULT_GRACE, Duration::from_millis)
}

/// Reads and validates the scenario's `control.gain_file` (relative to the scenario
/// file) against its formation, with the fsw's own checks; Ok when there is none.
fn check_gain_file(path: &Path, s: &Scenario) -> Result<()> {
    let Some(g) = &s.control.gain_file else {
        return Ok(());
    };
    let file = path
        .parent()
        .map_or_else(|| PathBuf::from(g), |d| d.join(g));
    let cfg = fsw_linux::config::controller_config(s).map_err(|e| Error::content(path, "", e))?;
    // The gain file's own errors name the file, the line and the key.
    let gains = fsw_linux::gainfile::read_gain_file(&file, &cfg.params)
        .map_err(|e| Error::content(Path::new(""), "", e))?;
    fsw_core::control::Controller::with_gains(&cfg, gains)
        .map(|_| ())
        .map_err(|e| Error::content(&file, "", e))
}

/// One scenario to run.
struct Planned {
    path: PathBuf,
    name: String,
    scenario: Scenario,
    out_dir: PathBuf,
    /// The firmware to fly it on, in a board run.
    firmware: Option<PathBuf>,
}

/// `sil run SCENARIO... [--out DIR] [--fsw-target host|qemu]`: returns the exit code.
pub fn run_verb(paths: &[PathBuf], out: Option<&Path>, fsw_target: FswTarget) -> i32 {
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
        if fsw_target == FswTarget::Qemu {
            if let Err(e) = board::check_scenario(p, &scenario) {
                eprintln!("sil: {e}");
                return e.exit_code();
            }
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
            firmware: None,
        });
    }
    let plant_exe = programs::find(Child::PlantSim);
    let fsw_exe = programs::find(Child::Fsw);
    let (plant_exe, mut fsw_exe) = match (plant_exe, fsw_exe) {
        (Ok(a), Ok(b)) => (a, b),
        (Err(e), _) | (_, Err(e)) => {
            eprintln!("sil: {e}");
            return EXIT_FAILED;
        }
    };
    // The board: the bridge in the fsw's place, with the firmware of each scenario's
    // formation, all built and checked before anything is spawned.
    if fsw_target == FswTarget::Qemu {
        let firmware: Result<Vec<PathBuf>> = board::bridge_exe(&fsw_exe).and_then(|b| {
            fsw_exe = b;
            plan.iter()
                .map(|p| board::firmware_for(&p.scenario))
                .collect()
        });
        match firmware {
            Ok(f) => plan
                .iter_mut()
                .zip(f)
                .for_each(|(p, f)| p.firmware = Some(f)),
            Err(e) => {
                eprintln!("sil: {e}");
                return e.exit_code();
            }
        }
    }
    launch::install_signal_handlers();

    let multi = plan.len() > 1;
    let mut curves = Vec::new();
    for (i, p) in plan.iter().enumerate() {
        if let Some(sig) = launch::pending_signal() {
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
    let instance = instance_id();
    let args = ChildArgs::new(&p.path, &instance, &p.out_dir);
    let plant = Program::child(Child::PlantSim, plant_exe, &args);
    let mut fsw = Program::child(Child::Fsw, fsw_exe, &args);
    // A board run: QEMU with the firmware is the pair's helper, started after the
    // bridge; the guest waits on its link until the bridge has its end open.
    let mut helpers = Vec::new();
    let mut link = None;
    if let Some(elf) = &p.firmware {
        let (setup, q) = match board::qemu_on_link(elf, &instance, &p.out_dir.join("board.log")) {
            Ok(s) => s,
            Err(e) => {
                eprintln!("sil: {e}");
                return Err(e.exit_code());
            }
        };
        helpers.push(q);
        let (key, path) = setup.bridge_env();
        fsw.name = "fsw-board".into();
        fsw = fsw.env("FLUXPIN_BOARD_ELF", elf).env(key, path);
        link = Some(setup);
    }
    let mut pair = Pair::new(plant, fsw);
    pair.helpers = helpers;
    pair.grace = grace();
    pair.progress = Some(p.name.clone());
    pair.up_line = Some(format!(
        "sil: {} is up on instance {instance}; command it with: sil cmd {instance} ping",
        p.name
    ));
    // The telemetry is read as soon as plant-sim has finished, while the fsw still
    // writes its reports: the two take the cores at the same time, not one by one.
    let (tx, plant_done) = std::sync::mpsc::channel();
    pair.plant_done = Some(tx);
    let tel_path = p.out_dir.join("telemetry.csv");
    let nav = p.scenario.nav.filter == NavFilterKind::Kalman;
    let frozen = p.scenario.truth.model == TruthModel::FrozenImage;
    let (rec, tel) = std::thread::scope(|s| {
        let tel_path = &tel_path;
        let reader = s.spawn(move || {
            plant_done
                .recv()
                .ok()
                .map(|()| Telemetry::read_for_summary_of(tel_path, nav, frozen))
        });
        let rec = launch::run_pair(&pair);
        // No word came (the plant did not finish): the reader ends with nothing.
        pair.plant_done = None;
        (rec, reader.join().ok().flatten())
    });
    if let Some(l) = &link {
        l.remove();
    }
    let at = match (rec.last_t_s, rec.duration_s) {
        (Some(t), Some(d)) => format!(" at t = {t:.1} of {d:.1} s"),
        _ => " before the first progress line".to_string(),
    };
    match &rec.outcome {
        Outcome::Completed => match finish(p, &instance, &rec, tel) {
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
        Outcome::Died { who, name, how } => {
            let (dead, other) = match who {
                Who::Plant => (&pair.plant, &pair.fsw),
                Who::Fsw | Who::Helper(_) => (&pair.fsw, &pair.plant),
            };
            let log = match who {
                Who::Helper(i) => pair.helpers[*i].log_path(),
                _ => dead.log_path(),
            }
            .map(Path::to_path_buf)
            .unwrap_or_default();
            eprintln!(
                "sil: {name} died ({how}){at}; stopped {}; its log: {}",
                other.name,
                log.display()
            );
            for line in tail(&log, 5) {
                eprintln!("sil:   | {line}");
            }
            Err(EXIT_FAILED)
        }
        Outcome::SpawnFailed { name, error, .. } => {
            eprintln!("sil: cannot start {name}: {error}");
            Err(EXIT_FAILED)
        }
        Outcome::Timeout { after_s } => {
            eprintln!(
                "sil: {}: still running after {after_s} s{at}; stopped plant-sim and fsw",
                p.name
            );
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
            if let Ok((_, text)) = finish(p, &instance, &rec, None) {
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

/// Reads the results of a run and writes summary.json, timing.csv and the plots;
/// `tel` is the telemetry when it was read already.
fn finish(
    p: &Planned,
    instance: &str,
    rec: &Record,
    tel: Option<Result<Telemetry>>,
) -> Result<(RunCurves, String)> {
    let tel = match tel {
        // An estimate.csv that the scenario did not announce still gets its join.
        Some(Ok(t))
            if t.numeric.contains_key("seq") || !p.out_dir.join(estimate::FILE_NAME).exists() =>
        {
            t
        }
        Some(Err(e)) => return Err(e),
        _ => Telemetry::read_for_summary_of(
            &p.out_dir.join("telemetry.csv"),
            true,
            p.scenario.truth.model == TruthModel::FrozenImage,
        )?,
    };
    let hk = report::read_housekeeping(&p.out_dir);
    let summary = report::summary(&SummaryInput {
        scenario_path: &p.path,
        scenario_name: &p.name,
        scenario: &p.scenario,
        instance,
        telemetry: &tel,
        housekeeping: hk.as_ref(),
        record: rec,
    });
    let nav = nav::read(&p.out_dir, &tel)?;
    let mut summary = summary;
    if let Some(map) = summary.as_object_mut() {
        for (k, v) in nav::summary_keys(nav.as_ref()) {
            map.insert(k.to_string(), v);
        }
        for (k, v) in report::loop_figures(&p.out_dir, hk.as_ref()) {
            map.insert(k.to_string(), v);
        }
        for (k, v) in report::truth_keys(&p.scenario, &tel) {
            map.insert(k.to_string(), v);
        }
    }
    if let Some(f) = &nav {
        nav::draw(&p.out_dir, &p.name, f)?;
    }
    let path = p.out_dir.join("summary.json");
    let text = serde_json::to_string_pretty(&summary)
        .map_err(|e| Error::failed(path.display().to_string(), e))?
        + "\n";
    std::fs::write(&path, text).at(&path, FileOp::Write)?;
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
