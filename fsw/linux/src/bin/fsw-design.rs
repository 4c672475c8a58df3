//! `fsw-design [SCENARIO.toml] [--json] [--plot DIR] [--gains FILE]`: the ground design tool.
//!
//! Reproduces the paper's Section IV-V: orbit rate, equilibria (Fig. 4), mu_bar
//! (Fig. 3), A, B, eig(A), the LQR gain K and eig(A - BK) at every equilibrium, and
//! at the paper's rounded point. `--gains FILE` writes the gain file the `fsw`
//! runner can load instead of designing at start.
#![deny(missing_docs)]

use fsw_core::design::{design_equilibrium, design_paper_point, paper_weights, TargetRoot};
use fsw_core::lqr::LqrWeights;
use fsw_core::model::{equilibria, mu_bar_am2, omega_rad_s, u1_dot_at_rest_m_s2};
use fsw_linux::plot::{draw_svg, LinePlot, Series};
use interfaces::scenario::Scenario;
use interfaces::FormationParams;
use nalgebra::Complex;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

struct Args {
    scenario: Option<PathBuf>,
    json: bool,
    plot: Option<PathBuf>,
    gains: Option<PathBuf>,
}

const USAGE: &str = "usage: fsw-design [SCENARIO.toml] [--json] [--plot DIR] [--gains FILE]";

fn parse_args() -> Result<Args, String> {
    let mut a = Args {
        scenario: None,
        json: false,
        plot: None,
        gains: None,
    };
    let mut it = std::env::args().skip(1);
    while let Some(s) = it.next() {
        match s.as_str() {
            "--json" => a.json = true,
            "--plot" => a.plot = Some(it.next().ok_or("--plot needs a directory")?.into()),
            "--gains" => a.gains = Some(it.next().ok_or("--gains needs a file name")?.into()),
            "-h" | "--help" => return Err(USAGE.into()),
            _ if s.starts_with('-') => return Err(format!("unknown option {s}; {USAGE}")),
            _ if a.scenario.is_none() => a.scenario = Some(s.into()),
            _ => return Err(format!("unexpected argument {s}; {USAGE}")),
        }
    }
    Ok(a)
}

fn eig_json(e: &[Complex<f64>]) -> Value {
    Value::Array(e.iter().map(|c| json!([c.re, c.im])).collect())
}

fn fmt_eig(e: &[Complex<f64>]) -> String {
    e.iter()
        .map(|c| format!("{:+.4e} {:+.4e}i", c.re, c.im))
        .collect::<Vec<_>>()
        .join(", ")
}

