//! The `sil` launcher: runs `plant-sim` and `fsw` side by side on a fresh
//! instance id, supervises both, and turns the run into files a person reads.
//!
//! Layers (a verb depends on [`launcher`] and [`report`] and never on another verb):
//! - [`launcher`]: instance ids, finding the child programs, the one launcher
//!   ([`launcher::launch`]: every child process is started there), the board (QEMU and
//!   its bridge), progress, error text;
//! - [`report`]: reading a run's files (telemetry, the navigation figures) and its plots;
//! - one module per verb: [`run`] (`sil run`), [`overlay`] (`sil overlay`),
//!   [`bench`](mod@bench) (`sil bench` and its hidden peer), [`campaign`] (`sil campaign`
//!   and `sil campaign-merge`), [`cmd`] (`sil cmd`), [`ground`] (`sil ground`),
//!   [`replay`] (`sil replay`).
//! - [`cli`]: the argument parser and the dispatch to the verbs.
//!
//! Output files of one run (in `--out DIR`, default `out/<scenario-stem>`):
//! `telemetry.csv` (written by plant-sim), `housekeeping.json` (fsw),
//! `timing.csv`, `summary.json`, `separation.svg`, `dipole.svg`, and the
//! children's logs `plant-sim.log` and `fsw.log`.
#![deny(missing_docs)]

pub mod bench;
pub mod campaign;
pub mod cli;
pub mod cmd;
pub mod ground;
pub mod launcher;
pub mod overlay;
pub mod replay;
pub mod report;
pub mod run;

/// Schema version of `summary.json` and of the telemetry column contract it describes.
pub const SCHEMA_VERSION: u32 = 1;

/// Exit code for a bad command line or a bad scenario file.
pub const EXIT_USAGE: i32 = 2;
/// Exit code when a child died or an output could not be written.
pub const EXIT_FAILED: i32 = 1;
/// Exit code after Ctrl-C (SIGINT).
pub const EXIT_INTERRUPTED: i32 = 130;

/// Command-line words as the parsers take them (the unit tests' argument lists).
#[cfg(test)]
pub(crate) fn words(a: &[&str]) -> Vec<String> {
    a.iter().map(|s| s.to_string()).collect()
}
