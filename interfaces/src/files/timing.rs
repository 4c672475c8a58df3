//! `timing.csv`: wall-clock figures of a run, from the fsw and from the launcher.
//!
//! This module owns the one format both write. One table, two kinds of row:
//! a per-cycle row of the fsw ([`CycleRow`]: `cycle`, `seq`, `wait_or_late_ns`,
//! `step_ns`, `cycle_ns`, with `source` = `fsw`) and a summary figure
//! ([`Figure`]: `source`, `metric`, `value`, `unit`, e.g. `sil,wall_total_s,..,s`);
//! the cells of the other kind are empty. The fsw writes the file at the end of
//! its run and `sil` appends its figures to it ([`append_figures`]), so both
//! survive whichever ran. Readers find columns by name ([`TimingFile::parse`]),
//! which also reads the two older layouts (the fsw's five columns alone, or the
//! launcher's four).
//!
//! ```
//! use interfaces::files::timing::{CycleRow, Figure, TimingFile, HEADER};
//! let mut f = TimingFile::default();
//! f.cycles.push(CycleRow { cycle: 0, seq: 0, wait_or_late_ns: 900, step_ns: 4000, cycle_ns: 5000 });
//! f.figures.push(Figure::new("sil", "wall_total_s", 1.5, "s"));
//! let text = f.to_csv();
//! assert_eq!(text, format!("{HEADER}\n0,0,900,4000,5000,fsw,,,\n,,,,,sil,wall_total_s,1.5,s\n"));
//! assert_eq!(TimingFile::parse(&text).unwrap(), f);
//! ```

use std::io::{self, Write};
use std::path::Path;
use std::string::{String, ToString};
use std::vec::Vec;

use super::text::push_int;
use super::FileError;

/// The file name inside a run directory.
pub const FILE_NAME: &str = "timing.csv";

/// The columns, in file order: the fsw's per-cycle columns, then the figure columns.
pub const COLUMNS: [&str; 9] = [
    "cycle",
    "seq",
    "wait_or_late_ns",
    "step_ns",
    "cycle_ns",
    "source",
    "metric",
    "value",
    "unit",
];

/// The header row (without its newline).
pub const HEADER: &str = "cycle,seq,wait_or_late_ns,step_ns,cycle_ns,source,metric,value,unit";

/// The `source` of the fsw's per-cycle rows.
pub const FSW: &str = "fsw";

/// One fsw control cycle on the wall clock.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CycleRow {
    /// Cycle index.
    pub cycle: u64,
    /// `seq` of the state the cycle answered (or the last one, if none was new).
    pub seq: u64,
    /// Lockstep: time spent waiting for the state; real time: wake-up lateness, in ns.
    pub wait_or_late_ns: u64,
    /// Controller step, in ns.
    pub step_ns: u64,
    /// Whole cycle (receive, step, send), in ns.
    pub cycle_ns: u64,
}

impl CycleRow {
    /// Writes the row as one line.
    pub fn write(&self, out: &mut impl Write) -> io::Result<()> {
        let mut line = String::with_capacity(64);
        self.format_into(&mut line);
        out.write_all(line.as_bytes())
    }

    /// Appends the row's line (with its newline) to `line`.
    pub fn format_into(&self, line: &mut String) {
        for v in [
            self.cycle,
            self.seq,
            self.wait_or_late_ns,
            self.step_ns,
            self.cycle_ns,
        ] {
            push_int(line, v);
            line.push(',');
        }
        line.push_str(FSW);
        line.push_str(",,,\n");
    }
}

/// One summary figure: who measured it, what, its value and unit.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Figure {
    /// `fsw` or `sil`.
    pub source: String,
    /// The metric's name, with its unit suffix (`wall_total_s`).
    pub metric: String,
    /// The value.
    pub value: f64,
    /// The unit (`s`, `ns`, `1`).
    pub unit: String,
}

impl Figure {
    /// A figure.
    pub fn new(source: &str, metric: &str, value: f64, unit: &str) -> Self {
        Self {
            source: source.into(),
            metric: metric.into(),
            value,
            unit: unit.into(),
        }
    }

