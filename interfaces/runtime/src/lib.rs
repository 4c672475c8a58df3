//! Fluxpin's runtime: what the plant-sim and fsw processes both run on, as opposed to
//! what they say to each other (that is `interfaces`).
//!
//! - [`ipc`]: the iceoryx2 transport: [`ipc::IpcService`] (iceoryx2's ipc service with
//!   its event on a futex of ours), each process's end of the link, the wait modes, the
//!   config file (`deploy/iceoryx2.toml`) and the reclaiming of dead nodes;
//! - [`log`]: the processes' stderr log and its `RUST_LOG` filter;
//! - [`rt`]: real-time set-up of a loop thread (SCHED_FIFO with fallback, mlockall,
//!   prefaulted stack, timer slack, pinning);
//! - [`writer`]: per-cycle records off the loop thread, to a writer thread through a
//!   bounded, allocation-free queue (and `telemetry.csv`'s sink for it).
#![deny(missing_docs)]

pub mod ipc;
pub mod log;
pub mod rt;
pub mod writer;
