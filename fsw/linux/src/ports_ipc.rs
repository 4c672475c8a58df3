//! The [`fsw_core::ports`] traits on the Linux runner's transport (std): iceoryx2's
//! [`FswLink`] as state source and dipole sink, a housekeeping publisher, and
//! CLOCK_MONOTONIC.
//!
//! This module owns the adapters only; the loop, its timeouts, peer-loss
//! handling and reports stay in [`crate::runner`]. With these, the cycle the
//! runner flies and the cycle a board flies are the same
//! [`fsw_core::ports::run_cycle`] over the same [`fsw_core::control::Controller::step`]
//! (`tests/tests/system/embedded_port.rs` checks the commands are identical, bit for bit).
//!
//! ```no_run
//! use std::time::Duration;
//! use fsw_core::control::{Controller, ControllerConfig};
//! use fsw_core::ports::{run_cycle, NoHousekeeping, TickClock};
//! use fsw_linux::ports_ipc::{LinkSink, LockstepSource};
//! use runtime::ipc::{self, FswLink, WaitMode};
//! # fn main() -> Result<(), Box<dyn core::error::Error>> {
//! let cfg = ControllerConfig::paper(Default::default(), fsw_core::design::TargetRoot::Far);
//! let mut ctl = Controller::new(&cfg)?;
//! let node = ipc::node("fluxpin-fsw")?;
//! let link = FswLink::fsw(&node, "sil-1", WaitMode::Event)?;
//! let mut src = LockstepSource::new(&link, Duration::from_secs(2));
//! let mut clock = TickClock::new(cfg.period_ns);
//! for k in 0..100 {
//!     clock.set_tick(k);
//!     let c = run_cycle(&mut ctl, &mut clock, &mut src, &mut LinkSink(&link), &mut NoHousekeeping);
//!     if let Some(f) = c.fault { return Err(f.to_string().into()); }
//! }
//! # Ok(())
//! # }
//! ```

use fsw_core::ports::{Clock, DipoleSink, HousekeepingSink, StateSource};
use interfaces::{DipoleCommand, Housekeeping, PlantState};
use runtime::ipc::{FswLink, IpcError};
use std::time::Duration;

/// Lockstep: the next state in arrival order, waiting at most `timeout` (none: a stale cycle).
pub struct LockstepSource<'a> {
    link: &'a FswLink,
    timeout: Duration,
}

impl<'a> LockstepSource<'a> {
    /// Reads `link`, waiting up to `timeout` per cycle.
    pub fn new(link: &'a FswLink, timeout: Duration) -> Self {
        Self { link, timeout }
    }
}

impl StateSource for LockstepSource<'_> {
    type Error = IpcError;
    fn latest_state(&mut self) -> Result<Option<PlantState>, IpcError> {
        self.link.recv_timeout(self.timeout)
    }
    fn ends_run(&self, e: &IpcError) -> bool {
        matches!(e, IpcError::Interrupted { .. })
    }
}

/// Real time: the newest state since the last cycle, without waiting (older ones are dropped).
pub struct LatestSource<'a>(pub &'a FswLink);

impl StateSource for LatestSource<'_> {
    type Error = IpcError;
    fn latest_state(&mut self) -> Result<Option<PlantState>, IpcError> {
        self.0.try_recv_latest()
    }
    fn ends_run(&self, e: &IpcError) -> bool {
        matches!(e, IpcError::Interrupted { .. })
    }
}

/// Publishes each command on the link.
pub struct LinkSink<'a>(pub &'a FswLink);

impl DipoleSink for LinkSink<'_> {
    type Error = IpcError;
    fn apply(&mut self, cmd: &DipoleCommand) -> Result<(), IpcError> {
        self.0.send(cmd).map(|_| ())
    }
}

/// Why a housekeeping sample was not published.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HousekeepingSendError(pub String);

impl core::fmt::Display for HousekeepingSendError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "housekeeping publish failed: {}", self.0)
    }
}

impl core::error::Error for HousekeepingSendError {}

/// Publishes housekeeping on its iceoryx2 service.
pub struct HousekeepingPublisher(pub runtime::ipc::HousekeepingPublisher);

impl HousekeepingSink for HousekeepingPublisher {
    type Error = HousekeepingSendError;
    fn publish(&mut self, hk: &Housekeeping) -> Result<(), HousekeepingSendError> {
        self.0.send(hk).map_err(HousekeepingSendError)
    }
}

/// CLOCK_MONOTONIC, in ns: the clock the real-time runner and the plant stamp states with.
#[derive(Debug, Clone, Copy, Default)]
pub struct MonotonicClock;

impl Clock for MonotonicClock {
    fn now_ns(&mut self, _: Option<&PlantState>) -> u64 {
        runtime::rt::monotonic_ns()
    }
    fn stopwatch_ns(&mut self) -> Option<u64> {
        Some(runtime::rt::monotonic_ns())
    }
}
