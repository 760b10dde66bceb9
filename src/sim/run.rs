//! The CPU reference path: integrate one run, collect the window statistics and (optionally)
//! a time history.

use serde::Serialize;

use crate::error::Result;
use crate::model::aero::{AeroModel, AeroOptions, Controls};
use crate::model::airframe::{Airframe, RHO_SLUG_FT3};
use crate::model::database::Database;
use crate::sim::dynamics::{AeroLoads, DT_THESIS, RigidBody, State, norm3, rk4_step};
use crate::sim::initial::InitialCondition;
use crate::sim::settle::{SettleRules, Settler, Stop};
use crate::sim::spin::{ModeThresholds, Sample, SpinAccumulator, SpinCharacteristics};

/// Everything that defines one run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunSpec {
    pub name: String,
    pub airframe: Airframe,
    pub controls: Controls,
    pub aero: AeroOptions,
    pub initial: InitialCondition,
    /// Simulated time, s.
    pub duration_s: f64,
    /// Statistics over the last `window_s` seconds.
    pub window_s: f64,
    /// RK4 step, s (default 1/150).
    pub dt_s: f64,
    /// Air density, slug/ft^3.
    pub rho_slug_ft3: f64,
    pub thresholds: ModeThresholds,
    /// When the run ends: its whole duration, or once its mode is decided.
    pub stop: Stop,
    /// The rules of `stop = "settled"`.
    pub settle: SettleRules,
    /// Effects beyond the database (none by default).
    pub effects: crate::model::effects::Effects,
    /// Controls that change during the run (none by default): the first entry is the recovery
    /// input (`sim::recovery`).
    pub schedule: crate::sim::schedule::Schedule,
    /// The recovery criterion, read where there is a schedule.
    pub recovery: crate::sim::recovery::RecoveryRules,
    /// The airframe's scale N, if given (`[airframe] scale`): a dynamically (Froude) scaled
    /// model of an airplane N times its size, whose times are sqrt N and lengths N times the
    /// model's. Only the full-scale recovery figures read it.
    pub scale: Option<f64>,
}

impl RunSpec {
    /// A run with the thesis' step, sea-level density and default thresholds.
    pub fn new(
        name: impl Into<String>,
        airframe: Airframe,
        controls: Controls,
        aero: AeroOptions,
        initial: InitialCondition,
    ) -> Self {
        RunSpec {
            name: name.into(),
            airframe,
            controls,
            aero,
            initial,
            duration_s: 60.0,
            window_s: 30.0,
            dt_s: DT_THESIS,
            rho_slug_ft3: RHO_SLUG_FT3,
            thresholds: ModeThresholds::default(),
            stop: Stop::Duration,
            settle: SettleRules::default(),
            effects: crate::model::effects::Effects::default(),
            schedule: crate::sim::schedule::Schedule::default(),
            recovery: crate::sim::recovery::RecoveryRules::default(),
            scale: None,
        }
    }

    /// The aerodynamic model of this run: its options, controls, airframe and effects.
    pub fn aero_model(&self, db: &Database) -> Result<AeroModel> {
        AeroModel::with_effects(db, self.aero, self.controls, &self.airframe, &self.effects)
    }

    /// Adds an effects overlay to this run (it replaces the run's own), refusing an Ixz that
    /// breaks the run's inertia tensor; the message names the run.
    pub fn set_effects(&mut self, effects: &crate::model::effects::Effects) -> Result<()> {
        effects
            .check_ixz(&self.airframe.mass)
            .map_err(|m| crate::error::Error::Invalid(format!("{}: {m}", self.name)))?;
        self.effects = effects.clone();
        Ok(())
    }

    /// The airframe the dynamics see: with the effects' Ixz where it sets one.
    pub fn effective_airframe(&self) -> Airframe {
        let mut a = self.airframe;
        if let Some(ixz) = self.effects.ixz {
            a.mass.ixz = ixz;
        }
        a
    }

    /// Checks the inputs a scenario or a sweep axis can set: each finite and within its
    /// physical range ([`InputLimits`]); a refusal is the field (as a scenario names it) and
    /// why. The mass, geometry and durations are checked where they are read
    /// (`explore::scenario`), the effects by `Effects::validate`; the schedule and the
    /// recovery criterion by their own checks.
    pub fn check_inputs(&self) -> std::result::Result<(), (String, String)> {
        self.check_state_inputs()
            .map_err(|(f, m)| (f.to_owned(), m))?;
        self.schedule.check(
            InputLimits::default().max_control_deg,
            self.duration_s,
            self.recovery.max_s,
        )?;
        self.recovery.check().map_err(|(f, m)| (f.to_owned(), m))
    }

