//! Maps of sweep results (PNG): spin modes, or one characteristic, over two swept inputs.
//! Where several runs fall in one cell (Monte Carlo over launches) a mode map splits the cell
//! into strips as wide as each mode's share.

use std::collections::BTreeMap;
use std::path::Path;

use plotters::prelude::*;

use super::style::{ensure_font, label, mode_color, note_lines};
use crate::error::{Error, Result};
use crate::sim::spin::Mode;

/// What a map shows.
#[derive(Debug, Clone)]
pub struct MapSpec {
    pub x: String,
    pub y: String,
    /// `mode`, or a numeric column (its mean per cell).
    pub color: String,
    /// Keep rows whose column equals the value (as text, or as a number).
    pub filters: Vec<(String, String)>,
    /// Bins per axis when an axis has more distinct values than `max_levels`.
    pub bins: usize,
    pub max_levels: usize,
    pub title: Option<String>,
    /// On a mode map, mark each cell's spin direction (L, R, or L/R where its spins differ),
    /// from the `direction` column.
    pub direction: bool,
    /// On a mode map, draw the predicted boundaries of these `spinx boundaries` outputs (one
    /// along each key, say), and count the boundary cells within one cell of them.
    pub boundaries: Vec<std::path::PathBuf>,
}

/// Cell boundaries for the distinct values of an axis, or equal bins.
struct Cells {
    /// (lo, hi) of each cell.
    edges: Vec<(f64, f64)>,
    /// Cell centre values, when the axis is a grid.
    levels: Option<Vec<f64>>,
}

impl Cells {
    fn new(values: &[f64], bins: usize, max_levels: usize) -> Cells {
        let mut u: Vec<f64> = values.to_vec();
        u.sort_by(f64::total_cmp);
        u.dedup();
        if u.len() <= max_levels {
            let n = u.len();
            let gap = |i: usize| -> f64 {
                if n == 1 {
                    1.0
                } else if i + 1 < n {
                    u[i + 1] - u[i]
                } else {
                    u[i] - u[i - 1]
                }
            };
            let edges = (0..n)
                .map(|i| {
                    let lo = if i == 0 {
                        u[0] - gap(0) / 2.0
                    } else {
                        (u[i - 1] + u[i]) / 2.0
                    };
                    let hi = if i + 1 == n {
                        u[i] + gap(i) / 2.0
                    } else {
                        (u[i] + u[i + 1]) / 2.0
                    };
                    (lo, hi)
                })
                .collect();
            Cells {
                edges,
                levels: Some(u),
            }
        } else {
            let (lo, hi) = (u[0], u[u.len() - 1]);
            let w = (hi - lo) / bins as f64;
            Cells {
                edges: (0..bins)
                    .map(|i| (lo + i as f64 * w, lo + (i + 1) as f64 * w))
                    .collect(),
                levels: None,
            }
        }
    }

    fn index(&self, x: f64) -> usize {
        match &self.levels {
            Some(l) => l.iter().position(|v| *v == x).unwrap_or(0),
            None => {
                let (lo, hi) = (self.edges[0].0, self.edges[self.edges.len() - 1].1);
                let n = self.edges.len();
                (((x - lo) / (hi - lo) * n as f64) as usize).min(n - 1)
            }
        }
    }

    fn range(&self) -> std::ops::Range<f64> {
        self.edges[0].0..self.edges[self.edges.len() - 1].1
    }
}

/// Reads a results CSV and draws the map into `out` (PNG, written atomically); returns the
/// line that says what it drew.
pub fn draw_map(results: &Path, spec: &MapSpec, out: &Path) -> Result<String> {
    draw_map_counted(results, spec, out).map(|(line, _)| line)
}

