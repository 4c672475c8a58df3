//! Gain files: a design made on the ground by `fsw-design --gains FILE`, flown by `fsw`.
//!
//! This module owns the file format and its validation. Every key is required;
//! a file designed for another parameter set is refused by its hash, and the
//! formation it was designed for is stored beside it so the message can say
//! which field differs.
//!
//! ```toml
//! version = 1
//! param_hash = "0x1234..."     # FormationParams::hash of the design formation
//! target = "far"
//! rho_ref_m = 0.70001410...
//! mu_bar_am2 = 0.2212
//! k = [0.1277, 0.0, -35.47, -1097.5, -97.39, 0.0]
//! q_diag = [0.0, 0.0, 1000.0, 0.0, 0.0, 0.0]
//! r = 1.0
//! [formation]
//! m1_kg = 100.0   # ... every key of the scenario's [formation]
//! ```

use crate::control::GainSet;
use crate::design::TargetRoot;
use crate::lqr::LqrWeights;
use crate::model::omega_rad_s;
use interfaces::FormationParams;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Current gain-file format version.
pub const GAIN_FILE_VERSION: u32 = 1;

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct GainFile {
    version: u32,
    param_hash: String,
    target: String,
    rho_ref_m: f64,
    mu_bar_am2: f64,
    k: [f64; 6],
    q_diag: [f64; 6],
    r: f64,
    formation: FormationParams,
}

/// Designs about `target` of `p` and renders the gain file text.
pub fn write_gain_file(
    p: &FormationParams,
    target: TargetRoot,
    w: Option<&LqrWeights>,
) -> Result<String, String> {
    let w = w.copied().unwrap_or(crate::design::paper_weights(target));
    let g = GainSet::design(p, target, Some(&w)).map_err(|e| e.to_string())?;
    let f = GainFile {
        version: GAIN_FILE_VERSION,
        param_hash: format!("{:#018x}", p.hash()),
        target: match target {
            TargetRoot::Near => "near".into(),
            TargetRoot::Far => "far".into(),
        },
        rho_ref_m: g.rho_ref_m,
        mu_bar_am2: g.mu_bar_am2,
        k: g.k,
        q_diag: w.q_diag,
        r: w.r,
        formation: *p,
    };
    let body = toml::to_string(&f).map_err(|e| e.to_string())?;
    Ok(format!(
        "# Fluxpin gain file, written by fsw-design. Every key is required.\n{body}"
    ))
}

/// Reads and validates a gain file against the formation `p` it will fly with.
pub fn read_gain_file(path: &Path, p: &FormationParams) -> Result<GainSet, String> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("{file}: cannot read the gain file: {e}"))?;
    parse_gain_file(&text, p).map_err(|e| format!("{file}: {e}"))
}

