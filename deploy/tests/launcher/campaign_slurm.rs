//! A sharded campaign on a real (one-node) Slurm: the job array of
//! `deploy/slurm/` runs the shards, the merge job depends on it, and the
//! merged runs.csv and summary.json equal a local run byte for byte.
//!
//! The cluster comes from Debian's slurm-wlm and munge through
//! `deploy/slurm/local-cluster.sh up` (installs and starts them; needs root).
//! Where that is impossible (no root, no apt-get, no network) the test prints
//! `SKIPPED: <reason>` and passes. A cluster it started itself is stopped at
//! the end; one that was already up (CI starts it in `.ci/run`) is left alone.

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

/// Runs `prog args`; kills its process group after `limit` (then `None`).
fn run(prog: &Path, args: &[&str], env: &[(&str, &str)], limit: Duration) -> Option<Output> {
    let mut cmd = Command::new(prog);
    cmd.args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .process_group(0);
    for (k, v) in env {
        cmd.env(k, v);
    }
    let mut child = cmd.spawn().ok()?;
    let until = Instant::now() + limit;
    loop {
        match child.try_wait() {
            Ok(Some(_)) => return child.wait_with_output().ok(),
            Ok(None) if Instant::now() < until => std::thread::sleep(Duration::from_millis(50)),
            _ => {
                // SAFETY: kill(2) on the group we created; no memory is touched.
                unsafe {
                    libc::kill(-(child.id() as i32), libc::SIGKILL);
                }
                let _ = child.wait();
                return None;
            }
        }
    }
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// Stops the cluster on drop, if this test started it.
struct Cluster {
    script: PathBuf,
    started_here: bool,
}

impl Drop for Cluster {
    fn drop(&mut self) {
        if self.started_here {
            let _ = run(&self.script, &["down"], &[], Duration::from_secs(60));
        }
    }
}

#[test]
fn slurm_job_array_and_merge_equal_the_local_campaign() {
    let script = repo().join("deploy/slurm/local-cluster.sh");
    let was_up =
        run(&script, &["status"], &[], Duration::from_secs(20)).is_some_and(|o| o.status.success());
    let cluster = Cluster {
        script: script.clone(),
        started_here: !was_up,
    };
    if !was_up {
        match run(&script, &["up"], &[], Duration::from_secs(900)) {
            Some(o) if o.status.success() => {}
            Some(o) => {
                let why = text(&o.stdout);
                skipped(&format!(
                    "no Slurm cluster: {}",
                    why.lines().last().unwrap_or("local-cluster.sh up failed")
                ));
                return;
            }
            None => {
                skipped("no Slurm cluster: local-cluster.sh up timed out");
                return;
            }
        }
    }

    // Jobs run as root on this node; the temp dir must outlive them (it does: we wait).
    let t = tempfile::tempdir().unwrap();
    let d = t.path();
    let base = repo().join("deploy/scenarios/far-controlled.toml");
    let c = d.join("slurm-4.toml");
    std::fs::write(
        &c,
        format!(
            r#"[campaign]
name = "slurm-4"
runs = 4
master_seed = 2026
base = {:?}
wall_timeout_s = 60.0
[success]
settle_band_m = 1.0e-3
settle_window_s = 10.0
[base.run]
duration_s = 30.0
[dispersions]
initial.d_rho_m = {{ dist = "uniform", min = -0.003, max = 0.003 }}
formation.d0_m = {{ dist = "uniform", min = 0.018, max = 0.022 }}
"#,
            base.display().to_string()
        ),
    )
    .unwrap();
    let cs = c.to_str().unwrap();
    let local = d.join("local");
    let o = run(
        Path::new(SIL),
        &["campaign", cs, "--out", local.to_str().unwrap()],
        &[],
        Duration::from_secs(60),
    )
    .expect("local campaign timed out");
    assert!(o.status.success(), "local campaign: {}", text(&o.stderr));

    let out = d.join("slurm");
    let submit = repo().join("deploy/slurm/submit.sh");
    let o = run(
        &submit,
        &["--wait", cs, out.to_str().unwrap(), "2", "--time=10"],
        &[("FLUXPIN_SIL", SIL)],
        Duration::from_secs(600),
    )
    .expect("the Slurm jobs did not finish within 600 s");
    let logs = || {
        std::fs::read_dir(out.join("logs"))
            .map(|rd| {
                rd.flatten()
                    .map(|e| {
                        format!(
                            "== {}\n{}",
                            e.path().display(),
                            std::fs::read_to_string(e.path()).unwrap_or_default()
                        )
                    })
                    .collect::<Vec<_>>()
                    .join("\n")
            })
            .unwrap_or_default()
    };
    assert!(
        o.status.success(),
        "submit.sh --wait: {:?}\n{}\n{}\n{}",
        o.status,
        text(&o.stdout),
        text(&o.stderr),
        logs()
    );
    for f in ["runs.csv", "summary.json"] {
        let a = std::fs::read(local.join(f)).unwrap();
        let b = std::fs::read(out.join("merged").join(f))
            .unwrap_or_else(|e| panic!("merged/{f}: {e}\n{}", logs()));
        assert_eq!(
            text(&a),
            text(&b),
            "{f}: Slurm merge differs from the local run"
        );
    }
    for k in 0..2 {
        assert!(out.join(format!("shard-{k}/runs.csv")).is_file());
    }
    drop(cluster);
}

/// `SKIPPED: <reason>` on stderr directly, past the test harness's capture, so that a
/// `cargo test` user sees it.
fn skipped(reason: &str) {
    use std::io::Write;
    let _ = writeln!(std::io::stderr(), "SKIPPED: {reason}");
}
