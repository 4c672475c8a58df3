//! [4] the real binaries, as `sil run` launches them: scenario variants, their tuning,
//! their wall times.

use crate::launcher::error::{Error, FileOp, IoContext, Result};
use crate::launcher::instance::instance_id_with;
use crate::launcher::launch::{self, Outcome, Output, Pair, Program, Sched};
use crate::launcher::programs::{self, Child};
use interfaces::files::housekeeping::HousekeepingFile;
use interfaces::files::timing::{self, TimingFile};
use interfaces::scenario::{RunMode, Scenario};
use interfaces::ChildArgs;
use serde_json::{json, Map, Value};
use std::path::Path;
use std::time::Duration;

use super::*;

/// A scenario derived from the far one, as TOML text.
pub(super) fn variant(edit: impl FnOnce(&mut toml::Table)) -> Result<String> {
    let mut t: toml::Table = FAR_SCENARIO.parse().map_err(|e| Error::failed("", e))?;
    edit(&mut t);
    toml::to_string(&t).map_err(|e| Error::failed("", e))
}

pub(super) fn section<'a>(t: &'a mut toml::Table, name: &str) -> &'a mut toml::Table {
    t.entry(name.to_string())
        .or_insert_with(|| toml::Value::Table(toml::Table::new()))
        .as_table_mut()
        .expect("scenario sections are tables")
}

/// What one run of the real binaries left.
pub(super) struct BinRun {
    pub(super) wall_s: f64,
    /// (wait_or_late_ns, cycle_ns) per fsw cycle.
    pub(super) rows: Vec<(f64, f64)>,
    pub(super) hk: HousekeepingFile,
}

/// What the bench changes in the fsw child's scheduling before it starts (real-time variants).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum FswTuning {
    /// As the launcher starts it.
    AsLaunched,
    /// `prctl(PR_SET_TIMERSLACK, 1)`: no 50 us default timer slack on its clock_nanosleep.
    TimerSlack1ns,
    /// SCHED_FIFO priority 10 (implies no timer slack), if the machine allows it.
    Fifo,
    /// As launched, with the scenario's `realtime_policy = "other"` (the SCHED_OTHER
    /// row to hold against cyclictest under SCHED_OTHER).
    PolicyOther,
}

impl FswTuning {
    pub(super) fn name(self) -> &'static str {
        match self {
            FswTuning::AsLaunched => "as launched",
            FswTuning::TimerSlack1ns => "timer slack 1 ns",
            FswTuning::Fifo => "SCHED_FIFO 10",
            FswTuning::PolicyOther => "realtime_policy = \"other\"",
        }
    }

    fn sched(self) -> Sched {
        match self {
            FswTuning::AsLaunched | FswTuning::PolicyOther => Sched::AsLaunched,
            FswTuning::TimerSlack1ns => Sched::TimerSlack1ns,
            FswTuning::Fifo => Sched::Fifo(10),
        }
    }
}

pub(super) fn run_binaries(cx: &Ctx, name: &str, toml_text: &str, wait: &str) -> Result<BinRun> {
    run_binaries_tuned(cx, name, toml_text, wait, FswTuning::AsLaunched)
}

