//! The ground segment against a real Yamcs (5.12.8 from PyPI, started by this test, stopped on
//! drop), checked through its REST API with yamcs-client:
//!
//! 1. a real-time run over UDP: every `fsw_state` packet the fsw sent is in Yamcs's
//!    parameter archive with the fsw's values bit for bit and its exact generation time;
//!    a `set_target` issued through Yamcs moves rho_ref and its acknowledgement comes
//!    back as an event; an out-of-range one is refused by the fsw with the reason;
//! 2. a lockstep run's `tm.ccsds` ingested through the file link gives telemetry.csv's
//!    values;
//! 3. Yamcs dies mid-run: the fsw flies on and counts what it could not send.
//!
//! The operations rehearsal against its own Yamcs (alarms and procedures) is the module
//! `alarms_and_procedures`, which starts this file's [`Yamcs`].
//!
//! One Yamcs start is shared by the three (about 10 s of the test's time). Java 17 and
//! the venv of `deploy/ground/yamcs-ctl.sh` are needed: missing, the test skips with the
//! reason, unless FLUXPIN_GROUND_REQUIRED=1 (.ci/run), where it fails.

use fluxpin_tests::ground::{
    ctl, free_tcp_port, free_udp_port, have, hex_bits, java_ok, named, python, python_ok,
    telemetry_bits, tm_packets, wait_for_link,
};
use fluxpin_tests::procs::housekeeping;
use fluxpin_tests::{out_dir, repo_root, sil_run, write_scenario, Telemetry};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

const LOCKSTEP: &str = "[control]\ntarget = \"far\"\nrate_hz = 10.0\n\n[initial]\nd_rho_m = 0.002\n\n[coil]\nmodel = \"ideal\"\n\n[run]\nmode = \"lockstep\"\nduration_s = 60.0\n";

pub(crate) fn rt_scenario(tm_port: u16, tc_port: u16, duration_s: f64) -> String {
    format!(
        "[control]\ntarget = \"near\"\nrate_hz = 10.0\n\n[run]\nmode = \"realtime\"\nduration_s = {duration_s}\n\n[ground]\ntm_udp = \"127.0.0.1:{tm_port}\"\ntc_udp = \"127.0.0.1:{tc_port}\"\n"
    )
}

/// A Yamcs of this test (its own directory and ports), stopped on drop.
pub(crate) struct Yamcs {
    env: Vec<(String, String)>,
    http: u16,
    pub(crate) tm: u16,
    pub(crate) tc: u16,
    dir: PathBuf,
}

impl Yamcs {
    pub(crate) fn start(dir: &Path) -> Result<Yamcs, String> {
        let (http, tm, tc) = (free_tcp_port(), free_udp_port(), free_udp_port());
        let y = Yamcs {
            env: vec![
                (
                    "FLUXPIN_YAMCS_DIR".into(),
                    dir.join("yamcs").display().to_string(),
                ),
                ("FLUXPIN_YAMCS_HTTP_PORT".into(), http.to_string()),
                ("FLUXPIN_YAMCS_TM_PORT".into(), tm.to_string()),
                ("FLUXPIN_YAMCS_TC_PORT".into(), tc.to_string()),
            ],
            http,
            tm,
            tc,
            dir: dir.join("yamcs"),
        };
        y.ctl("up")?;
        Ok(y)
    }

    fn ctl(&self, verb: &str) -> Result<String, String> {
        let o = Command::new("bash")
            .arg(ctl())
            .arg(verb)
            .envs(self.env.iter().map(|(a, b)| (a, b)))
            .output()
            .map_err(|e| e.to_string())?;
        let all =
            String::from_utf8_lossy(&o.stdout).to_string() + &String::from_utf8_lossy(&o.stderr);
        if o.status.success() {
            Ok(all)
        } else {
            Err(all.trim().to_string())
        }
    }

    /// `deploy/ground/yamcs_tool.py URL ARGS`: its JSON lines.
    pub(crate) fn tool(&self, args: &[&str]) -> Result<Vec<serde_json::Value>, String> {
        let url = format!("127.0.0.1:{}", self.http);
        let script = repo_root().join("deploy/ground/yamcs_tool.py");
        let mut a: Vec<&std::ffi::OsStr> = vec![script.as_os_str(), url.as_ref()];
        a.extend(args.iter().map(|s| std::ffi::OsStr::new(*s)));
        let out = python(&a)?;
        Ok(out
            .lines()
            .filter_map(|l| serde_json::from_str(l).ok())
            .collect())
    }
}

