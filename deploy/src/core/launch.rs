//! The one launcher: every child process of Fluxpin (plant-sim, fsw, a firmware
//! under an emulator, a bridge, a bench peer) is started here, and a plant-sim/fsw
//! pair is run, watched and stopped here, by `sil run`, the campaign, `sil bench`
//! and the SIL tests alike.
//!
//! This module owns how a process is started ([`Program`], [`spawn`]), how one is
//! watched and stopped ([`GroupChild`]), the rules of a pair ([`Pair`], [`run_pair`]),
//! and `sil`'s own SIGINT/SIGTERM flag.
//!
//! Every child runs in its own process group (so a terminal's Ctrl-C reaches
//! only `sil`, which then stops the children in order) and, on Linux, with
//! `PR_SET_PDEATHSIG = SIGTERM` (so even a SIGKILLed `sil` leaves nothing
//! behind; the signal follows the death of the thread that spawned the child,
//! which is why each pair is spawned and waited on by one thread). Stopping a
//! child signals its whole group, which also ends any helper processes it started.
//!
//! The rules of a pair:
//! - plant-sim exits 0: the run is complete; fsw gets `grace` to exit by
//!   itself, then SIGTERM, then SIGKILL after another `grace`.
//! - plant-sim exits otherwise: plant-sim died; fsw is stopped.
//! - fsw (or a helper) exits non-zero or by a signal before plant-sim is done:
//!   it died; plant-sim is stopped. fsw exiting 0 first is allowed if plant-sim
//!   follows with 0 within `grace` (the two see the end of run at slightly
//!   different moments); otherwise fsw died (ended early).
//! - Still running after the pair's `timeout`: both are stopped (a timeout).
//! - SIGINT or SIGTERM to `sil` (when the pair is [`Pair::interruptible`]):
//!   both are stopped (SIGTERM, then SIGKILL).
//!
//! ```no_run
//! use fluxpin_deploy::core::launch::{run_pair, Outcome, Pair, Program};
//! use fluxpin_deploy::core::programs::Child;
//! use interfaces::ChildArgs;
//! let args = ChildArgs::new("far.toml", "sil-1", "out/far");
//! let pair = Pair::new(
//!     Program::child(Child::PlantSim, "target/release/plant-sim".as_ref(), &args),
//!     Program::child(Child::Fsw, "target/release/fsw".as_ref(), &args),
//! );
//! assert_eq!(run_pair(&pair).outcome, Outcome::Completed);
//! ```

use crate::core::programs::Child as Which;
use crate::core::progress::{self, Progress};
use interfaces::ChildArgs;
use std::ffi::OsString;
use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Write};
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStderr, ChildStdout, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, OnceLock};
use std::time::{Duration, Instant};

/// How often `sil run`'s supervisor looks at the children, by default.
pub const DEFAULT_POLL: Duration = Duration::from_millis(10);

/// How often the supervisor looks once the plant has reported its last progress
/// line (the run is over, the exits are due): a run's end is then seen within a
/// millisecond instead of a whole [`DEFAULT_POLL`] late.
pub const FINAL_POLL: Duration = Duration::from_millis(1);
/// The default grace period between end of run / SIGTERM and the next step.
pub const DEFAULT_GRACE: Duration = Duration::from_secs(5);

/// Where a child's stdout or stderr goes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Output {
    /// `/dev/null`.
    Null,
    /// The same stream as `sil`'s.
    Inherit,
    /// A pipe the caller reads ([`GroupChild::take_stdout`], [`GroupChild::take_stderr`]).
    Piped,
    /// A log file, created empty; stdout and stderr naming the same file share it.
    Log(PathBuf),
}

/// Scheduling a child is given before it execs (inherited across `execve`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sched {
    /// As the launcher's own.
    AsLaunched,
    /// `prctl(PR_SET_TIMERSLACK, 1)`: no 50 us default timer slack on its sleeps.
    TimerSlack1ns,
    /// `SCHED_FIFO` at this priority; the spawn fails if the machine refuses it.
    Fifo(i32),
}

