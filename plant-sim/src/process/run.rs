//! One run's state, shared by both loops so that lockstep and real time differ only
//! in how they pace the plant (why a loop stops is [`super::stop`]).

use std::io::{self, Write};
use std::path::Path;

use interfaces::scenario::Scenario;
use interfaces::{DipoleCommand, PlantState};
use runtime::ipc::{IpcError, PlantLink, WaitMode};
use tracing::warn;

use super::link::Peer;
use super::stop::Stop;
use super::telemetry::TelemetryOut;
use super::{PROGRESS_LINES, WAIT_FOREVER_ENV};
use crate::cycle::PlantCycle;
use crate::error::PlantError;

pub(super) struct Run {
    pub(super) sc: Scenario,
    /// The plant and its side of a lockstep cycle.
    pub(super) cycle: PlantCycle,
    /// The fsw at the other end of the link.
    pub(super) peer: Peer,
    /// None once finished.
    pub(super) tel: Option<TelemetryOut>,
    /// Where plant.json goes.
    pub(super) out: std::path::PathBuf,
    pub(super) wait_mode: WaitMode,
    /// Real time: the scheduling class the loop got (`fifo`/`other`).
    pub(super) rt_class: Option<&'static str>,
    pub(super) cycles: u64,
    pub(super) bad_commands: u64,
    pub(super) watchdog_was_tripped: bool,
    pub(super) watchdog_at_safe_logged: bool,
}

impl Run {
    pub(super) fn new(
        sc: Scenario,
        cycle: PlantCycle,
        link: PlantLink,
        tel: TelemetryOut,
        out: &Path,
        wait_mode: WaitMode,
    ) -> Self {
        let wall_ns = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64);
        let epoch = (u64::from(std::process::id()) << 32) ^ wall_ns;
        let cycle = cycle.with_epoch(epoch);
        let cycles = (sc.run.duration_s * sc.control.rate_hz).round() as u64;
        let peer = Peer {
            link,
            msg: PlantState {
                param_hash: cycle.param_hash(),
                epoch,
                ..PlantState::default()
            },
            next_seq: 0,
            signal: None,
            wait_forever: std::env::var(WAIT_FOREVER_ENV).is_ok_and(|v| v == "1"),
            stale_or_unanswered: 0,
            timeout_s: sc.run.lockstep_timeout_s,
        };
        Self {
            sc,
            cycle,
            peer,
            tel: Some(tel),
            out: out.to_path_buf(),
            wait_mode,
            rt_class: None,
            cycles,
            bad_commands: 0,
            watchdog_was_tripped: false,
            watchdog_at_safe_logged: false,
        }
    }

    /// Measures and publishes state `seq` stamped `t_ns`.
    pub(super) fn publish(
        &mut self,
        seq: u64,
        t_ns: u64,
        extra_flags: u32,
    ) -> Result<(), IpcError> {
        let s = self.cycle.state(seq, t_ns, extra_flags);
        self.peer.send(&s)
    }

    /// Counts (and now and then logs) a command the coil driver refused.
    pub(super) fn note_refused(&mut self, seq: u64, e: &PlantError) {
        self.bad_commands += 1;
        if self.bad_commands == 1 || self.bad_commands.is_multiple_of(100) {
            warn!(
                seq,
                count = self.bad_commands,
                "command refused by the coil driver, holding the previous one: {e}"
            );
        }
    }

    /// Applies `cmd` to the coil at the plant's current time (after the hash check).
    pub(super) fn apply(&mut self, cmd: &DipoleCommand) -> Result<(), Stop> {
        match self.cycle.apply(cmd) {
            Err(m) => Err(Stop::ParamMismatch { fsw: m.fsw_hash }),
            Ok(Some(e)) => {
                self.note_refused(cmd.seq, &e);
                Ok(())
            }
            Ok(None) => Ok(()),
        }
    }

    pub(super) fn progress(&self, t_s: f64) {
        let mut out = io::stdout().lock();
        let _ = writeln!(
            out,
            "progress t_s={t_s} duration_s={}",
            self.sc.run.duration_s
        );
        let _ = out.flush();
    }

    pub(super) fn progress_every(n: u64) -> u64 {
        n.div_ceil(PROGRESS_LINES).max(1)
    }
}
