//! The Linux runner: the fsw core on iceoryx2, in lockstep or in real time.
//!
//! This module owns the supervision around [`Controller`] and the reports: peer
//! loss and restarts, the ground commands due before a step ([`Supervised`]), the
//! timing rows, and `housekeeping.json` and `timing.csv` at the end. It owns no
//! cycle of its own: every cycle is [`run_cycle`], the one the board, the port
//! example and the soak fly, over the ports the caller passes in (iceoryx2's in
//! `fsw_linux::ports_ipc`, an in-memory queue in the soak). The per-cycle path does not
//! allocate: timing rows go into a buffer reserved at start (a test with a counting
//! allocator holds it to that).
//!
//! # Peer loss and restart
//!
//! - **Plant lost.** Lockstep: no state within the cycle timeout
//!   (`run.lockstep_timeout_s`). Real time: [`PEER_LOST_CYCLES`] consecutive
//!   cycles without a new state. Only after a first state was seen (a plant
//!   that has not started yet is waited for, in Standby). The runner logs
//!   **one** warning per loss, forces SafeHold
//!   ([`Controller::enter_safehold`]) and keeps cycling: every cycle without a
//!   state is a stale cycle, counted in `rejects.stale`, commanding mu_bar.
//! - **Lockstep stale commands answer no state**: they carry
//!   [`NO_STATE_SEQ`], so a lockstep plant (restarted or late) never takes one
//!   for the answer to its state `k`. They are published for observers.
//! - **Plant restarted.** A new `PlantState::epoch` resynchronises the
//!   sequence check ([`Controller::resync`]) and is logged once; Regulate
//!   resumes after `regulate_after_good_cycles` good states.
//! - **Navigation.** With `[nav] filter = "kalman"` the runner flies the
//!   controller behind [`NavStage`] (the filter between the received sample and
//!   Eq. 10, the same stage every runner flies) and keeps one `estimate.csv` row
//!   per cycle in a buffer reserved at start, written with the reports.
//! - **Ground link.** With a [`crate::ccsds::link::GroundLink`] on the ground side, every
//!   cycle's `fsw_state` (and housekeeping, mode-change events) goes to it after the
//!   command is sent ([`Runner`]'s bookkeeping, not the step): the link is a sink of its
//!   own (`tm.ccsds`, UDP), so a writer thread can carry it later without touching the cycle.
//! - The runner never removes iceoryx2 resources itself: a restarted peer's
//!   node creation reclaims the dead one through iceoryx2's dead-node cleanup
//!   (`runtime::ipc::cleanup_dead_nodes`).

use crate::flight_log::writer::{FlightLogWriter, LogReport};
use crate::flight_log::Action;
use crate::ports_ipc::HousekeepingPublisher;
use fsw_core::control::{Controller, Scalar};
use fsw_core::nav::NavStage;
use fsw_core::ports::{
    run_cycle, Cycle, DipoleSink, FlightCore, LockstepClock, PortFault, SetClock, StateSource,
};
use interfaces::files::estimate;
use interfaces::files::housekeeping::HousekeepingFile;
use interfaces::files::timing;
use interfaces::{DipoleCommand, FswMode, Housekeeping, PlantState, RejectReason};
use std::collections::BTreeMap;
use std::path::Path;
use std::time::Duration;

/// One row of timing.csv: wall-clock figures of one cycle, never part of telemetry
/// (the file's contract is [`interfaces::files::timing`]).
pub use interfaces::files::timing::CycleRow as TimingRow;

/// What a cycle saw.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CycleOutcome {
    /// A state was answered.
    Answered,
    /// The plant said this was the last state (or the run was asked to end).
    EndOfRun,
    /// No state within the timeout (lockstep), no new state (real time): a stale cycle.
    Timeout,
}

/// Real time: consecutive cycles without a new state after which the plant is declared lost.
pub const PEER_LOST_CYCLES: u32 = 3;

pub use fsw_core::ports::NO_STATE_SEQ;

