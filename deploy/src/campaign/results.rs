//! A campaign's result files: `runs.csv`, `summary.json`, `campaign.json`,
//! and the merge of shard directories into them.
//!
//! This module owns `summary.json` and `campaign.json` and the merge; the rows
//! of `runs.csv` are [`super::rows`]. `runs.csv` has one row per run, sorted
//! by index, with the columns of [`header`]: `index`, `seed`, one column per
//! dispersed key (named as the campaign names it, in key order), `outcome`
//! (see [`super::judge`]), `settle_time_s`, `final_rho_m`,
//! `final_minus_truth_eq_m` (final rho minus the truth's own equilibrium, the
//! root the dispersed formation would rest at with the nominal mu_bar),
//! `final_minus_target_m` (minus the nominal target the fsw holds),
//! `rho_truth_eq_m`, `rho_target_m`, `max_abs_mu_minus_mu_bar_am2` (applied
//! dipole), `min_surface_separation_m`, `max_surface_separation_m` (truth
//! radii), `mode_changes`, `sim_end_s`, and `reason` (free text, last).
//! Numbers are written in Rust's shortest round-trip form, an empty cell is
//! "not available"; no wall-clock or instance-dependent value is written, so a
//! campaign's runs.csv is the same bytes however it was run (one machine,
//! shards, `--jobs`).
//!
//! `summary.json` is computed from the rows of runs.csv alone (the same
//! function serves a campaign and a merge): the success rate with its 95 %
//! Wilson score interval, the count of every outcome, the failed runs with
//! their reasons, and percentiles (linear interpolation between order
//! statistics) of the settle time, the steady offsets, the dipole excursion
//! and the smallest separation.

use super::rows::{header, json_num, RunRow};
use crate::launcher::error::{Error, FileOp, IoContext, Result};
use serde_json::{json, Map, Value};
use std::path::Path;

/// Schema version of runs.csv and summary.json.
pub const SCHEMA_VERSION: u32 = 1;

/// The 97.5 % quantile of the standard normal (two-sided 95 %).
pub const Z95: f64 = 1.959_963_984_540_054;

/// Wilson score interval of `k` successes in `n` trials at normal quantile `z`.
pub fn wilson(k: u64, n: u64, z: f64) -> Option<(f64, f64)> {
    if n == 0 {
        return None;
    }
    let (n, p) = (n as f64, k as f64 / n as f64);
    let z2 = z * z;
    let denom = 1.0 + z2 / n;
    let centre = (p + z2 / (2.0 * n)) / denom;
    let half = z / denom * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    Some(((centre - half).max(0.0), (centre + half).min(1.0)))
}

/// The `q` quantile (0..=1) of sorted `xs`, linear between order statistics.
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    match sorted.len() {
        0 => f64::NAN,
        1 => sorted[0],
        n => {
            let h = q * (n - 1) as f64;
            let lo = h.floor() as usize;
            let hi = (lo + 1).min(n - 1);
            sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
        }
    }
}

