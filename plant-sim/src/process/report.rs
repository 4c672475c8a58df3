//! How a run ends, one place for both loops: every queued row written and flushed
//! before the end-of-run state goes out, then `plant.json` and the exit code.

use std::io;

use interfaces::files::telemetry::Row;
use interfaces::PlantState;
use tracing::{error, info, warn};

use super::run::Run;
use super::stop::{End, Stop};
use super::telemetry::{TelemetryOut, TELEMETRY_QUEUE_ROWS};
use super::{
    EXIT_OK, EXIT_PARAM_MISMATCH, EXIT_PEER_TIMEOUT, EXIT_RUNTIME, GIVE_UP_TIMEOUTS,
    WAIT_FOREVER_ENV,
};

/// [`Run::push_row`] on the run's telemetry alone, for a loop that holds the
/// run's other fields borrowed (lockstep writes a row while it waits).
pub(super) fn push_row(tel: &mut Option<TelemetryOut>, row: Row) -> io::Result<()> {
    match tel.as_mut() {
        Some(TelemetryOut::Inline(w)) => runtime::writer::RecordSink::write(w, &row),
        Some(TelemetryOut::Thread(t)) => t.push(row).map(|_| ()).map_err(io::Error::other),
        None => Err(io::Error::other("telemetry already finished")),
    }
}

impl Run {
    /// Writes a telemetry row: formatted here (lockstep's default), or handed to the
    /// writer thread (real time's: drops and counts when [`TELEMETRY_QUEUE_ROWS`]
    /// behind; a lockstep run with `thread` waits instead).
    pub(super) fn push_row(&mut self, row: Row) -> io::Result<()> {
        push_row(&mut self.tel, row)
    }

    /// Writes `plant.json`: the plant's own figures of the run (telemetry rows
    /// written and dropped, the wait mode, the real-time class), for `sil`'s summary.
    fn write_report(&self, rows: u64, dropped: u64) -> Result<(), String> {
        let path = self.out.join("plant.json");
        let policy = self
            .rt_class
            .map_or_else(|| "null".to_string(), |c| format!("\"{c}\""));
        let text = format!(
            "{{\n  \"telemetry_rows\": {rows},\n  \"telemetry_rows_dropped\": {dropped},\n  \"wait_mode\": \"{}\",\n  \"realtime_policy\": {policy}\n}}\n",
            self.wait_mode
        );
        std::fs::write(&path, text).map_err(|e| format!("cannot write {}: {e}", path.display()))
    }

    /// Flushes, publishes the end-of-run state (the next `seq`, stamped `t_ns`)
    /// if `publish_end`, logs why the run ended, and returns the exit code.
    pub(super) fn finish(&mut self, end: End, t_ns: u64, publish_end: bool) -> i32 {
        let seq = if publish_end {
            self.peer.next_seq
        } else {
            self.peer.next_seq.saturating_sub(1)
        };
        let t_s = self.cycle.plant().t_ns() as f64 / 1e9;
        // Every queued row written and flushed before the end-of-run state goes out.
        let (rows, dropped, flushed) = match self.tel.take() {
            Some(TelemetryOut::Thread(t)) => {
                let (_, r) = t.finish();
                (r.written, r.dropped, r.error.map_or(Ok(()), Err))
            }
            Some(TelemetryOut::Inline(mut w)) => {
                let f = w.inner.flush();
                (w.inner.rows(), 0, f)
            }
            None => (0, 0, Ok(())),
        };
        if dropped > 0 {
            warn!(
                dropped,
                "telemetry rows dropped: the writer thread fell {TELEMETRY_QUEUE_ROWS} rows behind (real time never waits for the disk)"
            );
        }
        if let Err(e) = self.write_report(rows, dropped) {
            warn!("{e}");
        }
        let published = if publish_end {
            self.publish(seq, t_ns, PlantState::FLAG_END_OF_RUN)
        } else {
            Ok(())
        };
        let code = match &end {
            End::Complete => {
                info!(rows, "run complete at t = {t_s} s");
                EXIT_OK
            }
            End::Early(e) => {
                warn!("run ended early at t = {t_s} s: {e}");
                eprintln!("plant-sim: run ended early at t = {t_s} s: {e}");
                EXIT_OK
            }
            End::Stopped(Stop::Signal(sig)) => {
                let name = if *sig == libc::SIGINT {
                    "SIGINT"
                } else {
                    "SIGTERM"
                };
                warn!("stopped by {name} at t = {t_s} s with {rows} complete telemetry rows");
                128 + sig
            }
            End::Stopped(Stop::PeerTimeout { seq, waited }) => {
                error!(
                    "no command for state {seq} for {:.1} s ({GIVE_UP_TIMEOUTS} x run.lockstep_timeout_s = {} s): giving up at t = {t_s} s with {rows} complete telemetry rows (set {WAIT_FOREVER_ENV}=1 to wait forever)",
                    waited.as_secs_f64(),
                    self.sc.run.lockstep_timeout_s
                );
                EXIT_PEER_TIMEOUT
            }
            End::Stopped(Stop::ParamMismatch { fsw }) => {
                error!(
                    "fsw flies parameter set {fsw:#018x}, plant has {:#018x}: refusing",
                    self.cycle.param_hash()
                );
                EXIT_PARAM_MISMATCH
            }
            End::Stopped(Stop::Ipc(e)) => {
                error!("transport failed at t = {t_s} s: {e}");
                EXIT_RUNTIME
            }
            End::Stopped(Stop::Io(e)) => {
                error!("cannot write telemetry.csv at t = {t_s} s: {e}");
                EXIT_RUNTIME
            }
        };
        if let Err(e) = &published {
            warn!("could not publish the end-of-run state: {e}");
        }
        if self.bad_commands > 0 {
            warn!(
                count = self.bad_commands,
                "commands refused by the coil driver"
            );
        }
        if self.peer.stale_or_unanswered > 0 {
            info!(
                count = self.peer.stale_or_unanswered,
                "lockstep timeouts waiting for the fsw"
            );
        }
        if matches!(end, End::Complete | End::Early(_)) && published.is_ok() {
            self.peer.linger(seq);
        }
        match flushed {
            Ok(()) => code,
            Err(e) => {
                error!("cannot write telemetry.csv: {e}");
                if code == EXIT_OK {
                    EXIT_RUNTIME
                } else {
                    code
                }
            }
        }
    }
}
