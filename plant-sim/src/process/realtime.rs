//! Real time: the plant ticks on absolute deadlines and never waits for the fsw, so a
//! silent fsw is the coil watchdog's business (logged here), not the loop's.

use std::time::{Duration, Instant};

use interfaces::{DipoleCommand, PlantState};
use runtime::ipc::IpcError;
use tracing::{error, info, warn};

use super::run::Run;
use super::stop::{End, Stop};
use super::{EXIT_CONFIG, SIGNAL_POLL};
use crate::error::PlantError;

pub use runtime::rt::monotonic_ns;

impl Run {
    pub(super) fn realtime(&mut self) -> i32 {
        // After the telemetry writer thread started: it stays SCHED_OTHER and unpinned
        // (class and affinity are per thread), so a slow disk never holds a FIFO core.
        match runtime::rt::prepare(self.sc.run.realtime_policy, runtime::rt::LoopOf::Plant) {
            Ok(r) => {
                info!("plant-sim {}", r.line());
                for n in &r.notes {
                    warn!("plant-sim real time: {n}");
                }
                self.rt_class = Some(r.class.as_str());
            }
            Err(e) => {
                error!("{e}");
                eprintln!("plant-sim: {e}");
                return EXIT_CONFIG;
            }
        }
        let tick_ns = ((1e9 / self.sc.plant.sensor_rate_hz).round() as u64).max(1);
        let ticks = (self.sc.run.duration_s * self.sc.plant.sensor_rate_hz).round() as u64;
        let every = Self::progress_every(ticks);
        let start = Instant::now();
        let mut next_row_ns = 0u64;
        let mut last_cmd: Option<DipoleCommand> = None;
        let mut commands: u64 = 0;
        let mut end = End::Complete;
        for j in 0..=ticks {
            let t_sim = j * tick_ns;
            let deadline = start + Duration::from_nanos(t_sim);
            let step = (|| -> Result<Option<PlantError>, Stop> {
                loop {
                    if let Some(sig) = self.peer.poll_signal() {
                        return Err(Stop::Signal(sig));
                    }
                    let now = Instant::now();
                    if now >= deadline {
                        break;
                    }
                    std::thread::sleep((deadline - now).min(SIGNAL_POLL));
                }
                if let Err(e) = self.cycle.plant_mut().advance_to(t_sim) {
                    return Ok(Some(e));
                }
                self.log_watchdog();
                match self.peer.link.try_recv_latest() {
                    Ok(Some(c)) => {
                        self.apply(&c)?;
                        last_cmd = Some(c);
                        commands += 1;
                    }
                    Ok(None) | Err(IpcError::Interrupted { .. }) => {}
                    Err(e) => return Err(Stop::Ipc(e)),
                }
                if t_sim >= next_row_ns {
                    let row = self.cycle.row(j, last_cmd.as_ref());
                    self.push_row(row)?;
                    let period_ns = self.cycle.period_ns();
                    while next_row_ns <= t_sim {
                        next_row_ns += period_ns;
                    }
                }
                let end_flag = if j == ticks {
                    PlantState::FLAG_END_OF_RUN
                } else {
                    0
                };
                self.publish(j, monotonic_ns(), end_flag)?;
                Ok(None)
            })();
            if let Some(e) = End::after(step) {
                end = e;
                break;
            }
            if j % every == 0 || j == ticks {
                self.progress(t_sim as f64 / 1e9);
            }
        }
        info!(commands, "real-time run: commands received");
        // A complete run's last tick already carried FLAG_END_OF_RUN.
        let publish_end = !matches!(end, End::Complete);
        self.finish(end, monotonic_ns(), publish_end)
    }

    fn log_watchdog(&mut self) {
        let coil = self.cycle.plant().coil();
        let tripped = coil.watchdog_tripped();
        let t_s = self.cycle.plant().t_ns() as f64 / 1e9;
        if tripped != self.watchdog_was_tripped {
            if tripped {
                warn!(
                    "coil watchdog tripped at t = {t_s} s (exact trip {} s): no command since t = {} s, timeout {} s; ramping from {} to the safe dipole {} A m^2 at {} A m^2/s",
                    coil.watchdog_trip_ns() as f64 / 1e9,
                    coil.last_command_ns() as f64 / 1e9,
                    self.sc.coil.watchdog_timeout_s,
                    coil.commanded_am2(),
                    coil.safe_dipole_am2(),
                    self.sc.coil.watchdog_ramp_am2_s
                );
            } else {
                info!("coil watchdog cleared at t = {t_s} s: commands again");
            }
            self.watchdog_was_tripped = tripped;
            self.watchdog_at_safe_logged = false;
        }
        if tripped && !self.watchdog_at_safe_logged && coil.at_safe_dipole() {
            info!(
                "coil at the safe dipole {} A m^2 at t = {t_s} s",
                coil.safe_dipole_am2()
            );
            self.watchdog_at_safe_logged = true;
        }
    }
}
