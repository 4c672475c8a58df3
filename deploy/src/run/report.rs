//! `summary.json`, `timing.csv` and the stdout summary of one run.
//!
//! `summary.json` (schema version [`crate::SCHEMA_VERSION`]) holds the keys
//! of the launcher contract plus a few more: `telemetry_rows`,
//! `reference_source` (`"housekeeping"` when rho0 and mu_bar came from fsw's
//! `housekeeping.json`, `"design"` when sil computed them from the scenario),
//! `max_abs_mu_cmd_minus_mu_bar_am2`, `final_mode`, `outcome`,
//! `fsw_step_ns` (fsw's step-time figures from its housekeeping) and
//! `launcher` (sil's own wall-clock figures), `fsw_target` (`"host"`, or
//! `"qemu-mps2-an386"` in a board run, with its `board` figures and `board_link`
//! counters; `null` on the host), and the navigation keys of
//! [`crate::report::nav`] (`nav_rho_err_rms_m`, `nav_u1_err_rms_m_s`, `nav_mean_nis`,
//! `nav_rejected`, `nav_rows`; `null` without a filter), and the truth's keys of
//! [`truth_keys`] (`truth_model`, and under "frozen-image" the attitude excursion,
//! the truth's settings and the environment flown). `max_abs_mu_minus_mu_bar_am2`
//! is about the applied dipole mu_FP (`mu_applied_am2`). Figures that are
//! not known are `null` (for example `overruns` without a housekeeping file).
//! Exit codes in `exit` are the children's codes, negative for "killed by
//! that signal".
//!
//! `timing.csv` ([`interfaces::files::timing`], one layout for every writer): fsw
//! writes its per-cycle rows into the run directory, and sil appends its launcher
//! figures (`startup_to_first_progress_s`, `wall_total_s`, `progress_lines`, also in
//! `summary.json` under `launcher`) to it, or writes them alone when fsw left none.

use crate::launcher::error::Result;
use crate::launcher::launch::{Outcome, Record};
use crate::report::telemetry::{unit_of, Stats, Telemetry};
use fsw_core::design::target_equilibrium;
use interfaces::files::housekeeping::HousekeepingFile;
use interfaces::files::timing::{self, Figure};
use interfaces::files::FileError;
use interfaces::scenario::{Scenario, TruthModel};
use plant_sim::frozen_image::{AttitudeMode, FrozenDipole};
use serde_json::{json, Map, Value};
use std::path::Path;

/// rho0 and mu_bar, and where they came from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reference {
    /// Target separation rho0, in metres (NaN if unknown).
    pub rho0_m: f64,
    /// Nominal dipole mu_bar, in A m^2.
    pub mu_bar_am2: f64,
    /// `"housekeeping"` or `"design"`.
    pub source: &'static str,
}

/// Reads fsw's `housekeeping.json` ([`HousekeepingFile`]): `None` when there is none
/// (fsw did not get that far), and also when it does not parse, which is said once on
/// stderr with the file and the reason (the summary then falls back to the design).
pub fn read_housekeeping(dir: &Path) -> Option<HousekeepingFile> {
    match HousekeepingFile::read(dir) {
        Ok(hk) => Some(hk),
        Err(FileError::Io { error, .. }) if error.kind() == std::io::ErrorKind::NotFound => None,
        Err(e) => {
            eprintln!("sil: warning: {e}; the summary uses the design model instead");
            None
        }
    }
}

/// rho0 and mu_bar: from housekeeping, else from the design model.
pub fn reference(hk: Option<&HousekeepingFile>, scenario: &Scenario) -> Reference {
    let rho = hk.and_then(|h| h.rho_target_m);
    let mu = hk.and_then(|h| h.mu_bar_am2);
    let rho0_m = rho.unwrap_or_else(|| {
        target_equilibrium(&scenario.formation, scenario.control.target)
            .map_or(f64::NAN, |e| e.rho_m)
    });
    Reference {
        rho0_m,
        mu_bar_am2: mu.unwrap_or(scenario.formation.mu_bar_am2),
        source: if rho.is_some() && mu.is_some() {
            "housekeeping"
        } else {
            "design"
        },
    }
}

