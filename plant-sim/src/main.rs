//! `plant-sim`: the plant simulator process. See [`plant_sim::process`] for the
//! command line, the lockstep and real-time protocols, telemetry and exit codes.
#![deny(missing_docs)]

fn main() {
    let code = plant_sim::process::main_with_args(std::env::args_os().skip(1).collect());
    std::process::exit(code);
}
