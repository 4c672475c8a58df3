//! SVG line plots for the ground tools (`fsw-design`, the `sil` launcher).
//!
//! This module owns the look of every Fluxpin plot: pure-Rust SVG through
//! plotters with no font library, so a fresh machine draws them.

use plotters::prelude::*;
use std::path::Path;

/// One named curve.
pub struct Series<'a> {
    /// Legend label.
    pub label: &'a str,
    /// Points (x, y).
    pub points: &'a [(f64, f64)],
    /// Dashed (reference) rather than solid.
    pub dashed: bool,
}

/// A plot: title, axis labels, curves, and optional marked points.
pub struct LinePlot<'a> {
    /// Title above the plot.
    pub title: &'a str,
    /// Label of the x axis, with its unit.
    pub x_label: &'a str,
    /// Label of the y axis, with its unit.
    pub y_label: &'a str,
    /// The curves.
    pub series: &'a [Series<'a>],
    /// Points to mark with a circle (e.g. zeros), with a legend label.
    pub markers: &'a [(f64, f64)],
    /// y range; `None` fits the data.
    pub y_range: Option<(f64, f64)>,
}

const COLORS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
];

/// The range of the finite `values`, padded by 5 % ((0, 1) when there are none).
pub fn fit(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = if hi > lo {
        0.05 * (hi - lo)
    } else {
        lo.abs().max(1e-12) * 0.05
    };
    (lo - pad, hi + pad)
}

/// A tick label with as many decimals as the axis span needs, scientific only for
/// very small or very large magnitudes.
pub fn tick_label(v: f64, span: f64) -> String {
    // A tick meant to be 0 arrives as round-off (e.g. -6.8e-21 on a 1e-5 axis).
    let v = if v.abs() < 1e-9 * span.abs() { 0.0 } else { v };
    let mag = v.abs().max(span.abs());
    if mag != 0.0 && !(1e-3..1e6).contains(&mag) {
        return format!("{v:.3e}");
    }
    let step = (span.abs() / 10.0).max(f64::MIN_POSITIVE);
    let decimals = (-step.log10().floor()).clamp(0.0, 9.0) as usize;
    format!("{v:.decimals$}")
}

/// Draws `plot` to an SVG file at `path`.
pub fn draw_svg(path: &Path, plot: &LinePlot<'_>) -> Result<(), String> {
    let err = |e: &dyn std::fmt::Display| format!("cannot draw {}: {e}", path.display());
    let root = SVGBackend::new(path, (900, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let (x0, x1) = fit(plot
        .series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.0)));
    let (y0, y1) = plot.y_range.unwrap_or_else(|| {
        fit(plot
            .series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.1))
            .chain(plot.markers.iter().map(|p| p.1)))
    });
    let mut chart = ChartBuilder::on(&root)
        .caption(plot.title, ("sans-serif", 22))
        .margin(16)
        .x_label_area_size(44)
        .y_label_area_size(90)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc(plot.x_label)
        .y_desc(plot.y_label)
        .y_label_formatter(&|v| tick_label(*v, y1 - y0))
        .x_label_formatter(&|v| tick_label(*v, x1 - x0))
        .draw()
        .map_err(|e| err(&e))?;
    for (i, s) in plot.series.iter().enumerate() {
        let color = COLORS[i % COLORS.len()];
        let clipped = s
            .points
            .iter()
            .filter(|p| p.0.is_finite() && p.1.is_finite())
            .map(|&(x, y)| (x, y.clamp(y0, y1)));
        if s.dashed {
            chart
                .draw_series(DashedLineSeries::new(clipped, 8, 5, color.stroke_width(2)))
                .map_err(|e| err(&e))?
                .label(s.label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
        } else {
            chart
                .draw_series(LineSeries::new(clipped, color.stroke_width(2)))
                .map_err(|e| err(&e))?
                .label(s.label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
        }
    }
    if !plot.markers.is_empty() {
        chart
            .draw_series(
                plot.markers
                    .iter()
                    .map(|&(x, y)| Circle::new((x, y), 6, BLACK.stroke_width(2))),
            )
            .map_err(|e| err(&e))?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))?;
    Ok(())
}
