//! Discovery over a campaign: several records fitted in one regression, several effects at
//! once, each effect either shared by every record (a property of the model or the airframe:
//! Ixz, a control's power, rate damping, an asymmetry) or with its own value on each record (a
//! property of the launch: the tether's pull). A per-record effect gets one column block per
//! record, zero on the other records' samples; a shared one, one block over all.
//!
//! Effects are chosen by forward selection with a backward check: at each step the effect
//! whose columns, added to those already named, pass the partial F test, remove the stated
//! share of the baseline's residual, and are clean (a tether's CX and Cm agree on what the
//! others leave), with the lowest predicted squared error, is added; then every named effect
//! must still pass its own F test beside the others and stay clean, and one that does not is
//! dropped: for good if it failed its F test; if it was unclean, until the next effect is
//! named (once: what made it unclean may be that effect's, as an Ixz's pitching moment in a
//! tether's Cm). The selection stops when nothing passes or at `max_effects`. The named effects are
//! then fitted again under noise weights, and their standard errors are Newey-West (HAC) over
//! the stacked records, each regressor's from its own score series
//! (`hac::hac_standard_errors`; Ixz is fitted by instrumental variables); each interval is
//! that error times the fixed-b critical value of its bandwidth (Kiefer and Vogelsang 2005),
//! or Student's t on the effective count where larger.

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

use super::campaign_fit::{
    Block, alternative, beside, block, clean, joint, joint_iv, left_by_others, measured_ixz_block,
    with_steady_tunnel_error,
};
use super::catalog::{Effect, Scope};
use super::criterion::Criterion;
use super::hac::{HacErrors, MIN_BANDWIDTH_RATIO, hac_standard_errors};
use super::regress::{
    Columns, correction, effective_count_runs, partial_f, residual_after, residual_over_noise,
    weighted_after,
};
use super::stack::{Fitting, Part, axis_weights, prepare};
use super::verdict::Verdict;

/// A step of the forward selection: the effects it adds (one, or two at once), each with its
/// [partial F, critical F, share of the baseline's residual].
type Move = Vec<(Effect, [f64; 3])>;

/// The campaign's tunables beside the [`Criterion`].
#[derive(Debug, Clone)]
pub struct CampaignOptions {
    /// Most effects named together. 4.
    pub max_effects: usize,
    /// Scopes that replace an effect's default ([`Effect::default_scope`]): `--shared EFFECT`,
    /// `--per-record EFFECT`.
    pub scopes: Vec<(Effect, Scope)>,
    /// Smallest share of the baseline's weighted residual an effect added beside others must
    /// remove (the first must remove `Criterion::min_reduction`). 0.01: on the seeded
    /// single-record campaign no effect exceeds 1% on records without one, and a third
    /// effect of a campaign is often small beside the first two (an unmeasured Ixz of 0.002
    /// slug ft^2 removes 1.4% beside a tether and a rudder loss, at F 115 against a critical
    /// 10.8).
    pub min_reduction_beside: f64,
    /// Candidate next records ranked per ambiguity (`--suggest N`; `suggest::suggest`). 0.
    pub suggest: usize,
}

impl Default for CampaignOptions {
    fn default() -> Self {
        CampaignOptions {
            max_effects: 4,
            scopes: Vec::new(),
            min_reduction_beside: 0.01,
            suggest: 0,
        }
    }
}

impl CampaignOptions {
    /// Effect `e`'s scope in this campaign: an override, else its default.
    pub fn scope(&self, e: Effect) -> Scope {
        self.scopes
            .iter()
            .rev()
            .find(|(x, _)| *x == e)
            .map_or(e.default_scope(), |x| x.1)
    }
}

/// One fitted parameter.
#[derive(Debug, Clone, Serialize)]
pub struct Estimate {
    pub effect: Effect,
    /// The record it belongs to; None for a shared effect.
    pub record: Option<String>,
    pub parameter: String,
    /// As reported: a factor as 1 + its fitted departure.
    pub value: f64,
    /// Newey-West standard error over the stacked records.
    pub se: f64,
    /// value -/+ a critical value times `se`: the larger of Student's t on the effective
    /// degrees of freedom and the fixed-b value of the Newey-West error
    /// (`hac::HacErrors::critical_975`).
    pub ci95: [f64; 2],
}

