//! Where the packets go: `tm.ccsds`, UDP telemetry, UDP telecommands.
//!
//! This module owns the fsw's ground link: every telemetry packet is appended, whole and
//! in order, to `tm.ccsds` in the run directory. In lockstep the loop writes it through a
//! 64 KiB buffer, flushed once per second of real time, at the end and on drop: a write
//! that waits for a slow disk is the back-pressure a lockstep run wants (nothing is ever
//! dropped, the run only slows), and a thread hop would cost more than the buffered copy.
//! In real time the packets go to a writer thread ([`runtime::writer`], a bounded
//! queue of [`TM_QUEUE_PACKETS`] preallocated slots): the loop never waits for the disk,
//! and a packet that finds the queue full is dropped and counted
//! ([`GroundLink::file_dropped`], housekeeping.json's `tm_file_dropped`). In real time,
//! and in lockstep when `[ground] tm_udp_lockstep` asks, the same packets also go as one
//! UDP datagram each to `[ground] tm_udp`, through a token bucket
//! (`[ground] tm_udp_max_hz`, burst [`UDP_BURST`]) so that a fast lockstep run decimates
//! instead of overflowing the receiver's socket buffer. Telecommands arrive on
//! `[ground] tc_udp`, at most [`TC_PER_CYCLE`] datagrams per cycle.
//!
//! Nothing here blocks the control loop: both sockets are non-blocking, a refused or
//! failed send is counted (`hk_tm_udp_errors`) and the loop goes on, a Yamcs that is not
//! running or dies mid-run changes nothing but that counter. Nothing allocates per cycle:
//! packets are built in a fixed buffer and the file's buffer is reserved at open.

use core::fmt::Write as _;
use fsw_core::ccsds::codec::PacketError;
use fsw_core::ccsds::table::{
    COMMAND_KINDS, EVENT_COMMAND_ACCEPTED, EVENT_COMMAND_REJECTED, EVENT_DEADLINE_MISSED,
    EVENT_MODE_CHANGE, EVENT_OVERRUN, EVENT_TC_DROPPED, EVENT_TC_FOREIGN, MAX_TC_LEN, MAX_TM_LEN,
    SOURCE_TC,
};
use fsw_core::ccsds::tc::{count_drop, decode_tc, peek_header, ReplayGuard, TcError, Telecommand};
use fsw_core::ccsds::tm::{CycleOutput, Event, HkReport, TcCounters, TmBuilder, TmCounters};
use fsw_core::schedule::{Entry, Listing};
use interfaces::{CommandAck, FswMode, GroundCommand, Housekeeping};

/// The table's command kind of `cmd` (255: not one it lists).
fn cmd_kind_of(cmd: &GroundCommand) -> u8 {
    COMMAND_KINDS
        .iter()
        .find(|(v, _)| u32::from(*v) == cmd.kind)
        .map_or(255, |(v, _)| *v)
}
use runtime::writer::{Overflow, RecordSink, RecordWriter};
use std::fs::File;
use std::io::{BufWriter, ErrorKind, Write};
use std::net::{IpAddr, SocketAddr, UdpSocket};
use std::path::PathBuf;
use std::time::Instant;

/// Telecommand datagrams read per cycle at most (the rest wait in the socket for the next).
pub const TC_PER_CYCLE: usize = 8;
/// Datagrams the token bucket lets through back to back.
pub const UDP_BURST: f64 = 32.0;
/// Packets the real-time writer queue holds (4 s of a 1 kHz run's `fsw_state`).
pub const TM_QUEUE_PACKETS: usize = 4096;

/// One telemetry packet, by value (the writer queue's slot: no allocation per packet).
#[derive(Clone, Copy)]
pub struct TmPacket {
    len: u16,
    bytes: [u8; MAX_TM_LEN],
}

impl TmPacket {
    fn new(b: &[u8]) -> Self {
        let mut bytes = [0u8; MAX_TM_LEN];
        let n = b.len().min(MAX_TM_LEN);
        bytes[..n].copy_from_slice(&b[..n]);
        Self {
            len: n as u16,
            bytes,
        }
    }
}

/// `tm.ccsds` on the writer thread.
struct TmFileSink(BufWriter<File>);

impl RecordSink<TmPacket> for TmFileSink {
    fn write(&mut self, p: &TmPacket) -> std::io::Result<()> {
        self.0.write_all(&p.bytes[..usize::from(p.len)])
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.0.flush()
    }
}

/// Where `tm.ccsds` is written from (see the module docs).
enum TmFile {
    /// Lockstep: by the loop, buffered.
    Inline(BufWriter<File>),
    /// Real time: by the writer thread.
    Thread(RecordWriter<TmPacket, TmFileSink>),
}

impl core::fmt::Debug for TmFile {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            TmFile::Inline(_) => f.write_str("TmFile::Inline"),
            TmFile::Thread(w) => write!(f, "TmFile::Thread({w:?})"),
        }
    }
}

