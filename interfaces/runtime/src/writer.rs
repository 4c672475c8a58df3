//! [`RecordWriter`]: per-cycle records handed off the loop thread to a
//! writer thread through a bounded, allocation-free queue.
//!
//! This module owns the hand-off, its overflow policy and its counters; what
//! a record becomes (a CSV row, a CCSDS packet, a UDP datagram) is the
//! [`RecordSink`]'s business, and the sink runs on the writer thread only.
//!
//! - The queue is `std::sync::mpsc::sync_channel(capacity)`: its slots are
//!   allocated once, at [`RecordWriter::spawn`]; `try_send` takes no lock and
//!   makes no system call while the writer is not blocked in a receive, and
//!   the writer never blocks in one (it drains with `try_recv` and parks).
//! - The writer thread is woken only when a quarter of the queue is filled
//!   (one `unpark` per batch, not per record) and every [`IDLE_WAKE`]
//!   otherwise, so that a real-time run's files stay current.
//! - [`Overflow::Block`] (lockstep): a full queue makes [`RecordWriter::push`]
//!   wait for the writer: back-pressure, nothing is ever dropped, and
//!   the simulation is as deterministic as before.
//! - [`Overflow::Drop`] (real time): `push` never waits; a record that finds
//!   the queue full is dropped and counted ([`RecordWriter::dropped`],
//!   [`WriterReport::dropped`]), for the caller to report.
//! - A sink error stops the sink (later records are drained and discarded,
//!   so a blocked producer is released) and is returned by
//!   [`RecordWriter::finish`]; `push` reports it as [`PushError`] at once.
//!
//! ```
//! use runtime::writer::{Overflow, RecordSink, RecordWriter};
//! struct Sum(u64);
//! impl RecordSink<u64> for Sum {
//!     fn write(&mut self, v: &u64) -> std::io::Result<()> { self.0 += v; Ok(()) }
//! }
//! let mut w = RecordWriter::spawn("sum", 16, Overflow::Block, Sum(0))?;
//! for k in 1..=100 { w.push(k).unwrap(); }
//! let (sum, report) = w.finish();
//! assert_eq!((sum.0, report.written, report.dropped), (5050, 100, 0));
//! assert!(report.error.is_none());
//! # Ok::<(), std::io::Error>(())
//! ```

use interfaces::files::telemetry::{Row, TelemetryWriter};
use std::io;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TryRecvError, TrySendError};
use std::sync::{Arc, Mutex};
use std::thread::{JoinHandle, Thread};
use std::time::Duration;

/// Longest time the writer thread sleeps while records trickle in below its wake-up mark.
pub const IDLE_WAKE: Duration = Duration::from_millis(20);

/// What the writer thread does with each record.
pub trait RecordSink<T>: Send + 'static {
    /// Writes one record (on the writer thread).
    fn write(&mut self, record: &T) -> io::Result<()>;
    /// Pushes buffered bytes out: called whenever the queue ran empty, and at the end.
    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

/// What [`RecordWriter::push`] does when the queue is full.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Overflow {
    /// Wait for the writer (lockstep: back-pressure, never a loss).
    Block,
    /// Drop the record and count it (real time: the loop never waits).
    Drop,
}

/// The sink failed; [`RecordWriter::finish`] returns its error.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PushError {
    /// The writer's name, as given to [`RecordWriter::spawn`].
    pub writer: &'static str,
}

impl core::fmt::Display for PushError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(
            f,
            "the {} writer stopped after a write error (finish() names it)",
            self.writer
        )
    }
}

impl core::error::Error for PushError {}

/// What a writer did, from [`RecordWriter::finish`].
#[derive(Debug)]
pub struct WriterReport {
    /// Records accepted by `push` (queued).
    pub pushed: u64,
    /// Records the sink wrote (equals `pushed` unless the sink failed).
    pub written: u64,
    /// Records dropped because the queue was full ([`Overflow::Drop`] only).
    pub dropped: u64,
    /// Times `push` had to wait for the writer ([`Overflow::Block`] only).
    pub waits: u64,
    /// The first sink error, if any (records after it were discarded).
    pub error: Option<io::Error>,
}

