//! The one launcher: every child process of Fluxpin (plant-sim, fsw, a firmware
//! under an emulator, a bridge, a bench peer) is started here, and a plant-sim/fsw
//! pair is run, watched and stopped here, by `sil run`, the campaign, `sil bench`
//! and the SIL tests alike.
//!
//! This module owns how a process is started ([`Program`], [`spawn`]), how one is
//! watched and stopped ([`GroupChild`]), the rules of a pair ([`Pair`], [`run_pair`]),
//! and `sil`'s own SIGINT/SIGTERM flag.
//!
//! Every child runs in its own process group (so a terminal's Ctrl-C reaches
//! only `sil`, which then stops the children in order) and, on Linux, with
//! `PR_SET_PDEATHSIG = SIGTERM` (so even a SIGKILLed `sil` leaves nothing
//! behind; the signal follows the death of the thread that spawned the child,
//! which is why each pair is spawned and waited on by one thread). Stopping a
//! child signals its whole group, which also ends any helper processes it started.
//!
//! The rules of a pair:
//! - plant-sim exits 0: the run is complete; fsw gets `grace` to exit by
//!   itself, then SIGTERM, then SIGKILL after another `grace`.
//! - plant-sim exits otherwise: plant-sim died; fsw is stopped.
//! - fsw (or a helper) exits non-zero or by a signal before plant-sim is done:
//!   it died; plant-sim is stopped. fsw exiting 0 first is allowed if plant-sim
//!   follows with 0 within `grace` (the two see the end of run at slightly
//!   different moments); otherwise fsw died (ended early).
//! - Still running after the pair's `timeout`: both are stopped (a timeout).
//! - SIGINT or SIGTERM to `sil` (when the pair is [`Pair::interruptible`]):
//!   both are stopped (SIGTERM, then SIGKILL).
//!
//! ```no_run
//! use fluxpin_deploy::launcher::launch::{run_pair, Outcome, Pair, Program};
//! use fluxpin_deploy::launcher::programs::Child;
//! use interfaces::ChildArgs;
//! let args = ChildArgs::new("far.toml", "sil-1", "out/far");
//! let pair = Pair::new(
//!     Program::child(Child::PlantSim, "target/release/plant-sim".as_ref(), &args),
//!     Program::child(Child::Fsw, "target/release/fsw".as_ref(), &args),
//! );
//! assert_eq!(run_pair(&pair).outcome, Outcome::Completed);
//! ```

mod child;
mod exit;
mod pair;
mod program;
mod signals;

pub use child::GroupChild;
pub use exit::{describe, exit_code};
pub use pair::{run_pair, Outcome, Pair, Record, Who};
pub use program::{spawn, LaunchError, Output, Program, Sched};
pub use signals::{install_signal_handlers, pending_signal};

use std::time::Duration;

/// How often `sil run`'s supervisor looks at the children, by default.
pub const DEFAULT_POLL: Duration = Duration::from_millis(10);

/// How often the supervisor looks once the plant has reported its last progress
/// line (the run is over, the exits are due): a run's end is then seen within a
/// millisecond instead of a whole [`DEFAULT_POLL`] late.
pub const FINAL_POLL: Duration = Duration::from_millis(1);
/// The default grace period between end of run / SIGTERM and the next step.
pub const DEFAULT_GRACE: Duration = Duration::from_secs(5);

#[cfg(test)]
mod tests {
    use super::*;

    fn sh(name: &str, script: &str) -> Program {
        Program::new(name, "/bin/sh").args(["-c", script])
    }

    fn pair(plant: &str, fsw: &str) -> Pair {
        let mut p = Pair::new(sh("plant-sim", plant), sh("fsw", fsw));
        p.grace = Duration::from_millis(300);
        p.interruptible = false;
        p
    }

    #[test]
    fn a_completed_pair() {
        let r = run_pair(&pair("exit 0", "sleep 0.05; exit 0"));
        assert_eq!(r.outcome, Outcome::Completed);
        assert_eq!((r.plant_exit, r.fsw_exit), (Some(0), Some(0)));
        assert!(!r.fsw_stopped_by_sil);
    }

