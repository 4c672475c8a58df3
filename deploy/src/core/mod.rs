//! The core every verb builds on; it depends on no verb.
//!
//! - [`error`]: the typed errors of `sil` and their one-line wording;
//! - [`instance`]: fresh instance ids;
//! - [`programs`]: where the child executables are found (honouring
//!   `CARGO_TARGET_DIR`);
//! - [`launch`]: the one launcher: every child process is started there, and a
//!   plant-sim/fsw pair is run by its rules (process group, PDEATHSIG, grace,
//!   timeout, progress);
//! - [`progress`]: the one-line progress display on stderr;
//! - [`telemetry`]: reading `telemetry.csv` by header name, column units,
//!   plot decimation;
//! - [`plots`]: `separation.svg` and `dipole.svg` of a run and of an overlay;
//! - [`nav`]: a run's navigation figures (`estimate.csv` against the truth), its
//!   summary keys and plots, for `sil run` and the campaign's judge alike.

pub mod error;
pub mod instance;
pub mod launch;
pub mod nav;
pub mod plots;
pub mod programs;
pub mod progress;
pub mod telemetry;

use std::path::Path;

/// The file stem of `p` (a scenario's or a run directory's name), `scenario` if none.
pub fn stem(p: &Path) -> String {
    p.file_stem().map_or_else(
        || "scenario".to_string(),
        |s| s.to_string_lossy().into_owned(),
    )
}
