//! The runs stacked for one fit. Each run's share (`Part`: its samples, residuals, nuisance
//! columns and every candidate's regressors) is made by `prepare`; `Fitting` holds the
//! stacked residuals under one set of axis weights, the tunnel speed's nuisance projected
//! off, and makes the fits: each candidate alone, columns added to a fit, a column's own
//! significance, and the named effects refitted under noise weights.

// Index loops over the six axes of parallel arrays read clearest as they are.
#![allow(clippy::needless_range_loop)]

use crate::error::{Error, Result};
use crate::identify::matching::rms_per_axis;
use crate::identify::measure::{ReduceOptions, Reduced, Run};
use crate::model::aero::{AeroModel, AeroOptions};
use crate::model::database::Database;

use super::catalog::{Effect, ixz_term};
use super::criterion::{Candidate, Criterion};
use super::regress::{
    Columns, Sample, correction, fit, lowpass6, model_coeffs, partial_f, project_off,
    residual_after, standard_errors, tunnel_columns, weighted_after,
};

const ALL_AXES: [usize; 6] = [0, 1, 2, 3, 4, 5];

/// One run's share of a discovery, before the runs are stacked: the samples used, their
/// residuals (measured minus filtered model), the pitot updates' nuisance columns, and each
/// catalog effect's parameter names and regressor columns (filtered, at the samples used).
pub(super) struct Part {
    pub samples: Vec<Sample>,
    pub raw: Vec<[f64; 6]>,
    pub knot_times: Vec<f64>,
    pub nuisance: Columns,
    /// The residual's change per ft/s of a steady tunnel-speed error (empty when the pitot
    /// errors are not estimated).
    pub steady_tunnel: Vec<[f64; 6]>,
    pub candidates: Vec<(Vec<String>, Columns)>,
    /// Ixz's column made of the measured rates and angular accelerations at the samples used
    /// (`ixz_measured`): the very term an unmeasured Ixz leaves in the reduced moments, noise
    /// and all. The regressor of Ixz's instrumental-variable estimate, its column in
    /// `candidates` the instrument.
    pub ixz_measured: Vec<[f64; 6]>,
    /// Every sample of the record (for the filter) and which of them are used, so that a
    /// candidate's columns can be made again about another model (`relinearize`).
    all: Vec<Sample>,
    keep: Vec<usize>,
    rate_hz: f64,
    cutoff_hz: f64,
}

impl Part {
    /// Effect `effect`'s columns made again about the model with the overlay `about`
    /// (`Effect::regressors_about`), filtered and decimated as `prepare` makes them.
    pub fn relinearize(
        &mut self,
        effect: Effect,
        db: &Database,
        run: &Run,
        options: AeroOptions,
        crit: &Criterion,
        about: &crate::model::effects::Effects,
    ) -> Result<()> {
        let ci = effect.index();
        let smooth;
        let at = if effect == Effect::Ixz {
            smooth = smoothed_states(&self.all, self.rate_hz, crit.ixz_state_cutoff_hz);
            &smooth
        } else {
            &self.all
        };
        let cols = effect.regressors_about(db, run, options, at, crit.tether_arm_ft, about)?;
        self.candidates[ci].1 = cols
            .iter()
            .map(|c| {
                let f = lowpass6(c, self.rate_hz, self.cutoff_hz);
                self.keep.iter().map(|&i| f[i]).collect()
            })
            .collect();
        Ok(())
    }
}

