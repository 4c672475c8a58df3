//! A campaign's SVG plots (pure-Rust plotters SVG backend, no font library):
//!
//! - `hist_<metric>.svg`: histograms of the final offset from the nominal
//!   target, the final offset from the truth's own equilibrium, the settle
//!   time, the largest dipole excursion and the smallest surface separation;
//! - `vs_<key>.svg`: for every dispersed key, the final offset from the
//!   target against the drawn value, successful runs as blue dots, failed
//!   runs as red crosses at the top edge when they have no final offset.

use super::rows::RunRow;
use crate::launcher::error::{Error, Result};
use plotters::prelude::*;
use serde_json::Value;
use std::path::Path;

const BLUE: RGBColor = RGBColor(31, 119, 180);
const RED: RGBColor = RGBColor(214, 39, 40);

fn range(v: &[f64]) -> (f64, f64) {
    fsw_linux::plot::fit(v.iter().copied())
}

fn file_safe(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// A histogram of `values` (non-finite ones are counted in the title).
pub fn histogram(path: &Path, title: &str, x_label: &str, values: &[f64]) -> Result<()> {
    let err =
        |e: &dyn std::fmt::Display| Error::failed(format!("cannot draw {}", path.display()), e);
    let finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    let bins = ((finite.len() as f64).sqrt().ceil() as usize).clamp(5, 40);
    let (lo, hi) = range(&finite);
    let w = (hi - lo) / bins as f64;
    let mut counts = vec![0u32; bins];
    for v in &finite {
        let b = (((v - lo) / w) as usize).min(bins - 1);
        counts[b] += 1;
    }
    let top = f64::from(counts.iter().copied().max().unwrap_or(0).max(1)) * 1.1;
    let root = SVGBackend::new(path, (900, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let missing = values.len() - finite.len();
    let caption = if missing > 0 {
        format!("{title} ({} runs, {missing} without a value)", finite.len())
    } else {
        format!("{title} ({} runs)", finite.len())
    };
    let mut chart = ChartBuilder::on(&root)
        .caption(caption, ("sans-serif", 20))
        .margin(16)
        .x_label_area_size(44)
        .y_label_area_size(60)
        .build_cartesian_2d(lo..hi, 0.0..top)
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc("runs")
        .x_label_formatter(&|v| format!("{v:.3e}"))
        .y_label_formatter(&|v| format!("{v:.0}"))
        .draw()
        .map_err(|e| err(&e))?;
    chart
        .draw_series(counts.iter().enumerate().map(|(i, &c)| {
            let x0 = lo + i as f64 * w;
            Rectangle::new([(x0, 0.0), (x0 + w, f64::from(c))], BLUE.mix(0.7).filled())
        }))
        .map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))
}

/// Final offset from the target against one dispersed value.
pub fn scatter(path: &Path, key: &str, xs: &[f64], rows: &[RunRow]) -> Result<()> {
    let err =
        |e: &dyn std::fmt::Display| Error::failed(format!("cannot draw {}", path.display()), e);
    let ys: Vec<f64> = rows.iter().map(RunRow::final_minus_target_m).collect();
    let (x0, x1) = range(xs);
    let (y0, y1) = range(&ys);
    let root = SVGBackend::new(path, (900, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(format!("Outcome vs {key}"), ("sans-serif", 20))
        .margin(16)
        .x_label_area_size(44)
        .y_label_area_size(90)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc(key)
        .y_desc("final rho - rho_target [m]")
        .x_label_formatter(&|v| format!("{v:.4e}"))
        .y_label_formatter(&|v| format!("{v:.3e}"))
        .draw()
        .map_err(|e| err(&e))?;
    let pts = |ok: bool| {
        xs.iter()
            .zip(rows)
            .zip(&ys)
            .filter(move |((x, r), _)| r.ok() == ok && x.is_finite())
            .map(move |((x, _), y)| (*x, if y.is_finite() { y.clamp(y0, y1) } else { y1 }))
            .collect::<Vec<_>>()
    };
    chart
        .draw_series(
            pts(true)
                .into_iter()
                .map(|p| Circle::new(p, 3, BLUE.filled())),
        )
        .map_err(|e| err(&e))?
        .label("ok")
        .legend(|(x, y)| Circle::new((x + 10, y), 3, BLUE.filled()));
    chart
        .draw_series(
            pts(false)
                .into_iter()
                .map(|p| Cross::new(p, 5, RED.stroke_width(2))),
        )
        .map_err(|e| err(&e))?
        .label("failed")
        .legend(|(x, y)| Cross::new((x + 10, y), 5, RED.stroke_width(2)));
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))
}

/// Every plot of the module doc into `out`.
pub fn draw_all(out: &Path, _meta: &Value, keys: &[String], rows: &[RunRow]) -> Result<()> {
    let col = |f: &dyn Fn(&RunRow) -> f64| rows.iter().map(f).collect::<Vec<f64>>();
    let hists: [(&str, &str, &str, Vec<f64>); 5] = [
        (
            "hist_final_minus_target",
            "Final rho - nominal target",
            "final rho - rho_target [m]",
            col(&RunRow::final_minus_target_m),
        ),
        (
            "hist_final_minus_truth_eq",
            "Final rho - truth equilibrium",
            "final rho - rho_truth_eq [m]",
            col(&RunRow::final_minus_truth_eq_m),
        ),
        (
            "hist_settle_time",
            "Settle time",
            "settle time [s]",
            col(&|r| r.settle_time_s),
        ),
        (
            "hist_max_abs_mu_minus_mu_bar",
            "Largest |mu - mu_bar|",
            "max |mu_applied - mu_bar| [A m^2]",
            col(&|r| r.max_abs_mu_minus_mu_bar_am2),
        ),
        (
            "hist_min_surface_separation",
            "Smallest surface separation",
            "min s [m]",
            col(&|r| r.min_surface_separation_m),
        ),
    ];
    for (file, title, x, v) in &hists {
        histogram(&out.join(format!("{file}.svg")), title, x, v)?;
    }
    for (i, k) in keys.iter().enumerate() {
        let xs: Vec<f64> = rows
            .iter()
            .map(|r| r.values.get(i).copied().unwrap_or(f64::NAN))
            .collect();
        scatter(&out.join(format!("vs_{}.svg", file_safe(k))), k, &xs, rows)?;
    }
    Ok(())
}
