//! `fsw --scenario FILE --instance ID [--out DIR] [--gains FILE]`: the flight software process.
//!
//! Builds the controller from the scenario (designing the gains at start, or
//! loading a gain file written by `fsw-design --gains`; the law in the scalar of
//! `[control] law_scalar`, f64 by default), opens its end of the
//! iceoryx2 link, and runs Eq. 10 (on the navigation filter's estimate with
//! `[nav] filter = "kalman"`) in lockstep or in real time until the plant
//! says the run is over, or SIGINT/SIGTERM. Exit codes: 0 done, 2 bad
//! configuration, 3 another fsw holds the instance, 1 other errors.
#![deny(missing_docs)]

use fsw_core::control::{Controller, Scalar};
use fsw_linux::ccsds::link::RateEvent;
use fsw_linux::ports_ipc::{LatestSource, LinkSink, LockstepSource};
use fsw_linux::runner::{monotonic_ns, next_deadline, CycleOutcome, Runner, RunnerFault};
use interfaces::child_args::{ChildArgs, Parsed};
use interfaces::scenario::{LawScalar, RunMode, Scenario};
use runtime::ipc::{self, FswLink, IpcError, WaitMode};
use std::process::ExitCode;
use std::time::{Duration, Instant};

const USAGE: &str = "usage: fsw --scenario FILE --instance ID [--out DIR] [--gains FILE]";

/// The command line, by the one rule both children share ([`ChildArgs::parse`]);
/// `None` after `--help`.
fn parse_args() -> Result<Option<ChildArgs>, String> {
    match ChildArgs::parse(std::env::args_os().skip(1)) {
        Ok(Parsed::Run(a)) => Ok(Some(a)),
        Ok(Parsed::Help) => Ok(None),
        Err(e) => Err(format!("{e}; {USAGE}")),
    }
}

use fsw_linux::process::Failure;

fn run() -> Result<(), Failure> {
    let Some(args) = parse_args().map_err(Failure::Config)? else {
        println!("{USAGE}");
        return Ok(());
    };
    // Before anything opens a service: a typo in the wait is refused, never defaulted.
    let wait_mode = WaitMode::from_env().map_err(|e| Failure::Config(e.to_string()))?;
    let scenario =
        Scenario::from_file(&args.scenario).map_err(|e| Failure::Config(e.to_string()))?;
    let controller =
        fsw_linux::process::controller_for(&scenario, &args.scenario, args.gains.as_deref())?;
    let cfg = controller.config();
    tracing::info!(
        "fsw on instance {}: target rho = {:.10} m, mu_bar = {} A m^2, K = {:?}, {} at {} Hz, law in {}, {} waits",
        args.instance,
        controller.gains().rho_ref_m,
        controller.gains().mu_bar_am2,
        controller.gains().k,
        if cfg.enabled {
            "Eq. 10 enabled"
        } else {
            "uncontrolled (mu_bar)"
        },
        scenario.control.rate_hz,
        scenario.control.law_scalar.as_str(),
        wait_mode
    );
    match scenario.control.law_scalar {
        LawScalar::F64 => fly(controller, &scenario, &args, wait_mode),
        LawScalar::F32 => fly(controller.into_law::<f32>(), &scenario, &args, wait_mode),
    }
}

