//! `fsw-board --scenario FILE --instance ID [--out DIR]`: the fsw of a lockstep run, flown
//! by the firmware on an emulated Cortex-M4F (QEMU mps2-an386) behind its UART.
//!
//! This binary owns the host side of processor-in-the-loop: it opens the link sil made
//! to the board (QEMU with the firmware `FLUXPIN_BOARD_ELF`: `sil run --fsw-target qemu`
//! builds the firmware and its one launcher starts QEMU as the pair's helper), either
//! the two semihosting FIFOs in `FLUXPIN_BOARD_LINK_DIR` (the default, a whole frame per
//! host syscall) or UART0's Unix socket `FLUXPIN_BOARD_SOCK` (`FLUXPIN_BOARD_LINK=uart`
//! for sil: byte by byte, as a real board's serial line), and bridges the board's frames
//! (`fsw_core::frame`: COBS, CRC-32) to the same iceoryx2 services the Linux fsw uses. It computes no command: every
//! dipole it publishes is one the board sent, intact by its CRC.
//!
//! Per lockstep state k: the timeline entries due and the ground commands received go to
//! the board first (executed before its step, as in the Linux runner), then the state;
//! the board's command is published to the plant. No valid answer within the reply
//! deadline (a corrupt, short or lost frame either way, or a stalled board): a Tick frame
//! makes the board fly a stale cycle (held command, SafeHold after
//! `safehold_after_bad_cycles`); its command answers no state, so the plant keeps waiting
//! and re-sends state k after `run.lockstep_timeout_s`, as it does for a slow fsw. A dead
//! QEMU ends the run (exit 1) with the telemetry so far intact.
//!
//! Outputs in DIR: housekeeping.json (the Linux fsw's keys, from the board's final
//! counters, plus `fsw_target`, `board` and `link`), timing.csv, reference.csv,
//! board.csv (per cycle: guest instructions of the cycle, re-design flag); sil puts
//! QEMU's own output in board.log. Instruction counts come from QEMU's `-icount shift=0` through the
//! CMSDK timer: guest **instructions**, not Cortex-M4 cycles.
//!
//! `FLUXPIN_BOARD_FAULTS` injects link faults for tests: a comma list of `flip@K`
//! (one bit of state K's frame), `truncate@K` (its first half only), `drop@K` (not
//! sent), `flip-reply@K` (one bit of the board's answer to state K), `stall@K:MS`
//! (QEMU stopped for MS ms after state K was sent), `kill@K` (QEMU killed after state
//! K was sent); `drop@K` may repeat to drop the re-sent frames too.
//!
//! Exit codes: 0 done, 2 bad configuration (scenario, firmware for another formation,
//! no link named), 3 another fsw holds the instance, 1 other errors (board lost).
#![deny(missing_docs)]

use fsw_core::ccsds::table::{SOURCE_SIL_CMD, SOURCE_TIMELINE};
use fsw_core::ccsds::tm::CycleOutput;
use fsw_core::frame::{
    self, transport, BoardConfig, BoardNav, CommandReply, Deframer, Hello, Kind, LinkCounters,
    Ready, Report,
};
use fsw_linux::ccsds::link::{GroundLink, LinkConfig};
use fsw_linux::config::controller_config;
use fsw_linux::runner::{mean_nis, reject_map, TimingRow};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use interfaces::child_args::{ChildArgs, Parsed};
use interfaces::files::estimate;
use interfaces::files::housekeeping::HousekeepingFile;
use interfaces::files::timing;
use interfaces::scenario::{RunMode, Scenario};
use interfaces::FswMode;
use interfaces::{Channel, CommandAck, GroundCommand, Housekeeping, PlantState};
use runtime::ipc::{self, open_pubsub, FswLink, IpcError, IpcService, WaitMode};
use std::io::{Read, Write};
use std::os::unix::net::UnixStream;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{channel, Receiver, RecvTimeoutError};
use std::sync::Arc;
use std::time::{Duration, Instant};

const USAGE: &str =
    "usage: fsw-board --scenario FILE --instance ID [--out DIR]   (env FLUXPIN_BOARD_ELF=firmware, FLUXPIN_BOARD_LINK_DIR=the semihosting FIFOs' directory or FLUXPIN_BOARD_SOCK=the UART socket QEMU listens on; sil run --fsw-target qemu sets them)";
/// The machine QEMU emulates, as summary.json names it.
const FSW_TARGET: &str = "qemu-mps2-an386";
/// `seq` of a command that answers no state (the Linux runner's NO_STATE_SEQ).
const NO_STATE_SEQ: u64 = u64::MAX;
/// How long the board may take to boot and say hello.
const HELLO_TIMEOUT: Duration = Duration::from_secs(30);
/// How long the on-board design may take (QEMU on a loaded 2-core host).
const READY_TIMEOUT: Duration = Duration::from_secs(600);

use fsw_linux::process::Failure;

type Res<T> = Result<T, Failure>;

/// The command line, by the rule every child shares ([`ChildArgs::parse`]); `None`
/// after `--help`. The board designs its own gains: `--gains` is refused.
fn parse_args() -> Result<Option<ChildArgs>, String> {
    match ChildArgs::parse(std::env::args_os().skip(1)) {
        Ok(Parsed::Help) => Ok(None),
        Ok(Parsed::Run(a)) if a.gains.is_some() => Err(format!(
            "--gains is read by the Linux fsw only; the board designs its gains; {USAGE}"
        )),
        Ok(Parsed::Run(a)) => Ok(Some(a)),
        Err(e) => Err(format!("{e}; {USAGE}")),
    }
}

/// One injected fault.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Fault {
    Flip,
    Truncate,
    Drop,
    FlipReply,
    Stall(u64),
    Kill,
}

