//! The board link's frame codec: what crosses a byte link (a UART) between a host and a board.
//!
//! This module owns the wire format both ends share (`no_std`, no allocation, no panic):
//! the firmware in `deploy/embedded/firmware` and the host bridge `fsw-board` link this
//! same code, so the two can never disagree on a byte.
//!
//! A frame on the wire is `COBS(payload) 0x00`: the zero byte only ever ends a frame, so a
//! receiver that lost bytes resynchronises at the next zero. The payload is
//!
//! | bytes | field |
//! |---|---|
//! | 1 | [`Kind`] |
//! | 2 | link sequence, u16 LE: +1 per frame sent by that end (a gap = lost frames) |
//! | 2 | `answers`, u16 LE: the link sequence of the frame this one answers (0 if none) |
//! | n | body, fixed length per kind, little-endian fields |
//! | 4 | CRC-32 (IEEE 802.3, reflected, poly 0xEDB88320) of everything before it |
//!
//! A flipped bit, a truncated or padded frame, an unknown kind or a body of the wrong
//! length is refused as a [`FrameError`], never decoded into a value: a receiver counts
//! it and treats the cycle as stale. CRC-32 detects every burst up to 32 bits and every
//! odd number of flipped bits in frames this short.

use crate::schedule::{Listing, Slot, SCHEDULE_LEN};
use core::fmt;
use interfaces::{CommandAck, DipoleCommand, GroundCommand, Housekeeping, PlantState};

/// Where the launcher (`sil run --fsw-target qemu`, deploy/src/launcher/board.rs) and the
/// bridge (`fsw-board`) meet the board link: the one place both take these names from.
pub mod transport {
    /// The semihosting link: two FIFOs the firmware opens (the default).
    pub const SEMIHOSTING: &str = "semihosting";
    /// The CMSDK UART0 on QEMU's chardev socket.
    pub const UART: &str = "uart";
    /// The environment variable naming the semihosting link's directory.
    pub const LINK_DIR_ENV: &str = "FLUXPIN_BOARD_LINK_DIR";
    /// The environment variable naming the UART's socket.
    pub const SOCK_ENV: &str = "FLUXPIN_BOARD_SOCK";
    /// Host to board FIFO, in the link directory.
    pub const TO_BOARD: &str = "to-board";
    /// Board to host FIFO, in the link directory.
    pub const FROM_BOARD: &str = "from-board";
    /// QEMU's `-pidfile`, in the link directory (the bridge's faults signal it).
    pub const QEMU_PIDFILE: &str = "qemu.pid";
}

/// Bytes before the body: kind, link sequence, answers.
pub const HEADER_LEN: usize = 5;
/// Bytes of the CRC.
pub const CRC_LEN: usize = 4;
/// The largest body of any kind (the schedule's listing, [`LISTING_LEN`], is the largest).
pub const MAX_BODY: usize = 360;
/// The largest payload (header, body, CRC).
pub const MAX_PAYLOAD: usize = HEADER_LEN + MAX_BODY + CRC_LEN;
// Every body fits the frame buffers both ends size by MAX_BODY.
const _: () = assert!(
    BoardConfig::LEN <= MAX_BODY
        && CommandReply::LEN <= MAX_BODY
        && Report::LEN <= MAX_BODY
        && Ready::LEN <= MAX_BODY
        && STATE_LEN <= MAX_BODY
        && GROUND_LEN <= MAX_BODY
        && ACK_LEN <= MAX_BODY
        && Replay::LEN <= MAX_BODY
        && LISTING_LEN <= MAX_BODY
);
/// The largest frame on the wire: COBS adds one byte per 254 and the delimiter.
pub const MAX_FRAME: usize = MAX_PAYLOAD + MAX_PAYLOAD / 254 + 2;

/// What a frame carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Kind {
    /// Host -> board: the controller configuration ([`BoardConfig`]).
    Config = 0x01,
    /// Host -> board: the state of this lockstep cycle ([`PlantState`]).
    State = 0x02,
    /// Host -> board: this cycle's deadline passed without a state (a stale cycle).
    Tick = 0x03,
    /// Host -> board: a ground command, taken (run, or queued in the board's schedule)
    /// before the next cycle's step; a scheduled one is acknowledged again as it runs.
    Ground = 0x04,
    /// Host -> board: the run is over; answer with a [`Kind::Report`].
    End = 0x05,
    /// Host -> board: one cycle at a clock reading the host gives ([`Replay`]): a flight
    /// log re-flown, real-time runs included (whose clock no state carries).
    Replay = 0x06,
    /// Host -> board: what a runner does to the core between steps ([`Supervise`]).
    Supervise = 0x07,
    /// Board -> host: booted ([`Hello`]).
    Hello = 0x81,
    /// Board -> host: configured and designed ([`Ready`]).
    Ready = 0x82,
    /// Board -> host: one cycle's command ([`CommandReply`]).
    Command = 0x83,
    /// Board -> host: a ground command's acknowledgement ([`CommandAck`]).
    Ack = 0x84,
    /// Board -> host: final counters ([`Report`]).
    Report = 0x85,
    /// Board -> host: the schedule's slots ([`Listing`]), after the [`Kind::Ack`] of a
    /// `schedule_list` (run now or from the schedule), answering what that ack answers.
    Schedule = 0x86,
}

impl Kind {
    /// The kind of a byte, if it names one.
    pub const fn from_u8(b: u8) -> Option<Self> {
        Some(match b {
            0x01 => Kind::Config,
            0x02 => Kind::State,
            0x03 => Kind::Tick,
            0x04 => Kind::Ground,
            0x05 => Kind::End,
            0x06 => Kind::Replay,
            0x07 => Kind::Supervise,
            0x81 => Kind::Hello,
            0x82 => Kind::Ready,
            0x83 => Kind::Command,
            0x84 => Kind::Ack,
            0x85 => Kind::Report,
            0x86 => Kind::Schedule,
            _ => return None,
        })
    }

    /// The body length of this kind, in bytes.
    pub const fn body_len(self) -> usize {
        match self {
            Kind::Config => BoardConfig::LEN,
            Kind::State => STATE_LEN,
            Kind::Tick | Kind::End => 0,
            Kind::Ground => GROUND_LEN,
            Kind::Replay => Replay::LEN,
            Kind::Supervise => Supervise::LEN,
            Kind::Hello => Hello::LEN,
            Kind::Ready => Ready::LEN,
            Kind::Command => CommandReply::LEN,
            Kind::Ack => ACK_LEN,
            Kind::Report => Report::LEN,
            Kind::Schedule => LISTING_LEN,
        }
    }
}

/// Why a received frame was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameError {
    /// The COBS encoding is broken (a code byte points past the end, or a zero inside).
    Cobs,
    /// Shorter than a header and a CRC.
    Short {
        /// Payload bytes received.
        len: usize,
    },
    /// The CRC does not match (a flipped bit, a truncated or merged frame).
    Crc,
    /// The kind byte names no kind.
    UnknownKind(u8),
    /// The body length is not the kind's.
    BodyLen {
        /// The kind.
        kind: Kind,
        /// Body bytes received.
        len: usize,
    },
    /// More bytes than the largest frame before a delimiter.
    Overlong,
}

