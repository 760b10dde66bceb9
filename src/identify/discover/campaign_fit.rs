//! The pieces of a campaign's fit (`campaign`): each effect's column block over the stacked
//! records (shared, or one per record), joint fits of blocks, a block tested beside the others
//! and for cleanness, the alternative that does as well as a named effect, and the steady
//! tunnel-speed error added to the standard errors.

// Index loops over the six axes of parallel arrays read clearest as they are.
#![allow(clippy::needless_range_loop)]

use serde::Serialize;

use super::catalog::{Effect, Scope};
use super::criterion::Criterion;
use super::regress::{
    Columns, correction, correlation6, fit, partial_f, residual_after, weighted_after,
};
use super::stack::{Fitting, pitot_errors, steady_sd};
use super::verdict::separating_run;

const ALL_AXES: [usize; 6] = [0, 1, 2, 3, 4, 5];

/// A named effect the records cannot tell from another.
#[derive(Debug, Clone, Serialize)]
pub struct Ambiguity {
    pub named: Effect,
    pub with: Effect,
    /// Partial F of the named effect's columns added to the others and the alternative, and
    /// its critical value at `Criterion::ambiguity_significance` (not significant: the
    /// alternative does as well).
    pub encompassing_f: [f64; 2],
    /// Correlation of the two corrections over the campaign.
    pub correlation: f64,
    /// The kind of record that would tell them apart.
    pub separating_run: String,
    /// The alternative's parameters fitted in the named effect's place (as reported; a
    /// per-record effect's, the mean over the records).
    #[serde(serialize_with = "super::verdict::named_as_map")]
    pub with_parameters: Vec<(String, f64)>,
}

/// An effect's columns over the stacked records under given axis weights, with the record
/// and name of each column's parameter.
pub(super) struct Block {
    pub effect: Effect,
    pub scope: Scope,
    pub cols: Columns,
    pub names: Vec<(Option<usize>, String)>,
    /// `dcoef[j][run]`: column j's nuisance coefficients in each run (for the pitot errors
    /// fitted with the effects).
    pub dcoef: Vec<Vec<Vec<f64>>>,
}

pub(super) fn block(fitting: &Fitting, w: &[f64; 6], effect: Effect, scope: Scope) -> Block {
    let ci = effect.index();
    let names = &fitting.parts[0].candidates[ci].0;
    let (over_all, coefs): (Columns, Vec<Vec<Vec<f64>>>) = (0..names.len())
        .map(|j| fitting.column_with_coefs(w, ci, j))
        .unzip();
    scoped(fitting, effect, scope, names, over_all, coefs)
}

/// Ixz's block with its column of the measured rates and accelerations
/// (`Part::ixz_measured`): the regressor of its instrumental-variable estimate, whose
/// instrument is the block `block` makes.
pub(super) fn measured_ixz_block(fitting: &Fitting, w: &[f64; 6], scope: Scope) -> Block {
    let ci = Effect::Ixz.index();
    let names = &fitting.parts[0].candidates[ci].0;
    let (col, coefs) = fitting.ixz_measured_with_coefs(w);
    scoped(fitting, Effect::Ixz, scope, names, vec![col], vec![coefs])
}

/// A block of the stacked columns `over_all` (with their nuisance coefficients `coefs`), one
/// set for the campaign or, per record, each record's own copy.
fn scoped(
    fitting: &Fitting,
    effect: Effect,
    scope: Scope,
    names: &[String],
    over_all: Columns,
    coefs: Vec<Vec<Vec<f64>>>,
) -> Block {
    match scope {
        Scope::Shared => Block {
            effect,
            scope,
            cols: over_all,
            names: names.iter().map(|n| (None, n.clone())).collect(),
            dcoef: coefs,
        },
        Scope::PerRecord => {
            // Each record's own copy of the columns, zero on the other records' samples (the
            // nuisance is projected off per record, so this is the record's column projected).
            let off = &fitting.offsets;
            let runs = fitting.parts.len();
            let (mut cols, mut out, mut dcoef) = (Vec::new(), Vec::new(), Vec::new());
            for r in 0..runs {
                for (j, n) in names.iter().enumerate() {
                    let mut c = vec![[0.0; 6]; over_all[j].len()];
                    c[off[r]..off[r + 1]].copy_from_slice(&over_all[j][off[r]..off[r + 1]]);
                    cols.push(c);
                    out.push((Some(r), n.clone()));
                    dcoef.push(
                        (0..runs)
                            .map(|q| {
                                if q == r {
                                    coefs[j][q].clone()
                                } else {
                                    vec![0.0; coefs[j][q].len()]
                                }
                            })
                            .collect(),
                    );
                }
            }
            Block {
                effect,
                scope,
                cols,
                names: out,
                dcoef,
            }
        }
    }
}