/// How the link to the plant is judged.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LinkPolicy {
    /// Every state is answered at its simulated time; no state within `timeout` is a
    /// lost plant, and the stale command carries [`NO_STATE_SEQ`].
    Lockstep {
        /// The cycle timeout (`run.lockstep_timeout_s`).
        timeout: Duration,
    },
    /// A timer drives the cycles; [`PEER_LOST_CYCLES`] cycles in a row without a new
    /// state is a lost plant. Ground commands are due at time since the first cycle.
    Periodic,
}

/// Fault counters of the runner (written to housekeeping.json).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RunnerCounters {
    /// States received from the transport and judged by the controller (good or rejected).
    pub states_received: u64,
    /// Times the plant was declared lost.
    pub peer_losses: u64,
    /// Plant restarts seen (a new epoch after a first one).
    pub plant_restarts: u64,
    /// Lockstep cycles that timed out, and real-time cycles with no new state.
    pub silent_cycles: u64,
}

/// The controller under the runner's supervision: what the runner hands to
/// [`run_cycle`]. It owns peer-loss and restart handling, the ground commands due
/// before a step, and the one log event per mode change; the step itself is
/// [`Controller::step`].
pub struct Supervised<S: Scalar = f64> {
    /// The controller.
    pub controller: Controller<S>,
    /// The command timeline and ground command service, if any.
    pub ground: Option<crate::ground::Ground>,
    /// Set when the plant announced a different parameter set.
    pub param_mismatch: Option<u64>,
    policy: LinkPolicy,
    epoch: Option<u64>,
    /// The plant is declared lost (or was never seen) and this was logged.
    peer_silent_logged: bool,
    /// Consecutive cycles without a state.
    silent_streak: u32,
    period_ns: u64,
    counters: RunnerCounters,
    /// Periodic: the first cycle's clock, the origin of timeline times.
    rt_start_ns: Option<u64>,
    /// The navigation filter in front of the controller (`[nav] filter = "kalman"`).
    nav: Option<NavStage>,
    /// One estimate row per cycle with an estimate (reserved at start).
    estimates: Vec<estimate::Row>,
    estimates_dropped: u64,
    /// What the last step flew on, for the ground link: rho in m, u1 in m/s (the
    /// estimate's with a filter, the received state's without; NaN with neither).
    flown_rho_m: f64,
    flown_u1_m_s: f64,
    /// The coil current the last state carried, in A (NaN without a state).
    flown_coil_a: f64,
    /// The filter's NIS of the last update (NaN without a filter or an update).
    flown_nis: f64,
    /// The mode before the last step.
    mode_before_step: FswMode,
    /// The flight log, when this run writes one.
    pub log: Option<FlightLogWriter>,
    /// What the flight log came to, once finished ([`Runner::finish_log`]).
    log_report: Option<LogReport>,
}

impl<S: Scalar> FlightCore for Supervised<S> {
    fn step(&mut self, state: Option<&PlantState>, now_ns: u64) -> DipoleCommand {
        let mode_before = self.controller.mode();
        let phase_before = self.controller.safe_hold().phase;
        let mut logged = false;
        let cmd = match self.policy {
            LinkPolicy::Lockstep { timeout } => match state {
                Some(s) => {
                    self.note_state(s);
                    self.poll_ground(now_ns, now_ns);
                    let cmd = self.core_step(Some(s), now_ns);
                    self.log_reference(now_ns);
                    cmd
                }
                None => {
                    logged = self.note_silence(true, timeout.as_secs_f64());
                    let mut cmd = self.core_step(None, now_ns);
                    cmd.seq = NO_STATE_SEQ;
                    cmd
                }
            },
            LinkPolicy::Periodic => {
                let run_ns = now_ns - *self.rt_start_ns.get_or_insert(now_ns);
                self.poll_ground(run_ns, now_ns);
                let cmd = match state {
                    Some(s) => {
                        self.note_state(s);
                        self.core_step(Some(s), now_ns)
                    }
                    None => {
                        let lost = self.silent_streak + 1 >= PEER_LOST_CYCLES;
                        let period_s = self.period_ns as f64 * 1e-9;
                        logged =
                            self.note_silence(lost, f64::from(self.silent_streak + 1) * period_s);
                        self.core_step(None, now_ns)
                    }
                };
                self.log_reference(run_ns);
                cmd
            }
        };
        if !logged {
            self.log_mode_change(mode_before);
        }
        let safe = self.controller.safe_hold();
        if safe.phase.as_str() != phase_before.as_str()
            && (mode_before == FswMode::SafeHold || logged)
        {
            // A phase chosen after the entry (the entry logs its own): once per change.
            tracing::warn!(
                "SafeHold {} -> {}: {}",
                phase_before.as_str(),
                safe.phase.as_str(),
                safehold_text(safe, self.controller.gains().mu_bar_am2)
            );
        }
        self.note_flown(state, mode_before);
        if let Some(l) = self.log.as_mut() {
            l.cycle(now_ns, state, &cmd);
        }
        cmd
    }
    fn housekeeping(&self) -> &Housekeeping {
        self.controller.housekeeping()
    }
}

