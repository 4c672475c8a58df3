//! Judging one finished run from its telemetry: the `outcome` column of
//! runs.csv and the figures of its row.
//!
//! In order of precedence: `timeout` (still running after
//! `campaign.wall_timeout_s`), `died` (a child exited non-zero or by a
//! signal), `invalid` (the drawn scenario was refused), `contact` (the truth
//! surface separation reached 0), `beyond_s_max` (it passed `s_max_m`),
//! `ended_early` (the truth model left its range otherwise), `not_settled`
//! (|rho - rho_target| left the `settle_band_m` within the last
//! `settle_window_s`), else `ok`. Separations use the truth radii.
//! `settle_time_s` is the first time after which |rho - rho_target| stays
//! within the band to the end of the run.
//!
//! The truth's own equilibrium `rho_truth_eq_m` (the root the dispersed
//! formation rests at with the nominal mu_bar) is found with plant-sim's truth
//! model ([`plant_sim::equilibria`]), not the fsw's design model: the two
//! models agree to about 1e-12 m on every formation a campaign can draw, and
//! that agreement is a test (`truth_and_design_models_agree`), not an assumption.

use super::file::{Campaign, Criterion, DrawnRun};
use super::rows::RunRow;
use crate::report::nav::NavFigures;
use crate::report::telemetry::Telemetry;
use interfaces::scenario::Target;
use interfaces::FormationParams;
use std::path::Path;

/// The `target` root of the truth model for `p` at dipole `mu_am2` (near: the
/// smallest zero of the Fig. 4 residual, far: the largest), NaN if none.
pub fn truth_equilibrium_rho_m(p: &FormationParams, mu_am2: f64, target: Target) -> f64 {
    let Ok(truth) = plant_sim::truth::Truth::new(*p) else {
        return f64::NAN;
    };
    match plant_sim::equilibria::near_far_roots(&truth, mu_am2) {
        Some((near, _)) if target == Target::Near => near,
        Some((_, far)) => far,
        None => f64::NAN,
    }
}

/// The reason a pair's plant gave for ending early (its log line in `dir`), if any.
pub fn ended_early(dir: &Path) -> Option<String> {
    let log = std::fs::read_to_string(dir.join("plant-sim.log")).ok()?;
    log.lines().find_map(|l| {
        l.split_once("plant-sim: run ended early at ")
            .map(|(_, r)| r.to_string())
    })
}

/// Judges a finished pair from its files in `dir` (module doc); `early` is the
/// plant's reason for ending early, `t = T s: why` ([`ended_early`]).
pub fn judge(c: &Campaign, run: &DrawnRun, dir: &Path, early: Option<String>) -> RunRow {
    match Telemetry::read(&dir.join("telemetry.csv")) {
        Ok(tel) => {
            // The filter's figures, when the run flew one (its estimate.csv against the truth).
            let nav = crate::report::nav::read(dir, &tel).ok().flatten();
            judge_flight(c, run, &tel, nav.as_ref(), early)
        }
        Err(e) => died(c, run, format!("no telemetry: {e}")),
    }
}

/// The row of a run that left no telemetry to judge: `died`, for `reason`.
pub fn died(c: &Campaign, run: &DrawnRun, reason: String) -> RunRow {
    let mut row = base_row(c, run);
    row.outcome = "died".into();
    row.reason = reason;
    row
}

/// The row's identity and the two reference separations, before any telemetry.
fn base_row(c: &Campaign, run: &DrawnRun) -> RunRow {
    let mut row = RunRow::new(run.index, run.seed, run.values.clone());
    let s = &run.scenario;
    row.rho_target_m = c.target_rho_m();
    row.rho_truth_eq_m =
        truth_equilibrium_rho_m(&s.truth_params(), s.formation.mu_bar_am2, s.control.target);
    row
}

