//! End-to-end tests of the `sil` launcher against fake `plant-sim` and `fsw`
//! shell scripts (FLUXPIN_PLANT_SIM_BIN / FLUXPIN_FSW_BIN).
//!
//! The fakes follow the child contract: both take `--scenario --instance
//! --out`; the plant writes `telemetry.csv`, prints `progress` lines, marks
//! the end of the run (here: a file `end_of_run`, standing in for the IPC
//! end-of-run signal) and exits 0; fsw waits for that mark, writes
//! `housekeeping.json` and `timing.csv` and exits 0. `FAKE_PLANT` and
//! `FAKE_FSW` select misbehaviours.

use interfaces::files::timing::{self, Figure, TimingFile};
use serde_json::Value;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

const SIL: &str = env!("CARGO_BIN_EXE_sil");

/// Known synthetic telemetry: columns out of the contract's order, extras included.
const TELEMETRY: &str = "\
seq,t_s,mode,rho_m,theta1_rad,theta2_rad,u1_m_s,u2_m_s,u3_m_s,mu_cmd_am2,mu_applied_am2,coil_current_a,watchdog
0,0.0,standby,0.650,0,0,0,0,0,0.20,0.21,1.0,0
1,0.1,regulate,0.640,0,0,0,0,0,0.30,0.25,1.0,0
2,0.2,regulate,0.630,0,0,0,0,0,0.10,0.12,1.0,0
3,0.3,regulate,0.631,0,0,0,0,0,0.22,0.22,1.0,0
";

const PLANT: &str = r#"#!/bin/bash
while [ $# -gt 0 ]; do
  case "$1" in
    --scenario) SCEN="$2"; shift 2;;
    --instance) INST="$2"; shift 2;;
    --out) OUT="$2"; shift 2;;
    *) echo "plant: bad arg $1" >&2; exit 9;;
  esac
done
echo $$ > "$OUT/plant.pid"
echo "$INST" > "$OUT/plant.instance"
echo "$SCEN" > "$OUT/plant.scenario"
echo "plant-sim fake starting" >&2
cp "$FAKE_TELEMETRY" "$OUT/telemetry.csv"
STEPS=10
[ "$FAKE_PLANT" = slow ] && STEPS=2000
echo "not a progress line"
for i in $(seq 0 $STEPS); do
  echo "progress t_s=$i duration_s=$STEPS"
  sleep 0.01
  if [ "$FAKE_PLANT" = die ] && [ $i = 3 ]; then echo "plant: integrator blew up" >&2; exit 3; fi
done
touch "$OUT/end_of_run"
exit 0
"#;

const FSW: &str = r#"#!/bin/bash
while [ $# -gt 0 ]; do
  case "$1" in
    --scenario) SCEN="$2"; shift 2;;
    --instance) INST="$2"; shift 2;;
    --out) OUT="$2"; shift 2;;
    *) echo "fsw: bad arg $1" >&2; exit 9;;
  esac
done
echo $$ > "$OUT/fsw.pid"
echo "$INST" > "$OUT/fsw.instance"
echo "fsw fake starting" >&2
n=0
while [ ! -e "$OUT/end_of_run" ]; do
  sleep 0.01
  n=$((n+1))
  if [ $n = 20 ]; then
    case "$FAKE_FSW" in
      exit1) echo "fsw: lost the plant" >&2; exit 1;;
      kill9) echo "fsw: about to crash" >&2; kill -9 $$;;
    esac
  fi
done
[ "$FAKE_FSW" = hang ] && while true; do sleep 0.05; done
if [ "$FAKE_FSW" != nohk ]; then
cat > "$OUT/housekeeping.json" <<JSON
{"cycles": 4, "commands_sent": 4, "rejects": {"stale": 2, "non_finite": 1},
 "mode_changes": 2, "overruns": 1, "worst_step_ns": 12345, "step_ns_p99": 999,
 "rho_target_m": 0.64, "mu_bar_am2": 0.2, "final_mode": "regulate"}
JSON
printf 'source,metric,value,unit\nfsw,step_max,12345,ns\n' > "$OUT/timing.csv"
fi
exit 0
"#;

struct Fixture {
    dir: tempfile::TempDir,
}

impl Fixture {
    fn new() -> Self {
        let dir = tempfile::tempdir().unwrap();
        for (name, text) in [("plant-sim", PLANT), ("fsw", FSW)] {
            let p = dir.path().join(name);
            std::fs::write(&p, text).unwrap();
            std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
        }
        std::fs::write(dir.path().join("telemetry.csv"), TELEMETRY).unwrap();
        let f = Self { dir };
        f.scenario(
            "near-test",
            "[control]\ntarget = \"near\"\n\n[run]\nduration_s = 10.0\n",
        );
        f
    }