/// The fsw process's loop state: the supervised controller, the housekeeping
/// publisher and the timing rows. Its cycles are [`run_cycle`] over the ports the
/// caller passes in (iceoryx2's in the process, an in-memory queue in the soak).
pub struct Runner<S: Scalar = f64> {
    /// The controller and its supervision.
    pub core: Supervised<S>,
    hk_pub: Option<HousekeepingPublisher>,
    clock: LockstepClock,
    timing: Vec<TimingRow>,
    timing_dropped: u64,
    /// Real time: the scheduling class the loop got (`fifo`/`other`), for
    /// housekeeping.json; `None` in lockstep, which never changes it.
    pub realtime_policy: Option<&'static str>,
    /// Real time: deadlines passed over because the loop was already past them
    /// (housekeeping.json); `None` in lockstep, which has no deadlines.
    pub deadlines_skipped: Option<u64>,
}

impl<S: Scalar> Runner<S> {
    /// A runner around `controller` under `policy`; `max_cycles` sizes the timing buffer.
    pub fn new(
        controller: Controller<S>,
        policy: LinkPolicy,
        hk_pub: Option<runtime::ipc::HousekeepingPublisher>,
        max_cycles: usize,
    ) -> Self {
        let period_ns = controller.config().period_ns;
        Self {
            core: Supervised {
                controller,
                ground: None,
                param_mismatch: None,
                policy,
                epoch: None,
                peer_silent_logged: false,
                silent_streak: 0,
                period_ns,
                counters: RunnerCounters::default(),
                rt_start_ns: None,
                nav: None,
                estimates: Vec::new(),
                estimates_dropped: 0,
                flown_rho_m: f64::NAN,
                flown_u1_m_s: f64::NAN,
                flown_coil_a: f64::NAN,
                flown_nis: f64::NAN,
                mode_before_step: FswMode::Standby,
                log: None,
                log_report: None,
            },
            hk_pub: hk_pub.map(HousekeepingPublisher),
            clock: LockstepClock::new(period_ns).with_stopwatch(monotonic_ns),
            timing: Vec::with_capacity(max_cycles),
            timing_dropped: 0,
            realtime_policy: None,
            deadlines_skipped: None,
        }
    }

    /// The controller.
    pub fn controller(&self) -> &Controller<S> {
        &self.core.controller
    }

    /// The controller, for commands from outside the cycle (e.g. an overrun count).
    pub fn controller_mut(&mut self) -> &mut Controller<S> {
        &mut self.core.controller
    }

    /// A rate-group health event of the cycle just flown, stamped `now_ns`, to the
    /// ground link (nothing without one).
    pub fn rate_event(&mut self, e: crate::ccsds::link::RateEvent, now_ns: u64) {
        let c = &self.core.controller;
        let (cycle, mode) = (c.housekeeping().cycles, c.mode());
        if let Some(l) = self.core.ground.as_mut().and_then(|g| g.link.as_mut()) {
            l.rate_event(e, now_ns, cycle, mode);
        }
    }

    /// Fault counters so far.
    pub fn counters(&self) -> &RunnerCounters {
        &self.core.counters
    }

