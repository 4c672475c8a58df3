//! Telemetry packets from what a cycle did: `fsw_state`, `housekeeping`, `event`.
//!
//! This module owns when each packet is due (every N cycles, once per second of fsw time,
//! once per event), its CCSDS sequence count (one per APID, mod 2^14) and the mapping of
//! fsw values onto the table's fields. No I/O: the caller gets the bytes and sends them.

use super::codec::{encode, PacketError, Value};
use super::table::{EVENT, FSW_STATE, HOUSEKEEPING, MAX_TM_FIELDS, SCHEDULE};
use crate::schedule::Listing;
#[cfg(doc)]
use crate::schedule::Schedule;
use interfaces::{FswMode, Housekeeping};

/// What one control cycle flew: the fields of `fsw_state`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleOutput {
    /// Fsw time of the cycle, in ns.
    pub t_ns: u64,
    /// `seq` of the plant state answered (telemetry.csv's seq).
    pub seq: u64,
    /// Mode after the cycle.
    pub mode: FswMode,
    /// The command's flags.
    pub flags: u32,
    /// Separation as the fsw used it, in metres (NaN without a state).
    pub rho_m: f64,
    /// Reference separation flown, in metres.
    pub rho_ref_m: f64,
    /// u1 as the fsw used it, in m/s (NaN without a state).
    pub u1_m_s: f64,
    /// The commanded dipole, in A m^2.
    pub mu_cmd_am2: f64,
    /// The coil current the state carried, in A (NaN without a state).
    pub coil_current_a: f64,
    /// The navigation update's NIS (NaN without a filter or an update this cycle).
    pub nav_nis: f64,
    /// Run time of the cycle, in s: the clock `exec_time_s` is measured on.
    pub t_run_s: f64,
}

impl CycleOutput {
    /// `rho_err_m`: the separation flown minus the reference tracked, in m (NaN without
    /// a state).
    pub fn rho_err_m(&self) -> f64 {
        self.rho_m - self.rho_ref_m
    }
}

/// Telecommand intake counters (reported in housekeeping).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TcCounters {
    /// Datagrams received.
    pub datagrams: u64,
    /// Not a CCSDS TC packet.
    pub malformed: u64,
    /// Shorter than the header says.
    pub truncated: u64,
    /// Longer than the header says, or than any TC.
    pub oversized: u64,
    /// No TC with that APID (or a known APID with another length).
    pub wrong_apid: u64,
    /// Sent from an address outside `[ground] tc_from`.
    pub foreign: u64,
    /// CRC mismatch.
    pub bad_crc: u64,
    /// (APID, sequence count) already executed.
    pub replayed: u64,
    /// An argument out of range.
    pub out_of_range: u64,
}

impl TcCounters {
    /// Datagrams dropped before execution, every reason.
    pub fn dropped(&self) -> u64 {
        self.malformed
            + self.foreign
            + self.truncated
            + self.oversized
            + self.wrong_apid
            + self.bad_crc
            + self.replayed
            + self.out_of_range
    }
}

/// Telemetry output counters (reported in housekeeping).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TmCounters {
    /// Packets built.
    pub packets: u64,
    /// Datagrams sent.
    pub udp_sent: u64,
    /// Datagrams skipped by the rate limit.
    pub udp_decimated: u64,
    /// Datagrams the network refused (nobody listening, buffer full).
    pub udp_errors: u64,
}

/// Everything a housekeeping packet reports.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct HkReport {
    /// The controller's counters.
    pub hk: Housekeeping,
    /// Largest lateness or wait in the period, in ns.
    pub jitter_max_ns: u64,
    /// Commands accepted (all sources).
    pub cmd_accepted: u64,
    /// Commands rejected (all sources).
    pub cmd_rejected: u64,
    /// Telecommand intake.
    pub tc: TcCounters,
    /// Telemetry output.
    pub tm: TmCounters,
    /// Longest control step in the period, in ns.
    pub step_max_ns: u64,
    /// Deadlines the rate group skipped since start (real time).
    pub deadlines_skipped: u64,
}

/// One event packet's content.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Event<'a> {
    /// Fsw time, in ns.
    pub t_ns: u64,
    /// Fsw cycle.
    pub cycle: u64,
    /// One of the `EVENT_*` kinds of the table.
    pub kind: u8,
    /// One of the `SOURCE_*` values of the table.
    pub source: u8,
    /// `CommandKind` value (255 unknown).
    pub cmd_kind: u8,
    /// Command id.
    pub cmd_id: u64,
    /// APID of the TC (0 if none).
    pub tc_apid: u16,
    /// Sequence count of the TC.
    pub tc_seq_count: u16,
    /// Mode before.
    pub mode_from: FswMode,
    /// Mode after.
    pub mode_to: FswMode,
    /// Executed.
    pub accepted: bool,
    /// Acknowledgement or drop reason.
    pub reason: &'a str,
    /// Schedule id of a scheduled command (0 if none).
    pub schedule_id: u16,
    /// Fsw time the command was tagged for, in s (0: now).
    pub exec_time_s: f64,
}

