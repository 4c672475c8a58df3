//! Link fault injection for tests (`FLUXPIN_BOARD_FAULTS`): parsing the fault list, the
//! plan of faults still pending per plant state, and what each fault does to a frame or
//! to the QEMU process. The bridge only asks the plan which fault is due; the damage
//! done is decided here, so that a fault means the same on every transport.

use fsw_core::frame::{self, Kind};
use std::time::Duration;

/// The environment variable holding the comma list of faults.
pub(crate) const FAULTS_ENV: &str = "FLUXPIN_BOARD_FAULTS";

/// One injected fault. The variant names appear in the bridge's log
/// (`fault injected: Flip on the frame of state K`), so they are part of its output.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Fault {
    /// One bit of the state frame flipped.
    Flip,
    /// Only the first half of the state frame sent (then a delimiter).
    Truncate,
    /// The state frame not sent at all.
    Drop,
    /// One bit of the board's answer flipped on arrival.
    FlipReply,
    /// QEMU stopped for this many milliseconds after the state was sent.
    Stall(u64),
    /// QEMU killed after the state was sent.
    Kill,
}

/// Parses `flip@K, truncate@K, drop@K, flip-reply@K, stall@K:MS, kill@K` (comma
/// separated, blanks and empty items ignored); the error names the item refused.
pub(crate) fn parse(text: &str) -> Result<Vec<(u64, Fault)>, String> {
    let mut v = Vec::new();
    for item in text.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let bad = || {
            format!("{FAULTS_ENV}: {item:?}: expected flip@K, truncate@K, drop@K, flip-reply@K, stall@K:MS or kill@K")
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

/// The faults not yet injected, by plant state, and how many were.
#[derive(Debug, Default)]
pub(crate) struct FaultPlan {
    pending: Vec<(u64, Fault)>,
    injected: u64,
}

impl FaultPlan {
    /// A plan of `faults` (as [`parse`] returns them).
    pub(crate) fn new(faults: Vec<(u64, Fault)>) -> Self {
        Self {
            pending: faults,
            injected: 0,
        }
    }

    /// Faults injected so far (housekeeping.json's `link.host.faults_injected`).
    pub(crate) fn injected(&self) -> u64 {
        self.injected
    }

    /// Takes the first pending fault of state `k` that `want` accepts. Each is taken
    /// once: `drop@K` listed twice drops the frame of state K and its re-send.
    fn take(&mut self, k: u64, want: impl Fn(Fault) -> bool) -> Option<Fault> {
        let i = self
            .pending
            .iter()
            .position(|&(at, f)| at == k && want(f))?;
        self.injected += 1;
        Some(self.pending.remove(i).1)
    }

    /// The fault to do to the frame of state `k` (flip, truncate or drop), if any.
    pub(crate) fn take_frame_fault(&mut self, k: u64) -> Option<Fault> {
        self.take(k, |f| {
            matches!(f, Fault::Flip | Fault::Truncate | Fault::Drop)
        })
    }

    /// Whether the board's answer to state `k` is to be damaged on arrival.
    pub(crate) fn take_reply_flip(&mut self, k: u64) -> bool {
        self.take(k, |f| f == Fault::FlipReply).is_some()
    }

    /// The fault to do to QEMU after the frame of state `k` went (stall or kill), if any.
    pub(crate) fn take_process_fault(&mut self, k: u64) -> Option<Fault> {
        self.take(k, |f| matches!(f, Fault::Stall(_) | Fault::Kill))
    }
}

/// The bytes to write for an encoded frame `out[..n]` under `fault`: `None` when the
/// frame is dropped. A flip damages one payload bit (the CRC catches it); a truncation
/// ends the frame half way with a delimiter, so the receiver sees a short block rather
/// than one glued to the next frame.
pub(crate) fn damage(fault: Option<Fault>, out: &mut [u8], n: usize) -> Option<&[u8]> {
    match fault {
        Some(Fault::Drop) => None,
        Some(Fault::Flip) => {
            out[n / 2] ^= 0x04;
            Some(&out[..n])
        }
        Some(Fault::Truncate) => {
            out[n / 2] = 0;
            Some(&out[..n / 2 + 1])
        }
        _ => Some(&out[..n]),
    }
}

/// Flips one bit of a received block (COBS-encoded, without its delimiter) if it
/// decodes as a Command frame; returns whether it did. The kind is the first decoded
/// byte, so a copy is decoded to peek at it: other frames pass untouched and the fault
/// stays armed for the next Command.
pub(crate) fn corrupt_if_command(block: &mut [u8]) -> bool {
    let len = block.len().min(frame::MAX_FRAME);
    let mut copy = [0u8; frame::MAX_FRAME];
    copy[..len].copy_from_slice(&block[..len]);
    if matches!(frame::decode(&mut copy[..len]), Ok(f) if f.kind == Kind::Command) {
        block[len / 2] ^= 0x10;
        return true;
    }
    false
}

/// Does a process fault to QEMU after the frame of state `k`: a kill, or a stop with a
/// timer thread that continues it `ms` later (the bridge keeps running meanwhile, so
/// the stall looks like a board missing its deadline). Other faults are not process
/// faults and do nothing here.
pub(crate) fn apply_to_qemu(fault: Fault, qemu: &Qemu, k: u64) {
    match fault {
        Fault::Kill => {
            tracing::warn!(
                "fault injected: QEMU (pid {}) killed after state {k}",
                qemu.pid()
            );
            qemu.signal(libc::SIGKILL);
        }
        Fault::Stall(ms) => {
            tracing::warn!("fault injected: QEMU stopped for {ms} ms after state {k}");
            qemu.signal(libc::SIGSTOP);
            qemu.continue_after(std::time::Duration::from_millis(ms));
        }
        Fault::Flip | Fault::Truncate | Fault::Drop | Fault::FlipReply => {}
    }
}

/// The board: QEMU, found at the other end of the link (the launcher started it as the
/// pair's helper; its pid is what the fault injection signals).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Qemu {
    pid: libc::pid_t,
}

impl Qemu {
    /// QEMU as process `pid`.
    pub(crate) fn new(pid: libc::pid_t) -> Self {
        Self { pid }
    }

    /// Its pid, as the log names it.
    pub(crate) fn pid(&self) -> u32 {
        self.pid as u32
    }

    /// Sends it signal `sig`.
    pub(crate) fn signal(&self, sig: i32) {
        // SAFETY: kill(2) has no memory-safety preconditions; the pid is the link
        // peer's, a process of ours in the same run.
        unsafe {
            libc::kill(self.pid, sig);
        }
    }

    /// Continues it (SIGCONT) `after` from now, from a thread of its own so that the
    /// bridge keeps running while QEMU is stopped.
    pub(crate) fn continue_after(&self, after: Duration) {
        let qemu = *self;
        std::thread::spawn(move || {
            std::thread::sleep(after);
            qemu.signal(libc::SIGCONT);
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_every_fault_kind_with_blanks_and_empty_items() {
        let v = parse(" flip@3, truncate@4 ,drop@5,,drop@5, flip-reply@6, stall@7:250, kill@8")
            .unwrap();
        assert_eq!(
            v,
            vec![
                (3, Fault::Flip),
                (4, Fault::Truncate),
                (5, Fault::Drop),
                (5, Fault::Drop),
                (6, Fault::FlipReply),
                (7, Fault::Stall(250)),
                (8, Fault::Kill),
            ]
        );
        assert_eq!(parse("").unwrap(), vec![]);
    }

    #[test]
    fn refuses_malformed_items_naming_them() {
        for bad in [
            "flip",
            "flip@",
            "flip@x",
            "flip@3:10",
            "stall@3",
            "stall@3:ms",
            "melt@3",
            "kill@-1",
        ] {
            let e = parse(&format!("drop@1,{bad}")).unwrap_err();
            assert_eq!(
                e,
                format!("FLUXPIN_BOARD_FAULTS: {bad:?}: expected flip@K, truncate@K, drop@K, flip-reply@K, stall@K:MS or kill@K"),
                "{bad}"
            );
        }
    }

    #[test]
    fn plan_takes_each_fault_once_by_state_and_class_and_counts_them() {
        let mut p =
            FaultPlan::new(parse("drop@5,drop@5,flip-reply@5,kill@5,stall@6:10,flip@7").unwrap());
        assert_eq!(p.take_frame_fault(4), None);
        assert_eq!(p.take_frame_fault(5), Some(Fault::Drop));
        assert!(p.take_reply_flip(5));
        assert!(!p.take_reply_flip(5));
        assert_eq!(p.take_process_fault(5), Some(Fault::Kill));
        assert_eq!(p.take_process_fault(5), None);
        // The re-send of state 5 is dropped too; then state 5 is clean.
        assert_eq!(p.take_frame_fault(5), Some(Fault::Drop));
        assert_eq!(p.take_frame_fault(5), None);
        // A process fault is not a frame fault and vice versa.
        assert_eq!(p.take_frame_fault(6), None);
        assert_eq!(p.take_process_fault(7), None);
        assert_eq!(p.take_process_fault(6), Some(Fault::Stall(10)));
        assert_eq!(p.take_frame_fault(7), Some(Fault::Flip));
        assert_eq!(p.injected(), 6);
    }

    fn encoded() -> ([u8; frame::MAX_FRAME], usize) {
        let mut out = [0u8; frame::MAX_FRAME];
        let n = frame::encode(Kind::State, 9, 0, &[7u8; frame::STATE_LEN], &mut out).unwrap();
        (out, n)
    }

    fn decode_all(bytes: &[u8]) -> Vec<Result<Kind, frame::FrameError>> {
        let mut d = frame::Deframer::new();
        let mut v = Vec::new();
        for &b in bytes {
            match d.push(b) {
                Ok(Some(n)) => v.push(frame::decode(d.block_mut(n)).map(|f| f.kind)),
                Ok(None) => {}
                Err(e) => v.push(Err(e)),
            }
        }
        v
    }

    #[test]
    fn damage_drops_flips_and_truncates_so_the_receiver_refuses_the_frame() {
        let (mut out, n) = encoded();
        assert_eq!(damage(None, &mut out, n), Some(&encoded().0[..n]));
        assert_eq!(decode_all(&out[..n]), vec![Ok(Kind::State)]);

        let (mut out, n) = encoded();
        assert_eq!(damage(Some(Fault::Drop), &mut out, n), None);

        let (mut out, n) = encoded();
        let flipped = damage(Some(Fault::Flip), &mut out, n).unwrap().to_vec();
        assert_eq!(flipped.len(), n);
        let got = decode_all(&flipped);
        assert!(matches!(got[..], [Err(_)]), "{got:?}");

        let (mut out, n) = encoded();
        let cut = damage(Some(Fault::Truncate), &mut out, n).unwrap().to_vec();
        assert_eq!(cut.len(), n / 2 + 1);
        assert_eq!(
            cut.last(),
            Some(&0),
            "a truncated frame still ends in a delimiter"
        );
        let got = decode_all(&cut);
        assert_eq!(got.len(), 1);
        assert!(got[0].is_err(), "{got:?}");
    }

    #[test]
    fn corrupts_command_blocks_only() {
        let body = [3u8; fsw_core::frame::CommandReply::LEN];
        let mut out = [0u8; frame::MAX_FRAME];
        let n = frame::encode(Kind::Command, 1, 1, &body, &mut out).unwrap();
        let mut block = out[..n - 1].to_vec();
        assert!(corrupt_if_command(&mut block));
        assert!(frame::decode(&mut block).is_err());

        let n = frame::encode(Kind::Tick, 1, 0, &[], &mut out).unwrap();
        let mut block = out[..n - 1].to_vec();
        let before = block.clone();
        assert!(!corrupt_if_command(&mut block));
        assert_eq!(block, before);
    }
}
