//! Opening the Fluxpin services with the QoS both processes must agree on,
//! and the exclusive publisher that refuses a second plant or a second fsw.

use core::fmt::Debug;

use iceoryx2::node::{Node, NodeView};
use iceoryx2::port::publisher::{Publisher, PublisherCreateError};
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::{CallbackProgression, EventId, ServiceName, ZeroCopySend};
use iceoryx2::service::port_factory::PortFactory as _;
use iceoryx2::service::port_factory::{event, publish_subscribe};
use iceoryx2::service::Service;

use super::{cleanup_dead_nodes, IpcError, Role};
use interfaces::messages::{Channel, DipoleCommand, Housekeeping, PlantState, ServiceNameBuf};

/// A publish-subscribe service of `T` with no user header.
pub type PubSubService<S, T> = publish_subscribe::PortFactory<S, T, ()>;
/// An event service.
pub type EventService<S> = event::PortFactory<S>;

/// QoS of the state and command services. Both processes open the service
/// with the same values; whoever comes first creates it.
pub mod qos {
    /// Publishers per data service: exactly one (two controllers on one coil is a hazard).
    pub const MAX_PUBLISHERS: usize = 1;
    /// Subscribers per data service: the peer plus telemetry recorders and tools.
    pub const MAX_SUBSCRIBERS: usize = 4;
    /// Nodes that may open a data service at once.
    pub const MAX_NODES: usize = 8;
    /// Samples kept for late subscribers: the last one, so a late-starting peer gets state `k`.
    pub const HISTORY_SIZE: usize = 1;
    /// Subscriber queue depth. Lockstep has one sample in flight; real time
    /// drains the queue and keeps the newest, so a few slots cover a stall.
    pub const SUBSCRIBER_BUFFER: usize = 8;
    /// Samples a subscriber may hold at once (the helpers copy out at once).
    pub const SUBSCRIBER_BORROWED: usize = 2;
    /// Safe overflow: a full subscriber queue drops its oldest sample. The
    /// publisher never blocks on a slow or dead peer, so either process keeps
    /// running when the other stalls.
    pub const SAFE_OVERFLOW: bool = true;
    /// Notifiers per event service (one per direction, slack for a restart before cleanup).
    pub const MAX_NOTIFIERS: usize = 4;
    /// Listeners per event service.
    pub const MAX_LISTENERS: usize = 4;
    /// Largest event id used.
    pub const EVENT_ID_MAX: usize = 15;
}

/// Event id a publisher sends after every sample.
pub const EVENT_NEW_SAMPLE: EventId = EventId::new(1);
/// Event id iceoryx2 sends when a notifier is dropped (the peer left cleanly).
pub const EVENT_PEER_LEFT: EventId = EventId::new(2);
/// Event id iceoryx2 sends when a dead peer's notifier is cleaned up.
pub const EVENT_PEER_DIED: EventId = EventId::new(3);
/// Event id iceoryx2 sends when a notifier is created (a peer arrived).
pub const EVENT_PEER_JOINED: EventId = EventId::new(4);

pub(crate) fn service_name(instance: &str, channel: Channel) -> Result<ServiceNameBuf, IpcError> {
    channel
        .service_name(instance)
        .map_err(|e| IpcError::instance(instance, e))
}

fn iox_name(name: &ServiceNameBuf) -> Result<ServiceName, IpcError> {
    ServiceName::new(name.as_str()).map_err(|e| IpcError::Service {
        service: name.to_string(),
        reason: format!("invalid iceoryx2 service name ({e})"),
    })
}

/// Opens or creates the pub/sub service of `channel` carrying `T` with the [`qos`] settings.
pub fn open_pubsub<S: Service, T: Debug + ZeroCopySend + 'static>(
    node: &Node<S>,
    instance: &str,
    channel: Channel,
) -> Result<PubSubService<S, T>, IpcError> {
    let name = service_name(instance, channel)?;
    let service = node
        .service_builder(&iox_name(&name)?)
        .publish_subscribe::<T>()
        .max_publishers(qos::MAX_PUBLISHERS)
        .max_subscribers(qos::MAX_SUBSCRIBERS)
        .max_nodes(qos::MAX_NODES)
        .history_size(qos::HISTORY_SIZE)
        .subscriber_max_buffer_size(qos::SUBSCRIBER_BUFFER)
        .subscriber_max_borrowed_samples(qos::SUBSCRIBER_BORROWED)
        .enable_safe_overflow(qos::SAFE_OVERFLOW)
        .open_or_create()
        .map_err(|e| IpcError::Service {
            service: name.to_string(),
            reason: e.to_string(),
        })?;
    let max = service.static_config().max_publishers();
    if max != qos::MAX_PUBLISHERS {
        return Err(IpcError::Incompatible {
            service: name.to_string(),
            reason: format!(
                "it allows {max} publishers, this build requires exactly {}",
                qos::MAX_PUBLISHERS
            ),
        });
    }
    Ok(service)
}

/// `fluxpin/<instance>/plant_state`.
pub fn open_plant_state<S: Service>(
    node: &Node<S>,
    instance: &str,
) -> Result<PubSubService<S, PlantState>, IpcError> {
    open_pubsub(node, instance, Channel::PlantState)
}

