//! The campaign file: parsing and validating `[campaign]`, `[success]`,
//! `[base]` and `[dispersions]` (format in [`super`]), the base scenario, and
//! the drawing of one run's scenario from (master seed, run index).

use super::dist::Dist;
use super::keys::{target_of, vector_component, Dispersion};
use super::rng::{fnv1a64, key_stream_seed, run_seed, SplitMix64};
use crate::launcher::error::{Error, FileOp, IoContext, Result};
use interfaces::scenario::{Scenario, Target};
use std::path::{Path, PathBuf};
use toml::{Table, Value};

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

/// What a run must do to succeed (`[success] criterion`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Criterion {
    /// Settle within `settle_band_m` of the nominal target for the last `settle_window_s`
    /// (the default: a controller holding its target).
    Settle,
    /// The safe mode's outcome: the surface separation stays below `safe_gap_max_m` (and
    /// above 0, as always), and rho moves by at most `settle_band_m` over the last
    /// `settle_window_s`, wherever it came to rest (a SafeHold captures the far
    /// formation into the near equilibrium).
    Safe,
}

/// The success criteria (`[success]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Success {
    /// Settle (default) or safe.
    pub criterion: Criterion,
    /// Band around the nominal target separation (settle), or the largest range of rho
    /// (safe), in metres.
    pub settle_band_m: f64,
    /// The band must hold for at least the last this-many seconds of the run.
    pub settle_window_s: f64,
    /// Safe: the largest surface separation allowed, in metres.
    pub safe_gap_max_m: f64,
}

impl Default for Success {
    fn default() -> Self {
        Self {
            criterion: Criterion::Settle,
            settle_band_m: 1.0e-3,
            settle_window_s: 1000.0,
            safe_gap_max_m: 0.2,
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
fn flatten(prefix: &str, t: &Table, out: &mut Vec<(String, Table)>) -> Result<()> {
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
                return Err(Error::value(
                    "",
                    format!("dispersions.{key}"),
                    other,
                    "a table like { dist = \"uniform\", min = .., max = .. }",
                ))
            }
        }
    }
    Ok(())
}

const SECTIONS: [&str; 4] = ["campaign", "success", "base", "dispersions"];
const CAMPAIGN_KEYS: [&str; 6] = [
    "name",
    "runs",
    "master_seed",
    "base",
    "wall_timeout_s",
    "keep",
];
const SUCCESS_KEYS: [&str; 4] = [
    "settle_band_m",
    "settle_window_s",
    "criterion",
    "safe_gap_max_m",
];

fn int(t: &Table, k: &str, what: &str) -> Result<Option<i64>> {
    match t.get(k) {
        None => Ok(None),
        Some(Value::Integer(i)) => Ok(Some(*i)),
        Some(v) => Err(Error::value("", format!("{what}.{k}"), v, "an integer")),
    }
}

fn float(t: &Table, k: &str, what: &str) -> Result<Option<f64>> {
    match t.get(k) {
        None => Ok(None),
        Some(Value::Integer(i)) => Ok(Some(*i as f64)),
        Some(Value::Float(x)) => Ok(Some(*x)),
        Some(v) => Err(Error::value("", format!("{what}.{k}"), v, "a number")),
    }
}

fn known_keys(t: &Table, section: &str, allowed: &[&str]) -> Result<()> {
    match t.keys().find(|k| !allowed.contains(&k.as_str())) {
        Some(k) => Err(Error::unknown(
            "",
            format!("key {section}.{k}"),
            allowed.join(", "),
        )),
        None => Ok(()),
    }
}

