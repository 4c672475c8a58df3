//! Operations on the board (`sil run --fsw-target qemu`): the answer to `schedule_list`
//! and rate-group health, as the Linux fsw gives them on the ground link.
//!
//! - The `schedule` packet (APID 103): the board sends its schedule's slots after a
//!   `schedule_list`'s acknowledgement, and the bridge builds the packet from them; the
//!   same scenario on the host and on the board gives the same packets, field for field
//!   (the generation time aside, which is the wall clock's).
//! - Overruns: the board judges each measured step against the control period at
//!   `[board] mcu_clock_hz` (`fsw_core::rate`, the Linux real-time loop's rule); a clock
//!   too slow for the step makes every such step an `overrun` event, counted in
//!   housekeeping; the default clock makes none. Housekeeping's `hk_step_max_ns` is each
//!   second's longest step at that clock, from board.csv's instruction counts.
//!
//! Needs the board's tools as `board_pil` does (skips with the reason otherwise).

use super::board_pil::{board_available, fly_both, ok, sil};
use fluxpin_tests::ground::{named, tm_packets, Packet};
use fluxpin_tests::procs::housekeeping;
use fluxpin_tests::{out_dir, write_scenario};
use fsw_core::ccsds::table::{EVENT_OVERRUN, SCHEDULE};
use interfaces::CommandKind;
use std::path::Path;

const S: u64 = 1_000_000_000;
const PERIOD_NS: u64 = 100_000_000;

/// The schedule scenario of the host's tests (a standby tagged for 5 s, 33 pings for
/// 15 s, the 33rd refused) with four `schedule-list`s: at 2 s (one queued), one tagged
/// from 3 s for 4 s (run from the schedule: the standby alone), at 7 s (all 32 slots
/// full) and at 16 s (empty again).
fn schedule_listing_scenario() -> String {
    let mut s = crate::schedule::lockstep_with_schedule();
    for (t_s, exec) in [(2.0, None), (3.0, Some(4.0)), (7.0, None), (16.0, None)] {
        s += &format!("\n[[events]]\nt_s = {t_s:?}\ncommand = \"schedule-list\"\n");
        if let Some(e) = exec {
            s += &format!("exec_time_s = {e:?}\n");
        }
    }
    s
}

/// Every `schedule` packet of a run: its sequence count and every field but the
/// generation time, as bits.
fn schedule_packets(dir: &Path) -> Vec<Vec<(String, u64)>> {
    let p = tm_packets(dir);
    named(&p, "schedule")
        .iter()
        .map(|s| {
            let mut v = vec![("seq_count".to_string(), u64::from(s.seq_count))];
            for f in SCHEDULE
                .fields
                .iter()
                .filter(|f| f.name != "sched_time_unix_ms")
            {
                let x = if f.name.ends_with("_exec_time_s") {
                    s.bits(f.name)
                } else {
                    s.u(f.name)
                };
                v.push((f.name.to_string(), x));
            }
            v
        })
        .collect()
}

fn field(p: &[(String, u64)], name: &str) -> u64 {
    p.iter()
        .find(|(n, _)| n == name)
        .unwrap_or_else(|| panic!("no {name}"))
        .1
}