/// Run `index`'s part: its samples after the transient (decimated), their residuals against
/// the filtered baseline `options`, the pitot updates' nuisance columns, every candidate's
/// regressors.
pub(super) fn prepare(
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
    let (knot_times, nuisance, steady_tunnel) = if crit.estimate_tunnel_speed {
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
        (Vec::new(), Vec::new(), Vec::new())
    };
    let mut candidates = Vec::new();
    let smooth = smoothed_states(&all, rate, crit.ixz_state_cutoff_hz);
    for effect in Effect::ALL {
        let names = effect.parameters();
        let at = if effect == Effect::Ixz { &smooth } else { &all };
        let cols = effect.regressors(db, run, options, at, crit.tether_arm_ft)?;
        let cols = cols
            .iter()
            .map(|c| {
                let f = lowpass6(c, rate, cutoff_hz);
                keep.iter().map(|&i| f[i]).collect()
            })
            .collect();
        candidates.push((names, cols));
    }
    let ixz_measured = keep
        .iter()
        .map(|&i| {
            ixz_measured(
                &rows[i],
                all[i].qs,
                info.geometry.b_ft,
                info.geometry.cbar_ft,
            )
        })
        .collect();
    Ok(Part {
        samples,
        raw,
        knot_times,
        nuisance,
        steady_tunnel,
        candidates,
        ixz_measured,
        all,
        keep,
        rate_hz: rate,
        cutoff_hz,
    })
}

/// What 1 slug ft^2 of Ixz missing from the reduction puts into one reduced sample, from
/// its own measured rates and angular accelerations (`catalog::ixz_term`).
fn ixz_measured(r: &Reduced, qs: f64, b_ft: f64, c_ft: f64) -> [f64; 6] {
    ixz_term(
        [r.p_deg_s, r.q_deg_s, r.r_deg_s].map(f64::to_radians),
        [r.pdot_deg_s2, r.rdot_deg_s2].map(f64::to_radians),
        qs,
        b_ft,
        c_ft,
    )
}

/// A fit of one effect, or of two together (the first's columns first).
#[derive(Clone)]
pub(super) struct Fit {
    /// The effect, or the first of two.
    pub effect: Effect,
    /// The regressor columns stacked over the runs, off the nuisance.
    pub cols: Columns,
    pub theta: Vec<f64>,
    /// `dcoef[j][run]`: column j's nuisance coefficients in each run (for the joint
    /// pitot-error estimate).
    pub dcoef: Vec<Vec<Vec<f64>>>,
}

impl Fit {
    /// This fit's columns followed by `other`'s, with the joint parameters `theta`.
    pub fn joined(&self, other: &Fit, cols: Columns, theta: Vec<f64>) -> Fit {
        Fit {
            effect: self.effect,
            cols,
            theta,
            dcoef: self
                .dcoef
                .iter()
                .chain(other.dcoef.iter())
                .cloned()
                .collect(),
        }
    }
}

/// Each candidate's fit alone and its weighted residual sum of squares, by catalog order.
pub(super) struct Singles(Vec<(Fit, f64)>);

impl Singles {
    /// Effect `e`'s fit alone and its residual sum of squares.
    pub fn of(&self, e: Effect) -> (&Fit, f64) {
        let (f, rss) = self
            .0
            .iter()
            .find(|(f, _)| f.effect == e)
            .expect("every effect fitted");
        (f, *rss)
    }
}

/// The stacked runs' residuals under one set of axis weights, the tunnel speed's nuisance
/// projected off.
pub(super) struct Fitting {
    pub parts: Vec<Part>,
    /// Where each run's samples start in the stacked series, and the end.
    pub offsets: Vec<usize>,
    /// Nuisance parameters over all runs.
    pub kn: usize,
    /// Axis weights: one over each axis' mean square residual, so each axis counts alike.
    pub w: [f64; 6],
    /// The residuals off the nuisance, and each run's nuisance coefficients.
    pub res: Vec<[f64; 6]>,
    pub delta: Vec<Vec<f64>>,
    /// The baseline's weighted residual sum of squares.
    pub rss0: f64,
}

