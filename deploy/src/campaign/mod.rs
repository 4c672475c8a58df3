//! Monte Carlo campaigns: `sil campaign` and `sil campaign-merge`.
//!
//! This module owns the two verbs (and the report they print); each part of a
//! campaign lives in its own module:
//! - [`rng`]: SplitMix64, run seeds and key streams (Seeds below);
//! - [`dist`]: the distributions and their parsing;
//! - [`keys`]: which keys may be dispersed and where each one is written;
//! - [`file`](mod@file): the campaign file, its base scenario, and drawing one run;
//! - [`shard`]: `--shard K/N`;
//! - [`args`]: the command lines of `sil campaign` and `sil campaign-merge`;
//! - [`exec`]: running the pairs through the launcher on a worker pool;
//! - [`judge`]: the outcome of one run from its telemetry;
//! - [`rows`], [`results`], [`plots`]: runs.csv, summary.json and campaign.json
//!   (and the merge of shards), the SVG plots.
//!
//! # The campaign file
//!
//! ```toml
//! [campaign]
//! name = "far-200"                 # optional; default: the file stem
//! runs = 200                       # N: run indices 0 ..= N-1
//! master_seed = 20261213           # one seed for the whole campaign
//! base = "../scenarios/far-controlled.toml"  # optional base scenario, relative to this file
//! wall_timeout_s = 120.0           # a run still going after this (wall clock) is a "timeout"
//! keep = "failed"                  # run directories kept: "none" | "failed" | "all"
//!
//! [success]                        # optional; these are the defaults
//! settle_band_m = 1.0e-3           # |rho - rho_target| band
//! settle_window_s = 1000.0         # ... held for at least the last this-many seconds
//!
//! [base.run]                       # optional inline scenario sections, merged key by key
//! duration_s = 3000.0              # over the base file (or the whole base without one)
//!
//! [dispersions]                    # one entry per scenario key, in the key's own units
//! "initial.d_rho_m" = { dist = "uniform", min = -0.003, max = 0.003 }
//! "formation.d0_m"  = { dist = "normal", mean = 0.02, sd = 0.001 }
//! "formation.m1_kg" = { dist = "truncated_normal", mean = 100.0, sd = 2.5, min = 95.0, max = 105.0 }
//! ```
//!
//! Keys may be quoted (`"formation.d0_m"`) or dotted (`formation.d0_m`, which
//! TOML nests; both read the same). Three distributions: `uniform` (`min <
//! max`), `normal` (`sd > 0`) and `truncated_normal` (a normal conditioned on
//! `min ..= max`, drawn by rejection).
//!
//! **Dispersions reach the truth only.** The fsw keeps the nominal design, as
//! it would in flight:
//! - `formation.X` for X in m1_kg, m2_kg, delta1_m, delta2_m, d0_m,
//!   damping_n_s_m, altitude_m is written to the run's `[truth]` section
//!   (`truth.X` is accepted as the same key); the run's `[formation]` stays
//!   nominal, so the fsw designs its gains for the nominal formation and the
//!   plant flies the dispersed one.
//! - `initial.*` (offsets from the nominal target), `coil.*` (numeric keys) and
//!   `sensor.*` are plant-only already and are written as they are.
//! - Everything else is refused with a reason: `formation.mu_bar_am2` and
//!   `formation.s_max_m` and the planet constants are part of the fsw's design,
//!   `[control]` is the fsw, `[run]` and `[plant]` are not dispersions.
//!
//! # Seeds
//!
//! With `mix` the SplitMix64 finalizer and `G = 0x9E3779B97F4A7C15`:
//! - run `i`'s seed is [`run_seed`]`(master, i) = mix(master + (i + 1) G) >> 1`,
//!   the (i+1)-th output of SplitMix64 started at `master`, shifted to 63 bits
//!   so that it is a TOML integer; it is the run's `run.seed` (the plant's
//!   sensor and coil noise);
//! - the value of dispersion `key` in run `i` comes from its own SplitMix64
//!   stream started at `mix(run_seed ^ fnv1a64(key))` ([`key_stream_seed`]),
//!   so adding a dispersion never changes the draws of the others, and any run
//!   is re-drawn from (master, index) alone: `sil campaign FILE --only INDEX`
//!   reproduces run INDEX of the full campaign bit for bit (lockstep runs are
//!   deterministic). Normal draws use Box-Muller through the pure-Rust `libm`,
//!   so every machine of a sharded campaign draws the same bits.
//!
//! # Sharding
//!
//! `--shard K/N` (0 <= K < N) runs the indices `i` with `i % N == K`;
//! `sil campaign-merge DIR... --out DIR` joins shard directories into the
//! runs.csv and summary.json the unsharded campaign writes, byte for byte.
//! `deploy/slurm/` runs one shard per Slurm array task and merges after them.
//!
//! ```
//! use fluxpin_deploy::campaign::{run_seed, Campaign};
//! let text = r#"
//! [campaign]
//! runs = 4
//! master_seed = 7
//! [dispersions]
//! formation.d0_m = { dist = "uniform", min = 0.018, max = 0.022 }
//! "#;
//! let c = Campaign::from_str(text, std::path::Path::new("inline.toml"))?;
//! let run = c.draw(3)?;
//! assert_eq!(run.seed, run_seed(7, 3));
//! assert!((0.018..=0.022).contains(&run.values[0]));
//! assert_eq!(run.scenario.truth.d0_m, Some(run.values[0]));
//! assert_eq!(run.scenario.formation.d0_m, 0.02); // the fsw keeps the nominal design
//! # Ok::<(), fluxpin_deploy::launcher::error::Error>(())
//! ```

