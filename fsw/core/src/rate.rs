//! Rate-group health: one cycle judged against its budget, the one rule every runner takes.
//!
//! This module owns when a cycle counts as an overrun and which deadline a late loop
//! goes on at. The Linux fsw's real-time loop judges a cycle by the wall clock (from its
//! deadline to its end); the board, which flies lockstep and has no wall deadline, judges
//! its measured step at the MCU's clock (the step's instructions at one a cycle: a lower
//! bound of the time a real part takes) against the same budget, the control period. So
//! both say "overrun" for the same reason: the cycle ended more than a period after it
//! was due to start.
//!
//! ```
//! use fsw_core::rate::{cycles_to_ns, judge, Overrun};
//! // 2 800 instructions at 168 MHz: 16.6 us of a 100 ms period.
//! let step_ns = cycles_to_ns(2_800, 168_000_000);
//! assert_eq!(step_ns, 16_667);
//! assert_eq!(judge(0, step_ns, 100_000_000), None);
//! // The same step at 20 kHz takes 140 ms: an overrun of its 100 ms budget.
//! let slow_ns = cycles_to_ns(2_800, 20_000);
//! assert_eq!(
//!     judge(0, slow_ns, 100_000_000),
//!     Some(Overrun { took_ns: 140_000_000, budget_ns: 100_000_000 })
//! );
//! ```

/// A cycle that took longer than its budget.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Overrun {
    /// From the cycle's deadline (its start, for a board paced by its tick) to its end, in ns.
    pub took_ns: u64,
    /// The budget it was judged against (the control period), in ns.
    pub budget_ns: u64,
}

/// Judges a cycle due at `deadline_ns` that ended at `done_ns` (one clock, in ns) against
/// `budget_ns`: an overrun when it ended more than the budget after its deadline. Ending
/// exactly on the budget is in time (the next cycle can still start on its deadline).
pub fn judge(deadline_ns: u64, done_ns: u64, budget_ns: u64) -> Option<Overrun> {
    let took_ns = done_ns.saturating_sub(deadline_ns);
    (took_ns > budget_ns).then_some(Overrun { took_ns, budget_ns })
}

/// Real time: the index of the deadline after cycle `k` (deadlines at `t0_ns + i *
/// period_ns`) that ended at `done_ns`. `k + 1` while that one is still ahead; else the
/// first one not yet passed, so that a stall skips the deadlines it missed (counted by
/// the caller) instead of running them back to back on the same state, as cyclictest
/// skips them too.
pub fn next_deadline(k: u64, t0_ns: u64, period_ns: u64, done_ns: u64) -> u64 {
    done_ns
        .saturating_sub(t0_ns)
        .div_ceil(period_ns.max(1))
        .max(k + 1)
}

/// `cycles` of a clock of `clock_hz` as ns, rounded up (a step is never judged shorter
/// than it was); saturates at `u64::MAX`, and a clock of 0 Hz (never configured: the
/// scenario's range refuses it) makes every step endless, so it is never silently in time.
pub fn cycles_to_ns(cycles: u64, clock_hz: u64) -> u64 {
    if clock_hz == 0 {
        return u64::MAX;
    }
    let ns = (u128::from(cycles) * 1_000_000_000).div_ceil(u128::from(clock_hz));
    u64::try_from(ns).unwrap_or(u64::MAX)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cycle_ending_on_its_budget_is_in_time_one_ns_later_is_an_overrun() {
        assert_eq!(judge(1_000, 1_100, 100), None);
        assert_eq!(
            judge(1_000, 1_101, 100),
            Some(Overrun {
                took_ns: 101,
                budget_ns: 100
            })
        );
        // A clock read before the deadline (it cannot happen, but must not wrap).
        assert_eq!(judge(1_000, 900, 100), None);
    }

    #[test]
    fn cycles_convert_at_the_clock_rounding_up_and_saturating() {
        assert_eq!(cycles_to_ns(168, 168_000_000), 1_000);
        assert_eq!(cycles_to_ns(1, 168_000_000), 6, "5.95 ns rounds up");
        assert_eq!(cycles_to_ns(0, 168_000_000), 0);
        assert_eq!(cycles_to_ns(u64::MAX, 1), u64::MAX);
        assert_eq!(cycles_to_ns(5, 0), u64::MAX);
    }

    #[test]
    fn a_stall_skips_the_deadlines_it_passed_and_no_other() {
        // Deadlines at 1000 + 100 i; cycle 3's deadline is 1300.
        let next = |done| next_deadline(3, 1000, 100, done);
        assert_eq!(next(1350), 4, "in time: the next deadline");
        assert_eq!(
            next(1400),
            4,
            "ending on deadline 4 itself: run it, late by 0"
        );
        assert_eq!(next(1401), 5, "1 ns past it: deadline 4 is skipped");
        assert_eq!(next(1650), 7, "3.5 periods: 4, 5 and 6 skipped");
        assert_eq!(next(1750), 8);
        assert_eq!(next(0), 4, "a clock before t0 never goes back");
        assert_eq!(
            next_deadline(0, 5, 0, 10),
            5,
            "a zero period divides by 1 ns"
        );
    }
}
