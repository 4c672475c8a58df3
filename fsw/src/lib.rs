//! Fluxpin flight software core.
//!
//! `no_std` and allocation-free without the `std` feature:
//! - [`model`]: Eq. 1, Eqs. 4-7, the equilibria (Fig. 4) and mu_bar (Fig. 3);
//! - [`linear`]: the linearization A, B (Eq. 9 / A33) and the paper's errata;
//! - [`lqr`]: the CARE and the gain K (Eqs. 12, 14).
//! - [`design`]: equilibrium -> linearization -> CARE -> K, with the paper's weights.
#![cfg_attr(not(any(test, feature = "std")), no_std)]
#![deny(missing_docs)]

pub mod control;
pub mod design;
#[cfg(feature = "std")]
pub mod gainfile;
pub mod linear;
pub mod lqr;
pub mod model;
#[cfg(feature = "std")]
pub mod plot;
#[cfg(feature = "std")]
pub mod runner;