#[test]
fn the_board_answers_schedule_list_with_the_hosts_schedule_packet() {
    if !board_available() {
        return;
    }
    let dir = out_dir("pil-schedule-packet");
    let sc = write_scenario(&dir, "sched-list", &schedule_listing_scenario());
    let (host, qemu) = fly_both(&sc, &dir);
    let (ph, pq) = (schedule_packets(&host), schedule_packets(&qemu));
    assert_eq!(ph.len(), 4, "four schedule_list answers on the host");
    assert_eq!(
        pq.len(),
        ph.len(),
        "as many schedule packets from the board"
    );
    for (k, (h, q)) in ph.iter().zip(&pq).enumerate() {
        for ((name, a), (_, b)) in h.iter().zip(q) {
            assert_eq!(a, b, "schedule packet {k}: {name} host {a} board {b}");
        }
    }
    // What they say: the host's own schedule, read independently of the board.
    let counts: Vec<(u64, u64)> = pq
        .iter()
        .map(|p| (field(p, "sched_t_ns"), field(p, "sched_count")))
        .collect();
    assert_eq!(
        counts,
        vec![(2 * S, 1), (4 * S, 1), (7 * S, 32), (16 * S, 0)],
        "(fsw time, queued) of each answer"
    );
    let first = &pq[0];
    assert_eq!(field(first, "sched_0_id"), 1);
    assert_eq!(field(first, "sched_0_exec_time_s"), 5.0f64.to_bits());
    assert_eq!(
        field(first, "sched_0_cmd_kind"),
        CommandKind::SetMode as u64
    );
    assert_eq!(field(first, "sched_1_id"), 0, "the rest empty");
    let full = &pq[2];
    // Ids 1 (the standby) and 2 (the tagged schedule_list) ran; the pings are 3..=34.
    assert_eq!(field(full, "sched_0_id"), 3);
    assert_eq!(field(full, "sched_31_id"), 34);
    assert_eq!(field(full, "sched_31_exec_time_s"), 15.0f64.to_bits());
    assert_eq!(field(full, "sched_31_cmd_kind"), CommandKind::Ping as u64);
    println!(
        "MEASURED schedule packets host {} board {}, identical but the generation time",
        ph.len(),
        pq.len()
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// 20 s of the far equilibrium at 10 Hz in lockstep, with `board` as its `[board]`.
fn rate_scenario(board: &str) -> String {
    format!(
        "[control]\ntarget = \"far\"\nrate_hz = 10.0\n\n[initial]\nd_rho_m = 0.002\n\n[coil]\nmodel = \"ideal\"\n\n[run]\nmode = \"lockstep\"\nduration_s = 20.0\n\n{board}"
    )
}

/// board.csv: (seq, guest instructions) per answered state.
fn board_steps(dir: &Path) -> Vec<(u64, u64)> {
    let text = std::fs::read_to_string(dir.join("board.csv")).expect("board.csv");
    let mut l = text.lines();
    assert_eq!(l.next(), Some("cycle,seq,instructions,redesigned"));
    l.map(|r| {
        let f: Vec<&str> = r.split(',').collect();
        (f[1].parse().unwrap(), f[2].parse().unwrap())
    })
    .collect()
}

/// What one board run says of its rate group: the overrun events, the housekeeping
/// packets, and housekeeping.json's counters, checked against board.csv at `clock_hz`.
/// Returns (overrun events, longest step in ns).
fn check_rate_group(dir: &Path, clock_hz: u64) -> (usize, u64) {
    let steps: Vec<(u64, u64)> = board_steps(dir)
        .into_iter()
        .map(|(seq, instructions)| (seq, fsw_core::rate::cycles_to_ns(instructions, clock_hz)))
        .collect();
    assert!(steps.len() >= 199, "{} answered states", steps.len());
    let over: Vec<u64> = steps
        .iter()
        .filter(|(_, ns)| *ns > PERIOD_NS)
        .map(|(seq, _)| *seq)
        .collect();
    let p = tm_packets(dir);
    let events: Vec<&Packet> = named(&p, "event")
        .into_iter()
        .filter(|e| e.u("event_kind") == u64::from(EVENT_OVERRUN))
        .collect();
    // One event per step over its budget, at that step's fsw time, saying so.
    let event_seqs: Vec<u64> = events
        .iter()
        .map(|e| e.u("event_t_ns") / PERIOD_NS)
        .collect();
    assert_eq!(
        event_seqs, over,
        "overrun events at exactly the steps over budget"
    );
    for e in &events {
        let why = e.text("event_reason");
        assert!(
            why.contains("overran") && why.contains("period 100000 us"),
            "{why}"
        );
    }
    // Housekeeping packets: each second's longest step, and the overruns so far.
    let hks = named(&p, "housekeeping");
    assert!(hks.len() >= 19, "{} housekeeping packets", hks.len());
    let mut from_ns = 0u64;
    for (i, h) in hks.iter().enumerate() {
        let t = h.u("hk_t_ns");
        let window = steps
            .iter()
            .filter(|(seq, _)| {
                let ts = seq * PERIOD_NS;
                (i == 0 || ts > from_ns) && ts <= t
            })
            .map(|(_, ns)| *ns);
        assert_eq!(
            h.u("hk_step_max_ns"),
            window.max().unwrap_or(0),
            "hk_step_max_ns of the packet at {t} ns"
        );
        let so_far = over.iter().filter(|seq| *seq * PERIOD_NS <= t).count() as u64;
        assert_eq!(h.u("hk_overruns"), so_far, "hk_overruns at {t} ns");
        from_ns = t;
    }
    let worst = steps.iter().map(|(_, ns)| *ns).max().unwrap_or(0);
    let hk = housekeeping(dir);
    assert_eq!(hk.overruns, Some(over.len() as u64), "{hk}");
    assert_eq!(hk.worst_step_ns, Some(worst), "{hk}");
    (events.len(), worst)
}

#[test]
fn board_steps_over_their_budget_at_the_mcu_clock_go_down_as_overruns() {
    if !board_available() {
        return;
    }
    let dir = out_dir("pil-rate-group");
    // 20 kHz: a 100 ms period is 2 000 cycles, and a step is about 2 800 instructions.
    let slow = write_scenario(
        &dir,
        "slow",
        &rate_scenario("[board]\nmcu_clock_hz = 20000.0\n"),
    );
    let slow_dir = dir.join("slow");
    ok(sil(&slow, &slow_dir, "qemu", &[]), "board run at 20 kHz");
    let (n_slow, worst_slow) = check_rate_group(&slow_dir, 20_000);
    assert!(
        n_slow >= 190,
        "nearly every step overruns at 20 kHz: {n_slow} events"
    );
    let default = write_scenario(&dir, "default", &rate_scenario(""));
    let default_dir = dir.join("default");
    ok(
        sil(&default, &default_dir, "qemu", &[]),
        "board run at the default clock",
    );
    let (n_default, worst_default) = check_rate_group(&default_dir, 168_000_000);
    assert_eq!(n_default, 0, "no overrun at 168 MHz");
    assert!(worst_default > 0, "the step max is measured");
    println!(
        "MEASURED board rate group: at 20 kHz {n_slow} overrun events, longest step {} ms; at 168 MHz none, longest step {} us",
        worst_slow as f64 * 1e-6,
        worst_default as f64 * 1e-3
    );
    let _ = std::fs::remove_dir_all(&dir);
}
