//! Fluxpin flight software core.
//!
//! `no_std` and allocation-free without the `std` feature:
//! - [`model`]: Eq. 1, Eqs. 4-7, the equilibria (Fig. 4) and mu_bar (Fig. 3);
//! - [`linear`]: the linearization A, B (Eq. 9 / A33) and the paper's errata;
//! - [`lqr`]: the CARE and the gain K (Eqs. 12, 14).
//! - [`design`]: equilibrium -> linearization -> CARE -> K, with the paper's weights.
//! - [`ports`]: the I/O seams (state source, dipole sink, clock, housekeeping sink) and
//!   the fixed-rate cycle a runner or a board flies; [`ports_sim`]: an in-memory plant.
//! - [`nav`]: the navigation filter (EKF on Eqs. 4-7) from bearing and range measurements.
//! - [`ccsds`]: CCSDS telemetry and telecommand packets, their table and the XTCE database.
//! - [`frame`]: the board link's frame codec (COBS, CRC-32, fixed little-endian bodies).
//! - [`control`]: the controller, generic over the scalar its law runs in (the only Eq. 10,
//!   clamp and state checks); [`scalar`]: that scalar (f32 or f64) and why the design stays f64.
#![cfg_attr(not(any(test, feature = "std")), no_std)]
#![deny(missing_docs)]

pub mod ccsds;
pub mod commands;
pub mod control;
pub mod design;
pub mod frame;
#[cfg(feature = "std")]
pub mod gainfile;
#[cfg(feature = "std")]
pub mod ground;
pub mod linear;
pub mod lqr;
pub mod manoeuvre;
pub mod model;
pub mod nav;
#[cfg(feature = "std")]
pub mod plot;
pub mod ports;
#[cfg(feature = "std")]
pub mod ports_ipc;
pub mod ports_sim;
#[cfg(feature = "std")]
pub mod process;
#[cfg(feature = "std")]
pub mod runner;
pub mod scalar;
