//! Faults with the real processes: `fsw` and `plant-sim` started
//! directly on their own instance id, killed with SIGKILL mid-run and restarted;
//! a test publisher that lies to the real `fsw`. Every child is killed by a Drop
//! guard if a test fails, and every wait has a hard timeout. Wall-clock figures
//! are printed (for RELIABILITY.md), never asserted: the assertions count cycles.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use fluxpin_tests::procs::{housekeeping, instance, panicked, Observer, Proc};
use fluxpin_tests::{out_dir, write_scenario, Telemetry};
use fsw_linux::runner::NO_STATE_SEQ;
use interfaces::scenario::Scenario;
use interfaces::{DipoleCommand, FswMode, PlantState, RejectReason};
use runtime::ipc::iceoryx2::node::{Node, NodeState, NodeView};
use runtime::ipc::iceoryx2::prelude::CallbackProgression;
use runtime::ipc::{self, IpcService, PlantLink, WaitMode};

const T: Duration = Duration::from_secs(20);

/// Far root (open-loop unstable), lockstep, long enough never to end by itself.
const LOCKSTEP_LONG: &str = r#"
[control]
target = "far"
rate_hz = 10.0
[initial]
d_rho_m = 0.002
[run]
duration_s = 100000.0
mode = "lockstep"
lockstep_timeout_s = 0.3
"#;

/// Near root (passively stable), real time, 10 Hz control, 100 Hz sensor.
const REALTIME: &str = r#"
[control]
target = "near"
rate_hz = 10.0
[initial]
d_rho_m = 0.002
[plant]
sensor_rate_hz = 100.0
[coil]
watchdog_timeout_s = 0.5
watchdog_ramp_am2_s = 0.5
safe_dipole_am2 = 0.3
[run]
duration_s = 6.0
mode = "realtime"
"#;

fn regulating(c: &DipoleCommand) -> bool {
    c.mode() == Ok(FswMode::Regulate) && !c.has_flag(DipoleCommand::FLAG_STATE_REJECTED)
}

/// Dead iceoryx2 nodes left on `instance` (0 once iceoryx2's dead-node cleanup ran).
fn dead_nodes(instance: &str) -> usize {
    let cfg = ipc::load_config().expect("iceoryx2 config").0;
    let mut n = 0;
    Node::<IpcService>::list(&cfg, |state| {
        if let NodeState::Dead(v) = &state {
            if v.details()
                .as_ref()
                .is_some_and(|d| d.name().as_str().ends_with(instance))
            {
                n += 1;
            }
        }
        CallbackProgression::Continue
    })
    .expect("node list");
    n
}

fn setup(test: &str, text: &str) -> (String, PathBuf, PathBuf) {
    let dir = out_dir(test);
    let sc = write_scenario(&dir, "s", text);
    (instance(test), dir, sc)
}

fn number_after(text: &str, key: &str) -> f64 {
    let at = text
        .find(key)
        .unwrap_or_else(|| panic!("{key:?} not in {text}"))
        + key.len();
    let rest = &text[at..];
    let end = rest
        .find(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-' || c == 'e'))
        .unwrap_or(rest.len());
    rest[..end]
        .parse()
        .unwrap_or_else(|e| panic!("{key}: {e} in {rest:.40}"))
}

fn line_with<'a>(text: &'a str, needle: &str) -> &'a str {
    text.lines()
        .find(|l| l.contains(needle))
        .unwrap_or_else(|| panic!("no line with {needle:?} in:\n{text}"))
}

