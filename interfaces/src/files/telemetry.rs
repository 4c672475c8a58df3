//! `telemetry.csv`: the plant process's reproducible record of a run.
//!
//! This module owns the file format, for the writer (plant-sim) and every
//! reader (`sil`, the campaign, the tests): one header row ([`HEADER`], the
//! names of [`COLUMNS`]), no comments, one row per control cycle, every number in
//! Rust's `{}` form for `f64`, which is the shortest text that parses back to
//! the same bits (0.1 prints as `0.1`, never in exponent form, never with lost
//! digits). No wall-clock or instance-dependent field is written, so two
//! lockstep runs of one scenario give byte-identical files. Rows are formatted
//! into one reused `String` and go through a `BufWriter`: no allocation per row.
//! Readers find columns by name ([`Table::parse`]), never by position.
//!
//! ```
//! use interfaces::files::telemetry::{Row, Table, TelemetryWriter, HEADER};
//! let mut buf = Vec::new();
//! let mut w = TelemetryWriter::new(&mut buf)?;
//! w.write_row(&Row { t_s: 0.1, mu_cmd_am2: 0.2212, mode: "standby", ..Row::default() })?;
//! w.flush()?;
//! drop(w);
//! let text = String::from_utf8(buf).unwrap();
//! assert!(text.starts_with(HEADER));
//! assert!(text.ends_with("\n0.1,0,0,0,0,0,0,0.2212,0,standby,0,0,0,0\n"));
//! let t = Table::parse(&text).unwrap();
//! assert_eq!(t.col("mu_cmd_am2"), &[0.2212]);
//! # Ok::<(), std::io::Error>(())
//! ```

use super::text::{push_f64, push_f64_cells, push_int};
use std::collections::BTreeMap;
use std::io::{self, BufWriter, Write};
use std::string::String;
use std::vec::Vec;

/// One column of the file: its name (the contract) and its unit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Column {
    /// The header name.
    pub name: &'static str,
    /// The unit (`"1"` a count, `"text"` a string, `"bit field"` flags).
    pub unit: &'static str,
}

const fn col(name: &'static str, unit: &'static str) -> Column {
    Column { name, unit }
}

/// Every column, in file order. The first [`REQUIRED`] are the contract every
/// reader relies on; the rest are plant extras (more may be added at the end).
pub const COLUMNS: [Column; 14] = [
    col("t_s", "s"),
    col("theta1_rad", "rad"),
    col("theta2_rad", "rad"),
    col("rho_m", "m"),
    col("u1_m_s", "m/s"),
    col("u2_m_s", "m/s"),
    col("u3_m_s", "m/s"),
    col("mu_cmd_am2", "A m^2"),
    col("mu_applied_am2", "A m^2"),
    col("mode", "text"),
    col("seq", "1"),
    col("coil_current_a", "A"),
    col("watchdog_tripped", "1"),
    col("fsw_flags", "bit field"),
];

/// The columns a frozen-image run adds after [`COLUMNS`], in file order: each craft's
/// attitude relative to the b frame (a rotation vector on the b axes), the magnet's gap
/// to the plane along its normal and its offset along the plane, and the inertial centre
/// of mass and relative position rho = P2 - P1 (axes: z the Earth's spin axis, x the
/// ascending node).
pub const FROZEN_IMAGE_COLUMNS: [Column; FROZEN_IMAGE_CELLS] = [
    col("att1_x_rad", "rad"),
    col("att1_y_rad", "rad"),
    col("att1_z_rad", "rad"),
    col("att2_x_rad", "rad"),
    col("att2_y_rad", "rad"),
    col("att2_z_rad", "rad"),
    col("gap_m", "m"),
    col("lateral_m", "m"),
    col("com_x_m", "m"),
    col("com_y_m", "m"),
    col("com_z_m", "m"),
    col("rel_x_m", "m"),
    col("rel_y_m", "m"),
    col("rel_z_m", "m"),
];

