//! End-to-end tests of `sil campaign` and `sil campaign-merge` with the real
//! plant-sim and fsw (found next to `sil`; under `cargo test` they are built
//! if missing). Every run is its own pair on a fresh iceoryx2 instance; every
//! `sil` call has a hard timeout and is killed (with its children) past it.

use std::os::unix::fs::PermissionsExt;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

const SIL: &str = env!("CARGO_BIN_EXE_sil");

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("workspace root")
        .to_path_buf()
}

/// Runs `sil args` in `dir` with `env`; kills its process group after `limit`.
fn sil(dir: &Path, args: &[&str], env: &[(&str, &str)], limit: Duration) -> Output {
    let mut cmd = Command::new(SIL);
    cmd.args(args)
        .current_dir(dir)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .process_group(0);
    for (k, v) in env {
        cmd.env(k, v);
    }
    let mut child = cmd.spawn().expect("spawn sil");
    let until = Instant::now() + limit;
    while child.try_wait().expect("wait").is_none() {
        if Instant::now() > until {
            // SAFETY: kill(2) on the group we created; no memory is touched.
            unsafe {
                libc::kill(-(child.id() as i32), libc::SIGKILL);
            }
            let o = child.wait_with_output().expect("output");
            panic!(
                "sil {args:?} still running after {limit:?}; killed. stderr:\n{}",
                String::from_utf8_lossy(&o.stderr)
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().expect("output")
}

fn ok(o: &Output, what: &str) {
    assert!(
        o.status.success(),
        "{what}: {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status,
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}

fn read(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn campaign_file(dir: &Path, body: &str) -> PathBuf {
    campaign_on(dir, "far-controlled.toml", body)
}

/// A campaign file `c.toml` in `dir` on the shipped scenario `base`.
fn campaign_on(dir: &Path, base: &str, body: &str) -> PathBuf {
    let base = repo().join("deploy/scenarios").join(base);
    let p = dir.join("c.toml");
    std::fs::write(
        &p,
        format!(
            "[campaign]\nbase = {:?}\n{body}",
            base.display().to_string()
        ),
    )
    .unwrap();
    p
}

#[test]
fn two_shards_merge_into_the_unsharded_campaign_and_one_run_reruns_alone() {
    let t = tempfile::tempdir().unwrap();
    let d = t.path();
    // A tight band so that some runs fail (not_settled): failures take the same path as successes.
    let c = campaign_file(
        d,
        r#"runs = 6
master_seed = 11
keep = "all"
[success]
settle_band_m = 1.0e-4
settle_window_s = 50.0
[base.run]
duration_s = 200.0
[dispersions]
initial.d_rho_m = { dist = "uniform", min = -0.003, max = 0.003 }
formation.d0_m = { dist = "normal", mean = 0.02, sd = 0.001 }
formation.m2_kg = { dist = "truncated_normal", mean = 100, sd = 2.5, min = 95, max = 105 }
"#,
    );
    let c = c.to_str().unwrap();
    let lim = Duration::from_secs(60);
    ok(
        &sil(
            d,
            &["campaign", c, "--out", "full", "--jobs", "2"],
            &[],
            lim,
        ),
        "full",
    );
    ok(
        &sil(
            d,
            &["campaign", c, "--out", "s0", "--shard", "0/2", "-j", "1"],
            &[],
            lim,
        ),
        "shard 0",
    );
    ok(
        &sil(
            d,
            &["campaign", c, "--out", "s1", "--shard", "1/2", "-j", "2"],
            &[],
            lim,
        ),
        "shard 1",
    );
    ok(
        &sil(
            d,
            &["campaign-merge", "s1", "s0", "--out", "merged"],
            &[],
            lim,
        ),
        "merge",
    );
    let full = read(&d.join("full/runs.csv"));
    assert_eq!(full, read(&d.join("merged/runs.csv")), "runs.csv differs");
    assert_eq!(
        read(&d.join("full/summary.json")),
        read(&d.join("merged/summary.json"))
    );
    let text = String::from_utf8(full).unwrap();
    assert_eq!(text.lines().count(), 7, "{text}");
    let s0 = String::from_utf8(read(&d.join("s0/runs.csv"))).unwrap();
    assert!(s0
        .lines()
        .skip(1)
        .all(|l| l.split(',').next().unwrap().parse::<u64>().unwrap() % 2 == 0));
    for f in [
        "hist_final_minus_target.svg",
        "vs_formation_d0_m.svg",
        "campaign.json",
    ] {
        assert!(d.join("full").join(f).is_file(), "{f}");
    }
    let summary: serde_json::Value =
        serde_json::from_slice(&read(&d.join("full/summary.json"))).unwrap();
    assert_eq!(summary["runs_recorded"], 6);
    assert!(summary["success"]["wilson_95"]["lo"].as_f64().unwrap() >= 0.0);

    // --only reproduces run 4: its telemetry and its row, bit for bit.
    ok(
        &sil(
            d,
            &["campaign", c, "--out", "only4", "--only", "4"],
            &[],
            lim,
        ),
        "only",
    );
    assert_eq!(
        read(&d.join("full/runs/000004/telemetry.csv")),
        read(&d.join("only4/runs/000004/telemetry.csv"))
    );
    let row = |p: &str| {
        String::from_utf8(read(&d.join(p)))
            .unwrap()
            .lines()
            .find(|l| l.starts_with("4,"))
            .map(str::to_string)
    };
    assert_eq!(row("full/runs.csv"), row("only4/runs.csv"));
    assert!(row("full/runs.csv").is_some());

    // Merging an incomplete set is refused, naming what is missing.
    let o = sil(d, &["campaign-merge", "s0", "--out", "m2"], &[], lim);
    assert!(!o.status.success());
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("missing"),
        "{o:?}"
    );
}

/// The campaign's default loop (the runner and the plant cycle in one thread) and
/// `--loop ipc` (a plant-sim/fsw pair over iceoryx2 per run) give the same bytes:
/// runs.csv, summary.json, and every kept run's telemetry.csv and reference.csv; with
/// a filter also its estimate.csv. Failing runs (a tight band, contact-prone spreads)
/// and the early end of a run that touches are in the set.
#[test]
fn in_process_and_ipc_campaigns_are_the_same_bytes() {
    let lim = Duration::from_secs(120);
    let cases = [
        (
            "far-controlled.toml",
            r#"runs = 6
master_seed = 5
keep = "all"
[success]
settle_band_m = 1.0e-3
settle_window_s = 50.0
[base.run]
duration_s = 150.0
[dispersions]
initial.d_rho_m = { dist = "uniform", min = -0.003, max = 0.003 }
initial.d_u1_m_s = { dist = "uniform", min = -0.005, max = 0.001 }
"#,
            &["telemetry.csv", "reference.csv"][..],
        ),
        (
            "far-relative.toml",
            r#"runs = 2
master_seed = 9
keep = "all"
[success]
settle_band_m = 1.0e-3
settle_window_s = 20.0
[base.run]
duration_s = 60.0
[dispersions]
initial.d_rho_m = { dist = "uniform", min = -0.003, max = 0.003 }
"#,
            &["telemetry.csv", "reference.csv", "estimate.csv"][..],
        ),
    ];
    let mut outcomes = Vec::new();
    for (base, body, files) in cases {
        let t = tempfile::tempdir().unwrap();
        let d = t.path();
        let c = campaign_on(d, base, body);
        let c = c.to_str().unwrap();
        ok(
            &sil(d, &["campaign", c, "--out", "inproc"], &[], lim),
            "in-process",
        );
        ok(
            &sil(
                d,
                &["campaign", c, "--out", "ipc", "--loop", "ipc"],
                &[],
                lim,
            ),
            "ipc",
        );
        for f in ["runs.csv", "summary.json"] {
            assert!(
                read(&d.join("inproc").join(f)) == read(&d.join("ipc").join(f)),
                "{base}: {f} differs between the loops"
            );
        }
        let runs = String::from_utf8(read(&d.join("ipc/runs.csv"))).unwrap();
        let header: Vec<&str> = runs.lines().next().unwrap().split(',').collect();
        let at = header.iter().position(|h| *h == "outcome").unwrap();
        outcomes.extend(
            runs.lines()
                .skip(1)
                .map(|l| l.split(',').nth(at).unwrap().to_string()),
        );
        for e in std::fs::read_dir(d.join("ipc/runs")).unwrap() {
            let run = e.unwrap().file_name();
            for f in files {
                let a = d.join("inproc/runs").join(&run).join(f);
                let b = d.join("ipc/runs").join(&run).join(f);
                assert!(read(&a) == read(&b), "{base}: run {run:?}: {f} differs");
            }
        }
        let timing: serde_json::Value =
            serde_json::from_slice(&read(&d.join("inproc/timing.json"))).unwrap();
        assert_eq!(timing["loop"], "in-process");
    }
    // Every kind of run was compared: passed, failed, and ended early by a contact.
    for o in ["ok", "not_settled", "contact"] {
        assert!(outcomes.iter().any(|x| x == o), "no {o} run: {outcomes:?}");
    }
}

/// A campaign keeps the flight log of every run it keeps (by default the failed ones),
/// in both loops, and `sil replay` re-flies such a run alone from it: identical, every
/// cycle of its telemetry. A passing run leaves no directory. A run that touched
/// (ended early) is in the set, so a log shorter than the run is replayed too.
#[test]
fn a_failed_run_keeps_its_flight_log_and_replays_identical() {
    let lim = Duration::from_secs(120);
    let t = tempfile::tempdir().unwrap();
    let d = t.path();
    // keep = "failed" by default; these draws give ok, not_settled and contact runs.
    let c = campaign_file(
        d,
        r#"runs = 6
master_seed = 5
[success]
settle_band_m = 1.0e-3
settle_window_s = 50.0
[base.run]
duration_s = 150.0
[dispersions]
initial.d_rho_m = { dist = "uniform", min = -0.003, max = 0.003 }
initial.d_u1_m_s = { dist = "uniform", min = -0.005, max = 0.001 }
"#,
    );
    let c = c.to_str().unwrap();
    for how in ["in-process", "ipc"] {
        ok(
            &sil(d, &["campaign", c, "--out", how, "--loop", how], &[], lim),
            how,
        );
        let runs = String::from_utf8(read(&d.join(how).join("runs.csv"))).unwrap();
        let header: Vec<&str> = runs.lines().next().unwrap().split(',').collect();
        let at = header.iter().position(|h| *h == "outcome").unwrap();
        let mut outcomes = Vec::new();
        for l in runs.lines().skip(1) {
            let cols: Vec<&str> = l.split(',').collect();
            let (index, outcome): (u64, &str) = (cols[0].parse().unwrap(), cols[at]);
            outcomes.push(outcome.to_string());
            let run = d.join(how).join("runs").join(format!("{index:06}"));
            if outcome == "ok" {
                assert!(!run.exists(), "{how}: run {index} passed and was kept");
                continue;
            }
            assert!(
                run.join("flight.log").is_file(),
                "{how}: run {index} ({outcome}) has no flight.log"
            );
            let rows = String::from_utf8(read(&run.join("telemetry.csv")))
                .unwrap()
                .lines()
                .count()
                - 1;
            let out = d.join(format!("replay-{how}-{index}"));
            let o = sil(
                d,
                &[
                    "replay",
                    run.to_str().unwrap(),
                    "--out",
                    out.to_str().unwrap(),
                    "--no-plot",
                ],
                &[],
                lim,
            );
            ok(&o, &format!("{how}: replay of run {index} ({outcome})"));
            let said = String::from_utf8_lossy(&o.stdout);
            assert!(
                said.contains(&format!("identical: {rows} cycles")),
                "{how}: run {index} ({outcome}), {rows} telemetry rows: {said}"
            );
        }
        for o in ["ok", "not_settled", "contact"] {
            assert!(
                outcomes.iter().any(|x| x == o),
                "{how}: no {o} run: {outcomes:?}"
            );
        }
    }
}

/// A fake fsw: run 0 hangs (sleeps), run 1 dies at once; both write their pid.
const FAKE_FSW: &str = r#"#!/bin/bash
while [ $# -gt 0 ]; do
  case "$1" in --scenario) S="$2"; shift 2;; --out) O="$2"; shift 2;; *) shift;; esac
done
echo $$ > "$O/fake-fsw.pid"
case "$S" in *000000*) exec sleep 600;; *) echo "fake fsw: refusing" >&2; exit 7;; esac
"#;

