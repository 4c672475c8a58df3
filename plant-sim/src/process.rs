//! The `plant-sim` process: [`Plant`] on iceoryx2, in lockstep or real time.
//!
//! This module owns the process contract the launcher and the tests rely on.
//!
//! `plant-sim --scenario FILE --instance ID [--out DIR]` (DIR defaults to the
//! current directory) reads the scenario, starts the formation at
//! x0 = x_bar + `[initial]` (x_bar at the `control.target` root of Fig. 4 for
//! `formation.mu_bar_am2`, found with the truth model, see
//! [`equilibria`](crate::equilibria)), publishes [`PlantState`] on the
//! instance, applies [`DipoleCommand`]s and writes `DIR/telemetry.csv`
//! ([`interfaces::files::telemetry`]).
//!
//! Environment: `RUST_LOG` (log filter, default `info`; logs go to stderr),
//! `FLUXPIN_WAIT=hybrid|busy|event` (how the link waits, default `hybrid`;
//! parsed by `interfaces::ipc::WaitMode::from_env`, the fsw's parser too),
//! `FLUXPIN_PLANT_WAIT_FOREVER=1` (lockstep: never give up on a silent fsw),
//! `FLUXPIN_ICEORYX2_CONFIG` (see `interfaces::ipc`).
//!
//! Exit codes: [`EXIT_OK`] 0 the run completed (also when the truth model
//! left its range: that is a result, logged as "run ended early at t = ..."),
//! [`EXIT_RUNTIME`] 1 an IPC or file error during the run, [`EXIT_CONFIG`] 2 a
//! bad command line, scenario or environment, [`EXIT_ANOTHER_PLANT`] 3 another
//! plant holds the instance, [`EXIT_PARAM_MISMATCH`] 4 the fsw flies another
//! parameter set, [`EXIT_PEER_TIMEOUT`] 5 lockstep gave up on a silent fsw,
//! 128 + signal (130 SIGINT, 143 SIGTERM) stopped by a signal. In every case
//! after start-up the telemetry written so far is complete (whole rows,
//! flushed) and a last state with `FLAG_END_OF_RUN` is published.
//!
//! Lockstep: for k in 0..n (n = round(duration_s x rate_hz)) the plant
//! publishes state k (t_ns = k x period_ns, period_ns = round(1e9 / rate_hz)),
//! waits for the command with seq == k, writes telemetry row k, applies the
//! command over [t_k, t_k+1) and integrates. After the last integration it
//! publishes **state n with `FLAG_END_OF_RUN`, which needs no answer** (an
//! answer is accepted and ignored); it then waits up to 2 s (at most
//! `run.lockstep_timeout_s`) for the fsw to leave or answer, and exits. A
//! silent fsw: after `run.lockstep_timeout_s` one warning, then the state is
//! re-sent every timeout (a restarted fsw picks it up and the run resumes),
//! a summary line every 10 timeouts, and after 10 timeouts exit 5 (never with
//! `FLUXPIN_PLANT_WAIT_FOREVER=1`). Simulated time is held meanwhile, so the
//! coil watchdog does not act in lockstep. The plant's side of cycle k (state k,
//! command k applied, row k, integration) is [`PlantCycle::step`], the same code
//! `sil bench` and the in-process tests run; this module adds the waiting.
//!
//! Telemetry row k (lockstep): `t_s` = t_k, the true state at t_k (the one
//! whose measurement command k answered), `mu_cmd_am2` of command k,
//! `mu_applied_am2` and `coil_current_a` of the coil at t_k just after taking
//! command k (ideal coil: the command itself; R-L coil: its continuous
//! current), `mode` of command k, `seq` = k, `watchdog_tripped` 0/1,
//! `fsw_flags` = the command's flags. Rows = cycles for a complete run.
//!
//! Real time: the plant ticks at `plant.sensor_rate_hz` on absolute deadlines
//! (start instant + j x tick, so no drift accumulates; a late tick is caught
//! up at once). Tick j: integrate to simulated time j x tick with the command
//! in force, take the newest command if any (it applies from this tick on; the
//! coil watchdog handles a silent fsw), then publish state j stamped with
//! CLOCK_MONOTONIC nanoseconds (`clock_gettime`, the clock the fsw reads). One
//! telemetry row per control period of simulated time (the first tick at or
//! after each k x period_ns, from t = 0); before the first command `mu_cmd_am2`
//! is NaN and `mode` is `none`. The last tick (j = round(duration_s x
//! sensor_rate_hz)) carries `FLAG_END_OF_RUN`.
//!
//! A run that ends otherwise (truth model out of range, signal, refusal,
//! silent fsw) publishes one more state with `FLAG_END_OF_RUN`: the next
//! `seq`, the plant's current state, stamped (lockstep) with the simulated
//! time of the last good state, which it repeats.
//!
//! SIGINT/SIGTERM: iceoryx2's signal handler (installed at start) records the
//! signal and makes a blocking wait return; the loop checks for it every
//! cycle and every 100 ms of waiting, then flushes the telemetry, publishes an
//! end-of-run state and exits 128 + signal.