impl Fitting {
    /// The runs' parts stacked. Axis weights from the residual's scale, and the tunnel
    /// speed's nuisance parameters projected off everything (weights set again once they
    /// are).
    pub fn new(parts: Vec<Part>) -> Fitting {
        let mut offsets = vec![0];
        for p in &parts {
            offsets.push(offsets.last().unwrap() + p.samples.len());
        }
        let raw: Vec<[f64; 6]> = parts.iter().flat_map(|p| p.raw.iter().copied()).collect();
        let kn: usize = parts.iter().map(|p| p.nuisance.len()).sum();
        let mut w = axis_weights(&raw);
        let (mut res, mut delta) = project_stacked(&parts, &w, &|p: &Part| &p.raw);
        if kn > 0 {
            w = axis_weights(&res);
            (res, delta) = project_stacked(&parts, &w, &|p: &Part| &p.raw);
        }
        let rss0: f64 = res
            .iter()
            .map(|r| (0..6).map(|k| w[k] * r[k] * r[k]).sum::<f64>())
            .sum();
        Fitting {
            parts,
            offsets,
            kn,
            w,
            res,
            delta,
            rss0,
        }
    }

    /// The residuals stacked, each run's nuisance projected off under `w`, and each run's
    /// nuisance coefficients (its pitot errors before any effect is fitted).
    pub fn residuals(&self, w: &[f64; 6]) -> (Vec<[f64; 6]>, Vec<Vec<f64>>) {
        project_stacked(&self.parts, w, &|p: &Part| &p.raw)
    }

    /// Candidate `ci`'s regressor column `j` stacked over the runs, each run's nuisance
    /// projected off under the axis weights `w`, with each run's nuisance coefficients of it.
    pub fn column_with_coefs(
        &self,
        w: &[f64; 6],
        ci: usize,
        j: usize,
    ) -> (Vec<[f64; 6]>, Vec<Vec<f64>>) {
        project_stacked(&self.parts, w, &|p: &Part| &p.candidates[ci].1[j])
    }

    /// Ixz's measured column (`Part::ixz_measured`) stacked over the runs, each run's
    /// nuisance projected off under `w`, with each run's nuisance coefficients of it.
    pub fn ixz_measured_with_coefs(&self, w: &[f64; 6]) -> (Vec<[f64; 6]>, Vec<Vec<f64>>) {
        project_stacked(&self.parts, w, &|p: &Part| &p.ixz_measured)
    }

    /// Samples over all runs.
    pub fn n(&self) -> usize {
        *self.offsets.last().unwrap()
    }

    /// Observations over all runs: six per sample.
    pub fn nobs(&self) -> f64 {
        (6 * self.n()) as f64
    }