/// Cells a frozen-image row adds ([`FROZEN_IMAGE_COLUMNS`]).
pub const FROZEN_IMAGE_CELLS: usize = 14;

/// How many leading [`COLUMNS`] a telemetry file must have for a reader to use it.
pub const REQUIRED: usize = 10;

/// The header row (without its newline): the names of [`COLUMNS`], comma-separated.
pub const HEADER: &str = "t_s,theta1_rad,theta2_rad,rho_m,u1_m_s,u2_m_s,u3_m_s,mu_cmd_am2,mu_applied_am2,mode,seq,coil_current_a,watchdog_tripped,fsw_flags";

/// The unit of a column of [`COLUMNS`], or `None` for a name that is not one.
pub fn unit_of(name: &str) -> Option<&'static str> {
    COLUMNS
        .iter()
        .chain(&FROZEN_IMAGE_COLUMNS)
        .find(|c| c.name == name)
        .map(|c| c.unit)
}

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
    /// A frozen-image run's extra cells, in the order of [`FROZEN_IMAGE_COLUMNS`]
    /// (`None` in a paper run; a writer of the frozen-image columns writes NaN then).
    pub frozen_image: Option<[f64; FROZEN_IMAGE_CELLS]>,
}

/// Writes [`HEADER`] and rows to any writer through a `BufWriter`.
#[derive(Debug)]
pub struct TelemetryWriter<W: Write> {
    out: BufWriter<W>,
    line: String,
    rows: u64,
    frozen_image: bool,
}

impl<W: Write> TelemetryWriter<W> {
    /// Writes (and flushes) the header row to `out`.
    pub fn new(out: W) -> io::Result<Self> {
        Self::with_columns(out, false)
    }

    /// Writes (and flushes) the header row to `out`: [`HEADER`], and with
    /// `frozen_image` the [`FROZEN_IMAGE_COLUMNS`] after it.
    pub fn with_columns(out: W, frozen_image: bool) -> io::Result<Self> {
        let mut out = BufWriter::with_capacity(1 << 16, out);
        out.write_all(HEADER.as_bytes())?;
        if frozen_image {
            for c in &FROZEN_IMAGE_COLUMNS {
                out.write_all(b",")?;
                out.write_all(c.name.as_bytes())?;
            }
        }
        out.write_all(b"\n")?;
        // The header reaches the file at once: a reader never sees an empty file.
        out.flush()?;
        Ok(Self {
            out,
            line: String::with_capacity(768),
            rows: 0,
            frozen_image,
        })
    }

