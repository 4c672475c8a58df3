//! The `plant-sim` command line on its own (no iceoryx2: a cheap binary to build). Its
//! presence also makes `cargo test` build the `plant-sim` binary, which the system tests
//! (`tests/tests/system`, among them `plant_process`) start.

use deploy::launcher::launch::{self, Output, Program};
use std::io::Read;
use std::time::Duration;

/// Runs plant-sim with `args` through the one launcher; (exit code, stdout, stderr).
fn plant_sim(args: &[&str]) -> (Option<i32>, String, String) {
    let p = Program::new("plant-sim", env!("CARGO_BIN_EXE_plant-sim"))
        .args(args.iter().copied())
        .stdout(Output::Piped)
        .stderr(Output::Piped);
    let mut child = launch::spawn(&p).expect("plant-sim starts");
    let read = |r: Option<Box<dyn Read + Send>>| {
        let mut s = String::new();
        if let Some(mut r) = r {
            let _ = r.read_to_string(&mut s);
        }
        s
    };
    // Short outputs: reading one pipe to its end cannot block the other.
    let out = read(
        child
            .take_stdout()
            .map(|r| Box::new(r) as Box<dyn Read + Send>),
    );
    let err = read(
        child
            .take_stderr()
            .map(|r| Box::new(r) as Box<dyn Read + Send>),
    );
    let status = child.wait_for(Duration::from_secs(20));
    child.reap();
    (status.and_then(|s| s.code()), out, err)
}

#[test]
fn help_prints_the_usage_and_exits_0() {
    let (code, out, _) = plant_sim(&["--help"]);
    assert_eq!(code, Some(0));
    assert_eq!(out.trim(), plant_sim::process::USAGE);
}

#[test]
fn a_gain_file_or_a_missing_scenario_is_refused_with_the_usage_and_exit_2() {
    for args in [
        &[
            "--scenario",
            "s.toml",
            "--instance",
            "i",
            "--gains",
            "g.toml",
        ][..],
        &["--instance", "i"][..],
    ] {
        let (code, out, err) = plant_sim(args);
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert!(out.is_empty(), "{args:?}: {out}");
        assert!(
            err.starts_with("plant-sim: ") && err.contains(plant_sim::process::USAGE),
            "{args:?}: {err}"
        );
    }
    let (_, _, err) = plant_sim(&["--scenario", "s.toml", "--instance", "i", "--gains", "g"]);
    assert!(err.contains("plant-sim takes no gain file"), "{err}");
}
