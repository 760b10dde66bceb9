//! Stacked time histories (PNG) sharing one time axis.

use std::path::Path;

use plotters::prelude::*;

use super::style::{ensure_font, extent};
use crate::error::{Error, Result};

/// One line of a time-history panel.
pub struct Series {
    pub label: String,
    pub color: RGBColor,
    /// Line width, px. Lines that may lie on top of each other (controls held at one value)
    /// are drawn widest first, so each stays visible as a band around the next.
    pub width: u32,
    /// (t s, value)
    pub points: Vec<(f64, f64)>,
}

/// One panel of stacked time histories: its y label and its lines.
pub struct Panel {
    pub ylabel: String,
    pub series: Vec<Series>,
}

/// Width of the legend strip at the right of each panel, px: the legend sits beside the
/// data, never on it.
const LEGEND_W: u32 = 180;

/// Stacked time-history panels sharing the time axis (PNG, written atomically); each panel's
/// legend is drawn in a strip at its right.
pub fn time_panels(path: &Path, title: &str, panels: &[Panel], size: (u32, u32)) -> Result<()> {
    time_panels_shaded(path, title, panels, size, None, &[])
}

/// As [`time_panels`], with the time span `shade` (s) shaded in every panel: the window the
/// statistics are taken over, labelled in the first panel; and each of `events` (time s,
/// what) a dashed vertical line in every panel, labelled in the first.
pub fn time_panels_shaded(
    path: &Path,
    title: &str,
    panels: &[Panel],
    size: (u32, u32),
    shade: Option<(f64, f64)>,
    events: &[(f64, String)],
) -> Result<()> {
    ensure_font()?;
    let points = || {
        panels
            .iter()
            .flat_map(|p| &p.series)
            .flat_map(|s| &s.points)
    };
    let (t0, t1) = extent(points().map(|p| p.0));
    // Also false for an empty plot (infinite bounds) and NaN times.
    if t0.partial_cmp(&t1) != Some(std::cmp::Ordering::Less) || !(t1 - t0).is_finite() {
        return Err(Error::Invalid(format!(
            "{}: nothing to plot (no time span)",
            path.display()
        )));
    }
    let draw = |tmp: &Path| -> std::result::Result<(), Box<dyn std::error::Error>> {
        let root = BitMapBackend::new(tmp, size).into_drawing_area();
        root.fill(&WHITE)?;
        let root = root.titled(title, ("sans-serif", 20))?;
        let areas = root.split_evenly((panels.len(), 1));
        for (k, (panel, area)) in panels.iter().zip(&areas).enumerate() {
            let last = k + 1 == panels.len();
            let (w, _) = area.dim_in_pixel();
            let (plot_area, legend_area) = area.split_horizontally(w.saturating_sub(LEGEND_W));
            let (lo, hi) = extent(
                panel
                    .series
                    .iter()
                    .flat_map(|s| &s.points)
                    .map(|p| p.1)
                    .filter(|v| v.is_finite()),
            );
            let (lo, hi) = if lo <= hi { (lo, hi) } else { (0.0, 1.0) };
            let pad = ((hi - lo) * 0.05).max(1e-6);
            let mut chart = ChartBuilder::on(&plot_area)
                .margin(6)
                // The last panel carries the time axis's tick labels and its name below them.
                .x_label_area_size(if last { 48 } else { 24 })
                .y_label_area_size(70)
                .build_cartesian_2d(t0..t1, (lo - pad)..(hi + pad))?;
            chart
                .configure_mesh()
                .x_label_formatter(&crate::plot::style::tick)
                .y_label_formatter(&crate::plot::style::tick)
                .light_line_style(WHITE)
                .y_desc(panel.ylabel.as_str())
                .x_desc(if last { "t, s" } else { "" })
                .label_style(("sans-serif", 13))
                .axis_desc_style(("sans-serif", 15))
                .draw()?;
            if let Some((a, b)) = shade {
                let (a, b) = (a.max(t0), b.min(t1));
                if a < b {
                    chart.draw_series(std::iter::once(Rectangle::new(
                        [(a, lo - pad), (b, hi + pad)],
                        RGBColor(232, 232, 232).filled(),
                    )))?;
                    if k == 0 {
                        // Inside the first panel's top left corner of the span.
                        chart.draw_series(std::iter::once(
                            EmptyElement::at((a, hi + pad))
                                + Text::new(
                                    "statistics window",
                                    (4, 3),
                                    ("sans-serif", 13).into_font().color(&RGBColor(90, 90, 90)),
                                ),
                        ))?;
                    }
                }
            }
            for (i, (te, what)) in events
                .iter()
                .filter(|(t, _)| (t0..=t1).contains(t))
                .enumerate()
            {
                let grey = RGBColor(60, 60, 60);
                chart.draw_series(DashedLineSeries::new(
                    [(*te, lo - pad), (*te, hi + pad)],
                    6,
                    4,
                    grey.stroke_width(1),
                ))?;
                if k == 0 {
                    chart.draw_series(std::iter::once(
                        EmptyElement::at((*te, hi + pad))
                            + Text::new(
                                what.clone(),
                                // One line each, so close events keep their labels apart;
                                // left of the line near the right edge.
                                (
                                    if *te > t0 + 0.8 * (t1 - t0) {
                                        -4 - 7 * what.chars().count() as i32
                                    } else {
                                        4
                                    },
                                    18 + 16 * i as i32,
                                ),
                                ("sans-serif", 13).into_font().color(&grey),
                            ),
                    ))?;
                }
            }
            for s in &panel.series {
                chart.draw_series(LineSeries::new(
                    s.points.iter().copied(),
                    s.color.stroke_width(s.width),
                ))?;
            }
            // The legend: a short line and the label per series, top down.
            for (i, s) in panel
                .series
                .iter()
                .filter(|s| !s.label.is_empty())
                .enumerate()
            {
                let y = 16 + 20 * i as i32;
                legend_area.draw(&PathElement::new(
                    vec![(8, y), (32, y)],
                    s.color.stroke_width(s.width.max(2)),
                ))?;
                legend_area.draw(&Text::new(s.label.clone(), (38, y - 7), ("sans-serif", 14)))?;
            }
        }
        root.present()?;
        Ok(())
    };
    crate::output::write_atomic_with_path(path, draw)
}