#[test]
fn plant_killed_in_lockstep_fsw_safeholds_within_the_timeout_and_resumes_on_restart() {
    let (id, dir, sc) = setup("plant-kill-ls", LOCKSTEP_LONG);
    let s = Scenario::from_file(&sc).unwrap();
    let mut obs = Observer::new(&id);
    let mut fsw = Proc::spawn("fsw", &sc, &id, &dir.join("fsw"), &[], &[]);
    let mut plant = Proc::spawn("plant-sim", &sc, &id, &dir.join("plant1"), &[], &[]);
    obs.wait_cmd(T, |c| regulating(c) && c.seq > 50);
    plant.kill9();
    let t_kill = Instant::now();
    // The first command without a state is already SafeHold: within one
    // lockstep_timeout_s of the plant's death. At the far root a lost state first flies
    // Eq. 10 on the prediction of the last good state (phase predict), so the command
    // continues the law's last one (one period on), not mu_bar.
    let i = obs.wait_cmd(T, |c| c.seq == NO_STATE_SEQ);
    let first = obs.seen[i].1;
    let took = obs.seen[i].0 - t_kill;
    assert_eq!(first.mode(), Ok(FswMode::SafeHold), "{first:?}");
    let last_law = obs.seen[..i]
        .iter()
        .rev()
        .find(|(_, c)| regulating(c))
        .map(|(_, c)| c.mu_fp_am2)
        .expect("a Regulate command before the kill");
    assert!(
        (first.mu_fp_am2 - last_law).abs() < 5e-3,
        "{first:?} after the law's {last_law}"
    );
    fsw.wait_for_log("SafeHold off -> predict", T);
    assert!(first.has_flag(DipoleCommand::FLAG_STATE_REJECTED));
    let hk = obs.wait_hk(T, |h| h.rejects.get(RejectReason::Stale) >= 3);
    assert_eq!(hk.mode(), Ok(FswMode::SafeHold));
    assert!(fsw.alive(), "fsw must stay up without its plant");
    assert_eq!(
        fsw.count("plant lost"),
        1,
        "one event, not one per cycle:\n{}",
        fsw.stderr()
    );
    // A new plant on the same instance: a new epoch, a fresh sequence, Regulate again.
    let sc2 = write_scenario(
        &dir,
        "s2",
        &LOCKSTEP_LONG.replace("duration_s = 100000.0", "duration_s = 3.0"),
    );
    let mut plant2 = Proc::spawn("plant-sim", &sc2, &id, &dir.join("plant2"), &[], &[]);
    let (st, err) = plant2.wait(T);
    assert_eq!(st.code(), Some(0), "{err}");
    let (st, ferr) = fsw.wait(T);
    assert_eq!(st.code(), Some(0), "{ferr}");
    assert!(!panicked(&ferr) && !panicked(&err));
    assert_eq!(ferr.matches("plant lost").count(), 1, "{ferr}");
    assert!(ferr.contains("plant restarted (epoch"), "{ferr}");
    let hk = housekeeping(&dir.join("fsw"));
    assert_eq!(hk.plant_restarts, Some(1), "{hk}");
    assert_eq!(hk.peer_losses, Some(1), "{hk}");
    assert_eq!(hk.final_mode.as_deref(), Some("regulate"), "{hk}");
    let stale = hk.rejects.as_ref().unwrap()["stale"];
    assert!(stale >= 3, "{hk}");
    let t = Telemetry::read(&dir.join("plant2"));
    assert_eq!(t.rows, 30);
    // regulate_after_good_cycles = 3: the third good state of the new plant is answered in Regulate.
    assert_eq!(&t.mode[..2], ["safehold", "safehold"]);
    assert!(t.mode[2..].iter().all(|m| m == "regulate"), "{:?}", t.mode);
    assert_eq!(
        dead_nodes(&id),
        0,
        "iceoryx2 dead-node cleanup reclaimed the killed plant"
    );
    println!(
        "MEASURED plant kill -9 (lockstep, timeout {} s): first SafeHold command {:.3} s after the kill; {stale} stale cycles; resumed Regulate at state 2 of the restarted plant",
        s.run.lockstep_timeout_s,
        took.as_secs_f64()
    );
}

