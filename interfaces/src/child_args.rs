//! The command line of a child process (`plant-sim`, `fsw`, `fsw-board`): written once, read once.
//!
//! This module owns the arguments the launcher hands a child and the rules by
//! which the child reads them back: `--scenario FILE --instance ID [--out DIR]
//! [--gains FILE]`, each flag at most once, its value as the next argument or
//! inline (`--out=DIR`), `-h`/`--help` anywhere for the usage text. The
//! launcher builds the arguments with [`ChildArgs::to_args`] or
//! [`ChildArgs::to_command`]; every child parses them with
//! [`ChildArgs::parse`], so a launcher and a child can never disagree on a
//! flag.
//!
//! ```
//! use interfaces::child_args::{ChildArgs, Parsed};
//! let a = ChildArgs::new("far.toml", "sil-1", "out/far");
//! let back = ChildArgs::parse(a.to_args())?;
//! assert_eq!(back, Parsed::Run(a));
//! # Ok::<(), interfaces::child_args::ChildArgsError>(())
//! ```

use crate::messages::names::{validate_instance_id, InstanceIdError};
use std::ffi::{OsStr, OsString};
use std::fmt;
use std::path::PathBuf;

/// The usage line shared by both children (the fsw alone reads `--gains`).
pub const USAGE: &str = "--scenario FILE --instance ID [--out DIR] [--gains FILE]";

/// The flags of a child's command line.
pub const FLAGS: [&str; 4] = ["--scenario", "--instance", "--out", "--gains"];

/// What a child is started with.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChildArgs {
    /// The scenario TOML file (`--scenario`).
    pub scenario: PathBuf,
    /// The instance id naming the IPC services (`--instance`), valid per
    /// [`validate_instance_id`].
    pub instance: String,
    /// The output directory (`--out`, default `.`).
    pub out: PathBuf,
    /// A gain file overriding the scenario's (`--gains`, fsw only).
    pub gains: Option<PathBuf>,
}

/// The outcome of parsing a child's command line.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Parsed {
    /// Run with these arguments.
    Run(ChildArgs),
    /// `-h` or `--help`: print the usage and exit 0.
    Help,
}

/// A command line a child refuses, naming the argument.
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum ChildArgsError {
    /// An argument that is not one of [`FLAGS`].
    Unknown {
        /// The argument as given.
        arg: String,
    },
    /// A flag at the end of the line, without its value.
    MissingValue {
        /// The flag.
        flag: &'static str,
    },
    /// A required flag that was not given.
    Required {
        /// The flag.
        flag: &'static str,
    },
    /// A flag given twice.
    Twice {
        /// The flag.
        flag: &'static str,
    },
    /// `--instance` is not valid UTF-8.
    NotUtf8 {
        /// The flag.
        flag: &'static str,
        /// The value, lossily decoded.
        value: String,
    },
    /// `--instance` is not a valid instance id.
    Instance {
        /// The id as given.
        value: String,
        /// What is wrong with it.
        error: InstanceIdError,
    },
}

impl fmt::Display for ChildArgsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ChildArgsError::Unknown { arg } => write!(f, "unknown argument {arg:?}"),
            ChildArgsError::MissingValue { flag } => write!(f, "{flag} needs a value"),
            ChildArgsError::Required { flag } => write!(f, "{flag} is required"),
            ChildArgsError::Twice { flag } => write!(f, "{flag} given twice"),
            ChildArgsError::NotUtf8 { flag, value } => {
                write!(f, "{flag} {value:?} is not valid UTF-8")
            }
            ChildArgsError::Instance { value, error } => {
                write!(f, "--instance {value:?}: {error}")
            }
        }
    }
}

impl std::error::Error for ChildArgsError {}

impl ChildArgs {
    /// Arguments for a run of `scenario` on `instance`, writing into `out`, without gains.
    pub fn new(
        scenario: impl Into<PathBuf>,
        instance: impl Into<String>,
        out: impl Into<PathBuf>,
    ) -> Self {
        Self {
            scenario: scenario.into(),
            instance: instance.into(),
            out: out.into(),
            gains: None,
        }
    }

    /// The same arguments with `--gains FILE`.
    pub fn with_gains(mut self, gains: impl Into<PathBuf>) -> Self {
        self.gains = Some(gains.into());
        self
    }

    /// The argument vector (without the program name), in [`FLAGS`] order.
    pub fn to_args(&self) -> Vec<OsString> {
        let mut v: Vec<OsString> = vec![
            "--scenario".into(),
            self.scenario.clone().into(),
            "--instance".into(),
            self.instance.clone().into(),
            "--out".into(),
            self.out.clone().into(),
        ];
        if let Some(g) = &self.gains {
            v.push("--gains".into());
            v.push(g.clone().into());
        }
        v
    }

