//! An outside iceoryx2 client joins a running pair (docs/iceoryx2-clients.md): the
//! Python example `deploy/ground/clients/plant_state_ping.py`, on the stock iceoryx2
//! Python binding (PyPI `iceoryx2` 0.10.0), reads `plant_state` of a real-time `sil run`
//! and pings its fsw over `ground_cmd` / `cmd_ack`.
//!
//! The venv comes from `deploy/ground/clients/setup.sh` (`$FLUXPIN_PYCLIENT_VENV`, else
//! `$CARGO_TARGET_DIR/pyclient-venv`, else `pyclient-venv` beside the binaries' profile
//! directory). Missing, the test prints `SKIPPED: <reason>` and passes, unless
//! `FLUXPIN_PYCLIENT_REQUIRED=1` (`.ci/run`, after installing it), where it fails.

use fluxpin_tests::procs::housekeeping;
use fluxpin_tests::{bin_dir, out_dir, repo_root, sil_run, write_scenario, Telemetry};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// The far equilibrium (Eq. 13) of the default formation, 5 mm out: rho starts at
/// rho0 + 5 mm and the fsw brings it back, slowly (about 2 mm in a minute).
const SCENARIO: &str = "[control]\ntarget = \"far\"\nrate_hz = 10.0\n\n[initial]\nd_rho_m = 0.005\n\n[coil]\nmodel = \"ideal\"\n\n[run]\nmode = \"realtime\"\nduration_s = 10.0\n";
/// rho0 of the far equilibrium (the fsw logs 0.7000141012 m) plus the scenario's 5 mm.
const RHO_START_M: f64 = 0.700_014_1 + 0.005;

fn required() -> bool {
    std::env::var("FLUXPIN_PYCLIENT_REQUIRED").is_ok_and(|v| v == "1")
}

/// The venv's python, or why there is none.
fn venv_python() -> Result<PathBuf, String> {
    let venv = match std::env::var_os("FLUXPIN_PYCLIENT_VENV").filter(|v| !v.is_empty()) {
        Some(v) => PathBuf::from(v),
        None => match std::env::var_os("CARGO_TARGET_DIR").filter(|v| !v.is_empty()) {
            Some(t) => repo_root().join(t).join("pyclient-venv"),
            None => bin_dir()
                .parent()
                .map_or_else(|| repo_root().join("target"), Path::to_path_buf)
                .join("pyclient-venv"),
        },
    };
    let py = venv.join("bin/python");
    if !py.exists() {
        return Err(format!(
            "no iceoryx2 Python venv at {} (deploy/ground/clients/setup.sh installs it)",
            venv.display()
        ));
    }
    let o = Command::new(&py)
        .args(["-c", "import iceoryx2"])
        .output()
        .map_err(|e| format!("{}: {e}", py.display()))?;
    if !o.status.success() {
        return Err(format!(
            "{} cannot import iceoryx2: {}",
            py.display(),
            String::from_utf8_lossy(&o.stderr).trim()
        ));
    }
    Ok(py)
}

