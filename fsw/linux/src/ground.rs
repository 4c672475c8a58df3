//! The fsw's ground interface: the scenario's command timeline and commands over iceoryx2.
//!
//! This module owns how commands reach [`fsw_core::commands::execute`]:
//!
//! - a scenario's `[[events]]` timeline ([`interfaces::scenario::TimedEvent`], parsed and
//!   checked with the scenario: `{ t_s = .., command = "set-target", rho_m = .., rate_m_s = .. }`,
//!   `{ command = "set-mode", mode = "safehold" }`, `{ command = "ping" }` or
//!   `{ command = "activate-gains" }`). The fsw executes each
//!   at the first cycle whose time is at or after `t_s`, before that cycle's step: in
//!   lockstep that is a fixed cycle boundary of simulated time, so a timeline replays
//!   bit for bit. (The fsw, not the launcher, delivers it: only the lockstep pair knows
//!   simulated time, and a message from a third process could not land on a chosen cycle.)
//! - `fluxpin/<instance>/ground_cmd`, answered on `fluxpin/<instance>/cmd_ack`
//!   (`sil cmd` is the ground side), polled once per cycle without blocking.
//! - CCSDS telecommands over UDP (`[ground] tc_udp`), checked by
//!   [`crate::ccsds::link`] (APID, length, CRC, range, replay) and executed here like the
//!   others. Every acknowledgement, from every source, also goes down as an `event`
//!   packet when a [`GroundLink`] is open.
//!
//! The command-once rule ([`sent_before_start`]): a command is executed at most once,
//! and never by an fsw that started after it was sent. `sil cmd` stamps its command with
//! CLOCK_MONOTONIC; one stamped before this fsw started listening (iceoryx2 keeps the
//! last sample for a late subscriber) is answered "rejected: sent before this fsw
//! started" and changes nothing. A telecommand cannot outlive its fsw (the socket is
//! opened by the fsw, so an earlier datagram was never queued on it), and one executed
//! already is refused as replayed.
//!
//! It also keeps the reference log (t, rho_ref, mu_ref per cycle) the launcher plots
//! against the telemetry.

use crate::ccsds::link::{GroundLink, TC_PER_CYCLE};
use crate::flight_log::writer::FlightLogWriter;
use crate::flight_log::Source;
use crate::flight_log::{Action, ScheduleWhat};
use fsw_core::ccsds::table::{
    EVENT_SCHEDULE_DELETED, EVENT_SCHEDULE_EXECUTED, EVENT_SCHEDULE_INSERTED, SOURCE_SIL_CMD,
    SOURCE_TC, SOURCE_TIMELINE,
};
use fsw_core::ccsds::tc::Telecommand;
use fsw_core::ccsds::tm::CycleOutput;
use fsw_core::commands::CommandCounters;
use fsw_core::control::{Controller, Scalar};
use fsw_core::schedule::{Happened, Origin, Outcome, Schedule, SCHEDULE_LEN};
use interfaces::files::text::push_f64;
use interfaces::scenario::{validate_events, EventCommand, TimedEvent};
use interfaces::{CommandAck, CommandKind, FswMode, GroundCommand};
use runtime::ipc::{CommandAckPublisher, GroundCommandSubscriber, IpcService, PortOpenError};
use std::io::Write;
use std::path::Path;

/// One timeline entry, parsed and checked at start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimedCommand {
    /// When, in seconds of run time.
    pub t_s: f64,
    /// What.
    pub cmd: GroundCommand,
}

/// The scenario's `[[events]]` as commands sorted by time (a stable sort: entries of one
/// time keep their file order), each with its id (the entry's place in the file, from 1).
/// The entries are checked again here ([`validate_events`]: the same check as the
/// scenario file's), since a caller may build them in code.
pub fn parse_timeline(events: &[TimedEvent]) -> Result<Vec<TimedCommand>, String> {
    validate_events(events).map_err(|e| e.to_string())?;
    let mut out: Vec<TimedCommand> = events
        .iter()
        .enumerate()
        .map(|(i, e)| {
            let mut cmd = GroundCommand {
                id: i as u64 + 1,
                ..GroundCommand::default()
            };
            match e.command {
                EventCommand::Ping => cmd.kind = CommandKind::Ping as u32,
                EventCommand::ActivateGains => cmd.kind = CommandKind::ActivateGains as u32,
                EventCommand::ScheduleList => cmd.kind = CommandKind::ScheduleList as u32,
                EventCommand::SetTarget => {
                    cmd.kind = CommandKind::SetTarget as u32;
                    cmd.target_rho_m = e.rho_m.unwrap_or(f64::NAN);
                    cmd.rate_m_s = e.rate_m_s.unwrap_or(0.0);
                }
                EventCommand::SetMode => {
                    cmd.kind = CommandKind::SetMode as u32;
                    cmd.mode = e.mode.map_or(u32::MAX, |m| m.fsw_mode().as_u32());
                }
            }
            cmd.exec_time_s = e.exec_time_s.unwrap_or(0.0);
            TimedCommand { t_s: e.t_s, cmd }
        })
        .collect();
    out.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
    Ok(out)
}

