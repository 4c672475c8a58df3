//! `sil run --fsw-target qemu`: processor-in-the-loop on an emulated Cortex-M4F.
//!
//! This module owns what sil does for a board run: the `--fsw-target` choice, the checks
//! made before anything is spawned (lockstep only, no gain file, QEMU and Debian's cross
//! toolchain present: one line naming the packages), the firmware built for the
//! scenario's formation (`deploy/embedded/firmware`, cargo's own freshness check: a
//! fresh firmware costs one no-op `cargo build`), and the programs of the run: the usual
//! pair with `fsw-board` (the UART bridge, `fsw/linux/src/board/`) in the fsw's
//! place, and QEMU with the firmware as the pair's helper, both started by the one
//! launcher. QEMU listens on the UART's Unix socket and holds the guest until the
//! bridge connects (`server=on,wait=on`), so the board's first byte is never lost
//! whichever of the two the kernel runs first.
//!
//! Where the firmware goes: `$CARGO_TARGET_DIR/thumbv7em` when set, else
//! `deploy/embedded/firmware/target`; the ELF is copied to
//! `fluxpin-board-<formation hash>.elf` there. `FLUXPIN_BOARD_ELF` set by the user is
//! flown as it is (the board then refuses a scenario of another formation at boot).

use crate::launcher::error::{Error, FileOp, IoContext, Result};
use crate::launcher::launch::{Output, Program};
use fsw_core::frame::transport;
use interfaces::scenario::{RunMode, Scenario};
use std::path::{Path, PathBuf};
use std::process::Command;

/// Where the fsw flies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FswTarget {
    /// The Linux `fsw` process (default).
    #[default]
    Host,
    /// The firmware on QEMU's mps2-an386, through `fsw-board`.
    Qemu,
}

/// The Debian packages the board run needs (the note's apt line).
pub const PACKAGES: &str = "rustc-web cargo-web rust-web-src rust-web-llvm lld-22 qemu-system-arm";

/// Parses a `--fsw-target` value.
pub fn parse_target(v: &str) -> Result<FswTarget> {
    match v {
        "host" => Ok(FswTarget::Host),
        "qemu" => Ok(FswTarget::Qemu),
        other => Err(Error::unknown(
            "run",
            format!("--fsw-target `{other}`"),
            "host, qemu",
        )),
    }
}

/// Takes `--fsw-target X` / `--fsw-target=X` out of a verb's arguments.
pub fn take_fsw_target(rest: &[String]) -> Result<(Vec<String>, FswTarget)> {
    let mut out = Vec::with_capacity(rest.len());
    let mut target = None;
    let mut it = rest.iter();
    while let Some(a) = it.next() {
        let v = if a == "--fsw-target" {
            it.next()
                .ok_or_else(|| Error::missing("run", "the value of --fsw-target", "host or qemu"))?
                .clone()
        } else if let Some(v) = a.strip_prefix("--fsw-target=") {
            v.to_string()
        } else {
            out.push(a.clone());
            continue;
        };
        if target.replace(parse_target(&v)?).is_some() {
            return Err(Error::conflict("run", "--fsw-target", "given twice"));
        }
    }
    Ok((out, target.unwrap_or_default()))
}

/// The firmware's source workspace.
fn firmware_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("embedded/firmware")
}

/// The firmware's target directory (never the host's: another compiler, another target).
pub fn firmware_target_dir() -> PathBuf {
    match std::env::var_os("CARGO_TARGET_DIR") {
        Some(d) if !d.is_empty() => PathBuf::from(d).join("thumbv7em"),
        _ => firmware_dir().join("target"),
    }
}

fn which(name: &str) -> Option<PathBuf> {
    std::env::var_os("PATH").and_then(|p| {
        std::env::split_paths(&p)
            .map(|d| d.join(name))
            .find(|f| f.is_file())
    })
}

fn no_qemu() -> Error {
    Error::failed(
        "--fsw-target qemu",
        "QEMU not found (qemu-system-arm): apt-get install qemu-system-arm",
    )
}

