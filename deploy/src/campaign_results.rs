//! A campaign's result files: `runs.csv`, `summary.json`, `campaign.json`,
//! and the merge of shard directories into them.
//!
//! This module owns the file formats. `runs.csv` has one row per run, sorted
//! by index, with the columns of [`header`]: `index`, `seed`, one column per
//! dispersed key (named as the campaign names it, in key order), `outcome`
//! (see [`crate::campaign_exec`]), `settle_time_s`, `final_rho_m`,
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

use serde_json::{json, Map, Value};
use std::path::Path;

/// Schema version of runs.csv and summary.json.
pub const SCHEMA_VERSION: u32 = 1;

/// The 97.5 % quantile of the standard normal (two-sided 95 %).
pub const Z95: f64 = 1.959_963_984_540_054;

/// One run's row.
#[derive(Debug, Clone, PartialEq)]
pub struct RunRow {
    /// Run index.
    pub index: u64,
    /// Run seed.
    pub seed: u64,
    /// Dispersed values, in the campaign's key order.
    pub values: Vec<f64>,
    /// Outcome word.
    pub outcome: String,
    /// Why, for anything but `ok`.
    pub reason: String,
    /// Settle time, in seconds.
    pub settle_time_s: f64,
    /// rho at the last telemetry row, in metres.
    pub final_rho_m: f64,
    /// The truth's own equilibrium (nominal mu_bar, dispersed formation), in metres.
    pub rho_truth_eq_m: f64,
    /// The nominal target the fsw holds, in metres.
    pub rho_target_m: f64,
    /// max |mu_applied - mu_bar|, in A m^2.
    pub max_abs_mu_minus_mu_bar_am2: f64,
    /// Smallest surface separation (truth radii), in metres.
    pub min_surface_separation_m: f64,
    /// Largest surface separation (truth radii), in metres.
    pub max_surface_separation_m: f64,
    /// Changes of the fsw mode.
    pub mode_changes: Option<u64>,
    /// Last telemetry time, in seconds.
    pub sim_end_s: f64,
}

impl RunRow {
    /// A row with nothing measured yet.
    pub fn new(index: u64, seed: u64, values: Vec<f64>) -> Self {
        Self {
            index,
            seed,
            values,
            outcome: String::new(),
            reason: String::new(),
            settle_time_s: f64::NAN,
            final_rho_m: f64::NAN,
            rho_truth_eq_m: f64::NAN,
            rho_target_m: f64::NAN,
            max_abs_mu_minus_mu_bar_am2: f64::NAN,
            min_surface_separation_m: f64::NAN,
            max_surface_separation_m: f64::NAN,
            mode_changes: None,
            sim_end_s: f64::NAN,
        }
    }

    /// final rho - truth equilibrium, in metres.
    pub fn final_minus_truth_eq_m(&self) -> f64 {
        self.final_rho_m - self.rho_truth_eq_m
    }

    /// final rho - nominal target, in metres.
    pub fn final_minus_target_m(&self) -> f64 {
        self.final_rho_m - self.rho_target_m
    }

    /// Success.
    pub fn ok(&self) -> bool {
        self.outcome == "ok"
    }

    /// The row as one CSV line (no newline).
    pub fn to_line(&self) -> String {
        let mut cells = vec![self.index.to_string(), self.seed.to_string()];
        cells.extend(self.values.iter().map(|v| fmt_f64(*v)));
        cells.push(self.outcome.clone());
        for v in [
            self.settle_time_s,
            self.final_rho_m,
            self.final_minus_truth_eq_m(),
            self.final_minus_target_m(),
            self.rho_truth_eq_m,
            self.rho_target_m,
            self.max_abs_mu_minus_mu_bar_am2,
            self.min_surface_separation_m,
            self.max_surface_separation_m,
        ] {
            cells.push(fmt_f64(v));
        }
        cells.push(self.mode_changes.map_or(String::new(), |m| m.to_string()));
        cells.push(fmt_f64(self.sim_end_s));
        cells.push(self.reason.replace([',', '\n', '\r', '"'], " "));
        cells.join(",")
    }

