//! Spawning, watching and stopping the two children of one run.
//!
//! Each child runs in its own process group (so a terminal's Ctrl-C reaches
//! only `sil`, which then stops the children in order) and, on Linux, with
//! `PR_SET_PDEATHSIG = SIGTERM` (so even a SIGKILLed `sil` leaves nothing
//! behind). Stopping a child signals its whole group, which also ends any
//! helper processes it started.
//!
//! The rules of a run:
//! - plant-sim exits 0: the run is complete; fsw gets `grace` to exit by
//!   itself, then SIGTERM, then SIGKILL after another `grace`.
//! - plant-sim exits otherwise: plant-sim died; fsw is stopped.
//! - fsw exits non-zero or by a signal before plant-sim is done: fsw died;
//!   plant-sim is stopped. fsw exiting 0 first is allowed if plant-sim
//!   follows with 0 within `grace` (the two see the end of run at slightly
//!   different moments); otherwise fsw died (ended early).
//! - SIGINT or SIGTERM to `sil`: both are stopped (SIGTERM, then SIGKILL).

use crate::bins::Child as Which;
use crate::progress::{self, Progress};
use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Write};
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, OnceLock};
use std::time::{Duration, Instant};

/// How often the supervisor looks at the children.
const POLL: Duration = Duration::from_millis(10);

/// What one run needs.
#[derive(Debug, Clone)]
pub struct Request {
    /// Scenario file handed to both children.
    pub scenario: PathBuf,
    /// Fresh instance id (names the IPC services).
    pub instance: String,
    /// Output directory handed to both children (created by the caller).
    pub out_dir: PathBuf,
    /// plant-sim executable.
    pub plant_exe: PathBuf,
    /// fsw executable.
    pub fsw_exe: PathBuf,
    /// Label of the progress line.
    pub label: String,
    /// Grace period between end of run / SIGTERM and the next step.
    pub grace: Duration,
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Outcome {
    /// plant-sim finished the run.
    Completed,
    /// A child died; the other was stopped.
    Died {
        /// Which one.
        who: Which,
        /// How, in words ("exited with code 1", "was killed by signal 9").
        how: String,
    },
    /// A child could not be started; nothing is left running.
    SpawnFailed {
        /// Which one.
        who: Which,
        /// The OS error.
        error: String,
    },
    /// `sil` got SIGINT or SIGTERM; both children were stopped.
    Interrupted {
        /// The signal number.
        signal: i32,
    },
}

/// What happened during a run, for the summary and timing files.
#[derive(Debug, Clone)]
pub struct Record {
    /// How it ended.
    pub outcome: Outcome,
    /// plant-sim's exit code (negative: killed by that signal); `None` if never started.
    pub plant_exit: Option<i32>,
    /// fsw's exit code (negative: killed by that signal); `None` if never started.
    pub fsw_exit: Option<i32>,
    /// fsw did not end by itself after the run and was stopped by `sil`.
    pub fsw_stopped_by_sil: bool,
    /// Wall time from the first spawn to both children gone, in seconds.
    pub wall_s: f64,
    /// Wall time from the first spawn to plant-sim's first progress line, in seconds.
    pub startup_s: Option<f64>,
    /// Last simulated time reported by plant-sim, in seconds.
    pub last_t_s: Option<f64>,
    /// Run duration reported by plant-sim, in seconds.
    pub duration_s: Option<f64>,
    /// Progress lines received.
    pub progress_lines: u64,
}

/// The signal `sil` was asked to stop with (0: none). Set by the handlers.
fn interrupt_flag() -> &'static Arc<AtomicUsize> {
    static FLAG: OnceLock<Arc<AtomicUsize>> = OnceLock::new();
    FLAG.get_or_init(|| {
        let flag = Arc::new(AtomicUsize::new(0));
        for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            // Registration only fails for forbidden signals, never for these two.
            let _ = signal_hook::flag::register_usize(sig, Arc::clone(&flag), sig as usize);
        }
        flag
    })
}

/// Installs the SIGINT/SIGTERM handlers (idempotent).
pub fn install_signal_handlers() {
    let _ = interrupt_flag();
}

/// The pending stop signal, if any.
pub fn pending_signal() -> Option<i32> {
    match interrupt_flag().load(Ordering::SeqCst) {
        0 => None,
        s => Some(s as i32),
    }
}

/// Exit code in the summary's convention: the code, or minus the signal.
pub fn exit_code(s: ExitStatus) -> i32 {
    s.code().unwrap_or_else(|| -s.signal().unwrap_or(0))
}

/// "exited with code 1" / "was killed by signal 9 (SIGKILL)".
pub fn describe(s: ExitStatus) -> String {
    match (s.code(), s.signal()) {
        (Some(c), _) => format!("exited with code {c}"),
        (None, Some(sig)) => format!("was killed by signal {sig}{}", signal_name(sig)),
        _ => "ended".into(),
    }
}

