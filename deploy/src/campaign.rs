//! Monte Carlo campaigns: `sil campaign` and `sil campaign-merge`.
//!
//! This module owns the campaign file format, the derivation of every run's
//! seed and dispersed values from (master seed, run index), the per-run
//! scenario, and the two verbs. Running the pairs lives in
//! [`crate::campaign_exec`], the result files in [`crate::campaign_results`],
//! the plots in [`crate::campaign_plots`].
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
//! # Ok::<(), String>(())
//! ```

use interfaces::scenario::{Scenario, Target};
use std::path::{Path, PathBuf};
use toml::{Table, Value};

/// SplitMix64's increment G (the golden ratio in 64 bits).
pub const GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

/// The SplitMix64 finalizer.
pub fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Seed of run `index`: `mix(master + (index + 1) G) >> 1` (63 bits: a TOML integer).
pub fn run_seed(master: u64, index: u64) -> u64 {
    mix(master.wrapping_add(index.wrapping_add(1).wrapping_mul(GAMMA))) >> 1
}

/// 64-bit FNV-1a of `bytes`.
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// Start of the stream that draws dispersion `key` in the run seeded `seed`.
pub fn key_stream_seed(seed: u64, key: &str) -> u64 {
    mix(seed ^ fnv1a64(key.as_bytes()))
}

/// A SplitMix64 generator.
#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// Starts at `state`.
    pub fn new(state: u64) -> Self {
        Self(state)
    }

    /// The next 64 bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(GAMMA);
        mix(self.0)
    }

    /// Uniform in [0, 1), 53 bits.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Standard normal (Box-Muller, cosine branch), through `libm`.
    pub fn next_normal(&mut self) -> f64 {
        let u1 = 1.0 - self.next_f64(); // (0, 1]
        let u2 = self.next_f64();
        libm::sqrt(-2.0 * libm::log(u1)) * libm::cos(2.0 * core::f64::consts::PI * u2)
    }
}

/// A distribution of one dispersed key, in the key's own units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Dist {
    /// Uniform on [min, max).
    Uniform {
        /// Lower end.
        min: f64,
        /// Upper end.
        max: f64,
    },
    /// Normal.
    Normal {
        /// Mean.
        mean: f64,
        /// Standard deviation (> 0).
        sd: f64,
    },
    /// Normal conditioned on [min, max] (rejection sampling).
    TruncatedNormal {
        /// Mean of the untruncated normal.
        mean: f64,
        /// Standard deviation of the untruncated normal (> 0).
        sd: f64,
        /// Lower bound.
        min: f64,
        /// Upper bound.
        max: f64,
    },
}

/// Rejection attempts before a truncated normal gives up (never reached for a
/// window that the parser accepted, i.e. one within 6 sd of the mean).
const MAX_REJECTIONS: u32 = 1_000_000;

impl Dist {
    /// One draw from `rng`.
    pub fn sample(&self, rng: &mut SplitMix64) -> Result<f64, String> {
        match *self {
            Dist::Uniform { min, max } => Ok(min + (max - min) * rng.next_f64()),
            Dist::Normal { mean, sd } => Ok(mean + sd * rng.next_normal()),
            Dist::TruncatedNormal { mean, sd, min, max } => {
                for _ in 0..MAX_REJECTIONS {
                    let v = mean + sd * rng.next_normal();
                    if (min..=max).contains(&v) {
                        return Ok(v);
                    }
                }
                Err(format!(
                    "truncated_normal(mean {mean}, sd {sd}) found no value in {min} ..= {max}"
                ))
            }
        }
    }

    /// The spec as JSON (for summary.json).
    pub fn to_json(&self) -> serde_json::Value {
        match *self {
            Dist::Uniform { min, max } => {
                serde_json::json!({"dist": "uniform", "min": min, "max": max})
            }
            Dist::Normal { mean, sd } => {
                serde_json::json!({"dist": "normal", "mean": mean, "sd": sd})
            }
            Dist::TruncatedNormal { mean, sd, min, max } => serde_json::json!(
                {"dist": "truncated_normal", "mean": mean, "sd": sd, "min": min, "max": max}
            ),
        }
    }