    /// Appends one row (whole lines only reach the writer).
    pub fn write_row(&mut self, r: &Row) -> io::Result<()> {
        // `{}`'s text of every value, made by files::text (a sixth of write!'s time:
        // this runs inside the plant's lockstep cycle).
        let l = &mut self.line;
        l.clear();
        push_f64(l, r.t_s);
        push_f64_cells(l, r.x);
        push_f64_cells(l, [r.mu_cmd_am2, r.mu_applied_am2]);
        l.push(',');
        l.push_str(r.mode);
        l.push(',');
        push_int(l, r.seq);
        l.push(',');
        push_f64(l, r.coil_current_a);
        l.push(',');
        push_int(l, u8::from(r.watchdog_tripped));
        l.push(',');
        push_int(l, r.fsw_flags);
        if self.frozen_image {
            push_f64_cells(l, r.frozen_image.unwrap_or([f64::NAN; FROZEN_IMAGE_CELLS]));
        }
        l.push('\n');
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

/// The shape every data row of a table must have.
#[derive(Debug, Clone, Copy)]
struct Shape {
    /// Cells per row (the header's).
    cells: usize,
    /// The text column kept as text.
    mode_idx: usize,
    /// Bit k set: column k is parsed as numbers (columns from 64 on always are).
    keep: u64,
}

/// Columns and the text column of some rows.
type Rows = (Vec<Vec<f64>>, Vec<String>);

impl Shape {
    /// The rows of `text`, whose first line is line `first_line` (from 0) of the file:
    /// blank lines skipped, a last line of the wrong shape dropped (the bool says it
    /// was), any other one an error naming its line.
    ///
    /// One SIMD pass finds every comma and line end (memchr); each line's cells are
    /// bounds into the text, and a cell is trimmed only when an end byte is not
    /// printable ASCII (the rule is `str::trim`'s). A test holds this reader to the
    /// `lines`/`split`/`trim` reading of the same texts; the `str` iterators cost more
    /// than the numbers' own parsing on a 30 000-row file.
    fn rows(self, text: &str, first_line: usize) -> Result<(Rows, bool), TableError> {
        // Sized once (a newline count is one fast pass): no column grows by copying.
        let n = memchr::memchr_iter(b'\n', text.as_bytes()).count() + 1;
        let mut numeric: Vec<Vec<f64>> = (0..self.cells)
            .map(|k| Vec::with_capacity(if self.keeps(k) { n } else { 0 }))
            .collect();
        let mut mode = Vec::with_capacity(n);
        // The line being read starts at `start` (line `i` of `text`); its cell k is
        // text[bounds[k]..bounds[k + 1] - 1] (a comma or its line end follows each cell).
        let mut bounds: Vec<usize> = Vec::with_capacity(self.cells + 2);
        bounds.push(0);
        let mut i = 0;
        // A line of the wrong shape waits here: only a later row makes it an error.
        let mut wrong: Option<(usize, usize)> = None;
        let ends = memchr::memchr2_iter(b',', b'\n', text.as_bytes()).chain([text.len()]);
        for at in ends {
            if at < text.len() && text.as_bytes()[at] == b',' {
                bounds.push(at + 1);
                continue;
            }
            let start = bounds[0];
            let line = &text[start..at];
            let line = line.strip_suffix('\r').unwrap_or(line);
            bounds.push(start + line.len() + 1);
            let cells = bounds.len() - 1;
            if cells > 1 || !line.trim().is_empty() {
                if let Some((line, cells)) = wrong {
                    return Err(TableError::Cells {
                        line: first_line + line + 1,
                        cells,
                        header: self.cells,
                    });
                }
                if cells == self.cells {
                    let cell = |k: usize| trim(&text[bounds[k]..bounds[k + 1] - 1]);
                    for (k, col) in numeric.iter_mut().enumerate() {
                        if self.keeps(k) {
                            col.push(cell(k).parse::<f64>().unwrap_or(f64::NAN));
                        }
                    }
                    mode.push(cell(self.mode_idx).to_string());
                } else {
                    wrong = Some((i, cells));
                }
            }
            i += 1;
            bounds.clear();
            bounds.push(at + 1);
        }
        Ok(((numeric, mode), wrong.is_some()))
    }

    /// Column `k` is parsed as numbers.
    fn keeps(self, k: usize) -> bool {
        k >= 64 || self.keep >> k & 1 == 1
    }
}

/// `str::trim`, without its character decoding for a cell that starts and ends in
/// printable ASCII (every cell the plant writes).
fn trim(cell: &str) -> &str {
    match (cell.as_bytes().first(), cell.as_bytes().last()) {
        (Some(a), Some(b)) if a.is_ascii_graphic() && b.is_ascii_graphic() => cell,
        _ => cell.trim(),
    }
}

/// Files above this size are parsed in parts on parallel threads.
const PARALLEL_BYTES: usize = 1 << 20;

/// The rows of a large `body` parsed in parts, one thread per core (at most 4), cut
/// at line ends and joined in order; `None` (parse it whole instead) when it is
/// small, or when a part ends in a line of the wrong shape that only the file's
/// whole-text rule can judge (dropped if it is the last row, an error otherwise).
fn parse_in_parts(body: &str, shape: Shape) -> Option<Rows> {
    let parts = std::thread::available_parallelism().map_or(1, |n| n.get().min(4));
    if parts < 2 || body.len() < PARALLEL_BYTES {
        return None;
    }
    // Cut points just after a newline near each 1/parts of the text.
    let mut cuts = vec![0];
    for k in 1..parts {
        let at = body.len() * k / parts;
        let next = body[at..].find('\n').map(|i| at + i + 1)?;
        if next > *cuts.last()? && next < body.len() {
            cuts.push(next);
        }
    }
    cuts.push(body.len());
    let last = cuts.len() - 2;
    let parsed: Vec<Option<Rows>> = std::thread::scope(|s| {
        let handles: Vec<_> = cuts
            .windows(2)
            .map(|w| &body[w[0]..w[1]])
            .enumerate()
            .map(|(k, text)| {
                // Line numbers only name a bad row, and any bad row sends the
                // file to the whole-text parse, which numbers it: none is counted here.
                s.spawn(move || match shape.rows(text, 0) {
                    Ok((rows, dropped)) if !dropped || k == last => Some(rows),
                    _ => None,
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().ok().flatten())
            .collect()
    });
    let mut parts = parsed.into_iter();
    let (mut numeric, mut mode) = parts.next()??;
    for p in parts {
        let (n, m) = p?;
        for (col, more) in numeric.iter_mut().zip(n) {
            col.extend(more);
        }
        mode.extend(m);
    }
    Some((numeric, mode))
}

/// A CSV file of a run that breaks the rules of [`Table::parse`].
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum TableError {
    /// No header row.
    Empty,
    /// A required column is not in the header.
    MissingColumn {
        /// The column.
        column: String,
        /// The header row as found.
        header: String,
    },
    /// A row other than the last has another number of cells than the header.
    Cells {
        /// The line, from 1 (the header is line 1).
        line: usize,
        /// Cells in that line.
        cells: usize,
        /// Cells in the header.
        header: usize,
    },
}

impl TableError {
    /// Where in the file: `"header"`, `"line N"`, or `""` for an empty file.
    pub fn at(&self) -> String {
        match self {
            TableError::Empty => String::new(),
            TableError::MissingColumn { .. } => "header".into(),
            TableError::Cells { line, .. } => format!("line {line}"),
        }
    }

    /// What was wrong there.
    pub fn what(&self) -> String {
        match self {
            TableError::Empty => "empty file (no header row)".into(),
            TableError::MissingColumn { column, header } => {
                format!("missing column `{column}` (header: {header})")
            }
            TableError::Cells { cells, header, .. } => {
                format!("{cells} cells, header has {header}")
            }
        }
    }
}

impl core::fmt::Display for TableError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            TableError::Cells { .. } => write!(f, "{}: {}", self.at(), self.what()),
            _ => write!(f, "{}", self.what()),
        }
    }
}

impl std::error::Error for TableError {}

/// A telemetry file in memory, by column name.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Table {
    /// Column names in file order.
    pub header: Vec<String>,
    /// Every column parsed as a number (NaN where a cell is not a number).
    pub numeric: BTreeMap<String, Vec<f64>>,
    /// The `mode` column as text.
    pub mode: Vec<String>,
}

impl Table {
    /// Parses CSV text: one header row holding at least the [`REQUIRED`] columns
    /// (in any order), one row per control cycle.
    ///
    /// A last row with the wrong number of cells (a writer stopped mid-line)
    /// is dropped; anywhere else it is an error naming the line.
    pub fn parse(text: &str) -> Result<Self, TableError> {
        Self::parse_numbers(text, None)
    }

