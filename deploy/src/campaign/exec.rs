//! Running a campaign's runs: several at once, each flown in one worker thread
//! ([`FlightLoop::InProcess`], the default, see [`super::inproc`]) or as a
//! plant-sim/fsw pair on a fresh iceoryx2 instance under a wall-clock limit
//! ([`FlightLoop::Ipc`], `--loop ipc`). Both give the same bytes of runs.csv.
//!
//! This module owns the preparation of one run's directory, the worker pool
//! and its progress line (runs done, failures, ETA). Each pair is run by the
//! one launcher ([`crate::launcher::launch::run_pair`]) without a per-run progress
//! line (parallel runs cannot share one), under the campaign's wall timeout.
//!
//! Both children of a pair are started with `FLUXPIN_WAIT=event` unless the user exported
//! a `FLUXPIN_WAIT` (passed through as it is): a campaign runs a pair per core,
//! so every spin takes the core another pair's process is waiting for. Measured
//! on 2 cores (far-200 shard 0/8, 25 runs, 2 workers, load average 9.5-10.5, two
//! alternations): event 180.8 and 183.1 runs/min, hybrid 80.6 and 86.7. Each child runs in its own
//! process group with `PR_SET_PDEATHSIG`, and every way out of a run (done,
//! a child died, the wall timeout, Ctrl-C) ends both groups.
//!
//! Judging a finished run is [`super::judge`].

use super::file::{Campaign, Keep};
use super::inproc;
use super::judge::{died, ended_early, judge, judge_flight};
use super::rng::{key_stream_seed, run_seed, SplitMix64};
use super::rows::RunRow;
use crate::launcher::error::{Error, FileOp, IoContext, Result};
use crate::launcher::instance::instance_id;
use crate::launcher::launch::{self, pending_signal, Outcome, Pair, Program};
use crate::launcher::programs::{self, Child};
use crate::report::nav;
use crate::report::telemetry::Telemetry;
use interfaces::ChildArgs;
use runtime::ipc;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// How often a run's supervisor looks at its children.
const POLL: Duration = Duration::from_millis(5);
/// Time the fsw gets to leave after the plant finished, and SIGTERM to SIGKILL.
const GRACE: Duration = Duration::from_secs(3);

/// The two executables.
#[derive(Debug, Clone)]
pub struct Exes {
    /// plant-sim.
    pub plant: PathBuf,
    /// fsw.
    pub fsw: PathBuf,
}

impl Exes {
    /// Finds both (see [`crate::launcher::programs`]).
    pub fn find() -> Result<Self> {
        Ok(Self {
            plant: programs::find(Child::PlantSim)?,
            fsw: programs::find(Child::Fsw)?,
        })
    }
}

/// How a campaign flies its runs (`sil campaign --loop`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FlightLoop {
    /// The fsw runner and the plant cycle in the worker's thread ([`super::inproc`]);
    /// a run that needs the processes (a UDP ground link) still flies as a pair.
    #[default]
    InProcess,
    /// A plant-sim/fsw pair over iceoryx2 per run, as `sil run` flies it.
    Ipc,
}

impl FlightLoop {
    /// The `--loop` value: `in-process` or `ipc`.
    pub fn as_str(self) -> &'static str {
        match self {
            FlightLoop::InProcess => "in-process",
            FlightLoop::Ipc => "ipc",
        }
    }

    /// The loop named `v`, if any.
    pub fn parse(v: &str) -> Option<Self> {
        [FlightLoop::InProcess, FlightLoop::Ipc]
            .into_iter()
            .find(|l| l.as_str() == v)
    }
}

/// How a pair ended.
#[derive(Debug, Clone, PartialEq)]
enum End {
    Completed,
    Died(String),
    Timeout(f64),
    Interrupted,
}