    fn path(&self) -> &Path {
        self.dir.path()
    }

    fn scenario(&self, stem: &str, text: &str) -> PathBuf {
        let p = self.path().join(format!("{stem}.toml"));
        std::fs::write(&p, text).unwrap();
        p
    }

    fn sil(&self, args: &[&str], env: &[(&str, &str)]) -> Command {
        let mut c = Command::new(SIL);
        c.args(args)
            .current_dir(self.path())
            .env("FLUXPIN_PLANT_SIM_BIN", self.path().join("plant-sim"))
            .env("FLUXPIN_FSW_BIN", self.path().join("fsw"))
            .env("FAKE_TELEMETRY", self.path().join("telemetry.csv"))
            .env("FLUXPIN_SIL_GRACE_MS", "500")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        for (k, v) in env {
            c.env(k, v);
        }
        c
    }

    fn run(&self, args: &[&str], env: &[(&str, &str)]) -> Output {
        run_with_timeout(self.sil(args, env), Duration::from_secs(60))
    }

    fn out(&self, rel: &str) -> PathBuf {
        self.path().join(rel)
    }
}

fn run_with_timeout(mut c: Command, limit: Duration) -> Output {
    let mut child = c.spawn().expect("spawn sil");
    let until = Instant::now() + limit;
    while child.try_wait().unwrap().is_none() {
        if Instant::now() > until {
            child.kill().unwrap();
            panic!("sil did not finish within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

fn json(path: &Path) -> Value {
    serde_json::from_str(
        &std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())),
    )
    .unwrap()
}

fn text(o: &[u8]) -> String {
    String::from_utf8_lossy(o).into_owned()
}

/// True while `pid` is a live (not zombie) process.
fn alive(pid: i32) -> bool {
    // SAFETY: signal 0 only checks for existence.
    if unsafe { libc::kill(pid, 0) } != 0 {
        return false;
    }
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    !stat
        .rsplit(')')
        .next()
        .unwrap_or("")
        .trim_start()
        .starts_with('Z')
}

fn pid_in(path: &Path) -> i32 {
    std::fs::read_to_string(path)
        .unwrap()
        .trim()
        .parse()
        .unwrap()
}

fn assert_gone(pid: i32, who: &str) {
    let until = Instant::now() + Duration::from_secs(3);
    while alive(pid) {
        assert!(Instant::now() < until, "{who} (pid {pid}) is still running");
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * b.abs().max(1.0)
}

#[test]
fn completed_run_writes_every_file_and_exits_0() {
    let f = Fixture::new();
    let o = f.run(&["run", "near-test.toml", "--out", "res"], &[]);
    assert_eq!(o.status.code(), Some(0), "stderr: {}", text(&o.stderr));
    let dir = f.out("res");
    for file in [
        "telemetry.csv",
        "separation.svg",
        "dipole.svg",
        "summary.json",
        "timing.csv",
    ] {
        assert!(dir.join(file).is_file(), "{file} missing");
    }
    let s = json(&dir.join("summary.json"));
    for key in [
        "schema_version",
        "scenario",
        "scenario_name",
        "instance",
        "columns",
        "cycles",
        "duration_s",
        "rho0_m",
        "mu_bar_am2",
        "final_rho_m",
        "final_abs_rho_err_m",
        "max_abs_mu_minus_mu_bar_am2",
        "min_surface_separation_m",
        "overruns",
        "mode_changes",
        "rejects",
        "wall_s",
        "sim_speed_x",
        "exit",
    ] {
        assert!(s.get(key).is_some(), "summary.json lacks {key}: {s}");
    }
    assert_eq!(s["schema_version"], 1);
    assert_eq!(s["scenario_name"], "near-test");
    assert_eq!(s["exit"]["plant_sim"], 0);
    assert_eq!(s["exit"]["fsw"], 0);
    // Both children saw the same fresh, clean instance id, and the summary names it.
    let inst = std::fs::read_to_string(dir.join("plant.instance")).unwrap();
    assert_eq!(
        inst,
        std::fs::read_to_string(dir.join("fsw.instance")).unwrap()
    );
    assert_eq!(s["instance"], inst.trim());
    assert!(inst.trim().len() <= 40);
    // Every telemetry column has a unit.
    let cols = s["columns"].as_object().unwrap();
    let header = TELEMETRY.lines().next().unwrap();
    assert_eq!(cols.len(), header.split(',').count());
    for (c, u) in [
        ("t_s", "s"),
        ("rho_m", "m"),
        ("u2_m_s", "m/s"),
        ("mu_cmd_am2", "A m^2"),
        ("mode", "text"),
    ] {
        assert_eq!(cols[c], u, "unit of {c}");
    }
    // Plots: axis labels with units, reference lines labelled.
    let sep = std::fs::read_to_string(dir.join("separation.svg")).unwrap();
    assert!(sep.contains("rho [m]") && sep.contains("t [s]") && sep.contains("rho0"));
    let dip = std::fs::read_to_string(dir.join("dipole.svg")).unwrap();
    assert!(dip.contains("A m^2") && dip.contains("mu_bar") && dip.contains("mu_cmd"));
    // timing.csv: fsw's figure kept (from the older long layout the fake writes, now in
    // the one layout), sil's appended.
    let csv = std::fs::read_to_string(dir.join("timing.csv")).unwrap();
    assert!(csv.starts_with(timing::HEADER), "{csv}");
    let t = TimingFile::parse(&csv).unwrap();
    assert_eq!(
        t.figures[0],
        Figure::new("fsw", "step_max", 12345.0, "ns"),
        "{csv}"
    );
    let sil: Vec<&str> = t
        .figures
        .iter()
        .filter(|f| f.source == "sil")
        .map(|f| f.metric.as_str())
        .collect();
    assert_eq!(
        sil,
        [
            "startup_to_first_progress_s",
            "wall_total_s",
            "progress_lines"
        ],
        "{csv}"
    );
    assert!(
        s["launcher"]["startup_to_first_progress_s"]
            .as_f64()
            .unwrap()
            > 0.0
    );
    // stdout summary.
    let out = text(&o.stdout);
    for word in [
        "final |rho - rho0|",
        "max |mu - mu_bar|",
        "cycles",
        "overruns",
        "mode changes",
    ] {
        assert!(out.contains(word), "stdout lacks {word}: {out}");
    }
    // Progress milestones on a non-terminal stderr: a handful, not one per line.
    let err = text(&o.stderr);
    let n = err.lines().filter(|l| l.contains("% ")).count();
    assert!((1..=11).contains(&n), "{n} progress lines: {err}");
    // The non-progress stdout line of the plant went to its log.
    assert!(std::fs::read_to_string(dir.join("plant-sim.log"))
        .unwrap()
        .contains("not a progress line"));
}

#[test]
fn summary_numbers_from_synthetic_telemetry() {
    let f = Fixture::new();
    let o = f.run(&["run", "near-test.toml", "--out", "res"], &[]);
    assert_eq!(o.status.code(), Some(0), "stderr: {}", text(&o.stderr));
    let s = json(&f.out("res/summary.json"));
    let g = |k: &str| s[k].as_f64().unwrap_or_else(|| panic!("{k}: {}", s[k]));
    // rho0 = 0.64 and mu_bar = 0.2 come from the fake housekeeping.json.
    assert_eq!(s["reference_source"], "housekeeping");
    assert!(close(g("rho0_m"), 0.64));
    assert!(close(g("mu_bar_am2"), 0.2));
    assert!(close(g("final_rho_m"), 0.631));
    assert!(close(g("final_abs_rho_err_m"), 0.009));
    assert!(close(g("max_abs_mu_minus_mu_bar_am2"), 0.08)); // max |mu_applied - 0.2| = |0.12 - 0.2|
    assert!(close(g("max_abs_mu_cmd_minus_mu_bar_am2"), 0.1));
    assert!(close(g("min_surface_separation_m"), 0.63 - 0.3 - 0.3));
    assert!(close(g("duration_s"), 0.3));
    assert_eq!(s["cycles"], 4);
    assert_eq!(s["overruns"], 1);
    assert_eq!(s["mode_changes"], 2);
    assert_eq!(s["rejects"]["stale"], 2);
    assert_eq!(s["rejects"]["non_finite"], 1);
    assert_eq!(s["final_mode"], "regulate");
    assert_eq!(s["fsw_step_ns"]["worst"], 12345);
    assert_eq!(s["fsw_step_ns"]["p99"], 999);
    assert_eq!(s["fsw_step_ns"]["p50"], Value::Null);
}

#[test]
fn without_housekeeping_rho0_comes_from_the_design_model() {
    let f = Fixture::new();
    let o = f.run(
        &["run", "near-test.toml", "--out", "res"],
        &[("FAKE_FSW", "nohk")],
    );
    assert_eq!(o.status.code(), Some(0), "stderr: {}", text(&o.stderr));
    let s = json(&f.out("res/summary.json"));
    let p = interfaces::FormationParams::default();
    let eq = fsw_core::design::target_equilibrium(&p, fsw_core::design::TargetRoot::Near).unwrap();
    assert_eq!(s["reference_source"], "design");
    assert!(close(s["rho0_m"].as_f64().unwrap(), eq.rho_m));
    assert!(close(s["mu_bar_am2"].as_f64().unwrap(), p.mu_bar_am2));
    assert!(close(
        s["final_abs_rho_err_m"].as_f64().unwrap(),
        (0.631 - eq.rho_m).abs()
    ));
    // Figures only fsw knows are null; the telemetry gives cycles and mode changes.
    assert_eq!(s["overruns"], Value::Null);
    assert_eq!(s["cycles"], 4);
    assert_eq!(s["mode_changes"], 1); // standby -> regulate
                                      // sil writes timing.csv itself, in the one layout.
    let csv = std::fs::read_to_string(f.out("res/timing.csv")).unwrap();
    let t = TimingFile::parse(&csv).unwrap();
    assert!(
        csv.starts_with(timing::HEADER) && t.cycles.is_empty(),
        "{csv}"
    );
    assert!(
        t.figures.iter().all(|f| f.source == "sil") && t.figures.len() == 3,
        "{csv}"
    );
}

fn assert_fsw_death(mode: &str, how: &str) {
    let f = Fixture::new();
    let o = f.run(
        &["run", "near-test.toml", "--out", "res"],
        &[("FAKE_FSW", mode), ("FAKE_PLANT", "slow")],
    );
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "stderr: {err}");
    let line = err
        .lines()
        .find(|l| l.contains("died"))
        .unwrap_or_else(|| panic!("no 'died' line: {err}"));
    assert!(line.starts_with("sil: fsw died ("), "{line}");
    assert!(
        line.contains(how) && line.contains("stopped plant-sim"),
        "{line}"
    );
    assert_gone(pid_in(&f.out("res/plant.pid")), "plant-sim");
    assert_gone(pid_in(&f.out("res/fsw.pid")), "fsw");
    assert!(!f.out("res/summary.json").exists());
}

#[test]
fn fsw_exit_1_mid_run_stops_plant_and_names_fsw() {
    assert_fsw_death("exit1", "exited with code 1");
}

#[test]
fn fsw_kill_9_mid_run_stops_plant_and_names_fsw() {
    assert_fsw_death("kill9", "signal 9");
}

#[test]
fn plant_death_stops_fsw_and_names_plant_sim() {
    let f = Fixture::new();
    let o = f.run(
        &["run", "near-test.toml", "--out", "res"],
        &[("FAKE_PLANT", "die")],
    );
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "stderr: {err}");
    assert!(
        err.contains("sil: plant-sim died (exited with code 3)"),
        "{err}"
    );
    assert!(
        err.contains("integrator blew up"),
        "log tail missing: {err}"
    );
    assert_gone(pid_in(&f.out("res/fsw.pid")), "fsw");
}

#[test]
fn fsw_that_does_not_end_is_terminated_and_the_run_still_counts() {
    let f = Fixture::new();
    let o = f.run(
        &["run", "near-test.toml", "--out", "res"],
        &[("FAKE_FSW", "hang")],
    );
    assert_eq!(o.status.code(), Some(0), "stderr: {}", text(&o.stderr));
    let s = json(&f.out("res/summary.json"));
    assert_eq!(s["exit"]["fsw"], -15);
    assert_eq!(s["launcher"]["fsw_stopped_by_sil"], true);
    assert_gone(pid_in(&f.out("res/fsw.pid")), "fsw");
}

#[test]
fn ctrl_c_stops_both_and_exits_130() {
    let f = Fixture::new();
    let mut c = f.sil(
        &["run", "near-test.toml", "--out", "res"],
        &[("FAKE_PLANT", "slow")],
    );
    let child = c.spawn().unwrap();
    let fsw_pid = f.out("res/fsw.pid");
    let until = Instant::now() + Duration::from_secs(20);
    while !(fsw_pid.exists() && f.out("res/plant.pid").exists()) {
        assert!(Instant::now() < until, "children never started");
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(200));
    // SAFETY: plain kill(2) of our own child.
    unsafe {
        libc::kill(child.id() as i32, libc::SIGINT);
    }
    let o = child.wait_with_output().unwrap();
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(130), "stderr: {err}");
    assert!(err.contains("interrupted (SIGINT)"), "{err}");
    assert_gone(pid_in(&f.out("res/plant.pid")), "plant-sim");
    assert_gone(pid_in(&fsw_pid), "fsw");
}