/// Runs the example with `args`, killed after `limit`.
fn client(py: &Path, args: &[&str], limit: Duration) -> Output {
    let script = repo_root().join("deploy/ground/clients/plant_state_ping.py");
    let mut child = Command::new(py)
        .arg(script)
        .args(args)
        // The client's default config is the repository's deploy/iceoryx2.toml, the one
        // the pair loads; a FLUXPIN_ICEORYX2_CONFIG the test inherits reaches both alike.
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("python starts");
    let t = Instant::now();
    while child.try_wait().expect("poll the client").is_none() {
        if t.elapsed() > limit {
            let _ = child.kill();
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().expect("client output")
}

fn text(o: &Output) -> String {
    format!(
        "exit {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status.code(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// The instance id in fsw.log's first line `... fsw on instance ID: ...` (with or
/// without terminal colour codes around it).
fn instance_from_fsw_log(dir: &Path, timeout: Duration) -> String {
    let log = dir.join("fsw.log");
    let t = Instant::now();
    loop {
        let s = std::fs::read_to_string(&log).unwrap_or_default();
        if let Some(i) = s.find("fsw on instance ") {
            let id: String = s[i + "fsw on instance ".len()..]
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '_' || *c == '-')
                .collect();
            if !id.is_empty() {
                return id;
            }
        }
        assert!(
            t.elapsed() < timeout,
            "no `fsw on instance` line in {} after {timeout:?}",
            log.display()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// `key=value` fields of one `sample ...` line.
fn fields(line: &str) -> HashMap<&str, &str> {
    line.split_whitespace()
        .filter_map(|w| w.split_once('='))
        .collect()
}

#[test]
fn a_python_iceoryx2_client_reads_plant_state_and_pings_the_fsw() {
    let py = match venv_python() {
        Ok(p) => p,
        Err(why) => {
            assert!(!required(), "{why} (FLUXPIN_PYCLIENT_REQUIRED=1)");
            fluxpin_tests::skipped(&format!(
                "{why}; set FLUXPIN_PYCLIENT_REQUIRED=1 to fail instead"
            ));
            return;
        }
    };
    let dir = out_dir("pyclient");
    let sc = write_scenario(&dir, "rt", SCENARIO);
    let run = dir.join("rt");
    let sil = std::thread::spawn({
        let (sc, run) = (sc.clone(), run.clone());
        move || sil_run(&sc, &run)
    });
    let inst = instance_from_fsw_log(&run, Duration::from_secs(30));

    let o = client(
        &py,
        &[&inst, "--samples", "12", "--timeout-s", "10"],
        Duration::from_secs(30),
    );
    let out = String::from_utf8_lossy(&o.stdout).to_string();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert!(
        out.contains("root path /dev/shm/iceoryx2/") && out.contains("PlantState 104 bytes"),
        "{}",
        text(&o)
    );
    let samples: Vec<HashMap<&str, &str>> = out
        .lines()
        .filter(|l| l.starts_with("sample "))
        .map(fields)
        .collect();
    assert_eq!(samples.len(), 12, "{}", text(&o));
    let num = |s: &HashMap<&str, &str>, k: &str| -> f64 {
        s.get(k)
            .unwrap_or_else(|| panic!("no {k} in {s:?}"))
            .parse()
            .unwrap_or_else(|e| panic!("{k} in {s:?}: {e}"))
    };
    let mut last_seq = None;
    for s in &samples {
        let rho = num(s, "rho_m");
        assert!(
            (rho - RHO_START_M).abs() < 0.004,
            "rho_m {rho} m is not near the scenario's {RHO_START_M} m: {s:?}"
        );
        assert!(num(s, "mu_measured_am2").is_finite(), "{s:?}");
        assert_eq!(s.get("flags"), Some(&"0x0"), "{s:?}");
        let seq: u64 = s["seq"].parse().unwrap();
        assert!(
            last_seq.is_none_or(|l| seq > l),
            "seq not increasing: {s:?}"
        );
        last_seq = Some(seq);
    }
    let ack = out
        .lines()
        .find(|l| l.starts_with("ack "))
        .unwrap_or_else(|| panic!("no ack line: {}", text(&o)));
    assert!(ack.contains("accepted: pong"), "{ack}");
    assert!(
        out.lines()
            .last()
            .is_some_and(|l| l.starts_with("ok: 12 PlantState samples")),
        "{}",
        text(&o)
    );

    // No pair on that instance, and the right instance under iceoryx2's default root
    // path: both are "no_pair", exit 3, with the reason named.
    let o = client(
        &py,
        &[&format!("{inst}-nobody"), "--timeout-s", "0.3"],
        Duration::from_secs(20),
    );
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("error: no_pair"),
        "{}",
        text(&o)
    );
    let stock = dir.join("stock-root.toml");
    std::fs::write(&stock, "[global]\nroot-path = \"/tmp/iceoryx2/\"\n").unwrap();
    let o = client(
        &py,
        &[
            &inst,
            "--timeout-s",
            "0.3",
            "--config",
            stock.to_str().unwrap(),
        ],
        Duration::from_secs(20),
    );
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));

    sil.join().expect("sil run");
    // The instance the client joined is the run's, and the run is unharmed: the ping
    // counted once, the samples are the states the fsw logged (bit for bit where their
    // seq is a telemetry row).
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["instance"].as_str(), Some(inst.as_str()));
    assert_eq!(summary["exit"]["fsw"].as_i64(), Some(0), "{summary}");
    assert_eq!(summary["exit"]["plant_sim"].as_i64(), Some(0), "{summary}");
    let hk = housekeeping(&run);
    assert_eq!(hk.ground_commands_accepted, Some(1), "{hk}");
    let tel = Telemetry::read(&run);
    let by_seq: HashMap<u64, f64> = tel
        .col("seq")
        .iter()
        .zip(tel.col("rho_m"))
        .map(|(s, r)| (*s as u64, *r))
        .collect();
    for s in &samples {
        let seq: u64 = s["seq"].parse().unwrap();
        if let Some(r) = by_seq.get(&seq) {
            assert_eq!(r.to_bits(), num(s, "rho_m").to_bits(), "seq {seq}: {s:?}");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