/// What is missing to fly `FLUXPIN_BOARD_ELF` as given: QEMU alone (no toolchain).
fn missing_qemu() -> Option<Error> {
    which("qemu-system-arm").is_none().then(no_qemu)
}

/// What is missing for a board run, as one line naming the packages; None if nothing.
pub fn missing_tools() -> Option<Error> {
    let mut missing = Vec::new();
    if which("qemu-system-arm").is_none() {
        missing.push("qemu-system-arm");
    }
    for (f, what) in [
        ("/usr/bin/cargo", "/usr/bin/cargo"),
        ("/usr/bin/rustc", "/usr/bin/rustc"),
        ("/usr/lib/rustlib/src/rust/library/core", "rust-src"),
        ("/usr/bin/ld.lld-22", "ld.lld-22"),
    ] {
        if !Path::new(f).exists() {
            missing.push(what);
        }
    }
    (!missing.is_empty()).then(|| {
        Error::failed(
            "--fsw-target qemu",
            format!(
                "needs QEMU and Debian's cross toolchain ({} not found): apt-get install {PACKAGES}",
                missing.join(", ")
            ),
        )
    })
}

/// The formation as build.rs reads it: the 11 fields, `{:?}` each (round-trip exact).
fn formation_env(s: &Scenario) -> String {
    let f = &s.formation;
    [
        f.m1_kg,
        f.m2_kg,
        f.delta1_m,
        f.delta2_m,
        f.d0_m,
        f.mu_bar_am2,
        f.damping_n_s_m,
        f.altitude_m,
        f.mu_central_m3_s2,
        f.r_central_m,
        f.s_max_m,
    ]
    .map(|v| format!("{v:?}"))
    .join(",")
}

/// Checks a scenario for a board run (nothing is spawned on error).
pub fn check_scenario(path: &Path, s: &Scenario) -> Result<()> {
    if s.run.mode != RunMode::Lockstep {
        return Err(Error::content(
            path,
            "run.mode",
            "\"realtime\": --fsw-target qemu flies lockstep scenarios only",
        ));
    }
    if s.control.gain_file.is_some() {
        return Err(Error::content(
            path,
            "control.gain_file",
            "the board designs its gains on board; fly this scenario with --fsw-target host",
        ));
    }
    Ok(())
}

/// Precedes the formation hash in the firmware's ELF (written by its build.rs).
const MARK_MAGIC: &[u8; 24] = b"FLUXPIN-FORMATION-HASH::";

/// The formation hash a firmware ELF was built for.
pub fn firmware_formation(elf: &Path) -> Result<u64> {
    let d = std::fs::read(elf).at(elf, FileOp::Read)?;
    let at = d
        .windows(MARK_MAGIC.len())
        .position(|w| w == MARK_MAGIC)
        .ok_or_else(|| {
            Error::content(elf, "", "not a Fluxpin board firmware (no formation mark)")
        })?;
    let h: [u8; 8] = d
        .get(at + MARK_MAGIC.len()..at + MARK_MAGIC.len() + 8)
        .and_then(|h| h.try_into().ok())
        .ok_or_else(|| Error::content(elf, "", "truncated formation mark"))?;
    Ok(u64::from_le_bytes(h))
}

fn check_formation(elf: &Path, s: &Scenario) -> Result<()> {
    let built = firmware_formation(elf)?;
    let want = s.formation.hash();
    if built == want {
        Ok(())
    } else {
        Err(Error::content(
            elf,
            "",
            format!("firmware built for parameter set {built:#018x}, the scenario flies {want:#018x}: unset FLUXPIN_BOARD_ELF to have sil build it for this formation"),
        ))
    }
}

