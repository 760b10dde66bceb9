//! Grouped bars (PNG): one panel per quantity, a group of bars per item (a record, say), one
//! bar per series in each group (before and after, say).

use std::path::Path;

use plotters::prelude::*;

use super::style::ensure_font;
use crate::error::{Error, Result};

/// One panel: its title and, per series, one value per group.
pub struct BarPanel {
    pub title: String,
    /// `values[s][g]`: series s, group g.
    pub values: Vec<Vec<f64>>,
}

/// Height of the legend strip under the panels, px.
const LEGEND_H: u32 = 34;

/// Panels of grouped bars in `cols` columns (PNG, written atomically): each group labelled
/// under its bars, the series named once in a legend strip at the bottom.
pub fn grouped_bars(
    path: &Path,
    title: &str,
    groups: &[String],
    series: &[(&str, RGBColor)],
    panels: &[BarPanel],
    cols: usize,
    size: (u32, u32),
) -> Result<()> {
    ensure_font()?;
    if groups.is_empty() || panels.is_empty() || series.is_empty() {
        return Err(Error::Invalid(format!(
            "{}: nothing to plot (no groups, series or panels)",
            path.display()
        )));
    }
    let rows = panels.len().div_ceil(cols.max(1));
    let n = groups.len();
    let width = 0.8 / series.len() as f64;
    let draw = |tmp: &Path| -> std::result::Result<(), Box<dyn std::error::Error>> {
        let root = BitMapBackend::new(tmp, size).into_drawing_area();
        root.fill(&WHITE)?;
        let root = root.titled(title, ("sans-serif", 20))?;
        let (_, h) = root.dim_in_pixel();
        let (grid, legend) = root.split_vertically(h.saturating_sub(LEGEND_H));
        let areas = grid.split_evenly((rows, cols.max(1)));
        for (panel, area) in panels.iter().zip(&areas) {
            let top = panel
                .values
                .iter()
                .flatten()
                .copied()
                .filter(|v| v.is_finite())
                .fold(0.0_f64, f64::max);
            let top = if top > 0.0 { 1.1 * top } else { 1.0 };
            let mut chart = ChartBuilder::on(area)
                .margin(8)
                .caption(panel.title.as_str(), ("sans-serif", 15))
                .x_label_area_size(30)
                .y_label_area_size(60)
                .build_cartesian_2d(-0.5..(n as f64 - 0.5), 0.0..top)?;
            chart
                .configure_mesh()
                .disable_x_mesh()
                .x_labels(n)
                .x_label_formatter(&|x: &f64| {
                    let i = x.round();
                    if (x - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < n {
                        groups[i as usize].clone()
                    } else {
                        String::new()
                    }
                })
                .y_label_formatter(&crate::plot::style::tick)
                .light_line_style(WHITE)
                .label_style(("sans-serif", 12))
                .draw()?;
            for (s, (_, color)) in series.iter().enumerate() {
                let x0 = -0.4 + s as f64 * width;
                chart.draw_series(
                    panel.values[s]
                        .iter()
                        .enumerate()
                        .filter(|(_, v)| v.is_finite())
                        .map(|(g, v)| {
                            let a = g as f64 + x0;
                            Rectangle::new([(a, 0.0), (a + 0.9 * width, *v)], color.filled())
                        }),
                )?;
            }
        }
        // The legend: a swatch and a name per series, left to right, centred.
        let (lw, lh) = legend.dim_in_pixel();
        let entry = 150i32;
        let start = (lw as i32 - entry * series.len() as i32) / 2;
        for (s, (name, color)) in series.iter().enumerate() {
            let x = start + entry * s as i32;
            let y = lh as i32 / 2;
            legend.draw(&Rectangle::new(
                [(x, y - 6), (x + 14, y + 6)],
                color.filled(),
            ))?;
            legend.draw(&Text::new(
                name.to_string(),
                (x + 20, y - 7),
                ("sans-serif", 14).into_font(),
            ))?;
        }
        root.present()?;
        Ok(())
    };
    crate::output::write_atomic_with_path(path, draw)
}