    /// [`parse`](Self::parse) with only the columns named in `numbers` (`None`: all)
    /// parsed as numbers ([`parse_columns`](Self::parse_columns)).
    pub fn parse_numbers(text: &str, numbers: Option<&[&str]>) -> Result<Self, TableError> {
        let required: Vec<&str> = COLUMNS[..REQUIRED].iter().map(|c| c.name).collect();
        Self::parse_columns(text, &required, numbers)
    }

    /// [`parse`](Self::parse) for another CSV file of a run with the same rules
    /// (`estimate.csv`): `required` names the columns it must have. A file without a
    /// `mode` column keeps its first column's text in `mode`.
    pub fn parse_with(text: &str, required: &[&str]) -> Result<Self, TableError> {
        Self::parse_columns(text, required, None)
    }

    /// [`parse_with`](Self::parse_with), with only the columns named in `numbers`
    /// (`None`: all) parsed as numbers: the others stay out of [`Table::numeric`]
    /// (their header names and the row rules are the same). The numbers are most of a
    /// parse's cost, and a reader such as `sil`'s summary uses a third of the columns.
    pub fn parse_columns(
        text: &str,
        required: &[&str],
        numbers: Option<&[&str]>,
    ) -> Result<Self, TableError> {
        // The header: the first line that is not blank.
        let mut body_at = 0;
        let mut head_line = 0;
        let head = loop {
            let Some(line) = text[body_at..].split_inclusive('\n').next() else {
                return Err(TableError::Empty);
            };
            body_at += line.len();
            if !line.trim().is_empty() {
                break line.trim_end_matches(['\n', '\r']);
            }
            head_line += 1;
        };
        let header: Vec<String> = head.split(',').map(|s| s.trim().to_string()).collect();
        for c in required {
            if !header.iter().any(|h| h == c) {
                return Err(TableError::MissingColumn {
                    column: (*c).to_string(),
                    header: head.to_string(),
                });
            }
        }
        let keep = header.iter().enumerate().fold(0u64, |bits, (k, h)| {
            let wanted = numbers.is_none_or(|names| names.contains(&h.as_str()));
            if wanted && k < 64 {
                bits | 1 << k
            } else {
                bits
            }
        });
        let shape = Shape {
            cells: header.len(),
            mode_idx: header.iter().position(|h| h == "mode").unwrap_or(0),
            keep,
        };
        let body = &text[body_at..];
        let (numeric, mode) = match parse_in_parts(body, shape) {
            Some(rows) => rows,
            None => shape.rows(body, head_line + 1)?.0,
        };
        Ok(Self {
            numeric: header
                .iter()
                .cloned()
                .zip(numeric)
                .enumerate()
                .filter(|(k, _)| shape.keeps(*k))
                .map(|(_, c)| c)
                .collect(),
            header,
            mode,
        })
    }