/// The firmware for `s`'s formation: `FLUXPIN_BOARD_ELF` if set, else built (or found
/// fresh) for it. Either way its formation mark must match. Progress goes to stderr;
/// the error is one line.
pub fn firmware_for(s: &Scenario) -> Result<PathBuf> {
    if let Some(p) = std::env::var_os("FLUXPIN_BOARD_ELF").filter(|p| !p.is_empty()) {
        let p = PathBuf::from(p);
        if !p.is_file() {
            return Err(Error::content(
                &p,
                "",
                "no such file (named by FLUXPIN_BOARD_ELF)",
            ));
        }
        if let Some(m) = missing_qemu() {
            return Err(m);
        }
        check_formation(&p, s)?;
        return Ok(p);
    }
    if let Some(m) = missing_tools() {
        return Err(m);
    }
    let src = firmware_dir();
    if !src.join("Cargo.toml").is_file() {
        return Err(Error::failed(
            "--fsw-target qemu",
            format!("the firmware source is not at {}", src.display()),
        ));
    }
    let target = firmware_target_dir();
    let hash = s.formation.hash();
    let log = target.join(format!("build-{hash:016x}.log"));
    std::fs::create_dir_all(&target).at(&target, FileOp::Create)?;
    let logf = std::fs::File::create(&log).at(&log, FileOp::Write)?;
    let logf2 = logf.try_clone().at(&log, FileOp::Write)?;
    eprintln!(
        "sil: firmware for thumbv7em-none-eabihf, formation {hash:#018x} (cargo build, log {})",
        log.display()
    );
    // A build tool run to completion, not a flight child: the launcher's rules (process
    // group, PDEATHSIG, a pair) are for the programs of a run.
    let mut cmd = Command::new("/usr/bin/cargo");
    cmd.current_dir(&src)
        .args([
            "build",
            "--release",
            "--bin",
            "fluxpin-board",
            "--target-dir",
        ])
        .arg(&target)
        .stdout(logf)
        .stderr(logf2);
    // The paper's formation is build.rs's default: leaving the variable unset then keeps
    // the build that .ci/run and the on-target tests made fresh.
    if s.formation == interfaces::FormationParams::default() {
        cmd.env_remove("FLUXPIN_BOARD_FORMATION");
    } else {
        cmd.env("FLUXPIN_BOARD_FORMATION", formation_env(s));
    }
    // The host build's settings must not leak into the cross build (another rustc).
    for v in [
        "CARGO_TARGET_DIR",
        "RUSTC",
        "RUSTDOC",
        "RUSTC_WRAPPER",
        "RUSTFLAGS",
        "CARGO_ENCODED_RUSTFLAGS",
        "CARGO_BUILD_TARGET",
        "CARGO_BUILD_RUSTC",
        "RUSTUP_TOOLCHAIN",
        "CARGO_MAKEFLAGS",
        "MAKEFLAGS",
        "MFLAGS",
    ] {
        cmd.env_remove(v);
    }
    let st = cmd
        .status()
        .map_err(|e| Error::failed("cannot run /usr/bin/cargo", e))?;
    if !st.success() {
        let text = std::fs::read_to_string(&log).unwrap_or_default();
        let last = text
            .lines()
            .rfind(|l| l.starts_with("error"))
            .unwrap_or("see the log");
        return Err(Error::failed(
            "the firmware build",
            format!("{st}: {last}; log {}", log.display()),
        ));
    }
    let built = target.join("thumbv7em-none-eabihf/release/fluxpin-board");
    let elf = target.join(format!("fluxpin-board-{hash:016x}.elf"));
    let tmp = target.join(format!(
        ".fluxpin-board-{hash:016x}.{}.tmp",
        std::process::id()
    ));
    std::fs::copy(&built, &tmp)
        .and_then(|_| std::fs::rename(&tmp, &elf))
        .at(&elf, FileOp::Write)?;
    check_formation(&elf, s)?;
    Ok(elf)
}