/// The joint fit of `regressors` by instrumental variables, `instruments` block for block
/// (the same blocks but where a regressor's noise is shared with the residual's):
/// theta = (Z' W X)^-1 Z' W y. Where every instrument is its regressor this is `joint`.
pub(super) fn joint_iv(
    res: &[[f64; 6]],
    w: &[f64; 6],
    instruments: &[&Block],
    regressors: &[&Block],
) -> Joint {
    use nalgebra::{DMatrix, DVector};
    let z: Columns = instruments
        .iter()
        .flat_map(|b| b.cols.iter().cloned())
        .collect();
    let x: Columns = regressors
        .iter()
        .flat_map(|b| b.cols.iter().cloned())
        .collect();
    assert_eq!(z.len(), x.len(), "one instrument for each regressor");
    let p = x.len();
    if p == 0 {
        return joint(res, w, &[]);
    }
    let mut a = DMatrix::<f64>::zeros(p, p);
    let mut b = DVector::<f64>::zeros(p);
    for i in 0..res.len() {
        for k in 0..6 {
            for j in 0..p {
                let zw = w[k] * z[j][i][k];
                b[j] += zw * res[i][k];
                for l in 0..p {
                    a[(j, l)] += zw * x[l][i][k];
                }
            }
        }
    }
    // A column zero throughout (a per-record factor that does not act on a record) has no
    // estimate: the pseudo-inverse leaves it at 0, as `fit` does.
    let theta: Vec<f64> = a
        .clone()
        .lu()
        .solve(&b)
        .or_else(|| a.pseudo_inverse(1e-12).ok().map(|inv| inv * &b))
        .map_or(vec![0.0; p], |t| t.iter().copied().collect());
    let rss = weighted_after(res, &x, &theta, w)
        .iter()
        .map(|v| v.iter().map(|e| e * e).sum::<f64>())
        .sum();
    Joint {
        cols: x,
        theta,
        rss,
    }
}

/// A joint fit of some blocks.
pub(super) struct Joint {
    pub cols: Columns,
    pub theta: Vec<f64>,
    pub rss: f64,
}

pub(super) fn joint(res: &[[f64; 6]], w: &[f64; 6], blocks: &[&Block]) -> Joint {
    let cols: Columns = blocks.iter().flat_map(|b| b.cols.iter().cloned()).collect();
    if cols.is_empty() {
        let rss = weighted_after(res, &[], &[], w)
            .iter()
            .map(|x| x.iter().map(|v| v * v).sum::<f64>())
            .sum();
        return Joint {
            cols,
            theta: Vec::new(),
            rss,
        };
    }
    let (theta, rss) = fit(&cols, res, w, &ALL_AXES);
    Joint { cols, theta, rss }
}

/// Is block `b` clean on `left` (the residual the other named effects leave)? A tether must
/// explain CX and Cm with one force per record: the rearward forces fitted to CX alone and to
/// Cm alone must agree within `consistency` of their mean (as vectors over the records).
pub(super) fn clean(b: &Block, left: &[[f64; 6]], w: &[f64; 6], consistency: f64) -> bool {
    if b.effect != Effect::Tether {
        return true;
    }
    let cols: Columns = b
        .names
        .iter()
        .zip(&b.cols)
        .filter(|((_, n), _)| n == "rearward_lb")
        .map(|(_, c)| c.clone())
        .collect();
    let (fx, _) = fit(&cols, left, w, &[0]);
    let (fm, _) = fit(&cols, left, w, &[4]);
    let gap = fx
        .iter()
        .zip(&fm)
        .map(|(a, b)| (a - b).powi(2))
        .sum::<f64>();
    let mean = fx
        .iter()
        .zip(&fm)
        .map(|(a, b)| (0.5 * (a + b)).powi(2))
        .sum::<f64>();
    gap.sqrt() <= consistency * mean.sqrt().max(1e-9)
}

/// The residual once the blocks other than `skip` in `blocks` (fitted jointly as `j`) are
/// taken off.
pub(super) fn left_by_others(
    res: &[[f64; 6]],
    blocks: &[&Block],
    j: &Joint,
    skip: usize,
) -> Vec<[f64; 6]> {
    let (mut cols, mut theta) = (Vec::new(), Vec::new());
    let mut at = 0;
    for (i, b) in blocks.iter().enumerate() {
        let p = b.cols.len();
        if i != skip {
            cols.extend(b.cols.iter().cloned());
            theta.extend_from_slice(&j.theta[at..at + p]);
        }
        at += p;
    }
    residual_after(res, &cols, &theta)
}