impl Yamcs {
    /// `sil ground procedure NAME --yamcs ...`: its exit code and its report (stdout and
    /// stderr).
    pub(crate) fn procedure(&self, name: &str) -> (i32, String) {
        self.procedure_with(name, &[])
    }

    /// [`Yamcs::procedure`] with more options (`--set NAME=VALUE`).
    pub(crate) fn procedure_with(&self, name: &str, more: &[&str]) -> (i32, String) {
        let o = Command::new(fluxpin_tests::bin("sil"))
            .args(["ground", "procedure", name, "--yamcs"])
            .arg(format!("127.0.0.1:{}", self.http))
            .args(["--instance", "fluxpin"])
            .args(more)
            .envs(self.env.iter().map(|(a, b)| (a, b)))
            .output()
            .expect("sil starts");
        (
            o.status.code().unwrap_or(-1),
            String::from_utf8_lossy(&o.stdout).to_string() + &String::from_utf8_lossy(&o.stderr),
        )
    }
}

impl Drop for Yamcs {
    fn drop(&mut self) {
        let _ = self.ctl("down");
    }
}

#[test]
fn a_real_yamcs_archives_a_live_run_bit_for_bit_ingests_tm_ccsds_and_commands_the_fsw() {
    if !have("java (Yamcs needs Java 17)", java_ok()) || !have("python3 with pip", python_ok()) {
        return;
    }
    let t_test = Instant::now();
    let dir = out_dir("ground-yamcs");
    let y = Yamcs::start(&dir).expect("yamcs-ctl.sh up");
    let t_up = t_test.elapsed().as_secs_f64();

    // 1. A real-time run over UDP, commanded through Yamcs while it flies.
    let sc = write_scenario(&dir, "rt", &rt_scenario(y.tm, y.tc, 12.0));
    let run = dir.join("rt");
    let sil = fly(sc, run.clone());
    std::thread::sleep(Duration::from_millis(500));
    let issued = y
        .tool(&[
            "command",
            "set_target",
            "rho_m=0.63",
            "rate_m_s=0",
            "--",
            "set_target",
            "rho_m=0.6",
            "rate_m_s=0",
        ])
        .expect("set_target through Yamcs");
    assert_eq!(issued.len(), 2, "{issued:?}");
    assert!(issued[0].get("id").is_some(), "{issued:?}");
    sil.join().expect("sil run");

    let p = tm_packets(&run);
    let s = named(&p, "fsw_state");
    let hk = housekeeping(&run);
    assert_eq!(hk.tm_udp_sent, Some(p.len() as u64), "{hk}");
    assert_eq!(hk.tm_udp_decimated, Some(0), "{hk}");
    assert_eq!(hk.tm_udp_errors, Some(0), "{hk}");
    assert_eq!(
        hk.tc_datagrams,
        Some(2),
        "both commands reached the fsw: {hk}"
    );
    let (t0, t1) = (s[0].u("time_unix_ms"), s.last().unwrap().u("time_unix_ms"));
    let names = "seq,t_ns,mode,flags,rho_m,rho_ref_m,u1_m_s,mu_cmd_am2";
    let got = y
        .tool(&[
            "params",
            names,
            &t0.to_string(),
            &t1.to_string(),
            "--expect",
            &s.len().to_string(),
            "--timeout",
            "60",
        ])
        .expect("archived parameters");
    assert_eq!(
        got.len(),
        s.len(),
        "every fsw_state packet sent is archived"
    );
    let by_seq: HashMap<u64, &serde_json::Value> = got
        .iter()
        .map(|r| (r["seq"].as_u64().unwrap(), r))
        .collect();
    let modes = ["standby", "regulate", "safehold"];
    for m in &s {
        let seq = m.u("seq");
        let r = by_seq
            .get(&seq)
            .unwrap_or_else(|| panic!("seq {seq} not archived"));
        assert_eq!(r["gen_ms"].as_u64(), Some(m.u("time_unix_ms")), "seq {seq}");
        for k in ["rho_m", "rho_ref_m", "u1_m_s", "mu_cmd_am2"] {
            assert_eq!(hex_bits(&r[k]), m.bits(k), "{k} at seq {seq}");
        }
        assert_eq!(r["t_ns"].as_u64(), Some(m.u("t_ns")), "seq {seq}");
        assert_eq!(r["flags"].as_u64(), Some(m.u("flags")), "seq {seq}");
        assert_eq!(
            r["mode"].as_str(),
            Some(modes[m.u("mode") as usize]),
            "seq {seq}"
        );
    }
    // The set_target moved rho_ref; both acknowledgements came back as events, archived
    // by Yamcs.
    let (first, last) = (s[0].f("rho_ref_m"), s.last().unwrap().f("rho_ref_m"));
    assert!(last > first && last <= 0.63, "rho_ref {first} -> {last}");
    let ev = y
        .tool(&[
            "params",
            "event_kind,event_source,event_tc_apid,event_accepted,event_reason",
            &t0.to_string(),
            &(t1 + 1000).to_string(),
            // The packet archive replayed: the two acks of one cycle share a
            // generation time, which the parameter archive keeps once.
            "--source",
            "replay",
            "--expect",
            "3",
            "--timeout",
            "30",
        ])
        .expect("events");
    let acks: Vec<&serde_json::Value> = ev.iter().filter(|e| e["event_tc_apid"] == 201).collect();
    assert!(
        acks.iter().any(|e| e["event_accepted"] == true
            && e["event_kind"] == "command_accepted"
            && e["event_reason"]
                .as_str()
                .is_some_and(|r| r.contains("target rho = 0.63"))),
        "{ev:#?}"
    );
    assert!(
        acks.iter().any(|e| e["event_accepted"] == false
            && e["event_reason"]
                .as_str()
                .is_some_and(|r| r.contains("0.6 m is out of range: allowed"))),
        "{ev:#?}"
    );
    let t_live = t_test.elapsed().as_secs_f64();

    // 2. A lockstep run's tm.ccsds through the file link: Yamcs's values are telemetry.csv's.
    let ls = dir.join("ls");
    let sc = write_scenario(&dir, "ls", LOCKSTEP);
    sil_run(&sc, &ls);
    let tel = telemetry_bits(&ls);
    let p = tm_packets(&ls);
    let s = named(&p, "fsw_state");
    let (t0, t1) = (s[0].u("time_unix_ms"), s.last().unwrap().u("time_unix_ms"));
    // Copied whole under another name, then renamed: the link never sees half a file.
    let part = y.dir.join("ls.part");
    std::fs::copy(ls.join("tm.ccsds"), &part).unwrap();
    std::fs::rename(&part, y.dir.join("incoming/ls.ccsds")).unwrap();
    let got = y
        .tool(&[
            "params",
            "seq,rho_m,mu_cmd_am2",
            &t0.to_string(),
            &t1.to_string(),
            "--source",
            "replay",
            "--expect",
            &s.len().to_string(),
            "--timeout",
            "60",
        ])
        .expect("replayed parameters");
    assert_eq!(got.len(), tel.len(), "every packet of tm.ccsds ingested");
    for r in &got {
        let seq = r["seq"].as_u64().unwrap();
        assert_eq!(
            (hex_bits(&r["rho_m"]), hex_bits(&r["mu_cmd_am2"])),
            tel[&seq],
            "seq {seq}"
        );
    }
    let t_file = t_test.elapsed().as_secs_f64();

    // 3. Yamcs dies mid-run: the fsw flies on and counts what it could not send.
    let sc = write_scenario(&dir, "rt2", &rt_scenario(y.tm, y.tc, 5.0));
    let run2 = dir.join("rt2");
    let sil = std::thread::spawn({
        let (sc, run2) = (sc.clone(), run2.clone());
        move || sil_run(&sc, &run2)
    });
    std::thread::sleep(Duration::from_secs(2));
    y.ctl("down").expect("yamcs-ctl.sh down");
    sil.join().expect("sil run completes without Yamcs");
    let hk = housekeeping(&run2);
    let errors = hk.tm_udp_errors.unwrap();
    assert!(errors > 0, "{hk}");
    assert_eq!(hk.overruns, Some(0), "{hk}");
    let rows = Telemetry::read(&run2).rows;
    assert!(rows >= 45, "{rows} telemetry rows");
    println!(
        "MEASURED Yamcs up in {t_up:.1} s; live run: {} fsw_state packets archived bit for bit, set_target 0.63 accepted and 0.6 refused, both acks archived as events (at {t_live:.1} s); lockstep tm.ccsds: {} packets through the file link equal to telemetry.csv (at {t_file:.1} s); Yamcs stopped mid-run: {errors} datagrams refused, {rows} rows flown, 0 overruns; whole test {:.1} s",
        by_seq.len(),
        got.len(),
        t_test.elapsed().as_secs_f64()
    );
}

/// Starts `sil run` of `sc` into `run` on a thread; returns once its link is open.
pub(crate) fn fly(sc: PathBuf, run: PathBuf) -> std::thread::JoinHandle<std::process::Output> {
    let h = std::thread::spawn({
        let run = run.clone();
        move || sil_run(&sc, &run)
    });
    wait_for_link(&run);
    h
}