impl<'a> Event<'a> {
    /// An event of `kind` that names no command (a mode change, a dropped datagram, a
    /// rate-group slip): source none, no telecommand, no schedule entry, not executed,
    /// in `mode` before and after. Callers set what they know on top of it.
    pub fn notice(t_ns: u64, cycle: u64, kind: u8, mode: FswMode, reason: &'a str) -> Self {
        Self {
            t_ns,
            cycle,
            kind,
            source: super::table::SOURCE_NONE,
            cmd_kind: 255,
            cmd_id: 0,
            tc_apid: 0,
            tc_seq_count: 0,
            mode_from: mode,
            mode_to: mode,
            accepted: false,
            reason,
            schedule_id: 0,
            exec_time_s: 0.0,
        }
    }
}

/// Builds telemetry packets and decides when they are due.
#[derive(Debug, Clone)]
pub struct TmBuilder {
    counts: [u16; 4],
    every_n: u32,
    cycles_seen: u64,
    next_hk_ns: Option<u64>,
    jitter_max_ns: u64,
    step_max_ns: u64,
}

/// One second, in ns: the housekeeping period.
pub const HK_PERIOD_NS: u64 = 1_000_000_000;

impl TmBuilder {
    /// A builder sending `fsw_state` every `every_n` cycles (0 is taken as 1).
    pub fn new(every_n: u32) -> Self {
        Self {
            counts: [0; 4],
            every_n: every_n.max(1),
            cycles_seen: 0,
            next_hk_ns: None,
            jitter_max_ns: 0,
            step_max_ns: 0,
        }
    }

    fn next_count(&mut self, i: usize) -> u16 {
        let c = self.counts[i];
        self.counts[i] = (c + 1) & 0x3FFF;
        c
    }

    /// Notes one cycle at `t_ns` with lateness (or wait) `late_ns`; returns
    /// (fsw_state due, housekeeping due).
    pub fn note_cycle(&mut self, t_ns: u64, late_ns: u64) -> (bool, bool) {
        let state_due = self.cycles_seen.is_multiple_of(u64::from(self.every_n));
        self.cycles_seen += 1;
        self.jitter_max_ns = self.jitter_max_ns.max(late_ns);
        let next = *self.next_hk_ns.get_or_insert(t_ns);
        let hk_due = t_ns >= next;
        if hk_due {
            let mut n = next;
            while n <= t_ns {
                n = n.saturating_add(HK_PERIOD_NS);
            }
            self.next_hk_ns = Some(n);
        }
        (state_due, hk_due)
    }

    /// The largest lateness since the last housekeeping packet, reset by reading.
    pub fn take_jitter_max_ns(&mut self) -> u64 {
        core::mem::take(&mut self.jitter_max_ns)
    }

    /// Notes one cycle's step time, in ns, for the period's maximum.
    pub fn note_step_ns(&mut self, step_ns: u64) {
        self.step_max_ns = self.step_max_ns.max(step_ns);
    }

    /// The longest step since the last housekeeping packet, reset by reading.
    pub fn take_step_max_ns(&mut self) -> u64 {
        core::mem::take(&mut self.step_max_ns)
    }

    /// `fsw_state` generated at `time_unix_ms`, into `buf`.
    pub fn fsw_state(
        &mut self,
        time_unix_ms: u64,
        c: &CycleOutput,
        buf: &mut [u8],
    ) -> Result<usize, PacketError> {
        let n = self.next_count(0);
        encode(
            &FSW_STATE,
            n,
            &[
                Value::U64(time_unix_ms),
                Value::U64(c.t_ns),
                Value::U64(c.seq),
                Value::U8(c.mode.as_u32() as u8),
                Value::U32(c.flags),
                Value::F64(c.rho_m),
                Value::F64(c.rho_ref_m),
                Value::F64(c.u1_m_s),
                Value::F64(c.mu_cmd_am2),
                Value::F64(c.rho_err_m()),
                Value::F64(c.coil_current_a),
                Value::F64(c.nav_nis),
                Value::F64(c.t_run_s),
            ],
            buf,
        )
    }

