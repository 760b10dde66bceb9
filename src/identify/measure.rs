//! Measured free-spin runs (MODEL.md section 9, thesis Appendix A): the run format, synthetic
//! runs made from a simulation, and the reduction of photogrammetry to states and total
//! aerodynamic coefficients.
//!
//! A run directory holds `measured.csv` (`t_s,x_ft,y_ft,z_ft,phi_deg,theta_deg,psi_deg,
//! vtunnel_fps`: tunnel-frame position, z down, 3-2-1 Euler angles tunnel to body, and the
//! pitot tunnel speed; the air rises at V_T, so the body's air-relative velocity in tunnel axes
//! is (Xdot, Ydot, Zdot + V_T)) and `run.toml` (mass, CG, geometry, controls, air).

use std::path::Path;

use rustfft::{FftPlanner, num_complex::Complex};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, toml_error};
use crate::model::aero::Controls;
use crate::model::airframe::{Airframe, Cg, G_FTPS2, Geometry};
use crate::output::write_atomic;
use crate::sim::dynamics::{State, quat_from_euler, quat_to_dcm};

/// The columns of `measured.csv`, in order.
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
}

impl Run {
    /// Loads and validates `dir/run.toml` and `dir/measured.csv`.
    pub fn load(dir: &Path) -> Result<Run> {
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
        let data = read_measured(&dir.join("measured.csv"), info.sample_rate_hz)?;
        Ok(Run { info, data })
    }
}

fn read_measured(path: &Path, rate_hz: f64) -> Result<Measured> {
    let mut r =
        csv::Reader::from_path(path).map_err(|e| Error::input(path, None, None, e.to_string()))?;
    let header = r
        .headers()
        .map_err(|e| Error::input(path, Some(1), None, e.to_string()))?
        .clone();
    let names: Vec<&str> = header.iter().collect();
    if names != MEASURED_COLUMNS {
        let missing: Vec<&str> = MEASURED_COLUMNS
            .iter()
            .copied()
            .filter(|c| !names.contains(c))
            .collect();
        let extra: Vec<&str> = names
            .iter()
            .copied()
            .filter(|c| !MEASURED_COLUMNS.contains(c))
            .collect();
        let field = missing.first().or(extra.first()).copied();
        return Err(Error::input(
            path,
            Some(1),
            field,
            format!(
                "header must be {} (missing: [{}], extra: [{}])",
                MEASURED_COLUMNS.join(","),
                missing.join(", "),
                extra.join(", ")
            ),
        ));
    }
    let mut m = Measured::default();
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
        let mut v = [0.0; 8];
        for (k, cell) in rec.iter().enumerate() {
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
        if let Some(&prev) = m.t.last() {
            let dt = v[0] - prev;
            let want = 1.0 / rate_hz;
            if (dt - want).abs() > 1e-3 * want {
                let what = if dt > 1.5 * want {
                    "a gap in"
                } else {
                    "non-uniform"
                };
                return Err(Error::input(
                    path,
                    Some(line),
                    Some("t_s"),
                    format!(
                        "{what} time stamps: step {dt:.6} s after t = {prev}, expected {want:.6} s ({rate_hz} Hz)"
                    ),
                ));
            }
        }
        m.t.push(v[0]);
        m.x.push(v[1]);
        m.y.push(v[2]);
        m.z.push(v[3]);
        m.phi_deg.push(v[4]);
        m.theta_deg.push(v[5]);
        m.psi_deg.push(v[6]);
        m.vtunnel.push(v[7]);
    }
    if m.t.len() < 64 {
        return Err(Error::input(
            path,
            None,
            None,
            format!("{} samples: too few to reduce (at least 64)", m.t.len()),
        ));
    }
    Ok(m)
}

/// How a synthetic run is measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SynthOptions {
    /// Photogrammetry noise (1 sigma): position, ft, and angles, deg. Zero: noise-free.
    pub position_noise_ft: f64,
    pub angle_noise_deg: f64,
    /// Pitot noise (1 sigma), ft/s, on a record updated every `pitot_period_s` and held.
    pub pitot_noise_fps: f64,
    pub pitot_period_s: f64,
    /// How often the operator adjusts the tunnel speed to hold the model's height, s.
    pub operator_period_s: f64,
    /// Time constant with which the tunnel speed follows the operator's setting (the fan
    /// and the air column do not change speed at once), s.
    pub tunnel_lag_s: f64,
    /// The most the tunnel speed changes per second, ft/s^2 (an assumption: 5, a sixth of g;
    /// the operator does not jerk the model about).
    pub tunnel_max_accel_fps2: f64,
    pub seed: u64,
}

