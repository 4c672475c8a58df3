//! One row of `runs.csv` ([`RunRow`]): its columns ([`header`]), how a number
//! is written (shortest round trip, empty when not finite) and read back.
//! Format described in [`super::results`].

use crate::launcher::error::{Error, Result};
use serde_json::Value;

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
    /// RMS of rho_est - rho over the run (`[nav] filter = "kalman"`; NaN without), in m.
    pub nav_rho_err_rms_m: f64,
    /// RMS of u1_est - u1 over the run, in m/s (NaN without a filter).
    pub nav_u1_err_rms_m_s: f64,
    /// Mean NIS of the filter's updates (NaN without a filter).
    pub nav_mean_nis: f64,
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
            nav_rho_err_rms_m: f64::NAN,
            nav_u1_err_rms_m_s: f64::NAN,
            nav_mean_nis: f64::NAN,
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
        for v in [
            self.nav_rho_err_rms_m,
            self.nav_u1_err_rms_m_s,
            self.nav_mean_nis,
        ] {
            cells.push(fmt_f64(v));
        }
        cells.push(self.reason.replace([',', '\n', '\r', '"'], " "));
        cells.join(",")
    }

    /// Parses a line written by [`RunRow::to_line`] with `n_values` dispersed values.
    /// The error names the cell that is wrong; the caller adds the file and line.
    pub fn parse(line: &str, n_values: usize) -> Result<Self> {
        let n = 2 + n_values + 1 + 9 + 6;
        let c: Vec<&str> = line.splitn(n, ',').collect();
        if c.len() != n {
            return Err(Error::value("", "cells", c.len(), format!("exactly {n}")));
        }
        let f = |s: &str| -> Result<f64> {
            if s.is_empty() {
                Ok(f64::NAN)
            } else {
                s.parse()
                    .map_err(|_| Error::value("", "cell", format!("`{s}`"), "a number"))
            }
        };
        let u = |s: &str| {
            s.parse::<u64>()
                .map_err(|_| Error::value("", "cell", format!("`{s}`"), "an integer"))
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
        r.nav_rho_err_rms_m = f(c[k + 12])?;
        r.nav_u1_err_rms_m_s = f(c[k + 13])?;
        r.nav_mean_nis = f(c[k + 14])?;
        r.reason = c[k + 15].to_string();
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
        "nav_rho_err_rms_m",
        "nav_u1_err_rms_m_s",
        "nav_mean_nis",
        "reason",
    ] {
        h.push(c.to_string());
    }
    h.join(",")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_round_trip() {
        let mut r = RunRow::new(7, 123, vec![0.1, f64::NAN, -3e-9]);
        r.outcome = "contact".into();
        r.reason = "spacecraft in contact, rho = 0.5 m".into();
        r.final_rho_m = 0.7000001;
        r.rho_target_m = 0.7;
        r.mode_changes = Some(2);
        r.nav_mean_nis = 3.01;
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
