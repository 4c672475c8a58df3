//! [4c] the richer truth's price: `sil run` of the far scenario on the frozen-image
//! truth (free attitudes, J2, drag), the whole command, beside the default model.

use serde_json::{json, Value};
use std::path::Path;
use std::time::Duration;

use super::*;

/// The far scenario on the frozen-image truth with free attitudes, the fixed frozen
/// dipole, J2 and drag: the heaviest rung of the ladder.
fn frozen_image_far() -> String {
    format!(
        "{FAR_SCENARIO}\n[truth]\nmodel = \"frozen-image\"\nattitude = \"free\"\nfrozen_dipole = \"fixed\"\n\n[environment]\nj2 = true\ndrag = true\ndensity_kg_m3 = 1e-12\n"
    )
}

/// One `sil run` of `scenario` into `out`, the whole command: its wall time, or why not.
fn one_run(exe: &Path, scenario: &Path, out: &Path) -> std::result::Result<f64, String> {
    let args = [
        "run".as_ref(),
        scenario.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
    ];
    sil_wall_s(exe, &args, Duration::from_secs(300)).map_err(|e| match e {
        SilFailed::Spawn(e) => format!("cannot start sil: {e}"),
        SilFailed::Exit(st) => format!("sil run failed ({st})"),
    })
}

/// [4c] `sil run` of the far scenario on the frozen-image truth (free, fixed, J2, drag)
/// and on the default model, alternated (so that both see the same machine load),
/// `runs` of each: `sim_speed_frozen_image_x` and `sim_speed_frozen_image_default_x` =
/// flight time / median wall time of each, and their ratio.
pub(super) fn frozen_image(cx: &mut Ctx) {
    let runs = if cx.opts.quick { 3 } else { 5 };
    let sim_s = cx.far.run.duration_s;
    say(&format!(
        "\n[4c] the frozen-image truth (free attitudes, fixed frozen dipole, J2, drag): `sil run` of the far scenario ({sim_s} s), the whole command, alternated with the default model, {runs} runs each"
    ));
    let keys = [
        "sim_speed_frozen_image_x",
        "sim_speed_frozen_image_default_x",
    ];
    let skip = |cx: &mut Ctx, why: &str| {
        say(&format!("  skipped: {why}"));
        for k in keys {
            cx.put(k, Value::Null);
        }
    };
    let exe = match std::env::current_exe() {
        Ok(e) => e,
        Err(e) => return skip(cx, &e.to_string()),
    };
    let fi_path = cx.dir.join("far-frozen-image.toml");
    if let Err(e) = std::fs::write(&fi_path, frozen_image_far()) {
        return skip(cx, &format!("{}: {e}", fi_path.display()));
    }
    let (mut fi, mut paper) = (Vec::new(), Vec::new());
    let far_path = cx.far_path.clone();
    for i in 0..runs {
        for (path, walls, tag) in [
            (&fi_path, &mut fi, "frozen-image"),
            (&far_path, &mut paper, "paper"),
        ] {
            match one_run(&exe, path, &cx.dir.join(format!("fi-run-{tag}-{i}"))) {
                Ok(w) => walls.push(w),
                Err(e) => return skip(cx, &format!("{tag} run {i}: {e}")),
            }
        }
    }
    let (df, dp) = (Dist::of(&fi), Dist::of(&paper));
    let (xf, xp) = (sim_s / df.p50, sim_s / dp.p50);
    say(&format!(
        "  frozen-image: wall {}; sim_speed_frozen_image_x = {xf:.0} (median)",
        df.line("s")
    ));
    say(&format!(
        "  paper (default): wall {}; {xp:.0} x (median); the frozen-image run costs {:.2} x the default",
        dp.line("s"),
        df.p50 / dp.p50
    ));
    cx.put(keys[0], json!(xf));
    cx.put(keys[1], json!(xp));
    cx.put("sim_speed_frozen_image_wall_s", df.json());
}
