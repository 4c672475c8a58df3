//! End-to-end tests of the real `plant-sim` binary alone: the test process plays the fsw
//! over iceoryx2 (`FswLink`), each test on its own instance id, with a hard timeout
//! and a guard that stops the child if the test fails.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::ExitStatus;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use deploy::launcher::launch::{self, GroupChild, Output, Program};
use interfaces::files::telemetry::{COLUMNS, HEADER};
use interfaces::scenario::Scenario;
use interfaces::{ChildArgs, DipoleCommand, FswMode, PlantState};
use plant_sim::{equilibria, Plant};
use runtime::ipc::{self, FswLink, IpcService, WaitMode};

const HARD_TIMEOUT: Duration = Duration::from_secs(60);

/// A lockstep scenario: near root + 5 mm, 5 s at 10 Hz = 50 cycles.
const LOCKSTEP: &str = r#"
[control]
target = "near"
rate_hz = 10.0

[initial]
d_rho_m = 0.005

[run]
duration_s = 5.0
mode = "lockstep"
lockstep_timeout_s = 5.0
"#;

fn instance(name: &str) -> String {
    format!("pt-{}-{name}", std::process::id())
}

/// A scratch directory removed on drop.
struct TempDir(PathBuf);

impl TempDir {
    fn new(name: &str) -> Self {
        let dir =
            std::env::temp_dir().join(format!("plant-sim-test-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        Self(dir)
    }

    fn write(&self, file: &str, text: &str) -> PathBuf {
        let p = self.0.join(file);
        std::fs::write(&p, text).unwrap();
        p
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// The child plant-sim, started by the one launcher (deploy's `launcher::launch`);
/// SIGTERM then SIGKILL on drop if it still runs.
struct PlantChild {
    child: Option<GroupChild>,
    stdout: Option<JoinHandle<String>>,
    stderr: Option<JoinHandle<String>>,
}

fn reader(mut r: impl Read + Send + 'static) -> JoinHandle<String> {
    std::thread::spawn(move || {
        let mut s = String::new();
        let _ = r.read_to_string(&mut s);
        s
    })
}

impl PlantChild {
    fn spawn(scenario: &Path, instance: &str, out: &Path) -> Self {
        let mut p = Program::new("plant-sim", fluxpin_tests::bin("plant-sim"))
            .env("RUST_LOG", "info")
            .stdout(Output::Piped)
            .stderr(Output::Piped);
        p.child_args = Some(ChildArgs::new(scenario, instance, out));
        let mut child = launch::spawn(&p).expect("spawn plant-sim");
        let stdout = child.take_stdout().map(reader);
        let stderr = child.take_stderr().map(reader);
        Self {
            child: Some(child),
            stdout,
            stderr,
        }
    }

    fn signal(&self, sig: i32) {
        self.child.as_ref().unwrap().signal(sig);
    }

    /// Waits for exit (at most `timeout`, else panics): status, stdout, stderr.
    fn wait(mut self, timeout: Duration) -> (ExitStatus, String, String) {
        let status = self.child.as_mut().unwrap().wait_for(timeout);
        let status = status.unwrap_or_else(|| panic!("plant-sim still running after {timeout:?}"));
        self.child.take().unwrap().reap();
        let out = self.stdout.take().unwrap().join().unwrap();
        let err = self.stderr.take().unwrap().join().unwrap();
        (status, out, err)
    }
}

impl Drop for PlantChild {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            c.stop(Duration::from_secs(3));
        }
    }
}

/// The test's fsw end on `instance`.
fn fsw(instance: &str) -> (ipc::iceoryx2::node::Node<IpcService>, FswLink) {
    let node = ipc::node(&format!("fluxpin-test-fsw-{instance}")).unwrap();
    let link = FswLink::fsw(&node, instance, WaitMode::Event).unwrap();
    (node, link)
}

/// Answers every state with `mu` until the end-of-run flag (or `max_answers`);
/// returns the states received.
fn play_fsw(
    link: &FswLink,
    mu: f64,
    param_hash: u64,
    max_answers: usize,
    lockstep: bool,
) -> Vec<PlantState> {
    let start = Instant::now();
    let mut states = Vec::new();
    let mut answers = 0;
    while start.elapsed() < HARD_TIMEOUT {
        let Some(s) = link.recv_timeout(Duration::from_millis(100)).unwrap() else {
            continue;
        };
        states.push(s);
        if s.has_flag(PlantState::FLAG_END_OF_RUN) {
            return states;
        }
        if answers == max_answers {
            return states;
        }
        let mut c = DipoleCommand::answering(&s, mu, FswMode::Standby);
        c.param_hash = param_hash;
        if lockstep {
            c.flags |= DipoleCommand::FLAG_LOCKSTEP;
        }
        link.send(&c).unwrap();
        answers += 1;
    }
    panic!("no end-of-run state within {HARD_TIMEOUT:?}");
}

fn rows(csv: &str) -> Vec<Vec<&str>> {
    csv.lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect()
}

fn check_complete_csv(csv: &str) {
    assert!(
        csv.starts_with(&format!("{HEADER}\n")),
        "header: {csv:.200}"
    );
    assert!(csv.ends_with('\n'), "last line incomplete");
    for r in rows(csv) {
        assert_eq!(r.len(), COLUMNS.len(), "{r:?}");
    }
}

/// One lockstep run with a constant-dipole fsw; returns (telemetry, states, stdout).
fn lockstep_run(name: &str, mu: f64) -> (String, Vec<PlantState>, String) {
    let dir = TempDir::new(name);
    let sc_path = dir.write("s.toml", LOCKSTEP);
    let hash = Scenario::from_file(&sc_path).unwrap().formation.hash();
    let id = instance(name);
    let (_node, link) = fsw(&id);
    let plant = PlantChild::spawn(&sc_path, &id, &dir.0);
    let states = play_fsw(&link, mu, hash, usize::MAX, true);
    let (status, out, err) = plant.wait(Duration::from_secs(10));
    assert_eq!(status.code(), Some(0), "stderr: {err}");
    let csv = std::fs::read_to_string(dir.0.join("telemetry.csv")).unwrap();
    (csv, states, out)
}

#[test]
fn lockstep_run_matches_in_process_plant_bit_for_bit() {
    let mu = 0.2212;
    let (csv, states, stdout) = lockstep_run("lockstep-a", mu);
    check_complete_csv(&csv);
    let rows = rows(&csv);
    assert_eq!(rows.len(), 50, "one row per control cycle");

    // The protocol: states 0..=50, the last one alone carries the end flag.
    assert_eq!(states.len(), 51);
    for (k, s) in states.iter().enumerate() {
        assert_eq!(s.seq, k as u64);
        assert_eq!(s.t_ns, k as u64 * 100_000_000);
        assert!(s.has_flag(PlantState::FLAG_LOCKSTEP));
        assert_eq!(s.has_flag(PlantState::FLAG_END_OF_RUN), k == 50);
        assert_eq!(s.epoch, states[0].epoch);
    }

    // The same scenario in process.
    let sc = Scenario::from_toml_str(LOCKSTEP, "inline").unwrap();
    assert_eq!(states[0].param_hash, sc.formation.hash());
    let (x0, _) = equilibria::initial_state(&sc).unwrap();
    let mut plant = Plant::new(
        sc.formation,
        &sc.coil,
        &sc.sensor,
        &sc.plant,
        sc.run.seed,
        x0,
    )
    .unwrap();
    for (k, r) in rows.iter().enumerate() {
        let x = *plant.state();
        assert_eq!(r[0], format!("{}", k as f64 / 10.0), "t_s row {k}");
        for i in 0..6 {
            assert_eq!(r[1 + i], format!("{}", x[i]), "row {k} col {i}");
            assert_eq!(states[k].state_array()[i].to_bits(), x[i].to_bits());
        }
        assert_eq!(r[7], "0.2212");
        assert_eq!(r[8], "0.2212", "ideal coil applies the command");
        assert_eq!(r[9], "standby");
        assert_eq!(r[10], k.to_string());
        assert_eq!(r[12], "0");
        assert_eq!(r[13], DipoleCommand::FLAG_LOCKSTEP.to_string());
        plant.command(mu).unwrap();
        plant.advance_to((k as u64 + 1) * 100_000_000).unwrap();
    }
    assert_eq!(states[50].rho_m.to_bits(), plant.state()[2].to_bits());

    let progress: Vec<&str> = stdout
        .lines()
        .filter(|l| l.starts_with("progress "))
        .collect();
    assert!((10..=101).contains(&progress.len()), "{stdout}");
    assert_eq!(*progress.last().unwrap(), "progress t_s=5 duration_s=5");
}

#[test]
fn two_lockstep_runs_give_byte_identical_telemetry() {
    let (a, _, _) = lockstep_run("repro-a", 0.25);
    let (b, _, _) = lockstep_run("repro-b", 0.25);
    assert_eq!(a.lines().count(), 51);
    assert_eq!(a, b);
}

#[test]
fn bad_scenario_exits_2_naming_the_key() {
    let dir = TempDir::new("bad");
    let sc = dir.write("bad.toml", "[formation]\nd0_m = -1\n");
    let plant = PlantChild::spawn(&sc, &instance("bad"), &dir.0);
    let (status, _, err) = plant.wait(Duration::from_secs(10));
    assert_eq!(status.code(), Some(2), "{err}");
    assert!(err.contains("formation.d0_m"), "{err}");
    assert!(err.contains("-1"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(!dir.0.join("telemetry.csv").exists());
}

#[test]
fn second_plant_on_the_same_instance_exits_3() {
    let dir = TempDir::new("twice");
    let sc = dir.write(
        "s.toml",
        &LOCKSTEP.replace("duration_s = 5.0", "duration_s = 1000.0"),
    );
    let id = instance("twice");
    let (_node, link) = fsw(&id);
    let first = PlantChild::spawn(&sc, &id, &dir.0);
    // The first plant is up once its state 0 arrives.
    let start = Instant::now();
    while link
        .recv_timeout(Duration::from_millis(100))
        .unwrap()
        .is_none()
    {
        assert!(
            start.elapsed() < HARD_TIMEOUT,
            "first plant never published"
        );
    }
    let out2 = dir.0.join("second");
    let second = PlantChild::spawn(&sc, &id, &out2);
    let (status, _, err) = second.wait(Duration::from_secs(20));
    assert_eq!(status.code(), Some(3), "{err}");
    assert!(err.contains("another plant"), "{err}");
    assert!(
        !out2.join("telemetry.csv").exists(),
        "refused plant wrote telemetry"
    );
    // The first one is unharmed and still waiting for state 0's answer.
    assert!(std::fs::read_to_string(dir.0.join("telemetry.csv"))
        .unwrap()
        .starts_with(HEADER));
    first.signal(libc::SIGTERM);
    let (status, _, err) = first.wait(Duration::from_secs(10));
    assert_eq!(status.code(), Some(143), "{err}");
}

#[test]
fn sigterm_mid_run_leaves_a_complete_csv_and_exits_143() {
    let dir = TempDir::new("term");
    let sc_path = dir.write(
        "s.toml",
        &LOCKSTEP.replace("duration_s = 5.0", "duration_s = 1000.0"),
    );
    let hash = Scenario::from_file(&sc_path).unwrap().formation.hash();
    let id = instance("term");
    let (_node, link) = fsw(&id);
    let plant = PlantChild::spawn(&sc_path, &id, &dir.0);
    let states = play_fsw(&link, 0.2212, hash, 20, true);
    assert_eq!(states.len(), 21, "states 0..=20, 0..19 answered");
    plant.signal(libc::SIGTERM);
    // The plant says goodbye with an end-of-run state (not answered).
    let start = Instant::now();
    let last = loop {
        assert!(start.elapsed() < HARD_TIMEOUT, "no end-of-run state");
        if let Some(s) = link.recv_timeout(Duration::from_millis(100)).unwrap() {
            if s.has_flag(PlantState::FLAG_END_OF_RUN) {
                break s;
            }
        }
    };
    assert_eq!(last.seq, 21);
    let (status, _, err) = plant.wait(Duration::from_secs(10));
    assert_eq!(status.code(), Some(143), "{err}");
    assert!(err.contains("SIGTERM"), "{err}");
    let csv = std::fs::read_to_string(dir.0.join("telemetry.csv")).unwrap();
    check_complete_csv(&csv);
    assert_eq!(rows(&csv).len(), 20);
}

#[test]
fn wrong_parameter_hash_exits_4() {
    let dir = TempDir::new("hash");
    let sc_path = dir.write("s.toml", LOCKSTEP);
    let hash = Scenario::from_file(&sc_path).unwrap().formation.hash();
    let id = instance("hash");
    let (_node, link) = fsw(&id);
    let plant = PlantChild::spawn(&sc_path, &id, &dir.0);
    let states = play_fsw(&link, 0.2212, hash ^ 1, 1, true);
    assert_eq!(states[0].param_hash, hash);
    let (status, _, err) = plant.wait(Duration::from_secs(10));
    assert_eq!(status.code(), Some(4), "{err}");
    assert!(
        err.contains(&format!(
            "fsw flies parameter set {:#018x}, plant has {hash:#018x}: refusing",
            hash ^ 1
        )),
        "{err}"
    );
    let csv = std::fs::read_to_string(dir.0.join("telemetry.csv")).unwrap();
    check_complete_csv(&csv);
    assert_eq!(rows(&csv).len(), 0);
}

#[test]
fn silent_fsw_in_lockstep_gives_up_after_ten_timeouts_with_exit_5() {
    let dir = TempDir::new("silent");
    let sc = dir.write(
        "s.toml",
        &LOCKSTEP.replace("lockstep_timeout_s = 5.0", "lockstep_timeout_s = 0.05"),
    );
    let plant = PlantChild::spawn(&sc, &instance("silent"), &dir.0);
    let (status, _, err) = plant.wait(Duration::from_secs(20));
    assert_eq!(status.code(), Some(5), "{err}");
    assert_eq!(
        err.matches("no command for state 0 within 0.05 s: fsw dead or slow; holding")
            .count(),
        1,
        "{err}"
    );
    let csv = std::fs::read_to_string(dir.0.join("telemetry.csv")).unwrap();
    assert_eq!(csv, format!("{HEADER}\n"));
}

#[test]
fn restarted_fsw_resumes_a_held_lockstep_run() {
    let dir = TempDir::new("restart");
    let sc_path = dir.write(
        "s.toml",
        &LOCKSTEP.replace("lockstep_timeout_s = 5.0", "lockstep_timeout_s = 0.2"),
    );
    let hash = Scenario::from_file(&sc_path).unwrap().formation.hash();
    let id = instance("restart");
    let plant = PlantChild::spawn(&sc_path, &id, &dir.0);
    {
        let (_node, link) = fsw(&id);
        let states = play_fsw(&link, 0.2212, hash, 10, true);
        assert_eq!(states.len(), 11);
    }
    // The fsw is gone for longer than one timeout, then a new one takes over.
    std::thread::sleep(Duration::from_millis(500));
    let (_node, link) = fsw(&id);
    let states = play_fsw(&link, 0.2212, hash, usize::MAX, true);
    assert_eq!(states.first().unwrap().seq, 10, "held state re-sent");
    let (status, _, err) = plant.wait(Duration::from_secs(10));
    assert_eq!(status.code(), Some(0), "{err}");
    assert!(err.contains("no command for state 10"), "{err}");
    let csv = std::fs::read_to_string(dir.0.join("telemetry.csv")).unwrap();
    check_complete_csv(&csv);
    assert_eq!(rows(&csv).len(), 50);
}

#[test]
fn realtime_run_on_the_wall_clock() {
    let dir = TempDir::new("rt");
    let text = r#"
[control]
target = "near"
rate_hz = 10.0
[plant]
sensor_rate_hz = 100.0
[run]
duration_s = 1.0
mode = "realtime"
"#;
    let sc_path = dir.write("s.toml", text);
    let hash = Scenario::from_file(&sc_path).unwrap().formation.hash();
    let id = instance("rt");
    let (_node, link) = fsw(&id);
    let start = Instant::now();
    let plant = PlantChild::spawn(&sc_path, &id, &dir.0);
    let states = play_fsw(&link, 0.2212, hash, usize::MAX, false);
    let (status, _, err) = plant.wait(Duration::from_secs(10));
    assert_eq!(status.code(), Some(0), "{err}");
    assert!(start.elapsed() >= Duration::from_millis(1000));
    let last = states.last().unwrap();
    assert!(last.has_flag(PlantState::FLAG_END_OF_RUN));
    assert!(!last.has_flag(PlantState::FLAG_LOCKSTEP));
    assert_eq!(last.seq, 100);
    // Stamped with CLOCK_MONOTONIC.
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: writes one timespec into `ts`.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    let now_ns = ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64;
    assert!(now_ns >= last.t_ns && now_ns - last.t_ns < 5_000_000_000);
    let csv = std::fs::read_to_string(dir.0.join("telemetry.csv")).unwrap();
    check_complete_csv(&csv);
    let rows = rows(&csv);
    assert_eq!(rows.len(), 11, "one row per control period, t = 0 ..= 1 s");
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(r[0], format!("{}", k as f64 / 10.0));
        assert_eq!(r[10], (10 * k).to_string());
    }
    assert_eq!(rows.last().unwrap()[9], "standby");
    assert_eq!(rows.last().unwrap()[7], "0.2212");
}

#[test]
fn leaving_the_model_range_ends_the_run_early_with_exit_0() {
    let dir = TempDir::new("early");
    let text = r#"
[formation]
s_max_m = 0.12
[control]
target = "far"
rate_hz = 10.0
[initial]
d_rho_m = 0.01
[run]
duration_s = 3000.0
mode = "lockstep"
"#;
    let sc_path = dir.write("s.toml", text);
    let hash = Scenario::from_file(&sc_path).unwrap().formation.hash();
    let id = instance("early");
    let (_node, link) = fsw(&id);
    let plant = PlantChild::spawn(&sc_path, &id, &dir.0);
    let states = play_fsw(&link, 0.2212, hash, usize::MAX, true);
    let (status, _, err) = plant.wait(Duration::from_secs(30));
    assert_eq!(status.code(), Some(0), "{err}");
    assert!(err.contains("run ended early at t = "), "{err}");
    assert!(err.contains("s_max_m"), "{err}");
    let csv = std::fs::read_to_string(dir.0.join("telemetry.csv")).unwrap();
    check_complete_csv(&csv);
    let n = rows(&csv).len();
    assert!(n > 1 && n < 30_000, "{n} rows");
    // Every answered state has its row; the end state follows the last one.
    let last = states.last().unwrap();
    assert!(last.has_flag(PlantState::FLAG_END_OF_RUN));
    assert_eq!(last.seq, n as u64);
}
