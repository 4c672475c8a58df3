//! Running a campaign's pairs: one plant-sim/fsw pair per run, on a fresh
//! iceoryx2 instance, several pairs at once, each under a wall-clock limit.
//!
//! This module owns the campaign's own small supervisor (the `sil run`
//! supervisor draws a progress line per run, which a campaign of parallel
//! runs cannot use), the judgement of one run from its telemetry, and the
//! worker pool with its progress line (runs done, failures, ETA).
//!
//! Both children are started with `FLUXPIN_WAIT=event`: they block on
//! iceoryx2 events between lockstep steps instead of spinning, so that more
//! pairs than cores never starve each other. Each child runs in its own
//! process group with `PR_SET_PDEATHSIG`, and every way out of a run (done,
//! a child died, the wall timeout, Ctrl-C) ends both groups.
//!
//! # Judging a run (the `outcome` column of runs.csv)
//!
//! In order of precedence: `timeout` (still running after
//! `campaign.wall_timeout_s`), `died` (a child exited non-zero or by a
//! signal), `invalid` (the drawn scenario was refused), `contact` (the truth
//! surface separation reached 0), `beyond_s_max` (it passed `s_max_m`),
//! `ended_early` (the truth model left its range otherwise), `not_settled`
//! (|rho - rho_target| left the `settle_band_m` within the last
//! `settle_window_s`), else `ok`. Separations use the truth radii.
//! `settle_time_s` is the first time after which |rho - rho_target| stays
//! within the band to the end of the run.