    fn check_state_inputs(&self) -> std::result::Result<(), (&'static str, String)> {
        let l = InputLimits::default();
        let within = |field: &'static str, v: f64, lo: f64, hi: f64, unit: &str, why: &str| {
            if v.is_finite() && (lo..=hi).contains(&v) {
                Ok(())
            } else {
                Err((
                    field,
                    format!(
                        "{} {unit}: must be a finite number from {lo} to {hi} {unit} ({why})",
                        crate::error::number(v)
                    ),
                ))
            }
        };
        let c = &self.controls;
        for (field, v) in [
            ("controls.rudder", c.rudder),
            ("controls.aileron_left", c.aileron_left),
            ("controls.aileron_right", c.aileron_right),
            ("controls.elevator", c.elevator),
        ] {
            let m = l.max_control_deg;
            within(field, v, -m, m, "deg", "a surface deflection")?;
        }
        let g = &self.airframe.cg;
        for (field, v) in [("cg.x", g.x), ("cg.y", g.y), ("cg.z", g.z)] {
            let m = l.max_cg_pct_mac;
            within(field, v, -m, m, "percent MAC", "a CG on the airplane")?;
        }
        let (alpha, beta, v) = self.initial.alpha_beta_v();
        let solved_later = matches!(self.initial, InitialCondition::Equilibrium { .. });
        if let InitialCondition::Periodic(p) = self.initial
            && !(0.0..=1.0).contains(&p.phase)
        {
            return Err((
                "initial.phase",
                format!(
                    "{}: a fraction of the orbit's period, 0 to 1",
                    crate::error::number(p.phase)
                ),
            ));
        }
        if let InitialCondition::OnOrbit {
            vel, omega, down, ..
        } = self.initial
        {
            let finite = vel.iter().chain(&omega).chain(&down).all(|x| x.is_finite());
            let n = (down[0] * down[0] + down[1] * down[1] + down[2] * down[2]).sqrt();
            let w = (omega[0] * omega[0] + omega[1] * omega[1] + omega[2] * omega[2]).sqrt();
            if !finite || (n - 1.0).abs() > 1e-6 || w > self.thresholds.max_rate_rad_s {
                return Err((
                    "initial",
                    "an on_orbit state needs finite vel and omega below the divergence rate, and \
                     down a unit vector"
                        .into(),
                ));
            }
        }
        within(
            "initial.alpha_deg",
            alpha,
            -180.0,
            180.0,
            "deg",
            "an angle of attack",
        )?;
        if !solved_later {
            within("initial.beta_deg", beta, -90.0, 90.0, "deg", "a sideslip")?;
            let vmax = self.thresholds.max_speed_fps;
            if !(v > 0.0 && v <= vmax) {
                return Err((
                    "initial.v_fps",
                    format!(
                        "{} ft/s: must be positive and at most {vmax} ft/s (the divergence speed)",
                        crate::error::number(v)
                    ),
                ));
            }
        }
        let (rate, heading) = match self.initial {
            InitialCondition::Launch {
                spin_rate_deg_s,
                heading_deg,
                ..
            }
            | InitialCondition::Steady {
                spin_rate_deg_s,
                heading_deg,
                ..
            } => (spin_rate_deg_s, heading_deg),
            InitialCondition::Periodic(p) => (p.spin_rate_deg_s, p.heading_deg),
            InitialCondition::Entry { heading_deg, .. }
            | InitialCondition::Equilibrium { heading_deg, .. }
            | InitialCondition::OnOrbit { heading_deg, .. } => (0.0, heading_deg),
        };
        let rmax = self.thresholds.max_rate_rad_s.to_degrees();
        within(
            "initial.spin_rate_deg_s",
            rate,
            -rmax,
            rmax,
            "deg/s",
            "below the divergence rate",
        )?;
        within(
            "initial.heading_deg",
            heading,
            -l.max_heading_deg,
            l.max_heading_deg,
            "deg",
            "a heading",
        )?;
        Ok(())
    }

    /// Number of RK4 steps.
    pub fn steps(&self) -> usize {
        (self.duration_s / self.dt_s).round() as usize
    }
}

/// The ranges [`RunSpec::check_inputs`] holds inputs to: wide enough for any study, narrow
/// enough that a typo (a CG of 1e30, a rudder of 3000) is refused rather than simulated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InputLimits {
    /// Largest control deflection either way, deg. Default 90: past it a surface is not
    /// deflected but folded back; the tables end near 30.
    pub max_control_deg: f64,
    /// Largest CG coordinate either way, percent MAC. Default 200: two chords from the
    /// reference point is off the airplane.
    pub max_cg_pct_mac: f64,
    /// Largest initial heading either way, deg. Default 3600 (ten turns).
    pub max_heading_deg: f64,
}