    fn parse(key: &str, t: &Table) -> Result<Self, String> {
        let name = t.get("dist").and_then(Value::as_str).ok_or_else(|| {
            format!("dispersions.{key}: missing `dist` (uniform, normal, truncated_normal)")
        })?;
        let allowed: &[&str] = match name {
            "uniform" => &["dist", "min", "max"],
            "normal" => &["dist", "mean", "sd"],
            "truncated_normal" => &["dist", "mean", "sd", "min", "max"],
            other => {
                return Err(format!(
                    "dispersions.{key}: unknown dist `{other}` (allowed: uniform, normal, truncated_normal)"
                ))
            }
        };
        if let Some(k) = t.keys().find(|k| !allowed.contains(&k.as_str())) {
            return Err(format!(
                "dispersions.{key}: unknown field `{k}` for dist `{name}` (allowed: {})",
                allowed.join(", ")
            ));
        }
        let num = |f: &str| -> Result<f64, String> {
            let v = t
                .get(f)
                .ok_or_else(|| format!("dispersions.{key}: `{name}` needs `{f}`"))?;
            let x = match v {
                Value::Float(x) => *x,
                Value::Integer(i) => *i as f64,
                _ => return Err(format!("dispersions.{key}.{f} = {v} must be a number")),
            };
            if !x.is_finite() {
                return Err(format!("dispersions.{key}.{f} = {x} must be finite"));
            }
            Ok(x)
        };
        let d = match name {
            "uniform" => Dist::Uniform {
                min: num("min")?,
                max: num("max")?,
            },
            "normal" => Dist::Normal {
                mean: num("mean")?,
                sd: num("sd")?,
            },
            _ => Dist::TruncatedNormal {
                mean: num("mean")?,
                sd: num("sd")?,
                min: num("min")?,
                max: num("max")?,
            },
        };
        match d {
            Dist::Uniform { min, max } | Dist::TruncatedNormal { min, max, .. }
                if min >= max || min.is_nan() || max.is_nan() =>
            {
                return Err(format!(
                    "dispersions.{key}: min = {min} must be < max = {max}"
                ))
            }
            _ => {}
        }
        match d {
            Dist::Normal { sd, .. } | Dist::TruncatedNormal { sd, .. }
                if sd <= 0.0 || sd.is_nan() =>
            {
                return Err(format!("dispersions.{key}: sd = {sd} must be > 0"))
            }
            _ => {}
        }
        if let Dist::TruncatedNormal { mean, sd, min, max } = d {
            if max < mean - 6.0 * sd || min > mean + 6.0 * sd {
                return Err(format!(
                    "dispersions.{key}: the window {min} ..= {max} lies more than 6 sd from the mean {mean}"
                ));
            }
        }
        Ok(d)
    }
}

/// One dispersed key.
#[derive(Debug, Clone, PartialEq)]
pub struct Dispersion {
    /// The key as the campaign names it (dots joined), e.g. `formation.d0_m`.
    pub key: String,
    /// The section of the run's scenario the value is written to (`truth` for `formation.X`).
    pub section: String,
    /// The field within `section`.
    pub field: String,
    /// Its distribution.
    pub dist: Dist,
}

/// Formation keys that a run's `[truth]` section overrides.
pub const TRUTH_KEYS: [&str; 7] = [
    "m1_kg",
    "m2_kg",
    "delta1_m",
    "delta2_m",
    "d0_m",
    "damping_n_s_m",
    "altitude_m",
];

const INITIAL_KEYS: [&str; 6] = [
    "d_theta1_rad",
    "d_theta2_rad",
    "d_rho_m",
    "d_u1_m_s",
    "d_u2_m_s",
    "d_u3_m_s",
];
const COIL_KEYS: [&str; 11] = [
    "turns",
    "area_m2",
    "inductance_h",
    "resistance_ohm",
    "current_max_a",
    "voltage_max_v",
    "current_noise_a",
    "current_quantum_a",
    "watchdog_timeout_s",
    "watchdog_ramp_am2_s",
    "safe_dipole_am2",
];
const SENSOR_KEYS: [&str; 4] = [
    "angle_noise_rad",
    "rho_noise_m",
    "velocity_noise_m_s",
    "dipole_noise_am2",
];

