//! The flight core against the paper and against independent methods: equilibria, gains, the controller's properties, the navigation filter.
//!
//! One test binary: each file here is a module (the cold build links the workspace once per
//! binary, not once per file).

mod controller;
mod equilibria;
mod integral;
mod nav;
mod paper;
mod safe;