use crate::bins::{self, Child as Which};
use crate::campaign::{truth_target_rho_m, Campaign, DrawnRun, Keep};
use crate::campaign_results::RunRow;
use crate::supervise::{describe, pending_signal};
use crate::telemetry::Telemetry;
use std::fs::File;
use std::io::{IsTerminal, Write};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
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
    /// Finds both (see [`crate::bins`]).
    pub fn find() -> Result<Self, String> {
        Ok(Self {
            plant: bins::find(Which::PlantSim)?,
            fsw: bins::find(Which::Fsw)?,
        })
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

type Proc = crate::supervise::GroupChild;

fn spawn(
    exe: &Path,
    scenario: &Path,
    instance: &str,
    dir: &Path,
    log: &Path,
) -> Result<Proc, String> {
    let f = File::create(log).map_err(|e| format!("cannot create {}: {e}", log.display()))?;
    let f2 = f.try_clone().map_err(|e| e.to_string())?;
    let mut cmd = Command::new(exe);
    cmd.arg("--scenario")
        .arg(scenario)
        .arg("--instance")
        .arg(instance)
        .arg("--out")
        .arg(dir)
        .env("FLUXPIN_WAIT", "event")
        .stdin(Stdio::null())
        .stdout(f)
        .stderr(f2)
        .process_group(0);
    #[cfg(target_os = "linux")]
    // SAFETY: the closure runs between fork and exec and only calls prctl(2),
    // which is async-signal-safe; it touches no memory of the parent.
    unsafe {
        cmd.pre_exec(|| {
            libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
            Ok(())
        });
    }
    let child = cmd
        .spawn()
        .map_err(|e| format!("cannot start {}: {e}", exe.display()))?;
    Ok(Proc::new(child))
}

/// Runs the pair of one run in `dir` (which holds `scenario.toml`).
fn run_pair(exes: &Exes, dir: &Path, timeout: Duration) -> End {
    let scenario = dir.join("scenario.toml");
    let instance = crate::run::instance_id();
    let started = Instant::now();
    let mut plant = match spawn(
        &exes.plant,
        &scenario,
        &instance,
        dir,
        &dir.join("plant-sim.log"),
    ) {
        Ok(p) => p,
        Err(e) => return End::Died(format!("plant-sim: {e}")),
    };
    let mut fsw = match spawn(&exes.fsw, &scenario, &instance, dir, &dir.join("fsw.log")) {
        Ok(p) => p,
        Err(e) => {
            plant.stop(GRACE);
            return End::Died(format!("fsw: {e}"));
        }
    };
    let end = loop {
        if pending_signal().is_some() {
            break End::Interrupted;
        }
        match (plant.poll(), fsw.poll()) {
            (Some(p), _) if p.success() => break End::Completed,
            (Some(p), _) => break End::Died(format!("plant-sim {}", describe(p))),
            (None, Some(f)) if !f.success() => break End::Died(format!("fsw {}", describe(f))),
            (None, Some(_)) => match plant.wait_for(GRACE) {
                Some(p) if p.success() => break End::Completed,
                Some(p) => break End::Died(format!("plant-sim {}", describe(p))),
                None => {
                    break End::Died(
                        "fsw exited with code 0 before plant-sim finished the run".into(),
                    )
                }
            },
            (None, None) => {}
        }
        if started.elapsed() >= timeout {
            break End::Timeout(timeout.as_secs_f64());
        }
        std::thread::sleep(POLL);
    };
    if end == End::Completed {
        // The run is complete; an fsw that does not leave in time is stopped, not a failure.
        let _ = fsw.wait_for(GRACE);
    }
    // Both at once, so neither waits on the other's grace period.
    plant.signal_group(libc::SIGTERM);
    fsw.signal_group(libc::SIGTERM);
    plant.stop(GRACE);
    fsw.stop(GRACE);
    end
}

/// The reason the plant gave for ending early (its log line), if any.
fn ended_early(dir: &Path) -> Option<String> {
    let log = std::fs::read_to_string(dir.join("plant-sim.log")).ok()?;
    log.lines().find_map(|l| {
        l.split_once("plant-sim: run ended early at ")
            .map(|(_, r)| r.to_string())
    })
}

/// Judges a finished run from its telemetry (module doc).
pub fn judge(c: &Campaign, run: &DrawnRun, dir: &Path) -> RunRow {
    let mut row = RunRow::new(run.index, run.seed, run.values.clone());
    let s = &run.scenario;
    let truth = s.truth_params();
    row.rho_target_m = c.target_rho_m();
    row.rho_truth_eq_m = truth_target_rho_m(&truth, s.control.target);
    let tel = match Telemetry::read(&dir.join("telemetry.csv")) {
        Ok(t) => t,
        Err(e) => {
            row.outcome = "died".into();
            row.reason = format!("no telemetry: {e}");
            return row;
        }
    };
    let t = tel.col("t_s");
    let rho = tel.col("rho_m");
    let contact = truth.contact_rho_m();
    let st = tel.stats(s.formation.mu_bar_am2);
    row.final_rho_m = st.final_rho_m;
    row.max_abs_mu_minus_mu_bar_am2 = st.max_abs_mu_applied_dev_am2;
    row.min_surface_separation_m = st.min_rho_m - contact;
    row.max_surface_separation_m = rho
        .iter()
        .filter(|r| r.is_finite())
        .fold(f64::NAN, |a, &r| a.max(r))
        - contact;
    row.mode_changes = Some(st.mode_changes);
    row.sim_end_s = st.t_last_s;
    let band = c.success.settle_band_m;
    let outside = rho
        .iter()
        .rposition(|r| !(r.is_finite() && (r - row.rho_target_m).abs() <= band));
    row.settle_time_s = match outside {
        None => t.first().copied().unwrap_or(f64::NAN),
        Some(i) if i + 1 < t.len() => t[i + 1],
        Some(_) => f64::NAN,
    };
    let period_s = 1.0 / s.control.rate_hz;
    let early = ended_early(dir);
    let complete = st.t_last_s >= s.run.duration_s - 1.5 * period_s;
    let (outcome, reason) = if row.min_surface_separation_m <= 0.0
        || early.as_deref().is_some_and(|r| r.contains("contact"))
    {
        (
            "contact",
            early.unwrap_or_else(|| "surface separation reached 0".into()),
        )
    } else if row.max_surface_separation_m > truth.s_max_m
        || early.as_deref().is_some_and(|r| r.contains("s_max_m"))
    {
        (
            "beyond_s_max",
            early.unwrap_or_else(|| "surface separation passed s_max_m".into()),
        )
    } else if let Some(r) = early {
        ("ended_early", r)
    } else if !complete {
        (
            "ended_early",
            format!(
                "telemetry ends at t = {} s of {} s",
                st.t_last_s, s.run.duration_s
            ),
        )
    } else if !(row.settle_time_s.is_finite()
        && st.t_last_s - row.settle_time_s >= c.success.settle_window_s)
    {
        (
            "not_settled",
            format!(
                "|rho - rho_target| <= {band} m held only from t = {} s (needs the last {} s)",
                row.settle_time_s, c.success.settle_window_s
            ),
        )
    } else {
        ("ok", String::new())
    };
    row.outcome = outcome.into();
    row.reason = reason;
    row
}

/// Prepares, runs and judges run `index` in `dir` (created; emptied first).
pub fn execute(
    c: &Campaign,
    exes: &Exes,
    index: u64,
    dir: &Path,
    keep: Keep,
) -> Result<RunRow, String> {
    let _ = std::fs::remove_dir_all(dir);
    std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let seed = crate::campaign::run_seed(c.master_seed, index);
    let run = match c.draw(index) {
        Ok(r) => r,
        Err(e) => {
            let mut row = RunRow::new(index, seed, Vec::new());
            row.outcome = "invalid".into();
            row.reason = e;
            // The values that could be drawn, for the record; NaN where the draw failed.
            row.values = c
                .dispersions
                .iter()
                .map(|d| {
                    let mut g = crate::campaign::SplitMix64::new(crate::campaign::key_stream_seed(
                        seed, &d.key,
                    ));
                    d.dist.sample(&mut g).unwrap_or(f64::NAN)
                })
                .collect();
            return Ok(row);
        }
    };
    let path = dir.join("scenario.toml");
    std::fs::write(&path, &run.text)
        .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    let end = run_pair(exes, dir, Duration::from_secs_f64(c.wall_timeout_s));
    let mut row = match &end {
        End::Completed => judge(c, &run, dir),
        End::Interrupted => return Err("interrupted".into()),
        End::Died(why) => {
            let mut r = judge(c, &run, dir);
            r.outcome = "died".into();
            r.reason = why.clone();
            r
        }
        End::Timeout(s) => {
            let mut r = judge(c, &run, dir);
            r.outcome = "timeout".into();
            r.reason =
                format!("still running after the wall timeout of {s} s; both children stopped");
            r
        }
    };
    row.reason = row.reason.replace(['\n', '\r'], " ");
    let drop = match keep {
        Keep::All => false,
        Keep::Failed => row.outcome == "ok",
        Keep::None => true,
    };
    if drop {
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
) -> Result<Vec<RunRow>, String> {
    crate::supervise::install_signal_handlers();
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let failed = AtomicUsize::new(0);
    let rows: Mutex<Vec<RunRow>> = Mutex::new(Vec::with_capacity(indices.len()));
    let error: Mutex<Option<String>> = Mutex::new(None);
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
                match execute(c, exes, index, &dir, keep) {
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
                            .get_or_insert(format!("run {index}: {e}"));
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
        return Err("interrupted".into());
    }
    let mut rows = rows.into_inner().unwrap_or_else(|e| e.into_inner());
    rows.sort_by_key(|r| r.index);
    Ok(rows)
}