/// Parses and validates gain-file text against the formation `p`.
pub fn parse_gain_file(text: &str, p: &FormationParams) -> Result<GainSet, String> {
    let f: GainFile =
        toml::from_str(text).map_err(|e| interfaces::scenario::describe_toml_error(text, &e))?;
    // [formation] has serde defaults (for scenarios); in a gain file every key is required.
    let table: toml::Table =
        toml::from_str(text).map_err(|e| interfaces::scenario::describe_toml_error(text, &e))?;
    let keys = toml::Table::try_from(FormationParams::default()).map_err(|e| e.to_string())?;
    let given = table.get("formation").and_then(|v| v.as_table());
    if let Some(missing) = keys
        .keys()
        .find(|k| !given.is_some_and(|g| g.contains_key(*k)))
    {
        return Err(format!(
            "missing field `{missing}` in [formation]: every key is required"
        ));
    }
    if f.version != GAIN_FILE_VERSION {
        return Err(format!(
            "version = {} is not supported: allowed {GAIN_FILE_VERSION}",
            f.version
        ));
    }
    let hash = u64::from_str_radix(f.param_hash.trim_start_matches("0x"), 16).map_err(|_| {
        format!(
            "param_hash = {:?} is not a hexadecimal 64-bit hash",
            f.param_hash
        )
    })?;
    if hash != f.formation.hash() {
        return Err(format!(
            "param_hash = {} does not match the [formation] stored in the file ({:#018x}): the file was edited by hand{}",
            f.param_hash,
            f.formation.hash(),
            differing_field(&f.formation, p).replace("in the scenario", "in the scenario (the set it was designed for, by the hash)")
        ));
    }
    if hash != p.hash() {
        let diff = differing_field(&f.formation, p);
        return Err(format!(
            "designed for another parameter set ({} vs this formation's {:#018x}){diff}",
            f.param_hash,
            p.hash()
        ));
    }
    if !matches!(f.target.as_str(), "near" | "far") {
        return Err(format!(
            "target = {:?}: allowed \"near\" or \"far\"",
            f.target
        ));
    }
    let w = LqrWeights {
        q_diag: f.q_diag,
        r: f.r,
    };
    w.validate().map_err(|e| e.to_string())?;
    let u2 = omega_rad_s(p) * f.rho_ref_m;
    let g = GainSet {
        param_hash: hash,
        rho_ref_m: f.rho_ref_m,
        x_bar: [0.0, 0.0, f.rho_ref_m, 0.0, u2, 0.0],
        mu_bar_am2: f.mu_bar_am2,
        k: f.k,
    };
    g.validate_for(p).map_err(|e| e.to_string())?;
    Ok(g)
}

fn differing_field(a: &FormationParams, b: &FormationParams) -> String {
    let pairs = [
        ("m1_kg", a.m1_kg, b.m1_kg),
        ("m2_kg", a.m2_kg, b.m2_kg),
        ("delta1_m", a.delta1_m, b.delta1_m),
        ("delta2_m", a.delta2_m, b.delta2_m),
        ("d0_m", a.d0_m, b.d0_m),
        ("mu_bar_am2", a.mu_bar_am2, b.mu_bar_am2),
        ("damping_n_s_m", a.damping_n_s_m, b.damping_n_s_m),
        ("altitude_m", a.altitude_m, b.altitude_m),
        ("mu_central_m3_s2", a.mu_central_m3_s2, b.mu_central_m3_s2),
        ("r_central_m", a.r_central_m, b.r_central_m),
        ("s_max_m", a.s_max_m, b.s_max_m),
    ];
    pairs
        .iter()
        .find(|(_, x, y)| x.to_bits() != y.to_bits())
        .map(|(k, x, y)| format!(": formation.{k} = {x} in the gain file, {y} in the scenario"))
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_refusals() {
        let p = FormationParams::default();
        let text = write_gain_file(&p, TargetRoot::Far, None).unwrap();
        let g = parse_gain_file(&text, &p).unwrap();
        assert!((g.k[3] - -1097.5).abs() < 1.0);
        // Another parameter set.
        let q = FormationParams { d0_m: 0.021, ..p };
        let e = parse_gain_file(&text, &q).unwrap_err();
        assert!(
            e.contains("another parameter set") && e.contains("d0_m"),
            "{e}"
        );
        // A missing key.
        let cut: String = text
            .lines()
            .filter(|l| !l.starts_with("r ="))
            .collect::<Vec<_>>()
            .join("\n");
        let e = parse_gain_file(&cut, &p).unwrap_err();
        assert!(e.contains("missing field `r`"), "{e}");
        // A truncated file.
        let e = parse_gain_file(&text[..text.len() / 2], &p).unwrap_err();
        assert!(!e.is_empty());
        // A mistyped value.
        let bad = text.replace("version = 1", "version = \"one\"");
        assert!(parse_gain_file(&bad, &p).is_err());
        // A non-zero out-of-plane gain.
        let k_line = text.lines().find(|l| l.starts_with("k =")).unwrap();
        let bad = text.replace(k_line, "k = [0.1, 1.0, -35.0, -1097.0, -97.0, 0.0]");
        let e = parse_gain_file(&bad, &p).unwrap_err();
        assert!(e.contains("k[1]"), "{e}");
    }
}
