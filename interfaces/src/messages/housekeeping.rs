//! [`Housekeeping`]: the FSW's counters and timing, fsw -> ground.
//!
//! Housekeeping holds wall-clock measurements (step times, overruns), so it
//! is never part of the reproducible telemetry.

use core::fmt;

#[cfg(feature = "ipc")]
use iceoryx2::prelude::ZeroCopySend;

use super::fsw_mode::{FswMode, UnknownModeError};

/// Why the FSW refused a [`PlantState`](super::PlantState).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RejectReason {
    /// No fresh state this cycle.
    Stale,
    /// Same `seq` as a state already used.
    Duplicate,
    /// `seq` lower than the last state used.
    OutOfOrder,
    /// A NaN or infinite field.
    NonFinite,
    /// The spheres would be in contact (surface separation s <= 0).
    Contact,
    /// Surface separation beyond the model's `s_max_m`.
    BeyondSMax,
    /// Time stamp ahead of the FSW's clock.
    FutureTime,
    /// Time stamp from the far past (older than the FSW accepts).
    PastTime,
    /// Built for another formation parameter set (hash mismatch).
    ParamMismatch,
    /// `seq` jumped forward by more than one sample (lockstep).
    SeqJump,
}

impl RejectReason {
    /// Every reason, in the order of the [`RejectCounts`] fields.
    pub const ALL: [RejectReason; 10] = [
        RejectReason::Stale,
        RejectReason::Duplicate,
        RejectReason::OutOfOrder,
        RejectReason::NonFinite,
        RejectReason::Contact,
        RejectReason::BeyondSMax,
        RejectReason::FutureTime,
        RejectReason::PastTime,
        RejectReason::ParamMismatch,
        RejectReason::SeqJump,
    ];

    /// The snake-case name used in telemetry and logs, e.g. `beyond_s_max`.
    pub const fn as_str(self) -> &'static str {
        match self {
            RejectReason::Stale => "stale",
            RejectReason::Duplicate => "duplicate",
            RejectReason::OutOfOrder => "out_of_order",
            RejectReason::NonFinite => "non_finite",
            RejectReason::Contact => "contact",
            RejectReason::BeyondSMax => "beyond_s_max",
            RejectReason::FutureTime => "future_time",
            RejectReason::PastTime => "past_time",
            RejectReason::ParamMismatch => "param_mismatch",
            RejectReason::SeqJump => "seq_jump",
        }
    }
}

impl fmt::Display for RejectReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Number of rejected states per [`RejectReason`], each a count since FSW start.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend))]
#[cfg_attr(feature = "ipc", type_name("fluxpin::RejectCountsV2"))]
#[repr(C)]
pub struct RejectCounts {
    /// States refused as stale.
    pub stale: u64,
    /// States refused as duplicates.
    pub duplicate: u64,
    /// States refused as out of order.
    pub out_of_order: u64,
    /// States refused for a non-finite field.
    pub non_finite: u64,
    /// States refused because the spheres would be in contact.
    pub contact: u64,
    /// States refused for a separation beyond `s_max_m`.
    pub beyond_s_max: u64,
    /// States refused for a time stamp in the future.
    pub future_time: u64,
    /// States refused for a time stamp in the past.
    pub past_time: u64,
    /// States refused as built for another parameter set.
    pub param_mismatch: u64,
    /// States refused for a forward jump of the sequence counter.
    pub seq_jump: u64,
}

const _: () = assert!(core::mem::size_of::<RejectCounts>() == 80);

impl RejectCounts {
    /// The count for `reason`.
    pub const fn get(&self, reason: RejectReason) -> u64 {
        match reason {
            RejectReason::Stale => self.stale,
            RejectReason::Duplicate => self.duplicate,
            RejectReason::OutOfOrder => self.out_of_order,
            RejectReason::NonFinite => self.non_finite,
            RejectReason::Contact => self.contact,
            RejectReason::BeyondSMax => self.beyond_s_max,
            RejectReason::FutureTime => self.future_time,
            RejectReason::PastTime => self.past_time,
            RejectReason::ParamMismatch => self.param_mismatch,
            RejectReason::SeqJump => self.seq_jump,
        }
    }

