//! The fsw's end of the flight log: records handed off the loop thread to a writer
//! thread ([`runtime::writer::RecordWriter`]), framed and appended there.
//!
//! Lockstep blocks on a full queue (nothing is lost, the run is deterministic anyway);
//! real time drops and counts, so the loop never waits on the disk. The header is
//! written before the loop, the end record (with the drop count) after it.
//!
//! A caller that learns only after the run whether its log is wanted (a campaign keeps
//! the files of its failed runs) holds the records in memory instead
//! ([`FlightLogWriter::held`]): a copy per record and no thread, and the file, the
//! same bytes, is framed and written whole by [`FlightLogWriter::finish`], or never.

use super::{consts_of, encode_end, encode_header, encode_record, Action, Consts, CycleRecord};
use super::{End, Header, Record, Source, FILE_NAME};
use interfaces::{CommandAck, DipoleCommand, GroundCommand, PlantState};
use runtime::writer::{Overflow, RecordSink, RecordWriter};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// Records the queue holds before real time drops one (lockstep waits instead).
pub const QUEUE_RECORDS: usize = 8192;

/// The writer thread's side: frames records into the file.
pub struct LogSink {
    out: BufWriter<File>,
    buf: Vec<u8>,
}

impl RecordSink<Record> for LogSink {
    fn write(&mut self, r: &Record) -> std::io::Result<()> {
        self.buf.clear();
        encode_record(&mut self.buf, r);
        self.out.write_all(&self.buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.out.flush()
    }
}

/// Where a writer's records go.
enum Records {
    /// To the writer thread, which appends them to the file as they come.
    Queued(RecordWriter<Record, LogSink>),
    /// Into memory, until [`FlightLogWriter::finish`] writes the file whole.
    Held {
        header: Box<Header>,
        records: Vec<Record>,
    },
}

/// What the loop holds: the queue (or the held records) and the constant fields last logged.
pub struct FlightLogWriter {
    records: Records,
    last: Option<Consts>,
    cycles: u64,
    /// Inputs the core may have taken that the log cannot hold (see [`Self::mark_lost`]).
    lost: u64,
    path: PathBuf,
}

/// What the log came to, for housekeeping.json.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LogReport {
    /// Cycles logged.
    pub cycles: u64,
    /// Records dropped (a full queue in real time): such a log is refused by replay.
    pub dropped: u64,
}

impl FlightLogWriter {
    /// Creates `dir/flight.log` with `header` and the writer thread.
    pub fn create(dir: &Path, header: &Header, overflow: Overflow) -> Result<Self, String> {
        let path = dir.join(FILE_NAME);
        let fail = |e: std::io::Error| format!("cannot write {}: {e}", path.display());
        let mut out = BufWriter::with_capacity(1 << 16, File::create(&path).map_err(fail)?);
        out.write_all(&encode_header(header)).map_err(fail)?;
        let sink = LogSink {
            out,
            buf: Vec::with_capacity(512),
        };
        let writer =
            RecordWriter::spawn("flight-log", QUEUE_RECORDS, overflow, sink).map_err(fail)?;
        Ok(Self {
            records: Records::Queued(writer),
            last: None,
            cycles: 0,
            lost: 0,
            path,
        })
    }

    /// A log of `dir/flight.log` with `header` whose records stay in memory (room for
    /// `records` reserved now) until [`Self::finish`] writes the file; nothing is
    /// created before, and nothing at all if the writer is dropped unfinished.
    pub fn held(dir: &Path, header: &Header, records: usize) -> Self {
        Self {
            records: Records::Held {
                header: Box::new(header.clone()),
                records: Vec::with_capacity(records),
            },
            last: None,
            cycles: 0,
            lost: 0,
            path: dir.join(FILE_NAME),
        }
    }

    fn push(&mut self, r: Record) {
        match &mut self.records {
            // A sink error is reported once, by finish(); the loop never stops for the log.
            Records::Queued(w) => {
                let _ = w.push(r);
            }
            Records::Held { records, .. } => records.push(r),
        }
    }

    /// An action taken before the next step.
    pub fn action(&mut self, a: Action) {
        self.push(Record::Action(a));
    }

    /// A ground command taken (and its answer).
    pub fn command(
        &mut self,
        source: Source,
        executed: bool,
        cmd: &GroundCommand,
        ack: &CommandAck,
    ) {
        self.action(Action::Command {
            source,
            executed,
            cmd: *cmd,
            ack: *ack,
        });
    }

    /// One cycle that stepped: its clock, the state read (if any) and the command sent.
    pub fn cycle(&mut self, now_ns: u64, state: Option<&PlantState>, cmd: &DipoleCommand) {
        let c = CycleRecord {
            cycle: self.cycles,
            now_ns,
            state: state.copied(),
            cmd: *cmd,
        };
        self.cycles += 1;
        let k = consts_of(&c, &self.last.unwrap_or_default());
        if self.last != Some(k) {
            self.push(Record::Consts(k));
            self.last = Some(k);
        }
        self.push(Record::Cycle(c));
    }

    /// Counts `n` inputs the core may have taken that are not in the log (a board whose
    /// answer was lost may or may not have stepped): the log is then marked with drops.
    pub fn mark_lost(&mut self, n: u64) {
        self.lost += n;
    }

    /// Drains the queue (or writes the held records) and appends the end record; the
    /// report, or why the file failed.
    pub fn finish(self) -> Result<LogReport, String> {
        let fail = |e: std::io::Error| format!("cannot write {}: {e}", self.path.display());
        let (mut out, dropped) = match self.records {
            Records::Queued(writer) => {
                let (sink, report) = writer.finish();
                if let Some(e) = report.error {
                    return Err(fail(e));
                }
                (sink.out, report.dropped)
            }
            Records::Held { header, records } => {
                let file = File::create(&self.path).map_err(fail)?;
                let mut sink = LogSink {
                    out: BufWriter::with_capacity(1 << 16, file),
                    buf: Vec::with_capacity(512),
                };
                sink.out.write_all(&encode_header(&header)).map_err(fail)?;
                for r in &records {
                    sink.write(r).map_err(fail)?;
                }
                (sink.out, 0)
            }
        };
        let end = End {
            cycles: self.cycles,
            dropped: dropped + self.lost,
        };
        out.write_all(&encode_end(&end)).map_err(fail)?;
        out.flush().map_err(fail)?;
        Ok(LogReport {
            cycles: end.cycles,
            dropped: end.dropped,
        })
    }
}
