//! The frozen-image truth: two rigid spacecraft in an inertial frame, flux-pinned
//! by Kordyuk's frozen-image model in 3-D, with the orbit's own perturbations.
//!
//! This module owns a truth richer than the paper's Eqs. 4-7, for the plant to
//! fly the flight software against: it drops, one switch at a time, what the
//! design model assumes (dipole along rho, force through the line of centres,
//! attitudes that never change, the frozen image as strong as the present
//! dipole, a circular orbit about a point mass).
//! - [`pin`]: point-dipole fields and forces in closed form, the mobile and frozen
//!   images, their force and couple;
//! - [`environment`]: central gravity, J2, drag, the initial orbit and the inertial axes;
//! - [`model`]: the 26-element two-rigid-body state, its right-hand side for the
//!   plant's DOP853, the initial state from the paper's equilibrium, the sensors'
//!   (theta1, theta2, rho, u1, u2, u3) and the telemetry quantities;
//! - [`scenario`]: a scenario's `[truth]`, `[environment]` and `[initial]` keys as
//!   this model's configuration;
//! - [`geom`]: vectors, quaternions and frames on plain arrays, through `libm`.
//!
//! With the attitude locked, the frozen dipole commanded and only central gravity,
//! the model flies the paper's trajectories (tested against [`crate::truth`] over
//! 3000 s).
//!
//! ```
//! use interfaces::FormationParams;
//! use plant_sim::frozen_image::{
//!     relative_state, AttitudeOffsets, EnvironmentConfig, FrozenImageConfig, FrozenImageTruth,
//!     STATE_LEN,
//! };
//! use plant_sim::integrator::Integrator;
//! let p = FormationParams::default();
//! let truth = FrozenImageTruth::new(p, &FrozenImageConfig::default(), &EnvironmentConfig::default())?;
//! let mut y = truth.initial_state(
//!     &truth.equilibrium_relative_state(0.6201, &[0.0; 6]),
//!     &AttitudeOffsets { d_att1_rad: [0.0, 0.01, 0.0], ..Default::default() },
//! )?;
//! let mut integ = Integrator::<STATE_LEN>::new(1e-12, 1e-15)?;
//! integ.advance(&mut y, 0.0, 0.1, |_t, y| truth.deriv(y, p.mu_bar_am2))?;
//! let x = relative_state(&y)?; // what the sensors see
//! assert!((x[2] - 0.6201).abs() < 1e-4);
//! # Ok::<(), plant_sim::PlantError>(())
//! ```

pub mod environment;
pub mod geom;
pub mod model;
pub mod pin;
pub mod scenario;
#[cfg(test)]
mod validation;

pub use environment::{DragConfig, Environment, EnvironmentConfig};
pub use model::{
    relative_state, renormalize_quaternions, AttitudeMode, AttitudeOffsets, FrozenDipole,
    FrozenImageConfig, FrozenImageTruth, Outputs, Wrench, STATE_LEN,
};
pub use scenario::from_scenario;
