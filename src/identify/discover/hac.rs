//! Newey-West (HAC) standard errors of a weighted fit over stacked records, and the fixed-b
//! critical values their intervals are read with: each parameter's error from its own
//! regressor's score series, the bandwidth by Andrews' plug-in raised to a share of each
//! record, never across two records.

// Index loops over parameters and axes of parallel arrays read clearest as they are.
#![allow(clippy::needless_range_loop)]

/// Heteroscedasticity- and autocorrelation-consistent (Newey-West) standard errors of a
/// weighted fit of the stacked records' residuals on `cols`, from the residuals `e` it leaves
/// (unweighted; `offsets`: where each record starts, and the end). Each parameter's error
/// follows its own regressor's score series, g_t = sum_k w_k x_t,k e_t,k, so a parameter whose
/// regressor varies slowly against a slow residual gets the wide interval it needs and one
/// that averages over fast noise keeps its narrow one; one n / n_eff factor for all cannot do
/// both. The sandwich (X'WX)^-1 S (X'WX)^-1 with S the Bartlett-weighted sum of the scores'
/// autocovariances up to each record's lag L, never across two records. L is Andrews' (1991)
/// plug-in for the Bartlett kernel under an AR(1) of each score series,
/// 1.1447 (alpha n)^(1/3), raised to `min_bandwidth_ratio` of the record (lag + 1 >= that
/// share of its samples; [`MIN_BANDWIDTH_RATIO`] for intervals), at most half the record.
/// `others`: nuisance parameters projected off before the fit, counted in the small-sample
/// factor. `instruments`: of an instrumental-variable fit (`campaign_fit::joint_iv`), whose
/// scores g_t are the instruments' and whose sandwich is (Z'WX)^-1 S (X'WZ)^-1; a
/// least-squares fit passes its regressors (`cols`) again.
pub fn hac_standard_errors(
    instruments: &[Vec<[f64; 6]>],
    cols: &[Vec<[f64; 6]>],
    e: &[[f64; 6]],
    w: &[f64; 6],
    offsets: &[usize],
    others: usize,
    min_bandwidth_ratio: f64,
) -> HacErrors {
    use nalgebra::DMatrix;
    let p = cols.len();
    let n = e.len();
    let mut a = DMatrix::<f64>::zeros(p, p);
    let mut g = vec![vec![0.0; p]; n];
    for i in 0..n {
        for k in 0..6 {
            for j in 0..p {
                g[i][j] += w[k] * instruments[j][i][k] * e[i][k];
                for l in 0..p {
                    a[(j, l)] += w[k] * instruments[j][i][k] * cols[l][i][k];
                }
            }
        }
    }
    let mut s = DMatrix::<f64>::zeros(p, p);
    let mut lag_max = 0;
    // Per parameter, over the records: the sum of each record's long-run variance of its
    // score (the diagonal of that record's part of S), of its squares, and of it times the
    // record's bandwidth ratio b.
    let (mut sum_d, mut sum_d2, mut sum_db) = (vec![0.0; p], vec![0.0; p], vec![0.0; p]);
    for seg in offsets.windows(2) {
        let g = &g[seg[0]..seg[1]];
        let m = g.len();
        if m < 2 {
            continue;
        }
        let lag = andrews_bartlett_lag(g)
            .max(((min_bandwidth_ratio * m as f64).ceil() as usize).saturating_sub(1))
            .min(m / 2);
        lag_max = lag_max.max(lag);
        let before: Vec<f64> = (0..p).map(|j| s[(j, j)]).collect();
        for l in 0..=lag {
            let weight = if l == 0 {
                1.0
            } else {
                1.0 - l as f64 / (lag + 1) as f64
            };
            for t in l..m {
                for j in 0..p {
                    for q in 0..p {
                        let v = g[t][j] * g[t - l][q];
                        s[(j, q)] += weight * v;
                        if l > 0 {
                            s[(q, j)] += weight * v;
                        }
                    }
                }
            }
        }
        // The Bartlett weights 1 - l / (lag + 1) are k(l / M) with M = lag + 1.
        let b = ((lag + 1) as f64 / m as f64).min(1.0);
        for j in 0..p {
            let d = (s[(j, j)] - before[j]).max(0.0);
            sum_d[j] += d;
            sum_d2[j] += d * d;
            sum_db[j] += d * b;
        }
    }
    let critical_975 = (0..p)
        .map(|j| {
            if sum_d2[j] <= 0.0 {
                return FIXED_B_BARTLETT_975[0];
            }
            let records = sum_d[j] * sum_d[j] / sum_d2[j];
            let excess = fixed_b_bartlett_975(sum_db[j] / sum_d[j]) - FIXED_B_BARTLETT_975[0];
            FIXED_B_BARTLETT_975[0] + excess / records.max(1.0)
        })
        .collect();
    // A column that does not act here (all zero) has no error to give; pseudo-inverse keeps
    // it from spoiling the others.
    let inv = a
        .clone()
        .try_inverse()
        .unwrap_or_else(|| a.pseudo_inverse(1e-12).unwrap_or(DMatrix::zeros(p, p)));
    let cov = &inv * s * inv.transpose();
    // Degrees of freedom as in the small-sample form of the estimator: n / (n - p - others),
    // `others` the nuisance parameters (the pitot errors) projected off before the fit.
    let nobs = (6 * n) as f64;
    let scale = nobs / (nobs - (p + others) as f64).max(1.0);
    HacErrors {
        se: (0..p)
            .map(|j| (scale * cov[(j, j)].max(0.0)).sqrt())
            .collect(),
        max_lag: lag_max,
        critical_975,
    }
}

