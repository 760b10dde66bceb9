//! The standard spin pictures of one run (`spinx plot`, `spinx run --plot`): its time
//! histories, and a 3-view of its trajectory (a top view of the helix, two side views).

use std::path::{Path, PathBuf};

use plotters::prelude::*;

use super::panels::{Panel, Series, time_panels_shaded};
use super::style::{ensure_font, extent};
use crate::error::{Error, Result};
use crate::sim::run::HistoryRow;

/// A history's columns, as the plots need them (the CSV's names; times in s, angles in deg,
/// rates in deg/s, speeds in ft/s, positions in ft north-east-down).
#[derive(Debug, Clone, Default)]
pub struct HistoryColumns {
    pub t_s: Vec<f64>,
    pub x_ft: Vec<f64>,
    pub y_ft: Vec<f64>,
    pub z_ft: Vec<f64>,
    pub alpha_deg: Vec<f64>,
    pub beta_deg: Vec<f64>,
    pub p_deg_s: Vec<f64>,
    pub q_deg_s: Vec<f64>,
    pub r_deg_s: Vec<f64>,
    pub airspeed_fps: Vec<f64>,
    pub spin_rate_hat: Vec<f64>,
    /// Rudder (+TEL), ailerons and elevator (+TED), deg, as the run began.
    pub controls: Option<[f64; 4]>,
    /// Where a schedule changed them: (time s, controls) from each step that held new ones;
    /// empty for controls held all run.
    pub control_steps: Vec<(f64, [f64; 4])>,
    /// The statistics window, s (the last `window_s` of the run, or before `window_end_s`),
    /// shaded on the pictures.
    pub window_s: Option<f64>,
    /// Where the statistics window ends, s, if not at the run's end (a recovery run's input).
    pub window_end_s: Option<f64>,
    /// Events marked on the pictures: (time s, what), e.g. the recovery input and t_r.
    pub events: Vec<(f64, String)>,
}

/// The names the columns have in a history CSV, in `HistoryColumns`' order.
const REQUIRED: [&str; 11] = [
    "t_s",
    "x_ft",
    "y_ft",
    "z_ft",
    "alpha_deg",
    "beta_deg",
    "p_deg_s",
    "q_deg_s",
    "r_deg_s",
    "airspeed_fps",
    "spin_rate_hat",
];

impl HistoryColumns {
    /// The columns of a simulated run's history; `controls` as the run held them.
    pub fn of(rows: &[HistoryRow], controls: Option<[f64; 4]>) -> HistoryColumns {
        let col = |f: fn(&HistoryRow) -> f64| rows.iter().map(f).collect::<Vec<f64>>();
        HistoryColumns {
            t_s: col(|r| r.t_s),
            x_ft: col(|r| r.x_ft),
            y_ft: col(|r| r.y_ft),
            z_ft: col(|r| r.z_ft),
            alpha_deg: col(|r| r.alpha_deg),
            beta_deg: col(|r| r.beta_deg),
            p_deg_s: col(|r| r.p_deg_s),
            q_deg_s: col(|r| r.q_deg_s),
            r_deg_s: col(|r| r.r_deg_s),
            airspeed_fps: col(|r| r.airspeed_fps),
            spin_rate_hat: col(|r| r.spin_rate_hat),
            controls,
            control_steps: Vec::new(),
            window_s: None,
            window_end_s: None,
            events: Vec::new(),
        }
    }