use interfaces::child_args::{ChildArgs, Parsed};
use std::ffi::OsString;
use std::fs::File;
use std::io::{self, IsTerminal, Write};
use std::path::Path;
use std::time::{Duration, Instant};

use interfaces::ipc::{self, IpcError, IpcService, PlantLink, WaitMode};
use interfaces::scenario::{RunMode, Scenario};
use interfaces::{DipoleCommand, PlantState};
use tracing::{error, info, warn};

use crate::cycle::{CycleError, PlantCycle};
use crate::error::PlantError;
use interfaces::files::telemetry::{Row, TelemetryWriter};
use interfaces::writer::{Overflow, RecordWriter};

/// The telemetry rows' way off the loop thread: formatted and written by a writer thread.
type TelemetryQueue = RecordWriter<Row, SlowSink>;

/// Rows the telemetry queue holds (~0.4 MB): 4 s at 1 kHz before a stalled disk costs a row.
pub const TELEMETRY_QUEUE_ROWS: usize = 4096;

/// Test hook: a per-row delay of the telemetry writer thread, in microseconds (a slow
/// disk). Read once at start; unset in every normal run.
pub const WRITER_DELAY_ENV: &str = "FLUXPIN_TEST_WRITER_DELAY_US";
/// Test hook: the telemetry queue's length in rows (4 ..= [`TELEMETRY_QUEUE_ROWS`]), so
/// that a short test run can fill it. Unset in every normal run.
pub const WRITER_QUEUE_ENV: &str = "FLUXPIN_TEST_WRITER_QUEUE_ROWS";

/// The run completed (or ended early because the truth model left its range).
pub const EXIT_OK: i32 = 0;
/// An IPC or file error during the run.
pub const EXIT_RUNTIME: i32 = 1;
/// Bad command line, scenario or environment.
pub const EXIT_CONFIG: i32 = 2;
/// Another plant publishes on the instance.
pub const EXIT_ANOTHER_PLANT: i32 = 3;
/// The fsw's commands carry another formation parameter hash.
pub const EXIT_PARAM_MISMATCH: i32 = 4;
/// Lockstep gave up waiting for a silent fsw.
pub const EXIT_PEER_TIMEOUT: i32 = 5;

/// Timeouts of `run.lockstep_timeout_s` after which lockstep gives up (exit 5).
pub const GIVE_UP_TIMEOUTS: u32 = 10;
/// Environment variable: `1` makes lockstep wait for a silent fsw forever.
pub const WAIT_FOREVER_ENV: &str = "FLUXPIN_PLANT_WAIT_FOREVER";
/// Environment variable that selects the link's [`WaitMode`] (parsed by
/// [`WaitMode::from_env`], the same parser the fsw uses).
pub const WAIT_ENV: &str = ipc::WAIT_ENV;
/// Longest time the plant waits after its end-of-run state for the fsw to leave.
pub const END_LINGER: Duration = Duration::from_secs(2);
/// Longest single wait between checks for SIGINT/SIGTERM.
const SIGNAL_POLL: Duration = Duration::from_millis(100);
/// Progress lines per run (about).
const PROGRESS_LINES: u64 = 100;

/// The usage text.
pub const USAGE: &str = "usage: plant-sim --scenario FILE --instance ID [--out DIR]";

/// The command line: the launcher's [`ChildArgs`], read by the one rule both children share.
pub type Args = ChildArgs;

/// Parses the arguments (without the program name); `Ok(None)` for `--help`.
/// plant-sim takes no gain file: `--gains` is refused.
pub fn parse_args(args: impl IntoIterator<Item = OsString>) -> Result<Option<Args>, String> {
    match ChildArgs::parse(args) {
        Ok(Parsed::Help) => Ok(None),
        Ok(Parsed::Run(a)) if a.gains.is_some() => {
            Err("--gains is read by the fsw only; plant-sim takes no gain file".into())
        }
        Ok(Parsed::Run(a)) => Ok(Some(a)),
        Err(e) => Err(e.to_string()),
    }
}