    /// Adds one to the count for `reason` (saturating, never wraps).
    pub fn increment(&mut self, reason: RejectReason) {
        let c = match reason {
            RejectReason::Stale => &mut self.stale,
            RejectReason::Duplicate => &mut self.duplicate,
            RejectReason::OutOfOrder => &mut self.out_of_order,
            RejectReason::NonFinite => &mut self.non_finite,
            RejectReason::Contact => &mut self.contact,
            RejectReason::BeyondSMax => &mut self.beyond_s_max,
            RejectReason::FutureTime => &mut self.future_time,
            RejectReason::PastTime => &mut self.past_time,
            RejectReason::ParamMismatch => &mut self.param_mismatch,
            RejectReason::SeqJump => &mut self.seq_jump,
        };
        *c = c.saturating_add(1);
    }

    /// All rejects, whatever the reason (saturating).
    pub fn total(&self) -> u64 {
        RejectReason::ALL
            .iter()
            .fold(0u64, |acc, r| acc.saturating_add(self.get(*r)))
    }
}

/// FSW housekeeping, published once per housekeeping period.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend))]
#[cfg_attr(feature = "ipc", type_name("fluxpin::HousekeepingV2"))]
#[repr(C)]
pub struct Housekeeping {
    /// FSW time of this report, in nanoseconds (simulated in lockstep, the FSW clock in real time).
    pub t_ns: u64,
    /// Control cycles run since start.
    pub cycles: u64,
    /// Dipole commands published since start.
    pub commands_sent: u64,
    /// Rejected states, by reason.
    pub rejects: RejectCounts,
    /// Mode changes since start.
    pub mode_changes: u64,
    /// Consecutive cycles without a good state, now.
    pub consecutive_bad: u64,
    /// Longest execution time of one control step since start, in nanoseconds.
    pub worst_step_ns: u64,
    /// Execution time of the last control step, in nanoseconds.
    pub last_step_ns: u64,
    /// Cycles whose deadline was missed since start (real time only).
    pub overruns: u64,
    /// Target separation rho the controller regulates to, in metres.
    pub rho_target_m: f64,
    /// [`FormationParams::hash`](crate::FormationParams::hash) of the formation the FSW designed its gains for.
    pub param_hash: u64,
    /// The FSW mode as its wire value (see [`FswMode`]); read it with [`Housekeeping::mode`].
    pub mode: u32,
    /// Explicit padding to an 8-byte multiple; always 0.
    pub _reserved: u32,
}

const _: () = assert!(core::mem::size_of::<Housekeeping>() == 168);
const _: () = assert!(core::mem::align_of::<Housekeeping>() == 8);

impl Housekeeping {
    /// The mode, or the unknown wire value that was received.
    pub fn mode(&self) -> Result<FswMode, UnknownModeError> {
        FswMode::try_from(self.mode)
    }

    /// Sets the mode field from `mode`.
    pub fn set_mode(&mut self, mode: FswMode) {
        self.mode = mode.as_u32();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reject_counts_by_reason() {
        let mut r = RejectCounts::default();
        for (i, reason) in RejectReason::ALL.iter().enumerate() {
            for _ in 0..=i {
                r.increment(*reason);
            }
        }
        for (i, reason) in RejectReason::ALL.iter().enumerate() {
            assert_eq!(r.get(*reason), i as u64 + 1, "{reason}");
        }
        assert_eq!(r.total(), 55);
        r.stale = u64::MAX;
        r.increment(RejectReason::Stale);
        assert_eq!(r.stale, u64::MAX);
        assert_eq!(r.total(), u64::MAX);
    }
}
