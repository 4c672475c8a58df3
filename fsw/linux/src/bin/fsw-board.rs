//! `fsw-board --scenario FILE --instance ID [--out DIR]`: the processor-in-the-loop
//! bridge, QEMU's board link <-> the fsw's iceoryx2 services. Everything it does is
//! [`fsw_linux::board`]; this is its process: logging, the command line, the exit code.
#![deny(missing_docs)]

use std::process::ExitCode;

fn main() -> ExitCode {
    fsw_linux::process::init_logging();
    fsw_linux::process::exit_code(
        "fsw-board",
        fsw_linux::board::main(std::env::args_os().skip(1)),
    )
}