/// Everything `summary.json` is made of.
pub struct SummaryInput<'a> {
    /// The scenario path as given.
    pub scenario_path: &'a Path,
    /// Its name (file stem).
    pub scenario_name: &'a str,
    /// The parsed scenario.
    pub scenario: &'a Scenario,
    /// The instance id of the run.
    pub instance: &'a str,
    /// The telemetry.
    pub telemetry: &'a Telemetry,
    /// fsw's housekeeping, if any.
    pub housekeeping: Option<&'a HousekeepingFile>,
    /// The supervisor's record.
    pub record: &'a Record,
}

fn num(v: f64) -> Value {
    serde_json::Number::from_f64(v).map_or(Value::Null, Value::Number)
}

fn opt_num(v: Option<f64>) -> Value {
    v.map_or(Value::Null, num)
}

/// The summary document.
pub fn summary(inp: &SummaryInput<'_>) -> Value {
    let hk = inp.housekeeping;
    let r = reference(hk, inp.scenario);
    let st: Stats = inp.telemetry.stats(r.mu_bar_am2);
    let columns: Map<String, Value> = inp
        .telemetry
        .header
        .iter()
        .map(|c| (c.clone(), Value::String(unit_of(c).to_string())))
        .collect();
    let f = &inp.scenario.formation;
    let duration_s = st.t_last_s;
    let rec = inp.record;
    let outcome = match &rec.outcome {
        Outcome::Completed => "completed".to_string(),
        Outcome::Died { name, how, .. } => format!("{name} {how}"),
        Outcome::SpawnFailed { name, error, .. } => format!("cannot start {name}: {error}"),
        Outcome::Timeout { after_s } => format!("timed out after {after_s} s"),
        Outcome::Interrupted { signal } => format!("interrupted by signal {signal}"),
    };
    let rejects = json!(hk.and_then(|h| h.rejects.clone()).unwrap_or_default());
    let final_mode = hk
        .and_then(|h| h.final_mode.clone())
        .or_else(|| inp.telemetry.mode.last().cloned());
    json!({
        "schema_version": crate::SCHEMA_VERSION,
        "scenario": inp.scenario_path.display().to_string(),
        "scenario_name": inp.scenario_name,
        "instance": inp.instance,
        "columns": columns,
        "cycles": hk.and_then(|h| h.cycles).unwrap_or(st.rows as u64),
        "telemetry_rows": st.rows,
        "duration_s": num(duration_s),
        "rho0_m": num(r.rho0_m),
        "mu_bar_am2": num(r.mu_bar_am2),
        "reference_source": r.source,
        "final_rho_m": num(st.final_rho_m),
        "final_abs_rho_err_m": num((st.final_rho_m - r.rho0_m).abs()),
        "max_abs_mu_minus_mu_bar_am2": num(st.max_abs_mu_applied_dev_am2),
        "max_abs_mu_cmd_minus_mu_bar_am2": num(st.max_abs_mu_cmd_dev_am2),
        "min_surface_separation_m": num(st.min_rho_m - f.delta1_m - f.delta2_m),
        "overruns": hk.and_then(|h| h.overruns),
        // Real time only (null in lockstep): deadlines passed over after an overrun.
        "deadlines_skipped": hk.and_then(|h| h.deadlines_skipped),
        "mode_changes": hk.and_then(|h| h.mode_changes).unwrap_or(st.mode_changes),
        "rejects": rejects,
        "final_mode": final_mode,
        "wall_s": num(rec.wall_s),
        "sim_speed_x": num(if rec.wall_s > 0.0 { duration_s / rec.wall_s } else { f64::NAN }),
        "fsw_step_ns": fsw_step(hk),
        "exit": { "plant_sim": rec.plant_exit, "fsw": rec.fsw_exit },
        "outcome": outcome,
        "launcher": launcher(rec),
        // Processor-in-the-loop: fsw-board writes these into housekeeping.json; the
        // Linux fsw writes none, and is the host.
        "fsw_target": hk.and_then(|h| h.fsw_target.as_deref()).unwrap_or("host"),
        "board": hk.and_then(|h| h.board.clone()),
        "board_link": hk.and_then(|h| h.link.clone()),
    })
}