/// Opens the link and flies `controller` (its law in `S`) until the run ends.
fn fly<S: Scalar>(
    controller: Controller<S>,
    scenario: &Scenario,
    args: &ChildArgs,
    wait_mode: WaitMode,
) -> Result<(), Failure> {
    let node = ipc::node(&format!("fluxpin-fsw-{}", args.instance))
        .map_err(|e| Failure::Other(e.to_string()))?;
    let link = FswLink::fsw(&node, &args.instance, wait_mode).map_err(|e| match e {
        IpcError::AnotherPublisher { .. } => Failure::Busy(e.to_string()),
        e => Failure::Other(e.to_string()),
    })?;
    let hk_pub = ipc::HousekeepingPublisher::open(&node, &args.instance).ok();
    let mut runner = fsw_linux::process::runner_for(
        controller,
        scenario,
        &args.scenario,
        hk_pub,
        Some((&node, &args.instance)),
    )?;
    // tm.ccsds always, UDP where [ground] names an address (fsw_linux::ccsds::link).
    std::fs::create_dir_all(&args.out)
        .map_err(|e| Failure::Other(format!("cannot create {}: {e}", args.out.display())))?;
    let g = &scenario.ground;
    let ground_link =
        fsw_linux::ccsds::link::GroundLink::open(&fsw_linux::ccsds::link::LinkConfig {
            tm_file: Some(args.out.join("tm.ccsds")),
            tm_udp: g.tm_udp,
            tc_udp: g.tc_udp,
            tm_every_n_cycles: g.tm_every_n_cycles,
            tm_udp_max_hz: g.tm_udp_max_hz,
            tm_udp_lockstep: g.tm_udp_lockstep,
            lockstep: scenario.run.mode == RunMode::Lockstep,
            tm_queue_packets: fsw_linux::ccsds::link::TM_QUEUE_PACKETS,
            tc_from: g.tc_from.clone(),
        })
        .map_err(|e| Failure::Config(format!("{}: {e}", args.scenario.display())))?;
    runner.core.ground = runner.core.ground.take().map(|g| g.with_link(ground_link));
    let header = fsw_linux::process::flight_log_header(
        runner.controller(),
        scenario,
        &args.scenario,
        args.gains.as_deref(),
        "host",
    )?;
    let overflow = match scenario.run.mode {
        RunMode::Lockstep => runtime::writer::Overflow::Block,
        RunMode::Realtime => runtime::writer::Overflow::Drop,
    };
    runner.core.log = Some(
        fsw_linux::flight_log::writer::FlightLogWriter::create(&args.out, &header, overflow)
            .map_err(Failure::Other)?,
    );
    let start = Instant::now();
    let result = match scenario.run.mode {
        RunMode::Lockstep => lockstep(&mut runner, &link, scenario),
        RunMode::Realtime => realtime(&mut runner, &link, scenario, &node),
    };
    let wall_s = start.elapsed().as_secs_f64();
    // The plant lingers after its last state until this end's publisher is gone:
    // gone now, the plant exits while the reports below are written, and the
    // launcher can read its telemetry meanwhile.
    drop(link);
    if let Some(Err(e)) = runner
        .core
        .ground
        .as_mut()
        .map(fsw_linux::ground::Ground::finish)
    {
        tracing::error!("{e}");
    }
    let logged = runner.finish_log();
    runner
        .write_reports(&args.out, wall_s)
        .map_err(Failure::Other)?;
    logged.map_err(Failure::Other)?;
    let hk = runner.controller().housekeeping();
    tracing::info!(
        "fsw done: {} cycles, {} rejects, {} mode changes, {} overruns, worst step {} ns",
        hk.cycles,
        hk.rejects.total(),
        hk.mode_changes,
        hk.overruns,
        hk.worst_step_ns
    );
    result
}

/// Lockstep: one cycle per state until the plant's last, or a signal.
fn lockstep<S: Scalar>(
    runner: &mut Runner<S>,
    link: &FswLink,
    s: &Scenario,
) -> Result<(), Failure> {
    match runtime::rt::pin_lockstep_loop(runtime::rt::LoopOf::Fsw) {
        Ok(Some(cpu)) => {
            tracing::info!("fsw lockstep loop pinned to CPU {cpu}, the plant's to the other")
        }
        Ok(None) => {}
        Err(e) => tracing::warn!("fsw lockstep: loop not pinned ({e}); the kernel places it"),
    }
    let mut src = LockstepSource::new(link, Duration::from_secs_f64(s.run.lockstep_timeout_s));
    loop {
        match runner.lockstep_cycle(&mut src, &mut LinkSink(link)) {
            Ok(CycleOutcome::EndOfRun) => return Ok(()),
            Ok(_) => {}
            Err(RunnerFault::State(IpcError::Interrupted { .. })) => {
                tracing::info!("fsw: interrupted by a signal, stopping");
                return Ok(());
            }
            Err(e) => return Err(Failure::Other(e.to_string())),
        }
    }
}