pub mod args;
pub mod dist;
pub mod exec;
pub mod file;
pub mod inproc;
pub mod judge;
pub mod keys;
pub mod plots;
pub mod results;
pub mod rng;
pub mod rows;
pub mod shard;

pub use args::{parse_campaign_args, parse_merge_args, CampaignArgs};
pub use dist::Dist;
pub use file::{Campaign, DrawnRun, Keep, Success};
pub use keys::{target_of, Dispersion, TRUTH_KEYS};
pub use rng::{fnv1a64, key_stream_seed, mix, run_seed, SplitMix64, GAMMA};
pub use shard::Shard;

use crate::launcher::error::Error;
use std::path::{Path, PathBuf};

/// Result files of a campaign directory that a new campaign replaces.
const RESULT_FILES: [&str; 4] = ["runs.csv", "summary.json", "campaign.json", "timing.json"];

fn clear_results(out: &Path) {
    for f in RESULT_FILES {
        let _ = std::fs::remove_file(out.join(f));
    }
    let _ = std::fs::remove_dir_all(out.join("runs"));
    if let Ok(rd) = std::fs::read_dir(out) {
        for e in rd.flatten() {
            let n = e.file_name().to_string_lossy().into_owned();
            if n.ends_with(".svg") && (n.starts_with("hist_") || n.starts_with("vs_")) {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
}

/// The short stdout report of a summary.
pub fn report_text(s: &serde_json::Value, out: &Path) -> String {
    let ok = &s["success"];
    let pct = |v: &serde_json::Value| {
        v.as_f64()
            .map_or("n/a".into(), |x| format!("{:.1} %", 100.0 * x))
    };
    let mut t = format!(
        "campaign {}: {} of {} runs ok: {} (95 % Wilson {} .. {})\n",
        s["campaign"]["name"].as_str().unwrap_or("?"),
        ok["count"],
        s["runs_recorded"],
        pct(&ok["rate"]),
        pct(&ok["wilson_95"]["lo"]),
        pct(&ok["wilson_95"]["hi"]),
    );
    if let Some(o) = s["outcomes"].as_object() {
        let parts: Vec<String> = o.iter().map(|(k, v)| format!("{k} {v}")).collect();
        t.push_str(&format!("  outcomes             {}\n", parts.join(", ")));
    }
    let off = &s["steady_offsets_all_runs"]["abs_final_minus_target_m"];
    t.push_str(&format!(
        "  |rho_end - target|   p50 {} m, p95 {} m, max {} m\n",
        off["p50"], off["p95"], off["max"]
    ));
    t.push_str(&format!("  output               {}\n", out.display()));
    t
}

/// `sil campaign`: returns the exit code (0 when the campaign ran, whatever its runs did).
pub fn campaign_verb(a: &CampaignArgs) -> i32 {
    let c = match Campaign::from_file(&a.file) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("sil: {e}");
            return crate::EXIT_USAGE;
        }
    };
    let (indices, scope): (Vec<u64>, String) = match (a.only, a.shard) {
        (Some(i), _) if i >= c.runs => {
            eprintln!(
                "sil: campaign: --only {i}: the campaign has runs 0 ..= {}",
                c.runs - 1
            );
            return crate::EXIT_USAGE;
        }
        (Some(i), _) => (vec![i], format!("only {i}")),
        (None, Some(s)) => (
            (0..c.runs).filter(|i| s.owns(*i)).collect(),
            format!("shard {}/{}", s.k, s.n),
        ),
        (None, None) => ((0..c.runs).collect(), "all".into()),
    };
    let keep = if a.only.is_some() { Keep::All } else { c.keep };
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| Path::new("out").join(&c.name));
    if let Err(e) = std::fs::create_dir_all(&out) {
        eprintln!("sil: campaign: cannot create {}: {e}", out.display());
        return crate::EXIT_FAILED;
    }
    clear_results(&out);
    let exes = match exec::Exes::find() {
        Ok(x) => x,
        Err(e) => {
            eprintln!("sil: {e}");
            return crate::EXIT_FAILED;
        }
    };
    let jobs = a
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    eprintln!(
        "sil: campaign {} ({}): {} runs on {jobs} workers into {}",
        c.name,
        scope,
        indices.len(),
        out.display()
    );
    let started = std::time::Instant::now();
    let mut rows = match exec::run_all(&c, &exes, &indices, &out, jobs, keep, a.flight) {
        Ok(r) => r,
        Err(e) if matches!(e.innermost(), Error::Interrupted) => {
            eprintln!("sil: campaign interrupted; no results written");
            return crate::EXIT_INTERRUPTED;
        }
        Err(e) => {
            eprintln!("sil: campaign: {e}");
            return crate::EXIT_FAILED;
        }
    };
    let wall_s = started.elapsed().as_secs_f64();
    // The summary is made from meta as campaign.json holds it, exactly as a merge does.
    let meta: serde_json::Value =
        match serde_json::to_string(&c.meta()).and_then(|t| serde_json::from_str(&t)) {
            Ok(m) => m,
            Err(e) => {
                eprintln!("sil: campaign: {e}");
                return crate::EXIT_FAILED;
            }
        };
    let summary = match results::finalize(&out, &meta, &scope, &mut rows) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("sil: campaign: {e}");
            return crate::EXIT_FAILED;
        }
    };
    let per_min = if wall_s > 0.0 {
        rows.len() as f64 * 60.0 / wall_s
    } else {
        f64::NAN
    };
    let timing = serde_json::json!({
        "runs": rows.len(), "jobs": jobs, "wall_s": wall_s, "runs_per_minute": per_min,
        "sim_s_per_run": c.nominal.run.duration_s, "loop": a.flight.as_str(),
    });
    let _ = std::fs::write(
        out.join("timing.json"),
        serde_json::to_string_pretty(&timing).unwrap_or_default() + "\n",
    );
    print!("{}", report_text(&summary, &out));
    println!(
        "  throughput           {:.1} runs/min on {jobs} workers ({:.1} s wall)",
        per_min, wall_s
    );
    0
}

/// `sil campaign-merge`: returns the exit code.
pub fn merge_verb(dirs: &[PathBuf], out: &Path) -> i32 {
    match results::merge(dirs, out) {
        Ok(s) => {
            print!("{}", report_text(&s, out));
            0
        }
        Err(e) => {
            eprintln!("sil: campaign-merge: {e}");
            crate::EXIT_FAILED
        }
    }
}
