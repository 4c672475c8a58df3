//! `separation.svg` (rho(t), Figs. 5a/6a) and `dipole.svg` (mu_FP(t),
//! Figs. 5b/6b), for one run or as an overlay of several, and for a frozen-image run
//! `attitude.svg` beside them (each craft's rotation angle from the b frame), through
//! `fsw_linux::plot` (pure-Rust SVG). Long runs are decimated to
//! [`MAX_POINTS_PER_CURVE`] points per curve, keeping min and max per bucket.

use crate::launcher::error::{Error, Result};
use crate::report::telemetry::{decimate, Telemetry};
use fsw_linux::plot::{draw_svg, LinePlot, Series};
use std::path::Path;

/// Points per plotted curve at most.
pub const MAX_POINTS_PER_CURVE: usize = 4000;

/// One run, ready to plot.
pub struct RunCurves {
    /// Legend label (the scenario name).
    pub name: String,
    /// rho(t), in metres.
    pub rho: Vec<(f64, f64)>,
    /// mu_cmd(t), in A m^2.
    pub mu_cmd: Vec<(f64, f64)>,
    /// mu_applied(t), in A m^2.
    pub mu_applied: Vec<(f64, f64)>,
    /// Target separation rho0, in metres.
    pub rho0_m: f64,
    /// Nominal dipole mu_bar, in A m^2.
    pub mu_bar_am2: f64,
    /// The fsw's reference rho_ref(t) from reference.csv, when a manoeuvre moved it.
    pub rho_ref: Vec<(f64, f64)>,
    /// The feedforward mu_bar(rho_ref(t)) from reference.csv.
    pub mu_ref: Vec<(f64, f64)>,
    /// |att1|(t) and |att2|(t), each craft's rotation angle from the b frame, in rad
    /// (empty unless the frozen-image truth flew).
    pub attitude: [Vec<(f64, f64)>; 2],
}

impl RunCurves {
    /// Takes the curves out of `tel`, decimated.
    pub fn new(name: &str, tel: &Telemetry, rho0_m: f64, mu_bar_am2: f64) -> Self {
        let d = |c: &str| decimate(&tel.series(c), MAX_POINTS_PER_CURVE);
        Self {
            name: name.to_string(),
            rho: d("rho_m"),
            mu_cmd: d("mu_cmd_am2"),
            mu_applied: d("mu_applied_am2"),
            rho0_m,
            mu_bar_am2,
            rho_ref: Vec::new(),
            mu_ref: Vec::new(),
            attitude: tel
                .attitude_angles()
                .map(|a| decimate(&a, MAX_POINTS_PER_CURVE)),
        }
    }

    /// Adds the fsw's reference log (DIR/reference.csv: t_s,rho_ref_m,mu_ref_am2) when it
    /// shows the reference moving; a constant reference keeps the plain rho0 line.
    pub fn with_reference(mut self, dir: &Path) -> Self {
        let Ok(text) = std::fs::read_to_string(dir.join("reference.csv")) else {
            return self;
        };
        // Most runs hold one reference throughout, told by its text alone (one value,
        // one `{}` text; NaN is never equal to itself, so a NaN reference "moves"): every
        // row's text after its time (`rho_ref,mu_ref`) the same. A row that differs only
        // in mu_ref is parsed, and judged by rho_ref as every moving one is.
        let mut rests = text.lines().skip(1).map(|l| {
            l.bytes()
                .position(|b| b == b',')
                .map_or("", |i| &l[i + 1..])
        });
        if let Some(first) = rests.next() {
            let rho = first.split(',').next().unwrap_or("");
            let nan = rho.trim().parse::<f64>().is_ok_and(f64::is_nan);
            if !nan && rests.all(|t| t == first) {
                return self;
            }
        }
        // The run files' own reader (a byte scan, in parts on the cores when large).
        let names = ["t_s", "rho_ref_m", "mu_ref_am2"];
        let Ok(table) = interfaces::files::telemetry::Table::parse_with(&text, &names) else {
            return self;
        };
        let (t, r, m) = (
            table.col(names[0]),
            table.col(names[1]),
            table.col(names[2]),
        );
        let rho: Vec<(f64, f64)> = t.iter().copied().zip(r.iter().copied()).collect();
        let mu: Vec<(f64, f64)> = t.iter().copied().zip(m.iter().copied()).collect();
        let moved = rho.windows(2).any(|w| w[0].1 != w[1].1);
        if moved {
            self.rho_ref = decimate(&rho, MAX_POINTS_PER_CURVE);
            self.mu_ref = decimate(&mu, MAX_POINTS_PER_CURVE);
        }
        self
    }