/// `fsw-board`, next to the `fsw` that would have flown (or `FLUXPIN_BOARD_BRIDGE_BIN`).
pub fn bridge_exe(fsw_exe: &Path) -> Result<PathBuf> {
    if let Some(p) = std::env::var_os("FLUXPIN_BOARD_BRIDGE_BIN") {
        return Ok(PathBuf::from(p));
    }
    let p = fsw_exe.with_file_name(format!("fsw-board{}", std::env::consts::EXE_SUFFIX));
    if p.is_file() {
        Ok(p)
    } else {
        Err(Error::failed(
            "--fsw-target qemu",
            format!(
                "{} not found: build it with `cargo build --release -p fluxpin-fsw-linux --bin fsw-board`",
                p.display()
            ),
        ))
    }
}

/// How the bridge and the board talk (`FLUXPIN_BOARD_LINK`, read by sil).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BoardLink {
    /// Two FIFOs the firmware opens through semihosting: a whole frame per host syscall
    /// (the default: about 30x faster than QEMU's UART here).
    #[default]
    Semihosting,
    /// The CMSDK UART0 on a QEMU chardev socket, byte by byte, as a real board's serial
    /// line would carry it.
    Uart,
}

impl BoardLink {
    /// Its name in `FLUXPIN_BOARD_LINK` and in housekeeping.json.
    pub fn name(self) -> &'static str {
        match self {
            BoardLink::Semihosting => transport::SEMIHOSTING,
            BoardLink::Uart => transport::UART,
        }
    }

    /// `FLUXPIN_BOARD_LINK` (unset: semihosting); another value is refused by name.
    pub fn from_env() -> Result<Self> {
        match std::env::var("FLUXPIN_BOARD_LINK").ok().as_deref() {
            None | Some("") => Ok(BoardLink::Semihosting),
            Some(v) if v == BoardLink::Semihosting.name() => Ok(BoardLink::Semihosting),
            Some(v) if v == BoardLink::Uart.name() => Ok(BoardLink::Uart),
            Some(other) => Err(Error::unknown(
                "run",
                format!("FLUXPIN_BOARD_LINK `{other}`"),
                "semihosting, uart",
            )),
        }
    }
}

/// QEMU running `elf` for run `instance` and its link, made (QEMU's output to `log`):
/// what a board run and a board replay both start. The caller spawns the program and
/// removes the link after it.
pub fn qemu_on_link(elf: &Path, instance: &str, log: &Path) -> Result<(LinkSetup, Program)> {
    let setup = BoardLink::from_env().and_then(|l| LinkSetup::make(l, instance))?;
    match qemu_program(elf, &setup, log) {
        Ok(q) => Ok((setup, q)),
        Err(e) => {
            setup.remove();
            Err(e)
        }
    }
}

/// Why a board replay stopped: a log or argument it cannot use (exit 2), or it could
/// not run (QEMU missing or failed: exit 3).
#[derive(Debug)]
pub enum ReplayStop {
    /// The log or an argument cannot be used on the board.
    Unusable(String),
    /// QEMU or the firmware is missing, or the board failed.
    CouldNotRun(String),
}

