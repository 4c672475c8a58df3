//! Service names, built from an instance id so that parallel runs never collide.
//!
//! Every run (a SIL test, a campaign case, a bench session) picks an
//! instance id; both processes build the same names from it:
//!
//! | [`Channel`]                  | service name                          | pattern       |
//! |------------------------------|---------------------------------------|---------------|
//! | [`Channel::PlantState`]      | `fluxpin/<instance>/plant_state`       | pub/sub       |
//! | [`Channel::DipoleCommand`]   | `fluxpin/<instance>/dipole_cmd`        | pub/sub       |
//! | [`Channel::Housekeeping`]    | `fluxpin/<instance>/housekeeping`      | pub/sub       |
//! | [`Channel::PlantStateEvent`] | `fluxpin/<instance>/events/plant_state` | event (plant notifies) |
//! | [`Channel::DipoleCommandEvent`] | `fluxpin/<instance>/events/dipole_cmd` | event (fsw notifies) |
//!
//! An instance id is 1 to [`INSTANCE_ID_MAX_LEN`] characters from
//! `[A-Za-z0-9_-]`. The names are built without allocation.
//!
//! ```
//! use interfaces::{Channel, InstanceIdError};
//! let name = Channel::DipoleCommand.service_name("sil-42")?;
//! assert_eq!(name.as_str(), "fluxpin/sil-42/dipole_cmd");
//! assert!(matches!(
//!     Channel::PlantState.service_name("a/b"),
//!     Err(InstanceIdError::InvalidChar { index: 1, byte: b'/' })
//! ));
//! # Ok::<(), InstanceIdError>(())
//! ```

use core::fmt;

/// Longest accepted instance id, in bytes.
pub const INSTANCE_ID_MAX_LEN: usize = 64;

/// Capacity of a [`ServiceNameBuf`], in bytes; every name built from a valid instance id fits.
pub const SERVICE_NAME_CAPACITY: usize = 128;

/// The prefix of every Fluxpin service name.
pub const SERVICE_NAME_PREFIX: &str = "fluxpin";

/// An instance id that was refused, with what was wrong.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum InstanceIdError {
    /// The id is empty.
    Empty,
    /// The id is longer than [`INSTANCE_ID_MAX_LEN`].
    TooLong {
        /// Length of the id that was given, in bytes.
        len: usize,
        /// Largest allowed length, in bytes.
        max: usize,
    },
    /// The id holds a byte outside `[A-Za-z0-9_-]`.
    InvalidChar {
        /// Byte offset of the first offending byte.
        index: usize,
        /// The offending byte (the first byte of a multi-byte character).
        byte: u8,
    },
}

impl fmt::Display for InstanceIdError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            InstanceIdError::Empty => {
                f.write_str("instance id is empty: allowed 1 to 64 characters from [A-Za-z0-9_-]")
            }
            InstanceIdError::TooLong { len, max } => write!(
                f,
                "instance id is {len} bytes long: allowed 1 to {max} characters from [A-Za-z0-9_-]"
            ),
            InstanceIdError::InvalidChar { index, byte } => {
                if byte.is_ascii_graphic() || byte == b' ' {
                    write!(
                        f,
                        "instance id has {:?} at byte {index}: allowed characters are [A-Za-z0-9_-]",
                        byte as char
                    )
                } else {
                    write!(
                        f,
                        "instance id has byte 0x{byte:02x} at byte {index}: allowed characters are [A-Za-z0-9_-]"
                    )
                }
            }
        }
    }
}

impl core::error::Error for InstanceIdError {}

/// Checks an instance id: 1 to [`INSTANCE_ID_MAX_LEN`] bytes, each from `[A-Za-z0-9_-]`.
pub fn validate_instance_id(instance: &str) -> Result<(), InstanceIdError> {
    if instance.is_empty() {
        return Err(InstanceIdError::Empty);
    }
    if instance.len() > INSTANCE_ID_MAX_LEN {
        return Err(InstanceIdError::TooLong {
            len: instance.len(),
            max: INSTANCE_ID_MAX_LEN,
        });
    }
    match instance
        .bytes()
        .position(|b| !(b.is_ascii_alphanumeric() || b == b'_' || b == b'-'))
    {
        Some(index) => Err(InstanceIdError::InvalidChar {
            index,
            byte: instance.as_bytes()[index],
        }),
        None => Ok(()),
    }
}

/// One of the services a Fluxpin instance uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Channel {
    /// Pub/sub of [`PlantState`](super::PlantState), plant -> fsw.
    PlantState,
    /// Pub/sub of [`DipoleCommand`](super::DipoleCommand), fsw -> plant.
    DipoleCommand,
    /// Pub/sub of [`Housekeeping`](super::Housekeeping), fsw -> ground.
    Housekeeping,
    /// Event service the plant notifies after each published state.
    PlantStateEvent,
    /// Event service the fsw notifies after each published command.
    DipoleCommandEvent,
    /// Pub/sub of [`GroundCommand`](super::GroundCommand), ground -> fsw.
    GroundCommand,
    /// Pub/sub of [`CommandAck`](super::CommandAck), fsw -> ground.
    CommandAck,
}

impl Channel {
    /// Every channel.
    pub const ALL: [Channel; 7] = [
        Channel::PlantState,
        Channel::DipoleCommand,
        Channel::Housekeeping,
        Channel::PlantStateEvent,
        Channel::DipoleCommandEvent,
        Channel::GroundCommand,
        Channel::CommandAck,
    ];

