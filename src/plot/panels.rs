//! Stacked time histories (PNG) sharing one time axis.

use std::path::Path;

use plotters::prelude::*;

use super::style::ensure_font;
use crate::error::{Error, Result};

/// One line of a time-history panel.
pub struct Series {
    pub label: String,
    pub color: RGBColor,
    /// (t s, value)
    pub points: Vec<(f64, f64)>,
}

/// One panel of stacked time histories: its y label and its lines.
pub struct Panel {
    pub ylabel: String,
    pub series: Vec<Series>,
}

/// Stacked time-history panels sharing the time axis (PNG, written atomically; the legend is
/// drawn in the first panel).
pub fn time_panels(path: &Path, title: &str, panels: &[Panel], size: (u32, u32)) -> Result<()> {
    ensure_font()?;
    let points = || {
        panels
            .iter()
            .flat_map(|p| &p.series)
            .flat_map(|s| &s.points)
    };
    let (t0, t1) = points().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
        (a.min(p.0), b.max(p.0))
    });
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
        let root = root.titled(title, ("sans-serif", 22))?;
        let areas = root.split_evenly((panels.len(), 1));
        for (k, (panel, area)) in panels.iter().zip(&areas).enumerate() {
            let (lo, hi) = panel
                .series
                .iter()
                .flat_map(|s| &s.points)
                .filter(|p| p.1.is_finite())
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                    (a.min(p.1), b.max(p.1))
                });
            let (lo, hi) = if lo <= hi { (lo, hi) } else { (0.0, 1.0) };
            let pad = ((hi - lo) * 0.05).max(1e-6);
            let mut chart = ChartBuilder::on(area)
                .margin(6)
                .x_label_area_size(28)
                .y_label_area_size(60)
                .build_cartesian_2d(t0..t1, (lo - pad)..(hi + pad))?;
            chart
                .configure_mesh()
                .light_line_style(WHITE)
                .y_desc(panel.ylabel.as_str())
                .x_desc(if k + 1 == panels.len() { "t, s" } else { "" })
                .label_style(("sans-serif", 13))
                .draw()?;
            for s in &panel.series {
                let color = s.color;
                chart
                    .draw_series(LineSeries::new(s.points.iter().copied(), color))?
                    .label(s.label.clone())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
            }
            if k == 0 {
                chart
                    .configure_series_labels()
                    .background_style(WHITE.mix(0.8))
                    .border_style(BLACK)
                    .label_font(("sans-serif", 13))
                    .draw()?;
            }
        }
        root.present()?;
        Ok(())
    };
    crate::output::write_atomic_with_path(path, draw)
}