impl fmt::Display for FrameError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FrameError::Cobs => write!(f, "broken COBS encoding"),
            FrameError::Short { len } => write!(f, "short frame ({len} bytes)"),
            FrameError::Crc => write!(f, "CRC mismatch"),
            FrameError::UnknownKind(k) => write!(f, "unknown frame kind {k:#04x}"),
            FrameError::BodyLen { kind, len } => write!(
                f,
                "{kind:?} frame with a {len}-byte body (expected {})",
                kind.body_len()
            ),
            FrameError::Overlong => write!(f, "frame longer than {MAX_FRAME} bytes"),
        }
    }
}

impl core::error::Error for FrameError {}

/// CRC-32 (IEEE, reflected), bytewise with a table built at compile time.
pub fn crc32(data: &[u8]) -> u32 {
    const TABLE: [u32; 256] = {
        let mut t = [0u32; 256];
        let mut i = 0;
        while i < 256 {
            let mut c = i as u32;
            let mut k = 0;
            while k < 8 {
                c = if c & 1 != 0 {
                    0xEDB8_8320 ^ (c >> 1)
                } else {
                    c >> 1
                };
                k += 1;
            }
            t[i] = c;
            i += 1;
        }
        t
    };
    let mut c = !0u32;
    for &b in data {
        c = TABLE[((c ^ u32::from(b)) & 0xFF) as usize] ^ (c >> 8);
    }
    !c
}

/// COBS-encodes `src` into `dst` and appends the 0x00 delimiter; returns the length.
/// `dst` must hold `src.len() + src.len() / 254 + 2` bytes (None otherwise).
pub fn cobs_encode(src: &[u8], dst: &mut [u8]) -> Option<usize> {
    if dst.len() < src.len() + src.len() / 254 + 2 {
        return None;
    }
    let (mut code_at, mut out, mut code) = (0usize, 1usize, 1u8);
    for &b in src {
        if b != 0 {
            dst[out] = b;
            out += 1;
            code += 1;
        }
        if b == 0 || code == 0xFF {
            dst[code_at] = code;
            code_at = out;
            out += 1;
            code = 1;
        }
    }
    dst[code_at] = code;
    dst[out] = 0;
    Some(out + 1)
}

/// Decodes one COBS block (without its delimiter) in place; returns the decoded length.
pub fn cobs_decode_in_place(buf: &mut [u8]) -> Result<usize, FrameError> {
    let (mut read, mut write) = (0usize, 0usize);
    while read < buf.len() {
        let code = buf[read];
        if code == 0 || read + code as usize > buf.len() {
            return Err(FrameError::Cobs);
        }
        read += 1;
        for _ in 1..code {
            let b = buf[read];
            if b == 0 {
                return Err(FrameError::Cobs);
            }
            buf[write] = b;
            write += 1;
            read += 1;
        }
        if code != 0xFF && read < buf.len() {
            buf[write] = 0;
            write += 1;
        }
    }
    Ok(write)
}

/// A decoded frame: kind, sequence numbers and the body bytes (borrowed).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Frame<'a> {
    /// What it carries.
    pub kind: Kind,
    /// The sender's link sequence.
    pub seq: u16,
    /// The link sequence of the frame this answers.
    pub answers: u16,
    /// The body, `kind.body_len()` bytes.
    pub body: &'a [u8],
}

/// Builds a frame: header, `body`, CRC, COBS, delimiter, into `out`; returns its length.
/// `body.len()` must be `kind.body_len()` (None otherwise, or if `out` is too small).
pub fn encode(kind: Kind, seq: u16, answers: u16, body: &[u8], out: &mut [u8]) -> Option<usize> {
    if body.len() != kind.body_len() {
        return None;
    }
    let mut p = [0u8; MAX_PAYLOAD];
    p[0] = kind as u8;
    p[1..3].copy_from_slice(&seq.to_le_bytes());
    p[3..5].copy_from_slice(&answers.to_le_bytes());
    p[HEADER_LEN..HEADER_LEN + body.len()].copy_from_slice(body);
    let n = HEADER_LEN + body.len();
    let crc = crc32(&p[..n]);
    p[n..n + CRC_LEN].copy_from_slice(&crc.to_le_bytes());
    cobs_encode(&p[..n + CRC_LEN], out)
}

/// Decodes one received block (the bytes between two delimiters, COBS-encoded) in place.
pub fn decode(block: &mut [u8]) -> Result<Frame<'_>, FrameError> {
    let n = cobs_decode_in_place(block)?;
    if n < HEADER_LEN + CRC_LEN {
        return Err(FrameError::Short { len: n });
    }
    let body_end = n - CRC_LEN;
    let crc = u32::from_le_bytes([
        block[body_end],
        block[body_end + 1],
        block[body_end + 2],
        block[body_end + 3],
    ]);
    if crc32(&block[..body_end]) != crc {
        return Err(FrameError::Crc);
    }
    let kind = Kind::from_u8(block[0]).ok_or(FrameError::UnknownKind(block[0]))?;
    let len = body_end - HEADER_LEN;
    if len != kind.body_len() {
        return Err(FrameError::BodyLen { kind, len });
    }
    Ok(Frame {
        kind,
        seq: u16::from_le_bytes([block[1], block[2]]),
        answers: u16::from_le_bytes([block[3], block[4]]),
        body: &block[HEADER_LEN..body_end],
    })
}

/// Splits a byte stream into blocks at the 0x00 delimiters.
///
/// Feed bytes one at a time; a complete block comes back as `Some(len)` and is then
/// in `block()` until the next `push`. A block longer than [`MAX_FRAME`] is dropped
/// whole and reported once as [`FrameError::Overlong`].
#[derive(Debug, Clone)]
pub struct Deframer {
    buf: [u8; MAX_FRAME],
    len: usize,
    overlong: bool,
}

impl Default for Deframer {
    fn default() -> Self {
        Self::new()
    }
}

impl Deframer {
    /// An empty deframer.
    pub const fn new() -> Self {
        Self {
            buf: [0; MAX_FRAME],
            len: 0,
            overlong: false,
        }
    }

    /// One received byte: `Ok(Some(n))` when it ended a non-empty block of `n` bytes.
    pub fn push(&mut self, b: u8) -> Result<Option<usize>, FrameError> {
        if b == 0 {
            let n = self.len;
            self.len = 0;
            if core::mem::take(&mut self.overlong) {
                return Err(FrameError::Overlong);
            }
            return Ok((n > 0).then_some(n));
        }
        if self.len < self.buf.len() {
            self.buf[self.len] = b;
            self.len += 1;
        } else {
            self.overlong = true;
        }
        Ok(None)
    }

    /// The block ended by the last `push` that returned `Some(n)`: its first `n` bytes.
    pub fn block_mut(&mut self, n: usize) -> &mut [u8] {
        &mut self.buf[..n.min(MAX_FRAME)]
    }
}

/// A little-endian writer over a fixed buffer (bodies are fixed-size, so it never overflows
/// for the types below; a short buffer truncates silently and the length check refuses it).
struct W<'a> {
    b: &'a mut [u8],
    at: usize,
}

impl W<'_> {
    fn put(&mut self, bytes: &[u8]) {
        let end = (self.at + bytes.len()).min(self.b.len());
        let n = end - self.at;
        self.b[self.at..end].copy_from_slice(&bytes[..n]);
        self.at = end;
    }
    fn u64(&mut self, v: u64) {
        self.put(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.u64(v.to_bits());
    }
    fn u32(&mut self, v: u32) {
        self.put(&v.to_le_bytes());
    }
    fn u16(&mut self, v: u16) {
        self.put(&v.to_le_bytes());
    }
    fn u8(&mut self, v: u8) {
        self.put(&[v]);
    }
}