/// As [`draw_map`], with the map's boundary cells held against the predicted boundaries
/// where `spec.boundaries` names some.
pub fn draw_map_counted(
    results: &Path,
    spec: &MapSpec,
    out: &Path,
) -> Result<(String, Option<crate::plot::boundaries::Agreement>)> {
    let mut reader = csv::Reader::from_path(results)
        .map_err(|e| Error::input(results, None, None, e.to_string()))?;
    let header = reader
        .headers()
        .map_err(|e| Error::input(results, Some(1), None, e.to_string()))?
        .clone();
    let col = |name: &str| {
        header.iter().position(|h| h == name).ok_or_else(|| {
            Error::input(
                results,
                Some(1),
                Some(name),
                format!(
                    "no such column (have: {})",
                    header.iter().collect::<Vec<_>>().join(", ")
                ),
            )
        })
    };
    let (cx, cy) = (col(&spec.x)?, col(&spec.y)?);
    let ccolor = if spec.color == "mode" {
        col("mode")?
    } else {
        col(&spec.color)?
    };
    let filters: Vec<(usize, String)> = spec
        .filters
        .iter()
        .map(|(k, v)| Ok((col(k)?, v.clone())))
        .collect::<Result<_>>()?;
    // A refined sweep (explore::refine) draws each point at the size of its level on the
    // axes it refined: sweep.json beside results.csv names them.
    let refined = refined_axes(results);
    let clevel = header.iter().position(|h| h == "level");
    let cdir = if spec.direction && spec.color == "mode" {
        Some(col("direction")?)
    } else {
        None
    };
    // A recovery figure (turns, time, fall) of a run that did not recover counts to max_s:
    // such runs are marked, not coloured.
    let cunrecovered = crate::sim::recovery::RecoveryOutcome::COUNTED_TO_MAX
        .contains(&spec.color.as_str())
        .then(|| header.iter().position(|h| h == "recovered"))
        .flatten();
    let mut dirs: Vec<String> = Vec::new();
    let mut pts: Vec<(f64, f64, String)> = Vec::new();
    let mut levels: Vec<u32> = Vec::new();
    for (i, rec) in reader.records().enumerate() {
        let rec = rec.map_err(|e| Error::input(results, Some(i + 2), None, e.to_string()))?;
        let keep = filters.iter().all(|(c, v)| {
            let cell = &rec[*c];
            cell == v || matches!((cell.parse::<f64>(), v.parse::<f64>()), (Ok(a), Ok(b)) if a == b)
        });
        if !keep {
            continue;
        }
        // The axes must be finite: an infinite one has no cell (and hung the drawing), a NaN
        // one would be left out of the picture while the legend still counted it.
        let parse = |c: usize, name: &str| -> Result<f64> {
            crate::error::finite_cell(results, i + 2, name, &rec[c])
        };
        let mut color = rec[ccolor].to_owned();
        if cunrecovered.is_some_and(|c| &rec[c] == "false") {
            color = NOT_RECOVERED.to_owned();
        }
        if spec.color == "mode" && Mode::parse(&color).is_none() {
            return Err(Error::input(
                results,
                Some(i + 2),
                Some("mode"),
                format!(
                    "unknown mode {color:?} (expected one of {})",
                    Mode::ALL.map(Mode::name).join(", ")
                ),
            ));
        }
        pts.push((parse(cx, &spec.x)?, parse(cy, &spec.y)?, color));
        if let Some(c) = cdir {
            dirs.push(rec[c].to_owned());
        }
        levels.push(clevel.and_then(|c| rec[c].parse().ok()).unwrap_or(0));
    }
    if pts.is_empty() {
        return Err(Error::Invalid(format!(
            "{}: no rows to map{}",
            results.display(),
            if filters.is_empty() {
                ""
            } else {
                " after the filters"
            }
        )));
    }
    if spec.color != "mode" && !pts.iter().any(|p| finite_value(&p.2).is_some()) {
        return Err(Error::Invalid(format!(
            "{}: column `{}` has no finite value in the {} rows to map (a divergent run has \
             none): map another column, or filter those rows out",
            results.display(),
            spec.color,
            pts.len()
        )));
    }
    // A refined axis spans its whole finest grid, though most of its points were not run.
    let axis_cells = |vals: Vec<f64>, refined_axis: bool| {
        let vals = if refined_axis { lattice(&vals) } else { vals };
        Cells::new(&vals, spec.bins, spec.max_levels)
    };
    let xs = axis_cells(pts.iter().map(|p| p.0).collect(), refined.contains(&spec.x));
    let ys = axis_cells(pts.iter().map(|p| p.1).collect(), refined.contains(&spec.y));
    ensure_font()?;

    let ext = out.extension().and_then(|e| e.to_str()).unwrap_or("");
    if !ext.eq_ignore_ascii_case("png") {
        return Err(Error::Invalid(format!(
            "{}: maps are written as .png",
            out.display()
        )));
    }
    let title = spec.title.clone().unwrap_or_else(|| {
        let what = if spec.color == "mode" {
            "spin mode".to_owned()
        } else {
            label(&spec.color)
        };
        format!("{what} over {} and {}", spec.x, spec.y)
    });
    let rects = rectangles(
        &pts,
        &levels,
        &xs,
        &ys,
        [refined.contains(&spec.x), refined.contains(&spec.y)],
    );
    if !spec.boundaries.is_empty() && spec.color != "mode" {
        return Err(Error::Invalid(
            "--boundaries draws over a mode map: leave out --color".into(),
        ));
    }
    let predicted = spec
        .boundaries
        .iter()
        .map(|dir| crate::plot::boundaries::read_for_map(dir, &spec.x, &spec.y, &spec.filters))
        .collect::<Result<Vec<_>>>()?;
    let mut summary = String::new();
    crate::output::write_atomic_with_path(out, |tmp| {
        render(
            tmp,
            &title,
            spec,
            (&xs, &ys),
            &rects,
            &pts,
            (&dirs, &predicted),
        )
        .map(|s| summary = s)
    })?;
    if predicted.is_empty() {
        return Ok((summary, None));
    }
    let agreement = agreement_of(&xs, &ys, &rects, &predicted);
    for w in predicted.iter().flat_map(|b| &b.warnings) {
        summary.push_str(&format!("; warning: {w}"));
    }
    summary.push_str(&format!("; {agreement}"));
    Ok((summary, Some(agreement)))
}

