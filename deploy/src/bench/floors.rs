//! [2b] the transport's own floors beside the pair's: raw iceoryx2 ports and one atomic.

use serde_json::{json, Value};

use super::*;

/// [2b] the transport's own floors beside the pair's: raw iceoryx2 ports and one atomic,
/// two threads busy-polling.
pub(super) fn raw_floors(cx: &mut Ctx) {
    let n = (cx.cycles as usize).clamp(1000, 30_000);
    say(&format!(
        "\n[2b] raw floors, {n} round trips between two threads busy-polling"
    ));
    match floor::raw_iceoryx2_pingpong(n) {
        Ok(v) => {
            let d = Dist::of(&v);
            say(&format!(
                "  iceoryx2 ports, no events (PlantState out, DipoleCommand back): {}",
                scaled(&d, 1e-3).line("us")
            ));
            cx.put("iceoryx2_raw_pingpong_ns_median", json!(d.p50));
            cx.put("iceoryx2_raw_pingpong_ns", d.json());
        }
        Err(e) => {
            say(&format!("  iceoryx2 raw ping-pong: skipped: {e}"));
            cx.put("iceoryx2_raw_pingpong_ns_median", Value::Null);
        }
    }
    match floor::atomic_pingpong(n.max(10_000)) {
        Ok(v) => {
            let d = Dist::of(&v);
            say(&format!(
                "  one atomic (the cache line's round trip):                     {}",
                scaled(&d, 1e-3).line("us")
            ));
            cx.put("atomic_pingpong_ns_median", json!(d.p50));
        }
        Err(e) => {
            say(&format!("  atomic ping-pong: skipped: {e}"));
            cx.put("atomic_pingpong_ns_median", Value::Null);
        }
    }
}