/// A little-endian reader; reading past the end yields zeros (lengths are checked first).
struct R<'a> {
    b: &'a [u8],
    at: usize,
}

impl R<'_> {
    fn take<const N: usize>(&mut self) -> [u8; N] {
        let mut o = [0u8; N];
        for x in o.iter_mut() {
            *x = self.b.get(self.at).copied().unwrap_or(0);
            self.at += 1;
        }
        o
    }
    fn u64(&mut self) -> u64 {
        u64::from_le_bytes(self.take())
    }
    fn f64(&mut self) -> f64 {
        f64::from_bits(self.u64())
    }
    fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.take())
    }
    fn u16(&mut self) -> u16 {
        u16::from_le_bytes(self.take())
    }
    fn u8(&mut self) -> u8 {
        self.take::<1>()[0]
    }
}

/// Body length of a [`Kind::State`] frame.
pub const STATE_LEN: usize = 104;
/// Body length of a [`Kind::Ground`] frame: the command and the fsw time it is taken at.
pub const GROUND_LEN: usize = 122;
/// Body length of a [`Kind::Ack`] frame: the acknowledgement, then its [`ScheduleNote`].
pub const ACK_LEN: usize = 24 + interfaces::messages::ACK_REASON_LEN + ScheduleNote::LEN;

/// What the board's schedule did with the command an [`Kind::Ack`] answers, so that the
/// host can send the schedule's events and log them (the board's ids exist only there).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ScheduleNote {
    /// 0 nothing, 1 queued, 2 a queued command ran (this ack is its execution's),
    /// 3 the command deleted an entry (the one named here).
    pub what: u8,
    /// The entry's schedule id.
    pub schedule_id: u16,
    /// The entry's time, fsw time in s.
    pub exec_time_s: f64,
}

impl ScheduleNote {
    /// Bytes on the link.
    pub const LEN: usize = 11;
    /// Nothing happened to the schedule.
    pub const NOTHING: u8 = 0;
    /// Queued.
    pub const INSERTED: u8 = 1;
    /// A queued command ran.
    pub const EXECUTED: u8 = 2;
    /// An entry was deleted.
    pub const DELETED: u8 = 3;
}

/// Body length of a [`Kind::Schedule`] frame: the count, then every slot (id u16,
/// exec_time_s f64, cmd_kind u8).
pub const LISTING_LEN: usize = 1 + SCHEDULE_LEN * (2 + 8 + 1);

/// The schedule's listing as a body.
pub fn put_listing(l: &Listing, out: &mut [u8; LISTING_LEN]) {
    let mut w = W { b: out, at: 0 };
    w.u8(l.count);
    for s in &l.slots {
        w.u16(s.id);
        w.f64(s.exec_time_s);
        w.u8(s.cmd_kind);
    }
}

/// The schedule's listing from a body (its length was checked by [`decode`]).
pub fn get_listing(b: &[u8]) -> Listing {
    let mut r = R { b, at: 0 };
    let mut l = Listing {
        count: r.u8(),
        ..Listing::default()
    };
    for s in l.slots.iter_mut() {
        *s = Slot {
            id: r.u16(),
            exec_time_s: r.f64(),
            cmd_kind: r.u8(),
        };
    }
    l
}

/// A plant state as a body.
pub fn put_state(s: &PlantState, out: &mut [u8; STATE_LEN]) {
    let mut w = W { b: out, at: 0 };
    w.u64(s.seq);
    w.u64(s.t_ns);
    for v in s.state_array() {
        w.f64(v);
    }
    w.f64(s.mu_measured_am2);
    w.f64(s.coil_current_a);
    w.u64(s.param_hash);
    w.u64(s.epoch);
    w.u32(s.flags);
    w.u32(s._reserved);
}

/// A plant state from a body (its length was checked by [`decode`]).
pub fn get_state(b: &[u8]) -> PlantState {
    let mut r = R { b, at: 0 };
    let mut s = PlantState {
        seq: r.u64(),
        t_ns: r.u64(),
        ..PlantState::default()
    };
    let mut x = [0.0; 6];
    for v in x.iter_mut() {
        *v = r.f64();
    }
    s.set_state_array(x);
    s.mu_measured_am2 = r.f64();
    s.coil_current_a = r.f64();
    s.param_hash = r.u64();
    s.epoch = r.u64();
    s.flags = r.u32();
    s._reserved = r.u32();
    s
}

/// A ground command as a body, taken at fsw time `t_ns` (the run time of the cycle it
/// goes before: the board's schedule judges "already past" against it, as the Linux fsw
/// judges against its cycle's).
pub fn put_ground(c: &GroundCommand, t_ns: u64, out: &mut [u8; GROUND_LEN]) {
    let mut w = W { b: out, at: 0 };
    w.u64(c.id);
    w.u32(c.kind);
    w.u32(c.mode);
    w.f64(c.target_rho_m);
    w.f64(c.rate_m_s);
    for k in c.k {
        w.f64(k);
    }
    w.f64(c.rho_ref_m);
    w.f64(c.mu_bar_am2);
    w.u64(c.param_hash);
    w.f64(c.exec_time_s);
    w.u16(c.schedule_id);
    w.u64(t_ns);
}

/// A ground command and the fsw time it is taken at, in ns, from a body.
pub fn get_ground(b: &[u8]) -> (GroundCommand, u64) {
    let mut r = R { b, at: 0 };
    let mut c = GroundCommand {
        id: r.u64(),
        kind: r.u32(),
        mode: r.u32(),
        target_rho_m: r.f64(),
        rate_m_s: r.f64(),
        ..GroundCommand::default()
    };
    for k in c.k.iter_mut() {
        *k = r.f64();
    }
    c.rho_ref_m = r.f64();
    c.mu_bar_am2 = r.f64();
    c.param_hash = r.u64();
    c.exec_time_s = r.f64();
    c.schedule_id = r.u16();
    (c, r.u64())
}

/// An acknowledgement as a body, with nothing done to the schedule.
pub fn put_ack(a: &CommandAck, out: &mut [u8; ACK_LEN]) {
    put_ack_noted(a, &ScheduleNote::default(), out);
}

/// An acknowledgement and what the schedule did, as a body.
pub fn put_ack_noted(a: &CommandAck, n: &ScheduleNote, out: &mut [u8; ACK_LEN]) {
    let mut w = W { b: out, at: 0 };
    w.u64(a.id);
    w.u64(a.cycle);
    w.u32(a.accepted);
    w.u32(a.reason_len);
    w.put(&a.reason);
    w.u8(n.what);
    w.u16(n.schedule_id);
    w.f64(n.exec_time_s);
}

/// What the schedule did, from an acknowledgement's body.
pub fn get_ack_note(b: &[u8]) -> ScheduleNote {
    let mut r = R {
        b,
        at: 24 + interfaces::messages::ACK_REASON_LEN,
    };
    ScheduleNote {
        what: r.u8(),
        schedule_id: r.u16(),
        exec_time_s: r.f64(),
    }
}

/// An acknowledgement from a body.
pub fn get_ack(b: &[u8]) -> CommandAck {
    let mut r = R { b, at: 0 };
    let mut a = CommandAck {
        id: r.u64(),
        cycle: r.u64(),
        accepted: r.u32(),
        reason_len: r.u32(),
        ..CommandAck::default()
    };
    a.reason = r.take();
    a
}