/// What [`hac_standard_errors`] gives.
#[derive(Debug, Clone, PartialEq)]
pub struct HacErrors {
    /// Each parameter's standard error.
    pub se: Vec<f64>,
    /// The largest Newey-West lag used, in samples.
    pub max_lag: usize,
    /// Each parameter's two-sided 95% critical value for value / se under fixed-b asymptotics
    /// (Kiefer and Vogelsang 2005): the normal 1.96 holds only as the bandwidth ratio
    /// b = M / m tends to 0, and a Newey-West error of a finite record is biased low and
    /// noisy by an amount that grows with b, so intervals of 1.96 errors cover less than 95%.
    /// A parameter of one record gets that record's fixed-b value; one shared by K records,
    /// whose S sums K independent estimates, gets 1.96 plus the fixed-b excess over K (its
    /// variance estimate's relative variance falls as 1/K, and to first order the excess with
    /// it), K and b taken as the records' weights in the parameter's long-run variance give.
    pub critical_975: Vec<f64>,
}

/// The least bandwidth ratio b = (lag + 1) / samples of a Newey-West error whose interval is
/// read with its fixed-b critical value. Andrews' lag minimises the error's mean squared
/// error, not the interval's coverage: on a short record it leaves b near 0.1, and even with
/// the fixed-b value the intervals cover 88-93% (an AR(1) score of rho 0.3-0.85 on 120-400
/// samples); from b = 0.2 they cover 93-95% (90% at rho 0.85 and 120 samples), the wider
/// interval the price (the fixed-b literature's advice: a large b with its own critical
/// value).
pub const MIN_BANDWIDTH_RATIO: f64 = 0.2;

/// Kiefer and Vogelsang's (2005, Econometric Theory 21, table 1) fit of the fixed-b 97.5%
/// quantile of the t statistic with a Bartlett-kernel HAC error: c0 + c1 b + c2 b^2 + c3 b^3.
const FIXED_B_BARTLETT_975: [f64; 4] = [1.9600, 2.9694, 0.4160, -0.5324];

