//! Lockstep: every state waits for the fsw's answer, so a run is the same whatever the
//! machine's speed; the plant's side of a cycle is [`PlantCycle::step`](crate::cycle::PlantCycle::step)
//! (shared with `sil bench` and the in-process tests), this file adds only the waiting.

use super::report::push_row;
use super::run::Run;
use super::stop::{End, Stop};
use crate::cycle::CycleError;
use crate::error::PlantError;
use tracing::{info, warn};

impl Run {
    pub(super) fn lockstep(&mut self) -> i32 {
        match runtime::rt::pin_lockstep_loop(runtime::rt::LoopOf::Plant) {
            Ok(Some(cpu)) => {
                info!("plant-sim lockstep loop pinned to CPU {cpu}, the fsw's to the other")
            }
            Ok(None) => {}
            Err(e) => warn!("plant-sim lockstep: loop not pinned ({e}); the kernel places it"),
        }
        let n = self.cycles;
        let every = Self::progress_every(n);
        let mut end = End::Complete;
        // The row of cycle k is written during cycle k+1's wait for the fsw's answer
        // (the fsw's step and two hops, a few microseconds): formatting it costs the
        // loop nothing, and no writer thread competes for the two cores.
        let mut pending = None;
        for k in 0..n {
            let step = (|| -> Result<Option<PlantError>, Stop> {
                if let Some(sig) = self.peer.poll_signal() {
                    return Err(Stop::Signal(sig));
                }
                let t_s = self.cycle.plant().t_ns() as f64 / 1e9;
                let (peer, tel) = (&mut self.peer, &mut self.tel);
                let done = self
                    .cycle
                    .step(k, |s| {
                        peer.send(s)?;
                        if let Some(row) = pending.take() {
                            push_row(tel, row)?;
                        }
                        peer.wait_command(k, t_s)
                    })
                    .map_err(|e| match e {
                        CycleError::Answer(stop) => stop,
                        CycleError::ParamMismatch(m) => Stop::ParamMismatch { fsw: m.fsw_hash },
                    })?;
                if let Some(e) = &done.refused {
                    self.note_refused(done.cmd.seq, e);
                }
                pending = Some(done.row);
                Ok(done.advanced.err())
            })();
            if let Some(e) = End::after(step) {
                end = e;
                break;
            }
            if (k + 1) % every == 0 || k + 1 == n {
                self.progress(self.cycle.plant().t_ns() as f64 / 1e9);
            }
        }
        // The last row (of the last cycle flown, or of the one the truth refused).
        if let Some(row) = pending.take() {
            if let Err(e) = self.push_row(row) {
                end = End::Stopped(Stop::Io(e));
            }
        }
        if n == 0 {
            self.progress(0.0);
        }
        let t_ns = self.cycle.plant().t_ns();
        self.finish(end, t_ns, true)
    }
}