/// The controller configuration the host sends at start (everything but the formation,
/// which the firmware is built for: its hash must match).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoardConfig {
    /// Hash of the formation the host flies (the board refuses another).
    pub param_hash: u64,
    /// 0: command mu_bar throughout (uncontrolled).
    pub enabled: bool,
    /// 0 near, 1 far.
    pub target_far: bool,
    /// 0 f64 law, 1 f32 law.
    pub law_f32: bool,
    /// LQR weights (q_diag, r), if not the paper's.
    pub weights: Option<([f64; 6], f64)>,
    /// Control period, ns.
    pub period_ns: u64,
    /// Dipole limits, A m^2.
    pub mu_min_am2: f64,
    /// Dipole limits, A m^2.
    pub mu_max_am2: f64,
    /// Bad cycles before SafeHold.
    pub safehold_after_bad_cycles: u32,
    /// Good cycles before Regulate again.
    pub regulate_after_good_cycles: u32,
    /// Oldest accepted state, ns.
    pub max_state_age_ns: u64,
    /// Latest accepted state, ns ahead.
    pub max_future_ns: u64,
    /// Largest accepted sequence step.
    pub max_seq_step: u64,
    /// The navigation filter (`[nav] filter = "kalman"`), if the board flies one.
    pub nav: Option<BoardNav>,
    /// SafeHold's lost-state grace (Eq. 10 on the prediction), ns.
    pub safehold_predict_ns: u64,
    /// The integral trim on rho (`None`: Eq. 10 alone).
    pub integral: Option<crate::control::IntegralConfig>,
    /// The MCU's clock, Hz (`[board] mcu_clock_hz`): a step's instructions at one a cycle
    /// are judged against the control period at this clock ([`crate::rate`]).
    pub mcu_clock_hz: u64,
}

/// The navigation filter's configuration as the host sends it: every field of
/// [`crate::nav_config::NavConfig`] but the formation, which the firmware is built for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoardNav {
    /// Control period the filter predicts over, in s (sent as the host computed it, so
    /// that both ends predict over the same bits).
    pub period_s: f64,
    /// Bearing noise, one sigma, in rad.
    pub angle_noise_rad: f64,
    /// Range noise, one sigma, in m.
    pub rho_noise_m: f64,
    /// Relative acceleration noise per axis, one sigma, in m/s^2.
    pub accel_noise_m_s2: f64,
    /// NIS gate.
    pub gate_nis: f64,
    /// Initial one-sigma of each speed, in m/s.
    pub initial_speed_sd_m_s: f64,
    /// Consecutive rejections before a restart (0: never).
    pub restart_after_rejections: u32,
}

impl BoardNav {
    /// From the host's filter configuration.
    pub fn from_config(c: &crate::nav_config::NavConfig) -> Self {
        Self {
            period_s: c.period_s,
            angle_noise_rad: c.angle_noise_rad,
            rho_noise_m: c.rho_noise_m,
            accel_noise_m_s2: c.accel_noise_m_s2,
            gate_nis: c.gate_nis,
            initial_speed_sd_m_s: c.initial_speed_sd_m_s,
            restart_after_rejections: c.restart_after_rejections,
        }
    }

    /// The filter's configuration on the board's formation `params`.
    pub fn config(&self, params: interfaces::FormationParams) -> crate::nav_config::NavConfig {
        let mut c = crate::nav_config::NavConfig::new(
            params,
            self.period_s,
            self.angle_noise_rad,
            self.rho_noise_m,
            self.accel_noise_m_s2,
        );
        c.gate_nis = self.gate_nis;
        c.initial_speed_sd_m_s = self.initial_speed_sd_m_s;
        c.restart_after_rejections = self.restart_after_rejections;
        c
    }
}

impl BoardConfig {
    /// Body length.
    pub const LEN: usize = 8 + 4 + 7 * 8 + 8 * 3 + 4 * 2 + 8 * 3 + 6 * 8 + 4 + 8 + 8 + 2 * 8;

    /// As a body.
    pub fn put(&self, out: &mut [u8; Self::LEN]) {
        let mut w = W { b: out, at: 0 };
        w.u64(self.param_hash);
        let flags = u32::from(self.enabled)
            | u32::from(self.target_far) << 1
            | u32::from(self.law_f32) << 2
            | u32::from(self.weights.is_some()) << 3
            | u32::from(self.nav.is_some()) << 4
            | u32::from(self.integral.is_some()) << 5;
        w.u32(flags);
        let (q, r) = self.weights.unwrap_or(([0.0; 6], 0.0));
        for v in q {
            w.f64(v);
        }
        w.f64(r);
        w.u64(self.period_ns);
        w.f64(self.mu_min_am2);
        w.f64(self.mu_max_am2);
        w.u32(self.safehold_after_bad_cycles);
        w.u32(self.regulate_after_good_cycles);
        w.u64(self.max_state_age_ns);
        w.u64(self.max_future_ns);
        w.u64(self.max_seq_step);
        let n = self.nav.unwrap_or(BoardNav {
            period_s: 0.0,
            angle_noise_rad: 0.0,
            rho_noise_m: 0.0,
            accel_noise_m_s2: 0.0,
            gate_nis: 0.0,
            initial_speed_sd_m_s: 0.0,
            restart_after_rejections: 0,
        });
        for v in [
            n.period_s,
            n.angle_noise_rad,
            n.rho_noise_m,
            n.accel_noise_m_s2,
            n.gate_nis,
            n.initial_speed_sd_m_s,
        ] {
            w.f64(v);
        }
        w.u32(n.restart_after_rejections);
        w.u64(self.safehold_predict_ns);
        w.u64(self.mcu_clock_hz);
        let i = self.integral.unwrap_or(crate::control::IntegralConfig {
            time_s: 0.0,
            limit_am2: 0.0,
        });
        w.f64(i.time_s);
        w.f64(i.limit_am2);
    }

    /// From a body.
    pub fn get(b: &[u8]) -> Self {
        let mut r = R { b, at: 0 };
        let param_hash = r.u64();
        let flags = r.u32();
        let mut q = [0.0; 6];
        for v in q.iter_mut() {
            *v = r.f64();
        }
        let rr = r.f64();
        let mut c = Self {
            param_hash,
            enabled: flags & 1 != 0,
            target_far: flags & 2 != 0,
            law_f32: flags & 4 != 0,
            weights: (flags & 8 != 0).then_some((q, rr)),
            period_ns: r.u64(),
            mu_min_am2: r.f64(),
            mu_max_am2: r.f64(),
            safehold_after_bad_cycles: r.u32(),
            regulate_after_good_cycles: r.u32(),
            max_state_age_ns: r.u64(),
            max_future_ns: r.u64(),
            max_seq_step: r.u64(),
            nav: None,
            safehold_predict_ns: 0,
            integral: None,
            mcu_clock_hz: 0,
        };
        let nav = BoardNav {
            period_s: r.f64(),
            angle_noise_rad: r.f64(),
            rho_noise_m: r.f64(),
            accel_noise_m_s2: r.f64(),
            gate_nis: r.f64(),
            initial_speed_sd_m_s: r.f64(),
            restart_after_rejections: r.u32(),
        };
        c.nav = (flags & 16 != 0).then_some(nav);
        c.safehold_predict_ns = r.u64();
        c.mcu_clock_hz = r.u64();
        let i = crate::control::IntegralConfig {
            time_s: r.f64(),
            limit_am2: r.f64(),
        };
        c.integral = (flags & 32 != 0).then_some(i);
        c
    }
}

/// A [`Kind::Replay`] body: one cycle of a flight log, at its clock reading.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Replay {
    /// The cycle's clock reading, in ns.
    pub now_ns: u64,
    /// The state the cycle read (`None`: a stale cycle).
    pub state: Option<PlantState>,
    /// A stale cycle's command answers no state (`NO_STATE_SEQ`), as lockstep runners send it.
    pub stale_answers_nothing: bool,
}

