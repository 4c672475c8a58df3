//! The launcher's tests: sil's verbs (run, campaign, bench), the one launcher, and the verbs' boundaries.
//!
//! One test binary: each file here is a module (the cold build links the workspace once per
//! binary, not once per file).

mod bench_smoke;
mod campaign;
mod campaign_slurm;
mod layout;
mod one_launcher;
mod sil;