    /// The samples with `t0 <= t <= t1` (`--span`); an error where none lie there.
    pub fn span(&self, t0: f64, t1: f64) -> Result<HistoryColumns> {
        let keep: Vec<bool> = self.t_s.iter().map(|t| (t0..=t1).contains(t)).collect();
        let n = keep.iter().filter(|k| **k).count();
        if n < 2 {
            let (a, b) = extent(self.t_s.iter().copied());
            return Err(Error::Invalid(format!(
                "--span {t0}:{t1}: {n} samples lie there; the history runs from {a} to {b} s"
            )));
        }
        let pick = |v: &[f64]| -> Vec<f64> {
            v.iter()
                .zip(&keep)
                .filter(|(_, k)| **k)
                .map(|(x, _)| *x)
                .collect()
        };
        Ok(HistoryColumns {
            t_s: pick(&self.t_s),
            x_ft: pick(&self.x_ft),
            y_ft: pick(&self.y_ft),
            z_ft: pick(&self.z_ft),
            alpha_deg: pick(&self.alpha_deg),
            beta_deg: pick(&self.beta_deg),
            p_deg_s: pick(&self.p_deg_s),
            q_deg_s: pick(&self.q_deg_s),
            r_deg_s: pick(&self.r_deg_s),
            airspeed_fps: pick(&self.airspeed_fps),
            spin_rate_hat: pick(&self.spin_rate_hat),
            controls: self.controls,
            control_steps: self.control_steps.clone(),
            window_s: self.window_s,
            window_end_s: self.window_end_s,
            events: self.events.clone(),
        })
    }

    /// The shaded span: the last `window_s` seconds of the whole run (`end_s`, the history's
    /// last time before any `--span`).
    fn window(&self, end_s: f64) -> Option<(f64, f64)> {
        let end_s = self.window_end_s.unwrap_or(end_s);
        self.window_s.map(|w| (end_s - w, end_s))
    }

    /// The controls held over the step that ended at `t`, s.
    fn controls_at(&self, t: f64) -> Option<[f64; 4]> {
        let i = self.control_steps.partition_point(|(t0, _)| *t0 < t);
        match i {
            0 => self.controls,
            i => Some(self.control_steps[i - 1].1),
        }
    }

    /// The columns of a run simulated with its history, with the controls it held.
    pub fn of_run(spec: &crate::sim::run::RunSpec, result: &crate::sim::run::RunResult) -> Self {
        let c = &spec.controls;
        let mut h = Self::of(
            &result.history,
            Some([c.rudder, c.aileron_left, c.aileron_right, c.elevator]),
        );
        // The window of a run that went its whole duration (a settled run's statistics come
        // from its last blocks instead).
        if spec.stop == crate::sim::settle::Stop::Duration && result.divergence.is_none() {
            h.window_s = Some(spec.window_s);
        }
        if let Some(o) = &result.recovery {
            let arr = |c: &crate::model::controls::Controls| {
                [c.rudder, c.aileron_left, c.aileron_right, c.elevator]
            };
            h.control_steps = o.controls.iter().map(|(t, c)| (*t, arr(c))).collect();
            // The spin's window is the one before the input.
            h.window_s = (spec.schedule.entries[0].trigger
                != crate::sim::schedule::Trigger::Settled)
                .then_some(spec.window_s.min(o.input_s));
            h.window_end_s = Some(o.input_s);
            h.events.push((o.input_s, format!("input: {}", o.input)));
            if let Some(s) = o.recovery_s {
                h.events.push((o.input_s + s, "recovered".into()));
            }
        }
        h
    }

    /// Reads a history CSV (as `spinx run --history` writes it): columns by name, in any
    /// order; each bad cell is an error naming its line and column.
    pub fn read_csv(path: &Path) -> Result<HistoryColumns> {
        let mut rdr = csv::Reader::from_path(path)
            .map_err(|e| Error::input(path, None, None, e.to_string()))?;
        let header = rdr
            .headers()
            .map_err(|e| Error::input(path, Some(1), None, e.to_string()))?
            .clone();
        // A column given twice: which one the plot would draw is a guess.
        for (k, h) in header.iter().enumerate() {
            if header.iter().take(k).any(|g| g == h) {
                return Err(Error::input(path, Some(1), Some(h), "column given twice"));
            }
        }
        let index: Vec<usize> = REQUIRED
            .iter()
            .map(|name| {
                header.iter().position(|h| h == *name).ok_or_else(|| {
                    Error::input(
                        path,
                        Some(1),
                        Some(name),
                        "missing column (is this a `spinx run --history` file?)",
                    )
                })
            })
            .collect::<Result<_>>()?;
        let mut cols: Vec<Vec<f64>> = vec![Vec::new(); REQUIRED.len()];
        for (i, rec) in rdr.records().enumerate() {
            let line = i + 2;
            let rec = rec.map_err(|e| Error::input(path, Some(line), None, e.to_string()))?;
            for ((c, &j), name) in cols.iter_mut().zip(&index).zip(REQUIRED) {
                let v = crate::error::finite_cell(path, line, name, rec.get(j).unwrap_or(""))?;
                c.push(v);
            }
            check_sample(path, line, &cols)?;
        }
        if cols[0].len() < 2 {
            return Err(Error::input(
                path,
                None,
                None,
                "fewer than two samples: nothing to plot",
            ));
        }
        let mut it = cols.into_iter();
        let mut next = || it.next().unwrap_or_default();
        Ok(HistoryColumns {
            t_s: next(),
            x_ft: next(),
            y_ft: next(),
            z_ft: next(),
            alpha_deg: next(),
            beta_deg: next(),
            p_deg_s: next(),
            q_deg_s: next(),
            r_deg_s: next(),
            airspeed_fps: next(),
            spin_rate_hat: next(),
            ..HistoryColumns::default()
        })
    }
}