    /// `housekeeping` generated at `time_unix_ms`, into `buf`.
    pub fn housekeeping(
        &mut self,
        time_unix_ms: u64,
        r: &HkReport,
        buf: &mut [u8],
    ) -> Result<usize, PacketError> {
        let n = self.next_count(1);
        let h = &r.hk;
        let j = &h.rejects;
        let mode = h.mode().map_or(0, |m| m.as_u32() as u8);
        encode(
            &HOUSEKEEPING,
            n,
            &[
                Value::U64(time_unix_ms),
                Value::U64(h.t_ns),
                Value::U8(mode),
                Value::U64(h.cycles),
                Value::U64(h.commands_sent),
                Value::U64(h.mode_changes),
                Value::U64(j.total()),
                Value::U64(j.stale),
                Value::U64(j.duplicate),
                Value::U64(j.out_of_order),
                Value::U64(j.non_finite),
                Value::U64(j.contact),
                Value::U64(j.beyond_s_max),
                Value::U64(j.future_time),
                Value::U64(j.past_time),
                Value::U64(j.param_mismatch),
                Value::U64(j.seq_jump),
                Value::U64(h.overruns),
                Value::U64(h.worst_step_ns),
                Value::U64(h.last_step_ns),
                Value::U64(r.jitter_max_ns),
                Value::U64(r.cmd_accepted),
                Value::U64(r.cmd_rejected),
                Value::U64(r.tc.datagrams),
                Value::U64(r.tc.malformed),
                Value::U64(r.tc.truncated),
                Value::U64(r.tc.oversized),
                Value::U64(r.tc.wrong_apid),
                Value::U64(r.tc.bad_crc),
                Value::U64(r.tc.replayed),
                Value::U64(r.tc.out_of_range),
                Value::U64(r.tm.packets),
                Value::U64(r.tm.udp_sent),
                Value::U64(r.tm.udp_decimated),
                Value::U64(r.tm.udp_errors),
                Value::U64(r.step_max_ns),
                Value::U64(r.deadlines_skipped),
                Value::U64(r.tc.foreign),
            ],
            buf,
        )
    }

    /// `event` generated at `time_unix_ms`, into `buf`.
    pub fn event(
        &mut self,
        time_unix_ms: u64,
        e: &Event<'_>,
        buf: &mut [u8],
    ) -> Result<usize, PacketError> {
        let n = self.next_count(2);
        encode(
            &EVENT,
            n,
            &[
                Value::U64(time_unix_ms),
                Value::U64(e.t_ns),
                Value::U64(e.cycle),
                Value::U8(e.kind),
                Value::U8(e.source),
                Value::U8(e.cmd_kind),
                Value::U64(e.cmd_id),
                Value::U16(e.tc_apid),
                Value::U16(e.tc_seq_count),
                Value::U8(e.mode_from.as_u32() as u8),
                Value::U8(e.mode_to.as_u32() as u8),
                Value::Bool(e.accepted),
                Value::Text(e.reason),
                Value::U16(e.schedule_id),
                Value::F64(e.exec_time_s),
            ],
            buf,
        )
    }

