//! The measured-run format: a run directory holds `measured.csv` (`t_s,x_ft,y_ft,z_ft,
//! phi_deg,theta_deg,psi_deg,vtunnel_fps`: tunnel-frame position, z down, 3-2-1 Euler angles
//! tunnel to body, and the pitot tunnel speed; the air rises at V_T, so the body's
//! air-relative velocity in tunnel axes is (Xdot, Ydot, Zdot + V_T)) and `run.toml` (mass,
//! CG, geometry, controls, air); and what the held pitot record says about the tunnel speed.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, toml_error};
use crate::model::aero::Controls;
use crate::model::airframe::{Airframe, Cg, Geometry};
use crate::output::write_atomic;

/// How far a time stamp may depart from t0 + i / rate, as a share of a step, when its printed
/// digits allow less: 0.05 (the jitter of an acquisition system's clock).
pub const TIME_TOLERANCE_STEPS: f64 = 0.05;

/// Half the unit of the last digit printed in a number (`0.00667` -> 0.000005; `1.5e-3` ->
/// 0.00005; `12` -> 0.5).
fn half_last_digit(cell: &str) -> f64 {
    let (mantissa, exp) = match cell.find(['e', 'E']) {
        Some(i) => (&cell[..i], cell[i + 1..].parse::<i32>().unwrap_or(0)),
        None => (cell, 0),
    };
    let decimals = mantissa.find('.').map_or(0, |i| mantissa.len() - i - 1) as i32;
    0.5 * 10f64.powi(exp - decimals)
}

/// The fastest a photogrammetry position may move from one sample to the next, ft/s: ten
/// times any free-spin model's airspeed in a spin tunnel. Also the most a tunnel speed may be.
pub const MAX_SAMPLE_SPEED_FPS: f64 = 1000.0;

/// The fastest an Euler angle may turn from one sample to the next, deg/s: 100 revolutions a
/// second, far beyond any spin (the simulator calls 100 rad/s divergence).
pub const MAX_ANGLE_RATE_DEG_S: f64 = 36_000.0;

/// The largest Euler angle a record may hold, deg: a thousand turns (a record may keep its
/// angles unwrapped).
pub const MAX_ANGLE_DEG: f64 = 360_000.0;

/// How to read time stamps that are off the nominal grid t0 + i / rate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TimeOptions {
    /// `--resample`: interpolate the record onto the grid (linearly; the held pitot record
    /// held), instead of refusing stamps beyond the tolerance.
    pub resample: bool,
    /// `--fill-gaps N`: fill a gap of at most N missing samples the same way, instead of
    /// refusing it.
    pub fill_gaps: usize,
}

/// The columns of `measured.csv` (read by name, in any order; written in this one).
pub const MEASURED_COLUMNS: [&str; 8] = [
    "t_s",
    "x_ft",
    "y_ft",
    "z_ft",
    "phi_deg",
    "theta_deg",
    "psi_deg",
    "vtunnel_fps",
];

/// `run.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunInfo {
    pub name: String,
    pub sample_rate_hz: f64,
    pub mass: crate::model::airframe::MassProperties,
    pub cg: Cg,
    pub geometry: Geometry,
    pub controls: Controls,
    pub air: Air,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Air {
    pub rho_slug_ft3: f64,
}

impl RunInfo {
    /// Dynamic pressure times the reference area at airspeed `v_fps`, lb per unit
    /// coefficient: the force one unit of a force coefficient is in this run's air.
    pub fn qbar_s(&self, v_fps: f64) -> f64 {
        0.5 * self.air.rho_slug_ft3 * v_fps * v_fps * self.geometry.s_ft2
    }

    pub fn airframe(&self) -> Airframe {
        Airframe {
            geometry: self.geometry,
            mass: self.mass,
            cg: self.cg,
        }
    }
}

/// The samples of `measured.csv`, one vector per column.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Measured {
    pub t: Vec<f64>,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub z: Vec<f64>,
    pub phi_deg: Vec<f64>,
    pub theta_deg: Vec<f64>,
    pub psi_deg: Vec<f64>,
    pub vtunnel: Vec<f64>,
}