    /// Writes the figure as one line.
    pub fn write(&self, out: &mut impl Write) -> io::Result<()> {
        writeln!(
            out,
            ",,,,,{},{},{},{}",
            self.source, self.metric, self.value, self.unit
        )
    }
}

/// A whole `timing.csv`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TimingFile {
    /// The fsw's per-cycle rows, in order.
    pub cycles: Vec<CycleRow>,
    /// Summary figures, in order.
    pub figures: Vec<Figure>,
}

impl TimingFile {
    /// The file's text: [`HEADER`], the cycle rows, then the figures.
    pub fn to_csv(&self) -> String {
        let mut out = Vec::with_capacity(64 + 40 * self.cycles.len());
        // Writing into a Vec cannot fail.
        let _ = self.write(&mut out);
        String::from_utf8(out).unwrap_or_default()
    }

    /// Writes [`HEADER`], the cycle rows and the figures.
    pub fn write(&self, out: &mut impl Write) -> io::Result<()> {
        write_rows(out, &self.cycles, &self.figures)
    }

    /// Writes `path` (buffered).
    pub fn write_file(&self, path: &Path) -> Result<(), FileError> {
        write_file(path, &self.cycles, &self.figures)
    }

    /// Parses the text by column name; a row with cycle columns is a [`CycleRow`], a
    /// row with a metric a [`Figure`]. The error names the line and the cell.
    pub fn parse(text: &str) -> Result<Self, String> {
        let mut lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty());
        let Some((_, head)) = lines.next() else {
            return Ok(Self::default());
        };
        let header: Vec<&str> = head.split(',').map(str::trim).collect();
        let at = |name: &str| header.iter().position(|h| *h == name);
        let idx: Vec<Option<usize>> = COLUMNS.iter().map(|c| at(c)).collect();
        if idx[0].is_none() && idx[6].is_none() {
            return Err(format!(
                "line 1: neither a `cycle` nor a `metric` column (header: {head})"
            ));
        }
        let mut file = Self::default();
        for (i, line) in lines {
            let cells: Vec<&str> = line.split(',').map(str::trim).collect();
            let cell = |c: usize| idx[c].and_then(|j| cells.get(j).copied()).unwrap_or("");
            let int = |c: usize| {
                cell(c).parse::<u64>().map_err(|_| {
                    format!(
                        "line {}: {} = {:?} is not a count",
                        i + 1,
                        COLUMNS[c],
                        cell(c)
                    )
                })
            };
            if !cell(0).is_empty() {
                file.cycles.push(CycleRow {
                    cycle: int(0)?,
                    seq: int(1)?,
                    wait_or_late_ns: int(2)?,
                    step_ns: int(3)?,
                    cycle_ns: int(4)?,
                });
            } else if !cell(6).is_empty() {
                let value = cell(7).parse::<f64>().map_err(|_| {
                    format!("line {}: value = {:?} is not a number", i + 1, cell(7))
                })?;
                file.figures
                    .push(Figure::new(cell(5), cell(6), value, cell(8)));
            } else {
                return Err(format!("line {}: neither a cycle nor a metric", i + 1));
            }
        }
        Ok(file)
    }

    /// Reads `path`.
    pub fn read(path: &Path) -> Result<Self, FileError> {
        let text = std::fs::read_to_string(path).map_err(|error| FileError::Io {
            path: path.to_path_buf(),
            error,
        })?;
        Self::parse(&text).map_err(|message| FileError::Format {
            path: path.to_path_buf(),
            message,
        })
    }
}

/// Writes [`HEADER`], `cycles` and `figures`: the file's text from rows a writer already
/// holds, without gathering them into a [`TimingFile`] first.
pub fn write_rows(out: &mut impl Write, cycles: &[CycleRow], figures: &[Figure]) -> io::Result<()> {
    writeln!(out, "{HEADER}")?;
    // One reused line: 30 000 rows a default run, written as its fsw exits.
    let mut line = String::with_capacity(64);
    for r in cycles {
        line.clear();
        r.format_into(&mut line);
        out.write_all(line.as_bytes())?;
    }
    for f in figures {
        f.write(out)?;
    }
    Ok(())
}

