#![no_std]
//! Fluxpin flight core: what flies, on a Linux host and on a microcontroller alike.
//!
//! `no_std`, allocation-free and panic-free (the crate's lints deny unwrap, expect and
//! panic outside tests); it depends on nothing that needs the standard library. A host
//! build of this crate that reaches for `std` fails to compile: `.ci/run` checks it once
//! with `--cfg fluxpin_std_probe` (which adds a function that names `std::`) and requires
//! that error, and once without and requires success.
//!
//! - [`model`]: Eq. 1, Eqs. 4-7, the equilibria (Fig. 4) and mu_bar (Fig. 3);
//! - [`linear`]: the linearization A, B (Eq. 9 / A33) and the paper's errata;
//! - [`lqr`]: the CARE and the gain K (Eqs. 12, 14).
//! - [`design`]: equilibrium -> linearization -> CARE -> K, with the paper's weights.
//! - [`ports`]: the I/O seams (state source, dipole sink, clock, housekeeping sink) and
//!   the fixed-rate cycle a runner or a board flies; [`ports_sim`]: an in-memory plant.
//! - [`nav`]: the navigation filter (EKF on Eqs. 4-7) from bearing and range measurements.
//! - [`ccsds`]: CCSDS telemetry and telecommand packets and their table.
//! - [`frame`]: the board link's frame codec (COBS, CRC-32, fixed little-endian bodies).
//! - [`control`]: the controller, generic over the scalar its law runs in (the only Eq. 10,
//!   clamp and state checks); [`scalar`]: that scalar (f32 or f64) and why the design stays f64.
//! - [`commands`]: ground commands checked and applied to the controller.
//! - [`schedule`]: the on-board schedule of time-tagged commands, and the one entry point
//!   every command takes.
//! - [`manoeuvre`]: re-targeting between equilibria with on-board re-designs.
//! - [`rate`]: rate-group health: a cycle judged against its budget (the Linux real-time
//!   loop's wall clock and the board's measured step alike).
//! - [`safe`]: the SafeHold that is safe at both equilibria (near-hold or capture).
#![deny(missing_docs)]

#[cfg(test)]
extern crate std;

pub mod ccsds;
pub mod commands;
pub mod control;
pub mod design;
pub mod frame;
pub mod linear;
pub mod lqr;
pub mod manoeuvre;
pub mod model;
pub mod nav;
pub mod nav_config;
pub mod ports;
pub mod ports_sim;
pub mod rate;
pub mod safe;
pub mod scalar;
pub mod schedule;

/// The contract types the core speaks (messages, the parameter set), re-exported so that
/// a firmware depends on this crate alone.
pub use interfaces;

/// Only under `--cfg fluxpin_std_probe`: names `std::`, which a `#![no_std]` crate
/// does not have, so this build must fail (checked by `.ci/run`).
#[cfg(fluxpin_std_probe)]
pub fn std_probe_with_std() -> u32 {
    std::process::id()
}
