//! [4d] `sil replay` of the far scenario's 3000 s flight log, the whole command,
//! alternated with `sil --version` (the process start alone, the floor of any command).

use serde_json::{json, Value};
use std::ffi::OsStr;
use std::path::Path;
use std::time::Duration;

use super::*;

/// The keys this section puts (null when it is skipped).
const KEYS: [&str; 3] = ["replay_speed_x", "replay_wall_ms", "replay_start_wall_ms"];

/// `sil ARGS`, the whole command: its wall time in s, or why not.
fn timed(exe: &Path, args: &[&OsStr]) -> std::result::Result<f64, String> {
    sil_wall_s(exe, args, Duration::from_secs(120)).map_err(|e| match e {
        SilFailed::Spawn(e) => format!("cannot start sil: {e}"),
        SilFailed::Exit(st) => format!("exit {st}"),
    })
}

/// [4d] the far scenario flown once by `sil run` for its `flight.log`, then `sil replay
/// DIR --no-plot` (the core re-flown on the log and compared bit for bit, `replay.json`
/// written) alternated with `sil --version`, `runs` of each: `replay_speed_x` = flight
/// time / the replay's median wall time, `replay_wall_ms` that median, and
/// `replay_start_wall_ms` the median of `sil --version` beside it.
pub(super) fn replay(cx: &mut Ctx) {
    // More runs than the 0.3 s commands of 4b and 4c: a replay takes about a tenth of one.
    let runs = if cx.opts.quick { 5 } else { 11 };
    let sim_s = cx.far.run.duration_s;
    say(&format!(
        "\n[4d] `sil replay DIR --no-plot` of the far scenario's flight log ({sim_s} s), the whole command, alternated with `sil --version`, {runs} runs each"
    ));
    let skip = |cx: &mut Ctx, why: &str| {
        say(&format!("  skipped: {why}"));
        for k in KEYS {
            cx.put(k, Value::Null);
        }
    };
    let exe = match std::env::current_exe() {
        Ok(e) => e,
        Err(e) => return skip(cx, &e.to_string()),
    };
    let run_dir = cx.dir.join("replay-run");
    let far_path = cx.far_path.clone();
    let os = OsStr::new;
    if let Err(e) = timed(
        &exe,
        &[
            os("run"),
            far_path.as_os_str(),
            os("--out"),
            run_dir.as_os_str(),
        ],
    ) {
        return skip(cx, &format!("sil run for the log: {e}"));
    }
    let (mut rep, mut start) = (Vec::new(), Vec::new());
    for i in 0..runs {
        match timed(&exe, &[os("--version")]) {
            Ok(w) => start.push(w),
            Err(e) => return skip(cx, &format!("sil --version, run {i}: {e}")),
        }
        let out = cx.dir.join(format!("replay-out-{i}"));
        match timed(
            &exe,
            &[
                os("replay"),
                run_dir.as_os_str(),
                os("--out"),
                out.as_os_str(),
                os("--no-plot"),
            ],
        ) {
            Ok(w) => rep.push(w),
            // Exit 1 is a diverged replay, 2 a log it refused: no figure for either.
            Err(e) => return skip(cx, &format!("sil replay, run {i}: {e}")),
        }
    }
    let (dr, ds) = (Dist::of(&rep), Dist::of(&start));
    let speed_x = sim_s / dr.p50;
    say(&format!(
        "  sil replay --no-plot: wall {}; replay_speed_x = {speed_x:.0} (median), replay_wall_ms = {:.1}",
        scaled(&dr, 1e3).line("ms"),
        dr.p50 * 1e3
    ));
    say(&format!(
        "  sil --version (process start): wall {}; the replay is {:.1} ms beyond it (medians)",
        scaled(&ds, 1e3).line("ms"),
        (dr.p50 - ds.p50) * 1e3
    ));
    cx.put(KEYS[0], json!(speed_x));
    cx.put(KEYS[1], json!(dr.p50 * 1e3));
    cx.put(KEYS[2], json!(ds.p50 * 1e3));
    cx.put("replay_wall_s", dr.json());
}