/// The mode of a command-line or timeline name.
pub fn mode_from_str(s: &str) -> Option<FswMode> {
    FswMode::ALL.iter().copied().find(|m| m.as_str() == s)
}

/// The reason a command stamped before this fsw started is refused with.
pub const SENT_BEFORE_START: &str =
    "sent before this fsw started: not executed (a command runs once, on the fsw running when it was sent)";

/// The command-once rule: the refusal of `cmd` when it was sent (`sent_mono_ns`,
/// CLOCK_MONOTONIC) before `started_mono_ns`, the instant this fsw began listening; an
/// unstamped command (0) is refused too, since nothing says it is not an old one.
/// `None`: it may be executed.
pub fn sent_before_start(
    cmd: &GroundCommand,
    started_mono_ns: u64,
    cycle: u64,
) -> Option<CommandAck> {
    (cmd.sent_mono_ns < started_mono_ns)
        .then(|| CommandAck::new(cmd.id, cycle, false, SENT_BEFORE_START))
}

/// One row of the reference log (reference.csv), the Linux fsw's and the board bridge's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RefRow {
    /// The cycle's time, in ns.
    pub t_ns: u64,
    /// The separation the law held the cycle to, in metres.
    pub rho_ref_m: f64,
    /// The feedforward dipole of the cycle, in A m^2.
    pub mu_ref_am2: f64,
}

/// The fsw's ground side: timeline, command service, acknowledgements, reference log.
pub struct Ground {
    timeline: Vec<TimedCommand>,
    next: usize,
    sub: Option<GroundCommandSubscriber>,
    ack: Option<CommandAckPublisher>,
    /// Accepted and rejected counts.
    pub counters: CommandCounters,
    log: Vec<RefRow>,
    /// The CCSDS link (tm.ccsds, UDP telemetry and telecommands), if open.
    pub link: Option<GroundLink>,
    /// CLOCK_MONOTONIC when this fsw began listening for commands, in ns.
    started_mono_ns: u64,
    /// The on-board schedule of time-tagged commands.
    schedule: Schedule,
}

/// When a command is taken: run time, the cycle's clock, the cycle.
#[derive(Debug, Clone, Copy)]
struct At {
    t_ns: u64,
    now_ns: u64,
    cycle: u64,
}

/// What every fsw says at start: the schedule lives in RAM, so a restart loses it.
pub const SCHEDULE_EMPTY_AT_START: &str = "schedule empty at start";

impl Ground {
    /// A ground interface with `timeline`; `node`/`instance` open the command services
    /// (None: timeline only). `max_cycles` sizes the reference log.
    pub fn new(
        timeline: Vec<TimedCommand>,
        node: Option<(&iceoryx2::node::Node<IpcService>, &str)>,
        max_cycles: usize,
    ) -> Result<Self, String> {
        // Before the subscriber exists: a command sent after this instant can reach this
        // fsw only as a new sample.
        let started_mono_ns = runtime::rt::monotonic_ns();
        let (sub, ack) = match node {
            None => (None, None),
            Some((node, instance)) => {
                let sub = GroundCommandSubscriber::open(node, instance).map_err(|e| match e {
                    PortOpenError::Port(e) => format!("ground command subscriber: {e}"),
                    e => e.to_string(),
                })?;
                let ack = CommandAckPublisher::open(node, instance).map_err(|e| match e {
                    PortOpenError::Port(e) => format!("command acknowledgement publisher: {e}"),
                    e => e.to_string(),
                })?;
                (Some(sub), Some(ack))
            }
        };
        tracing::info!(
            "{SCHEDULE_EMPTY_AT_START} (0 of {SCHEDULE_LEN}; time-tagged commands of an earlier fsw are gone)"
        );
        Ok(Self {
            schedule: Schedule::new(),
            timeline,
            next: 0,
            sub,
            ack,
            counters: CommandCounters::default(),
            log: Vec::with_capacity(max_cycles),
            link: None,
            started_mono_ns,
        })
    }