/// Where a dispersed key goes in the run's scenario, or why it may not be dispersed.
pub fn target_of(key: &str) -> Result<(String, String), String> {
    let Some((section, field)) = key.split_once('.') else {
        return Err(format!(
            "dispersions.{key}: name a scenario key as SECTION.KEY, e.g. formation.d0_m"
        ));
    };
    let ok = |s: &str| Ok((s.to_string(), field.to_string()));
    match section {
        "formation" | "truth" if TRUTH_KEYS.contains(&field) => ok("truth"),
        "formation" | "truth" => Err(format!(
            "dispersions.{key}: not a truth parameter: the fsw designs with formation.{field}; dispersible: {}",
            TRUTH_KEYS.map(|k| format!("formation.{k}")).join(", ")
        )),
        "initial" if INITIAL_KEYS.contains(&field) => ok("initial"),
        "coil" if COIL_KEYS.contains(&field) => ok("coil"),
        "sensor" if SENSOR_KEYS.contains(&field) => ok("sensor"),
        "initial" | "coil" | "sensor" => Err(format!("dispersions.{key}: [{section}] has no numeric key `{field}`")),
        "control" => Err(format!(
            "dispersions.{key}: [control] is the fsw, which keeps the nominal design in a campaign"
        )),
        _ => Err(format!(
            "dispersions.{key}: [{section}] cannot be dispersed (allowed: formation.* truth parameters, initial.*, coil.*, sensor.*)"
        )),
    }
}

/// Which run directories keep their files after the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Keep {
    /// None (runs.csv has every figure).
    None,
    /// Runs that did not succeed (the default).
    Failed,
    /// Every run.
    All,
}

/// The success criteria (`[success]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Success {
    /// Band around the nominal target separation, in metres.
    pub settle_band_m: f64,
    /// The band must hold for at least the last this-many seconds of the run.
    pub settle_window_s: f64,
}

impl Default for Success {
    fn default() -> Self {
        Self {
            settle_band_m: 1.0e-3,
            settle_window_s: 1000.0,
        }
    }
}

/// A parsed, validated campaign.
#[derive(Debug, Clone)]
pub struct Campaign {
    /// Name (file stem unless given).
    pub name: String,
    /// Number of runs N.
    pub runs: u64,
    /// The master seed.
    pub master_seed: u64,
    /// Wall-clock limit of one run, in seconds.
    pub wall_timeout_s: f64,
    /// Which run directories keep their files.
    pub keep: Keep,
    /// Success criteria.
    pub success: Success,
    /// The base scenario as a TOML table (file + inline `[base]`; a gain file made absolute).
    pub base: Table,
    /// The base scenario parsed: the nominal design.
    pub nominal: Scenario,
    /// The dispersions, sorted by key (the runs.csv column order).
    pub dispersions: Vec<Dispersion>,
    /// FNV-1a digest of everything that determines the runs (not the name, timeout or keep).
    pub digest: u64,
}

/// One drawn run.
#[derive(Debug, Clone)]
pub struct DrawnRun {
    /// Run index.
    pub index: u64,
    /// Its seed ([`run_seed`]).
    pub seed: u64,
    /// Dispersed values, in [`Campaign::dispersions`] order.
    pub values: Vec<f64>,
    /// The run's scenario file text.
    pub text: String,
    /// The run's scenario, parsed back from `text`.
    pub scenario: Scenario,
}

fn merge_tables(into: &mut Table, from: &Table) {
    for (k, v) in from {
        match (into.get_mut(k), v) {
            (Some(Value::Table(a)), Value::Table(b)) => merge_tables(a, b),
            _ => {
                into.insert(k.clone(), v.clone());
            }
        }
    }
}

/// Flattens `[dispersions]`: a table with a `dist` key is a leaf.
fn flatten(prefix: &str, t: &Table, out: &mut Vec<(String, Table)>) -> Result<(), String> {
    for (k, v) in t {
        let key = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            Value::Table(sub) if sub.contains_key("dist") => out.push((key, sub.clone())),
            Value::Table(sub) => flatten(&key, sub, out)?,
            other => {
                return Err(format!(
                    "dispersions.{key} = {other}: expected a table like {{ dist = \"uniform\", min = .., max = .. }}"
                ))
            }
        }
    }
    Ok(())
}

impl Campaign {
    /// Reads a campaign file.
    pub fn from_file(path: &Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
        Self::from_str(&text, path)
    }

