//! `sil overlay RUN_DIR... --out DIR`: finished runs drawn over each other, one
//! curve per run labelled by the scenario name in its `summary.json`.
//!
//! This module owns reading a finished run back (its summary and telemetry)
//! for an overlay; the plots themselves are [`crate::report::plots`].

use crate::launcher::stem;
use crate::report::plots::{self, RunCurves};
use crate::report::telemetry::Telemetry;
use crate::{EXIT_FAILED, EXIT_USAGE};
use std::path::{Path, PathBuf};

/// `sil overlay`: returns the exit code.
pub fn overlay_verb(runs: &[PathBuf], out: &Path) -> i32 {
    let mut curves = Vec::new();
    for dir in runs {
        let sp = dir.join("summary.json");
        let summary: serde_json::Value = match std::fs::read_to_string(&sp)
            .map_err(|e| e.to_string())
            .and_then(|t| serde_json::from_str(&t).map_err(|e| e.to_string()))
        {
            Ok(v) => v,
            Err(e) => {
                eprintln!(
                    "sil: overlay: {} is not a finished run ({}: {e})",
                    dir.display(),
                    sp.display()
                );
                return EXIT_USAGE;
            }
        };
        let tel = match Telemetry::read(&dir.join("telemetry.csv")) {
            Ok(t) => t,
            Err(e) => {
                eprintln!("sil: overlay: {e}");
                return EXIT_FAILED;
            }
        };
        let name = summary
            .get("scenario_name")
            .and_then(|v| v.as_str())
            .map_or_else(|| stem(dir), str::to_string);
        let f = |k: &str| summary.get(k).and_then(|v| v.as_f64()).unwrap_or(f64::NAN);
        curves.push(RunCurves::new(&name, &tel, f("rho0_m"), f("mu_bar_am2")));
    }
    if let Err(e) = std::fs::create_dir_all(out) {
        eprintln!("sil: overlay: cannot create {}: {e}", out.display());
        return EXIT_FAILED;
    }
    if let Err(e) = plots::draw_overlay(out, &curves) {
        eprintln!("sil: overlay: {e}");
        return EXIT_FAILED;
    }
    println!(
        "overlay of {} runs: {} and {}",
        curves.len(),
        out.join("separation.svg").display(),
        out.join("dipole.svg").display()
    );
    0
}