#[test]
fn plant_killed_in_real_time_fsw_safeholds_on_the_third_silent_period_and_resumes() {
    let (id, dir, sc) = setup("plant-kill-rt", REALTIME);
    let s = Scenario::from_file(&sc).unwrap();
    let mut obs = Observer::new(&id);
    let mut fsw = Proc::spawn("fsw", &sc, &id, &dir.join("fsw"), &[], &[]);
    let mut plant = Proc::spawn("plant-sim", &sc, &id, &dir.join("plant1"), &[], &[]);
    obs.wait_cmd(T, regulating);
    obs.wait_cmd(T, regulating);
    plant.kill9();
    let t_kill = Instant::now();
    let i = obs.wait_cmd(T, |c| c.mode() == Ok(FswMode::SafeHold));
    let safe = obs.seen[i];
    let last_good = (0..i)
        .rev()
        .find(|&j| !obs.seen[j].1.has_flag(DipoleCommand::FLAG_STATE_REJECTED))
        .expect("a good command before the loss");
    // Cycles i - last_good: the silent ones, the last of which already commands SafeHold.
    assert_eq!(i - last_good, 3, "{:?}", &obs.seen[last_good..=i]);
    assert_eq!(safe.1.mu_fp_am2, s.formation.mu_bar_am2);
    for (_, c) in &obs.seen[last_good + 1..i] {
        assert_eq!(
            c.mode(),
            Ok(FswMode::Regulate),
            "holds the last command before SafeHold"
        );
    }
    let period_ns = 100_000_000u64;
    let fsw_clock_ns = safe.1.t_ns - obs.seen[last_good].1.t_ns;
    let took = safe.0 - t_kill;
    std::thread::sleep(Duration::from_millis(500));
    assert!(fsw.alive());
    assert_eq!(fsw.count("plant lost"), 1, "{}", fsw.stderr());
    let sc2 = write_scenario(
        &dir,
        "s2",
        &REALTIME.replace("duration_s = 6.0", "duration_s = 1.5"),
    );
    let restarted = Instant::now();
    let mut plant2 = Proc::spawn("plant-sim", &sc2, &id, &dir.join("plant2"), &[], &[]);
    let j = obs.wait_cmd(T, regulating);
    let back = obs.seen[j].0;
    let (st, err) = plant2.wait(T);
    assert_eq!(st.code(), Some(0), "{err}");
    let (st, ferr) = fsw.wait(T);
    assert_eq!(st.code(), Some(0), "{ferr}");
    assert!(!panicked(&ferr));
    assert_eq!(ferr.matches("plant lost").count(), 1, "{ferr}");
    let hk = housekeeping(&dir.join("fsw"));
    assert_eq!(hk.plant_restarts, Some(1), "{hk}");
    assert_eq!(hk.peer_losses, Some(1), "{hk}");
    assert_eq!(dead_nodes(&id), 0);
    println!(
        "MEASURED plant kill -9 (real time, 10 Hz): SafeHold on silent cycle 3, {:.3} periods after the last good command by the fsw clock, {:.3} s after the kill; Regulate {:.3} s after the restarted plant started",
        fsw_clock_ns as f64 / period_ns as f64,
        took.as_secs_f64(),
        (back - restarted).as_secs_f64()
    );
}