#[derive(Debug, Default)]
struct Shared {
    /// Records the writer thread has taken off the queue.
    taken: AtomicU64,
    /// Records the sink wrote.
    written: AtomicU64,
    /// The writer has been asked to wake and has not yet done so.
    wake_pending: AtomicBool,
    /// The sink failed.
    failed: AtomicBool,
    error: Mutex<Option<io::Error>>,
}

/// The producer's end: owned by the loop thread.
pub struct RecordWriter<T: Send + 'static, S: RecordSink<T>> {
    name: &'static str,
    tx: Option<SyncSender<T>>,
    shared: Arc<Shared>,
    thread: Option<JoinHandle<S>>,
    waker: Thread,
    overflow: Overflow,
    wake_mark: u64,
    pushed: u64,
    dropped: u64,
    waits: u64,
}

impl<T: Send + 'static, S: RecordSink<T>> RecordWriter<T, S> {
    /// Starts the writer thread `name` (shown by `top -H`) with a queue of
    /// `capacity` records (at least 4) in front of `sink`.
    pub fn spawn(
        name: &'static str,
        capacity: usize,
        overflow: Overflow,
        sink: S,
    ) -> io::Result<Self> {
        let capacity = capacity.max(4);
        let (tx, rx) = sync_channel::<T>(capacity);
        let shared = Arc::new(Shared::default());
        let theirs = Arc::clone(&shared);
        let thread = std::thread::Builder::new()
            .name(format!("{name}-writer"))
            .spawn(move || drain(rx, sink, &theirs))?;
        let waker = thread.thread().clone();
        Ok(Self {
            name,
            tx: Some(tx),
            shared,
            thread: Some(thread),
            waker,
            overflow,
            wake_mark: (capacity / 4).max(1) as u64,
            pushed: 0,
            dropped: 0,
            waits: 0,
        })
    }

    /// Hands `record` to the writer. `Ok(true)`: queued; `Ok(false)`: dropped
    /// and counted (only with [`Overflow::Drop`] and a full queue). With
    /// [`Overflow::Block`] a full queue makes this wait for the writer.
    /// Allocation-free; with [`Overflow::Drop`] it never waits.
    pub fn push(&mut self, record: T) -> Result<bool, PushError> {
        let err = PushError { writer: self.name };
        if self.shared.failed.load(Ordering::Relaxed) {
            return Err(err);
        }
        let Some(tx) = &self.tx else { return Err(err) };
        match tx.try_send(record) {
            Ok(()) => {}
            Err(TrySendError::Full(record)) => match self.overflow {
                Overflow::Drop => {
                    self.dropped += 1;
                    self.wake();
                    return Ok(false);
                }
                Overflow::Block => {
                    self.waits += 1;
                    self.wake();
                    tx.send(record).map_err(|_| err)?;
                }
            },
            Err(TrySendError::Disconnected(_)) => return Err(err),
        }
        self.pushed += 1;
        let queued = self.pushed - self.shared.taken.load(Ordering::Relaxed);
        if queued >= self.wake_mark {
            self.wake();
        }
        Ok(true)
    }

    fn wake(&self) {
        if !self.shared.wake_pending.swap(true, Ordering::AcqRel) {
            self.waker.unpark();
        }
    }

    /// Records accepted so far.
    pub fn pushed(&self) -> u64 {
        self.pushed
    }

    /// Records dropped so far (queue full, [`Overflow::Drop`]).
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Records the sink has written so far (lags [`RecordWriter::pushed`]).
    pub fn written(&self) -> u64 {
        self.shared.written.load(Ordering::Relaxed)
    }

    /// The overflow policy.
    pub fn overflow(&self) -> Overflow {
        self.overflow
    }

    /// Closes the queue, lets the writer write everything queued and flush,
    /// and returns the sink with the counts.
    pub fn finish(mut self) -> (S, WriterReport) {
        let sink = self.stop();
        let report = WriterReport {
            pushed: self.pushed,
            written: self.shared.written.load(Ordering::Acquire),
            dropped: self.dropped,
            waits: self.waits,
            error: self.shared.error.lock().ok().and_then(|mut e| e.take()),
        };
        (
            sink.expect("finish runs once: the writer thread is joined only here"),
            report,
        )
    }

    fn stop(&mut self) -> Option<S> {
        self.tx = None;
        self.waker.unpark();
        let thread = self.thread.take()?;
        match thread.join() {
            Ok(sink) => Some(sink),
            Err(p) => std::panic::resume_unwind(p),
        }
    }
}