impl Replay {
    /// Body length.
    pub const LEN: usize = 9 + STATE_LEN;

    /// Writes the body.
    pub fn put(&self, out: &mut [u8; Self::LEN]) {
        out[..8].copy_from_slice(&self.now_ns.to_le_bytes());
        out[8] = u8::from(self.state.is_some()) | (u8::from(self.stale_answers_nothing) << 1);
        let mut st = [0u8; STATE_LEN];
        if let Some(s) = &self.state {
            put_state(s, &mut st);
        }
        out[9..].copy_from_slice(&st);
    }

    /// Reads a body (its length was checked by [`decode`]).
    pub fn get(b: &[u8]) -> Self {
        let mut t = [0u8; 8];
        t.copy_from_slice(&b[..8]);
        let flags = b[8];
        Self {
            now_ns: u64::from_le_bytes(t),
            state: (flags & 1 != 0).then(|| get_state(&b[9..])),
            stale_answers_nothing: flags & 2 != 0,
        }
    }
}

/// A [`Kind::Supervise`] body: what a runner did to the core between two steps.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Supervise {
    /// The plant restarted: forget the sequence history (`Controller::resync`).
    Resync,
    /// The plant is lost: SafeHold (`Controller::enter_safehold`).
    EnterSafehold,
}

impl Supervise {
    /// Body length.
    pub const LEN: usize = 1;

    /// The body's byte.
    pub fn to_u8(self) -> u8 {
        match self {
            Supervise::Resync => 1,
            Supervise::EnterSafehold => 2,
        }
    }

    /// The action of a body, if it names one.
    pub fn from_u8(b: u8) -> Option<Self> {
        match b {
            1 => Some(Supervise::Resync),
            2 => Some(Supervise::EnterSafehold),
            _ => None,
        }
    }
}

/// What the board says when it boots.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Hello {
    /// Hash of the formation the firmware was built for.
    pub param_hash: u64,
    /// The link protocol version ([`PROTOCOL_VERSION`]).
    pub protocol: u32,
}

/// The link protocol version: bump on any change of a body.
pub const PROTOCOL_VERSION: u32 = 6;

impl Hello {
    /// Body length.
    pub const LEN: usize = 12;
    /// As a body.
    pub fn put(&self, out: &mut [u8; Self::LEN]) {
        let mut w = W { b: out, at: 0 };
        w.u64(self.param_hash);
        w.u32(self.protocol);
    }
    /// From a body.
    pub fn get(b: &[u8]) -> Self {
        let mut r = R { b, at: 0 };
        Self {
            param_hash: r.u64(),
            protocol: r.u32(),
        }
    }
}

/// Length of the text in [`Ready`].
pub const READY_TEXT_LEN: usize = 120;

/// The board's answer to [`Kind::Config`]: designed (status 0) or why not.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ready {
    /// 0: configured; otherwise the configuration was refused (`text` says why).
    pub status: u32,
    /// Guest instructions of the whole gain design (`Controller::new`).
    pub design_instructions: u64,
    /// Guest instructions of one re-design about the target (timed at boot).
    pub redesign_instructions: u64,
    /// Bytes of stack the design used.
    pub design_stack_bytes: u32,
    /// The gain K designed on board.
    pub k: [f64; 6],
    /// rho_ref, m.
    pub rho_ref_m: f64,
    /// mu_bar(rho_ref), A m^2.
    pub mu_bar_am2: f64,
    /// Why it was refused (UTF-8, `text_len` bytes).
    pub text: [u8; READY_TEXT_LEN],
    /// Bytes of `text` used.
    pub text_len: u32,
}

impl Default for Ready {
    fn default() -> Self {
        Self {
            status: 0,
            design_instructions: 0,
            redesign_instructions: 0,
            design_stack_bytes: 0,
            k: [0.0; 6],
            rho_ref_m: 0.0,
            mu_bar_am2: 0.0,
            text: [0; READY_TEXT_LEN],
            text_len: 0,
        }
    }
}

impl Ready {
    /// Body length.
    pub const LEN: usize = 4 + 8 + 8 + 4 + 8 * 8 + READY_TEXT_LEN + 4;
    /// As a body.
    pub fn put(&self, out: &mut [u8; Self::LEN]) {
        let mut w = W { b: out, at: 0 };
        w.u32(self.status);
        w.u64(self.design_instructions);
        w.u64(self.redesign_instructions);
        w.u32(self.design_stack_bytes);
        for k in self.k {
            w.f64(k);
        }
        w.f64(self.rho_ref_m);
        w.f64(self.mu_bar_am2);
        w.put(&self.text);
        w.u32(self.text_len);
    }
    /// From a body.
    pub fn get(b: &[u8]) -> Self {
        let mut r = R { b, at: 0 };
        let mut o = Self {
            status: r.u32(),
            design_instructions: r.u64(),
            redesign_instructions: r.u64(),
            design_stack_bytes: r.u32(),
            ..Self::default()
        };
        for k in o.k.iter_mut() {
            *k = r.f64();
        }
        o.rho_ref_m = r.f64();
        o.mu_bar_am2 = r.f64();
        o.text = r.take();
        o.text_len = r.u32();
        o
    }
    /// The refusal text.
    pub fn text(&self) -> &str {
        let n = (self.text_len as usize).min(READY_TEXT_LEN);
        core::str::from_utf8(&self.text[..n]).unwrap_or("")
    }
    /// Sets the refusal text (truncated at a char boundary).
    pub fn set_text(&mut self, s: &str) {
        let mut n = s.len().min(READY_TEXT_LEN);
        while !s.is_char_boundary(n) {
            n -= 1;
        }
        self.text[..n].copy_from_slice(&s.as_bytes()[..n]);
        self.text_len = n as u32;
    }
}

/// One cycle's answer from the board.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CommandReply {
    /// The command, as the fsw would publish it.
    pub cmd: DipoleCommand,
    /// Guest instructions of this cycle's step (`run_cycle`; QEMU `-icount`:
    /// instructions, not cycles), resolution 40.
    pub instructions: u64,
    /// The step included a gain re-design (a manoeuvre's scheduled K).
    pub redesigned: bool,
    /// The step's time at the MCU's clock (`instructions` at one a cycle), in ns: what
    /// housekeeping's step figures carry.
    pub step_ns: u64,
    /// The board judged the step an overrun of its budget, the control period
    /// ([`crate::rate::judge`]), and counted it in its housekeeping.
    pub overran: bool,
    /// rho_ref flown this cycle, m (for reference.csv).
    pub rho_ref_m: f64,
    /// mu_bar(rho_ref) flown this cycle, A m^2.
    pub mu_ref_am2: f64,
    /// The navigation filter's record of this cycle (`valid` false without a filter or
    /// before its first measurement): a row of estimate.csv.
    pub nav: crate::nav_config::NavRecord,
}

