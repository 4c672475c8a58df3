//! The distributions a dispersed key is drawn from (`uniform`, `normal`,
//! `truncated_normal`): their parsing from a campaign file's inline table,
//! their validation, their draws and their JSON form.

use super::rng::SplitMix64;
use crate::launcher::error::{Error, Result};
use toml::{Table, Value};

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
    pub fn sample(&self, rng: &mut SplitMix64) -> Result<f64> {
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
                Err(Error::failed(
                    format!("truncated_normal(mean {mean}, sd {sd})"),
                    format!("no value in {min} ..= {max} after {MAX_REJECTIONS} draws"),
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

    /// Parses the inline table of dispersion `key` (e.g. `{ dist = "uniform", min = 0, max = 1 }`).
    pub fn parse(key: &str, t: &Table) -> Result<Self> {
        let at = format!("dispersions.{key}");
        let name = t
            .get("dist")
            .and_then(Value::as_str)
            .ok_or_else(|| Error::missing(&at, "`dist`", "uniform, normal, truncated_normal"))?;
        let allowed: &[&str] = match name {
            "uniform" => &["dist", "min", "max"],
            "normal" => &["dist", "mean", "sd"],
            "truncated_normal" => &["dist", "mean", "sd", "min", "max"],
            other => {
                return Err(Error::unknown(
                    &at,
                    format!("dist `{other}`"),
                    "uniform, normal, truncated_normal",
                ))
            }
        };
        if let Some(k) = t.keys().find(|k| !allowed.contains(&k.as_str())) {
            return Err(Error::unknown(
                &at,
                format!("field `{k}` for dist `{name}`"),
                allowed.join(", "),
            ));
        }
        let num = |f: &str| -> Result<f64> {
            let v = t.get(f).ok_or_else(|| {
                Error::missing(&at, format!("`{f}`"), format!("`{name}` needs it"))
            })?;
            let x = match v {
                Value::Float(x) => *x,
                Value::Integer(i) => *i as f64,
                _ => return Err(Error::value("", format!("{at}.{f}"), v, "a number")),
            };
            if !x.is_finite() {
                return Err(Error::value("", format!("{at}.{f}"), x, "a finite number"));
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
                return Err(Error::value(&at, "min", min, format!("< max = {max}")))
            }
            _ => {}
        }
        match d {
            Dist::Normal { sd, .. } | Dist::TruncatedNormal { sd, .. }
                if sd <= 0.0 || sd.is_nan() =>
            {
                return Err(Error::value(&at, "sd", sd, "> 0"))
            }
            _ => {}
        }
        if let Dist::TruncatedNormal { mean, sd, min, max } = d {
            if max < mean - 6.0 * sd || min > mean + 6.0 * sd {
                return Err(Error::value(
                    &at,
                    "the window",
                    format!("{min} ..= {max}"),
                    format!("within 6 sd ({sd}) of the mean {mean}"),
                ));
            }
        }
        Ok(d)
    }
}