impl<T: Send + 'static, S: RecordSink<T>> Drop for RecordWriter<T, S> {
    fn drop(&mut self) {
        // Not finished: still write what was queued, so nothing is lost silently.
        let _ = self.stop();
    }
}

impl<T: Send + 'static, S: RecordSink<T>> core::fmt::Debug for RecordWriter<T, S> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("RecordWriter")
            .field("name", &self.name)
            .field("overflow", &self.overflow)
            .field("pushed", &self.pushed)
            .field("dropped", &self.dropped)
            .field("waits", &self.waits)
            .finish_non_exhaustive()
    }
}

/// The writer thread: drain, flush when empty, park until woken or [`IDLE_WAKE`].
fn drain<T, S: RecordSink<T>>(rx: Receiver<T>, mut sink: S, shared: &Shared) -> S {
    let fail = |e: io::Error| {
        if !shared.failed.swap(true, Ordering::AcqRel) {
            if let Ok(mut slot) = shared.error.lock() {
                *slot = Some(e);
            }
        }
    };
    loop {
        shared.wake_pending.store(false, Ordering::Release);
        let mut wrote = false;
        loop {
            match rx.try_recv() {
                Ok(record) => {
                    shared.taken.fetch_add(1, Ordering::Relaxed);
                    if !shared.failed.load(Ordering::Relaxed) {
                        match sink.write(&record) {
                            Ok(()) => {
                                shared.written.fetch_add(1, Ordering::Relaxed);
                                wrote = true;
                            }
                            Err(e) => fail(e),
                        }
                    }
                }
                Err(TryRecvError::Empty) => break,
                Err(TryRecvError::Disconnected) => {
                    if !shared.failed.load(Ordering::Relaxed) {
                        if let Err(e) = sink.flush() {
                            fail(e);
                        }
                    }
                    return sink;
                }
            }
        }
        if wrote && !shared.failed.load(Ordering::Relaxed) {
            if let Err(e) = sink.flush() {
                fail(e);
            }
        }
        std::thread::park_timeout(IDLE_WAKE);
    }
}

