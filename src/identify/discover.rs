//! Discovery: from the residuals of a measured run against the model (measured minus model
//! coefficients, all six body axes), decide which effect of the catalog is missing, fit it, and
//! show the gap shrink.
//!
//! Every catalog effect is linear in its parameters near the model, so each gives a regressor
//! matrix over the six axes (`regressors`); all are fitted by weighted least squares to the
//! same residuals. The model and the regressors go through the reduction's low-pass first,
//! so that they are compared with the measured coefficients like with like. The criterion is
//! the partial F statistic of each effect against the baseline,
//! F = ((RSS0 - RSS1)/p) / (RSS1/(n_eff - p)), on samples decimated to 10 Hz, with n_eff the
//! observations left once the serial correlation of the residuals is allowed for (a held
//! pitot error, say, stays the same for a second); an effect is significant when F exceeds
//! the F distribution's quantile at the stated significance. Among the significant effects
//! that also remove a stated share of the residual, the one with the lowest predicted squared
//! error (as in stepwise regression for aircraft system identification) is named; with none,
//! `none`. Axis weights are 1 / (RMS of the axis' residual)^2, so each axis counts alike
//! whatever the size of its coefficient. A tether must explain CX and Cm with one force: when
//! the forces CX alone and Cm alone imply disagree, it is rejected.

// Index loops over the six axes of parallel arrays read clearest as they are.
#![allow(clippy::needless_range_loop)]

use serde::Serialize;

use crate::error::{Error, Result};
use crate::identify::matching::rms_per_axis;
use crate::identify::measure::{
    ReduceOptions, Reduced, Run, fourier_lowpass, hat_weights, pitot_updates,
};
use crate::model::aero::{AeroModel, AeroOptions};
use crate::model::blending::Method;
use crate::model::database::Database;
use crate::model::effects::{Effects, StaticAsymmetry, Tether};
use statrs::distribution::{ContinuousCDF, FisherSnedecor};

/// The catalog, in the order reports list it.
pub const CATALOG: [&str; 8] = [
    "tether",
    "aileron_effectiveness",
    "rudder_effectiveness",
    "elevator_effectiveness",
    "static_asymmetry",
    "ixz",
    "rate_damping",
    "rotary_scale",
];

/// Seconds of coefficient history the report's before/after plots show.
const PLOT_WINDOW_S: f64 = 10.0;
const BLACK_RGB: plotters::style::RGBColor = plotters::style::RGBColor(0, 0, 0);
const BLUE_RGB: plotters::style::RGBColor = plotters::style::RGBColor(31, 119, 180);
const RED_RGB: plotters::style::RGBColor = plotters::style::RGBColor(214, 39, 40);

/// Tunables of the selection, each with its default.
#[derive(Debug, Clone, Copy)]
pub struct Criterion {
    /// Rate of the samples the fit and the F test use, Hz (every k-th reduced sample, k the
    /// run's rate over this, rounded: 150 Hz / 15). 10.
    pub sample_hz: f64,
    /// Significance level of the partial F test, per candidate. 0.001 (with eight
    /// candidates, a false alarm on data without an effect in fewer than 1 in 100 runs if
    /// the effective sample size is right).
    pub significance: f64,
    /// Smallest share of the weighted residual an effect must remove. 0.05 (on the seeded
    /// campaign no false alarm on `none`, which never exceeds 1%).
    pub min_reduction: f64,
    /// Tether attachment point above the CG, ft (thesis: about 5 in on the 1/49 model). 0.42.
    pub tether_arm_ft: f64,
    /// A tether is clean when the rearward forces implied by CX alone and by Cm alone agree
    /// within this fraction of their mean. 0.3.
    pub tether_consistency: f64,
    /// Samples before this time are skipped (the launch transient), s. 2.
    pub skip_s: f64,
    /// Estimate the pitot record's error at each update with every candidate (a nuisance
    /// parameter per update, joined linearly like the record): a 1 ft/s error in V_T scales
    /// qbar by 3% for a second, which otherwise swamps the smaller effects. true.
    pub estimate_tunnel_speed: bool,
    /// Pitot updates closer than this are merged for that estimate (a record updated at every
    /// sample must not get a parameter per sample), s. 0.5.
    pub tunnel_knot_spacing_s: f64,
}

impl Default for Criterion {
    fn default() -> Self {
        Criterion {
            sample_hz: 10.0,
            significance: 0.001,
            min_reduction: 0.05,
            tether_arm_ft: 0.42,
            tether_consistency: 0.3,
            skip_s: 2.0,
            estimate_tunnel_speed: true,
            tunnel_knot_spacing_s: 0.5,
        }
    }
}

impl Criterion {
    /// Every how many samples of a run at `rate_hz` the fit takes one.
    pub fn decimation(&self, rate_hz: f64) -> usize {
        ((rate_hz / self.sample_hz).round() as usize).max(1)
    }
}