/// A loaded run directory.
#[derive(Debug, Clone)]
pub struct Run {
    pub info: RunInfo,
    pub data: Measured,
    /// What the user should hear about how the record was read (columns ignored, say).
    pub notes: Vec<String>,
}

impl Run {
    /// The samples with `start_s <= t <= end_s` (either bound open when None).
    pub fn window(&self, start_s: Option<f64>, end_s: Option<f64>) -> Result<Run> {
        let (a, b) = (
            start_s.unwrap_or(f64::NEG_INFINITY),
            end_s.unwrap_or(f64::INFINITY),
        );
        for (flag, v) in [("--start-s", start_s), ("--end-s", end_s)] {
            if let Some(x) = v
                && !x.is_finite()
            {
                return Err(Error::Invalid(format!("{flag} {x}: must be finite")));
            }
        }
        if a >= b {
            return Err(Error::Invalid(format!(
                "--start-s {a} is not before --end-s {b}"
            )));
        }
        let keep: Vec<usize> = (0..self.data.t.len())
            .filter(|&i| (a..=b).contains(&self.data.t[i]))
            .collect();
        if keep.len() < 64 {
            return Err(Error::Invalid(format!(
                "{}: {} samples between {a} and {b} s: too few to reduce (at least 64)",
                self.info.name,
                keep.len()
            )));
        }
        let pick = |v: &[f64]| keep.iter().map(|&i| v[i]).collect::<Vec<_>>();
        let d = &self.data;
        Ok(Run {
            notes: self.notes.clone(),
            info: self.info.clone(),
            data: Measured {
                t: pick(&d.t),
                x: pick(&d.x),
                y: pick(&d.y),
                z: pick(&d.z),
                phi_deg: pick(&d.phi_deg),
                theta_deg: pick(&d.theta_deg),
                psi_deg: pick(&d.psi_deg),
                vtunnel: pick(&d.vtunnel),
            },
        })
    }

    /// Loads and validates `dir/run.toml` and `dir/measured.csv`.
    pub fn load(dir: &Path) -> Result<Run> {
        Run::load_with(dir, TimeOptions::default())
    }

    /// As [`Run::load`], reading the time stamps as `time` says.
    pub fn load_with(dir: &Path, time: TimeOptions) -> Result<Run> {
        let info_path = dir.join("run.toml");
        let text = std::fs::read_to_string(&info_path).map_err(|e| Error::io(&info_path, e))?;
        let info: RunInfo = toml::from_str(&text).map_err(|e| toml_error(&info_path, &text, &e))?;
        let positive = |field: &str, v: f64| {
            if v > 0.0 && v.is_finite() {
                Ok(())
            } else {
                Err(Error::input(
                    &info_path,
                    None,
                    Some(field),
                    format!("must be positive, is {v}"),
                ))
            }
        };
        positive("sample_rate_hz", info.sample_rate_hz)?;
        positive("mass.weight_lb", info.mass.weight_lb)?;
        positive("mass.ixx", info.mass.ixx)?;
        positive("mass.iyy", info.mass.iyy)?;
        positive("mass.izz", info.mass.izz)?;
        positive("geometry.s_ft2", info.geometry.s_ft2)?;
        positive("geometry.b_ft", info.geometry.b_ft)?;
        positive("geometry.cbar_ft", info.geometry.cbar_ft)?;
        positive("air.rho_slug_ft3", info.air.rho_slug_ft3)?;
        let (data, notes) = read_measured(&dir.join("measured.csv"), info.sample_rate_hz, time)?;
        Ok(Run { info, data, notes })
    }
}

