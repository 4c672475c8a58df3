//! Real-time set-up of a process's loop thread: memory locking, a prefaulted
//! stack, the scheduling class, timer slack and the CPU it runs on.
//!
//! This module owns what both processes do once, before their real-time loop
//! starts, and the record of what the kernel granted
//! ([`RtReport`], written into housekeeping.json / plant.json and
//! summary.json). Call [`prepare`] on the loop thread after every other
//! thread is started: scheduling class and affinity are per thread and are
//! inherited by threads created later, and a writer thread that may block on
//! the disk must stay SCHED_OTHER.
//!
//! - `mlockall(MCL_CURRENT | MCL_FUTURE)`: no page fault in the loop from
//!   swapped or not yet touched pages; [`STACK_PREFAULT_BYTES`] of stack are
//!   touched first so that they are resident and locked too. MCL_FUTURE only
//!   when the memlock limit is unlimited (otherwise a later mapping could
//!   fail); a refusal is noted, never fatal.
//! - [`RealtimePolicy::Fifo`]: SCHED_FIFO or an error naming the key and the
//!   kernel's reason; [`RealtimePolicy::Auto`]: SCHED_FIFO if permitted, else
//!   SCHED_OTHER and one warning line; [`RealtimePolicy::Other`]: SCHED_OTHER.
//! - `PR_SET_TIMERSLACK` 1 ns: the default 50 us slack otherwise delays every
//!   `clock_nanosleep` wake-up of a SCHED_OTHER thread.
//! - Pinning: with two or more allowed CPUs the plant takes the first and the
//!   fsw the second ([`loop_cpu`]), so neither preempts the other.
//! - The fsw's CPU is its loop's alone: both processes move their other threads
//!   (the writers, started before) to the remaining CPUs ([`others_cpus`]). A
//!   SCHED_OTHER thread inside a long write() on the loop's CPU would hold off
//!   the FIFO wake-up until the kernel reaches a preemption point.
//!
//! Lockstep takes none of that (a spinning FIFO pair can lock a 2-core machine) but
//! one thing: on exactly two allowed CPUs its loop threads go onto different CPUs
//! ([`pin_lockstep_loop`]).

use interfaces::scenario::RealtimePolicy;
use std::fmt;

/// Stack touched (and so locked) before the loop starts.
pub const STACK_PREFAULT_BYTES: usize = 256 * 1024;

/// SCHED_FIFO priority of the fsw's loop thread (above the plant: the fsw's deadline is the one measured).
pub const FSW_FIFO_PRIORITY: i32 = 50;
/// SCHED_FIFO priority of the plant's loop thread.
pub const PLANT_FIFO_PRIORITY: i32 = 40;

/// The scheduling class that actually ran.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SchedClass {
    /// SCHED_FIFO.
    Fifo,
    /// SCHED_OTHER (the default time-sharing class).
    Other,
}

impl SchedClass {
    /// `fifo` or `other` (the `realtime_policy` value of summary.json).
    pub const fn as_str(self) -> &'static str {
        match self {
            SchedClass::Fifo => "fifo",
            SchedClass::Other => "other",
        }
    }
}

impl fmt::Display for SchedClass {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// What [`prepare`] asked for and what the kernel granted.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RtReport {
    /// The scenario's `run.realtime_policy`.
    pub requested: RealtimePolicy,
    /// The class the loop thread runs in.
    pub class: SchedClass,
    /// Its SCHED_FIFO priority (0 under SCHED_OTHER).
    pub priority: i32,
    /// mlockall succeeded.
    pub memory_locked: bool,
    /// Timer slack of the loop thread, in ns (the kernel's value after the call).
    pub timer_slack_ns: u64,
    /// The CPU the loop thread is pinned to, if pinned.
    pub cpu: Option<usize>,
    /// The process's other threads moved onto `others_cpus` (0 when not moved).
    pub others_moved: usize,
    /// Where they were moved: [`others_cpus`] as it was before the loop was pinned.
    pub others_cpus: Vec<usize>,
    /// One line per thing that was not granted (empty when everything was).
    pub notes: Vec<String>,
}