/// What the link does, from the scenario's `[ground]` section and the run directory.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkConfig {
    /// `tm.ccsds` (None: no file).
    pub tm_file: Option<PathBuf>,
    /// Telemetry datagrams go here.
    pub tm_udp: Option<SocketAddr>,
    /// Telecommands are read here.
    pub tc_udp: Option<SocketAddr>,
    /// `fsw_state` every N cycles.
    pub tm_every_n_cycles: u32,
    /// Telemetry datagrams per second of wall time at most.
    pub tm_udp_max_hz: f64,
    /// Send UDP telemetry in lockstep too.
    pub tm_udp_lockstep: bool,
    /// The run is lockstep (times are simulated ns since start, not CLOCK_MONOTONIC).
    pub lockstep: bool,
    /// Slots of the real-time writer's queue ([`TM_QUEUE_PACKETS`]).
    pub tm_queue_packets: usize,
    /// Telecommands are taken from these source addresses only (`[ground] tc_from`).
    pub tc_from: Vec<IpAddr>,
}

impl Default for LinkConfig {
    fn default() -> Self {
        Self {
            tm_file: None,
            tm_udp: None,
            tc_udp: None,
            tm_every_n_cycles: 1,
            tm_udp_max_hz: 500.0,
            tm_udp_lockstep: false,
            lockstep: true,
            tm_queue_packets: TM_QUEUE_PACKETS,
            tc_from: interfaces::scenario::GroundConfig::default().tc_from,
        }
    }
}

/// A rate-group health event of a real-time cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RateEvent {
    /// The loop was past `skipped` deadlines when the cycle ended (it woke or finished a
    /// period late): they are skipped, not run back to back.
    DeadlinesMissed {
        /// Deadlines skipped.
        skipped: u64,
        /// How late the cycle woke, in ns.
        late_ns: u64,
    },
    /// The cycle ended more than a period after its deadline.
    Overrun {
        /// From the cycle's deadline to its end, in ns.
        took_ns: u64,
        /// The period, in ns.
        period_ns: u64,
    },
}

fn clock_ns(clock: libc::clockid_t) -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes into the timespec we own; both clocks exist on Linux.
    unsafe {
        libc::clock_gettime(clock, &mut ts);
    }
    (ts.tv_sec as u64).saturating_mul(1_000_000_000) + ts.tv_nsec as u64
}

/// Maps fsw times onto Unix milliseconds, Yamcs's generation times.
#[derive(Debug, Clone, Copy)]
struct UnixTime {
    lockstep: bool,
    unix_ms0: u64,
    unix_ns0: u64,
    mono_ns0: u64,
}

impl UnixTime {
    fn now(lockstep: bool) -> Self {
        let unix_ns0 = clock_ns(libc::CLOCK_REALTIME);
        Self {
            lockstep,
            unix_ms0: unix_ns0 / 1_000_000,
            unix_ns0,
            mono_ns0: clock_ns(libc::CLOCK_MONOTONIC),
        }
    }

    /// Lockstep: the run's start (whole ms) + simulated time; real time: the wall clock of
    /// the CLOCK_MONOTONIC instant `t_ns`.
    fn unix_ms(&self, t_ns: u64) -> u64 {
        if self.lockstep {
            self.unix_ms0 + t_ns / 1_000_000
        } else {
            (self.unix_ns0 + t_ns.saturating_sub(self.mono_ns0)) / 1_000_000
        }
    }
}

#[derive(Debug)]
struct TokenBucket {
    rate_hz: f64,
    tokens: f64,
    last: Instant,
}

impl TokenBucket {
    fn take(&mut self) -> bool {
        let now = Instant::now();
        let dt = now.duration_since(self.last).as_secs_f64();
        self.last = now;
        self.tokens = (self.tokens + dt * self.rate_hz).min(UDP_BURST);
        if self.tokens >= 1.0 {
            self.tokens -= 1.0;
            true
        } else {
            false
        }
    }
}

/// The fsw's ground link (see the module docs).
#[derive(Debug)]
pub struct GroundLink {
    tm: TmBuilder,
    time: UnixTime,
    file: Option<TmFile>,
    file_path: Option<PathBuf>,
    file_error: Option<String>,
    /// Packets the real-time writer dropped (queue full), kept once the writer is finished.
    file_dropped: u64,
    last_flush: Instant,
    udp: Option<UdpSocket>,
    udp_on: bool,
    udp_error_logged: bool,
    bucket: TokenBucket,
    tc: Option<UdpSocket>,
    tc_from: Vec<IpAddr>,
    replay: ReplayGuard,
    /// Deadlines the rate group skipped since start (real time).
    deadlines_skipped: u64,
    /// Telecommand intake counters.
    pub tc_counters: TcCounters,
    /// Telemetry output counters.
    pub tm_counters: TmCounters,
    buf: [u8; MAX_TM_LEN],
}