/// Runs the pair of one run in `dir` (which holds `scenario.toml`) through the launcher.
fn run_pair(exes: &Exes, dir: &Path, timeout: Duration) -> End {
    let args = ChildArgs::new(dir.join("scenario.toml"), instance_id(), dir);
    // Event waits unless exported: a pair per core must not spin on another's core.
    let wait = std::env::var_os(ipc::WAIT_ENV).unwrap_or_else(|| "event".into());
    let child = |which, exe: &Path| Program::child(which, exe, &args).env(ipc::WAIT_ENV, &wait);
    let mut pair = Pair::new(
        child(Child::PlantSim, &exes.plant),
        child(Child::Fsw, &exes.fsw),
    );
    pair.grace = GRACE;
    pair.poll = POLL;
    pair.timeout = Some(timeout);
    match launch::run_pair(&pair).outcome {
        Outcome::Completed => End::Completed,
        Outcome::Died { name, how, .. } => End::Died(format!("{name} {how}")),
        Outcome::SpawnFailed { name, error, .. } => {
            End::Died(format!("cannot start {name}: {error}"))
        }
        Outcome::Timeout { after_s } => End::Timeout(after_s),
        Outcome::Interrupted { .. } => End::Interrupted,
    }
}

/// Prepares, runs and judges run `index` in `dir` (created; emptied first).
pub fn execute(
    c: &Campaign,
    exes: &Exes,
    index: u64,
    dir: &Path,
    keep: Keep,
    how: FlightLoop,
) -> Result<RunRow> {
    let _ = std::fs::remove_dir_all(dir);
    std::fs::create_dir_all(dir).at(dir, FileOp::Create)?;
    let seed = run_seed(c.master_seed, index);
    let run = match c.draw(index) {
        Ok(r) => r,
        Err(e) => {
            let mut row = RunRow::new(index, seed, Vec::new());
            row.outcome = "invalid".into();
            row.reason = e.to_string();
            // The values that could be drawn, for the record; NaN where the draw failed.
            row.values = c
                .dispersions
                .iter()
                .map(|d| {
                    let mut g = SplitMix64::new(key_stream_seed(seed, &d.key));
                    d.dist.sample(&mut g).unwrap_or(f64::NAN)
                })
                .collect();
            return Ok(row);
        }
    };
    let path = dir.join("scenario.toml");
    std::fs::write(&path, &run.text).at(&path, FileOp::Write)?;
    let kept = |row: &RunRow| match keep {
        Keep::All => true,
        Keep::Failed => row.outcome != "ok",
        Keep::None => false,
    };
    let mut row = if how == FlightLoop::InProcess && inproc::flies_in_process(&run.scenario) {
        // Whether a run is kept is known after it flew (its judge): a run that may be
        // kept holds its flight log, which Flight::write writes with the run's files.
        let log_dir = (keep != Keep::None).then_some(dir);
        match inproc::fly(&run.scenario, &path, log_dir) {
            Ok(f) => {
                let tel = Telemetry::from_rows(&f.rows);
                let nav = match &f.estimates {
                    Some(e) => Some(nav::from_estimates(e, &tel)?),
                    None => None,
                };
                let row = judge_flight(c, &run, &tel, nav.as_ref(), f.early.clone());
                if kept(&row) {
                    f.write(dir)
                        .map_err(|e| Error::failed(dir.display().to_string(), e))?;
                }
                row
            }
            // No telemetry to judge (the flight log, if any, up to where it stopped).
            Err(e) => died(c, &run, e.to_string()),
        }
    } else {
        let end = run_pair(exes, dir, Duration::from_secs_f64(c.wall_timeout_s));
        let early = ended_early(dir);
        match &end {
            End::Completed => judge(c, &run, dir, early),
            End::Interrupted => return Err(Error::Interrupted),
            End::Died(why) => {
                let mut r = judge(c, &run, dir, early);
                r.outcome = "died".into();
                r.reason = why.clone();
                r
            }
            End::Timeout(s) => {
                let mut r = judge(c, &run, dir, early);
                r.outcome = "timeout".into();
                r.reason =
                    format!("still running after the wall timeout of {s} s; both children stopped");
                r
            }
        }
    };
    row.reason = row.reason.replace(['\n', '\r'], " ");
    if !kept(&row) {
        let _ = std::fs::remove_dir_all(dir);
    }
    Ok(row)
}

