//! `estimate.csv`: the fsw's navigation estimate, one row per control cycle.
//!
//! This module owns the file format, for the writer (the fsw runner, when
//! `[nav] filter = "kalman"`) and every reader (`sil`, the tests): one header row
//! ([`HEADER`], the names of [`COLUMNS`]), one row per control cycle on which the
//! filter had an estimate, in the quantities and units of `telemetry.csv` (full
//! values: `rho_est_m` near 0.70 at the far root). A row holds the estimate after the
//! measurement of cycle `seq`, the one the command of that cycle used; the filter's own
//! one-sigma figures; `nis`, the normalized innovation squared over (theta1, theta2,
//! rho), empty on a cycle without an update; `rejected`, the measurements rejected so
//! far. Numbers in Rust's `{}` form for `f64` (the shortest text that parses back to
//! the same bits), as in telemetry.csv, so a lockstep run gives the same bytes every time.
//!
//! ```
//! use interfaces::files::estimate::{write_rows, Row, HEADER};
//! use interfaces::files::telemetry::Table;
//! let mut buf = Vec::new();
//! let r = Row { t_s: 0.1, seq: 1, x: [0.0, 0.0, 0.705, 0.0, 7.6e-4, 0.0], nis: None, ..Row::default() };
//! write_rows(&mut buf, &[r])?;
//! let text = String::from_utf8(buf).unwrap();
//! assert!(text.starts_with(HEADER));
//! assert!(text.ends_with("\n0.1,1,0,0,0.705,0,0.00076,0,0,0,,0\n"));
//! let t = Table::parse_with(&text, &HEADER.split(',').collect::<Vec<_>>()).unwrap();
//! assert!(t.col("nis")[0].is_nan());
//! # Ok::<(), std::io::Error>(())
//! ```

use super::text::{push_f64, push_f64_cells, push_int};
use std::io::{self, BufWriter, Write};
use std::string::String;

use super::telemetry::Column;

/// The file's name in a run directory.
pub const FILE_NAME: &str = "estimate.csv";

const fn col(name: &'static str, unit: &'static str) -> Column {
    Column { name, unit }
}

/// Every column, in file order (a contract tools outside read: kept exactly).
pub const COLUMNS: [Column; 12] = [
    col("t_s", "s"),
    col("seq", "1"),
    col("theta1_est_rad", "rad"),
    col("theta2_est_rad", "rad"),
    col("rho_est_m", "m"),
    col("u1_est_m_s", "m/s"),
    col("u2_est_m_s", "m/s"),
    col("u3_est_m_s", "m/s"),
    col("rho_est_sd_m", "m"),
    col("u1_est_sd_m_s", "m/s"),
    col("nis", "1"),
    col("rejected", "1"),
];

/// The header row (without its newline): the names of [`COLUMNS`], comma-separated.
pub const HEADER: &str = "t_s,seq,theta1_est_rad,theta2_est_rad,rho_est_m,u1_est_m_s,u2_est_m_s,u3_est_m_s,rho_est_sd_m,u1_est_sd_m_s,nis,rejected";

/// One row: the estimate a control cycle's command used.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Row {
    /// Time the cycle was judged at, in s.
    pub t_s: f64,
    /// Sequence number of the plant sample of the cycle (the last one seen on a stale cycle).
    pub seq: u64,
    /// The estimate [theta1 rad, theta2 rad, rho m, u1 m/s, u2 m/s, u3 m/s].
    pub x: [f64; 6],
    /// The filter's one-sigma of rho, in m.
    pub rho_sd_m: f64,
    /// The filter's one-sigma of u1, in m/s.
    pub u1_sd_m_s: f64,
    /// NIS of the cycle's update (`None`: no update this cycle; an empty cell).
    pub nis: Option<f64>,
    /// Measurements rejected so far.
    pub rejected: u64,
}

impl Row {
    /// Appends the row's line (with its newline) to `line`.
    pub fn format_into(&self, line: &mut String) {
        push_f64(line, self.t_s);
        line.push(',');
        push_int(line, self.seq);
        push_f64_cells(line, self.x);
        push_f64_cells(line, [self.rho_sd_m, self.u1_sd_m_s]);
        line.push(',');
        if let Some(n) = self.nis {
            push_f64(line, n);
        }
        line.push(',');
        push_int(line, self.rejected);
        line.push('\n');
    }
}

/// Writes [`HEADER`] and `rows` to `out` (through one reused line buffer).
pub fn write_rows(out: impl Write, rows: &[Row]) -> io::Result<()> {
    let mut w = BufWriter::with_capacity(1 << 16, out);
    w.write_all(HEADER.as_bytes())?;
    w.write_all(b"\n")?;
    let mut line = String::with_capacity(256);
    for r in rows {
        line.clear();
        r.format_into(&mut line);
        w.write_all(line.as_bytes())?;
    }
    w.flush()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::files::telemetry::Table;

    #[test]
    fn header_is_the_column_names_and_rows_round_trip() {
        let names: Vec<&str> = COLUMNS.iter().map(|c| c.name).collect();
        assert_eq!(HEADER, names.join(","));
        let r = Row {
            t_s: 12.3,
            seq: 123,
            x: [1e-7, -2e-7, 0.7000012, 1.0 / 3.0 * 1e-6, 7.58e-4, -0.0],
            rho_sd_m: 3.1e-6,
            u1_sd_m_s: 2.2e-7,
            nis: Some(2.75),
            rejected: 4,
        };
        let mut buf = Vec::new();
        write_rows(&mut buf, &[r, Row { nis: None, ..r }]).unwrap();
        let text = String::from_utf8(buf).unwrap();
        let t = Table::parse_with(&text, &names).unwrap();
        assert_eq!(t.rows(), 2);
        assert_eq!(t.col("rho_est_m")[0].to_bits(), r.x[2].to_bits());
        assert_eq!(t.col("u1_est_m_s")[0].to_bits(), r.x[3].to_bits());
        assert_eq!(t.col("nis")[0], 2.75);
        assert!(t.col("nis")[1].is_nan());
        assert_eq!(t.col("rejected"), &[4.0, 4.0]);
    }
}