impl Campaign {
    /// Reads a campaign file.
    pub fn from_file(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).at(path, FileOp::Read)?;
        Self::from_str(&text, path)
    }

    /// Parses campaign text; `path` names it in errors and anchors a relative `base`.
    #[allow(clippy::should_implement_trait)]
    pub fn from_str(text: &str, path: &Path) -> Result<Self> {
        let file = path.display().to_string();
        Self::parse(text, path).map_err(|e| match e {
            // A base scenario's error names its own file already.
            e @ Error::Scenario(_) => e,
            e => e.within(&file),
        })
    }

    fn parse(text: &str, path: &Path) -> Result<Self> {
        let file = path.display().to_string();
        let root: Table = toml::from_str(text)
            .map_err(|x| Error::content(path, "", x.message().trim().replace('\n', " ")))?;
        if let Some(k) = root.keys().find(|k| !SECTIONS.contains(&k.as_str())) {
            return Err(Error::unknown(
                "",
                format!("section [{k}]"),
                "[campaign], [success], [base], [dispersions]",
            ));
        }
        let empty = Table::new();
        let sect = |name: &str| -> Result<&Table> {
            match root.get(name) {
                None => Ok(&empty),
                Some(Value::Table(t)) => Ok(t),
                Some(v) => Err(Error::value("", format!("[{name}]"), v, "a table")),
            }
        };
        let c = sect("campaign")?;
        known_keys(c, "campaign", &CAMPAIGN_KEYS)?;
        let runs = int(c, "runs", "campaign")?
            .ok_or_else(|| Error::missing("", "campaign.runs", "it is required"))?;
        if !(1..=10_000_000).contains(&runs) {
            return Err(Error::value("", "campaign.runs", runs, "1 ..= 10000000"));
        }
        let master_seed = int(c, "master_seed", "campaign")?
            .ok_or_else(|| Error::missing("", "campaign.master_seed", "it is required"))?;
        if master_seed < 0 {
            return Err(Error::value(
                "",
                "campaign.master_seed",
                master_seed,
                ">= 0",
            ));
        }
        let wall_timeout_s = float(c, "wall_timeout_s", "campaign")?.unwrap_or(300.0);
        if !(wall_timeout_s.is_finite() && (0.1..=86_400.0).contains(&wall_timeout_s)) {
            return Err(Error::value(
                "",
                "campaign.wall_timeout_s",
                wall_timeout_s,
                "0.1 ..= 86400",
            ));
        }
        let keep = match c.get("keep") {
            None => Keep::Failed,
            Some(v) => match v.as_str() {
                Some("none") => Keep::None,
                Some("failed") => Keep::Failed,
                Some("all") => Keep::All,
                _ => {
                    return Err(Error::value(
                        "",
                        "campaign.keep",
                        v,
                        "\"none\", \"failed\" or \"all\"",
                    ))
                }
            },
        };
        let name = match c.get("name") {
            None => path
                .file_stem()
                .map_or("campaign".to_string(), |s| s.to_string_lossy().into_owned()),
            Some(Value::String(s)) if !s.is_empty() => s.clone(),
            Some(v) => return Err(Error::value("", "campaign.name", v, "a non-empty string")),
        };

        let s = sect("success")?;
        known_keys(s, "success", &SUCCESS_KEYS)?;
        let d = Success::default();
        let criterion = match s.get("criterion") {
            None => d.criterion,
            Some(Value::String(v)) if v == "settle" => Criterion::Settle,
            Some(Value::String(v)) if v == "safe" => Criterion::Safe,
            Some(v) => {
                return Err(Error::value(
                    "",
                    "success.criterion",
                    v,
                    "\"settle\" or \"safe\"",
                ))
            }
        };
        let success = Success {
            criterion,
            settle_band_m: float(s, "settle_band_m", "success")?.unwrap_or(d.settle_band_m),
            settle_window_s: float(s, "settle_window_s", "success")?.unwrap_or(d.settle_window_s),
            safe_gap_max_m: float(s, "safe_gap_max_m", "success")?.unwrap_or(d.safe_gap_max_m),
        };
        if !(success.safe_gap_max_m > 0.0 && success.safe_gap_max_m.is_finite()) {
            return Err(Error::value(
                "",
                "success.safe_gap_max_m",
                success.safe_gap_max_m,
                "> 0",
            ));
        }
        if !(success.settle_band_m > 0.0 && success.settle_band_m.is_finite()) {
            return Err(Error::value(
                "",
                "success.settle_band_m",
                success.settle_band_m,
                "> 0",
            ));
        }
        if !(success.settle_window_s >= 0.0 && success.settle_window_s.is_finite()) {
            return Err(Error::value(
                "",
                "success.settle_window_s",
                success.settle_window_s,
                ">= 0",
            ));
        }

        // The base scenario: the file (if any), then the inline [base] over it.
        let dir = path.parent().unwrap_or(Path::new("."));
        let mut base = Table::new();
        let mut base_dir = dir.to_path_buf();
        match c.get("base") {
            None => {}
            Some(Value::String(b)) => {
                let bp = dir.join(b);
                let bt = std::fs::read_to_string(&bp)
                    .at(&bp, FileOp::Read)
                    .map_err(|x| x.within(format!("campaign.base = {b:?}")))?;
                // Validated as a scenario of its own first, so its errors name its file.
                Scenario::from_toml_str(&bt, &bp.display().to_string())?;
                base = toml::from_str(&bt).map_err(|x| Error::content(&bp, "", x.message()))?;
                base_dir = bp.parent().map_or(base_dir, Path::to_path_buf);
            }
            Some(v) => return Err(Error::value("", "campaign.base", v, "a path string")),
        }
        merge_tables(&mut base, sect("base")?);
        // A gain file is relative to its scenario file; the run's scenario lives elsewhere.
        if let Some(Value::Table(ctl)) = base.get_mut("control") {
            if let Some(Value::String(g)) = ctl.get("gain_file") {
                let abs = absolute(&base_dir.join(g));
                ctl.insert("gain_file".into(), Value::String(abs.display().to_string()));
            }
        }
        let base_text = toml::to_string(&base).map_err(|x| Error::failed("[base]", x))?;
        let nominal = Scenario::from_toml_str(&base_text, &format!("{file} (base)"))?;
        if nominal.run.mode != interfaces::scenario::RunMode::Lockstep {
            return Err(Error::value(
                "a campaign runs in lockstep",
                "run.mode of the base",
                "\"realtime\"",
                "\"lockstep\"",
            ));
        }

        let mut flat = Vec::new();
        flatten("", sect("dispersions")?, &mut flat)?;
        let mut dispersions = Vec::new();
        for (key, t) in &flat {
            let (section, field) = target_of(key)?;
            let dist = Dist::parse(key, t)?;
            if let Some(o) = dispersions
                .iter()
                .find(|d: &&Dispersion| d.section == section && d.field == field)
            {
                return Err(Error::conflict(
                    "",
                    format!("dispersions.{key} and dispersions.{}", o.key),
                    format!("both set {section}.{field}"),
                ));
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

    /// The nominal target separation rho_target the fsw holds (its design model), in metres.
    pub fn target_rho_m(&self) -> f64 {
        design_target_rho_m(&self.nominal.formation, self.nominal.control.target)
    }

    /// Draws run `index`: its seed, values and scenario. An error names the value
    /// that the scenario refused (e.g. a normal draw below a key's range).
    pub fn draw(&self, index: u64) -> Result<DrawnRun> {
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
                match vector_component(&d.field) {
                    // One component of a 3-vector: the others as the base has them
                    // (zeros where it has none: the scenario then names a bad default).
                    Some((name, i)) => {
                        let arr = st
                            .entry(name.to_string())
                            .or_insert_with(|| Value::Array(vec![Value::Float(0.0); 3]));
                        if let Value::Array(a) = arr {
                            if let Some(slot) = a.get_mut(i) {
                                *slot = Value::Float(v);
                            }
                        }
                    }
                    None => {
                        st.insert(d.field.clone(), Value::Float(v));
                    }
                }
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
        text.push_str(&toml::to_string(&t).map_err(|x| Error::failed(format!("run {index}"), x))?);
        let scenario = Scenario::from_toml_str(&text, &format!("run {index}"))?;
        // The values the children read are the values drawn, to the bit.
        for (d, v) in self.dispersions.iter().zip(&values) {
            let back = read_back(&scenario, &d.section, &d.field);
            if back.map(f64::to_bits) != Some(v.to_bits()) {
                return Err(Error::failed(
                    format!("{} = {v}", d.key),
                    format!("did not survive the scenario file (read back {back:?})"),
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

    /// `[success]` as JSON: the settle keys, and the safe criterion's only when chosen
    /// (so a settle campaign's files keep their bytes).
    fn success_json(&self) -> serde_json::Value {
        let s = &self.success;
        let mut j = serde_json::json!({
            "settle_band_m": s.settle_band_m,
            "settle_window_s": s.settle_window_s,
        });
        if s.criterion == Criterion::Safe {
            j["criterion"] = "safe".into();
            j["safe_gap_max_m"] = s.safe_gap_max_m.into();
        }
        j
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
            "success": self.success_json(),
            "nominal": {
                "target": match self.nominal.control.target { Target::Near => "near", Target::Far => "far" },
                "rho_target_m": super::rows::json_num(self.target_rho_m()),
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
    match vector_component(field) {
        Some((name, i)) => v.get(section)?.get(name)?.get(i)?.as_f64(),
        None => v.get(section)?.get(field)?.as_f64(),
    }
}

/// `target` root of `p` in the fsw's design model (`fsw_core::design::target_equilibrium`),
/// NaN if none: the separation the fsw holds.
pub fn design_target_rho_m(p: &interfaces::FormationParams, target: Target) -> f64 {
    fsw_core::design::target_equilibrium(p, target).map_or(f64::NAN, |e| e.rho_m)
}

fn absolute(p: &Path) -> PathBuf {
    std::fs::canonicalize(p).unwrap_or_else(|_| {
        std::env::current_dir()
            .map(|d| d.join(p))
            .unwrap_or_else(|_| p.to_path_buf())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn camp(disp: &str) -> Result<Campaign> {
        Campaign::from_str(
            &format!("[campaign]\nruns = 10\nmaster_seed = 3\n[dispersions]\n{disp}\n"),
            Path::new("t.toml"),
        )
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
            assert_eq!(e.exit_code(), crate::EXIT_USAGE, "{bad}: {e}");
            let e = e.to_string();
            assert!(e.starts_with("t.toml: dispersions."), "{bad}: {e}");
            assert!(!e.contains('\n'), "{bad}: {e}");
        }
    }

    /// The frozen-image truth's keys disperse too: scalars of `[truth]` and
    /// `[environment]`, and one component of a 3-vector at a time, the others kept.
    #[test]
    fn frozen_image_keys_disperse_one_vector_component_at_a_time() {
        let c = Campaign::from_str(
            "[campaign]\nruns = 4\nmaster_seed = 3\n[base.truth]\nmodel = \"frozen-image\"\nfrozen_dipole = \"fixed\"\ninertia1_kg_m2 = [3.6, 3.6, 3.6]\n[base.environment]\ndrag = true\ndensity_kg_m3 = 1e-12\n[dispersions]\n\"truth.mu_fc_am2\" = { dist = \"uniform\", min = 0.2, max = 0.25 }\n\"truth.inertia1_kg_m2[1]\" = { dist = \"uniform\", min = 3.0, max = 4.0 }\n\"initial.d_att2_rad[2]\" = { dist = \"uniform\", min = -0.01, max = 0.01 }\n\"environment.cd1\" = { dist = \"uniform\", min = 2.0, max = 2.4 }\n",
            Path::new("t.toml"),
        )
        .unwrap();
        let r = c.draw(1).unwrap();
        let s = &r.scenario;
        // The dispersions come in the campaign's key order: find each by its key.
        let v = |key: &str| {
            let i = c.dispersions.iter().position(|d| d.key == key).unwrap();
            r.values[i]
        };
        assert_eq!(s.truth.mu_fc_am2, Some(v("truth.mu_fc_am2")));
        assert_eq!(
            s.truth.inertia1_kg_m2,
            Some([3.6, v("truth.inertia1_kg_m2[1]"), 3.6])
        );
        assert_eq!(
            s.initial.d_att2_rad,
            Some([0.0, 0.0, v("initial.d_att2_rad[2]")])
        );
        assert_eq!(s.environment.cd1, Some(v("environment.cd1")));
        for bad in [
            "\"truth.inertia1_kg_m2[3]\" = { dist = \"uniform\", min = 3.0, max = 4.0 }",
            "\"environment.j3\" = { dist = \"uniform\", min = 0.0, max = 1.0 }",
        ] {
            let e = camp(bad).unwrap_err().to_string();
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
}
