//! The embedded port flies the same commands as the Linux path.
//!
//! The `#![no_std] #![no_main]` example (`fsw/nostd-check`, binary
//! `fluxpin-port-example`: timer interrupt, `run_cycle`, in-memory design-model
//! plant, no std, no alloc) prints every command with its f64 bits. The same
//! plant (`fsw_core::ports_sim::ModelPlant`, same x0, same substeps) is flown here
//! on the host (a) through `run_cycle` over iceoryx2 (`fsw_linux::ports_ipc`
//! adapters on a process-local service), and (b) by the Linux runner itself
//! (`Runner::lockstep_cycle` over inter-process iceoryx2 services). The first
//! [`N`] commands must be identical, bit for bit.
//!
//! The example is built here with cargo into `$CARGO_TARGET_DIR/nostd-check`
//! (or `fsw/nostd-check/target` without it), or taken from
//! `FLUXPIN_PORT_EXAMPLE_BIN`.

use fluxpin_tests::procs::test_node;
use fsw_core::control::{Controller, ControllerConfig};
use fsw_core::design::TargetRoot;
use fsw_core::ports::{run_cycle, CommandLine, NoHousekeeping, TickClock};
use fsw_core::ports_sim::ModelPlant;
use fsw_linux::ports_ipc::{LinkSink, LockstepSource};
use fsw_linux::runner::{CycleOutcome, LinkPolicy, Runner};
use interfaces::{DipoleCommand, FormationParams};
use runtime::ipc::{FswLink, PlantLink, WaitMode};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

/// Cycles compared (60 s of the far scenario at 10 Hz).
const N: u64 = 600;
/// Must match the example's SUBSTEPS and OFFSET_M.
const SUBSTEPS: u32 = 10;
const OFFSET_M: f64 = 0.005;
const WAIT: Duration = Duration::from_secs(5);

fn nostd_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../fsw/nostd-check")
}

/// Builds (or finds) the example binary.
fn example_bin() -> PathBuf {
    if let Some(p) = std::env::var_os("FLUXPIN_PORT_EXAMPLE_BIN") {
        return PathBuf::from(p);
    }
    let target = match std::env::var_os("CARGO_TARGET_DIR") {
        Some(t) => PathBuf::from(t).join("nostd-check"),
        None => nostd_dir().join("target"),
    };
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let st = Command::new(cargo)
        .args(["build", "--release", "--bin", "fluxpin-port-example"])
        .arg("--manifest-path")
        .arg(nostd_dir().join("Cargo.toml"))
        .arg("--target-dir")
        .arg(&target)
        .env_remove("CARGO_TARGET_DIR")
        .status()
        .expect("run cargo to build the no_std port example");
    assert!(st.success(), "building the no_std port example failed");
    target.join("release").join("fluxpin-port-example")
}

fn example_output(bin: &Path, cycles: u64) -> String {
    let o = Command::new(bin)
        .arg(cycles.to_string())
        .output()
        .unwrap_or_else(|e| panic!("cannot run {}: {e}", bin.display()));
    assert!(
        o.status.success(),
        "{} exited {:?}: {}",
        bin.display(),
        o.status,
        String::from_utf8_lossy(&o.stdout)
    );
    String::from_utf8(o.stdout).expect("utf-8 output")
}

fn cmd_lines(text: &str) -> Vec<String> {
    text.lines()
        .filter(|l| l.starts_with("cmd "))
        .map(str::to_owned)
        .collect()
}

fn line(k: u64, c: &DipoleCommand) -> String {
    format!("cmd k={k} {}", CommandLine(c))
}

fn setup() -> (ControllerConfig, Controller, ModelPlant) {
    let cfg = ControllerConfig::paper(FormationParams::default(), TargetRoot::Far);
    let ctl = Controller::new(&cfg).expect("design");
    let mut x0 = ctl.x_bar();
    x0[2] += OFFSET_M;
    let plant = ModelPlant::new(cfg.params, x0, cfg.period_ns, SUBSTEPS);
    (cfg, ctl, plant)
}

fn instance(tag: &str) -> String {
    format!("t{}-emb-{tag}", std::process::id())
}