#[test]
fn a_hung_run_times_out_a_dead_one_is_recorded_and_the_campaign_goes_on() {
    let t = tempfile::tempdir().unwrap();
    let d = t.path();
    let fake = d.join("fake-fsw");
    std::fs::write(&fake, FAKE_FSW).unwrap();
    std::fs::set_permissions(&fake, std::fs::Permissions::from_mode(0o755)).unwrap();
    let c = campaign_file(
        d,
        "runs = 2\nmaster_seed = 1\nwall_timeout_s = 1.5\nkeep = \"all\"\n[base.run]\nduration_s = 20.0\n",
    );
    let started = Instant::now();
    let o = sil(
        d,
        &[
            "campaign",
            c.to_str().unwrap(),
            "--out",
            "out",
            "--loop",
            "ipc",
        ],
        &[("FLUXPIN_FSW_BIN", fake.to_str().unwrap())],
        Duration::from_secs(30),
    );
    ok(&o, "campaign with failing runs");
    assert!(
        started.elapsed() < Duration::from_secs(20),
        "{:?}",
        started.elapsed()
    );
    let runs = String::from_utf8(read(&d.join("out/runs.csv"))).unwrap();
    let rows: Vec<&str> = runs.lines().skip(1).collect();
    assert_eq!(rows.len(), 2, "{runs}");
    assert!(
        rows[0].contains(",timeout,") && rows[0].contains("wall timeout"),
        "{}",
        rows[0]
    );
    assert!(
        rows[1].contains(",died,") && rows[1].contains("code 7"),
        "{}",
        rows[1]
    );
    let s: serde_json::Value = serde_json::from_slice(&read(&d.join("out/summary.json"))).unwrap();
    assert_eq!(s["success"]["count"], 0);
    assert_eq!(s["outcomes"]["timeout"], 1);
    assert_eq!(s["outcomes"]["died"], 1);
    // Nothing is left running: the hung fake was stopped.
    let pid: i32 = std::fs::read_to_string(d.join("out/runs/000000/fake-fsw.pid"))
        .unwrap()
        .trim()
        .parse()
        .unwrap();
    // SAFETY: signal 0 only checks that the pid exists.
    let alive = unsafe { libc::kill(pid, 0) } == 0;
    assert!(!alive, "the hung fsw {pid} is still running");
}

