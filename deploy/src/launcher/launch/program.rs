//! How a child is described ([`Program`]: executable, arguments, environment, where its
//! output goes, its scheduling) and started ([`spawn`]) in a process group of its own
//! with `PR_SET_PDEATHSIG`.

use crate::launcher::programs::Child as Which;
use interfaces::ChildArgs;
use std::ffi::OsString;
use std::fs::{File, OpenOptions};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use super::*;

/// Where a child's stdout or stderr goes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Output {
    /// `/dev/null`.
    Null,
    /// The same stream as `sil`'s.
    Inherit,
    /// A pipe the caller reads ([`GroupChild::take_stdout`], [`GroupChild::take_stderr`]).
    Piped,
    /// A log file, created empty; stdout and stderr naming the same file share it.
    Log(PathBuf),
}

/// Scheduling a child is given before it execs (inherited across `execve`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sched {
    /// As the launcher's own.
    AsLaunched,
    /// `prctl(PR_SET_TIMERSLACK, 1)`: no 50 us default timer slack on its sleeps.
    TimerSlack1ns,
    /// `SCHED_FIFO` at this priority; the spawn fails if the machine refuses it.
    Fifo(i32),
}

/// A program to start: executable, arguments, environment, output and scheduling.
#[derive(Debug, Clone)]
pub struct Program {
    /// Name in messages and in [`Outcome`] (`plant-sim`, `fsw`, `qemu`, ...).
    pub name: String,
    /// The executable.
    pub exe: PathBuf,
    /// The child command line (`--scenario --instance --out ...`), written by
    /// [`ChildArgs::to_command`], for a plant-sim or fsw.
    pub child_args: Option<ChildArgs>,
    /// Further arguments, after [`Program::child_args`].
    pub args: Vec<OsString>,
    /// Environment set (`Some`) or removed (`None`), over `sil`'s own.
    pub env: Vec<(OsString, Option<OsString>)>,
    /// Where stdout goes.
    pub stdout: Output,
    /// Where stderr goes.
    pub stderr: Output,
    /// Scheduling.
    pub sched: Sched,
}

impl Program {
    /// `exe` with no arguments, output to `/dev/null`, called `name` in messages.
    pub fn new(name: impl Into<String>, exe: impl Into<PathBuf>) -> Self {
        Self {
            name: name.into(),
            exe: exe.into(),
            child_args: None,
            args: Vec::new(),
            env: Vec::new(),
            stdout: Output::Null,
            stderr: Output::Null,
            sched: Sched::AsLaunched,
        }
    }

    /// plant-sim or fsw at `exe` with the child command line `args`; both streams
    /// go to `<out>/<name>.log`.
    pub fn child(which: Which, exe: &Path, args: &ChildArgs) -> Self {
        let log = args.out.join(format!("{}.log", which.name()));
        let mut p = Self::new(which.name(), exe);
        p.child_args = Some(args.clone());
        p.stdout = Output::Log(log.clone());
        p.stderr = Output::Log(log);
        p
    }

    /// Adds an argument.
    pub fn arg(mut self, a: impl Into<OsString>) -> Self {
        self.args.push(a.into());
        self
    }

    /// Adds arguments.
    pub fn args<I: IntoIterator<Item = A>, A: Into<OsString>>(mut self, a: I) -> Self {
        self.args.extend(a.into_iter().map(Into::into));
        self
    }

    /// Sets an environment variable.
    pub fn env(mut self, k: impl Into<OsString>, v: impl Into<OsString>) -> Self {
        self.env.push((k.into(), Some(v.into())));
        self
    }

    /// Removes an environment variable.
    pub fn env_remove(mut self, k: impl Into<OsString>) -> Self {
        self.env.push((k.into(), None));
        self
    }

    /// Sets stdout.
    pub fn stdout(mut self, o: Output) -> Self {
        self.stdout = o;
        self
    }

    /// Sets stderr.
    pub fn stderr(mut self, o: Output) -> Self {
        self.stderr = o;
        self
    }

    /// Sets the scheduling.
    pub fn sched(mut self, s: Sched) -> Self {
        self.sched = s;
        self
    }

    /// The log file this program writes, if any (stderr's, else stdout's).
    pub fn log_path(&self) -> Option<&Path> {
        match (&self.stderr, &self.stdout) {
            (Output::Log(p), _) | (_, Output::Log(p)) => Some(p),
            _ => None,
        }
    }
}

pub use crate::launcher::error::LaunchError;

pub(super) fn open_log(path: &Path) -> Result<File, LaunchError> {
    let err = |cause| LaunchError::Log {
        path: path.to_path_buf(),
        cause,
    };
    // Created empty, then appended to: the child and `sil` (forwarding stdout
    // lines) may both write, and neither overwrites the other.
    File::create(path).map_err(err)?;
    OpenOptions::new().append(true).open(path).map_err(err)
}

pub(super) fn stdio(
    o: &Output,
    shared: &mut Option<(PathBuf, File)>,
) -> Result<Stdio, LaunchError> {
    Ok(match o {
        Output::Null => Stdio::null(),
        Output::Inherit => Stdio::inherit(),
        Output::Piped => Stdio::piped(),
        Output::Log(p) => {
            let f = match shared {
                Some((q, f)) if q == p => f.try_clone().map_err(|cause| LaunchError::Log {
                    path: p.clone(),
                    cause,
                })?,
                _ => {
                    let f = open_log(p)?;
                    let keep = f.try_clone().map_err(|cause| LaunchError::Log {
                        path: p.clone(),
                        cause,
                    })?;
                    *shared = Some((p.clone(), keep));
                    f
                }
            };
            Stdio::from(f)
        }
    })
}

/// Starts `p` as the leader of its own process group, with `PR_SET_PDEATHSIG = SIGTERM`.
pub fn spawn(p: &Program) -> Result<GroupChild, LaunchError> {
    let mut cmd: Command = match &p.child_args {
        Some(a) => a.to_command(&p.exe),
        None => Command::new(&p.exe),
    };
    cmd.args(&p.args);
    for (k, v) in &p.env {
        match v {
            Some(v) => cmd.env(k, v),
            None => cmd.env_remove(k),
        };
    }
    let mut shared = None;
    cmd.stdin(Stdio::null())
        .stdout(stdio(&p.stdout, &mut shared)?)
        .stderr(stdio(&p.stderr, &mut shared)?)
        .process_group(0);
    let sched = p.sched;
    // SAFETY: the closure runs between fork and exec and only calls prctl(2) and
    // sched_setscheduler(2), which are async-signal-safe; `param` lives on the
    // child's stack for the call; nothing of the parent's memory is touched.
    unsafe {
        cmd.pre_exec(move || {
            #[cfg(target_os = "linux")]
            libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
            match sched {
                Sched::AsLaunched => {}
                Sched::TimerSlack1ns => {
                    libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong);
                }
                Sched::Fifo(prio) => {
                    let param = libc::sched_param {
                        sched_priority: prio,
                    };
                    if libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) != 0 {
                        return Err(std::io::Error::last_os_error());
                    }
                }
            }
            Ok(())
        });
    }
    let child = cmd.spawn().map_err(|cause| LaunchError::Spawn {
        exe: p.exe.clone(),
        cause,
    })?;
    Ok(GroupChild::new(child))
}