/// The fastest a history's position may move between two samples, ft/s: twice the
/// divergence speed (a run ends once it passes that, so its last step may exceed it a little).
const MAX_HISTORY_SPEED_FPS: f64 = 2.0 * 1000.0;

/// The largest rate a history may hold, deg/s: the divergence rate (100 rad/s) with a margin.
const MAX_HISTORY_RATE_DEG_S: f64 = 2.0 * 100.0 * 180.0 / std::f64::consts::PI;

/// Checks the sample just read (the last of `cols`, in `REQUIRED`'s order) as `reduce` checks a
/// record: time increasing, angles, rates and speed in their ranges, positions no faster
/// apart than the airplane can fly. A refusal names the line and the column.
fn check_sample(path: &Path, line: usize, cols: &[Vec<f64>]) -> Result<()> {
    let last = |k: usize| cols[k][cols[k].len() - 1];
    let bad = |name: &str, msg: String| Err(Error::input(path, Some(line), Some(name), msg));
    let n = cols[0].len();
    for (k, name, lim) in [
        (4, "alpha_deg", 180.0),
        (5, "beta_deg", 180.0),
        (6, "p_deg_s", MAX_HISTORY_RATE_DEG_S),
        (7, "q_deg_s", MAX_HISTORY_RATE_DEG_S),
        (8, "r_deg_s", MAX_HISTORY_RATE_DEG_S),
    ] {
        if last(k).abs() > lim {
            return bad(name, format!("{} is beyond {lim:.0} either way", last(k)));
        }
    }
    let v = last(9);
    if !(0.0..=MAX_HISTORY_SPEED_FPS).contains(&v) {
        return bad(
            "airspeed_fps",
            format!("{v} ft/s: an airspeed lies within 0 to {MAX_HISTORY_SPEED_FPS} ft/s"),
        );
    }
    if n < 2 {
        return Ok(());
    }
    let (t0, t1) = (cols[0][n - 2], cols[0][n - 1]);
    if t1 <= t0 {
        return bad(
            "t_s",
            format!("time {t1} s does not follow {t0} s on the line before"),
        );
    }
    for (k, name) in [(1, "x_ft"), (2, "y_ft"), (3, "z_ft")] {
        let speed = (cols[k][n - 1] - cols[k][n - 2]).abs() / (t1 - t0);
        if speed > MAX_HISTORY_SPEED_FPS {
            return bad(
                name,
                format!(
                    "{} ft after {} ft on the line before: {speed:.3e} ft/s, faster than \
                     {MAX_HISTORY_SPEED_FPS} ft/s; a sample far off its neighbours?",
                    cols[k][n - 1],
                    cols[k][n - 2]
                ),
            );
        }
    }
    Ok(())
}

const BLUE: RGBColor = RGBColor(31, 119, 180);
const ORANGE: RGBColor = RGBColor(255, 127, 14);
const GREEN: RGBColor = RGBColor(44, 160, 44);
const RED: RGBColor = RGBColor(214, 39, 40);