    #[test]
    fn a_lingering_fsw_is_stopped_after_the_grace() {
        let r = run_pair(&pair("exit 0", "sleep 30"));
        assert_eq!(r.outcome, Outcome::Completed);
        assert!(r.fsw_stopped_by_sil);
        assert_eq!(r.fsw_exit, Some(-libc::SIGTERM));
        assert!(r.wall_s < 5.0, "{}", r.wall_s);
    }

    #[test]
    fn who_died_and_how() {
        let r = run_pair(&pair("sleep 30", "exit 3"));
        assert_eq!(
            r.outcome,
            Outcome::Died {
                who: Who::Fsw,
                name: "fsw".into(),
                how: "exited with code 3".into()
            }
        );
        assert_eq!(r.plant_exit, Some(-libc::SIGTERM));
        let r = run_pair(&pair("kill -9 $$", "sleep 30"));
        assert!(
            matches!(&r.outcome, Outcome::Died { who: Who::Plant, how, .. } if how.contains("SIGKILL")),
            "{:?}",
            r.outcome
        );
        let r = run_pair(&pair("sleep 30", "exit 0"));
        assert!(
            matches!(&r.outcome, Outcome::Died { who: Who::Fsw, how, .. } if how.contains("before plant-sim finished")),
            "{:?}",
            r.outcome
        );
    }

    #[test]
    fn a_timeout_stops_both_and_their_groups() {
        let dir = tempfile::tempdir().unwrap();
        let pidfile = dir.path().join("grandchild.pid");
        // The fsw leaves a grandchild in its group: stopping the group ends it too.
        let mut p = pair(
            "sleep 30",
            &format!("sleep 30 & echo $! > {}; wait", pidfile.display()),
        );
        p.timeout = Some(Duration::from_millis(300));
        let r = run_pair(&p);
        assert_eq!(r.outcome, Outcome::Timeout { after_s: 0.3 });
        let pid: i32 = std::fs::read_to_string(&pidfile)
            .unwrap()
            .trim()
            .parse()
            .unwrap();
        std::thread::sleep(Duration::from_millis(100));
        // Gone, or a zombie waiting for a reaper (in a container PID 1 may not reap).
        let state = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
        let alive = state
            .rsplit(')')
            .next()
            .and_then(|r| r.split_whitespace().next())
            .is_some_and(|st| st != "Z" && st != "X");
        assert!(!alive, "grandchild {pid} outlived its group: {state}");
    }

    #[test]
    fn spawn_failure_and_progress_lines() {
        // A plant that would run on: the launcher must stop it (SIGTERM) when the fsw
        // cannot start. (A plant that exits at once races the stop: 0 or -15.)
        let mut p = pair("sleep 30", "exit 0");
        p.fsw.exe = "/nonexistent/fsw".into();
        let r = run_pair(&p);
        assert!(
            matches!(&r.outcome, Outcome::SpawnFailed { who: Who::Fsw, error, .. } if error.contains("/nonexistent/fsw")),
            "{:?}",
            r.outcome
        );
        assert_eq!(r.plant_exit, Some(-libc::SIGTERM));
        assert!(r.wall_s < 5.0, "plant stopped after {} s", r.wall_s);

        let dir = tempfile::tempdir().unwrap();
        let log = dir.path().join("plant-sim.log");
        let mut p = pair(
            "echo hello; echo progress t_s=1 duration_s=2; echo progress t_s=2 duration_s=2",
            "exit 0",
        );
        p.plant.stderr = Output::Log(log.clone());
        p.progress = Some("test".into());
        let r = run_pair(&p);
        assert_eq!(r.outcome, Outcome::Completed);
        assert_eq!(r.progress_lines, 2);
        assert_eq!((r.last_t_s, r.duration_s), (Some(2.0), Some(2.0)));
        assert_eq!(std::fs::read_to_string(&log).unwrap(), "hello\n");
    }

    #[test]
    fn a_dying_helper_fails_the_run() {
        let mut p = pair("sleep 30", "sleep 30");
        p.helpers.push(sh("bridge", "exit 4"));
        let r = run_pair(&p);
        assert_eq!(
            r.outcome,
            Outcome::Died {
                who: Who::Helper(0),
                name: "bridge".into(),
                how: "exited with code 4".into()
            }
        );
    }
}