fn run() -> Result<(), String> {
    let args = parse_args()?;
    let scenario = match &args.scenario {
        Some(path) => Scenario::from_file(path).map_err(|e| e.to_string())?,
        None => Scenario::default(),
    };
    let p = scenario.formation;
    let user_w = match scenario.control.q_diag {
        Some(q) => Some(LqrWeights {
            q_diag: q,
            r: scenario.control.r,
        }),
        None => None,
    };
    if let Some(w) = &user_w {
        w.validate().map_err(|e| e.to_string())?;
    }
    let eqs = equilibria(&p).map_err(|e| e.to_string())?;
    let omega = omega_rad_s(&p);
    let mut entries = Vec::new();
    let mut report = String::new();
    report += &format!(
        "Fluxpin design report\n  Omega = {omega:.10e} rad/s, r_cm = {} m, mu_bar = {} A m^2\n  {} equilibri{} in 0 < s <= {} m\n",
        p.r_cm_m(),
        p.mu_bar_am2,
        eqs.len(),
        if eqs.len() == 1 { "um" } else { "a" },
        p.s_max_m
    );
    for (i, eq) in eqs.iter().enumerate() {
        let root = if i == 0 {
            TargetRoot::Near
        } else {
            TargetRoot::Far
        };
        let w = user_w.unwrap_or(paper_weights(root));
        let d =
            design_equilibrium(&p, eq, &w).map_err(|e| format!("equilibrium {}: {e}", eq.rho_m))?;
        let pp = design_paper_point(&p, eq, &w).map_err(|e| format!("paper point: {e}"))?;
        let a: Vec<Vec<f64>> = (0..6)
            .map(|r| (0..6).map(|c| d.at_root.lin.a[(r, c)]).collect())
            .collect();
        let b: Vec<f64> = d.at_root.lin.b.iter().copied().collect();
        // The integral trim the scenario asks for, designed about this root's K (the fsw
        // flies it about its target only).
        let integral = scenario.control.integral_time_s.map(|time_s| {
            (
                time_s,
                fsw_core::design::integral_design(&d.at_root.lin, &d.at_root.gain.k, time_s),
            )
        });
        let integral_json = match &integral {
            None => Value::Null,
            Some((time_s, Ok(i))) => json!({
                "time_s": time_s,
                "dc_gain_m_per_am2": i.dc_gain_m_per_am2,
                "k_i_am2_per_m_s": i.k_i_am2_per_m_s,
                "eig": eig_json(&i.eig),
                "error": Value::Null,
            }),
            Some((time_s, Err(e))) => json!({ "time_s": time_s, "error": e.to_string() }),
        };
        entries.push(json!({
            "integral": integral_json,
            "rho_m": eq.rho_m,
            "s_m": eq.s_m,
            "u2_m_s": eq.u2_m_s,
            "mu_bar_am2": eq.mu_bar_am2,
            "open_loop_stable": d.open_loop_stable,
            "a": a,
            "b": b,
            "eig_a": eig_json(&d.eig_a),
            "q_diag": w.q_diag,
            "r": w.r,
            "k": d.at_root.gain.k,
            "eig_a_bk": eig_json(&d.eig_a_bk),
            "care_residual_rel": d.at_root.gain.care.residual_rel,
            "beyond_validated_range": eq.s_m > interfaces::S_VALIDATED_M,
            "closed_loop_stable": fsw_core::lqr::is_stable(&d.eig_a_bk),
            "paper_point": {
                "rho_m": pp.rho_m,
                "mu_am2": pp.mu_am2,
                "k": pp.gain.k,
                "eig_a_bk": eig_json(&pp.eig_a_bk),
            },
        }));
        report += &format!(
            "\nEquilibrium {} ({}): rho0 = {:.10} m (s = {:.6e} m), u2_bar = {:.7e} m/s, mu_bar = {} A m^2\n",
            i + 1,
            if d.open_loop_stable { "open-loop stable" } else { "open-loop UNSTABLE" },
            eq.rho_m,
            eq.s_m,
            eq.u2_m_s,
            eq.mu_bar_am2
        );
        if eq.s_m > interfaces::S_VALIDATED_M {
            report += &format!(
                "  warning: s = {:.7} m is beyond the {} m up to which the force model (Eq. 1) was validated\n",
                eq.s_m,
                interfaces::S_VALIDATED_M
            );
        }
        report += "  A =\n";
        for row in &a {
            report += &format!(
                "    [{}]\n",
                row.iter()
                    .map(|v| format!("{v:+.5e}"))
                    .collect::<Vec<_>>()
                    .join(" ")
            );
        }
        report += &format!(
            "  B = [{}]\n",
            b.iter()
                .map(|v| format!("{v:+.5e}"))
                .collect::<Vec<_>>()
                .join(" ")
        );
        report += &format!("  eig(A)    = {}\n", fmt_eig(&d.eig_a));
        report += &format!("  Q = diag{:?}, R = {}\n", w.q_diag, w.r);
        report += &format!(
            "  K         = [{}]  (CARE residual {:.1e})\n",
            d.at_root
                .gain
                .k
                .iter()
                .map(|v| format!("{v:.6}"))
                .collect::<Vec<_>>()
                .join(", "),
            d.at_root.gain.care.residual_rel
        );
        report += &format!("  eig(A-BK)  = {}\n", fmt_eig(&d.eig_a_bk));
        report +=
            &format!(
            "  at the paper's point rho = {} m, mu = {} held:\n    K = [{}]\n    eig(A-BK) = {}\n",
            pp.rho_m,
            pp.mu_am2,
            pp.gain.k.iter().map(|v| format!("{v:.6}")).collect::<Vec<_>>().join(", "),
            fmt_eig(&pp.eig_a_bk)
        );
        match &integral {
            None => {}
            Some((time_s, Ok(i))) => {
                report += &format!(
                    "  integral trim, time constant {time_s} s: DC gain {:.6e} m/(A m^2), k_i = {:.6e} A m^2/(m s)\n    eig = {}\n",
                    i.dc_gain_m_per_am2,
                    i.k_i_am2_per_m_s,
                    fmt_eig(&i.eig)
                )
            }
            Some((_, Err(e))) => report += &format!("  integral trim: {e}\n"),
        }
    }
    if let Some(dir) = &args.plot {
        std::fs::create_dir_all(dir)
            .map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
        plot_fig3(&p, &dir.join("fig3_mu_bar.svg"))?;
        plot_fig4(&p, &eqs, &dir.join("fig4_u1dot.svg"))?;
        report += &format!("\nplots written to {}\n", dir.display());
    }
    if let Some(path) = &args.gains {
        let text =
            fsw_linux::gainfile::write_gain_file(&p, scenario.control.target, user_w.as_ref())
                .map_err(|e| e.to_string())?;
        std::fs::write(path, text).map_err(|e| format!("cannot write {}: {e}", path.display()))?;
        report += &format!("gain file written to {}\n", path.display());
    }
    if args.json {
        let doc = json!({
            "omega_rad_s": omega,
            "r_cm_m": p.r_cm_m(),
            "mu_bar_am2": p.mu_bar_am2,
            "param_hash": format!("{:#018x}", p.hash()),
            "equilibria": entries,
        });
        println!(
            "{}",
            serde_json::to_string_pretty(&doc).map_err(|e| e.to_string())?
        );
    } else {
        print!("{report}");
    }
    Ok(())
}

