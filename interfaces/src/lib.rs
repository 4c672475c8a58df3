//! The contract between the Fluxpin processes, and nothing else.
//!
//! - [`params`]: the formation parameter set (Table 1) and its validation;
//! - [`error`]: [`ParamError`], a refused value with its key and allowed range;
//! - [`ranges`]: the range table, the allowed range of every numeric scenario key;
//! - [`scenario`] (feature `std`): the scenario file every binary reads;
//! - [`files`] (feature `std`): the files a run leaves (`telemetry.csv`,
//!   `housekeeping.json`, `timing.csv`), one typed definition each;
//! - [`messages`]: the messages ([`PlantState`], [`DipoleCommand`],
//!   [`Housekeeping`]) and the service names built from an instance id;
//! - [`child_args`] (feature `std`): the command line the launcher hands a
//!   child process and the child parses;
//!
//! With feature `ipc` the messages derive iceoryx2's `ZeroCopySend` under their
//! versioned type names; the transport that moves them, the real-time loop threads and
//! the writer thread are the runtime crate's (`fluxpin-runtime`), never this one's.
#![cfg_attr(not(any(test, feature = "std")), no_std)]
#![deny(missing_docs)]

pub mod error;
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