    /// Parses campaign text; `path` names it in errors and anchors a relative `base`.
    #[allow(clippy::should_implement_trait)]
    pub fn from_str(text: &str, path: &Path) -> Result<Self, String> {
        let file = path.display().to_string();
        let e = |m: String| format!("{file}: {m}");
        let root: Table =
            toml::from_str(text).map_err(|x| e(x.message().trim().replace('\n', " ")))?;
        for k in root.keys() {
            if !["campaign", "success", "base", "dispersions"].contains(&k.as_str()) {
                return Err(e(format!(
                    "unknown section [{k}] (allowed: [campaign], [success], [base], [dispersions])"
                )));
            }
        }
        let empty = Table::new();
        let sect = |name: &str| -> Result<&Table, String> {
            match root.get(name) {
                None => Ok(&empty),
                Some(Value::Table(t)) => Ok(t),
                Some(_) => Err(e(format!("[{name}] must be a table"))),
            }
        };
        let c = sect("campaign")?;
        for k in c.keys() {
            if ![
                "name",
                "runs",
                "master_seed",
                "base",
                "wall_timeout_s",
                "keep",
            ]
            .contains(&k.as_str())
            {
                return Err(e(format!(
                    "campaign.{k}: unknown key (allowed: name, runs, master_seed, base, wall_timeout_s, keep)"
                )));
            }
        }
        let int = |t: &Table, k: &str, what: &str| -> Result<Option<i64>, String> {
            match t.get(k) {
                None => Ok(None),
                Some(Value::Integer(i)) => Ok(Some(*i)),
                Some(v) => Err(e(format!("{what}.{k} = {v} must be an integer"))),
            }
        };
        let float = |t: &Table, k: &str, what: &str| -> Result<Option<f64>, String> {
            match t.get(k) {
                None => Ok(None),
                Some(Value::Integer(i)) => Ok(Some(*i as f64)),
                Some(Value::Float(x)) => Ok(Some(*x)),
                Some(v) => Err(e(format!("{what}.{k} = {v} must be a number"))),
            }
        };
        let runs =
            int(c, "runs", "campaign")?.ok_or_else(|| e("campaign.runs is required".into()))?;
        if !(1..=10_000_000).contains(&runs) {
            return Err(e(format!(
                "campaign.runs = {runs} is out of range: allowed 1 ..= 10000000"
            )));
        }
        let master_seed = int(c, "master_seed", "campaign")?
            .ok_or_else(|| e("campaign.master_seed is required".into()))?;
        if master_seed < 0 {
            return Err(e(format!(
                "campaign.master_seed = {master_seed} must be >= 0"
            )));
        }
        let wall_timeout_s = float(c, "wall_timeout_s", "campaign")?.unwrap_or(300.0);
        if !(wall_timeout_s.is_finite() && (0.1..=86_400.0).contains(&wall_timeout_s)) {
            return Err(e(format!(
                "campaign.wall_timeout_s = {wall_timeout_s} is out of range: allowed 0.1 ..= 86400"
            )));
        }
        let keep = match c.get("keep").map(|v| v.as_str()) {
            None => Keep::Failed,
            Some(Some("none")) => Keep::None,
            Some(Some("failed")) => Keep::Failed,
            Some(Some("all")) => Keep::All,
            Some(_) => {
                return Err(e(
                    "campaign.keep must be \"none\", \"failed\" or \"all\"".into()
                ))
            }
        };
        let name = match c.get("name") {
            None => path
                .file_stem()
                .map_or("campaign".to_string(), |s| s.to_string_lossy().into_owned()),
            Some(Value::String(s)) if !s.is_empty() => s.clone(),
            Some(v) => return Err(e(format!("campaign.name = {v} must be a non-empty string"))),
        };

        let s = sect("success")?;
        for k in s.keys() {
            if !["settle_band_m", "settle_window_s"].contains(&k.as_str()) {
                return Err(e(format!(
                    "success.{k}: unknown key (allowed: settle_band_m, settle_window_s)"
                )));
            }
        }
        let d = Success::default();
        let success = Success {
            settle_band_m: float(s, "settle_band_m", "success")?.unwrap_or(d.settle_band_m),
            settle_window_s: float(s, "settle_window_s", "success")?.unwrap_or(d.settle_window_s),
        };
        if !(success.settle_band_m > 0.0 && success.settle_band_m.is_finite()) {
            return Err(e(format!(
                "success.settle_band_m = {} must be > 0",
                success.settle_band_m
            )));
        }
        if !(success.settle_window_s >= 0.0 && success.settle_window_s.is_finite()) {
            return Err(e(format!(
                "success.settle_window_s = {} must be >= 0",
                success.settle_window_s
            )));
        }

        // The base scenario: the file (if any), then the inline [base] over it.
        let dir = path.parent().unwrap_or(Path::new("."));
        let mut base = Table::new();
        let mut base_dir = dir.to_path_buf();
        match c.get("base") {
            None => {}
            Some(Value::String(b)) => {
                let bp = dir.join(b);
                let bt = std::fs::read_to_string(&bp).map_err(|x| {
                    e(format!(
                        "campaign.base = {b:?}: cannot read {}: {x}",
                        bp.display()
                    ))
                })?;
                // Validated as a scenario of its own first, so its errors name its file.
                Scenario::from_toml_str(&bt, &bp.display().to_string())
                    .map_err(|x| x.to_string())?;
                base = toml::from_str(&bt)
                    .map_err(|x| format!("{}: {}", bp.display(), x.message()))?;
                base_dir = bp.parent().map_or(base_dir, Path::to_path_buf);
            }
            Some(v) => return Err(e(format!("campaign.base = {v} must be a path string"))),
        }
        merge_tables(&mut base, sect("base")?);
        // A gain file is relative to its scenario file; the run's scenario lives elsewhere.
        if let Some(Value::Table(ctl)) = base.get_mut("control") {
            if let Some(Value::String(g)) = ctl.get("gain_file") {
                let abs = absolute(&base_dir.join(g));
                ctl.insert("gain_file".into(), Value::String(abs.display().to_string()));
            }
        }
        let base_text = toml::to_string(&base).map_err(|x| e(format!("base: {x}")))?;
        let nominal = Scenario::from_toml_str(&base_text, &format!("{file} (base)"))
            .map_err(|x| x.to_string())?;
        if nominal.run.mode != interfaces::scenario::RunMode::Lockstep {
            return Err(e(
                "a campaign runs in lockstep: the base has run.mode = \"realtime\"".into(),
            ));
        }

        let mut flat = Vec::new();
        flatten("", sect("dispersions")?, &mut flat).map_err(e)?;
        let mut dispersions = Vec::new();
        for (key, t) in &flat {
            let (section, field) = target_of(key).map_err(e)?;
            let dist = Dist::parse(key, t).map_err(e)?;
            if let Some(o) = dispersions
                .iter()
                .find(|d: &&Dispersion| d.section == section && d.field == field)
            {
                return Err(e(format!(
                    "dispersions.{key} and dispersions.{} both set {section}.{field}",
                    o.key
                )));
            }
            dispersions.push(Dispersion {
                key: key.clone(),
                section,
                field,
                dist,
            });
        }
        dispersions.sort_by(|a, b| a.key.cmp(&b.key));
        let canon = format!(
            "runs={runs}\nmaster_seed={master_seed}\nsuccess={:?}\nbase={base_text}\ndispersions={:?}\n",
            success, dispersions
        );
        Ok(Self {
            name,
            runs: runs as u64,
            master_seed: master_seed as u64,
            wall_timeout_s,
            keep,
            success,
            base,
            nominal,
            dispersions,
            digest: fnv1a64(canon.as_bytes()),
        })
    }