    fn t_span(&self) -> (f64, f64) {
        let t = || {
            self.rho
                .iter()
                .chain(&self.mu_applied)
                .map(|p| p.0)
                .filter(|t| t.is_finite())
        };
        (
            t().fold(f64::INFINITY, f64::min),
            t().fold(f64::NEG_INFINITY, f64::max),
        )
    }
}

fn span(runs: &[RunCurves]) -> (f64, f64) {
    let (lo, hi) = runs
        .iter()
        .map(RunCurves::t_span)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |a, b| {
            (a.0.min(b.0), a.1.max(b.1))
        });
    if lo.is_finite() && hi.is_finite() {
        (lo, hi)
    } else {
        (0.0, 1.0)
    }
}

/// Distinct finite reference values, in order of first appearance.
fn distinct(values: impl Iterator<Item = f64>) -> Vec<f64> {
    let mut out: Vec<f64> = Vec::new();
    for v in values.filter(|v| v.is_finite()) {
        if !out
            .iter()
            .any(|o| (o - v).abs() <= 1e-12 * o.abs().max(1e-300))
        {
            out.push(v);
        }
    }
    out
}

fn hline(v: f64, (t0, t1): (f64, f64)) -> Vec<(f64, f64)> {
    vec![(t0, v), (t1, v)]
}

/// Draws `dir/separation.svg` and `dir/dipole.svg` of one run, on two threads (the
/// files are independent, and `sil run` draws them with the run over and the cores free).
pub fn draw_run(dir: &Path, run: &RunCurves) -> Result<()> {
    let t = span(std::slice::from_ref(run));
    std::thread::scope(|s| {
        let separation = s.spawn(|| draw_separation(dir, run, t));
        let dipole = draw_dipole(dir, run, t).and_then(|()| draw_attitude(dir, run));
        separation
            .join()
            .unwrap_or_else(|_| {
                Err(Error::failed(
                    "drawing separation.svg",
                    "the thread panicked",
                ))
            })
            .and(dipole)
    })
}

fn draw_separation(dir: &Path, run: &RunCurves, t: (f64, f64)) -> Result<()> {
    let rho0 = hline(run.rho0_m, t);
    let rho0_label = format!("rho0 = {:.6} m", run.rho0_m);
    let mut sep = vec![Series {
        label: "rho",
        points: &run.rho,
        dashed: false,
    }];
    if !run.rho_ref.is_empty() {
        sep.push(Series {
            label: "rho_ref (manoeuvre reference)",
            points: &run.rho_ref,
            dashed: true,
        });
    } else if run.rho0_m.is_finite() {
        sep.push(Series {
            label: &rho0_label,
            points: &rho0,
            dashed: true,
        });
    }
    svg(
        &dir.join("separation.svg"),
        &LinePlot {
            title: &format!("Separation rho(t): {}", run.name),
            x_label: "t [s]",
            y_label: "rho [m]",
            series: &sep,
            markers: &[],
            y_range: None,
        },
    )
}

/// `dir/attitude.svg` when the run has attitudes (a frozen-image truth): drawn beside
/// the separation, since what the paper's model hides shows in both.
fn draw_attitude(dir: &Path, run: &RunCurves) -> Result<()> {
    if run.attitude.iter().all(Vec::is_empty) {
        return Ok(());
    }
    let series = [
        Series {
            label: "|att1| (craft 1, the magnet)",
            points: &run.attitude[0],
            dashed: false,
        },
        Series {
            label: "|att2| (craft 2, the superconductor)",
            points: &run.attitude[1],
            dashed: true,
        },
    ];
    svg(
        &dir.join("attitude.svg"),
        &LinePlot {
            title: &format!("Attitude from the b frame: {}", run.name),
            x_label: "t [s]",
            y_label: "rotation angle [rad]",
            series: &series,
            markers: &[],
            y_range: None,
        },
    )
}

fn draw_dipole(dir: &Path, run: &RunCurves, t: (f64, f64)) -> Result<()> {
    let mu_bar = hline(run.mu_bar_am2, t);
    let mu_bar_label = format!("mu_bar = {:.6} A m^2", run.mu_bar_am2);
    let moving = !run.mu_ref.is_empty();
    let dip = [
        Series {
            label: "mu_cmd",
            points: &run.mu_cmd,
            dashed: false,
        },
        Series {
            label: "mu_applied (mu_FP)",
            points: &run.mu_applied,
            dashed: false,
        },
        Series {
            label: if moving {
                "mu_bar(rho_ref) feedforward"
            } else {
                &mu_bar_label
            },
            points: if moving { &run.mu_ref } else { &mu_bar },
            dashed: true,
        },
    ];
    svg(
        &dir.join("dipole.svg"),
        &LinePlot {
            title: &format!("Dipole mu_FP(t): {}", run.name),
            x_label: "t [s]",
            y_label: "mu_FP [A m^2]",
            series: &dip,
            markers: &[],
            y_range: None,
        },
    )
}