/// The lattice of a map's axis: its grid values (the finest grid on a refined axis), or its
/// bins' centres.
fn nodes(c: &Cells) -> Vec<f64> {
    match &c.levels {
        Some(l) => l.clone(),
        None => c.edges.iter().map(|(a, b)| 0.5 * (a + b)).collect(),
    }
}

/// The map's boundary cells held against the predicted boundaries: at each node of the
/// lattice, the runs of the cell drawn there (the finest one covering it).
fn agreement_of(
    xs: &Cells,
    ys: &Cells,
    rects: &Rects,
    b: &[crate::plot::boundaries::MapBoundaries],
) -> crate::plot::boundaries::Agreement {
    let (nx, ny) = (nodes(xs), nodes(ys));
    let modes = |i: usize, j: usize| -> Option<Vec<String>> {
        let (x, y) = (nx[i], ny[j]);
        rects
            .iter()
            .rev()
            .find(|((x0, x1, y0, y1), _)| *x0 <= x && x <= *x1 && *y0 <= y && y <= *y1)
            .map(|(_, l)| l.iter().map(|m| m.to_string()).collect())
    };
    crate::plot::boundaries::agreement(&nx, &ny, &modes, b)
}

/// Every point of the finest grid through `values`: from the least to the greatest in steps
/// of the smallest spacing between them (the values themselves when that would be more than
/// 100000 points).
fn lattice(values: &[f64]) -> Vec<f64> {
    let mut u = values.to_vec();
    u.sort_by(f64::total_cmp);
    u.dedup();
    // One value (a filter that keeps one row of a refined map): no spacing, and 0 x inf
    // steps would be NaN.
    if u.len() < 2 {
        return u;
    }
    let step = crate::plot::style::min_spacing(&u);
    let (lo, hi) = (u[0], u[u.len() - 1]);
    let n = ((hi - lo) / step).round();
    if !(n.is_finite() && n <= 100_000.0) {
        return u;
    }
    (0..=n as usize).map(|k| lo + k as f64 * step).collect()
}

/// The axes a refined sweep refined, from the `sweep.json` beside `results` (none if it is
/// not there or not refined).
fn refined_axes(results: &Path) -> Vec<String> {
    let meta = results.with_file_name("sweep.json");
    let Ok(text) = std::fs::read_to_string(meta) else {
        return Vec::new();
    };
    let Ok(v) = serde_json::from_str::<serde_json::Value>(&text) else {
        return Vec::new();
    };
    v["refine"]["axes"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|k| k.as_str().map(str::to_owned))
                .collect()
        })
        .unwrap_or_default()
}

/// A map's cells: (x0, x1, y0, y1) and the colour cells of the runs in it, in drawing order.
type Rects<'a> = Vec<((f64, f64, f64, f64), Vec<&'a str>)>;