    /// The table [`Table::parse`] reads back from `rows` as [`TelemetryWriter`] writes
    /// them, without the text: every number is written in its shortest round-trip
    /// form, so parsing it gives the same value (a test holds the two to the bit).
    /// A reader that has the rows in memory (a campaign's in-process run) is spared
    /// the formatting and the parsing.
    pub fn from_rows(rows: &[Row]) -> Self {
        // One accessor per column of COLUMNS, in order; `mode` is text (NaN as a number).
        let value: [fn(&Row) -> f64; 14] = [
            |r| r.t_s,
            |r| r.x[0],
            |r| r.x[1],
            |r| r.x[2],
            |r| r.x[3],
            |r| r.x[4],
            |r| r.x[5],
            |r| r.mu_cmd_am2,
            |r| r.mu_applied_am2,
            |_| f64::NAN,
            |r| r.seq as f64,
            |r| r.coil_current_a,
            |r| f64::from(u8::from(r.watchdog_tripped)),
            |r| f64::from(r.fsw_flags),
        ];
        let mut t = Self {
            header: COLUMNS.iter().map(|c| c.name.to_string()).collect(),
            numeric: COLUMNS
                .iter()
                .zip(value)
                .map(|(c, f)| (c.name.to_string(), rows.iter().map(f).collect()))
                .collect(),
            mode: rows.iter().map(|r| r.mode.to_string()).collect(),
        };
        // The frozen-image columns when the rows carry them, as their file would have.
        if rows.first().is_some_and(|r| r.frozen_image.is_some()) {
            for (k, c) in FROZEN_IMAGE_COLUMNS.iter().enumerate() {
                t.header.push(c.name.to_string());
                let v = rows
                    .iter()
                    .map(|r| r.frozen_image.map_or(f64::NAN, |e| e[k]))
                    .collect();
                t.numeric.insert(c.name.to_string(), v);
            }
        }
        t
    }

