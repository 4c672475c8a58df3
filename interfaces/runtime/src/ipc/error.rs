//! [`IpcError`]: everything the transport helpers can refuse or fail at.

use std::fmt;
use std::path::PathBuf;

use interfaces::messages::InstanceIdError;

/// Which process owns a publisher; named in refusals.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Role {
    /// The plant simulator (publishes [`PlantState`](interfaces::PlantState)).
    Plant,
    /// The flight software (publishes [`DipoleCommand`](interfaces::DipoleCommand) and
    /// [`Housekeeping`](interfaces::Housekeeping)).
    Fsw,
}

impl Role {
    /// `plant` or `fsw`.
    pub const fn as_str(self) -> &'static str {
        match self {
            Role::Plant => "plant",
            Role::Fsw => "fsw",
        }
    }
}

impl fmt::Display for Role {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A failure of the iceoryx2 transport helpers. Every message names the
/// instance or service and what failed.
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum IpcError {
    /// The instance id was refused.
    InstanceId {
        /// The id that was given.
        instance: String,
        /// What is wrong with it.
        error: InstanceIdError,
    },
    /// The iceoryx2 config file could not be read or parsed, or holds an unknown key.
    ConfigFile {
        /// The file.
        path: PathBuf,
        /// What went wrong, e.g. the TOML parser's message or the unknown key.
        reason: String,
    },
    /// A config value given in code was refused (e.g. a prefix that is no valid file name).
    ConfigValue {
        /// The config key, e.g. `global.prefix`.
        key: &'static str,
        /// The value that was given.
        value: String,
        /// Why it was refused.
        reason: String,
    },
    /// The iceoryx2 node could not be created.
    Node {
        /// The node name.
        name: String,
        /// The iceoryx2 error.
        reason: String,
    },
    /// A service could not be opened or created.
    Service {
        /// The service name.
        service: String,
        /// The iceoryx2 error.
        reason: String,
    },
    /// The service exists with settings this build does not accept.
    Incompatible {
        /// The service name.
        service: String,
        /// What does not match.
        reason: String,
    },
    /// Another process already holds the single publisher slot of the service.
    AnotherPublisher {
        /// Who the publisher would have been.
        role: Role,
        /// The instance id.
        instance: String,
        /// The service name.
        service: String,
        /// Who holds the slot (pid and node name), when iceoryx2 can tell.
        holder: Option<String>,
    },
    /// A publisher, subscriber, notifier or listener could not be created.
    Port {
        /// The service name.
        service: String,
        /// `publisher`, `subscriber`, `notifier` or `listener`.
        port: &'static str,
        /// The iceoryx2 error.
        reason: String,
    },
    /// A sample could not be sent.
    Send {
        /// The service name.
        service: String,
        /// The iceoryx2 error.
        reason: String,
    },
    /// A sample could not be received.
    Receive {
        /// The service name.
        service: String,
        /// The iceoryx2 error.
        reason: String,
    },
    /// A notification could not be sent or waited for.
    Event {
        /// The event service name.
        service: String,
        /// The iceoryx2 error.
        reason: String,
    },
    /// A wait was interrupted by a signal (e.g. SIGINT); the caller decides whether to stop.
    Interrupted {
        /// The event service that was waited on.
        service: String,
    },
    /// The dead-node cleanup could not list the nodes.
    Cleanup {
        /// The iceoryx2 error.
        reason: String,
    },
}

impl IpcError {
    /// The `InstanceId` error for `instance`.
    pub(crate) fn instance(instance: &str, error: InstanceIdError) -> Self {
        IpcError::InstanceId {
            instance: instance.to_owned(),
            error,
        }
    }
}

impl fmt::Display for IpcError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            IpcError::InstanceId { instance, error } => {
                write!(f, "instance id {instance:?} refused: {error}")
            }
            IpcError::ConfigFile { path, reason } => {
                write!(f, "iceoryx2 config file {}: {reason}", path.display())
            }
            IpcError::ConfigValue { key, value, reason } => {
                write!(f, "iceoryx2 config {key} = {value:?} refused: {reason}")
            }
            IpcError::Node { name, reason } => {
                write!(f, "cannot create iceoryx2 node {name:?}: {reason}")
            }
            IpcError::Service { service, reason } => {
                write!(f, "cannot open or create service {service}: {reason}")
            }
            IpcError::Incompatible { service, reason } => {
                write!(
                    f,
                    "service {service} exists with incompatible settings: {reason}"
                )
            }
            IpcError::AnotherPublisher {
                role,
                instance,
                service,
                holder,
            } => {
                write!(
                    f,
                    "another {role} is already publishing on instance {instance} (service {service}"
                )?;
                if let Some(h) = holder {
                    write!(f, ", held by {h}")?;
                }
                write!(
                    f,
                    "); refusing to start a second {role}: stop the other one or pick another instance id"
                )
            }
            IpcError::Port {
                service,
                port,
                reason,
            } => write!(f, "cannot create {port} on service {service}: {reason}"),
            IpcError::Send { service, reason } => {
                write!(f, "cannot send on service {service}: {reason}")
            }
            IpcError::Receive { service, reason } => {
                write!(f, "cannot receive from service {service}: {reason}")
            }
            IpcError::Event { service, reason } => {
                write!(f, "event service {service} failed: {reason}")
            }
            IpcError::Interrupted { service } => {
                write!(f, "wait on {service} interrupted by a signal")
            }
            IpcError::Cleanup { reason } => {
                write!(f, "iceoryx2 dead-node cleanup failed: {reason}")
            }
        }
    }
}

impl std::error::Error for IpcError {}
