//! [`Link`]: one process's end of the plant <-> fsw connection, and its two concrete ends
//! for the project's service, [`PlantLink`] and [`FswLink`].
//!
//! Why the concrete ends are types of their own, not aliases of `Link`: every
//! instantiation of iceoryx2's service-generic code (opening services and ports, and the
//! TOML (de)serialization of their static configs it carries) is compiled again in each
//! crate that instantiates it, at the full optimization level. `PlantLink` and `FswLink`
//! are non-generic, so that code is compiled once, here, whichever crate opens a link;
//! their `Drop` is here too (the inner link is dropped by this crate's code, not by the
//! drop glue of the crate that owns the end).

use core::cell::Cell;
use core::fmt::Debug;
use core::mem::ManuallyDrop;
use std::time::{Duration, Instant};

use iceoryx2::node::Node;
use iceoryx2::port::listener::{Listener, ListenerWaitError};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::{EventActivation, ZeroCopySend};
use iceoryx2::service::port_factory::PortFactory as _;
use iceoryx2::service::Service;

use super::services::{
    exclusive_publisher, open_events, open_pubsub, subscriber, EventService, PubSubService,
    EVENT_NEW_SAMPLE, EVENT_PEER_DIED, EVENT_PEER_JOINED, EVENT_PEER_LEFT,
};
use super::{IpcError, IpcService, Role, WaitMode, HYBRID_MIN_SPIN};
use interfaces::messages::{Channel, DipoleCommand, PlantState};

/// Longest single block on the listener. Between blocks the link calls
/// `update_connections` on its publisher, which is what delivers the history
/// sample to a subscriber that connected late (iceoryx2 only does that on
/// `send` or `update_connections`).
pub const EVENT_WAIT_SLICE: Duration = Duration::from_millis(10);

/// Peer arrivals and departures seen on the event service (counted while a
/// [`WaitMode::Event`] or [`WaitMode::Hybrid`] wait blocks).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PeerEvents {
    /// A peer notifier was created.
    pub joined: u64,
    /// A peer notifier was dropped (clean exit).
    pub left: u64,
    /// A dead peer's notifier was reclaimed.
    pub died: u64,
}

/// One end of the plant <-> fsw connection: a publisher of `Tx` and the
/// event notifier that announces it, a subscriber of `Rx` and (in
/// [`WaitMode::Event`] and [`WaitMode::Hybrid`]) the listener of the peer's notifier.
pub struct Link<
    S: Service,
    Tx: Debug + ZeroCopySend + Copy + 'static,
    Rx: Debug + ZeroCopySend + Copy + 'static,
> {
    instance: String,
    role: Role,
    wait_mode: WaitMode,
    spin_budget: Duration,
    /// The spin of the next hybrid wait: doubles (up to `spin_budget`) when a spin wins,
    /// halves (down to [`HYBRID_MIN_SPIN`]) when it loses and the wait blocks.
    spin_now: Cell<Duration>,
    tx_service: PubSubService<S, Tx>,
    rx_service: PubSubService<S, Rx>,
    tx_events: EventService<S>,
    rx_events: EventService<S>,
    publisher: Publisher<S, Tx, ()>,
    subscriber: Subscriber<S, Rx, ()>,
    notifier: Notifier<S>,
    listener: Option<Listener<S>>,
    peer_events: Cell<PeerEvents>,
}

impl<S: Service> Link<S, PlantState, DipoleCommand> {
    /// Opens the plant's end on `instance`. Refuses with
    /// [`IpcError::AnotherPublisher`] when another plant publishes on the same instance.
    pub fn plant(node: &Node<S>, instance: &str, wait_mode: WaitMode) -> Result<Self, IpcError> {
        Self::open(
            node,
            instance,
            Role::Plant,
            Channel::PlantState,
            Channel::DipoleCommand,
            wait_mode,
        )
    }
}

impl<S: Service> Link<S, DipoleCommand, PlantState> {
    /// Opens the fsw's end on `instance`. Refuses with
    /// [`IpcError::AnotherPublisher`] ("another fsw is already publishing on
    /// instance X") when another fsw commands the same coil.
    pub fn fsw(node: &Node<S>, instance: &str, wait_mode: WaitMode) -> Result<Self, IpcError> {
        Self::open(
            node,
            instance,
            Role::Fsw,
            Channel::DipoleCommand,
            Channel::PlantState,
            wait_mode,
        )
    }
}

