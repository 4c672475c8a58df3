//! The system tests: the real plant-sim and fsw processes (and the board and Yamcs where
//! installed) flown end to end through the launcher, and the flight core against them.
//!
//! One test binary: each file here is a module (the cold build links the workspace once per
//! binary, not once per file).

// First in name order, which is libtest's start order: its test waits minutes on the wall
// clock (real-time runs through a real Yamcs), beside the CPU-bound ones.
mod alarms_and_procedures;
mod board_ops;
mod board_pil;
mod embedded_f32;
mod embedded_port;
mod faults_files;
mod faults_process;
mod faults_props;
mod ground;
mod ground_cmd;
mod inprocess;
mod ipc;
mod manoeuvre;
mod nav_closed_loop;
mod nav_plant;
mod nav_sil;
mod plant_process;
mod python_client;
mod range_table;
mod realtime_policy;
mod replay;
mod safe_mode;
mod schedule;
mod sil;
mod soak;
mod telemetry_hashes;
mod truth;
mod wait_modes;
mod writer_throttled;
mod yamcs;
