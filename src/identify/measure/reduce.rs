//! The thesis' Appendix A reduction (MODEL.md section 9): photogrammetry smoothed and
//! differentiated into body rates, velocities, alpha, beta and the six total coefficients.

use std::path::Path;

use serde::Serialize;

use crate::error::{Error, Result};
use crate::model::airframe::G_FTPS2;
use crate::sim::dynamics::{State, quat_from_euler, quat_to_dcm};

use super::filter::{fourier_lowpass, local_poly, unwrap_deg};
use super::record::{Run, tunnel_speed};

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
        crate::model::aero::AeroState::from_degrees(
            self.alpha_deg,
            self.beta_deg,
            self.p_deg_s,
            self.q_deg_s,
            self.r_deg_s,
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
    /// Only the samples from this time on, s (`--start-s`; None: from the first). The
    /// samples before release, say.
    pub start_s: Option<f64>,
    /// Only the samples up to this time, s (`--end-s`; None: to the last).
    pub end_s: Option<f64>,
    /// How to read time stamps off the grid (`--resample`, `--fill-gaps`).
    pub time: crate::identify::measure::TimeOptions,
}

impl Default for ReduceOptions {
    fn default() -> Self {
        ReduceOptions {
            cutoff_hz: 7.0,
            half_window: 4,
            degree: 4,
            trim_s: 0.5,
            start_s: None,
            end_s: None,
            time: Default::default(),
        }
    }
}

/// The Appendix A pipeline: smooth, differentiate, body rates and velocities, alpha and beta,
/// and the coefficients from the rigid-body equations.
pub fn reduce(run: &Run, opts: &ReduceOptions) -> Result<Vec<Reduced>> {
    let windowed;
    let run = if opts.start_s.is_some() || opts.end_s.is_some() {
        windowed = run.window(opts.start_s, opts.end_s)?;
        &windowed
    } else {
        run
    };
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
        let qs = info.qbar_s(speed);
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
    // Never a silent NaN: a reduction that went non-finite says where.
    if let Some(r) = out.iter().find(|r| {
        let c = r.coeffs();
        !(r.v_fps.is_finite() && r.alpha_deg.is_finite() && c.iter().all(|x| x.is_finite()))
    }) {
        return Err(Error::Invalid(format!(
            "{}: the reduction is not finite at t = {} s (V {} ft/s): check the samples there",
            run.info.name, r.t_s, r.v_fps
        )));
    }
    Ok(out)
}

/// Loads the run directory `dir` and reduces it.
pub fn load_reduced(dir: &Path, opts: &ReduceOptions) -> Result<(Run, Vec<Reduced>)> {
    let run = Run::load_with(dir, opts.time)?;
    // The reduction's refusals are about the record: name it.
    let rows = reduce(&run, opts).map_err(|e| match e {
        Error::Invalid(m) => Error::input(dir.join("measured.csv"), None, None, m),
        other => other,
    })?;
    Ok((run, rows))
}

/// Writes the reduced samples as CSV or as a MAT-file (the same columns), atomically.
pub fn write_reduced(
    path: &Path,
    rows: &[Reduced],
    format: crate::output::mat::Format,
) -> Result<()> {
    crate::output::mat::write_rows(path, rows, format)
}