/// Real time: one cycle per timer deadline, on the newest state.
fn realtime<S: Scalar>(
    runner: &mut Runner<S>,
    link: &FswLink,
    s: &Scenario,
    node: &iceoryx2::node::Node<runtime::ipc::IpcService>,
) -> Result<(), Failure> {
    // The calling thread is the loop: FIFO, slack, pinning and mlockall apply to it.
    let rt = runtime::rt::prepare(s.run.realtime_policy, runtime::rt::LoopOf::Fsw)
        .map_err(|e| Failure::Config(e.to_string()))?;
    tracing::info!("fsw {}", rt.line());
    for n in &rt.notes {
        tracing::warn!("fsw real time: {n}");
    }
    runner.realtime_policy = Some(rt.class.as_str());
    runner.deadlines_skipped = Some(0);
    let period_ns = runner.controller().config().period_ns;
    let mut src = LatestSource(link);
    let n = (s.run.duration_s * s.control.rate_hz).round() as u64;
    let t0 = monotonic_ns();
    // A little longer than the plant, so that its last state is answered.
    let last = n + (s.control.rate_hz as u64).max(1);
    let mut k = 0u64;
    while k < last {
        let deadline = t0 + k * period_ns;
        sleep_until(deadline);
        let now = monotonic_ns();
        let late = now.saturating_sub(deadline);
        let outcome = runner.realtime_cycle(now, late, &mut src, &mut LinkSink(link));
        // The next deadline ahead: one that already passed (this cycle overran, or
        // woke a period late) is skipped and counted, not run back to back on the same
        // state. cyclictest does the same, so its lateness and ours count a stall once.
        let done = monotonic_ns();
        let next = next_deadline(k, t0, period_ns, done);
        // The core's rule, which the board's measured step is judged by too.
        if let Some(o) = fsw_core::rate::judge(deadline, done, period_ns) {
            runner.controller_mut().record_overrun();
            runner.rate_event(
                RateEvent::Overrun {
                    took_ns: o.took_ns,
                    period_ns: o.budget_ns,
                },
                now,
            );
        }
        let skipped = next - (k + 1);
        if let Some(total) = runner.deadlines_skipped.as_mut() {
            *total += skipped;
        }
        if skipped > 0 {
            runner.rate_event(
                RateEvent::DeadlinesMissed {
                    skipped,
                    late_ns: late,
                },
                now,
            );
        }
        k = next;
        match outcome {
            Ok(CycleOutcome::EndOfRun) => return Ok(()),
            Ok(_) => {}
            Err(RunnerFault::State(IpcError::Interrupted { .. })) => return Ok(()),
            Err(e) => return Err(Failure::Other(e.to_string())),
        }
        // iceoryx2 owns SIGINT/SIGTERM; a zero wait on the node reports them.
        if node.wait(Duration::ZERO).is_err() {
            tracing::info!("fsw: termination requested, stopping");
            return Ok(());
        }
    }
    Ok(())
}

/// Sleeps until the absolute CLOCK_MONOTONIC time `deadline_ns` (no drift accumulates).
fn sleep_until(deadline_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
    };
    // SAFETY: an absolute sleep on a timespec we own; EINTR simply returns early.
    unsafe {
        libc::clock_nanosleep(
            libc::CLOCK_MONOTONIC,
            libc::TIMER_ABSTIME,
            &ts,
            std::ptr::null_mut(),
        );
    }
}

fn main() -> ExitCode {
    fsw_linux::process::init_logging();
    fsw_linux::process::exit_code("fsw", run())
}