/// The runs grouped into the cells they are drawn in. On an axis a refinement refined
/// (`refined[0]` for x, `[1]` for y), a point of level l is a cell as wide as the grid at
/// level l (the finest spacing times 2^(finest level - l)), drawn coarse first so that the
/// finer cells near a boundary lie on top; other axes take the cells of their values.
fn rectangles<'a>(
    pts: &'a [(f64, f64, String)],
    levels: &[u32],
    xs: &Cells,
    ys: &Cells,
    refined: [bool; 2],
) -> Rects<'a> {
    let finest = levels.iter().copied().max().unwrap_or(0);
    let spacing = |vals: Vec<f64>| crate::plot::style::min_spacing(&vals);
    let fine = [
        spacing(pts.iter().map(|p| p.0).collect()),
        spacing(pts.iter().map(|p| p.1).collect()),
    ];
    let span = |axis: usize, cells: &Cells, v: f64, level: u32| -> (f64, f64) {
        if refined[axis] && fine[axis].is_finite() {
            let half = fine[axis] * f64::from(1u32 << (finest - level).min(30)) / 2.0;
            let r = cells.range();
            ((v - half).max(r.start), (v + half).min(r.end))
        } else {
            cells.edges[cells.index(v)]
        }
    };
    let any = refined.iter().any(|r| *r);
    // Refined points sit on the finest grid: on a refined axis, key them by grid step.
    let key_of = |axis: usize, cells: &Cells, v: f64| -> i64 {
        if refined[axis] && fine[axis].is_finite() {
            (v / fine[axis]).round() as i64
        } else {
            cells.index(v) as i64
        }
    };
    let mut groups: BTreeMap<(u32, i64, i64), Vec<&str>> = BTreeMap::new();
    let mut at: BTreeMap<(u32, i64, i64), (f64, f64)> = BTreeMap::new();
    for (k, (x, y, c)) in pts.iter().enumerate() {
        let level = if any { levels[k] } else { 0 };
        let key = (level, key_of(0, xs, *x), key_of(1, ys, *y));
        groups.entry(key).or_default().push(c);
        at.insert(key, (*x, *y));
    }
    groups
        .into_iter()
        .map(|(key, labels)| {
            let (x, y) = at[&key];
            let (x0, x1) = span(0, xs, x, key.0);
            let (y0, y1) = span(1, ys, y, key.0);
            ((x0, x1, y0, y1), labels)
        })
        .collect()
}

/// The value a map gives a run that did not recover, in place of its recovery figure.
const NOT_RECOVERED: &str = "not recovered";

/// A colour cell's value: a finite number, or nothing (empty, NaN and infinite cells are left
/// blank rather than given a colour).
fn finite_value(cell: &str) -> Option<f64> {
    cell.trim().parse::<f64>().ok().filter(|x| x.is_finite())
}

type DrawResult<T> = std::result::Result<T, Box<dyn std::error::Error>>;

/// Marks each cell's spin direction: `L` or `R` when all its spinning runs (a mode other than
/// none) turn one way, `L/R` when they differ; cells too small for a letter are left plain.
fn draw_directions<DB: DrawingBackend>(
    chart: &mut ChartContext<
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    cells: &Rects,
    pts: &[(f64, f64, String)],
    dirs: &[String],
) -> DrawResult<()>
where
    DB::ErrorType: 'static,
{
    for ((x0, x1, y0, y1), _) in cells {
        let (a, b) = (
            chart.backend_coord(&(*x0, *y0)),
            chart.backend_coord(&(*x1, *y1)),
        );
        if (b.0 - a.0).abs() < 16 || (b.1 - a.1).abs() < 14 {
            continue;
        }
        let (mut left, mut right) = (0, 0);
        for (p, d) in pts.iter().zip(dirs) {
            let inside = p.0 >= *x0 && p.0 < *x1 && p.1 >= *y0 && p.1 < *y1;
            if !inside || Mode::parse(&p.2).is_none_or(|m| m == Mode::None) {
                continue;
            }
            match d.as_str() {
                "left" => left += 1,
                "right" => right += 1,
                _ => {}
            }
        }
        let text = match (left > 0, right > 0) {
            (true, false) => "L",
            (false, true) => "R",
            (true, true) => "L/R",
            (false, false) => continue,
        };
        let centre = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
        let style = TextStyle::from(("sans-serif", 13).into_font())
            .color(&WHITE)
            .pos(plotters::style::text_anchor::Pos::new(
                plotters::style::text_anchor::HPos::Center,
                plotters::style::text_anchor::VPos::Center,
            ));
        chart.draw_series(std::iter::once(Text::new(text, centre, style)))?;
    }
    Ok(())
}

