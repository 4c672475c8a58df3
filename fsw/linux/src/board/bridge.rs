//! The bridge loop: per lockstep plant state, the timeline entries due and the ground
//! commands received go to the board, then the state; the board's answer is published
//! to the plant, downlinked and recorded. No valid answer by the reply deadline makes
//! the board fly a stale cycle (a Tick frame). At the end of the run the board's final
//! Report is fetched. The plant side is the [`Plant`] trait (iceoryx2 in flight,
//! [`IpcPlant`]), so that the loop runs against a fake in tests.

use super::faults::{self, FaultPlan};
use super::link::{Board, FromBoard};
use super::outputs::{BoardRow, Record};
use super::Res;
use crate::ccsds::link::{GroundLink, RateEvent};
use crate::flight_log::writer::FlightLogWriter;
use crate::flight_log::{Action, ScheduleWhat, Source};
use crate::ground::RefRow;
use crate::ground::TimedCommand;
use crate::process::Failure;
use crate::runner::TimingRow;
use fsw_core::ccsds::table::{
    EVENT_SCHEDULE_DELETED, EVENT_SCHEDULE_EXECUTED, EVENT_SCHEDULE_INSERTED, SOURCE_SIL_CMD,
    SOURCE_TIMELINE,
};
use fsw_core::ccsds::tm::CycleOutput;
use fsw_core::frame::ScheduleNote;
use fsw_core::frame::{self, CommandReply, Kind, Report};
use fsw_core::schedule::{Entry, Origin};
use interfaces::files::estimate;
use interfaces::{CommandAck, DipoleCommand, FswMode, GroundCommand, Housekeeping, PlantState};
use runtime::ipc::{self, FswLink, IpcError, WaitMode};
use std::sync::atomic::Ordering;
use std::sync::mpsc::RecvTimeoutError;
use std::time::{Duration, Instant};

/// `seq` of a command that answers no state (the Linux runner's NO_STATE_SEQ).
pub(crate) const NO_STATE_SEQ: u64 = u64::MAX;
/// How long the board may take to send its Report after the End frame.
const REPORT_TIMEOUT: Duration = Duration::from_secs(10);

/// The fsw's side of the plant and ground services, as the bridge uses them.
pub(crate) trait Plant {
    /// The next plant state within `timeout` (`None` on timeout).
    fn recv_state(&self, timeout: Duration) -> Result<Option<PlantState>, IpcError>;
    /// Publishes a command to the plant (best effort, as the Linux runner).
    fn send_command(&self, cmd: &DipoleCommand);
    /// Publishes housekeeping, where a subscriber service exists.
    fn publish_housekeeping(&self, hk: &Housekeeping);
    /// Publishes a ground command's acknowledgement, where the service exists.
    fn publish_ack(&self, ack: CommandAck);
    /// Appends the ground commands received since the last call to `out`.
    fn receive_ground(&self, out: &mut Vec<GroundCommand>);
    /// CLOCK_MONOTONIC when the ground command subscriber was created, in ns (a
    /// command sent before it is refused: the command-once rule).
    fn started_mono_ns(&self) -> u64;
}

/// The plant and ground services over iceoryx2, as the Linux fsw opens them.
pub(crate) struct IpcPlant {
    plant: FswLink,
    hk_pub: Option<ipc::HousekeepingPublisher>,
    cmd_sub: Option<ipc::GroundCommandSubscriber>,
    ack_pub: Option<ipc::CommandAckPublisher>,
    started_mono_ns: u64,
}

impl IpcPlant {
    /// Opens the fsw's services of `instance`: another fsw holding it is
    /// [`Failure::Busy`]; the housekeeping and ground services are optional.
    pub(crate) fn open(instance: &str) -> Res<Self> {
        let wait_mode = WaitMode::from_env().map_err(|e| Failure::Config(e.to_string()))?;
        let node = ipc::node(&format!("fluxpin-fsw-{instance}"))
            .map_err(|e| Failure::Other(e.to_string()))?;
        let plant = FswLink::fsw(&node, instance, wait_mode).map_err(|e| match e {
            IpcError::AnotherPublisher { .. } => Failure::Busy(e.to_string()),
            e => Failure::Other(e.to_string()),
        })?;
        let hk_pub = ipc::HousekeepingPublisher::open(&node, instance).ok();
        let started_mono_ns = crate::runner::monotonic_ns();
        let cmd_sub = ipc::GroundCommandSubscriber::open(&node, instance).ok();
        let ack_pub = ipc::CommandAckPublisher::open(&node, instance).ok();
        Ok(Self {
            plant,
            hk_pub,
            cmd_sub,
            ack_pub,
            started_mono_ns,
        })
    }
}

impl Plant for IpcPlant {
    fn recv_state(&self, timeout: Duration) -> Result<Option<PlantState>, IpcError> {
        self.plant.recv_timeout(timeout)
    }
    fn send_command(&self, cmd: &DipoleCommand) {
        let _ = self.plant.send(cmd);
    }
    fn publish_housekeeping(&self, hk: &Housekeeping) {
        if let Some(p) = &self.hk_pub {
            let _ = p.send(hk);
        }
    }
    fn publish_ack(&self, ack: CommandAck) {
        if let Some(p) = &self.ack_pub {
            let _ = p.send(&ack);
        }
    }
    fn receive_ground(&self, out: &mut Vec<GroundCommand>) {
        if let Some(sub) = &self.cmd_sub {
            while let Ok(Some(c)) = sub.receive() {
                out.push(c);
            }
        }
    }
    fn started_mono_ns(&self) -> u64 {
        self.started_mono_ns
    }
}