    /// Flies `link` as this fsw's CCSDS link.
    pub fn with_link(mut self, link: GroundLink) -> Self {
        self.link = Some(link);
        self
    }

    /// After a cycle: its `fsw_state` (and housekeeping when due) to the link.
    pub fn downlink(&mut self, out: &CycleOutput, hk: &interfaces::Housekeeping, late_ns: u64) {
        let counts = (self.counters.accepted, self.counters.rejected);
        if let Some(l) = self.link.as_mut() {
            l.cycle(out, hk, counts, late_ns);
        }
    }

    /// A mode change, as an `event` packet.
    pub fn mode_change(&mut self, from: FswMode, to: FswMode, t_ns: u64, cycle: u64) {
        if let Some(l) = self.link.as_mut() {
            l.mode_change(from, to, t_ns, cycle);
        }
    }

    /// Flushes the link's `tm.ccsds`; the error if writing it ever failed.
    pub fn finish(&mut self) -> Result<(), String> {
        self.link.as_mut().map_or(Ok(()), GroundLink::finish)
    }

    /// Takes every timeline entry due at run time `t_ns` and every command that arrived,
    /// then runs the schedule's entries due at `t_ns`, all before the cycle's step, all
    /// through [`Schedule::take`] and [`Schedule::run_due`] (the core's, which the replay
    /// and the board call too); `now_ns` is the cycle's clock (simulated in lockstep,
    /// CLOCK_MONOTONIC in real time), the time their events are stamped with. Each
    /// command taken goes to `log` too, with its answer and what the schedule did, in the
    /// order taken.
    pub fn poll<S: Scalar>(
        &mut self,
        c: &mut Controller<S>,
        t_ns: u64,
        now_ns: u64,
        mut log: Option<&mut FlightLogWriter>,
    ) {
        let cycle = c.housekeeping().cycles;
        let at = At {
            t_ns,
            now_ns,
            cycle,
        };
        while let Some(tc) = self.timeline.get(self.next) {
            if tc.t_s * 1e9 > t_ns as f64 {
                break;
            }
            let cmd = tc.cmd;
            self.next += 1;
            let origin = Origin {
                source: SOURCE_TIMELINE,
                ..Origin::default()
            };
            self.take(c, &cmd, origin, Source::Timeline, at, log.as_deref_mut());
        }
        let mut received = [GroundCommand::default(); 8];
        let mut n = 0;
        if let Some(sub) = &self.sub {
            while n < received.len() {
                match sub.receive() {
                    Ok(Some(s)) => {
                        received[n] = s;
                        n += 1;
                    }
                    _ => break,
                }
            }
        }
        for cmd in &received[..n] {
            let origin = Origin {
                source: SOURCE_SIL_CMD,
                ..Origin::default()
            };
            match sent_before_start(cmd, self.started_mono_ns, cycle) {
                Some(refused) => {
                    self.counters.rejected += 1;
                    if let Some(l) = log.as_deref_mut() {
                        l.command(Source::SilCmd, false, cmd, &refused);
                    }
                    let o = Outcome {
                        ack: refused,
                        happened: Happened::Nothing,
                        ran: None,
                    };
                    self.answer(c, cmd, origin, &o, c.mode(), at, log.as_deref_mut());
                }
                None => self.take(c, cmd, origin, Source::SilCmd, at, log.as_deref_mut()),
            }
        }
        let mut tcs = [Telecommand {
            cmd: GroundCommand::default(),
            apid: 0,
            seq_count: 0,
        }; TC_PER_CYCLE];
        let k = match self.link.as_mut() {
            Some(l) => l.receive_tc(now_ns, cycle, c.mode(), &mut tcs),
            None => 0,
        };
        for t in &tcs[..k] {
            let origin = Origin {
                source: SOURCE_TC,
                tc_apid: t.apid,
                tc_seq_count: t.seq_count,
            };
            self.take(
                c,
                &t.cmd,
                origin,
                Source::Telecommand,
                at,
                log.as_deref_mut(),
            );
        }
        loop {
            let before = c.mode();
            let Some(o) = self.schedule.run_due(c, t_ns, cycle, &mut self.counters) else {
                break;
            };
            let Some(e) = o.ran else {
                break;
            };
            if let Some(l) = log.as_deref_mut() {
                l.action(Action::Schedule {
                    what: ScheduleWhat::Executed,
                    schedule_id: e.id,
                    exec_time_s: e.exec_time_s,
                    cmd_id: e.cmd.id,
                    ack: o.ack,
                });
            }
            if let Some(l) = self.link.as_mut() {
                l.schedule_event(EVENT_SCHEDULE_EXECUTED, &e, &o.ack, now_ns, before);
            }
            self.answer(c, &e.cmd, e.origin, &o, before, at, log.as_deref_mut());
        }
    }

