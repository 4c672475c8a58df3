//! The contract between the Fluxpin processes, and nothing else.
//!
//! - [`params`]: the formation parameter set (Table 1) and its validation;
//! - [`scenario`] (feature `std`): the scenario file every binary reads.
#![cfg_attr(not(any(test, feature = "std")), no_std)]
#![deny(missing_docs)]

pub mod params;
#[cfg(feature = "std")]
pub mod scenario;

pub use params::{FormationParams, ParamError, MU0_H_M, S_VALIDATED_M};