/// Judges a finished run from its telemetry `tel` and, with a filter, its
/// navigation figures `nav`, wherever they were read from (module doc).
pub fn judge_flight(
    c: &Campaign,
    run: &DrawnRun,
    tel: &Telemetry,
    nav: Option<&NavFigures>,
    early: Option<String>,
) -> RunRow {
    let mut row = base_row(c, run);
    let s = &run.scenario;
    let truth = s.truth_params();
    let t = tel.col("t_s");
    let rho = tel.col("rho_m");
    let contact = truth.contact_rho_m();
    let st = tel.stats(s.formation.mu_bar_am2);
    row.final_rho_m = st.final_rho_m;
    row.max_abs_mu_minus_mu_bar_am2 = st.max_abs_mu_applied_dev_am2;
    row.min_surface_separation_m = st.min_rho_m - contact;
    row.max_surface_separation_m = rho
        .iter()
        .filter(|r| r.is_finite())
        .fold(f64::NAN, |a, &r| a.max(r))
        - contact;
    row.mode_changes = Some(st.mode_changes);
    row.sim_end_s = st.t_last_s;
    if let Some(n) = nav {
        row.nav_rho_err_rms_m = n.rho_err_rms_m;
        row.nav_u1_err_rms_m_s = n.u1_err_rms_m_s;
        row.nav_mean_nis = n.mean_nis;
    }
    let band = c.success.settle_band_m;
    let outside = rho
        .iter()
        .rposition(|r| !(r.is_finite() && (r - row.rho_target_m).abs() <= band));
    row.settle_time_s = match outside {
        None => t.first().copied().unwrap_or(f64::NAN),
        Some(i) if i + 1 < t.len() => t[i + 1],
        Some(_) => f64::NAN,
    };
    let period_s = 1.0 / s.control.rate_hz;
    let complete = st.t_last_s >= s.run.duration_s - 1.5 * period_s;
    let (outcome, reason) = if row.min_surface_separation_m <= 0.0
        || early.as_deref().is_some_and(|r| r.contains("contact"))
    {
        (
            "contact",
            early.unwrap_or_else(|| "surface separation reached 0".into()),
        )
    } else if row.max_surface_separation_m > truth.s_max_m
        || early.as_deref().is_some_and(|r| r.contains("s_max_m"))
    {
        (
            "beyond_s_max",
            early.unwrap_or_else(|| "surface separation passed s_max_m".into()),
        )
    } else if let Some(r) = early {
        ("ended_early", r)
    } else if !complete {
        (
            "ended_early",
            format!(
                "telemetry ends at t = {} s of {} s",
                st.t_last_s, s.run.duration_s
            ),
        )
    } else if c.success.criterion == Criterion::Safe {
        safe_outcome(c, t, rho, st.t_last_s, row.max_surface_separation_m)
    } else if !(row.settle_time_s.is_finite()
        && st.t_last_s - row.settle_time_s >= c.success.settle_window_s)
    {
        (
            "not_settled",
            format!(
                "|rho - rho_target| <= {band} m held only from t = {} s (needs the last {} s)",
                row.settle_time_s, c.success.settle_window_s
            ),
        )
    } else {
        ("ok", String::new())
    };
    row.outcome = outcome.into();
    row.reason = reason;
    row
}

