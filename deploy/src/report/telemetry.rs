//! `telemetry.csv` for `sil`: the file read by its contract's one reader
//! (`interfaces::files::telemetry::Table`), column units, the figures the summary needs,
//! and decimation for plotting.

use crate::launcher::error::{Error, FileOp, IoContext, Result};
use interfaces::files::telemetry::Table;
use std::collections::BTreeMap;
use std::path::Path;

/// The unit of a telemetry column, from its name.
///
/// The columns of `interfaces::files::telemetry` first (the file's contract), then other
/// known names, then the unit suffix of STYLE.md (`_s`, `_rad`, `_m`,
/// `_m_s`, `_am2`, `_a`, ...). `"1"` is a dimensionless number or count,
/// `"text"` a string column, `"unknown"` a name without a unit suffix.
pub fn unit_of(column: &str) -> &'static str {
    // A telemetry column: the unit its contract names.
    if let Some(u) = interfaces::files::telemetry::unit_of(column) {
        return u;
    }
    match column {
        "mode" | "final_mode" => return "text",
        "seq" | "cycle" | "k" | "watchdog" | "watchdog_tripped" | "rejects" | "overruns" => {
            return "1"
        }
        "fsw_flags" | "flags" => return "bit field",
        _ => {}
    }
    const SUFFIXES: [(&str, &str); 17] = [
        ("_rad_s2", "rad/s^2"),
        ("_rad_s", "rad/s"),
        ("_m_s2", "m/s^2"),
        ("_m_s", "m/s"),
        ("_am2", "A m^2"),
        ("_rad", "rad"),
        ("_ns", "ns"),
        ("_us", "us"),
        ("_ms", "ms"),
        ("_hz", "Hz"),
        ("_ohm", "ohm"),
        ("_kg", "kg"),
        ("_m", "m"),
        ("_s", "s"),
        ("_a", "A"),
        ("_v", "V"),
        ("_n", "N"),
    ];
    SUFFIXES
        .iter()
        .find(|(suf, _)| column.ends_with(suf))
        .map_or("unknown", |(_, u)| u)
}

/// A telemetry file in memory.
#[derive(Debug, Clone, Default)]
pub struct Telemetry {
    /// Column names in file order.
    pub header: Vec<String>,
    /// Every column parsed as a number (NaN where a cell is not a number).
    pub numeric: BTreeMap<String, Vec<f64>>,
    /// The `mode` column as text.
    pub mode: Vec<String>,
}

/// The numeric columns a run's summary and plots read ([`Telemetry::stats`],
/// `plots::RunCurves`): what `sil run` parses for a run without a navigation filter.
pub const SUMMARY_COLUMNS: [&str; 4] = ["t_s", "rho_m", "mu_cmd_am2", "mu_applied_am2"];

/// [`SUMMARY_COLUMNS`] and what the navigation figures join on (`nav::read`): what
/// `sil run` parses for a run with `[nav] filter = "kalman"`.
pub const NAV_COLUMNS: [&str; 6] = [
    "t_s",
    "rho_m",
    "mu_cmd_am2",
    "mu_applied_am2",
    "u1_m_s",
    "seq",
];

/// A frozen-image run's attitude columns: craft 1's rotation vector from the b frame,
/// then craft 2's.
pub const ATTITUDE_COLUMNS: [&str; 6] = [
    "att1_x_rad",
    "att1_y_rad",
    "att1_z_rad",
    "att2_x_rad",
    "att2_y_rad",
    "att2_z_rad",
];

impl Telemetry {
    /// Reads `path`; the error names the file and what was wrong.
    pub fn read(path: &Path) -> Result<Self> {
        Self::read_columns(path, None)
    }

    /// [`Telemetry::read`] with only [`SUMMARY_COLUMNS`] as numbers, or
    /// [`NAV_COLUMNS`] when `nav` (the rest of the header is kept, its numbers not):
    /// the numbers are most of a read's time, and a summary needs four of fourteen.
    pub fn read_for_summary(path: &Path, nav: bool) -> Result<Self> {
        Self::read_for_summary_of(path, nav, false)
    }