    /// Reads and parses `path`; the error names the file.
    pub fn read(path: &std::path::Path) -> Result<Self, super::FileError> {
        let text = std::fs::read_to_string(path).map_err(|error| super::FileError::Io {
            path: path.to_path_buf(),
            error,
        })?;
        Self::parse(&text).map_err(|e| super::FileError::Format {
            path: path.to_path_buf(),
            message: e.to_string(),
        })
    }

    /// Number of data rows.
    pub fn rows(&self) -> usize {
        self.mode.len()
    }

    /// A numeric column (empty if absent).
    pub fn col(&self, name: &str) -> &[f64] {
        self.numeric.get(name).map_or(&[], Vec::as_slice)
    }
}

#[cfg(test)]
mod tests {

    /// A file large enough to be parsed in parts reads as the whole-text rule reads
    /// it: the same columns, a cut last row dropped, a bad row in the middle named
    /// by its line in the file (the parts' line counts add up).
    #[test]
    fn a_large_file_parsed_in_parts_reads_as_one() {
        let mut buf = Vec::new();
        let mut w = TelemetryWriter::new(&mut buf).unwrap();
        for k in 0..12_000u64 {
            let v = (k as f64).sqrt() * 1e-3 + 0.1;
            w.write_row(&Row {
                t_s: k as f64 * 0.1,
                x: [v; 6],
                mu_cmd_am2: v,
                mode: if k < 99 { "standby" } else { "regulate" },
                seq: k,
                ..Row::default()
            })
            .unwrap();
        }
        w.flush().unwrap();
        drop(w);
        let text = String::from_utf8(buf).unwrap();
        assert!(text.len() > PARALLEL_BYTES);
        let whole = |t: &str| {
            let shape = Shape {
                cells: COLUMNS.len(),
                mode_idx: 9,
                keep: u64::MAX,
            };
            let body = &t[t.find('\n').unwrap() + 1..];
            shape.rows(body, 1).map(|(rows, _)| rows)
        };
        let t = Table::parse(&text).unwrap();
        let (n, m) = whole(&text).unwrap();
        assert_eq!(t.mode, m);
        for (k, c) in COLUMNS.iter().enumerate() {
            let (a, b) = (&t.numeric[c.name], &n[k]);
            assert_eq!(a.len(), 12_000);
            assert!(
                a.iter()
                    .zip(b)
                    .all(|(x, y)| x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan())),
                "{}",
                c.name
            );
        }
        // A cut last row is dropped.
        let cut = &text[..text.len() - 10];
        assert_eq!(Table::parse(cut).unwrap().mode.len(), 11_999);
        // A bad row in the middle: its line in the file (header = line 1).
        let lines: Vec<&str> = text.lines().collect();
        let mut bad = lines.clone();
        bad[7_001] = "1,2,3";
        let bad = bad.join("\n");
        match Table::parse(&bad) {
            Err(TableError::Cells { line, cells, .. }) => assert_eq!((line, cells), (7_002, 3)),
            other => panic!("{other:?}"),
        }
    }

