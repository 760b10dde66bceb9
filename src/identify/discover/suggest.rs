//! The next records to fly: where a campaign cannot tell two effects apart, each candidate
//! launch (the first record's configuration in either spin direction, at other rudder,
//! aileron and elevator settings) is simulated with the campaign's model, and ranked by how far
//! the two explanations' measured coefficients would part along it, over the noise the
//! campaign's records carry on each axis.
//!
//! The signature of an effect with parameters theta at a state is its regressor columns times
//! theta (`Effect::regressors` about the baseline, unfiltered: exact for the factors, the
//! tether and the asymmetry, linearized for Ixz), so the gap is
//! X_named theta_named - X_alternative theta_alternative, sample by sample. A per-record
//! effect takes each record's own values on the campaign's records, their mean on a new
//! launch.

use serde::Serialize;

use crate::error::Result;
use crate::identify::measure::{Measured, Reduced, Run};
use crate::model::aero::{AeroModel, AeroOptions, Controls};
use crate::model::database::Database;
use crate::sim::initial::InitialCondition;
use crate::sim::run::{HistoryRow, RunSpec, simulate};

use super::campaign::Campaign;
use super::catalog::Effect;
use super::criterion::Criterion;
use super::regress::Sample;

/// A candidate next record and the separation it gives.
#[derive(Debug, Clone, Serialize)]
pub struct Suggestion {
    /// The two explanations it tells apart.
    pub named: Effect,
    pub with: Effect,
    /// `left` or `right`.
    pub direction: &'static str,
    pub controls: Controls,
    /// The launch: alpha deg, speed ft/s, spin rate deg/s (about the vertical).
    pub launch_alpha_deg: f64,
    pub launch_v_fps: f64,
    pub launch_spin_rate_deg_s: f64,
    /// RMS over the record's samples of the two explanations' gap, weighted per axis by one
    /// over the campaign's residual noise on it (sqrt of the sum over the axes): how many
    /// noise standard deviations apart each sample sets them.
    pub separation: f64,
    /// The same for the campaign's own records, mean over them: the bar to beat.
    pub separation_now: f64,
}

/// Seconds each candidate is simulated; the first two (the launch transient) are skipped.
pub const SUGGEST_SECONDS: f64 = 12.0;

