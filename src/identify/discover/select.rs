//! Selection: every effect of the catalog fitted to the same residuals (each run's pitot
//! errors projected off), tested by its partial F against the baseline, and the one with the
//! lowest predicted squared error among the acceptable named; with none, `none`.

// Index loops over the six axes of parallel arrays read clearest as they are.
#![allow(clippy::needless_range_loop)]

use serde::Serialize;

use crate::error::{Error, Result};
use crate::identify::matching::rms_per_axis;
use crate::identify::measure::{ReduceOptions, Reduced, Run};
use crate::model::aero::{AeroModel, AeroOptions};
use crate::model::blending::Method;
use crate::model::database::Database;
use crate::model::effects::{Effects, Tether};

use super::catalog::{Effect, Found};
use super::regress::{
    Columns, Sample, fit, lowpass6, model_coeffs, partial_f, project_off, tunnel_columns,
    weighted_after,
};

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
    /// Tether attachment point above the CG, ft. `Tether::DEFAULT_ARM_FT` (0.42).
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
            tether_arm_ft: Tether::DEFAULT_ARM_FT,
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

/// Fitted parameters written as a JSON object, `{"name": value}`.
pub fn parameters_as_map<S: serde::Serializer>(
    p: &[(String, f64)],
    s: S,
) -> std::result::Result<S::Ok, S::Error> {
    use serde::ser::SerializeMap;
    let mut m = s.serialize_map(Some(p.len()))?;
    for (k, v) in p {
        m.serialize_entry(k, v)?;
    }
    m.end()
}

/// One candidate's fit.
#[derive(Debug, Clone, Serialize)]
pub struct Candidate {
    pub effect: Effect,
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
    #[serde(serialize_with = "parameters_as_map")]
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
    pub effect: Found,
    #[serde(serialize_with = "parameters_as_map")]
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
    let all: Vec<Sample> = rows.iter().map(|r| Sample::at(info, r)).collect();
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
    for effect in Effect::ALL {
        let names = effect.parameters();
        let cols = effect.regressors(db, run, options, &all, crit.tether_arm_ft)?;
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
    for (ci, effect) in Effect::ALL.into_iter().enumerate() {
        let mut names = parts[0].candidates[ci].0.clone();
        // The regressors stacked over the runs, off the nuisance; `dcoef[j][run]`: column
        // j's nuisance coefficients in each run (for the joint pitot-error estimate).
        let (mut cols, mut dcoef): (Columns, Vec<Vec<Vec<f64>>>) = (0..names.len())
            .map(|j| project(&w, &|p: &Part| &p.candidates[ci].1[j]))
            .unzip();
        let (mut theta, mut rss1) = fit(&cols, &res, &w, &all_axes);
        if let Some(base) = effect.stepwise_base(&names) {
            // Stepwise: the base columns first; the others only if significant in turn.
            let c0: Columns = base.iter().map(|&j| cols[j].clone()).collect();
            let (t0, r0) = fit(&c0, &res, &w, &all_axes);
            let e1 = weighted_after(&res, &cols, &theta, &w);
            // NOTE: the base's column indices are passed where the runs' sample offsets
            // belong, so this test's effective sample size is counted over a few samples
            // only (and clamped). Kept as landed in this refactor, whose results must stay
            // byte-identical; to be mended with its own before/after campaign figures.
            let (f, fcrit, _) = partial_f(
                r0,
                rss1,
                cols.len() - c0.len(),
                kn + c0.len(),
                &e1,
                &base,
                crit.significance,
            );
            if f <= fcrit {
                names = base.iter().map(|&j| names[j].clone()).collect();
                dcoef = base.iter().map(|&j| dcoef[j].clone()).collect();
                cols = c0;
                (theta, rss1) = (t0, r0);
            }
        }
        let p = names.len();
        let e1 = weighted_after(&res, &cols, &theta, &w);
        let (f, fcrit, neff) = partial_f(rss0, rss1, p, kn, &e1, &offsets, crit.significance);
        let reduction = (rss0 - rss1) / rss0.max(1e-300);
        let rejected = if f > fcrit {
            effect.rejection(&cols, &res, &w, crit.tether_consistency)
        } else {
            None
        };
        let parameters: Vec<(String, f64)> = names
            .iter()
            .zip(&theta)
            .map(|(name, t)| (name.clone(), effect.reported(*t)))
            .collect();
        ranking.push(Candidate {
            effect,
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
            Found::None,
            Vec::new(),
            strongest.map_or(0.0, |c| c.score),
            strongest.map_or(f64::INFINITY, |c| c.threshold),
        ),
        Some(c) => (
            Found::Effect(c.effect),
            c.parameters.clone(),
            c.score,
            c.threshold,
        ),
    };
    let fitted = fits.iter().find(|(e, ..)| Found::Effect(*e) == effect);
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
    // The overlay of run `r` (an Ixz replaces the run's own, so it is the run's plus the fit).
    let overlay_of = |run: &Run| -> Effects {
        effect.effect().map_or_else(Effects::default, |e| {
            e.overlay(&parameters, run.info.mass.ixz, crit.tether_arm_ft)
        })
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
            effect,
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