impl Default for InputLimits {
    fn default() -> Self {
        InputLimits {
            max_control_deg: 90.0,
            max_cg_pct_mac: 200.0,
            max_heading_deg: 3600.0,
        }
    }
}

/// One row of a time history.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct HistoryRow {
    pub t_s: f64,
    pub x_ft: f64,
    pub y_ft: f64,
    pub z_ft: f64,
    pub u_fps: f64,
    pub v_fps: f64,
    pub w_fps: f64,
    pub phi_deg: f64,
    pub theta_deg: f64,
    pub psi_deg: f64,
    pub p_deg_s: f64,
    pub q_deg_s: f64,
    pub r_deg_s: f64,
    pub alpha_deg: f64,
    pub beta_deg: f64,
    pub airspeed_fps: f64,
    pub spin_rate_hat: f64,
}

impl HistoryRow {
    pub fn of(t: f64, s: &State, b_ft: f64) -> Self {
        let a = s.aero_state();
        let e = s.euler();
        HistoryRow {
            t_s: t,
            x_ft: s.pos[0],
            y_ft: s.pos[1],
            z_ft: s.pos[2],
            u_fps: s.vel[0],
            v_fps: s.vel[1],
            w_fps: s.vel[2],
            phi_deg: e[0].to_degrees(),
            theta_deg: e[1].to_degrees(),
            psi_deg: e[2].to_degrees(),
            p_deg_s: s.omega[0].to_degrees(),
            q_deg_s: s.omega[1].to_degrees(),
            r_deg_s: s.omega[2].to_degrees(),
            alpha_deg: a.flow.alpha_deg,
            beta_deg: a.beta_deg,
            airspeed_fps: a.v,
            spin_rate_hat: spin_rate_hat(s, b_ft),
        }
    }
}

pub use crate::sim::spin::spin_rate_hat;

/// The outcome of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct RunResult {
    pub characteristics: SpinCharacteristics,
    pub final_state: State,
    /// Steps actually taken (fewer than asked when the run diverged or settled).
    pub steps: usize,
    pub history: Vec<HistoryRow>,
    /// Why the run was stopped as divergent, with the time.
    pub divergence: Option<String>,
    /// What followed the recovery input, for a run with a control schedule that reached it.
    pub recovery: Option<crate::sim::recovery::RecoveryOutcome>,
}

/// Integrates `spec` with the aerodynamic `model` (built for the same run:
/// [`RunSpec::aero_model`]); the effects' tether and Ixz act here.
/// `history_every`: record every n-th step (and the initial state); 0 records nothing.
/// An `equilibrium` or `periodic` start must be solved for first (`steady::start::resolve_start`);
/// unsolved, the run does not begin: mode `no_start`, saying so.
pub fn simulate(model: &AeroModel, spec: &RunSpec, history_every: usize) -> RunResult {
    match spec.initial.state() {
        Some(s0) => simulate_from(model, spec, s0, history_every),
        None => RunResult::not_started(),
    }
}

impl RunResult {
    /// The result of a run whose `equilibrium` or `periodic` start was not solved for: it
    /// does not begin (mode `no_start`, saying so), on either backend.
    pub fn not_started() -> RunResult {
        RunResult {
            characteristics: SpinCharacteristics::no_start(),
            final_state: State {
                pos: [f64::NAN; 3],
                vel: [f64::NAN; 3],
                quat: [f64::NAN; 4],
                omega: [f64::NAN; 3],
            },
            steps: 0,
            history: Vec::new(),
            divergence: Some(
                "the equilibrium or periodic start was not solved for before the run".into(),
            ),
            recovery: None,
        }
    }
}

/// Why the state `s` counts as diverged, if it does: non-finite, or past the speed or rate
/// limits of `th`.
pub fn divergence(s: &State, th: &ModeThresholds) -> Option<String> {
    if !s.is_finite() {
        Some("a state became non-finite".to_owned())
    } else if s.speed() > th.max_speed_fps {
        Some(format!(
            "airspeed {:.0} ft/s exceeds {} ft/s",
            s.speed(),
            th.max_speed_fps
        ))
    } else if norm3(s.omega) > th.max_rate_rad_s {
        Some(format!(
            "angular rate {:.0} rad/s exceeds {} rad/s",
            norm3(s.omega),
            th.max_rate_rad_s
        ))
    } else {
        None
    }
}