    /// The reading of `Shape::rows` before it scanned bytes (`lines`, `split`, `trim`):
    /// the rule the byte scanner must keep.
    fn rows_by_str(
        shape: Shape,
        text: &str,
        first_line: usize,
    ) -> Result<(Rows, bool), TableError> {
        let mut numeric: Vec<Vec<f64>> = vec![Vec::new(); shape.cells];
        let mut mode = Vec::new();
        let mut lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty())
            .peekable();
        while let Some((i, line)) = lines.next() {
            let cells: Vec<&str> = line.split(',').map(str::trim).collect();
            if cells.len() != shape.cells {
                if lines.peek().is_none() {
                    return Ok(((numeric, mode), true));
                }
                return Err(TableError::Cells {
                    line: first_line + i + 1,
                    cells: cells.len(),
                    header: shape.cells,
                });
            }
            for (k, (col, cell)) in numeric.iter_mut().zip(&cells).enumerate() {
                if shape.keeps(k) {
                    col.push(cell.parse::<f64>().unwrap_or(f64::NAN));
                }
            }
            mode.push(cells[shape.mode_idx].to_string());
        }
        Ok(((numeric, mode), false))
    }

    /// The byte scanner reads every text as the `str` reading does, over texts built
    /// to hit its edges: blank and whitespace-only lines, CR LF, spaces and a Unicode
    /// no-break space around cells, empty cells, words, a cut or short row anywhere
    /// (an error in the middle, dropped at the end), no final newline, some columns
    /// not kept.
    #[test]
    fn the_byte_scanner_reads_as_lines_split_and_trim() {
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move |m: u64| {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed % m
        };
        let cells = [
            "0",
            "0.7000141011550187",
            "-1e-5",
            " 2.5",
            "3 ",
            "",
            "regulate",
            "nan",
            "\u{a0}4",
            "1e400",
            "x,y",
        ];
        let mut differ_seen = [false; 3];
        for case in 0..3000 {
            let width = 1 + next(5) as usize;
            let mut text = String::new();
            for _ in 0..next(12) {
                match next(10) {
                    0 => text.push('\n'),
                    1 => text.push_str("  \t\n"),
                    _ => {
                        let n = if next(8) == 0 {
                            width + 1 - next(2) as usize * 2
                        } else {
                            width
                        };
                        let row: Vec<&str> = (0..n.max(1))
                            .map(|_| cells[next(cells.len() as u64) as usize])
                            .collect();
                        text.push_str(&row.join(","));
                        text.push_str(if next(4) == 0 { "\r\n" } else { "\n" });
                    }
                }
            }
            if next(3) == 0 {
                text.pop();
            }
            let shape = Shape {
                cells: width,
                mode_idx: next(width as u64) as usize,
                keep: if case % 2 == 0 {
                    u64::MAX
                } else {
                    next(1 << width)
                },
            };
            let (a, b) = (shape.rows(&text, 1), rows_by_str(shape, &text, 1));
            match (&a, &b) {
                (Ok(((na, ma), da)), Ok(((nb, mb), db))) => {
                    assert_eq!((ma, da), (mb, db), "{text:?}");
                    for (x, y) in na.iter().zip(nb) {
                        assert_eq!(x.len(), y.len(), "{text:?}");
                        assert!(
                            x.iter().zip(y).all(|(p, q)| p.to_bits() == q.to_bits()),
                            "{text:?}"
                        );
                    }
                    differ_seen[usize::from(*da)] = true;
                }
                _ => {
                    assert_eq!(a, b, "{text:?}");
                    differ_seen[2] = true;
                }
            }
        }
        // The cases reached all three endings: whole, a dropped last row, an error.
        assert_eq!(differ_seen, [true; 3]);
    }

    /// The rows in memory are the table read back from their text, to the bit, over
    /// values that stress the shortest form (tiny, huge, -0, NaN, inf, integers).
    #[test]
    fn from_rows_is_what_parse_reads_back() {
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        let special = [
            0.0,
            -0.0,
            f64::NAN,
            f64::INFINITY,
            -f64::INFINITY,
            1e-300,
            5e-324,
            1e300,
            0.1,
            0.7000141011550187,
        ];
        let modes = ["standby", "regulate", "safehold", "none"];
        let rows: Vec<Row> = (0..2000)
            .map(|i| {
                let (seq, flags) = (next() >> (i % 64), next() as u32);
                let mut v = || {
                    let b = next();
                    if b % 7 == 0 {
                        special[(b >> 8) as usize % special.len()]
                    } else {
                        f64::from_bits(b)
                    }
                };
                Row {
                    t_s: i as f64 * 0.1,
                    x: [v(), v(), v(), v(), v(), v()],
                    mu_cmd_am2: v(),
                    mu_applied_am2: v(),
                    mode: modes[i % modes.len()],
                    seq,
                    coil_current_a: v(),
                    watchdog_tripped: i % 3 == 0,
                    fsw_flags: flags,
                    frozen_image: None,
                }
            })
            .collect();
        let mut buf = Vec::new();
        let mut w = TelemetryWriter::new(&mut buf).unwrap();
        for r in &rows {
            w.write_row(r).unwrap();
        }
        w.flush().unwrap();
        drop(w);
        let parsed = Table::parse(std::str::from_utf8(&buf).unwrap()).unwrap();
        let mem = Table::from_rows(&rows);
        assert_eq!(parsed.header, mem.header);
        assert_eq!(parsed.mode, mem.mode);
        assert_eq!(parsed.numeric.len(), mem.numeric.len());
        for (name, col) in &parsed.numeric {
            let m = &mem.numeric[name];
            assert_eq!(col.len(), m.len(), "{name}");
            for (i, (a, b)) in col.iter().zip(m).enumerate() {
                assert!(
                    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()),
                    "{name} row {i}: parsed {a:e}, in memory {b:e}"
                );
            }
        }
        // And the check can fail: one value moved by an ulp is seen.
        let mut off = rows.clone();
        off[5].x[2] = f64::from_bits(off[5].x[2].to_bits() ^ 1);
        let moved = Table::from_rows(&off);
        assert_ne!(
            moved.numeric["rho_m"][5].to_bits(),
            parsed.numeric["rho_m"][5].to_bits()
        );
    }

    use super::*;

    #[test]
    fn header_is_the_column_names() {
        let names: Vec<&str> = COLUMNS.iter().map(|c| c.name).collect();
        assert_eq!(HEADER, names.join(","));
        assert_eq!(unit_of("u2_m_s"), Some("m/s"));
        assert_eq!(unit_of("nope"), None);
    }

    #[test]
    fn numbers_round_trip_through_writer_and_reader() {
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
            assert_eq!(cells.len(), COLUMNS.len(), "{line}");
            for c in &cells[..7] {
                assert_eq!(c.parse::<f64>().unwrap().to_bits(), v.to_bits(), "{c}");
            }
        }
        assert!(text.contains("\n0.1,0.1,"));
        let t = Table::parse(&text).unwrap();
        assert_eq!(t.rows(), vals.len());
        for (a, b) in t.col("rho_m").iter().zip(vals) {
            assert_eq!(a.to_bits(), b.to_bits());
        }
        assert!(t.mode.iter().all(|m| m == "regulate"));
    }

    const CSV: &str = "\
seq,t_s,theta1_rad,theta2_rad,rho_m,u1_m_s,u2_m_s,u3_m_s,mu_cmd_am2,mu_applied_am2,mode,coil_current_a
0,0.0,0,0,0.650,0,0,0,0.20,0.21,standby,1
1,0.1,0,0,0.640,0,0,0,0.30,0.25,regulate,1
";

    #[test]
    fn reads_by_name_names_a_missing_column_and_drops_a_cut_last_row() {
        let t = Table::parse(CSV).unwrap();
        assert_eq!(t.col("rho_m"), &[0.65, 0.64]);
        assert_eq!(t.mode, ["standby", "regulate"]);
        let e = Table::parse("t_s,rho_m\n0,1\n").unwrap_err();
        assert_eq!(
            e,
            TableError::MissingColumn {
                column: "theta1_rad".into(),
                header: "t_s,rho_m".into()
            }
        );
        assert_eq!(
            e.to_string(),
            "missing column `theta1_rad` (header: t_s,rho_m)"
        );
        assert_eq!(Table::parse(&format!("{CSV}2,0.2,0")).unwrap().rows(), 2);
        let e =
            Table::parse(&format!("{CSV}2,0.2,0\n{}", CSV.lines().nth(1).unwrap())).unwrap_err();
        assert_eq!(
            e,
            TableError::Cells {
                line: 4,
                cells: 3,
                header: 12
            }
        );
        assert_eq!(e.to_string(), "line 4: 3 cells, header has 12");
        assert_eq!(Table::parse("\n"), Err(TableError::Empty));
    }
}