/// A program to start: executable, arguments, environment, output and scheduling.
#[derive(Debug, Clone)]
pub struct Program {
    /// Name in messages and in [`Outcome`] (`plant-sim`, `fsw`, `qemu`, ...).
    pub name: String,
    /// The executable.
    pub exe: PathBuf,
    /// The child command line (`--scenario --instance --out ...`), written by
    /// [`ChildArgs::to_command`], for a plant-sim or fsw.
    pub child_args: Option<ChildArgs>,
    /// Further arguments, after [`Program::child_args`].
    pub args: Vec<OsString>,
    /// Environment set (`Some`) or removed (`None`), over `sil`'s own.
    pub env: Vec<(OsString, Option<OsString>)>,
    /// Where stdout goes.
    pub stdout: Output,
    /// Where stderr goes.
    pub stderr: Output,
    /// Scheduling.
    pub sched: Sched,
}

impl Program {
    /// `exe` with no arguments, output to `/dev/null`, called `name` in messages.
    pub fn new(name: impl Into<String>, exe: impl Into<PathBuf>) -> Self {
        Self {
            name: name.into(),
            exe: exe.into(),
            child_args: None,
            args: Vec::new(),
            env: Vec::new(),
            stdout: Output::Null,
            stderr: Output::Null,
            sched: Sched::AsLaunched,
        }
    }

    /// plant-sim or fsw at `exe` with the child command line `args`; both streams
    /// go to `<out>/<name>.log`.
    pub fn child(which: Which, exe: &Path, args: &ChildArgs) -> Self {
        let log = args.out.join(format!("{}.log", which.name()));
        let mut p = Self::new(which.name(), exe);
        p.child_args = Some(args.clone());
        p.stdout = Output::Log(log.clone());
        p.stderr = Output::Log(log);
        p
    }

    /// Adds an argument.
    pub fn arg(mut self, a: impl Into<OsString>) -> Self {
        self.args.push(a.into());
        self
    }

    /// Adds arguments.
    pub fn args<I: IntoIterator<Item = A>, A: Into<OsString>>(mut self, a: I) -> Self {
        self.args.extend(a.into_iter().map(Into::into));
        self
    }

    /// Sets an environment variable.
    pub fn env(mut self, k: impl Into<OsString>, v: impl Into<OsString>) -> Self {
        self.env.push((k.into(), Some(v.into())));
        self
    }

    /// Removes an environment variable.
    pub fn env_remove(mut self, k: impl Into<OsString>) -> Self {
        self.env.push((k.into(), None));
        self
    }

    /// Sets stdout.
    pub fn stdout(mut self, o: Output) -> Self {
        self.stdout = o;
        self
    }

    /// Sets stderr.
    pub fn stderr(mut self, o: Output) -> Self {
        self.stderr = o;
        self
    }

    /// Sets the scheduling.
    pub fn sched(mut self, s: Sched) -> Self {
        self.sched = s;
        self
    }

    /// The log file this program writes, if any (stderr's, else stdout's).
    pub fn log_path(&self) -> Option<&Path> {
        match (&self.stderr, &self.stdout) {
            (Output::Log(p), _) | (_, Output::Log(p)) => Some(p),
            _ => None,
        }
    }
}

pub use crate::core::error::LaunchError;

fn open_log(path: &Path) -> Result<File, LaunchError> {
    let err = |cause| LaunchError::Log {
        path: path.to_path_buf(),
        cause,
    };
    // Created empty, then appended to: the child and `sil` (forwarding stdout
    // lines) may both write, and neither overwrites the other.
    File::create(path).map_err(err)?;
    OpenOptions::new().append(true).open(path).map_err(err)
}

fn stdio(o: &Output, shared: &mut Option<(PathBuf, File)>) -> Result<Stdio, LaunchError> {
    Ok(match o {
        Output::Null => Stdio::null(),
        Output::Inherit => Stdio::inherit(),
        Output::Piped => Stdio::piped(),
        Output::Log(p) => {
            let f = match shared {
                Some((q, f)) if q == p => f.try_clone().map_err(|cause| LaunchError::Log {
                    path: p.clone(),
                    cause,
                })?,
                _ => {
                    let f = open_log(p)?;
                    let keep = f.try_clone().map_err(|cause| LaunchError::Log {
                        path: p.clone(),
                        cause,
                    })?;
                    *shared = Some((p.clone(), keep));
                    f
                }
            };
            Stdio::from(f)
        }
    })
}