/// (a) run_cycle over the iceoryx2 adapters, on the project's service under a test prefix.
fn through_ports_ipc() -> Vec<String> {
    let (cfg, mut ctl, mut plant) = setup();
    let node = test_node("test-emb-ports");
    let inst = instance("ports");
    let plant_link = PlantLink::plant(&node, &inst, WaitMode::BusyPoll).unwrap();
    let fsw_link = FswLink::fsw(&node, &inst, WaitMode::BusyPoll).unwrap();
    let mut src = LockstepSource::new(&fsw_link, WAIT);
    let mut clock = TickClock::new(cfg.period_ns);
    let mut out = Vec::new();
    for k in 0..N {
        plant_link.send(&plant.sample()).unwrap();
        clock.set_tick(k);
        let c = run_cycle(
            &mut ctl,
            &mut clock,
            &mut src,
            &mut LinkSink(&fsw_link),
            &mut NoHousekeeping,
        );
        assert!(c.fault.is_none() && c.had_state, "cycle {k}: {:?}", c.fault);
        let got = plant_link.recv_timeout(WAIT).unwrap().expect("command");
        assert_eq!(Some(got), c.command);
        plant.command(got.mu_fp_am2);
        plant.advance().expect("plant stays in the model");
        out.push(line(k, &got));
    }
    out
}

/// (b) the Linux runner's lockstep cycle, over inter-process iceoryx2 services.
fn through_the_runner() -> Vec<String> {
    let (_, ctl, mut plant) = setup();
    let node = test_node("test-emb-runner");
    let inst = instance("runner");
    let plant_link = PlantLink::plant(&node, &inst, WaitMode::BusyPoll).unwrap();
    let fsw_link = FswLink::fsw(&node, &inst, WaitMode::BusyPoll).unwrap();
    let policy = LinkPolicy::Lockstep { timeout: WAIT };
    let mut runner = Runner::new(ctl, policy, None, N as usize);
    let mut src = LockstepSource::new(&fsw_link, WAIT);
    let mut out = Vec::new();
    for k in 0..N {
        plant_link.send(&plant.sample()).unwrap();
        let outcome = runner
            .lockstep_cycle(&mut src, &mut LinkSink(&fsw_link))
            .unwrap();
        assert_eq!(outcome, CycleOutcome::Answered);
        let got = plant_link.recv_timeout(WAIT).unwrap().expect("command");
        plant.command(got.mu_fp_am2);
        plant.advance().expect("plant stays in the model");
        out.push(line(k, &got));
    }
    out
}

fn assert_same(what: &str, a: &[String], b: &[String]) {
    assert_eq!(a.len(), b.len(), "{what}: line counts differ");
    for (k, (x, y)) in a.iter().zip(b).enumerate() {
        assert_eq!(x, y, "{what}: command {k} differs");
    }
}

#[test]
fn no_std_example_commands_equal_the_linux_path_bit_for_bit() {
    let bin = example_bin();
    let text = example_output(&bin, N);
    let example = cmd_lines(&text);
    assert_eq!(example.len() as u64, N, "example printed:\n{text}");
    // The example regulates: the far scenario converges.
    assert!(text.contains("mode_f64=1 mode_f32=1 rejects=0"), "{text}");

    let ports = through_ports_ipc();
    assert_same(
        "run_cycle over iceoryx2 vs no_std example",
        &ports,
        &example,
    );
    let runner = through_the_runner();
    assert_same("Linux runner vs no_std example", &runner, &example);
}

#[test]
fn no_std_example_reports_its_stack_and_f32_core() {
    let text = example_output(&example_bin(), 200);
    let stack = text
        .lines()
        .find(|l| l.starts_with("stack bytes"))
        .expect("stack line");
    // Every figure measured (a -1 means the painted region overflowed or failed).
    for key in ["step_f64=", "step_f32=", "run_cycle=", "design_on_board="] {
        let v: i64 = stack
            .split(key)
            .nth(1)
            .and_then(|r| r.split_whitespace().next())
            .and_then(|v| v.parse().ok())
            .unwrap_or_else(|| panic!("{key} in {stack}"));
        assert!(v > 0 && v < 64 * 1024, "{stack}");
    }
    let f32_line = text
        .lines()
        .find(|l| l.starts_with("f32 k=200"))
        .expect("f32 line");
    let diff: f64 = f32_line
        .rsplit("diff_m=")
        .next()
        .and_then(|v| v.parse().ok())
        .expect("diff");
    assert!(diff < 1e-8, "{f32_line}");
}
