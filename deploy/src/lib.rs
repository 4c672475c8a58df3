//! The `sil` launcher: runs `plant-sim` and `fsw` side by side on a fresh
//! instance id, supervises both, and turns the run into files a person reads.
//!
//! Modules:
//! - [`cli`]: the argument parser (verbs `run`, `overlay`, `bench`, `campaign`,
//!   `campaign-merge`, `cmd`).
//! - [`cmd`]: `sil cmd`, one ground command to a running fsw and its acknowledgement.
//! - [`bench`], [`bench_wire`]: `sil bench` and the transports it compares.
//! - [`bins`]: where the child executables are found.
//! - [`campaign`], [`campaign_exec`], [`campaign_results`], [`campaign_plots`]:
//!   `sil campaign` and `sil campaign-merge` (Monte Carlo campaigns).
//! - [`supervise`]: spawning, watching and stopping the two children.
//! - [`progress`]: the one-line progress display on stderr.
//! - [`telemetry`]: reading `telemetry.csv` by header name, column units,
//!   plot decimation.
//! - [`report`]: `summary.json`, `timing.csv` and the stdout summary.
//! - [`plots`]: `separation.svg` and `dipole.svg`, single runs and overlays.
//! - [`run`]: the `run` and `overlay` verbs put together.
//!
//! Output files of one run (in `--out DIR`, default `out/<scenario-stem>`):
//! `telemetry.csv` (written by plant-sim), `housekeeping.json` (fsw),
//! `timing.csv`, `summary.json`, `separation.svg`, `dipole.svg`, and the
//! children's logs `plant-sim.log` and `fsw.log`.

pub mod bench;
pub mod bench_wire;
pub mod bins;
pub mod campaign;
pub mod campaign_exec;
pub mod campaign_plots;
pub mod campaign_results;
pub mod cli;
pub mod cmd;
pub mod plots;
pub mod progress;
pub mod report;
pub mod run;
pub mod supervise;
pub mod telemetry;

/// Schema version of `summary.json` and of the telemetry column contract it describes.
pub const SCHEMA_VERSION: u32 = 1;

/// Exit code for a bad command line or a bad scenario file.
pub const EXIT_USAGE: i32 = 2;
/// Exit code when a child died or an output could not be written.
pub const EXIT_FAILED: i32 = 1;
/// Exit code after Ctrl-C (SIGINT).
pub const EXIT_INTERRUPTED: i32 = 130;
