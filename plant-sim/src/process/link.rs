//! The fsw at the other end of the link, kept apart from the plant so that a lockstep
//! cycle can wait on the peer (signals, timeouts, re-sends) while it holds the plant.

use std::time::{Duration, Instant};

use interfaces::{DipoleCommand, PlantState};
use runtime::ipc::{IpcError, PlantLink};
use tracing::{info, warn};

use super::stop::Stop;
use super::{END_LINGER, GIVE_UP_TIMEOUTS, SIGNAL_POLL};

/// How often a lingering plant looks whether the fsw has left: the fsw drops its
/// link as its loop ends, and every millisecond here is one the launcher waits.
const LINGER_SLICE: Duration = Duration::from_millis(1);

/// The link to the fsw and what waiting on it needs (apart from the plant, so that a
/// cycle can wait on the peer while it holds the plant).
pub(super) struct Peer {
    pub(super) link: PlantLink,
    /// The last published state (re-sent unchanged while waiting).
    pub(super) msg: PlantState,
    /// `seq` of the next state to publish (one more than the last published).
    pub(super) next_seq: u64,
    pub(super) signal: Option<i32>,
    /// `FLUXPIN_PLANT_WAIT_FOREVER=1`, read once.
    pub(super) wait_forever: bool,
    pub(super) stale_or_unanswered: u64,
    /// `run.lockstep_timeout_s`.
    pub(super) timeout_s: f64,
}

impl Peer {
    /// SIGINT or SIGTERM seen so far (sticky).
    pub(super) fn poll_signal(&mut self) -> Option<i32> {
        use iceoryx2_bb_posix::signal::{NonFatalFetchableSignal, SignalHandler};
        if self.signal.is_none() {
            match SignalHandler::last_signal() {
                Some(NonFatalFetchableSignal::Interrupt) => self.signal = Some(libc::SIGINT),
                Some(NonFatalFetchableSignal::Terminate) => self.signal = Some(libc::SIGTERM),
                _ => {}
            }
        }
        self.signal
    }

    /// Publishes `s`.
    pub(super) fn send(&mut self, s: &PlantState) -> Result<(), IpcError> {
        self.msg = *s;
        self.link.send(&self.msg)?;
        self.next_seq = s.seq + 1;
        Ok(())
    }

    /// Waits for the command answering state `k` (lockstep), re-sending the state
    /// every timeout and giving up after [`GIVE_UP_TIMEOUTS`]; `t_s` is the simulated
    /// time held meanwhile, for the log.
    pub(super) fn wait_command(&mut self, k: u64, t_s: f64) -> Result<DipoleCommand, Stop> {
        let timeout = Duration::from_secs_f64(self.timeout_s);
        let forever = self.wait_forever;
        let first = Instant::now();
        let mut window = first;
        let mut timeouts: u32 = 0;
        loop {
            if let Some(sig) = self.poll_signal() {
                return Err(Stop::Signal(sig));
            }
            let left = timeout.saturating_sub(window.elapsed()).min(SIGNAL_POLL);
            match self.link.recv_matching(left, |c| c.seq == k) {
                Ok(Some(c)) => {
                    if timeouts > 0 {
                        info!(
                            "command for state {k} arrived after {:.3} s: resuming",
                            first.elapsed().as_secs_f64()
                        );
                    }
                    return Ok(c);
                }
                Ok(None) | Err(IpcError::Interrupted { .. }) => {}
                Err(e) => return Err(Stop::Ipc(e)),
            }
            if window.elapsed() < timeout {
                continue;
            }
            timeouts += 1;
            self.stale_or_unanswered += 1;
            let waited = first.elapsed();
            if timeouts == 1 {
                warn!(
                    "no command for state {k} within {} s: fsw dead or slow; holding (simulated time held at t = {t_s} s, state re-sent every {} s)",
                    self.timeout_s, self.timeout_s
                );
            } else if timeouts.is_multiple_of(10) && (forever || timeouts < GIVE_UP_TIMEOUTS) {
                warn!(
                    "still no command for state {k} after {:.1} s ({timeouts} timeouts); holding",
                    waited.as_secs_f64()
                );
            }
            if !forever && timeouts >= GIVE_UP_TIMEOUTS {
                return Err(Stop::PeerTimeout { seq: k, waited });
            }
            // The same state again (not re-measured: noise stays reproducible),
            // so that a restarted fsw gets it.
            self.link.send(&self.msg)?;
            window = Instant::now();
        }
    }

    /// Waits (bounded) for the fsw to leave or to answer the end-of-run state `seq`.
    pub(super) fn linger(&mut self, seq: u64) {
        let limit = END_LINGER.min(Duration::from_secs_f64(self.timeout_s));
        let start = Instant::now();
        while start.elapsed() < limit && self.link.peer_present() && self.poll_signal().is_none() {
            match self.link.recv_matching(LINGER_SLICE, |c| c.seq == seq) {
                Ok(Some(_)) => break,
                Ok(None) | Err(IpcError::Interrupted { .. }) => {}
                Err(_) => break,
            }
        }
    }
}
