//! The files a run leaves behind, one typed definition each, shared by the
//! program that writes a file and every program that reads it.
//!
//! - [`telemetry`]: `telemetry.csv`, the plant's reproducible per-cycle record
//!   (written by plant-sim, read by `sil`, the campaign and the tests);
//! - [`housekeeping`]: `housekeeping.json`, the fsw's counters at the end of a run
//!   (written by fsw, read by `sil`, the bench and the tests);
//! - [`estimate`]: `estimate.csv`, the fsw's navigation estimate per control cycle
//!   (written by fsw with `[nav] filter = "kalman"`, read by `sil` and the tests);
//! - [`timing`]: `timing.csv`, wall-clock figures: the fsw's per-cycle rows and the
//!   summary figures of the fsw and of the launcher, in one table;
//! - [`text`]: how their numbers become text (`{}`'s bytes, made fast).
//!
//! Column names and JSON keys are contracts relied on outside the repo: they are
//! kept exactly; new ones are added, never renamed.

pub mod estimate;
pub mod housekeeping;
pub mod telemetry;
pub mod text;
pub mod timing;

/// A file of a run that could not be read, parsed or written; names the file.
#[derive(Debug)]
#[non_exhaustive]
pub enum FileError {
    /// Reading or writing failed.
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// What the system said.
        error: std::io::Error,
    },
    /// The file's content does not follow its contract.
    Format {
        /// The file.
        path: std::path::PathBuf,
        /// What was wrong (names the line, column or key).
        message: String,
    },
}

impl core::fmt::Display for FileError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            FileError::Io { path, error } => write!(f, "{}: {error}", path.display()),
            FileError::Format { path, message } => write!(f, "{}: {message}", path.display()),
        }
    }
}

impl std::error::Error for FileError {}