fn signal_name(sig: i32) -> &'static str {
    match sig {
        libc::SIGKILL => " (SIGKILL)",
        libc::SIGTERM => " (SIGTERM)",
        libc::SIGINT => " (SIGINT)",
        libc::SIGSEGV => " (SIGSEGV)",
        libc::SIGABRT => " (SIGABRT)",
        libc::SIGBUS => " (SIGBUS)",
        _ => "",
    }
}

/// A child that leads its own process group: polled, signalled as a group, stopped.
/// Shared by `sil run` and the campaign runner.
pub(crate) struct GroupChild {
    pub(crate) child: Child,
    pub(crate) status: Option<ExitStatus>,
}

impl GroupChild {
    /// Wraps a freshly spawned child (made its group's leader by the spawner).
    pub(crate) fn new(child: Child) -> Self {
        Self {
            child,
            status: None,
        }
    }

    fn pid(&self) -> i32 {
        self.child.id() as i32
    }

    /// The exit status, once the child has exited (never blocks).
    pub(crate) fn poll(&mut self) -> Option<ExitStatus> {
        if self.status.is_none() {
            if let Ok(Some(s)) = self.child.try_wait() {
                self.status = Some(s);
            }
        }
        self.status
    }

    /// Signals the child's process group (the child is its group's leader).
    pub(crate) fn signal_group(&self, sig: i32) {
        // SAFETY: kill(2) has no memory-safety preconditions; a group that is
        // already gone gives ESRCH, which is fine to ignore.
        unsafe {
            libc::kill(-self.pid(), sig);
        }
    }

    /// Waits up to `timeout` for the child to exit.
    pub(crate) fn wait_for(&mut self, timeout: Duration) -> Option<ExitStatus> {
        let until = Instant::now() + timeout;
        loop {
            if let Some(s) = self.poll() {
                return Some(s);
            }
            if Instant::now() >= until {
                return None;
            }
            std::thread::sleep(POLL);
        }
    }

    /// SIGTERM, `grace`, SIGKILL; then sweeps the group of helpers left behind.
    pub(crate) fn stop(&mut self, grace: Duration) -> ExitStatus {
        if self.poll().is_none() {
            self.signal_group(libc::SIGTERM);
            if self.wait_for(grace).is_none() {
                self.signal_group(libc::SIGKILL);
            }
        }
        self.reap()
    }

    /// Waits for the child and ends whatever is left in its group.
    fn reap(&mut self) -> ExitStatus {
        let s = match self.status {
            Some(s) => s,
            None => {
                let s = self
                    .child
                    .wait()
                    .unwrap_or_else(|_| ExitStatus::from_raw(libc::SIGKILL));
                self.status = Some(s);
                s
            }
        };
        self.signal_group(libc::SIGKILL);
        s
    }
}

/// A started child of `sil run`, and which one it is.
struct Proc {
    which: Which,
    proc: GroupChild,
}

impl std::ops::Deref for Proc {
    type Target = GroupChild;
    fn deref(&self) -> &GroupChild {
        &self.proc
    }
}

impl std::ops::DerefMut for Proc {
    fn deref_mut(&mut self) -> &mut GroupChild {
        &mut self.proc
    }
}

fn log_file(path: &Path) -> std::io::Result<File> {
    File::create(path)?;
    OpenOptions::new().append(true).open(path)
}

fn spawn(exe: &Path, req: &Request, stdout: Stdio, log: &File) -> std::io::Result<Child> {
    let mut cmd = Command::new(exe);
    cmd.arg("--scenario")
        .arg(&req.scenario)
        .arg("--instance")
        .arg(&req.instance)
        .arg("--out")
        .arg(&req.out_dir)
        .stdin(Stdio::null())
        .stdout(stdout)
        .stderr(log.try_clone()?)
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
    cmd.spawn()
}

/// Lines from plant-sim's stdout.
enum Line {
    Progress(f64, f64),
}