/// The `n` candidate records that best separate each of the campaign's ambiguities, best
/// first. Empty where the campaign has none.
pub fn suggest(
    db: &Database,
    c: &Campaign,
    runs: &[(&Run, &[Reduced])],
    crit: &Criterion,
    n: usize,
) -> Result<Vec<Suggestion>> {
    let mut out = Vec::new();
    let Some((first, rows)) = runs.first() else {
        return Ok(out);
    };
    let options = AeroOptions {
        method: c.method,
        ..AeroOptions::default()
    };
    // Each axis' noise: the residual the campaign's fit leaves, over all records.
    let noise: [f64; 6] = std::array::from_fn(|k| {
        let ms = c
            .records
            .iter()
            .map(|r| r.rms_after[k].powi(2) * r.samples as f64)
            .sum::<f64>()
            / c.records.iter().map(|r| r.samples).sum::<usize>().max(1) as f64;
        ms.sqrt().max(1e-9)
    });
    let launch = rows.iter().find(|r| r.t_s >= 0.0).copied();
    for a in &c.ambiguous {
        let theta_with = &a.with_parameters;
        // `record`: the campaign's record the samples are (its own per-record values), or
        // None for a new launch.
        let gap = |run: &Run, samples: &[Reduced], record: Option<&str>| -> Result<f64> {
            let theta_named = values_of(c, a.named, record);
            let s: Vec<Sample> = samples
                .iter()
                .filter(|r| r.t_s >= crit.skip_s)
                .map(|r| Sample::at(&run.info, r))
                .collect();
            let xa = a
                .named
                .regressors(db, run, options, &s, crit.tether_arm_ft)?;
            let xb = a
                .with
                .regressors(db, run, options, &s, crit.tether_arm_ft)?;
            let mut total = 0.0;
            for i in 0..s.len() {
                for k in 0..6 {
                    let ga: f64 = xa.iter().zip(&theta_named).map(|(x, t)| x[i][k] * t).sum();
                    let gb: f64 = xb
                        .iter()
                        .zip(theta_with)
                        .map(|(x, t)| x[i][k] * a.with.fitted(t.1))
                        .sum();
                    total += ((ga - gb) / noise[k]).powi(2);
                }
            }
            Ok((total / s.len().max(1) as f64).sqrt())
        };
        let mut now = 0.0;
        for ((run, rows), r) in runs.iter().zip(&c.records) {
            now += gap(run, rows, Some(&r.name))? / runs.len() as f64;
        }
        let base = first.info.controls;
        let (alpha0, v0) =
            launch.map_or((50.0, 60.0), |r| (r.alpha_deg.clamp(30.0, 70.0), r.v_fps));
        let mut ranked = Vec::new();
        for sense in [1.0, -1.0] {
            for rudder_scale in [0.5, 1.0] {
                for aileron in [0.0, 10.0, 20.0] {
                    for elevator in [-20.0, 0.0, 20.0] {
                        let rudder = sense * base.rudder * rudder_scale;
                        // The rudder's sign sets the spin: +TEL rudder spins left (r < 0).
                        let right = rudder < 0.0 || (rudder == 0.0 && sense < 0.0);
                        // Ailerons with the spin (b32r2: left 20, right -20 in its right spin).
                        let (al, ar) = if right {
                            (aileron, -aileron)
                        } else {
                            (-aileron, aileron)
                        };
                        let controls = Controls {
                            rudder,
                            aileron_left: al,
                            aileron_right: ar,
                            elevator,
                        };
                        let spin = if right { 250.0 } else { -250.0 };
                        let mut spec = RunSpec::new(
                            "suggested",
                            first.info.airframe(),
                            controls,
                            options,
                            InitialCondition::Launch {
                                alpha_deg: alpha0,
                                beta_deg: 0.0,
                                v_fps: v0,
                                spin_rate_deg_s: spin,
                                heading_deg: 0.0,
                            },
                        );
                        spec.duration_s = SUGGEST_SECONDS;
                        spec.window_s = SUGGEST_SECONDS / 2.0;
                        spec.effects = c.shared_overlay.clone();
                        let model = AeroModel::with_effects(
                            db,
                            options,
                            controls,
                            &spec.airframe,
                            &spec.effects,
                        )?;
                        let every = (first.info.sample_rate_hz / crit.sample_hz)
                            .round()
                            .max(1.0) as usize;
                        let result = simulate(&model, &spec, every);
                        if result.divergence.is_some() {
                            continue;
                        }
                        let mut info = first.info.clone();
                        info.controls = controls;
                        let run = Run {
                            info,
                            data: Measured::default(),
                            notes: Vec::new(),
                        };
                        let samples: Vec<Reduced> = result.history.iter().map(reduced_of).collect();
                        let sep = gap(&run, &samples, None)?;
                        ranked.push(Suggestion {
                            named: a.named,
                            with: a.with,
                            direction: if right { "right" } else { "left" },
                            controls,
                            launch_alpha_deg: alpha0,
                            launch_v_fps: v0,
                            launch_spin_rate_deg_s: spin,
                            separation: sep,
                            separation_now: now,
                        });
                    }
                }
            }
        }
        ranked.sort_by(|x, y| y.separation.total_cmp(&x.separation));
        out.extend(ranked.into_iter().take(n));
    }
    Ok(out)
}

/// The fitted coefficients of effect `e`'s parameters, in its columns' order: the shared
/// values, or for a per-record effect the record's own (`record`), else the mean over the
/// records (a new launch has its own, unknown).
fn values_of(c: &Campaign, e: Effect, record: Option<&str>) -> Vec<f64> {
    e.parameters()
        .iter()
        .map(|p| {
            let all: Vec<f64> = c
                .estimates
                .iter()
                .filter(|x| x.effect == e && x.parameter == *p)
                .filter(|x| x.record.is_none() || record.is_none() || x.record.as_deref() == record)
                .map(|x| e.fitted(x.value))
                .collect();
            all.iter().sum::<f64>() / all.len().max(1) as f64
        })
        .collect()
}

/// A simulated sample as a reduced one (its coefficients unknown: zero).
fn reduced_of(h: &HistoryRow) -> Reduced {
    Reduced {
        t_s: h.t_s,
        alpha_deg: h.alpha_deg,
        beta_deg: h.beta_deg,
        v_fps: h.airspeed_fps,
        p_deg_s: h.p_deg_s,
        q_deg_s: h.q_deg_s,
        r_deg_s: h.r_deg_s,
        pdot_deg_s2: 0.0,
        qdot_deg_s2: 0.0,
        rdot_deg_s2: 0.0,
        phi_deg: h.phi_deg,
        theta_deg: h.theta_deg,
        psi_deg: h.psi_deg,
        u_fps: h.u_fps,
        v_body_fps: h.v_fps,
        w_fps: h.w_fps,
        cx: 0.0,
        cy: 0.0,
        cz: 0.0,
        cl: 0.0,
        cm: 0.0,
        cn: 0.0,
        lift: 0.0,
        drag: 0.0,
    }
}
