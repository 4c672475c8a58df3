//! The on-board schedule: time-tagged commands held until their fsw time (the PUS-11 idea).
//!
//! This module owns what happens to a ground command once it has passed its source's
//! checks: [`Schedule::take`] is the one entry point every command source and every
//! runner calls (the Linux fsw's `Ground::poll`, `sil replay`, the board's firmware), so
//! all three run the same code. A command with `exec_time_s = 0` runs now through
//! [`crate::commands::execute`]; one with a later time waits here, in up to
//! [`SCHEDULE_LEN`] slots (heapless, no allocation), ordered by time and then by
//! insertion, and [`Schedule::run_due`] executes it once, at the first cycle whose fsw
//! time `t_ns` is at or after it, before that cycle's step: the same comparison the
//! scenario's timeline makes, so a lockstep run with a schedule replays bit for bit.
//!
//! Every insertion, execution and deletion is reported back as [`Happened`], for the
//! caller's events and flight log. Refused, with the reason in the acknowledgement and
//! nothing changed: an `exec_time_s` that is NaN, infinite or negative, one already past
//! at reception, a command beyond the [`SCHEDULE_LEN`]th, and a `schedule_delete` of an
//! id that is not queued. The schedule lives in RAM only: a restarted fsw starts with
//! it empty (the runners say so at start).
//!
//! ```
//! use fsw_core::commands::CommandCounters;
//! use fsw_core::control::{Controller, ControllerConfig};
//! use fsw_core::design::TargetRoot;
//! use fsw_core::interfaces::{CommandKind, FormationParams, GroundCommand};
//! use fsw_core::schedule::{Origin, Schedule};
//! let cfg = ControllerConfig::paper(FormationParams::default(), TargetRoot::Near);
//! let mut c: Controller = Controller::new(&cfg)?;
//! let (mut s, mut n) = (Schedule::new(), CommandCounters::default());
//! let ping = GroundCommand {
//!     id: 1,
//!     kind: CommandKind::Ping as u32,
//!     exec_time_s: 2.0,
//!     ..GroundCommand::default()
//! };
//! let o = s.take(&mut c, &ping, Origin::default(), 0, 0, &mut n);
//! assert_eq!(o.ack.reason(), "scheduled as id 1 for t = 2 s");
//! assert!(s.run_due(&mut c, 1_900_000_000, 19, &mut n).is_none());
//! let ran = s.run_due(&mut c, 2_000_000_000, 20, &mut n).map(|o| o.ack.reason() == "pong");
//! assert_eq!(ran, Some(true));
//! # Ok::<(), fsw_core::control::ConfigError>(())
//! ```

use crate::commands::{execute, CommandCounters};
use crate::control::{Controller, Scalar};
use core::fmt::{self, Write};
use interfaces::messages::ACK_REASON_LEN;
use interfaces::{CommandAck, CommandKind, GroundCommand};

/// How many commands the schedule holds at once.
pub const SCHEDULE_LEN: usize = 32;

/// Where a command came from, kept with a scheduled one so that its execution's event
/// names the original telecommand (a ground verifier matches the two by APID and count).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Origin {
    /// One of the table's `SOURCE_*` values.
    pub source: u8,
    /// APID of the telecommand (0 if not a TC).
    pub tc_apid: u16,
    /// CCSDS sequence count of the telecommand (0 if not a TC).
    pub tc_seq_count: u16,
}

/// One scheduled command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Entry {
    /// Its schedule id (from 1, increasing; `schedule_delete` names it).
    pub id: u16,
    /// When it runs, fsw time in seconds.
    pub exec_time_s: f64,
    /// The command as received.
    pub cmd: GroundCommand,
    /// Where it came from.
    pub origin: Origin,
}

/// One slot of a [`Listing`]: what the `schedule` packet says of an entry.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Slot {
    /// The entry's schedule id (0: an empty slot).
    pub id: u16,
    /// When it runs, fsw time in seconds (0 in an empty slot).
    pub exec_time_s: f64,
    /// Its command's kind (`CommandKind` as a byte; 255 for a kind beyond a byte).
    pub cmd_kind: u8,
}