/// Writes `DIR/NAME-time.png` (alpha and beta, Omega b/2V, V, p q r and the controls over
/// time) and `DIR/NAME-trajectory.png` (the 3-view); returns their paths.
pub fn plot_run(dir: &Path, name: &str, h: &HistoryColumns) -> Result<Vec<PathBuf>> {
    plot_run_span(dir, name, h, None)
}

/// As [`plot_run`], drawing only the samples within `span` (t0, t1 in s; `--span`); the
/// statistics window stays where the whole run put it.
pub fn plot_run_span(
    dir: &Path,
    name: &str,
    whole: &HistoryColumns,
    span: Option<(f64, f64)>,
) -> Result<Vec<PathBuf>> {
    let end_s = whole.t_s.last().copied().unwrap_or(0.0);
    let cropped;
    let h = match span {
        Some((a, b)) => {
            cropped = whole.span(a, b)?;
            &cropped
        }
        None => whole,
    };
    let stem = name.replace('/', "_");
    let line = |label: &str, color: RGBColor, width: u32, v: &[f64]| Series {
        label: label.to_owned(),
        color,
        width,
        points: h.t_s.iter().copied().zip(v.iter().copied()).collect(),
    };
    let series = |label: &str, color: RGBColor, v: &[f64]| line(label, color, 1, v);
    let mut panels = vec![
        Panel {
            ylabel: "angle, deg".into(),
            series: vec![
                series("angle of attack", BLUE, &h.alpha_deg),
                series("sideslip", ORANGE, &h.beta_deg),
            ],
        },
        Panel {
            ylabel: "Omega b/2V".into(),
            series: vec![series("spin rate", BLUE, &h.spin_rate_hat)],
        },
        Panel {
            ylabel: "V, ft/s".into(),
            series: vec![series("airspeed", BLUE, &h.airspeed_fps)],
        },
        Panel {
            ylabel: "rate, deg/s".into(),
            series: vec![
                series("roll rate p", BLUE, &h.p_deg_s),
                series("pitch rate q", ORANGE, &h.q_deg_s),
                series("yaw rate r", GREEN, &h.r_deg_s),
            ],
        },
    ];
    if h.controls.is_some() {
        let held: Vec<[f64; 4]> = h
            .t_s
            .iter()
            .map(|&t| h.controls_at(t).expect("controls known"))
            .collect();
        let of = |i: usize| held.iter().map(|c| c[i]).collect::<Vec<f64>>();
        panels.push(Panel {
            ylabel: "control, deg".into(),
            series: vec![
                // Widest first: controls at one value lie on each other, and each stays
                // visible as a band around the next.
                line("rudder (+TEL)", BLUE, 8, &of(0)),
                line("left aileron (+TED)", ORANGE, 6, &of(1)),
                line("right aileron (+TED)", GREEN, 4, &of(2)),
                line("elevator (+TED)", RED, 2, &of(3)),
            ],
        });
    }
    let time = dir.join(format!("{stem}-time.png"));
    let height = 260 * panels.len() as u32 + 40;
    time_panels_shaded(
        &time,
        &format!("{name}: time histories"),
        &panels,
        (1200, height),
        h.window(end_s),
        &h.events,
    )?;
    let traj = dir.join(format!("{stem}-trajectory.png"));
    three_view(&traj, &format!("{name}: trajectory"), h)?;
    Ok(vec![time, traj])
}

/// The range `[lo, hi]` of `v`, widened to at least `min_span` about its middle.
fn span(v: &[f64], min_span: f64) -> (f64, f64) {
    let (lo, hi) = extent(v.iter().copied());
    let mid = 0.5 * (lo + hi);
    let half = 0.5 * (hi - lo).max(min_span) * 1.05;
    (mid - half, mid + half)
}

