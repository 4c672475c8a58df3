//! [4b] the README's main job as `sil run` runs it, the whole command.

use serde_json::{json, Value};
use std::time::Duration;

use super::*;

/// [4b] the README's main job as `sil run` runs it: `sil run far-controlled.toml`, the
/// whole command (start-up, both processes, summary and plots), with the default wait.
/// `default_run_speed_x` = 3000 s of flight / the median wall time.
pub(super) fn default_run(cx: &mut Ctx) {
    let runs = if cx.opts.quick { 3 } else { 5 };
    let sim_s = cx.far.run.duration_s;
    say(&format!(
        "\n[4b] the README's main job: `sil run far-controlled.toml` ({sim_s} s of flight), the whole command, FLUXPIN_WAIT unset, {runs} runs"
    ));
    let exe = match std::env::current_exe() {
        Ok(e) => e,
        Err(e) => {
            say(&format!("  skipped: {e}"));
            cx.put("default_run_speed_x", Value::Null);
            return;
        }
    };
    let mut walls = Vec::new();
    for i in 0..runs {
        let out = cx.dir.join(format!("default-run-{i}"));
        let args = [
            "run".as_ref(),
            cx.far_path.as_os_str(),
            "--out".as_ref(),
            out.as_os_str(),
        ];
        match sil_wall_s(&exe, &args, Duration::from_secs(120)) {
            Ok(wall) => walls.push(wall),
            Err(SilFailed::Spawn(e)) => {
                say(&format!("  skipped: cannot start sil: {e}"));
                break;
            }
            Err(SilFailed::Exit(status)) => {
                say(&format!("  run {i}: sil run failed ({status})"));
                break;
            }
        }
    }
    if walls.is_empty() {
        cx.put("default_run_speed_x", Value::Null);
        return;
    }
    let d = Dist::of(&walls);
    say(&format!(
        "  wall {}; default_run_speed_x = {:.0} (median)",
        d.line("s"),
        sim_s / d.p50
    ));
    cx.put("default_run_speed_x", json!(sim_s / d.p50));
    cx.put("default_run_wall_s", d.json());
}