    /// `schedule` (the answer to `schedule_list`) of the listing `l` at fsw time `t_ns`,
    /// generated at `time_unix_ms`, into `buf`: the queued commands in the first slots, in
    /// execution order, the rest zero. The Linux fsw lists its own schedule
    /// ([`Schedule::listing`]); the board bridge the listing the board sent.
    pub fn schedule(
        &mut self,
        time_unix_ms: u64,
        t_ns: u64,
        l: &Listing,
        buf: &mut [u8],
    ) -> Result<usize, PacketError> {
        let n = self.next_count(3);
        let mut v = [Value::U8(0); MAX_TM_FIELDS];
        v[0] = Value::U64(time_unix_ms);
        v[1] = Value::U64(t_ns);
        v[2] = Value::U8(l.count);
        for (slot, e) in l.slots.iter().enumerate() {
            let at = 3 + 3 * slot;
            v[at] = Value::U16(e.id);
            v[at + 1] = Value::F64(e.exec_time_s);
            // A kind the table does not list goes down as "unknown" (255).
            v[at + 2] = Value::U8(if e.cmd_kind <= 6 { e.cmd_kind } else { 255 });
        }
        encode(&SCHEDULE, n, &v[..SCHEDULE.fields.len()], buf)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ccsds::codec::decode;
    use crate::ccsds::table::{Direction, MAX_TM_LEN};
    use std::prelude::rust_2021::*;

    #[test]
    fn state_every_n_cycles_and_housekeeping_once_per_second() {
        let mut b = TmBuilder::new(3);
        let period = 100_000_000;
        let mut states = 0;
        let mut hks = Vec::new();
        for k in 0..35u64 {
            let (s, h) = b.note_cycle(k * period, 0);
            states += u32::from(s);
            if h {
                hks.push(k);
            }
        }
        assert_eq!(states, 12);
        assert_eq!(hks, vec![0, 10, 20, 30]);
    }

    #[test]
    fn fsw_state_carries_the_cycle_and_counts_per_apid() {
        let mut b = TmBuilder::new(1);
        let c = CycleOutput {
            t_ns: 1_234_567_891,
            seq: (1u64 << 40) + 3,
            mode: FswMode::Regulate,
            flags: 2,
            rho_m: 0.731_234_5,
            rho_ref_m: 0.7,
            u1_m_s: -1e-300,
            mu_cmd_am2: 0.221_2,
            coil_current_a: 1.5,
            nav_nis: f64::NAN,
            t_run_s: 1.234_567_891,
        };
        let mut buf = [0u8; MAX_TM_LEN];
        for k in 0..3u16 {
            let n = b.fsw_state(1_765_000_000_123, &c, &mut buf).unwrap();
            let d = decode::<16>(Direction::Tm, &buf[..n]).unwrap();
            assert_eq!(d.seq_count, k);
            assert_eq!(d.get("seq"), Some(Value::U64(c.seq)));
            assert_eq!(d.get("rho_m").unwrap().as_u64(), c.rho_m.to_bits());
            assert_eq!(d.get("u1_m_s").unwrap().as_u64(), c.u1_m_s.to_bits());
            assert_eq!(d.get("mode"), Some(Value::U8(1)));
            assert_eq!(d.get("time_unix_ms"), Some(Value::U64(1_765_000_000_123)));
            let err = d.get("rho_err_m").unwrap().as_u64();
            assert_eq!(f64::from_bits(err), 0.731_234_5 - 0.7);
            assert_eq!(d.get("coil_current_a").unwrap().as_u64(), 1.5f64.to_bits());
            assert!(f64::from_bits(d.get("nav_nis").unwrap().as_u64()).is_nan());
        }
        // The event APID has its own count.
        let e = Event {
            t_ns: 0,
            cycle: 0,
            kind: 0,
            source: 0,
            cmd_kind: 255,
            cmd_id: 0,
            tc_apid: 0,
            tc_seq_count: 0,
            mode_from: FswMode::Standby,
            mode_to: FswMode::Regulate,
            accepted: true,
            reason: "mode standby -> regulate",
            schedule_id: 0,
            exec_time_s: 0.0,
        };
        let n = b.event(0, &e, &mut buf).unwrap();
        let d = decode::<16>(Direction::Tm, &buf[..n]).unwrap();
        assert_eq!(d.seq_count, 0);
        assert_eq!(
            d.get("event_reason"),
            Some(Value::Text("mode standby -> regulate"))
        );
        let r = HkReport {
            cmd_accepted: 4,
            ..HkReport::default()
        };
        let n = b.housekeeping(0, &r, &mut buf).unwrap();
        let d = decode::<64>(Direction::Tm, &buf[..n]).unwrap();
        assert_eq!(d.get("hk_cmd_accepted"), Some(Value::U64(4)));
    }

    #[test]
    fn the_schedule_packet_lists_the_queue_in_order_and_zeroes_the_rest() {
        use crate::commands::CommandCounters;
        use crate::schedule::Origin;
        use interfaces::{CommandKind, GroundCommand};
        let mut c =
            crate::control::Controller::<f64>::new(&crate::control::ControllerConfig::paper(
                interfaces::FormationParams::default(),
                crate::design::TargetRoot::Near,
            ))
            .unwrap();
        let mut s = crate::schedule::Schedule::new();
        let mut n = CommandCounters::default();
        for (id, kind, at) in [
            (1, CommandKind::Ping, 40.0),
            (2, CommandKind::SetMode, 30.0),
        ] {
            let cmd = GroundCommand {
                id,
                kind: kind as u32,
                exec_time_s: at,
                ..GroundCommand::default()
            };
            let _ = s.take(&mut c, &cmd, Origin::default(), 0, 0, &mut n);
        }
        let mut b = TmBuilder::new(1);
        let mut buf = [0u8; MAX_TM_LEN];
        let n = b.schedule(5, 7_000, &s.listing(), &mut buf).unwrap();
        assert_eq!(n, SCHEDULE.packet_len());
        let d = decode::<MAX_TM_FIELDS>(Direction::Tm, &buf[..n]).unwrap();
        assert_eq!(d.def.name, "schedule");
        assert_eq!(d.get("sched_count"), Some(Value::U8(2)));
        assert_eq!(d.get("sched_t_ns"), Some(Value::U64(7_000)));
        assert_eq!(d.get("sched_0_id"), Some(Value::U16(2)));
        assert_eq!(d.get("sched_0_exec_time_s"), Some(Value::F64(30.0)));
        assert_eq!(d.get("sched_0_cmd_kind"), Some(Value::U8(2)));
        assert_eq!(d.get("sched_1_id"), Some(Value::U16(1)));
        assert_eq!(d.get("sched_1_exec_time_s"), Some(Value::F64(40.0)));
        assert_eq!(d.get("sched_31_id"), Some(Value::U16(0)));
    }
}
