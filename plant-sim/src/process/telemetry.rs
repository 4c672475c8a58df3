//! Where the loop's telemetry rows go. In real time they leave the loop thread
//! through a bounded queue to a writer thread, so that a slow disk costs counted
//! rows, never a late tick. In lockstep the loop thread formats each row itself in
//! the shadow of its wait for the fsw's answer and writes it through a 64 KiB
//! buffer: a slow disk holds lockstep back (never a lost row), and on two cores no
//! third thread takes a core from the two that take turns.

use std::fs::File;
use std::io;
use std::path::Path;
use std::time::Duration;

use interfaces::files::telemetry::{Row, TelemetryWriter};
use runtime::writer::RecordWriter;

/// The telemetry rows' way off the loop thread: formatted and written by a writer thread.
pub(super) type TelemetryQueue = RecordWriter<Row, SlowSink>;

/// Rows the telemetry queue holds (~0.4 MB): 4 s at 1 kHz before a stalled disk costs a row.
pub const TELEMETRY_QUEUE_ROWS: usize = 4096;

/// Test hook: a per-row delay of the telemetry writer thread, in microseconds (a slow
/// disk). Read once at start; unset in every normal run.
pub const WRITER_DELAY_ENV: &str = "FLUXPIN_TEST_WRITER_DELAY_US";
/// Test hook: the telemetry queue's length in rows (4 ..= [`TELEMETRY_QUEUE_ROWS`]), so
/// that a short test run can fill it. Unset in every normal run.
pub const WRITER_QUEUE_ENV: &str = "FLUXPIN_TEST_WRITER_QUEUE_ROWS";

/// Where the loop's telemetry rows go: the writer thread, or (benchmark switch
/// [`TELEMETRY_WRITER_ENV`]`=inline`) formatted and written on the loop thread.
pub(super) enum TelemetryOut {
    Thread(TelemetryQueue),
    Inline(SlowSink),
}

/// Benchmark switch: `thread` (the default in real time) or `inline` (the default in
/// lockstep), to measure what the writer thread costs or saves against formatting on
/// the loop thread. Refused by name otherwise.
pub const TELEMETRY_WRITER_ENV: &str = "FLUXPIN_TELEMETRY_WRITER";

/// The telemetry file behind the writer thread, with the test hook's delay per row.
pub(super) struct SlowSink {
    pub(super) inner: TelemetryWriter<File>,
    pub(super) delay: Duration,
}

impl runtime::writer::RecordSink<Row> for SlowSink {
    fn write(&mut self, r: &Row) -> io::Result<()> {
        if !self.delay.is_zero() {
            std::thread::sleep(self.delay);
        }
        self.inner.write_row(r)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.inner.flush()
    }
}

/// `DIR/telemetry.csv`, with the frozen-image columns when that truth flies.
pub(super) fn open_telemetry(
    dir: &Path,
    frozen_image: bool,
) -> Result<TelemetryWriter<File>, String> {
    std::fs::create_dir_all(dir)
        .map_err(|e| format!("cannot create the output directory {}: {e}", dir.display()))?;
    let path = dir.join("telemetry.csv");
    File::create(&path)
        .and_then(|f| TelemetryWriter::with_columns(f, frozen_image))
        .map_err(|e| format!("cannot write {}: {e}", path.display()))
}