    /// The schedule of time-tagged commands (empty at start).
    pub fn schedule(&self) -> &Schedule {
        &self.schedule
    }

    /// One command from `origin` through the schedule's entry point, logged as taken.
    fn take<S: Scalar>(
        &mut self,
        c: &mut Controller<S>,
        cmd: &GroundCommand,
        origin: Origin,
        source: Source,
        at: At,
        mut log: Option<&mut FlightLogWriter>,
    ) {
        let before = c.mode();
        let o = self
            .schedule
            .take(c, cmd, origin, at.t_ns, at.cycle, &mut self.counters);
        if let Some(l) = log.as_deref_mut() {
            l.command(source, true, cmd, &o.ack);
        }
        self.answer(c, cmd, origin, &o, before, at, log);
    }

    /// A command's answer: the log line, the acknowledgement on iceoryx2, its event, and
    /// what it did to the schedule (its event, its flight log action, the `schedule`
    /// packet for a `schedule_list`).
    #[allow(clippy::too_many_arguments)]
    fn answer<S: Scalar>(
        &mut self,
        c: &Controller<S>,
        cmd: &GroundCommand,
        origin: Origin,
        o: &Outcome,
        before: FswMode,
        at: At,
        log: Option<&mut FlightLogWriter>,
    ) {
        let label = match (o.ran.is_some(), origin.source) {
            (true, _) => "scheduled",
            (false, SOURCE_TIMELINE) => "timeline",
            (false, SOURCE_TC) => "telecommand",
            _ => "ground",
        };
        report(cmd, &o.ack, label);
        self.publish(&o.ack);
        let logged = match o.happened {
            Happened::Inserted(e) => Some((ScheduleWhat::Inserted, EVENT_SCHEDULE_INSERTED, e)),
            Happened::Deleted(e) => Some((ScheduleWhat::Deleted, EVENT_SCHEDULE_DELETED, e)),
            Happened::Nothing | Happened::Listed => None,
        };
        if let (Some(l), Some((what, _, e))) = (log, logged) {
            l.action(Action::Schedule {
                what,
                schedule_id: e.id,
                exec_time_s: e.exec_time_s,
                cmd_id: e.cmd.id,
                ack: o.ack,
            });
        }
        let Some(l) = self.link.as_mut() else {
            return;
        };
        let tc = (origin.tc_apid != 0).then_some(Telecommand {
            cmd: *cmd,
            apid: origin.tc_apid,
            seq_count: origin.tc_seq_count,
        });
        // A queued command's acknowledgement is its schedule_inserted event alone: a
        // command_accepted event means executed (Yamcs's Complete stage waits on it).
        if !matches!(o.happened, Happened::Inserted(_)) {
            l.ack(
                origin.source,
                cmd,
                &o.ack,
                tc.as_ref(),
                at.now_ns,
                before,
                c.mode(),
            );
        }
        if let Some((_, kind, e)) = logged {
            l.schedule_event(kind, &e, &o.ack, at.now_ns, c.mode());
        }
        if o.happened == Happened::Listed {
            l.schedule_list(&self.schedule.listing(), at.now_ns);
        }
    }

    /// Records the reference flown at `t_ns` (after the step).
    pub fn log_reference<S: Scalar>(&mut self, c: &Controller<S>, t_ns: u64) {
        if self.log.len() < self.log.capacity() {
            let g = c.gains();
            self.log.push(RefRow {
                t_ns,
                rho_ref_m: g.rho_ref_m,
                mu_ref_am2: g.mu_bar_am2,
            });
        }
    }

    fn publish(&self, a: &CommandAck) {
        if let Some(p) = &self.ack {
            let _ = p.send(a);
        }
    }