impl GroundLink {
    /// Opens the file and the sockets; an error names the file or address.
    pub fn open(cfg: &LinkConfig) -> Result<Self, String> {
        let file = match &cfg.tm_file {
            None => None,
            Some(p) => {
                let f = BufWriter::with_capacity(
                    1 << 16,
                    File::create(p).map_err(|e| format!("cannot create {}: {e}", p.display()))?,
                );
                Some(if cfg.lockstep {
                    TmFile::Inline(f)
                } else {
                    TmFile::Thread(
                        RecordWriter::spawn(
                            "tm",
                            cfg.tm_queue_packets,
                            Overflow::Drop,
                            TmFileSink(f),
                        )
                        .map_err(|e| format!("cannot start the writer of {}: {e}", p.display()))?,
                    )
                })
            }
        };
        let udp = match cfg.tm_udp {
            None => None,
            Some(to) => {
                let any: SocketAddr = if to.is_ipv4() {
                    "0.0.0.0:0".parse().map_err(|e| format!("{e}"))?
                } else {
                    "[::]:0".parse().map_err(|e| format!("{e}"))?
                };
                let s = UdpSocket::bind(any)
                    .map_err(|e| format!("[ground] tm_udp = {to}: cannot open a socket: {e}"))?;
                // Connected, so that "nobody listening" comes back as an error we can count.
                s.connect(to)
                    .map_err(|e| format!("[ground] tm_udp = {to}: {e}"))?;
                s.set_nonblocking(true)
                    .map_err(|e| format!("[ground] tm_udp = {to}: {e}"))?;
                Some(s)
            }
        };
        let tc = match cfg.tc_udp {
            None => None,
            Some(at) => {
                let s = UdpSocket::bind(at).map_err(|e| {
                    format!("[ground] tc_udp = {at}: cannot listen for telecommands: {e}")
                })?;
                s.set_nonblocking(true)
                    .map_err(|e| format!("[ground] tc_udp = {at}: {e}"))?;
                Some(s)
            }
        };
        Ok(Self {
            tm: TmBuilder::new(cfg.tm_every_n_cycles),
            time: UnixTime::now(cfg.lockstep),
            file,
            file_path: cfg.tm_file.clone(),
            file_error: None,
            file_dropped: 0,
            last_flush: Instant::now(),
            udp_on: udp.is_some() && (!cfg.lockstep || cfg.tm_udp_lockstep),
            udp,
            udp_error_logged: false,
            bucket: TokenBucket {
                rate_hz: cfg.tm_udp_max_hz,
                tokens: UDP_BURST,
                last: Instant::now(),
            },
            tc,
            tc_from: cfg.tc_from.clone(),
            replay: ReplayGuard::default(),
            deadlines_skipped: 0,
            tc_counters: TcCounters::default(),
            tm_counters: TmCounters::default(),
            buf: [0; MAX_TM_LEN],
        })
    }

    /// The address telecommands are read on (with the port the OS chose for port 0).
    pub fn tc_addr(&self) -> Option<SocketAddr> {
        self.tc.as_ref().and_then(|s| s.local_addr().ok())
    }

    fn emit(&mut self, n: usize) {
        self.tm_counters.packets += 1;
        // Ok(false) from the writer: dropped and counted there. An Err: its sink failed, and
        // stopping the writer takes the sink's own error (file_failed, in stop_file).
        let writer_failed = match &mut self.file {
            None => false,
            Some(TmFile::Inline(f)) => {
                if let Err(e) = f.write_all(&self.buf[..n]) {
                    self.file_failed(e);
                }
                false
            }
            Some(TmFile::Thread(w)) => w.push(TmPacket::new(&self.buf[..n])).is_err(),
        };
        if writer_failed {
            self.stop_file();
        }
        if !self.udp_on {
            return;
        }
        if !self.bucket.take() {
            self.tm_counters.udp_decimated += 1;
            return;
        }
        let Some(s) = &self.udp else { return };
        match s.send(&self.buf[..n]) {
            Ok(_) => self.tm_counters.udp_sent += 1,
            Err(e) => {
                self.tm_counters.udp_errors += 1;
                if !self.udp_error_logged {
                    self.udp_error_logged = true;
                    let why = match e.kind() {
                        ErrorKind::ConnectionRefused => {
                            "nobody listening (is Yamcs running?)".to_string()
                        }
                        ErrorKind::WouldBlock => "socket buffer full".to_string(),
                        _ => e.to_string(),
                    };
                    tracing::warn!(
                        "telemetry datagram not sent: {why}; counting (hk_tm_udp_errors), the fsw flies on"
                    );
                }
            }
        }
    }

