//! The navigation figures of one run (`[nav] filter = "kalman"`): fsw's
//! `estimate.csv` against plant-sim's truth in `telemetry.csv`, joined on `seq`.
//!
//! This module owns the `summary.json` keys `nav_rho_err_rms_m`,
//! `nav_u1_err_rms_m_s`, `nav_mean_nis`, `nav_rejected` and `nav_rows` (all `null`
//! for a run without an estimate) and the plots `estimate_rho.svg` and
//! `estimate_u1.svg`: the estimate minus the truth with the filter's own +-3 sigma
//! band. Why the error and not the two curves: at the far root rho is 0.70 m and
//! the filter's sigma a few micrometres, so estimate and truth drawn in full values
//! are one line; their difference against the band is what shows consistency.
//!
//! The RMS figures are over every row with a truth row of the same `seq` (the
//! start included: the filter starts from the first measurement, so its start error
//! is the sensor's); the mean NIS is over the rows that had an update.

use crate::launcher::error::{Error, Result};
use crate::report::plots::MAX_POINTS_PER_CURVE;
use crate::report::telemetry::{decimate, Telemetry};
use fsw_linux::plot::{draw_svg, LinePlot, Series};
use interfaces::files::estimate;
use interfaces::files::telemetry::Table;
use serde_json::{json, Value};
use std::collections::HashMap;
use std::path::Path;

/// What a run's estimate says about its filter.
#[derive(Debug, Clone, PartialEq)]
pub struct NavFigures {
    /// RMS of rho_est - rho over the joined rows, in m.
    pub rho_err_rms_m: f64,
    /// RMS of u1_est - u1 over the joined rows, in m/s.
    pub u1_err_rms_m_s: f64,
    /// Mean NIS over the rows with an update (expected 3).
    pub mean_nis: f64,
    /// Measurements the filter rejected (the last row's count).
    pub rejected: u64,
    /// Rows joined with the truth.
    pub rows: usize,
    /// (t, rho_est - rho), (t, +3 sd), (t, -3 sd), decimated.
    rho_curves: [Vec<(f64, f64)>; 3],
    /// (t, u1_est - u1), (t, +3 sd), (t, -3 sd), decimated.
    u1_curves: [Vec<(f64, f64)>; 3],
}

/// Reads `dir/estimate.csv` and joins it with the truth; `Ok(None)` when the run has
/// no estimate (no filter).
pub fn read(dir: &Path, tel: &Telemetry) -> Result<Option<NavFigures>> {
    let path = dir.join(estimate::FILE_NAME);
    let Ok(text) = std::fs::read_to_string(&path) else {
        return Ok(None);
    };
    let names: Vec<&str> = estimate::HEADER.split(',').collect();
    let est =
        Table::parse_with(&text, &names).map_err(|e| Error::content(&path, e.at(), e.what()))?;
    Ok(Some(join(&est, tel)))
}

/// The figures of estimate rows held in memory (a campaign's in-process run): the
/// rows as `estimate.csv` holds them, read by the file's reader, so the figures are
/// those [`read`] gives for the written file.
pub fn from_estimates(rows: &[estimate::Row], tel: &Telemetry) -> Result<NavFigures> {
    let mut text = Vec::new();
    estimate::write_rows(&mut text, rows).map_err(|e| Error::failed("estimate rows", e))?;
    let text = String::from_utf8_lossy(&text);
    let names: Vec<&str> = estimate::HEADER.split(',').collect();
    let est = Table::parse_with(&text, &names)
        .map_err(|e| Error::content(Path::new(estimate::FILE_NAME), e.at(), e.what()))?;
    Ok(join(&est, tel))
}

fn join(est: &Table, tel: &Telemetry) -> NavFigures {
    let truth_row: HashMap<u64, usize> = tel
        .col("seq")
        .iter()
        .enumerate()
        .map(|(i, s)| (*s as u64, i))
        .collect();
    let (t, seq) = (est.col("t_s"), est.col("seq"));
    let (rho_e, u1_e) = (est.col("rho_est_m"), est.col("u1_est_m_s"));
    let (rho_sd, u1_sd) = (est.col("rho_est_sd_m"), est.col("u1_est_sd_m_s"));
    let (nis, rej) = (est.col("nis"), est.col("rejected"));
    let (rho_t, u1_t) = (tel.col("rho_m"), tel.col("u1_m_s"));
    let (mut se_rho, mut se_u1, mut n) = (0.0, 0.0, 0usize);
    let mut rho_c: [Vec<(f64, f64)>; 3] = Default::default();
    let mut u1_c: [Vec<(f64, f64)>; 3] = Default::default();
    for i in 0..est.rows() {
        let Some(&j) = truth_row.get(&(seq[i] as u64)) else {
            continue;
        };
        let (er, eu) = (rho_e[i] - rho_t[j], u1_e[i] - u1_t[j]);
        se_rho += er * er;
        se_u1 += eu * eu;
        n += 1;
        rho_c[0].push((t[i], er));
        rho_c[1].push((t[i], 3.0 * rho_sd[i]));
        rho_c[2].push((t[i], -3.0 * rho_sd[i]));
        u1_c[0].push((t[i], eu));
        u1_c[1].push((t[i], 3.0 * u1_sd[i]));
        u1_c[2].push((t[i], -3.0 * u1_sd[i]));
    }
    let (sum, k) = nis
        .iter()
        .filter(|v| v.is_finite())
        .fold((0.0, 0usize), |(s, k), v| (s + v, k + 1));
    let rms = |se: f64| {
        if n > 0 {
            (se / n as f64).sqrt()
        } else {
            f64::NAN
        }
    };
    let thin = |c: [Vec<(f64, f64)>; 3]| c.map(|v| decimate(&v, MAX_POINTS_PER_CURVE));
    NavFigures {
        rho_err_rms_m: rms(se_rho),
        u1_err_rms_m_s: rms(se_u1),
        mean_nis: if k > 0 { sum / k as f64 } else { f64::NAN },
        rejected: rej.last().copied().filter(|v| v.is_finite()).unwrap_or(0.0) as u64,
        rows: n,
        rho_curves: thin(rho_c),
        u1_curves: thin(u1_c),
    }
}