    /// Flies the controller behind `nav`; reserves room for `max_cycles` estimate rows.
    pub fn with_nav(mut self, nav: NavStage, max_cycles: usize) -> Self {
        self.core.nav = Some(nav);
        self.core.estimates = Vec::with_capacity(max_cycles);
        self
    }

    /// The navigation stage, if the runner flies one.
    pub fn nav(&self) -> Option<&NavStage> {
        self.core.nav.as_ref()
    }

    /// The estimate rows so far.
    pub fn estimates(&self) -> &[estimate::Row] {
        &self.core.estimates
    }

    /// One lockstep cycle: the next state from `src` (which waits for it), answered at
    /// its simulated time; no state is a lost plant (SafeHold, one log event) and a
    /// stale cycle. A failed read or send ends the run with the port's error, after
    /// the cycle (a failed read still commanded mu_bar).
    pub fn lockstep_cycle<Src, Snk>(
        &mut self,
        src: &mut Src,
        snk: &mut Snk,
    ) -> Result<CycleOutcome, RunnerFault<Src::Error, Snk::Error>>
    where
        Src: StateSource + ?Sized,
        Snk: DipoleSink + ?Sized,
    {
        let c = run_cycle(&mut self.core, &mut self.clock, src, snk, &mut self.hk_pub);
        self.account(c, None)
    }

    /// One real-time cycle at `now_ns` (CLOCK_MONOTONIC, `late_ns` after its deadline):
    /// the newest state from `src`, if a new one came. [`PEER_LOST_CYCLES`] cycles in a
    /// row without one: the plant is lost (SafeHold, one log event).
    pub fn realtime_cycle<Src, Snk>(
        &mut self,
        now_ns: u64,
        late_ns: u64,
        src: &mut Src,
        snk: &mut Snk,
    ) -> Result<CycleOutcome, RunnerFault<Src::Error, Snk::Error>>
    where
        Src: StateSource + ?Sized,
        Snk: DipoleSink + ?Sized,
    {
        let mut clock = SetClock::new(now_ns, Some(monotonic_ns));
        let c = run_cycle(&mut self.core, &mut clock, src, snk, &mut self.hk_pub);
        self.account(c, Some(late_ns))
    }

    /// Books one cycle's timing and turns its faults into the runner's result.
    /// `late_ns`: real time's wake-up lateness, reported in place of the wait.
    fn account<ES, ED, EH>(
        &mut self,
        c: Cycle<ES, ED, EH>,
        late_ns: Option<u64>,
    ) -> Result<CycleOutcome, RunnerFault<ES, ED>> {
        if let (Some(cmd), Some(t)) = (c.command, c.timing) {
            self.core.controller.record_step_time(t.step_ns);
            let row = TimingRow {
                cycle: self.core.controller.housekeeping().cycles,
                seq: cmd.seq,
                wait_or_late_ns: late_ns.unwrap_or(t.wait_ns),
                step_ns: t.step_ns,
                cycle_ns: t.cycle_ns,
            };
            push_reserved(&mut self.timing, row, &mut self.timing_dropped);
        }
        if let Some(cmd) = c.command {
            let late = late_ns.unwrap_or_else(|| c.timing.map_or(0, |t| t.wait_ns));
            self.core.downlink(&cmd, late);
        }
        match c.fault {
            Some(PortFault::State(e)) => return Err(RunnerFault::State(e)),
            Some(PortFault::Dipole(e)) => return Err(RunnerFault::Dipole(e)),
            // Housekeeping is for observers: a lost sample never stops the loop.
            Some(PortFault::Housekeeping(_)) | None => {}
        }
        Ok(if c.end_of_run {
            if c.had_state {
                self.core.counters.states_received += 1;
            }
            CycleOutcome::EndOfRun
        } else if c.had_state {
            CycleOutcome::Answered
        } else {
            CycleOutcome::Timeout
        })
    }
}

/// A port of the runner failed; the run ends with it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RunnerFault<ES, ED> {
    /// The state source failed (a termination request, when the source says so).
    State(ES),
    /// The command could not be sent.
    Dipole(ED),
}