/// The time of one turn of the helix, s: the median time between upward crossings of the
/// north position through its 4-s running mean (the helix' centre drifts slowly); 1 s where
/// there are too few crossings to tell.
fn turn_period_s(h: &HistoryColumns) -> f64 {
    let centre = turn_mean(&h.t_s, &h.x_ft, 4.0);
    let d: Vec<f64> = h.x_ft.iter().zip(&centre).map(|(x, c)| x - c).collect();
    let ups: Vec<f64> = (1..d.len())
        .filter(|&i| d[i - 1] < 0.0 && d[i] >= 0.0)
        .map(|i| h.t_s[i])
        .collect();
    let mut gaps: Vec<f64> = ups.windows(2).map(|w| w[1] - w[0]).collect();
    if gaps.len() < 3 {
        return 1.0;
    }
    gaps.sort_by(f64::total_cmp);
    gaps[gaps.len() / 2]
}

/// `v` averaged over the samples within half a turn (`turn_s`) either side of each one: the
/// path of the helix' axis, its rotation averaged out.
fn turn_mean(t: &[f64], v: &[f64], turn_s: f64) -> Vec<f64> {
    let (mut lo, mut hi, mut sum) = (0usize, 0usize, 0.0);
    let mut out = Vec::with_capacity(v.len());
    for i in 0..v.len() {
        while hi < v.len() && t[hi] <= t[i] + 0.5 * turn_s {
            sum += v[hi];
            hi += 1;
        }
        while t[lo] < t[i] - 0.5 * turn_s {
            sum -= v[lo];
            lo += 1;
        }
        out.push(sum / (hi - lo) as f64);
    }
    out
}

/// One view of the 3-view: its name, the horizontal axis (label, values), the vertical one.
type View<'a> = (&'a str, &'a str, &'a [f64], &'a str, &'a [f64]);

