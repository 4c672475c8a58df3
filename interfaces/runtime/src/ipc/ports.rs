//! Concrete ports of the project's service ([`IpcService`]) for the housekeeping and
//! ground services: a publisher or a subscriber of one message type on one instance.
//!
//! Why they are types of their own rather than iceoryx2's `Publisher<S, T, ()>`: opening
//! a service and a port instantiates iceoryx2's service-generic code (with the TOML
//! (de)serialization of its static configs), and every crate that instantiates it
//! compiles it again at the full optimization level. These types are non-generic, so it is
//! compiled once, here, and their `Drop` drops the port in this crate too (as
//! [`super::PlantLink`] and [`super::FswLink`] do for the link).

use core::mem::ManuallyDrop;

use iceoryx2::node::Node;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;

use super::services::{
    housekeeping_publisher, housekeeping_subscriber, open_dipole_cmd, open_pubsub, subscriber,
};
use super::{IpcError, IpcService};
use interfaces::messages::{Channel, CommandAck, DipoleCommand, GroundCommand, Housekeeping};

/// Why a port did not open: its service (the link's error) or the port itself (iceoryx2's
/// reason, as text).
#[derive(Debug)]
pub enum PortOpenError {
    /// Opening or creating the service failed.
    Service(IpcError),
    /// The service is there, the port was refused (iceoryx2's reason).
    Port(String),
}

impl core::fmt::Display for PortOpenError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Service(e) => write!(f, "{e}"),
            Self::Port(e) => f.write_str(e),
        }
    }
}

impl std::error::Error for PortOpenError {}

/// The port's `Drop` (here, not in the owner's drop glue) and a `Debug` that names it.
macro_rules! owned_port {
    ($name:ident) => {
        impl Drop for $name {
            fn drop(&mut self) {
                // SAFETY: the port is dropped exactly once, here, and never used after.
                unsafe { ManuallyDrop::drop(&mut self.0) }
            }
        }

        impl core::fmt::Debug for $name {
            fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                f.write_str(stringify!($name))
            }
        }
    };
}

macro_rules! publisher_port {
    ($(#[$doc:meta])* $name:ident, $t:ty) => {
        $(#[$doc])*
        pub struct $name(ManuallyDrop<Publisher<IpcService, $t, ()>>);

        impl $name {
            /// Publishes a copy of `msg`; the error is iceoryx2's reason.
            pub fn send(&self, msg: &$t) -> Result<(), String> {
                self.0.send_copy(*msg).map(|_| ()).map_err(|e| e.to_string())
            }
            /// Delivers the history to subscribers that connected since the last send.
            pub fn update_connections(&self) -> Result<(), String> {
                self.0.update_connections().map_err(|e| e.to_string())
            }
        }

        owned_port!($name);
    };
}

macro_rules! subscriber_port {
    ($(#[$doc:meta])* $name:ident, $t:ty) => {
        $(#[$doc])*
        pub struct $name(ManuallyDrop<Subscriber<IpcService, $t, ()>>);

        impl $name {
            /// The next sample, copied out, or `None` when none is waiting; the error is
            /// iceoryx2's reason.
            pub fn receive(&self) -> Result<Option<$t>, String> {
                match self.0.receive() {
                    Ok(Some(s)) => Ok(Some(*s)),
                    Ok(None) => Ok(None),
                    Err(e) => Err(e.to_string()),
                }
            }
        }

        owned_port!($name);
    };
}

publisher_port!(
    /// The fsw's housekeeping publisher (exclusive, like the command).
    HousekeepingPublisher,
    Housekeeping
);
subscriber_port!(
    /// A housekeeping subscriber (ground tools, the `sil` launcher, tests).
    HousekeepingSubscriber,
    Housekeeping
);
publisher_port!(
    /// A ground tool's publisher of telecommands (`sil cmd`).
    GroundCommandPublisher,
    GroundCommand
);
subscriber_port!(
    /// The fsw's subscriber of telecommands.
    GroundCommandSubscriber,
    GroundCommand
);
publisher_port!(
    /// The fsw's publisher of command acknowledgements.
    CommandAckPublisher,
    CommandAck
);
subscriber_port!(
    /// A ground tool's subscriber of command acknowledgements.
    CommandAckSubscriber,
    CommandAck
);

impl HousekeepingPublisher {
    /// `fluxpin/<instance>/housekeeping`'s one publisher ([`housekeeping_publisher`]).
    pub fn open(node: &Node<IpcService>, instance: &str) -> Result<Self, IpcError> {
        housekeeping_publisher(node, instance).map(|p| Self(ManuallyDrop::new(p)))
    }
}

impl HousekeepingSubscriber {
    /// A subscriber of `fluxpin/<instance>/housekeeping` ([`housekeeping_subscriber`]).
    pub fn open(node: &Node<IpcService>, instance: &str) -> Result<Self, IpcError> {
        housekeeping_subscriber(node, instance).map(|s| Self(ManuallyDrop::new(s)))
    }
}

/// `open` for a port with iceoryx2's defaults on the instance's `$channel` service.
macro_rules! default_open {
    ($name:ident, $t:ty, $channel:expr, $builder:ident, $note:literal) => {
        impl $name {
            #[doc = concat!("Opens (or creates) the service and a port on it with iceoryx2's defaults", $note, ".")]
            pub fn open(node: &Node<IpcService>, instance: &str) -> Result<Self, PortOpenError> {
                let service = open_pubsub::<IpcService, $t>(node, instance, $channel)
                    .map_err(PortOpenError::Service)?;
                let port = service
                    .$builder()
                    .create()
                    .map_err(|e| PortOpenError::Port(e.to_string()))?;
                Ok(Self(ManuallyDrop::new(port)))
            }
        }
    };
}

default_open!(
    GroundCommandPublisher,
    GroundCommand,
    Channel::GroundCommand,
    publisher_builder,
    " (the service allows one publisher: a second ground tool is refused)"
);
default_open!(
    GroundCommandSubscriber,
    GroundCommand,
    Channel::GroundCommand,
    subscriber_builder,
    ""
);
default_open!(
    CommandAckPublisher,
    CommandAck,
    Channel::CommandAck,
    publisher_builder,
    ""
);
default_open!(
    CommandAckSubscriber,
    CommandAck,
    Channel::CommandAck,
    subscriber_builder,
    ""
);

subscriber_port!(
    /// A subscriber of the instance's dipole commands with the full buffer and history
    /// ([`subscriber`]): a recorder beside the plant.
    DipoleCommandSubscriber,
    DipoleCommand
);

impl DipoleCommandSubscriber {
    /// Opens `fluxpin/<instance>/dipole_cmd` and a subscriber on it.
    pub fn open(node: &Node<IpcService>, instance: &str) -> Result<Self, IpcError> {
        let service = open_dipole_cmd(node, instance)?;
        subscriber(&service).map(|s| Self(ManuallyDrop::new(s)))
    }
}