/// A round tick step near `raw` (1, 2 or 5 times a power of ten) and the decimals it needs.
fn nice_step(raw: f64) -> (f64, usize) {
    if !(raw.is_finite() && raw > 0.0) {
        return (1.0, 0);
    }
    let p = raw.log10().floor();
    let base = 10f64.powf(p);
    let f = raw / base;
    let m = if f < 1.5 {
        1.0
    } else if f < 3.5 {
        2.0
    } else if f < 7.5 {
        5.0
    } else {
        10.0
    };
    let step = m * base;
    let digits = if step >= 1.0 {
        0
    } else {
        (-step.log10().floor()) as usize
    };
    (step, digits)
}

fn render(
    path: &Path,
    title: &str,
    spec: &MapSpec,
    (xs, ys): (&Cells, &Cells),
    cells: &Rects,
    pts: &[(f64, f64, String)],
    (dirs, predicted): (&[String], &[crate::plot::boundaries::MapBoundaries]),
) -> DrawResult<String> {
    // The legend's column is as wide as its longest line (a mode's label and count), so no
    // text runs off the canvas.
    let mut widest = 190u32;
    if spec.color == "mode" {
        let font = ("sans-serif", 14).into_font();
        for m in Mode::ALL {
            let k: usize = cells
                .iter()
                .map(|(_, l)| l.iter().filter(|x| **x == m.name()).count())
                .sum();
            if k > 0 {
                let (w, _) = font.box_size(&format!("{} ({k})", m.label()))?;
                widest = widest.max(42 + w + 12);
            }
        }
    }
    let root = BitMapBackend::new(path, (800 + widest, 720)).into_drawing_area();
    root.fill(&WHITE)?;
    let (plot, legend) = root.split_horizontally(800);
    let mut chart = ChartBuilder::on(&plot)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(64)
        .build_cartesian_2d(xs.range(), ys.range())?;
    chart
        .configure_mesh()
        .x_label_formatter(&crate::plot::style::tick)
        .y_label_formatter(&crate::plot::style::tick)
        .disable_mesh()
        .x_desc(label(&spec.x))
        .y_desc(label(&spec.y))
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .draw()?;
    let summary;
    if spec.color == "mode" {
        let mut totals: BTreeMap<Mode, usize> = BTreeMap::new();
        for ((x0, x1, y0, y1), labels) in cells {
            let (x0, x1, y0, y1) = (*x0, *x1, *y0, *y1);
            let n = labels.len() as f64;
            let mut left = x0;
            for m in Mode::ALL {
                let k = labels.iter().filter(|l| **l == m.name()).count();
                if k == 0 {
                    continue;
                }
                *totals.entry(m).or_default() += k;
                let right = left + (x1 - x0) * k as f64 / n;
                chart.draw_series(std::iter::once(Rectangle::new(
                    [(left, y0), (right, y1)],
                    mode_color(m).filled(),
                )))?;
                left = right;
            }
        }
        if !dirs.is_empty() {
            draw_directions(&mut chart, cells, pts, dirs)?;
        }
        let (nx, ny) = (nodes(xs), nodes(ys));
        for b in predicted {
            crate::plot::boundaries::draw_boundaries(&mut chart, b, b.reach(&nx, &ny))?;
        }
        // Legend: the modes present, with their counts.
        let mut yy = 80;
        legend.draw(&Text::new("mode (runs)", (10, 50), ("sans-serif", 16)))?;
        for (m, k) in &totals {
            legend.draw(&Rectangle::new(
                [(10, yy), (34, yy + 18)],
                mode_color(*m).filled(),
            ))?;
            legend.draw(&Text::new(
                format!("{} ({k})", m.label()),
                (42, yy + 2),
                ("sans-serif", 14),
            ))?;
            yy += 28;
        }
        if !dirs.is_empty() {
            note_lines(
                &legend,
                &["L, R: the cell's", "spin direction"],
                (10, yy + 16),
                16,
            )?;
            yy += 44;
        }
        if cells.iter().any(|(_, v)| v.len() > 1) {
            note_lines(
                &legend,
                &["strips: share of", "runs in the cell"],
                (10, yy + 16),
                16,
            )?;
            yy += 44;
        }
        if !predicted.is_empty() {
            use crate::plot::style::{CYCLE_COLOR, SPIN_COLOR};
            yy += 16;
            legend.draw(&Text::new("predicted", (10, yy), ("sans-serif", 14)))?;
            yy += 22;
            for (c, what) in [(SPIN_COLOR, "steady spin"), (CYCLE_COLOR, "periodic orbit")] {
                legend.draw(&PathElement::new(
                    vec![(10, yy + 8), (34, yy + 8)],
                    c.stroke_width(3),
                ))?;
                legend.draw(&Text::new(what, (42, yy + 1), ("sans-serif", 14)))?;
                yy += 24;
            }
            note_lines(
                &legend,
                &["where a stable one", "begins or ends"],
                (10, yy + 4),
                16,
            )?;
        }
        summary = totals
            .iter()
            .map(|(m, k)| format!("{} {k}", m.name()))
            .collect::<Vec<_>>()
            .join(", ");
    } else {
        let means: Vec<((f64, f64, f64, f64), f64)> = cells
            .iter()
            .filter_map(|(k, v)| {
                let vals: Vec<f64> = v.iter().filter_map(|s| finite_value(s)).collect();
                (!vals.is_empty()).then(|| (*k, vals.iter().sum::<f64>() / vals.len() as f64))
            })
            .collect();
        let lo = means.iter().map(|m| m.1).fold(f64::INFINITY, f64::min);
        let hi = means.iter().map(|m| m.1).fold(f64::NEG_INFINITY, f64::max);
        let span = if hi > lo { hi - lo } else { 1.0 };
        let color = |v: f64| ViridisRGB::get_color_normalized(v, lo, lo + span);
        for ((x0, x1, y0, y1), v) in &means {
            let (x0, x1, y0, y1) = (*x0, *x1, *y0, *y1);
            chart.draw_series(std::iter::once(Rectangle::new(
                [(x0, y0), (x1, y1)],
                color(*v).filled(),
            )))?;
        }
        // Colour bar.
        legend.draw(&Text::new(label(&spec.color), (10, 50), ("sans-serif", 13)))?;
        let (top, bottom) = (90, 600);
        for k in 0..100 {
            let v = lo + span * (1.0 - k as f64 / 100.0);
            let y = top + (bottom - top) * k / 100;
            legend.draw(&Rectangle::new(
                [(20, y), (50, y + (bottom - top) / 100 + 1)],
                color(v).filled(),
            ))?;
        }
        // Ticks at round values, labelled, and the ends' exact values.
        let y_of = |v: f64| top + ((bottom - top) as f64 * (lo + span - v) / span).round() as i32;
        let (step, digits) = nice_step(span / 5.0);
        let mut v = (lo / step).ceil() * step;
        while v <= lo + span + 1e-9 * span {
            let y = y_of(v);
            legend.draw(&PathElement::new(
                vec![(50, y), (58, y)],
                BLACK.stroke_width(1),
            ))?;
            legend.draw(&Text::new(
                format!("{v:.digits$}"),
                (62, y - 7),
                ("sans-serif", 13),
            ))?;
            v += step;
        }
        legend.draw(&Rectangle::new(
            [(20, top), (50, bottom)],
            BLACK.stroke_width(1),
        ))?;
        legend.draw(&Text::new(
            format!("max {hi:.3}"),
            (10, top - 22),
            ("sans-serif", 12),
        ))?;
        legend.draw(&Text::new(
            format!("min {lo:.3}"),
            (10, bottom + 8),
            ("sans-serif", 12),
        ))?;
        legend.draw(&Text::new(
            "blank: no value",
            (10, bottom + 34),
            ("sans-serif", 13),
        ))?;
        // Cells whose runs did not recover (a recovery figure): grey, crossed.
        let mut crossed = 0;
        for ((x0, x1, y0, y1), v) in cells.iter() {
            if !v.contains(&NOT_RECOVERED) {
                continue;
            }
            crossed += 1;
            let (x0, x1, y0, y1) = (*x0, *x1, *y0, *y1);
            if !v.iter().any(|s| finite_value(s).is_some()) {
                chart.draw_series(std::iter::once(Rectangle::new(
                    [(x0, y0), (x1, y1)],
                    RGBColor(200, 200, 200).filled(),
                )))?;
            }
            for line in [[(x0, y0), (x1, y1)], [(x0, y1), (x1, y0)]] {
                chart.draw_series(std::iter::once(PathElement::new(
                    line.to_vec(),
                    BLACK.stroke_width(1),
                )))?;
            }
        }
        if crossed > 0 {
            note_lines(
                &legend,
                &["crossed: not recovered", "(grey: no run did)"],
                (10, bottom + 56),
                16,
            )?;
        }
        let blank = pts.iter().filter(|p| finite_value(&p.2).is_none()).count();
        summary = format!(
            "{} from {lo:.3} to {hi:.3}{}",
            spec.color,
            if blank > 0 {
                format!("; {blank} runs without a finite value left out")
            } else {
                String::new()
            }
        );
    }
    root.present()?;
    Ok(summary)
}