/// Replays `log` on the firmware under QEMU, flying `sc` (the scenario
/// `fsw_linux::replay::scenario_checked` gave for it): the firmware built for its
/// formation when missing or stale, QEMU started on a fresh link as for a run (QEMU's
/// output to `out/board.log`), the cycles fed by `fsw_linux::board`. Returns the board's
/// command of every cycle.
pub fn replay_on_board(
    log: &fsw_linux::flight_log::FlightLog,
    sc: Scenario,
    o: &fsw_linux::replay::Overrides,
    out: &Path,
) -> std::result::Result<Vec<interfaces::DipoleCommand>, ReplayStop> {
    use crate::launcher::launch;
    if o.gains.is_some() || !log.header.gain_text.is_empty() {
        return Err(ReplayStop::Unusable(
            "--fsw-target qemu: the board designs its gains from the scenario; a gain file (--gains, or the run's own) replays on the host only".into(),
        ));
    }
    let elf = firmware_for(&sc).map_err(|e| ReplayStop::CouldNotRun(e.to_string()))?;
    std::fs::create_dir_all(out)
        .map_err(|e| ReplayStop::CouldNotRun(format!("cannot create {}: {e}", out.display())))?;
    let instance = crate::launcher::instance::instance_id_with("replay");
    let (link, qemu) = qemu_on_link(&elf, &instance, &out.join("board.log"))
        .map_err(|e| ReplayStop::CouldNotRun(e.to_string()))?;
    let mut child = match launch::spawn(&qemu) {
        Ok(c) => c,
        Err(e) => {
            link.remove();
            return Err(ReplayStop::CouldNotRun(format!("cannot start QEMU: {e}")));
        }
    };
    let (dir, sock) = match &link {
        LinkSetup::Semihosting { dir } => (Some(dir.as_path()), None),
        LinkSetup::Uart { sock } => (None, Some(sock.as_path())),
    };
    let scenario_path = PathBuf::from(&log.header.scenario_path);
    let r = fsw_linux::board::replay_on_board(log, sc, &scenario_path, &elf, dir, sock);
    // The End frame makes the firmware exit; a board that does not is stopped.
    if child.wait_for(std::time::Duration::from_secs(5)).is_none() {
        child.stop(std::time::Duration::from_secs(1));
    }
    link.remove();
    r.map_err(|f| {
        ReplayStop::CouldNotRun(format!(
            "{} (QEMU's output: {})",
            f.into_message(),
            out.join("board.log").display()
        ))
    })
}

/// The board link of one run, made before QEMU starts and removed after the run.
#[derive(Debug)]
pub enum LinkSetup {
    /// QEMU listens on this Unix socket (UART0's chardev).
    Uart {
        /// The socket path.
        sock: PathBuf,
    },
    /// This directory holds the FIFOs `to-board` and `from-board`, and QEMU's pid file.
    Semihosting {
        /// The directory.
        dir: PathBuf,
    },
}

impl LinkSetup {
    /// Makes the link of run `instance` (its names carry the instance, which carries
    /// sil's pid: what a dead run left is told apart, and replaced here).
    pub fn make(link: BoardLink, instance: &str) -> Result<Self> {
        let base = std::env::temp_dir().join(format!("fluxpin-board-{instance}"));
        match link {
            BoardLink::Uart => {
                let sock = base.with_extension("sock");
                let _ = std::fs::remove_file(&sock);
                Ok(LinkSetup::Uart { sock })
            }
            BoardLink::Semihosting => {
                let _ = std::fs::remove_dir_all(&base);
                std::fs::create_dir_all(&base).at(&base, FileOp::Create)?;
                for name in [transport::TO_BOARD, transport::FROM_BOARD] {
                    mkfifo(&base.join(name))?;
                }
                Ok(LinkSetup::Semihosting { dir: base })
            }
        }
    }

    /// The environment that tells `fsw-board` where the link is.
    pub fn bridge_env(&self) -> (&'static str, &Path) {
        match self {
            LinkSetup::Uart { sock } => (transport::SOCK_ENV, sock),
            LinkSetup::Semihosting { dir } => (transport::LINK_DIR_ENV, dir),
        }
    }

    /// Removes what [`LinkSetup::make`] made.
    pub fn remove(&self) {
        match self {
            LinkSetup::Uart { sock } => {
                let _ = std::fs::remove_file(sock);
            }
            LinkSetup::Semihosting { dir } => {
                let _ = std::fs::remove_dir_all(dir);
            }
        }
    }
}

fn mkfifo(path: &Path) -> Result<()> {
    use std::os::unix::ffi::OsStrExt;
    let c = std::ffi::CString::new(path.as_os_str().as_bytes())
        .map_err(|e| Error::failed(format!("mkfifo {}", path.display()), e))?;
    // SAFETY: mkfifo(3) reads a NUL-terminated path that lives for the call.
    if unsafe { libc::mkfifo(c.as_ptr(), 0o600) } != 0 {
        return Err(Error::file(
            path,
            FileOp::Create,
            std::io::Error::last_os_error(),
        ));
    }
    Ok(())
}