/// A named effect and how it stands beside the others.
#[derive(Debug, Clone, Serialize)]
pub struct NamedEffect {
    pub effect: Effect,
    pub scope: Scope,
    /// Partial F of its columns added to all the other named effects (the backward check's),
    /// and its critical value.
    #[serde(rename = "F")]
    pub f: f64,
    pub threshold: f64,
    /// Share of the baseline's weighted residual it removes beside the others.
    pub share: f64,
}

/// One step of the selection.
#[derive(Debug, Clone, Serialize)]
pub struct Step {
    /// `add` or `drop`.
    pub action: &'static str,
    pub effect: Effect,
    /// Partial F (added alone: against the effects named before it; added as one of a pair:
    /// beside the other and those before; dropped: beside the others).
    #[serde(rename = "F")]
    pub f: f64,
    pub threshold: f64,
    /// Share of the baseline's weighted residual it removed (added) or removes (dropped).
    pub share: f64,
}

pub use super::campaign_fit::Ambiguity;

/// One record's fit.
#[derive(Debug, Clone, Serialize)]
pub struct RecordFit {
    pub name: String,
    /// Samples used (decimated, after the transient).
    pub samples: usize,
    /// Per body axis RMS of measured minus model before and after the named effects (each
    /// record's pitot errors projected off).
    pub rms_before: [f64; 6],
    pub rms_after: [f64; 6],
}

/// What a campaign's discovery found.
#[derive(Debug, Clone, Serialize)]
pub struct Campaign {
    pub method: Method,
    pub verdict: Verdict,
    /// The named effects, in the order they were added.
    pub effects: Vec<NamedEffect>,
    /// Every named effect's parameters: shared ones once, per-record ones for each record
    /// (none where its column is zero throughout: a per-record effect that does not act on a
    /// record).
    pub estimates: Vec<Estimate>,
    pub ambiguous: Vec<Ambiguity>,
    /// The selection as it went.
    pub steps: Vec<Step>,
    pub records: Vec<RecordFit>,
    /// The slow part of the residual left over what the noise leaves
    /// (`regress::residual_over_noise`); above `Criterion::unexplained_ratio`: unexplained.
    pub residual_over_noise: f64,
    /// The largest Newey-West lag used, in samples at `Criterion::sample_hz`.
    pub hac_max_lag: usize,
    pub max_effects: usize,
    /// Each record's overlay: the shared effects and its own values.
    #[serde(skip)]
    pub overlays: Vec<Effects>,
    /// The shared effects alone (for a run that is none of the records).
    #[serde(skip)]
    pub shared_overlay: Effects,
}

impl Campaign {
    /// The named effects' names, in the order they were added.
    pub fn effect_names(&self) -> Vec<&'static str> {
        self.effects.iter().map(|e| e.effect.name()).collect()
    }

    /// Effect `e`'s estimates of `parameter` (one, or one per record).
    pub fn values(&self, e: Effect, parameter: &str) -> Vec<&Estimate> {
        self.estimates
            .iter()
            .filter(|x| x.effect == e && x.parameter == parameter)
            .collect()
    }
}