fn read_measured(path: &Path, rate_hz: f64, time: TimeOptions) -> Result<(Measured, Vec<String>)> {
    let mut r =
        // `#` comment lines are skipped; CR LF line ends are read as LF.
        csv::ReaderBuilder::new()
            .comment(Some(b'#'))
            .from_path(path)
            .map_err(|e| Error::input(path, None, None, e.to_string()))?;
    let header = r
        .headers()
        .map_err(|e| Error::input(path, Some(1), None, e.to_string()))?
        .clone();
    // Columns by name, in any order.
    let names: Vec<&str> = header.iter().map(str::trim).collect();
    // Columns of other names (an acquisition system's extras) are ignored, with one note.
    let extra: Vec<&str> = names
        .iter()
        .copied()
        .filter(|n| !MEASURED_COLUMNS.contains(n))
        .collect();
    let mut notes = Vec::new();
    if !extra.is_empty() {
        notes.push(format!(
            "{}: column{} {} ignored (spinx reads {})",
            path.display(),
            if extra.len() > 1 { "s" } else { "" },
            extra.join(", "),
            MEASURED_COLUMNS.join(",")
        ));
    }
    let mut cols = [0usize; 8];
    for (k, want) in MEASURED_COLUMNS.iter().enumerate() {
        let at: Vec<usize> = (0..names.len()).filter(|&i| names[i] == *want).collect();
        match at[..] {
            [i] => cols[k] = i,
            [] => {
                return Err(Error::input(
                    path,
                    Some(1),
                    Some(want),
                    format!(
                        "missing column (the columns are {})",
                        MEASURED_COLUMNS.join(",")
                    ),
                ));
            }
            _ => {
                return Err(Error::input(
                    path,
                    Some(1),
                    Some(want),
                    "column given twice",
                ));
            }
        }
    }
    // Every sample as read: its values, half the last digit of its time stamp, its line.
    let mut raw: Vec<([f64; 8], f64, usize)> = Vec::new();
    let mut units_seen = false;
    for rec in r.records() {
        let rec = rec.map_err(|e| {
            Error::input(
                path,
                e.position().map(|p| p.line() as usize),
                None,
                format!("malformed row: {e}"),
            )
        })?;
        let line = rec.position().map_or(0, |p| p.line() as usize);
        // A units row under the header (`s,ft,ft,...`): no cell of it is a number.
        if raw.is_empty() && !units_seen && rec.iter().all(|c| c.trim().parse::<f64>().is_err()) {
            units_seen = true;
            continue;
        }
        let mut v = [0.0; 8];
        if rec.len() != names.len() {
            return Err(Error::input(
                path,
                Some(line),
                None,
                format!("{} fields, the header has {}", rec.len(), names.len()),
            ));
        }
        for (k, cell) in cols.iter().map(|&i| &rec[i]).enumerate() {
            let x: f64 = cell.trim().parse().map_err(|_| {
                Error::input(
                    path,
                    Some(line),
                    Some(MEASURED_COLUMNS[k]),
                    format!("not a number: {cell:?}"),
                )
            })?;
            if !x.is_finite() {
                return Err(Error::input(
                    path,
                    Some(line),
                    Some(MEASURED_COLUMNS[k]),
                    format!("non-finite value {cell:?}"),
                ));
            }
            v[k] = x;
        }
        raw.push((v, half_last_digit(rec[cols[0]].trim()), line));
    }
    if raw.is_empty() {
        return Err(Error::input(path, None, None, "no samples"));
    }
    let (m, lines) = on_grid(path, &raw, rate_hz, time, &mut notes)?;
    // A sample far off its neighbours (a stray digit, 1e300 for 1.3) would be smoothed into
    // every other and make the whole reduction wrong: refuse a position that moves faster
    // than anything in a spin tunnel.
    for (name, x) in [("x_ft", &m.x), ("y_ft", &m.y), ("z_ft", &m.z)] {
        for i in 1..x.len() {
            let speed = (x[i] - x[i - 1]).abs() * rate_hz;
            if speed > MAX_SAMPLE_SPEED_FPS {
                return Err(Error::input(
                    path,
                    Some(lines[i]),
                    Some(name),
                    format!(
                        "{} ft after {} ft on the line before: {speed:.3e} ft/s, faster than \
                         {MAX_SAMPLE_SPEED_FPS} ft/s; a sample far off its neighbours?",
                        x[i],
                        x[i - 1]
                    ),
                ));
            }
        }
    }
    for (name, a) in [
        ("phi_deg", &m.phi_deg),
        ("theta_deg", &m.theta_deg),
        ("psi_deg", &m.psi_deg),
    ] {
        // A record may keep its angles unwrapped, but not a thousand turns of them.
        if let Some(i) = (0..a.len()).find(|&i| a[i].abs() > MAX_ANGLE_DEG) {
            return Err(Error::input(
                path,
                Some(lines[i]),
                Some(name),
                format!("{} deg: beyond {MAX_ANGLE_DEG} deg, not an angle", a[i]),
            ));
        }
        for i in 1..a.len() {
            // The smallest turn between the two (an angle may wrap at +-180 deg).
            let turn = (a[i] - a[i - 1] + 180.0).rem_euclid(360.0) - 180.0;
            if turn.abs() * rate_hz > MAX_ANGLE_RATE_DEG_S {
                return Err(Error::input(
                    path,
                    Some(lines[i]),
                    Some(name),
                    format!(
                        "{} deg after {} deg on the line before: {:.3e} deg/s, faster than \
                         {MAX_ANGLE_RATE_DEG_S} deg/s; a sample far off its neighbours?",
                        a[i],
                        a[i - 1],
                        turn.abs() * rate_hz
                    ),
                ));
            }
        }
    }
    for (i, th) in m.theta_deg.iter().enumerate() {
        if th.abs() > 90.0 + 1e-6 {
            return Err(Error::input(
                path,
                Some(lines[i]),
                Some("theta_deg"),
                format!("{th} deg: a 3-2-1 pitch angle lies within -90 to 90 deg"),
            ));
        }
    }
    for (i, v) in m.vtunnel.iter().enumerate() {
        if !(0.0..=MAX_SAMPLE_SPEED_FPS).contains(v) {
            return Err(Error::input(
                path,
                Some(lines[i]),
                Some("vtunnel_fps"),
                format!("{v} ft/s: a tunnel speed lies within 0 to {MAX_SAMPLE_SPEED_FPS} ft/s"),
            ));
        }
    }
    if m.t.len() < 64 {
        return Err(Error::input(
            path,
            None,
            None,
            format!("{} samples: too few to reduce (at least 64)", m.t.len()),
        ));
    }
    Ok((m, notes))
}