impl Default for SynthOptions {
    fn default() -> Self {
        SynthOptions {
            position_noise_ft: 0.0,
            angle_noise_deg: 0.0,
            pitot_noise_fps: 0.0,
            pitot_period_s: 1.0,
            operator_period_s: 1.0,
            tunnel_lag_s: 1.0,
            tunnel_max_accel_fps2: 5.0,
            seed: 1,
        }
    }
}

impl SynthOptions {
    /// The measurement of a typical tunnel run (the `spinx synth` defaults): photogrammetry
    /// 0.005 ft and 0.3 deg, pitot 1 ft/s updated every second, seed 1.
    pub fn typical() -> Self {
        SynthOptions {
            position_noise_ft: 0.005,
            angle_noise_deg: 0.3,
            pitot_noise_fps: 1.0,
            ..SynthOptions::default()
        }
    }
}

/// Deterministic Gaussian noise.
struct Noise(u64);

impl Noise {
    fn unit(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn gauss(&mut self, sd: f64) -> f64 {
        if sd == 0.0 {
            return 0.0;
        }
        let (u1, u2) = (1.0 - self.unit(), self.unit());
        sd * (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

/// A flight in the tunnel: the air-frame history at every step, with the tunnel speed and
/// how far the air has risen (the air frame's height above its start in the tunnel) at each.
pub struct TunnelFlight {
    pub history: Vec<crate::sim::run::HistoryRow>,
    pub tunnel_fps: Vec<f64>,
    pub rise_ft: Vec<f64>,
}

/// The loads on a body flying in the tunnel's air, in the air frame: the aerodynamics, and,
/// while the tunnel speed changes, the apparent gravity of a frame that accelerates upward
/// at dV_T/dt (m dV_T/dt along the earth's z, down).
struct InTunnel<'a> {
    aero: crate::sim::dynamics::AeroLoads<'a>,
    mass: f64,
    rise_accel: f64,
}

impl crate::sim::dynamics::Loads for InTunnel<'_> {
    fn loads(&self, s: &State) -> ([f64; 3], [f64; 3]) {
        let (mut f, m) = self.aero.loads(s);
        let c = s.dcm();
        for k in 0..3 {
            f[k] += self.mass * self.rise_accel * c[k][2];
        }
        (f, m)
    }
}

/// Flies `spec` in the tunnel. The tunnel (its walls, the cameras) is the inertial frame; the
/// air rises at V_T(t). Every `operator_period_s` the operator sets the tunnel speed to the
/// model's descent rate through the air over the last period plus a gentle pull back to the
/// starting height; the tunnel speed follows the setting with the lag `tunnel_lag_s`, changing
/// by at most `tunnel_max_accel_fps2`. The
/// dynamics are integrated in the air frame (the model's aerodynamics see only air-relative
/// motion) with the frame's acceleration as an apparent gravity, held over each step.
pub fn fly_in_tunnel(
    model: &crate::model::aero::AeroModel,
    spec: &crate::sim::run::RunSpec,
    opts: &SynthOptions,
) -> Result<TunnelFlight> {
    use crate::sim::run::HistoryRow;
    let airframe = spec.effective_airframe();
    let body = crate::sim::dynamics::RigidBody::from_airframe(&airframe);
    let mut aero = crate::sim::dynamics::AeroLoads::new(model, &spec.airframe, spec.rho_slug_ft3);
    aero.tether = spec.effects.tether;
    let mut loads = InTunnel {
        aero,
        mass: airframe.mass.mass_slug(),
        rise_accel: 0.0,
    };
    let (dt, b) = (spec.dt_s, spec.airframe.geometry.b_ft);
    let op_steps = ((opts.operator_period_s / dt).round() as usize).max(1);
    let mut s = spec.initial.state();
    // The tunnel starts at the launch speed.
    let mut vt = s.speed();
    let mut setting = vt;
    let mut rise = 0.0;
    let mut flight = TunnelFlight {
        history: vec![HistoryRow::of(0.0, &s, b)],
        tunnel_fps: vec![vt],
        rise_ft: vec![0.0],
    };
    let z0 = s.pos[2];
    for i in 1..=spec.steps() {
        let h = &flight.history;
        if (i - 1) % op_steps == 0 && i > 1 {
            let back = op_steps.min(i - 1);
            let (now, then) = (&h[i - 1], &h[i - 1 - back]);
            let rate = (now.z_ft - then.z_ft) / (now.t_s - then.t_s);
            let height_error = (now.z_ft - rise) - z0;
            setting = rate + 0.5 * height_error;
        }
        let amax = opts.tunnel_max_accel_fps2;
        loads.rise_accel = ((setting - vt) / opts.tunnel_lag_s.max(dt)).clamp(-amax, amax);
        s = crate::sim::dynamics::rk4_step(&body, &loads, &s, dt);
        let t = i as f64 * dt;
        if let Some(why) = crate::sim::run::divergence(&s, &spec.thresholds) {
            return Err(Error::Invalid(format!(
                "{}: the simulation diverged ({why} at t = {t:.2} s)",
                spec.name
            )));
        }
        rise += vt * dt + 0.5 * loads.rise_accel * dt * dt;
        vt += loads.rise_accel * dt;
        flight.history.push(HistoryRow::of(t, &s, b));
        flight.tunnel_fps.push(vt);
        flight.rise_ft.push(rise);
    }
    Ok(flight)
}

/// Measures a flight as the tunnel would: tunnel-frame positions (the air frame's minus how
/// far the air rose) and Euler angles with photogrammetry noise, and the pitot record, the
/// tunnel speed with noise, updated every `pitot_period_s` and held.
pub fn measure(flight: &TunnelFlight, opts: &SynthOptions) -> Measured {
    let mut noise = Noise(opts.seed ^ 0x5eed);
    let mut m = Measured::default();
    let mut pitot = 0.0;
    let mut next_pitot = 0.0;
    for (i, h) in flight.history.iter().enumerate() {
        if h.t_s >= next_pitot - 1e-9 {
            pitot = flight.tunnel_fps[i] + noise.gauss(opts.pitot_noise_fps);
            next_pitot += opts.pitot_period_s;
        }
        m.t.push(h.t_s);
        m.x.push(h.x_ft + noise.gauss(opts.position_noise_ft));
        m.y.push(h.y_ft + noise.gauss(opts.position_noise_ft));
        m.z.push(h.z_ft - flight.rise_ft[i] + noise.gauss(opts.position_noise_ft));
        m.phi_deg
            .push(h.phi_deg + noise.gauss(opts.angle_noise_deg));
        m.theta_deg
            .push(h.theta_deg + noise.gauss(opts.angle_noise_deg));
        m.psi_deg
            .push(h.psi_deg + noise.gauss(opts.angle_noise_deg));
        m.vtunnel.push(pitot);
    }
    m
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

/// Writes a run directory: `measured.csv` and `run.toml`, each atomically.
pub fn write_run(dir: &Path, info: &RunInfo, m: &Measured) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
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

/// Zero-phase low-pass by a global Fourier transform. A cubic through the end values with the
/// end slopes (from local fits) is removed first and the rest extended by its mirror image, so
/// the periodic signal the transform sees is smooth to the first derivative: no ringing from
/// the ends leaks into the record. Then everything above `cutoff` (Hz) is cut and the cubic
/// added back.
pub fn fourier_lowpass(x: &[f64], rate_hz: f64, cutoff_hz: f64) -> Vec<f64> {
    let n = x.len();
    if n < 16 {
        return x.to_vec();
    }
    let dt = 1.0 / rate_hz;
    // End slopes from quadratic fits over the first and last 0.1 s (at least 5 samples).
    let half = ((0.05 * rate_hz).round() as usize).max(2).min((n - 1) / 2);
    let (d1, _) = local_poly(x, dt, half, 2);
    let (t_end, x0, x1, s0, s1) = ((n - 1) as f64 * dt, x[0], x[n - 1], d1[0], d1[n - 1]);
    let cubic = |t: f64| {
        // Hermite basis on [0, t_end].
        let u = t / t_end;
        let (h00, h10, h01, h11) = (
            2.0 * u * u * u - 3.0 * u * u + 1.0,
            u * u * u - 2.0 * u * u + u,
            -2.0 * u * u * u + 3.0 * u * u,
            u * u * u - u * u,
        );
        h00 * x0 + h10 * t_end * s0 + h01 * x1 + h11 * t_end * s1
    };
    let base: Vec<f64> = (0..n).map(|i| cubic(i as f64 * dt)).collect();
    let rest: Vec<f64> = x.iter().zip(&base).map(|(v, b)| v - b).collect();
    // Even extension: r0 .. r(n-1) r(n-2) .. r1.
    let mut buf: Vec<Complex<f64>> = rest
        .iter()
        .chain(rest[1..n - 1].iter().rev())
        .map(|&v| Complex::new(v, 0.0))
        .collect();
    let len = buf.len();
    let mut planner = FftPlanner::new();
    planner.plan_fft_forward(len).process(&mut buf);
    let df = rate_hz / len as f64;
    for (k, c) in buf.iter_mut().enumerate() {
        let f = k.min(len - k) as f64 * df;
        if f > cutoff_hz {
            *c = Complex::new(0.0, 0.0);
        }
    }
    planner.plan_fft_inverse(len).process(&mut buf);
    (0..n).map(|i| buf[i].re / len as f64 + base[i]).collect()
}

/// First and second derivatives by local quadratic least-squares fits over 2 `half` + 1
/// samples (one-sided near the ends).
pub fn local_quadratic(x: &[f64], dt: f64, half: usize) -> (Vec<f64>, Vec<f64>) {
    local_poly(x, dt, half, 2)
}

/// First and second derivatives by local least-squares polynomial fits of `degree` over
/// 2 `half` + 1 samples (the window slides inward at the ends).
pub fn local_poly(x: &[f64], dt: f64, half: usize, degree: usize) -> (Vec<f64>, Vec<f64>) {
    let n = x.len();
    let w = (2 * half + 1).min(n);
    let deg = degree.min(w.saturating_sub(1)).max(1);
    let k = deg + 1;
    let mut d1 = vec![0.0; n];
    let mut d2 = vec![0.0; n];
    for i in 0..n {
        let lo = i.saturating_sub(half).min(n - w);
        // Normal equations in tau = (j - i) dt for c0 + c1 tau + c2 tau^2 + ...
        let mut a = vec![vec![0.0; k]; k];
        let mut b = vec![0.0; k];
        for (j, &xj) in x.iter().enumerate().skip(lo).take(w) {
            let tau = (j as f64 - i as f64) * dt;
            let mut pw = vec![1.0; 2 * k];
            for e in 1..2 * k {
                pw[e] = pw[e - 1] * tau;
            }
            for r in 0..k {
                b[r] += xj * pw[r];
                for c in 0..k {
                    a[r][c] += pw[r + c];
                }
            }
        }
        let c = solve_linear(a, b);
        d1[i] = c.get(1).copied().unwrap_or(0.0);
        d2[i] = 2.0 * c.get(2).copied().unwrap_or(0.0);
    }
    (d1, d2)
}

/// Solves a small linear system by Gaussian elimination with partial pivoting. A parameter
/// the system carries no information on (its column is zero, or zero relative to its own
/// size after elimination) is pinned at zero instead of dividing by nothing. Used by the local
/// polynomial fits here and by the least-squares fits of `discover`.
pub(crate) fn solve_linear(mut a: Vec<Vec<f64>>, mut y: Vec<f64>) -> Vec<f64> {
    let n = y.len();
    let col_size: Vec<f64> = (0..n)
        .map(|c| (0..n).map(|r| a[r][c].abs()).fold(0.0, f64::max))
        .collect();
    for col in 0..n {
        let piv = (col..n)
            .max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))
            .unwrap_or(col);
        a.swap(col, piv);
        y.swap(col, piv);
        let pivot = a[col][col].abs();
        if pivot.is_nan() || pivot <= 1e-14 * col_size[col] {
            for (c, x) in a[col].iter_mut().enumerate() {
                *x = if c == col { 1.0 } else { 0.0 };
            }
            y[col] = 0.0;
            continue;
        }
        let pivot_row = a[col].clone();
        for r in col + 1..n {
            let f = a[r][col] / pivot_row[col];
            for (x, p) in a[r].iter_mut().zip(&pivot_row).skip(col) {
                *x -= f * p;
            }
            y[r] -= f * y[col];
        }
    }
    let mut x = vec![0.0; n];
    for r in (0..n).rev() {
        let s: f64 = (r + 1..n).map(|c| a[r][c] * x[c]).sum();
        x[r] = (y[r] - s) / a[r][r];
    }
    x
}

/// Unwraps an angle sequence (deg) so it has no jumps of more than 180 deg.
pub fn unwrap_deg(x: &[f64]) -> Vec<f64> {
    let mut out: Vec<f64> = Vec::with_capacity(x.len());
    let mut offset = 0.0f64;
    for (i, &v) in x.iter().enumerate() {
        if i > 0 {
            let d = v + offset - out[i - 1];
            if d > 180.0 {
                offset -= 360.0 * ((d + 180.0) / 360.0).floor();
            } else if d < -180.0 {
                offset += 360.0 * ((-d + 180.0) / 360.0).floor();
            }
        }
        out.push(v + offset);
    }
    out
}

/// One reduced sample: the state and the total aerodynamic coefficients.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Reduced {
    pub t_s: f64,
    pub alpha_deg: f64,
    pub beta_deg: f64,
    pub v_fps: f64,
    pub p_deg_s: f64,
    pub q_deg_s: f64,
    pub r_deg_s: f64,
    /// Body angular accelerations, deg/s^2.
    pub pdot_deg_s2: f64,
    pub qdot_deg_s2: f64,
    pub rdot_deg_s2: f64,
    pub phi_deg: f64,
    pub theta_deg: f64,
    pub psi_deg: f64,
    pub u_fps: f64,
    pub v_body_fps: f64,
    pub w_fps: f64,
    #[serde(rename = "CX")]
    pub cx: f64,
    #[serde(rename = "CY")]
    pub cy: f64,
    #[serde(rename = "CZ")]
    pub cz: f64,
    #[serde(rename = "Cl")]
    pub cl: f64,
    #[serde(rename = "Cm")]
    pub cm: f64,
    #[serde(rename = "Cn")]
    pub cn: f64,
    #[serde(rename = "CL")]
    pub lift: f64,
    #[serde(rename = "CD")]
    pub drag: f64,
}

