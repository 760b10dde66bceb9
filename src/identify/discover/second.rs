//! Two effects at once: a second effect named stepwise after the first, then the best pair of
//! all, each member significant and clean beside the other.

use super::criterion::{Candidate, Criterion};
use super::regress::Columns;
use super::stack::{Fit, Fitting, Singles};

/// Two effects named together: the first, the second, their joint fit, and the second's
/// [partial F, its critical value, share of the baseline's residual it removes].
pub(super) type Pair<'a> = (&'a Candidate, &'a Candidate, Fit, [f64; 3]);

/// The two effects the data hold beside `best` (the best effect alone), if they hold two.
///
/// Stepwise first: the effect whose columns, added to the best's, pass the same F test and
/// remove more than the same share of the baseline's residual, and are not rejected on what
/// the best leaves. Then the best pair of all (the lowest joint predicted squared error),
/// which need not hold the best effect (one effect alone can absorb parts of two). When no
/// effect passes stepwise, the pairs that hold the best are tried all the same: an effect
/// rejected alone (a tether whose CX and Cm disagree because another effect is in them) may
/// be clean beside it. (A pair without the best, tried then, can split one effect between
/// two: a static asymmetry and a rate damping took an aileron's roll on the campaign.)
pub(super) fn two_effects<'a>(
    fitting: &Fitting,
    ranking: &'a [Candidate],
    singles: &Singles,
    best: &'a Candidate,
    crit: &Criterion,
) -> Option<Pair<'a>> {
    let (rss0, nobs, w) = (fitting.rss0, fitting.nobs(), &fitting.w);
    let (fit_b, rss_b) = singles.of(best.effect);
    let res_b = fitting.after(&fit_b.cols, &fit_b.theta);
    let mut pick: Option<(f64, &Candidate, Fit, [f64; 3])> = None;
    for c in ranking
        .iter()
        .filter(|c| c.effect != best.effect && c.rejected.is_none())
    {
        let (fit_c, _) = singles.of(c.effect);
        let (union, tu, rss_u, f, fc) =
            fitting.add_columns(&fit_b.cols, rss_b, &fit_c.cols, crit.significance);
        let share = (rss_b - rss_u) / rss0.max(1e-300);
        let clean = c
            .effect
            .rejection(&fit_c.cols, &res_b, w, crit.tether_consistency)
            .is_none();
        if f > fc
            && share > crit.min_reduction
            && clean
            && pick.as_ref().is_none_or(|p| rss_u < p.0)
        {
            pick = Some((rss_u, c, fit_b.joined(fit_c, union, tu), [f, fc, share]));
        }
    }
    let sigma2 = rss0 / nobs;
    let pse_of = |rss: f64, p: usize, neff: f64| rss / nobs + 2.0 * sigma2 * p as f64 / neff;
    let neff = best.effective_observations;
    let mut top = pick.map(|(rss_pick, c, fit_pick, stats)| {
        (
            pse_of(rss_pick, fit_pick.cols.len(), neff),
            best,
            c,
            fit_pick,
            stats,
        )
    });
    // A pair must predict better than the stepwise pair, or with none, than the best
    // effect alone.
    let stepwise_found = top.is_some();
    let mut bar = top.as_ref().map_or(best.pse, |t| t.0);
    for (i, x) in ranking.iter().enumerate() {
        for y in &ranking[i + 1..] {
            if !stepwise_found && x.effect != best.effect && y.effect != best.effect {
                continue;
            }
            let (fit_x, rss_x) = singles.of(x.effect);
            let (fit_y, rss_y) = singles.of(y.effect);
            let (xc, yc) = (&fit_x.cols, &fit_y.cols);
            // The second member (the one ranked lower alone) must add significantly, and the
            // first must add to it as well: each member significant beside the other.
            let (union, tu, rss_u, f, fc) = fitting.add_columns(xc, rss_x, yc, crit.significance);
            let pse = pse_of(rss_u, union.len(), neff);
            if pse >= bar {
                continue;
            }
            let (.., f_x, fc_x) = fitting.add_columns(yc, rss_y, xc, crit.significance);
            if f_x <= fc_x {
                continue;
            }
            let share = (rss_x - rss_u) / rss0.max(1e-300);
            let px = xc.len();
            let joint = (&union, &tu[..], rss_u);
            if f > fc
                && share > crit.min_reduction
                && x.score > x.threshold
                && x.reduction > crit.min_reduction
                && clean_beside(fitting, crit, (x, xc, 0), (yc, px), joint)
                && clean_beside(fitting, crit, (y, yc, px), (xc, 0), joint)
            {
                top = Some((pse, x, y, fit_x.joined(fit_y, union, tu), [f, fc, share]));
                bar = pse;
            }
        }
    }
    top.map(|t| (t.1, t.2, t.3, t.4))
}

/// Is pair member `m` (columns `mc` starting at `start` in the pair's joint fit `(union,
/// theta, rss)`) clean beside the other (columns `oc` starting at `other_start`)? Not
/// rejected on what the other's part of the joint fit leaves; and, when rejected alone, owing
/// its place to the columns its rejection test checks (a tether significant by its down force
/// alone, a CZ discrepancy that a tunnel-speed error makes too, with no rearward pull, is no
/// tether the data can confirm).
fn clean_beside(
    fitting: &Fitting,
    crit: &Criterion,
    (m, mc, start): (&Candidate, &Columns, usize),
    (oc, other_start): (&Columns, usize),
    (union, theta, rss): (&Columns, &[f64], f64),
) -> bool {
    let other = &theta[other_start..other_start + oc.len()];
    m.effect
        .rejection(
            mc,
            &fitting.after(oc, other),
            &fitting.w,
            crit.tether_consistency,
        )
        .is_none()
        && (m.rejected.is_none()
            || m.effect.checked_columns().iter().all(|&j| {
                fitting.column_significant(union, theta, rss, start + j, crit.significance)
            }))
}