fn parse_faults(text: &str) -> Result<Vec<(u64, Fault)>, String> {
    let mut v = Vec::new();
    for item in text.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let bad = || {
            format!("FLUXPIN_BOARD_FAULTS: {item:?}: expected flip@K, truncate@K, drop@K, flip-reply@K, stall@K:MS or kill@K")
        };
        let (name, at) = item.split_once('@').ok_or_else(bad)?;
        let (k, ms) = match at.split_once(':') {
            Some((k, ms)) => (k, Some(ms.parse::<u64>().map_err(|_| bad())?)),
            None => (at, None),
        };
        let k = k.parse::<u64>().map_err(|_| bad())?;
        let f = match (name, ms) {
            ("flip", None) => Fault::Flip,
            ("truncate", None) => Fault::Truncate,
            ("drop", None) => Fault::Drop,
            ("flip-reply", None) => Fault::FlipReply,
            ("stall", Some(ms)) => Fault::Stall(ms),
            ("kill", None) => Fault::Kill,
            _ => return Err(bad()),
        };
        v.push((k, f));
    }
    Ok(v)
}

/// What the reader thread hands the main loop.
enum FromBoard {
    Hello(Hello),
    Ready(Box<Ready>),
    Command {
        answers: u16,
        reply: CommandReply,
    },
    Ack(CommandAck),
    Report(Box<Report>),
    Refused(frame::FrameError),
    /// The socket closed or failed: the board is gone.
    Lost(String),
}

/// Reads the link, splits frames, decodes them; one message per frame.
fn reader(
    mut s: impl Read,
    tx: std::sync::mpsc::Sender<FromBoard>,
    corrupt_next_command: Arc<AtomicBool>,
) {
    let mut d = Deframer::new();
    let mut buf = [0u8; 4096];
    let mut last_seq = None;
    let mut counters = LinkCounters::default();
    loop {
        let n = match s.read(&mut buf) {
            Ok(0) => {
                let _ = tx.send(FromBoard::Lost(
                    "the board closed its UART link (QEMU ended)".into(),
                ));
                return;
            }
            Ok(n) => n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => {
                let _ = tx.send(FromBoard::Lost(format!("UART link read failed: {e}")));
                return;
            }
        };
        for &b in &buf[..n] {
            let len = match d.push(b) {
                Ok(Some(len)) => len,
                Ok(None) => continue,
                Err(e) => {
                    let _ = tx.send(FromBoard::Refused(e));
                    continue;
                }
            };
            let block = d.block_mut(len);
            // Fault injection: one bit of the next Command frame (its kind is the first
            // decoded byte, so peek after decoding a copy).
            if corrupt_next_command.load(Ordering::Acquire) {
                let mut copy = [0u8; frame::MAX_FRAME];
                copy[..len].copy_from_slice(block);
                if matches!(frame::decode(&mut copy[..len]), Ok(f) if f.kind == Kind::Command) {
                    corrupt_next_command.store(false, Ordering::Release);
                    block[len / 2] ^= 0x10;
                }
            }
            let msg = match frame::decode(block) {
                Err(e) => FromBoard::Refused(e),
                Ok(f) => {
                    counters.accept(f.seq, &mut last_seq);
                    match f.kind {
                        Kind::Hello => FromBoard::Hello(Hello::get(f.body)),
                        Kind::Ready => FromBoard::Ready(Box::new(Ready::get(f.body))),
                        Kind::Command => FromBoard::Command {
                            answers: f.answers,
                            reply: CommandReply::get(f.body),
                        },
                        Kind::Ack => FromBoard::Ack(frame::get_ack(f.body)),
                        Kind::Report => FromBoard::Report(Box::new(Report::get(f.body))),
                        other => FromBoard::Refused(frame::FrameError::UnknownKind(other as u8)),
                    }
                }
            };
            if tx.send(msg).is_err() {
                return;
            }
        }
    }
}

/// The board: QEMU, found at the other end of the UART socket (the launcher started it
/// as the pair's helper; its pid is what the fault injection signals).
struct Qemu {
    pid: libc::pid_t,
}

impl Qemu {
    fn signal(&self, sig: i32) {
        // SAFETY: kill(2) has no memory-safety preconditions; the pid is the socket
        // peer's, a process of ours in the same run.
        unsafe {
            libc::kill(self.pid, sig);
        }
    }
}

/// The pid at the other end of a Unix stream (SO_PEERCRED, set when it connected or listened).
fn peer_pid(s: &UnixStream) -> Res<libc::pid_t> {
    use std::os::fd::AsRawFd;
    let mut cred = libc::ucred {
        pid: 0,
        uid: 0,
        gid: 0,
    };
    let mut len = std::mem::size_of::<libc::ucred>() as libc::socklen_t;
    // SAFETY: getsockopt writes at most `len` bytes into `cred`, a ucred on our stack,
    // and the fd is the stream's, open for the call.
    let r = unsafe {
        libc::getsockopt(
            s.as_raw_fd(),
            libc::SOL_SOCKET,
            libc::SO_PEERCRED,
            (&mut cred as *mut libc::ucred).cast(),
            &mut len,
        )
    };
    if r != 0 || cred.pid <= 0 {
        return Err(Failure::Other(format!(
            "the board's UART socket names no peer process: {}",
            std::io::Error::last_os_error()
        )));
    }
    Ok(cred.pid)
}