/// Draws `dir/separation.svg` and `dir/dipole.svg` with one curve per run.
pub fn draw_overlay(dir: &Path, runs: &[RunCurves]) -> Result<()> {
    let t = span(runs);
    let labels = unique_labels(runs);
    let title_names = labels.join(" vs ");
    let rho = Overlay {
        file: "separation.svg",
        title: "Separation rho(t)",
        y_label: "rho [m]",
        curve: |r| &r.rho,
        reference: |r| r.rho0_m,
        reference_label: |v| format!("rho0 = {v:.6} m"),
    };
    let mu = Overlay {
        file: "dipole.svg",
        title: "Dipole mu_FP(t)",
        y_label: "mu_FP (applied) [A m^2]",
        curve: |r| &r.mu_applied,
        reference: |r| r.mu_bar_am2,
        reference_label: |v| format!("mu_bar = {v:.6} A m^2"),
    };
    for o in [rho, mu] {
        let refs: Vec<(String, Vec<(f64, f64)>)> = distinct(runs.iter().map(o.reference))
            .into_iter()
            .map(|v| ((o.reference_label)(v), hline(v, t)))
            .collect();
        let mut series: Vec<Series<'_>> = runs
            .iter()
            .zip(&labels)
            .map(|(r, l)| Series {
                label: l,
                points: (o.curve)(r),
                dashed: false,
            })
            .collect();
        series.extend(refs.iter().map(|(l, p)| Series {
            label: l,
            points: p,
            dashed: true,
        }));
        svg(
            &dir.join(o.file),
            &LinePlot {
                title: &format!("{}: {title_names}", o.title),
                x_label: "t [s]",
                y_label: o.y_label,
                series: &series,
                markers: &[],
                y_range: None,
            },
        )?;
    }
    Ok(())
}

/// One overlay plot: which curve of each run, and its dashed reference line.
struct Overlay {
    file: &'static str,
    title: &'static str,
    y_label: &'static str,
    curve: fn(&RunCurves) -> &[(f64, f64)],
    reference: fn(&RunCurves) -> f64,
    reference_label: fn(f64) -> String,
}

/// Run names as legend labels; a repeated name gets ` #2`, ` #3`, ...
fn unique_labels(runs: &[RunCurves]) -> Vec<String> {
    let mut out = Vec::with_capacity(runs.len());
    for (i, r) in runs.iter().enumerate() {
        let seen = runs[..i].iter().filter(|o| o.name == r.name).count();
        out.push(if seen == 0 {
            r.name.clone()
        } else {
            format!("{} #{}", r.name, seen + 1)
        });
    }
    out
}

/// `fsw_linux::plot::draw_svg`, its error typed (it names the file already).
fn svg(path: &Path, plot: &LinePlot<'_>) -> Result<()> {
    draw_svg(path, plot).map_err(|e| Error::failed("", e))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn curves_of(reference: &str) -> RunCurves {
        let dir = std::env::temp_dir().join(format!(
            "fluxpin-plots-{}-{}",
            std::process::id(),
            reference.len()
        ));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("reference.csv"), reference).unwrap();
        let tel = Telemetry::default();
        let c = RunCurves::new("x", &tel, 0.7, 0.2).with_reference(&dir);
        std::fs::remove_dir_all(&dir).unwrap();
        c
    }

    /// The reference curves are drawn when rho_ref moves, not when it holds (told by
    /// its text), and a NaN reference counts as moving, as the values would say.
    #[test]
    fn the_reference_is_drawn_when_it_moves() {
        let head = "t_s,rho_ref_m,mu_ref_am2\n";
        let held = format!("{head}0,0.7,0.2212\n0.1,0.7,0.2212\n0.2,0.7,0.2212\n");
        assert!(curves_of(&held).rho_ref.is_empty());
        let moved = format!("{head}0,0.7,0.2212\n0.1,0.7,0.2212\n0.2,0.705,0.23\n");
        let c = curves_of(&moved);
        assert_eq!(c.rho_ref, [(0.0, 0.7), (0.1, 0.7), (0.2, 0.705)]);
        assert_eq!(c.mu_ref.last(), Some(&(0.2, 0.23)));
        // mu_ref alone moving is parsed, and judged by rho_ref: held.
        let mu_only = format!("{head}0,0.7,0.2212\n0.1,0.7,0.23\n");
        assert!(curves_of(&mu_only).rho_ref.is_empty());
        let nan = format!("{head}0,NaN,0.2\n0.1,NaN,0.2\n");
        assert_eq!(curves_of(&nan).rho_ref.len(), 2);
    }
}