/// The writer thread's end of `telemetry.csv`: rows are formatted and written off
/// the loop thread, in the order pushed, so the file's bytes are those of a direct write.
impl<W: std::io::Write + Send + 'static> RecordSink<Row> for TelemetryWriter<W> {
    fn write(&mut self, r: &Row) -> std::io::Result<()> {
        self.write_row(r)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        TelemetryWriter::flush(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::mpsc::channel;
    use std::time::Instant;

    /// Records what it wrote; optionally stalls on a gate first, or sleeps per record.
    struct Throttled {
        seen: Vec<u64>,
        gate: Option<std::sync::mpsc::Receiver<()>>,
        per_record: Duration,
        fail_at: Option<u64>,
    }

    impl Throttled {
        fn new() -> Self {
            Self {
                seen: Vec::new(),
                gate: None,
                per_record: Duration::ZERO,
                fail_at: None,
            }
        }
    }

    impl RecordSink<u64> for Throttled {
        fn write(&mut self, v: &u64) -> io::Result<()> {
            if let Some(g) = self.gate.take() {
                // A disk that hangs until the test lets it go.
                let _ = g.recv();
            }
            if !self.per_record.is_zero() {
                std::thread::sleep(self.per_record);
            }
            if self.fail_at == Some(*v) {
                return Err(io::Error::other(format!("disk full at record {v}")));
            }
            self.seen.push(*v);
            Ok(())
        }
    }

    #[test]
    fn block_mode_loses_nothing_behind_a_slow_sink_and_keeps_order() {
        let mut sink = Throttled::new();
        sink.per_record = Duration::from_micros(50);
        let mut w = RecordWriter::spawn("slow", 8, Overflow::Block, sink).unwrap();
        let n = 2_000u64;
        for k in 0..n {
            assert_eq!(w.push(k), Ok(true));
        }
        let (sink, r) = w.finish();
        assert_eq!(sink.seen, (0..n).collect::<Vec<_>>());
        assert_eq!((r.pushed, r.written, r.dropped), (n, n, 0));
        assert!(
            r.waits > 0,
            "a queue of 8 in front of a slow sink must push back"
        );
        assert!(r.error.is_none());
    }

    #[test]
    fn drop_mode_never_waits_on_a_stalled_sink_and_counts_every_drop() {
        let (open, gate) = channel();
        let mut sink = Throttled::new();
        sink.gate = Some(gate);
        let cap = 16usize;
        let n = 10_000u64;
        // The producer runs on its own thread: if push ever waited on the
        // stalled sink, it could not finish before the gate opens.
        let producer = std::thread::spawn(move || {
            let mut w = RecordWriter::spawn("stalled", cap, Overflow::Drop, sink).unwrap();
            let mut accepted = Vec::new();
            for k in 0..n {
                if w.push(k).unwrap() {
                    accepted.push(k);
                }
            }
            (w, accepted)
        });
        let t0 = Instant::now();
        while !producer.is_finished() {
            assert!(
                t0.elapsed() < Duration::from_secs(60),
                "push waited on a stalled sink in Drop mode"
            );
            std::thread::sleep(Duration::from_millis(1));
        }
        let (w, accepted) = producer.join().unwrap();
        assert_eq!(w.pushed() + w.dropped(), n);
        // The queue holds `cap`; the writer may hold one more in its hand.
        assert!(w.pushed() <= cap as u64 + 1, "pushed {}", w.pushed());
        assert!(w.dropped() >= n - cap as u64 - 1);
        open.send(()).unwrap();
        let (sink, r) = w.finish();
        assert_eq!(
            sink.seen, accepted,
            "exactly the accepted records, in order"
        );
        assert_eq!(r.written + r.dropped, n);
        assert_eq!(r.written, r.pushed);
        assert_eq!(r.waits, 0);
    }

    #[test]
    fn a_sink_error_is_reported_not_swallowed() {
        let mut sink = Throttled::new();
        sink.fail_at = Some(5);
        let mut w = RecordWriter::spawn("failing", 4, Overflow::Block, sink).unwrap();
        let mut refused = false;
        for k in 0..10_000u64 {
            if w.push(k).is_err() {
                refused = true;
                break;
            }
        }
        assert!(refused, "push reports the failed sink");
        let (sink, r) = w.finish();
        assert_eq!(sink.seen, (0..5).collect::<Vec<_>>());
        assert_eq!(r.written, 5);
        let e = r.error.expect("the error is kept");
        assert!(e.to_string().contains("disk full at record 5"), "{e}");
    }

    #[test]
    fn dropping_an_unfinished_writer_still_writes_the_queue() {
        let (tx, rx) = channel();
        struct Forward(std::sync::mpsc::Sender<u64>);
        impl RecordSink<u64> for Forward {
            fn write(&mut self, v: &u64) -> io::Result<()> {
                let _ = self.0.send(*v);
                Ok(())
            }
        }
        let mut w = RecordWriter::spawn("dropped", 64, Overflow::Block, Forward(tx)).unwrap();
        for k in 0..50 {
            w.push(k).unwrap();
        }
        drop(w);
        assert_eq!(
            rx.try_iter().collect::<Vec<_>>(),
            (0..50).collect::<Vec<_>>()
        );
    }
}