/// The loop's own figures for the summary: `realtime_policy` (housekeeping.json: the
/// class the fsw's real-time loop got, `fifo` or `other`; `null` in lockstep),
/// `plant_realtime_policy` (plant.json, the same for the plant), `wait_mode` (plant.json: the wait both
/// processes parsed from `FLUXPIN_WAIT`), `telemetry_rows_dropped` (plant.json: rows
/// the real-time plant's writer thread could not queue; 0 in lockstep, which waits)
/// `timing_rows_dropped` and `tm_file_dropped` (housekeeping.json: tm.ccsds packets the
/// real-time fsw's writer thread could not queue); `null` where a file is absent.
pub fn loop_figures(dir: &Path, hk: Option<&HousekeepingFile>) -> [(&'static str, Value); 6] {
    let plant: Option<Value> = std::fs::read_to_string(dir.join("plant.json"))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok());
    let pget = |k: &str| {
        plant
            .as_ref()
            .and_then(|p| p.get(k))
            .cloned()
            .unwrap_or(Value::Null)
    };
    let timing = json!(hk.and_then(|h| h.timing_rows_dropped));
    let fsw_policy = json!(hk.and_then(|h| h.realtime_policy.clone()));
    [
        ("realtime_policy", fsw_policy),
        ("plant_realtime_policy", pget("realtime_policy")),
        ("wait_mode", pget("wait_mode")),
        ("telemetry_rows_dropped", pget("telemetry_rows_dropped")),
        ("timing_rows_dropped", timing),
        ("tm_file_dropped", json!(hk.and_then(|h| h.tm_file_dropped))),
    ]
}

/// fsw's step-time figures from its housekeeping (`null` where absent).
fn fsw_step(hk: Option<&HousekeepingFile>) -> Value {
    json!({
        "worst": hk.and_then(|h| h.worst_step_ns),
        "p50": hk.and_then(|h| h.step_ns_p50),
        "p99": hk.and_then(|h| h.step_ns_p99),
        "max": hk.and_then(|h| h.step_ns_max),
    })
}

fn launcher(rec: &Record) -> Value {
    json!({
        "startup_to_first_progress_s": opt_num(rec.startup_s),
        "wall_total_s": num(rec.wall_s),
        "progress_lines": rec.progress_lines,
        "fsw_stopped_by_sil": rec.fsw_stopped_by_sil,
    })
}

/// sil's figures for `timing.csv`.
fn timing_figures(rec: &Record) -> Vec<Figure> {
    let mut figures = Vec::new();
    if let Some(s) = rec.startup_s {
        figures.push(Figure::new("sil", "startup_to_first_progress_s", s, "s"));
    }
    figures.push(Figure::new("sil", "wall_total_s", rec.wall_s, "s"));
    figures.push(Figure::new(
        "sil",
        "progress_lines",
        rec.progress_lines as f64,
        "1",
    ));
    figures
}

/// Completes `dir/timing.csv` as described in the module doc.
pub fn write_timing(dir: &Path, rec: &Record) -> Result<()> {
    let path = dir.join(timing::FILE_NAME);
    Ok(timing::append_figures(&path, &timing_figures(rec))?)
}

/// The short stdout summary: a few aligned lines.
pub fn stdout_text(s: &Value, out_dir: &Path) -> String {
    let g = |k: &str| s.get(k).cloned().unwrap_or(Value::Null);
    let e = |k: &str| {
        g(k).as_f64()
            .map_or("n/a".to_string(), |v| format!("{v:.4e}"))
    };
    let n = |k: &str| match g(k) {
        Value::Null => "n/a".to_string(),
        v => v.to_string(),
    };
    let name = g("scenario_name").as_str().unwrap_or("?").to_string();
    let rows = [
        (
            "final |rho - rho0|",
            format!("{} m  (rho0 = {} m)", e("final_abs_rho_err_m"), e("rho0_m")),
        ),
        (
            "max |mu - mu_bar|",
            format!(
                "{} A m^2  (mu_bar = {} A m^2)",
                e("max_abs_mu_minus_mu_bar_am2"),
                e("mu_bar_am2")
            ),
        ),
        ("cycles", n("cycles")),
        ("overruns", n("overruns")),
        ("mode changes", n("mode_changes")),
        (
            "sim / wall time",
            format!(
                "{:.1} s / {:.2} s  ({:.1}x)",
                g("duration_s").as_f64().unwrap_or(f64::NAN),
                g("wall_s").as_f64().unwrap_or(f64::NAN),
                g("sim_speed_x").as_f64().unwrap_or(f64::NAN)
            ),
        ),
        ("output", out_dir.display().to_string()),
    ];
    let mut rows = rows.to_vec();
    if !g("nav_mean_nis").is_null() {
        // Before "output": the navigation figures of a run with a filter.
        rows.insert(
            rows.len() - 1,
            (
                "navigation",
                format!(
                    "rms rho err {} m, rms u1 err {} m/s, mean NIS {}, rejected {}",
                    e("nav_rho_err_rms_m"),
                    e("nav_u1_err_rms_m_s"),
                    g("nav_mean_nis")
                        .as_f64()
                        .map_or("n/a".into(), |v| format!("{v:.4}")),
                    n("nav_rejected")
                ),
            ),
        );
    }
    let mut text = format!("{name}: {}\n", g("outcome").as_str().unwrap_or("?"));
    for (k, v) in rows {
        text.push_str(&format!("  {k:<20} {v}\n"));
    }
    text
}