#[test]
fn bad_scenario_exits_2_naming_the_key_and_spawns_nothing() {
    let f = Fixture::new();
    f.scenario("bad-range", "[run]\nduration_s = -5.0\n");
    let o = f.run(&["run", "bad-range.toml", "--out", "res"], &[]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("run.duration_s") && err.contains("bad-range.toml"),
        "{err}"
    );
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(!f.out("res").exists(), "something was started");

    f.scenario("bad-key", "[run]\nduraton_s = 5.0\n");
    let o = f.run(
        &["run", "near-test.toml", "bad-key.toml", "--out", "res"],
        &[],
    );
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("duraton_s"), "{err}");
    assert!(
        !f.out("res").exists(),
        "the good scenario ran before the bad one was refused"
    );
}

#[test]
fn several_scenarios_run_in_turn_and_are_overlaid() {
    let f = Fixture::new();
    f.scenario(
        "far-a",
        "[control]\ntarget = \"far\"\n[run]\nduration_s = 10.0\n",
    );
    f.scenario(
        "far-b",
        "[control]\nenabled = false\n[run]\nduration_s = 10.0\n",
    );
    let o = f.run(&["run", "far-a.toml", "far-b.toml", "--out", "both"], &[]);
    assert_eq!(o.status.code(), Some(0), "stderr: {}", text(&o.stderr));
    for run in ["far-a", "far-b"] {
        let s = json(&f.out(&format!("both/{run}/summary.json")));
        assert_eq!(s["scenario_name"], run);
    }
    for plot in ["separation.svg", "dipole.svg"] {
        let svg = std::fs::read_to_string(f.out(&format!("both/{plot}"))).unwrap();
        assert!(
            svg.contains("far-a") && svg.contains("far-b"),
            "{plot} lacks a run label"
        );
    }
    // Two runs, two different instance ids.
    let a = std::fs::read_to_string(f.out("both/far-a/plant.instance")).unwrap();
    let b = std::fs::read_to_string(f.out("both/far-b/plant.instance")).unwrap();
    assert_ne!(a, b);

    // The overlay verb redraws the same from the run directories.
    let o = f.run(&["overlay", "both/far-a", "both/far-b", "--out", "ov"], &[]);
    assert_eq!(o.status.code(), Some(0), "stderr: {}", text(&o.stderr));
    let svg = std::fs::read_to_string(f.out("ov/separation.svg")).unwrap();
    assert!(svg.contains("far-a") && svg.contains("far-b"));
    // A directory that is not a run is refused.
    let o = f.run(&["overlay", "nowhere", "--out", "ov"], &[]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn default_out_is_out_slash_stem() {
    let f = Fixture::new();
    let o = f.run(&["run", "near-test.toml"], &[]);
    assert_eq!(o.status.code(), Some(0), "stderr: {}", text(&o.stderr));
    assert!(f.out("out/near-test/summary.json").is_file());
}

#[test]
fn cli_help_unknown_and_reserved() {
    let f = Fixture::new();
    let o = f.run(&["--help"], &[]);
    assert_eq!(o.status.code(), Some(0));
    assert!(text(&o.stdout).contains("sil run SCENARIO.toml"));
    for args in [
        &["frobnicate"][..],
        &["run", "near-test.toml", "--fast"],
        &["--nope"],
        &[],
    ] {
        let o = f.run(args, &[]);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        assert_eq!(
            text(&o.stderr).trim().lines().count(),
            1,
            "{args:?}: {}",
            text(&o.stderr)
        );
    }
    // Verbs that need arguments refuse to run without them, in one line.
    for verb in ["campaign", "cmd"] {
        let o = f.run(&[verb], &[]);
        assert_eq!(o.status.code(), Some(2), "{verb}: {}", text(&o.stderr));
        assert!(
            text(&o.stderr).contains("usage"),
            "{verb}: {}",
            text(&o.stderr)
        );
    }
}

#[test]
fn missing_child_executable_is_named() {
    let f = Fixture::new();
    let o = f.run(
        &["run", "near-test.toml"],
        &[("FLUXPIN_FSW_BIN", "/nonexistent/fsw")],
    );
    assert_eq!(o.status.code(), Some(1));
    assert!(
        text(&o.stderr).contains("FLUXPIN_FSW_BIN"),
        "{}",
        text(&o.stderr)
    );
}

#[test]
fn shipped_scenarios_parse() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let mut n = 0;
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "toml") {
            interfaces::scenario::Scenario::from_file(&p).unwrap_or_else(|e| panic!("{e}"));
            n += 1;
        }
    }
    assert!(n >= 4);
}
