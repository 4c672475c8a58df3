//! [`DipoleCommand`]: the commanded flux-pinning dipole, fsw -> plant.

#[cfg(feature = "ipc")]
use iceoryx2::prelude::ZeroCopySend;

use super::fsw_mode::{FswMode, UnknownModeError};
use super::plant_state::PlantState;

/// The flux-pinning dipole the FSW commands, in answer to one [`PlantState`].
///
/// Field order differs from the order in the design note (`param_hash`
/// before `mode`) so that `repr(C)` needs no hidden padding.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend))]
#[cfg_attr(feature = "ipc", type_name("fluxpin::DipoleCommandV1"))]
#[repr(C)]
pub struct DipoleCommand {
    /// The [`PlantState::seq`] this command answers.
    pub seq: u64,
    /// Time of the state this command answers (lockstep) or of the FSW tick (real time), in nanoseconds.
    pub t_ns: u64,
    /// Commanded flux-pinning dipole mu_FP, in A m^2.
    pub mu_fp_am2: f64,
    /// [`FormationParams::hash`](crate::FormationParams::hash) of the formation the FSW designed its gains for.
    pub param_hash: u64,
    /// The FSW mode as its wire value (see [`FswMode`]); read it with [`DipoleCommand::mode`].
    pub mode: u32,
    /// Status bits, see the `FLAG_*` constants; unknown bits must be ignored.
    pub flags: u32,
}

const _: () = assert!(core::mem::size_of::<DipoleCommand>() == 40);
const _: () = assert!(core::mem::align_of::<DipoleCommand>() == 8);

impl DipoleCommand {
    /// Bit 0: the state this command answers was rejected; the dipole is a hold value, not a control law output.
    pub const FLAG_STATE_REJECTED: u32 = 1 << 0;
    /// Bit 1: the FSW runs in lockstep.
    pub const FLAG_LOCKSTEP: u32 = 1 << 1;
    /// Bit 2: the control law output was clipped to the dipole limits.
    pub const FLAG_SATURATED: u32 = 1 << 2;

    /// A command answering `state` (same `seq` and `t_ns`) with the dipole `mu_fp_am2` in `mode`; `param_hash` and `flags` are 0.
    pub const fn answering(state: &PlantState, mu_fp_am2: f64, mode: FswMode) -> Self {
        Self {
            seq: state.seq,
            t_ns: state.t_ns,
            mu_fp_am2,
            param_hash: 0,
            mode: mode.as_u32(),
            flags: 0,
        }
    }

    /// The mode, or the unknown wire value that was received.
    pub fn mode(&self) -> Result<FswMode, UnknownModeError> {
        FswMode::try_from(self.mode)
    }

    /// Sets the mode field from `mode`.
    pub fn set_mode(&mut self, mode: FswMode) {
        self.mode = mode.as_u32();
    }

    /// True when every bit of `flag` is set in [`flags`](Self::flags).
    pub const fn has_flag(&self, flag: u32) -> bool {
        self.flags & flag == flag
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn answering_copies_seq_and_time() {
        let s = PlantState {
            seq: 42,
            t_ns: 4_200_000_000,
            ..PlantState::default()
        };
        let c = DipoleCommand::answering(&s, 0.25, FswMode::SafeHold);
        assert_eq!((c.seq, c.t_ns, c.mu_fp_am2), (42, 4_200_000_000, 0.25));
        assert_eq!(c.mode(), Ok(FswMode::SafeHold));
        let bad = DipoleCommand { mode: 9, ..c };
        assert_eq!(bad.mode(), Err(UnknownModeError { value: 9 }));
    }
}