    /// After a cycle's step: `fsw_state` when due, `housekeeping` once per second.
    pub fn cycle(&mut self, c: &CycleOutput, hk: &Housekeeping, cmd: (u64, u64), late_ns: u64) {
        let (state_due, hk_due) = self.tm.note_cycle(c.t_ns, late_ns);
        self.tm.note_step_ns(hk.last_step_ns);
        if state_due {
            let t = self.time.unix_ms(c.t_ns);
            if let Ok(n) = self.tm.fsw_state(t, c, &mut self.buf) {
                self.emit(n);
            }
        }
        if hk_due {
            let mut h = *hk;
            h.t_ns = c.t_ns;
            let r = HkReport {
                hk: h,
                jitter_max_ns: self.tm.take_jitter_max_ns(),
                cmd_accepted: cmd.0,
                cmd_rejected: cmd.1,
                tc: self.tc_counters,
                tm: self.tm_counters,
                step_max_ns: self.tm.take_step_max_ns(),
                deadlines_skipped: self.deadlines_skipped,
            };
            let t = self.time.unix_ms(c.t_ns);
            if let Ok(n) = self.tm.housekeeping(t, &r, &mut self.buf) {
                self.emit(n);
            }
        }
        if self.last_flush.elapsed().as_secs() >= 1 {
            self.last_flush = Instant::now();
            self.flush_file();
        }
    }

    fn event(&mut self, e: &Event<'_>) {
        let t = self.time.unix_ms(e.t_ns);
        if let Ok(n) = self.tm.event(t, e, &mut self.buf) {
            self.emit(n);
        }
    }

    /// A mode change `from -> to` at `t_ns`, cycle `cycle`.
    pub fn mode_change(&mut self, from: FswMode, to: FswMode, t_ns: u64, cycle: u64) {
        let mut why: heapless::String<64> = heapless::String::new();
        let _ = write!(why, "mode {} -> {}", from.as_str(), to.as_str());
        self.event(&Event {
            mode_from: from,
            accepted: true,
            ..Event::notice(t_ns, cycle, EVENT_MODE_CHANGE, to, &why)
        });
    }

    /// A rate-group health event at `t_ns` (the cycle's clock), cycle `cycle`.
    pub fn rate_event(&mut self, e: RateEvent, t_ns: u64, cycle: u64, mode: FswMode) {
        let mut why: heapless::String<120> = heapless::String::new();
        let kind = match e {
            RateEvent::DeadlinesMissed { skipped, late_ns } => {
                self.deadlines_skipped += skipped;
                let _ = write!(
                    why,
                    "{skipped} deadline(s) skipped: cycle {cycle} woke {} us late",
                    late_ns / 1000
                );
                EVENT_DEADLINE_MISSED
            }
            RateEvent::Overrun { took_ns, period_ns } => {
                let _ = write!(
                    why,
                    "cycle {cycle} overran: ended {} us after its deadline, period {} us",
                    took_ns / 1000,
                    period_ns / 1000
                );
                EVENT_OVERRUN
            }
        };
        self.event(&Event::notice(t_ns, cycle, kind, mode, &why));
    }

    /// The acknowledgement of `cmd` (from `source`, one of the table's `SOURCE_*`),
    /// executed at `t_ns`; `tc` when it came as a telecommand.
    #[allow(clippy::too_many_arguments)]
    pub fn ack(
        &mut self,
        source: u8,
        cmd: &GroundCommand,
        ack: &CommandAck,
        tc: Option<&Telecommand>,
        t_ns: u64,
        mode_before: FswMode,
        mode_after: FswMode,
    ) {
        let cmd_kind = cmd_kind_of(cmd);
        self.event(&Event {
            t_ns,
            cycle: ack.cycle,
            kind: if ack.is_accepted() {
                EVENT_COMMAND_ACCEPTED
            } else {
                EVENT_COMMAND_REJECTED
            },
            source,
            cmd_kind,
            cmd_id: cmd.id,
            tc_apid: tc.map_or(0, |t| t.apid),
            tc_seq_count: tc.map_or(0, |t| t.seq_count),
            mode_from: mode_before,
            mode_to: mode_after,
            accepted: ack.is_accepted(),
            reason: ack.reason(),
            schedule_id: 0,
            exec_time_s: cmd.exec_time_s,
        });
    }

    /// What the on-board schedule did to `entry` (`kind`: one of the table's
    /// `EVENT_SCHEDULE_*`) at `t_ns`, in mode `mode`, with the acknowledgement text of
    /// `ack`: an event naming the entry's id and time and its command's id, source, APID
    /// and sequence count (so a ground verifier can match it to the original TC).
    pub fn schedule_event(
        &mut self,
        kind: u8,
        entry: &Entry,
        ack: &CommandAck,
        t_ns: u64,
        mode: FswMode,
    ) {
        self.event(&Event {
            t_ns,
            cycle: ack.cycle,
            kind,
            source: entry.origin.source,
            cmd_kind: cmd_kind_of(&entry.cmd),
            cmd_id: entry.cmd.id,
            tc_apid: entry.origin.tc_apid,
            tc_seq_count: entry.origin.tc_seq_count,
            mode_from: mode,
            mode_to: mode,
            accepted: ack.is_accepted(),
            reason: ack.reason(),
            schedule_id: entry.id,
            exec_time_s: entry.exec_time_s,
        });
    }