impl Reduced {
    /// The state at this sample (position not reconstructed: zero).
    pub fn state(&self) -> State {
        State {
            pos: [0.0; 3],
            vel: [self.u_fps, self.v_body_fps, self.w_fps],
            quat: quat_from_euler(
                self.phi_deg.to_radians(),
                self.theta_deg.to_radians(),
                self.psi_deg.to_radians(),
            ),
            omega: [
                self.p_deg_s.to_radians(),
                self.q_deg_s.to_radians(),
                self.r_deg_s.to_radians(),
            ],
        }
    }

    /// The aerodynamic model's inputs at this sample.
    pub fn aero_state(&self) -> crate::model::aero::AeroState {
        crate::model::aero::AeroState::from_angles(
            self.alpha_deg,
            self.beta_deg,
            self.p_deg_s.to_radians(),
            self.q_deg_s.to_radians(),
            self.r_deg_s.to_radians(),
            self.v_fps,
        )
    }

    pub fn coeffs(&self) -> [f64; 6] {
        [self.cx, self.cy, self.cz, self.cl, self.cm, self.cn]
    }
}

/// Lift and drag coefficients from body-axis CX, CZ (thesis Fig. 4.50).
pub fn lift_drag(cx: f64, cz: f64, alpha_deg: f64) -> (f64, f64) {
    let (sa, ca) = alpha_deg.to_radians().sin_cos();
    (cx * sa - cz * ca, -cx * ca - cz * sa)
}

