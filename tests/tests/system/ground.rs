//! The ground segment without a Yamcs: `tm.ccsds` in every run directory against telemetry.csv and
//! against an independent decoder driven by the XTCE file (Python ccsdspy, CRC by
//! binascii); telecommands over UDP, bad ones dropped, counted and reported while the
//! fsw flies on; the command-once rule for `sil cmd` and telecommands.

use fluxpin_tests::ground::{
    free_udp_port, have, hex_bits, named, python, python_ok, telemetry_bits, tm_packets,
    wait_for_link,
};
use fluxpin_tests::procs::{housekeeping, instance, Proc};
use fluxpin_tests::{out_dir, repo_root, sil_run, write_scenario};
use fsw_core::ccsds::codec::{encode, Value};
use fsw_core::ccsds::table::{PacketDef, TC_SET_MODE, TC_SET_TARGET};
use std::net::UdpSocket;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

/// 60 s of the far equilibrium in lockstep, no noise (the separation the fsw used is
/// telemetry.csv's, bit for bit).
pub const LOCKSTEP: &str = "[control]\ntarget = \"far\"\nrate_hz = 10.0\n\n[initial]\nd_rho_m = 0.002\n\n[coil]\nmodel = \"ideal\"\n\n[run]\nmode = \"lockstep\"\nduration_s = 60.0\n";

#[test]
fn lockstep_tm_ccsds_holds_every_cycle_and_an_xtce_driven_decoder_reads_telemetry_csv_values() {
    let dir = out_dir("ground-lockstep");
    let sc = write_scenario(&dir, "ls", LOCKSTEP);
    sil_run(&sc, &dir);
    let p = tm_packets(&dir);
    let s = named(&p, "fsw_state");
    let tel = telemetry_bits(&dir);
    assert_eq!(s.len(), 600, "one fsw_state per control cycle");
    assert_eq!(s.len(), tel.len(), "one fsw_state per telemetry.csv row");
    // Housekeeping once per second of simulated time: t = 0, 1, ..., 59 s.
    let hk = named(&p, "housekeeping");
    assert_eq!(hk.len(), 60);
    for (i, h) in hk.iter().enumerate() {
        assert_eq!(h.u("hk_t_ns"), i as u64 * 1_000_000_000);
    }
    for (k, m) in s.iter().enumerate() {
        let seq = m.u("seq");
        assert_eq!(seq, k as u64, "in order");
        assert_eq!(m.seq_count, (k % 16384) as u16, "CCSDS count per APID");
        let (rho, mu) = tel[&seq];
        assert_eq!(m.bits("rho_m"), rho, "rho_m at seq {seq}");
        assert_eq!(m.bits("mu_cmd_am2"), mu, "mu_cmd_am2 at seq {seq}");
        assert_eq!(m.u("t_ns"), seq * 100_000_000);
    }
    // Generation times: run start + simulated time, in whole ms.
    let t0 = s[0].u("time_unix_ms");
    assert!(s
        .iter()
        .all(|m| m.u("time_unix_ms") == t0 + m.u("seq") * 100));
    // A mode change standby -> regulate, as an event.
    let ev = named(&p, "event");
    assert!(
        ev.iter()
            .any(|e| e.text("event_reason").contains("standby -> regulate")),
        "{ev:?}"
    );
    let hkj = housekeeping(&dir);
    assert_eq!(hkj.tm_packets, Some(p.len() as u64), "{hkj}");

    if !have("python3 with pip (for ccsdspy)", python_ok()) {
        return;
    }
    let t = Instant::now();
    let out = python(&[
        repo_root().join("deploy/ground/xtce_decode.py").as_os_str(),
        repo_root()
            .join("deploy/ground/fluxpin.xtce.xml")
            .as_os_str(),
        dir.join("tm.ccsds").as_os_str(),
        "fsw_state".as_ref(),
        "seq".as_ref(),
        "rho_m".as_ref(),
        "mu_cmd_am2".as_ref(),
    ])
    .expect("xtce_decode.py reads tm.ccsds");
    let rows: Vec<serde_json::Value> = out
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(rows.len(), tel.len());
    for r in &rows {
        let seq = r["seq"].as_u64().unwrap();
        assert_eq!(
            (hex_bits(&r["rho_m"]), hex_bits(&r["mu_cmd_am2"])),
            tel[&seq],
            "seq {seq}"
        );
    }
    println!(
        "MEASURED ccsdspy (XTCE-driven, CRC checked by binascii) read {} fsw_state packets of tm.ccsds equal to telemetry.csv's rho_m and mu_cmd_am2 bit for bit, in {:.2} s",
        rows.len(),
        t.elapsed().as_secs_f64()
    );
}