/// The whole process: parses `args`, runs, and returns the exit code.
pub fn main_with_args(args: impl IntoIterator<Item = OsString>) -> i32 {
    let args = match parse_args(args) {
        Ok(Some(a)) => a,
        Ok(None) => {
            println!("{USAGE}");
            return EXIT_OK;
        }
        Err(e) => {
            eprintln!("plant-sim: {e}\n{USAGE}");
            return EXIT_CONFIG;
        }
    };
    let scenario = match Scenario::from_file(&args.scenario) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("plant-sim: {e}");
            return EXIT_CONFIG;
        }
    };
    init_tracing();
    let file = args.scenario.display().to_string();
    let wait_mode = match WaitMode::from_env() {
        Ok(m) => m,
        Err(e) => {
            eprintln!("plant-sim: {e}");
            return EXIT_CONFIG;
        }
    };
    let (cycle, rho0) = match setup(&scenario) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("plant-sim: {file}: {e}");
            return EXIT_CONFIG;
        }
    };
    // Forces iceoryx2's signal handler in now (it is otherwise installed lazily):
    // SIGINT/SIGTERM are then recorded instead of killing the process.
    let _ = iceoryx2_bb_posix::signal::SignalHandler::last_signal();
    ipc::init_iceoryx2_logging();
    let node = match ipc::node(&format!("fluxpin-plant-{}", args.instance)) {
        Ok(n) => n,
        Err(e) => {
            eprintln!("plant-sim: {e}");
            return EXIT_RUNTIME;
        }
    };
    let link = match PlantLink::plant(&node, &args.instance, wait_mode) {
        Ok(l) => l,
        Err(e) => {
            eprintln!("plant-sim: {e}");
            return match e {
                IpcError::AnotherPublisher { .. } => EXIT_ANOTHER_PLANT,
                IpcError::InstanceId { .. } => EXIT_CONFIG,
                _ => EXIT_RUNTIME,
            };
        }
    };
    // Only now (the instance is ours) may the telemetry of a previous run be replaced.
    let tel = match open_telemetry(&args.out) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("plant-sim: {e}");
            return EXIT_RUNTIME;
        }
    };
    // Lockstep pushes back on a slow disk (never a lost row, the same bytes);
    // real time never waits for it and counts what it drops.
    let overflow = match scenario.run.mode {
        RunMode::Lockstep => Overflow::Block,
        RunMode::Realtime => Overflow::Drop,
    };
    let hooks = env_u64(WRITER_DELAY_ENV, 0, 1_000_000)
        .and_then(|d| env_u64(WRITER_QUEUE_ENV, 4, TELEMETRY_QUEUE_ROWS as u64).map(|q| (d, q)));
    let (delay_us, queue_rows) = match hooks {
        Ok((d, q)) => (
            d.unwrap_or(0),
            q.map_or(TELEMETRY_QUEUE_ROWS, |q| q as usize),
        ),
        Err(e) => {
            eprintln!("plant-sim: {e}");
            return EXIT_CONFIG;
        }
    };
    let sink = SlowSink {
        inner: tel,
        delay: Duration::from_micros(delay_us),
    };
    let inline = match std::env::var_os(TELEMETRY_WRITER_ENV) {
        None => false,
        Some(v) if v == "thread" => false,
        Some(v) if v == "inline" => true,
        Some(v) => {
            eprintln!(
                "plant-sim: {TELEMETRY_WRITER_ENV} = {v:?} refused: allowed \"thread\" (the default) or \"inline\""
            );
            return EXIT_CONFIG;
        }
    };
    let tel = if inline {
        TelemetryOut::Inline(sink)
    } else {
        match RecordWriter::spawn("telemetry", queue_rows, overflow, sink) {
            Ok(t) => TelemetryOut::Thread(t),
            Err(e) => {
                eprintln!("plant-sim: cannot start the telemetry writer thread: {e}");
                return EXIT_RUNTIME;
            }
        }
    };
    let mut run = Run::new(scenario, cycle, link, tel, &args.out, wait_mode);
    info!(
        instance = %args.instance,
        scenario = %file,
        mode = ?run.sc.run.mode,
        target = ?run.sc.control.target,
        rho0_m = rho0,
        cycles = run.cycles,
        period_ns = run.cycle.period_ns(),
        param_hash = format_args!("{:#018x}", run.cycle.param_hash()),
        epoch = format_args!("{:#018x}", run.cycle.epoch()),
        wait = ?wait_mode,
        "plant-sim starting"
    );
    let code = match run.sc.run.mode {
        RunMode::Lockstep => run.lockstep(),
        RunMode::Realtime => run.realtime(),
    };
    drop(run);
    drop(node);
    code
}