/// Connects to the board's UART at `sock`, where QEMU listens and holds the guest until
/// a client connects (`server=on,wait=on`), so nothing the board sends is lost. QEMU may
/// not be listening yet (the launcher starts it after this process), or a dead run's
/// socket file may linger until QEMU replaces it: both are retried until
/// [`HELLO_TIMEOUT`].
fn connect_board(sock: &Path) -> Res<(Qemu, UnixStream)> {
    let t0 = Instant::now();
    loop {
        match UnixStream::connect(sock) {
            Ok(s) => {
                let pid = peer_pid(&s)?;
                return Ok((Qemu { pid }, s));
            }
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::NotFound | std::io::ErrorKind::ConnectionRefused
                ) => {}
            Err(e) => {
                return Err(Failure::Other(format!(
                    "the board's UART socket {}: {e}",
                    sock.display()
                )))
            }
        }
        if t0.elapsed() > HELLO_TIMEOUT {
            return Err(Failure::Other(format!(
                "no board listening on its UART socket {} within {} s (sil run --fsw-target qemu starts QEMU there)",
                sock.display(),
                HELLO_TIMEOUT.as_secs()
            )));
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// The board's end of the link as the bridge holds it: where frames are read, where
/// they are written, the QEMU process, and the transport's name (housekeeping.json).
struct Connected {
    qemu: Qemu,
    rx: Box<dyn Read + Send>,
    tx: Box<dyn Write + Send>,
    transport: &'static str,
}

/// The link sil made: the semihosting FIFOs in `FLUXPIN_BOARD_LINK_DIR`, else the UART
/// socket `FLUXPIN_BOARD_SOCK`.
fn connect() -> Res<Connected> {
    if let Some(dir) = std::env::var_os(transport::LINK_DIR_ENV) {
        return connect_fifos(Path::new(&dir));
    }
    let sock = std::env::var_os(transport::SOCK_ENV)
        .map(PathBuf::from)
        .ok_or_else(|| {
            Failure::Config(
                "neither FLUXPIN_BOARD_LINK_DIR nor FLUXPIN_BOARD_SOCK is set (sil run --fsw-target qemu sets one, and starts QEMU there)"
                    .into(),
            )
        })?;
    let (qemu, stream) = connect_board(&sock)?;
    let rx = stream
        .try_clone()
        .map_err(|e| Failure::Other(format!("the board's UART socket: {e}")))?;
    Ok(Connected {
        qemu,
        rx: Box::new(rx),
        tx: Box::new(stream),
        transport: transport::UART,
    })
}

/// Opens the two FIFOs of the semihosting link in `dir`. A FIFO's open waits for its
/// other end (the firmware's SYS_OPEN at boot), so both opens run on their own threads
/// and are awaited for at most [`HELLO_TIMEOUT`]: a board that never boots is an error,
/// not a hang. Then QEMU's pid from the `-pidfile` it wrote before the guest ran.
fn connect_fifos(dir: &Path) -> Res<Connected> {
    let open = |name: &str, write: bool| {
        let path = dir.join(name);
        let (tx, rx) = channel();
        std::thread::spawn(move || {
            let f = std::fs::OpenOptions::new()
                .read(!write)
                .write(write)
                .open(&path)
                .map_err(|e| format!("{}: {e}", path.display()));
            let _ = tx.send(f);
        });
        rx
    };
    let (to_board, from_board) = (
        open(transport::TO_BOARD, true),
        open(transport::FROM_BOARD, false),
    );
    let t0 = Instant::now();
    let take = |rx: Receiver<Result<std::fs::File, String>>, what: &str| -> Res<std::fs::File> {
        match rx.recv_timeout(HELLO_TIMEOUT.saturating_sub(t0.elapsed())) {
            Ok(Ok(f)) => Ok(f),
            Ok(Err(e)) => Err(Failure::Other(format!("the board link's {what} FIFO: {e}"))),
            Err(_) => Err(Failure::Other(format!(
                "the board did not open its {what} FIFO in {} within {} s (sil run --fsw-target qemu starts QEMU on it; see board.log)",
                dir.display(),
                HELLO_TIMEOUT.as_secs()
            ))),
        }
    };
    let tx = take(to_board, transport::TO_BOARD)?;
    let rx = take(from_board, transport::FROM_BOARD)?;
    let pidfile = dir.join(transport::QEMU_PIDFILE);
    let pid = loop {
        match std::fs::read_to_string(&pidfile).map(|t| t.trim().parse::<libc::pid_t>()) {
            Ok(Ok(pid)) if pid > 0 => break pid,
            _ if t0.elapsed() > HELLO_TIMEOUT => {
                return Err(Failure::Other(format!(
                    "QEMU's pid file {} is missing or not a pid",
                    pidfile.display()
                )))
            }
            _ => std::thread::sleep(Duration::from_millis(5)),
        }
    };
    Ok(Connected {
        qemu: Qemu { pid },
        rx: Box::new(rx),
        tx: Box::new(tx),
        transport: transport::SEMIHOSTING,
    })
}

/// The host's end of the board link: sends frames, numbers them, injects faults.
struct Link {
    stream: Box<dyn Write + Send>,
    seq: u16,
    frames_sent: u64,
}

impl Link {
    /// Sends one frame (or a damaged one); returns its link sequence.
    fn send(&mut self, kind: Kind, body: &[u8], fault: Option<Fault>) -> Res<u16> {
        let mut out = [0u8; frame::MAX_FRAME];
        let seq = self.seq;
        self.seq = self.seq.wrapping_add(1);
        let n = frame::encode(kind, seq, 0, body, &mut out)
            .ok_or_else(|| Failure::Other(format!("{kind:?} frame does not encode")))?;
        let bytes: &[u8] = match fault {
            Some(Fault::Drop) => return Ok(seq),
            Some(Fault::Flip) => {
                out[n / 2] ^= 0x04;
                &out[..n]
            }
            Some(Fault::Truncate) => {
                out[n / 2] = 0;
                &out[..n / 2 + 1]
            }
            _ => &out[..n],
        };
        self.stream
            .write_all(bytes)
            .map_err(|e| Failure::Other(format!("UART link write failed (board lost?): {e}")))?;
        self.frames_sent += 1;
        Ok(seq)
    }
}

/// Counters of the host side (housekeeping.json's `link.host`).
#[derive(Debug, Default)]
struct HostCounters {
    frames_refused: u64,
    reply_timeouts: u64,
    ticks_sent: u64,
    stale_commands: u64,
    states_received: u64,
    ground_sent: u64,
    acks: u64,
    faults_injected: u64,
}

struct Bridge {
    link: Link,
    rx: Receiver<FromBoard>,
    corrupt_reply: Arc<AtomicBool>,
    plant: FswLink<IpcService>,
    hk_pub: Option<Publisher<IpcService, Housekeeping, ()>>,
    cmd_sub: Option<Subscriber<IpcService, GroundCommand, ()>>,
    /// CLOCK_MONOTONIC when the command subscriber was created, in ns.
    started_mono_ns: u64,
    ack_pub: Option<Publisher<IpcService, CommandAck, ()>>,
    timeline: Vec<fsw_linux::ground::TimedCommand>,
    next_event: usize,
    faults: Vec<(u64, Fault)>,
    period_ns: u64,
    reply_timeout: Duration,
    c: HostCounters,
    acks_ok: u64,
    acks_bad: u64,
    /// Per answered cycle: (cycle index, seq, instructions, redesigned).
    board_rows: Vec<(u64, u64, u64, bool)>,
    /// Per answered cycle: (t_ns, rho_ref_m, mu_ref_am2).
    reference: Vec<(u64, f64, f64)>,
    /// Per published command, timing.csv's row (step_ns = cycle_ns = the round trip).
    timing: Vec<TimingRow>,
    hk: Housekeeping,
    lost: Option<String>,
    qemu_pid: u32,
    /// "semihosting" or "uart" (housekeeping.json's `link.transport`).
    transport: &'static str,
    /// The board flies the navigation filter (`[nav] filter = "kalman"`).
    nav: bool,
    /// The estimate of every board cycle with one (estimate.csv).
    estimates: Vec<estimate::Row>,
    /// The CCSDS downlink (tm.ccsds, UDP telemetry where `[ground] tm_udp` names one),
    /// fed from the board's answers as the Linux fsw feeds it from its own cycles.
    tm: Option<GroundLink>,
    /// Ground commands sent to the board and where they came from (for their ack events).
    sent_cmds: Vec<(GroundCommand, u8)>,
    /// The state the board is answering (`rho_m`, `u1_m_s` of `fsw_state`).
    last_state: Option<PlantState>,
    /// The board's mode after its last answer.
    mode: FswMode,
    /// Fsw time of the current state, in ns.
    now_ns: u64,
}

impl Bridge {
    fn take_fault(&mut self, k: u64, want: impl Fn(Fault) -> bool) -> Option<Fault> {
        let i = self.faults.iter().position(|&(at, f)| at == k && want(f))?;
        self.c.faults_injected += 1;
        Some(self.faults.remove(i).1)
    }

    fn handle_other(&mut self, m: FromBoard) {
        match m {
            FromBoard::Ack(a) => {
                self.c.acks += 1;
                if a.is_accepted() {
                    self.acks_ok += 1;
                    tracing::info!("ground command {} accepted on board: {}", a.id, a.reason());
                } else {
                    self.acks_bad += 1;
                    tracing::warn!("ground command {} rejected on board: {}", a.id, a.reason());
                }
                if let Some(p) = &self.ack_pub {
                    let _ = p.send_copy(a);
                }
                if let (Some(tm), Some((cmd, source))) = (
                    self.tm.as_mut(),
                    self.sent_cmds.iter().rev().find(|(c, _)| c.id == a.id),
                ) {
                    // Executed on arrival, before the step: the mode change (if any)
                    // follows as its own event with the cycle's answer.
                    tm.ack(*source, cmd, &a, None, self.now_ns, self.mode, self.mode);
                }
            }
            FromBoard::Refused(e) => {
                self.c.frames_refused += 1;
                tracing::warn!("board frame refused: {e}");
            }
            FromBoard::Lost(why) => {
                self.lost.get_or_insert(why);
            }
            FromBoard::Command { reply, .. } => self.publish(&reply, 0, 0),
            _ => {}
        }
    }

    fn publish(&mut self, r: &CommandReply, wait_ns: u64, rt_ns: u64) {
        if r.cmd.seq == NO_STATE_SEQ {
            self.c.stale_commands += 1;
        }
        self.downlink(r);
        // Every board cycle the host hears of, as the Linux runner keeps every cycle's.
        let n = &r.nav;
        if n.valid {
            self.estimates.push(estimate::Row {
                t_s: n.t_ns as f64 * 1e-9,
                seq: n.seq,
                x: n.x,
                rho_sd_m: n.rho_sd_m,
                u1_sd_m_s: n.u1_sd_m_s,
                nis: n.nis,
                rejected: n.rejected,
            });
        }
        let _ = self.plant.send(&r.cmd);
        // step_ns and cycle_ns: the host's wall time from sending the state to the answer.
        self.timing.push(TimingRow {
            cycle: self.timing.len() as u64 + 1,
            seq: r.cmd.seq,
            wait_or_late_ns: wait_ns,
            step_ns: rt_ns,
            cycle_ns: rt_ns,
        });
        self.hk.commands_sent += 1;
        self.hk
            .set_mode(r.cmd.mode().unwrap_or(interfaces::FswMode::Standby));
        if let Some(p) = &self.hk_pub {
            let _ = p.send_copy(self.hk);
        }
    }

    /// Waits for the Command answering link frame `answers`; others are handled on the way.
    fn await_reply(&mut self, answers: u16) -> Option<CommandReply> {
        let deadline = Instant::now() + self.reply_timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.rx.recv_timeout(left) {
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
        let (rho_m, u1_m_s) = match (self.nav, answered) {
            (true, _) if r.nav.valid => (r.nav.x[2], r.nav.x[3]),
            (false, Some(s)) => (s.rho_m, s.u1_m_s),
            _ => (f64::NAN, f64::NAN),
        };
        let Some(tm) = self.tm.as_mut() else {
            return;
        };
        if mode != self.mode {
            tm.mode_change(self.mode, mode, r.cmd.t_ns, self.hk.cycles);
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
        };
        tm.cycle(&out, &self.hk, (self.acks_ok, self.acks_bad), 0);
    }

    fn send_ground(&mut self, cmd: &GroundCommand, source: u8) -> Res<()> {
        let mut b = [0u8; frame::GROUND_LEN];
        frame::put_ground(cmd, &mut b);
        self.link.send(Kind::Ground, &b, None)?;
        self.c.ground_sent += 1;
        self.sent_cmds.push((*cmd, source));
        Ok(())
    }

    /// One state from the plant: commands due, the state, the board's answer.
    fn state(&mut self, s: &PlantState, qemu: &Qemu, wait_ns: u64) -> Res<()> {
        self.c.states_received += 1;
        let k = s.seq;
        let now_ns = k.saturating_mul(self.period_ns);
        self.now_ns = now_ns;
        self.last_state = Some(*s);
        while let Some(tc) = self.timeline.get(self.next_event) {
            if tc.t_s * 1e9 > now_ns as f64 {
                break;
            }
            let cmd = tc.cmd;
            self.send_ground(&cmd, SOURCE_TIMELINE)?;
            self.next_event += 1;
        }
        let mut received = Vec::new();
        if let Some(sub) = &self.cmd_sub {
            while let Ok(Some(c)) = sub.receive() {
                received.push(*c);
            }
        }
        for c in &received {
            // The command-once rule, as in the fsw: an old sample kept by the service for
            // a late subscriber is refused here and never reaches the board.
            if let Some(refused) = fsw_linux::ground::sent_before_start(c, self.started_mono_ns, k)
            {
                tracing::warn!("ground command {} rejected: {}", c.id, refused.reason());
                self.acks_bad += 1;
                if let Some(p) = &self.ack_pub {
                    let _ = p.send_copy(refused);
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
        let mut b = [0u8; frame::STATE_LEN];
        frame::put_state(s, &mut b);
        let fault = self.take_fault(k, |f| {
            matches!(f, Fault::Flip | Fault::Truncate | Fault::Drop)
        });
        if self.take_fault(k, |f| f == Fault::FlipReply).is_some() {
            self.corrupt_reply.store(true, Ordering::Release);
        }
        let t0 = Instant::now();
        let sent = self.link.send(Kind::State, &b, fault)?;
        if let Some(f) = fault {
            tracing::warn!("fault injected: {f:?} on the frame of state {k}");
        }
        match self.take_fault(k, |f| matches!(f, Fault::Stall(_) | Fault::Kill)) {
            Some(Fault::Kill) => {
                tracing::warn!(
                    "fault injected: QEMU (pid {}) killed after state {k}",
                    self.qemu_pid
                );
                qemu.signal(libc::SIGKILL);
            }
            Some(Fault::Stall(ms)) => {
                tracing::warn!("fault injected: QEMU stopped for {ms} ms after state {k}");
                qemu.signal(libc::SIGSTOP);
                let pid = self.qemu_pid as libc::pid_t;
                std::thread::spawn(move || {
                    std::thread::sleep(Duration::from_millis(ms));
                    // SAFETY: SIGCONT to our own child, by pid.
                    unsafe {
                        libc::kill(pid, libc::SIGCONT);
                    }
                });
            }
            _ => {}
        }
        if let Some(r) = self.await_reply(sent) {
            self.board_rows
                .push((self.hk.cycles, k, r.instructions, r.redesigned));
            self.hk.cycles += 1;
            self.reference.push((now_ns, r.rho_ref_m, r.mu_ref_am2));
            self.publish(&r, wait_ns, t0.elapsed().as_nanos() as u64);
            return Ok(());
        }
        if self.lost.is_some() {
            return Ok(());
        }
        // No valid answer by the deadline: the board flies a stale cycle.
        self.c.reply_timeouts += 1;
        tracing::warn!(
            "no valid answer from the board to state {k} within {:.3} s: stale cycle (Tick); the plant re-sends the state",
            self.reply_timeout.as_secs_f64()
        );
        self.tick()
    }

    fn tick(&mut self) -> Res<()> {
        let t0 = Instant::now();
        let sent = self.link.send(Kind::Tick, &[], None)?;
        self.c.ticks_sent += 1;
        if let Some(r) = self.await_reply(sent) {
            self.hk.cycles += 1;
            self.publish(&r, 0, t0.elapsed().as_nanos() as u64);
        }
        Ok(())
    }
}

fn run() -> Res<()> {
    let Some(args) = parse_args().map_err(Failure::Config)? else {
        println!("{USAGE}");
        return Ok(());
    };
    let sc = Scenario::from_file(&args.scenario).map_err(|e| Failure::Config(e.to_string()))?;
    if sc.run.mode != RunMode::Lockstep {
        return Err(Failure::Config(format!(
            "{}: run.mode = \"realtime\": processor-in-the-loop flies lockstep scenarios only",
            args.scenario.display()
        )));
    }
    if sc.control.gain_file.is_some() {
        return Err(Failure::Config(format!(
            "{}: control.gain_file: the board designs its gains on board; fly this scenario with --fsw-target host",
            args.scenario.display()
        )));
    }
    let cfg = controller_config(&sc)
        .map_err(|e| Failure::Config(format!("{}: {e}", args.scenario.display())))?;
    let timeline = fsw_linux::ground::parse_timeline(&sc.events)
        .map_err(|e| Failure::Config(format!("{}: {e}", args.scenario.display())))?;
    // `[nav] filter = "kalman"`: the board flies the filter in front of Eq. 10, in f64.
    let nav_cfg = fsw_linux::config::nav_config(&sc);
    if let Some(c) = &nav_cfg {
        c.validate()
            .map_err(|e| Failure::Config(format!("{}: {e}", args.scenario.display())))?;
        tracing::info!(
            "navigation on board: Kalman filter on bearing and range (sigma theta {} rad, sigma rho {} m, sigma a {} m/s^2, gate NIS {})",
            c.angle_noise_rad,
            c.rho_noise_m,
            c.accel_noise_m_s2,
            c.gate_nis
        );
    }
    let faults = parse_faults(&std::env::var("FLUXPIN_BOARD_FAULTS").unwrap_or_default())
        .map_err(Failure::Config)?;
    let elf = std::env::var_os("FLUXPIN_BOARD_ELF")
        .map(PathBuf::from)
        .ok_or_else(|| {
            Failure::Config(
                "FLUXPIN_BOARD_ELF is not set (sil run --fsw-target qemu sets it)".into(),
            )
        })?;
    if !elf.is_file() {
        return Err(Failure::Config(format!(
            "FLUXPIN_BOARD_ELF={}: no such file",
            elf.display()
        )));
    }
    std::fs::create_dir_all(&args.out)
        .map_err(|e| Failure::Other(format!("cannot create {}: {e}", args.out.display())))?;
    let text_bytes =
        elf_text_bytes(&elf).map_err(|e| Failure::Config(format!("{}: {e}", elf.display())))?;

    let Connected {
        qemu,
        rx: board_rx,
        tx: stream,
        transport,
    } = connect()?;
    let (tx, rx) = channel();
    let corrupt_reply = Arc::new(AtomicBool::new(false));
    {
        let c = corrupt_reply.clone();
        std::thread::spawn(move || reader(board_rx, tx, c));
    }
    let mut link = Link {
        stream,
        seq: 1,
        frames_sent: 0,
    };
    let wait = |rx: &Receiver<FromBoard>, limit: Duration, what: &str| -> Res<FromBoard> {
        let t0 = Instant::now();
        loop {
            match rx.recv_timeout(limit.saturating_sub(t0.elapsed())) {
                Ok(FromBoard::Refused(e)) => {
                    tracing::warn!("board frame refused during {what}: {e}")
                }
                Ok(FromBoard::Lost(w)) => {
                    return Err(Failure::Other(format!("board lost during {what}: {w}")))
                }
                Ok(m) => return Ok(m),
                Err(_) => {
                    return Err(Failure::Other(format!(
                        "no {what} from the board within {} s",
                        limit.as_secs()
                    )))
                }
            }
        }
    };
    let hello = match wait(&rx, HELLO_TIMEOUT, "hello")? {
        FromBoard::Hello(h) => h,
        _ => {
            return Err(Failure::Other(
                "the board's first frame was not its hello".into(),
            ))
        }
    };
    let want = sc.formation.hash();
    if hello.protocol != frame::PROTOCOL_VERSION {
        return Err(Failure::Config(format!(
            "{}: firmware speaks link protocol {}, this fsw-board {}: rebuild it (sil run --fsw-target qemu builds it when stale)",
            elf.display(),
            hello.protocol,
            frame::PROTOCOL_VERSION
        )));
    }
    if hello.param_hash != want {
        return Err(Failure::Config(format!(
            "{}: firmware built for parameter set {:#018x}, the scenario flies {want:#018x}: rebuild it for this formation (sil run --fsw-target qemu does)",
            elf.display(),
            hello.param_hash
        )));
    }
    let bc = BoardConfig {
        param_hash: want,
        enabled: cfg.enabled,
        target_far: cfg.target == fsw_core::design::TargetRoot::Far,
        law_f32: law_is_f32(&sc),
        weights: cfg.weights.map(|w| (w.q_diag, w.r)),
        period_ns: cfg.period_ns,
        mu_min_am2: cfg.mu_min_am2,
        mu_max_am2: cfg.mu_max_am2,
        safehold_after_bad_cycles: cfg.safehold_after_bad_cycles,
        regulate_after_good_cycles: cfg.regulate_after_good_cycles,
        max_state_age_ns: cfg.max_state_age_ns,
        max_future_ns: cfg.max_future_ns,
        max_seq_step: cfg.max_seq_step,
        nav: nav_cfg.as_ref().map(BoardNav::from_config),
    };
    let mut b = [0u8; BoardConfig::LEN];
    bc.put(&mut b);
    link.send(Kind::Config, &b, None)?;
    let t_design = Instant::now();
    let ready = match wait(&rx, READY_TIMEOUT, "design")? {
        FromBoard::Ready(r) => r,
        _ => {
            return Err(Failure::Other(
                "the board did not answer its configuration".into(),
            ))
        }
    };
    if ready.status != 0 {
        return Err(Failure::Config(format!(
            "{}: the board refused the configuration: {}",
            args.scenario.display(),
            ready.text()
        )));
    }
    tracing::info!(
        "board ready in {:.1} s wall: target rho = {:.10} m, mu_bar = {} A m^2, K = {:?}; design {} instructions, re-design {} (guest instructions, QEMU -icount)",
        t_design.elapsed().as_secs_f64(),
        ready.rho_ref_m,
        ready.mu_bar_am2,
        ready.k,
        ready.design_instructions,
        ready.redesign_instructions
    );

    let wait_mode = WaitMode::from_env().map_err(|e| Failure::Config(e.to_string()))?;
    let node = ipc::node(&format!("fluxpin-fsw-{}", args.instance))
        .map_err(|e| Failure::Other(e.to_string()))?;
    let plant = FswLink::fsw(&node, &args.instance, wait_mode).map_err(|e| match e {
        IpcError::AnotherPublisher { .. } => Failure::Busy(e.to_string()),
        e => Failure::Other(e.to_string()),
    })?;
    let hk_pub = ipc::housekeeping_publisher(&node, &args.instance).ok();
    let started_mono_ns = fsw_linux::runner::monotonic_ns();
    let cmd_sub =
        open_pubsub::<IpcService, GroundCommand>(&node, &args.instance, Channel::GroundCommand)
            .ok()
            .and_then(|s| s.subscriber_builder().create().ok());
    let ack_pub = open_pubsub::<IpcService, CommandAck>(&node, &args.instance, Channel::CommandAck)
        .ok()
        .and_then(|s| s.publisher_builder().create().ok());
    tracing::info!(
        "fsw-board on instance {}: bridging the plant and ground commands to the board",
        args.instance
    );
    // tm.ccsds always, UDP telemetry where [ground] tm_udp names an address, as the Linux
    // fsw. Telecommands are not bridged: the board takes `sil cmd` and the timeline.
    let g = &sc.ground;
    if g.tc_udp.is_some() {
        tracing::warn!(
            "[ground] tc_udp: telecommands over UDP are not bridged to the board (sil cmd and [[events]] are); not listening"
        );
    }
    let tm = GroundLink::open(&LinkConfig {
        tm_file: Some(args.out.join("tm.ccsds")),
        tm_udp: g.tm_udp,
        tc_udp: None,
        tm_every_n_cycles: g.tm_every_n_cycles,
        tm_udp_max_hz: g.tm_udp_max_hz,
        tm_udp_lockstep: g.tm_udp_lockstep,
        lockstep: true,
        tm_queue_packets: fsw_linux::ccsds::link::TM_QUEUE_PACKETS,
    })
    .map_err(|e| Failure::Config(format!("{}: {e}", args.scenario.display())))?;
    let timeout = Duration::from_secs_f64(sc.run.lockstep_timeout_s);
    let mut br = Bridge {
        link,
        rx,
        corrupt_reply,
        plant,
        hk_pub,
        cmd_sub,
        started_mono_ns,
        ack_pub,
        timeline,
        next_event: 0,
        faults,
        period_ns: cfg.period_ns,
        // Well inside the plant's timeout, so that a stale cycle precedes its re-send.
        reply_timeout: (timeout / 3).min(Duration::from_secs(2)),
        c: HostCounters::default(),
        acks_ok: 0,
        acks_bad: 0,
        board_rows: Vec::new(),
        reference: Vec::new(),
        timing: Vec::new(),
        hk: Housekeeping {
            param_hash: want,
            rho_target_m: ready.rho_ref_m,
            ..Housekeeping::default()
        },
        lost: None,
        qemu_pid: qemu.pid as u32,
        transport,
        nav: nav_cfg.is_some(),
        // One row per cycle of the run, reserved once (a host process: no flight loop
        // here, but no reallocation in the middle of one either).
        estimates: Vec::with_capacity(if nav_cfg.is_some() {
            (sc.run.duration_s * sc.control.rate_hz) as usize + 2
        } else {
            0
        }),
        tm: Some(tm),
        sent_cmds: Vec::new(),
        last_state: None,
        mode: FswMode::Standby,
        now_ns: 0,
    };
    let start = Instant::now();
    let mut interrupted = false;
    loop {
        let t_wait = Instant::now();
        match br.plant.recv_timeout(timeout) {
            Ok(Some(s)) if s.flags & PlantState::FLAG_END_OF_RUN != 0 => break,
            Ok(Some(s)) => br.state(&s, &qemu, t_wait.elapsed().as_nanos() as u64)?,
            Ok(None) => {
                tracing::warn!(
                    "no state from the plant within {} s: stale cycle on board",
                    sc.run.lockstep_timeout_s
                );
                br.tick()?;
            }
            Err(IpcError::Interrupted { .. }) => {
                interrupted = true;
                break;
            }
            Err(e) => return Err(Failure::Other(e.to_string())),
        }
        if br.lost.is_some() {
            break;
        }
    }
    let wall_s = start.elapsed().as_secs_f64();
    let mut report = None;
    if br.lost.is_none() && br.link.send(Kind::End, &[], None).is_ok() {
        {
            let t0 = Instant::now();
            while t0.elapsed() < Duration::from_secs(10) {
                match br
                    .rx
                    .recv_timeout(Duration::from_secs(10).saturating_sub(t0.elapsed()))
                {
                    Ok(FromBoard::Report(r)) => {
                        report = Some(*r);
                        break;
                    }
                    Ok(m) => br.handle_other(m),
                    Err(_) => break,
                }
            }
        }
    }
    if let Some(Err(e)) = br.tm.as_mut().map(GroundLink::finish) {
        tracing::error!("{e}");
    }
    write_outputs(&args.out, &br, &ready, report.as_ref(), text_bytes, wall_s)?;
    if let Some(why) = &br.lost {
        return Err(Failure::Other(format!(
            "board lost at plant state {}: {why}; telemetry so far is intact (no command was published without the board)",
            br.c.states_received.saturating_sub(1)
        )));
    }
    if interrupted {
        tracing::info!("fsw-board: interrupted by a signal, stopping");
    }
    Ok(())
}

/// `[control] law_scalar = "f32"` selects the f32 law on the board (default f64).
fn law_is_f32(sc: &Scenario) -> bool {
    sc.control.law_scalar == interfaces::scenario::LawScalar::F32
}

/// Size of the ELF's `.text` section, in bytes.
fn elf_text_bytes(path: &Path) -> Result<u64, String> {
    let d = std::fs::read(path).map_err(|e| e.to_string())?;
    let u16_at = |o: usize| {
        d.get(o..o + 2)
            .map(|b| u16::from_le_bytes([b[0], b[1]]) as usize)
    };
    let u32_at = |o: usize| {
        d.get(o..o + 4)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize)
    };
    if d.get(..5) != Some(&[0x7F, b'E', b'L', b'F', 1][..]) {
        return Err("not a 32-bit ELF file".into());
    }
    let bad = || "truncated ELF section table".to_string();
    let (shoff, shentsize, shnum, shstrndx) = (
        u32_at(0x20).ok_or_else(bad)?,
        u16_at(0x2E).ok_or_else(bad)?,
        u16_at(0x30).ok_or_else(bad)?,
        u16_at(0x32).ok_or_else(bad)?,
    );
    let sh = |i: usize, field: usize| u32_at(shoff + i * shentsize + field).ok_or_else(bad);
    let strtab = sh(shstrndx, 0x10)?;
    for i in 0..shnum {
        let name_off = strtab + sh(i, 0)?;
        let name = d.get(name_off..).unwrap_or(&[]);
        if name.starts_with(b".text\0") {
            return Ok(sh(i, 0x14)? as u64);
        }
    }
    Err("no .text section".into())
}

fn median_max(mut v: Vec<u64>) -> (u64, u64) {
    if v.is_empty() {
        return (0, 0);
    }
    v.sort_unstable();
    (v[v.len() / 2], v[v.len() - 1])
}

fn write_outputs(
    dir: &Path,
    br: &Bridge,
    ready: &Ready,
    report: Option<&Report>,
    text_bytes: u64,
    wall_s: f64,
) -> Res<()> {
    let io =
        |p: &Path, e: std::io::Error| Failure::Other(format!("cannot write {}: {e}", p.display()));
    let hk = report.map_or(br.hk, |r| r.hk);
    let steps: Vec<u64> = br.board_rows.iter().filter(|r| !r.3).map(|r| r.2).collect();
    let flight_redesign = br
        .board_rows
        .iter()
        .filter(|r| r.3)
        .map(|r| r.2)
        .max()
        .unwrap_or(0);
    let (step_med, step_max) = median_max(steps);
    let board = serde_json::json!({
        "units": "guest instructions (QEMU -icount shift=0 via the CMSDK timer, resolution 40), not Cortex-M4 cycles; bytes",
        "step_instructions_median": step_med,
        "step_instructions_max": step_max,
        "design_instructions": ready.design_instructions,
        "redesign_instructions_max": ready.redesign_instructions.max(flight_redesign),
        "redesigns_in_flight": br.board_rows.iter().filter(|r| r.3).count(),
        "stack_bytes_max": report.map_or(u64::from(ready.design_stack_bytes), |r| u64::from(r.stack_bytes_max)),
        "design_stack_bytes": ready.design_stack_bytes,
        "flight_stack_bytes": report.map(|r| r.flight_stack_bytes),
        "text_bytes": text_bytes,
    });
    let b = report.map(|r| r.link).unwrap_or_default();
    let link = serde_json::json!({
        "board": {
            "frames_ok": b.frames_ok,
            "crc_errors": b.crc_errors,
            "malformed": b.malformed,
            "lost": b.lost,
            "stale_ticks": report.map(|r| r.stale_ticks),
        },
        "host": {
            "frames_sent": br.link.frames_sent,
            "frames_refused": br.c.frames_refused,
            "reply_timeouts": br.c.reply_timeouts,
            "ticks_sent": br.c.ticks_sent,
            "stale_commands": br.c.stale_commands,
            "ground_commands_sent": br.c.ground_sent,
            "faults_injected": br.c.faults_injected,
        },
        "board_report": report.is_some(),
        "transport": br.transport,
    });
    let mut file = HousekeepingFile {
        fsw_target: Some(FSW_TARGET.into()),
        board: Some(board),
        link: Some(link),
        ground_commands_accepted: Some(br.acks_ok),
        ground_commands_rejected: Some(br.acks_bad),
        cycles: Some(hk.cycles),
        commands_sent: Some(br.hk.commands_sent),
        rejects: Some(reject_map(&hk.rejects)),
        rejects_total: Some(hk.rejects.total()),
        mode_changes: Some(hk.mode_changes),
        overruns: Some(hk.overruns),
        rho_target_m: Some(hk.rho_target_m),
        mu_bar_am2: Some(ready.mu_bar_am2),
        k: Some(ready.k),
        final_mode: Some(
            interfaces::FswMode::try_from(hk.mode)
                .map_or("unknown", |m| m.as_str())
                .into(),
        ),
        param_hash: Some(format!("{:#018x}", br.hk.param_hash)),
        states_received: Some(br.c.states_received),
        silent_cycles: Some(br.c.reply_timeouts),
        wall_s: Some(wall_s),
        ..Default::default()
    };
    if br.nav {
        let n = report.map(|r| r.nav).unwrap_or_default();
        file.nav_updates = Some(n.updates);
        file.nav_rejected = Some(n.rejected);
        file.nav_restarts = Some(n.restarts);
        file.nav_prediction_errors = Some(n.prediction_errors);
        file.nav_mean_nis = Some(mean_nis(&br.estimates));
        file.estimate_rows_dropped = Some(0);
        let p = dir.join(estimate::FILE_NAME);
        std::fs::File::create(&p)
            .and_then(|f| estimate::write_rows(f, &br.estimates))
            .map_err(|e| io(&p, e))?;
    }
    file.write(dir).map_err(|e| Failure::Other(e.to_string()))?;

    timing::write_file(&dir.join(timing::FILE_NAME), &br.timing, &[])
        .map_err(|e| Failure::Other(e.to_string()))?;

    let p = dir.join("board.csv");
    let mut s = String::from("cycle,seq,instructions,redesigned\n");
    for (c, seq, n, r) in &br.board_rows {
        s += &format!("{c},{seq},{n},{}\n", u8::from(*r));
    }
    std::fs::write(&p, s).map_err(|e| io(&p, e))?;

    let p = dir.join("reference.csv");
    let mut s = String::from("t_s,rho_ref_m,mu_ref_am2\n");
    for (t, rho, mu) in &br.reference {
        s += &format!("{},{rho},{mu}\n", *t as f64 * 1e-9);
    }
    std::fs::write(&p, s).map_err(|e| io(&p, e))?;
    Ok(())
}

fn main() -> ExitCode {
    fsw_linux::process::init_logging();
    fsw_linux::process::exit_code("fsw-board", run())
}