    /// Writes DIR/reference.csv: `t_s,rho_ref_m,mu_ref_am2`, one row per answered cycle.
    pub fn write_reference(&self, dir: &Path) -> Result<(), String> {
        write_reference(dir, &self.log)
    }

    /// The reference rows so far (what [`Ground::write_reference`] writes).
    pub fn reference_rows(&self) -> &[RefRow] {
        &self.log
    }
}

/// Writes DIR/reference.csv from `rows` (plain data: any thread may write it).
pub fn write_reference(dir: &Path, rows: &[RefRow]) -> Result<(), String> {
    let path = dir.join("reference.csv");
    let f = std::fs::File::create(&path)
        .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    let mut w = std::io::BufWriter::with_capacity(1 << 16, f);
    // The reference holds still for most of a run: each value's text is made once
    // per stretch of repeats (`{}` is a function of the bits, so the bytes are the same).
    let (mut rho, mut mu) = (Repeat::default(), Repeat::default());
    let mut r = writeln!(w, "t_s,rho_ref_m,mu_ref_am2");
    let mut line = String::with_capacity(80);
    for row in rows {
        line.clear();
        push_f64(&mut line, row.t_ns as f64 * 1e-9);
        line.push(',');
        line.push_str(rho.text(row.rho_ref_m));
        line.push(',');
        line.push_str(mu.text(row.mu_ref_am2));
        line.push('\n');
        r = r.and_then(|_| w.write_all(line.as_bytes()));
    }
    r.and_then(|_| w.flush())
        .map_err(|e| format!("cannot write {}: {e}", path.display()))
}

/// The `{}` text of the last value asked for, remade only when the value changes.
#[derive(Default)]
struct Repeat {
    bits: u64,
    text: String,
}

impl Repeat {
    fn text(&mut self, v: f64) -> &str {
        // An empty text is none yet: `{}` of an f64 is never empty.
        if self.text.is_empty() || v.to_bits() != self.bits {
            self.text.clear();
            push_f64(&mut self.text, v);
            self.bits = v.to_bits();
        }
        &self.text
    }
}

