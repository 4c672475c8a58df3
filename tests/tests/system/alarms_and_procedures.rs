//! Operations rehearsed through a real Yamcs (this module's one test, with
//! [`crate::yamcs::Yamcs`]): the alarm limits Yamcs serves are the packet table's, and the
//! procedures of `deploy/ground/procedures/` pass against real-time runs (a time-tagged
//! set_target at the far equilibrium, a refusal with the fsw's reason, the mode alarm at
//! the near one), while a procedure with a wrong expectation fails at that step, named.
//!
//! Its runs are real time (100 s far, 12 s near) behind a Yamcs start: two minutes of
//! wall clock at little CPU, the longest test of the system binary. The far procedure
//! runs with `ahead_s=10` and `hold_s=20` (its defaults are 30 s and 60 s: the same
//! steps, each checked as strictly, in less than half the wall clock). libtest starts
//! tests in name order, and this module's name sorts first, so that those minutes pass
//! beside the CPU-bound tests instead of after them.
//! Java 17 and the venv of `deploy/ground/yamcs-ctl.sh` are needed: missing, the test
//! skips with the reason, unless FLUXPIN_GROUND_REQUIRED=1 (.ci/run), where it fails.

use crate::yamcs::{fly, rt_scenario, Yamcs};
use fluxpin_tests::ground::{have, java_ok, named, python_ok, tm_packets};
use fluxpin_tests::procs::housekeeping;
use fluxpin_tests::{out_dir, repo_root, write_scenario};
use std::time::Instant;

fn far_rt(tm_port: u16, tc_port: u16, duration_s: f64) -> String {
    format!(
        "[control]\ntarget = \"far\"\nrate_hz = 10.0\n\n[coil]\nmodel = \"ideal\"\n\n[run]\nmode = \"realtime\"\nduration_s = {duration_s}\n\n[ground]\ntm_udp = \"127.0.0.1:{tm_port}\"\ntc_udp = \"127.0.0.1:{tc_port}\"\n"
    )
}