    /// Parses a line written by [`RunRow::to_line`] with `n_values` dispersed values.
    pub fn parse(line: &str, n_values: usize) -> Result<Self, String> {
        let n = 2 + n_values + 1 + 9 + 3;
        let c: Vec<&str> = line.splitn(n, ',').collect();
        if c.len() != n {
            return Err(format!("{} cells, expected {n}", c.len()));
        }
        let f = |s: &str| -> Result<f64, String> {
            if s.is_empty() {
                Ok(f64::NAN)
            } else {
                s.parse().map_err(|_| format!("`{s}` is not a number"))
            }
        };
        let u = |s: &str| {
            s.parse::<u64>()
                .map_err(|_| format!("`{s}` is not an integer"))
        };
        let mut r = RunRow::new(u(c[0])?, u(c[1])?, Vec::new());
        r.values = c[2..2 + n_values]
            .iter()
            .map(|s| f(s))
            .collect::<Result<_, _>>()?;
        let k = 2 + n_values;
        r.outcome = c[k].to_string();
        r.settle_time_s = f(c[k + 1])?;
        r.final_rho_m = f(c[k + 2])?;
        r.rho_truth_eq_m = f(c[k + 5])?;
        r.rho_target_m = f(c[k + 6])?;
        r.max_abs_mu_minus_mu_bar_am2 = f(c[k + 7])?;
        r.min_surface_separation_m = f(c[k + 8])?;
        r.max_surface_separation_m = f(c[k + 9])?;
        r.mode_changes = if c[k + 10].is_empty() {
            None
        } else {
            Some(u(c[k + 10])?)
        };
        r.sim_end_s = f(c[k + 11])?;
        r.reason = c[k + 12].to_string();
        Ok(r)
    }
}

/// Shortest round-trip text of a finite number; empty for NaN or infinity.
pub fn fmt_f64(v: f64) -> String {
    if v.is_finite() {
        format!("{v}")
    } else {
        String::new()
    }
}

/// A number as JSON; null when not finite.
pub fn json_num(v: f64) -> Value {
    serde_json::Number::from_f64(v).map_or(Value::Null, Value::Number)
}

/// The runs.csv header for the dispersed keys `keys`.
pub fn header(keys: &[String]) -> String {
    let mut h = vec!["index".to_string(), "seed".to_string()];
    h.extend(keys.iter().cloned());
    for c in [
        "outcome",
        "settle_time_s",
        "final_rho_m",
        "final_minus_truth_eq_m",
        "final_minus_target_m",
        "rho_truth_eq_m",
        "rho_target_m",
        "max_abs_mu_minus_mu_bar_am2",
        "min_surface_separation_m",
        "max_surface_separation_m",
        "mode_changes",
        "sim_end_s",
        "reason",
    ] {
        h.push(c.to_string());
    }
    h.join(",")
}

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