fn report(cmd: &GroundCommand, a: &CommandAck, source: &str) {
    let kind = CommandKind::from_u32(cmd.kind).map_or("unknown", CommandKind::as_str);
    if a.is_accepted() {
        tracing::info!(
            "{source} command {} ({kind}) accepted: {}",
            cmd.id,
            a.reason()
        );
    } else {
        tracing::warn!(
            "{source} command {} ({kind}) rejected: {}",
            cmd.id,
            a.reason()
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// reference.csv is the plain `{}` of every row, whatever repeats and changes:
    /// held still, moved by an ulp, 0 and -0, NaN, and back.
    #[test]
    fn the_reference_file_is_every_rows_own_text() {
        let values = [
            0.7,
            0.7,
            0.7000000000000001,
            0.7,
            0.0,
            -0.0,
            -0.0,
            f64::NAN,
            0.2212,
        ];
        let rows: Vec<RefRow> = (0..200)
            .map(|k| RefRow {
                t_ns: k * 100_000_000,
                rho_ref_m: values[(k as usize / 3) % values.len()],
                mu_ref_am2: values[(k as usize / 5 + 2) % values.len()],
            })
            .collect();
        let dir = std::env::temp_dir().join(format!("fluxpin-ref-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        write_reference(&dir, &rows).unwrap();
        let got = std::fs::read_to_string(dir.join("reference.csv")).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        let mut want = String::from("t_s,rho_ref_m,mu_ref_am2\n");
        for r in &rows {
            want += &format!(
                "{},{},{}\n",
                r.t_ns as f64 * 1e-9,
                r.rho_ref_m,
                r.mu_ref_am2
            );
        }
        assert!(want.contains(",-0,") && want.contains("NaN"));
        assert_eq!(got, want);
    }

    fn events(text: &str) -> Result<Vec<TimedCommand>, String> {
        let sc = interfaces::scenario::Scenario::from_toml_str(text, "case.toml")
            .map_err(|e| e.to_string())?;
        parse_timeline(&sc.events)
    }

    #[test]
    fn timelines_parse_and_bad_entries_name_the_key() {
        let tl = events(
            "[[events]]\nt_s = 100\ncommand = \"set-target\"\nrho_m = 0.7\n[[events]]\nt_s = 5\ncommand = \"ping\"\n",
        )
        .unwrap();
        assert_eq!(tl.len(), 2);
        assert_eq!(tl[0].t_s, 5.0);
        assert_eq!(tl[1].cmd.target_rho_m, 0.7);
        assert_eq!(tl[1].cmd.exec_time_s, 0.0, "no tag: executed at t_s");
        let tagged = events("[[events]]\nt_s = 2\ncommand = \"ping\"\nexec_time_s = 30\n").unwrap();
        assert_eq!((tagged[0].t_s, tagged[0].cmd.exec_time_s), (2.0, 30.0));
        // Type and key errors come from the typed section (the line, the section and
        // the key); ranges and the keys a command needs from its check (the entry's index).
        for (bad, want) in [
            ("[[events]]\ncommand = \"ping\"\n", "missing field `t_s`"),
            (
                "[[events]]\nt_s = 1\ncommand = \"jump\"\n",
                "line 3: in [[events]], `command = \"jump\"`: unknown variant `jump`",
            ),
            (
                "[[events]]\nt_s = 1\ncommand = \"set-mode\"\nmode = \"dance\"\n",
                "`mode = \"dance\"`: unknown variant `dance`",
            ),
            (
                "[[events]]\nt_s = -1\ncommand = \"ping\"\n",
                "events[0].t_s = -1 is out of range: allowed 0e0 ..= 1e7",
            ),
            (
                "[[events]]\nt_s = 1\ncommand = \"ping\"\ncolour = 3\n",
                "unknown field `colour`",
            ),
            (
                "[[events]]\nt_s = 1\ncommand = \"set-target\"\n",
                "events[0].rho_m is required with command = \"set-target\"",
            ),
            (
                "[[events]]\nt_s = 1\ncommand = \"set-mode\"\n",
                "events[0].mode is required",
            ),
            (
                "[[events]]\nt_s = 1\ncommand = \"set-target\"\nrho_m = \"far\"\n",
                "`rho_m = \"far\"`: invalid type",
            ),
            (
                "[[events]]\nt_s = 1\ncommand = \"ping\"\n[[events]]\nt_s = 2\ncommand = \"set-target\"\nrho_m = nan\n",
                "events[1].rho_m = NaN is not a finite number",
            ),
            (
                "[[events]]\nt_s = 1\ncommand = \"set-target\"\nrho_m = 0.7\nrate_m_s = -1e-5\n",
                "events[0].rate_m_s = -0.00001 is out of range",
            ),
            (
                "[[events]]\nt_s = 10\ncommand = \"ping\"\nexec_time_s = 5\n",
                "events[0].exec_time_s = 5 is out of range: allowed >= events.t_s = 10",
            ),
            (
                "[[events]]\nt_s = 1\ncommand = \"ping\"\nexec_time_s = nan\n",
                "events[0].exec_time_s = NaN is not a finite number",
            ),
            (
                "[[events]]\nt_s = 1\ncommand = \"ping\"\nexec_time_s = -3\n",
                "events[0].exec_time_s = -3 is out of range",
            ),
        ] {
            let e = events(bad).unwrap_err();
            assert!(e.contains(want), "{bad}: {e}");
        }
    }

    /// Telecommands over UDP through the real link and `Ground::poll`: 32 tagged pings
    /// queued, the 33rd, a NaN time, a past time and a delete of an id not queued refused
    /// with the reason as event packets; a list answered with the `schedule` packet; the
    /// 32 run at their cycle, each with a schedule_executed event naming its TC's APID and
    /// sequence count.
    #[test]
    fn telecommands_schedule_and_every_refusal_goes_down_with_its_reason() {
        use fsw_core::ccsds::codec::{decode, encode, split_packets, Value};
        use fsw_core::ccsds::table::{
            Direction, MAX_TM_FIELDS, TC_PING, TC_SCHEDULE_DELETE, TC_SCHEDULE_LIST, TC_SET_MODE,
        };
        let dir = std::env::temp_dir().join(format!("fluxpin-sched-tc-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let cfg = crate::ccsds::link::LinkConfig {
            tm_file: Some(dir.join("tm.ccsds")),
            tc_udp: Some("127.0.0.1:0".parse().unwrap()),
            lockstep: true,
            ..crate::ccsds::link::LinkConfig::default()
        };
        let link = GroundLink::open(&cfg).unwrap();
        let to = link.tc_addr().unwrap();
        let mut g = Ground::new(Vec::new(), None, 16).unwrap().with_link(link);
        let mut c = Controller::new(&fsw_core::control::ControllerConfig::paper(
            interfaces::FormationParams::default(),
            fsw_core::design::TargetRoot::Near,
        ))
        .unwrap();
        let tx = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
        let send = |def, seq: u16, v: &[Value<'_>]| {
            let mut b = [0u8; 128];
            let n = encode(def, seq, v, &mut b).unwrap();
            tx.send_to(&b[..n], to).unwrap();
        };
        const S: u64 = 1_000_000_000;
        // 8 telecommands per cycle at most: 33 pings over 5 cycles at t = 1 s.
        for batch in 0..5u16 {
            for seq in batch * 8..(batch * 8 + 8).min(33) {
                send(&TC_PING, seq, &[Value::F64(20.0)]);
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
            g.poll(&mut c, S, S, None);
        }
        send(&TC_SET_MODE, 0, &[Value::U8(2), Value::F64(f64::NAN)]);
        send(&TC_SET_MODE, 1, &[Value::U8(2), Value::F64(0.5)]);
        send(&TC_SCHEDULE_DELETE, 0, &[Value::U16(40), Value::F64(0.0)]);
        send(&TC_SCHEDULE_LIST, 0, &[Value::F64(0.0)]);
        std::thread::sleep(std::time::Duration::from_millis(20));
        g.poll(&mut c, S, S, None);
        assert_eq!(g.schedule().len(), 32);
        g.poll(&mut c, 19 * S, 19 * S, None);
        assert_eq!(g.schedule().len(), 32, "not before 20 s");
        g.poll(&mut c, 20 * S, 20 * S, None);
        assert!(g.schedule().is_empty());
        g.finish().unwrap();
        let bytes = std::fs::read(dir.join("tm.ccsds")).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        let packets: Vec<_> = split_packets(&bytes)
            .map(|p| decode::<MAX_TM_FIELDS>(Direction::Tm, p.unwrap()).unwrap())
            .collect();
        let events: Vec<_> = packets.iter().filter(|d| d.def.name == "event").collect();
        let text = |d: &&fsw_core::ccsds::codec::Decoded<'_, MAX_TM_FIELDS>, k| match d.get(k) {
            Some(Value::Text(t)) => t.to_string(),
            v => panic!("{k}: {v:?}"),
        };
        let of_kind = |k: u8| -> Vec<_> {
            events
                .iter()
                .filter(|d| d.get("event_kind") == Some(Value::U8(k)))
                .collect()
        };
        assert_eq!(of_kind(EVENT_SCHEDULE_INSERTED).len(), 32);
        let rejected: Vec<String> = of_kind(fsw_core::ccsds::table::EVENT_COMMAND_REJECTED)
            .iter()
            .map(|d| text(d, "event_reason"))
            .collect();
        assert_eq!(rejected.len(), 4, "{rejected:?}");
        for want in [
            "schedule full: 32 commands queued, t = 20 s refused",
            "exec_time_s = NaN is not a time",
            "exec_time_s = 0.5 s is already past (fsw time 1 s)",
            "schedule_delete: id 40 is not queued (32 queued",
        ] {
            assert!(
                rejected.iter().any(|r| r.starts_with(want)),
                "{want}: {rejected:?}"
            );
        }
        let list: Vec<_> = packets
            .iter()
            .filter(|d| d.def.name == "schedule")
            .collect();
        assert_eq!(list.len(), 1);
        assert_eq!(list[0].get("sched_count"), Some(Value::U8(32)));
        assert_eq!(list[0].get("sched_0_id"), Some(Value::U16(1)));
        assert_eq!(list[0].get("sched_31_exec_time_s"), Some(Value::F64(20.0)));
        let ran = of_kind(EVENT_SCHEDULE_EXECUTED);
        assert_eq!(ran.len(), 32);
        for (i, d) in ran.iter().enumerate() {
            assert_eq!(d.get("event_t_ns"), Some(Value::U64(20 * S)));
            assert_eq!(d.get("event_tc_apid"), Some(Value::U16(200)));
            assert_eq!(d.get("event_tc_seq_count"), Some(Value::U16(i as u16)));
            assert_eq!(d.get("event_schedule_id"), Some(Value::U16(i as u16 + 1)));
        }
    }
}