/// The truth's keys of `summary.json`: `truth_model` (`"paper"` or `"frozen-image"`),
/// and under "frozen-image" `max_attitude_excursion_rad` (the largest rotation angle of
/// each craft from the b frame, `{"craft1": .., "craft2": ..}`), `truth` (the frozen
/// dipole, attitude mode, inertias) and `environment` (every perturbation as flown, its
/// defaults filled in); both `null` under "paper".
pub fn truth_keys(sc: &Scenario, tel: &Telemetry) -> [(&'static str, Value); 4] {
    let model = json!(sc.truth.model.as_str());
    if sc.truth.model != TruthModel::FrozenImage {
        return [
            ("truth_model", model),
            ("max_attitude_excursion_rad", Value::Null),
            ("truth", Value::Null),
            ("environment", Value::Null),
        ];
    }
    let (cfg, env, _) = plant_sim::frozen_image::from_scenario(sc);
    let [a1, a2] = tel.max_attitude_excursion_rad();
    let (frozen, mu_fc) = match cfg.frozen_dipole {
        FrozenDipole::Commanded => ("commanded", Value::Null),
        FrozenDipole::Fixed { mu_fc_am2 } => ("fixed", num(mu_fc_am2)),
    };
    let p = sc.truth_params();
    let sphere = |m: f64, d: f64| [0.4 * m * d * d; 3];
    let drag = env.drag.map_or(Value::Null, |d| {
        let pi = core::f64::consts::PI;
        json!({
            "density_kg_m3": num(d.density_kg_m3),
            "ref_altitude_m": num(d.ref_altitude_m.unwrap_or(p.altitude_m)),
            "scale_height_m": num(d.scale_height_m),
            "cd1": num(d.cd1),
            "cd2": num(d.cd2),
            "area1_m2": num(d.area1_m2.unwrap_or(pi * p.delta1_m * p.delta1_m)),
            "area2_m2": num(d.area2_m2.unwrap_or(pi * p.delta2_m * p.delta2_m)),
        })
    });
    [
        ("truth_model", model),
        (
            "max_attitude_excursion_rad",
            json!({ "craft1": num(a1), "craft2": num(a2) }),
        ),
        (
            "truth",
            json!({
                "frozen_dipole": frozen,
                "mu_fc_am2": mu_fc,
                "attitude": match cfg.attitude {
                    AttitudeMode::Free => "free",
                    AttitudeMode::Locked => "locked",
                },
                "inertia1_kg_m2": cfg.inertia1_kg_m2.unwrap_or(sphere(p.m1_kg, p.delta1_m)),
                "inertia2_kg_m2": cfg.inertia2_kg_m2.unwrap_or(sphere(p.m2_kg, p.delta2_m)),
                "damping_rot_n_m_s_rad": num(cfg.damping_rot_n_m_s_rad),
            }),
        ),
        (
            "environment",
            json!({
                "central_gravity": env.central_gravity,
                "j2": env.j2,
                "inclination_deg": num(env.inclination_deg),
                "eccentricity": num(env.eccentricity),
                "flux_pinning": cfg.flux_pinning,
                "drag": drag,
            }),
        ),
    ]
}
