//! `sil bench --quick` with tiny counts: a smoke run that asserts nothing about time,
//! only that the last line of its output is one JSON object with the figures' keys.

use serde_json::Value;
use std::process::Command;

const SIL: &str = env!("CARGO_BIN_EXE_sil");

/// The keys `sil bench` promises on its last line (a contract tools read).
const KEYS: [&str; 9] = [
    "cycle_ns_median",
    "floor_ns_median",
    "socket_cycle_ns_median",
    "step_ns_median",
    "design_us_median",
    "sim_speed_x",
    "rt1k_jitter_p99_us",
    "replay_speed_x",
    "replay_wall_ms",
];

#[test]
fn quick_bench_ends_with_one_json_line_with_every_key() {
    let out_dir = std::env::temp_dir().join(format!("sil-bench-smoke-{}", std::process::id()));
    let out = Command::new(SIL)
        .args([
            "bench",
            "--quick",
            "--cycles",
            "200",
            "--rt-seconds",
            "0.3",
            "--no-python",
            "--out",
        ])
        .arg(&out_dir)
        .output()
        .expect("sil runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "sil bench failed: {}\nstdout:\n{stdout}\nstderr:\n{stderr}",
        out.status
    );
    let last = stdout.lines().last().expect("some output");
    let v: Value = serde_json::from_str(last)
        .unwrap_or_else(|e| panic!("last line is not JSON ({e}): {last}\nstderr:\n{stderr}"));
    for k in KEYS {
        assert!(v.get(k).is_some(), "key {k} missing in {last}");
    }
    let _ = std::fs::remove_dir_all(&out_dir);
}
