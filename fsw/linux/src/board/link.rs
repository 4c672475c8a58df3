//! The board link: the transport sil set up to QEMU (the two semihosting FIFOs, or
//! UART0's Unix socket), the QEMU process behind it, and frame I/O over it: a reader
//! thread that deframes and decodes what the board sends into [`FromBoard`] messages,
//! and the [`Link`] that numbers, encodes (and, for tests, damages) what the host sends.
//! Nothing here knows the lockstep protocol; the bridge and the handshake do.

use super::faults::{self, Fault, Qemu};
use super::Res;
use crate::process::Failure;
use fsw_core::frame::{
    self, transport, CommandReply, Deframer, FrameError, Hello, Kind, Ready, Report,
};
use interfaces::CommandAck;
use std::io::{Read, Write};
use std::os::unix::net::UnixStream;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{channel, Receiver, RecvTimeoutError, Sender};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// How long the board may take to boot and say hello (and the transport to appear).
pub(crate) const HELLO_TIMEOUT: Duration = Duration::from_secs(30);

/// What the reader thread hands the bridge: one message per frame, or why none came.
#[derive(Debug)]
pub(crate) enum FromBoard {
    /// The board booted.
    Hello(Hello),
    /// The board is configured and designed (or refused the configuration).
    Ready(Box<Ready>),
    /// One cycle's command, answering the host frame of link sequence `answers`.
    Command {
        /// The link sequence of the State or Tick frame answered.
        answers: u16,
        /// The answer.
        reply: CommandReply,
    },
    /// A ground command's acknowledgement, and what the board's schedule did with it.
    Ack(CommandAck, frame::ScheduleNote),
    /// The board's final counters, after an End frame.
    Report(Box<Report>),
    /// The board's schedule, after the acknowledgement of a `schedule_list`.
    Schedule(Box<fsw_core::schedule::Listing>),
    /// A frame that did not decode (or of a kind the board does not send).
    Refused(FrameError),
    /// The link closed or failed: the board is gone.
    Lost(String),
}

/// Splits the board's byte stream into frames and decodes them, keeping any partial
/// frame across reads (the UART delivers bytes as they come, not whole frames).
#[derive(Debug, Default)]
pub(crate) struct FrameReader {
    deframer: Deframer,
}

impl FrameReader {
    /// One chunk read from the link: `emit` gets one message per frame it completes,
    /// in order, and returns false to stop (the bridge is gone). With
    /// `corrupt_next_command` set, the next Command frame has a bit flipped first (and
    /// the flag is cleared). Returns false if `emit` did.
    pub(crate) fn push(
        &mut self,
        bytes: &[u8],
        corrupt_next_command: &AtomicBool,
        emit: &mut impl FnMut(FromBoard) -> bool,
    ) -> bool {
        for &b in bytes {
            let len = match self.deframer.push(b) {
                Ok(Some(len)) => len,
                Ok(None) => continue,
                Err(e) => {
                    if !emit(FromBoard::Refused(e)) {
                        return false;
                    }
                    continue;
                }
            };
            let block = self.deframer.block_mut(len);
            if corrupt_next_command.load(Ordering::Acquire) && faults::corrupt_if_command(block) {
                corrupt_next_command.store(false, Ordering::Release);
            }
            if !emit(message(block)) {
                return false;
            }
        }
        true
    }
}

/// The message of one received block (COBS-encoded, without its delimiter).
fn message(block: &mut [u8]) -> FromBoard {
    let f = match frame::decode(block) {
        Ok(f) => f,
        Err(e) => return FromBoard::Refused(e),
    };
    match f.kind {
        Kind::Hello => FromBoard::Hello(Hello::get(f.body)),
        Kind::Ready => FromBoard::Ready(Box::new(Ready::get(f.body))),
        Kind::Command => FromBoard::Command {
            answers: f.answers,
            reply: CommandReply::get(f.body),
        },
        Kind::Ack => FromBoard::Ack(frame::get_ack(f.body), frame::get_ack_note(f.body)),
        Kind::Report => FromBoard::Report(Box::new(Report::get(f.body))),
        Kind::Schedule => FromBoard::Schedule(Box::new(frame::get_listing(f.body))),
        // A host-to-board kind coming back is no message of the board's.
        other => FromBoard::Refused(FrameError::UnknownKind(other as u8)),
    }
}