/// Progress of the whole campaign on stderr.
struct Bar {
    total: usize,
    tty: bool,
    started: Instant,
    next_pct: usize,
}

impl Bar {
    fn draw(&mut self, done: usize, failed: usize, last: bool) {
        let el = self.started.elapsed().as_secs_f64();
        let eta = if done > 0 && done < self.total {
            let s = el / done as f64 * (self.total - done) as f64;
            format!("ETA {}m{:02}s", (s / 60.0) as u64, (s % 60.0) as u64)
        } else {
            "ETA --".into()
        };
        let line = format!(
            "campaign: {done}/{} runs done, {failed} failed, {:.0} s elapsed, {eta}",
            self.total, el
        );
        let mut err = std::io::stderr().lock();
        if self.tty {
            let width = 30;
            let fill = (done * width).checked_div(self.total).unwrap_or(width);
            let _ = write!(
                err,
                "\r[{}{}] {line}\x1b[K",
                "#".repeat(fill),
                ".".repeat(width - fill)
            );
            if last {
                let _ = writeln!(err);
            }
            let _ = err.flush();
        } else {
            let pct = (done * 100).checked_div(self.total).unwrap_or(100);
            if pct >= self.next_pct || last {
                let _ = writeln!(err, "{line}");
                while self.next_pct <= pct {
                    self.next_pct += 10;
                }
            }
        }
    }
}

/// Runs `indices` on `jobs` workers into `out/runs/<index>`; rows in index order.
/// Returns Err on Ctrl-C (after stopping every running pair).
pub fn run_all(
    c: &Campaign,
    exes: &Exes,
    indices: &[u64],
    out: &Path,
    jobs: usize,
    keep: Keep,
    how: FlightLoop,
) -> Result<Vec<RunRow>> {
    launch::install_signal_handlers();
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let failed = AtomicUsize::new(0);
    let rows: Mutex<Vec<RunRow>> = Mutex::new(Vec::with_capacity(indices.len()));
    let error: Mutex<Option<Error>> = Mutex::new(None);
    let jobs = jobs.clamp(1, indices.len().max(1));
    let mut bar = Bar {
        total: indices.len(),
        tty: std::io::stderr().is_terminal(),
        started: Instant::now(),
        next_pct: 0,
    };
    let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
    std::thread::scope(|s| {
        for _ in 0..jobs {
            s.spawn(|| loop {
                if stop.load(Ordering::SeqCst) || pending_signal().is_some() {
                    return;
                }
                let i = next.fetch_add(1, Ordering::SeqCst);
                let Some(&index) = indices.get(i) else { return };
                let dir = out.join("runs").join(format!("{index:06}"));
                match execute(c, exes, index, &dir, keep, how) {
                    Ok(row) => {
                        if row.outcome != "ok" {
                            failed.fetch_add(1, Ordering::SeqCst);
                        }
                        rows.lock().unwrap_or_else(|e| e.into_inner()).push(row);
                        done.fetch_add(1, Ordering::SeqCst);
                    }
                    Err(e) => {
                        stop.store(true, Ordering::SeqCst);
                        error
                            .lock()
                            .unwrap_or_else(|e| e.into_inner())
                            .get_or_insert(e.within(format!("run {index}")));
                        return;
                    }
                }
            });
        }
        // The progress line, until every worker is done.
        loop {
            let d = done.load(Ordering::SeqCst);
            if d >= indices.len() || stop.load(Ordering::SeqCst) || pending_signal().is_some() {
                break;
            }
            bar.draw(d, failed.load(Ordering::SeqCst), false);
            std::thread::sleep(Duration::from_millis(250));
        }
    });
    bar.draw(
        done.load(Ordering::SeqCst),
        failed.load(Ordering::SeqCst),
        true,
    );
    if let Some(e) = error.into_inner().unwrap_or_else(|e| e.into_inner()) {
        return Err(e);
    }
    if pending_signal().is_some() {
        return Err(Error::Interrupted);
    }
    let mut rows = rows.into_inner().unwrap_or_else(|e| e.into_inner());
    rows.sort_by_key(|r| r.index);
    Ok(rows)
}