impl CommandReply {
    /// Body length.
    pub const LEN: usize = 40 + 8 + 4 + 8 + 8 + 8 + (4 + 8 + 8 + 6 * 8 + 8 + 8 + 8 + 8);
    /// As a body.
    pub fn put(&self, out: &mut [u8; Self::LEN]) {
        let mut w = W { b: out, at: 0 };
        let c = &self.cmd;
        w.u64(c.seq);
        w.u64(c.t_ns);
        w.f64(c.mu_fp_am2);
        w.u64(c.param_hash);
        w.u32(c.mode);
        w.u32(c.flags);
        w.u64(self.instructions);
        w.u32(u32::from(self.redesigned) | u32::from(self.overran) << 1);
        w.u64(self.step_ns);
        w.f64(self.rho_ref_m);
        w.f64(self.mu_ref_am2);
        let n = &self.nav;
        w.u32(u32::from(n.valid) | u32::from(n.nis.is_some()) << 1);
        w.u64(n.t_ns);
        w.u64(n.seq);
        for v in n.x {
            w.f64(v);
        }
        w.f64(n.rho_sd_m);
        w.f64(n.u1_sd_m_s);
        w.f64(n.nis.unwrap_or(0.0));
        w.u64(n.rejected);
    }
    /// From a body.
    pub fn get(b: &[u8]) -> Self {
        let mut r = R { b, at: 0 };
        let cmd = DipoleCommand {
            seq: r.u64(),
            t_ns: r.u64(),
            mu_fp_am2: r.f64(),
            param_hash: r.u64(),
            mode: r.u32(),
            flags: r.u32(),
        };
        let instructions = r.u64();
        let flags = r.u32();
        Self {
            cmd,
            instructions,
            redesigned: flags & 1 != 0,
            overran: flags & 2 != 0,
            step_ns: r.u64(),
            rho_ref_m: r.f64(),
            mu_ref_am2: r.f64(),
            nav: {
                let flags = r.u32();
                let t_ns = r.u64();
                let seq = r.u64();
                let mut x = [0.0; 6];
                for v in x.iter_mut() {
                    *v = r.f64();
                }
                let rho_sd_m = r.f64();
                let u1_sd_m_s = r.f64();
                let nis = r.f64();
                crate::nav_config::NavRecord {
                    t_ns,
                    seq,
                    x,
                    rho_sd_m,
                    u1_sd_m_s,
                    nis: (flags & 2 != 0).then_some(nis),
                    rejected: r.u64(),
                    valid: flags & 1 != 0,
                }
            },
        }
    }
}

/// Link counters of one end.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LinkCounters {
    /// Frames decoded.
    pub frames_ok: u64,
    /// Frames refused for a CRC mismatch.
    pub crc_errors: u64,
    /// Frames refused otherwise (COBS, short, unknown kind, body length, overlong).
    pub malformed: u64,
    /// Frames missing by the sender's link sequence.
    pub lost: u64,
}

impl LinkCounters {
    /// Counts one refused frame.
    pub fn refuse(&mut self, e: &FrameError) {
        match e {
            FrameError::Crc => self.crc_errors += 1,
            _ => self.malformed += 1,
        }
    }
    /// Counts a decoded frame with sender sequence `seq`, given the last one seen.
    pub fn accept(&mut self, seq: u16, last: &mut Option<u16>) {
        self.frames_ok += 1;
        if let Some(l) = *last {
            self.lost += u64::from(seq.wrapping_sub(l).wrapping_sub(1));
        }
        *last = Some(seq);
    }
}

/// The board's counters at the end of a run.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Report {
    /// The controller's housekeeping.
    pub hk: Housekeeping,
    /// The board's receive side.
    pub link: LinkCounters,
    /// Stale cycles flown because the host's Tick said the deadline passed.
    pub stale_ticks: u64,
    /// Bytes of stack used at most since boot (design included).
    pub stack_bytes_max: u32,
    /// Bytes of stack used at most by the flight cycles alone.
    pub flight_stack_bytes: u32,
    /// Largest re-design in flight, guest instructions (0 if none).
    pub redesign_instructions_max: u64,
    /// The navigation filter's counters (all 0 without one).
    pub nav: NavCounters,
    /// The safe mode at the end of the run (housekeeping.json's `safehold_*`).
    pub safe: SafeReport,
}

/// The safe mode's figures at the end of a run, as the host runner writes them.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SafeReport {
    /// The phase's name, as `crate::safe::Phase::as_str` gives it (0 off, 1 near_hold,
    /// 2 predict, 3 capture, 4 done).
    pub phase: u8,
    /// The chosen rung's kappa and safe dipole (A m^2), once a capture started.
    pub rung: Option<(f64, f64)>,
    /// Its certificate.
    pub cert: f64,
    /// It was certified.
    pub certified: bool,
    /// The capture's start and end, in ns (end `u64::MAX`: held for good).
    pub capture_ns: Option<(u64, u64)>,
}

impl SafeReport {
    /// Bytes on the wire.
    pub const LEN: usize = 1 + 1 + 8 * 3 + 1 + 8 * 2;
    const PHASES: [&'static str; 5] = ["off", "near_hold", "predict", "capture", "done"];

    /// The figures of `s`.
    pub fn of(s: &crate::safe::SafeHold) -> Self {
        let name = s.phase.as_str();
        Self {
            phase: Self::PHASES.iter().position(|p| *p == name).unwrap_or(0) as u8,
            rung: s.rung.map(|r| (r.kappa, r.mu_s_am2)),
            cert: s.cert,
            certified: s.certified,
            capture_ns: s.capture_ns,
        }
    }

    /// The phase's name.
    pub fn phase_name(&self) -> &'static str {
        Self::PHASES
            .get(usize::from(self.phase))
            .copied()
            .unwrap_or("off")
    }

    fn put(&self, w: &mut W) {
        w.u8(self.phase);
        w.u8(u8::from(self.rung.is_some())
            | u8::from(self.capture_ns.is_some()) << 1
            | u8::from(self.certified) << 2);
        let (kappa, mu_s) = self.rung.unwrap_or((0.0, 0.0));
        w.f64(kappa);
        w.f64(mu_s);
        w.f64(self.cert);
        w.u8(0);
        let (a, b) = self.capture_ns.unwrap_or((0, 0));
        w.u64(a);
        w.u64(b);
    }

    fn get(r: &mut R) -> Self {
        let phase = r.u8();
        let flags = r.u8();
        let (kappa, mu_s, cert) = (r.f64(), r.f64(), r.f64());
        let _ = r.u8();
        let (a, b) = (r.u64(), r.u64());
        Self {
            phase,
            rung: (flags & 1 != 0).then_some((kappa, mu_s)),
            cert,
            certified: flags & 4 != 0,
            capture_ns: (flags & 2 != 0).then_some((a, b)),
        }
    }
}

/// The navigation filter's counters at the end of a run (housekeeping.json's `nav_*`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct NavCounters {
    /// Measurements taken into the estimate.
    pub updates: u64,
    /// Measurements rejected (gate or non-finite).
    pub rejected: u64,
    /// Restarts of the filter.
    pub restarts: u64,
    /// Predictions that failed (each restarted the filter).
    pub prediction_errors: u64,
}