/// The independent decoder fails on a flipped byte: the CRC check is live.
#[test]
fn the_independent_decoder_refuses_a_corrupted_tm_ccsds() {
    if !have("python3 with pip (for ccsdspy)", python_ok()) {
        return;
    }
    let dir = out_dir("ground-corrupt");
    let sc = write_scenario(&dir, "ls", &LOCKSTEP.replace("60.0", "5.0"));
    sil_run(&sc, &dir);
    let mut b = std::fs::read(dir.join("tm.ccsds")).unwrap();
    // Walk the primary headers to the first fsw_state packet (APID 100); flip a bit
    // inside its rho_m (offset 35 in the packet).
    let mut at = 0;
    while u16::from_be_bytes([b[at], b[at + 1]]) & 0x7FF != 100 {
        at += usize::from(u16::from_be_bytes([b[at + 4], b[at + 5]])) + 7;
    }
    b[at + 36] ^= 0x01;
    std::fs::write(dir.join("bad.ccsds"), &b).unwrap();
    let e = python(&[
        repo_root().join("deploy/ground/xtce_decode.py").as_os_str(),
        repo_root()
            .join("deploy/ground/fluxpin.xtce.xml")
            .as_os_str(),
        dir.join("bad.ccsds").as_os_str(),
        "fsw_state".as_ref(),
    ])
    .expect_err("a flipped bit must fail the CRC");
    assert!(e.contains("bad CRC"), "{e}");
}

pub fn rt_scenario(tm_port: u16, tc_port: u16, duration_s: f64) -> String {
    format!(
        "[control]\ntarget = \"near\"\nrate_hz = 10.0\n\n[run]\nmode = \"realtime\"\nduration_s = {duration_s}\n\n[ground]\ntm_udp = \"127.0.0.1:{tm_port}\"\ntc_udp = \"127.0.0.1:{tc_port}\"\n"
    )
}

