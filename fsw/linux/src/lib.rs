//! Fluxpin flight software on Linux: everything around the flight core
//! (`fsw_core`) that needs an operating system.
//!
//! - [`config`]: a scenario file -> the core's controller and filter configurations;
//! - [`runner`]: the fsw process's lockstep and real-time loops around the core's cycle;
//! - [`ports_ipc`]: the core's ports over iceoryx2 (state in, command and housekeeping out);
//! - [`ground`]: ground commands from `sil cmd`, `[[events]]` and telecommands, routed
//!   to the core, and the reference log;
//! - [`process`]: the `fsw` process (CLI, set-up, exit codes) shared by the binaries;
//! - [`ccsds`]: the links that move the core's packets (`tm.ccsds`, UDP) and the XTCE
//!   mission database rendered from the core's packet table;
//! - [`board`]: the processor-in-the-loop bridge (`fsw-board`): the firmware under QEMU
//!   behind its link, bridged to the plant's and ground's iceoryx2 services;
//! - [`gainfile`]: gain tables on disk (`fsw-design` writes them, `fsw --gains` reads them);
//! - [`flight_log`]: `flight.log`, every input the core took and output it gave;
//! - [`replay`]: the core flown alone on a flight log (`sil replay`);
//! - [`plot`]: the ground tool's figures.
//!
//! The binaries `fsw`, `fsw-board` (the board bridge), `fsw-design` and `fsw-xtce` live here.
#![deny(missing_docs)]

pub mod board;
pub mod ccsds;
pub mod config;
pub mod flight_log;
pub mod gainfile;
pub mod ground;
pub mod plot;
pub mod ports_ipc;
pub mod process;
pub mod replay;
pub mod runner;