/// Block `i` of `blocks` tested beside the others: (F, critical F, share of `rss0`).
pub(super) fn beside(
    fitting: &Fitting,
    blocks: &[&Block],
    all: &Joint,
    i: usize,
    significance: f64,
) -> (f64, f64, f64) {
    let others: Vec<&Block> = (0..blocks.len())
        .filter(|&k| k != i)
        .map(|k| blocks[k])
        .collect();
    let o = joint(&fitting.res, &fitting.w, &others);
    let e = weighted_after(&fitting.res, &all.cols, &all.theta, &fitting.w);
    let (f, fc, _) = partial_f(
        o.rss,
        all.rss,
        blocks[i].cols.len(),
        fitting.kn + o.cols.len(),
        &e,
        &fitting.offsets,
        significance,
    );
    (f, fc, (o.rss - all.rss) / fitting.rss0.max(1e-300))
}

/// The standard errors `se` with each record's steady tunnel-speed error added in quadrature,
/// as the single-run discovery does (`select::NamedErrors`): the pitot errors are estimated
/// about their mean, so a steady error stays in the residual where an effect that shifts CZ
/// and Cm takes it up, and no residual shows it. Its shift of the parameters per ft/s
/// (`stack::steady_tunnel_shift`) times the standard deviation of the mean of the record's
/// estimated errors (fitted with the named effects), taken as independent.
pub(super) fn with_steady_tunnel_error(
    fitting: &Fitting,
    w: &[f64; 6],
    delta: &[Vec<f64>],
    blocks: &[Block],
    j: &Joint,
    se: Vec<f64>,
) -> Vec<f64> {
    if j.cols.is_empty() {
        return se;
    }
    let dcoef: Vec<Vec<Vec<f64>>> = blocks
        .iter()
        .flat_map(|b| b.dcoef.iter().cloned())
        .collect();
    let fit = super::stack::Fit {
        effect: blocks[0].effect,
        cols: j.cols.clone(),
        theta: j.theta.clone(),
        dcoef,
    };
    let shift = super::stack::steady_tunnel_shift(&fitting.parts, &fitting.offsets, w, &fit);
    let sd: Vec<f64> = fitting
        .parts
        .iter()
        .enumerate()
        .map(|(r, part)| steady_sd(&pitot_errors(part, &delta[r], Some(&fit), r)))
        .collect();
    se.iter()
        .enumerate()
        .map(|(p, s)| {
            let tunnel: f64 = shift
                .iter()
                .zip(&sd)
                .map(|(d, sd)| (d[p] * sd).powi(2))
                .sum();
            (s * s + tunnel).sqrt()
        })
        .collect()
}