/// A top view (north over east: the helix seen from above, at one scale on both axes so it
/// keeps its shape) and two side views (height over north, height over east; their
/// horizontal scale is the helix's own, since a spin falls hundreds of times its radius).
fn three_view(path: &Path, title: &str, h: &HistoryColumns) -> Result<()> {
    ensure_font()?;
    let height: Vec<f64> = h.z_ft.iter().map(|z| -z).collect();
    let drop = h.z_ft.last().copied().unwrap_or(0.0) - h.z_ft.first().copied().unwrap_or(0.0);
    let views: [View; 3] = [
        ("top view", "east, ft", &h.y_ft, "north, ft", &h.x_ft),
        (
            "side view (horizontal scale enlarged)",
            "north, ft",
            &h.x_ft,
            "height, ft",
            &height,
        ),
        (
            "front view (horizontal scale enlarged)",
            "east, ft",
            &h.y_ft,
            "height, ft",
            &height,
        ),
    ];
    let turn_s = turn_period_s(h);
    let draw = |tmp: &Path| -> std::result::Result<(), Box<dyn std::error::Error>> {
        let root = BitMapBackend::new(tmp, (1500, 560)).into_drawing_area();
        root.fill(&WHITE)?;
        let root = root.titled(
            &format!(
                "{title} (fell {:.0} ft in {:.1} s)",
                drop,
                h.t_s.last().unwrap_or(&0.0) - h.t_s[0]
            ),
            ("sans-serif", 20),
        )?;
        let areas = root.split_evenly((1, 3));
        for (k, ((name, xl, xs, yl, ys), area)) in views.iter().zip(&areas).enumerate() {
            let (x0, x1) = span(xs, 1.0);
            let (y0, y1) = span(ys, 1.0);
            // The top view: one scale on both axes (the larger span, in a square plot).
            let (sx, sy) = if k == 0 {
                let s = (x1 - x0).max(y1 - y0);
                (s, s)
            } else {
                (x1 - x0, y1 - y0)
            };
            let (xm, ym) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
            let mut chart = ChartBuilder::on(area)
                .caption(*name, ("sans-serif", 16))
                .margin(10)
                .x_label_area_size(45)
                .y_label_area_size(65)
                .build_cartesian_2d(xm - sx / 2.0..xm + sx / 2.0, ym - sy / 2.0..ym + sy / 2.0)?;
            chart
                .configure_mesh()
                .x_label_formatter(&crate::plot::style::tick)
                .y_label_formatter(&crate::plot::style::tick)
                .light_line_style(WHITE)
                .x_desc(*xl)
                .y_desc(*yl)
                .label_style(("sans-serif", 13))
                .axis_desc_style(("sans-serif", 15))
                .draw()?;
            if k == 0 {
                chart.draw_series(LineSeries::new(
                    xs.iter().copied().zip(ys.iter().copied()),
                    BLUE,
                ))?;
            } else {
                // A side view squeezes each turn of the helix into a near-horizontal stroke,
                // which reads as hatching: the path is drawn light, and its running mean (the
                // spin axis' own path) as the line to read.
                chart.draw_series(LineSeries::new(
                    xs.iter().copied().zip(ys.iter().copied()),
                    BLUE.mix(0.25),
                ))?;
                // Over three turns: the oscillation of an oscillatory spin does not repeat
                // with the turn, and one turn's mean keeps a beat of the two.
                let w = 3.0 * turn_s;
                let (mx, my) = (turn_mean(&h.t_s, xs, w), turn_mean(&h.t_s, ys, w));
                chart.draw_series(LineSeries::new(
                    mx.into_iter().zip(my),
                    BLUE.stroke_width(2),
                ))?;
            }
            // The events (the recovery input, t_r): a diamond where the airplane was then.
            for (te, what) in &h.events {
                let i = h
                    .t_s
                    .partition_point(|t| t < te)
                    .min(xs.len().saturating_sub(1));
                if let (Some(&xe), Some(&ye)) = (xs.get(i), ys.get(i)) {
                    // The label right of the mark, or left of it near the right edge.
                    let dx = if xe > xm + 0.15 * sx {
                        -9 - 7 * what.chars().count() as i32
                    } else {
                        9
                    };
                    chart.draw_series(std::iter::once(
                        EmptyElement::at((xe, ye))
                            + Polygon::new(vec![(0, -7), (7, 0), (0, 7), (-7, 0)], ORANGE.filled())
                            + Text::new(what.clone(), (dx, -6), ("sans-serif", 13)),
                    ))?;
                }
            }
            // Where the run began (a circle) and ended (a cross).
            if let (Some(&xa), Some(&ya)) = (xs.first(), ys.first()) {
                chart.draw_series(std::iter::once(Circle::new((xa, ya), 5, GREEN.filled())))?;
            }
            if let (Some(&xb), Some(&yb)) = (xs.last(), ys.last()) {
                chart.draw_series(std::iter::once(Cross::new(
                    (xb, yb),
                    6,
                    RED.stroke_width(2),
                )))?;
            }
        }
        root.present()?;
        Ok(())
    };
    crate::output::write_atomic_with_path(path, draw)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_history_csv_reads_by_name_and_a_bad_cell_names_its_line() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("h.csv");
        let mut head: Vec<&str> = REQUIRED.to_vec();
        head.reverse();
        let row = |t: f64| {
            REQUIRED
                .iter()
                .rev()
                .map(|n| {
                    if *n == "t_s" {
                        t.to_string()
                    } else {
                        "1".into()
                    }
                })
                .collect::<Vec<_>>()
                .join(",")
        };
        std::fs::write(
            &p,
            format!("{}\n{}\n{}\n", head.join(","), row(0.0), row(0.5)),
        )
        .unwrap();
        let h = HistoryColumns::read_csv(&p).unwrap();
        assert_eq!(h.t_s, vec![0.0, 0.5]);
        std::fs::write(
            &p,
            format!(
                "{}\n{}\n{}\n",
                head.join(","),
                row(0.0),
                "x,".repeat(10) + "y"
            ),
        )
        .unwrap();
        let e = HistoryColumns::read_csv(&p).unwrap_err().to_string();
        assert!(e.contains(":3") && e.contains("not a finite number"), "{e}");
        std::fs::write(&p, "t_s,alpha_deg\n0,1\n").unwrap();
        let e = HistoryColumns::read_csv(&p).unwrap_err().to_string();
        assert!(e.contains("x_ft") && e.contains("missing column"), "{e}");
    }
}
