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
    Columns, Sample, bootstrap_se, correction, fit, lowpass6, model_coeffs, partial_f, project_off,
    residual_after, residual_over_noise, standard_errors, tunnel_columns, weighted_after,
};
use super::verdict::{RunnerUp, SecondEffect, Verdict, named_as_map, separating_run};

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
    /// Significance level of the test that the named effect explains more than the runner-up
    /// (the partial F of its columns added to the runner-up's: the encompassing test of
    /// non-nested models); not significant: `ambiguous`. 0.01.
    pub ambiguity_significance: f64,
    /// ... or when the two corrections correlate at least this much over the run (either
    /// sign). 0.75 (on the seeded campaign a loss of rudder power and a yaw asymmetry
    /// correlate at 0.78-0.98 in one steady spin, one elevator draw's runner-up at 0.76, every
    /// other pair below 0.55).
    pub ambiguity_correlation: f64,
    /// After the fit, a slow residual above this many times what the noise leaves in it
    /// (`regress::residual_over_noise`, over one second) is `unexplained`. 0.6 (noise alone
    /// gives 0.1-0.3 on the seeded campaign; gusts of 3 ft/s over 2 s, which no catalog effect
    /// holds, give 0.8).
    pub unexplained_ratio: f64,
    /// Refits of the residual bootstrap that checks the named effect's standard errors. 200.
    pub bootstrap_draws: usize,
    /// Refits of the named effects with axis weights from the residual they leave (the noise
    /// of each axis; `refit_noise_weighted`), for their parameters and standard errors. 2 (a
    /// third moves them by less than 0.1% of their standard errors on 20 drawn runs of five
    /// effects).
    pub noise_weight_refits: usize,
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
            ambiguity_significance: 0.01,
            ambiguity_correlation: 0.75,
            unexplained_ratio: 0.6,
            bootstrap_draws: 200,
            noise_weight_refits: 2,
        }
    }
}

