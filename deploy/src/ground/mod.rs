//! `sil ground up | down | status | install`: a local Yamcs for Fluxpin;
//! `sil ground procedure NAME`: one operations procedure against it.
//!
//! This verb owns nothing but the hand-over: it runs `deploy/ground/yamcs-ctl.sh`
//! (`FLUXPIN_YAMCS_CTL` names another copy), which installs Yamcs from PyPI into a venv,
//! renders the instance configuration of `deploy/ground/yamcs/` (UDP TM link, file link
//! for `tm.ccsds`, UDP TC link, the XTCE database) and starts or stops only the server it
//! started. Yamcs is AGPL: it stays a separate server process, never linked. When it
//! cannot start, the script says in one line what is missing (java, python3, pip).
//! A procedure (`deploy/ground/procedures/NAME.py`, written with `deploy/ground/fluxpin_ops.py`)
//! runs under the same venv's python; its exit status is the verb's (0 every step passed,
//! 1 a step failed, named in its report).

use std::path::PathBuf;

/// Usage text.
pub const USAGE: &str = "usage: sil ground up | down | status | install\n       sil ground procedure NAME|FILE.py [--yamcs HOST:PORT] [--instance NAME] [--set NAME=VALUE]...";

/// `sil ground procedure --help`.
const PROCEDURE_HELP: &str =
    "usage: sil ground procedure NAME|FILE.py [--yamcs HOST:PORT] [--instance NAME]
                           [--set NAME=VALUE]...

Runs one operations procedure against a running pair through Yamcs: each step sends
telecommands and waits on their command-history stages, or asserts telemetry with a
deadline, and is printed PASS or FAIL as it ends. Exit 0 when every step passed, 1 at
the first failed step (named in the report), 2 a bad command line.

  NAME             a file of deploy/ground/procedures/ (without .py; - or _ alike)
  FILE.py          any procedure file written with deploy/ground/fluxpin_ops.py
  --yamcs H:P      Yamcs's HTTP address (default 127.0.0.1 and FLUXPIN_YAMCS_HTTP_PORT
                   or 8090: the Yamcs `sil ground up` starts)
  --instance NAME  the Yamcs instance (default fluxpin)
  --set NAME=VALUE one of the procedure's parameters (its --help lists them and their
                   defaults: deploy/ground/yamcs-ctl.sh python FILE.py --help); repeatable
";

fn procedures_dir(script: &std::path::Path) -> PathBuf {
    script
        .parent()
        .map_or_else(|| PathBuf::from("deploy/ground"), PathBuf::from)
        .join("procedures")
}

/// The procedures shipped, by name.
fn shipped(dir: &std::path::Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .map(|d| {
            d.filter_map(|e| e.ok())
                .filter_map(|e| e.file_name().into_string().ok())
                .filter_map(|n| n.strip_suffix(".py").map(str::to_string))
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

/// `sil ground procedure ...`: the exit code.
fn procedure(script: &std::path::Path, args: &[String]) -> i32 {
    let dir = procedures_dir(script);
    if args.iter().any(|a| a == "--help" || a == "-h") {
        print!("{PROCEDURE_HELP}");
        println!("\nShipped ({}):", dir.display());
        for n in shipped(&dir) {
            println!("  {n}");
        }
        return 0;
    }
    let Some((name, rest)) = args.split_first() else {
        eprintln!("sil ground: procedure needs a NAME (sil ground procedure --help lists them)");
        return crate::EXIT_USAGE;
    };
    let opts = match procedure_opts(rest) {
        Ok(o) => o,
        Err(other) => {
            eprintln!("sil ground procedure: unknown or incomplete option `{other}` (try --help)");
            return crate::EXIT_USAGE;
        }
    };
    let file = if name.ends_with(".py") {
        PathBuf::from(name)
    } else {
        dir.join(format!("{}.py", name.replace('-', "_")))
    };
    if !file.is_file() {
        eprintln!(
            "sil ground procedure: no procedure {} (shipped: {})",
            file.display(),
            shipped(&dir).join(", ")
        );
        return crate::EXIT_USAGE;
    }
    match std::process::Command::new("bash")
        .arg(script)
        .arg("python")
        .arg(&file)
        .args(&opts)
        .status()
    {
        Ok(s) => s.code().unwrap_or(crate::EXIT_FAILED),
        Err(e) => {
            eprintln!("sil ground: cannot run bash {}: {e}", script.display());
            crate::EXIT_FAILED
        }
    }
}

/// The options a procedure is run with, as given; `Err` names the first that is unknown
/// or lacks its value. `--set`'s NAME=VALUE is the procedure's to judge (it knows its
/// parameters).
fn procedure_opts(rest: &[String]) -> Result<Vec<String>, String> {
    let mut opts = Vec::new();
    let mut it = rest.iter();
    while let Some(a) = it.next() {
        match (a.as_str(), it.next()) {
            ("--yamcs" | "--instance" | "--set", Some(v)) => {
                opts.push(a.clone());
                opts.push(v.clone());
            }
            (other, _) => return Err(other.to_string()),
        }
    }
    Ok(opts)
}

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
    if let Some(("procedure", rest)) = args.split_first().map(|(v, r)| (v.as_str(), r)) {
        return procedure(&script(), rest);
    }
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

#[cfg(test)]
mod tests {
    use super::procedure_opts;
    use crate::words;

    #[test]
    fn procedure_options_pass_through_and_the_first_bad_one_is_named() {
        let given = words(&["--set", "hold_s=20", "--yamcs", "h:1", "--set", "ahead_s=5"]);
        assert_eq!(procedure_opts(&given), Ok(given.clone()));
        assert_eq!(procedure_opts(&[]), Ok(vec![]));
        assert_eq!(
            procedure_opts(&words(&["--yamcs", "h:1", "--set"])),
            Err("--set".to_string())
        );
        assert_eq!(
            procedure_opts(&words(&["--hold", "20"])),
            Err("--hold".to_string())
        );
    }
}
