//! The errors of `sil`: typed values that carry what was wrong (the key, the
//! value given and the range or form allowed; or the file and the OS cause),
//! shown to the user as one line.
//!
//! This module owns [`Error`] and its wording. Every fallible function in
//! deploy returns [`Result`]; a verb prints `sil: {error}` and picks its exit
//! code with [`Error::exit_code`] (2 for what the user wrote, 1 for the rest).
//!
//! ```
//! use fluxpin_deploy::launcher::error::Error;
//! let e = Error::value("campaign", "--jobs", "0", ">= 1");
//! assert_eq!(e.to_string(), "campaign: --jobs = 0: allowed >= 1");
//! assert_eq!(e.exit_code(), fluxpin_deploy::EXIT_USAGE);
//! ```

use std::fmt;
use std::path::{Path, PathBuf};

/// A `Result` whose error is [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// What was being done with a file that failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FileOp {
    /// Reading it.
    Read,
    /// Writing it.
    Write,
    /// Creating it (or the directory).
    Create,
}

impl FileOp {
    fn verb(self) -> &'static str {
        match self {
            FileOp::Read => "read",
            FileOp::Write => "write",
            FileOp::Create => "create",
        }
    }
}

/// An error of `sil`, naming what was wrong.
#[derive(Debug)]
#[non_exhaustive]
pub enum Error {
    /// `key = value` refused (an option, a campaign key, a dispersion field).
    Value {
        /// Where: the file or the verb (`t.toml`, `campaign`, `bench`).
        at: String,
        /// The key or option, e.g. `campaign.runs`, `--cycles`.
        key: String,
        /// The value given, as written.
        value: String,
        /// The range or form allowed, e.g. `1 ..= 10000000`, `an integer`.
        allowed: String,
    },
    /// A required key or argument missing.
    Missing {
        /// Where: the file or the verb.
        at: String,
        /// What is missing, e.g. `campaign.runs`, `CAMPAIGN.toml`.
        key: String,
        /// How to give it (usage), may be empty.
        hint: String,
    },
    /// An unknown key, section or option.
    Unknown {
        /// Where: the file or the verb.
        at: String,
        /// The key as given.
        key: String,
        /// What is allowed there.
        allowed: String,
    },
    /// Settings that cannot go together.
    Conflict {
        /// Where: the file or the verb.
        at: String,
        /// What conflicts, e.g. `--shard and --only`.
        what: String,
        /// Why, e.g. `exclude each other`.
        why: String,
    },
    /// A file (or directory) that could not be read, written or created.
    File {
        /// The path.
        path: PathBuf,
        /// What was being done.
        op: FileOp,
        /// The OS error.
        cause: std::io::Error,
    },
    /// A file that was read but does not hold what it must.
    Content {
        /// The path.
        path: PathBuf,
        /// Where in it (`line 3`, `header`, `[base]`), may be empty.
        at: String,
        /// What is wrong.
        what: String,
    },
    /// A scenario refused by its own validation (it names file, section, key, value, range).
    Scenario(interfaces::scenario::ScenarioError),
    /// A child program that is not where it was looked for.
    ProgramNotFound {
        /// The program (`plant-sim`, `fsw`).
        program: String,
        /// The environment variable that names it.
        env_var: String,
        /// Every place looked at.
        tried: Vec<PathBuf>,
        /// The package that builds it.
        package: String,
    },
    /// A child program named by its environment variable is not an executable file.
    NotExecutable {
        /// The environment variable.
        env_var: String,
        /// The path it gave.
        path: PathBuf,
    },
    /// Building the children with cargo failed.
    Build {
        /// The program that was not found first.
        first: Box<Error>,
        /// Why the build failed.
        cause: Box<Error>,
    },
    /// A child could not be started.
    Launch(LaunchError),
    /// A step of a verb failed because of something below it (a run, a transport,
    /// a library): what the step was, and the cause in the lower layer's words.
    Failed {
        /// The step, e.g. `iceoryx2-busy loop`, `fsw_core::control::Controller::new`.
        what: String,
        /// The cause.
        cause: String,
    },
    /// `sil` was interrupted (SIGINT/SIGTERM).
    Interrupted,
    /// An error with the context it happened in (a run index, a file).
    In {
        /// The context, e.g. `run 12`.
        context: String,
        /// The error.
        error: Box<Error>,
    },
}

impl Error {
    /// [`Error::Value`].
    pub fn value(
        at: impl Into<String>,
        key: impl Into<String>,
        value: impl fmt::Display,
        allowed: impl Into<String>,
    ) -> Self {
        Error::Value {
            at: at.into(),
            key: key.into(),
            value: value.to_string(),
            allowed: allowed.into(),
        }
    }

