//! Where the child executables are found.
//!
//! Order: the env override (`FLUXPIN_PLANT_SIM_BIN`, `FLUXPIN_FSW_BIN`), the
//! directory of the running `sil` (a `cargo build` puts all three side by
//! side), then `$CARGO_TARGET_DIR/release` and `$CARGO_TARGET_DIR/debug`.
//! Never a hard-coded `./target`.

use crate::launcher::error::{Error, Result};
use std::path::{Path, PathBuf};

/// One of the two child programs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Child {
    /// The plant simulator.
    PlantSim,
    /// The flight software runner.
    Fsw,
}

impl Child {
    /// Executable (and display) name.
    pub fn name(self) -> &'static str {
        match self {
            Child::PlantSim => "plant-sim",
            Child::Fsw => "fsw",
        }
    }

    /// The package that builds it.
    pub fn package(self) -> &'static str {
        match self {
            Child::PlantSim => "fluxpin-plant-sim",
            Child::Fsw => "fluxpin-fsw-linux",
        }
    }

    /// The environment variable that overrides the path.
    pub fn env_var(self) -> &'static str {
        match self {
            Child::PlantSim => "FLUXPIN_PLANT_SIM_BIN",
            Child::Fsw => "FLUXPIN_FSW_BIN",
        }
    }
}

/// Finds the executable of `child`; the error names every place looked at.
///
/// Under `cargo run` (which sets `CARGO` and `CARGO_MANIFEST_DIR`), a child that is
/// not built yet is built first with the same profile as `sil`, so that the README's
/// one command works on a fresh clone.
pub fn find(child: Child) -> Result<PathBuf> {
    match find_built(child) {
        Ok(p) => Ok(p),
        // An explicit path is never second-guessed (and tests, which run under cargo
        // holding its build lock, always give one: a nested build would wait forever).
        Err(e) if std::env::var_os(child.env_var()).is_some() => Err(e),
        Err(e) => match build_with_cargo() {
            Some(Ok(())) => find_built(child),
            Some(Err(cause)) => Err(Error::Build {
                first: Box::new(e),
                cause: Box::new(cause),
            }),
            None => Err(e),
        },
    }
}

/// Builds plant-sim and fsw with the cargo that ran us, into the directory `sil` lives in.
fn build_with_cargo() -> Option<Result<()>> {
    let cargo = std::env::var_os("CARGO")?;
    let manifest = PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR")?);
    let exe = std::env::current_exe().ok()?;
    let profile_dir = exe.parent()?;
    let release = profile_dir.file_name().is_some_and(|n| n == "release");
    let target_dir = profile_dir.parent()?;
    eprintln!("sil: building plant-sim and fsw (first run) ...");
    let mut cmd = std::process::Command::new(cargo);
    cmd.current_dir(&manifest)
        .args([
            "build",
            "--bin",
            "plant-sim",
            "--bin",
            "fsw",
            "-p",
            "fluxpin-plant-sim",
            "-p",
            "fluxpin-fsw-linux",
        ])
        .arg("--target-dir")
        .arg(target_dir);
    if release {
        cmd.arg("--release");
    }
    cmd.stderr(std::process::Stdio::piped());
    let mut child = match cmd.spawn() {
        Ok(c) => c,
        Err(e) => return Some(Err(Error::failed("cannot run cargo", e))),
    };
    // Forward cargo's progress, but give up if another cargo holds the build lock (we
    // may be running under `cargo test`, which holds it until we finish: a deadlock).
    if let Some(err) = child.stderr.take() {
        use std::io::BufRead;
        for line in std::io::BufReader::new(err).lines().map_while(Result::ok) {
            if line.contains("Blocking waiting for file lock") {
                let _ = child.kill();
                let _ = child.wait();
                return Some(Err(Error::failed(
                    "another cargo holds the build lock",
                    "run `cargo build --release --workspace` first",
                )));
            }
            eprintln!("{line}");
        }
    }
    Some(match child.wait() {
        Ok(s) if s.success() => Ok(()),
        Ok(s) => Err(Error::failed("cargo build", format!("exited with {s}"))),
        Err(e) => Err(Error::failed("cannot run cargo", e)),
    })
}

fn find_built(child: Child) -> Result<PathBuf> {
    if let Some(v) = std::env::var_os(child.env_var()) {
        let p = PathBuf::from(v);
        return if is_executable(&p) {
            Ok(p)
        } else {
            Err(Error::NotExecutable {
                env_var: child.env_var().into(),
                path: p,
            })
        };
    }
    let mut tried = Vec::new();
    let exe_name = format!("{}{}", child.name(), std::env::consts::EXE_SUFFIX);
    if let Some(dir) = std::env::current_exe()
        .ok()
        .and_then(|p| p.parent().map(Path::to_path_buf))
    {
        tried.push(dir.join(&exe_name));
    }
    if let Some(t) = std::env::var_os("CARGO_TARGET_DIR") {
        let t = PathBuf::from(t);
        tried.push(t.join("release").join(&exe_name));
        tried.push(t.join("debug").join(&exe_name));
    }
    if let Some(p) = tried.iter().find(|p| is_executable(p)) {
        return Ok(p.clone());
    }
    Err(Error::ProgramNotFound {
        program: child.name().into(),
        env_var: child.env_var().into(),
        tried,
        package: child.package().into(),
    })
}

fn is_executable(p: &Path) -> bool {
    use std::os::unix::fs::PermissionsExt;
    std::fs::metadata(p).is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
}
