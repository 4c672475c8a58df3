//! The iceoryx2 transport both processes and the tests use (feature `ipc`).
//!
//! Thin helpers over iceoryx2 0.10, so that the plant and fsw runners agree
//! on the config, the service QoS and the wait strategy without repeating
//! them:
//!
//! - [`node`]: a node with the config from `deploy/iceoryx2.toml` (or
//!   [`CONFIG_ENV`]), after reclaiming what dead processes left behind
//!   ([`cleanup_dead_nodes`]);
//! - [`PlantLink`] / [`FswLink`]: each process's end of the connection, with
//!   a single-publisher guard ([`IpcError::AnotherPublisher`]), a one-sample
//!   history for late peers, and waits with a timeout as [`WaitMode`] says
//!   ([`WaitMode::Hybrid`] spin-then-block, the default; [`WaitMode::BusyPoll`];
//!   [`WaitMode::Event`]), chosen once per process from [`WAIT_ENV`]
//!   ([`WaitMode::from_env`]);
//! - [`init_iceoryx2_logging`]: iceoryx2's own log goes to `tracing`.
//!
//! ```no_run
//! use std::time::Duration;
//! use runtime::ipc::{self, FswLink, WaitMode};
//! use interfaces::{DipoleCommand, FswMode};
//!
//! # fn main() -> Result<(), Box<dyn core::error::Error>> {
//! ipc::init_iceoryx2_logging();
//! let node = ipc::node("fluxpin-fsw")?;
//! let link = FswLink::fsw(&node, "sil-1", WaitMode::from_env()?)?;
//! while let Some(state) = link.recv_timeout(Duration::from_secs(2))? {
//!     link.send(&DipoleCommand::answering(&state, 0.2212, FswMode::Regulate))?;
//! }
//! # Ok(())
//! # }
//! ```

mod config;
mod error;
mod floor;
mod futex;
mod link;
mod ports;
mod services;
mod wait;

pub use config::{
    cleanup_dead_nodes, default_config_toml, find_config_file, load_config, load_config_file, node,
    node_with_config, parse_config, with_prefix, with_root_path, CleanupReport, ConfigSource,
    CLEANUP_TIMEOUT, CONFIG_ENV, DEPLOY_CONFIG_RELATIVE,
};
pub use error::{IpcError, Role};
pub use floor::raw_pingpong;
pub use link::{FswLink, Link, PeerEvents, PlantLink, EVENT_WAIT_SLICE};
pub use ports::{
    CommandAckPublisher, CommandAckSubscriber, DipoleCommandSubscriber, GroundCommandPublisher,
    GroundCommandSubscriber, HousekeepingPublisher, HousekeepingSubscriber, PortOpenError,
};
pub use services::{
    exclusive_publisher, housekeeping_publisher, housekeeping_subscriber, open_dipole_cmd,
    open_events, open_housekeeping, open_plant_state, open_pubsub, qos, subscriber, EventService,
    PubSubService, EVENT_NEW_SAMPLE, EVENT_PEER_DIED, EVENT_PEER_JOINED, EVENT_PEER_LEFT,
};
pub use wait::{WaitMode, WaitModeError, HYBRID_MIN_SPIN, HYBRID_SPIN_BUDGET, WAIT_ENV};

/// The iceoryx2 crate these helpers are built on, so runners need no direct dependency.
pub use iceoryx2;

/// The inter-process service type both processes, the ground tools and the tests use:
/// [`FutexService`], named so that it does not clash with this module's name.
pub type IpcService = FutexService;

/// iceoryx2's inter-process service (`iceoryx2::service::ipc::Service`) with one concept
/// changed: the event's wake-up is a futex in the event's shared memory
/// (`ipc::futex`, this crate's) instead of a Unix datagram socket.
///
/// Why: a blocked wait woken through the socket costs ~20 us a hop in this VM, even
/// with both processes on one CPU, and the hybrid wait falls back to the event whenever
/// its spin runs out, which is every cycle when two runs share two cores. iceoryx2's
/// other shared-memory trigger, a POSIX semaphore, waits with a timeout by yielding in a
/// loop (10 000 `sched_yield`s, then 100 us sleeps) and so burns the core a blocked
/// process should give back. Every other concept (shared memory, the zero-copy
/// connection, monitoring, the reactor) is `ipc::Service`'s; the two processes must
/// both use this type to meet (a process on `ipc::Service` does not see these events).
#[derive(Debug, Clone)]
pub struct FutexService {}