/// `name = value` pairs for messages, four decimals.
pub fn format_parameters(p: &[(String, f64)]) -> String {
    p.iter()
        .map(|(k, v)| format!("{k} = {v:.4}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// One candidate's fit.
#[derive(Debug, Clone, Serialize)]
pub struct Candidate {
    pub effect: String,
    /// Partial F statistic against the baseline (the score).
    pub score: f64,
    /// Its critical value: the F distribution's (1 - significance) quantile with p and
    /// (effective observations - p) degrees of freedom.
    pub threshold: f64,
    /// Observations after allowing for the residuals' serial correlation (of 6 n).
    pub effective_observations: f64,
    /// Share of the weighted residual sum of squares it removes.
    pub reduction: f64,
    /// Predicted squared error (weighted) with this effect: RSS/n + 2 sigma^2 p / n_eff,
    /// sigma^2 from the baseline, n_eff the effective observations; the acceptable candidate
    /// with the lowest names the effect.
    pub pse: f64,
    pub parameters: Vec<(String, f64)>,
    /// Why it cannot be the answer, if it cannot.
    pub rejected: Option<String>,
}

impl Discovery {
    /// RMS of the estimated pitot errors, ft/s (None when they were not estimated).
    pub fn pitot_error_rms_fps(&self) -> Option<f64> {
        let e = &self.pitot_error_fps;
        (!e.is_empty()).then(|| (e.iter().map(|x| x.1 * x.1).sum::<f64>() / e.len() as f64).sqrt())
    }
}

impl Candidate {
    /// Can it be the answer: not rejected, significant, and removing enough of the residual.
    pub fn accepted(&self, crit: &Criterion) -> bool {
        self.rejected.is_none()
            && self.score > self.threshold
            && self.reduction > crit.min_reduction
    }
}

/// The outcome.
#[derive(Debug, Clone, Serialize)]
pub struct Discovery {
    pub method: Method,
    pub effect: String,
    pub parameters: Vec<(String, f64)>,
    /// F of the named effect and its critical value (for `none`: of the most significant
    /// candidate that was not rejected).
    pub criterion_value: f64,
    pub criterion_threshold: f64,
    pub ranking: Vec<Candidate>,
    /// Per body axis RMS of measured minus model, before and after adding the effect.
    pub rms_before: [f64; 6],
    pub rms_after: [f64; 6],
    /// The overlay that adds the effect to the model.
    pub overlay: Effects,
    /// The runs fitted together (their names, in order), this one among them.
    pub runs: Vec<String>,
    /// The pitot record's error estimated at each update used: (time s, error ft/s; the
    /// tunnel speed is the record minus it), about their mean; empty when not estimated. The
    /// residuals and RMS values here are those left after it.
    pub pitot_error_fps: Vec<(f64, f64)>,
    /// The samples used (decimated), their residuals before, and the fitted correction.
    #[serde(skip)]
    pub samples: Vec<Reduced>,
    #[serde(skip)]
    pub residual_before: Vec<[f64; 6]>,
    #[serde(skip)]
    pub correction: Vec<[f64; 6]>,
}

struct Sample {
    /// Residual measured - model, six axes.
    res: [f64; 6],
    /// qbar S, lb per unit coefficient.
    qs: f64,
    r: Reduced,
}

fn model_coeffs(model: &AeroModel, r: &Reduced) -> [f64; 6] {
    model.eval(&r.aero_state()).coeffs
}

/// The overlay that sets the factor effect `name` (a factor on a group of the database's
/// increments) to `k`; None if `name` is not a factor effect.
fn factor_overlay(name: &str, k: f64) -> Option<Effects> {
    let mut e = Effects::default();
    let slot = match name {
        "aileron_effectiveness" => &mut e.aileron_effectiveness,
        "rudder_effectiveness" => &mut e.rudder_effectiveness,
        "elevator_effectiveness" => &mut e.elevator_effectiveness,
        "rate_damping" => &mut e.rate_damping,
        "rotary_scale" => &mut e.rotary_scale,
        _ => return None,
    };
    *slot = Some(k);
    Some(e)
}

/// One regressor column per parameter: a 6-vector per sample.
type Columns = Vec<Vec<[f64; 6]>>;

/// Regressor columns of one effect: `cols[j][i][k]` is d(coefficient k at sample i)/d(param j).
fn regressors(
    effect: &str,
    db: &Database,
    run: &Run,
    options: AeroOptions,
    samples: &[Sample],
    arm: f64,
) -> Result<(Vec<String>, Columns)> {
    let info = &run.info;
    let (b, c) = (info.geometry.b_ft, info.geometry.cbar_ft);
    let base = AeroModel::new(db, options, info.controls, &info.airframe())?;
    // A factor effect k: the model is linear in k, so d/dk = C(k = 2) - C(k = 1).
    let factor = |e: Effects| -> Result<Vec<[f64; 6]>> {
        let m = AeroModel::with_effects(db, options, info.controls, &info.airframe(), &e)?;
        Ok(samples
            .iter()
            .map(|s| {
                let (x, y) = (model_coeffs(&m, &s.r), model_coeffs(&base, &s.r));
                [0, 1, 2, 3, 4, 5].map(|k| x[k] - y[k])
            })
            .collect())
    };
    Ok(match effect {
        "tether" => (
            vec!["rearward_lb".into(), "down_lb".into()],
            vec![
                samples
                    .iter()
                    .map(|s| [-1.0 / s.qs, 0.0, 0.0, 0.0, arm / (s.qs * c), 0.0])
                    .collect(),
                samples
                    .iter()
                    .map(|s| [0.0, 0.0, 1.0 / s.qs, 0.0, 0.0, 0.0])
                    .collect(),
            ],
        ),
        name if factor_overlay(name, 2.0).is_some() => (
            vec!["factor".into()],
            vec![factor(factor_overlay(name, 2.0).expect("a factor effect"))?],
        ),
        "static_asymmetry" => {
            let mut names = Vec::new();
            let mut cols = Vec::new();
            for (axis, k) in [("cy", 1), ("cl", 3), ("cn", 5)] {
                for j in 0..3 {
                    names.push(format!("{axis}{j}"));
                    cols.push(
                        samples
                            .iter()
                            .map(|s| {
                                let mut v = [0.0; 6];
                                v[k] = StaticAsymmetry::basis(s.r.alpha_deg)[j];
                                v
                            })
                            .collect(),
                    );
                }
            }
            (names, cols)
        }
        "ixz" => {
            // Moments reduced with Ixz = 0 exceed the true ones by Ixz (rdot + p q,
            // r^2 - p^2, pdot - q r), the model matching the true ones. The angular
            // accelerations here are the model's at the measured state, not the measured
            // ones: the noise of the measured pdot and rdot (both from the same Euler-angle
            // noise) is correlated with the noise of the reduced Cl and Cn, and would bias
            // the estimate; the model's depend on the states only.
            let mp = &info.mass;
            let col = samples
                .iter()
                .map(|s| {
                    let (p, q, r) = (
                        s.r.p_deg_s.to_radians(),
                        s.r.q_deg_s.to_radians(),
                        s.r.r_deg_s.to_radians(),
                    );
                    let m = model_coeffs(&base, &s.r);
                    let (l, n) = (m[3] * s.qs * b, m[5] * s.qs * b);
                    // I domega/dt = M - omega x I omega with the run's inertia (Ixz as given).
                    let h = [mp.ixx * p - mp.ixz * r, mp.iyy * q, mp.izz * r - mp.ixz * p];
                    let (gl, gn) = (l - (q * h[2] - r * h[1]), n - (p * h[1] - q * h[0]));
                    let det = mp.ixx * mp.izz - mp.ixz * mp.ixz;
                    let pd = (mp.izz * gl + mp.ixz * gn) / det;
                    let rd = (mp.ixz * gl + mp.ixx * gn) / det;
                    [
                        0.0,
                        0.0,
                        0.0,
                        (rd + p * q) / (s.qs * b),
                        (r * r - p * p) / (s.qs * c),
                        (pd - q * r) / (s.qs * b),
                    ]
                })
                .collect();
            (vec!["ixz_slug_ft2".into()], vec![col])
        }
        other => return Err(Error::Invalid(format!("unknown effect `{other}`"))),
    })
}

/// Weighted least squares of `res` on `cols` (axis weights `w`): parameters and RSS after.
fn fit(cols: &[Vec<[f64; 6]>], res: &[[f64; 6]], w: &[f64; 6], axes: &[usize]) -> (Vec<f64>, f64) {
    let p = cols.len();
    let mut a = vec![vec![0.0; p]; p];
    let mut y = vec![0.0; p];
    for (i, r) in res.iter().enumerate() {
        for &k in axes {
            for j in 0..p {
                y[j] += w[k] * cols[j][i][k] * r[k];
                for l in 0..p {
                    a[j][l] += w[k] * cols[j][i][k] * cols[l][i][k];
                }
            }
        }
    }
    // Ridge-free solve; a degenerate column (an effect that does not act here) gives zero.
    let theta = crate::identify::measure::solve_linear(a, y);
    let mut rss = 0.0;
    for (i, r) in res.iter().enumerate() {
        for &k in axes {
            let pred: f64 = (0..p).map(|j| theta[j] * cols[j][i][k]).sum();
            rss += w[k] * (r[k] - pred).powi(2);
        }
    }
    (theta, rss)
}

/// Each axis' series of `v` through the reduction's low-pass.
fn lowpass6(v: &[[f64; 6]], rate_hz: f64, cutoff_hz: f64) -> Vec<[f64; 6]> {
    let mut out = vec![[0.0; 6]; v.len()];
    for k in 0..6 {
        let s: Vec<f64> = v.iter().map(|x| x[k]).collect();
        if s.iter().all(|x| *x == 0.0) {
            continue;
        }
        for (o, f) in out.iter_mut().zip(fourier_lowpass(&s, rate_hz, cutoff_hz)) {
            o[k] = f;
        }
    }
    out
}

/// Effective number of independent observations in weighted residuals `e` (six axes): per
/// axis n / tau with tau = 1 + 2 sum of the lag autocorrelations, estimated by Geyer's
/// initial positive sequence (tau = 2 sum of the pair sums rho(2m) + rho(2m+1) - 1, over the
/// pairs while they are positive; a negative lag-1 correlation does not cut the sum short),
/// at most n per axis; then summed over the axes.
pub fn effective_count(e: &[[f64; 6]]) -> f64 {
    let n = e.len();
    let mut total = 0.0;
    for k in 0..6 {
        let var: f64 = e.iter().map(|x| x[k] * x[k]).sum();
        if var <= 0.0 {
            continue;
        }
        let rho = |lag: usize| -> f64 {
            (0..n - lag).map(|i| e[i][k] * e[i + lag][k]).sum::<f64>() / var
        };
        let mut pairs = 0.0;
        let mut m = 0;
        while 2 * m + 1 < n / 4 {
            let g = rho(2 * m) + rho(2 * m + 1);
            if g <= 0.0 {
                break;
            }
            pairs += g;
            m += 1;
        }
        let tau = (2.0 * pairs - 1.0).max(1.0);
        total += n as f64 / tau;
    }
    total
}

/// The partial F test of a fit against a nested one: (F, critical F at `significance`,
/// effective observations). `rss0`, `rss1`: weighted residual sums of squares without and
/// with the `p` tested parameters, `others` the parameters both fits have; `e1`: the weighted
/// residuals of the larger fit, whose serial correlation sets the effective observations;
/// `offsets`: where each run's samples start in it (and the end).
fn partial_f(
    rss0: f64,
    rss1: f64,
    p: usize,
    others: usize,
    e1: &[[f64; 6]],
    offsets: &[usize],
    significance: f64,
) -> (f64, f64, f64) {
    let nobs = 6.0 * e1.len() as f64;
    // Each run's serial correlation on its own samples (no lag pairs across two runs).
    let neff: f64 = offsets
        .windows(2)
        .map(|w| effective_count(&e1[w[0]..w[1]]))
        .sum();
    let neff = neff.clamp((p + others) as f64 + 2.0, nobs);
    let df2 = neff - (p + others) as f64;
    let f = ((rss0 - rss1) / p as f64) / (rss1 / df2).max(1e-300);
    let fcrit = FisherSnedecor::new(p as f64, df2)
        .map_or(f64::INFINITY, |d| d.inverse_cdf(1.0 - significance));
    (f, fcrit, neff)
}

/// Nuisance columns for the tunnel speed: for each pitot update (merged to at least
/// `spacing_s` apart), the change of the residual (measured minus filtered model) per ft/s of
/// tunnel-speed error there, spread between updates as the record is interpolated. The
/// sensitivity comes from reducing the run again with the record 1 ft/s higher. Returns the
/// updates' times and the columns of all but the last (the errors sum to zero).
fn tunnel_columns(
    run: &Run,
    rows: &[Reduced],
    base: &AeroModel,
    model: &[[f64; 6]],
    reduce: &ReduceOptions,
    keep: &[usize],
    spacing_s: f64,
) -> Result<(Vec<f64>, Columns)> {
    let h = 1.0;
    let mut shifted = run.clone();
    for v in shifted.data.vtunnel.iter_mut() {
        *v += h;
    }
    let rows_h = crate::identify::measure::reduce(&shifted, reduce)?;
    if rows_h.len() != rows.len() {
        return Err(Error::Invalid(
            "the reduction with a shifted tunnel speed kept other samples".into(),
        ));
    }
    let model_h = lowpass6(
        &rows_h
            .iter()
            .map(|r| model_coeffs(base, r))
            .collect::<Vec<_>>(),
        run.info.sample_rate_hz,
        reduce.cutoff_hz,
    );
    let mut times: Vec<f64> = Vec::new();
    for (t, _) in pitot_updates(&run.data.t, &run.data.vtunnel) {
        if times.last().is_none_or(|&last| t - last >= spacing_s) {
            times.push(t);
        }
    }
    let mut cols: Columns = vec![vec![[0.0; 6]; keep.len()]; times.len()];
    for (j, &i) in keep.iter().enumerate() {
        let (got, got_h) = (rows[i].coeffs(), rows_h[i].coeffs());
        let sens: [f64; 6] =
            [0, 1, 2, 3, 4, 5].map(|k| ((got_h[k] - got[k]) - (model_h[i][k] - model[i][k])) / h);
        for (knot, wgt) in hat_weights(&times, rows[i].t_s) {
            for k in 0..6 {
                cols[knot][j][k] += wgt * sens[k];
            }
        }
    }
    // Updates outside the samples used have nothing to fit.
    let (times, mut cols): (Vec<f64>, Columns) = times
        .into_iter()
        .zip(cols)
        .filter(|(_, c)| c.iter().any(|v| v.iter().any(|x| *x != 0.0)))
        .unzip();
    // Only the errors' variation about their mean: a steady bias of the tunnel speed scales
    // CZ and Cm together, like an effect that shifts them (the elevator's), and cannot be
    // told from one; the record's noise averages out over the updates. So the errors are
    // constrained to sum to zero: the last is minus the sum of the others.
    // With one update (or none) used there is nothing to estimate.
    let Some(last) = cols.pop().filter(|_| !cols.is_empty()) else {
        return Ok((Vec::new(), Vec::new()));
    };
    for c in cols.iter_mut() {
        for (v, l) in c.iter_mut().zip(&last) {
            for k in 0..6 {
                v[k] -= l[k];
            }
        }
    }
    Ok((times, cols))
}

/// Weighted projection off the nuisance columns (Frisch-Waugh-Lovell): fitting an effect to
/// the projected residual with projected regressors gives the same parameters and residual as
/// fitting it jointly with the nuisance parameters. Returns the projected series and the
/// nuisance coefficients of `y`.
fn project_off(nuisance: &Columns, w: &[f64; 6], y: &[[f64; 6]]) -> (Vec<[f64; 6]>, Vec<f64>) {
    if nuisance.is_empty() {
        return (y.to_vec(), Vec::new());
    }
    let (delta, _) = fit(nuisance, y, w, &[0, 1, 2, 3, 4, 5]);
    let out = y
        .iter()
        .enumerate()
        .map(|(i, v)| {
            [0, 1, 2, 3, 4, 5].map(|k| {
                v[k] - (0..delta.len())
                    .map(|j| delta[j] * nuisance[j][i][k])
                    .sum::<f64>()
            })
        })
        .collect();
    (out, delta)
}

/// Weighted residuals after subtracting the fitted correction.
fn weighted_after(
    res: &[[f64; 6]],
    cols: &[Vec<[f64; 6]>],
    theta: &[f64],
    w: &[f64; 6],
) -> Vec<[f64; 6]> {
    res.iter()
        .enumerate()
        .map(|(i, r)| {
            [0, 1, 2, 3, 4, 5].map(|k| {
                let c: f64 = (0..theta.len()).map(|j| theta[j] * cols[j][i][k]).sum();
                w[k].sqrt() * (r[k] - c)
            })
        })
        .collect()
}

/// One run's share of a discovery, before the runs are stacked: the samples used, their
/// residuals (measured minus filtered model), the pitot updates' nuisance columns, and each
/// catalog effect's parameter names and regressor columns (filtered, at the samples used).
struct Part {
    samples: Vec<Sample>,
    raw: Vec<[f64; 6]>,
    knot_times: Vec<f64>,
    nuisance: Columns,
    candidates: Vec<(Vec<String>, Columns)>,
}

fn prepare(
    index: usize,
    db: &Database,
    run: &Run,
    rows: &[Reduced],
    options: AeroOptions,
    reduce: &ReduceOptions,
    crit: &Criterion,
) -> Result<Part> {
    let info = &run.info;
    let rate = info.sample_rate_hz;
    let cutoff_hz = reduce.cutoff_hz;
    let base = AeroModel::new(db, options, info.controls, &info.airframe())?;
    // Every sample, for the filter; the model (and below each regressor) goes through the
    // reduction's low-pass, so that it is compared with the measurement like with like: the
    // cutoff removes real content from the measured accelerations, and filtering both sides
    // of a linear regression alike leaves its parameters unchanged.
    let all: Vec<Sample> = rows
        .iter()
        .map(|r| Sample {
            res: [0.0; 6],
            qs: 0.5 * info.air.rho_slug_ft3 * r.v_fps * r.v_fps * info.geometry.s_ft2,
            r: *r,
        })
        .collect();
    let model = lowpass6(
        &all.iter()
            .map(|s| model_coeffs(&base, &s.r))
            .collect::<Vec<_>>(),
        rate,
        cutoff_hz,
    );
    let keep: Vec<usize> = (0..rows.len())
        .filter(|&i| rows[i].t_s >= crit.skip_s)
        .step_by(crit.decimation(rate))
        .collect();
    let samples: Vec<Sample> = keep
        .iter()
        .map(|&i| {
            let got = rows[i].coeffs();
            Sample {
                res: [0, 1, 2, 3, 4, 5].map(|k| got[k] - model[i][k]),
                ..all[i]
            }
        })
        .collect();
    if samples.len() < 20 {
        return Err(Error::Invalid(format!(
            "run {} ({}): {} samples after the transient: too few to discover from",
            index + 1,
            info.name,
            samples.len()
        )));
    }
    let raw = samples.iter().map(|s| s.res).collect();
    let (knot_times, nuisance) = if crit.estimate_tunnel_speed {
        tunnel_columns(
            run,
            rows,
            &base,
            &model,
            reduce,
            &keep,
            crit.tunnel_knot_spacing_s,
        )?
    } else {
        (Vec::new(), Vec::new())
    };
    let mut candidates = Vec::new();
    for effect in CATALOG {
        let (names, cols) = regressors(effect, db, run, options, &all, crit.tether_arm_ft)?;
        let cols = cols
            .iter()
            .map(|c| {
                let f = lowpass6(c, rate, cutoff_hz);
                keep.iter().map(|&i| f[i]).collect()
            })
            .collect();
        candidates.push((names, cols));
    }
    Ok(Part {
        samples,
        raw,
        knot_times,
        nuisance,
        candidates,
    })
}

/// Runs the discovery on `rows` (the reduced run, reduced with `reduce`) with `method` as
/// the baseline.
pub fn discover(
    db: &Database,
    run: &Run,
    rows: &[Reduced],
    method: Method,
    reduce: &ReduceOptions,
    crit: &Criterion,
) -> Result<Discovery> {
    Ok(discover_runs(db, &[(run, rows)], method, reduce, crit)?.remove(0))
}

/// The discovery on several runs at once: one effect with the same parameters must explain
/// them all (runs at other controls, or spinning the other way, tell apart effects that one
/// run cannot, and pool the data). Each run keeps its own pitot errors. One `Discovery` per
/// run, in order: the same effect, parameters and ranking, each with its own samples,
/// residuals and RMS (and overlay: an Ixz is the run's own plus the fitted one).
pub fn discover_runs(
    db: &Database,
    runs: &[(&Run, &[Reduced])],
    method: Method,
    reduce: &ReduceOptions,
    crit: &Criterion,
) -> Result<Vec<Discovery>> {
    if runs.is_empty() {
        return Err(Error::Invalid("no runs to discover from".into()));
    }
    let options = AeroOptions {
        method,
        ..AeroOptions::default()
    };
    let parts: Vec<Part> = runs
        .iter()
        .enumerate()
        .map(|(i, (run, rows))| prepare(i, db, run, rows, options, reduce, crit))
        .collect::<Result<_>>()?;
    // Where each run's samples start in the stacked series.
    let mut offsets = vec![0];
    for p in &parts {
        offsets.push(offsets.last().unwrap() + p.samples.len());
    }
    let n = *offsets.last().unwrap();
    // The nuisance columns of one run are zero on the others' samples, so projecting them
    // off the stacked series is projecting each run's off its own samples.
    let project = |w: &[f64; 6], series: &dyn Fn(&Part) -> &[[f64; 6]]| {
        let mut out = Vec::with_capacity(n);
        let mut coefs = Vec::with_capacity(parts.len());
        for p in &parts {
            let (v, d) = project_off(&p.nuisance, w, series(p));
            out.extend(v);
            coefs.push(d);
        }
        (out, coefs)
    };
    let raw: Vec<[f64; 6]> = parts.iter().flat_map(|p| p.raw.iter().copied()).collect();
    // Axis weights from the residual's scale (so each axis counts alike), and the tunnel
    // speed's nuisance parameters projected off everything (weights set again once they are).
    let weights = |r: &[[f64; 6]]| rms_per_axis(r).map(|x| 1.0 / x.max(1e-9).powi(2));
    let kn: usize = parts.iter().map(|p| p.nuisance.len()).sum();
    let mut w = weights(&raw);
    let (mut res, mut delta) = project(&w, &|p: &Part| &p.raw);
    if kn > 0 {
        w = weights(&res);
        (res, delta) = project(&w, &|p: &Part| &p.raw);
    }
    let all_axes = [0, 1, 2, 3, 4, 5];
    let rss0: f64 = res
        .iter()
        .map(|r| (0..6).map(|k| w[k] * r[k] * r[k]).sum::<f64>())
        .sum();
    let nobs = (6 * n) as f64;
    let mut ranking = Vec::new();
    let mut fits = Vec::new();
    for (ci, effect) in CATALOG.into_iter().enumerate() {
        let mut names = parts[0].candidates[ci].0.clone();
        // The regressors stacked over the runs, off the nuisance; `dcoef[j][run]`: column
        // j's nuisance coefficients in each run (for the joint pitot-error estimate).
        let (mut cols, mut dcoef): (Columns, Vec<Vec<Vec<f64>>>) = (0..names.len())
            .map(|j| project(&w, &|p: &Part| &p.candidates[ci].1[j]))
            .unzip();
        let (mut theta, mut rss1) = fit(&cols, &res, &w, &all_axes);
        if effect == "static_asymmetry" {
            // Stepwise: the offsets first; the alpha terms only if they are significant
            // in turn (a spin spans a narrow alpha band, which they would otherwise overfit).
            let offsets: Vec<usize> = (0..names.len())
                .filter(|j| names[*j].ends_with('0'))
                .collect();
            let c0: Columns = offsets.iter().map(|&j| cols[j].clone()).collect();
            let (t0, r0) = fit(&c0, &res, &w, &all_axes);
            let e1 = weighted_after(&res, &cols, &theta, &w);
            let (f, fcrit, _) = partial_f(
                r0,
                rss1,
                cols.len() - c0.len(),
                kn + c0.len(),
                &e1,
                &offsets,
                crit.significance,
            );
            if f <= fcrit {
                names = offsets.iter().map(|&j| names[j].clone()).collect();
                dcoef = offsets.iter().map(|&j| dcoef[j].clone()).collect();
                cols = c0;
                (theta, rss1) = (t0, r0);
            }
        }
        let p = names.len();
        let e1 = weighted_after(&res, &cols, &theta, &w);
        let (f, fcrit, neff) = partial_f(rss0, rss1, p, kn, &e1, &offsets, crit.significance);
        let reduction = (rss0 - rss1) / rss0.max(1e-300);
        let mut rejected = None;
        if effect == "tether" && f > fcrit {
            // One force must explain CX and Cm: fit each alone and compare.
            let (fx, _) = fit(&cols[..1], &res, &w, &[0]);
            let (fm, _) = fit(&cols[..1], &res, &w, &[4]);
            let mean = 0.5 * (fx[0] + fm[0]);
            if (fx[0] - fm[0]).abs() > crit.tether_consistency * mean.abs().max(1e-9) {
                rejected = Some(format!(
                    "CX implies a rearward force of {:.3} lb, Cm one of {:.3} lb: not one tether",
                    fx[0], fm[0]
                ));
            }
        }
        let parameters: Vec<(String, f64)> = names
            .iter()
            .zip(&theta)
            .map(|(name, t)| match effect {
                // Factors are fitted as (k - 1).
                "tether" | "static_asymmetry" | "ixz" => (name.clone(), *t),
                _ => (name.clone(), 1.0 + t),
            })
            .collect();
        ranking.push(Candidate {
            effect: effect.to_owned(),
            score: f,
            threshold: fcrit,
            effective_observations: neff,
            reduction,
            pse: rss1 / nobs + 2.0 * (rss0 / nobs) * p as f64 / neff,
            parameters: parameters.clone(),
            rejected,
        });
        fits.push((effect, cols, theta, dcoef));
    }
    // Ranked by predicted squared error, the selection measure.
    ranking.sort_by(|a, b| a.pse.total_cmp(&b.pse));
    // Among the effects that pass the F test and the floor, the lowest predicted squared
    // error: it weighs explained residual against parameters, so a many-parameter effect that
    // explains much beats a one-parameter effect that explains little.
    let best = ranking.iter().find(|c| c.accepted(crit));
    let strongest = ranking
        .iter()
        .filter(|c| c.rejected.is_none())
        .max_by(|a, b| (a.score / a.threshold).total_cmp(&(b.score / b.threshold)));
    let (effect, parameters, criterion_value, criterion_threshold) = match best {
        None => (
            "none".to_owned(),
            Vec::new(),
            strongest.map_or(0.0, |c| c.score),
            strongest.map_or(f64::INFINITY, |c| c.threshold),
        ),
        Some(c) => (c.effect.clone(), c.parameters.clone(), c.score, c.threshold),
    };
    let fitted = fits.iter().find(|(e, ..)| *e == effect);
    let correction: Vec<[f64; 6]> = match fitted {
        None => vec![[0.0; 6]; n],
        Some((_, cols, theta, _)) => (0..n)
            .map(|i| {
                [0, 1, 2, 3, 4, 5].map(|k| {
                    (0..theta.len())
                        .map(|j| theta[j] * cols[j][i][k])
                        .sum::<f64>()
                })
            })
            .collect(),
    };
    let get = |name: &str| {
        parameters
            .iter()
            .find(|(n, _)| n == name)
            .map_or(0.0, |x| x.1)
    };
    // The overlay of run `r` (an Ixz replaces the run's own, so it is the run's plus the fit).
    let overlay_of = |run: &Run| -> Effects {
        match effect.as_str() {
            "none" => Effects::default(),
            "tether" => Effects {
                tether: Some(Tether {
                    rearward_lb: get("rearward_lb"),
                    down_lb: get("down_lb"),
                    arm_ft: crit.tether_arm_ft,
                }),
                ..Default::default()
            },
            name if factor_overlay(name, 1.0).is_some() => {
                factor_overlay(name, get("factor")).expect("a factor effect")
            }
            "ixz" => Effects {
                ixz: Some(run.info.mass.ixz + get("ixz_slug_ft2")),
                ..Default::default()
            },
            _ => Effects {
                static_asymmetry: Some(StaticAsymmetry {
                    cy: [get("cy0"), get("cy1"), get("cy2")],
                    cl: [get("cl0"), get("cl1"), get("cl2")],
                    cn: [get("cn0"), get("cn1"), get("cn2")],
                }),
                ..Default::default()
            },
        }
    };
    let mut out = Vec::with_capacity(parts.len());
    for (r, part) in parts.iter().enumerate() {
        let span = offsets[r]..offsets[r + 1];
        let res_r = res[span.clone()].to_vec();
        let corr_r = correction[span].to_vec();
        let after: Vec<[f64; 6]> = res_r
            .iter()
            .zip(&corr_r)
            .map(|(x, c)| [0, 1, 2, 3, 4, 5].map(|k| x[k] - c[k]))
            .collect();
        let pitot_error_fps = if part.knot_times.is_empty() {
            Vec::new()
        } else {
            // Fitted jointly with the named effect (Frisch-Waugh-Lovell: the nuisance-only
            // estimate minus the effect's columns' nuisance coefficients times its
            // parameters). The last update's error is minus the sum of the others.
            let mut d = delta[r].clone();
            if let Some((_, _, theta, dcoef)) = fitted {
                for (t, dj) in theta.iter().zip(dcoef) {
                    for (x, c) in d.iter_mut().zip(&dj[r]) {
                        *x -= t * c;
                    }
                }
            }
            let last = -d.iter().sum::<f64>();
            part.knot_times
                .iter()
                .zip(d.iter().copied().chain([last]))
                .map(|(t, e)| (*t, e))
                .collect()
        };
        let overlay = overlay_of(runs[r].0);
        overlay.check_ixz(&runs[r].0.info.mass).map_err(|m| {
            Error::Invalid(format!(
                "run {} ({}): the fitted Ixz breaks its inertia tensor: {m}",
                r + 1,
                runs[r].0.info.name
            ))
        })?;
        out.push(Discovery {
            method,
            effect: effect.clone(),
            parameters: parameters.clone(),
            criterion_value,
            criterion_threshold,
            ranking: ranking.clone(),
            rms_before: rms_per_axis(&res_r),
            rms_after: rms_per_axis(&after),
            overlay,
            runs: runs.iter().map(|(run, _)| run.info.name.clone()).collect(),
            pitot_error_fps,
            samples: part.samples.iter().map(|s| s.r).collect(),
            residual_before: res_r,
            correction: corr_r,
        });
    }
    Ok(out)
}

/// Where the report of each run goes, refusing a run given twice (it would count twice):
/// `out` itself for one run; with several, one subdirectory of `out` per run named as its
/// run directory, with its position in front where two share a name; without `out`,
/// `RUN_DIR/discover`.
pub fn report_dirs(
    dirs: &[std::path::PathBuf],
    out: Option<&std::path::Path>,
) -> Result<Vec<std::path::PathBuf>> {
    let mut canon: Vec<std::path::PathBuf> = Vec::new();
    for dir in dirs {
        let c = dir
            .canonicalize()
            .map_err(|e| Error::Invalid(format!("{}: not a run directory: {e}", dir.display())))?;
        if let Some(i) = canon.iter().position(|x| *x == c) {
            return Err(Error::Invalid(format!(
                "{} and {} are the same run: give each run once",
                dirs[i].display(),
                dir.display()
            )));
        }
        canon.push(c);
    }
    let names: Vec<String> = canon
        .iter()
        .map(|c| {
            c.file_name()
                .map_or("run".into(), |n| n.to_string_lossy().into_owned())
        })
        .collect();
    Ok(dirs
        .iter()
        .enumerate()
        .map(|(i, dir)| match out {
            Some(o) if dirs.len() == 1 => o.to_path_buf(),
            Some(o) if names.iter().filter(|n| **n == names[i]).count() > 1 => {
                o.join(format!("{}-{}", i + 1, names[i]))
            }
            Some(o) => o.join(&names[i]),
            None => dir.join("discover"),
        })
        .collect())
}

/// Spin characteristics of the measured run over the second half of its reduced samples.
pub fn measured_spin(run: &Run, rows: &[Reduced]) -> crate::sim::spin::SpinCharacteristics {
    let b = run.info.geometry.b_ft;
    let t_end = rows.last().map_or(0.0, |r| r.t_s);
    let t0 = rows.first().map_or(0.0, |r| r.t_s);
    let mid = 0.5 * (t0 + t_end);
    let mut acc = crate::sim::spin::SpinAccumulator::new();
    for r in rows.iter().filter(|r| r.t_s >= mid) {
        let s = r.state();
        acc.push(crate::sim::spin::Sample {
            t: r.t_s,
            alpha_deg: r.alpha_deg,
            beta_deg: r.beta_deg,
            spin_rate_hat: crate::sim::run::spin_rate_hat(&s, b),
            v_fps: r.v_fps,
            vertical_rate: s.vertical_rate(),
        });
    }
    acc.finish(&crate::sim::spin::ModeThresholds::default())
}

/// Re-simulates the run from its first measured state (after the transient) with the
/// baseline model plus `effects`; statistics over the second half, as for the measurement;
/// the history at every step, its time counted from that state.
pub fn resimulate(
    db: &Database,
    run: &Run,
    rows: &[Reduced],
    method: Method,
    effects: &Effects,
    crit: &Criterion,
) -> Result<crate::sim::run::RunResult> {
    let first = rows
        .iter()
        .find(|r| r.t_s >= crit.skip_s)
        .ok_or_else(|| Error::Invalid("no samples after the transient".into()))?;
    let t_end = rows.last().map_or(first.t_s, |r| r.t_s);
    let mut spec = crate::sim::run::RunSpec::new(
        run.info.name.clone(),
        run.info.airframe(),
        run.info.controls,
        AeroOptions {
            method,
            ..AeroOptions::default()
        },
        crate::sim::initial::InitialCondition::Entry {
            alpha_deg: 0.0,
            v_fps: 1.0,
            heading_deg: 0.0,
        },
    );
    spec.duration_s = (t_end - first.t_s).max(1.0 / run.info.sample_rate_hz);
    spec.window_s = 0.5 * spec.duration_s;
    spec.dt_s = 1.0 / run.info.sample_rate_hz;
    spec.rho_slug_ft3 = run.info.air.rho_slug_ft3;
    spec.effects = effects.clone();
    let model = spec.aero_model(db)?;
    Ok(crate::sim::run::simulate_from(
        &model,
        &spec,
        first.state(),
        1,
    ))
}

/// What a written report says, in numbers.
#[derive(Debug, Clone)]
pub struct Report {
    /// The files written.
    pub files: Vec<std::path::PathBuf>,
    /// `match` RMS per axis (CL CD CY Cl Cm Cn) without and with the overlay.
    pub match_before: [f64; 6],
    pub match_after: [f64; 6],
    /// The measured spin, and the model's from the same state without and with the effect.
    pub spin_measured: crate::sim::spin::SpinCharacteristics,
    pub spin_before: crate::sim::spin::SpinCharacteristics,
    pub spin_after: crate::sim::spin::SpinCharacteristics,
}

/// Writes `report.json`, `report.md`, `effects.toml` and the plots into `dir`.
pub fn write_report(
    dir: &std::path::Path,
    db: &Database,
    run: &Run,
    rows: &[Reduced],
    d: &Discovery,
    reduce: &ReduceOptions,
    crit: &Criterion,
) -> Result<Report> {
    use crate::identify::matching::wind_axes;
    use crate::model::coeffs::WIND as AXES;
    use crate::output::write_atomic;
    use std::fmt::Write as _;
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    // Residuals in the axes the thesis matched (CL, CD, CY, Cl, Cm, Cn).
    let wind_rms = |corr: bool| -> [f64; 6] {
        let n = d.samples.len().max(1) as f64;
        let mut s = [0.0; 6];
        for (i, r) in d.samples.iter().enumerate() {
            let mut e = d.residual_before[i];
            if corr {
                for k in 0..6 {
                    e[k] -= d.correction[i][k];
                }
            }
            let w = wind_axes(&e, r.alpha_deg);
            for k in 0..6 {
                s[k] += w[k] * w[k];
            }
        }
        s.map(|x| (x / n).sqrt())
    };
    let (before, after) = (wind_rms(false), wind_rms(true));
    // `match` again, on every sample after the transient, with the overlay as written.
    let options = AeroOptions {
        method: d.method,
        ..AeroOptions::default()
    };
    let match_rms = |e: &Effects| {
        crate::identify::matching::rms_with_effects(db, run, rows, options, e, reduce, crit.skip_s)
    };
    let (match_before, match_after) = (match_rms(&Effects::default())?, match_rms(&d.overlay)?);
    let spin_before = resimulate(db, run, rows, d.method, &Effects::default(), crit)?;
    let spin_after = resimulate(db, run, rows, d.method, &d.overlay, crit)?;
    let spin_measured = measured_spin(run, rows);
    let axes_obj = |v: &[f64; 6]| -> serde_json::Value {
        AXES.iter()
            .zip(v)
            .map(|(k, x)| (k.to_string(), serde_json::json!(x)))
            .collect::<serde_json::Map<_, _>>()
            .into()
    };
    let params: serde_json::Map<String, serde_json::Value> = d
        .parameters
        .iter()
        .map(|(k, v)| (k.clone(), serde_json::json!(v)))
        .collect();
    let report = serde_json::json!({
        "run": run.info.name,
        "method": d.method.name(),
        "effect": d.effect,
        "parameters": params,
        "criterion": {
            "name": format!("partial F of the effect against the baseline (model and regressors through the reduction's low-pass), six body axes weighted by their residual RMS, samples at {:.0} Hz, degrees of freedom from the effective observations; significant when F exceeds the F distribution's {} quantile; named: of the significant effects removing more than {:.0}% of the weighted residual, the lowest predicted squared error", run.info.sample_rate_hz / crit.decimation(run.info.sample_rate_hz) as f64, 1.0 - crit.significance, 100.0 * crit.min_reduction),
            "value": d.criterion_value,
            "threshold": d.criterion_threshold,
        },
        "ranking": d.ranking.iter().map(|c| serde_json::json!({
            "effect": c.effect, "score": c.score, "threshold": c.threshold,
            "effective_observations": c.effective_observations, "reduction": c.reduction,
            "pse": c.pse, "parameters": c.parameters.iter().map(|(k, v)| (k.clone(), serde_json::json!(v))).collect::<serde_json::Map<_, _>>(),
            "rejected": c.rejected,
        })).collect::<Vec<_>>(),
        "rms_before": axes_obj(&match_before),
        "rms_after": axes_obj(&match_after),
        "fit_rms_before": axes_obj(&before),
        "fit_rms_after": axes_obj(&after),
        "spin_before": spin_before.characteristics,
        "spin_after": spin_after.characteristics,
        "spin_measured": spin_measured,
        "overlay": d.overlay,
        "runs_fitted_together": d.runs,
        "pitot_error_fps": d.pitot_error_fps.iter().map(|(t, e)| serde_json::json!({"t_s": t, "error": e})).collect::<Vec<_>>(),
    });
    let mut written = Vec::new();
    let p = dir.join("report.json");
    let text = serde_json::to_string_pretty(&report).expect("plain data");
    write_atomic(&p, |w| w.write_all(text.as_bytes()))?;
    written.push(p);
    let p = dir.join("effects.toml");
    let text = format!(
        "# Effects overlay found by `spinx discover` on {} (use with --effects)\n{}",
        run.info.name,
        toml::to_string(&d.overlay).map_err(|e| Error::Invalid(e.to_string()))?
    );
    write_atomic(&p, |w| w.write_all(text.as_bytes()))?;
    written.push(p);
    // Plots: measured against the model before and after.
    let wind_model = |corr: bool| -> Vec<[f64; 6]> {
        d.samples
            .iter()
            .enumerate()
            .map(|(i, r)| {
                let m = r.coeffs();
                let mut c = [0, 1, 2, 3, 4, 5].map(|k| m[k] - d.residual_before[i][k]);
                if corr {
                    for k in 0..6 {
                        c[k] += d.correction[i][k];
                    }
                }
                wind_axes(&c, r.alpha_deg)
            })
            .collect()
    };
    // The first ten seconds after the transient: a whole run is too dense to read.
    let window: Vec<usize> = (0..d.samples.len())
        .filter(|&i| d.samples[i].t_s < d.samples[0].t_s + PLOT_WINDOW_S)
        .collect();
    for (file, corr, label) in [
        ("before.png", false, "model"),
        ("after.png", true, "model + effect"),
    ] {
        let p = dir.join(file);
        let model = wind_model(corr);
        crate::identify::matching::plot_histories(
            &p,
            &format!(
                "{}: measured and {label} ({}), first {PLOT_WINDOW_S:.0} s after the transient",
                run.info.name,
                d.method.label()
            ),
            &window.iter().map(|&i| d.samples[i]).collect::<Vec<_>>(),
            &window.iter().map(|&i| model[i]).collect::<Vec<_>>(),
            label,
        )?;
        written.push(p);
    }
    // The spins: measured, and re-simulated from the same state without and with the effect.
    {
        use crate::plot::{Panel, Series};
        let b = run.info.geometry.b_ft;
        // The re-simulations start at the first state after the transient.
        let t_first = rows
            .iter()
            .find(|r| r.t_s >= crit.skip_s)
            .map_or(0.0, |r| r.t_s);
        let measured: Vec<(f64, [f64; 3])> = rows
            .iter()
            .filter(|r| r.t_s >= t_first)
            .step_by(3)
            .map(|r| {
                let om = crate::sim::run::spin_rate_hat(&r.state(), b);
                (r.t_s, [r.alpha_deg, om, r.v_fps])
            })
            .collect();
        let simulated = |res: &crate::sim::run::RunResult| -> Vec<(f64, [f64; 3])> {
            res.history
                .iter()
                .step_by(3)
                .map(|h| {
                    (
                        t_first + h.t_s,
                        [h.alpha_deg, h.spin_rate_hat, h.airspeed_fps],
                    )
                })
                .collect()
        };
        let lines = [
            ("measured", BLACK_RGB, measured),
            ("model", BLUE_RGB, simulated(&spin_before)),
            ("model + effect", RED_RGB, simulated(&spin_after)),
        ];
        let panels: Vec<Panel> = ["alpha, deg", "Omega b/2V", "V, ft/s"]
            .iter()
            .enumerate()
            .map(|(k, ylabel)| Panel {
                ylabel: (*ylabel).to_owned(),
                series: lines
                    .iter()
                    .map(|(label, color, pts)| Series {
                        label: (*label).to_owned(),
                        color: *color,
                        points: pts.iter().map(|(t, v)| (*t, v[k])).collect(),
                    })
                    .collect(),
            })
            .collect();
        let p = dir.join("spin.png");
        crate::plot::time_panels(
            &p,
            &format!(
                "{}: the measured spin, and the model's from the same state",
                run.info.name
            ),
            &panels,
            (1200, 800),
        )?;
        written.push(p);
    }
    let mut md = String::new();
    let _ = writeln!(md, "# Discovery on {}\n", run.info.name);
    if d.runs.len() > 1 {
        let _ = writeln!(
            md,
            "Fitted together with the other runs ({}): the effect, its parameters, the \
             criterion and the ranking are theirs jointly; the RMS values, pitot errors, spins \
             and plots are this run's.\n",
            d.runs.join(", ")
        );
    }
    let _ = writeln!(
        md,
        "Baseline: the model with {} blending. Missing effect: **{}**{}.\n",
        d.method.label(),
        d.effect,
        if d.parameters.is_empty() {
            String::new()
        } else {
            format!(" ({})", format_parameters(&d.parameters))
        }
    );
    let _ = writeln!(
        md,
        "Criterion: partial F against the baseline at significance {} (critical value {:.1}), value {:.1}; \
         of the significant effects removing more than {:.0}% of the residual, the lowest \
         predicted squared error (PSE) is named.\n",
        crit.significance,
        d.criterion_threshold,
        d.criterion_value,
        100.0 * crit.min_reduction
    );
    if let Some(rms) = d.pitot_error_rms_fps() {
        let _ = writeln!(
            md,
            "The pitot record's error was estimated at {} updates with every candidate (about \
             their mean): RMS {rms:.2} ft/s. The RMS values below are those left after it.\n",
            d.pitot_error_fps.len()
        );
    }
    let _ = writeln!(
        md,
        "| effect | F | critical F | share of residual removed | PSE | note |\n|---|---|---|---|---|---|"
    );
    for c in &d.ranking {
        let _ = writeln!(
            md,
            "| {} | {:.1} | {:.1} | {:.0}% | {:.4} | {} |",
            c.effect,
            c.score,
            c.threshold,
            100.0 * c.reduction,
            c.pse,
            c.rejected.clone().unwrap_or_default()
        );
    }
    let _ = writeln!(
        md,
        "\nRMS of measured minus model: `match` on every sample after the transient, without and \
         with the overlay written to effects.toml; and in the fit ({:.0} Hz samples, the pitot \
         record's errors estimated).\n\n\
         | axis | match before | match after | fit before | fit after |\n|---|---|---|---|---|",
        run.info.sample_rate_hz / crit.decimation(run.info.sample_rate_hz) as f64
    );
    for k in 0..6 {
        let _ = writeln!(
            md,
            "| {} | {:.4} | {:.4} | {:.4} | {:.4} |",
            AXES[k], match_before[k], match_after[k], before[k], after[k]
        );
    }
    let f = |c: &crate::sim::spin::SpinCharacteristics| {
        format!(
            "{} | {} | {} | {} | {}",
            c.mode.name(),
            c.mean_alpha_deg.map_or("-".into(), |v| format!("{v:.1}")),
            c.mean_beta_deg.map_or("-".into(), |v| format!("{v:.1}")),
            c.mean_spin_rate_hat
                .map_or("-".into(), |v| format!("{v:.3}")),
            c.mean_v_fps.map_or("-".into(), |v| format!("{v:.1}"))
        )
    };
    let _ = writeln!(
        md,
        "\n| spin | mode | alpha | beta | Omega b/2V | V fps |\n|---|---|---|---|---|---|"
    );
    let _ = writeln!(md, "| measured | {} |", f(&spin_measured));
    let _ = writeln!(md, "| model | {} |", f(&spin_before.characteristics));
    let _ = writeln!(
        md,
        "| model + effect | {} |",
        f(&spin_after.characteristics)
    );
    let _ = writeln!(
        md,
        "\n![spin](spin.png)\n\n![before](before.png)\n\n![after](after.png)"
    );
    let p = dir.join("report.md");
    write_atomic(&p, |w| w.write_all(md.as_bytes()))?;
    written.push(p);
    Ok(Report {
        files: written,
        match_before,
        match_after,
        spin_measured,
        spin_before: spin_before.characteristics,
        spin_after: spin_after.characteristics,
    })
}
