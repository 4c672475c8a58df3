//! Fluxpin flight software core.
#![cfg_attr(not(any(test, feature = "std")), no_std)]