impl RtReport {
    /// The report of a process that did no real-time set-up (lockstep).
    pub fn none() -> Self {
        Self {
            requested: RealtimePolicy::Auto,
            class: SchedClass::Other,
            priority: 0,
            memory_locked: false,
            timer_slack_ns: timer_slack_ns(),
            cpu: None,
            others_moved: 0,
            others_cpus: Vec::new(),
            notes: Vec::new(),
        }
    }

    /// One line for the log.
    pub fn line(&self) -> String {
        format!(
            "real time: realtime_policy = {:?} -> SCHED_{}{}, memory {}, timer slack {} ns, {}{}",
            self.requested.as_str(),
            self.class.as_str().to_uppercase(),
            if self.class == SchedClass::Fifo {
                format!(" priority {}", self.priority)
            } else {
                String::new()
            },
            if self.memory_locked {
                "locked"
            } else {
                "not locked"
            },
            self.timer_slack_ns,
            self.cpu.map_or_else(
                || "not pinned".to_string(),
                |c| format!("pinned to CPU {c}")
            ),
            match self.others_moved {
                0 => String::new(),
                n => format!(", {n} other thread(s) moved to CPUs {:?}", self.others_cpus),
            }
        )
    }
}

/// `realtime_policy = "fifo"` and the kernel refused SCHED_FIFO.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RtError {
    /// The priority asked for.
    pub priority: i32,
    /// The kernel's reason (strerror).
    pub reason: String,
}

impl fmt::Display for RtError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "run.realtime_policy = \"fifo\": the kernel refused SCHED_FIFO priority {}: {} (needs CAP_SYS_NICE or an RLIMIT_RTPRIO >= {}; realtime_policy = \"auto\" falls back to SCHED_OTHER)",
            self.priority, self.reason, self.priority
        )
    }
}

impl core::error::Error for RtError {}

/// Which process a loop belongs to (picks its priority and CPU).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoopOf {
    /// plant-sim.
    Plant,
    /// fsw.
    Fsw,
}

/// The CPU `who` is pinned to: the plant the first allowed CPU, the fsw the
/// second; `None` with fewer than two allowed CPUs (nothing to separate).
pub fn loop_cpu(who: LoopOf) -> Option<usize> {
    let cpus = allowed_cpus();
    if cpus.len() < 2 {
        return None;
    }
    Some(match who {
        LoopOf::Plant => cpus[0],
        LoopOf::Fsw => cpus[1],
    })
}

/// Where a real-time process's threads other than its loop run: every allowed CPU
/// but the two loops', or but the fsw's when that leaves none; empty with fewer
/// than two allowed CPUs (nothing to keep apart).
pub fn others_cpus() -> Vec<usize> {
    let (Some(plant), Some(fsw)) = (loop_cpu(LoopOf::Plant), loop_cpu(LoopOf::Fsw)) else {
        return Vec::new();
    };
    let cpus = allowed_cpus();
    let rest: Vec<usize> = cpus
        .iter()
        .copied()
        .filter(|&c| c != plant && c != fsw)
        .collect();
    if rest.is_empty() {
        cpus.into_iter().filter(|&c| c != fsw).collect()
    } else {
        rest
    }
}

/// Moves every thread of this process but the calling one onto `cpus`; returns how many.
fn move_other_threads(cpus: &[usize]) -> Result<usize, std::io::Error> {
    // SAFETY: gettid takes nothing and returns the calling thread's id.
    let me = unsafe { libc::gettid() };
    // SAFETY: a zeroed cpu_set_t is the empty set; CPU_SET writes inside it.
    let set = unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        for &c in cpus {
            libc::CPU_SET(c, &mut set);
        }
        set
    };
    let mut moved = 0;
    for entry in std::fs::read_dir("/proc/self/task")? {
        let Some(tid) = entry?
            .file_name()
            .to_str()
            .and_then(|s| s.parse::<libc::pid_t>().ok())
        else {
            continue;
        };
        if tid == me {
            continue;
        }
        // SAFETY: sched_setaffinity reads the set we own; a thread that has just
        // ended gives ESRCH, which is not an error here.
        if unsafe { libc::sched_setaffinity(tid, std::mem::size_of::<libc::cpu_set_t>(), &set) }
            == 0
        {
            moved += 1;
        } else {
            let e = std::io::Error::last_os_error();
            if e.raw_os_error() != Some(libc::ESRCH) {
                return Err(e);
            }
        }
    }
    Ok(moved)
}