pub(super) fn run_binaries_tuned(
    cx: &Ctx,
    name: &str,
    toml_text: &str,
    wait: &str,
    tuning: FswTuning,
) -> Result<BinRun> {
    let plant_exe = programs::find(Child::PlantSim)?;
    let fsw_exe = programs::find(Child::Fsw)?;
    let dir = cx.dir.join(name);
    std::fs::create_dir_all(&dir).at(&dir, FileOp::Create)?;
    let sc = dir.join("scenario.toml");
    std::fs::write(&sc, toml_text).at(&sc, FileOp::Write)?;
    let parsed = Scenario::from_toml_str(toml_text, name)?;
    let args = ChildArgs::new(&sc, instance_id_with("bench"), &dir);
    let child = |which: Child, exe: &Path| {
        let log = dir.join(format!("{}.log", which.name()));
        Program::child(which, exe, &args)
            .stdout(Output::Null)
            .stderr(Output::Log(log))
            .env("FLUXPIN_WAIT", wait)
            .env("RUST_LOG", "warn")
    };
    let mut pair = Pair::new(
        child(Child::PlantSim, &plant_exe),
        child(Child::Fsw, &fsw_exe).sched(tuning.sched()),
    );
    pair.timeout = Some(Duration::from_secs_f64(
        parsed.run.duration_s.min(600.0) + 60.0,
    ));
    // Fine polling in lockstep, where the pair's wall time is one of the figures; in
    // real time the launcher's own, as `sil run` launches it (a bench process awake
    // every 0.5 ms is load the 1 kHz run would not have).
    if parsed.run.mode == RunMode::Lockstep {
        pair.poll = Duration::from_micros(500);
    }
    pair.interruptible = false;
    let rec = launch::run_pair(&pair);
    let wall_s = rec.wall_s;
    match &rec.outcome {
        Outcome::Completed if rec.fsw_exit == Some(0) => {}
        Outcome::Timeout { after_s } => {
            return Err(Error::failed(
                name,
                format!("the binaries did not finish within {after_s} s"),
            ))
        }
        Outcome::SpawnFailed {
            name: who, error, ..
        } => return Err(Error::failed(format!("cannot start {who}"), error)),
        o => {
            let who = match o {
                Outcome::Died { name, .. } => name.as_str(),
                _ => "fsw",
            };
            return Err(Error::failed(
                name,
                format!(
                    "{who} ended with {:?} (plant-sim {:?}, fsw {:?}); see {}",
                    o,
                    rec.plant_exit,
                    rec.fsw_exit,
                    dir.join(format!("{who}.log")).display()
                ),
            ));
        }
    }
    let rows = TimingFile::read(&dir.join(timing::FILE_NAME))?
        .cycles
        .iter()
        .map(|r| (r.wait_or_late_ns as f64, r.cycle_ns as f64))
        .collect();
    let hk = HousekeepingFile::read(&dir)?;
    Ok(BinRun { wall_s, rows, hk })
}

pub(super) fn binaries(cx: &mut Ctx) {
    let sim_s = cx.cycles as f64 / cx.far.control.rate_hz;
    say(&format!(
        "\n[4] the real plant-sim + fsw binaries, far scenario, {sim_s} s of flight at {} Hz (telemetry, housekeeping and all)",
        cx.far.control.rate_hz
    ));
    let text = match variant(|t| {
        section(t, "run").insert("duration_s".into(), toml::Value::Float(sim_s));
    }) {
        Ok(t) => t,
        Err(e) => {
            say(&format!("  skipped: {e}"));
            return;
        }
    };
    let mut out = Map::new();
    for wait in ["hybrid", "busy", "event"] {
        match run_binaries(cx, &format!("sim-{wait}"), &text, wait) {
            Ok(r) => {
                // Loop time: every fsw cycle (wait + work), less the first wait (start-up).
                let loop_s = r.rows.iter().map(|(w, c)| w + c).sum::<f64>() * 1e-9
                    - r.rows.first().map_or(0.0, |(w, _)| w * 1e-9);
                let per: Vec<f64> = r.rows.iter().skip(1).map(|(w, c)| w + c).collect();
                let d = Dist::of(&per);
                say(&format!(
                    "  FLUXPIN_WAIT={wait:<5}: loop {loop_s:.4} s => sim_speed_x {:.0} (start-up excluded); {:.3} s wall incl. start-up => {:.0} x; cycle {}",
                    sim_s / loop_s,
                    r.wall_s,
                    sim_s / r.wall_s,
                    scaled(&d, 1e-3).line("us")
                ));
                out.insert(
                    wait.into(),
                    json!({"loop_s": loop_s, "wall_s": r.wall_s,
                           "sim_speed_x": sim_s / loop_s,
                           "sim_speed_incl_startup_x": sim_s / r.wall_s,
                           "cycle_ns": d.json()}),
                );
                if wait == "busy" {
                    cx.put("sim_speed_x", json!(sim_s / loop_s));
                    cx.put("sim_speed_incl_startup_x", json!(sim_s / r.wall_s));
                    cx.put("sil_loop_s", json!(loop_s));
                }
                if wait == "hybrid" {
                    cx.put("sim_speed_default_x", json!(sim_s / loop_s));
                }
            }
            Err(e) => {
                say(&format!("  FLUXPIN_WAIT={wait}: skipped: {e}"));
                out.insert(wait.into(), json!({"error": e.to_string()}));
            }
        }
    }
    if !cx.json.contains_key("sim_speed_x") {
        cx.put("sim_speed_x", Value::Null);
    }
    cx.put("sil_binaries", Value::Object(out));
}