    /// `program` with these arguments; the caller adds what else the process needs
    /// (stdio, environment, process group).
    pub fn to_command(&self, program: impl AsRef<OsStr>) -> std::process::Command {
        let mut c = std::process::Command::new(program);
        c.args(self.to_args());
        c
    }

    /// Parses a child's arguments (without the program name).
    pub fn parse<I, A>(args: I) -> Result<Parsed, ChildArgsError>
    where
        I: IntoIterator<Item = A>,
        A: Into<OsString>,
    {
        let mut slots: [Option<OsString>; 4] = Default::default();
        let mut it = args.into_iter().map(Into::into);
        while let Some(arg) = it.next() {
            let text = arg.to_string_lossy().into_owned();
            if text == "-h" || text == "--help" {
                return Ok(Parsed::Help);
            }
            let (key, inline) = match text.split_once('=') {
                Some((k, v)) if k.starts_with("--") => (k.to_owned(), Some(OsString::from(v))),
                _ => (text.clone(), None),
            };
            let Some(i) = FLAGS.iter().position(|f| *f == key) else {
                return Err(ChildArgsError::Unknown { arg: text });
            };
            let flag = FLAGS[i];
            let value = match inline {
                Some(v) => v,
                None => it.next().ok_or(ChildArgsError::MissingValue { flag })?,
            };
            if slots[i].replace(value).is_some() {
                return Err(ChildArgsError::Twice { flag });
            }
        }
        let [scenario, instance, out, gains] = slots;
        let scenario = scenario.ok_or(ChildArgsError::Required { flag: "--scenario" })?;
        let instance = instance
            .ok_or(ChildArgsError::Required { flag: "--instance" })?
            .into_string()
            .map_err(|v| ChildArgsError::NotUtf8 {
                flag: "--instance",
                value: v.to_string_lossy().into_owned(),
            })?;
        validate_instance_id(&instance).map_err(|error| ChildArgsError::Instance {
            value: instance.clone(),
            error,
        })?;
        Ok(Parsed::Run(Self {
            scenario: scenario.into(),
            instance,
            out: out.map_or_else(|| PathBuf::from("."), PathBuf::from),
            gains: gains.map(PathBuf::from),
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(args: &[&str]) -> Result<Parsed, ChildArgsError> {
        ChildArgs::parse(args.iter().copied())
    }

    #[test]
    fn what_the_launcher_writes_the_child_reads() {
        let a = ChildArgs::new("a b.toml", "sil-1_x", "out dir").with_gains("g.toml");
        assert_eq!(ChildArgs::parse(a.to_args()), Ok(Parsed::Run(a.clone())));
        let c = a.to_command("/bin/true");
        let args: Vec<&OsStr> = c.get_args().collect();
        assert_eq!(
            args,
            a.to_args()
                .iter()
                .map(OsString::as_os_str)
                .collect::<Vec<_>>()
        );
        assert_eq!(args[0], "--scenario");
    }

    #[test]
    fn inline_values_defaults_and_help() {
        assert_eq!(
            p(&["--instance=i", "--scenario=s.toml"]),
            Ok(Parsed::Run(ChildArgs::new("s.toml", "i", ".")))
        );
        assert_eq!(p(&["--scenario", "s", "--help"]), Ok(Parsed::Help));
        assert_eq!(p(&["-h"]), Ok(Parsed::Help));
    }

    #[test]
    fn refusals_name_the_argument() {
        let cases: [(&[&str], ChildArgsError); 6] = [
            (
                &["--speed", "2"],
                ChildArgsError::Unknown {
                    arg: "--speed".into(),
                },
            ),
            (
                &["--scenario"],
                ChildArgsError::MissingValue { flag: "--scenario" },
            ),
            (
                &["--instance", "i"],
                ChildArgsError::Required { flag: "--scenario" },
            ),
            (
                &["--scenario", "s"],
                ChildArgsError::Required { flag: "--instance" },
            ),
            (
                &[
                    "--out",
                    "a",
                    "--out=b",
                    "--scenario",
                    "s",
                    "--instance",
                    "i",
                ],
                ChildArgsError::Twice { flag: "--out" },
            ),
            (
                &["--scenario", "s", "--instance", "a/b"],
                ChildArgsError::Instance {
                    value: "a/b".into(),
                    error: InstanceIdError::InvalidChar {
                        index: 1,
                        byte: b'/',
                    },
                },
            ),
        ];
        for (args, want) in cases {
            let e = p(args).unwrap_err();
            assert_eq!(e, want, "{args:?}");
            let line = e.to_string();
            assert!(!line.contains('\n'), "{line}");
        }
    }
}