/// Sets up the calling thread for a real-time loop (see the module docs).
/// Only `RealtimePolicy::Fifo` can fail; everything else not granted is a note.
pub fn prepare(policy: RealtimePolicy, who: LoopOf) -> Result<RtReport, RtError> {
    let priority = match who {
        LoopOf::Plant => PLANT_FIFO_PRIORITY,
        LoopOf::Fsw => FSW_FIFO_PRIORITY,
    };
    let mut notes = Vec::new();
    let (class, priority) = match policy {
        RealtimePolicy::Other => (SchedClass::Other, 0),
        RealtimePolicy::Fifo | RealtimePolicy::Auto => match set_fifo(priority) {
            Ok(()) => (SchedClass::Fifo, priority),
            Err(reason) if policy == RealtimePolicy::Fifo => {
                return Err(RtError { priority, reason })
            }
            Err(reason) => {
                notes.push(format!(
                    "SCHED_FIFO priority {priority} not permitted ({reason}): running SCHED_OTHER"
                ));
                (SchedClass::Other, 0)
            }
        },
    };
    // SAFETY: prctl(PR_SET_TIMERSLACK) takes an integer and changes only this thread's slack.
    if unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong, 0, 0, 0) } != 0 {
        notes.push(format!(
            "timer slack not set: {}",
            std::io::Error::last_os_error()
        ));
    }
    // Before the pinning below, which narrows this thread's (and so allowed_cpus's) set.
    let others = others_cpus();
    let cpu = loop_cpu(who).and_then(|c| match pin(c) {
        Ok(()) => Some(c),
        Err(e) => {
            notes.push(format!("not pinned to CPU {c}: {e}"));
            None
        }
    });
    let others_moved = if others.is_empty() {
        0
    } else {
        move_other_threads(&others).unwrap_or_else(|e| {
            notes.push(format!("other threads not moved to CPUs {others:?}: {e}"));
            0
        })
    };
    prefault_stack();
    let memory_locked = match lock_memory() {
        Ok(()) => true,
        Err(e) => {
            notes.push(format!("memory not locked (mlockall: {e})"));
            false
        }
    };
    Ok(RtReport {
        requested: policy,
        class,
        priority,
        memory_locked,
        timer_slack_ns: timer_slack_ns(),
        cpu,
        others_moved,
        others_cpus: others,
        notes,
    })
}

fn set_fifo(priority: i32) -> Result<(), String> {
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: `param` is a valid sched_param for the call; pid 0 is the calling thread.
    if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error().to_string())
    }
}

fn pin(cpu: usize) -> Result<(), std::io::Error> {
    // SAFETY: a zeroed cpu_set_t is the empty set; CPU_SET writes inside it; pid 0 is this thread.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        if libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) != 0 {
            return Err(std::io::Error::last_os_error());
        }
    }
    Ok(())
}

/// The CPUs this thread may run on, in increasing order.
pub fn allowed_cpus() -> Vec<usize> {
    // SAFETY: sched_getaffinity fills the zeroed set we own; CPU_ISSET reads inside it.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) != 0 {
            return Vec::new();
        }
        (0..libc::CPU_SETSIZE as usize)
            .filter(|&c| libc::CPU_ISSET(c, &set))
            .collect()
    }
}