/// The fixed-b two-sided 95% critical value at bandwidth ratio `b` (0..1).
pub fn fixed_b_bartlett_975(b: f64) -> f64 {
    let b = b.clamp(0.0, 1.0);
    let [c0, c1, c2, c3] = FIXED_B_BARTLETT_975;
    c0 + b * (c1 + b * (c2 + b * c3))
}

/// Andrews' (1991) automatic lag for the Bartlett kernel, from AR(1) fits of each score
/// series `g[t][j]`: 1.1447 (alpha n)^(1/3) with
/// alpha = sum_j 4 rho_j^2 s_j^4 / ((1 - rho_j)^6 (1 + rho_j)^2) / sum_j s_j^4 / (1 - rho_j)^4,
/// rho_j kept below 0.97 (a score that barely changes over the record has no bandwidth of its
/// own to offer).
fn andrews_bartlett_lag(g: &[Vec<f64>]) -> usize {
    let m = g.len();
    let p = g.first().map_or(0, Vec::len);
    let (mut num, mut den) = (0.0, 0.0);
    for j in 0..p {
        let (mut xy, mut xx) = (0.0, 0.0);
        for t in 1..m {
            xy += g[t][j] * g[t - 1][j];
            xx += g[t - 1][j] * g[t - 1][j];
        }
        if xx <= 0.0 {
            continue;
        }
        let rho = (xy / xx).clamp(-0.97, 0.97);
        let s2 = (1..m)
            .map(|t| (g[t][j] - rho * g[t - 1][j]).powi(2))
            .sum::<f64>()
            / (m - 1) as f64;
        let s4 = s2 * s2;
        num += 4.0 * rho * rho * s4 / ((1.0 - rho).powi(6) * (1.0 + rho).powi(2));
        den += s4 / (1.0 - rho).powi(4);
    }
    if den <= 0.0 {
        return 0;
    }
    (1.1447 * (num / den * m as f64).cbrt()).ceil() as usize
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::identify::discover::regress::{fit, residual_after};

    /// Seeded unit-variance draws: a sum of 12 xorshift uniforms less 6.
    fn gaussian(seed: u64) -> impl FnMut() -> f64 {
        let mut state = seed;
        move || {
            (0..12)
                .map(|_| {
                    state ^= state << 13;
                    state ^= state >> 7;
                    state ^= state << 17;
                    (state >> 11) as f64 / (1u64 << 53) as f64
                })
                .sum::<f64>()
                - 6.0
        }
    }

    #[test]
    fn fixed_b_intervals_of_a_short_ar1_record_cover_95_percent_where_normal_ones_do_not() {
        // The mean of 120 samples of an AR(1) (rho 0.7) fitted as a constant, over 2000
        // seeded draws of two records: a Newey-West error at Andrews' lag alone (b about 0.1)
        // is biased low and noisy on so short a record, and +/- 1.96 of it covers the true
        // mean (0) well under 95% of the time (0.87). At a bandwidth ratio of at least
        // MIN_BANDWIDTH_RATIO with the fixed-b critical value, a parameter of each record
        // (per record) and one shared by both cover 93-97%, the shared one with about half
        // the per-record excess over 1.96.
        let (n, rho, draws) = (120, 0.7_f64, 2000);
        let mut gauss = gaussian(11);
        let w = [1.0; 6];
        let one = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let zero = [0.0; 6];
        let offsets = [0, n, 2 * n];
        let own: Vec<Vec<[f64; 6]>> = (0..2)
            .map(|r| {
                (0..2 * n)
                    .map(|i| if i / n == r { one } else { zero })
                    .collect()
            })
            .collect();
        let shared = vec![vec![one; 2 * n]];
        // Counts of intervals covering 0: Andrews' lag with 1.96, per record, shared.
        let (mut old, mut own_in, mut shared_in) = (0, 0, 0);
        let (mut excess_own, mut excess_shared) = (0.0, 0.0);
        for _ in 0..draws {
            let mut y = Vec::with_capacity(2 * n);
            for _ in 0..2 {
                let mut x = gauss() / (1.0 - rho * rho).sqrt();
                for _ in 0..n {
                    y.push([x, 0.0, 0.0, 0.0, 0.0, 0.0]);
                    x = rho * x + gauss();
                }
            }
            let (theta, _) = fit(&own, &y, &w, &[0]);
            let e = residual_after(&y, &own, &theta);
            let andrews = hac_standard_errors(&own, &own, &e, &w, &offsets, 0, 0.0);
            let hac = hac_standard_errors(&own, &own, &e, &w, &offsets, 0, MIN_BANDWIDTH_RATIO);
            for j in 0..2 {
                old += (theta[j].abs() <= 1.96 * andrews.se[j]) as usize;
                own_in += (theta[j].abs() <= hac.critical_975[j] * hac.se[j]) as usize;
                excess_own += (hac.critical_975[j] - 1.96) / 2.0;
            }
            let (ts, _) = fit(&shared, &y, &w, &[0]);
            let es = residual_after(&y, &shared, &ts);
            let hs =
                hac_standard_errors(&shared, &shared, &es, &w, &offsets, 0, MIN_BANDWIDTH_RATIO);
            shared_in += (ts[0].abs() <= hs.critical_975[0] * hs.se[0]) as usize;
            excess_shared += hs.critical_975[0] - 1.96;
        }
        let share = |k: usize, of: usize| k as f64 / of as f64;
        let (old, own_in, shared_in) = (
            share(old, 2 * draws),
            share(own_in, 2 * draws),
            share(shared_in, draws),
        );
        assert!(old < 0.9, "Andrews' lag with 1.96 covers {old}");
        assert!((0.93..=0.97).contains(&own_in), "per record: {own_in}");
        assert!((0.93..=0.97).contains(&shared_in), "shared: {shared_in}");
        let ratio = excess_shared / excess_own;
        assert!(
            (0.35..0.65).contains(&ratio),
            "shared over per-record excess {ratio}"
        );
    }

    #[test]
    fn newey_west_errors_follow_the_long_run_variance_of_an_ar1_residual() {
        // The mean of an AR(1) series (rho 0.8, unit innovations) fitted as a constant: its
        // true standard error is that of the long-run variance, sigma^2 / (1 - rho)^2 with
        // sigma^2 the innovations' variance, over n; the iid formula is sqrt((1 + rho) /
        // (1 - rho)) = 3 times too small. The HAC errors must match the spread of the fitted
        // means over seeded draws.
        let (n, rho, draws) = (2000, 0.8, 200);
        let mut gauss = gaussian(7);
        let col = vec![vec![[1.0, 0.0, 0.0, 0.0, 0.0, 0.0]; n]];
        let w = [1.0; 6];
        let (mut thetas, mut hac) = (Vec::new(), 0.0);
        for _ in 0..draws {
            let mut x = 0.0;
            let y: Vec<[f64; 6]> = (0..n)
                .map(|_| {
                    x = rho * x + gauss();
                    [x, 0.0, 0.0, 0.0, 0.0, 0.0]
                })
                .collect();
            let (theta, _) = fit(&col, &y, &w, &[0]);
            let e = residual_after(&y, &col, &theta);
            hac += hac_standard_errors(&col, &col, &e, &w, &[0, n], 0, 0.0).se[0] / draws as f64;
            thetas.push(theta[0]);
        }
        let mean = thetas.iter().sum::<f64>() / draws as f64;
        let spread =
            (thetas.iter().map(|t| (t - mean).powi(2)).sum::<f64>() / (draws - 1) as f64).sqrt();
        let long_run = 1.0 / (1.0 - rho) / (n as f64).sqrt();
        assert!(
            (spread / long_run - 1.0).abs() < 0.15,
            "spread {spread}, long-run {long_run}"
        );
        assert!(
            (hac / long_run - 1.0).abs() < 0.15,
            "HAC {hac}, long-run {long_run}"
        );
    }
}