#[test]
fn fsw_killed_in_real_time_coil_watchdog_ramps_to_safe_and_restarted_fsw_reconnects() {
    let (id, dir, sc) = setup(
        "fsw-kill-rt",
        &REALTIME.replace("duration_s = 6.0", "duration_s = 5.0"),
    );
    let mut obs = Observer::new(&id);
    let mut plant = Proc::spawn("plant-sim", &sc, &id, &dir.join("plant"), &[], &[]);
    let mut fsw1 = Proc::spawn("fsw", &sc, &id, &dir.join("fsw1"), &[], &[]);
    obs.wait_cmd(T, regulating);
    obs.wait_cmd(T, regulating);
    fsw1.kill9();
    plant.wait_for_log("coil at the safe dipole", T);
    let err = plant.stderr();
    let line = line_with(&err, "coil watchdog tripped");
    let since = number_after(line, "no command since t = ");
    let trip = number_after(line, "(exact trip ");
    let seen_at = number_after(line, "tripped at t = ");
    assert!((trip - since - 0.5).abs() < 1e-9, "{line}");
    assert!(
        seen_at >= trip && seen_at - trip < 0.0100001,
        "seen within one 10 ms tick: {line}"
    );
    let safe_at = number_after(line_with(&err, "coil at the safe dipole"), " at t = ");
    // Let the plant write a few telemetry rows (one per 0.1 s) at the safe dipole before
    // the new fsw commands again: without this pause a fast restart races the next row.
    std::thread::sleep(std::time::Duration::from_millis(350));
    // A fresh fsw takes the instance: the killed one's publisher was reclaimed by iceoryx2.
    let mut fsw2 = Proc::spawn("fsw", &sc, &id, &dir.join("fsw2"), &[], &[]);
    plant.wait_for_log("coil watchdog cleared", T);
    let (st, err) = plant.wait(T);
    assert_eq!(st.code(), Some(0), "{err}");
    let (st, ferr) = fsw2.wait(T);
    assert_eq!(st.code(), Some(0), "{ferr}");
    assert!(!panicked(&err) && !panicked(&ferr));
    let cleared = number_after(line_with(&err, "coil watchdog cleared"), "cleared at t = ");
    let t = Telemetry::read(&dir.join("plant"));
    // The plant kept integrating throughout: one row per 0.1 s of simulated time.
    let ts = t.col("t_s");
    assert!(
        ts.windows(2).all(|w| (w[1] - w[0] - 0.1).abs() < 0.011),
        "gap in {ts:?}"
    );
    assert!(*ts.last().unwrap() >= 4.9);
    let tripped = t.col("watchdog_tripped");
    let applied = t.col("mu_applied_am2");
    let at_safe = (0..t.rows)
        .filter(|&r| tripped[r] == 1.0 && applied[r] == 0.3)
        .count();
    assert!(at_safe >= 1, "rows at the safe dipole while tripped");
    assert_eq!(*tripped.last().unwrap(), 0.0, "cleared at the end");
    assert_eq!(dead_nodes(&id), 0);
    println!(
        "MEASURED fsw kill -9 (real time): last command t = {since} s, watchdog trip at exactly +{:.3} s (timeout 0.5 s), seen at {seen_at} s, safe dipole 0.3 A m^2 reached at {safe_at} s, cleared by the restarted fsw at {cleared} s; {} telemetry rows, none missing",
        trip - since,
        t.rows
    );
}

#[test]
fn fsw_killed_in_lockstep_plant_holds_restart_resumes_and_second_peers_are_refused() {
    let (id, dir, sc) = setup("fsw-kill-ls", LOCKSTEP_LONG);
    let mut obs = Observer::new(&id);
    let mut plant = Proc::spawn("plant-sim", &sc, &id, &dir.join("plant"), &[], &[]);
    let mut fsw1 = Proc::spawn("fsw", &sc, &id, &dir.join("fsw1"), &[], &[]);
    obs.wait_cmd(T, |c| regulating(c) && c.seq > 50);
    // A second fsw and a second plant on the same instance are refused, exit 3.
    let mut fsw_b = Proc::spawn("fsw", &sc, &id, &dir.join("fsw-b"), &[], &[]);
    let (st, e) = fsw_b.wait(T);
    assert_eq!(st.code(), Some(3), "{e}");
    assert!(
        e.contains("another fsw is already publishing on instance"),
        "{e}"
    );
    let mut plant_b = Proc::spawn("plant-sim", &sc, &id, &dir.join("plant-b"), &[], &[]);
    let (st, e2) = plant_b.wait(T);
    assert_eq!(st.code(), Some(3), "{e2}");
    assert!(e2.contains("another plant"), "{e2}");
    assert!(!panicked(&e) && !panicked(&e2));
    fsw1.kill9();
    plant.wait_for_log("no command for state", T);
    let line = line_with(&plant.stderr(), "no command for state").to_owned();
    let k = number_after(&line, "no command for state ") as u64;
    std::thread::sleep(Duration::from_millis(700)); // more timeouts: the plant keeps holding
    assert!(plant.alive());
    let mut fsw2 = Proc::spawn("fsw", &sc, &id, &dir.join("fsw2"), &[], &[]);
    plant.wait_for_log("arrived after", T);
    obs.wait_cmd(T, |c| regulating(c) && c.seq > k + 50);
    plant.signal(libc::SIGTERM);
    let (st, err) = plant.wait(T);
    assert_eq!(st.code(), Some(143), "{err}");
    let (st, ferr) = fsw2.wait(T);
    assert_eq!(st.code(), Some(0), "{ferr}");
    assert!(!panicked(&err) && !panicked(&ferr));
    assert_eq!(
        err.matches("no command for state").count(),
        1,
        "one warning:\n{err}"
    );
    let resumed = line_with(&err, "arrived after").to_owned();
    assert!(
        resumed.contains(&format!("command for state {k} arrived")),
        "{resumed}"
    );
    let t = Telemetry::read(&dir.join("plant"));
    let seq = t.col("seq");
    assert!(
        seq.iter().enumerate().all(|(i, s)| *s == i as f64),
        "rows 0..n, no gap, no repeat"
    );
    assert!(seq.len() as u64 > k + 50);
    assert_eq!(dead_nodes(&id), 0);
    println!(
        "MEASURED fsw kill -9 (lockstep): plant held state {k} ({}), restarted fsw answered it ({}); {} complete rows, second fsw/plant exit 3",
        line.trim(),
        resumed.trim(),
        t.rows
    );
}

