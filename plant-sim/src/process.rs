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
//! `FLUXPIN_WAIT=busy|event` (how the link waits, default `event`),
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
//! coil watchdog does not act in lockstep.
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
use interfaces::scenario::{CoilModel, RunMode, Scenario};
use interfaces::{DipoleCommand, PlantState};
use tracing::{error, info, warn};

use crate::equilibria;
use crate::error::PlantError;
use crate::plant::Plant;
use interfaces::files::telemetry::{Row, TelemetryWriter};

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
/// Environment variable: `busy` or `event` (default) selects the link's [`WaitMode`].
pub const WAIT_ENV: &str = "FLUXPIN_WAIT";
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
    let wait_mode = match std::env::var(WAIT_ENV).as_deref() {
        Err(_) | Ok("") | Ok("event") => WaitMode::Event,
        Ok("busy") => WaitMode::BusyPoll,
        Ok(other) => {
            eprintln!("plant-sim: {WAIT_ENV} = {other:?} refused: allowed \"busy\" or \"event\"");
            return EXIT_CONFIG;
        }
    };
    let Setup {
        plant,
        rho0_m: rho0,
    } = match setup(&scenario) {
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
    let mut run = Run::new(scenario, plant, link, tel);
    info!(
        instance = %args.instance,
        scenario = %file,
        mode = ?run.sc.run.mode,
        target = ?run.sc.control.target,
        rho0_m = rho0,
        cycles = run.cycles,
        period_ns = run.period_ns,
        param_hash = format_args!("{:#018x}", run.param_hash),
        epoch = format_args!("{:#018x}", run.msg.epoch),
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

/// What the process builds from a scenario before it touches iceoryx2.
#[derive(Debug)]
pub struct Setup {
    /// The plant at t = 0, flying the truth (dispersed) parameters.
    pub plant: Plant,
    /// The target equilibrium separation rho0, in metres.
    pub rho0_m: f64,
}

/// Why [`setup`] refused a (valid) scenario: physics, never a range (the scenario's
/// `validate` is the only range table).
#[derive(Debug, Clone, PartialEq)]
pub enum SetupError {
    /// No initial state: no equilibrium of the truth model, or its parameters refused.
    Initial(equilibria::InitialStateError),
    /// The plant refused the initial state (outside the model's domain).
    Plant {
        /// The initial state, [theta1, theta2, rho, u1, u2, u3] (boxed: keeps the
        /// error small).
        x0: Box<[f64; 6]>,
        /// Why.
        error: PlantError,
    },
}

impl std::fmt::Display for SetupError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SetupError::Initial(e) => write!(f, "{e}"),
            SetupError::Plant { x0, error } => {
                write!(f, "initial state x0 = {x0:?} refused: {error}")
            }
        }
    }
}

impl std::error::Error for SetupError {}

/// The plant of a validated scenario at t = 0: x0 = x_bar + `[initial]`, x_bar at
/// the nominal target root as the FSW believes it; the plant flies the truth
/// (dispersed) parameters.
pub fn setup(scenario: &Scenario) -> Result<Setup, SetupError> {
    let (x0, rho0_m) = equilibria::initial_state(scenario).map_err(SetupError::Initial)?;
    let plant = Plant::new(
        scenario.truth_params(),
        &scenario.coil,
        &scenario.sensor,
        &scenario.plant,
        scenario.run.seed,
        x0,
    )
    // The truth's held acceleration, one draw per control period (the command's hold).
    .and_then(|p| {
        p.with_disturbance(
            scenario.truth.accel_noise_m_s2,
            control_period_ns(scenario),
            scenario.run.seed,
        )
    })
    .map_err(|error| SetupError::Plant {
        x0: Box::new(x0),
        error,
    })?;
    Ok(Setup { plant, rho0_m })
}

/// The control period of a scenario, in ns: `round(1e9 / control.rate_hz)`, at least 1
/// (the lockstep step and the hold of the truth's random acceleration alike).
pub fn control_period_ns(sc: &Scenario) -> u64 {
    ((1e9 / sc.control.rate_hz).round() as u64).max(1)
}