/// The samples `raw` (values, half the last digit of the time stamp, line) on the nominal
/// grid t0 + i / rate: each stamp within a tolerance of its grid time (the larger of half its
/// last printed digit and [`TIME_TOLERANCE_STEPS`] of a step; a record printed to 10 us at
/// 150 Hz has steps of 6.66 and 6.67 ms), gaps of missing samples filled when
/// `time.fill_gaps` allows, and the whole record interpolated onto the grid under
/// `time.resample`. Returns the samples and the line each came from (a filled or
/// interpolated sample: the line of the sample after it).
fn on_grid(
    path: &Path,
    raw: &[([f64; 8], f64, usize)],
    rate_hz: f64,
    time: TimeOptions,
    notes: &mut Vec<String>,
) -> Result<(Measured, Vec<usize>)> {
    let step = 1.0 / rate_hz;
    let t0 = raw[0].0[0];
    let mut out: Vec<[f64; 8]> = Vec::with_capacity(raw.len());
    let mut lines: Vec<usize> = Vec::with_capacity(raw.len());
    let mut filled = 0usize;
    let mut worst = (0.0f64, 0usize);
    for (j, (v, half_digit, line)) in raw.iter().enumerate() {
        let (v, line) = (*v, *line);
        if j > 0 && v[0] <= raw[j - 1].0[0] {
            return Err(Error::input(
                path,
                Some(line),
                Some("t_s"),
                format!(
                    "time stamp {} s does not follow {} s on the line before",
                    v[0],
                    raw[j - 1].0[0]
                ),
            ));
        }
        // Capped at half a step: a stamp printed as `0` or `12` says nothing of its digits.
        let tol = half_digit.min(0.5 * step).max(TIME_TOLERANCE_STEPS * step);
        let mut off = v[0] - (t0 + out.len() as f64 * step);
        let missing = (off / step).round();
        if missing >= 1.0 && j > 0 {
            let m = missing as usize;
            if m > time.fill_gaps {
                return Err(Error::input(
                    path,
                    Some(line),
                    Some("t_s"),
                    format!(
                        "a gap in the time stamps: {m} sample{} missing before t = {} s \
                         ({rate_hz} Hz from t = {t0} s); --fill-gaps {m} fills it by \
                         interpolation",
                        if m > 1 { "s" } else { "" },
                        v[0]
                    ),
                ));
            }
            let prev = out[out.len() - 1];
            for _ in 0..m {
                let t = t0 + out.len() as f64 * step;
                out.push(between(&prev, &v, t));
                lines.push(line);
            }
            filled += m;
            off = v[0] - (t0 + out.len() as f64 * step);
        }
        if off.abs() > worst.0 {
            worst = (off.abs(), line);
        }
        if off.abs() > tol && !time.resample {
            return Err(Error::input(
                path,
                Some(line),
                Some("t_s"),
                format!(
                    "time stamp {} s departs from the {rate_hz} Hz grid from t = {t0} s by \
                     {off:.3e} s ({:.3} of a step; tolerance {tol:.3e} s); --resample \
                     interpolates the record onto the grid",
                    v[0],
                    off / step
                ),
            ));
        }
        out.push(v);
        lines.push(line);
    }
    if filled > 0 {
        notes.push(format!(
            "{}: {filled} missing sample{} filled by interpolation (--fill-gaps)",
            path.display(),
            if filled > 1 { "s" } else { "" }
        ));
    }
    if time.resample {
        // Every sample at its grid time, from the stamps around it.
        let stamps: Vec<[f64; 8]> = out.clone();
        let mut k = 0;
        for (i, s) in out.iter_mut().enumerate() {
            let t = t0 + i as f64 * step;
            while k + 1 < stamps.len() && stamps[k + 1][0] < t {
                k += 1;
            }
            let (a, b) = (stamps[k], stamps[(k + 1).min(stamps.len() - 1)]);
            *s = if b[0] > a[0] && t >= a[0] {
                between(&a, &b, t.min(b[0]))
            } else {
                [t, a[1], a[2], a[3], a[4], a[5], a[6], a[7]]
            };
        }
        // No stamp off the grid: no line to cite (the largest departure is none).
        notes.push(if worst.0 > 0.0 {
            format!(
                "{}: resampled onto the {rate_hz} Hz grid (--resample); the largest departure \
                 of a time stamp from it was {:.3e} s ({:.3} of a step), line {}",
                path.display(),
                worst.0,
                worst.0 / step,
                worst.1
            )
        } else {
            format!(
                "{}: --resample: every time stamp was on the {rate_hz} Hz grid already; nothing \
                 was moved",
                path.display()
            )
        });
    }
    let col = |k: usize| out.iter().map(|v| v[k]).collect::<Vec<f64>>();
    let m = Measured {
        t: col(0),
        x: col(1),
        y: col(2),
        z: col(3),
        phi_deg: col(4),
        theta_deg: col(5),
        psi_deg: col(6),
        vtunnel: col(7),
    };
    Ok((m, lines))
}

