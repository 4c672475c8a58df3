//! The contract between the Fluxpin processes, and nothing else.
//!
//! - [`params`]: the formation parameter set (Table 1) and its validation;
//! - [`ranges`]: the range table, the allowed range of every numeric scenario key;
//! - [`scenario`] (feature `std`): the scenario file every binary reads;
//! - [`files`] (feature `std`): the files a run leaves (`telemetry.csv`,
//!   `housekeeping.json`, `timing.csv`), one typed definition each;
//! - [`messages`]: the messages ([`PlantState`], [`DipoleCommand`],
//!   [`Housekeeping`]) and the service names built from an instance id;
//! - [`child_args`] (feature `std`): the command line the launcher hands a
//!   child process and the child parses;
//! - `ipc` (feature `ipc`): the iceoryx2 transport helpers both processes use;
//! - [`rt`] (feature `std`): real-time set-up of a loop thread (SCHED_FIFO with
//!   fallback, mlockall, prefaulted stack, timer slack, pinning);
//! - [`writer`] (feature `std`): per-cycle records off the loop thread, to a
//!   writer thread through a bounded, allocation-free queue.
#![cfg_attr(not(any(test, feature = "std")), no_std)]
#![deny(missing_docs)]

#[cfg(feature = "std")]
pub mod files;
pub mod messages;
pub mod params;
pub mod ranges;
#[cfg(feature = "std")]
pub mod scenario;

#[cfg(feature = "std")]
pub mod child_args;
#[cfg(feature = "std")]
pub use child_args::ChildArgs;

#[cfg(feature = "ipc")]
pub mod ipc;
#[cfg(feature = "std")]
pub mod rt;
#[cfg(feature = "std")]
pub mod writer;

pub use messages::names::{
    dipole_cmd_service, events_service, housekeeping_service, plant_state_service,
    validate_instance_id,
};
pub use messages::{
    Channel, CommandAck, CommandKind, DipoleCommand, FswMode, GroundCommand, Housekeeping,
    InstanceIdError, PlantState, RejectCounts, RejectReason, ServiceNameBuf, UnknownModeError,
    INSTANCE_ID_MAX_LEN,
};
pub use params::{check_range, FormationParams, ParamError, Target, MU0_H_M, S_VALIDATED_M};