/// How the loop over plant states ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Ending {
    /// The plant sent its end-of-run state.
    EndOfRun,
    /// A signal interrupted the wait for a state.
    Interrupted,
    /// The board is gone ([`Bridge::lost`] says why).
    BoardLost,
}

/// The bridge between the plant and the board during the run.
pub(crate) struct Bridge<P: Plant> {
    board: Board,
    plant: P,
    /// The CCSDS downlink (tm.ccsds, UDP telemetry where `[ground] tm_udp` names one),
    /// fed from the board's answers as the Linux fsw feeds it from its own cycles.
    tm: Option<GroundLink>,
    timeline: Vec<TimedCommand>,
    next_event: usize,
    faults: FaultPlan,
    period_ns: u64,
    reply_timeout: Duration,
    /// What the run recorded (the outputs).
    pub(crate) record: Record,
    /// Why the board is gone, once it is.
    lost: Option<String>,
    /// Ground commands sent to the board and where they came from (for their ack events).
    sent_cmds: Vec<(GroundCommand, u8)>,
    /// The state the board is answering (`rho_m`, `u1_m_s` of `fsw_state`).
    last_state: Option<PlantState>,
    /// The board's mode after its last answer.
    mode: FswMode,
    /// Fsw time of the current state, in ns.
    now_ns: u64,
    /// The flight log of the board's cycles, when the run writes one.
    pub(crate) log: Option<FlightLogWriter>,
    /// Ground commands handed to the board (or refused here) since its last answered
    /// cycle, in order: logged with their acknowledgements before that cycle.
    pending: Vec<(GroundCommand, Source, Option<CommandAck>)>,
    /// Acknowledgements from the board since its last answered cycle.
    acks_heard: Vec<(CommandAck, ScheduleNote)>,
    /// The commands the board's schedule holds, by schedule id (from its notes).
    scheduled: Vec<(u16, GroundCommand, u8)>,
}

/// The flight log's name of a ground link source.
fn log_source(source: u8) -> Source {
    match source {
        SOURCE_TIMELINE => Source::Timeline,
        SOURCE_SIL_CMD => Source::SilCmd,
        _ => Source::Telecommand,
    }
}

/// `run.lockstep_timeout_s` as a duration; a negative or non-finite one is a
/// configuration error.
pub(crate) fn lockstep_timeout(lockstep_timeout_s: f64) -> Res<Duration> {
    Duration::try_from_secs_f64(lockstep_timeout_s).map_err(|e| {
        Failure::Config(format!(
            "run.lockstep_timeout_s = {lockstep_timeout_s}: {e}"
        ))
    })
}

/// The reply deadline for a plant timeout of `lockstep_timeout`: well inside it, so
/// that a stale cycle precedes the plant's re-send, and at most 2 s.
pub(crate) fn reply_timeout(lockstep_timeout: Duration) -> Duration {
    (lockstep_timeout / 3).min(Duration::from_secs(2))
}

/// The flight log's schedule action for an ack of command `cmd_id` with `note`.
fn schedule_action(note: &ScheduleNote, cmd_id: u64, ack: &CommandAck) -> Option<Action> {
    let what = match note.what {
        ScheduleNote::INSERTED => ScheduleWhat::Inserted,
        ScheduleNote::EXECUTED => ScheduleWhat::Executed,
        ScheduleNote::DELETED => ScheduleWhat::Deleted,
        _ => return None,
    };
    Some(Action::Schedule {
        what,
        schedule_id: note.schedule_id,
        exec_time_s: note.exec_time_s,
        cmd_id,
        ack: *ack,
    })
}