/// The schedule as the answer to `schedule_list` gives it: the queued entries in
/// execution order in the first `count` slots, the rest empty. A board sends this over
/// its link (the entries' commands stay on board), and the host builds the same
/// `schedule` packet from it as the Linux fsw builds from its own schedule.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Listing {
    /// Entries queued.
    pub count: u8,
    /// Every slot, in execution order.
    pub slots: [Slot; SCHEDULE_LEN],
}

impl Default for Listing {
    fn default() -> Self {
        Self {
            count: 0,
            slots: [Slot::default(); SCHEDULE_LEN],
        }
    }
}

/// Why the schedule refused a command.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum ScheduleError {
    /// `exec_time_s` is NaN, infinite or negative.
    BadTime {
        /// The value received.
        exec_time_s: f64,
    },
    /// `exec_time_s` was already past when the command arrived.
    Past {
        /// The value received.
        exec_time_s: f64,
        /// The fsw time at reception, in seconds.
        now_s: f64,
    },
    /// All [`SCHEDULE_LEN`] slots are taken.
    Full {
        /// The time the refused command asked for.
        exec_time_s: f64,
    },
    /// `schedule_delete` of an id that is not queued.
    NotQueued {
        /// The id asked for.
        id: u16,
        /// How many commands are queued.
        queued: usize,
    },
}

impl fmt::Display for ScheduleError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            ScheduleError::BadTime { exec_time_s } => write!(
                f,
                "exec_time_s = {exec_time_s} is not a time: allowed 0 (now) or a finite fsw time in s at or after now"
            ),
            ScheduleError::Past { exec_time_s, now_s } => write!(
                f,
                "exec_time_s = {exec_time_s} s is already past (fsw time {now_s} s): not scheduled"
            ),
            ScheduleError::Full { exec_time_s } => write!(
                f,
                "schedule full: {SCHEDULE_LEN} commands queued, t = {exec_time_s} s refused (schedule_delete one first)"
            ),
            ScheduleError::NotQueued { id, queued } => write!(
                f,
                "schedule_delete: id {id} is not queued ({queued} queued; schedule_list names them)"
            ),
        }
    }
}

impl core::error::Error for ScheduleError {}

/// What a command did to the schedule, for the caller's events and flight log.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Happened {
    /// Nothing: an ordinary command run, or a refused one.
    Nothing,
    /// The command was queued as this entry.
    Inserted(Entry),
    /// This entry was deleted by a `schedule_delete`.
    Deleted(Entry),
    /// A `schedule_list` was answered: the caller sends the `schedule` packet.
    Listed,
}

/// One command's result: its acknowledgement and what it did to the schedule.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outcome {
    /// The acknowledgement (of the command's id).
    pub ack: CommandAck,
    /// What it did to the schedule.
    pub happened: Happened,
    /// The schedule entry it ran from ([`Schedule::run_due`]; `None` when it came
    /// straight from its source).
    pub ran: Option<Entry>,
}

/// The on-board schedule.
#[derive(Debug, Clone, Default)]
pub struct Schedule {
    entries: heapless::Vec<Entry, SCHEDULE_LEN>,
    last_id: u16,
}

type Why = heapless::String<ACK_REASON_LEN>;

fn ack(id: u64, cycle: u64, ok: bool, why: &Why) -> CommandAck {
    CommandAck::new(id, cycle, ok, why)
}

fn refuse(
    cmd: &GroundCommand,
    cycle: u64,
    e: ScheduleError,
    counters: &mut CommandCounters,
) -> Outcome {
    let mut why = Why::new();
    let _ = write!(why, "{e}");
    counters.rejected += 1;
    Outcome {
        ack: ack(cmd.id, cycle, false, &why),
        happened: Happened::Nothing,
        ran: None,
    }
}

/// True when `exec_time_s` is due at fsw time `t_ns` (the timeline's comparison).
fn due(exec_time_s: f64, t_ns: u64) -> bool {
    exec_time_s * 1e9 <= t_ns as f64
}

impl Schedule {
    /// An empty schedule (what every fsw starts with).
    pub const fn new() -> Self {
        Self {
            entries: heapless::Vec::new(),
            last_id: 0,
        }
    }

    /// The queued commands, in execution order.
    pub fn entries(&self) -> &[Entry] {
        &self.entries
    }

