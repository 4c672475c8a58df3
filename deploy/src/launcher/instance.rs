//! Instance ids: every pair (a run, a campaign case, a bench session) gets a
//! fresh one, which names its iceoryx2 services so that parallel pairs never
//! meet.
//!
//! ```
//! let a = fluxpin_deploy::launcher::instance::instance_id();
//! assert!(interfaces::validate_instance_id(&a).is_ok());
//! assert_ne!(a, fluxpin_deploy::launcher::instance::instance_id());
//! ```

use std::sync::atomic::{AtomicU32, Ordering};

/// A fresh instance id: `sil-<pid>-<counter>-<nanos>`, only `[A-Za-z0-9_-]`, at most 40 chars.
pub fn instance_id() -> String {
    static COUNTER: AtomicU32 = AtomicU32::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() % 1_000_000_000_000);
    let mut id = format!("sil-{}-{n}-{nanos}", std::process::id());
    id.truncate(40);
    id
}

/// A fresh instance id with `prefix` in place of `sil` (e.g. `bench`).
pub fn instance_id_with(prefix: &str) -> String {
    instance_id().replacen("sil-", &format!("{prefix}-"), 1)
}

#[cfg(test)]
mod tests {
    #[test]
    fn instance_ids_are_fresh_and_clean() {
        let a = super::instance_id();
        let b = super::instance_id();
        assert_ne!(a, b);
        for id in [a, b, super::instance_id_with("bench")] {
            assert!(id.len() <= 40, "{id}");
            assert!(interfaces::validate_instance_id(&id).is_ok(), "{id}");
            assert!(
                id.chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-'),
                "{id}"
            );
        }
    }
}
