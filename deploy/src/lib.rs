//! The `sil` launcher: runs `plant-sim` and `fsw` side by side on a fresh
//! instance id, supervises both, and turns the run into files a person reads.
//!
//! Layers (a verb depends on [`core`] and never on another verb):
//! - [`core`]: instance ids, finding the child programs, the one launcher
//!   ([`core::launch`]: every child process is started there), progress,
//!   telemetry reading, the run plots.
//! - one module per verb: [`run`] (`sil run`), [`overlay`] (`sil overlay`),
//!   [`bench`] (`sil bench` and its hidden peer), [`campaign`] (`sil campaign`
//!   and `sil campaign-merge`), [`cmd`] (`sil cmd`), [`ground`] (`sil ground`).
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
