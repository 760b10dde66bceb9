//! A sensitivity picture: how the spin changes along one swept input, with the other inputs
//! (launch states, Monte Carlo draws) as spread rather than as a second map axis. Three
//! panels over the input: the share of each mode, the mean angle of attack and the mean spin
//! rate Omega b/2V (each run a dot in its mode's colour; a line per mode its mean, the
//! bar their range).

use std::collections::BTreeMap;
use std::path::Path;

use plotters::prelude::*;

use super::style::{ensure_font, extent, label, mode_color, note_lines};
use crate::error::{Error, Result};
use crate::sim::spin::Mode;

/// One run's point: the swept value, its mode, mean alpha (deg) and mean Omega b/2V.
struct Point {
    x: f64,
    mode: Mode,
    alpha: Option<f64>,
    rate: Option<f64>,
}

fn read(results: &Path, x: &str, filter: Option<(&str, &str)>) -> Result<Vec<Point>> {
    let mut rdr = csv::Reader::from_path(results)
        .map_err(|e| Error::input(results, None, None, e.to_string()))?;
    let header = rdr
        .headers()
        .map_err(|e| Error::input(results, Some(1), None, e.to_string()))?
        .clone();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| Error::input(results, Some(1), Some(name), "no such column"))
    };
    let (cx, cm, ca, cr) = (
        col(x)?,
        col("mode")?,
        col("mean_alpha_deg")?,
        col("mean_spin_rate_hat")?,
    );
    let cf = filter.map(|(k, v)| col(k).map(|c| (c, v))).transpose()?;
    let mut out = Vec::new();
    for (i, rec) in rdr.records().enumerate() {
        let line = i + 2;
        let rec = rec.map_err(|e| Error::input(results, Some(line), None, e.to_string()))?;
        if let Some((c, v)) = cf
            && &rec[c] != v
        {
            continue;
        }
        let xv: f64 = rec[cx]
            .parse()
            .ok()
            .filter(|v: &f64| v.is_finite())
            .ok_or_else(|| Error::input(results, Some(line), Some(x), "not a finite number"))?;
        let mode = Mode::parse(&rec[cm])
            .ok_or_else(|| Error::input(results, Some(line), Some("mode"), "unknown mode"))?;
        let num = |c: usize| rec[c].parse::<f64>().ok().filter(|v| v.is_finite());
        out.push(Point {
            x: xv,
            mode,
            alpha: num(ca),
            rate: num(cr),
        });
    }
    if out.is_empty() {
        return Err(Error::Invalid(format!(
            "{}: no rows for the sensitivity plot",
            results.display()
        )));
    }
    Ok(out)
}

