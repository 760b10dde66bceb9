//! Bifurcation diagrams (PNG): steady-spin branches over a parameter, with their stability,
//! folds and Hopf points, and a sweep's simulated attractors on top.

use std::path::Path;

use plotters::prelude::*;

use super::style::{ensure_font, mode_color};
use crate::error::{Error, Result};
use crate::sim::spin::Mode;

/// One branch of a bifurcation diagram: (parameter, alpha deg, Omega b/2V, stable) in
/// arclength order.
pub struct BranchCurve {
    pub color: RGBColor,
    pub points: Vec<(f64, f64, f64, bool)>,
}

/// A simulated attractor on a bifurcation diagram: parameter, mean alpha (deg), mean
/// Omega b/2V, mode.
pub type OverlayPoint = (f64, f64, f64, Mode);

/// Reads one panel's value off a branch point, an overlay point and a marker.
type PanelPicks = (
    &'static str,
    fn(&(f64, f64, f64, bool)) -> f64,
    fn(&OverlayPoint) -> f64,
    fn(&(f64, f64, f64)) -> f64,
);

/// A located fold or Hopf point: its kind ("fold" or "hopf"), parameter, alpha and Omega b/2V.
pub struct BranchMarker {
    pub kind: &'static str,
    pub at: (f64, f64, f64),
}

/// A bifurcation diagram (PNG, written atomically): alpha and Omega b/2V against the parameter,
/// two panels; stable stretches solid, unstable ones dashed, folds as triangles, Hopf points
/// as red crosses and the bifurcations of cycles (period doubling, torus, homoclinic) as blue
/// squares, and the simulated attractors of a sweep over the same parameter
/// (parameter, mean alpha, mean Omega b/2V, mode) as dots in the modes' map colours.
pub fn bifurcation(
    path: &Path,
    title: &str,
    xlabel: &str,
    curves: &[BranchCurve],
    markers: &[BranchMarker],
    overlay: &[OverlayPoint],
) -> Result<()> {
    ensure_font()?;
    let xs = curves
        .iter()
        .flat_map(|c| c.points.iter().map(|p| p.0))
        .chain(overlay.iter().map(|o| o.0));
    let (x0, x1) = xs
        .filter(|x| x.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
    if x0.partial_cmp(&x1) != Some(std::cmp::Ordering::Less) {
        return Err(Error::Invalid(format!(
            "{}: nothing to plot (the branches span no parameter range)",
            path.display()
        )));
    }
    let draw = |tmp: &Path| -> std::result::Result<(), Box<dyn std::error::Error>> {
        let root = BitMapBackend::new(tmp, (1000, 900)).into_drawing_area();
        root.fill(&WHITE)?;
        let root = root.titled(title, ("sans-serif", 22))?;
        let (key_area, root) = root.split_vertically(44);
        for (i, line) in [
            "black: steady spins    teal: spiral dives (below the stall)    brown: periodic \
             orbits (alpha min and max)    solid: stable    dashed: unstable",
            "dots: simulated means, by mode    triangle: fold    red cross: Hopf    blue \
             square: period doubling, torus or homoclinic",
        ]
        .into_iter()
        .enumerate()
        {
            key_area.draw(&Text::new(
                line,
                (70, 4 + 19 * i as i32),
                ("sans-serif", 14),
            ))?;
        }
        let areas = root.split_evenly((2, 1));
        let panels: [PanelPicks; 2] = [
            ("alpha, deg", |p| p.1, |o| o.1, |m| m.1),
            ("Omega b/2V", |p| p.2, |o| o.2, |m| m.2),
        ];
        for ((ylabel, pick, pick_o, pick_m), area) in panels.into_iter().zip(&areas) {
            let ys = curves
                .iter()
                .flat_map(|c| c.points.iter().map(pick))
                .chain(overlay.iter().map(pick_o))
                .filter(|y| y.is_finite());
            let (lo, hi) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| {
                (a.min(y), b.max(y))
            });
            let (lo, hi) = if lo <= hi { (lo, hi) } else { (0.0, 1.0) };
            let pad = ((hi - lo) * 0.06).max(1e-3);
            let xpad = (x1 - x0) * 0.02;
            let mut chart = ChartBuilder::on(area)
                .margin(10)
                .x_label_area_size(40)
                .y_label_area_size(64)
                .build_cartesian_2d((x0 - xpad)..(x1 + xpad), (lo - pad)..(hi + pad))?;
            chart
                .configure_mesh()
                .x_label_formatter(&crate::plot::style::tick)
                .y_label_formatter(&crate::plot::style::tick)
                .light_line_style(WHITE.mix(0.0))
                .y_desc(ylabel)
                .x_desc(xlabel)
                .label_style(("sans-serif", 14))
                .axis_desc_style(("sans-serif", 15))
                .draw()?;
            for c in curves {
                // Stretches of one stability, each sharing its end point with the next.
                let mut start = 0;
                while start + 1 < c.points.len() {
                    let stable = c.points[start + 1].3 && c.points[start].3;
                    let mut end = start + 1;
                    while end + 1 < c.points.len()
                        && (c.points[end + 1].3 && c.points[end].3) == stable
                    {
                        end += 1;
                    }
                    let seg: Vec<(f64, f64)> = c.points[start..=end]
                        .iter()
                        .map(|p| (p.0, pick(p)))
                        .collect();
                    if stable {
                        chart.draw_series(LineSeries::new(seg, c.color.stroke_width(3)))?;
                    } else {
                        chart.draw_series(DashedLineSeries::new(
                            seg,
                            8,
                            6,
                            c.color.stroke_width(2),
                        ))?;
                    }
                    start = end;
                }
            }
            chart.draw_series(
                overlay
                    .iter()
                    .filter(|o| pick_o(o).is_finite())
                    .map(|o| Circle::new((o.0, pick_o(o)), 3, mode_color(o.3).filled())),
            )?;
            // Markers of one kind closer than about a marker's size are drawn once: the
            // unstable high-alpha branches fold and Hopf many times at small parameter values,
            // and the triangles piled up there.
            let (dx, dy) = ((x1 - x0 + 2.0 * xpad) / 90.0, (hi - lo + 2.0 * pad) / 40.0);
            let mut drawn: Vec<(&str, f64, f64)> = Vec::new();
            for m in markers {
                let at = (m.at.0, pick_m(&m.at));
                if drawn
                    .iter()
                    .any(|d| d.0 == m.kind && (d.1 - at.0).abs() < dx && (d.2 - at.1).abs() < dy)
                {
                    continue;
                }
                drawn.push((m.kind, at.0, at.1));
                match m.kind {
                    "fold" => {
                        chart.draw_series(std::iter::once(TriangleMarker::new(
                            at,
                            9,
                            BLACK.filled(),
                        )))?;
                    }
                    "hopf" => {
                        chart.draw_series(std::iter::once(Cross::new(
                            at,
                            8,
                            RED.stroke_width(3),
                        )))?;
                    }
                    // A bifurcation of cycles: period doubling, torus, homoclinic.
                    _ => {
                        chart.draw_series(std::iter::once(Rectangle::new(
                            [(at.0, at.1), (at.0, at.1)],
                            BLACK.stroke_width(1),
                        )))?;
                        chart.draw_series(std::iter::once(
                            EmptyElement::at(at)
                                + Rectangle::new([(-6, -6), (6, 6)], BLUE.stroke_width(3)),
                        ))?;
                    }
                }
            }
        }
        root.present()?;
        Ok(())
    };
    crate::output::write_atomic_with_path(path, draw)
}