impl<ES: core::fmt::Display, ED: core::fmt::Display> core::fmt::Display for RunnerFault<ES, ED> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            RunnerFault::State(e) => write!(f, "state link: {e}"),
            RunnerFault::Dipole(e) => write!(f, "command link: {e}"),
        }
    }
}

impl<ES, ED> core::error::Error for RunnerFault<ES, ED>
where
    ES: core::fmt::Debug + core::fmt::Display,
    ED: core::fmt::Debug + core::fmt::Display,
{
}

impl<S: Scalar> Supervised<S> {
    /// One step of the flight core: the controller, behind the filter when there is one.
    fn core_step(&mut self, state: Option<&PlantState>, now_ns: u64) -> DipoleCommand {
        let Some(nav) = self.nav.as_mut() else {
            return self.controller.step(state, now_ns);
        };
        let cmd = nav.step(&mut self.controller, state, now_ns);
        let r = nav.record();
        if r.valid {
            let row = estimate::Row {
                t_s: r.t_ns as f64 * 1e-9,
                seq: r.seq,
                x: r.x,
                rho_sd_m: r.rho_sd_m,
                u1_sd_m_s: r.u1_sd_m_s,
                nis: r.nis,
                rejected: r.rejected,
            };
            push_reserved(&mut self.estimates, row, &mut self.estimates_dropped);
        }
        cmd
    }

    fn note_flown(&mut self, state: Option<&PlantState>, mode_before: FswMode) {
        self.mode_before_step = mode_before;
        let (rho, u1) = match (&self.nav, state) {
            (Some(nav), _) if nav.record().valid => (nav.record().x[2], nav.record().x[3]),
            (None, Some(s)) => (s.rho_m, s.u1_m_s),
            _ => (f64::NAN, f64::NAN),
        };
        self.flown_rho_m = rho;
        self.flown_u1_m_s = u1;
        self.flown_coil_a = state.map_or(f64::NAN, |s| s.coil_current_a);
        self.flown_nis = self
            .nav
            .as_ref()
            .and_then(|n| n.record().nis)
            .unwrap_or(f64::NAN);
    }

    /// The cycle's telemetry to the ground link (after the command went out): a mode
    /// change as an event, `fsw_state`, housekeeping when due.
    fn downlink(&mut self, cmd: &DipoleCommand, late_ns: u64) {
        let run_ns = self.run_ns(cmd.t_ns);
        let Some(g) = self.ground.as_mut() else {
            return;
        };
        let c = &self.controller;
        let (before, now) = (self.mode_before_step, c.mode());
        if now != before {
            g.mode_change(before, now, cmd.t_ns, c.housekeeping().cycles);
        }
        let out = fsw_core::ccsds::tm::CycleOutput {
            t_ns: cmd.t_ns,
            seq: cmd.seq,
            mode: now,
            flags: cmd.flags,
            rho_m: self.flown_rho_m,
            rho_ref_m: c.gains().rho_ref_m,
            u1_m_s: self.flown_u1_m_s,
            mu_cmd_am2: cmd.mu_fp_am2,
            coil_current_a: self.flown_coil_a,
            nav_nis: self.flown_nis,
            t_run_s: run_ns as f64 * 1e-9,
        };
        g.downlink(&out, c.housekeeping(), late_ns);
    }

    /// Run time of the cycle whose clock reads `now_ns`: the timeline's and the
    /// schedule's clock (simulated in lockstep, since the first cycle in real time).
    fn run_ns(&self, now_ns: u64) -> u64 {
        match self.policy {
            LinkPolicy::Lockstep { .. } => now_ns,
            LinkPolicy::Periodic => now_ns.saturating_sub(self.rt_start_ns.unwrap_or(now_ns)),
        }
    }

    /// Ground commands due at run time `t_ns` are executed before the step (their
    /// events stamped with the cycle's clock `now_ns`).
    fn poll_ground(&mut self, t_ns: u64, now_ns: u64) {
        if let Some(g) = self.ground.as_mut() {
            g.poll(&mut self.controller, t_ns, now_ns, self.log.as_mut());
        }
    }

    fn log_reference(&mut self, t_ns: u64) {
        if let Some(g) = self.ground.as_mut() {
            g.log_reference(&self.controller, t_ns);
        }
    }