    /// The part of the service name after `fluxpin/<instance>/`.
    pub const fn suffix(self) -> &'static str {
        match self {
            Channel::PlantState => "plant_state",
            Channel::DipoleCommand => "dipole_cmd",
            Channel::Housekeeping => "housekeeping",
            Channel::PlantStateEvent => "events/plant_state",
            Channel::DipoleCommandEvent => "events/dipole_cmd",
            Channel::GroundCommand => "ground_cmd",
            Channel::CommandAck => "cmd_ack",
        }
    }

    /// The service name of this channel for `instance`, e.g. `fluxpin/<instance>/plant_state`.
    pub fn service_name(self, instance: &str) -> Result<ServiceNameBuf, InstanceIdError> {
        validate_instance_id(instance)?;
        let mut name = ServiceNameBuf::new();
        // Cannot overflow: prefix (7) + 2 separators + instance (<= 64) + suffix (<= 18) < 128.
        name.push(SERVICE_NAME_PREFIX);
        name.push("/");
        name.push(instance);
        name.push("/");
        name.push(self.suffix());
        Ok(name)
    }
}

/// `fluxpin/<instance>/plant_state`.
pub fn plant_state_service(instance: &str) -> Result<ServiceNameBuf, InstanceIdError> {
    Channel::PlantState.service_name(instance)
}

/// `fluxpin/<instance>/dipole_cmd`.
pub fn dipole_cmd_service(instance: &str) -> Result<ServiceNameBuf, InstanceIdError> {
    Channel::DipoleCommand.service_name(instance)
}

/// `fluxpin/<instance>/housekeeping`.
pub fn housekeeping_service(instance: &str) -> Result<ServiceNameBuf, InstanceIdError> {
    Channel::Housekeeping.service_name(instance)
}

/// `fluxpin/<instance>/events/plant_state` or `fluxpin/<instance>/events/dipole_cmd`: the event
/// service the publisher of `data` notifies (`data` is [`Channel::PlantState`] or
/// [`Channel::DipoleCommand`]; any other channel gives its own name).
pub fn events_service(instance: &str, data: Channel) -> Result<ServiceNameBuf, InstanceIdError> {
    match data {
        Channel::PlantState => Channel::PlantStateEvent.service_name(instance),
        Channel::DipoleCommand => Channel::DipoleCommandEvent.service_name(instance),
        other => other.service_name(instance),
    }
}

/// A service name in a fixed buffer (no allocation), always valid UTF-8.
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct ServiceNameBuf {
    buf: [u8; SERVICE_NAME_CAPACITY],
    len: usize,
}

impl ServiceNameBuf {
    const fn new() -> Self {
        Self {
            buf: [0; SERVICE_NAME_CAPACITY],
            len: 0,
        }
    }

    /// Appends as much of `s` as fits; callers guarantee it fits.
    fn push(&mut self, s: &str) {
        let n = s.len().min(SERVICE_NAME_CAPACITY - self.len);
        self.buf[self.len..self.len + n].copy_from_slice(&s.as_bytes()[..n]);
        self.len += n;
    }

    /// The name as a string slice.
    pub fn as_str(&self) -> &str {
        // Only ASCII from validated ids and constant ASCII suffixes is ever pushed.
        core::str::from_utf8(&self.buf[..self.len]).unwrap_or("")
    }
}

impl AsRef<str> for ServiceNameBuf {
    fn as_ref(&self) -> &str {
        self.as_str()
    }
}

impl fmt::Display for ServiceNameBuf {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl fmt::Debug for ServiceNameBuf {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Debug::fmt(self.as_str(), f)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_for_every_channel() {
        let want = [
            "fluxpin/run_1/plant_state",
            "fluxpin/run_1/dipole_cmd",
            "fluxpin/run_1/housekeeping",
            "fluxpin/run_1/events/plant_state",
            "fluxpin/run_1/events/dipole_cmd",
        ];
        for (c, w) in Channel::ALL.iter().zip(want) {
            assert_eq!(c.service_name("run_1").map(|n| n.to_string()), Ok(w.into()));
        }
        assert_eq!(
            events_service("x", Channel::DipoleCommand).map(|n| n.to_string()),
            Ok("fluxpin/x/events/dipole_cmd".into())
        );
    }

    #[test]
    fn longest_instance_fits() {
        let id = "a".repeat(INSTANCE_ID_MAX_LEN);
        for c in Channel::ALL {
            let n = c.service_name(&id).unwrap();
            assert!(n.as_str().ends_with(c.suffix()));
            assert!(n.as_str().contains(&id));
        }
    }

    #[test]
    fn refuses_bad_ids() {
        assert_eq!(validate_instance_id(""), Err(InstanceIdError::Empty));
        let long = "a".repeat(INSTANCE_ID_MAX_LEN + 1);
        assert_eq!(
            validate_instance_id(&long),
            Err(InstanceIdError::TooLong { len: 65, max: 64 })
        );
        for (id, index, byte) in [
            ("a/b", 1, b'/'),
            ("a b", 1, b' '),
            ("..", 0, b'.'),
            ("ok\n", 2, b'\n'),
            ("é", 0, 0xc3),
        ] {
            assert_eq!(
                validate_instance_id(id),
                Err(InstanceIdError::InvalidChar { index, byte }),
                "{id:?}"
            );
        }
        assert_eq!(validate_instance_id("Az09_-"), Ok(()));
        let msg = validate_instance_id("a/b").unwrap_err().to_string();
        assert!(msg.contains("'/'") && msg.contains("byte 1"), "{msg}");
    }
}
