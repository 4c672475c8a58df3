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

use fsw_core::control::GainSet;
use fsw_core::design::TargetRoot;
use fsw_core::lqr::LqrWeights;
use fsw_core::model::omega_rad_s;
use interfaces::FormationParams;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::{Path, PathBuf};

/// Current gain-file format version.
pub const GAIN_FILE_VERSION: u32 = 1;

/// Why a gain file was refused, or could not be written: each names the key and what
/// was wrong with its value.
#[derive(Debug, Clone, PartialEq)]
pub enum GainFileError {
    /// The file could not be read.
    Read {
        /// The file.
        path: PathBuf,
        /// The OS's reason.
        cause: String,
    },
    /// The text is not TOML of the gain-file shape (the message names the line and key).
    Syntax(String),
    /// A `[formation]` key is missing (every key is required in a gain file).
    MissingFormationKey(String),
    /// `version` is not [`GAIN_FILE_VERSION`].
    Version(u32),
    /// `param_hash` is not a hexadecimal 64-bit hash.
    HashSyntax(String),
    /// `param_hash` does not match the `[formation]` stored beside it.
    EditedByHand {
        /// `param_hash` as written.
        param_hash: String,
        /// The hash of the stored `[formation]`.
        stored: u64,
        /// The first field that differs from the scenario's, if any (a sentence tail).
        diff: String,
    },
    /// The file was designed for another formation than the one it would fly.
    OtherFormation {
        /// `param_hash` as written.
        param_hash: String,
        /// The hash of the formation it would fly.
        flying: u64,
        /// The first field that differs (a sentence tail).
        diff: String,
    },
    /// `target` is neither "near" nor "far".
    Target(String),
    /// The weights, the gains or the design are out of their ranges (the message names
    /// the key, e.g. `k[1]`).
    Value(String),
    /// An error of the file at `path`.
    In {
        /// The file.
        path: PathBuf,
        /// What was wrong in it.
        error: Box<GainFileError>,
    },
}

impl fmt::Display for GainFileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            GainFileError::Read { path, cause } => {
                write!(f, "{}: cannot read the gain file: {cause}", path.display())
            }
            GainFileError::Syntax(m) | GainFileError::Value(m) => f.write_str(m),
            GainFileError::MissingFormationKey(k) => {
                write!(f, "missing field `{k}` in [formation]: every key is required")
            }
            GainFileError::Version(v) => write!(
                f,
                "version = {v} is not supported: allowed {GAIN_FILE_VERSION}"
            ),
            GainFileError::HashSyntax(h) => {
                write!(f, "param_hash = {h:?} is not a hexadecimal 64-bit hash")
            }
            GainFileError::EditedByHand {
                param_hash,
                stored,
                diff,
            } => write!(
                f,
                "param_hash = {param_hash} does not match the [formation] stored in the file ({stored:#018x}): the file was edited by hand{diff}"
            ),
            GainFileError::OtherFormation {
                param_hash,
                flying,
                diff,
            } => write!(
                f,
                "designed for another parameter set ({param_hash} vs this formation's {flying:#018x}){diff}"
            ),
            GainFileError::Target(t) => write!(f, "target = {t:?}: allowed \"near\" or \"far\""),
            GainFileError::In { path, error } => write!(f, "{}: {error}", path.display()),
        }
    }
}

impl std::error::Error for GainFileError {}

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
) -> Result<String, GainFileError> {
    let w = w
        .copied()
        .unwrap_or(fsw_core::design::paper_weights(target));
    let g =
        GainSet::design(p, target, Some(&w)).map_err(|e| GainFileError::Value(e.to_string()))?;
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
    let body = toml::to_string(&f).map_err(|e| GainFileError::Syntax(e.to_string()))?;
    Ok(format!(
        "# Fluxpin gain file, written by fsw-design. Every key is required.\n{body}"
    ))
}