/// Reduction settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReduceOptions {
    /// Fourier low-pass cutoff, Hz (thesis: 7 Hz at model scale).
    pub cutoff_hz: f64,
    /// Half-width of the local polynomial fits, samples.
    pub half_window: usize,
    /// Degree of the local polynomial fits (2: the thesis' quadratic).
    pub degree: usize,
    /// Samples dropped at each end (filter and fit edge effects), s.
    pub trim_s: f64,
}

impl Default for ReduceOptions {
    fn default() -> Self {
        ReduceOptions {
            cutoff_hz: 7.0,
            half_window: 4,
            degree: 4,
            trim_s: 0.5,
        }
    }
}

/// The Appendix A pipeline: smooth, differentiate, body rates and velocities, alpha and beta,
/// and the coefficients from the rigid-body equations.
pub fn reduce(run: &Run, opts: &ReduceOptions) -> Result<Vec<Reduced>> {
    let m = &run.data;
    let info = &run.info;
    let rate = info.sample_rate_hz;
    let nyquist = rate / 2.0;
    if !(opts.cutoff_hz > 0.0 && opts.cutoff_hz < nyquist) {
        return Err(Error::Invalid(format!(
            "--cutoff-hz {}: must lie between 0 and the Nyquist frequency {nyquist} Hz",
            opts.cutoff_hz
        )));
    }
    let dt = 1.0 / rate;
    let n = m.t.len();
    // The tunnel speed between pitot updates; it enters the air-relative velocity only.
    let vt = tunnel_speed(&m.t, &m.vtunnel);
    let smooth = |x: &[f64]| fourier_lowpass(x, rate, opts.cutoff_hz);
    let xs = smooth(&m.x);
    let ys = smooth(&m.y);
    let zs = smooth(&m.z);
    let phi = smooth(&unwrap_deg(&m.phi_deg));
    let theta = smooth(&m.theta_deg);
    let psi = smooth(&unwrap_deg(&m.psi_deg));
    let fit = |x: &[f64]| local_poly(x, dt, opts.half_window, opts.degree);
    let d = |x: &[f64]| fit(x).0;
    let ((xd, xdd), (yd, ydd), (zd, zdd)) = (fit(&xs), fit(&ys), fit(&zs));
    let (phid, thetad, psid) = (d(&phi), d(&theta), d(&psi));
    // Body rates from Euler angles and rates (A.10-A.12) and body velocities (A.17).
    let mut omega = vec![[0.0; 3]; n];
    let mut vel = vec![[0.0; 3]; n];
    for i in 0..n {
        let (ph, th, ps) = (
            phi[i].to_radians(),
            theta[i].to_radians(),
            psi[i].to_radians(),
        );
        let (phd, thd, psd) = (
            phid[i].to_radians(),
            thetad[i].to_radians(),
            psid[i].to_radians(),
        );
        let (sph, cph) = ph.sin_cos();
        let (sth, cth) = th.sin_cos();
        omega[i] = [
            phd - psd * sth,
            thd * cph + psd * sph * cth,
            -thd * sph + psd * cph * cth,
        ];
        let c = quat_to_dcm(quat_from_euler(ph, th, ps));
        let ve = [xd[i], yd[i], zd[i] + vt[i]];
        vel[i] = [0, 1, 2].map(|r| c[r][0] * ve[0] + c[r][1] * ve[1] + c[r][2] * ve[2]);
    }
    let comp = |v: &[[f64; 3]], k: usize| v.iter().map(|x| x[k]).collect::<Vec<_>>();
    let wdot: Vec<Vec<f64>> = (0..3).map(|k| d(&comp(&omega, k))).collect();
    let mass = info.mass.mass_slug();
    let (ixx, iyy, izz, ixz) = (info.mass.ixx, info.mass.iyy, info.mass.izz, info.mass.ixz);
    let g = &info.geometry;
    let trim = (opts.trim_s * rate).round() as usize;
    if n <= 2 * trim + 8 {
        return Err(Error::Invalid(format!(
            "{n} samples: too short to reduce after trimming {trim} at each end"
        )));
    }
    let mut out = Vec::with_capacity(n - 2 * trim);
    for i in trim..n - trim {
        let w = omega[i];
        let v = vel[i];
        let speed = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        let qs = 0.5 * info.air.rho_slug_ft3 * speed * speed * g.s_ft2;
        if qs <= 0.0 {
            continue;
        }
        // (A.39) m (dV/dt + omega x V) - m g is the inertial acceleration in body axes: here
        // the tunnel-frame acceleration rotated into body axes. The same quantity while the
        // tunnel speed is steady, without the large, nearly cancelling omega x V (8 rad/s x
        // 60 ft/s in a spin), and without the derivative of the held pitot record, whose
        // steps would put a spike into the forces at every update; an accelerating air column
        // does not push the model (its buoyancy is negligible).
        let c = quat_to_dcm(quat_from_euler(
            phi[i].to_radians(),
            theta[i].to_radians(),
            psi[i].to_radians(),
        ));
        let ae = [xdd[i], ydd[i], zdd[i] - G_FTPS2];
        let f = [0, 1, 2].map(|k| mass * (c[k][0] * ae[0] + c[k][1] * ae[1] + c[k][2] * ae[2]));
        let wd = [wdot[0][i], wdot[1][i], wdot[2][i]];
        let h = [ixx * w[0] - ixz * w[2], iyy * w[1], izz * w[2] - ixz * w[0]];
        let idw = [
            ixx * wd[0] - ixz * wd[2],
            iyy * wd[1],
            izz * wd[2] - ixz * wd[0],
        ];
        let wxh = [
            w[1] * h[2] - w[2] * h[1],
            w[2] * h[0] - w[0] * h[2],
            w[0] * h[1] - w[1] * h[0],
        ];
        let mom = [0, 1, 2].map(|k| idw[k] + wxh[k]);
        let alpha = v[2].atan2(v[0]).to_degrees();
        let beta = (v[1] / speed).clamp(-1.0, 1.0).asin().to_degrees();
        let (cx, cy, cz) = (f[0] / qs, f[1] / qs, f[2] / qs);
        let (lift, drag) = lift_drag(cx, cz, alpha);
        out.push(Reduced {
            t_s: m.t[i],
            alpha_deg: alpha,
            beta_deg: beta,
            v_fps: speed,
            p_deg_s: w[0].to_degrees(),
            q_deg_s: w[1].to_degrees(),
            r_deg_s: w[2].to_degrees(),
            pdot_deg_s2: wd[0].to_degrees(),
            qdot_deg_s2: wd[1].to_degrees(),
            rdot_deg_s2: wd[2].to_degrees(),
            phi_deg: phi[i],
            theta_deg: theta[i],
            psi_deg: psi[i],
            u_fps: v[0],
            v_body_fps: v[1],
            w_fps: v[2],
            cx,
            cy,
            cz,
            cl: mom[0] / (qs * g.b_ft),
            cm: mom[1] / (qs * g.cbar_ft),
            cn: mom[2] / (qs * g.b_ft),
            lift,
            drag,
        });
    }
    Ok(out)
}

/// Writes the reduced samples as CSV, atomically.
pub fn write_reduced(path: &Path, rows: &[Reduced]) -> Result<()> {
    write_atomic(path, |w| {
        let mut csv = csv::Writer::from_writer(w);
        for r in rows {
            csv.serialize(r)?;
        }
        csv.flush()
    })
}

/// Simulates `spec` and measures it: the run directory a tunnel test of it would give.
pub fn synthesize(
    db: &crate::model::database::Database,
    spec: &crate::sim::run::RunSpec,
    opts: &SynthOptions,
) -> Result<(RunInfo, Measured, Vec<crate::sim::run::HistoryRow>)> {
    let model = spec.aero_model(db)?;
    let flight = fly_in_tunnel(&model, spec, opts)?;
    let info = RunInfo {
        name: spec.name.clone(),
        sample_rate_hz: (1.0 / spec.dt_s).round(),
        mass: spec.airframe.mass,
        cg: spec.airframe.cg,
        geometry: spec.airframe.geometry,
        controls: spec.controls,
        air: Air {
            rho_slug_ft3: spec.rho_slug_ft3,
        },
    };
    let m = measure(&flight, opts);
    Ok((info, m, flight.history))
}