fn init_tracing() {
    use tracing_subscriber::EnvFilter;
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(io::stderr)
        .with_ansi(io::stderr().is_terminal())
        .try_init();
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
    plant: Plant,
    link: PlantLink<IpcService>,
    tel: TelemetryWriter<File>,
    /// The last published state (re-sent unchanged while waiting).
    msg: PlantState,
    param_hash: u64,
    period_ns: u64,
    cycles: u64,
    signal: Option<i32>,
    /// `seq` of the next state to publish (one more than the last published).
    next_seq: u64,
    /// `FLUXPIN_PLANT_WAIT_FOREVER=1`, read once.
    wait_forever: bool,
    bad_commands: u64,
    stale_or_unanswered: u64,
    watchdog_was_tripped: bool,
    watchdog_at_safe_logged: bool,
    na_m2: f64,
}

impl Run {
    fn new(
        sc: Scenario,
        plant: Plant,
        link: PlantLink<IpcService>,
        tel: TelemetryWriter<File>,
    ) -> Self {
        let wall_ns = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64);
        let epoch = (u64::from(std::process::id()) << 32) ^ wall_ns;
        let param_hash = sc.formation.hash();
        let period_ns = control_period_ns(&sc);
        let cycles = (sc.run.duration_s * sc.control.rate_hz).round() as u64;
        let na_m2 = sc.coil.turns * sc.coil.area_m2;
        Self {
            msg: PlantState {
                param_hash,
                epoch,
                ..PlantState::default()
            },
            sc,
            plant,
            link,
            tel,
            param_hash,
            period_ns,
            cycles,
            signal: None,
            next_seq: 0,
            wait_forever: std::env::var(WAIT_FOREVER_ENV).is_ok_and(|v| v == "1"),
            bad_commands: 0,
            stale_or_unanswered: 0,
            watchdog_was_tripped: false,
            watchdog_at_safe_logged: false,
            na_m2,
        }
    }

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

    fn base_flags(&self) -> u32 {
        match self.sc.run.mode {
            RunMode::Lockstep => PlantState::FLAG_LOCKSTEP,
            RunMode::Realtime => 0,
        }
    }

    /// Measures and publishes state `seq` stamped `t_ns`.
    fn publish(&mut self, seq: u64, t_ns: u64, extra_flags: u32) -> Result<(), IpcError> {
        let m = self.plant.measure();
        let coil = self.plant.coil();
        let mut flags = self.base_flags() | extra_flags;
        if coil.watchdog_tripped() {
            flags |= PlantState::FLAG_COIL_WATCHDOG_TRIPPED;
        }
        if coil.saturated() {
            flags |= PlantState::FLAG_COIL_SATURATED;
        }
        self.msg.seq = seq;
        self.msg.t_ns = t_ns;
        self.msg.set_state_array(m.state);
        self.msg.mu_measured_am2 = m.dipole_am2;
        self.msg.coil_current_a = coil.current_a();
        if self.sc.sensor.mode == interfaces::scenario::SensorMode::Relative {
            flags |= PlantState::FLAG_SPEEDS_ABSENT;
        }
        self.msg.flags = flags;
        self.link.send(&self.msg)?;
        self.next_seq = seq + 1;
        Ok(())
    }

    /// Coil current at the plant's current time: the ideal coil follows its
    /// command at once, the R-L coil's current is continuous.
    fn coil_current_now_a(&self) -> f64 {
        let coil = self.plant.coil();
        match self.sc.coil.model {
            CoilModel::Ideal => coil.applied_dipole_am2() / self.na_m2,
            CoilModel::Rl => coil.current_a(),
        }
    }

    /// Applies `cmd` to the coil at the plant's current time (after the hash check).
    fn apply(&mut self, cmd: &DipoleCommand) -> Result<(), Stop> {
        if cmd.param_hash != self.param_hash {
            return Err(Stop::ParamMismatch {
                fsw: cmd.param_hash,
            });
        }
        if let Err(e) = self.plant.command(cmd.mu_fp_am2) {
            self.bad_commands += 1;
            if self.bad_commands == 1 || self.bad_commands.is_multiple_of(100) {
                warn!(
                    seq = cmd.seq,
                    count = self.bad_commands,
                    "command refused by the coil driver, holding the previous one: {e}"
                );
            }
        }
        Ok(())
    }

    /// Writes the row of the true state now with `cmd` (None: no command yet).
    fn write_row(&mut self, seq: u64, cmd: Option<&DipoleCommand>) -> io::Result<()> {
        let t_ns = self.plant.t_ns();
        let (mu_cmd, mode, fsw_flags) = match cmd {
            Some(c) => (
                c.mu_fp_am2,
                c.mode().map_or("unknown", |m| m.as_str()),
                c.flags,
            ),
            None => (f64::NAN, "none", 0),
        };
        let row = Row {
            t_s: t_ns as f64 / 1e9,
            x: *self.plant.state(),
            mu_cmd_am2: mu_cmd,
            mu_applied_am2: self.plant.coil().applied_dipole_am2(),
            mode,
            seq,
            coil_current_a: self.coil_current_now_a(),
            watchdog_tripped: self.plant.coil().watchdog_tripped(),
            fsw_flags,
        };
        self.tel.write_row(&row)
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

    /// Waits for the command answering state `k` (lockstep), re-sending the state
    /// every timeout and giving up after [`GIVE_UP_TIMEOUTS`].
    fn wait_command(&mut self, k: u64) -> Result<DipoleCommand, Stop> {
        let timeout = Duration::from_secs_f64(self.sc.run.lockstep_timeout_s);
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
            let t_s = self.plant.t_ns() as f64 / 1e9;
            let waited = first.elapsed();
            if timeouts == 1 {
                warn!(
                    "no command for state {k} within {} s: fsw dead or slow; holding (simulated time held at t = {t_s} s, state re-sent every {} s)",
                    self.sc.run.lockstep_timeout_s, self.sc.run.lockstep_timeout_s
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

    fn lockstep(&mut self) -> i32 {
        let n = self.cycles;
        let every = Self::progress_every(n);
        let mut end = End::Complete;
        for k in 0..n {
            let t_k = k * self.period_ns;
            let step = (|| -> Result<Option<PlantError>, Stop> {
                if let Some(sig) = self.poll_signal() {
                    return Err(Stop::Signal(sig));
                }
                self.publish(k, t_k, 0)?;
                let cmd = self.wait_command(k)?;
                self.apply(&cmd)?;
                self.write_row(k, Some(&cmd))?;
                Ok(self.plant.advance_to(t_k + self.period_ns).err())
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
                self.progress(self.plant.t_ns() as f64 / 1e9);
            }
        }
        if n == 0 {
            self.progress(0.0);
        }
        let t_ns = self.plant.t_ns();
        self.finish(end, t_ns, true)
    }

    fn realtime(&mut self) -> i32 {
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
                    if let Some(sig) = self.poll_signal() {
                        return Err(Stop::Signal(sig));
                    }
                    let now = Instant::now();
                    if now >= deadline {
                        break;
                    }
                    std::thread::sleep((deadline - now).min(SIGNAL_POLL));
                }
                if let Err(e) = self.plant.advance_to(t_sim) {
                    return Ok(Some(e));
                }
                self.log_watchdog();
                match self.link.try_recv_latest() {
                    Ok(Some(c)) => {
                        self.apply(&c)?;
                        last_cmd = Some(c);
                        commands += 1;
                    }
                    Ok(None) | Err(IpcError::Interrupted { .. }) => {}
                    Err(e) => return Err(Stop::Ipc(e)),
                }
                if t_sim >= next_row_ns {
                    self.write_row(j, last_cmd.as_ref())?;
                    while next_row_ns <= t_sim {
                        next_row_ns += self.period_ns;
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
        let coil = self.plant.coil();
        let tripped = coil.watchdog_tripped();
        let t_s = self.plant.t_ns() as f64 / 1e9;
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

    /// Waits (bounded) for the fsw to leave or to answer the end-of-run state `seq`.
    fn linger(&mut self, seq: u64) {
        let limit = END_LINGER.min(Duration::from_secs_f64(self.sc.run.lockstep_timeout_s));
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

    /// Flushes, publishes the end-of-run state (the next `seq`, stamped `t_ns`)
    /// if `publish_end`, logs why the run ended, and returns the exit code.
    fn finish(&mut self, end: End, t_ns: u64, publish_end: bool) -> i32 {
        let seq = if publish_end {
            self.next_seq
        } else {
            self.next_seq.saturating_sub(1)
        };
        let t_s = self.plant.t_ns() as f64 / 1e9;
        let rows = self.tel.rows();
        let flushed = self.tel.flush();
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
                    self.param_hash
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
        if self.stale_or_unanswered > 0 {
            info!(
                count = self.stale_or_unanswered,
                "lockstep timeouts waiting for the fsw"
            );
        }
        if matches!(end, End::Complete | End::Early(_)) && published.is_ok() {
            self.linger(seq);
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