    fn note_state(&mut self, s: &PlantState) {
        self.counters.states_received += 1;
        if self.epoch != Some(s.epoch) {
            if let Some(old) = self.epoch {
                self.counters.plant_restarts += 1;
                tracing::warn!(
                    "plant restarted (epoch {old:#x} -> {:#x}, first seq {}): resynchronising on its sequence",
                    s.epoch,
                    s.seq
                );
            }
            self.controller.resync();
            if let Some(l) = self.log.as_mut() {
                l.action(Action::Resync);
            }
            self.epoch = Some(s.epoch);
        }
        if s.param_hash != self.controller.housekeeping().param_hash
            && self.param_mismatch.is_none()
        {
            tracing::error!(
                "plant flies parameter set {:#018x}, fsw was designed for {:#018x}: refusing its states",
                s.param_hash,
                self.controller.housekeeping().param_hash
            );
            self.param_mismatch = Some(s.param_hash);
        }
        if self.peer_silent_logged {
            tracing::info!(
                "plant states arrive again (seq {}) after {} silent cycles; mode {}",
                s.seq,
                self.silent_streak,
                self.controller.mode().as_str()
            );
            self.peer_silent_logged = false;
        }
        self.silent_streak = 0;
    }

    /// A cycle without a state: declares the plant lost (once) when `lost`.
    /// Returns true when this call logged the loss (the mode change is part of that event).
    fn note_silence(&mut self, lost: bool, silent_s: f64) -> bool {
        self.counters.silent_cycles += 1;
        self.silent_streak = self.silent_streak.saturating_add(1);
        if !lost || self.peer_silent_logged {
            return false;
        }
        self.peer_silent_logged = true;
        if !self.controller.has_seen_state() {
            tracing::info!(
                "waiting for the plant: no state within {:.3} s; Standby, counting stale cycles",
                silent_s
            );
            return false;
        }
        self.counters.peer_losses += 1;
        let before = self.controller.mode();
        self.controller.enter_safehold();
        if let Some(l) = self.log.as_mut() {
            l.action(Action::EnterSafehold);
        }
        tracing::warn!(
            "plant lost: no state for {:.3} s ({} silent cycles): mode {} -> {} (its phase is chosen at the next cycle), counting stale cycles until it returns",
            silent_s,
            self.silent_streak,
            before.as_str(),
            self.controller.mode().as_str(),
        );
        true
    }

    fn log_mode_change(&self, before: FswMode) {
        let now = self.controller.mode();
        if now != before {
            let hk = self.controller.housekeeping();
            if now == FswMode::SafeHold {
                tracing::warn!(
                    "mode {} -> {} after {} cycles without a good state: {}",
                    before.as_str(),
                    now.as_str(),
                    hk.consecutive_bad,
                    safehold_text(
                        self.controller.safe_hold(),
                        self.controller.gains().mu_bar_am2
                    )
                );
            } else {
                tracing::info!("mode {} -> {}", before.as_str(), now.as_str());
            }
        }
    }
}

impl<S: Scalar> Runner<S> {
    /// Ends the flight log (drains its queue, appends the end record); `Ok` without a log.
    pub fn finish_log(&mut self) -> Result<(), String> {
        match self.core.log.take() {
            Some(l) => {
                self.core.log_report = Some(l.finish()?);
                Ok(())
            }
            None => Ok(()),
        }
    }

    /// Writes housekeeping.json and timing.csv into `dir` (their contracts are
    /// [`interfaces::files::housekeeping`] and [`interfaces::files::timing`]).
    pub fn write_reports(&self, dir: &Path, wall_s: f64) -> Result<(), String> {
        std::fs::create_dir_all(dir)
            .map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
        // reference.csv (the longest to format) on a second thread, beside the rest:
        // the run is over, and the launcher waits for this process to exit.
        let reference = self.core.ground.as_ref().map(|g| g.reference_rows());
        std::thread::scope(|s| {
            let reference =
                reference.map(|rows| s.spawn(move || crate::ground::write_reference(dir, rows)));
            let rest = self.write_rest(dir, wall_s);
            let reference = match reference.map(std::thread::ScopedJoinHandle::join) {
                None | Some(Ok(Ok(()))) => Ok(()),
                Some(Ok(Err(e))) => Err(e),
                Some(Err(_)) => Err(format!(
                    "writing {} failed",
                    dir.join("reference.csv").display()
                )),
            };
            rest.and(reference)
        })
    }