    /// The nominal target separation rho_target the fsw holds (design model), in metres.
    pub fn target_rho_m(&self) -> f64 {
        truth_target_rho_m(&self.nominal.formation, self.nominal.control.target)
    }

    /// Draws run `index`: its seed, values and scenario. An error names the value
    /// that the scenario refused (e.g. a normal draw below a key's range).
    pub fn draw(&self, index: u64) -> Result<DrawnRun, String> {
        let seed = run_seed(self.master_seed, index);
        let mut t = self.base.clone();
        let mut values = Vec::with_capacity(self.dispersions.len());
        for d in &self.dispersions {
            let mut rng = SplitMix64::new(key_stream_seed(seed, &d.key));
            let v = d.dist.sample(&mut rng)?;
            values.push(v);
            let sect = t
                .entry(d.section.clone())
                .or_insert_with(|| Value::Table(Table::new()));
            if let Value::Table(st) = sect {
                st.insert(d.field.clone(), Value::Float(v));
            }
        }
        let run = t.entry("run").or_insert_with(|| Value::Table(Table::new()));
        if let Value::Table(rt) = run {
            // 63 bits: always a non-negative TOML integer.
            rt.insert("seed".into(), Value::Integer(seed as i64));
        }
        let mut text = format!(
            "# Run {index} of campaign `{}` (master seed {}, run seed {seed}), written by `sil campaign`.\n",
            self.name, self.master_seed
        );
        text.push_str(&toml::to_string(&t).map_err(|x| x.to_string())?);
        let scenario = Scenario::from_toml_str(&text, &format!("run {index}"))
            .map_err(|x| x.kind.to_string())?;
        // The values the children read are the values drawn, to the bit.
        for (d, v) in self.dispersions.iter().zip(&values) {
            let back = read_back(&scenario, &d.section, &d.field);
            if back.map(f64::to_bits) != Some(v.to_bits()) {
                return Err(format!(
                    "{}: {v} did not survive the scenario file ({back:?})",
                    d.key
                ));
            }
        }
        Ok(DrawnRun {
            index,
            seed,
            values,
            text,
            scenario,
        })
    }

