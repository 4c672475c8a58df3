//! [6] the gain design against scipy's CARE (`deploy/bench/scipy_baseline.py`).

use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use super::*;

/// `deploy/bench/scipy_baseline.py`, next to the sources this binary was built from, or under the cwd.
pub(super) fn script_path() -> Option<PathBuf> {
    [
        Path::new(env!("CARGO_MANIFEST_DIR")).join("bench/scipy_baseline.py"),
        PathBuf::from("deploy/bench/scipy_baseline.py"),
    ]
    .into_iter()
    .find(|p| p.is_file())
}

pub(super) fn python(cx: &mut Ctx) {
    say("\n[6] outside baseline: scipy (deploy/bench/scipy_baseline.py)");
    if !cx.opts.python {
        say("  skipped (--no-python)");
        cx.put("scipy", json!({"skipped": "--no-python"}));
        return;
    }
    let Some(script) = script_path() else {
        say("  skipped: deploy/bench/scipy_baseline.py not found");
        cx.put("scipy", json!({"skipped": "script not found"}));
        return;
    };
    let design_exe = std::env::current_exe()
        .ok()
        .and_then(|p| p.parent().map(|d| d.join("fsw-design")))
        .filter(|p| p.is_file());
    let mut cmd = Command::new("python3");
    cmd.arg(&script).arg("--scenario").arg(&cx.far_path);
    if let Some(d) = &design_exe {
        cmd.arg("--fsw-design").arg(d);
    }
    for (flag, key) in [
        ("--rust-design-us", "design_us_median"),
        ("--rust-care-us", "care_us_median"),
        ("--rust-loop-s", "in_process_loop_s"),
    ] {
        if let Some(v) = cx.json.get(key).and_then(Value::as_f64) {
            cmd.arg(flag).arg(v.to_string());
        }
    }
    cmd.arg("--cycles").arg(cx.cycles.to_string());
    if cx.opts.quick {
        cmd.arg("--quick");
    }
    match cmd.stdin(Stdio::null()).stderr(Stdio::inherit()).output() {
        Ok(o) => {
            let text = String::from_utf8_lossy(&o.stdout);
            for l in text.lines() {
                say(&format!("  | {l}"));
            }
            let last = text
                .lines()
                .last()
                .and_then(|l| serde_json::from_str::<Value>(l).ok());
            cx.put(
                "scipy",
                last.unwrap_or(json!({"skipped": "no JSON from the script"})),
            );
        }
        Err(e) => {
            say(&format!("  skipped: cannot run python3: {e}"));
            cx.put("scipy", json!({"skipped": format!("python3: {e}")}));
        }
    }
}