/// `fluxpin/<instance>/dipole_cmd`.
pub fn open_dipole_cmd<S: Service>(
    node: &Node<S>,
    instance: &str,
) -> Result<PubSubService<S, DipoleCommand>, IpcError> {
    open_pubsub(node, instance, Channel::DipoleCommand)
}

/// `fluxpin/<instance>/housekeeping`.
pub fn open_housekeeping<S: Service>(
    node: &Node<S>,
    instance: &str,
) -> Result<PubSubService<S, Housekeeping>, IpcError> {
    open_pubsub(node, instance, Channel::Housekeeping)
}

/// Opens or creates the event service the publisher of `data` notifies
/// (`data` = [`Channel::PlantState`] or [`Channel::DipoleCommand`]).
pub fn open_events<S: Service>(
    node: &Node<S>,
    instance: &str,
    data: Channel,
) -> Result<EventService<S>, IpcError> {
    let name = interfaces::messages::names::events_service(instance, data)
        .map_err(|e| IpcError::instance(instance, e))?;
    node.service_builder(&iox_name(&name)?)
        .event()
        .max_notifiers(qos::MAX_NOTIFIERS)
        .max_listeners(qos::MAX_LISTENERS)
        .max_nodes(qos::MAX_NODES)
        .event_id_max_value(qos::EVENT_ID_MAX)
        .notifier_dropped_event(EVENT_PEER_LEFT)
        .notifier_dead_event(EVENT_PEER_DIED)
        .notifier_created_event(EVENT_PEER_JOINED)
        .open_or_create()
        .map_err(|e| IpcError::Service {
            service: name.to_string(),
            reason: e.to_string(),
        })
}

/// Creates the single publisher of `service` for `role`. If another process
/// holds the slot, dead nodes are reclaimed once and the creation retried;
/// if the holder is alive the result is [`IpcError::AnotherPublisher`]
/// ("another fsw is already publishing on instance X ...").
pub fn exclusive_publisher<S: Service, T: Debug + ZeroCopySend + 'static>(
    node: &Node<S>,
    service: &PubSubService<S, T>,
    role: Role,
    instance: &str,
) -> Result<Publisher<S, T, ()>, IpcError> {
    let name = service.name().as_str().to_owned();
    let create = || service.publisher_builder().create();
    let first = match create() {
        Ok(p) => return Ok(p),
        Err(e) => e,
    };
    let retry = if first == PublisherCreateError::ExceedsMaxSupportedPublishers {
        cleanup_dead_nodes::<S>(node.config())?;
        create()
    } else {
        Err(first)
    };
    match retry {
        Ok(p) => Ok(p),
        Err(PublisherCreateError::ExceedsMaxSupportedPublishers) => {
            Err(IpcError::AnotherPublisher {
                role,
                instance: instance.to_owned(),
                service: name,
                holder: publisher_holder(node, service),
            })
        }
        Err(e) => Err(IpcError::Port {
            service: name,
            port: "publisher",
            reason: e.to_string(),
        }),
    }
}

/// "pid 1234, node \"fluxpin-fsw\"" for the first publisher of `service`, if iceoryx2 can tell.
fn publisher_holder<S: Service, T: Debug + ZeroCopySend + 'static>(
    node: &Node<S>,
    service: &PubSubService<S, T>,
) -> Option<String> {
    let mut owner = None;
    service.dynamic_config().list_publishers(|details| {
        owner = Some(details.node_id);
        CallbackProgression::Stop
    });
    let id = owner?;
    let state = Node::<S>::state_of(node.config(), id).ok()??;
    let details = match &state {
        iceoryx2::node::NodeState::Alive(v) => v.details().clone(),
        iceoryx2::node::NodeState::Dead(v) => v.details().clone(),
        _ => None,
    }?;
    Some(format!(
        "pid {}, node {:?}, executable {}",
        details.process_id(),
        details.name().as_str(),
        details.executable()
    ))
}

/// A subscriber on `service` with the full [`qos::SUBSCRIBER_BUFFER`] and the service history.
pub fn subscriber<S: Service, T: Debug + ZeroCopySend + 'static>(
    service: &PubSubService<S, T>,
) -> Result<Subscriber<S, T, ()>, IpcError> {
    service
        .subscriber_builder()
        .buffer_size(qos::SUBSCRIBER_BUFFER)
        .history_request(qos::HISTORY_SIZE)
        .create()
        .map_err(|e| IpcError::Port {
            service: service.name().as_str().to_owned(),
            port: "subscriber",
            reason: e.to_string(),
        })
}

/// The fsw's housekeeping publisher on `fluxpin/<instance>/housekeeping` (exclusive, like the command).
pub fn housekeeping_publisher<S: Service>(
    node: &Node<S>,
    instance: &str,
) -> Result<Publisher<S, Housekeeping, ()>, IpcError> {
    let service = open_housekeeping(node, instance)?;
    exclusive_publisher(node, &service, Role::Fsw, instance)
}

/// A housekeeping subscriber (ground tools, the `sil` launcher).
pub fn housekeeping_subscriber<S: Service>(
    node: &Node<S>,
    instance: &str,
) -> Result<Subscriber<S, Housekeeping, ()>, IpcError> {
    subscriber(&open_housekeeping(node, instance)?)
}