    /// The answer to `schedule_list`: every slot, in execution order.
    pub fn listing(&self) -> Listing {
        let mut l = Listing {
            // At most SCHEDULE_LEN (32) entries: always a byte.
            count: u8::try_from(self.entries.len()).unwrap_or(u8::MAX),
            ..Listing::default()
        };
        for (slot, e) in l.slots.iter_mut().zip(self.entries.iter()) {
            *slot = Slot {
                id: e.id,
                exec_time_s: e.exec_time_s,
                cmd_kind: u8::try_from(e.cmd.kind).unwrap_or(u8::MAX),
            };
        }
        l
    }

    /// How many commands are queued.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// True when nothing is queued.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// The next id: increasing from 1, skipping 0 and any id still queued after a wrap.
    fn next_id(&mut self) -> u16 {
        loop {
            self.last_id = self.last_id.wrapping_add(1);
            let id = self.last_id;
            if id != 0 && !self.entries.iter().any(|e| e.id == id) {
                return id;
            }
        }
    }

    /// Takes `cmd` (from `origin`) at fsw time `t_ns`, cycle `cycle`: runs it now when its
    /// `exec_time_s` is 0, queues it when later, refuses it otherwise.
    pub fn take<S: Scalar>(
        &mut self,
        c: &mut Controller<S>,
        cmd: &GroundCommand,
        origin: Origin,
        t_ns: u64,
        cycle: u64,
        counters: &mut CommandCounters,
    ) -> Outcome {
        let at = cmd.exec_time_s;
        if at.is_nan() || at < 0.0 || !at.is_finite() {
            return refuse(
                cmd,
                cycle,
                ScheduleError::BadTime { exec_time_s: at },
                counters,
            );
        }
        if at == 0.0 {
            return self.run(c, cmd, cycle, counters, None);
        }
        if at * 1e9 < t_ns as f64 {
            let now_s = t_ns as f64 * 1e-9;
            let e = ScheduleError::Past {
                exec_time_s: at,
                now_s,
            };
            return refuse(cmd, cycle, e, counters);
        }
        if self.entries.is_full() {
            return refuse(
                cmd,
                cycle,
                ScheduleError::Full { exec_time_s: at },
                counters,
            );
        }
        let entry = Entry {
            id: self.next_id(),
            exec_time_s: at,
            cmd: *cmd,
            origin,
        };
        // After every entry of the same or an earlier time: ties run in arrival order.
        let at_index = self
            .entries
            .iter()
            .position(|e| e.exec_time_s > at)
            .unwrap_or(self.entries.len());
        if self.entries.insert(at_index, entry).is_err() {
            // Not reached: fullness was checked above.
            return refuse(
                cmd,
                cycle,
                ScheduleError::Full { exec_time_s: at },
                counters,
            );
        }
        counters.accepted += 1;
        let mut why = Why::new();
        let _ = write!(why, "scheduled as id {} for t = {} s", entry.id, at);
        Outcome {
            ack: ack(cmd.id, cycle, true, &why),
            happened: Happened::Inserted(entry),
            ran: None,
        }
    }

    /// Executes the first entry due at fsw time `t_ns`, if any; call until `None`, before
    /// the cycle's step. Each entry runs once: it leaves the schedule as it runs.
    pub fn run_due<S: Scalar>(
        &mut self,
        c: &mut Controller<S>,
        t_ns: u64,
        cycle: u64,
        counters: &mut CommandCounters,
    ) -> Option<Outcome> {
        let first = self.entries.first()?;
        if !due(first.exec_time_s, t_ns) {
            return None;
        }
        let entry = self.entries.remove(0);
        Some(self.run(c, &entry.cmd, cycle, counters, Some(entry)))
    }

