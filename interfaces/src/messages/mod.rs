//! The messages the Fluxpin processes exchange, one file per message.
//!
//! Every message is `#[repr(C)]`, `Copy`, holds only fixed-size fields with
//! their unit in the name, and has a compile-time size assertion: the layout
//! is the contract. With feature `ipc` each type also derives iceoryx2's
//! `ZeroCopySend` with a versioned `type_name`, so a peer built against
//! another layout is refused by iceoryx2 when it opens the service instead of
//! misreading the bytes.
//!
//! - [`PlantState`]: plant -> fsw, the sensed relative state and coil state;
//! - [`DipoleCommand`]: fsw -> plant, the commanded flux-pinning dipole;
//! - [`Housekeeping`]: fsw -> ground, counters and timing (never part of the
//!   reproducible telemetry);
//! - [`GroundCommand`] / [`CommandAck`]: ground -> fsw commands and their answers;
//! - [`names`]: the service names, built from an instance id so that parallel
//!   runs never collide.
//!
//! ```
//! use interfaces::{DipoleCommand, FswMode, PlantState};
//! let s = PlantState { seq: 7, rho_m: 0.65, ..PlantState::default() };
//! let c = DipoleCommand::answering(&s, 0.2212, FswMode::Regulate);
//! assert_eq!(c.seq, s.seq);
//! assert_eq!(c.mode()?, FswMode::Regulate);
//! # Ok::<(), interfaces::UnknownModeError>(())
//! ```

pub mod dipole_command;
pub mod fsw_mode;
pub mod ground_command;
pub mod housekeeping;
pub mod names;
pub mod plant_state;

pub use dipole_command::DipoleCommand;
pub use fsw_mode::{FswMode, UnknownModeError};
pub use ground_command::{CommandAck, CommandKind, GroundCommand, ACK_REASON_LEN};
pub use housekeeping::{Housekeeping, RejectCounts, RejectReason};
pub use names::{
    Channel, InstanceIdError, ServiceNameBuf, INSTANCE_ID_MAX_LEN, SERVICE_NAME_CAPACITY,
};
pub use plant_state::PlantState;
