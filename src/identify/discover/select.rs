//! Selection: every effect of the catalog fitted to the same residuals (each run's pitot
//! errors projected off), tested by its partial F against the baseline, and the one with the
//! lowest predicted squared error among the acceptable named; with none, `none`.

// Index loops over the six axes of parallel arrays read clearest as they are.
#![allow(clippy::needless_range_loop)]

use serde::Serialize;

use crate::error::{Error, Result};
use crate::identify::matching::rms_per_axis;
use crate::identify::measure::{ReduceOptions, Reduced, Run};
use crate::model::aero::AeroOptions;
use crate::model::blending::Method;
use crate::model::database::Database;
use crate::model::effects::Effects;

use super::catalog::{Effect, Found};
pub use super::criterion::{Candidate, Criterion};
use super::regress::{
    bootstrap_se, correction, effective_count_runs, residual_over_noise, standard_errors,
    weighted_after,
};
use super::second::two_effects;
use super::stack::{
    Fit, Fitting, Part, correlation, pitot_errors, prepare, steady_sd, steady_tunnel_shift,
};
use super::verdict::{RunnerUp, SecondEffect, Verdict, named_as_map, separating_run};

impl Discovery {
    /// RMS of the estimated pitot errors, ft/s (None when they were not estimated).
    pub fn pitot_error_rms_fps(&self) -> Option<f64> {
        let e = &self.pitot_error_fps;
        (!e.is_empty()).then(|| (e.iter().map(|x| x.1 * x.1).sum::<f64>() / e.len() as f64).sqrt())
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
    /// The named effect's standard errors and 95% intervals: as a [`Candidate`]'s, from the
    /// refit under noise weights, with each run's steady tunnel-speed error added in
    /// quadrature where the pitot errors were estimated (two updates or more): its shift of
    /// the parameters times the standard deviation of the mean of the updates' errors, taken
    /// as independent (the scatter of the estimated errors over the root of their count). A
    /// calibration bias of the pitot, or errors correlated from update to update, are not
    /// covered.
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
    /// A second effect named beside the first (stepwise, or as the best pair), when the data
    /// hold two.
    pub second_effect: Option<SecondEffect>,
    /// F of the named effect and its critical value (for `none`: of the most significant
    /// candidate that was not rejected).
    pub criterion_value: f64,
    pub criterion_threshold: f64,
    pub ranking: Vec<Candidate>,
    /// Per body axis RMS of measured minus model, before and after adding the effect (the
    /// pitot errors estimated under the refit's weights when an effect is named;
    /// `residual_over_noise` is the selection's, under its own).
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
    let fitting = Fitting::new(parts);
    let n = fitting.n();
    let (ranking, singles) = fitting.candidates(crit);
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
    // How sure: the runner-up, whether the named effect is significantly better than it, how
    // far the residual left stands above the noise, and a bootstrap of the standard errors.
    let runner = ranking
        .iter()
        .find(|c| c.rejected.is_none() && Found::Effect(c.effect) != effect);
    let mut runner_up = runner.map(RunnerUp::of);
    let mut ambiguity_f = None;
    if let (Some(b), Some(r)) = (best, runner)
        && r.accepted(crit)
    {
        // The encompassing test: do the named effect's columns add significantly to the
        // runner-up's?
        let (fit_b, _) = singles.of(b.effect);
        let (fit_r, rss_r) = singles.of(r.effect);
        let (.., f, fc) =
            fitting.add_columns(&fit_r.cols, rss_r, &fit_b.cols, crit.ambiguity_significance);
        ambiguity_f = Some([f, fc]);
    }
    // How alike the named effect's correction and the runner-up's are over this run: near 1,
    // the run cannot tell them apart however significant the encompassing test says the
    // difference is (a residual the two share a part of is split between them by the noise).
    let runner_up_correlation = match (best, runner) {
        (Some(b), Some(r)) if r.accepted(crit) => Some(correlation(
            n,
            singles.of(b.effect).0,
            singles.of(r.effect).0,
        )),
        _ => None,
    };
    let ambiguous = ambiguity_f.is_some_and(|[f, fc]| f <= fc)
        || runner_up_correlation.is_some_and(|c| c.abs() >= crit.ambiguity_correlation);
    // Two effects, when the data hold two: the joint fit then stands for both (its
    // parameters, correction, pitot errors and standard errors).
    let mut joint: Option<Fit> = best.map(|b| singles.of(b.effect).0.clone());
    let mut second_effect: Option<SecondEffect> = None;
    if let (Some(b), false) = (best, ambiguous)
        && let Some((first, c, fit_u, [f, fc, share])) =
            two_effects(&fitting, &ranking, &singles, b, crit)
    {
        let p1 = first.parameters.len();
        if first.effect != b.effect {
            effect = Found::Effect(first.effect);
            best = Some(first);
            criterion_value = first.score;
            criterion_threshold = first.threshold;
        }
        parameters = reported(first, &fit_u.theta[..p1]);
        second_effect = Some(SecondEffect {
            effect: c.effect,
            parameters: reported(c, &fit_u.theta[p1..]),
            parameters_se: Vec::new(),
            f,
            threshold: fc,
            share,
        });
        joint = Some(fit_u);
    }
    if let Some(s2) = &second_effect {
        // With two named, the runner-up is the next after both.
        runner_up = ranking
            .iter()
            .find(|c| {
                c.rejected.is_none() && Found::Effect(c.effect) != effect && c.effect != s2.effect
            })
            .map(RunnerUp::of);
    }
    let weighted_left = match &joint {
        Some(j) => weighted_after(&fitting.res, &j.cols, &j.theta, &fitting.w),
        None => weighted_after(&fitting.res, &[], &[], &fitting.w),
    };
    // The slow part over one second of samples (under the selection's weights, which the
    // threshold was set with).
    let slow_samples = crit.sample_hz.round().max(2.0) as usize;
    let residual_over_noise = residual_over_noise(&weighted_left, &fitting.offsets, slow_samples);
    // The named parameters, fitted again with each axis weighted by the noise it carries.
    let refit = joint.as_ref().map(|j| {
        let named: Vec<Effect> = std::iter::once(j.effect)
            .chain(second_effect.as_ref().map(|s2| s2.effect))
            .collect();
        fitting.refit_noise_weighted(
            &named,
            &fitting.after(&j.cols, &j.theta),
            crit.noise_weight_refits,
        )
    });
    let Fitting {
        parts,
        offsets,
        kn,
        mut w,
        mut res,
        mut delta,
        ..
    } = fitting;
    if let Some(r) = refit {
        let p1 = parameters.len();
        for (pv, t) in parameters.iter_mut().zip(&r.fit.theta[..p1]) {
            pv.1 = r.fit.effect.reported(*t);
        }
        if let Some(s2) = second_effect.as_mut() {
            for (pv, t) in s2.parameters.iter_mut().zip(&r.fit.theta[p1..]) {
                pv.1 = s2.effect.reported(*t);
            }
        }
        (w, res, delta) = (r.w, r.res, r.delta);
        joint = Some(r.fit);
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
    // Each run's pitot errors, fitted with the named effects.
    let pitot: Vec<Vec<(f64, f64)>> = parts
        .iter()
        .enumerate()
        .map(|(r, part)| pitot_errors(part, &delta[r], fitted, r))
        .collect();
    let (parameters_se, parameters_ci95, parameters_se_bootstrap) = match (best, fitted) {
        (Some(c), Some(j)) => {
            // A steady error of each run's tunnel speed, which the fit cannot see: its
            // standard deviation is the scatter of the run's K estimated errors (about their
            // mean, so sd sqrt((K - 1) / K) each) over sqrt(K), the updates' errors being
            // independent.
            let steady: Vec<(Vec<f64>, f64)> = steady_tunnel_shift(&parts, &offsets, &w, j)
                .into_iter()
                .zip(&pitot)
                .map(|(shift, e)| (shift, steady_sd(e)))
                .collect();
            let e = NamedErrors::of(j, &res, &w, &offsets, kn, c, crit, &steady);
            let p1 = c.parameters.len();
            if let Some(second) = second_effect.as_mut() {
                second.parameters_se = named(&second.parameters, &e.se[p1..]);
            }
            let ci = parameters
                .iter()
                .zip(&e.se[..p1])
                .map(|((n, v), s)| (n.clone(), [v - e.t975 * s, v + e.t975 * s]))
                .collect();
            (
                named(&parameters, &e.se[..p1]),
                ci,
                named(&c.parameters, &e.bootstrap),
            )
        }
        _ => (Vec::new(), Vec::new(), Vec::new()),
    };
    let correction: Vec<[f64; 6]> = match fitted {
        None => vec![[0.0; 6]; n],
        Some(j) => correction(&j.cols, &j.theta, n),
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
        let pitot_error_fps = pitot[r].clone();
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

impl RunnerUp {
    /// Candidate `c` as the runner-up.
    fn of(c: &Candidate) -> RunnerUp {
        RunnerUp {
            effect: c.effect,
            f: c.score,
            pse: c.pse,
            share: c.reduction,
        }
    }
}

/// Candidate `c`'s parameters as reported (a factor as 1 + theta) from fitted `theta`.
fn reported(c: &Candidate, theta: &[f64]) -> Vec<(String, f64)> {
    c.parameters
        .iter()
        .zip(theta)
        .map(|((name, _), t)| (name.clone(), c.effect.reported(*t)))
        .collect()
}

/// `values` named as `like`'s parameters are, in order.
fn named<T: Copy>(like: &[(String, f64)], values: &[T]) -> Vec<(String, T)> {
    like.iter()
        .map(|(n, _)| n.clone())
        .zip(values.iter().copied())
        .collect()
}

/// The standard errors of a named fit: from its residual over its effective degrees of
/// freedom (with Student's t at 97.5% for the intervals) and from each run's steady
/// tunnel-speed error, which no residual shows; and the bootstrap's check of the first part.
struct NamedErrors {
    se: Vec<f64>,
    t975: f64,
    bootstrap: Vec<f64>,
}

impl NamedErrors {
    #[allow(clippy::too_many_arguments)]
    fn of(
        fit: &Fit,
        res: &[[f64; 6]],
        w: &[f64; 6],
        offsets: &[usize],
        kn: usize,
        best: &Candidate,
        crit: &Criterion,
        steady: &[(Vec<f64>, f64)],
    ) -> NamedErrors {
        let (cols, theta) = (&fit.cols, &fit.theta);
        // Blocks as long as the residuals' correlation time, in samples.
        let nobs = (6 * res.len()) as f64;
        let block = ((nobs / best.effective_observations).round() as usize).clamp(1, 50);
        let bootstrap = bootstrap_se(cols, res, w, theta, offsets, block, crit.bootstrap_draws);
        let e = weighted_after(res, cols, theta, w);
        let rss: f64 = e.iter().map(|x| x.iter().map(|v| v * v).sum::<f64>()).sum();
        let neff = effective_count_runs(&e, offsets);
        let (se, t975) = standard_errors(cols, w, rss, neff, kn);
        // With each run's steady tunnel-speed error: its shift of the parameters per ft/s
        // times its standard deviation, added in quadrature.
        let se = se
            .iter()
            .enumerate()
            .map(|(j, s)| {
                let tunnel: f64 = steady.iter().map(|(d, sd)| (d[j] * sd).powi(2)).sum();
                (s * s + tunnel).sqrt()
            })
            .collect();
        NamedErrors {
            se,
            t975,
            bootstrap,
        }
    }
}
