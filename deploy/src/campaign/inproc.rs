//! A lockstep run in one thread: the fsw's [`Runner`] and plant-sim's
//! [`PlantCycle`] joined by two one-slot mailboxes instead of iceoryx2.
//!
//! This module owns the campaign's default way to fly a run (`--loop in-process`).
//! Nothing of the flight is written again here: the runner is the one the `fsw`
//! process builds ([`fsw_linux::process::controller_for`], [`fsw_linux::process::runner_for`]),
//! its cycle the one every runner flies ([`Runner::lockstep_cycle`]); the plant's
//! side is [`PlantCycle::step`], the one plant-sim's lockstep loop and `sil bench`
//! take. A lockstep run does not depend on how its messages travel, so its rows are
//! those of the pair over iceoryx2, and so are `runs.csv` and `summary.json` (a test
//! holds a whole campaign to that, both ways). The rows stay in memory: the judge
//! reads them there ([`interfaces::files::telemetry::Table::from_rows`]), and only a
//! run the campaign keeps is written ([`Flight::write`]: `telemetry.csv` through
//! plant-sim's [`TelemetryWriter`], the same bytes, and the fsw's reports). What it
//! leaves out is what only the processes make: the logs, `tm.ccsds`, `plant.json`.
//!
//! A kept run also gets its `flight.log`, the bytes the fsw process would write (the
//! same header and records; [`fsw_linux::process::flight_log_header`]), so that it is
//! re-flown alone by `sil replay`. Whether a run is kept is known only after it flew
//! (the judge), so the log is held in memory while it flies
//! ([`FlightLogWriter::held`]: a copy per record, no thread, nothing encoded) and framed
//! and written by [`Flight::write`]; a run that is not kept drops it unwritten. Measured
//! on far-200 (every run passes; 50 runs on one worker, 6 alternated with no log, loaded
//! 2-core machine): written as it flies (the fsw's writer thread and file, deleted with
//! a passing run's directory) it took 1.49x the CPU time; held, 1.07x.
//!
//! What it saves: two process starts, two iceoryx2 nodes and 30 000 round trips of
//! a far run, each a wake-up of a blocked process on a machine where every core has
//! a run of its own.

use fsw_core::control::{Controller, Scalar};
use fsw_core::ports::{LastCommand, OneState};
use fsw_linux::flight_log::writer::FlightLogWriter;
use fsw_linux::process::{controller_for, flight_log_header, runner_for, Failure};
use fsw_linux::runner::{CycleOutcome, Runner};
use interfaces::files::estimate;
use interfaces::files::telemetry::{Row, TelemetryWriter};
use interfaces::scenario::{LawScalar, Scenario};
use interfaces::PlantState;
use plant_sim::cycle::{CycleError, PlantCycle};
use std::fs::File;
use std::path::Path;
use std::time::Instant;

/// Writes the fsw's reports of a flown run into a directory (the runner moved in).
type Reports = Box<dyn FnOnce(&Path) -> Result<(), String>>;

/// A flown run, in memory: what the judge reads, and the files of a kept run.
pub struct Flight {
    /// Why the truth model ended the run early (it left its range), as plant-sim's
    /// log line `plant-sim: run ended early at t = T s: why` carries it; `None` when
    /// every cycle was flown.
    pub early: Option<String>,
    /// The telemetry rows, one per cycle, as plant-sim would write them.
    pub rows: Vec<Row>,
    /// The filter's estimate rows, with `[nav] filter = "kalman"`.
    pub estimates: Option<Vec<estimate::Row>>,
    /// Writes the fsw's reports (housekeeping.json, timing.csv, reference.csv,
    /// estimate.csv) into a directory, and the held flight log into its own.
    reports: Reports,
}

impl Flight {
    /// Writes the run's files into `dir`: `telemetry.csv` and the fsw's reports; and
    /// `flight.log` into the directory [`fly`] was given for it, if any.
    pub fn write(self, dir: &Path) -> Result<(), NotFlown> {
        let path = dir.join("telemetry.csv");
        let cannot = |e: std::io::Error| NotFlown(format!("cannot write {}: {e}", path.display()));
        // The frozen-image columns when the rows carry them (the process's header rule).
        let frozen_image = self.rows.first().is_some_and(|r| r.frozen_image.is_some());
        let mut tel = File::create(&path)
            .and_then(|f| TelemetryWriter::with_columns(f, frozen_image))
            .map_err(cannot)?;
        for r in &self.rows {
            tel.write_row(r).map_err(cannot)?;
        }
        tel.flush().map_err(cannot)?;
        (self.reports)(dir).map_err(NotFlown)
    }
}

/// Why an in-process run could not be flown (the pair would have died).
#[derive(Debug, Clone, PartialEq)]
pub struct NotFlown(pub String);