/// Starts `p` as the leader of its own process group, with `PR_SET_PDEATHSIG = SIGTERM`.
pub fn spawn(p: &Program) -> Result<GroupChild, LaunchError> {
    let mut cmd: Command = match &p.child_args {
        Some(a) => a.to_command(&p.exe),
        None => Command::new(&p.exe),
    };
    cmd.args(&p.args);
    for (k, v) in &p.env {
        match v {
            Some(v) => cmd.env(k, v),
            None => cmd.env_remove(k),
        };
    }
    let mut shared = None;
    cmd.stdin(Stdio::null())
        .stdout(stdio(&p.stdout, &mut shared)?)
        .stderr(stdio(&p.stderr, &mut shared)?)
        .process_group(0);
    let sched = p.sched;
    // SAFETY: the closure runs between fork and exec and only calls prctl(2) and
    // sched_setscheduler(2), which are async-signal-safe; `param` lives on the
    // child's stack for the call; nothing of the parent's memory is touched.
    unsafe {
        cmd.pre_exec(move || {
            #[cfg(target_os = "linux")]
            libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
            match sched {
                Sched::AsLaunched => {}
                Sched::TimerSlack1ns => {
                    libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong);
                }
                Sched::Fifo(prio) => {
                    let param = libc::sched_param {
                        sched_priority: prio,
                    };
                    if libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) != 0 {
                        return Err(std::io::Error::last_os_error());
                    }
                }
            }
            Ok(())
        });
    }
    let child = cmd.spawn().map_err(|cause| LaunchError::Spawn {
        exe: p.exe.clone(),
        cause,
    })?;
    Ok(GroupChild::new(child))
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

/// The pending stop signal, if any (installs the handlers on first use).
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

/// A child that leads its own process group: polled, signalled, stopped, reaped.
/// SIGKILLed with its group and reaped on drop if still running.
pub struct GroupChild {
    child: Child,
    status: Option<ExitStatus>,
}

impl GroupChild {
    fn new(child: Child) -> Self {
        Self {
            child,
            status: None,
        }
    }

    /// The process id (also its process group id).
    pub fn pid(&self) -> i32 {
        self.child.id() as i32
    }

    /// The stdout pipe, once, if [`Output::Piped`].
    pub fn take_stdout(&mut self) -> Option<ChildStdout> {
        self.child.stdout.take()
    }

    /// The stderr pipe, once, if [`Output::Piped`].
    pub fn take_stderr(&mut self) -> Option<ChildStderr> {
        self.child.stderr.take()
    }

    /// The exit status, once the child has exited (never blocks).
    pub fn poll(&mut self) -> Option<ExitStatus> {
        if self.status.is_none() {
            if let Ok(Some(s)) = self.child.try_wait() {
                self.status = Some(s);
            }
        }
        self.status
    }

    /// The exit status if known, without looking again.
    pub fn status(&self) -> Option<ExitStatus> {
        self.status
    }

    /// Sends `sig` to the child alone (not yet reaped, so the pid is still ours).
    pub fn signal(&self, sig: i32) {
        if self.status.is_none() {
            // SAFETY: kill(2) has no memory-safety preconditions.
            unsafe {
                libc::kill(self.pid(), sig);
            }
        }
    }

    /// Signals the child's process group (the child is its group's leader).
    pub fn signal_group(&self, sig: i32) {
        // SAFETY: kill(2) has no memory-safety preconditions; a group that is
        // already gone gives ESRCH, which is fine to ignore.
        unsafe {
            libc::kill(-self.pid(), sig);
        }
    }

    /// Waits up to `timeout` for the child to exit.
    pub fn wait_for(&mut self, timeout: Duration) -> Option<ExitStatus> {
        self.wait_for_polling(timeout, Duration::from_millis(2))
    }