    /// The campaign's identity and settings as JSON (campaign.json and summary.json).
    pub fn meta(&self) -> serde_json::Value {
        let disp: serde_json::Map<String, serde_json::Value> = self
            .dispersions
            .iter()
            .map(|d| {
                let mut j = d.dist.to_json();
                j["applied_to"] = format!("{}.{}", d.section, d.field).into();
                (d.key.clone(), j)
            })
            .collect();
        serde_json::json!({
            "name": self.name,
            "runs": self.runs,
            "master_seed": self.master_seed,
            "digest": format!("{:016x}", self.digest),
            "success": {
                "settle_band_m": self.success.settle_band_m,
                "settle_window_s": self.success.settle_window_s,
            },
            "nominal": {
                "target": match self.nominal.control.target { Target::Near => "near", Target::Far => "far" },
                "rho_target_m": crate::campaign_results::json_num(self.target_rho_m()),
                "mu_bar_am2": self.nominal.formation.mu_bar_am2,
                "duration_s": self.nominal.run.duration_s,
            },
            "dispersions": disp,
        })
    }
}

/// The value of `section.field` in a parsed scenario.
fn read_back(s: &Scenario, section: &str, field: &str) -> Option<f64> {
    let v = serde_json::to_value(s).ok()?;
    v.get(section)?.get(field)?.as_f64()
}

/// `target` root of `p` (design model, `fsw::design::target_equilibrium`), NaN if none.
pub fn truth_target_rho_m(p: &interfaces::FormationParams, target: Target) -> f64 {
    let root = match target {
        Target::Near => fsw::design::TargetRoot::Near,
        Target::Far => fsw::design::TargetRoot::Far,
    };
    fsw::design::target_equilibrium(p, root).map_or(f64::NAN, |e| e.rho_m)
}

fn absolute(p: &Path) -> PathBuf {
    std::fs::canonicalize(p).unwrap_or_else(|_| {
        std::env::current_dir()
            .map(|d| d.join(p))
            .unwrap_or_else(|_| p.to_path_buf())
    })
}

/// `--shard K/N`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// This shard, 0-based.
    pub k: u64,
    /// Number of shards.
    pub n: u64,
}

impl Shard {
    /// Parses `K/N` with 0 <= K < N.
    pub fn parse(s: &str) -> Result<Self, String> {
        let bad = || format!("--shard {s:?}: expected K/N with 0 <= K < N, e.g. 0/4");
        let (a, b) = s.split_once('/').ok_or_else(bad)?;
        let k: u64 = a.trim().parse().map_err(|_| bad())?;
        let n: u64 = b.trim().parse().map_err(|_| bad())?;
        if n == 0 || k >= n {
            return Err(bad());
        }
        Ok(Self { k, n })
    }

    /// Whether run `index` belongs to this shard (round robin: `index % N == K`).
    pub fn owns(&self, index: u64) -> bool {
        index % self.n == self.k
    }
}

/// `sil campaign` options.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CampaignArgs {
    /// The campaign file.
    pub file: PathBuf,
    /// `--out DIR`.
    pub out: Option<PathBuf>,
    /// `--shard K/N`.
    pub shard: Option<Shard>,
    /// `--only INDEX`.
    pub only: Option<u64>,
    /// `--jobs N` (default: all cores).
    pub jobs: Option<usize>,
}