/// As [`simulate`], from the state `s0` instead of the spec's initial condition (e.g. the
/// first state of a measured run).
pub fn simulate_from(
    model: &AeroModel,
    spec: &RunSpec,
    s0: State,
    history_every: usize,
) -> RunResult {
    let body = RigidBody::from_airframe(&spec.effective_airframe());
    let mut loads = AeroLoads::new(model, &spec.airframe, spec.rho_slug_ft3);
    loads.tether = spec.effects.tether;
    let mut track = RunTrack::new(spec, &s0, history_every);
    let mut s = s0;
    for _ in 0..track.steps_asked() {
        s = rk4_step(&body, &loads, &s, spec.dt_s);
        if let Some(result) = track.after_step(&s) {
            return result;
        }
    }
    track.finish(s)
}

/// One run's bookkeeping between steps, whichever kernel takes them: the divergence check,
/// the time history, the window's statistics and the settling rule. The scalar loop above and
/// the lanes of `sim::ensemble` both call it after every step, so a run ends the same way on
/// either.
pub struct RunTrack {
    b_ft: f64,
    dt_s: f64,
    thresholds: ModeThresholds,
    steps: usize,
    window_start: usize,
    history_every: usize,
    /// Steps taken so far.
    taken: usize,
    acc: SpinAccumulator,
    settler: Option<Settler>,
    history: Vec<HistoryRow>,
}

impl RunTrack {
    /// The bookkeeping of `spec` from the state `s0` (the first history row, if one is kept).
    pub fn new(spec: &RunSpec, s0: &State, history_every: usize) -> Self {
        let b_ft = spec.airframe.geometry.b_ft;
        let mut history = Vec::new();
        if history_every > 0 {
            history.push(HistoryRow::of(0.0, s0, b_ft));
        }
        RunTrack {
            b_ft,
            dt_s: spec.dt_s,
            thresholds: spec.thresholds,
            steps: spec.steps(),
            window_start: ((spec.duration_s - spec.window_s).max(0.0) / spec.dt_s).round() as usize,
            history_every,
            taken: 0,
            acc: SpinAccumulator::new(),
            settler: (spec.stop == Stop::Settled)
                .then(|| Settler::new(spec.settle, spec.thresholds)),
            history,
        }
    }

    /// The steps the run asks for (its duration over its step).
    pub fn steps_asked(&self) -> usize {
        self.steps
    }

    /// Takes note of the state `s` after the next step; the run's result once it ends
    /// (divergent, settled, or at its last step).
    #[inline]
    pub fn after_step(&mut self, s: &State) -> Option<RunResult> {
        let b_ft = self.b_ft;
        self.after_step_with(s, true, |t| Sample::of(t, s, b_ft))
    }

    /// Whether the next step's sample will be used (the window has begun, or a settling rule
    /// watches): the lanes compute the samples only then.
    pub fn wants_sample(&self) -> bool {
        self.taken + 1 >= self.window_start || self.settler.is_some()
    }

    /// As [`RunTrack::after_step`], for a caller that tested divergence itself (`check`:
    /// whether [`divergence`] may find something) and computes the sample at time t
    /// ([`Sample::of`], or the same in lanes).
    #[inline]
    pub fn after_step_with(
        &mut self,
        s: &State,
        check: bool,
        sample: impl FnOnce(f64) -> Sample,
    ) -> Option<RunResult> {
        self.taken += 1;
        let i = self.taken;
        let t = i as f64 * self.dt_s;
        let th = &self.thresholds;
        if let Some(reason) = check.then(|| divergence(s, th)).flatten() {
            return Some(RunResult {
                characteristics: SpinCharacteristics::divergent(),
                final_state: *s,
                steps: i,
                history: std::mem::take(&mut self.history),
                divergence: Some(format!("{reason} at t = {t:.2} s")),
                recovery: None,
            });
        }
        if self.history_every > 0 && i.is_multiple_of(self.history_every) {
            self.history.push(HistoryRow::of(t, s, self.b_ft));
        }
        if i >= self.window_start || self.settler.is_some() {
            let sample = sample(t);
            if i >= self.window_start {
                self.acc.push(sample);
            }
            if let Some(c) = self.settler.as_mut().and_then(|st| st.push(sample)) {
                return Some(RunResult {
                    characteristics: c,
                    final_state: *s,
                    steps: i,
                    history: std::mem::take(&mut self.history),
                    divergence: None,
                    recovery: None,
                });
            }
        }
        (i >= self.steps).then(|| self.finish_at(*s))
    }

    /// The result of a run that took all its steps, ending at `s`.
    pub fn finish(mut self, s: State) -> RunResult {
        self.finish_at(s)
    }

    fn finish_at(&mut self, s: State) -> RunResult {
        RunResult {
            characteristics: self.acc.finish(&self.thresholds),
            final_state: s,
            steps: self.taken,
            history: std::mem::take(&mut self.history),
            divergence: None,
            recovery: None,
        }
    }
}