fn num(v: f64) -> Value {
    serde_json::Number::from_f64(v).map_or(Value::Null, Value::Number)
}

/// The `summary.json` keys this module owns, `null` without an estimate.
pub fn summary_keys(f: Option<&NavFigures>) -> [(&'static str, Value); 5] {
    match f {
        Some(f) => [
            ("nav_rho_err_rms_m", num(f.rho_err_rms_m)),
            ("nav_u1_err_rms_m_s", num(f.u1_err_rms_m_s)),
            ("nav_mean_nis", num(f.mean_nis)),
            ("nav_rejected", json!(f.rejected)),
            ("nav_rows", json!(f.rows)),
        ],
        None => [
            ("nav_rho_err_rms_m", Value::Null),
            ("nav_u1_err_rms_m_s", Value::Null),
            ("nav_mean_nis", Value::Null),
            ("nav_rejected", Value::Null),
            ("nav_rows", Value::Null),
        ],
    }
}

/// Draws `dir/estimate_rho.svg` and `dir/estimate_u1.svg`.
pub fn draw(dir: &Path, name: &str, f: &NavFigures) -> Result<()> {
    for (file, what, unit, c) in [
        ("estimate_rho.svg", "rho", "m", &f.rho_curves),
        ("estimate_u1.svg", "u1", "m/s", &f.u1_curves),
    ] {
        let label = format!("{what}_est - {what} (truth)");
        let series = [
            Series {
                label: &label,
                points: &c[0],
                dashed: false,
            },
            Series {
                label: "+3 sigma (filter)",
                points: &c[1],
                dashed: true,
            },
            Series {
                label: "-3 sigma (filter)",
                points: &c[2],
                dashed: true,
            },
        ];
        let path = dir.join(file);
        draw_svg(
            &path,
            &LinePlot {
                title: &format!(
                    "Navigation error of {what} with the filter's 3-sigma band: {name}"
                ),
                x_label: "t [s]",
                y_label: &format!("{what}_est - {what} [{unit}]"),
                series: &series,
                markers: &[],
                y_range: None,
            },
        )
        .map_err(|e| Error::failed("", e))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_estimate_is_joined_with_the_truth_on_seq() {
        let tel = Telemetry::parse(
            "t_s,theta1_rad,theta2_rad,rho_m,u1_m_s,u2_m_s,u3_m_s,mu_cmd_am2,mu_applied_am2,mode,seq\n\
             0,0,0,0.7,0,0,0,0.2,0.2,regulate,0\n\
             0.1,0,0,0.7,1e-6,0,0,0.2,0.2,regulate,1\n\
             0.2,0,0,0.7,0,0,0,0.2,0.2,regulate,2\n",
        )
        .unwrap();
        let mut buf = Vec::new();
        let row = |seq: u64, rho: f64, nis: Option<f64>| estimate::Row {
            t_s: seq as f64 * 0.1,
            seq,
            x: [0.0, 0.0, rho, 0.0, 0.0, 0.0],
            rho_sd_m: 1e-6,
            u1_sd_m_s: 1e-7,
            nis,
            rejected: seq,
        };
        estimate::write_rows(
            &mut buf,
            &[
                row(1, 0.7 + 3e-6, Some(2.0)),
                row(2, 0.7 - 4e-6, None),
                row(9, 0.0, Some(100.0)),
            ],
        )
        .unwrap();
        let text = String::from_utf8(buf).unwrap();
        let est =
            Table::parse_with(&text, &estimate::HEADER.split(',').collect::<Vec<_>>()).unwrap();
        let f = join(&est, &tel);
        // The partial read of `sil run` joins the same.
        let text = crate::report::telemetry::tests::full_file(30);
        let summary = crate::report::telemetry::NAV_COLUMNS;
        let (all, part) = (
            Telemetry::parse(&text).unwrap(),
            Telemetry::parse_columns(&text, Some(&summary)).unwrap(),
        );
        let j = join(&est, &all);
        assert!(j.rows > 0 && j.rho_err_rms_m.is_finite());
        assert_eq!(j, join(&est, &part));
        // seq 9 has no truth row: left out of the errors, not of the NIS.
        assert_eq!(f.rows, 2);
        assert!((f.rho_err_rms_m - (12.5e-12f64).sqrt()).abs() < 1e-12);
        assert!((f.u1_err_rms_m_s - (0.5e-12f64).sqrt()).abs() < 1e-15);
        assert_eq!(f.mean_nis, 51.0);
        assert_eq!(f.rejected, 9);
        let keys = summary_keys(None);
        assert!(keys.iter().all(|(_, v)| v.is_null()));
    }
}