impl<
        S: Service,
        Tx: Debug + ZeroCopySend + Copy + 'static,
        Rx: Debug + ZeroCopySend + Copy + 'static,
    > Link<S, Tx, Rx>
{
    fn open(
        node: &Node<S>,
        instance: &str,
        role: Role,
        tx: Channel,
        rx: Channel,
        wait_mode: WaitMode,
    ) -> Result<Self, IpcError> {
        let tx_service = open_pubsub::<S, Tx>(node, instance, tx)?;
        let rx_service = open_pubsub::<S, Rx>(node, instance, rx)?;
        let tx_events = open_events(node, instance, tx)?;
        let rx_events = open_events(node, instance, rx)?;
        // The exclusive publisher first: a refused second process creates nothing else.
        let publisher = exclusive_publisher(node, &tx_service, role, instance)?;
        let subscriber = subscriber(&rx_service)?;
        let listener = if wait_mode.uses_listener() {
            Some(
                rx_events
                    .listener_builder()
                    .create()
                    .map_err(|e| IpcError::Port {
                        service: rx_events.name().as_str().to_owned(),
                        port: "listener",
                        reason: e.to_string(),
                    })?,
            )
        } else {
            None
        };
        // The notifier last: its creation event tells a waiting peer that we
        // are subscribed, so the peer's next update_connections delivers history.
        let notifier = tx_events
            .notifier_builder()
            .default_event_id(EVENT_NEW_SAMPLE)
            .create()
            .map_err(|e| IpcError::Port {
                service: tx_events.name().as_str().to_owned(),
                port: "notifier",
                reason: e.to_string(),
            })?;
        Ok(Self {
            instance: instance.to_owned(),
            role,
            wait_mode,
            spin_budget: wait_mode.spin_budget(),
            spin_now: Cell::new(wait_mode.spin_budget()),
            tx_service,
            rx_service,
            tx_events,
            rx_events,
            publisher,
            subscriber,
            notifier,
            listener,
            peer_events: Cell::new(PeerEvents::default()),
        })
    }

    /// The instance id.
    pub fn instance(&self) -> &str {
        &self.instance
    }

    /// Who this end is.
    pub fn role(&self) -> Role {
        self.role
    }

    /// How this end waits.
    pub fn wait_mode(&self) -> WaitMode {
        self.wait_mode
    }

    /// How long a wait spins before it blocks (see [`WaitMode::spin_budget`]).
    pub fn spin_budget(&self) -> Duration {
        self.spin_budget
    }

    /// Sets how long a [`WaitMode::Hybrid`] wait spins before it blocks
    /// (benchmarks sweep it; the processes keep the mode's own budget).
    /// Without effect in the other modes.
    pub fn set_spin_budget(&mut self, budget: Duration) {
        if self.wait_mode == WaitMode::Hybrid {
            self.spin_budget = budget;
            self.spin_now.set(budget);
        }
    }

    /// The name of the service this end publishes on.
    pub fn tx_service_name(&self) -> &str {
        self.tx_service.name().as_str()
    }

    /// The name of the service this end receives from.
    pub fn rx_service_name(&self) -> &str {
        self.rx_service.name().as_str()
    }

    /// Publishes `msg` (a copy into shared memory) and notifies the peer's
    /// listener. Returns the number of subscribers the sample reached.
    pub fn send(&self, msg: &Tx) -> Result<usize, IpcError> {
        let reached = self.publisher.send_copy(*msg).map_err(|e| IpcError::Send {
            service: self.tx_service_name().to_owned(),
            reason: e.to_string(),
        })?;
        self.notifier.notify().map_err(|e| IpcError::Event {
            service: self.tx_events.name().as_str().to_owned(),
            reason: format!("notify failed: {e}"),
        })?;
        Ok(reached)
    }

    /// The next received sample in arrival order, without waiting.
    pub fn try_recv(&self) -> Result<Option<Rx>, IpcError> {
        match self.subscriber.receive() {
            Ok(Some(sample)) => Ok(Some(*sample.payload())),
            Ok(None) => Ok(None),
            Err(e) => Err(IpcError::Receive {
                service: self.rx_service_name().to_owned(),
                reason: e.to_string(),
            }),
        }
    }

    /// Drains the queue and returns the newest sample, if any (real-time mode).
    pub fn try_recv_latest(&self) -> Result<Option<Rx>, IpcError> {
        let mut latest = None;
        while let Some(v) = self.try_recv()? {
            latest = Some(v);
        }
        Ok(latest)
    }

    /// Delivers the history sample to subscribers that connected since the
    /// last send. [`Link::recv_timeout`] calls it while waiting.
    pub fn update_connections(&self) -> Result<(), IpcError> {
        self.publisher
            .update_connections()
            .map_err(|e| IpcError::Send {
                service: self.tx_service_name().to_owned(),
                reason: format!("update_connections failed: {e}"),
            })
    }

    /// The next sample in arrival order, waiting at most `timeout` (a dead
    /// peer shows as `Ok(None)`). Waits as [`WaitMode`] says; while waiting it
    /// keeps delivering history to late subscribers.
    pub fn recv_timeout(&self, timeout: Duration) -> Result<Option<Rx>, IpcError> {
        let start = Instant::now();
        if let Some(v) = self.try_recv()? {
            return Ok(Some(v));
        }
        if let (Some(_), false) = (&self.listener, self.spin_budget.is_zero()) {
            // Adaptive: a peer that answers within the spin (alone on its core) keeps
            // the whole budget; one that keeps missing it (more runnable threads than
            // cores, the peer not running) costs a short spin before the block, not
            // 200 us of the core the peer is waiting for.
            let budget = self.spin_now.get();
            if let Some(v) = self.spin(start, budget.min(timeout))? {
                self.spin_now
                    .set(budget.saturating_mul(2).min(self.spin_budget));
                return Ok(Some(v));
            }
            self.spin_now
                .set((budget / 2).max(HYBRID_MIN_SPIN.min(self.spin_budget)));
        }
        let mut spins: u32 = 0;
        loop {
            if let Some(v) = self.try_recv()? {
                return Ok(Some(v));
            }
            let elapsed = start.elapsed();
            if elapsed >= timeout {
                return Ok(None);
            }
            self.update_connections()?;
            match &self.listener {
                Some(listener) => {
                    // A sample taken while spinning leaves its notification
                    // pending: the first block may return at once, harmlessly.
                    let slice = (timeout - elapsed).min(EVENT_WAIT_SLICE);
                    listener
                        .timed_wait(|a| self.note(a), slice)
                        .map_err(|e| self.wait_error(e))?;
                }
                None => {
                    spins = spins.wrapping_add(1);
                    if spins.is_multiple_of(64) {
                        std::thread::yield_now();
                    } else {
                        core::hint::spin_loop();
                    }
                }
            }
        }
    }

    /// The spin phase of a [`WaitMode::Hybrid`] wait: polls until a sample
    /// arrives or `budget` since `start` is spent. Every 64 polls it reads
    /// the clock, delivers history to late subscribers and yields, so that a
    /// peer sharing this core gets to answer.
    fn spin(&self, start: Instant, budget: Duration) -> Result<Option<Rx>, IpcError> {
        self.update_connections()?;
        let mut polls: u32 = 0;
        loop {
            if let Some(v) = self.try_recv()? {
                return Ok(Some(v));
            }
            polls = polls.wrapping_add(1);
            if polls.is_multiple_of(64) {
                if start.elapsed() >= budget {
                    return Ok(None);
                }
                self.update_connections()?;
                std::thread::yield_now();
            } else {
                core::hint::spin_loop();
            }
        }
    }

    /// The next sample, waiting as long as it takes (only a signal or an error ends the wait).
    pub fn recv_blocking(&self) -> Result<Rx, IpcError> {
        loop {
            if let Some(v) = self.recv_timeout(Duration::from_secs(3600))? {
                return Ok(v);
            }
        }
    }

    /// The next sample for which `accept` is true, waiting at most `timeout`
    /// overall; samples refused by `accept` are dropped (e.g. a stale command
    /// whose `seq` is not the one the plant waits for).
    pub fn recv_matching(
        &self,
        timeout: Duration,
        mut accept: impl FnMut(&Rx) -> bool,
    ) -> Result<Option<Rx>, IpcError> {
        let start = Instant::now();
        loop {
            let left = timeout.saturating_sub(start.elapsed());
            match self.recv_timeout(left)? {
                Some(v) if accept(&v) => return Ok(Some(v)),
                Some(_) => continue,
                None => return Ok(None),
            }
        }
    }

    fn note(&self, a: EventActivation) {
        let mut p = self.peer_events.get();
        if a.id == EVENT_PEER_JOINED {
            p.joined += a.count;
        } else if a.id == EVENT_PEER_LEFT {
            p.left += a.count;
        } else if a.id == EVENT_PEER_DIED {
            p.died += a.count;
        }
        self.peer_events.set(p);
    }

    fn wait_error(&self, e: ListenerWaitError) -> IpcError {
        let service = self.rx_events.name().as_str().to_owned();
        match e {
            ListenerWaitError::InterruptSignal => IpcError::Interrupted { service },
            e => IpcError::Event {
                service,
                reason: format!("wait failed: {e}"),
            },
        }
    }

    /// Peer arrivals and departures seen so far (counted while a wait blocks on the listener).
    pub fn peer_events(&self) -> PeerEvents {
        self.peer_events.get()
    }

    /// True when a peer currently publishes on the service this end receives from.
    pub fn peer_present(&self) -> bool {
        self.rx_service.dynamic_config().number_of_publishers() > 0
    }

    /// Number of subscribers currently connected to the service this end publishes on.
    pub fn subscriber_count(&self) -> usize {
        self.tx_service.dynamic_config().number_of_subscribers()
    }
}

