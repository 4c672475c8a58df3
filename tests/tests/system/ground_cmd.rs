//! `sil cmd` against a running real-time pair: every command acknowledged, bad ones
//! rejected with the reason and changing nothing.

use fluxpin_tests::procs::{instance, Proc};
use fluxpin_tests::{out_dir, sil_cmd, write_scenario};
use std::time::Duration;

#[test]
fn ground_commands_over_iceoryx2_are_acknowledged() {
    let dir = out_dir("ground-cmd");
    let sc = write_scenario(
        &dir,
        "rt",
        "[control]\ntarget = \"near\"\nrate_hz = 20.0\n\n[run]\nmode = \"realtime\"\nduration_s = 20.0\n",
    );
    let inst = instance("groundcmd");
    let fsw = Proc::spawn("fsw", &sc, &inst, &dir, &[], &[]);
    let plant = Proc::spawn("plant-sim", &sc, &inst, &dir, &[], &[]);
    fsw.wait_for_log("fsw on instance", Duration::from_secs(20));
    std::thread::sleep(Duration::from_millis(500));

    let (code, out) = sil_cmd(&inst, &["ping"]);
    assert_eq!(code, 0, "{out}");
    assert!(out.contains("accepted: pong"), "{out}");
    for (words, want) in [
        (vec!["set-target", "NaN"], "not a finite"),
        (vec!["set-target", "0.6"], "out of range"),
        (vec!["set-target", "0.7", "1.0"], "rate"),
        (vec!["activate-gains"], "no gain table"),
    ] {
        let (code, out) = sil_cmd(&inst, &words);
        assert_eq!(code, 1, "{words:?}: {out}");
        assert!(
            out.contains("rejected") && out.contains(want),
            "{words:?}: {out}"
        );
    }
    let (code, out) = sil_cmd(&inst, &["set-mode", "dance"]);
    assert_eq!(code, 2, "{out}");
    let (code, out) = sil_cmd(&inst, &["set-mode", "safehold"]);
    assert_eq!(code, 0, "{out}");
    let (code, out) = sil_cmd(&inst, &["set-target", "0.63"]);
    assert_eq!(code, 0, "{out}");
    // No fsw: no answer, exit 3.
    let (code, out) = sil_cmd(&format!("{inst}-nobody"), &["ping"]);
    assert_eq!(code, 3, "{out}");
    drop(plant);
    drop(fsw);
}