/// The process's start-up error for a scenario the physics refuses (re-exported
/// from [`cycle`](crate::cycle), where the run's plant is built).
pub use crate::cycle::SetupError;

/// The plant of a validated scenario at t = 0 and rho0 (see [`PlantCycle::setup`]).
pub fn setup(scenario: &Scenario) -> Result<(PlantCycle, f64), SetupError> {
    PlantCycle::setup(scenario)
}

pub use crate::cycle::control_period_ns;

fn init_tracing() {
    use tracing_subscriber::EnvFilter;
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(io::stderr)
        .with_ansi(io::stderr().is_terminal())
        .try_init();
}

/// An optional whole-number environment variable in `lo ..= hi`, refused by name otherwise.
fn env_u64(key: &str, lo: u64, hi: u64) -> Result<Option<u64>, String> {
    let Some(v) = std::env::var_os(key) else {
        return Ok(None);
    };
    match v.to_str().and_then(|s| s.parse::<u64>().ok()) {
        Some(n) if (lo..=hi).contains(&n) => Ok(Some(n)),
        _ => Err(format!(
            "{key} = {v:?} refused: allowed a whole number in {lo} ..= {hi}"
        )),
    }
}

/// Where the loop's telemetry rows go: the writer thread, or (benchmark switch
/// [`TELEMETRY_WRITER_ENV`]`=inline`) formatted and written on the loop thread.
enum TelemetryOut {
    Thread(TelemetryQueue),
    Inline(SlowSink),
}

/// Benchmark switch: `thread` (the default) or `inline`, to measure what the writer
/// thread costs or saves against formatting on the loop thread. Refused by name otherwise.
pub const TELEMETRY_WRITER_ENV: &str = "FLUXPIN_TELEMETRY_WRITER";

/// The telemetry file behind the writer thread, with the test hook's delay per row.
struct SlowSink {
    inner: TelemetryWriter<File>,
    delay: Duration,
}

impl interfaces::writer::RecordSink<Row> for SlowSink {
    fn write(&mut self, r: &Row) -> io::Result<()> {
        if !self.delay.is_zero() {
            std::thread::sleep(self.delay);
        }
        self.inner.write_row(r)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.inner.flush()
    }
}

fn open_telemetry(dir: &Path) -> Result<TelemetryWriter<File>, String> {
    std::fs::create_dir_all(dir)
        .map_err(|e| format!("cannot create the output directory {}: {e}", dir.display()))?;
    let path = dir.join("telemetry.csv");
    File::create(&path)
        .and_then(TelemetryWriter::new)
        .map_err(|e| format!("cannot write {}: {e}", path.display()))
}

/// CLOCK_MONOTONIC, in nanoseconds (the clock the fsw compares real-time stamps with).
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec into the valid, exclusively
    // borrowed `ts`; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    (ts.tv_sec as u64)
        .saturating_mul(1_000_000_000)
        .saturating_add(ts.tv_nsec as u64)
}

/// Why a run stopped before its end.
enum Stop {
    /// SIGINT or SIGTERM (the signal number).
    Signal(i32),
    /// Lockstep: no command for state `seq` for `waited`.
    PeerTimeout { seq: u64, waited: Duration },
    /// The fsw flies another parameter set.
    ParamMismatch { fsw: u64 },
    /// The transport failed.
    Ipc(IpcError),
    /// Writing telemetry failed.
    Io(io::Error),
}

impl From<IpcError> for Stop {
    fn from(e: IpcError) -> Self {
        Stop::Ipc(e)
    }
}

impl From<io::Error> for Stop {
    fn from(e: io::Error) -> Self {
        Stop::Io(e)
    }
}

/// How a run loop ended.
enum End {
    /// All cycles done.
    Complete,
    /// The truth model refused to go on (a result, exit 0).
    Early(PlantError),
    /// Stopped (non-zero exit unless a signal, see [`Stop`]).
    Stopped(Stop),
}

struct Run {
    sc: Scenario,
    /// The plant and its side of a lockstep cycle.
    cycle: PlantCycle,
    /// The fsw at the other end of the link.
    peer: Peer,
    /// None once finished.
    tel: Option<TelemetryOut>,
    /// Where plant.json goes.
    out: std::path::PathBuf,
    wait_mode: WaitMode,
    /// Real time: the scheduling class the loop got (`fifo`/`other`).
    rt_class: Option<&'static str>,
    cycles: u64,
    bad_commands: u64,
    watchdog_was_tripped: bool,
    watchdog_at_safe_logged: bool,
}