/// The reader thread's body: reads `s` until it ends or the bridge stops listening;
/// the end of the link is reported once as [`FromBoard::Lost`].
fn read_frames(mut s: impl Read, tx: Sender<FromBoard>, corrupt_next_command: Arc<AtomicBool>) {
    let mut reader = FrameReader::default();
    let mut buf = [0u8; 4096];
    let mut emit = |m| tx.send(m).is_ok();
    loop {
        let n = match s.read(&mut buf) {
            Ok(0) => {
                emit(FromBoard::Lost(
                    "the board closed its UART link (QEMU ended)".into(),
                ));
                return;
            }
            Ok(n) => n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => {
                emit(FromBoard::Lost(format!("UART link read failed: {e}")));
                return;
            }
        };
        if !reader.push(&buf[..n], &corrupt_next_command, &mut emit) {
            return;
        }
    }
}

/// The host's end of the board link: sends frames, numbers them, injects frame faults.
pub(crate) struct Link {
    stream: Box<dyn Write + Send>,
    seq: u16,
    frames_sent: u64,
}

impl Link {
    /// A link writing to `stream`, its first frame numbered 1.
    pub(crate) fn new(stream: Box<dyn Write + Send>) -> Self {
        Self {
            stream,
            seq: 1,
            frames_sent: 0,
        }
    }

    /// Frames written so far (a dropped frame is not; housekeeping.json's
    /// `link.host.frames_sent`).
    pub(crate) fn frames_sent(&self) -> u64 {
        self.frames_sent
    }

    /// Sends one frame (or a damaged one, or none for a drop); returns its link
    /// sequence, which a dropped frame uses up too (the board counts it lost).
    pub(crate) fn send(&mut self, kind: Kind, body: &[u8], fault: Option<Fault>) -> Res<u16> {
        let mut out = [0u8; frame::MAX_FRAME];
        let seq = self.seq;
        self.seq = self.seq.wrapping_add(1);
        let n = frame::encode(kind, seq, 0, body, &mut out)
            .ok_or_else(|| Failure::Other(format!("{kind:?} frame does not encode")))?;
        let Some(bytes) = faults::damage(fault, &mut out, n) else {
            return Ok(seq);
        };
        self.stream
            .write_all(bytes)
            .map_err(|e| Failure::Other(format!("UART link write failed (board lost?): {e}")))?;
        self.frames_sent += 1;
        Ok(seq)
    }
}

/// The board's end of the link as the bridge holds it: the sender, the reader thread's
/// messages, the reply-corruption switch the reader obeys, the QEMU process, and the
/// transport's name (housekeeping.json's `link.transport`).
pub(crate) struct Board {
    /// Where frames to the board go.
    pub(crate) link: Link,
    /// The reader thread's messages.
    pub(crate) rx: Receiver<FromBoard>,
    /// Set to damage the board's next Command frame on arrival.
    pub(crate) corrupt_reply: Arc<AtomicBool>,
    /// The QEMU process.
    pub(crate) qemu: Qemu,
    /// "semihosting" or "uart".
    pub(crate) transport: &'static str,
}

impl Board {
    /// The board reached through `rx` (read by a thread of its own from now on) and
    /// `tx`.
    pub(crate) fn over(
        rx: impl Read + Send + 'static,
        tx: impl Write + Send + 'static,
        qemu: Qemu,
        transport: &'static str,
    ) -> Self {
        let (msg_tx, msg_rx) = channel();
        let corrupt_reply = Arc::new(AtomicBool::new(false));
        {
            let c = corrupt_reply.clone();
            std::thread::spawn(move || read_frames(rx, msg_tx, c));
        }
        Self {
            link: Link::new(Box::new(tx)),
            rx: msg_rx,
            corrupt_reply,
            qemu,
            transport,
        }
    }