    /// housekeeping.json, estimate.csv and timing.csv.
    fn write_rest(&self, dir: &Path, wall_s: f64) -> Result<(), String> {
        let hk = self.core.controller.housekeeping();
        let (p50, p99, max) = percentiles(self.timing.iter().map(|r| r.step_ns));
        let (cmd_ok, cmd_bad) = self
            .core
            .ground
            .as_ref()
            .map_or((0, 0), |g| (g.counters.accepted, g.counters.rejected));
        let gains = self.core.controller.gains();
        let mut file = HousekeepingFile {
            ground_commands_accepted: Some(cmd_ok),
            ground_commands_rejected: Some(cmd_bad),
            cycles: Some(hk.cycles),
            commands_sent: Some(hk.commands_sent),
            rejects: Some(reject_map(&hk.rejects)),
            rejects_total: Some(hk.rejects.total()),
            mode_changes: Some(hk.mode_changes),
            overruns: Some(hk.overruns),
            worst_step_ns: Some(hk.worst_step_ns),
            step_ns_p50: Some(p50),
            step_ns_p99: Some(p99),
            step_ns_max: Some(max),
            rho_target_m: Some(hk.rho_target_m),
            mu_bar_am2: Some(gains.mu_bar_am2),
            k: Some(gains.k),
            final_mode: Some(self.core.controller.mode().as_str().into()),
            law_scalar: Some(self.core.controller.law_scalar().into()),
            param_hash: Some(format!("{:#018x}", hk.param_hash)),
            timing_rows_dropped: Some(self.timing_dropped),
            states_received: Some(self.core.counters.states_received),
            silent_cycles: Some(self.core.counters.silent_cycles),
            peer_losses: Some(self.core.counters.peer_losses),
            plant_restarts: Some(self.core.counters.plant_restarts),
            wall_s: Some(wall_s),
            realtime_policy: self.realtime_policy.map(Into::into),
            deadlines_skipped: self.deadlines_skipped,
            ..Default::default()
        };
        if let Some(r) = self.core.log_report {
            file.flight_log_cycles = Some(r.cycles);
            file.flight_log_dropped = Some(r.dropped);
        }
        let c = &self.core.controller;
        file.integral_trim_am2 = c.integral_design().map(|_| c.integral_trim_am2());
        let safe = self.core.controller.safe_hold();
        file.safehold_phase = Some(safe.phase.as_str().into());
        if let (Some(r), Some((start_ns, end_ns))) = (safe.rung, safe.capture_ns) {
            file.safehold_rung_kappa = Some(r.kappa);
            file.safehold_mu_s_am2 = Some(r.mu_s_am2);
            file.safehold_certified = Some(safe.certified);
            file.safehold_cert = Some(safe.cert);
            file.safehold_capture_start_s = Some(start_ns as f64 * 1e-9);
            file.safehold_capture_end_s = (end_ns != u64::MAX).then_some(end_ns as f64 * 1e-9);
        }
        if let Some(l) = self.core.ground.as_ref().and_then(|g| g.link.as_ref()) {
            let (tc, tm) = (l.tc_counters, l.tm_counters);
            file.tm_packets = Some(tm.packets);
            file.tm_file_dropped = Some(l.file_dropped());
            file.tm_udp_sent = Some(tm.udp_sent);
            file.tm_udp_decimated = Some(tm.udp_decimated);
            file.tm_udp_errors = Some(tm.udp_errors);
            file.tc_datagrams = Some(tc.datagrams);
            file.tc_dropped = Some(tc.dropped());
            file.tc_malformed = Some(tc.malformed);
            file.tc_truncated = Some(tc.truncated);
            file.tc_oversized = Some(tc.oversized);
            file.tc_wrong_apid = Some(tc.wrong_apid);
            file.tc_bad_crc = Some(tc.bad_crc);
            file.tc_replayed = Some(tc.replayed);
            file.tc_out_of_range = Some(tc.out_of_range);
        }
        if let Some(nav) = &self.core.nav {
            let f = nav.filter();
            file.nav_updates = Some(f.updates());
            file.nav_rejected = Some(f.rejected());
            file.nav_restarts = Some(f.restarts());
            file.nav_prediction_errors = Some(nav.errors());
            file.nav_mean_nis = Some(mean_nis(&self.core.estimates));
            file.estimate_rows_dropped = Some(self.core.estimates_dropped);
            let path = dir.join(estimate::FILE_NAME);
            std::fs::File::create(&path)
                .and_then(|f| estimate::write_rows(f, &self.core.estimates))
                .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
        }
        file.write(dir).map_err(|e| e.to_string())?;
        timing::write_file(&dir.join(timing::FILE_NAME), &self.timing, &[])
            .map_err(|e| e.to_string())
    }