    /// [`Error::Missing`].
    pub fn missing(at: impl Into<String>, key: impl Into<String>, hint: impl Into<String>) -> Self {
        Error::Missing {
            at: at.into(),
            key: key.into(),
            hint: hint.into(),
        }
    }

    /// [`Error::Unknown`].
    pub fn unknown(
        at: impl Into<String>,
        key: impl Into<String>,
        allowed: impl Into<String>,
    ) -> Self {
        Error::Unknown {
            at: at.into(),
            key: key.into(),
            allowed: allowed.into(),
        }
    }

    /// [`Error::Conflict`].
    pub fn conflict(
        at: impl Into<String>,
        what: impl Into<String>,
        why: impl Into<String>,
    ) -> Self {
        Error::Conflict {
            at: at.into(),
            what: what.into(),
            why: why.into(),
        }
    }

    /// [`Error::File`] for `path`.
    pub fn file(path: &Path, op: FileOp, cause: std::io::Error) -> Self {
        Error::File {
            path: path.to_path_buf(),
            op,
            cause,
        }
    }

    /// [`Error::Content`].
    pub fn content(path: &Path, at: impl Into<String>, what: impl fmt::Display) -> Self {
        Error::Content {
            path: path.to_path_buf(),
            at: at.into(),
            what: what.to_string(),
        }
    }

    /// [`Error::Failed`].
    pub fn failed(what: impl Into<String>, cause: impl fmt::Display) -> Self {
        Error::Failed {
            what: what.into(),
            cause: cause.to_string(),
        }
    }

    /// This error in `context`.
    pub fn within(self, context: impl Into<String>) -> Self {
        Error::In {
            context: context.into(),
            error: Box::new(self),
        }
    }

    /// The error inside any [`Error::In`] layers.
    pub fn innermost(&self) -> &Error {
        match self {
            Error::In { error, .. } => error.innermost(),
            e => e,
        }
    }

    /// The exit code: [`crate::EXIT_USAGE`] for what the user wrote (options, files
    /// given), [`crate::EXIT_INTERRUPTED`] after Ctrl-C, [`crate::EXIT_FAILED`] otherwise.
    pub fn exit_code(&self) -> i32 {
        match self.innermost() {
            Error::Value { .. }
            | Error::Missing { .. }
            | Error::Unknown { .. }
            | Error::Conflict { .. }
            | Error::Content { .. }
            | Error::Scenario(_) => crate::EXIT_USAGE,
            Error::Interrupted => crate::EXIT_INTERRUPTED,
            _ => crate::EXIT_FAILED,
        }
    }
}

fn at(f: &mut fmt::Formatter<'_>, at: &str) -> fmt::Result {
    if at.is_empty() {
        Ok(())
    } else {
        write!(f, "{at}: ")
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Value {
                at: a,
                key,
                value,
                allowed,
            } => {
                at(f, a)?;
                write!(f, "{key} = {value}: allowed {allowed}")
            }
            Error::Missing { at: a, key, hint } => {
                at(f, a)?;
                write!(f, "missing {key}")?;
                if !hint.is_empty() {
                    write!(f, " ({hint})")?;
                }
                Ok(())
            }
            Error::Unknown {
                at: a,
                key,
                allowed,
            } => {
                at(f, a)?;
                write!(f, "unknown {key} (allowed: {allowed})")
            }
            Error::Conflict { at: a, what, why } => {
                at(f, a)?;
                write!(f, "{what} {why}")
            }
            Error::File { path, op, cause } => {
                write!(f, "cannot {} {}: {cause}", op.verb(), path.display())
            }
            Error::Content { path, at, what } => {
                let p = path.display().to_string();
                match (p.is_empty(), at.is_empty()) {
                    (true, true) => f.write_str(what),
                    (true, false) => write!(f, "{at}: {what}"),
                    (false, true) => write!(f, "{p}: {what}"),
                    (false, false) => write!(f, "{p} {at}: {what}"),
                }
            }
            Error::Scenario(e) => write!(f, "{e}"),
            Error::ProgramNotFound {
                program,
                env_var,
                tried,
                package,
            } => {
                let list: Vec<String> = tried.iter().map(|p| p.display().to_string()).collect();
                write!(
                    f,
                    "cannot find the {program} executable (looked in: {}; set {env_var} or build it with `cargo build -p {package}`)",
                    if list.is_empty() {
                        "nowhere".to_string()
                    } else {
                        list.join(", ")
                    }
                )
            }
            Error::NotExecutable { env_var, path } => {
                write!(f, "{env_var}={} is not an executable file", path.display())
            }
            Error::Build { first, cause } => write!(f, "{first}; building it failed: {cause}"),
            Error::Launch(e) => write!(f, "cannot start {e}"),
            Error::Failed { what, cause } if what.is_empty() => f.write_str(cause),
            Error::Failed { what, cause } => write!(f, "{what}: {cause}"),
            Error::Interrupted => f.write_str("interrupted"),
            Error::In { context, error } => write!(f, "{context}: {error}"),
        }
    }
}

