//! The launcher every verb builds on; it depends on no verb.
//!
//! - [`error`]: the typed errors of `sil` and their one-line wording;
//! - [`instance`]: fresh instance ids;
//! - [`programs`]: where the child executables are found (honouring
//!   `CARGO_TARGET_DIR`);
//! - [`launch`]: the one launcher: every child process is started there, and a
//!   plant-sim/fsw pair is run by its rules (process group, PDEATHSIG, grace,
//!   timeout, progress);
//! - [`progress`]: the one-line progress display on stderr;
//! - [`board`]: the processor-in-the-loop pieces: the firmware for a scenario, the
//!   board link, QEMU and the `fsw-board` bridge in the fsw's place (`sil run
//!   --fsw-target qemu`, and any verb that flies the board).
//!
//! What a finished run's files say (telemetry, plots, navigation figures) is
//! [`crate::report`]'s.

pub mod board;
pub mod error;
pub mod instance;
pub mod launch;
pub mod programs;
pub mod progress;

use std::path::Path;

/// The file stem of `p` (a scenario's or a run directory's name), `scenario` if none.
pub fn stem(p: &Path) -> String {
    p.file_stem().map_or_else(
        || "scenario".to_string(),
        |s| s.to_string_lossy().into_owned(),
    )
}