    /// The next message of the board's other than a refused frame (logged), within
    /// `limit`; `what` names the step awaited in the errors (a lost board, a timeout).
    pub(crate) fn wait_for(&self, limit: Duration, what: &str) -> Res<FromBoard> {
        let t0 = Instant::now();
        loop {
            match self.rx.recv_timeout(limit.saturating_sub(t0.elapsed())) {
                Ok(FromBoard::Refused(e)) => {
                    tracing::warn!("board frame refused during {what}: {e}")
                }
                Ok(FromBoard::Lost(w)) => {
                    return Err(Failure::Other(format!("board lost during {what}: {w}")))
                }
                Ok(m) => return Ok(m),
                Err(RecvTimeoutError::Timeout | RecvTimeoutError::Disconnected) => {
                    return Err(Failure::Other(format!(
                        "no {what} from the board within {} s",
                        limit.as_secs()
                    )))
                }
            }
        }
    }
}

/// The link sil made: the semihosting FIFOs in `FLUXPIN_BOARD_LINK_DIR`, else the UART
/// socket `FLUXPIN_BOARD_SOCK`; neither is a configuration error.
pub(crate) fn connect() -> Res<Board> {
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
    connect_at(None, Some(&sock))
}

/// The link at the semihosting FIFOs' directory `link_dir`, else the UART socket `sock`.
pub(crate) fn connect_at(link_dir: Option<&Path>, sock: Option<&Path>) -> Res<Board> {
    if let Some(dir) = link_dir {
        return connect_fifos(dir);
    }
    let sock = sock.ok_or_else(|| Failure::Config("no board link named".into()))?;
    let (qemu, stream) = connect_uart(sock)?;
    let rx = stream
        .try_clone()
        .map_err(|e| Failure::Other(format!("the board's UART socket: {e}")))?;
    Ok(Board::over(rx, stream, qemu, transport::UART))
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
fn connect_uart(sock: &Path) -> Res<(Qemu, UnixStream)> {
    let t0 = Instant::now();
    loop {
        match UnixStream::connect(sock) {
            Ok(s) => {
                let pid = peer_pid(&s)?;
                return Ok((Qemu::new(pid), s));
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

/// Opens the two FIFOs of the semihosting link in `dir`. A FIFO's open waits for its
/// other end (the firmware's SYS_OPEN at boot), so both opens run on their own threads
/// and are awaited for at most [`HELLO_TIMEOUT`]: a board that never boots is an error,
/// not a hang. Then QEMU's pid from the `-pidfile` it wrote before the guest ran.
fn connect_fifos(dir: &Path) -> Res<Board> {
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
    Ok(Board::over(rx, tx, Qemu::new(pid), transport::SEMIHOSTING))
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A frame of `kind` as the board sends it (answering `answers`).
    pub(crate) fn board_frame(kind: Kind, seq: u16, answers: u16, body: &[u8]) -> Vec<u8> {
        let mut out = [0u8; frame::MAX_FRAME];
        let n = frame::encode(kind, seq, answers, body, &mut out).unwrap();
        out[..n].to_vec()
    }

    /// A Command frame answering `answers`, its command numbered `cmd_seq`.
    pub(crate) fn command_frame(seq: u16, answers: u16, reply: &CommandReply) -> Vec<u8> {
        let mut b = [0u8; CommandReply::LEN];
        reply.put(&mut b);
        board_frame(Kind::Command, seq, answers, &b)
    }

    /// A pid no process has (above the kernel's pid_max), so that a stray signal
    /// reaches nothing.
    pub(crate) const NO_PID: libc::pid_t = 1 << 30;

    fn push_all(bytes: &[&[u8]], corrupt: bool) -> Vec<FromBoard> {
        let mut r = FrameReader::default();
        let flag = AtomicBool::new(corrupt);
        let mut got = Vec::new();
        for chunk in bytes {
            assert!(r.push(chunk, &flag, &mut |m| {
                got.push(m);
                true
            }));
        }
        got
    }

    fn reply(cmd_seq: u64) -> CommandReply {
        let mut r = CommandReply::default();
        r.cmd.seq = cmd_seq;
        r.cmd.mu_fp_am2 = 1.25;
        r.instructions = 4000;
        r.rho_ref_m = 0.5;
        r
    }

    #[test]
    fn a_frame_split_across_reads_byte_by_byte_decodes_once() {
        let f = command_frame(3, 17, &reply(42));
        let chunks: Vec<&[u8]> = f.chunks(1).collect();
        let got = push_all(&chunks, false);
        assert_eq!(got.len(), 1, "{got:?}");
        match &got[0] {
            FromBoard::Command { answers, reply: r } => {
                assert_eq!(*answers, 17);
                assert_eq!(*r, reply(42));
            }
            m => panic!("{m:?}"),
        }
    }

    #[test]
    fn garbage_and_a_corrupt_frame_are_refused_and_the_next_frame_still_decodes() {
        let mut bad = command_frame(1, 1, &reply(1));
        let mid = bad.len() / 2;
        bad[mid] ^= 0x01;
        let good = command_frame(2, 2, &reply(2));
        // Line noise before a delimiter, then the damaged frame, then a good one, the
        // good one's first half in the same read as the damaged frame's end.
        let mut stream = vec![0x55, 0x13, 0x00];
        stream.extend_from_slice(&bad);
        stream.extend_from_slice(&good);
        let (a, b) = stream.split_at(stream.len() - good.len() / 2);
        let got = push_all(&[a, b], false);
        // The noise and the damaged frame are refused (the flip may split the frame in
        // two if it makes a delimiter); nothing of theirs is taken for a message.
        let (last, refused) = got.split_last().unwrap();
        assert!(refused.len() >= 2, "{got:?}");
        assert!(
            refused.iter().all(|m| matches!(m, FromBoard::Refused(_))),
            "{got:?}"
        );
        assert!(
            matches!(last, FromBoard::Command { answers: 2, reply: r } if *r == reply(2)),
            "{last:?}"
        );
    }

    #[test]
    fn an_overlong_block_is_refused_once_and_empty_blocks_are_ignored() {
        let junk = vec![0x11u8; frame::MAX_FRAME + 10];
        let got = push_all(
            &[&[0, 0, 0], &junk, &[0], &command_frame(1, 1, &reply(1))],
            false,
        );
        assert_eq!(got.len(), 2, "{got:?}");
        assert!(matches!(got[0], FromBoard::Refused(FrameError::Overlong)));
        assert!(matches!(got[1], FromBoard::Command { .. }));
    }

    #[test]
    fn host_kinds_from_the_board_are_refused_by_kind() {
        let got = push_all(&[&board_frame(Kind::Tick, 1, 0, &[])], false);
        assert!(
            matches!(got[..], [FromBoard::Refused(FrameError::UnknownKind(0x03))]),
            "{got:?}"
        );
    }

    #[test]
    fn the_reply_fault_damages_the_next_command_only_and_disarms() {
        let hello = {
            let mut b = [0u8; Hello::LEN];
            Hello {
                protocol: frame::PROTOCOL_VERSION,
                param_hash: 7,
            }
            .put(&mut b);
            board_frame(Kind::Hello, 1, 0, &b)
        };
        let mut r = FrameReader::default();
        let flag = AtomicBool::new(true);
        let mut got = Vec::new();
        for f in [
            hello,
            command_frame(2, 5, &reply(5)),
            command_frame(3, 6, &reply(6)),
        ] {
            r.push(&f, &flag, &mut |m| {
                got.push(m);
                true
            });
        }
        assert!(matches!(got[0], FromBoard::Hello(h) if h.param_hash == 7));
        assert!(matches!(got[1], FromBoard::Refused(_)), "{:?}", got[1]);
        assert!(matches!(got[2], FromBoard::Command { answers: 6, .. }));
        assert!(!flag.load(Ordering::Acquire));
    }

    #[test]
    fn push_stops_when_the_bridge_stops_listening() {
        let mut r = FrameReader::default();
        let flag = AtomicBool::new(false);
        let mut two = command_frame(1, 1, &reply(1));
        two.extend(command_frame(2, 2, &reply(2)));
        let mut n = 0;
        assert!(!r.push(&two, &flag, &mut |_| {
            n += 1;
            false
        }));
        assert_eq!(n, 1);
    }

    /// The bytes written by a [`Link`], shared with the test.
    #[derive(Clone, Default)]
    struct Sink(Arc<std::sync::Mutex<Vec<u8>>>);
    impl Write for Sink {
        fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
            self.0.lock().unwrap().extend_from_slice(b);
            Ok(b.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    #[test]
    fn link_numbers_frames_and_a_dropped_frame_uses_a_sequence_but_is_not_sent() {
        let sink = Sink::default();
        let mut link = Link::new(Box::new(sink.clone()));
        assert_eq!(link.send(Kind::Tick, &[], None).unwrap(), 1);
        assert_eq!(link.send(Kind::Tick, &[], Some(Fault::Drop)).unwrap(), 2);
        assert_eq!(link.send(Kind::End, &[], None).unwrap(), 3);
        assert_eq!(link.frames_sent(), 2);
        let bytes = sink.0.lock().unwrap().clone();
        let mut d = Deframer::new();
        let mut seen = Vec::new();
        for b in bytes {
            if let Ok(Some(n)) = d.push(b) {
                let f = frame::decode(d.block_mut(n)).unwrap();
                seen.push((f.kind, f.seq));
            }
        }
        assert_eq!(seen, vec![(Kind::Tick, 1), (Kind::End, 3)]);
    }

    #[test]
    fn link_refuses_a_body_of_the_wrong_length_naming_the_kind() {
        let mut link = Link::new(Box::new(Sink::default()));
        let e = link.send(Kind::State, &[0u8; 3], None).unwrap_err();
        assert_eq!(e.into_message(), "State frame does not encode");
        assert_eq!(link.frames_sent(), 0);
    }

    #[test]
    fn link_write_failure_is_an_error_naming_the_link() {
        let (a, b) = UnixStream::pair().unwrap();
        drop(b);
        let mut link = Link::new(Box::new(a));
        // The first write after the peer closed may still be buffered; a second fails.
        let mut last = Ok(0);
        for _ in 0..4 {
            last = link.send(Kind::Tick, &[], None);
            if last.is_err() {
                break;
            }
        }
        let m = last.unwrap_err().into_message();
        assert!(
            m.starts_with("UART link write failed (board lost?): "),
            "{m}"
        );
    }

    #[test]
    fn board_over_a_socket_pair_reports_frames_then_the_closed_link() {
        let (host, mut qemu_end) = UnixStream::pair().unwrap();
        let rx = host.try_clone().unwrap();
        let board = Board::over(rx, host, Qemu::new(NO_PID), transport::UART);
        let f = command_frame(1, 9, &reply(9));
        qemu_end.write_all(&f[..5]).unwrap();
        qemu_end.write_all(&f[5..]).unwrap();
        match board.wait_for(Duration::from_secs(5), "command").unwrap() {
            FromBoard::Command { answers: 9, .. } => {}
            m => panic!("{m:?}"),
        }
        // A garbled frame is logged and skipped by wait_for; then the link closes.
        qemu_end.write_all(&[0x01, 0x02, 0x00]).unwrap();
        drop(qemu_end);
        let e = board.wait_for(Duration::from_secs(5), "hello").unwrap_err();
        assert_eq!(
            e.into_message(),
            "board lost during hello: the board closed its UART link (QEMU ended)"
        );
    }

    #[test]
    fn wait_for_times_out_naming_the_step() {
        let (host, _qemu_end) = UnixStream::pair().unwrap();
        let rx = host.try_clone().unwrap();
        let board = Board::over(rx, host, Qemu::new(NO_PID), transport::UART);
        let t0 = Instant::now();
        let e = board
            .wait_for(Duration::from_millis(50), "design")
            .unwrap_err();
        assert!(t0.elapsed() >= Duration::from_millis(50));
        assert!(matches!(&e, Failure::Other(_)));
        assert_eq!(e.into_message(), "no design from the board within 0 s");
    }
}