#[test]
fn start_order_does_not_matter() {
    let text = LOCKSTEP_LONG
        .replace("duration_s = 100000.0", "duration_s = 20.0")
        .replace("lockstep_timeout_s = 0.3", "lockstep_timeout_s = 0.2");
    let mut csv = Vec::new();
    for plant_first in [true, false] {
        let name = if plant_first {
            "order-plant"
        } else {
            "order-fsw"
        };
        let (id, dir, sc) = setup(name, &text);
        let (first, second) = if plant_first {
            ("plant-sim", "fsw")
        } else {
            ("fsw", "plant-sim")
        };
        let out = |who: &str| dir.join(if who == "fsw" { "fsw" } else { "plant" });
        let mut a = Proc::spawn(first, &sc, &id, &out(first), &[], &[]);
        std::thread::sleep(Duration::from_millis(500)); // longer than the timeout
        let mut b = Proc::spawn(second, &sc, &id, &out(second), &[], &[]);
        let (sa, ea) = a.wait(T);
        let (sb, eb) = b.wait(T);
        assert_eq!((sa.code(), sb.code()), (Some(0), Some(0)), "{ea}\n{eb}");
        let fsw_err = if plant_first { eb } else { ea };
        assert!(!fsw_err.contains("plant lost"), "{fsw_err}");
        if !plant_first {
            assert!(fsw_err.contains("waiting for the plant"), "{fsw_err}");
        }
        csv.push(std::fs::read(dir.join("plant/telemetry.csv")).unwrap());
    }
    assert!(!csv[0].is_empty());
    assert!(csv[0] == csv[1], "telemetry depends on the start order");
}

