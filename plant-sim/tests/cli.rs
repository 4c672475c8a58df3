//! The `plant-sim` command line on its own (no iceoryx2: a cheap binary to build). Its
//! presence also makes `cargo test` build the `plant-sim` binary, which the system tests
//! (`tests/tests/system`, among them `plant_process`) start.

use std::process::Command;

fn plant_sim(args: &[&str]) -> (Option<i32>, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_plant-sim"))
        .args(args)
        .output()
        .expect("plant-sim starts");
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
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
