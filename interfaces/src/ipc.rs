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
//! use interfaces::ipc::{self, FswLink, WaitMode};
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
mod link;
mod services;
mod wait;

pub use config::{
    cleanup_dead_nodes, default_config_toml, find_config_file, load_config, load_config_file, node,
    node_with_config, parse_config, with_prefix, with_root_path, CleanupReport, ConfigSource,
    CLEANUP_TIMEOUT, CONFIG_ENV, DEPLOY_CONFIG_RELATIVE,
};
pub use error::{IpcError, Role};
pub use link::{FswLink, Link, PeerEvents, PlantLink, EVENT_WAIT_SLICE};
pub use services::{
    exclusive_publisher, housekeeping_publisher, housekeeping_subscriber, open_dipole_cmd,
    open_events, open_housekeeping, open_plant_state, open_pubsub, qos, subscriber, EventService,
    PubSubService, EVENT_NEW_SAMPLE, EVENT_PEER_DIED, EVENT_PEER_JOINED, EVENT_PEER_LEFT,
};
pub use wait::{WaitMode, WaitModeError, HYBRID_MIN_SPIN, HYBRID_SPIN_BUDGET, WAIT_ENV};

/// The iceoryx2 crate these helpers are built on, so runners need no direct dependency.
pub use iceoryx2;

/// iceoryx2's inter-process service type (`iceoryx2::prelude::ipc::Service`),
/// named so that it does not clash with this module's name.
pub type IpcService = iceoryx2::service::ipc::Service;
/// iceoryx2's process-local service type, for fast in-process tests.
pub type LocalService = iceoryx2::service::local::Service;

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