impl std::error::Error for Error {}

/// A run file that could not be read or written ([`interfaces::files`]); `op` is
/// [`FileOp::Read`] for a format error, the only one reading finds.
impl From<interfaces::files::FileError> for Error {
    fn from(e: interfaces::files::FileError) -> Self {
        match e {
            interfaces::files::FileError::Io { path, error } => Error::File {
                path,
                op: FileOp::Write,
                cause: error,
            },
            interfaces::files::FileError::Format { path, message } => Error::Content {
                path,
                at: String::new(),
                what: message,
            },
            other => Error::failed("run file", other),
        }
    }
}

impl From<interfaces::scenario::ScenarioError> for Error {
    fn from(e: interfaces::scenario::ScenarioError) -> Self {
        Error::Scenario(e)
    }
}

impl From<LaunchError> for Error {
    fn from(e: LaunchError) -> Self {
        Error::Launch(e)
    }
}

/// Adds a path to an I/O result: `std::fs::write(p, t).at(p, FileOp::Write)?`.
pub trait IoContext<T> {
    /// The error as an [`Error::File`] on `path`.
    fn at(self, path: &Path, op: FileOp) -> Result<T>;
}

impl<T> IoContext<T> for std::io::Result<T> {
    fn at(self, path: &Path, op: FileOp) -> Result<T> {
        self.map_err(|e| Error::file(path, op, e))
    }
}

/// A child that could not be started.
#[derive(Debug)]
pub enum LaunchError {
    /// A log file could not be created.
    Log {
        /// The log file.
        path: PathBuf,
        /// The OS error.
        cause: std::io::Error,
    },
    /// The executable could not be started (or its scheduling was refused).
    Spawn {
        /// The executable.
        exe: PathBuf,
        /// The OS error.
        cause: std::io::Error,
    },
}

impl std::fmt::Display for LaunchError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LaunchError::Log { path, cause } => {
                write!(f, "cannot create {}: {cause}", path.display())
            }
            LaunchError::Spawn { exe, cause } => write!(f, "{}: {cause}", exe.display()),
        }
    }
}

impl std::error::Error for LaunchError {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_error_is_one_line_naming_what_was_wrong() {
        let io = || std::io::Error::new(std::io::ErrorKind::NotFound, "No such file or directory");
        let cases = [
            (
                Error::value("t.toml", "campaign.runs", 0, "1 ..= 10000000"),
                "t.toml: campaign.runs = 0: allowed 1 ..= 10000000",
                crate::EXIT_USAGE,
            ),
            (
                Error::missing(
                    "campaign",
                    "CAMPAIGN.toml",
                    "usage: sil campaign CAMPAIGN.toml",
                ),
                "campaign: missing CAMPAIGN.toml (usage: sil campaign CAMPAIGN.toml)",
                crate::EXIT_USAGE,
            ),
            (
                Error::unknown("bench", "option `--frob`", "try `sil help bench`"),
                "bench: unknown option `--frob` (allowed: try `sil help bench`)",
                crate::EXIT_USAGE,
            ),
            (
                Error::file(Path::new("/x/y.csv"), FileOp::Read, io()),
                "cannot read /x/y.csv: No such file or directory",
                crate::EXIT_FAILED,
            ),
            (
                Error::content(Path::new("runs.csv"), "line 3", "7 cells, expected 9"),
                "runs.csv line 3: 7 cells, expected 9",
                crate::EXIT_USAGE,
            ),
            (
                Error::value("", "--only", 9, "0 ..= 3").within("run 4"),
                "run 4: --only = 9: allowed 0 ..= 3",
                crate::EXIT_USAGE,
            ),
        ];
        for (e, text, code) in cases {
            assert_eq!(e.to_string(), text);
            assert_eq!(e.exit_code(), code, "{text}");
            assert!(!e.to_string().contains('\n'));
        }
    }
}