mod futex_service {
    use super::FutexService;
    use core::fmt::Debug;
    use iceoryx2_bb_elementary_traits::testing::abandonable::Abandonable;
    use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
    use iceoryx2_cal::shm_allocator::bump_allocator::BumpAllocator;
    use iceoryx2_cal::shm_allocator::pool_allocator::PoolAllocator;
    use iceoryx2_cal::{
        arc_sync_policy, bag, dynamic_storage, hash, monitoring, reactor, resizable_shared_memory,
        serialize, shared_memory, static_storage, zero_copy_connection,
    };

    // Mirrors iceoryx2 0.10's `service::ipc::Service` line for line but for `Event`.
    impl iceoryx2::service::Service for FutexService {
        type StaticStorage = static_storage::recommended::Ipc;
        type ConfigSerializer = serialize::recommended::Recommended;
        type PersistentDynamicStorage<T: Debug + Send + Sync + ZeroCopySend + 'static> =
            dynamic_storage::recommended::PersistentIpc<T>;
        type Bag = bag::recommended::Recommended;
        type DynamicStorage<T: Debug + Send + Sync + ZeroCopySend + 'static> =
            dynamic_storage::recommended::Ipc<T>;
        type ServiceNameHasher = hash::recommended::Recommended;
        type SharedMemory = shared_memory::recommended::Ipc<PoolAllocator>;
        type ResizableSharedMemory = resizable_shared_memory::recommended::Ipc<PoolAllocator>;
        type Connection = zero_copy_connection::recommended::Ipc;
        type Event = super::futex::FutexShmCountingBitSet;
        type Monitoring = monitoring::recommended::Ipc;
        type Reactor = reactor::recommended::Ipc;
        type ArcThreadSafetyPolicy<T: Send + Debug + Abandonable> =
            arc_sync_policy::single_threaded::SingleThreaded<T>;
        type BlackboardMgmt<KeyType: Send + Sync + Debug + ZeroCopySend + 'static> =
            dynamic_storage::recommended::Ipc<KeyType>;
        type BlackboardPayload = shared_memory::recommended::Ipc<BumpAllocator>;
        type UniqueId = iceoryx2::unique_id_generator::unique_system_id::UniqueSystemId;
    }

    impl iceoryx2::service::internal::ServiceInternal<FutexService> for FutexService {}
}

use iceoryx2::prelude::LogLevel;

/// Routes iceoryx2's own log into `tracing` at the level the installed
/// subscriber lets through.
///
/// The backend is chosen at build time: the workspace enables iceoryx2's
/// `tracing` feature (and not `console`), so iceoryx2's default logger emits
/// `tracing` events (target `iceoryx2_bb_loggers::tracing`, with an `origin`
/// field). iceoryx2 filters by its own level before that, default `Info`;
/// this sets it from `IOX2_LOG_LEVEL` if present, else from
/// `tracing::level_filters::LevelFilter::current()`, so call it after the
/// subscriber is installed. Safe to call more than once.
pub fn init_iceoryx2_logging() {
    use tracing::level_filters::LevelFilter;
    let current = LevelFilter::current();
    let level = if current >= LevelFilter::TRACE {
        LogLevel::Trace
    } else if current >= LevelFilter::DEBUG {
        LogLevel::Debug
    } else if current >= LevelFilter::INFO {
        LogLevel::Info
    } else if current >= LevelFilter::WARN {
        LogLevel::Warn
    } else if current >= LevelFilter::ERROR {
        LogLevel::Error
    } else {
        LogLevel::Fatal
    };
    iceoryx2::prelude::set_log_level_from_env_or(level);
}

/// Sets iceoryx2's own log level directly (e.g. `LogLevel::Warn` to hide its info lines).
pub fn set_iceoryx2_log_level(level: LogLevel) {
    iceoryx2::prelude::set_log_level(level);
}