/// Parses the arguments of `sil campaign` (after the verb).
pub fn parse_campaign_args(rest: &[String]) -> Result<CampaignArgs, String> {
    let mut file = None;
    let mut a = CampaignArgs {
        file: PathBuf::new(),
        out: None,
        shard: None,
        only: None,
        jobs: None,
    };
    let mut it = rest.iter();
    while let Some(x) = it.next() {
        let (flag, inline) = match x.split_once('=') {
            Some((f, v)) if f.starts_with("--") => (f, Some(v.to_string())),
            _ => (x.as_str(), None),
        };
        let mut val = |name: &str| -> Result<String, String> {
            inline
                .clone()
                .or_else(|| it.next().cloned())
                .filter(|v| !v.is_empty())
                .ok_or_else(|| format!("campaign: {name} needs a value"))
        };
        match flag {
            "--out" | "-o" => a.out = Some(PathBuf::from(val("--out")?)),
            "--shard" => a.shard = Some(Shard::parse(&val("--shard")?)?),
            "--only" => {
                let v = val("--only")?;
                a.only = Some(
                    v.parse()
                        .map_err(|_| format!("campaign: --only {v:?} must be a run index"))?,
                );
            }
            "--jobs" | "-j" => {
                let v = val("--jobs")?;
                let n: usize = v
                    .parse()
                    .map_err(|_| format!("campaign: --jobs {v:?} must be >= 1"))?;
                if n == 0 {
                    return Err("campaign: --jobs must be >= 1".into());
                }
                a.jobs = Some(n);
            }
            s if s.starts_with('-') => {
                return Err(format!("campaign: unknown option `{s}` (try `sil --help`)"))
            }
            s => {
                if file.replace(PathBuf::from(s)).is_some() {
                    return Err("campaign: give one CAMPAIGN.toml".into());
                }
            }
        }
    }
    a.file = file
        .ok_or("campaign: missing CAMPAIGN.toml (usage: sil campaign CAMPAIGN.toml [--out DIR])")?;
    if a.shard.is_some() && a.only.is_some() {
        return Err("campaign: --shard and --only exclude each other".into());
    }
    Ok(a)
}