/// The safe criterion's verdict on a complete run without contact: the largest surface
/// separation below `safe_gap_max_m`, and rho's range over the last `settle_window_s`
/// within `settle_band_m`.
fn safe_outcome(
    c: &Campaign,
    t: &[f64],
    rho: &[f64],
    t_last_s: f64,
    max_gap_m: f64,
) -> (&'static str, String) {
    let s = &c.success;
    // A NaN gap is no evidence of safety.
    if max_gap_m.is_nan() || max_gap_m >= s.safe_gap_max_m {
        return (
            "not_settled",
            format!(
                "surface separation reached {max_gap_m} m (safe_gap_max_m {} m)",
                s.safe_gap_max_m
            ),
        );
    }
    let from_s = t_last_s - s.settle_window_s;
    let last: Vec<f64> = t
        .iter()
        .zip(rho)
        .filter(|(t, _)| **t >= from_s)
        .map(|(_, &r)| r)
        .collect();
    // A non-finite sample is never at rest (f64::min would pass over it).
    let range = if last.iter().all(|r| r.is_finite()) {
        let hi = last.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let lo = last.iter().copied().fold(f64::INFINITY, f64::min);
        hi - lo
    } else {
        f64::NAN
    };
    if range <= s.settle_band_m {
        ("ok", String::new())
    } else {
        (
            "not_settled",
            format!(
                "rho moved by {range} m over the last {} s (settle_band_m {} m)",
                s.settle_window_s, s.settle_band_m
            ),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::campaign::file::design_target_rho_m;

    fn safe_campaign(extra: &str) -> Campaign {
        let text = format!(
            "[campaign]\nruns = 1\nmaster_seed = 1\n[success]\ncriterion = \"safe\"\nsettle_window_s = 100.0\n{extra}"
        );
        Campaign::from_str(&text, Path::new("safe.toml")).unwrap()
    }

    #[test]
    fn the_safe_criterion_judges_the_gap_and_the_rest_wherever_it_is() {
        let c = safe_campaign("");
        let t: Vec<f64> = (0..=300).map(f64::from).collect();
        // Falls from 0.70 to rest at 0.62 m by t = 150 s, then moves by 0.5 mm at most.
        let rho: Vec<f64> = t
            .iter()
            .map(|&t| {
                if t < 150.0 {
                    0.70 - 0.08 * t / 150.0
                } else {
                    0.62 + 5e-4 * (t / 300.0)
                }
            })
            .collect();
        assert_eq!(safe_outcome(&c, &t, &rho, 300.0, 0.1).0, "ok");
        let (o, why) = safe_outcome(&c, &t, &rho, 300.0, 0.25);
        assert_eq!(o, "not_settled");
        assert!(why.contains("surface separation reached 0.25 m"), "{why}");
        // Still moving 2 mm in the window: not at rest.
        let moving: Vec<f64> = t.iter().map(|&t| 0.62 + 2e-5 * t).collect();
        let (o, why) = safe_outcome(&c, &t, &moving, 300.0, 0.1);
        assert_eq!(o, "not_settled");
        assert!(why.contains("over the last 100 s"), "{why}");
        let mut nan = rho.clone();
        nan[250] = f64::NAN;
        assert_eq!(safe_outcome(&c, &t, &nan, 300.0, 0.1).0, "not_settled");
        // The settle criterion's own keys stay as they were; a bad criterion is named.
        assert_eq!(c.success.criterion, Criterion::Safe);
        let e = Campaign::from_str(
            "[campaign]\nruns = 1\nmaster_seed = 1\n[success]\ncriterion = \"calm\"\n",
            Path::new("bad.toml"),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("success.criterion"), "{e}");
    }

    /// The truth model (plant-sim) and the design model (fsw) are written
    /// independently; their equilibria must agree on dispersed formations.
    #[test]
    fn truth_and_design_models_agree() {
        let mut worst = 0.0_f64;
        let mut n = 0;
        for (i, scale) in [0.9, 0.95, 1.0, 1.05, 1.1].iter().enumerate() {
            for target in [Target::Near, Target::Far] {
                let mut p = FormationParams::default();
                p.d0_m *= scale;
                p.m1_kg *= 2.0 - scale;
                p.delta2_m *= 1.0 + 0.01 * i as f64;
                let truth = truth_equilibrium_rho_m(&p, p.mu_bar_am2, target);
                let design = design_target_rho_m(&p, target);
                assert!(truth.is_finite() && design.is_finite(), "{p:?} {target:?}");
                let d = (truth - design).abs() / design;
                worst = worst.max(d);
                n += 1;
                assert!(
                    d < 1e-9,
                    "{target:?} {p:?}: truth {truth} m, design {design} m"
                );
            }
        }
        // The two are different code: equal to the bit everywhere would be suspicious
        // of one calling the other; printed for the record.
        println!("MEASURED {n} formations: largest relative difference truth vs design {worst:e}");
        // And the check can fail: a wrong mu_bar moves the truth root.
        let p = FormationParams::default();
        let off = truth_equilibrium_rho_m(&p, p.mu_bar_am2 * 1.01, Target::Far);
        assert!((off - design_target_rho_m(&p, Target::Far)).abs() > 1e-6);
    }
}