    /// [`Telemetry::read_for_summary`], with the attitude columns
    /// ([`ATTITUDE_COLUMNS`]) as numbers too when `frozen_image` (its summary's attitude
    /// excursion and its attitude plot read them).
    pub fn read_for_summary_of(path: &Path, nav: bool, frozen_image: bool) -> Result<Self> {
        let mut columns: Vec<&str> = if nav {
            NAV_COLUMNS.to_vec()
        } else {
            SUMMARY_COLUMNS.to_vec()
        };
        if frozen_image {
            columns.extend(ATTITUDE_COLUMNS);
        }
        Self::read_columns(path, Some(&columns))
    }

    /// The largest rotation-vector angle of craft 1 and of craft 2 from the b frame over
    /// the run, in rad (NaN without the frozen-image columns).
    pub fn max_attitude_excursion_rad(&self) -> [f64; 2] {
        core::array::from_fn(|k| {
            let c = |i: usize| self.numeric.get(ATTITUDE_COLUMNS[3 * k + i]);
            let (Some(x), Some(y), Some(z)) = (c(0), c(1), c(2)) else {
                return f64::NAN;
            };
            x.iter()
                .zip(y)
                .zip(z)
                .map(|((a, b), c)| (a * a + b * b + c * c).sqrt())
                .fold(f64::NAN, f64::max)
        })
    }

    /// |att1|(t) and |att2|(t), the rotation angle of each craft from the b frame, in
    /// rad (empty without the frozen-image columns).
    pub fn attitude_angles(&self) -> [Vec<(f64, f64)>; 2] {
        core::array::from_fn(|k| {
            let c = |i: usize| self.numeric.get(ATTITUDE_COLUMNS[3 * k + i]);
            let (Some(x), Some(y), Some(z)) = (c(0), c(1), c(2)) else {
                return Vec::new();
            };
            self.col("t_s")
                .iter()
                .zip(x.iter().zip(y).zip(z))
                .map(|(t, ((a, b), c))| (*t, (a * a + b * b + c * c).sqrt()))
                .collect()
        })
    }

    fn read_columns(path: &Path, numbers: Option<&[&str]>) -> Result<Self> {
        let text = std::fs::read_to_string(path).at(path, FileOp::Read)?;
        Self::parse_columns(&text, numbers).map_err(|e| match e {
            Error::Content { at, what, .. } => Error::Content {
                path: path.to_path_buf(),
                at,
                what,
            },
            e => e,
        })
    }

    /// Parses CSV text by the file's own reader (`interfaces::files::telemetry::Table`:
    /// the required columns by name, a cut last row dropped). The error is an
    /// [`Error::Content`] with an empty path, which [`Telemetry::read`] fills.
    pub fn parse(text: &str) -> Result<Self> {
        Self::parse_columns(text, None)
    }

    /// [`Telemetry::parse`] with only the columns named in `numbers` (`None`: all) as numbers.
    pub(crate) fn parse_columns(text: &str, numbers: Option<&[&str]>) -> Result<Self> {
        let t = Table::parse_numbers(text, numbers)
            .map_err(|e| Error::content(Path::new(""), e.at(), e.what()))?;
        Ok(Self {
            header: t.header,
            numeric: t.numeric,
            mode: t.mode,
        })
    }

    /// The telemetry of rows held in memory, as [`Telemetry::parse`] would read
    /// their file ([`Table::from_rows`]).
    pub fn from_rows(rows: &[interfaces::files::telemetry::Row]) -> Self {
        let t = Table::from_rows(rows);
        Self {
            header: t.header,
            numeric: t.numeric,
            mode: t.mode,
        }
    }

    /// Number of data rows.
    pub fn rows(&self) -> usize {
        self.mode.len()
    }

    /// A numeric column (empty if absent).
    pub fn col(&self, name: &str) -> &[f64] {
        self.numeric.get(name).map_or(&[], Vec::as_slice)
    }

    /// (t_s, column) pairs for plotting.
    pub fn series(&self, name: &str) -> Vec<(f64, f64)> {
        self.col("t_s")
            .iter()
            .copied()
            .zip(self.col(name).iter().copied())
            .collect()
    }

