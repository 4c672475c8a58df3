//! What the fsw's two processes (`fsw`, `fsw-board`) share as Linux programs: their
//! logging set-up and the exit-code contract the launcher and the tests rely on
//! (0 done, 2 bad configuration, 3 another fsw holds the instance, 1 anything else).

use std::process::ExitCode;

/// Why an fsw process stops with a non-zero exit; the text is its one-line message.
#[derive(Debug)]
pub enum Failure {
    /// A bad scenario, gain file or command line: exit 2.
    Config(String),
    /// Another fsw holds the instance: exit 3.
    Busy(String),
    /// Anything else: exit 1.
    Other(String),
}

/// tracing to stderr (`RUST_LOG`, default `info`) and iceoryx2's own log routed into it.
pub fn init_logging() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_target(false)
        .init();
    interfaces::ipc::init_iceoryx2_logging();
}

/// The exit code of `result`, with its message on stderr prefixed by `program`.
pub fn exit_code(program: &str, result: Result<(), Failure>) -> ExitCode {
    let (code, m) = match result {
        Ok(()) => return ExitCode::SUCCESS,
        Err(Failure::Config(m)) => (2, m),
        Err(Failure::Busy(m)) => (3, m),
        Err(Failure::Other(m)) => (1, m),
    };
    eprintln!("{program}: {m}");
    ExitCode::from(code)
}