/// A test publisher plays the plant to the real fsw and lies to it.
#[test]
fn bad_states_to_the_real_fsw_are_rejected_counted_and_commands_stay_in_limits() {
    let text = LOCKSTEP_LONG.replace("lockstep_timeout_s = 0.3", "lockstep_timeout_s = 2.0");
    let (id, dir, sc) = setup("bad-states", &text);
    let s = Scenario::from_file(&sc).unwrap();
    let p = s.formation;
    let period = 100_000_000u64;
    let mut fsw = Proc::spawn("fsw", &sc, &id, &dir.join("fsw"), &[], &[]);
    let node = ipc::node(&format!("fluxpin-test-plant-{id}")).unwrap();
    let link = PlantLink::plant(&node, &id, WaitMode::Event).unwrap();
    let x_bar = {
        let cfg = fsw_linux::config::controller_config(&s).unwrap();
        fsw_core::control::Controller::new(&cfg).unwrap().x_bar()
    };
    let good = |seq: u64| {
        let mut st = PlantState {
            seq,
            t_ns: seq * period,
            param_hash: p.hash(),
            epoch: 77,
            flags: PlantState::FLAG_LOCKSTEP,
            ..PlantState::default()
        };
        st.set_state_array(x_bar);
        st.rho_m += 0.001;
        st
    };
    let answers = std::cell::Cell::new(0u64);
    let send = |st: PlantState| {
        link.send(&st).unwrap();
        let c = link
            .recv_matching(Duration::from_secs(10), |c| c.seq == st.seq)
            .unwrap()
            .unwrap_or_else(|| panic!("no answer to {st:?}"));
        assert!(
            c.mu_fp_am2.is_finite() && (0.0..=10.0).contains(&c.mu_fp_am2),
            "{c:?}"
        );
        answers.set(answers.get() + 1);
        c
    };
    for k in 0..6 {
        assert_eq!(send(good(k)).mode(), Ok(FswMode::Regulate));
    }
    let mut bad = Vec::new();
    let with = |f: &dyn Fn(&mut PlantState)| {
        let mut st = good(6);
        f(&mut st);
        st
    };
    bad.push(("NaN rho", with(&|s| s.rho_m = f64::NAN)));
    bad.push(("+inf u2", with(&|s| s.u2_m_s = f64::INFINITY)));
    bad.push(("-inf theta1", with(&|s| s.theta1_rad = f64::NEG_INFINITY)));
    bad.push(("contact", with(&|s| s.rho_m = p.contact_rho_m() - 1e-4)));
    bad.push((
        "beyond s_max",
        with(&|s| s.rho_m = p.contact_rho_m() + p.s_max_m + 0.01),
    ));
    bad.push(("duplicate", good(5)));
    bad.push(("backwards", good(3)));
    bad.push(("future", with(&|s| s.t_ns = 6 * period + 10 * period)));
    bad.push(("far past", with(&|s| s.t_ns = 0)));
    bad.push(("other params", with(&|s| s.param_hash ^= 0xdead)));
    let mut last = None;
    for (i, (what, st)) in bad.iter().enumerate() {
        let c = send(*st);
        assert!(
            c.has_flag(DipoleCommand::FLAG_STATE_REJECTED),
            "{what}: {c:?}"
        );
        // SafeHold from the fifth bad cycle in a row (safehold_after_bad_cycles); at the
        // far root first Eq. 10 on the prediction (phase predict), close to mu_bar there.
        if i >= 4 {
            assert_eq!(c.mode(), Ok(FswMode::SafeHold), "{what}");
            assert!((c.mu_fp_am2 - p.mu_bar_am2).abs() < 0.05, "{what}: {c:?}");
        }
        last = Some(c);
    }
    assert!(last.is_some());
    let c = send(good(30)); // a jump: rejected, and the counter resynchronises on it
    assert!(c.has_flag(DipoleCommand::FLAG_STATE_REJECTED));
    let mut c = c;
    for k in 31..34 {
        c = send(good(k));
    }
    assert_eq!(c.mode(), Ok(FswMode::Regulate), "recovers after 3 good");
    let mut end = good(34);
    end.flags |= PlantState::FLAG_END_OF_RUN;
    link.send(&end).unwrap();
    let (st, err) = fsw.wait(T);
    assert_eq!(st.code(), Some(0), "{err}");
    assert!(!panicked(&err));
    assert_eq!(
        err.matches("refusing its states").count(),
        1,
        "param mismatch logged once: {err}"
    );
    let hk = housekeeping(&dir.join("fsw"));
    let r = hk.rejects.clone().unwrap();
    let want = [
        ("non_finite", 3),
        ("contact", 1),
        ("beyond_s_max", 1),
        ("duplicate", 1),
        ("out_of_order", 1),
        ("future_time", 1),
        ("past_time", 1),
        ("param_mismatch", 1),
        ("seq_jump", 1),
        ("stale", 0),
    ];
    for (k, n) in want {
        assert_eq!(r.get(k), Some(&n), "{k}: {hk}");
    }
    assert_eq!(hk.rejects_total, Some(11), "{hk}");
    assert_eq!(hk.cycles, Some(answers.get()));
    println!("MEASURED bad states through the real fsw: {r:?}");
    drop(node);
}