/// The sample at time `t` between samples `a` and `b`: positions and angles linear (an angle
/// the short way round, so a wrap at +-180 deg is crossed, not swept back), the held pitot
/// record held at `a`'s value.
fn between(a: &[f64; 8], b: &[f64; 8], t: f64) -> [f64; 8] {
    let f = (t - a[0]) / (b[0] - a[0]);
    let lin = |x: f64, y: f64| x + f * (y - x);
    let ang = |x: f64, y: f64| {
        let d = (y - x + 180.0).rem_euclid(360.0) - 180.0;
        let r = x + f * d;
        // Back into -180..180 where the record keeps its angles.
        if r > 180.0 {
            r - 360.0
        } else if r <= -180.0 {
            r + 360.0
        } else {
            r
        }
    };
    [
        t,
        lin(a[1], b[1]),
        lin(a[2], b[2]),
        lin(a[3], b[3]),
        ang(a[4], b[4]),
        lin(a[5], b[5]),
        ang(a[6], b[6]),
        a[7],
    ]
}

/// Writes a run directory: `measured.csv` and `run.toml`, each atomically.
pub fn write_run(dir: &Path, info: &RunInfo, m: &Measured) -> Result<()> {
    crate::output::create_dir(dir)?;
    write_atomic(&dir.join("measured.csv"), |w| {
        let mut csv = csv::Writer::from_writer(w);
        csv.write_record(MEASURED_COLUMNS)?;
        for i in 0..m.t.len() {
            let row = [
                m.t[i],
                m.x[i],
                m.y[i],
                m.z[i],
                m.phi_deg[i],
                m.theta_deg[i],
                m.psi_deg[i],
                m.vtunnel[i],
            ];
            csv.write_record(row.iter().map(|v| format!("{v}")))?;
        }
        csv.flush()
    })?;
    let text = toml::to_string_pretty(info).map_err(|e| Error::Invalid(e.to_string()))?;
    write_atomic(&dir.join("run.toml"), |w| w.write_all(text.as_bytes()))
}