fn tc(def: &PacketDef, seq: u16, v: &[Value<'_>]) -> Vec<u8> {
    let mut b = [0u8; 256];
    let n = encode(def, seq, v, &mut b).unwrap();
    b[..n].to_vec()
}

#[test]
fn bad_telecommands_are_dropped_counted_and_the_fsw_flies_on_without_a_ground() {
    let dir = out_dir("ground-badtc");
    // Telemetry to a port nobody listens on: a Yamcs that is not running.
    let (tm_port, tc_port) = (free_udp_port(), free_udp_port());
    let sc = write_scenario(&dir, "rt", &rt_scenario(tm_port, tc_port, 6.0));
    let inst = instance("badtc");
    let mut fsw = Proc::spawn("fsw", &sc, &inst, &dir, &[], &[]);
    let mut plant = Proc::spawn("plant-sim", &sc, &inst, &dir, &[], &[]);
    wait_for_link(&dir);
    std::thread::sleep(Duration::from_millis(1500));
    let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
    let to = ("127.0.0.1", tc_port);
    let good = tc(
        &TC_SET_TARGET,
        1,
        &[Value::F64(0.63), Value::F64(0.0), Value::F64(0.0)],
    );
    let mut bad_crc = good.clone();
    bad_crc[9] ^= 0x10;
    let mut wrong_apid = good.clone();
    wrong_apid[1] = 0x77;
    let junk: Vec<&[u8]> = vec![
        b"garbage that is not a packet",
        &good[..5],
        &good[..good.len() - 3],
        &[0x10u8; 3000],
        &bad_crc,
        &wrong_apid,
    ];
    for j in &junk {
        tx.send_to(j, to).unwrap();
    }
    let out_of_range = tc(
        &TC_SET_TARGET,
        2,
        &[Value::F64(f64::INFINITY), Value::F64(0.0), Value::F64(0.0)],
    );
    let unreachable = tc(
        &TC_SET_TARGET,
        3,
        &[Value::F64(0.6), Value::F64(0.0), Value::F64(0.0)],
    );
    tx.send_to(&out_of_range, to).unwrap();
    tx.send_to(&unreachable, to).unwrap();
    tx.send_to(&good, to).unwrap();
    std::thread::sleep(Duration::from_millis(300));
    tx.send_to(&good, to).unwrap(); // the same (APID, count): replayed
    let (status, _) = plant.wait(Duration::from_secs(60));
    assert!(status.success());
    let (status, err) = fsw.wait(Duration::from_secs(30));
    assert!(status.success(), "{err}");
    let hk = housekeeping(&dir);
    assert_eq!(hk.tc_datagrams, Some(10), "{hk}");
    assert_eq!(
        (
            hk.tc_malformed,
            hk.tc_truncated,
            hk.tc_oversized,
            hk.tc_bad_crc,
            hk.tc_wrong_apid,
            hk.tc_replayed,
            hk.tc_out_of_range
        ),
        (
            Some(1),
            Some(2),
            Some(1),
            Some(1),
            Some(1),
            Some(1),
            Some(1)
        ),
        "{hk}"
    );
    assert_eq!(hk.tc_dropped.unwrap(), 8);
    // Executed: the good one (accepted) and the unreachable target (refused by the fsw).
    assert_eq!(
        (
            hk.ground_commands_accepted.unwrap(),
            hk.ground_commands_rejected.unwrap()
        ),
        (1, 1),
        "{hk}"
    );
    assert!(
        hk.tm_udp_errors.unwrap() > 0,
        "nobody listening is counted: {hk}"
    );
    let p = tm_packets(&dir);
    let reasons: Vec<String> = named(&p, "event")
        .iter()
        .map(|e| e.text("event_reason"))
        .collect();
    for want in [
        "bad CRC",
        "truncated",
        "oversized",
        "APID",
        "replayed",
        "rho_m = inf",
        "target rho = 0.63",
    ] {
        assert!(
            reasons.iter().any(|r| r.contains(want)),
            "{want} in {reasons:#?}"
        );
    }
    // The fsw flew every cycle and the good target moved rho_ref.
    let s = named(&p, "fsw_state");
    assert!(s.len() >= 55, "{} states", s.len());
    let (first, last) = (s[0].f("rho_ref_m"), s.last().unwrap().f("rho_ref_m"));
    assert!(last > first && last <= 0.63, "rho_ref {first} -> {last}");
    // Every event is stamped with the clock of the cycle it happened in (CLOCK_MONOTONIC
    // here), so Yamcs files it among the run's states.
    let (ta, tb) = (s[0].u("t_ns"), s.last().unwrap().u("t_ns"));
    for e in named(&p, "event") {
        let t = e.u("event_t_ns");
        assert!(
            (ta..=tb).contains(&t),
            "event at {t} ns outside the run's {ta} ..= {tb}: {e:?}"
        );
    }
    // The loop was never blocked: no overrun.
    assert_eq!(hk.overruns.unwrap(), 0, "{hk}");
    println!(
        "MEASURED 10 telecommand datagrams: 8 dropped with their reason, 1 refused by the fsw, 1 executed (rho_ref {first} -> {last} m); {} telemetry datagrams refused (nobody listening), {} cycles, 0 overruns",
        hk.tm_udp_errors.unwrap(),
        hk.cycles.unwrap()
    );
}

#[test]
fn a_command_sent_before_the_fsw_started_is_never_executed() {
    let dir = out_dir("ground-once");
    let (tm_port, tc_port) = (free_udp_port(), free_udp_port());
    let sc = write_scenario(&dir, "rt", &rt_scenario(tm_port, tc_port, 3.0));
    let inst = instance("once");
    // sil cmd waits up to 5 s for an answer; the fsw starts while it waits, and the
    // service hands the new subscriber the last sample.
    let cmd = Command::new(fluxpin_tests::bin("sil"))
        .args(["cmd", &inst, "set-target", "0.63"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // A telecommand sent before the fsw opened its socket.
    let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
    tx.send_to(
        &tc(&TC_SET_MODE, 1, &[Value::U8(2), Value::F64(0.0)]),
        ("127.0.0.1", tc_port),
    )
    .unwrap();
    std::thread::sleep(Duration::from_millis(700));
    let mut fsw = Proc::spawn("fsw", &sc, &inst, &dir, &[], &[]);
    let mut plant = Proc::spawn("plant-sim", &sc, &inst, &dir, &[], &[]);
    let o = cmd.wait_with_output().unwrap();
    let said = String::from_utf8_lossy(&o.stdout).to_string() + &String::from_utf8_lossy(&o.stderr);
    assert!(plant.wait(Duration::from_secs(60)).0.success());
    let (st, err) = fsw.wait(Duration::from_secs(30));
    assert!(st.success(), "{err}");
    // The fsw saw it and refused it, with the reason, to sil cmd (exit 1).
    assert_eq!(o.status.code(), Some(1), "{said}\n{err}");
    assert!(said.contains("sent before this fsw started"), "{said}");
    let hk = housekeeping(&dir);
    assert_eq!(hk.ground_commands_accepted, Some(0), "{hk}");
    assert_eq!(hk.ground_commands_rejected, Some(1), "{hk}");
    assert_eq!(hk.tc_datagrams, Some(0), "{hk}");
    let p = tm_packets(&dir);
    let s = named(&p, "fsw_state");
    assert!(
        s.iter()
            .all(|m| m.bits("rho_ref_m") == s[0].bits("rho_ref_m")),
        "rho_ref moved"
    );
    assert!(
        s.iter().all(|m| m.u("mode") != 2),
        "the early set_mode safehold ran"
    );
    // The refusal went down as an event too.
    assert!(named(&p, "event").iter().any(|e| e.u("event_accepted") == 0
        && e.text("event_reason")
            .contains("sent before this fsw started")));
}

/// `sil ground up` without Java, and `sil ground install` without python3: one line on
/// stderr naming what is missing, exit 1, nothing started.
#[test]
fn sil_ground_says_in_one_line_what_is_missing() {
    let dir = out_dir("ground-missing");
    // A PATH with bash and dirname only: no java, no python3.
    let bin = dir.join("bin");
    std::fs::create_dir_all(&bin).unwrap();
    for tool in ["bash", "dirname"] {
        let at = ["/usr/bin", "/bin"]
            .iter()
            .map(|d| Path::new(d).join(tool))
            .find(|p| p.exists())
            .unwrap_or_else(|| panic!("{tool} not found"));
        std::os::unix::fs::symlink(at, bin.join(tool)).unwrap();
    }
    for (verb, want) in [("up", "java not found"), ("install", "python3 not found")] {
        let o = Command::new(fluxpin_tests::bin("sil"))
            .args(["ground", verb])
            .env("PATH", &bin)
            .env("FLUXPIN_YAMCS_DIR", dir.join("yamcs"))
            .env("FLUXPIN_YAMCS_VENV", dir.join("no-venv"))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "sil ground {verb}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "sil ground {verb}: {err}");
        assert!(
            err.starts_with("sil ground: cannot") && err.contains(want),
            "sil ground {verb}: {err}"
        );
        assert!(!dir.join("yamcs/yamcs.pid").exists(), "nothing started");
    }
}