    fn wait_for_polling(&mut self, timeout: Duration, poll: Duration) -> Option<ExitStatus> {
        let until = Instant::now() + timeout;
        loop {
            if let Some(s) = self.poll() {
                return Some(s);
            }
            if Instant::now() >= until {
                return None;
            }
            std::thread::sleep(poll);
        }
    }

    /// SIGTERM, `grace`, SIGKILL; then sweeps the group of helpers left behind.
    pub fn stop(&mut self, grace: Duration) -> ExitStatus {
        if self.poll().is_none() {
            self.signal_group(libc::SIGTERM);
            if self.wait_for(grace).is_none() {
                self.signal_group(libc::SIGKILL);
            }
        }
        self.reap()
    }

    /// SIGKILL to the group at once, then reap.
    pub fn kill(&mut self) -> ExitStatus {
        if self.poll().is_none() {
            self.signal_group(libc::SIGKILL);
        }
        self.reap()
    }

    /// Waits for the child and ends whatever is left in its group.
    pub fn reap(&mut self) -> ExitStatus {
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

impl Drop for GroupChild {
    fn drop(&mut self) {
        if self.status.is_none() {
            self.kill();
        }
    }
}

/// A plant-sim/fsw pair to run, and the rules it runs by (module doc).
#[derive(Debug, Clone)]
pub struct Pair {
    /// The plant side.
    pub plant: Program,
    /// The flight side (the fsw, or an emulator running the firmware).
    pub fsw: Program,
    /// Programs started after the two and stopped with them (a bridge); one that
    /// dies fails the run like the fsw.
    pub helpers: Vec<Program>,
    /// Grace period between end of run / SIGTERM and the next step.
    pub grace: Duration,
    /// Wall-clock limit of the whole run.
    pub timeout: Option<Duration>,
    /// How often the children are looked at.
    pub poll: Duration,
    /// Draw the progress line under this label; plant-sim's stdout is then
    /// read for `progress` lines, anything else goes to its log.
    pub progress: Option<String>,
    /// Stop on `sil`'s SIGINT/SIGTERM (installs the handlers). Off, a signal
    /// ends `sil` and PDEATHSIG ends the children.
    pub interruptible: bool,
    /// Told once plant-sim has finished the run (exited with 0), before the fsw is
    /// waited for: its files are complete, and a caller can read them while the fsw
    /// still writes its reports.
    pub plant_done: Option<std::sync::mpsc::Sender<()>>,
}

impl Pair {
    /// The two with the defaults: grace [`DEFAULT_GRACE`], no timeout, poll
    /// [`DEFAULT_POLL`], no progress line, interruptible.
    pub fn new(plant: Program, fsw: Program) -> Self {
        Self {
            plant,
            fsw,
            helpers: Vec::new(),
            grace: DEFAULT_GRACE,
            timeout: None,
            poll: DEFAULT_POLL,
            progress: None,
            interruptible: true,
            plant_done: None,
        }
    }
}

/// Which of a pair's programs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Who {
    /// The plant side.
    Plant,
    /// The flight side.
    Fsw,
    /// Helper `i` of [`Pair::helpers`].
    Helper(usize),
}

/// How a pair ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// plant-sim finished the run.
    Completed,
    /// A child died; the others were stopped.
    Died {
        /// Which one.
        who: Who,
        /// Its name ([`Program::name`]).
        name: String,
        /// How, in words ("exited with code 1", "was killed by signal 9").
        how: String,
    },
    /// A child could not be started; nothing is left running.
    SpawnFailed {
        /// Which one.
        who: Who,
        /// Its name ([`Program::name`]).
        name: String,
        /// What failed.
        error: String,
    },
    /// Still running after [`Pair::timeout`]; all were stopped.
    Timeout {
        /// The limit, in seconds.
        after_s: f64,
    },
    /// `sil` got SIGINT or SIGTERM; all were stopped.
    Interrupted {
        /// The signal number.
        signal: i32,
    },
}

/// What happened during a pair's run, for the summary and timing files.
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
    /// Wall time from the first spawn to every child gone, in seconds.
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

impl Record {
    fn new() -> Self {
        Self {
            outcome: Outcome::Completed,
            plant_exit: None,
            fsw_exit: None,
            fsw_stopped_by_sil: false,
            wall_s: 0.0,
            startup_s: None,
            last_t_s: None,
            duration_s: None,
            progress_lines: 0,
        }
    }
}