    /// The timing rows so far.
    pub fn timing(&self) -> &[TimingRow] {
        &self.timing
    }
}

/// Appends `row` within the room reserved at start, never growing `rows` in the loop:
/// a run longer than the reservation drops the row and counts it in `dropped`.
fn push_reserved<T>(rows: &mut Vec<T>, row: T, dropped: &mut u64) {
    if rows.len() < rows.capacity() {
        rows.push(row);
    } else {
        *dropped += 1;
    }
}

/// housekeeping.json's `rejects`: every reason by its name, zeros included.
pub fn reject_map(r: &interfaces::RejectCounts) -> BTreeMap<String, u64> {
    RejectReason::ALL
        .iter()
        .map(|&why| (why.as_str().into(), r.get(why)))
        .collect()
}

/// housekeeping.json's `nav_mean_nis`: the mean over the cycles with an update, NaN
/// (written as null) without one.
pub fn mean_nis(rows: &[estimate::Row]) -> f64 {
    let (sum, n) = rows
        .iter()
        .filter_map(|r| r.nis)
        .fold((0.0, 0u64), |(s, n), v| (s + v, n + 1));
    if n > 0 {
        sum / n as f64
    } else {
        f64::NAN
    }
}

/// Median, 99th percentile and maximum of a sample, in its own units (0 when empty).
pub fn percentiles(values: impl Iterator<Item = u64>) -> (u64, u64, u64) {
    let mut v: Vec<u64> = values.collect();
    if v.is_empty() {
        return (0, 0, 0);
    }
    v.sort_unstable();
    let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
    (at(0.5), at(0.99), v[v.len() - 1])
}

/// Real time: the deadline a loop goes on at after a cycle (the core's one rule, which
/// the board's step judging shares).
pub use fsw_core::rate::next_deadline;

pub use runtime::rt::monotonic_ns;

/// What SafeHold is commanding, for the log: the phase and, in a capture, the rung.
fn safehold_text(safe: &fsw_core::safe::SafeHold, mu_bar_am2: f64) -> String {
    use fsw_core::safe::Phase;
    match (safe.phase, safe.rung) {
        (Phase::Capture { .. }, Some(r)) => format!(
            "capturing into the near equilibrium: mu_s = {} A m^2 (kappa {}, {} certificate {:.3}) until t = {}",
            r.mu_s_am2,
            r.kappa,
            if safe.certified { "certified," } else { "UNCERTIFIED," },
            safe.cert,
            safe.capture_ns
                .map_or("?".to_string(), |(_, e)| if e == u64::MAX { "the end (held for good)".into() } else { format!("{} s", e as f64 * 1e-9) })
        ),
        (Phase::Predict { until_ns }, _) => format!(
            "Eq. 10 on the prediction of the last good state until t = {} s, then a capture",
            until_ns as f64 * 1e-9
        ),
        (Phase::Done, _) => format!("capture over, commanding mu_bar = {mu_bar_am2} A m^2"),
        _ => format!("commanding mu_bar = {mu_bar_am2} A m^2"),
    }
}
