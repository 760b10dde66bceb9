//! Synthetic measured runs: the model flown in a spin tunnel whose air the operator drives,
//! measured as the tunnel would (photogrammetry noise, a coarse held pitot record).

use crate::error::{Error, Result};
use crate::sim::dynamics::State;

use super::record::{Air, Measured, RunInfo};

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
    /// Tunnel turbulence: a random air velocity (1 sigma per axis, ft/s; 0: none) that the
    /// aerodynamics see, a first-order Gauss-Markov process with correlation time
    /// `turbulence_tau_s`. Not in the discovery's catalog.
    pub turbulence_fps: f64,
    pub turbulence_tau_s: f64,
    /// The pitot's own lag: its record follows the tunnel speed with this time constant, s
    /// (0: none). Not in the discovery's catalog.
    pub pitot_lag_s: f64,
    /// Photogrammetry dropouts: on average this many a second (0: none), each
    /// `dropout_samples` samples missing from the record.
    pub dropouts_per_s: f64,
    pub dropout_samples: usize,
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
            turbulence_fps: 0.0,
            turbulence_tau_s: 0.5,
            pitot_lag_s: 0.0,
            dropouts_per_s: 0.0,
            dropout_samples: 3,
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

    /// Checks the options are usable: periods, lag and acceleration positive, noise levels
    /// zero or more; the message names the command-line flag where there is one.
    pub fn validate(&self) -> Result<()> {
        for (flag, v) in [
            ("--tunnel-lag-s", self.tunnel_lag_s),
            ("--tunnel-max-accel-fps2", self.tunnel_max_accel_fps2),
            ("--pitot-period-s", self.pitot_period_s),
            ("operator period", self.operator_period_s),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return Err(Error::Invalid(format!("{flag} {v}: must be positive")));
            }
        }
        if !(self.turbulence_tau_s > 0.0 && self.turbulence_tau_s.is_finite()) {
            return Err(Error::Invalid(format!(
                "turbulence correlation time {}: must be positive",
                self.turbulence_tau_s
            )));
        }
        for (flag, v) in [
            ("--position-noise-ft", self.position_noise_ft),
            ("--angle-noise-deg", self.angle_noise_deg),
            ("--pitot-noise-fps", self.pitot_noise_fps),
            ("turbulence", self.turbulence_fps),
            ("pitot lag", self.pitot_lag_s),
            ("dropouts per second", self.dropouts_per_s),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(Error::Invalid(format!("{flag} {v}: must be 0 or more")));
            }
        }
        Ok(())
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
    /// The turbulence's air velocity, air-frame axes (z down), ft/s, held over a step.
    gust: [f64; 3],
}

impl crate::sim::dynamics::Loads for InTunnel<'_> {
    fn loads(&self, s: &State) -> ([f64; 3], [f64; 3]) {
        let c = s.dcm();
        // The aerodynamics see the velocity relative to the moving air: less the gust, in
        // body axes.
        let mut rel = *s;
        for (v, row) in rel.vel.iter_mut().zip(&c) {
            *v -= (0..3).map(|j| row[j] * self.gust[j]).sum::<f64>();
        }
        let (mut f, m) = self.aero.loads(&rel);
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
        gust: [0.0; 3],
    };
    // The turbulence: exact discretization of the Gauss-Markov process over a step.
    let mut turb = Noise(opts.seed ^ 0x7u64.rotate_left(40));
    let phi = (-spec.dt_s / opts.turbulence_tau_s).exp();
    let drive = opts.turbulence_fps * (1.0 - phi * phi).sqrt();
    if opts.turbulence_fps > 0.0 {
        loads.gust = [0, 1, 2].map(|_| turb.gauss(opts.turbulence_fps));
    }
    let (dt, b) = (spec.dt_s, spec.airframe.geometry.b_ft);
    let op_steps = ((opts.operator_period_s / dt).round() as usize).max(1);
    let mut s = spec.initial.state().ok_or_else(|| {
        Error::Invalid(format!(
            "{}: an `equilibrium` start is solved for by `spinx run` and `spinx sweep`; for a \
             synthetic record give a launch",
            spec.name
        ))
    })?;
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
        if opts.turbulence_fps > 0.0 {
            for g in loads.gust.iter_mut() {
                *g = phi * *g + turb.gauss(drive);
            }
        }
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
    let mut gaps = Noise(opts.seed ^ 0xd0d0);
    let mut m = Measured::default();
    let mut pitot = 0.0;
    let mut next_pitot = 0.0;
    // The pitot's reading of the tunnel speed, lagged (first order) when it lags.
    let mut sensed = flight.tunnel_fps.first().copied().unwrap_or(0.0);
    let mut skip = 0usize;
    for (i, h) in flight.history.iter().enumerate() {
        if i > 0 && opts.pitot_lag_s > 0.0 {
            let dt = h.t_s - flight.history[i - 1].t_s;
            sensed += (flight.tunnel_fps[i] - sensed) * (1.0 - (-dt / opts.pitot_lag_s).exp());
        } else {
            sensed = flight.tunnel_fps[i];
        }
        if h.t_s >= next_pitot - 1e-9 {
            pitot = sensed + noise.gauss(opts.pitot_noise_fps);
            next_pitot += opts.pitot_period_s;
        }
        // A dropout: the cameras lose the model for a few samples (never the first or last).
        if skip == 0 && i > 0 && i + opts.dropout_samples + 1 < flight.history.len() {
            let dt = h.t_s - flight.history[i - 1].t_s;
            if gaps.unit() < opts.dropouts_per_s * dt {
                skip = opts.dropout_samples;
            }
        }
        if skip > 0 {
            skip -= 1;
            // The noise stream keeps its place, so a record with dropouts differs from one
            // without only where samples are missing.
            for sd in [opts.position_noise_ft; 3]
                .into_iter()
                .chain([opts.angle_noise_deg; 3])
            {
                noise.gauss(sd);
            }
            continue;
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