    /// The figures of the summary, against the nominal dipole `mu_bar_am2`.
    pub fn stats(&self, mu_bar_am2: f64) -> Stats {
        let t = self.col("t_s");
        let rho = self.col("rho_m");
        let dev = |name: &str| max_finite(self.col(name).iter().map(|m| (m - mu_bar_am2).abs()));
        Stats {
            rows: self.rows(),
            t_first_s: t.first().copied().unwrap_or(f64::NAN),
            t_last_s: t.last().copied().unwrap_or(f64::NAN),
            final_rho_m: rho.last().copied().unwrap_or(f64::NAN),
            min_rho_m: -max_finite(rho.iter().map(|r| -r)),
            max_abs_mu_applied_dev_am2: dev("mu_applied_am2"),
            max_abs_mu_cmd_dev_am2: dev("mu_cmd_am2"),
            mode_changes: self.mode.windows(2).filter(|w| w[0] != w[1]).count() as u64,
        }
    }
}

/// Largest finite value; NaN when there is none.
fn max_finite(values: impl Iterator<Item = f64>) -> f64 {
    values.filter(|v| v.is_finite()).fold(f64::NAN, f64::max)
}

/// Figures of one telemetry file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stats {
    /// Data rows (control cycles logged).
    pub rows: usize,
    /// First t_s, in seconds.
    pub t_first_s: f64,
    /// Last t_s, in seconds.
    pub t_last_s: f64,
    /// rho_m of the last row, in metres.
    pub final_rho_m: f64,
    /// Smallest finite rho_m, in metres.
    pub min_rho_m: f64,
    /// max |mu_applied - mu_bar|, in A m^2.
    pub max_abs_mu_applied_dev_am2: f64,
    /// max |mu_cmd - mu_bar|, in A m^2.
    pub max_abs_mu_cmd_dev_am2: f64,
    /// Changes of the `mode` column from one row to the next.
    pub mode_changes: u64,
}