impl std::fmt::Display for NotFlown {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

/// True when `s` can be flown in one process exactly as its pair would fly it:
/// lockstep without a UDP ground link (a campaign refuses real time already).
pub fn flies_in_process(s: &Scenario) -> bool {
    s.run.mode == interfaces::scenario::RunMode::Lockstep
        && s.ground.tm_udp.is_none()
        && s.ground.tc_udp.is_none()
}

/// Flies `scenario` (read from `scenario_path`) in lockstep in this thread; nothing
/// is written until [`Flight::write`]. With `log_dir` the flight log is held for
/// `log_dir/flight.log`; a run that cannot be flown to its end (the pair would have
/// died) writes it at once, up to where it stopped, as the fsw process would.
pub fn fly(
    scenario: &Scenario,
    scenario_path: &Path,
    log_dir: Option<&Path>,
) -> Result<Flight, NotFlown> {
    let controller = controller_for(scenario, scenario_path, None).map_err(refused)?;
    match scenario.control.law_scalar {
        LawScalar::F64 => fly_with(controller, scenario, scenario_path, log_dir),
        LawScalar::F32 => fly_with(
            controller.into_law::<f32>(),
            scenario,
            scenario_path,
            log_dir,
        ),
    }
}

/// The fsw's refusal of the scenario, as the run's reason.
fn refused(e: Failure) -> NotFlown {
    NotFlown(format!("fsw: {}", e.into_message()))
}

fn fly_with<S: Scalar + 'static>(
    controller: Controller<S>,
    scenario: &Scenario,
    scenario_path: &Path,
    log_dir: Option<&Path>,
) -> Result<Flight, NotFlown> {
    let mut runner =
        runner_for(controller, scenario, scenario_path, None, None).map_err(refused)?;
    let (cycle, _rho0_m) = PlantCycle::setup(scenario)
        .map_err(|e| NotFlown(format!("plant-sim: {}: {e}", scenario_path.display())))?;
    let n = (scenario.run.duration_s * scenario.control.rate_hz).round() as usize;
    if let Some(dir) = log_dir {
        // The header the fsw process writes: the same target, since the same core flies.
        let header = flight_log_header(runner.controller(), scenario, scenario_path, None, "host")
            .map_err(refused)?;
        // A record per cycle, and a few more for the constants and actions between.
        runner.core.log = Some(FlightLogWriter::held(dir, &header, n + 64));
    }
    let started = Instant::now();
    let flown = fly_cycles(&mut runner, cycle, n as u64);
    let wall_s = started.elapsed().as_secs_f64();
    let (rows, early) = match flown {
        Ok(f) => f,
        // A run that died is kept whenever its log is held: written now, up to the stop.
        Err(e) => {
            return Err(match runner.finish_log() {
                Ok(()) => e,
                Err(l) => NotFlown(format!("{e}; fsw: {l}")),
            })
        }
    };
    Ok(Flight {
        early,
        rows,
        estimates: runner.nav().map(|_| runner.estimates().to_vec()),
        // The log first: housekeeping.json says what it came to.
        reports: Box::new(move |dir| {
            runner.finish_log()?;
            runner.write_reports(dir, wall_s)
        }),
    })
}

/// The run's `n` cycles, then the end-of-run state: the rows and why the truth model
/// ended the run early, if it did.
fn fly_cycles<S: Scalar>(
    runner: &mut Runner<S>,
    cycle: PlantCycle,
    n: u64,
) -> Result<(Vec<Row>, Option<String>), NotFlown> {
    // Any epoch: the fsw only checks that it stays the same within the run.
    let mut cycle = cycle.with_epoch(1);
    let mut rows = Vec::with_capacity(n as usize);
    let mut early = None;
    for k in 0..n {
        let done = cycle
            .step(k, |s| answer(runner, s, k))
            .map_err(|e| match e {
                CycleError::Answer(m) => NotFlown(m),
                CycleError::ParamMismatch(m) => NotFlown(format!("fsw: {m}")),
            })?;
        rows.push(done.row);
        if let Err(e) = done.advanced {
            early = Some(format!("t = {} s: {e}", cycle.plant().t_ns() as f64 / 1e9));
            break;
        }
    }
    // The end-of-run state, as plant-sim sends it (seq = states sent, one per row):
    // the fsw counts it and stops.
    let end_state = cycle.state(
        rows.len() as u64,
        cycle.plant().t_ns(),
        PlantState::FLAG_END_OF_RUN,
    );
    let _ = runner.lockstep_cycle(&mut OneState(Some(end_state)), &mut LastCommand(None));
    Ok((rows, early))
}

/// The fsw's answer to state `s` (cycle `k`): one runner cycle on it.
fn answer<S: Scalar>(
    runner: &mut Runner<S>,
    s: &PlantState,
    k: u64,
) -> Result<interfaces::DipoleCommand, String> {
    let mut src = OneState(Some(*s));
    let mut snk = LastCommand(None);
    match runner.lockstep_cycle(&mut src, &mut snk) {
        Ok(CycleOutcome::EndOfRun) => Err(format!("fsw: state {k} read as the end of the run")),
        Ok(_) => snk
            .0
            .ok_or_else(|| format!("fsw: no command for state {k}")),
        Err(e) => Err(format!("fsw: cycle {k}: {e}")),
    }
}