/// The updates of a held pitot record, (time, value). The record does not say when it was
/// updated, only when its value changed, and an update may repeat the value (always so on a
/// noise-free record while the tunnel speed holds). So the update period is taken as the
/// median spacing of the changes, and the updates as that regular grid through the first
/// change, back to the start and on to the end; with fewer than two changes, the changes.
pub fn pitot_updates(t: &[f64], held: &[f64]) -> Vec<(f64, f64)> {
    let changes: Vec<usize> = (1..t.len()).filter(|&i| held[i] != held[i - 1]).collect();
    let mut gaps: Vec<usize> = changes.windows(2).map(|w| w[1] - w[0]).collect();
    if gaps.is_empty() {
        return std::iter::once(0)
            .chain(changes)
            .map(|i| (t[i], held[i]))
            .collect();
    }
    gaps.sort_unstable();
    let period = gaps[gaps.len() / 2].max(1);
    let first = changes[0] % period;
    let mut out: Vec<(f64, f64)> = (first..t.len())
        .step_by(period)
        .map(|i| (t[i], held[i]))
        .collect();
    if first != 0 {
        out.insert(0, (t[0], held[0]));
    }
    out
}

/// The tunnel speed at every sample from a held pitot record: the record's values taken at
/// the instants they appear and joined linearly (held before the first change and after the
/// last), so the estimate has no steps to differentiate.
pub fn tunnel_speed(t: &[f64], held: &[f64]) -> Vec<f64> {
    let knots = pitot_updates(t, held);
    let times: Vec<f64> = knots.iter().map(|k| k.0).collect();
    t.iter()
        .map(|&ti| {
            hat_weights(&times, ti)
                .into_iter()
                .map(|(k, w)| w * knots[k].1)
                .sum()
        })
        .collect()
}

/// Linear interpolation between knots at `times` (held beyond the ends) as weights on the
/// knots: one or two (knot index, weight) pairs that sum to 1.
pub fn hat_weights(times: &[f64], t: f64) -> Vec<(usize, f64)> {
    let k = times.partition_point(|&x| x <= t);
    if k == 0 {
        vec![(0, 1.0)]
    } else if k == times.len() {
        vec![(k - 1, 1.0)]
    } else {
        let f = (t - times[k - 1]) / (times[k] - times[k - 1]);
        vec![(k - 1, 1.0 - f), (k, f)]
    }
}