/// Fig. 3: mu_bar against surface separation for several d0.
fn plot_fig3(p: &FormationParams, path: &Path) -> Result<(), String> {
    let d0s = [0.01, 0.02, 0.03, 0.04];
    let curves: Vec<(String, Vec<(f64, f64)>)> = d0s
        .iter()
        .map(|&d0| {
            let q = FormationParams { d0_m: d0, ..*p };
            let pts = (0..600)
                .filter_map(|i| {
                    let s = d0 * 1.02 + (0.12 - d0 * 1.02) * i as f64 / 599.0;
                    mu_bar_am2(&q, q.contact_rho_m() + s).ok().map(|m| (s, m))
                })
                .collect();
            (format!("d0 = {d0} m"), pts)
        })
        .collect();
    let series: Vec<Series> = curves
        .iter()
        .map(|(l, pts)| Series {
            label: l,
            points: pts,
            dashed: false,
        })
        .collect();
    draw_svg(
        path,
        &LinePlot {
            title: "Fig. 3: dipole mu_bar holding a surface separation",
            x_label: "surface separation s = rho - delta1 - delta2 (m)",
            y_label: "mu_bar (A m^2 = J/T)",
            series: &series,
            markers: &[],
            y_range: Some((0.0, 1.0)),
        },
    )
}

/// Fig. 4: u1_dot at rest against surface separation, zeros marked.
fn plot_fig4(
    p: &FormationParams,
    eqs: &fsw_core::model::Equilibria,
    path: &Path,
) -> Result<(), String> {
    let s_hi = (eqs.iter().map(|e| e.s_m).fold(0.0, f64::max) * 1.3).min(p.s_max_m);
    let s_lo = p.d0_m * 0.97;
    let pts: Vec<(f64, f64)> = (0..800)
        .map(|i| {
            let s = s_lo + (s_hi - s_lo) * i as f64 / 799.0;
            (
                s,
                u1_dot_at_rest_m_s2(p, p.contact_rho_m() + s, p.mu_bar_am2),
            )
        })
        .collect();
    let min = pts.iter().map(|q| q.1).fold(0.0, f64::min);
    let markers: Vec<(f64, f64)> = eqs.iter().map(|e| (e.s_m, 0.0)).collect();
    let zero = [(s_lo, 0.0), (s_hi, 0.0)];
    draw_svg(
        path,
        &LinePlot {
            title: "Fig. 4: u1_dot at rest (zeros are the equilibria)",
            x_label: "surface separation s = rho - delta1 - delta2 (m)",
            y_label: "u1_dot (m/s^2)",
            series: &[
                Series {
                    label: "u1_dot, mu = mu_bar",
                    points: &pts,
                    dashed: false,
                },
                Series {
                    label: "zero",
                    points: &zero,
                    dashed: true,
                },
            ],
            markers: &markers,
            y_range: Some((1.1 * min, -0.6 * min)),
        },
    )
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("fsw-design: {e}");
            ExitCode::FAILURE
        }
    }
}