    /// Every catalog effect fitted alone to the same residuals: the candidates ranked by
    /// predicted squared error (the selection measure), and each one's fit.
    pub fn candidates(&self, crit: &Criterion) -> (Vec<Candidate>, Singles) {
        let (res, w, kn, rss0, nobs) = (&self.res, &self.w, self.kn, self.rss0, self.nobs());
        let mut ranking = Vec::new();
        let mut singles = Vec::new();
        for (ci, effect) in Effect::ALL.into_iter().enumerate() {
            let names = self.parts[0].candidates[ci].0.clone();
            let (cols, dcoef): (Columns, Vec<Vec<Vec<f64>>>) = (0..names.len())
                .map(|j| project_stacked(&self.parts, w, &|p: &Part| &p.candidates[ci].1[j]))
                .unzip();
            let (theta, rss1) = fit(&cols, res, w, &ALL_AXES);
            let p = names.len();
            let e1 = weighted_after(res, &cols, &theta, w);
            let (f, fcrit, neff) =
                partial_f(rss0, rss1, p, kn, &e1, &self.offsets, crit.significance);
            let reduction = (rss0 - rss1) / rss0.max(1e-300);
            // Standard errors: the residual variance over the effective degrees of freedom
            // times (X' W X)^-1 (the factors' reported value is 1 + theta: the same error).
            let (se, t975) = standard_errors(&cols, w, rss1, neff, kn);
            let rejected = if f > fcrit {
                effect.rejection(&cols, res, w, crit.tether_consistency)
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
            singles.push((
                Fit {
                    effect,
                    cols,
                    theta,
                    dcoef,
                },
                rss1,
            ));
        }
        ranking.sort_by(|a, b| a.pse.total_cmp(&b.pse));
        (ranking, Singles(singles))
    }

    /// Columns `more` added to the fit of `base` (whose residual sum of squares is
    /// `rss_base`): the joint columns, parameters and residual sum of squares, and the
    /// partial F of `more` with its critical value at `significance`.
    pub fn add_columns(
        &self,
        base: &Columns,
        rss_base: f64,
        more: &Columns,
        significance: f64,
    ) -> (Columns, Vec<f64>, f64, f64, f64) {
        let union: Columns = base.iter().chain(more.iter()).cloned().collect();
        let (theta, rss_u) = fit(&union, &self.res, &self.w, &ALL_AXES);
        let e_u = weighted_after(&self.res, &union, &theta, &self.w);
        let (f, fc, _) = partial_f(
            rss_base,
            rss_u,
            more.len(),
            self.kn + base.len(),
            &e_u,
            &self.offsets,
            significance,
        );
        (union, theta, rss_u, f, fc)
    }

    /// Does column `j` of `union` (fitted as `theta`, residual sum of squares `rss`) add
    /// significantly to the others, at `significance`?
    pub fn column_significant(
        &self,
        union: &Columns,
        theta: &[f64],
        rss: f64,
        j: usize,
        significance: f64,
    ) -> bool {
        let others: Columns = (0..union.len())
            .filter(|&i| i != j)
            .map(|i| union[i].clone())
            .collect();
        let (_, rss_o) = fit(&others, &self.res, &self.w, &ALL_AXES);
        let e_u = weighted_after(&self.res, union, theta, &self.w);
        let (f, fc, _) = partial_f(
            rss_o,
            rss,
            1,
            self.kn + others.len(),
            &e_u,
            &self.offsets,
            significance,
        );
        f > fc
    }

    /// The residuals with the correction of `cols` at `theta` taken off (unweighted).
    pub fn after(&self, cols: &Columns, theta: &[f64]) -> Vec<[f64; 6]> {
        residual_after(&self.res, cols, theta)
    }

    /// The `named` effects' columns fitted again with each axis weighted by the noise it
    /// carries: the weights from the residual the fit leaves (`left`, then each refit's,
    /// `refits` times) instead of the residual before it, in which the effect's own
    /// discrepancy inflates the scale of the axes it acts on and so cuts their weight
    /// (feasible generalized least squares). The selection keeps the first weights, under
    /// which every candidate was compared alike.
    pub fn refit_noise_weighted(
        &self,
        named: &[Effect],
        left: &[[f64; 6]],
        refits: usize,
    ) -> Refit {
        let parts = &self.parts;
        let mut w = axis_weights(left);
        let mut out = None;
        for _ in 0..refits.max(1) {
            let (res, delta) = project_stacked(parts, &w, &|p: &Part| &p.raw);
            let (cols, dcoef): (Columns, Vec<Vec<Vec<f64>>>) = named
                .iter()
                .flat_map(|e| {
                    let ci = e.index();
                    (0..parts[0].candidates[ci].1.len()).map(move |j| (ci, j))
                })
                .map(|(ci, j)| project_stacked(parts, &w, &|p: &Part| &p.candidates[ci].1[j]))
                .unzip();
            let (theta, _) = fit(&cols, &res, &w, &ALL_AXES);
            let next = axis_weights(&residual_after(&res, &cols, &theta));
            out = Some(Refit {
                w,
                res,
                delta,
                fit: Fit {
                    effect: named[0],
                    cols,
                    theta,
                    dcoef,
                },
            });
            w = next;
        }
        out.expect("at least one refit")
    }
}

/// Per run, the shift of `fit`'s parameters per ft/s of a steady tunnel-speed error in that
/// run: its steady column projected off the run's nuisance under `w`, fitted with `fit`'s
/// columns (zero on the other runs' samples). The pitot errors are estimated about their
/// mean, so a steady error stays in the residual, where an effect that shifts CZ and Cm (a
/// tether's pull, the elevator's power) takes it up.
pub(super) fn steady_tunnel_shift(
    parts: &[Part],
    offsets: &[usize],
    w: &[f64; 6],
    fit: &Fit,
) -> Vec<Vec<f64>> {
    let n = *offsets.last().unwrap();
    parts
        .iter()
        .enumerate()
        .map(|(r, p)| {
            if p.steady_tunnel.is_empty() {
                return vec![0.0; fit.cols.len()];
            }
            let (col, _) = project_off(&p.nuisance, w, &p.steady_tunnel);
            let mut y = vec![[0.0; 6]; n];
            y[offsets[r]..offsets[r + 1]].copy_from_slice(&col);
            super::regress::fit(&fit.cols, &y, w, &ALL_AXES).0
        })
        .collect()
}

/// The named effects fitted again under noise weights.
pub(super) struct Refit {
    pub w: [f64; 6],
    /// The residuals and each run's nuisance coefficients, off the nuisance under `w`.
    pub res: Vec<[f64; 6]>,
    pub delta: Vec<Vec<f64>>,
    pub fit: Fit,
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
pub(super) fn axis_weights(r: &[[f64; 6]]) -> [f64; 6] {
    rms_per_axis(r).map(|x| 1.0 / x.max(1e-9).powi(2))
}

/// The correlation, over the fit's `n` samples, of the corrections two fits make (six axes):
/// near 1, this run cannot tell them apart.
pub(super) fn correlation(n: usize, a: &Fit, b: &Fit) -> f64 {
    super::regress::correlation6(
        &correction(&a.cols, &a.theta, n),
        &correction(&b.cols, &b.theta, n),
    )
}

/// Run `r`'s pitot-record errors at its updates, fitted jointly with the named effects
/// (Frisch-Waugh-Lovell: the nuisance-only estimate `delta` minus the effects' columns'
/// nuisance coefficients times their parameters); the last update's error is minus the sum of
/// the others. Empty when they were not estimated.
pub(super) fn pitot_errors(
    part: &Part,
    delta: &[f64],
    fitted: Option<&Fit>,
    r: usize,
) -> Vec<(f64, f64)> {
    if part.knot_times.is_empty() {
        return Vec::new();
    }
    let mut d = delta.to_vec();
    if let Some(j) = fitted {
        for (t, dj) in j.theta.iter().zip(&j.dcoef) {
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
}

/// The standard deviation of the mean of a run's estimated pitot errors (`pitot_errors`, about
/// their mean), taken as independent: their scatter, sd sqrt((K - 1) / K) each, over sqrt(K);
/// 0 with fewer than two.
pub(super) fn steady_sd(errors: &[(f64, f64)]) -> f64 {
    if errors.len() < 2 {
        return 0.0;
    }
    let k = errors.len() as f64;
    let ss: f64 = errors.iter().map(|x| x.1 * x.1).sum();
    (ss / (k - 1.0) / k).sqrt()
}

/// `samples` with their state (alpha, beta, V and the body rates) through a low-pass at
/// `cutoff_hz` (`Criterion::ixz_state_cutoff_hz`), qbar S made again from the speed.
fn smoothed_states(samples: &[Sample], rate_hz: f64, cutoff_hz: f64) -> Vec<Sample> {
    let states: Vec<[f64; 6]> = samples
        .iter()
        .map(|s| {
            [
                s.r.alpha_deg,
                s.r.beta_deg,
                s.r.v_fps,
                s.r.p_deg_s,
                s.r.q_deg_s,
                s.r.r_deg_s,
            ]
        })
        .collect();
    let f = lowpass6(&states, rate_hz, cutoff_hz);
    samples
        .iter()
        .zip(f)
        .map(|(s, x)| {
            let mut r = s.r;
            (
                r.alpha_deg,
                r.beta_deg,
                r.v_fps,
                r.p_deg_s,
                r.q_deg_s,
                r.r_deg_s,
            ) = (x[0], x[1], x[2], x[3], x[4], x[5]);
            Sample {
                res: s.res,
                qs: s.qs * (x[2] / s.r.v_fps).powi(2),
                r,
            }
        })
        .collect()
}