/// Another effect that does as well as named effect `i`: significant in its place beside the
/// others, and either the named effect adds nothing significant to it (the encompassing test)
/// or their corrections correlate at `Criterion::ambiguity_correlation` or more. The most
/// significant such alternative.
pub(super) fn alternative(
    fitting: &Fitting,
    crit: &Criterion,
    named: &[&Block],
    all: &Joint,
    i: usize,
    blocks: &[Block],
    floor_beside: f64,
) -> Option<Ambiguity> {
    let (res, w) = (&fitting.res, &fitting.w);
    let floor = if named.len() > 1 {
        floor_beside
    } else {
        crit.min_reduction
    };
    let others: Vec<&Block> = (0..named.len())
        .filter(|&k| k != i)
        .map(|k| named[k])
        .collect();
    let o = joint(res, w, &others);
    // The named effect's own correction in the joint fit.
    let at: usize = named[..i].iter().map(|b| b.cols.len()).sum();
    let p_i = named[i].cols.len();
    let own = correction(&named[i].cols, &all.theta[at..at + p_i], res.len());
    let mut best: Option<(f64, Ambiguity)> = None;
    for c in blocks
        .iter()
        .filter(|c| named.iter().all(|b| b.effect != c.effect))
    {
        let mut with = others.clone();
        with.push(c);
        let jc = joint(res, w, &with);
        let ew = weighted_after(res, &jc.cols, &jc.theta, w);
        let (f, fc, _) = partial_f(
            o.rss,
            jc.rss,
            c.cols.len(),
            fitting.kn + o.cols.len(),
            &ew,
            &fitting.offsets,
            crit.significance,
        );
        let share = (o.rss - jc.rss) / fitting.rss0.max(1e-300);
        if !(f > fc && share > floor) {
            continue;
        }
        if !clean(
            c,
            &left_by_others(res, &with, &jc, with.len() - 1),
            w,
            crit.tether_consistency,
        ) {
            continue;
        }
        let mut enc_blocks = with.clone();
        enc_blocks.push(named[i]);
        let je = joint(res, w, &enc_blocks);
        let ee = weighted_after(res, &je.cols, &je.theta, w);
        let (fe, fce, _) = partial_f(
            jc.rss,
            je.rss,
            p_i,
            fitting.kn + jc.cols.len(),
            &ee,
            &fitting.offsets,
            crit.ambiguity_significance,
        );
        let pc = c.cols.len();
        let theirs = correction(&c.cols, &jc.theta[jc.theta.len() - pc..], res.len());
        let r = correlation6(&own, &theirs);
        let theta_c = &jc.theta[jc.theta.len() - pc..];
        let with_parameters: Vec<(String, f64)> = c
            .effect
            .parameters()
            .into_iter()
            .map(|name| {
                let v: Vec<f64> = c
                    .names
                    .iter()
                    .zip(theta_c)
                    .filter(|((_, n), _)| *n == name)
                    .map(|(_, t)| *t)
                    .collect();
                let mean = v.iter().sum::<f64>() / v.len().max(1) as f64;
                (name, c.effect.reported(mean))
            })
            .collect();
        if (fe <= fce || r.abs() >= crit.ambiguity_correlation)
            && best.as_ref().is_none_or(|b| f / fc > b.0)
        {
            best = Some((
                f / fc,
                Ambiguity {
                    named: named[i].effect,
                    with: c.effect,
                    encompassing_f: [fe, fce],
                    correlation: r,
                    separating_run: separating_run(named[i].effect, c.effect, r),
                    with_parameters,
                },
            ));
        }
    }
    best.map(|b| b.1)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn one_column(cols: Columns) -> Block {
        Block {
            effect: Effect::Ixz,
            scope: Scope::Shared,
            names: vec![(None, "x".into())],
            dcoef: vec![Vec::new()],
            cols,
        }
    }

    #[test]
    fn instruments_remove_the_bias_of_noise_the_regressor_shares_with_the_residual() {
        // y = theta x_m + e with x_m = s + u and e = -0.5 u + v: the regressor's noise u is in
        // the residual too (as the measured rates are in the reduced moments). Least squares
        // leans toward theta - 0.5 var(u) / (var(s) + var(u)) = 2 - 0.5 / 5 = 1.9; with the
        // clean signal s plus its own noise as the instrument the estimate is 2 within its
        // sampling error (about 0.002 here).
        let n = 20_000;
        let mut seed = 0x2545_f491_4f6c_dd1d_u64;
        let mut gauss = move || {
            let mut u = || {
                seed ^= seed << 13;
                seed ^= seed >> 7;
                seed ^= seed << 17;
                (seed >> 11) as f64 / (1u64 << 53) as f64
            };
            let (a, b) = (1.0 - u(), u());
            (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
        };
        let (mut xm, mut z, mut y) = (Vec::new(), Vec::new(), Vec::new());
        for _ in 0..n {
            let (s, u, v, q) = (2.0 * gauss(), gauss(), 0.1 * gauss(), 0.5 * gauss());
            let mut row = [0.0; 6];
            row[5] = s + u;
            xm.push(row);
            row[5] = s + q;
            z.push(row);
            let mut r = [0.0; 6];
            r[5] = 2.0 * (s + u) - 0.5 * u + v;
            y.push(r);
        }
        let w = [1.0; 6];
        let (x, zb) = (one_column(vec![xm]), one_column(vec![z]));
        let ols = joint(&y, &w, &[&x]);
        let iv = joint_iv(&y, &w, &[&zb], &[&x]);
        assert!((ols.theta[0] - 1.9).abs() < 0.01, "{}", ols.theta[0]);
        assert!((iv.theta[0] - 2.0).abs() < 0.01, "{}", iv.theta[0]);
        // Its own instrument, the fit is least squares.
        // Nothing named: nothing fitted, the residual whole.
        let none = joint_iv(&y, &w, &[], &[]);
        assert!(none.theta.is_empty());
        assert!((none.rss - joint(&y, &w, &[]).rss).abs() < 1e-9 * none.rss);
        let same = joint_iv(&y, &w, &[&x], &[&x]);
        assert!((same.theta[0] - ols.theta[0]).abs() < 1e-9);
        assert!((same.rss - ols.rss).abs() < 1e-6 * ols.rss);
    }
}