fn write(path: &Path, text: &str) -> Result<(), String> {
    std::fs::write(path, text).map_err(|e| format!("cannot write {}: {e}", path.display()))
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
pub fn finalize(
    out: &Path,
    meta: &Value,
    scope: &str,
    rows: &mut [RunRow],
) -> Result<Value, String> {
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
        .map(|l| RunRow::parse(l, keys.len()))
        .collect::<Result<_, _>>()?;
    std::fs::create_dir_all(out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    write(&out.join("runs.csv"), &text)?;
    let s = summary(meta, &parsed);
    write(
        &out.join("summary.json"),
        &(serde_json::to_string_pretty(&s).map_err(|e| e.to_string())? + "\n"),
    )?;
    let c = json!({"schema_version": SCHEMA_VERSION, "meta": meta, "scope": scope, "header": header(&keys)});
    write(
        &out.join("campaign.json"),
        &(serde_json::to_string_pretty(&c).map_err(|e| e.to_string())? + "\n"),
    )?;
    crate::campaign_plots::draw_all(out, meta, &keys, &parsed)?;
    Ok(s)
}

/// Reads one output directory: (campaign.json, rows).
fn read_dir(dir: &Path) -> Result<(Value, Vec<RunRow>), String> {
    let cj = dir.join("campaign.json");
    let c: Value = std::fs::read_to_string(&cj)
        .map_err(|e| format!("{}: cannot read ({e}); not a campaign output", cj.display()))
        .and_then(|t| serde_json::from_str(&t).map_err(|e| format!("{}: {e}", cj.display())))?;
    let rp = dir.join("runs.csv");
    let text =
        std::fs::read_to_string(&rp).map_err(|e| format!("{}: cannot read: {e}", rp.display()))?;
    let mut lines = text.lines();
    let head = lines.next().unwrap_or("");
    if Some(head) != c["header"].as_str() {
        return Err(format!(
            "{}: header differs from its campaign.json",
            rp.display()
        ));
    }
    let n = keys_of(&c["meta"]).len();
    let rows = lines
        .enumerate()
        .filter(|(_, l)| !l.is_empty())
        .map(|(i, l)| {
            RunRow::parse(l, n).map_err(|e| format!("{} line {}: {e}", rp.display(), i + 2))
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok((c, rows))
}

/// `sil campaign-merge`: joins shard directories into `out`; the error names the problem.
pub fn merge(dirs: &[std::path::PathBuf], out: &Path) -> Result<Value, String> {
    let mut meta: Option<(Value, &Path)> = None;
    let mut rows: std::collections::BTreeMap<u64, RunRow> = Default::default();
    for d in dirs {
        let (c, rs) = read_dir(d)?;
        match &meta {
            None => meta = Some((c["meta"].clone(), d)),
            Some((m, first)) => {
                if m["digest"] != c["meta"]["digest"] {
                    return Err(format!(
                        "{} is from another campaign than {} (digest {} vs {})",
                        d.display(),
                        first.display(),
                        c["meta"]["digest"],
                        m["digest"]
                    ));
                }
            }
        }
        for r in rs {
            if let Some(o) = rows.get(&r.index) {
                if o.to_line() != r.to_line() {
                    return Err(format!(
                        "run {} appears twice with different results ({})",
                        r.index,
                        d.display()
                    ));
                }
            }
            rows.insert(r.index, r);
        }
    }
    let Some((meta, _)) = meta else {
        return Err("no shard directories".into());
    };
    let runs = meta["runs"].as_u64().unwrap_or(0);
    let missing: Vec<u64> = (0..runs).filter(|i| !rows.contains_key(i)).collect();
    if !missing.is_empty() {
        let first: Vec<String> = missing.iter().take(10).map(u64::to_string).collect();
        return Err(format!(
            "{} of {runs} runs are missing from the shards (first: {}); merge every shard",
            missing.len(),
            first.join(", ")
        ));
    }
    if let Some(extra) = rows.keys().find(|i| **i >= runs) {
        return Err(format!("run {extra} is beyond the campaign's {runs} runs"));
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

    #[test]
    fn rows_round_trip() {
        let mut r = RunRow::new(7, 123, vec![0.1, f64::NAN, -3e-9]);
        r.outcome = "contact".into();
        r.reason = "spacecraft in contact, rho = 0.5 m".into();
        r.final_rho_m = 0.7000001;
        r.rho_target_m = 0.7;
        r.mode_changes = Some(2);
        let line = r.to_line();
        let back = RunRow::parse(&line, 3).unwrap();
        assert_eq!(back.to_line(), line);
        assert_eq!(back.reason, "spacecraft in contact  rho = 0.5 m");
        assert_eq!(
            line.split(',').count(),
            header(&["a".into(), "b".into(), "c".into()])
                .split(',')
                .count()
        );
    }
}
