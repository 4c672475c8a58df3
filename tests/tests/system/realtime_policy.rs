//! `[run] realtime_policy` in a run: both processes report the scheduling class
//! their real-time loop got (housekeeping.json, plant.json, and both in
//! summary.json), `fifo` asked for on a kernel that refuses it stops with the
//! key named, and lockstep reports none (it never changes the class). An unknown
//! value is refused by name in `range_table.rs`, with the other named keys.

use fluxpin_tests::procs::run_to_end;
use fluxpin_tests::{out_dir, sil_run, write_scenario};
use std::ffi::OsStr;

fn json(dir: &std::path::Path, name: &str) -> serde_json::Value {
    let p = dir.join(name);
    let t = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    serde_json::from_str(&t).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

const RT: &str = "[control]\nrate_hz = 100.0\n[plant]\nsensor_rate_hz = 100.0\n[run]\nmode = \"realtime\"\nduration_s = 1.0\n";

#[test]
fn a_realtime_run_reports_the_class_it_got_and_lockstep_none() {
    let dir = out_dir("rtpolicy-run");
    let mut classes = Vec::new();
    for policy in ["auto", "other"] {
        let sc = write_scenario(
            &dir,
            &format!("rt-{policy}"),
            &format!("{RT}realtime_policy = \"{policy}\"\n"),
        );
        let out = dir.join(format!("out-{policy}"));
        sil_run(&sc, &out);
        let hk = fluxpin_tests::procs::housekeeping(&out);
        let plant = json(&out, "plant.json");
        let summary = json(&out, "summary.json");
        let fsw_class = hk.realtime_policy.expect("fsw reports its class");
        let plant_class = plant["realtime_policy"]
            .as_str()
            .expect("plant reports its class")
            .to_string();
        assert!(
            matches!(fsw_class.as_str(), "fifo" | "other"),
            "{fsw_class}"
        );
        assert_eq!(fsw_class, plant_class, "one kernel, one answer for both");
        if policy == "other" {
            assert_eq!(fsw_class, "other", "\"other\" never asks for FIFO");
        }
        assert_eq!(summary["realtime_policy"], fsw_class.as_str());
        assert_eq!(summary["plant_realtime_policy"], plant_class.as_str());
        let log = std::fs::read_to_string(out.join("fsw.log")).unwrap();
        assert!(
            log.contains(&format!(
                "realtime_policy = \"{policy}\" -> SCHED_{}",
                fsw_class.to_uppercase()
            )),
            "the fsw's one line says what was asked and what ran:\n{log}"
        );
        if policy == "auto" && fsw_class == "other" {
            assert!(
                log.contains("SCHED_FIFO priority 50 not permitted"),
                "{log}"
            );
        }
        assert_eq!(summary["telemetry_rows_dropped"], 0);
        // A number (0 on a quiet machine; a stall's missed deadlines otherwise), and no
        // more than the run had.
        let skipped = summary["deadlines_skipped"]
            .as_u64()
            .unwrap_or_else(|| panic!("{}", summary["deadlines_skipped"]));
        assert!(skipped < 100, "{skipped}");
        if runtime::rt::loop_cpu(runtime::rt::LoopOf::Fsw).is_some() {
            // The writer thread, started before the loop's set-up, leaves the fsw's CPU.
            assert!(log.contains("other thread(s) moved to CPUs"), "{log}");
        }
        classes.push(fsw_class);
    }

    // "fifo": granted exactly when "auto" got it; refused by name otherwise.
    let sc = write_scenario(
        &dir,
        "rt-fifo",
        &format!("{RT}realtime_policy = \"fifo\"\n"),
    );
    let inst = fluxpin_tests::procs::instance("rtpolicy-fifo");
    let out = dir.join("out-fifo");
    let args = [
        OsStr::new("--scenario"),
        sc.as_os_str(),
        OsStr::new("--instance"),
        OsStr::new(&inst),
        OsStr::new("--out"),
        out.as_os_str(),
    ];
    if classes[0] == "other" {
        for exe in ["fsw", "plant-sim"] {
            let (st, _, err) = run_to_end(exe, &args);
            assert_eq!(st.code(), Some(2), "{exe}: {err}");
            assert!(
                err.contains("run.realtime_policy = \"fifo\": the kernel refused SCHED_FIFO"),
                "{exe}: {err}"
            );
        }
    }

    let lock = write_scenario(&dir, "lock", "[run]\nduration_s = 10.0\n");
    let out = dir.join("out-lock");
    sil_run(&lock, &out);
    let summary = json(&out, "summary.json");
    assert!(
        summary["realtime_policy"].is_null(),
        "{}",
        summary["realtime_policy"]
    );
    assert!(summary["plant_realtime_policy"].is_null());
    assert!(
        summary["deadlines_skipped"].is_null(),
        "lockstep has no deadlines"
    );
    assert_eq!(summary["wait_mode"], "hybrid");
    let _ = std::fs::remove_dir_all(&dir);
}