    /// Runs `cmd` now: the schedule's own commands here, the others in `commands`.
    fn run<S: Scalar>(
        &mut self,
        c: &mut Controller<S>,
        cmd: &GroundCommand,
        cycle: u64,
        counters: &mut CommandCounters,
        from: Option<Entry>,
    ) -> Outcome {
        let executed = |o: Outcome| Outcome { ran: from, ..o };
        match CommandKind::from_u32(cmd.kind) {
            Some(CommandKind::ScheduleList) => {
                counters.accepted += 1;
                let mut why = Why::new();
                let _ = write!(why, "{} of {SCHEDULE_LEN} queued", self.entries.len());
                if let Some(e) = self.entries.first() {
                    let _ = write!(why, ", next id {} at t = {} s", e.id, e.exec_time_s);
                }
                executed(Outcome {
                    ack: ack(cmd.id, cycle, true, &why),
                    happened: Happened::Listed,
                    ran: None,
                })
            }
            Some(CommandKind::ScheduleDelete) => {
                let id = cmd.schedule_id;
                let Some(i) = self.entries.iter().position(|e| e.id == id) else {
                    let queued = self.entries.len();
                    return executed(refuse(
                        cmd,
                        cycle,
                        ScheduleError::NotQueued { id, queued },
                        counters,
                    ));
                };
                let gone = self.entries.remove(i);
                counters.accepted += 1;
                let mut why = Why::new();
                let kind = CommandKind::from_u32(gone.cmd.kind).map_or("unknown", |k| k.as_str());
                let _ = write!(
                    why,
                    "deleted id {id} ({kind} for t = {} s)",
                    gone.exec_time_s
                );
                executed(Outcome {
                    ack: ack(cmd.id, cycle, true, &why),
                    happened: Happened::Deleted(gone),
                    ran: None,
                })
            }
            _ => executed(Outcome {
                ack: execute(c, cmd, cycle, counters),
                happened: Happened::Nothing,
                ran: None,
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::ControllerConfig;
    use crate::design::TargetRoot;
    use interfaces::FormationParams;
    use std::prelude::rust_2021::*;

    fn ctl() -> Controller {
        Controller::new(&ControllerConfig::paper(
            FormationParams::default(),
            TargetRoot::Near,
        ))
        .unwrap()
    }

    fn cmd(id: u64, kind: CommandKind, exec_time_s: f64) -> GroundCommand {
        GroundCommand {
            id,
            kind: kind as u32,
            exec_time_s,
            ..GroundCommand::default()
        }
    }

    const TC: Origin = Origin {
        source: 3,
        tc_apid: 202,
        tc_seq_count: 9,
    };
    const S: u64 = 1_000_000_000;
    const PERIOD: u64 = 100_000_000;

    /// A set-mode safehold for t = 3 s runs at exactly the cycle of 3 s, once, with its
    /// origin; nothing runs before.
    #[test]
    fn a_scheduled_command_runs_once_at_the_first_cycle_at_or_after_its_time() {
        let mut c = ctl();
        let mut s = Schedule::new();
        let mut n = CommandCounters::default();
        let mut m = cmd(7, CommandKind::SetMode, 3.0);
        m.mode = interfaces::FswMode::SafeHold.as_u32();
        let o = s.take(&mut c, &m, TC, 0, 0, &mut n);
        assert!(o.ack.is_accepted(), "{}", o.ack.reason());
        assert_eq!(o.ack.reason(), "scheduled as id 1 for t = 3 s");
        assert!(matches!(o.happened, Happened::Inserted(e) if e.id == 1 && e.origin == TC));
        assert_eq!(
            c.mode(),
            interfaces::FswMode::Standby,
            "not before its time"
        );
        let mut ran = Vec::new();
        for k in 0..50u64 {
            while let Some(o) = s.run_due(&mut c, k * PERIOD, k, &mut n) {
                ran.push((k, o));
            }
        }
        assert_eq!(ran.len(), 1, "{ran:?}");
        let (k, o) = ran[0];
        assert_eq!(k, 30);
        assert_eq!(o.ack.id, 7);
        assert!(o.ack.is_accepted() && o.ack.reason() == "mode safehold");
        assert_eq!(o.happened, Happened::Nothing);
        assert!(matches!(o.ran, Some(e) if e.id == 1 && e.origin == TC));
        assert_eq!(c.mode(), interfaces::FswMode::SafeHold);
        assert!(s.is_empty());
        // Between cycles: 3.05 s runs at the 3.1 s cycle.
        let _ = s.take(
            &mut c,
            &cmd(8, CommandKind::Ping, 3.05),
            TC,
            3 * S,
            30,
            &mut n,
        );
        assert!(s.run_due(&mut c, 3 * S, 30, &mut n).is_none());
        assert!(s.run_due(&mut c, 31 * PERIOD, 31, &mut n).is_some());
    }

    #[test]
    fn the_33rd_is_refused_with_the_reason_and_ties_keep_arrival_order() {
        let mut c = ctl();
        let mut s = Schedule::new();
        let mut n = CommandCounters::default();
        for i in 0..SCHEDULE_LEN as u64 {
            // Times 10, 9, ... and two each: the queue ends sorted, ties in arrival order.
            let at = 10.0 - (i / 2) as f64 * 0.25;
            let o = s.take(&mut c, &cmd(i, CommandKind::Ping, at), TC, 0, 0, &mut n);
            assert!(o.ack.is_accepted(), "{i}: {}", o.ack.reason());
        }
        let o = s.take(&mut c, &cmd(99, CommandKind::Ping, 20.0), TC, 0, 0, &mut n);
        assert!(!o.ack.is_accepted());
        assert_eq!(o.happened, Happened::Nothing);
        assert!(
            o.ack
                .reason()
                .starts_with("schedule full: 32 commands queued, t = 20 s refused"),
            "{}",
            o.ack.reason()
        );
        assert_eq!(s.len(), SCHEDULE_LEN);
        assert_eq!((n.accepted, n.rejected), (32, 1));
        let e = s.entries();
        for w in e.windows(2) {
            assert!(
                w[0].exec_time_s < w[1].exec_time_s
                    || (w[0].exec_time_s == w[1].exec_time_s && w[0].id < w[1].id)
            );
        }
        let order: Vec<u64> = e.iter().map(|e| e.cmd.id).collect();
        assert_eq!(&order[..4], &[30, 31, 28, 29]);
    }

    #[test]
    fn bad_times_past_times_and_unknown_ids_are_refused_and_change_nothing() {
        let mut c = ctl();
        let mut s = Schedule::new();
        let mut n = CommandCounters::default();
        let _ = s.take(&mut c, &cmd(1, CommandKind::Ping, 50.0), TC, 0, 0, &mut n);
        let before = s.entries().to_vec();
        let mut d = cmd(2, CommandKind::ScheduleDelete, 0.0);
        d.schedule_id = 5;
        for (bad, want) in [
            (
                cmd(3, CommandKind::Ping, f64::NAN),
                "exec_time_s = NaN is not a time",
            ),
            (
                cmd(4, CommandKind::Ping, -1.0),
                "exec_time_s = -1 is not a time",
            ),
            (
                cmd(5, CommandKind::Ping, f64::INFINITY),
                "exec_time_s = inf is not a time",
            ),
            (
                cmd(6, CommandKind::Ping, 9.5),
                "exec_time_s = 9.5 s is already past (fsw time 10 s)",
            ),
            (d, "schedule_delete: id 5 is not queued (1 queued"),
        ] {
            let o = s.take(&mut c, &bad, TC, 10 * S, 100, &mut n);
            assert!(!o.ack.is_accepted(), "{bad:?}");
            assert_eq!(o.ack.id, bad.id);
            assert!(
                o.ack.reason().starts_with(want),
                "{want}: {}",
                o.ack.reason()
            );
            assert_eq!(s.entries(), &before[..]);
        }
        assert_eq!(c.mode(), interfaces::FswMode::Standby);
        d.schedule_id = 1;
        let o = s.take(&mut c, &d, TC, 10 * S, 100, &mut n);
        assert_eq!(o.ack.reason(), "deleted id 1 (ping for t = 50 s)");
        assert!(matches!(o.happened, Happened::Deleted(e) if e.id == 1));
        assert!(s.is_empty());
        assert!(
            s.run_due(&mut c, 60 * S, 600, &mut n).is_none(),
            "deleted never runs"
        );
        // Ids keep increasing after a delete: 2 next, never 1 again.
        let o = s.take(
            &mut c,
            &cmd(7, CommandKind::Ping, 70.0),
            TC,
            10 * S,
            100,
            &mut n,
        );
        assert!(matches!(o.happened, Happened::Inserted(e) if e.id == 2));
        let l = s.take(
            &mut c,
            &cmd(8, CommandKind::ScheduleList, 0.0),
            TC,
            10 * S,
            100,
            &mut n,
        );
        assert_eq!(l.happened, Happened::Listed);
        assert_eq!(l.ack.reason(), "1 of 32 queued, next id 2 at t = 70 s");
    }
}