/// Writes `path` (buffered) with [`write_rows`].
pub fn write_file(path: &Path, cycles: &[CycleRow], figures: &[Figure]) -> Result<(), FileError> {
    let io = |error| FileError::Io {
        path: path.to_path_buf(),
        error,
    };
    let mut w = io::BufWriter::with_capacity(1 << 16, std::fs::File::create(path).map_err(io)?);
    write_rows(&mut w, cycles, figures)
        .and_then(|()| w.flush())
        .map_err(io)
}

/// Adds `figures` to the timing file at `path`: appended after what is there
/// (rewritten in this format if it was in an older one), or a new file.
pub fn append_figures(path: &Path, figures: &[Figure]) -> Result<(), FileError> {
    let mut file = match std::fs::read_to_string(path) {
        Ok(text) if text.lines().next().map(str::trim) == Some(HEADER) => {
            let io = |error| FileError::Io {
                path: path.to_path_buf(),
                error,
            };
            let mut f = std::fs::OpenOptions::new()
                .append(true)
                .open(path)
                .map_err(io)?;
            let mut buf = Vec::new();
            if !text.ends_with('\n') {
                buf.push(b'\n');
            }
            for fig in figures {
                // Writing into a Vec cannot fail.
                let _ = fig.write(&mut buf);
            }
            return f.write_all(&buf).map_err(io);
        }
        Ok(text) => TimingFile::parse(&text).map_err(|message| FileError::Format {
            path: path.to_path_buf(),
            message: message.to_string(),
        })?,
        Err(_) => TimingFile::default(),
    };
    file.figures.extend_from_slice(figures);
    file.write_file(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_is_the_columns_and_old_layouts_read() {
        assert_eq!(HEADER, COLUMNS.join(","));
        let fsw_only = "cycle,seq,wait_or_late_ns,step_ns,cycle_ns\n0,0,1,2,3\n1,1,4,5,6\n";
        let f = TimingFile::parse(fsw_only).unwrap();
        assert_eq!(f.cycles.len(), 2);
        assert_eq!(f.cycles[1].cycle_ns, 6);
        let sil_only = "source,metric,value,unit\nsil,wall_total_s,1.500000,s\n";
        let f = TimingFile::parse(sil_only).unwrap();
        assert_eq!(f.figures, [Figure::new("sil", "wall_total_s", 1.5, "s")]);
        assert!(TimingFile::parse("a,b\n1,2\n").is_err());
        let e = TimingFile::parse("cycle,seq,wait_or_late_ns,step_ns,cycle_ns\n0,x,1,2,3\n")
            .unwrap_err();
        assert!(e.contains("line 2") && e.contains("seq"), "{e}");
    }

    #[test]
    fn figures_append_to_any_layout_and_keep_the_cycles() {
        let dir = std::env::temp_dir().join(format!("fluxpin-timing-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join(FILE_NAME);
        let sil = [Figure::new("sil", "progress_lines", 3.0, "1")];
        // No file yet.
        let _ = std::fs::remove_file(&p);
        append_figures(&p, &sil).unwrap();
        assert_eq!(TimingFile::read(&p).unwrap().figures, sil);
        // The current layout, appended in place.
        let mut f = TimingFile::default();
        f.cycles.push(CycleRow {
            cycle: 7,
            ..CycleRow::default()
        });
        f.write_file(&p).unwrap();
        append_figures(&p, &sil).unwrap();
        let back = TimingFile::read(&p).unwrap();
        assert_eq!((back.cycles.len(), back.figures.len()), (1, 1));
        // An older fsw's five columns: rewritten, rows kept.
        std::fs::write(
            &p,
            "cycle,seq,wait_or_late_ns,step_ns,cycle_ns\n0,0,1,2,3\n",
        )
        .unwrap();
        append_figures(&p, &sil).unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(text.starts_with(HEADER), "{text}");
        let back = TimingFile::parse(&text).unwrap();
        assert_eq!((back.cycles.len(), back.figures.len()), (1, 1));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