/// n, min, p5, p50, p95, max and mean of the finite values.
pub fn stats(values: impl Iterator<Item = f64>) -> Value {
    let mut v: Vec<f64> = values.filter(|x| x.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    let mean = if v.is_empty() {
        f64::NAN
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    };
    json!({
        "n": v.len(),
        "min": json_num(v.first().copied().unwrap_or(f64::NAN)),
        "p5": json_num(quantile(&v, 0.05)),
        "p50": json_num(quantile(&v, 0.50)),
        "p95": json_num(quantile(&v, 0.95)),
        "max": json_num(v.last().copied().unwrap_or(f64::NAN)),
        "mean": json_num(mean),
    })
}

/// summary.json of `rows` for the campaign described by `meta`.
pub fn summary(meta: &Value, rows: &[RunRow]) -> Value {
    let n = rows.len() as u64;
    let k = rows.iter().filter(|r| r.ok()).count() as u64;
    let mut outcomes = Map::new();
    for r in rows {
        let e = outcomes.entry(r.outcome.clone()).or_insert(json!(0));
        *e = json!(e.as_u64().unwrap_or(0) + 1);
    }
    let failures: Vec<Value> = rows
        .iter()
        .filter(|r| !r.ok())
        .map(|r| json!({"index": r.index, "outcome": r.outcome, "reason": r.reason}))
        .collect();
    let ci = wilson(k, n, Z95);
    let band = meta["success"]["settle_band_m"]
        .as_f64()
        .unwrap_or(f64::NAN);
    let window = meta["success"]["settle_window_s"]
        .as_f64()
        .unwrap_or(f64::NAN);
    let ok = || rows.iter().filter(|r| r.ok());
    let all = || rows.iter();
    json!({
        "schema_version": SCHEMA_VERSION,
        "campaign": meta,
        "runs_recorded": n,
        "complete": meta["runs"].as_u64() == Some(n),
        "success": {
            "definition": format!(
                "no contact, never beyond s_max_m, the whole run simulated, and |rho - rho_target| <= {band} m for at least the last {window} s"
            ),
            "count": k,
            "rate": json_num(if n > 0 { k as f64 / n as f64 } else { f64::NAN }),
            "wilson_95": ci.map_or(Value::Null, |(lo, hi)| json!({"lo": json_num(lo), "hi": json_num(hi)})),
        },
        "outcomes": outcomes,
        "failures": failures,
        "steady_offsets_all_runs": {
            "final_minus_target_m": stats(all().map(RunRow::final_minus_target_m)),
            "abs_final_minus_target_m": stats(all().map(|r| r.final_minus_target_m().abs())),
            "final_minus_truth_eq_m": stats(all().map(RunRow::final_minus_truth_eq_m)),
            "rho_truth_eq_minus_target_m": stats(all().map(|r| r.rho_truth_eq_m - r.rho_target_m)),
        },
        "percentiles_successful_runs": {
            "settle_time_s": stats(ok().map(|r| r.settle_time_s)),
            "abs_final_minus_target_m": stats(ok().map(|r| r.final_minus_target_m().abs())),
            "max_abs_mu_minus_mu_bar_am2": stats(ok().map(|r| r.max_abs_mu_minus_mu_bar_am2)),
            "min_surface_separation_m": stats(ok().map(|r| r.min_surface_separation_m)),
        },
        "percentiles_all_runs": {
            "max_abs_mu_minus_mu_bar_am2": stats(all().map(|r| r.max_abs_mu_minus_mu_bar_am2)),
            "min_surface_separation_m": stats(all().map(|r| r.min_surface_separation_m)),
            "mode_changes": stats(all().filter_map(|r| r.mode_changes).map(|m| m as f64)),
        },
    })
}

fn write(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).at(path, FileOp::Write)
}

fn pretty(path: &Path, v: &Value) -> Result<()> {
    let text = serde_json::to_string_pretty(v)
        .map_err(|e| Error::failed(path.display().to_string(), e))?;
    write(path, &(text + "\n"))
}

fn keys_of(meta: &Value) -> Vec<String> {
    // serde_json may keep keys in insertion or sorted order; the campaign's order is sorted.
    let mut k: Vec<String> = meta["dispersions"]
        .as_object()
        .map(|m| m.keys().cloned().collect())
        .unwrap_or_default();
    k.sort();
    k
}

/// Writes runs.csv, summary.json, campaign.json and the plots of `rows` into `out`.
/// `scope` says which runs the directory holds ("all", "shard K/N", "only I").
pub fn finalize(out: &Path, meta: &Value, scope: &str, rows: &mut [RunRow]) -> Result<Value> {
    rows.sort_by_key(|r| r.index);
    let keys = keys_of(meta);
    let mut text = header(&keys);
    text.push('\n');
    for r in rows.iter() {
        text.push_str(&r.to_line());
        text.push('\n');
    }
    // Both the campaign and the merge judge the rows as runs.csv holds them.
    let parsed: Vec<RunRow> = text
        .lines()
        .skip(1)
        .enumerate()
        .map(|(i, l)| {
            RunRow::parse(l, keys.len()).map_err(|e| e.within(format!("runs.csv line {}", i + 2)))
        })
        .collect::<Result<_>>()?;
    std::fs::create_dir_all(out).at(out, FileOp::Create)?;
    write(&out.join("runs.csv"), &text)?;
    let s = summary(meta, &parsed);
    pretty(&out.join("summary.json"), &s)?;
    let c = json!({"schema_version": SCHEMA_VERSION, "meta": meta, "scope": scope, "header": header(&keys)});
    pretty(&out.join("campaign.json"), &c)?;
    super::plots::draw_all(out, meta, &keys, &parsed)?;
    Ok(s)
}

