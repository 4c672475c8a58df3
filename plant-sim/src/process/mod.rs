//! The `plant-sim` process: [`Plant`](crate::plant::Plant) on iceoryx2, in lockstep or
//! real time.
//!
//! This module owns the process contract the launcher and the tests rely on.
//!
//! `plant-sim --scenario FILE --instance ID [--out DIR]` (DIR defaults to the
//! current directory) reads the scenario, starts the formation at
//! x0 = x_bar + `[initial]` (x_bar at the `control.target` root of Fig. 4 for
//! `formation.mu_bar_am2`, found with the truth model, see
//! [`equilibria`](crate::equilibria)), publishes [`PlantState`](interfaces::PlantState) on the
//! instance, applies [`DipoleCommand`](interfaces::DipoleCommand)s and writes `DIR/telemetry.csv`
//! ([`interfaces::files::telemetry`]).
//!
//! Environment: `RUST_LOG` (log filter, `runtime::log`: default `info`; logs go to stderr),
//! `FLUXPIN_WAIT=hybrid|busy|event` (how the link waits, default `hybrid`;
//! parsed by `runtime::ipc::WaitMode::from_env`, the fsw's parser too),
//! `FLUXPIN_PLANT_WAIT_FOREVER=1` (lockstep: never give up on a silent fsw),
//! `FLUXPIN_ICEORYX2_CONFIG` (see `runtime::ipc`).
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
use std::time::Duration;

use interfaces::scenario::{RunMode, Scenario};
use runtime::ipc::{self, IpcError, PlantLink, WaitMode};
use tracing::info;

use crate::cycle::PlantCycle;
use runtime::writer::{Overflow, RecordWriter};

mod link;
mod lockstep;
mod realtime;
mod report;
mod run;
mod stop;
mod telemetry;

pub use realtime::monotonic_ns;
pub use telemetry::{
    TELEMETRY_QUEUE_ROWS, TELEMETRY_WRITER_ENV, WRITER_DELAY_ENV, WRITER_QUEUE_ENV,
};

use run::Run;
use telemetry::{open_telemetry, SlowSink, TelemetryOut};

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
///
/// Takes a `Vec`, not `impl IntoIterator`: a generic entry point would be compiled again,
/// with everything it reaches (iceoryx2's generics), in every crate that calls it.
pub fn main_with_args(args: Vec<OsString>) -> i32 {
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
    runtime::log::init_stderr("plant-sim", true);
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
    let tel = match open_telemetry(&args.out, cycle.plant().frozen_image().is_some()) {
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
    // Lockstep formats each row on the loop thread while it waits for the fsw
    // (lockstep.rs), real time on the writer thread, which the loop never waits for.
    let inline = match std::env::var_os(TELEMETRY_WRITER_ENV) {
        None => scenario.run.mode == RunMode::Lockstep,
        Some(v) if v == "thread" => false,
        Some(v) if v == "inline" => true,
        Some(v) => {
            eprintln!(
                "plant-sim: {TELEMETRY_WRITER_ENV} = {v:?} refused: allowed \"thread\" (the default in real time) or \"inline\" (the default in lockstep)"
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