    /// The `schedule` packet of the listing `l` at fsw time `t_ns` (the answer to
    /// `schedule_list`: the Linux fsw's own schedule, or the one a board sent).
    pub fn schedule_list(&mut self, l: &Listing, t_ns: u64) {
        let t = self.time.unix_ms(t_ns);
        if let Ok(n) = self.tm.schedule(t, t_ns, l, &mut self.buf) {
            self.emit(n);
        }
    }

    /// Reads up to `out.len()` (at most [`TC_PER_CYCLE`]) telecommand datagrams; those
    /// that pass every check are returned (and marked executed: the caller executes them
    /// now), the others are counted and reported as `tc_dropped` events.
    pub fn receive_tc(
        &mut self,
        t_ns: u64,
        cycle: u64,
        mode: FswMode,
        out: &mut [Telecommand],
    ) -> usize {
        // Taken out for the loop (the drop events need `self`), put back at the end.
        let Some(sock) = self.tc.take() else {
            return 0;
        };
        // One byte more than the largest TC, so that an oversized datagram is seen as one.
        let mut dgram = [0u8; MAX_TC_LEN + 1];
        let mut n_ok = 0;
        for _ in 0..out.len().min(TC_PER_CYCLE) {
            let (len, from) = match sock.recv_from(&mut dgram) {
                Ok(got) => got,
                // WouldBlock: nothing more this cycle. Other errors (an ICMP report
                // queued on the socket) are not datagrams: try again next cycle.
                Err(_) => break,
            };
            self.tc_counters.datagrams += 1;
            let bytes = &dgram[..len];
            if !self.tc_from.contains(&from.ip()) {
                self.foreign(from, bytes, t_ns, cycle, mode);
                continue;
            }
            // The kernel cuts a datagram larger than the buffer to its size: one byte
            // more than the largest telecommand means it was larger than any.
            let checked = if len > MAX_TC_LEN {
                Err(TcError::Packet(PacketError::Oversized {
                    want: MAX_TC_LEN,
                    got: len,
                }))
            } else {
                decode_tc(bytes, &self.replay)
            };
            match checked {
                Ok(t) => {
                    self.replay.mark(t.apid, t.seq_count);
                    out[n_ok] = t;
                    n_ok += 1;
                }
                Err(e) => {
                    count_drop(&mut self.tc_counters, &e);
                    let (apid, seq) = peek_header(bytes).unwrap_or((0, 0));
                    let mut why: heapless::String<120> = heapless::String::new();
                    let _ = write!(why, "telecommand dropped: {e}");
                    if self.tc_counters.dropped() <= 3
                        || self.tc_counters.dropped().is_power_of_two()
                    {
                        tracing::warn!("{why} ({} dropped so far)", self.tc_counters.dropped());
                    }
                    let kind = match e {
                        TcError::Packet(_) => 255,
                        _ => fsw_core::ccsds::table::by_apid(
                            fsw_core::ccsds::table::Direction::Tc,
                            apid,
                        )
                        .and_then(|d| {
                            COMMAND_KINDS
                                .iter()
                                .find(|(_, n)| *n == d.name)
                                .map(|(v, _)| *v)
                        })
                        .unwrap_or(255),
                    };
                    self.event(&Event {
                        source: SOURCE_TC,
                        cmd_kind: kind,
                        tc_apid: apid,
                        tc_seq_count: seq,
                        ..Event::notice(t_ns, cycle, EVENT_TC_DROPPED, mode, &why)
                    });
                }
            }
        }
        self.tc = Some(sock);
        n_ok
    }

    /// A datagram from `from`, outside `[ground] tc_from`: counted and reported, never
    /// decoded (its bytes are only peeked at for the event's APID and sequence count).
    fn foreign(&mut self, from: SocketAddr, bytes: &[u8], t_ns: u64, cycle: u64, mode: FswMode) {
        self.tc_counters.foreign += 1;
        let (apid, seq) = peek_header(bytes).unwrap_or((0, 0));
        let mut why: heapless::String<120> = heapless::String::new();
        let _ = write!(
            why,
            "telecommand from {from} dropped: not in [ground] tc_from"
        );
        let n = self.tc_counters.foreign;
        if n <= 3 || n.is_power_of_two() {
            tracing::warn!("{why} ({n} so far)");
        }
        self.event(&Event {
            source: SOURCE_TC,
            tc_apid: apid,
            tc_seq_count: seq,
            ..Event::notice(t_ns, cycle, EVENT_TC_FOREIGN, mode, &why)
        });
    }

    /// Writing `tm.ccsds` failed: said once (the first error is kept for [`Self::finish`]),
    /// and the file is given up; telemetry goes on over UDP.
    fn file_failed(&mut self, e: impl core::fmt::Display) {
        if self.file_error.is_none() {
            let msg = format!(
                "cannot write {}: {e}",
                self.file_path
                    .as_deref()
                    .unwrap_or(std::path::Path::new("tm.ccsds"))
                    .display()
            );
            tracing::error!("{msg}; telemetry goes on over UDP only");
            self.file_error = Some(msg);
        }
        self.stop_file();
    }