/// The link to the fsw and what waiting on it needs (apart from the plant, so that a
/// cycle can wait on the peer while it holds the plant).
struct Peer {
    link: PlantLink<IpcService>,
    /// The last published state (re-sent unchanged while waiting).
    msg: PlantState,
    /// `seq` of the next state to publish (one more than the last published).
    next_seq: u64,
    signal: Option<i32>,
    /// `FLUXPIN_PLANT_WAIT_FOREVER=1`, read once.
    wait_forever: bool,
    stale_or_unanswered: u64,
    /// `run.lockstep_timeout_s`.
    timeout_s: f64,
}

impl Peer {
    /// SIGINT or SIGTERM seen so far (sticky).
    fn poll_signal(&mut self) -> Option<i32> {
        use iceoryx2_bb_posix::signal::{NonFatalFetchableSignal, SignalHandler};
        if self.signal.is_none() {
            match SignalHandler::last_signal() {
                Some(NonFatalFetchableSignal::Interrupt) => self.signal = Some(libc::SIGINT),
                Some(NonFatalFetchableSignal::Terminate) => self.signal = Some(libc::SIGTERM),
                _ => {}
            }
        }
        self.signal
    }

    /// Publishes `s`.
    fn send(&mut self, s: &PlantState) -> Result<(), IpcError> {
        self.msg = *s;
        self.link.send(&self.msg)?;
        self.next_seq = s.seq + 1;
        Ok(())
    }

    /// Waits for the command answering state `k` (lockstep), re-sending the state
    /// every timeout and giving up after [`GIVE_UP_TIMEOUTS`]; `t_s` is the simulated
    /// time held meanwhile, for the log.
    fn wait_command(&mut self, k: u64, t_s: f64) -> Result<DipoleCommand, Stop> {
        let timeout = Duration::from_secs_f64(self.timeout_s);
        let forever = self.wait_forever;
        let first = Instant::now();
        let mut window = first;
        let mut timeouts: u32 = 0;
        loop {
            if let Some(sig) = self.poll_signal() {
                return Err(Stop::Signal(sig));
            }
            let left = timeout.saturating_sub(window.elapsed()).min(SIGNAL_POLL);
            match self.link.recv_matching(left, |c| c.seq == k) {
                Ok(Some(c)) => {
                    if timeouts > 0 {
                        info!(
                            "command for state {k} arrived after {:.3} s: resuming",
                            first.elapsed().as_secs_f64()
                        );
                    }
                    return Ok(c);
                }
                Ok(None) | Err(IpcError::Interrupted { .. }) => {}
                Err(e) => return Err(Stop::Ipc(e)),
            }
            if window.elapsed() < timeout {
                continue;
            }
            timeouts += 1;
            self.stale_or_unanswered += 1;
            let waited = first.elapsed();
            if timeouts == 1 {
                warn!(
                    "no command for state {k} within {} s: fsw dead or slow; holding (simulated time held at t = {t_s} s, state re-sent every {} s)",
                    self.timeout_s, self.timeout_s
                );
            } else if timeouts.is_multiple_of(10) && (forever || timeouts < GIVE_UP_TIMEOUTS) {
                warn!(
                    "still no command for state {k} after {:.1} s ({timeouts} timeouts); holding",
                    waited.as_secs_f64()
                );
            }
            if !forever && timeouts >= GIVE_UP_TIMEOUTS {
                return Err(Stop::PeerTimeout { seq: k, waited });
            }
            // The same state again (not re-measured: noise stays reproducible),
            // so that a restarted fsw gets it.
            self.link.send(&self.msg)?;
            window = Instant::now();
        }
    }

    /// Waits (bounded) for the fsw to leave or to answer the end-of-run state `seq`.
    fn linger(&mut self, seq: u64) {
        let limit = END_LINGER.min(Duration::from_secs_f64(self.timeout_s));
        let start = Instant::now();
        while start.elapsed() < limit && self.link.peer_present() && self.poll_signal().is_none() {
            match self
                .link
                .recv_matching(Duration::from_millis(10), |c| c.seq == seq)
            {
                Ok(Some(_)) => break,
                Ok(None) | Err(IpcError::Interrupted { .. }) => {}
                Err(_) => break,
            }
        }
    }
}

