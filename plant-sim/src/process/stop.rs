//! Why a run loop stopped ([`Stop`]) and how it ended ([`End`]): below the link and
//! the run, which both report through them.

use std::io;
use std::time::Duration;

use runtime::ipc::IpcError;

use crate::error::PlantError;

/// Why a run stopped before its end.
pub(super) enum Stop {
    /// SIGINT or SIGTERM (the signal number).
    Signal(i32),
    /// Lockstep: no command for state `seq` for `waited`.
    PeerTimeout { seq: u64, waited: Duration },
    /// The fsw flies another parameter set.
    ParamMismatch { fsw: u64 },
    /// The transport failed.
    Ipc(IpcError),
    /// Writing telemetry failed.
    Io(io::Error),
}

impl From<IpcError> for Stop {
    fn from(e: IpcError) -> Self {
        Stop::Ipc(e)
    }
}

impl From<io::Error> for Stop {
    fn from(e: io::Error) -> Self {
        Stop::Io(e)
    }
}

/// How a run loop ended.
pub(super) enum End {
    /// All cycles done.
    Complete,
    /// The truth model refused to go on (a result, exit 0).
    Early(PlantError),
    /// Stopped (non-zero exit unless a signal, see [`Stop`]).
    Stopped(Stop),
}

impl End {
    /// How one cycle's result ends the run, `None` when the run goes on: both loops
    /// judge a cycle by this one rule.
    pub(super) fn after(step: Result<Option<PlantError>, Stop>) -> Option<Self> {
        match step {
            Ok(None) => None,
            Ok(Some(e)) => Some(End::Early(e)),
            Err(stop) => Some(End::Stopped(stop)),
        }
    }
}
