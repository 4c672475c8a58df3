//! `telemetry.csv`: the plant process's reproducible record of a run.
//!
//! This module owns the file format: one header row ([`HEADER`]), no
//! comments, one row per control cycle, every number in Rust's `{}` form for
//! `f64`, which is the shortest text that parses back to the same bits (0.1
//! prints as `0.1`, never in exponent form, never with lost digits). No
//! wall-clock or instance-dependent field is written, so two lockstep runs of
//! one scenario give byte-identical files. Rows are formatted into one reused
//! `String` and go through a `BufWriter`: no allocation per row.
//!
//! ```
//! use plant_sim::telemetry::{Row, TelemetryWriter, HEADER};
//! let mut buf = Vec::new();
//! let mut w = TelemetryWriter::new(&mut buf)?;
//! w.write_row(&Row { t_s: 0.1, mu_cmd_am2: 0.2212, mode: "standby", ..Row::default() })?;
//! w.flush()?;
//! drop(w);
//! let text = String::from_utf8(buf).unwrap();
//! assert!(text.starts_with(HEADER));
//! assert!(text.ends_with("\n0.1,0,0,0,0,0,0,0.2212,0,standby,0,0,0,0\n"));
//! # Ok::<(), std::io::Error>(())
//! ```

use core::fmt::Write as _;
use std::io::{self, BufWriter, Write};

/// The header row (without its newline). The first ten columns are the
/// contract every telemetry reader relies on; the rest are plant extras.
pub const HEADER: &str = "t_s,theta1_rad,theta2_rad,rho_m,u1_m_s,u2_m_s,u3_m_s,mu_cmd_am2,mu_applied_am2,mode,seq,coil_current_a,watchdog_tripped,fsw_flags";

/// Number of columns in [`HEADER`].
pub const COLUMNS: usize = 14;

/// One telemetry row.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Row {
    /// Time of the state, in seconds.
    pub t_s: f64,
    /// The true state [theta1 rad, theta2 rad, rho m, u1 m/s, u2 m/s, u3 m/s] at `t_s`.
    pub x: [f64; 6],
    /// The dipole the FSW commanded, in A m^2 (NaN before the first command in real time).
    pub mu_cmd_am2: f64,
    /// The dipole the coil applies at `t_s` after taking the command, in A m^2.
    pub mu_applied_am2: f64,
    /// The FSW mode of the command (`standby`, `regulate`, `safehold`; `none`, `unknown`).
    pub mode: &'static str,
    /// The `seq` of the plant state whose true state this row holds.
    pub seq: u64,
    /// Coil current at `t_s`, in amperes.
    pub coil_current_a: f64,
    /// The coil watchdog had taken over at `t_s`.
    pub watchdog_tripped: bool,
    /// The command's flags (`DipoleCommand::flags`).
    pub fsw_flags: u32,
}

/// Writes [`HEADER`] and rows to any writer through a `BufWriter`.
#[derive(Debug)]
pub struct TelemetryWriter<W: Write> {
    out: BufWriter<W>,
    line: String,
    rows: u64,
}

impl<W: Write> TelemetryWriter<W> {
    /// Writes (and flushes) the header row to `out`.
    pub fn new(out: W) -> io::Result<Self> {
        let mut out = BufWriter::with_capacity(1 << 16, out);
        out.write_all(HEADER.as_bytes())?;
        out.write_all(b"\n")?;
        // The header reaches the file at once: a reader never sees an empty file.
        out.flush()?;
        Ok(Self {
            out,
            line: String::with_capacity(512),
            rows: 0,
        })
    }

    /// Appends one row (whole lines only reach the writer).
    pub fn write_row(&mut self, r: &Row) -> io::Result<()> {
        self.line.clear();
        // Writing into a String cannot fail.
        let _ = write!(self.line, "{}", r.t_s);
        for v in r.x {
            let _ = write!(self.line, ",{v}");
        }
        let _ = writeln!(
            self.line,
            ",{},{},{},{},{},{},{}",
            r.mu_cmd_am2,
            r.mu_applied_am2,
            r.mode,
            r.seq,
            r.coil_current_a,
            u8::from(r.watchdog_tripped),
            r.fsw_flags
        );
        self.out.write_all(self.line.as_bytes())?;
        self.rows += 1;
        Ok(())
    }

    /// Rows written so far.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Pushes everything buffered to the underlying writer.
    pub fn flush(&mut self) -> io::Result<()> {
        self.out.flush()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_round_trip_and_header_has_the_columns() {
        assert_eq!(HEADER.split(',').count(), COLUMNS);
        let vals = [0.1, 1.0 / 3.0, 6.7164e-4, 1e-300, -0.0, 0.62 + 0.005, 1e20];
        let mut buf = Vec::new();
        let mut w = TelemetryWriter::new(&mut buf).unwrap();
        for v in vals {
            w.write_row(&Row {
                t_s: v,
                x: [v; 6],
                mode: "regulate",
                ..Row::default()
            })
            .unwrap();
        }
        w.flush().unwrap();
        assert_eq!(w.rows(), vals.len() as u64);
        drop(w);
        let text = String::from_utf8(buf).unwrap();
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some(HEADER));
        for (line, v) in lines.zip(vals) {
            let cells: Vec<&str> = line.split(',').collect();
            assert_eq!(cells.len(), COLUMNS, "{line}");
            for c in &cells[..7] {
                assert_eq!(c.parse::<f64>().unwrap().to_bits(), v.to_bits(), "{c}");
            }
        }
        assert!(text.contains("\n0.1,0.1,"));
    }
}