/// Runs one scenario: both children, progress, stop. Blocks until both are gone.
pub fn run(req: &Request) -> Record {
    install_signal_handlers();
    let started = Instant::now();
    let mut rec = Record {
        outcome: Outcome::Completed,
        plant_exit: None,
        fsw_exit: None,
        fsw_stopped_by_sil: false,
        wall_s: 0.0,
        startup_s: None,
        last_t_s: None,
        duration_s: None,
        progress_lines: 0,
    };
    let logs = (
        log_file(&req.out_dir.join("plant-sim.log")),
        log_file(&req.out_dir.join("fsw.log")),
    );
    let (plant_log, fsw_log) = match logs {
        (Ok(a), Ok(b)) => (a, b),
        (Err(e), _) | (_, Err(e)) => {
            rec.outcome = Outcome::SpawnFailed {
                who: Which::PlantSim,
                error: format!("cannot create the logs in {}: {e}", req.out_dir.display()),
            };
            return rec;
        }
    };

    let mut plant = match spawn(&req.plant_exe, req, Stdio::piped(), &plant_log) {
        Ok(c) => Proc {
            which: Which::PlantSim,
            proc: GroupChild::new(c),
        },
        Err(e) => {
            rec.outcome = Outcome::SpawnFailed {
                who: Which::PlantSim,
                error: format!("{}: {e}", req.plant_exe.display()),
            };
            return rec;
        }
    };
    let fsw_stdout = match fsw_log.try_clone() {
        Ok(f) => Stdio::from(f),
        Err(_) => Stdio::null(),
    };
    let mut fsw = match spawn(&req.fsw_exe, req, fsw_stdout, &fsw_log) {
        Ok(c) => Proc {
            which: Which::Fsw,
            proc: GroupChild::new(c),
        },
        Err(e) => {
            rec.plant_exit = Some(exit_code(plant.stop(req.grace)));
            rec.outcome = Outcome::SpawnFailed {
                who: Which::Fsw,
                error: format!("{}: {e}", req.fsw_exe.display()),
            };
            rec.wall_s = started.elapsed().as_secs_f64();
            return rec;
        }
    };

    // plant-sim's stdout: progress lines to the supervisor, anything else to its log.
    let (tx, rx) = mpsc::channel();
    if let Some(out) = plant.child.stdout.take() {
        let mut log = plant_log.try_clone().ok();
        std::thread::spawn(move || {
            for line in BufReader::new(out).lines().map_while(Result::ok) {
                match progress::parse_line(&line) {
                    Some((t, d)) => {
                        if tx.send(Line::Progress(t, d)).is_err() {
                            return;
                        }
                    }
                    None => {
                        if let Some(f) = log.as_mut() {
                            let _ = writeln!(f, "{line}");
                        }
                    }
                }
            }
        });
    }

    let mut bar = Progress::new(&req.label);
    let on_line = |l: Line, rec: &mut Record, bar: &mut Progress| match l {
        Line::Progress(t, d) => {
            if rec.startup_s.is_none() {
                rec.startup_s = Some(started.elapsed().as_secs_f64());
            }
            rec.progress_lines += 1;
            rec.last_t_s = Some(t);
            rec.duration_s = Some(d);
            bar.update(t, d);
        }
    };

    let outcome = loop {
        while let Ok(l) = rx.try_recv() {
            on_line(l, &mut rec, &mut bar);
        }
        if let Some(sig) = pending_signal() {
            break Outcome::Interrupted { signal: sig };
        }
        let (ps, fs) = (plant.poll(), fsw.poll());
        match (ps, fs) {
            (Some(p), _) if p.success() => break Outcome::Completed,
            (Some(p), _) => {
                break Outcome::Died {
                    who: Which::PlantSim,
                    how: describe(p),
                }
            }
            (None, Some(f)) if !f.success() => {
                break Outcome::Died {
                    who: Which::Fsw,
                    how: describe(f),
                }
            }
            (None, Some(_)) => {
                // fsw said it is done; plant-sim must follow promptly.
                match plant.wait_for(req.grace) {
                    Some(p) if p.success() => break Outcome::Completed,
                    Some(p) => {
                        break Outcome::Died {
                            who: Which::PlantSim,
                            how: describe(p),
                        }
                    }
                    None => {
                        break Outcome::Died {
                            who: Which::Fsw,
                            how: "exited with code 0 before plant-sim finished the run".into(),
                        }
                    }
                }
            }
            (None, None) => std::thread::sleep(POLL),
        }
    };

    match &outcome {
        Outcome::Completed => {
            plant.reap();
            if fsw.wait_for(req.grace).is_none() {
                rec.fsw_stopped_by_sil = true;
            }
            fsw.stop(req.grace);
        }
        Outcome::Died { who, .. } => {
            let (dead, other) = match who {
                Which::PlantSim => (&mut plant, &mut fsw),
                Which::Fsw => (&mut fsw, &mut plant),
            };
            other.stop(req.grace);
            dead.stop(req.grace);
        }
        Outcome::Interrupted { .. } | Outcome::SpawnFailed { .. } => {
            // Both at once, so neither waits on the other's grace period.
            plant.signal_group(libc::SIGTERM);
            fsw.signal_group(libc::SIGTERM);
            plant.stop(req.grace);
            fsw.stop(req.grace);
        }
    }
    // The last progress lines still in the pipe.
    while let Ok(l) = rx.recv_timeout(Duration::from_millis(200)) {
        on_line(l, &mut rec, &mut bar);
    }
    bar.finish();
    debug_assert!(plant.which == Which::PlantSim && fsw.which == Which::Fsw);
    rec.plant_exit = plant.status.map(exit_code);
    rec.fsw_exit = fsw.status.map(exit_code);
    rec.wall_s = started.elapsed().as_secs_f64();
    rec.outcome = outcome;
    rec
}