/// The campaign's discovery with `method` as the baseline: `runs` with their names
/// (`names`, unique: the per-record tables are keyed by them).
pub fn discover_campaign(
    db: &Database,
    runs: &[(&Run, &[Reduced])],
    names: &[String],
    method: Method,
    reduce: &ReduceOptions,
    crit: &Criterion,
    opts: &CampaignOptions,
) -> Result<Campaign> {
    if runs.is_empty() {
        return Err(Error::Invalid("no records to discover from".into()));
    }
    if names.len() != runs.len() {
        return Err(Error::Invalid(format!(
            "{} records and {} names: one name per record",
            runs.len(),
            names.len()
        )));
    }
    if let Some((i, n)) = names
        .iter()
        .enumerate()
        .find(|(i, n)| names[..*i].contains(n))
    {
        return Err(Error::Invalid(format!(
            "records {} and {} are both named `{n}`: the per-record tables need one name each",
            names.iter().position(|x| x == n).unwrap() + 1,
            i + 1
        )));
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
    let mut fitting = Fitting::new(parts);
    let (rss0, nobs) = (fitting.rss0, fitting.nobs());
    let sigma2 = rss0 / nobs;
    let w = fitting.w;
    let blocks: Vec<Block> = Effect::ALL
        .iter()
        .map(|&e| block(&fitting, &w, e, opts.scope(e)))
        .collect();
    let of = |e: Effect| &blocks[e.index()];

    // Forward selection with a backward check.
    let mut chosen: Vec<Effect> = Vec::new();
    let mut dropped: Vec<Effect> = Vec::new();
    // Effects dropped as unclean (not for their F test) wait here for the next effect to be
    // named, and are open again once it is (once each): a tether dropped because its Cm took
    // up an Ixz's pitching moment that no named effect held yet is clean once the Ixz is in.
    let mut unclean: Vec<Effect> = Vec::new();
    let mut reopened: Vec<Effect> = Vec::new();
    let mut steps = Vec::new();
    let mut rss_cur = rss0;
    while chosen.len() < opts.max_effects {
        let base: Vec<&Block> = chosen.iter().map(|&e| of(e)).collect();
        let p_base: usize = base.iter().map(|b| b.cols.len()).sum();
        let floor = if chosen.is_empty() {
            crit.min_reduction
        } else {
            opts.min_reduction_beside
        };
        let open: Vec<Effect> = Effect::ALL
            .into_iter()
            .filter(|e| !chosen.contains(e) && !dropped.contains(e))
            .collect();
        // The move with the lowest predicted squared error: one effect, or two at once.
        let mut pick: Option<(f64, Move)> = None;
        let mut rejected_alone = Vec::new();
        for &e in &open {
            let mut with: Vec<&Block> = base.clone();
            with.push(of(e));
            let j = joint(&fitting.res, &w, &with);
            let ew = weighted_after(&fitting.res, &j.cols, &j.theta, &w);
            let (f, fc, neff) = partial_f(
                rss_cur,
                j.rss,
                of(e).cols.len(),
                fitting.kn + p_base,
                &ew,
                &fitting.offsets,
                crit.significance,
            );
            let share = (rss_cur - j.rss) / rss0.max(1e-300);
            if !(f > fc && share > floor) {
                continue;
            }
            let left = left_by_others(&fitting.res, &with, &j, with.len() - 1);
            if !clean(of(e), &left, &w, crit.tether_consistency) {
                rejected_alone.push(e);
                continue;
            }
            let pse = j.rss / nobs + 2.0 * sigma2 * j.cols.len() as f64 / neff;
            if pick.as_ref().is_none_or(|p| pse < p.0) {
                pick = Some((pse, vec![(e, [f, fc, share])]));
            }
        }
        // An effect rejected alone (a tether whose CX and Cm disagree because an Ixz's
        // pitching moment is in its Cm) may be clean beside another that enters with it: the
        // pair enters when each member passes its test beside the other and is clean on what
        // the rest leaves.
        if chosen.len() + 2 <= opts.max_effects {
            for &r in &rejected_alone {
                for &c in open.iter().filter(|&&c| c != r) {
                    let mut with: Vec<&Block> = base.clone();
                    with.push(of(r));
                    with.push(of(c));
                    let j = joint(&fitting.res, &w, &with);
                    let ew = weighted_after(&fitting.res, &j.cols, &j.theta, &w);
                    let p_pair = of(r).cols.len() + of(c).cols.len();
                    let (f, fc, neff) = partial_f(
                        rss_cur,
                        j.rss,
                        p_pair,
                        fitting.kn + p_base,
                        &ew,
                        &fitting.offsets,
                        crit.significance,
                    );
                    let share = (rss_cur - j.rss) / rss0.max(1e-300);
                    if !(f > fc && share > floor) {
                        continue;
                    }
                    let n = with.len();
                    let members = [(n - 2, r), (n - 1, c)].map(|(i, e)| {
                        let (f, fc, share) = beside(&fitting, &with, &j, i, crit.significance);
                        let left = left_by_others(&fitting.res, &with, &j, i);
                        let ok = f > fc
                            && share > opts.min_reduction_beside
                            && clean(of(e), &left, &w, crit.tether_consistency);
                        (ok, (e, [f, fc, share]))
                    });
                    if !members.iter().all(|m| m.0) {
                        continue;
                    }
                    let pse = j.rss / nobs + 2.0 * sigma2 * j.cols.len() as f64 / neff;
                    if pick.as_ref().is_none_or(|p| pse < p.0) {
                        pick = Some((pse, members.iter().map(|m| m.1).collect()));
                    }
                }
            }
        }
        let Some((_, moves)) = pick else {
            break;
        };
        for e in unclean.drain(..) {
            dropped.retain(|d| *d != e);
            reopened.push(e);
        }
        for (e, [f, fc, share]) in moves {
            chosen.push(e);
            steps.push(Step {
                action: "add",
                effect: e,
                f,
                threshold: fc,
                share,
            });
        }
        // Backward: each named effect must still pass beside the others; the weakest that does
        // not is dropped, and the check repeats.
        loop {
            let now: Vec<&Block> = chosen.iter().map(|&e| of(e)).collect();
            let all = joint(&fitting.res, &w, &now);
            rss_cur = all.rss;
            if now.len() < 2 {
                break;
            }
            let worst = (0..now.len())
                .map(|i| (i, beside(&fitting, &now, &all, i, crit.significance)))
                .min_by(|a, b| (a.1.0 / a.1.1).total_cmp(&(b.1.0 / b.1.1)))
                .expect("two or more named");
            let (mut i, (mut f, mut fc, mut share)) = worst;
            let passes = f > fc;
            if passes {
                // Each survivor must also stay clean on what the others leave (a tether that
                // entered beside an Ixz that was dropped since).
                let Some(u) = (0..now.len()).find(|&k| {
                    !clean(
                        now[k],
                        &left_by_others(&fitting.res, &now, &all, k),
                        &w,
                        crit.tether_consistency,
                    )
                }) else {
                    break;
                };
                i = u;
                (f, fc, share) = beside(&fitting, &now, &all, u, crit.significance);
            }
            let gone = chosen.remove(i);
            dropped.push(gone);
            if passes && !reopened.contains(&gone) {
                unclean.push(gone);
            }
            steps.push(Step {
                action: "drop",
                effect: gone,
                f,
                threshold: fc,
                share,
            });
        }
    }

    // Ixz's columns made again about the model with the effects found (its own fitted value
    // included), twice: about the baseline alone, they carry the accelerations of a model
    // that lacks the other defects.
    let blocks = if chosen.contains(&Effect::Ixz) {
        let mut blocks = blocks;
        for _ in 0..2 {
            let named: Vec<&Block> = chosen.iter().map(|&e| &blocks[e.index()]).collect();
            let j = joint(&fitting.res, &w, &named);
            // Only the values are used here: no errors, no intervals.
            let zeros = vec![0.0; j.theta.len()];
            let est = estimates_of(&named, &j.theta, &zeros, &zeros, names);
            let abouts: Vec<Effects> = runs
                .iter()
                .enumerate()
                .map(|(r, (run, _))| {
                    overlay_of_named(&est, &named, Some(&names[r]), run.info.mass.ixz, crit)
                })
                .collect();
            for (r, (run, _)) in runs.iter().enumerate() {
                fitting.parts[r].relinearize(Effect::Ixz, db, run, options, crit, &abouts[r])?;
            }
            blocks = Effect::ALL
                .iter()
                .map(|&e| block(&fitting, &w, e, opts.scope(e)))
                .collect();
        }
        blocks
    } else {
        blocks
    };
    let of = |e: Effect| &blocks[e.index()];

    // How each named effect stands beside the others, and whether another would do as well.
    let named_blocks: Vec<&Block> = chosen.iter().map(|&e| of(e)).collect();
    let all = joint(&fitting.res, &w, &named_blocks);
    let mut effects = Vec::new();
    let mut ambiguous = Vec::new();
    for (i, &e) in chosen.iter().enumerate() {
        let (f, fc, share) = if chosen.len() == 1 {
            let ew = weighted_after(&fitting.res, &all.cols, &all.theta, &w);
            let (f, fc, _) = partial_f(
                rss0,
                all.rss,
                all.cols.len(),
                fitting.kn,
                &ew,
                &fitting.offsets,
                crit.significance,
            );
            (f, fc, (rss0 - all.rss) / rss0.max(1e-300))
        } else {
            beside(&fitting, &named_blocks, &all, i, crit.significance)
        };
        effects.push(NamedEffect {
            effect: e,
            scope: of(e).scope,
            f,
            threshold: fc,
            share,
        });
        if let Some(a) = alternative(
            &fitting,
            crit,
            &named_blocks,
            &all,
            i,
            &blocks,
            opts.min_reduction_beside,
        ) {
            ambiguous.push(a);
        }
    }

    // The slow residual left, under the selection's weights (the threshold was set with them).
    let slow_samples = crit.sample_hz.round().max(2.0) as usize;
    let residual_over_noise = residual_over_noise(
        &weighted_after(&fitting.res, &all.cols, &all.theta, &w),
        &fitting.offsets,
        slow_samples,
    );
    let verdict = if !ambiguous.is_empty() {
        Verdict::Ambiguous
    } else if residual_over_noise > crit.unexplained_ratio {
        Verdict::Unexplained
    } else if chosen.is_empty() {
        Verdict::None
    } else {
        Verdict::Named
    };

    // The named effects fitted again with each axis weighted by the noise it carries
    // (`Fitting::refit_noise_weighted` for the scoped blocks), then their HAC errors. A named
    // Ixz is estimated by instrumental variables: its regressor the measured term it leaves
    // in the reduced moments (`Part::ixz_measured`, so the fit carries no low-pass's loss of
    // the spin's own content), its instrument the column from the smoothed state (whose noise
    // the residual does not share, so the fit is not biased by the measured rates' noise).
    let mut wn = axis_weights(&residual_after(&fitting.res, &all.cols, &all.theta));
    let mut fin = None;
    for _ in 0..crit.noise_weight_refits.max(1) {
        let (res, delta) = fitting.residuals(&wn);
        let zb: Vec<Block> = chosen
            .iter()
            .map(|&e| block(&fitting, &wn, e, opts.scope(e)))
            .collect();
        let bl: Vec<Block> = chosen
            .iter()
            .map(|&e| {
                if e == Effect::Ixz {
                    measured_ixz_block(&fitting, &wn, opts.scope(e))
                } else {
                    block(&fitting, &wn, e, opts.scope(e))
                }
            })
            .collect();
        let (zrefs, refs): (Vec<&Block>, Vec<&Block>) = (zb.iter().collect(), bl.iter().collect());
        let j = joint_iv(&res, &wn, &zrefs, &refs);
        let next = axis_weights(&residual_after(&res, &j.cols, &j.theta));
        fin = Some((wn, res, delta, bl, zb, j));
        wn = next;
    }
    let (wf, res, delta, bl, zb, j) = fin.expect("at least one refit");
    let z: Columns = zb.into_iter().flat_map(|b| b.cols).collect();
    let left = residual_after(&res, &j.cols, &j.theta);
    let hac = if j.cols.is_empty() {
        HacErrors {
            se: Vec::new(),
            max_lag: 0,
            critical_975: Vec::new(),
        }
    } else {
        hac_standard_errors(
            &z,
            &j.cols,
            &left,
            &wf,
            &fitting.offsets,
            fitting.kn,
            MIN_BANDWIDTH_RATIO,
        )
    };
    let (se, hac_max_lag) = (hac.se, hac.max_lag);
    let se = with_steady_tunnel_error(&fitting, &wf, &delta, &bl, &j, se);
    let neff = effective_count_runs(
        &weighted_after(&res, &j.cols, &j.theta, &wf),
        &fitting.offsets,
    );
    let df = (neff - (j.cols.len() + fitting.kn) as f64).max(1.0);
    let t975 = {
        use statrs::distribution::{ContinuousCDF, StudentsT};
        StudentsT::new(0.0, 1.0, df).map_or(1.96, |d| d.inverse_cdf(0.975))
    };
    let bl_refs: Vec<&Block> = bl.iter().collect();
    // Each parameter's critical value: the larger of Student's t on the campaign's effective
    // count and the fixed-b value of its own Newey-West error. Both widen 1.96 for a finite
    // record; the fixed-b value is the one that sees a per-record parameter's single record.
    let critical: Vec<f64> = hac.critical_975.iter().map(|c| c.max(t975)).collect();
    let estimates = estimates_of(&bl_refs, &j.theta, &se, &critical, names);

    // Each record's gap before and after, and its overlay.
    let corr = correction(&j.cols, &j.theta, res.len());
    let mut records = Vec::new();
    let mut overlays = Vec::new();
    for (r, (run, _)) in runs.iter().enumerate() {
        let span = fitting.offsets[r]..fitting.offsets[r + 1];
        let before = res[span.clone()].to_vec();
        let after: Vec<[f64; 6]> = before
            .iter()
            .zip(&corr[span])
            .map(|(x, c)| [0, 1, 2, 3, 4, 5].map(|k| x[k] - c[k]))
            .collect();
        records.push(RecordFit {
            name: names[r].clone(),
            samples: before.len(),
            rms_before: rms_per_axis(&before),
            rms_after: rms_per_axis(&after),
        });
        let overlay = overlay_of_named(
            &estimates,
            &bl_refs,
            Some(&names[r]),
            run.info.mass.ixz,
            crit,
        );
        overlay.check_ixz(&run.info.mass).map_err(|m| {
            Error::Invalid(format!(
                "record {} ({}): the fitted Ixz breaks its inertia tensor: {m}",
                r + 1,
                names[r]
            ))
        })?;
        overlays.push(overlay);
    }
    let shared_overlay =
        overlay_of_named(&estimates, &bl_refs, None, runs[0].0.info.mass.ixz, crit);
    Ok(Campaign {
        method,
        verdict,
        effects,
        estimates,
        ambiguous,
        steps,
        records,
        residual_over_noise,
        hac_max_lag,
        max_effects: opts.max_effects,
        overlays,
        shared_overlay,
    })
}

/// The blocks' parameters fitted as `theta` (standard errors `se`), as reported, with
/// intervals of `critical` (each parameter's) standard errors; those whose column is zero
/// throughout left out.
fn estimates_of(
    blocks: &[&Block],
    theta: &[f64],
    se: &[f64],
    critical: &[f64],
    names: &[String],
) -> Vec<Estimate> {
    let mut out = Vec::new();
    let mut at = 0;
    for b in blocks {
        for ((rec, name), col) in b.names.iter().zip(&b.cols) {
            // A column that is zero throughout (a per-record aileron factor on a record with
            // the ailerons neutral) is not identified: no estimate, rather than a value
            // with a zero error.
            if col.iter().all(|v| v.iter().all(|x| *x == 0.0)) {
                at += 1;
                continue;
            }
            let value = b.effect.reported(theta[at]);
            out.push(Estimate {
                effect: b.effect,
                record: rec.map(|r| names[r].clone()),
                parameter: name.clone(),
                value,
                se: se[at],
                ci95: [value - critical[at] * se[at], value + critical[at] * se[at]],
            });
            at += 1;
        }
    }
    out
}

/// The overlay of the named effects for `record` (None: the shared effects only), an Ixz on
/// top of the record's own `run_ixz`.
fn overlay_of_named(
    estimates: &[Estimate],
    blocks: &[&Block],
    record: Option<&String>,
    run_ixz: f64,
    crit: &Criterion,
) -> Effects {
    let mut out = Effects::default();
    for b in blocks {
        if b.scope == Scope::PerRecord && record.is_none() {
            continue;
        }
        let params: Vec<(String, f64)> = estimates
            .iter()
            .filter(|x| x.effect == b.effect && (x.record.is_none() || x.record.as_ref() == record))
            .map(|x| (x.parameter.clone(), x.value))
            .collect();
        // Not identified on this record: the effect is left out of its overlay (a factor of
        // 0, a missing parameter's default, would remove the controls' power).
        if params.is_empty() {
            continue;
        }
        out = out.merged(&b.effect.overlay(&params, run_ixz, crit.tether_arm_ft));
    }
    out
}
