//! `sil ground up | down | status | install`: a local Yamcs for Fluxpin.
//!
//! This verb owns nothing but the hand-over: it runs `deploy/ground/yamcs-ctl.sh`
//! (`FLUXPIN_YAMCS_CTL` names another copy), which installs Yamcs from PyPI into a venv,
//! renders the instance configuration of `deploy/ground/yamcs/` (UDP TM link, file link
//! for `tm.ccsds`, UDP TC link, the XTCE database) and starts or stops only the server it
//! started. Yamcs is AGPL: it stays a separate server process, never linked. When it
//! cannot start, the script says in one line what is missing (java, python3, pip).

use std::path::PathBuf;

/// Usage text.
pub const USAGE: &str = "usage: sil ground up | down | status | install";

/// The control script: `FLUXPIN_YAMCS_CTL`, else `deploy/ground/yamcs-ctl.sh` under the
/// current directory (a checkout), else the one of the tree sil was built from.
fn script() -> PathBuf {
    if let Some(p) = std::env::var_os("FLUXPIN_YAMCS_CTL") {
        return PathBuf::from(p);
    }
    let here = PathBuf::from("deploy/ground/yamcs-ctl.sh");
    if here.is_file() {
        return here;
    }
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("ground/yamcs-ctl.sh")
}

/// Runs `sil ground`; returns the exit code (the script's: 0 done, 1 failed with one
/// line saying why, 3 `status` of a Yamcs that is not running; 2 a bad command line).
pub fn ground_verb(args: &[String]) -> i32 {
    let verb = match args {
        [v] if matches!(v.as_str(), "up" | "down" | "status" | "install") => v,
        _ => {
            eprintln!("sil ground: {USAGE}");
            return crate::EXIT_USAGE;
        }
    };
    let script = script();
    match std::process::Command::new("bash")
        .arg(&script)
        .arg(verb)
        .status()
    {
        Ok(s) => s.code().unwrap_or(crate::EXIT_FAILED),
        Err(e) => {
            eprintln!("sil ground: cannot run bash {}: {e}", script.display());
            crate::EXIT_FAILED
        }
    }
}