    /// Lockstep: pushes the buffer out (the real-time writer flushes on its own thread).
    fn flush_file(&mut self) {
        if let Some(TmFile::Inline(f)) = &mut self.file {
            if let Err(e) = f.flush() {
                self.file = None;
                self.file_failed(e);
            }
        }
    }

    /// Flushes and closes `tm.ccsds` (joins the writer thread): every packet queued is in
    /// the file afterwards, and the writer's drops and error are kept.
    fn stop_file(&mut self) {
        match self.file.take() {
            Some(TmFile::Inline(mut f)) => {
                if let Err(e) = f.flush() {
                    self.file_failed(e);
                }
            }
            Some(TmFile::Thread(w)) => {
                let (_, report) = w.finish();
                self.file_dropped += report.dropped;
                if let Some(e) = report.error {
                    self.file_failed(e);
                }
            }
            None => {}
        }
    }

    /// Packets `tm.ccsds` lost (the real-time writer's queue was full), so far.
    pub fn file_dropped(&self) -> u64 {
        self.file_dropped
            + match &self.file {
                Some(TmFile::Thread(w)) => w.dropped(),
                _ => 0,
            }
    }

    /// Flushes `tm.ccsds` (and ends its writer); the error, if writing it ever failed.
    /// Packets sent after this go over UDP only.
    pub fn finish(&mut self) -> Result<(), String> {
        self.stop_file();
        match &self.file_error {
            Some(e) => Err(e.clone()),
            None => Ok(()),
        }
    }
}