/// A shard of the shipped far-SafeHold envelope (the state lost at a dispersed time):
/// every run captured without contact and at rest; and the same judge fails a run
/// whose SafeHold is only mu_bar at the far root (no capture: the formation leaves).
#[test]
fn the_far_safehold_envelope_shard_is_safe_and_the_judge_can_fail() {
    let dir = std::env::temp_dir().join(format!("fluxpin-envelope-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let file = repo().join("deploy/campaigns/far-safehold-envelope.toml");
    let out = dir.join("env");
    let o = sil(
        &dir,
        &[
            "campaign",
            file.to_str().unwrap(),
            "--shard",
            "0/20",
            "--out",
            out.to_str().unwrap(),
        ],
        &[],
        Duration::from_secs(300),
    );
    ok(&o, "envelope shard");
    let s: serde_json::Value = serde_json::from_slice(&read(&out.join("summary.json"))).unwrap();
    let runs = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    assert_eq!(runs.lines().count(), 11, "10 runs: {runs}");
    assert!(runs.lines().skip(1).all(|l| l.contains(",ok,")), "{runs}");
    assert_eq!(s["campaign"]["success"]["criterion"], "safe", "{s}");
    // The uncontrolled far root under the same criterion drifts away: not safe.
    let bad = campaign_on(
        &dir,
        "far-uncontrolled.toml",
        "runs = 2\nmaster_seed = 5\n[success]\ncriterion = \"safe\"\n[base.run]\nduration_s = 6000.0\n[base.initial]\nd_rho_m = 0.0002\n",
    );
    let out = dir.join("bad");
    let o = sil(
        &dir,
        &[
            "campaign",
            bad.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        &[],
        Duration::from_secs(300),
    );
    ok(&o, "uncontrolled far under the safe criterion");
    let runs = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    assert!(!runs.contains(",ok,"), "{runs}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn every_shipped_campaign_parses_and_draws() {
    let dir = repo().join("deploy/campaigns");
    let mut n = 0;
    let files = std::fs::read_dir(&dir)
        .unwrap()
        .chain(std::fs::read_dir(dir.join("ladder")).unwrap());
    for e in files {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "toml") {
            let c =
                fluxpin_deploy::campaign::Campaign::from_file(&p).unwrap_or_else(|e| panic!("{e}"));
            for i in [0, c.runs - 1] {
                c.draw(i)
                    .unwrap_or_else(|e| panic!("{}: run {i}: {e}", p.display()));
            }
            n += 1;
        }
    }
    assert!(n >= 8, "found {n} campaign files in {}", dir.display());
}

#[test]
fn bad_campaign_files_are_refused_in_one_line() {
    let t = tempfile::tempdir().unwrap();
    let d = t.path();
    let c = campaign_file(
        d,
        "runs = 2\nmaster_seed = 1\n[dispersions]\ncontrol.r = { dist = \"uniform\", min = 1, max = 2 }\n",
    );
    let o = sil(
        d,
        &["campaign", c.to_str().unwrap()],
        &[],
        Duration::from_secs(10),
    );
    assert_eq!(o.status.code(), Some(2));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("dispersions.control.r") && e.trim().lines().count() == 1,
        "{e}"
    );
}
