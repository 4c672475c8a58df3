//! The machine `sil bench` ran on (CPU, kernel, load), printed first, for its figures to
//! be read against.

use serde_json::json;

use super::*;

pub(super) fn machine(cx: &mut Ctx) {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
        })
        .unwrap_or_else(|| "unknown".into());
    let nproc = std::thread::available_parallelism().map_or(0, |n| n.get());
    let kernel = std::fs::read_to_string("/proc/sys/kernel/osrelease")
        .map(|s| s.trim().to_string())
        .unwrap_or_default();
    let load = std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_default();
    say(&format!(
        "sil bench: {nproc} cpus ({cpu}), kernel {kernel}, load average {load}; quick = {}, lockstep cycles per pair = {}",
        cx.opts.quick, cx.cycles
    ));
    say("  (shared machine: figures are medians of one run, every comparison inside this one run)");
    cx.put(
        "machine",
        json!({"nproc": nproc, "cpu": cpu, "kernel": kernel, "loadavg_at_start": load}),
    );
    cx.put("quick", json!(cx.opts.quick));
    cx.put("lockstep_cycles", json!(cx.cycles));
}