/// Draws the sensitivity of the runs of `results` (those matching `filter`) to the column
/// `x` into `out` (PNG, atomically); returns a one-line summary (the modes and their counts).
pub fn draw_sensitivity(
    results: &Path,
    x: &str,
    filter: Option<(&str, &str)>,
    out: &Path,
    title: &str,
) -> Result<String> {
    let pts = read(results, x, filter)?;
    ensure_font()?;
    // The swept values, in order; each with its runs.
    let mut by_x: BTreeMap<i64, Vec<&Point>> = BTreeMap::new();
    for p in &pts {
        // Keyed by the value in millionths, so equal values group however they were printed.
        by_x.entry((p.x * 1e6).round() as i64).or_default().push(p);
    }
    let xs: Vec<f64> = by_x.keys().map(|k| *k as f64 / 1e6).collect();
    let step = xs
        .windows(2)
        .map(|w| w[1] - w[0])
        .fold(f64::INFINITY, f64::min);
    let step = if step.is_finite() { step } else { 1.0 };
    let (x0, x1) = (xs[0] - 0.6 * step, xs[xs.len() - 1] + 0.6 * step);
    let modes: Vec<Mode> = Mode::ALL
        .into_iter()
        .filter(|m| pts.iter().any(|p| p.mode == *m))
        .collect();
    let range = |f: fn(&Point) -> Option<f64>| {
        let (lo, hi) = extent(pts.iter().filter_map(f));
        if lo <= hi {
            let pad = ((hi - lo) * 0.08).max(1e-3);
            (lo - pad, hi + pad)
        } else {
            (0.0, 1.0)
        }
    };
    let draw = |tmp: &Path| -> std::result::Result<(), Box<dyn std::error::Error>> {
        let root = BitMapBackend::new(tmp, (1100, 1000)).into_drawing_area();
        root.fill(&WHITE)?;
        let root = root.titled(title, ("sans-serif", 20))?;
        let (w, _) = root.dim_in_pixel();
        let (plots, legend) = root.split_horizontally(w - 220);
        let panels = plots.split_evenly((3, 1));
        // 1. The share of each mode at each value: stacked bars.
        let mut chart = ChartBuilder::on(&panels[0])
            .margin(8)
            .x_label_area_size(24)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, 0.0..100.0)?;
        chart
            .configure_mesh()
            .x_label_formatter(&crate::plot::style::tick)
            .y_label_formatter(&crate::plot::style::tick)
            .disable_x_mesh()
            .y_desc("share of runs, %")
            .label_style(("sans-serif", 13))
            .axis_desc_style(("sans-serif", 15))
            .draw()?;
        for (k, runs) in &by_x {
            let xv = *k as f64 / 1e6;
            let n = runs.len() as f64;
            let mut bottom = 0.0;
            for m in &modes {
                let share = 100.0 * runs.iter().filter(|p| p.mode == *m).count() as f64 / n;
                if share > 0.0 {
                    chart.draw_series(std::iter::once(Rectangle::new(
                        [(xv - 0.4 * step, bottom), (xv + 0.4 * step, bottom + share)],
                        mode_color(*m).filled(),
                    )))?;
                }
                bottom += share;
            }
        }
        // 2 and 3. A characteristic: each run a dot, the mean a line, the range a bar.
        let panel = |area: &DrawingArea<BitMapBackend, plotters::coord::Shift>,
                     ylabel: &str,
                     f: fn(&Point) -> Option<f64>,
                     last: bool|
         -> std::result::Result<(), Box<dyn std::error::Error>> {
            let (lo, hi) = range(f);
            let mut chart = ChartBuilder::on(area)
                .margin(8)
                .x_label_area_size(if last { 48 } else { 24 })
                .y_label_area_size(70)
                .build_cartesian_2d(x0..x1, lo..hi)?;
            chart
                .configure_mesh()
                .x_label_formatter(&crate::plot::style::tick)
                .y_label_formatter(&crate::plot::style::tick)
                .light_line_style(WHITE)
                .y_desc(ylabel)
                .x_desc(if last { label(x) } else { String::new() })
                .label_style(("sans-serif", 13))
                .axis_desc_style(("sans-serif", 15))
                .draw()?;
            // One mean per mode at each value: where two modes coexist, the mean of both
            // would be a value no run reaches.
            let mut means: Vec<Vec<Option<(f64, f64)>>> = vec![Vec::new(); modes.len()];
            for (k, runs) in &by_x {
                let xv = *k as f64 / 1e6;
                for (i, m) in modes.iter().enumerate() {
                    let vals: Vec<f64> = runs
                        .iter()
                        .filter(|p| p.mode == *m)
                        .filter_map(|p| f(p))
                        .collect();
                    means[i].push(
                        (!vals.is_empty())
                            .then(|| (xv, vals.iter().sum::<f64>() / vals.len() as f64)),
                    );
                }
            }
            for (k, runs) in &by_x {
                let xv = *k as f64 / 1e6;
                let vals: Vec<f64> = runs.iter().filter_map(|p| f(p)).collect();
                if vals.is_empty() {
                    continue;
                }
                let (mn, mx) = extent(vals.iter().copied());
                chart.draw_series(std::iter::once(PathElement::new(
                    vec![(xv, mn), (xv, mx)],
                    RGBColor(150, 150, 150).stroke_width(1),
                )))?;
                for p in runs.iter() {
                    if let Some(v) = f(p) {
                        chart.draw_series(std::iter::once(Circle::new(
                            (xv, v),
                            3,
                            mode_color(p.mode).filled(),
                        )))?;
                    }
                }
            }
            // Each mode's means as lines through the values where it occurs (broken where it
            // does not), darker than its dots.
            for (m, pts) in modes.iter().zip(&means) {
                let c = mode_color(*m);
                let dark = RGBColor(
                    (c.0 as f64 * 0.6) as u8,
                    (c.1 as f64 * 0.6) as u8,
                    (c.2 as f64 * 0.6) as u8,
                );
                for run in pts.split(Option::is_none) {
                    let line: Vec<(f64, f64)> = run.iter().flatten().copied().collect();
                    if line.len() == 1 {
                        chart.draw_series(std::iter::once(Cross::new(
                            line[0],
                            4,
                            dark.stroke_width(2),
                        )))?;
                    } else {
                        chart.draw_series(LineSeries::new(line, dark.stroke_width(2)))?;
                    }
                }
            }
            Ok(())
        };
        panel(&panels[1], "mean angle of attack, deg", |p| p.alpha, false)?;
        panel(&panels[2], "mean spin rate Omega b/2V", |p| p.rate, true)?;
        // The legend: the modes present, and how to read the dots.
        legend.draw(&Text::new("mode", (10, 40), ("sans-serif", 16)))?;
        let mut y = 66;
        for m in &modes {
            let n = pts.iter().filter(|p| p.mode == *m).count();
            legend.draw(&Rectangle::new(
                [(10, y), (32, y + 16)],
                mode_color(*m).filled(),
            ))?;
            legend.draw(&Text::new(
                format!("{} ({n})", m.label()),
                (40, y + 1),
                ("sans-serif", 14),
            ))?;
            y += 26;
        }
        note_lines(
            &legend,
            &[
                "dots: one run each",
                "lines: the mean of",
                "each mode (darker)",
                "grey bar: range over",
                "the other inputs",
            ],
            (10, y + 20),
            18,
        )?;
        root.present()?;
        Ok(())
    };
    crate::output::write_atomic_with_path(out, draw)?;
    Ok(modes
        .iter()
        .map(|m| {
            format!(
                "{} {}",
                m.name(),
                pts.iter().filter(|p| p.mode == *m).count()
            )
        })
        .collect::<Vec<_>>()
        .join(", "))
}