impl<
        S: Service,
        Tx: Debug + ZeroCopySend + Copy + 'static,
        Rx: Debug + ZeroCopySend + Copy + 'static,
    > Debug for Link<S, Tx, Rx>
{
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Link")
            .field("instance", &self.instance)
            .field("role", &self.role)
            .field("wait_mode", &self.wait_mode)
            .field("spin_budget", &self.spin_budget)
            .field("tx", &self.tx_service_name())
            .field("rx", &self.rx_service_name())
            .finish_non_exhaustive()
    }
}

/// A concrete end over [`IpcService`]: the same methods as [`Link`], each compiled here.
macro_rules! concrete_end {
    ($(#[$doc:meta])* $name:ident, $tx:ty, $rx:ty, $open:ident) => {
        $(#[$doc])*
        pub struct $name(ManuallyDrop<Link<IpcService, $tx, $rx>>);

        impl $name {
            #[doc = concat!("Opens this end on `instance` (", stringify!($open), "'s role); see [`Link`].")]
            pub fn $open(
                node: &Node<IpcService>,
                instance: &str,
                wait_mode: WaitMode,
            ) -> Result<Self, IpcError> {
                Link::<IpcService, $tx, $rx>::$open(node, instance, wait_mode)
                    .map(|l| Self(ManuallyDrop::new(l)))
            }
            /// See [`Link::instance`].
            pub fn instance(&self) -> &str {
                self.0.instance()
            }
            /// See [`Link::role`].
            pub fn role(&self) -> Role {
                self.0.role()
            }
            /// See [`Link::wait_mode`].
            pub fn wait_mode(&self) -> WaitMode {
                self.0.wait_mode()
            }
            /// See [`Link::spin_budget`].
            pub fn spin_budget(&self) -> Duration {
                self.0.spin_budget()
            }
            /// See [`Link::set_spin_budget`].
            pub fn set_spin_budget(&mut self, budget: Duration) {
                self.0.set_spin_budget(budget)
            }
            /// See [`Link::tx_service_name`].
            pub fn tx_service_name(&self) -> &str {
                self.0.tx_service_name()
            }
            /// See [`Link::rx_service_name`].
            pub fn rx_service_name(&self) -> &str {
                self.0.rx_service_name()
            }
            /// See [`Link::send`].
            pub fn send(&self, msg: &$tx) -> Result<usize, IpcError> {
                self.0.send(msg)
            }
            /// See [`Link::try_recv`].
            pub fn try_recv(&self) -> Result<Option<$rx>, IpcError> {
                self.0.try_recv()
            }
            /// See [`Link::try_recv_latest`].
            pub fn try_recv_latest(&self) -> Result<Option<$rx>, IpcError> {
                self.0.try_recv_latest()
            }
            /// See [`Link::update_connections`].
            pub fn update_connections(&self) -> Result<(), IpcError> {
                self.0.update_connections()
            }
            /// See [`Link::recv_timeout`].
            pub fn recv_timeout(&self, timeout: Duration) -> Result<Option<$rx>, IpcError> {
                self.0.recv_timeout(timeout)
            }
            /// See [`Link::recv_blocking`].
            pub fn recv_blocking(&self) -> Result<$rx, IpcError> {
                self.0.recv_blocking()
            }
            /// See [`Link::recv_matching`]; the predicate goes through a `dyn` so that
            /// only this thin shell is compiled where it is called.
            pub fn recv_matching(
                &self,
                timeout: Duration,
                mut accept: impl FnMut(&$rx) -> bool,
            ) -> Result<Option<$rx>, IpcError> {
                self.recv_matching_dyn(timeout, &mut accept)
            }
            fn recv_matching_dyn(
                &self,
                timeout: Duration,
                accept: &mut dyn FnMut(&$rx) -> bool,
            ) -> Result<Option<$rx>, IpcError> {
                self.0.recv_matching(timeout, accept)
            }
            /// See [`Link::peer_events`].
            pub fn peer_events(&self) -> PeerEvents {
                self.0.peer_events()
            }
            /// See [`Link::peer_present`].
            pub fn peer_present(&self) -> bool {
                self.0.peer_present()
            }
            /// See [`Link::subscriber_count`].
            pub fn subscriber_count(&self) -> usize {
                self.0.subscriber_count()
            }
        }

        impl Drop for $name {
            fn drop(&mut self) {
                // SAFETY: the inner link is dropped exactly once, here, and never used after.
                unsafe { ManuallyDrop::drop(&mut self.0) }
            }
        }

        impl Debug for $name {
            fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                Debug::fmt(&*self.0, f)
            }
        }
    };
}

concrete_end!(
    /// The plant's end: publishes [`PlantState`], receives [`DipoleCommand`].
    PlantLink,
    PlantState,
    DipoleCommand,
    plant
);
concrete_end!(
    /// The fsw's end: publishes [`DipoleCommand`], receives [`PlantState`].
    FswLink,
    DipoleCommand,
    PlantState,
    fsw
);