/// Reads and validates a gain file against the formation `p` it will fly with.
pub fn read_gain_file(path: &Path, p: &FormationParams) -> Result<GainSet, GainFileError> {
    let text = std::fs::read_to_string(path).map_err(|e| GainFileError::Read {
        path: path.to_path_buf(),
        cause: e.to_string(),
    })?;
    parse_gain_file(&text, p).map_err(|e| GainFileError::In {
        path: path.to_path_buf(),
        error: Box::new(e),
    })
}

/// Parses and validates gain-file text against the formation `p`.
pub fn parse_gain_file(text: &str, p: &FormationParams) -> Result<GainSet, GainFileError> {
    let syntax = |e: toml::de::Error| {
        GainFileError::Syntax(interfaces::scenario::describe_toml_error(text, &e))
    };
    let f: GainFile = toml::from_str(text).map_err(syntax)?;
    // [formation] has serde defaults (for scenarios); in a gain file every key is required.
    let table: toml::Table = toml::from_str(text).map_err(syntax)?;
    let keys = toml::Table::try_from(FormationParams::default())
        .map_err(|e| GainFileError::Syntax(e.to_string()))?;
    let given = table.get("formation").and_then(|v| v.as_table());
    if let Some(missing) = keys
        .keys()
        .find(|k| !given.is_some_and(|g| g.contains_key(*k)))
    {
        return Err(GainFileError::MissingFormationKey(missing.clone()));
    }
    if f.version != GAIN_FILE_VERSION {
        return Err(GainFileError::Version(f.version));
    }
    let hash = u64::from_str_radix(f.param_hash.trim_start_matches("0x"), 16)
        .map_err(|_| GainFileError::HashSyntax(f.param_hash.clone()))?;
    if hash != f.formation.hash() {
        return Err(GainFileError::EditedByHand {
            param_hash: f.param_hash.clone(),
            stored: f.formation.hash(),
            diff: differing_field(&f.formation, p).replace(
                "in the scenario",
                "in the scenario (the set it was designed for, by the hash)",
            ),
        });
    }
    if hash != p.hash() {
        return Err(GainFileError::OtherFormation {
            param_hash: f.param_hash.clone(),
            flying: p.hash(),
            diff: differing_field(&f.formation, p),
        });
    }
    if !matches!(f.target.as_str(), "near" | "far") {
        return Err(GainFileError::Target(f.target.clone()));
    }
    let w = LqrWeights {
        q_diag: f.q_diag,
        r: f.r,
    };
    w.validate()
        .map_err(|e| GainFileError::Value(e.to_string()))?;
    let u2 = omega_rad_s(p) * f.rho_ref_m;
    let g = GainSet {
        param_hash: hash,
        rho_ref_m: f.rho_ref_m,
        x_bar: [0.0, 0.0, f.rho_ref_m, 0.0, u2, 0.0],
        mu_bar_am2: f.mu_bar_am2,
        k: f.k,
    };
    g.validate_for(p)
        .map_err(|e| GainFileError::Value(e.to_string()))?;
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
        assert!(matches!(e, GainFileError::OtherFormation { .. }), "{e:?}");
        let e = e.to_string();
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
        let e = parse_gain_file(&cut, &p).unwrap_err().to_string();
        assert!(e.contains("missing field `r`"), "{e}");
        // A truncated file.
        let e = parse_gain_file(&text[..text.len() / 2], &p).unwrap_err();
        assert!(matches!(e, GainFileError::Syntax(_)), "{e:?}");
        // A mistyped value.
        let bad = text.replace("version = 1", "version = \"one\"");
        assert!(parse_gain_file(&bad, &p).is_err());
        // A non-zero out-of-plane gain.
        let k_line = text.lines().find(|l| l.starts_with("k =")).unwrap();
        let bad = text.replace(k_line, "k = [0.1, 1.0, -35.0, -1097.0, -97.0, 0.0]");
        let e = parse_gain_file(&bad, &p).unwrap_err().to_string();
        assert!(e.contains("k[1]"), "{e}");
    }
}
