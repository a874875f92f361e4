//! `sweep.png`: one figure of a sweep over one swept field (the figure against it) or two (each
//! run a point at its two values, coloured by the figure), failed runs left out.

use super::plots::{draw_png, ensure_font, PlotError, FONT};
use plotters::prelude::*;
use std::path::Path;

/// One run on the plot: its value of the first swept field, of the second (if there are two),
/// and the figure.
pub type SweepPoint = (f64, Option<f64>, f64);

/// The plot's labels: title, the swept fields and the figure.
pub struct SweepLabels<'a> {
    pub title: &'a str,
    pub x: &'a str,
    pub y: Option<&'a str>,
    pub figure: &'a str,
}

pub fn plot_sweep(
    path: &Path,
    labels: &SweepLabels<'_>,
    points: &[SweepPoint],
) -> Result<(), PlotError> {
    ensure_font()?;
    let finite: Vec<SweepPoint> = points
        .iter()
        .copied()
        .filter(|(x, y, v)| x.is_finite() && v.is_finite() && y.is_none_or(f64::is_finite))
        .collect();
    if finite.is_empty() {
        return Err(PlotError::NoRows);
    }
    let span = |values: &mut dyn Iterator<Item = f64>| {
        let (lo, hi) = values.fold((f64::MAX, f64::MIN), |(l, h), v| (l.min(v), h.max(v)));
        let pad = ((hi - lo) * 0.05).max(1e-9 * hi.abs().max(1.0));
        (lo - pad, hi + pad)
    };
    let (x0, x1) = span(&mut finite.iter().map(|p| p.0));
    draw_png(path, (1100, 800), |root| {
        root.fill(&WHITE)?;
        let (title, body) = root.split_vertically(40);
        title.draw(&Text::new(labels.title.to_string(), (20, 10), (FONT, 22)))?;
        match labels.y {
            None => {
                let (v0, v1) = span(&mut finite.iter().map(|p| p.2));
                let mut chart = ChartBuilder::on(&body)
                    .margin(16)
                    .x_label_area_size(45)
                    .y_label_area_size(90)
                    .build_cartesian_2d(x0..x1, v0..v1)?;
                chart
                    .configure_mesh()
                    .x_desc(labels.x)
                    .y_desc(labels.figure)
                    .label_style((FONT, 15))
                    .draw()?;
                let mut line: Vec<(f64, f64)> = finite.iter().map(|p| (p.0, p.2)).collect();
                line.sort_by(|a, b| a.0.total_cmp(&b.0));
                chart.draw_series(LineSeries::new(line.clone(), BLUE.mix(0.4)))?;
                chart.draw_series(line.into_iter().map(|p| Circle::new(p, 4, BLUE.filled())))?;
            }
            Some(y_label) => {
                let (y0, y1) = span(&mut finite.iter().filter_map(|p| p.1));
                let (lo, hi) = finite
                    .iter()
                    .fold((f64::MAX, f64::MIN), |(l, h), p| (l.min(p.2), h.max(p.2)));
                let (plot, key) = body.split_horizontally(900);
                let mut chart = ChartBuilder::on(&plot)
                    .margin(16)
                    .x_label_area_size(45)
                    .y_label_area_size(90)
                    .build_cartesian_2d(x0..x1, y0..y1)?;
                chart
                    .configure_mesh()
                    .x_desc(labels.x)
                    .y_desc(y_label)
                    .label_style((FONT, 15))
                    .draw()?;
                chart.draw_series(finite.iter().map(|&(x, y, v)| {
                    Circle::new((x, y.unwrap_or(0.0)), 7, colour(v, lo, hi).filled())
                }))?;
                draw_key(&key, labels.figure, lo, hi)?;
            }
        }
        Ok(())
    })
}

/// From blue (the smallest figure) to red (the largest).
fn colour(v: f64, lo: f64, hi: f64) -> RGBColor {
    let s = if hi > lo {
        ((v - lo) / (hi - lo)).clamp(0.0, 1.0)
    } else {
        0.5
    };
    let channel = |a: f64, b: f64| (a + (b - a) * s).round() as u8;
    RGBColor(
        channel(49.0, 215.0),
        channel(54.0, 48.0),
        channel(149.0, 39.0),
    )
}

/// The colour key beside the points: the figure's name, its range top to bottom.
fn draw_key<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    figure: &str,
    lo: f64,
    hi: f64,
) -> Result<(), PlotError>
where
    PlotError: From<DrawingAreaErrorKind<DB::ErrorType>>,
{
    area.draw(&Text::new(figure.to_string(), (10, 20), (FONT, 15)))?;
    let steps = 40;
    for k in 0..steps {
        let v = hi - (hi - lo) * k as f64 / (steps - 1) as f64;
        let top = 50 + k * 12;
        area.draw(&Rectangle::new(
            [(20, top), (50, top + 12)],
            colour(v, lo, hi).filled(),
        ))?;
    }
    area.draw(&Text::new(format!("{hi:.4}"), (60, 50), (FONT, 14)))?;
    area.draw(&Text::new(
        format!("{lo:.4}"),
        (60, 50 + 12 * (steps - 1)),
        (FONT, 14),
    ))?;
    Ok(())
}
