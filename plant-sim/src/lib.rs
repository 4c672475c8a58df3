//! Fluxpin plant simulator library: the simulated world the flight software flies.
//!
//! - [`truth`]: the paper's nonlinear relative dynamics (Eqs. 4-7 with Eq. 1),
//!   the Jacobi-like energy integral J, the Fig. 4 equilibrium residual;
//! - [`integrator`]: adaptive Dormand-Prince 8(5,3) on fixed-size arrays, landing
//!   exactly on each control tick, no allocation;
//! - [`inertial`]: an independent two-point-mass inertial model to cross-check Eqs. 5-7;
//! - [`frozen_image`]: a richer truth, two rigid bodies flux-pinned by the frozen-image
//!   model in 3-D, with attitude, J2, drag and eccentricity, each switchable;
//! - [`coil`]: the coil driver and electromagnet (ideal or R-L, limits, noise,
//!   quantization, watchdog);
//! - [`disturbance`]: the truth's random relative acceleration, held over each control period;
//! - [`sensor`]: what the FSW reads, with optional seeded noise;
//! - [`plant`]: all of the above on an integer nanosecond clock, one control period at a time;
//! - [`cycle`]: the plant's side of one lockstep cycle (state k out, command k in, row,
//!   integrate), shared by the process, `sil bench` and the in-process tests;
//! - [`rng`]: the seeded generator behind every noise source;
//! - [`error`]: [`PlantError`], returned by everything fallible (nothing panics);
//! - [`equilibria`]: the Fig. 4 roots of the truth model and the run's initial state;
//! - [`process`]: the `plant-sim` process (CLI, lockstep and real-time loops on
//!   iceoryx2, exit codes); `src/main.rs` only calls [`process::main_with_args`].
#![deny(missing_docs)]

pub mod coil;
pub mod cycle;
pub mod disturbance;
pub mod equilibria;
pub mod error;
pub mod frozen_image;
pub mod inertial;
pub mod integrator;
pub mod plant;
pub mod process;
pub mod rng;
pub mod sensor;
pub mod truth;
#[cfg(test)]
mod validation;

pub use error::PlantError;
pub use integrator::{Integrator, Stats};
pub use plant::Plant;
pub use truth::Truth;