/// Forwards plant-sim's stdout: `progress` lines to the supervisor, anything else to `log`.
fn forward_stdout(out: ChildStdout, log: Option<File>) -> mpsc::Receiver<(f64, f64)> {
    let (tx, rx) = mpsc::channel();
    let mut log = log;
    std::thread::spawn(move || {
        for line in BufReader::new(out).lines().map_while(Result::ok) {
            match progress::parse_line(&line) {
                Some(p) => {
                    if tx.send(p).is_err() {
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
    rx
}

/// Runs a pair (module doc): spawns all, watches, stops all. Blocks until every
/// child is gone; nothing it started outlives it.
pub fn run_pair(pair: &Pair) -> Record {
    if pair.interruptible {
        install_signal_handlers();
    }
    let started = Instant::now();
    let mut rec = Record::new();
    let mut plant_prog = pair.plant.clone();
    let tracking = pair.progress.is_some();
    if tracking {
        plant_prog.stdout = Output::Piped;
    }
    let fail = |rec: &mut Record, who: Who, name: &str, e: LaunchError| {
        rec.outcome = Outcome::SpawnFailed {
            who,
            name: name.to_string(),
            error: e.to_string(),
        };
        rec.wall_s = started.elapsed().as_secs_f64();
    };
    let mut plant = match spawn(&plant_prog) {
        Ok(c) => c,
        Err(e) => {
            fail(&mut rec, Who::Plant, &pair.plant.name, e);
            return rec;
        }
    };
    let mut fsw = match spawn(&pair.fsw) {
        Ok(c) => c,
        Err(e) => {
            rec.plant_exit = Some(exit_code(plant.stop(pair.grace)));
            fail(&mut rec, Who::Fsw, &pair.fsw.name, e);
            return rec;
        }
    };
    let mut helpers = Vec::with_capacity(pair.helpers.len());
    for (i, h) in pair.helpers.iter().enumerate() {
        match spawn(h) {
            Ok(c) => helpers.push(c),
            Err(e) => {
                for c in [&mut plant, &mut fsw].into_iter().chain(helpers.iter_mut()) {
                    c.signal_group(libc::SIGTERM);
                }
                rec.plant_exit = Some(exit_code(plant.stop(pair.grace)));
                rec.fsw_exit = Some(exit_code(fsw.stop(pair.grace)));
                for c in &mut helpers {
                    c.stop(pair.grace);
                }
                fail(&mut rec, Who::Helper(i), &h.name, e);
                return rec;
            }
        }
    }

    let rx = match plant.take_stdout() {
        Some(out) if tracking => {
            let log = pair
                .plant
                .log_path()
                .and_then(|p| OpenOptions::new().append(true).open(p).ok());
            Some(forward_stdout(out, log))
        }
        _ => None,
    };
    let mut bar = pair.progress.as_deref().map(Progress::new);
    let on_line = |(t, d): (f64, f64), rec: &mut Record, bar: &mut Option<Progress>| {
        if rec.startup_s.is_none() {
            rec.startup_s = Some(started.elapsed().as_secs_f64());
        }
        rec.progress_lines += 1;
        rec.last_t_s = Some(t);
        rec.duration_s = Some(d);
        if let Some(b) = bar.as_mut() {
            b.update(t, d);
        }
    };
    let died = |who: Who, name: &str, how: String| Outcome::Died {
        who,
        name: name.to_string(),
        how,
    };

    let outcome = loop {
        if let Some(rx) = &rx {
            while let Ok(l) = rx.try_recv() {
                on_line(l, &mut rec, &mut bar);
            }
        }
        if pair.interruptible {
            if let Some(sig) = pending_signal() {
                break Outcome::Interrupted { signal: sig };
            }
        }
        if let Some((i, s)) = helpers
            .iter_mut()
            .enumerate()
            .find_map(|(i, h)| h.poll().filter(|s| !s.success()).map(|s| (i, s)))
        {
            break died(Who::Helper(i), &pair.helpers[i].name, describe(s));
        }
        match (plant.poll(), fsw.poll()) {
            (Some(p), _) if p.success() => break Outcome::Completed,
            (Some(p), _) => break died(Who::Plant, &pair.plant.name, describe(p)),
            (None, Some(f)) if !f.success() => {
                break died(Who::Fsw, &pair.fsw.name, describe(f));
            }
            (None, Some(_)) => {
                // fsw said it is done; plant-sim must follow promptly (and is
                // looked for as often as after its last progress line).
                match plant.wait_for_polling(pair.grace, pair.poll.min(FINAL_POLL)) {
                    Some(p) if p.success() => break Outcome::Completed,
                    Some(p) => break died(Who::Plant, &pair.plant.name, describe(p)),
                    None => {
                        break died(
                            Who::Fsw,
                            &pair.fsw.name,
                            format!(
                                "exited with code 0 before {} finished the run",
                                pair.plant.name
                            ),
                        )
                    }
                }
            }
            (None, None) => {}
        }
        if let Some(limit) = pair.timeout {
            if started.elapsed() >= limit {
                break Outcome::Timeout {
                    after_s: limit.as_secs_f64(),
                };
            }
        }
        let over = rec
            .last_t_s
            .zip(rec.duration_s)
            .is_some_and(|(t, d)| t >= d);
        std::thread::sleep(if over {
            pair.poll.min(FINAL_POLL)
        } else {
            pair.poll
        });
    };

    match &outcome {
        Outcome::Completed => {
            if let Some(tx) = &pair.plant_done {
                // A caller that stopped listening needs no word.
                let _ = tx.send(());
            }
            plant.reap();
            if fsw
                .wait_for_polling(pair.grace, pair.poll.min(FINAL_POLL))
                .is_none()
            {
                rec.fsw_stopped_by_sil = true;
            }
            for h in &mut helpers {
                h.signal_group(libc::SIGTERM);
            }
            fsw.stop(pair.grace);
        }
        Outcome::Died { who, .. } => {
            // The others first, then the dead one's group (its helpers).
            if *who != Who::Fsw {
                fsw.stop(pair.grace);
            }
            if *who != Who::Plant {
                plant.stop(pair.grace);
            }
            for h in &mut helpers {
                h.signal_group(libc::SIGTERM);
            }
        }
        Outcome::Interrupted { .. } | Outcome::SpawnFailed { .. } | Outcome::Timeout { .. } => {
            // All at once, so none waits on another's grace period.
            for c in [&mut plant, &mut fsw].into_iter().chain(helpers.iter_mut()) {
                c.signal_group(libc::SIGTERM);
            }
        }
    }
    for c in [&mut plant, &mut fsw].into_iter().chain(helpers.iter_mut()) {
        c.stop(pair.grace);
    }
    // The last progress lines still in the pipe.
    if let Some(rx) = &rx {
        while let Ok(l) = rx.recv_timeout(Duration::from_millis(200)) {
            on_line(l, &mut rec, &mut bar);
        }
    }
    if let Some(b) = bar.as_mut() {
        b.finish();
    }
    rec.plant_exit = plant.status().map(exit_code);
    rec.fsw_exit = fsw.status().map(exit_code);
    rec.wall_s = started.elapsed().as_secs_f64();
    rec.outcome = outcome;
    rec
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sh(name: &str, script: &str) -> Program {
        Program::new(name, "/bin/sh").args(["-c", script])
    }

    fn pair(plant: &str, fsw: &str) -> Pair {
        let mut p = Pair::new(sh("plant-sim", plant), sh("fsw", fsw));
        p.grace = Duration::from_millis(300);
        p.interruptible = false;
        p
    }

    #[test]
    fn a_completed_pair() {
        let r = run_pair(&pair("exit 0", "sleep 0.05; exit 0"));
        assert_eq!(r.outcome, Outcome::Completed);
        assert_eq!((r.plant_exit, r.fsw_exit), (Some(0), Some(0)));
        assert!(!r.fsw_stopped_by_sil);
    }

    #[test]
    fn a_lingering_fsw_is_stopped_after_the_grace() {
        let r = run_pair(&pair("exit 0", "sleep 30"));
        assert_eq!(r.outcome, Outcome::Completed);
        assert!(r.fsw_stopped_by_sil);
        assert_eq!(r.fsw_exit, Some(-libc::SIGTERM));
        assert!(r.wall_s < 5.0, "{}", r.wall_s);
    }

    #[test]
    fn who_died_and_how() {
        let r = run_pair(&pair("sleep 30", "exit 3"));
        assert_eq!(
            r.outcome,
            Outcome::Died {
                who: Who::Fsw,
                name: "fsw".into(),
                how: "exited with code 3".into()
            }
        );
        assert_eq!(r.plant_exit, Some(-libc::SIGTERM));
        let r = run_pair(&pair("kill -9 $$", "sleep 30"));
        assert!(
            matches!(&r.outcome, Outcome::Died { who: Who::Plant, how, .. } if how.contains("SIGKILL")),
            "{:?}",
            r.outcome
        );
        let r = run_pair(&pair("sleep 30", "exit 0"));
        assert!(
            matches!(&r.outcome, Outcome::Died { who: Who::Fsw, how, .. } if how.contains("before plant-sim finished")),
            "{:?}",
            r.outcome
        );
    }

    #[test]
    fn a_timeout_stops_both_and_their_groups() {
        let dir = tempfile::tempdir().unwrap();
        let pidfile = dir.path().join("grandchild.pid");
        // The fsw leaves a grandchild in its group: stopping the group ends it too.
        let mut p = pair(
            "sleep 30",
            &format!("sleep 30 & echo $! > {}; wait", pidfile.display()),
        );
        p.timeout = Some(Duration::from_millis(300));
        let r = run_pair(&p);
        assert_eq!(r.outcome, Outcome::Timeout { after_s: 0.3 });
        let pid: i32 = std::fs::read_to_string(&pidfile)
            .unwrap()
            .trim()
            .parse()
            .unwrap();
        std::thread::sleep(Duration::from_millis(100));
        // Gone, or a zombie waiting for a reaper (in a container PID 1 may not reap).
        let state = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
        let alive = state
            .rsplit(')')
            .next()
            .and_then(|r| r.split_whitespace().next())
            .is_some_and(|st| st != "Z" && st != "X");
        assert!(!alive, "grandchild {pid} outlived its group: {state}");
    }

    #[test]
    fn spawn_failure_and_progress_lines() {
        // A plant that would run on: the launcher must stop it (SIGTERM) when the fsw
        // cannot start. (A plant that exits at once races the stop: 0 or -15.)
        let mut p = pair("sleep 30", "exit 0");
        p.fsw.exe = "/nonexistent/fsw".into();
        let r = run_pair(&p);
        assert!(
            matches!(&r.outcome, Outcome::SpawnFailed { who: Who::Fsw, error, .. } if error.contains("/nonexistent/fsw")),
            "{:?}",
            r.outcome
        );
        assert_eq!(r.plant_exit, Some(-libc::SIGTERM));
        assert!(r.wall_s < 5.0, "plant stopped after {} s", r.wall_s);

        let dir = tempfile::tempdir().unwrap();
        let log = dir.path().join("plant-sim.log");
        let mut p = pair(
            "echo hello; echo progress t_s=1 duration_s=2; echo progress t_s=2 duration_s=2",
            "exit 0",
        );
        p.plant.stderr = Output::Log(log.clone());
        p.progress = Some("test".into());
        let r = run_pair(&p);
        assert_eq!(r.outcome, Outcome::Completed);
        assert_eq!(r.progress_lines, 2);
        assert_eq!((r.last_t_s, r.duration_s), (Some(2.0), Some(2.0)));
        assert_eq!(std::fs::read_to_string(&log).unwrap(), "hello\n");
    }

    #[test]
    fn a_dying_helper_fails_the_run() {
        let mut p = pair("sleep 30", "sleep 30");
        p.helpers.push(sh("bridge", "exit 4"));
        let r = run_pair(&p);
        assert_eq!(
            r.outcome,
            Outcome::Died {
                who: Who::Helper(0),
                name: "bridge".into(),
                how: "exited with code 4".into()
            }
        );
    }
}