impl Run {
    fn new(
        sc: Scenario,
        cycle: PlantCycle,
        link: PlantLink<IpcService>,
        tel: TelemetryOut,
        out: &Path,
        wait_mode: WaitMode,
    ) -> Self {
        let wall_ns = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64);
        let epoch = (u64::from(std::process::id()) << 32) ^ wall_ns;
        let cycle = cycle.with_epoch(epoch);
        let cycles = (sc.run.duration_s * sc.control.rate_hz).round() as u64;
        let peer = Peer {
            link,
            msg: PlantState {
                param_hash: cycle.param_hash(),
                epoch,
                ..PlantState::default()
            },
            next_seq: 0,
            signal: None,
            wait_forever: std::env::var(WAIT_FOREVER_ENV).is_ok_and(|v| v == "1"),
            stale_or_unanswered: 0,
            timeout_s: sc.run.lockstep_timeout_s,
        };
        Self {
            sc,
            cycle,
            peer,
            tel: Some(tel),
            out: out.to_path_buf(),
            wait_mode,
            rt_class: None,
            cycles,
            bad_commands: 0,
            watchdog_was_tripped: false,
            watchdog_at_safe_logged: false,
        }
    }

    /// Measures and publishes state `seq` stamped `t_ns`.
    fn publish(&mut self, seq: u64, t_ns: u64, extra_flags: u32) -> Result<(), IpcError> {
        let s = self.cycle.state(seq, t_ns, extra_flags);
        self.peer.send(&s)
    }

    /// Counts (and now and then logs) a command the coil driver refused.
    fn note_refused(&mut self, seq: u64, e: &PlantError) {
        self.bad_commands += 1;
        if self.bad_commands == 1 || self.bad_commands.is_multiple_of(100) {
            warn!(
                seq,
                count = self.bad_commands,
                "command refused by the coil driver, holding the previous one: {e}"
            );
        }
    }

    /// Applies `cmd` to the coil at the plant's current time (after the hash check).
    fn apply(&mut self, cmd: &DipoleCommand) -> Result<(), Stop> {
        match self.cycle.apply(cmd) {
            Err(m) => Err(Stop::ParamMismatch { fsw: m.fsw_hash }),
            Ok(Some(e)) => {
                self.note_refused(cmd.seq, &e);
                Ok(())
            }
            Ok(None) => Ok(()),
        }
    }

    fn progress(&self, t_s: f64) {
        let mut out = io::stdout().lock();
        let _ = writeln!(
            out,
            "progress t_s={t_s} duration_s={}",
            self.sc.run.duration_s
        );
        let _ = out.flush();
    }

    fn progress_every(n: u64) -> u64 {
        n.div_ceil(PROGRESS_LINES).max(1)
    }

    fn lockstep(&mut self) -> i32 {
        let n = self.cycles;
        let every = Self::progress_every(n);
        let mut end = End::Complete;
        for k in 0..n {
            let step = (|| -> Result<Option<PlantError>, Stop> {
                if let Some(sig) = self.peer.poll_signal() {
                    return Err(Stop::Signal(sig));
                }
                let t_s = self.cycle.plant().t_ns() as f64 / 1e9;
                let peer = &mut self.peer;
                let done = self
                    .cycle
                    .step(k, |s| {
                        peer.send(s)?;
                        peer.wait_command(k, t_s)
                    })
                    .map_err(|e| match e {
                        CycleError::Answer(stop) => stop,
                        CycleError::ParamMismatch(m) => Stop::ParamMismatch { fsw: m.fsw_hash },
                    })?;
                if let Some(e) = &done.refused {
                    self.note_refused(done.cmd.seq, e);
                }
                self.push_row(done.row)?;
                Ok(done.advanced.err())
            })();
            match step {
                Ok(None) => {}
                Ok(Some(e)) => {
                    end = End::Early(e);
                    break;
                }
                Err(stop) => {
                    end = End::Stopped(stop);
                    break;
                }
            }
            if (k + 1) % every == 0 || k + 1 == n {
                self.progress(self.cycle.plant().t_ns() as f64 / 1e9);
            }
        }
        if n == 0 {
            self.progress(0.0);
        }
        let t_ns = self.cycle.plant().t_ns();
        self.finish(end, t_ns, true)
    }

    fn realtime(&mut self) -> i32 {
        // After the telemetry writer thread started: it stays SCHED_OTHER and unpinned
        // (class and affinity are per thread), so a slow disk never holds a FIFO core.
        match interfaces::rt::prepare(self.sc.run.realtime_policy, interfaces::rt::LoopOf::Plant) {
            Ok(r) => {
                info!("plant-sim {}", r.line());
                for n in &r.notes {
                    warn!("plant-sim real time: {n}");
                }
                self.rt_class = Some(r.class.as_str());
            }
            Err(e) => {
                error!("{e}");
                eprintln!("plant-sim: {e}");
                return EXIT_CONFIG;
            }
        }
        let tick_ns = ((1e9 / self.sc.plant.sensor_rate_hz).round() as u64).max(1);
        let ticks = (self.sc.run.duration_s * self.sc.plant.sensor_rate_hz).round() as u64;
        let every = Self::progress_every(ticks);
        let start = Instant::now();
        let mut next_row_ns = 0u64;
        let mut last_cmd: Option<DipoleCommand> = None;
        let mut commands: u64 = 0;
        let mut end = End::Complete;
        for j in 0..=ticks {
            let t_sim = j * tick_ns;
            let deadline = start + Duration::from_nanos(t_sim);
            let step = (|| -> Result<Option<PlantError>, Stop> {
                loop {
                    if let Some(sig) = self.peer.poll_signal() {
                        return Err(Stop::Signal(sig));
                    }
                    let now = Instant::now();
                    if now >= deadline {
                        break;
                    }
                    std::thread::sleep((deadline - now).min(SIGNAL_POLL));
                }
                if let Err(e) = self.cycle.plant_mut().advance_to(t_sim) {
                    return Ok(Some(e));
                }
                self.log_watchdog();
                match self.peer.link.try_recv_latest() {
                    Ok(Some(c)) => {
                        self.apply(&c)?;
                        last_cmd = Some(c);
                        commands += 1;
                    }
                    Ok(None) | Err(IpcError::Interrupted { .. }) => {}
                    Err(e) => return Err(Stop::Ipc(e)),
                }
                if t_sim >= next_row_ns {
                    let row = self.cycle.row(j, last_cmd.as_ref());
                    self.push_row(row)?;
                    let period_ns = self.cycle.period_ns();
                    while next_row_ns <= t_sim {
                        next_row_ns += period_ns;
                    }
                }
                let end_flag = if j == ticks {
                    PlantState::FLAG_END_OF_RUN
                } else {
                    0
                };
                self.publish(j, monotonic_ns(), end_flag)?;
                Ok(None)
            })();
            match step {
                Ok(None) => {}
                Ok(Some(e)) => {
                    end = End::Early(e);
                    break;
                }
                Err(stop) => {
                    end = End::Stopped(stop);
                    break;
                }
            }
            if j % every == 0 || j == ticks {
                self.progress(t_sim as f64 / 1e9);
            }
        }
        info!(commands, "real-time run: commands received");
        // A complete run's last tick already carried FLAG_END_OF_RUN.
        let publish_end = !matches!(end, End::Complete);
        self.finish(end, monotonic_ns(), publish_end)
    }

    fn log_watchdog(&mut self) {
        let coil = self.cycle.plant().coil();
        let tripped = coil.watchdog_tripped();
        let t_s = self.cycle.plant().t_ns() as f64 / 1e9;
        if tripped != self.watchdog_was_tripped {
            if tripped {
                warn!(
                    "coil watchdog tripped at t = {t_s} s (exact trip {} s): no command since t = {} s, timeout {} s; ramping from {} to the safe dipole {} A m^2 at {} A m^2/s",
                    coil.watchdog_trip_ns() as f64 / 1e9,
                    coil.last_command_ns() as f64 / 1e9,
                    self.sc.coil.watchdog_timeout_s,
                    coil.commanded_am2(),
                    coil.safe_dipole_am2(),
                    self.sc.coil.watchdog_ramp_am2_s
                );
            } else {
                info!("coil watchdog cleared at t = {t_s} s: commands again");
            }
            self.watchdog_was_tripped = tripped;
            self.watchdog_at_safe_logged = false;
        }
        if tripped && !self.watchdog_at_safe_logged && coil.at_safe_dipole() {
            info!(
                "coil at the safe dipole {} A m^2 at t = {t_s} s",
                coil.safe_dipole_am2()
            );
            self.watchdog_at_safe_logged = true;
        }
    }

    /// Hands a telemetry row to the writer thread (lockstep: waits if it is
    /// [`TELEMETRY_QUEUE_ROWS`] behind; real time: drops and counts instead).
    fn push_row(&mut self, row: Row) -> io::Result<()> {
        match self.tel.as_mut() {
            Some(TelemetryOut::Inline(w)) => w.inner.write_row(&row),
            Some(TelemetryOut::Thread(t)) => t.push(row).map(|_| ()).map_err(io::Error::other),
            None => Err(io::Error::other("telemetry already finished")),
        }
    }

    /// Writes `plant.json`: the plant's own figures of the run (telemetry rows
    /// written and dropped, the wait mode, the real-time class), for `sil`'s summary.
    fn write_report(&self, rows: u64, dropped: u64) -> Result<(), String> {
        let path = self.out.join("plant.json");
        let policy = self
            .rt_class
            .map_or_else(|| "null".to_string(), |c| format!("\"{c}\""));
        let text = format!(
            "{{\n  \"telemetry_rows\": {rows},\n  \"telemetry_rows_dropped\": {dropped},\n  \"wait_mode\": \"{}\",\n  \"realtime_policy\": {policy}\n}}\n",
            self.wait_mode
        );
        std::fs::write(&path, text).map_err(|e| format!("cannot write {}: {e}", path.display()))
    }

    /// Flushes, publishes the end-of-run state (the next `seq`, stamped `t_ns`)
    /// if `publish_end`, logs why the run ended, and returns the exit code.
    fn finish(&mut self, end: End, t_ns: u64, publish_end: bool) -> i32 {
        let seq = if publish_end {
            self.peer.next_seq
        } else {
            self.peer.next_seq.saturating_sub(1)
        };
        let t_s = self.cycle.plant().t_ns() as f64 / 1e9;
        // Every queued row written and flushed before the end-of-run state goes out.
        let (rows, dropped, flushed) = match self.tel.take() {
            Some(TelemetryOut::Thread(t)) => {
                let (_, r) = t.finish();
                (r.written, r.dropped, r.error.map_or(Ok(()), Err))
            }
            Some(TelemetryOut::Inline(mut w)) => {
                let f = w.inner.flush();
                (w.inner.rows(), 0, f)
            }
            None => (0, 0, Ok(())),
        };
        if dropped > 0 {
            warn!(
                dropped,
                "telemetry rows dropped: the writer thread fell {TELEMETRY_QUEUE_ROWS} rows behind (real time never waits for the disk)"
            );
        }
        if let Err(e) = self.write_report(rows, dropped) {
            warn!("{e}");
        }
        let published = if publish_end {
            self.publish(seq, t_ns, PlantState::FLAG_END_OF_RUN)
        } else {
            Ok(())
        };
        let code = match &end {
            End::Complete => {
                info!(rows, "run complete at t = {t_s} s");
                EXIT_OK
            }
            End::Early(e) => {
                warn!("run ended early at t = {t_s} s: {e}");
                eprintln!("plant-sim: run ended early at t = {t_s} s: {e}");
                EXIT_OK
            }
            End::Stopped(Stop::Signal(sig)) => {
                let name = if *sig == libc::SIGINT {
                    "SIGINT"
                } else {
                    "SIGTERM"
                };
                warn!("stopped by {name} at t = {t_s} s with {rows} complete telemetry rows");
                128 + sig
            }
            End::Stopped(Stop::PeerTimeout { seq, waited }) => {
                error!(
                    "no command for state {seq} for {:.1} s ({GIVE_UP_TIMEOUTS} x run.lockstep_timeout_s = {} s): giving up at t = {t_s} s with {rows} complete telemetry rows (set {WAIT_FOREVER_ENV}=1 to wait forever)",
                    waited.as_secs_f64(),
                    self.sc.run.lockstep_timeout_s
                );
                EXIT_PEER_TIMEOUT
            }
            End::Stopped(Stop::ParamMismatch { fsw }) => {
                error!(
                    "fsw flies parameter set {fsw:#018x}, plant has {:#018x}: refusing",
                    self.cycle.param_hash()
                );
                EXIT_PARAM_MISMATCH
            }
            End::Stopped(Stop::Ipc(e)) => {
                error!("transport failed at t = {t_s} s: {e}");
                EXIT_RUNTIME
            }
            End::Stopped(Stop::Io(e)) => {
                error!("cannot write telemetry.csv at t = {t_s} s: {e}");
                EXIT_RUNTIME
            }
        };
        if let Err(e) = &published {
            warn!("could not publish the end-of-run state: {e}");
        }
        if self.bad_commands > 0 {
            warn!(
                count = self.bad_commands,
                "commands refused by the coil driver"
            );
        }
        if self.peer.stale_or_unanswered > 0 {
            info!(
                count = self.peer.stale_or_unanswered,
                "lockstep timeouts waiting for the fsw"
            );
        }
        if matches!(end, End::Complete | End::Early(_)) && published.is_ok() {
            self.peer.linger(seq);
        }
        match flushed {
            Ok(()) => code,
            Err(e) => {
                error!("cannot write telemetry.csv: {e}");
                if code == EXIT_OK {
                    EXIT_RUNTIME
                } else {
                    code
                }
            }
        }
    }
}