fn lock_memory() -> Result<(), std::io::Error> {
    let mut lim = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: getrlimit writes into the rlimit we own.
    let unlimited = unsafe { libc::getrlimit(libc::RLIMIT_MEMLOCK, &mut lim) } == 0
        && lim.rlim_cur == libc::RLIM_INFINITY;
    let flags = if unlimited {
        libc::MCL_CURRENT | libc::MCL_FUTURE
    } else {
        libc::MCL_CURRENT
    };
    // SAFETY: mlockall takes flags only.
    if unsafe { libc::mlockall(flags) } == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

/// Touches [`STACK_PREFAULT_BYTES`] of stack so the loop never faults on it.
#[inline(never)]
fn prefault_stack() {
    let mut buf = [0u8; STACK_PREFAULT_BYTES];
    // Volatile writes, one per page, that the optimiser cannot remove.
    for i in (0..STACK_PREFAULT_BYTES).step_by(4096) {
        // SAFETY: `i` is inside `buf`.
        unsafe { core::ptr::write_volatile(buf.as_mut_ptr().add(i), 1) };
    }
    core::hint::black_box(&buf);
}

/// The calling thread's timer slack, in ns.
pub fn timer_slack_ns() -> u64 {
    // SAFETY: PR_GET_TIMERSLACK takes no pointer and returns the slack.
    let v = unsafe { libc::prctl(libc::PR_GET_TIMERSLACK, 0, 0, 0, 0) };
    u64::try_from(v).unwrap_or(0)
}

/// Lockstep: pins the calling thread (the loop; threads it starts later inherit it) to
/// [`loop_cpu`] when exactly two CPUs are allowed, and returns that CPU; `None`, and
/// nothing changed, otherwise.
///
/// Why: the kernel wakes a process on its waker's CPU when it can, so the two
/// processes of a lockstep run drift onto one CPU. Alone that costs little, but with
/// two runs on two cores each run's pair ends up sharing a CPU, where the hybrid wait's
/// spin only keeps the peer from answering: two runs at once took 1.1-1.3 s against
/// 0.4-0.55 s with each pair split (BENCHMARKS.md). On two CPUs the split is
/// balanced however many runs share them (every plant on one, every fsw on the other);
/// with more CPUs fixed CPUs would crowd two of them, so the kernel keeps the choice.
pub fn pin_lockstep_loop(who: LoopOf) -> Result<Option<usize>, std::io::Error> {
    if allowed_cpus().len() != 2 {
        return Ok(None);
    }
    match loop_cpu(who) {
        Some(cpu) => pin(cpu).map(|()| Some(cpu)),
        None => Ok(None),
    }
}

/// CLOCK_MONOTONIC in nanoseconds: the clock both processes stamp real-time states
/// with and compare them against.
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec into the valid, exclusively
    // borrowed `ts`; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    (ts.tv_sec as u64)
        .saturating_mul(1_000_000_000)
        .saturating_add(ts.tv_nsec as u64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn other_runs_other_and_sets_slack_and_says_so() {
        // On a thread of its own: scheduling and affinity are per thread.
        let r = std::thread::spawn(|| prepare(RealtimePolicy::Other, LoopOf::Fsw))
            .join()
            .unwrap()
            .expect("other never fails");
        assert_eq!(r.class, SchedClass::Other);
        assert_eq!(r.priority, 0);
        assert_eq!(r.timer_slack_ns, 1, "{r:?}");
        if allowed_cpus().len() >= 2 {
            assert!(r.cpu.is_some() || !r.notes.is_empty(), "{r:?}");
        }
        assert!(r.line().contains("SCHED_OTHER"), "{}", r.line());
    }

    #[test]
    fn auto_runs_fifo_when_permitted_else_other_with_a_note() {
        let r = std::thread::spawn(|| prepare(RealtimePolicy::Auto, LoopOf::Plant))
            .join()
            .unwrap()
            .expect("auto never fails");
        match r.class {
            SchedClass::Fifo => assert_eq!(r.priority, PLANT_FIFO_PRIORITY),
            SchedClass::Other => assert!(
                r.notes.iter().any(|n| n.contains("SCHED_FIFO")),
                "a fallback says why: {r:?}"
            ),
        }
        // A FIFO thread can always go back, so the answer for "fifo" is known from "auto".
        let fifo = std::thread::spawn(|| prepare(RealtimePolicy::Fifo, LoopOf::Plant))
            .join()
            .unwrap();
        match (r.class, fifo) {
            (SchedClass::Fifo, Ok(f)) => assert_eq!(f.class, SchedClass::Fifo),
            (SchedClass::Other, Err(e)) => {
                let m = e.to_string();
                assert!(m.contains("realtime_policy = \"fifo\""), "{m}");
            }
            (c, f) => panic!("auto ran {c:?} but fifo gave {f:?}"),
        }
    }

    #[test]
    fn the_two_loops_get_different_cpus_when_there_are_two() {
        match (loop_cpu(LoopOf::Plant), loop_cpu(LoopOf::Fsw)) {
            (Some(a), Some(b)) => assert_ne!(a, b),
            (None, None) => assert!(allowed_cpus().len() < 2),
            other => panic!("{other:?}"),
        }
    }
}