impl Report {
    /// Body length.
    pub const LEN: usize = 8 * 8 + 10 * 8 + 8 + 4 + 4 * 8 + 8 + 4 + 4 + 8 + 4 * 8 + SafeReport::LEN;
    /// As a body.
    pub fn put(&self, out: &mut [u8; Self::LEN]) {
        let mut w = W { b: out, at: 0 };
        let h = &self.hk;
        for v in [
            h.cycles,
            h.commands_sent,
            h.mode_changes,
            h.overruns,
            h.worst_step_ns,
            h.t_ns,
            h.param_hash,
            h.consecutive_bad,
        ] {
            w.u64(v);
        }
        for r in interfaces::RejectReason::ALL {
            w.u64(h.rejects.get(r));
        }
        w.f64(h.rho_target_m);
        w.u32(h.mode);
        let l = &self.link;
        for v in [l.frames_ok, l.crc_errors, l.malformed, l.lost] {
            w.u64(v);
        }
        w.u64(self.stale_ticks);
        w.u32(self.stack_bytes_max);
        w.u32(self.flight_stack_bytes);
        w.u64(self.redesign_instructions_max);
        let n = &self.nav;
        for v in [n.updates, n.rejected, n.restarts, n.prediction_errors] {
            w.u64(v);
        }
        self.safe.put(&mut w);
    }
    /// From a body; `hk` carries the counters above (other fields default).
    pub fn get(b: &[u8]) -> Self {
        let mut r = R { b, at: 0 };
        let mut hk = Housekeeping {
            cycles: r.u64(),
            commands_sent: r.u64(),
            mode_changes: r.u64(),
            overruns: r.u64(),
            worst_step_ns: r.u64(),
            t_ns: r.u64(),
            param_hash: r.u64(),
            consecutive_bad: r.u64(),
            ..Housekeeping::default()
        };
        // In the order of RejectReason::ALL, as written by `put`.
        hk.rejects = interfaces::RejectCounts {
            stale: r.u64(),
            duplicate: r.u64(),
            out_of_order: r.u64(),
            non_finite: r.u64(),
            contact: r.u64(),
            beyond_s_max: r.u64(),
            future_time: r.u64(),
            past_time: r.u64(),
            param_mismatch: r.u64(),
            seq_jump: r.u64(),
        };
        hk.rho_target_m = r.f64();
        hk.mode = r.u32();
        let link = LinkCounters {
            frames_ok: r.u64(),
            crc_errors: r.u64(),
            malformed: r.u64(),
            lost: r.u64(),
        };
        Self {
            hk,
            link,
            stale_ticks: r.u64(),
            stack_bytes_max: r.u32(),
            flight_stack_bytes: r.u32(),
            redesign_instructions_max: r.u64(),
            nav: NavCounters {
                updates: r.u64(),
                rejected: r.u64(),
                restarts: r.u64(),
                prediction_errors: r.u64(),
            },
            safe: SafeReport::get(&mut r),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use interfaces::FormationParams;
    use std::prelude::rust_2021::*;

    fn frame(kind: Kind, body: &[u8]) -> ([u8; MAX_FRAME], usize) {
        let mut out = [0u8; MAX_FRAME];
        let n = encode(kind, 7, 3, body, &mut out).unwrap();
        (out, n)
    }

    #[test]
    fn crc32_matches_the_standard_check_value() {
        // The catalogue check value of CRC-32/ISO-HDLC for "123456789".
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
    }

    #[test]
    fn cobs_round_trips_zeros_and_long_runs() {
        for src in [
            &[][..],
            &[0][..],
            &[0, 0, 1, 0][..],
            &[1u8; 600][..],
            &[0u8; 300][..],
        ] {
            let mut enc = [0u8; 1024];
            let n = cobs_encode(src, &mut enc).unwrap();
            assert_eq!(enc[n - 1], 0);
            assert!(!enc[..n - 1].contains(&0), "{src:?}");
            let m = cobs_decode_in_place(&mut enc[..n - 1]).unwrap();
            assert_eq!(&enc[..m], src);
        }
    }

    #[test]
    fn a_state_round_trips_bit_for_bit() {
        let mut s = PlantState {
            seq: 42,
            t_ns: 4_200_000_000,
            rho_m: 0.701_234_567_890_123,
            u2_m_s: -1.0e-300,
            param_hash: 0xDEAD_BEEF_0123_4567,
            epoch: 9,
            flags: 0b1010,
            ..PlantState::default()
        };
        s.theta1_rad = f64::from_bits(0x8000_0000_0000_0001);
        let mut b = [0u8; STATE_LEN];
        put_state(&s, &mut b);
        let (mut f, n) = frame(Kind::State, &b);
        let d = decode(&mut f[..n - 1]).unwrap();
        assert_eq!((d.kind, d.seq, d.answers), (Kind::State, 7, 3));
        let g = get_state(d.body);
        assert_eq!(g.theta1_rad.to_bits(), s.theta1_rad.to_bits());
        assert_eq!(g, s);
    }

    #[test]
    fn a_replay_cycle_and_a_supervise_action_round_trip() {
        let s = PlantState {
            seq: 5,
            rho_m: 0.7,
            epoch: 3,
            ..PlantState::default()
        };
        for r in [
            Replay {
                now_ns: 123_456_789_012,
                state: Some(s),
                stale_answers_nothing: false,
            },
            Replay {
                now_ns: u64::MAX - 1,
                state: None,
                stale_answers_nothing: true,
            },
        ] {
            let mut b = [0u8; Replay::LEN];
            r.put(&mut b);
            let (mut f, n) = frame(Kind::Replay, &b);
            let d = decode(&mut f[..n - 1]).unwrap();
            assert_eq!(d.kind, Kind::Replay);
            assert_eq!(Replay::get(d.body), r);
        }
        for a in [Supervise::Resync, Supervise::EnterSafehold] {
            assert_eq!(Supervise::from_u8(a.to_u8()), Some(a));
        }
        assert_eq!(Supervise::from_u8(0), None);
        assert_eq!(Kind::from_u8(0x06), Some(Kind::Replay));
        assert_eq!(Kind::Supervise.body_len(), 1);
    }

    #[test]
    fn every_single_bit_flip_and_every_truncation_is_refused() {
        let mut b = [0u8; STATE_LEN];
        put_state(
            &PlantState {
                seq: 1,
                rho_m: 0.7,
                ..PlantState::default()
            },
            &mut b,
        );
        let (f, n) = frame(Kind::State, &b);
        for bit in 0..(n - 1) * 8 {
            let mut g = f;
            g[bit / 8] ^= 1 << (bit % 8);
            // A flip that makes a zero ends the block early: the receiver sees a shorter one.
            let end = g[..n - 1].iter().position(|&x| x == 0).unwrap_or(n - 1);
            assert!(decode(&mut g[..end]).is_err(), "bit {bit} accepted");
        }
        for cut in 0..n - 1 {
            let mut g = f;
            assert!(
                decode(&mut g[..cut]).is_err(),
                "truncated at {cut} accepted"
            );
        }
    }

    #[test]
    fn wrong_body_lengths_and_kinds_are_refused() {
        let mut out = [0u8; MAX_FRAME];
        assert!(encode(Kind::State, 0, 0, &[0; 3], &mut out).is_none());
        // A valid CRC over a wrong length: build it by hand.
        let mut p = [0u8; 12];
        p[0] = Kind::State as u8;
        let crc = crc32(&p[..8]);
        p[8..].copy_from_slice(&crc.to_le_bytes());
        let n = cobs_encode(&p, &mut out).unwrap();
        assert_eq!(
            decode(&mut out[..n - 1]),
            Err(FrameError::BodyLen {
                kind: Kind::State,
                len: 3
            })
        );
        p[0] = 0x7F;
        let crc = crc32(&p[..8]);
        p[8..].copy_from_slice(&crc.to_le_bytes());
        let n = cobs_encode(&p, &mut out).unwrap();
        assert_eq!(
            decode(&mut out[..n - 1]),
            Err(FrameError::UnknownKind(0x7F))
        );
    }

    #[test]
    fn the_deframer_resynchronises_after_garbage_and_counts_losses() {
        let (f, n) = frame(Kind::Tick, &[]);
        let mut d = Deframer::new();
        let mut got = 0;
        let mut errs = 0;
        let noise = [0x55u8; MAX_FRAME + 10];
        for &b in noise.iter().chain([0u8].iter()).chain(f[..n].iter()) {
            match d.push(b) {
                Ok(Some(len)) => {
                    if decode(d.block_mut(len)).is_ok() {
                        got += 1;
                    }
                }
                Ok(None) => {}
                Err(_) => errs += 1,
            }
        }
        assert_eq!((got, errs), (1, 1));
        let mut c = LinkCounters::default();
        let mut last = None;
        for s in [65534u16, 65535, 1, 2] {
            c.accept(s, &mut last);
        }
        assert_eq!((c.frames_ok, c.lost), (4, 1));
    }

    #[test]
    fn config_reply_and_report_round_trip() {
        let cfg = BoardConfig {
            param_hash: 5,
            enabled: true,
            target_far: true,
            law_f32: false,
            weights: Some(([1.0, 0.0, 2.0, 3.0, 4.0, 0.0], 0.5)),
            period_ns: 100_000_000,
            mu_min_am2: 0.0,
            mu_max_am2: 10.0,
            safehold_after_bad_cycles: 5,
            regulate_after_good_cycles: 3,
            max_state_age_ns: 50_000_000,
            max_future_ns: 50_000_000,
            max_seq_step: 1,
            nav: None,
            safehold_predict_ns: 12_345_000_000,
            integral: None,
            mcu_clock_hz: 168_000_000,
        };
        let mut b = [0u8; BoardConfig::LEN];
        cfg.put(&mut b);
        assert_eq!(BoardConfig::get(&b), cfg);
        let with_integral = BoardConfig {
            integral: Some(crate::control::IntegralConfig {
                time_s: 100.0,
                limit_am2: 0.1106,
            }),
            ..cfg
        };
        with_integral.put(&mut b);
        assert_eq!(BoardConfig::get(&b), with_integral);
        let nav =
            crate::nav_config::NavConfig::new(FormationParams::default(), 0.1, 1e-5, 2e-6, 3e-7);
        let cfg = BoardConfig {
            nav: Some(BoardNav::from_config(&nav)),
            ..cfg
        };
        cfg.put(&mut b);
        let back = BoardConfig::get(&b);
        assert_eq!(back, cfg);
        assert_eq!(
            back.nav.unwrap().config(FormationParams::default()),
            nav,
            "the filter's configuration crosses the link whole"
        );
        let r = CommandReply {
            cmd: DipoleCommand {
                seq: u64::MAX,
                t_ns: 1,
                mu_fp_am2: 0.2212,
                param_hash: 2,
                mode: 1,
                flags: 4,
            },
            instructions: 2320,
            redesigned: true,
            step_ns: 13_810,
            overran: false,
            rho_ref_m: 0.7,
            mu_ref_am2: 0.3,
            nav: crate::nav_config::NavRecord::default(),
        };
        let mut b = [0u8; CommandReply::LEN];
        r.put(&mut b);
        assert_eq!(CommandReply::get(&b), r);
        let slow = CommandReply {
            redesigned: false,
            step_ns: 116_000_000,
            overran: true,
            ..r
        };
        slow.put(&mut b);
        assert_eq!(CommandReply::get(&b), slow);
        for nis in [None, Some(2.5)] {
            let r = CommandReply {
                nav: crate::nav_config::NavRecord {
                    t_ns: 7,
                    seq: 8,
                    x: [1e-9, -2e-9, 0.70001, 1e-7, 7.6e-4, -3e-8],
                    rho_sd_m: 1e-6,
                    u1_sd_m_s: 2e-7,
                    nis,
                    rejected: 3,
                    valid: true,
                },
                ..r
            };
            r.put(&mut b);
            assert_eq!(CommandReply::get(&b), r);
        }
        let mut rep = Report {
            stack_bytes_max: 1234,
            redesign_instructions_max: 99,
            ..Report::default()
        };
        rep.hk.cycles = 30_000;
        rep.nav.updates = 29_999;
        rep.nav.prediction_errors = 1;
        rep.hk.rejects.increment(interfaces::RejectReason::Stale);
        rep.hk.rho_target_m = 0.75;
        rep.link.crc_errors = 2;
        let mut b = [0u8; Report::LEN];
        rep.put(&mut b);
        let back = Report::get(&b);
        assert_eq!(back.hk.cycles, 30_000);
        assert_eq!(back.hk.rejects.get(interfaces::RejectReason::Stale), 1);
        assert_eq!(back.hk.rho_target_m, 0.75);
        assert_eq!((back.link, back.stack_bytes_max), (rep.link, 1234));
        assert_eq!(back.nav, rep.nav);
        assert_eq!(back.safe, SafeReport::default());
        rep.safe = SafeReport {
            phase: 3,
            rung: Some((0.5, 0.24)),
            cert: 1.25,
            certified: true,
            capture_ns: Some((500_000_000_000, u64::MAX)),
        };
        rep.put(&mut b);
        let back = Report::get(&b);
        assert_eq!((back.safe, back.safe.phase_name()), (rep.safe, "capture"));
        let mut a = [0u8; ACK_LEN];
        let ack = CommandAck::new(3, 9, true, "pong");
        put_ack(&ack, &mut a);
        assert_eq!(get_ack(&a), ack);
        assert_eq!(get_ack_note(&a), ScheduleNote::default());
        let note = ScheduleNote {
            what: ScheduleNote::EXECUTED,
            schedule_id: 0xABCD,
            exec_time_s: 30.5,
        };
        put_ack_noted(&ack, &note, &mut a);
        assert_eq!((get_ack(&a), get_ack_note(&a)), (ack, note));
        let mut g = [0u8; GROUND_LEN];
        let gc = GroundCommand {
            id: 4,
            kind: 1,
            target_rho_m: 0.71,
            exec_time_s: 30.5,
            schedule_id: 0xBEEF,
            ..GroundCommand::default()
        };
        put_ground(&gc, 7_000_000_000, &mut g);
        assert_eq!(get_ground(&g), (gc, 7_000_000_000));
    }

    #[test]
    fn a_full_schedule_listing_round_trips_in_the_largest_body() {
        let mut l = Listing {
            count: 32,
            ..Listing::default()
        };
        for (i, s) in l.slots.iter_mut().enumerate() {
            *s = Slot {
                id: 0xFF00 + i as u16,
                exec_time_s: 15.0 + i as f64 * 0.1,
                cmd_kind: (i % 7) as u8,
            };
        }
        l.slots[31].cmd_kind = 255;
        let mut b = [0u8; LISTING_LEN];
        put_listing(&l, &mut b);
        let (mut f, n) = frame(Kind::Schedule, &b);
        assert!(n <= MAX_FRAME);
        let d = decode(&mut f[..n - 1]).unwrap();
        assert_eq!((d.kind, d.body.len()), (Kind::Schedule, LISTING_LEN));
        assert_eq!(get_listing(d.body), l);
        assert_eq!(Kind::from_u8(0x86), Some(Kind::Schedule));
        // Every frame a deframer can hold: the listing is the largest body. (`decode`
        // worked in place above: a fresh copy of the frame.)
        let (f, n) = frame(Kind::Schedule, &b);
        let mut d = Deframer::new();
        let mut got = None;
        for &byte in &f[..n] {
            if let Ok(Some(len)) = d.push(byte) {
                got = Some(get_listing(decode(d.block_mut(len)).unwrap().body));
            }
        }
        assert_eq!(got, Some(l));
    }
}
