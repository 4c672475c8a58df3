//! The flight-software mode, as carried in [`DipoleCommand::mode`](super::DipoleCommand::mode)
//! and [`Housekeeping::mode`](super::Housekeeping::mode).

use core::fmt;

/// The mode the FSW is in when it sends a command.
///
/// On the wire the mode is a `u32` (an enum with an out-of-range
/// discriminant would be undefined behaviour); convert with
/// [`FswMode::try_from`] and refuse unknown values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[repr(u32)]
pub enum FswMode {
    /// Not yet regulating: waiting for a first good state; commands the nominal dipole.
    #[default]
    Standby = 0,
    /// Closed-loop LQR regulation (Eq. 10).
    Regulate = 1,
    /// Too many bad states: commands the nominal dipole `mu_bar` (the near equilibrium is passively stable).
    SafeHold = 2,
}

impl FswMode {
    /// Every mode, in discriminant order.
    pub const ALL: [FswMode; 3] = [FswMode::Standby, FswMode::Regulate, FswMode::SafeHold];

    /// The lower-case name used in telemetry and logs: `standby`, `regulate`, `safehold`.
    pub const fn as_str(self) -> &'static str {
        match self {
            FswMode::Standby => "standby",
            FswMode::Regulate => "regulate",
            FswMode::SafeHold => "safehold",
        }
    }

    /// The wire value of this mode.
    pub const fn as_u32(self) -> u32 {
        self as u32
    }
}

impl fmt::Display for FswMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl From<FswMode> for u32 {
    fn from(mode: FswMode) -> u32 {
        mode as u32
    }
}

/// A wire value that names no [`FswMode`]; carries the value that was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UnknownModeError {
    /// The value that was received.
    pub value: u32,
}

impl fmt::Display for UnknownModeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "unknown fsw mode {}: allowed 0 (standby), 1 (regulate), 2 (safehold)",
            self.value
        )
    }
}

impl core::error::Error for UnknownModeError {}

impl TryFrom<u32> for FswMode {
    type Error = UnknownModeError;

    fn try_from(value: u32) -> Result<Self, Self::Error> {
        match value {
            0 => Ok(FswMode::Standby),
            1 => Ok(FswMode::Regulate),
            2 => Ok(FswMode::SafeHold),
            _ => Err(UnknownModeError { value }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_every_mode() {
        for mode in FswMode::ALL {
            assert_eq!(FswMode::try_from(u32::from(mode)), Ok(mode));
        }
        assert_eq!(FswMode::Standby.as_str(), "standby");
        assert_eq!(FswMode::Regulate.as_str(), "regulate");
        assert_eq!(FswMode::SafeHold.as_str(), "safehold");
    }

    #[test]
    fn rejects_unknown_values() {
        for value in [3, 4, 17, 255, 0x8000_0000, u32::MAX] {
            assert_eq!(FswMode::try_from(value), Err(UnknownModeError { value }));
        }
    }
}