/// A path as one QEMU option value (a comma is doubled), refused when the firmware
/// could not split it out of its semihosting command line (a space).
fn qemu_opt_path(p: &Path) -> Result<String> {
    let s = p.to_str().filter(|s| !s.contains(' ')).ok_or_else(|| {
        Error::value(
            "run",
            "the board link's FIFO path (TMPDIR)",
            p.display().to_string(),
            "UTF-8 without spaces",
        )
    })?;
    Ok(s.replace(',', ",,"))
}

/// QEMU (mps2-an386, Cortex-M4) running `elf` on `link`, `-icount shift=0` (one guest
/// instruction per virtual nanosecond: the CMSDK timer counts instructions), semihosting
/// for the firmware's exit status; both streams to `log`.
///
/// - UART: UART0 is a Unix socket server at the socket that holds the guest until the
///   bridge connects (`server=on,wait=on`).
/// - Semihosting: the command line names the two FIFOs (`fluxpin-board TO FROM`); the
///   firmware's opens wait for the bridge's; QEMU writes its pid to `qemu.pid` beside
///   them (the bridge's fault injection signals it).
pub fn qemu_program(elf: &Path, link: &LinkSetup, log: &Path) -> Result<Program> {
    let qemu = which("qemu-system-arm").ok_or_else(no_qemu)?;
    let mut p = Program::new("qemu", qemu).args([
        "-machine",
        "mps2-an386",
        "-cpu",
        "cortex-m4",
        "-display",
        "none",
        "-monitor",
        "none",
        "-icount",
        "shift=0",
        "-semihosting-config",
    ]);
    match link {
        LinkSetup::Uart { sock } => {
            p = p
                .arg("enable=on,target=native")
                .arg("-chardev")
                .arg(format!(
                    "socket,id=link,path={},server=on,wait=on",
                    sock.display()
                ))
                .args(["-serial", "chardev:link"]);
        }
        LinkSetup::Semihosting { dir } => {
            p = p
                .arg(format!(
                    "enable=on,target=native,arg=fluxpin-board,arg={},arg={}",
                    qemu_opt_path(&dir.join(transport::TO_BOARD))?,
                    qemu_opt_path(&dir.join(transport::FROM_BOARD))?
                ))
                .args(["-serial", "null", "-pidfile"])
                .arg(dir.join(transport::QEMU_PIDFILE));
        }
    }
    Ok(p.arg("-kernel")
        .arg(elf)
        .stdout(Output::Log(log.to_path_buf()))
        .stderr(Output::Log(log.to_path_buf())))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::words as s;

    #[test]
    fn fsw_target_is_taken_out_and_checked() {
        let (rest, t) =
            take_fsw_target(&s(&["a.toml", "--fsw-target", "qemu", "--out", "d"])).unwrap();
        assert_eq!((rest, t), (s(&["a.toml", "--out", "d"]), FswTarget::Qemu));
        assert_eq!(take_fsw_target(&s(&["a.toml"])).unwrap().1, FswTarget::Host);
        assert_eq!(
            take_fsw_target(&s(&["--fsw-target=host"])).unwrap().1,
            FswTarget::Host
        );
        let e = take_fsw_target(&s(&["--fsw-target", "fpga"]))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("unknown --fsw-target `fpga`") && e.contains("host, qemu"),
            "{e}"
        );
        assert!(take_fsw_target(&s(&["--fsw-target"])).is_err());
        assert!(take_fsw_target(&s(&["--fsw-target=qemu", "--fsw-target=host"])).is_err());
    }

    #[test]
    fn the_formation_reaches_build_rs_exactly() {
        let sc = Scenario::default();
        let text = formation_env(&sc);
        let back: Vec<f64> = text.split(',').map(|v| v.parse().unwrap()).collect();
        assert_eq!(back.len(), 11);
        assert_eq!(back[5].to_bits(), sc.formation.mu_bar_am2.to_bits());
        assert_eq!(back[8].to_bits(), sc.formation.mu_central_m3_s2.to_bits());
    }
}