impl Criterion {
    /// Every how many samples of a run at `rate_hz` the fit takes one.
    pub fn decimation(&self, rate_hz: f64) -> usize {
        ((rate_hz / self.sample_hz).round() as usize).max(1)
    }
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
    #[serde(serialize_with = "named_as_map")]
    pub parameters: Vec<(String, f64)>,
    /// Standard errors of the parameters: the weighted fit's residual variance over its
    /// effective degrees of freedom (effective observations less parameters) times
    /// (X' W X)^-1.
    #[serde(serialize_with = "named_as_map")]
    pub parameters_se: Vec<(String, f64)>,
    /// 95% intervals: the parameter -/+ Student's t (those degrees of freedom) times its
    /// standard error.
    #[serde(serialize_with = "named_as_map")]
    pub parameters_ci95: Vec<(String, [f64; 2])>,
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
    /// The best candidate (`none` when none is significant).
    pub effect: Found,
    pub verdict: Verdict,
    #[serde(serialize_with = "named_as_map")]
    pub parameters: Vec<(String, f64)>,
    /// The named effect's standard errors and 95% intervals (see [`Candidate`]).
    #[serde(serialize_with = "named_as_map")]
    pub parameters_se: Vec<(String, f64)>,
    #[serde(serialize_with = "named_as_map")]
    pub parameters_ci95: Vec<(String, [f64; 2])>,
    /// The same standard errors from a moving-block residual bootstrap: the check.
    #[serde(serialize_with = "named_as_map")]
    pub parameters_se_bootstrap: Vec<(String, f64)>,
    pub runner_up: Option<RunnerUp>,
    /// With `ambiguous`: the effects it cannot tell apart, the named one first.
    pub ambiguous_with: Vec<String>,
    /// With `ambiguous`: the run that would tell them apart.
    pub separating_run: Option<String>,
    /// The encompassing test: F of the named effect's columns added to the runner-up's, and
    /// its critical value at `Criterion::ambiguity_significance`.
    pub ambiguity_f: Option<[f64; 2]>,
    /// The correlation of the named effect's correction with the runner-up's over the run
    /// (when the runner-up is acceptable on its own).
    pub runner_up_correlation: Option<f64>,
    /// The slow part of the weighted residual after the fit over what the noise leaves in it
    /// (`regress::residual_over_noise`).
    pub residual_over_noise: f64,
    /// A second effect named after the first (stepwise), when the data hold two.
    pub second_effect: Option<SecondEffect>,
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
    let project =
        |w: &[f64; 6], series: &dyn Fn(&Part) -> &[[f64; 6]]| project_stacked(&parts, w, series);
    let raw: Vec<[f64; 6]> = parts.iter().flat_map(|p| p.raw.iter().copied()).collect();
    // Axis weights from the residual's scale (so each axis counts alike), and the tunnel
    // speed's nuisance parameters projected off everything (weights set again once they are).
    let kn: usize = parts.iter().map(|p| p.nuisance.len()).sum();
    let mut w = axis_weights(&raw);
    let (mut res, mut delta) = project(&w, &|p: &Part| &p.raw);
    if kn > 0 {
        w = axis_weights(&res);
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
    // Each candidate's weighted residual sum of squares alone (as `fits`, by catalog order).
    let mut single_rss: Vec<f64> = Vec::new();
    for (ci, effect) in Effect::ALL.into_iter().enumerate() {
        let names = parts[0].candidates[ci].0.clone();
        // The regressors stacked over the runs, off the nuisance; `dcoef[j][run]`: column
        // j's nuisance coefficients in each run (for the joint pitot-error estimate).
        let (cols, dcoef): (Columns, Vec<Vec<Vec<f64>>>) = (0..names.len())
            .map(|j| project(&w, &|p: &Part| &p.candidates[ci].1[j]))
            .unzip();
        let (theta, rss1) = fit(&cols, &res, &w, &all_axes);
        let p = names.len();
        let e1 = weighted_after(&res, &cols, &theta, &w);
        let (f, fcrit, neff) = partial_f(rss0, rss1, p, kn, &e1, &offsets, crit.significance);
        let reduction = (rss0 - rss1) / rss0.max(1e-300);
        // Standard errors: the residual variance over the effective degrees of freedom
        // times (X' W X)^-1 (the factors' reported value is 1 + theta: the same error).
        let (se, t975) = standard_errors(&cols, &w, rss1, neff, kn);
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
            parameters_se: names.iter().cloned().zip(se.iter().copied()).collect(),
            parameters_ci95: parameters
                .iter()
                .zip(&se)
                .map(|((n, v), e)| (n.clone(), [v - t975 * e, v + t975 * e]))
                .collect(),
            parameters: parameters.clone(),
            rejected,
        });
        fits.push((effect, cols, theta, dcoef));
        single_rss.push(rss1);
    }
    // Ranked by predicted squared error, the selection measure.
    ranking.sort_by(|a, b| a.pse.total_cmp(&b.pse));
    // Among the effects that pass the F test and the floor, the lowest predicted squared
    // error: it weighs explained residual against parameters, so a many-parameter effect that
    // explains much beats a one-parameter effect that explains little.
    let mut best = ranking.iter().find(|c| c.accepted(crit));
    let strongest = ranking
        .iter()
        .filter(|c| c.rejected.is_none())
        .max_by(|a, b| (a.score / a.threshold).total_cmp(&(b.score / b.threshold)));
    let (mut effect, mut parameters, mut criterion_value, mut criterion_threshold) = match best {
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
    // How sure: the runner-up, whether the named effect is significantly better than it, how
    // far the residual left stands above the noise, and a bootstrap of the standard errors.
    let runner = ranking
        .iter()
        .find(|c| c.rejected.is_none() && Found::Effect(c.effect) != effect);
    let mut runner_up = runner.map(|c| RunnerUp {
        effect: c.effect,
        f: c.score,
        pse: c.pse,
        share: c.reduction,
    });
    // An effect's fit alone, and its residual sum of squares.
    let fit_of = |e: Effect| {
        let i = fits
            .iter()
            .position(|(x, ..)| *x == e)
            .expect("every effect fitted");
        (&fits[i], single_rss[i])
    };
    // Columns `more` added to the fit of `base` (whose residual sum of squares is
    // `rss_base`): the joint columns, parameters and residual sum of squares, and the partial F
    // of `more` with its critical value at `significance`.
    let add_columns = |base: &Columns, rss_base: f64, more: &Columns, significance: f64| {
        let union: Columns = base.iter().chain(more.iter()).cloned().collect();
        let (theta, rss_u) = fit(&union, &res, &w, &all_axes);
        let e_u = weighted_after(&res, &union, &theta, &w);
        let (f, fc, _) = partial_f(
            rss_base,
            rss_u,
            more.len(),
            kn + base.len(),
            &e_u,
            &offsets,
            significance,
        );
        (union, theta, rss_u, f, fc)
    };
    let mut ambiguity_f = None;
    if let (Some(b), Some(r)) = (best, runner)
        && r.accepted(crit)
    {
        // The encompassing test: do the named effect's columns add significantly to the
        // runner-up's?
        let ((_, bc, ..), _) = fit_of(b.effect);
        let ((_, rc, ..), rss_r) = fit_of(r.effect);
        let (.., f, fc) = add_columns(rc, rss_r, bc, crit.ambiguity_significance);
        ambiguity_f = Some([f, fc]);
    }
    // How alike the named effect's correction and the runner-up's are over this run: near 1,
    // the run cannot tell them apart however significant the encompassing test says the
    // difference is (a residual the two share a part of is split between them by the noise).
    let runner_up_correlation = match (best, runner) {
        (Some(b), Some(r)) if r.accepted(crit) => {
            Some(correlation(n, fit_of(b.effect).0, fit_of(r.effect).0))
        }
        _ => None,
    };
    let ambiguous = ambiguity_f.is_some_and(|[f, fc]| f <= fc)
        || runner_up_correlation.is_some_and(|c| c.abs() >= crit.ambiguity_correlation);
    // Stepwise, a second effect after the first: the one whose columns, added to the
    // first's, pass the same F test and remove more than the same share of the baseline's
    // residual (and are not rejected on what the first leaves). The joint fit then stands for
    // both: its parameters, correction, pitot errors and standard errors.
    type Fit = (Effect, Columns, Vec<f64>, Vec<Vec<Vec<f64>>>);
    let mut joint: Option<Fit> = fitted.cloned();
    let mut second_effect: Option<SecondEffect> = None;
    if let (Some(b), Some((_, bc, bt, bd)), false) = (best, fitted, ambiguous) {
        let rss_b = fit_of(b.effect).1;
        let res_b = residual_after(&res, bc, bt);
        let mut pick: Option<(f64, &Candidate, Fit, [f64; 3])> = None;
        for c in ranking
            .iter()
            .filter(|c| c.effect != b.effect && c.rejected.is_none())
        {
            let ((_, cc, _, cd), _) = fit_of(c.effect);
            let (union, tu, rss_u, f, fc) = add_columns(bc, rss_b, cc, crit.significance);
            let share = (rss_b - rss_u) / rss0.max(1e-300);
            let clean = c
                .effect
                .rejection(cc, &res_b, &w, crit.tether_consistency)
                .is_none();
            if f > fc
                && share > crit.min_reduction
                && clean
                && pick.as_ref().is_none_or(|p| rss_u < p.0)
            {
                let dd = bd.iter().chain(cd.iter()).cloned().collect();
                pick = Some((rss_u, c, (b.effect, union, tu, dd), [f, fc, share]));
            }
        }
        // Two effects, then: the best pair of all (the lowest joint PSE), which need not hold
        // the best single effect (one effect alone can absorb parts of two), its second
        // member tested as above. When no effect passes as a second to the best, the pairs
        // that hold the best are tried all the same: an effect rejected alone (a tether whose
        // CX and Cm disagree because another effect is in them) may be clean beside it. (A
        // pair without the best, tried then, can split one effect between two: a static
        // asymmetry and a rate damping took an aileron's roll on the campaign.)
        let cands: Vec<&Candidate> = ranking.iter().collect();
        let after = |cols: &Columns, theta: &[f64]| residual_after(&res, cols, theta);
        let sigma2 = rss0 / nobs;
        let pse_of = |rss: f64, p: usize, neff: f64| rss / nobs + 2.0 * sigma2 * p as f64 / neff;
        let neff = b.effective_observations;
        let mut top = pick.map(|(rss_pick, c, fit_pick, stats)| {
            (
                pse_of(rss_pick, fit_pick.1.len(), neff),
                b,
                c,
                fit_pick,
                stats,
            )
        });
        // A pair must predict better than the stepwise pair, or with none, than the best
        // effect alone.
        let stepwise_found = top.is_some();
        let mut bar = top.as_ref().map_or(b.pse, |t| t.0);
        for (i, x) in cands.iter().enumerate() {
            for y in &cands[i + 1..] {
                if !stepwise_found && x.effect != b.effect && y.effect != b.effect {
                    continue;
                }
                let ((_, xc, _, xd), rss_x) = fit_of(x.effect);
                let ((_, yc, _, yd), rss_y) = fit_of(y.effect);
                // The second member (the one ranked lower alone) must add significantly, and
                // the first must add to it as well: each member significant beside the other.
                let (union, tu, rss_u, f, fc) = add_columns(xc, rss_x, yc, crit.significance);
                let pse = pse_of(rss_u, union.len(), neff);
                if pse >= bar {
                    continue;
                }
                let (.., f_x, fc_x) = add_columns(yc, rss_y, xc, crit.significance);
                if f_x <= fc_x {
                    continue;
                }
                let share = (rss_x - rss_u) / rss0.max(1e-300);
                // Each member clean on what the other leaves (its part of the joint fit taken
                // off).
                let px = xc.len();
                let clean = x
                    .effect
                    .rejection(xc, &after(yc, &tu[px..]), &w, crit.tether_consistency)
                    .is_none()
                    && y.effect
                        .rejection(yc, &after(xc, &tu[..px]), &w, crit.tether_consistency)
                        .is_none();
                // A member rejected alone, admitted beside the other, must owe its place to
                // what its rejection test checks: a tether significant by its down force alone
                // (a CZ discrepancy, which a tunnel-speed error makes too) with no rearward
                // pull is no tether the data can confirm.
                let checked = |m: &Candidate, start: usize| {
                    m.rejected.is_none()
                        || m.effect.checked_columns().iter().all(|&j| {
                            let others: Columns = (0..union.len())
                                .filter(|&i| i != start + j)
                                .map(|i| union[i].clone())
                                .collect();
                            let (_, rss_o) = fit(&others, &res, &w, &all_axes);
                            let e_u = weighted_after(&res, &union, &tu, &w);
                            let (fj, fcj, _) = partial_f(
                                rss_o,
                                rss_u,
                                1,
                                kn + others.len(),
                                &e_u,
                                &offsets,
                                crit.significance,
                            );
                            fj > fcj
                        })
                };
                let clean = clean && checked(x, 0) && checked(y, px);
                if f > fc
                    && share > crit.min_reduction
                    && x.score > x.threshold
                    && x.reduction > crit.min_reduction
                    && clean
                {
                    let dd = xd.iter().chain(yd.iter()).cloned().collect();
                    top = Some((pse, *x, *y, (x.effect, union, tu, dd), [f, fc, share]));
                    bar = pse;
                }
            }
        }
        let pick = top.map(|t| (t.1, t.2, t.3, t.4));
        if let Some((first, c, fit_u, [f, fc, share])) = pick {
            let p1 = first.parameters.len();
            if first.effect != b.effect {
                effect = Found::Effect(first.effect);
                best = Some(first);
                criterion_value = first.score;
                criterion_threshold = first.threshold;
            }
            parameters = first
                .parameters
                .iter()
                .zip(&fit_u.2[..p1])
                .map(|((name, _), t)| (name.clone(), first.effect.reported(*t)))
                .collect();
            second_effect = Some(SecondEffect {
                effect: c.effect,
                parameters: c
                    .parameters
                    .iter()
                    .zip(&fit_u.2[p1..])
                    .map(|((name, _), t)| (name.clone(), c.effect.reported(*t)))
                    .collect(),
                parameters_se: Vec::new(),
                f,
                threshold: fc,
                share,
            });
            joint = Some(fit_u);
        }
    }
    if let Some(s2) = &second_effect {
        // With two named, the runner-up is the next after both.
        runner_up = ranking
            .iter()
            .find(|c| {
                c.rejected.is_none() && Found::Effect(c.effect) != effect && c.effect != s2.effect
            })
            .map(|c| RunnerUp {
                effect: c.effect,
                f: c.score,
                pse: c.pse,
                share: c.reduction,
            });
    }
    let weighted_left = match &joint {
        Some((_, cols, theta, _)) => weighted_after(&res, cols, theta, &w),
        None => weighted_after(&res, &[], &[], &w),
    };
    // The slow part over one second of samples (under the selection's weights, which the
    // threshold was set with).
    let slow_samples = crit.sample_hz.round().max(2.0) as usize;
    let residual_over_noise = residual_over_noise(&weighted_left, &offsets, slow_samples);
    if let Some((first, _, theta, _)) = &joint {
        // The named parameters, fitted again with each axis weighted by the noise it carries.
        let named: Vec<Effect> = std::iter::once(*first)
            .chain(second_effect.as_ref().map(|s2| s2.effect))
            .collect();
        let after = residual_after(&res, &joint.as_ref().unwrap().1, theta);
        let r = refit_noise_weighted(&parts, &named, &after, crit.noise_weight_refits);
        let p1 = parameters.len();
        for (pv, t) in parameters.iter_mut().zip(&r.theta[..p1]) {
            pv.1 = first.reported(*t);
        }
        if let Some(s2) = second_effect.as_mut() {
            for (pv, t) in s2.parameters.iter_mut().zip(&r.theta[p1..]) {
                pv.1 = s2.effect.reported(*t);
            }
        }
        (w, res, delta) = (r.w, r.res, r.delta);
        joint = Some((*first, r.cols, r.theta, r.dcoef));
    }
    let fitted = joint.as_ref();
    let verdict = match effect {
        Found::Effect(_) if ambiguous => Verdict::Ambiguous,
        _ if residual_over_noise > crit.unexplained_ratio => Verdict::Unexplained,
        Found::Effect(_) => Verdict::Named,
        Found::None => Verdict::None,
    };
    let (ambiguous_with, separating_run) = match (ambiguous, best, runner) {
        (true, Some(b), Some(r)) => (
            vec![b.effect.name().to_owned(), r.effect.name().to_owned()],
            Some(separating_run(
                b.effect,
                r.effect,
                runner_up_correlation.unwrap_or(0.0),
            )),
        ),
        _ => (Vec::new(), None),
    };
    let (parameters_se, parameters_ci95, parameters_se_bootstrap) = match (best, fitted) {
        (Some(c), Some((_, cols, theta, _))) => {
            // Blocks as long as the residuals' correlation time, in samples.
            let block = ((nobs / c.effective_observations).round() as usize).clamp(1, 50);
            let boot = bootstrap_se(cols, &res, &w, theta, &offsets, block, crit.bootstrap_draws);
            let p1 = c.parameters.len();
            // From the (re)fit: its residual over its effective degrees of freedom.
            let e = weighted_after(&res, cols, theta, &w);
            let rss: f64 = e.iter().map(|x| x.iter().map(|v| v * v).sum::<f64>()).sum();
            let neff: f64 = offsets
                .windows(2)
                .map(|o| super::regress::effective_count(&e[o[0]..o[1]]))
                .sum();
            let (se, t975) = standard_errors(cols, &w, rss, neff, kn);
            if let Some(second) = second_effect.as_mut() {
                second.parameters_se = second
                    .parameters
                    .iter()
                    .map(|(n, _)| n.clone())
                    .zip(se[p1..].iter().copied())
                    .collect();
            }
            let ci = parameters
                .iter()
                .zip(&se[..p1])
                .map(|((n, v), e)| (n.clone(), [v - t975 * e, v + t975 * e]))
                .collect();
            let se = parameters
                .iter()
                .map(|(n, _)| n.clone())
                .zip(se[..p1].iter().copied())
                .collect();
            (
                se,
                ci,
                c.parameters
                    .iter()
                    .map(|(n, _)| n.clone())
                    .zip(boot)
                    .collect(),
            )
        }
        _ => (Vec::new(), Vec::new(), Vec::new()),
    };
    let correction: Vec<[f64; 6]> = match fitted {
        None => vec![[0.0; 6]; n],
        Some((_, cols, theta, _)) => correction(cols, theta, n),
    };
    // The overlay of run `r` (an Ixz replaces the run's own, so it is the run's plus the fit).
    let overlay_of = |run: &Run| -> Effects {
        let first = effect.effect().map_or_else(Effects::default, |e| {
            e.overlay(&parameters, run.info.mass.ixz, crit.tether_arm_ft)
        });
        match &second_effect {
            Some(s2) => first.merged(&s2.effect.overlay(
                &s2.parameters,
                run.info.mass.ixz,
                crit.tether_arm_ft,
            )),
            None => first,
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
            effect,
            verdict,
            parameters: parameters.clone(),
            parameters_se: parameters_se.clone(),
            parameters_ci95: parameters_ci95.clone(),
            parameters_se_bootstrap: parameters_se_bootstrap.clone(),
            runner_up: runner_up.clone(),
            ambiguous_with: ambiguous_with.clone(),
            separating_run: separating_run.clone(),
            ambiguity_f,
            runner_up_correlation,
            residual_over_noise,
            second_effect: second_effect.clone(),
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

/// Each run's `series` with its nuisance columns projected off, stacked: the nuisance
/// columns of one run are zero on the others' samples, so projecting them off the stacked
/// series is projecting each run's off its own samples. Returns the series and each run's
/// nuisance coefficients.
fn project_stacked(
    parts: &[Part],
    w: &[f64; 6],
    series: &dyn Fn(&Part) -> &[[f64; 6]],
) -> (Vec<[f64; 6]>, Vec<Vec<f64>>) {
    let mut out = Vec::new();
    let mut coefs = Vec::with_capacity(parts.len());
    for p in parts {
        let (v, d) = project_off(&p.nuisance, w, series(p));
        out.extend(v);
        coefs.push(d);
    }
    (out, coefs)
}

/// Axis weights that make each axis of `r` count alike: one over its mean square.
fn axis_weights(r: &[[f64; 6]]) -> [f64; 6] {
    rms_per_axis(r).map(|x| 1.0 / x.max(1e-9).powi(2))
}

/// The named effects fitted again under noise weights.
struct Refit {
    w: [f64; 6],
    /// The residuals, the columns and each run's nuisance coefficients, off the nuisance
    /// under `w`.
    res: Vec<[f64; 6]>,
    delta: Vec<Vec<f64>>,
    cols: Columns,
    dcoef: Vec<Vec<Vec<f64>>>,
    theta: Vec<f64>,
}

/// The `named` effects' columns fitted again with each axis weighted by the noise it carries: the weights from the
/// residual the fit leaves (`left`, then each refit's, `refits` times) instead of the
/// residual before it, in which the effect's own discrepancy inflates the scale of the axes
/// it acts on and so cuts their weight (feasible generalized least squares). The selection
/// keeps the first weights, under which every candidate was compared alike.
fn refit_noise_weighted(
    parts: &[Part],
    named: &[Effect],
    left: &[[f64; 6]],
    refits: usize,
) -> Refit {
    let mut w = axis_weights(left);
    let mut out = None;
    for _ in 0..refits.max(1) {
        let (res, delta) = project_stacked(parts, &w, &|p: &Part| &p.raw);
        let (cols, dcoef): (Columns, Vec<Vec<Vec<f64>>>) = named
            .iter()
            .flat_map(|e| {
                let ci = Effect::ALL
                    .iter()
                    .position(|x| x == e)
                    .expect("a catalog effect");
                (0..parts[0].candidates[ci].1.len()).map(move |j| (ci, j))
            })
            .map(|(ci, j)| project_stacked(parts, &w, &|p: &Part| &p.candidates[ci].1[j]))
            .unzip();
        let (theta, _) = fit(&cols, &res, &w, &[0, 1, 2, 3, 4, 5]);
        let next = axis_weights(&residual_after(&res, &cols, &theta));
        out = Some(Refit {
            w,
            res,
            delta,
            cols,
            dcoef,
            theta,
        });
        w = next;
    }
    out.expect("at least one refit")
}

/// The correlation, over the fit's `n` samples, of the corrections two fitted effects make
/// (six axes, weighted): near 1, this run cannot tell them apart. The fits are (effect,
/// columns, parameters, ..).
fn correlation<T>(
    n: usize,
    a: &(Effect, Columns, Vec<f64>, T),
    b: &(Effect, Columns, Vec<f64>, T),
) -> f64 {
    let (x, y) = (correction(&a.1, &a.2, n), correction(&b.1, &b.2, n));
    let (mut ab, mut aa, mut bb) = (0.0, 0.0, 0.0);
    for (x, y) in x.iter().zip(&y) {
        for k in 0..6 {
            ab += x[k] * y[k];
            aa += x[k] * x[k];
            bb += y[k] * y[k];
        }
    }
    ab / (aa * bb).sqrt().max(1e-300)
}
