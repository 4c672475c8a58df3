//! `sil`'s own SIGINT/SIGTERM: a flag the handlers set and the supervisor polls (no
//! work in a handler).

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, OnceLock};

/// The signal `sil` was asked to stop with (0: none). Set by the handlers.
pub(super) fn interrupt_flag() -> &'static Arc<AtomicUsize> {
    static FLAG: OnceLock<Arc<AtomicUsize>> = OnceLock::new();
    FLAG.get_or_init(|| {
        let flag = Arc::new(AtomicUsize::new(0));
        for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            // Registration only fails for forbidden signals, never for these two.
            let _ = signal_hook::flag::register_usize(sig, Arc::clone(&flag), sig as usize);
        }
        flag
    })
}

/// Installs the SIGINT/SIGTERM handlers (idempotent).
pub fn install_signal_handlers() {
    let _ = interrupt_flag();
}

/// The pending stop signal, if any (installs the handlers on first use).
pub fn pending_signal() -> Option<i32> {
    match interrupt_flag().load(Ordering::SeqCst) {
        0 => None,
        s => Some(s as i32),
    }
}