#[test]
fn operations_procedures_pass_through_yamcs_and_a_wrong_expectation_fails_at_its_step() {
    use fsw_core::ccsds::table::{
        Alarm, EVENT_SCHEDULE_EXECUTED, EVENT_SCHEDULE_INSERTED, PACKETS,
    };
    if !have("java (Yamcs needs Java 17)", java_ok()) || !have("python3 with pip", python_ok()) {
        return;
    }
    let t_test = Instant::now();
    let dir = out_dir("ground-procedures");
    let y = Yamcs::start(&dir).expect("yamcs-ctl.sh up");

    // The alarms Yamcs serves (its REST API) are the table's, level by level.
    let alarmed: Vec<_> = PACKETS
        .iter()
        .flat_map(|p| p.fields.iter())
        .filter(|f| f.alarm.is_some())
        .collect();
    let names: Vec<&str> = alarmed.iter().map(|f| f.name).collect();
    let served = y
        .tool(&["alarms", &names.join(",")])
        .expect("alarms from Yamcs");
    assert_eq!(served.len(), alarmed.len(), "{served:?}");
    for (f, got) in alarmed.iter().zip(&served) {
        assert_eq!(got["name"], f.name);
        let a = &got["alarm"];
        match f.alarm.unwrap() {
            Alarm::Limits(ls) => {
                let ranges = a["staticAlarmRange"].as_array().expect(f.name);
                assert_eq!(ranges.len(), ls.len(), "{}: {a}", f.name);
                for l in ls {
                    let r = ranges
                        .iter()
                        .find(|r| r["level"] == l.level.as_str().to_uppercase())
                        .unwrap_or_else(|| panic!("{}: no {:?} in {a}", f.name, l.level));
                    let bound = |k: &str, inf: f64| r[k].as_f64().unwrap_or(inf);
                    assert_eq!(
                        bound("minInclusive", f64::NEG_INFINITY),
                        l.min,
                        "{}",
                        f.name
                    );
                    assert_eq!(bound("maxInclusive", f64::INFINITY), l.max, "{}", f.name);
                }
            }
            Alarm::States(list) => {
                let states = a["enumerationAlarm"].as_array().expect(f.name);
                assert_eq!(states.len(), list.len());
                for (label, level) in list {
                    assert!(
                        states
                            .iter()
                            .any(|s| s["label"] == *label
                                && s["level"] == level.as_str().to_uppercase()),
                        "{}: {a}",
                        f.name
                    );
                }
            }
        }
    }

    // The far equilibrium in real time: the time-tagged set_target, the refusal, and a
    // procedure whose expectation is wrong.
    let far = dir.join("far");
    let sil = fly(
        write_scenario(&dir, "far", &far_rt(y.tm, y.tc, 100.0)),
        far.clone(),
    );
    // A parameter the procedure does not have is refused by name before it connects.
    let (code, bad) = y.procedure_with("far_scheduled_set_target", &["--set", "hold=20"]);
    assert_eq!(code, 2, "{bad}");
    assert!(
        bad.contains("no parameter 'hold'") && bad.contains("ahead_s=30, hold_s=60"),
        "{bad}"
    );
    let (code, a) = y.procedure_with(
        "far_scheduled_set_target",
        &["--set", "ahead_s=10", "--set", "hold_s=20"],
    );
    assert_eq!(code, 0, "{a}");
    assert!(
        a.contains("PASSED")
            && a.contains("scheduled 10 s ahead is accepted")
            && a.contains("for 20 s"),
        "{a}"
    );
    let (code, b) = y.procedure("rejected_command_reason");
    assert_eq!(code, 0, "{b}");
    let wrong = dir.join("wrong_reason.py");
    let text = std::fs::read_to_string(
        repo_root().join("deploy/ground/procedures/rejected_command_reason.py"),
    )
    .unwrap()
    .replace("0x0000000000000001", "0x0000000000000002")
    .replace(
        "os.path.join(os.path.dirname(os.path.abspath(__file__)), \"..\")",
        &format!(
            "{:?}",
            repo_root().join("deploy/ground").display().to_string()
        ),
    );
    std::fs::write(&wrong, text).unwrap();
    let (code, w) = y.procedure(wrong.to_str().unwrap());
    assert_eq!(code, 1, "{w}");
    assert!(
        w.contains(
            "FAIL step 2: load_gains for another formation is refused with the fsw's reason"
        ) && w.contains("FAILED at step 2"),
        "{w}"
    );
    let t_far = t_test.elapsed().as_secs_f64();
    sil.join().expect("the far run");

    // On board: the set_target went into the schedule and was executed once, at or after
    // its time; rho_ref moved at that cycle and not before.
    let p = tm_packets(&far);
    let ev = named(&p, "event");
    let of_kind = |k: u8| ev.iter().filter(move |e| e.u("event_kind") == u64::from(k));
    let inserted: Vec<_> = of_kind(EVENT_SCHEDULE_INSERTED).collect();
    let executed: Vec<_> = of_kind(EVENT_SCHEDULE_EXECUTED).collect();
    assert_eq!(
        (inserted.len(), executed.len()),
        (1, 1),
        "one insert, one execution"
    );
    let exec_t_ns = executed[0].u("event_t_ns");
    let s = named(&p, "fsw_state");
    let moved = s
        .iter()
        .find(|m| m.f("rho_ref_m") != s[0].f("rho_ref_m"))
        .expect("rho_ref moved");
    assert!(
        moved.u("t_ns") >= exec_t_ns,
        "rho_ref moved at {} before the execution at {exec_t_ns}",
        moved.u("t_ns")
    );
    let hk = housekeeping(&far);
    assert_eq!(hk.overruns, Some(0), "{hk}");

    // The near equilibrium: the mode alarm raised by set_mode safehold and cleared by
    // set_mode regulate.
    let near = dir.join("near");
    let sil = fly(
        write_scenario(&dir, "near", &rt_scenario(y.tm, y.tc, 12.0)),
        near.clone(),
    );
    let (code, c) = y.procedure("safehold_mode_alarm");
    assert_eq!(code, 0, "{c}");
    sil.join().expect("the near run");
    println!(
        "MEASURED procedures through Yamcs: alarms of {} parameters served as the table's; far: far_scheduled_set_target and rejected_command_reason passed, a wrong expectation failed at step 2 (at {t_far:.1} s); near: safehold_mode_alarm passed; whole test {:.1} s\n--- far_scheduled_set_target\n{a}--- rejected_command_reason\n{b}--- safehold_mode_alarm\n{c}",
        alarmed.len(),
        t_test.elapsed().as_secs_f64()
    );
}