impl Drop for GroundLink {
    fn drop(&mut self) {
        self.stop_file();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use fsw_core::ccsds::codec::{decode, encode, split_packets, Value};
    use fsw_core::ccsds::table::{Direction, TC_PING, TC_SET_TARGET};
    use std::time::Duration;

    fn out(seq: u64) -> CycleOutput {
        CycleOutput {
            t_ns: seq * 100_000_000,
            seq,
            mode: FswMode::Regulate,
            flags: 0,
            rho_m: 0.7 + seq as f64 * 1e-9,
            rho_ref_m: 0.7,
            u1_m_s: 0.0,
            mu_cmd_am2: 0.2,
            coil_current_a: 0.5,
            nav_nis: f64::NAN,
            t_run_s: seq as f64 * 0.1,
        }
    }

    #[test]
    fn every_packet_reaches_the_file_in_order_and_udp_when_a_receiver_listens() {
        let dir = std::env::temp_dir().join(format!("fluxpin-link-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let rx = UdpSocket::bind("127.0.0.1:0").unwrap();
        rx.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
        let cfg = LinkConfig {
            tm_file: Some(dir.join("tm.ccsds")),
            tm_udp: Some(rx.local_addr().unwrap()),
            lockstep: false,
            ..LinkConfig::default()
        };
        let mut l = GroundLink::open(&cfg).unwrap();
        let hk = Housekeeping::default();
        for k in 0..25 {
            l.cycle(&out(k), &hk, (0, 0), 0);
        }
        l.mode_change(FswMode::Standby, FswMode::Regulate, 0, 1);
        l.finish().unwrap();
        let bytes = std::fs::read(dir.join("tm.ccsds")).unwrap();
        let packets: Vec<_> = split_packets(&bytes).collect::<Result<_, _>>().unwrap();
        // 25 states + housekeeping at 0 s, 1 s, 2 s + 1 event.
        assert_eq!(packets.len(), 29);
        assert_eq!(l.tm_counters.packets, 29);
        let seqs: Vec<u64> = packets
            .iter()
            .filter_map(|p| decode::<64>(Direction::Tm, p).unwrap().get("seq"))
            .map(|v| v.as_u64())
            .collect();
        assert_eq!(seqs, (0..25).collect::<Vec<_>>());
        let mut got = 0;
        let mut b = [0u8; 2048];
        while got < 29 {
            let n = rx.recv(&mut b).unwrap();
            assert_eq!(&b[..n], packets[got], "datagram {got}");
            got += 1;
        }
        assert_eq!(l.tm_counters.udp_sent, 29);
        std::fs::remove_dir_all(&dir).ok();
    }

    /// Real time behind a disk that stops (a FIFO nobody reads yet): the loop's pushes
    /// never wait, what finds the queue full is counted, and every packet is either in
    /// the file, whole and in order, or counted.
    #[test]
    fn a_stalled_disk_in_real_time_drops_and_counts_never_waits() {
        use std::io::Read;
        let dir = std::env::temp_dir().join(format!("fluxpin-link-stall-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let fifo = dir.join("tm.ccsds");
        let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
        // SAFETY: mkfifo(3) reads a NUL-terminated path that lives for the call.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        let (go_tx, go_rx) = std::sync::mpsc::channel::<()>();
        let path = fifo.clone();
        let reader = std::thread::spawn(move || {
            let mut f = std::fs::File::open(path).unwrap();
            go_rx.recv().unwrap(); // the disk is stalled until the pushes are done
            let mut bytes = Vec::new();
            f.read_to_end(&mut bytes).unwrap();
            bytes
        });
        let cfg = LinkConfig {
            tm_file: Some(fifo),
            lockstep: false,
            tm_queue_packets: 64,
            ..LinkConfig::default()
        };
        let mut l = GroundLink::open(&cfg).unwrap();
        let hk = Housekeeping::default();
        let n = 20_000u64;
        // A loop that waited for this disk would never get past here (the reader starts
        // only after the pushes).
        for k in 0..n {
            l.cycle(&out(k), &hk, (0, 0), 0);
        }
        let dropped = l.file_dropped();
        go_tx.send(()).unwrap();
        l.finish().unwrap();
        let bytes = reader.join().unwrap();
        let packets: Vec<_> = split_packets(&bytes).collect::<Result<_, _>>().unwrap();
        // The pipe holds 64 KiB and the queue 64 packets: most of 20 000 cannot fit.
        assert!(dropped > n / 2, "dropped {dropped} of {n}");
        assert_eq!(l.file_dropped(), dropped, "no drops after the loop ended");
        assert_eq!(packets.len() as u64 + dropped, l.tm_counters.packets);
        let seqs: Vec<u64> = packets
            .iter()
            .filter_map(|p| decode::<64>(Direction::Tm, p).unwrap().get("seq"))
            .map(|v| v.as_u64())
            .collect();
        assert!(
            seqs.windows(2).all(|w| w[0] < w[1]),
            "whole packets, in order"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn nobody_listening_is_counted_and_lockstep_decimates() {
        // A port nobody listens on: bind one, note it, close it.
        let port = UdpSocket::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap();
        let cfg = LinkConfig {
            tm_udp: Some(port),
            lockstep: false,
            ..LinkConfig::default()
        };
        let mut l = GroundLink::open(&cfg).unwrap();
        for k in 0..20 {
            l.cycle(&out(k), &Housekeeping::default(), (0, 0), 0);
            std::thread::sleep(Duration::from_millis(1));
        }
        // 20 states + housekeeping at 0 s and 1 s.
        assert_eq!(l.tm_counters.packets, 22);
        assert!(l.tm_counters.udp_errors >= 1, "{:?}", l.tm_counters);
        assert_eq!(l.tm_counters.udp_errors + l.tm_counters.udp_sent, 22);

        let rx = UdpSocket::bind("127.0.0.1:0").unwrap();
        let cfg = LinkConfig {
            tm_udp: Some(rx.local_addr().unwrap()),
            tm_udp_lockstep: true,
            tm_udp_max_hz: 100.0,
            lockstep: true,
            ..LinkConfig::default()
        };
        let mut l = GroundLink::open(&cfg).unwrap();
        for k in 0..10_000 {
            l.cycle(&out(k), &Housekeeping::default(), (0, 0), 0);
        }
        let c = l.tm_counters;
        assert_eq!(c.udp_sent + c.udp_decimated + c.udp_errors, c.packets);
        assert!(c.udp_sent < 200 && c.udp_decimated > 9_000, "{c:?}");
    }

    #[test]
    fn telecommands_are_checked_replays_refused_and_garbage_counted() {
        let cfg = LinkConfig {
            tc_udp: Some("127.0.0.1:0".parse().unwrap()),
            ..LinkConfig::default()
        };
        let mut l = GroundLink::open(&cfg).unwrap();
        let to = l.tc_addr().unwrap();
        let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
        let mut b = [0u8; 64];
        let n = encode(
            &TC_SET_TARGET,
            3,
            &[Value::F64(0.72), Value::F64(0.0), Value::F64(0.0)],
            &mut b,
        )
        .unwrap();
        tx.send_to(&b[..n], to).unwrap();
        tx.send_to(&b[..n], to).unwrap(); // the same (APID, count): a replay
        tx.send_to(&b[..n - 1], to).unwrap(); // truncated
        tx.send_to(&[0xFFu8; 4000], to).unwrap(); // oversized garbage
        let m = encode(&TC_PING, 0, &[Value::F64(0.0)], &mut b).unwrap();
        b[m - 1] ^= 0xFF;
        tx.send_to(&b[..m], to).unwrap(); // bad CRC
        std::thread::sleep(Duration::from_millis(50));
        let mut got = [Telecommand {
            cmd: GroundCommand::default(),
            apid: 0,
            seq_count: 0,
        }; TC_PER_CYCLE];
        let k = l.receive_tc(0, 0, FswMode::Standby, &mut got);
        assert_eq!(k, 1);
        assert_eq!(got[0].cmd.target_rho_m, 0.72);
        let c = l.tc_counters;
        assert_eq!(
            (c.datagrams, c.replayed, c.truncated, c.oversized, c.bad_crc),
            (5, 1, 1, 1, 1)
        );
        assert_eq!(l.tm_counters.packets, 4, "one tc_dropped event per drop");
    }

    /// A telecommand from outside `tc_from` is counted and reported, never executed;
    /// the same packet from an address inside it is taken.
    #[test]
    fn telecommands_from_outside_tc_from_are_counted_never_executed() {
        let cfg = LinkConfig {
            tc_udp: Some("127.0.0.1:0".parse().unwrap()),
            tc_from: vec!["127.0.0.2".parse().unwrap()],
            ..LinkConfig::default()
        };
        let mut l = GroundLink::open(&cfg).unwrap();
        let to = l.tc_addr().unwrap();
        let mut b = [0u8; 64];
        let n = encode(&TC_PING, 7, &[Value::F64(0.0)], &mut b).unwrap();
        let outsider = UdpSocket::bind("127.0.0.1:0").unwrap();
        outsider.send_to(&b[..n], to).unwrap();
        std::thread::sleep(Duration::from_millis(30));
        let mut got = [Telecommand {
            cmd: GroundCommand::default(),
            apid: 0,
            seq_count: 0,
        }; TC_PER_CYCLE];
        assert_eq!(l.receive_tc(0, 0, FswMode::Standby, &mut got), 0);
        assert_eq!((l.tc_counters.foreign, l.tc_counters.dropped()), (1, 1));
        assert_eq!(l.tm_counters.packets, 1, "one tc_foreign event");
        // The same (APID, count) from an allowed source: not a replay (never executed).
        let insider = UdpSocket::bind("127.0.0.2:0").unwrap();
        insider.send_to(&b[..n], to).unwrap();
        std::thread::sleep(Duration::from_millis(30));
        assert_eq!(l.receive_tc(0, 1, FswMode::Standby, &mut got), 1);
        assert_eq!(got[0].seq_count, 7);
        assert_eq!(l.tc_counters.foreign, 1);
    }

    /// Rate-group health: each overrun and each slip is an event packet naming the cycle
    /// and the figures, and housekeeping carries the skipped deadlines and the period's
    /// longest step.
    #[test]
    fn overruns_and_skipped_deadlines_go_down_as_events_and_in_housekeeping() {
        let dir = std::env::temp_dir().join(format!("fluxpin-link-rate-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let cfg = LinkConfig {
            tm_file: Some(dir.join("tm.ccsds")),
            ..LinkConfig::default()
        };
        let mut l = GroundLink::open(&cfg).unwrap();
        let mut hk = Housekeeping {
            last_step_ns: 70_000_000,
            ..Housekeeping::default()
        };
        l.cycle(&out(0), &hk, (0, 0), 0);
        l.rate_event(
            RateEvent::Overrun {
                took_ns: 230_000_000,
                period_ns: 100_000_000,
            },
            5,
            7,
            FswMode::Regulate,
        );
        l.rate_event(
            RateEvent::DeadlinesMissed {
                skipped: 2,
                late_ns: 130_000,
            },
            5,
            7,
            FswMode::Regulate,
        );
        hk.last_step_ns = 1_000;
        for k in 1..=10 {
            l.cycle(&out(k), &hk, (0, 0), 0);
        }
        l.finish().unwrap();
        let bytes = std::fs::read(dir.join("tm.ccsds")).unwrap();
        let _ = std::fs::remove_dir_all(&dir);
        let packets: Vec<_> = split_packets(&bytes).collect::<Result<_, _>>().unwrap();
        let decoded: Vec<_> = packets
            .iter()
            .map(|p| decode::<64>(Direction::Tm, p).unwrap())
            .collect();
        let events: Vec<_> = decoded.iter().filter(|d| d.def.name == "event").collect();
        assert_eq!(events.len(), 2);
        assert_eq!(events[0].get("event_kind"), Some(Value::U8(EVENT_OVERRUN)));
        assert_eq!(events[0].get("event_cycle"), Some(Value::U64(7)));
        let why = |d: &fsw_core::ccsds::codec::Decoded<'_, 64>| match d.get("event_reason") {
            Some(Value::Text(t)) => t.to_string(),
            other => std::panic!("{other:?}"),
        };
        assert_eq!(
            why(events[0]),
            "cycle 7 overran: ended 230000 us after its deadline, period 100000 us"
        );
        assert_eq!(
            events[1].get("event_kind"),
            Some(Value::U8(EVENT_DEADLINE_MISSED))
        );
        assert_eq!(
            why(events[1]),
            "2 deadline(s) skipped: cycle 7 woke 130 us late"
        );
        let hks: Vec<_> = decoded
            .iter()
            .filter(|d| d.def.name == "housekeeping")
            .collect();
        assert_eq!(hks.len(), 2, "at 0 s and 1 s");
        assert_eq!(hks[0].get("hk_step_max_ns"), Some(Value::U64(70_000_000)));
        assert_eq!(hks[0].get("hk_deadlines_skipped"), Some(Value::U64(0)));
        assert_eq!(
            hks[1].get("hk_step_max_ns"),
            Some(Value::U64(1_000)),
            "the period's, not since start"
        );
        assert_eq!(hks[1].get("hk_deadlines_skipped"), Some(Value::U64(2)));
    }
}
