//! [4b] the README's main job as `sil run` runs it, the whole command.

use crate::launcher::launch::{self, Output, Program};
use serde_json::{json, Value};
use std::time::{Duration, Instant};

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
        let p = Program::new("sil", &exe)
            .arg("run")
            .arg(&cx.far_path)
            .arg("--out")
            .arg(&out)
            .env_remove("FLUXPIN_WAIT")
            .stdout(Output::Null)
            .stderr(Output::Null);
        let t0 = Instant::now();
        let status = match launch::spawn(&p) {
            Ok(mut c) => {
                let st = c.wait_for(Duration::from_secs(120));
                let st = st.unwrap_or_else(|| c.kill());
                c.reap();
                st
            }
            Err(e) => {
                say(&format!("  skipped: cannot start sil: {e}"));
                break;
            }
        };
        let wall = t0.elapsed().as_secs_f64();
        if !status.success() {
            say(&format!("  run {i}: sil run failed ({status})"));
            break;
        }
        walls.push(wall);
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