/// Reads one output directory: (campaign.json, rows).
fn read_dir(dir: &Path) -> Result<(Value, Vec<RunRow>)> {
    let cj = dir.join("campaign.json");
    let text = std::fs::read_to_string(&cj)
        .at(&cj, FileOp::Read)
        .map_err(|e| e.within("not a campaign output"))?;
    let c: Value = serde_json::from_str(&text).map_err(|e| Error::content(&cj, "", e))?;
    let rp = dir.join("runs.csv");
    let text = std::fs::read_to_string(&rp).at(&rp, FileOp::Read)?;
    let mut lines = text.lines();
    let head = lines.next().unwrap_or("");
    if Some(head) != c["header"].as_str() {
        return Err(Error::content(
            &rp,
            "header",
            "differs from its campaign.json",
        ));
    }
    let n = keys_of(&c["meta"]).len();
    let rows = lines
        .enumerate()
        .filter(|(_, l)| !l.is_empty())
        .map(|(i, l)| {
            RunRow::parse(l, n).map_err(|e| Error::content(&rp, format!("line {}", i + 2), e))
        })
        .collect::<Result<Vec<_>>>()?;
    Ok((c, rows))
}

/// `sil campaign-merge`: joins shard directories into `out`; the error names the problem.
pub fn merge(dirs: &[std::path::PathBuf], out: &Path) -> Result<Value> {
    let mut meta: Option<(Value, &Path)> = None;
    let mut rows: std::collections::BTreeMap<u64, RunRow> = Default::default();
    for d in dirs {
        let (c, rs) = read_dir(d)?;
        match &meta {
            None => meta = Some((c["meta"].clone(), d)),
            Some((m, first)) => {
                if m["digest"] != c["meta"]["digest"] {
                    return Err(Error::content(
                        &d.join("campaign.json"),
                        "digest",
                        format!(
                            "{} is from another campaign than {} (digest {} vs {})",
                            d.display(),
                            first.display(),
                            c["meta"]["digest"],
                            m["digest"]
                        ),
                    ));
                }
            }
        }
        for r in rs {
            if let Some(o) = rows.get(&r.index) {
                if o.to_line() != r.to_line() {
                    return Err(Error::content(
                        &d.join("runs.csv"),
                        format!("run {}", r.index),
                        "appears twice with different results",
                    ));
                }
            }
            rows.insert(r.index, r);
        }
    }
    let Some((meta, _)) = meta else {
        return Err(Error::missing("campaign-merge", "SHARD_DIR", ""));
    };
    let runs = meta["runs"].as_u64().unwrap_or(0);
    let missing: Vec<u64> = (0..runs).filter(|i| !rows.contains_key(i)).collect();
    if !missing.is_empty() {
        let first: Vec<String> = missing.iter().take(10).map(u64::to_string).collect();
        return Err(Error::missing(
            "campaign-merge",
            format!("{} of {runs} runs", missing.len()),
            format!("first: {}; merge every shard", first.join(", ")),
        ));
    }
    if let Some(extra) = rows.keys().find(|i| **i >= runs) {
        return Err(Error::value(
            "campaign-merge",
            "run index",
            extra,
            format!("0 ..= {}", runs.saturating_sub(1)),
        ));
    }
    let mut rows: Vec<RunRow> = rows.into_values().collect();
    finalize(out, &meta, "all", &mut rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_matches_reference_values() {
        // Wilson (1927) / Newcombe (1998) table: 81 of 263 -> 0.2553 .. 0.3662.
        let (lo, hi) = wilson(81, 263, Z95).unwrap();
        assert!(
            (lo - 0.2553).abs() < 1e-4 && (hi - 0.3662).abs() < 1e-4,
            "{lo} {hi}"
        );
        let (lo, hi) = wilson(10, 10, Z95).unwrap();
        assert!(
            (lo - 0.7225).abs() < 1e-4 && (hi - 1.0).abs() < 1e-12,
            "{lo} {hi}"
        );
        assert_eq!(wilson(0, 0, Z95), None);
    }

    #[test]
    fn quantiles_interpolate() {
        let v = [1.0, 2.0, 3.0, 4.0, 5.0];
        assert_eq!(quantile(&v, 0.5), 3.0);
        assert_eq!(quantile(&v, 0.25), 2.0);
        assert!((quantile(&v, 0.05) - 1.2).abs() < 1e-12);
        assert!(quantile(&[], 0.5).is_nan());
    }
}