impl<P: Plant> Bridge<P> {
    /// A bridge between `plant` and `board`, which starts in Standby with `hk` (its
    /// parameter hash and target set). `estimate_rows` reserves the estimates of a run
    /// with a filter (`nav`), so that no reallocation happens mid-run.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn new(
        board: Board,
        plant: P,
        tm: Option<GroundLink>,
        timeline: Vec<TimedCommand>,
        faults: FaultPlan,
        period_ns: u64,
        reply_timeout: Duration,
        hk: Housekeeping,
        nav: bool,
        estimate_rows: usize,
    ) -> Self {
        // The board boots with an empty schedule (it lives in the board's RAM only).
        tracing::info!(
            "{} (on board: 0 of {}; a rebooted board keeps no time-tagged command)",
            crate::ground::SCHEDULE_EMPTY_AT_START,
            fsw_core::schedule::SCHEDULE_LEN
        );
        let record = Record {
            hk,
            transport: board.transport,
            nav,
            estimates: Vec::with_capacity(if nav { estimate_rows } else { 0 }),
            ..Record::default()
        };
        Self {
            board,
            plant,
            tm,
            timeline,
            next_event: 0,
            faults,
            period_ns,
            reply_timeout,
            record,
            lost: None,
            sent_cmds: Vec::new(),
            last_state: None,
            mode: FswMode::Standby,
            now_ns: 0,
            log: None,
            pending: Vec::new(),
            acks_heard: Vec::new(),
            scheduled: Vec::new(),
        }
    }

    /// One board cycle to the flight log: the commands it took first (with the acks
    /// heard so far; the board answers a command before the cycle after it), then it.
    fn log_cycle(&mut self, state: Option<&PlantState>, cmd: &DipoleCommand) {
        let Some(l) = self.log.as_mut() else {
            return;
        };
        for (c, source, ack) in self.pending.drain(..) {
            let executed = ack.is_none();
            // The first ack of its id answers the command; a second one in the same cycle
            // is its scheduled execution (a tag at the cycle it arrived in).
            let heard = self.acks_heard.iter().position(|(a, _)| a.id == c.id);
            let (ack, note) = match ack {
                Some(a) => (a, ScheduleNote::default()),
                None => heard.map(|i| self.acks_heard.remove(i)).unwrap_or_else(|| {
                    let a =
                        CommandAck::new(c.id, 0, false, "no acknowledgement heard from the board");
                    (a, ScheduleNote::default())
                }),
            };
            l.command(source, executed, &c, &ack);
            if let Some(a) = schedule_action(&note, c.id, &ack) {
                l.action(a);
            }
        }
        // Every other ack heard is a scheduled command the board ran before this cycle's
        // step: logged as the schedule's execution, which a replay runs there too.
        for (a, note) in self.acks_heard.drain(..) {
            if let Some(act) = schedule_action(&note, a.id, &a) {
                l.action(act);
            }
        }
        l.cycle(cmd.t_ns, state, cmd);
    }

    /// A cycle the board may or may not have flown (its answer never came): the log
    /// cannot say which, so it is marked with a drop and replay refuses it by name.
    fn log_uncertain(&mut self) {
        if let Some(l) = self.log.as_mut() {
            l.mark_lost(1);
        }
    }

    /// What the run recorded so far, with the link's and the fault plan's counters.
    pub(crate) fn record(&mut self) -> &Record {
        self.record.frames_sent = self.board.link.frames_sent();
        self.record.host.faults_injected = self.faults.injected();
        &self.record
    }

    /// Why the board was lost, if it was.
    pub(crate) fn lost(&self) -> Option<&str> {
        self.lost.as_deref()
    }

    /// The run's failure if the board was lost: the last plant state it was sent, why,
    /// and that no command was published without it.
    pub(crate) fn lost_failure(&self) -> Option<Failure> {
        let why = self.lost()?;
        Some(Failure::Other(format!(
            "board lost at plant state {}: {why}; telemetry so far is intact (no command was published without the board)",
            self.record.host.states_received.saturating_sub(1)
        )))
    }

    /// Bridges plant states until the plant's end of run, a signal, or the board's loss.
    /// `lockstep_timeout_s` is the plant's (`run.lockstep_timeout_s`): a state missing
    /// that long makes the board fly a stale cycle. An error is the link or the plant
    /// failing.
    pub(crate) fn fly(&mut self, lockstep_timeout_s: f64) -> Res<Ending> {
        let lockstep_timeout = lockstep_timeout(lockstep_timeout_s)?;
        loop {
            let t_wait = Instant::now();
            match self.plant.recv_state(lockstep_timeout) {
                Ok(Some(s)) if s.flags & PlantState::FLAG_END_OF_RUN != 0 => {
                    return Ok(Ending::EndOfRun)
                }
                Ok(Some(s)) => self.state(&s, t_wait.elapsed().as_nanos() as u64)?,
                Ok(None) => {
                    tracing::warn!(
                        "no state from the plant within {lockstep_timeout_s} s: stale cycle on board"
                    );
                    self.tick()?;
                }
                Err(IpcError::Interrupted { .. }) => return Ok(Ending::Interrupted),
                Err(e) => return Err(Failure::Other(e.to_string())),
            }
            if self.lost.is_some() {
                return Ok(Ending::BoardLost);
            }
        }
    }

    /// The board's final counters: an End frame, then its Report, awaited (other
    /// messages handled meanwhile) for at most [`REPORT_TIMEOUT`]. `None` when the board
    /// is lost, the End frame cannot be written, or no Report came.
    pub(crate) fn final_report(&mut self) -> Option<Report> {
        if self.lost.is_some() || self.board.link.send(Kind::End, &[], None).is_err() {
            return None;
        }
        let t0 = Instant::now();
        while t0.elapsed() < REPORT_TIMEOUT {
            match self
                .board
                .rx
                .recv_timeout(REPORT_TIMEOUT.saturating_sub(t0.elapsed()))
            {
                Ok(FromBoard::Report(r)) => return Some(*r),
                Ok(m) => self.handle_other(m),
                Err(_) => return None,
            }
        }
        None
    }

    /// Closes the downlink (its error logged: the run's other outputs still count).
    pub(crate) fn finish_downlink(&mut self) {
        if let Some(Err(e)) = self.tm.as_mut().map(GroundLink::finish) {
            tracing::error!("{e}");
        }
    }

    /// A board message other than the awaited answer: acks, refusals, the loss, and a
    /// late command (published: the plant matches commands to states by seq).
    fn handle_other(&mut self, m: FromBoard) {
        match m {
            FromBoard::Ack(a, note) => self.ack(a, note),
            FromBoard::Refused(e) => {
                self.record.host.frames_refused += 1;
                tracing::warn!("board frame refused: {e}");
            }
            FromBoard::Lost(why) => {
                self.lost.get_or_insert(why);
            }
            FromBoard::Command { reply, .. } => self.publish(&reply, 0, 0),
            // After its schedule_list's ack (whose event is already down): the packet the
            // Linux fsw sends from its own schedule, at the same fsw time.
            FromBoard::Schedule(l) => {
                if let Some(tm) = self.tm.as_mut() {
                    tm.schedule_list(&l, self.now_ns);
                }
            }
            FromBoard::Hello(_) | FromBoard::Ready(_) | FromBoard::Report(_) => {}
        }
    }

    /// A ground command's acknowledgement from the board (and what the board's schedule
    /// did with it): counted, logged, published and downlinked as the event of the command
    /// it answers, with the schedule's event.
    fn ack(&mut self, a: CommandAck, note: ScheduleNote) {
        self.record.host.acks += 1;
        if self.log.is_some() {
            self.acks_heard.push((a, note));
        }
        if a.is_accepted() {
            self.record.acks_ok += 1;
            tracing::info!("ground command {} accepted on board: {}", a.id, a.reason());
        } else {
            self.record.acks_bad += 1;
            tracing::warn!("ground command {} rejected on board: {}", a.id, a.reason());
        }
        self.plant.publish_ack(a);
        let sent = self
            .sent_cmds
            .iter()
            .rev()
            .find(|(c, _)| c.id == a.id)
            .copied();
        // The entry the note names: the command queued now, or the one queued earlier.
        let entry = match note.what {
            ScheduleNote::INSERTED => sent.map(|(c, source)| {
                self.scheduled.push((note.schedule_id, c, source));
                (c, source)
            }),
            ScheduleNote::EXECUTED | ScheduleNote::DELETED => self
                .scheduled
                .iter()
                .position(|(id, _, _)| *id == note.schedule_id)
                .map(|i| {
                    let (_, c, source) = self.scheduled.remove(i);
                    (c, source)
                }),
            _ => None,
        }
        .map(|(cmd, source)| Entry {
            id: note.schedule_id,
            exec_time_s: note.exec_time_s,
            cmd,
            origin: Origin {
                source,
                ..Origin::default()
            },
        });
        let Some(tm) = self.tm.as_mut() else {
            return;
        };
        if let (ScheduleNote::EXECUTED, Some(e)) = (note.what, &entry) {
            tm.schedule_event(EVENT_SCHEDULE_EXECUTED, e, &a, self.now_ns, self.mode);
        }
        if let Some((cmd, source)) = sent {
            // Executed on arrival, before the step: the mode change (if any)
            // follows as its own event with the cycle's answer.
            tm.ack(source, &cmd, &a, None, self.now_ns, self.mode, self.mode);
        }
        let kind = match note.what {
            ScheduleNote::INSERTED => Some(EVENT_SCHEDULE_INSERTED),
            ScheduleNote::DELETED => Some(EVENT_SCHEDULE_DELETED),
            _ => None,
        };
        if let (Some(kind), Some(e)) = (kind, &entry) {
            tm.schedule_event(kind, e, &a, self.now_ns, self.mode);
        }
    }

    /// Publishes one board answer: to the downlink, the estimates, the plant, timing.csv
    /// (`wait_ns` waiting for the state, `round_trip_ns` from the state sent to the
    /// answer) and housekeeping.
    fn publish(&mut self, r: &CommandReply, wait_ns: u64, round_trip_ns: u64) {
        if r.cmd.seq == NO_STATE_SEQ {
            self.record.host.stale_commands += 1;
        }
        // The step as the board measured and judged it (fsw_core::rate), into housekeeping
        // before the downlink reads it, as the Linux fsw records its step before its TM.
        let hk = &mut self.record.hk;
        hk.last_step_ns = r.step_ns;
        hk.worst_step_ns = hk.worst_step_ns.max(r.step_ns);
        if r.overran {
            hk.overruns += 1;
        }
        self.downlink(r);
        if r.overran {
            let (cycle, mode) = (self.record.hk.cycles, self.mode);
            if let Some(tm) = self.tm.as_mut() {
                let e = RateEvent::Overrun {
                    took_ns: r.step_ns,
                    period_ns: self.period_ns,
                };
                tm.rate_event(e, r.cmd.t_ns, cycle, mode);
            }
        }
        // Every board cycle the host hears of, as the Linux runner keeps every cycle's.
        let n = &r.nav;
        if n.valid {
            self.record.estimates.push(estimate::Row {
                t_s: n.t_ns as f64 * 1e-9,
                seq: n.seq,
                x: n.x,
                rho_sd_m: n.rho_sd_m,
                u1_sd_m_s: n.u1_sd_m_s,
                nis: n.nis,
                rejected: n.rejected,
            });
        }
        self.plant.send_command(&r.cmd);
        // step_ns and cycle_ns: the host's wall time from sending the state to the answer.
        let timing = &mut self.record.timing;
        timing.push(TimingRow {
            cycle: timing.len() as u64 + 1,
            seq: r.cmd.seq,
            wait_or_late_ns: wait_ns,
            step_ns: round_trip_ns,
            cycle_ns: round_trip_ns,
        });
        let hk = &mut self.record.hk;
        hk.commands_sent += 1;
        hk.set_mode(r.cmd.mode().unwrap_or(FswMode::Standby));
        self.plant.publish_housekeeping(hk);
    }

    /// Waits for the Command answering link frame `answers`; others are handled on the way.
    fn await_reply(&mut self, answers: u16) -> Option<CommandReply> {
        let deadline = Instant::now() + self.reply_timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.board.rx.recv_timeout(left) {
                Ok(FromBoard::Command { answers: a, reply }) if a == answers => return Some(reply),
                Ok(m) => {
                    self.handle_other(m);
                    if self.lost.is_some() {
                        return None;
                    }
                }
                Err(RecvTimeoutError::Timeout) => return None,
                Err(RecvTimeoutError::Disconnected) => {
                    self.lost.get_or_insert("the UART reader stopped".into());
                    return None;
                }
            }
        }
    }

    /// The board's answer to the ground link, as the Linux runner sends its cycle: a mode
    /// change as an event, then `fsw_state` (rho_m and u1_m_s as the board used them: the
    /// filter's estimate with one, the state answered without, NaN on a stale cycle) and
    /// housekeeping when due.
    fn downlink(&mut self, r: &CommandReply) {
        let mode = r.cmd.mode().unwrap_or(FswMode::Standby);
        let answered = self
            .last_state
            .filter(|s| r.cmd.seq != NO_STATE_SEQ && s.seq == r.cmd.seq);
        let (rho_m, u1_m_s) = match (self.record.nav, answered) {
            (true, _) if r.nav.valid => (r.nav.x[2], r.nav.x[3]),
            (false, Some(s)) => (s.rho_m, s.u1_m_s),
            _ => (f64::NAN, f64::NAN),
        };
        let Some(tm) = self.tm.as_mut() else {
            return;
        };
        if mode != self.mode {
            tm.mode_change(self.mode, mode, r.cmd.t_ns, self.record.hk.cycles);
        }
        self.mode = mode;
        let out = CycleOutput {
            t_ns: r.cmd.t_ns,
            seq: r.cmd.seq,
            mode,
            flags: r.cmd.flags,
            rho_m,
            rho_ref_m: r.rho_ref_m,
            u1_m_s,
            mu_cmd_am2: r.cmd.mu_fp_am2,
            coil_current_a: answered.map_or(f64::NAN, |s| s.coil_current_a),
            nav_nis: if self.record.nav {
                r.nav.nis.unwrap_or(f64::NAN)
            } else {
                f64::NAN
            },
            // The board flies lockstep only: its run time is the simulated time.
            t_run_s: r.cmd.t_ns as f64 * 1e-9,
        };
        tm.cycle(
            &out,
            &self.record.hk,
            (self.record.acks_ok, self.record.acks_bad),
            0,
        );
    }

    fn send_ground(&mut self, cmd: &GroundCommand, source: u8) -> Res<()> {
        let mut b = [0u8; frame::GROUND_LEN];
        frame::put_ground(cmd, self.now_ns, &mut b);
        self.board.link.send(Kind::Ground, &b, None)?;
        self.record.host.ground_sent += 1;
        self.sent_cmds.push((*cmd, source));
        if self.log.is_some() {
            self.pending.push((*cmd, log_source(source), None));
        }
        Ok(())
    }

    /// The timeline entries due at `now_ns`, to the board.
    fn send_timeline(&mut self, now_ns: u64) -> Res<()> {
        while let Some(tc) = self.timeline.get(self.next_event) {
            if tc.t_s * 1e9 > now_ns as f64 {
                break;
            }
            let cmd = tc.cmd;
            self.send_ground(&cmd, SOURCE_TIMELINE)?;
            self.next_event += 1;
        }
        Ok(())
    }

    /// The ground commands received, to the board, for state `k` at `now_ns`.
    fn send_received_ground(&mut self, k: u64, now_ns: u64) -> Res<()> {
        let mut received = Vec::new();
        self.plant.receive_ground(&mut received);
        for c in &received {
            // The command-once rule, as in the fsw: an old sample kept by the service for
            // a late subscriber is refused here and never reaches the board.
            if let Some(refused) =
                crate::ground::sent_before_start(c, self.plant.started_mono_ns(), k)
            {
                tracing::warn!("ground command {} rejected: {}", c.id, refused.reason());
                self.record.acks_bad += 1;
                self.plant.publish_ack(refused);
                if self.log.is_some() {
                    self.pending.push((*c, Source::SilCmd, Some(refused)));
                }
                if let Some(tm) = self.tm.as_mut() {
                    tm.ack(
                        SOURCE_SIL_CMD,
                        c,
                        &refused,
                        None,
                        now_ns,
                        self.mode,
                        self.mode,
                    );
                }
                continue;
            }
            self.send_ground(c, SOURCE_SIL_CMD)?;
        }
        Ok(())
    }

    /// The frame of state `s` to the board (with the frame and reply faults due), then
    /// the process fault due; returns the frame's link sequence.
    fn send_state(&mut self, s: &PlantState) -> Res<u16> {
        let k = s.seq;
        let mut b = [0u8; frame::STATE_LEN];
        frame::put_state(s, &mut b);
        let fault = self.faults.take_frame_fault(k);
        if self.faults.take_reply_flip(k) {
            self.board.corrupt_reply.store(true, Ordering::Release);
        }
        let sent = self.board.link.send(Kind::State, &b, fault)?;
        if let Some(f) = fault {
            tracing::warn!("fault injected: {f:?} on the frame of state {k}");
        }
        if let Some(f) = self.faults.take_process_fault(k) {
            faults::apply_to_qemu(f, &self.board.qemu, k);
        }
        Ok(sent)
    }

    /// One state from the plant, waited for `wait_ns`: commands due, the state, the
    /// board's answer (or a stale cycle when none comes in time).
    fn state(&mut self, s: &PlantState, wait_ns: u64) -> Res<()> {
        self.record.host.states_received += 1;
        let k = s.seq;
        let now_ns = k.saturating_mul(self.period_ns);
        self.now_ns = now_ns;
        self.last_state = Some(*s);
        self.send_timeline(now_ns)?;
        self.send_received_ground(k, now_ns)?;
        let t0 = Instant::now();
        let sent = self.send_state(s)?;
        if let Some(r) = self.await_reply(sent) {
            self.record.board_rows.push(BoardRow {
                cycle: self.record.hk.cycles,
                seq: k,
                instructions: r.instructions,
                redesigned: r.redesigned,
            });
            self.record.hk.cycles += 1;
            self.record.reference.push(RefRow {
                t_ns: now_ns,
                rho_ref_m: r.rho_ref_m,
                mu_ref_am2: r.mu_ref_am2,
            });
            self.log_cycle(Some(s), &r.cmd);
            self.publish(&r, wait_ns, t0.elapsed().as_nanos() as u64);
            return Ok(());
        }
        if self.lost.is_some() {
            return Ok(());
        }
        self.log_uncertain();
        // No valid answer by the deadline: the board flies a stale cycle.
        self.record.host.reply_timeouts += 1;
        tracing::warn!(
            "no valid answer from the board to state {k} within {:.3} s: stale cycle (Tick); the plant re-sends the state",
            self.reply_timeout.as_secs_f64()
        );
        self.tick()
    }

    /// A stale cycle: a Tick frame, and the board's answer (a command of no state)
    /// published if it comes in time.
    fn tick(&mut self) -> Res<()> {
        let t0 = Instant::now();
        let sent = self.board.link.send(Kind::Tick, &[], None)?;
        self.record.host.ticks_sent += 1;
        if let Some(r) = self.await_reply(sent) {
            self.record.hk.cycles += 1;
            self.log_cycle(None, &r.cmd);
            self.publish(&r, 0, t0.elapsed().as_nanos() as u64);
        } else {
            self.log_uncertain();
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::board::faults::Qemu;
    use crate::board::link::tests::{board_frame, command_frame, NO_PID};
    use std::cell::RefCell;
    use std::collections::VecDeque;
    use std::io::{Read, Write};
    use std::os::unix::net::UnixStream;

    /// A plant that delivers `states` (then the end of run), and keeps what it is sent.
    #[derive(Default)]
    struct FakePlant {
        states: RefCell<VecDeque<Option<PlantState>>>,
        commands: RefCell<Vec<DipoleCommand>>,
        hk: RefCell<Vec<Housekeeping>>,
        acks: RefCell<Vec<CommandAck>>,
        ground: RefCell<Vec<GroundCommand>>,
    }

    impl Plant for FakePlant {
        fn recv_state(&self, _timeout: Duration) -> Result<Option<PlantState>, IpcError> {
            Ok(self
                .states
                .borrow_mut()
                .pop_front()
                .unwrap_or(Some(PlantState {
                    flags: PlantState::FLAG_END_OF_RUN,
                    ..PlantState::default()
                })))
        }
        fn send_command(&self, cmd: &DipoleCommand) {
            self.commands.borrow_mut().push(*cmd);
        }
        fn publish_housekeeping(&self, hk: &Housekeeping) {
            self.hk.borrow_mut().push(*hk);
        }
        fn publish_ack(&self, ack: CommandAck) {
            self.acks.borrow_mut().push(ack);
        }
        fn receive_ground(&self, out: &mut Vec<GroundCommand>) {
            out.append(&mut self.ground.borrow_mut());
        }
        fn started_mono_ns(&self) -> u64 {
            0
        }
    }

    /// How the fake board treats state frames.
    #[derive(Clone, Copy)]
    enum Answer {
        /// Answers every State and Tick.
        All,
        /// Ignores the State frame of this plant seq (answers its Tick).
        IgnoreState(u64),
        /// Closes the link on the State frame of this plant seq.
        DieAt(u64),
    }

    fn reply_for(seq: u64, instructions: u64) -> CommandReply {
        let mut r = CommandReply::default();
        r.cmd.seq = seq;
        r.cmd.t_ns = seq.wrapping_mul(100_000_000);
        r.cmd.mu_fp_am2 = 0.5 + seq as f64;
        r.cmd.set_mode(FswMode::Regulate);
        r.instructions = instructions;
        r.redesigned = seq == 2;
        r.rho_ref_m = 1.0 + seq as f64 * 0.25;
        r.mu_ref_am2 = 2.0;
        r
    }

    /// The board's side: answers as `answer` says, acks ground commands, reports on End
    /// and stops. Returns the kinds of the frames it received.
    fn fake_board(mut s: UnixStream, answer: Answer) -> Vec<Kind> {
        let mut d = frame::Deframer::new();
        let mut seq = 0u16;
        let mut kinds = Vec::new();
        let mut buf = [0u8; 512];
        loop {
            let n = match s.read(&mut buf) {
                Ok(0) | Err(_) => return kinds,
                Ok(n) => n,
            };
            for &b in &buf[..n] {
                let Ok(Some(len)) = d.push(b) else { continue };
                let Ok(f) = frame::decode(d.block_mut(len)) else {
                    continue;
                };
                kinds.push(f.kind);
                seq += 1;
                let out = match f.kind {
                    Kind::State => {
                        let st = frame::get_state(f.body);
                        match answer {
                            Answer::DieAt(k) if st.seq == k => return kinds,
                            Answer::IgnoreState(k) if st.seq == k => continue,
                            _ => command_frame(seq, f.seq, &reply_for(st.seq, 1000 + st.seq)),
                        }
                    }
                    Kind::Tick => command_frame(seq, f.seq, &reply_for(NO_STATE_SEQ, 40)),
                    Kind::Ground => {
                        let (c, _) = frame::get_ground(f.body);
                        let mut b = [0u8; frame::ACK_LEN];
                        frame::put_ack(&CommandAck::new(c.id, 0, c.id % 2 == 1, "ok"), &mut b);
                        board_frame(Kind::Ack, seq, f.seq, &b)
                    }
                    Kind::End => {
                        let mut r = Report::default();
                        r.hk.cycles = 77;
                        r.stale_ticks = 5;
                        let mut b = [0u8; Report::LEN];
                        r.put(&mut b);
                        board_frame(Kind::Report, seq, f.seq, &b)
                    }
                    _ => continue,
                };
                // The End is the last frame of a run; the host's reader thread keeps
                // its end of the socket open, so no end of file would come.
                if s.write_all(&out).is_err() || f.kind == Kind::End {
                    return kinds;
                }
            }
        }
    }

    fn state(seq: u64) -> PlantState {
        PlantState {
            seq,
            t_ns: seq * 100_000_000,
            rho_m: 10.0 + seq as f64,
            ..PlantState::default()
        }
    }

    fn bridge(
        answer: Answer,
        states: Vec<Option<PlantState>>,
        timeline: Vec<TimedCommand>,
    ) -> (Bridge<FakePlant>, std::thread::JoinHandle<Vec<Kind>>) {
        let (host, qemu_end) = UnixStream::pair().unwrap();
        let t = std::thread::spawn(move || fake_board(qemu_end, answer));
        let rx = host.try_clone().unwrap();
        let board = Board::over(rx, host, Qemu::new(NO_PID), "uart");
        let plant = FakePlant {
            states: RefCell::new(states.into()),
            ..FakePlant::default()
        };
        let hk = Housekeeping {
            param_hash: 0x1234,
            ..Housekeeping::default()
        };
        let b = Bridge::new(
            board,
            plant,
            None,
            timeline,
            FaultPlan::default(),
            100_000_000,
            Duration::from_millis(200),
            hk,
            false,
            0,
        );
        (b, t)
    }

    #[test]
    fn every_answer_is_published_recorded_and_the_report_fetched() {
        let (mut br, board) = bridge(
            Answer::All,
            (0..4).map(|k| Some(state(k))).collect(),
            vec![],
        );
        assert_eq!(br.fly(5.0).unwrap(), Ending::EndOfRun);
        let report = br.final_report().unwrap();
        assert_eq!(report.hk.cycles, 77);
        assert_eq!(report.stale_ticks, 5);
        let cmds = br.plant.commands.borrow().clone();
        assert_eq!(
            cmds,
            (0..4).map(|k| reply_for(k, 0).cmd).collect::<Vec<_>>()
        );
        let rec = br.record();
        assert_eq!(rec.hk.cycles, 4);
        assert_eq!(rec.hk.commands_sent, 4);
        assert_eq!(rec.hk.param_hash, 0x1234);
        assert_eq!(rec.hk.mode, FswMode::Regulate as u32);
        assert_eq!(
            rec.board_rows,
            (0..4)
                .map(|k| BoardRow {
                    cycle: k,
                    seq: k,
                    instructions: 1000 + k,
                    redesigned: k == 2
                })
                .collect::<Vec<_>>()
        );
        assert_eq!(
            rec.reference,
            (0..4)
                .map(|k| RefRow {
                    t_ns: k * 100_000_000,
                    rho_ref_m: 1.0 + k as f64 * 0.25,
                    mu_ref_am2: 2.0
                })
                .collect::<Vec<_>>()
        );
        let timing: Vec<(u64, u64)> = rec.timing.iter().map(|t| (t.cycle, t.seq)).collect();
        assert_eq!(timing, vec![(1, 0), (2, 1), (3, 2), (4, 3)]);
        assert_eq!(rec.frames_sent, 5, "4 states and the End");
        assert_eq!(rec.host.states_received, 4);
        assert_eq!(rec.host.reply_timeouts, 0);
        assert_eq!(rec.host.ticks_sent, 0);
        assert_eq!(rec.transport, "uart");
        assert!(br.lost_failure().is_none());
        assert_eq!(br.plant.hk.borrow().len(), 4);
        drop(br);
        let kinds = board.join().unwrap();
        assert_eq!(kinds.last(), Some(&Kind::End));
    }

    #[test]
    fn a_missing_answer_is_a_reply_timeout_and_a_stale_tick_cycle() {
        let (mut br, _board) = bridge(
            Answer::IgnoreState(1),
            (0..3).map(|k| Some(state(k))).collect(),
            vec![],
        );
        assert_eq!(br.fly(5.0).unwrap(), Ending::EndOfRun);
        let seqs: Vec<u64> = br.plant.commands.borrow().iter().map(|c| c.seq).collect();
        assert_eq!(seqs, vec![0, NO_STATE_SEQ, 2], "no command answers state 1");
        let rec = br.record();
        assert_eq!(rec.host.reply_timeouts, 1);
        assert_eq!(rec.host.ticks_sent, 1);
        assert_eq!(rec.host.stale_commands, 1);
        assert_eq!(rec.hk.cycles, 3, "the stale cycle counts as a board cycle");
        assert_eq!(
            rec.board_rows.len(),
            2,
            "board.csv has answered states only"
        );
        assert_eq!(rec.reference.len(), 2);
        assert_eq!(rec.timing.len(), 3);
    }

    #[test]
    fn a_plant_timeout_makes_the_board_fly_a_stale_cycle() {
        let (mut br, _board) = bridge(Answer::All, vec![Some(state(0)), None], vec![]);
        assert_eq!(br.fly(0.01).unwrap(), Ending::EndOfRun);
        let rec = br.record();
        assert_eq!(rec.host.ticks_sent, 1);
        assert_eq!(
            rec.host.reply_timeouts, 0,
            "the board did not miss a deadline"
        );
        assert_eq!(rec.host.stale_commands, 1);
    }

    #[test]
    fn a_lost_board_ends_the_run_with_an_error_naming_the_state() {
        let (mut br, _board) = bridge(
            Answer::DieAt(2),
            (0..5).map(|k| Some(state(k))).collect(),
            vec![],
        );
        assert_eq!(br.fly(5.0).unwrap(), Ending::BoardLost);
        assert_eq!(
            br.lost(),
            Some("the board closed its UART link (QEMU ended)")
        );
        assert!(br.final_report().is_none(), "no End to a lost board");
        assert_eq!(
            br.plant.commands.borrow().len(),
            2,
            "nothing published for state 2"
        );
        let e = br.lost_failure().unwrap();
        assert!(matches!(e, Failure::Other(_)), "a lost board is exit 1");
        assert_eq!(
            crate::process::exit_code("t", Err(e)),
            std::process::ExitCode::from(1)
        );
        let (mut br, _board) = bridge(
            Answer::DieAt(2),
            (0..5).map(|k| Some(state(k))).collect(),
            vec![],
        );
        br.fly(5.0).unwrap();
        assert_eq!(
            br.lost_failure().unwrap().into_message(),
            "board lost at plant state 2: the board closed its UART link (QEMU ended); telemetry so far is intact (no command was published without the board)"
        );
    }

    #[test]
    fn timeline_commands_go_before_the_state_due_and_their_acks_are_counted() {
        let cmd = |id: u64| GroundCommand {
            id,
            ..GroundCommand::default()
        };
        let timeline = vec![
            TimedCommand {
                t_s: 0.1,
                cmd: cmd(1),
            },
            TimedCommand {
                t_s: 0.1,
                cmd: cmd(2),
            },
            TimedCommand {
                t_s: 0.25,
                cmd: cmd(3),
            },
        ];
        let (mut br, board) = bridge(
            Answer::All,
            (0..4).map(|k| Some(state(k))).collect(),
            timeline,
        );
        br.fly(5.0).unwrap();
        br.final_report();
        let rec = br.record();
        assert_eq!(rec.host.ground_sent, 3);
        // The fake board accepts odd ids.
        assert_eq!((rec.acks_ok, rec.acks_bad), (2, 1));
        let ids: Vec<u64> = br.plant.acks.borrow().iter().map(|a| a.id).collect();
        assert_eq!(ids, vec![1, 2, 3]);
        drop(br);
        let kinds = board.join().unwrap();
        use Kind::{End, Ground, State};
        assert_eq!(
            kinds,
            vec![State, Ground, Ground, State, State, Ground, State, End],
            "t = 0.1 s is due at state 1, t = 0.25 s at state 3"
        );
    }

    #[test]
    fn reply_deadline_is_a_third_of_the_plant_timeout_at_most_2_s() {
        assert_eq!(
            reply_timeout(Duration::from_secs(3)),
            Duration::from_secs(1)
        );
        assert_eq!(
            reply_timeout(Duration::from_secs(30)),
            Duration::from_secs(2)
        );
        assert_eq!(lockstep_timeout(1.5).unwrap(), Duration::from_millis(1500));
        let e = lockstep_timeout(-1.0).unwrap_err();
        assert!(matches!(e, Failure::Config(_)));
        assert!(e
            .into_message()
            .starts_with("run.lockstep_timeout_s = -1: "));
    }
}
