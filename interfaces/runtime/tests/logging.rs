//! iceoryx2's own log reaches `tracing`, and no "No config file was loaded"
//! warning appears. One test per binary: it installs the global subscriber.

use std::io::Write;
use std::sync::{Arc, Mutex};

use runtime::ipc::iceoryx2::config::Config;
use runtime::ipc::{self, FswLink, WaitMode};

#[derive(Clone, Default)]
struct Buf(Arc<Mutex<Vec<u8>>>);

impl Write for Buf {
    fn write(&mut self, data: &[u8]) -> std::io::Result<usize> {
        if let Ok(mut v) = self.0.lock() {
            v.extend_from_slice(data);
        }
        Ok(data.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

#[test]
fn iceoryx2_logs_through_tracing_without_config_warning() {
    let buf = Buf::default();
    let writer = buf.clone();
    tracing_subscriber::fmt()
        .with_max_level(tracing::Level::TRACE)
        .with_ansi(false)
        .with_writer(move || writer.clone())
        .init();
    ipc::init_iceoryx2_logging();

    let node = ipc::node("test-logging").expect("node");
    let inst = format!("t{}-logging", std::process::id());
    let link = FswLink::fsw(&node, &inst, WaitMode::Event).expect("link");
    drop(link);
    // The global config was installed from the same file: no search, no warning.
    let (loaded, source) = ipc::load_config().unwrap();
    assert!(matches!(source, ipc::ConfigSource::Deploy(_)), "{source}");
    assert_eq!(Config::global_config(), &loaded);
    drop(node);

    let text = String::from_utf8(buf.0.lock().unwrap().clone()).unwrap();
    if std::env::var_os("FLUXPIN_SHOW_LOG").is_some() {
        eprintln!("{text}");
    }
    assert!(
        text.contains("iceoryx2_bb_loggers::tracing"),
        "no iceoryx2 event reached tracing:\n{text}"
    );
    assert!(
        !text.contains("No config file was loaded"),
        "iceoryx2 searched for a config:\n{text}"
    );
}