/// Thins `points` to at most about `max_points`, keeping the minimum and the
/// maximum (in y) of every bucket, in time order, so spikes survive; the
/// first and last points are always kept.
pub fn decimate(points: &[(f64, f64)], max_points: usize) -> Vec<(f64, f64)> {
    let max_points = max_points.max(4);
    if points.len() <= max_points {
        return points.to_vec();
    }
    let buckets = (max_points - 2) / 2;
    let n = points.len();
    let mut out = Vec::with_capacity(max_points);
    out.push(points[0]);
    for b in 0..buckets {
        let lo = 1 + b * (n - 2) / buckets;
        let hi = 1 + (b + 1) * (n - 2) / buckets;
        if lo >= hi {
            continue;
        }
        let slice = &points[lo..hi];
        let key = |p: &(f64, f64)| if p.1.is_finite() { p.1 } else { f64::NAN };
        let (mut imin, mut imax) = (0, 0);
        for (i, p) in slice.iter().enumerate() {
            let y = key(p);
            if y < key(&slice[imin]) || key(&slice[imin]).is_nan() {
                imin = i;
            }
            if y > key(&slice[imax]) || key(&slice[imax]).is_nan() {
                imax = i;
            }
        }
        let (a, b2) = (imin.min(imax), imin.max(imax));
        out.push(slice[a]);
        if b2 != a {
            out.push(slice[b2]);
        }
    }
    out.push(points[n - 1]);
    out
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    const CSV: &str = "\
seq,t_s,theta1_rad,theta2_rad,rho_m,u1_m_s,u2_m_s,u3_m_s,mu_cmd_am2,mu_applied_am2,mode,coil_current_a
0,0.0,0,0,0.650,0,0,0,0.20,0.21,standby,1
1,0.1,0,0,0.640,0,0,0,0.30,0.25,regulate,1
2,0.2,0,0,0.630,0,0,0,0.10,0.12,regulate,1
3,0.3,0,0,0.631,0,0,0,0.22,0.22,safehold,1
";

    #[test]
    fn parses_by_name_and_computes_stats() {
        let t = Telemetry::parse(CSV).unwrap();
        assert_eq!(t.rows(), 4);
        assert_eq!(t.col("rho_m"), &[0.65, 0.64, 0.63, 0.631]);
        let s = t.stats(0.2);
        assert_eq!(s.final_rho_m, 0.631);
        assert_eq!(s.min_rho_m, 0.63);
        assert!((s.max_abs_mu_applied_dev_am2 - 0.08).abs() < 1e-12);
        assert!((s.max_abs_mu_cmd_dev_am2 - 0.1).abs() < 1e-12);
        assert_eq!(s.mode_changes, 2);
        assert_eq!(s.t_last_s, 0.3);
    }

    /// A file of every column with values in each, as the plant writes it.
    pub(crate) fn full_file(rows: u64) -> String {
        use interfaces::files::telemetry::{Row, TelemetryWriter};
        let mut buf = Vec::new();
        let mut w = TelemetryWriter::new(&mut buf).unwrap();
        for k in 0..rows {
            let v = |i: u64| ((k * 7 + i * 13) % 101) as f64 * 1e-3 + i as f64;
            w.write_row(&Row {
                t_s: k as f64 * 0.1,
                x: [v(1), v(2), 0.7 + v(3) * 1e-3, v(4), v(5), v(6)],
                mu_cmd_am2: 0.2 + v(7) * 1e-2,
                mu_applied_am2: 0.2 - v(8) * 1e-2,
                mode: ["standby", "regulate", "safehold"][(k / 50 % 3) as usize],
                seq: k,
                coil_current_a: v(9),
                watchdog_tripped: k % 5 == 0,
                fsw_flags: k as u32,
                frozen_image: None,
            })
            .unwrap();
        }
        w.flush().unwrap();
        drop(w);
        String::from_utf8(buf).unwrap()
    }

    /// What a run's finish reads from the summary's partial parse is what it reads
    /// from the whole one: the figures, the plotted curves, the header and the modes
    /// (the navigation join is held to it in `nav`).
    #[test]
    fn the_summary_columns_are_all_the_summary_reads() {
        let text = full_file(400);
        let (all, part) = (
            Telemetry::parse(&text).unwrap(),
            Telemetry::parse_columns(&text, Some(&SUMMARY_COLUMNS)).unwrap(),
        );
        assert_eq!(part.numeric.len(), SUMMARY_COLUMNS.len());
        assert!(all.numeric.len() > part.numeric.len());
        assert_eq!((&all.header, &all.mode), (&part.header, &part.mode));
        assert_eq!(all.stats(0.2), part.stats(0.2));
        let (a, b) = (
            crate::report::plots::RunCurves::new("x", &all, 0.7, 0.2),
            crate::report::plots::RunCurves::new("x", &part, 0.7, 0.2),
        );
        assert_eq!(
            (a.rho, a.mu_cmd, a.mu_applied),
            (b.rho, b.mu_cmd, b.mu_applied)
        );
        // And a column the summary does not read is not there.
        assert!(part.col("coil_current_a").is_empty() && !all.col("coil_current_a").is_empty());
    }

    #[test]
    fn missing_column_is_named() {
        let e = Telemetry::parse("t_s,rho_m\n0,1\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("theta1_rad"), "{e}");
    }

    #[test]
    fn truncated_last_row_is_dropped() {
        let text = format!("{CSV}4,0.4,0,0");
        assert_eq!(Telemetry::parse(&text).unwrap().rows(), 4);
    }

    #[test]
    fn units() {
        assert_eq!(unit_of("t_s"), "s");
        assert_eq!(unit_of("u1_m_s"), "m/s");
        assert_eq!(unit_of("mu_cmd_am2"), "A m^2");
        assert_eq!(unit_of("rho_m"), "m");
        assert_eq!(unit_of("theta2_rad"), "rad");
        assert_eq!(unit_of("coil_current_a"), "A");
        assert_eq!(unit_of("mode"), "text");
        assert_eq!(unit_of("seq"), "1");
    }

    #[test]
    fn decimation_keeps_spikes_and_ends() {
        let mut pts: Vec<(f64, f64)> = (0..100_000).map(|i| (i as f64, 0.0)).collect();
        pts[54_321].1 = 9.0;
        pts[77_777].1 = -3.0;
        let d = decimate(&pts, 2000);
        assert!(d.len() <= 2000, "{}", d.len());
        assert_eq!(d.first(), pts.first());
        assert_eq!(d.last(), pts.last());
        assert!(d.contains(&(54_321.0, 9.0)));
        assert!(d.contains(&(77_777.0, -3.0)));
        assert!(d.windows(2).all(|w| w[0].0 < w[1].0));
    }
}