/// Parses the arguments of `sil campaign-merge` (after the verb): (shard dirs, out).
pub fn parse_merge_args(rest: &[String]) -> Result<(Vec<PathBuf>, PathBuf), String> {
    let mut dirs = Vec::new();
    let mut out = None;
    let mut it = rest.iter();
    while let Some(x) = it.next() {
        match x.as_str() {
            "--out" | "-o" => {
                out = Some(PathBuf::from(
                    it.next().ok_or("campaign-merge: --out needs a directory")?,
                ))
            }
            s if s.starts_with("--out=") => out = Some(PathBuf::from(&s[6..])),
            s if s.starts_with('-') => return Err(format!("campaign-merge: unknown option `{s}`")),
            s => dirs.push(PathBuf::from(s)),
        }
    }
    if dirs.is_empty() {
        return Err(
            "campaign-merge: missing SHARD_DIR (usage: sil campaign-merge SHARD_DIR... --out DIR)"
                .into(),
        );
    }
    let out = out.ok_or("campaign-merge: missing --out DIR")?;
    Ok((dirs, out))
}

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
    let exes = match crate::campaign_exec::Exes::find() {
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
    let mut rows = match crate::campaign_exec::run_all(&c, &exes, &indices, &out, jobs, keep) {
        Ok(r) => r,
        Err(e) if e == "interrupted" => {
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
    let summary = match crate::campaign_results::finalize(&out, &meta, &scope, &mut rows) {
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
        "sim_s_per_run": c.nominal.run.duration_s,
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
    match crate::campaign_results::merge(dirs, out) {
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

#[cfg(test)]
mod tests {
    use super::*;

    fn camp(disp: &str) -> Result<Campaign, String> {
        Campaign::from_str(
            &format!("[campaign]\nruns = 10\nmaster_seed = 3\n[dispersions]\n{disp}\n"),
            Path::new("t.toml"),
        )
    }

    #[test]
    fn seeds_are_splitmix64_outputs() {
        let mut g = SplitMix64::new(42);
        for i in 0..5 {
            assert_eq!(run_seed(42, i), g.next_u64() >> 1);
        }
        // The reference SplitMix64 output for state 0 (Vigna's splitmix64.c).
        assert_eq!(SplitMix64::new(0).next_u64(), 0xe220_a839_7b1d_cdaf);
    }

    #[test]
    fn formation_keys_go_to_truth_and_others_are_refused() {
        let c = camp("formation.d0_m = { dist = \"uniform\", min = 0.018, max = 0.022 }\n\"initial.d_rho_m\" = { dist = \"normal\", mean = 0.0, sd = 0.001 }").unwrap();
        assert_eq!(c.dispersions[0].key, "formation.d0_m");
        assert_eq!(c.dispersions[0].section, "truth");
        let r = c.draw(5).unwrap();
        assert_eq!(r.scenario.truth.d0_m, Some(r.values[0]));
        assert_eq!(r.scenario.formation.d0_m, 0.02);
        assert_eq!(r.scenario.initial.d_rho_m, r.values[1]);
        assert_eq!(r.scenario.run.seed, run_seed(3, 5));
        for bad in [
            "formation.mu_bar_am2 = { dist = \"uniform\", min = 0.2, max = 0.3 }",
            "control.r = { dist = \"uniform\", min = 0.5, max = 2 }",
            "run.duration_s = { dist = \"uniform\", min = 1, max = 2 }",
            "formation.d0_m = { dist = \"uniform\", min = 0.03, max = 0.02 }",
            "formation.d0_m = { dist = \"normal\", mean = 0.02, sd = 0 }",
            "formation.d0_m = { dist = \"gamma\", k = 1 }",
            "formation.d0_m = { dist = \"uniform\", min = 0.01, max = 0.02, sd = 1 }",
            "formation.d0_m = { dist = \"uniform\", min = 0.01, max = 0.02 }\ntruth.d0_m = { dist = \"uniform\", min = 0.01, max = 0.02 }",
        ] {
            let e = camp(bad).unwrap_err();
            assert!(e.starts_with("t.toml: dispersions."), "{bad}: {e}");
        }
    }

    #[test]
    fn draws_are_reproducible_and_independent_per_key() {
        let a = camp("formation.m1_kg = { dist = \"truncated_normal\", mean = 100, sd = 2.5, min = 95, max = 105 }").unwrap();
        let b = camp("formation.m1_kg = { dist = \"truncated_normal\", mean = 100, sd = 2.5, min = 95, max = 105 }\nformation.m2_kg = { dist = \"uniform\", min = 95, max = 105 }").unwrap();
        for i in 0..10 {
            let (ra, rb) = (a.draw(i).unwrap(), b.draw(i).unwrap());
            assert_eq!(ra.values[0].to_bits(), rb.values[0].to_bits());
            assert!((95.0..=105.0).contains(&ra.values[0]));
            assert_eq!(ra.text, a.draw(i).unwrap().text);
        }
        assert_ne!(a.digest, b.digest);
    }

    #[test]
    fn normal_draws_have_the_right_moments() {
        let mut g = SplitMix64::new(1);
        let n = 200_000;
        let xs: Vec<f64> = (0..n).map(|_| g.next_normal()).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(mean.abs() < 0.01, "{mean}");
        assert!((var - 1.0).abs() < 0.01, "{var}");
    }

    #[test]
    fn shards_partition_the_indices() {
        let s: Vec<Shard> = (0..3).map(|k| Shard { k, n: 3 }).collect();
        for i in 0..100 {
            assert_eq!(s.iter().filter(|x| x.owns(i)).count(), 1);
        }
        assert_eq!(Shard::parse("1/4"), Ok(Shard { k: 1, n: 4 }));
        assert!(Shard::parse("4/4").is_err());
        assert!(Shard::parse("x").is_err());
    }

    #[test]
    fn args() {
        let v = |a: &[&str]| a.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        let a =
            parse_campaign_args(&v(&["c.toml", "--shard", "0/2", "--out=o", "-j", "3"])).unwrap();
        assert_eq!(a.shard, Some(Shard { k: 0, n: 2 }));
        assert_eq!(a.out, Some(PathBuf::from("o")));
        assert_eq!(a.jobs, Some(3));
        assert!(parse_campaign_args(&v(&["c.toml", "--only", "1", "--shard", "0/2"])).is_err());
        assert!(parse_campaign_args(&v(&[])).is_err());
        assert!(parse_merge_args(&v(&["a", "b"])).is_err());
        assert_eq!(
            parse_merge_args(&v(&["a", "b", "--out", "m"])).unwrap(),
            (
                vec![PathBuf::from("a"), PathBuf::from("b")],
                PathBuf::from("m")
            )
        );
    }
}
