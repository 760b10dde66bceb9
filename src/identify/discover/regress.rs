//! The statistics of discovery: weighted least squares over the six axes, the reduction's
//! low-pass applied to model and regressors alike, the effective sample size of serially
//! correlated residuals, the partial F test, and the pitot record's errors as nuisance
//! parameters projected off (Frisch-Waugh-Lovell).

// Index loops over the six axes of parallel arrays read clearest as they are.
#![allow(clippy::needless_range_loop)]

use statrs::distribution::{ContinuousCDF, FisherSnedecor};

use crate::error::{Error, Result};
use crate::identify::measure::{
    ReduceOptions, Reduced, Run, RunInfo, fourier_lowpass, hat_weights, pitot_updates,
};
use crate::model::aero::AeroModel;

/// A reduced sample in the fit.
pub struct Sample {
    /// Residual measured - model, six axes.
    pub res: [f64; 6],
    /// qbar S, lb per unit coefficient.
    pub qs: f64,
    pub r: Reduced,
}

impl Sample {
    /// A reduced sample of the run described by `info`, before any residual is known.
    pub fn at(info: &RunInfo, r: &Reduced) -> Sample {
        Sample {
            res: [0.0; 6],
            qs: info.qbar_s(r.v_fps),
            r: *r,
        }
    }
}

/// The baseline model's coefficients at a reduced sample.
pub fn model_coeffs(model: &AeroModel, r: &Reduced) -> [f64; 6] {
    model.eval(&r.aero_state()).coeffs
}

/// One regressor column per parameter: a 6-vector per sample.
pub type Columns = Vec<Vec<[f64; 6]>>;

/// Weighted least squares of `res` on `cols` (axis weights `w`): parameters and RSS after.
pub fn fit(
    cols: &[Vec<[f64; 6]>],
    res: &[[f64; 6]],
    w: &[f64; 6],
    axes: &[usize],
) -> (Vec<f64>, f64) {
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
pub fn lowpass6(v: &[[f64; 6]], rate_hz: f64, cutoff_hz: f64) -> Vec<[f64; 6]> {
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

/// [`effective_count`] of stacked runs' residuals `e`, each run on its own samples (no lag
/// pairs across two runs); `offsets`: where each run starts, and the end.
pub fn effective_count_runs(e: &[[f64; 6]], offsets: &[usize]) -> f64 {
    offsets
        .windows(2)
        .map(|w| effective_count(&e[w[0]..w[1]]))
        .sum()
}

/// The partial F test of a fit against a nested one: (F, critical F at `significance`,
/// effective observations). `rss0`, `rss1`: weighted residual sums of squares without and
/// with the `p` tested parameters, `others` the parameters both fits have; `e1`: the weighted
/// residuals of the larger fit, whose serial correlation sets the effective observations;
/// `offsets`: where each run's samples start in it (and the end).
pub fn partial_f(
    rss0: f64,
    rss1: f64,
    p: usize,
    others: usize,
    e1: &[[f64; 6]],
    offsets: &[usize],
    significance: f64,
) -> (f64, f64, f64) {
    let nobs = 6.0 * e1.len() as f64;
    let neff = effective_count_runs(e1, offsets).clamp((p + others) as f64 + 2.0, nobs);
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
/// updates' times, the columns of all but the last (the errors sum to zero), and the column
/// of a steady error (1 ft/s at every update: the sum of them all), which the data cannot
/// tell from an effect and so add to its uncertainty.
pub fn tunnel_columns(
    run: &Run,
    rows: &[Reduced],
    base: &AeroModel,
    model: &[[f64; 6]],
    reduce: &ReduceOptions,
    keep: &[usize],
    spacing_s: f64,
) -> Result<(Vec<f64>, Columns, Vec<[f64; 6]>)> {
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
    // The steady column: the hat weights sum to one at every sample, so the sum of all the
    // columns is the residual's change for 1 ft/s at every update.
    let mut steady = vec![[0.0; 6]; keep.len()];
    for c in &cols {
        for (s, v) in steady.iter_mut().zip(c) {
            for k in 0..6 {
                s[k] += v[k];
            }
        }
    }
    // Only the errors' variation about their mean: a steady bias of the tunnel speed scales
    // CZ and Cm together, like an effect that shifts them (the elevator's), and cannot be
    // told from one; the record's noise averages out over the updates. So the errors are
    // constrained to sum to zero: the last is minus the sum of the others.
    // With one update (or none) used there is nothing to estimate.
    let Some(last) = cols.pop().filter(|_| !cols.is_empty()) else {
        return Ok((Vec::new(), Vec::new(), Vec::new()));
    };
    for c in cols.iter_mut() {
        for (v, l) in c.iter_mut().zip(&last) {
            for k in 0..6 {
                v[k] -= l[k];
            }
        }
    }
    Ok((times, cols, steady))
}

/// Weighted projection off the nuisance columns (Frisch-Waugh-Lovell): fitting an effect to
/// the projected residual with projected regressors gives the same parameters and residual as
/// fitting it jointly with the nuisance parameters. Returns the projected series and the
/// nuisance coefficients of `y`.
pub fn project_off(nuisance: &Columns, w: &[f64; 6], y: &[[f64; 6]]) -> (Vec<[f64; 6]>, Vec<f64>) {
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

/// The correction fitted columns make: theta . cols at every sample.
pub fn correction(cols: &[Vec<[f64; 6]>], theta: &[f64], n: usize) -> Vec<[f64; 6]> {
    (0..n)
        .map(|i| {
            [0, 1, 2, 3, 4, 5].map(|k| (0..theta.len()).map(|j| theta[j] * cols[j][i][k]).sum())
        })
        .collect()
}

/// The residuals less the correction of fitted columns (unweighted).
pub fn residual_after(res: &[[f64; 6]], cols: &[Vec<[f64; 6]>], theta: &[f64]) -> Vec<[f64; 6]> {
    res.iter()
        .zip(correction(cols, theta, res.len()))
        .map(|(r, c)| [0, 1, 2, 3, 4, 5].map(|k| r[k] - c[k]))
        .collect()
}

/// Standard errors of a weighted fit's parameters: the residual sum of squares `rss` over the
/// effective degrees of freedom (`neff` effective observations less the parameters and
/// `others` nuisance parameters) times (X' W X)^-1; and Student's t 97.5% quantile for them.
pub fn standard_errors(
    cols: &[Vec<[f64; 6]>],
    w: &[f64; 6],
    rss: f64,
    neff: f64,
    others: usize,
) -> (Vec<f64>, f64) {
    use statrs::distribution::StudentsT;
    let df = (neff - (cols.len() + others) as f64).max(1.0);
    let t975 = StudentsT::new(0.0, 1.0, df).map_or(1.96, |d| d.inverse_cdf(0.975));
    let se = inverse_diagonal(cols, w, &[0, 1, 2, 3, 4, 5])
        .iter()
        .map(|v| (rss / df * v.max(0.0)).sqrt())
        .collect();
    (se, t975)
}

/// Weighted residuals after subtracting the fitted correction.
pub fn weighted_after(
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

/// The diagonal of (X' W X)^-1 for the columns `cols` (axis weights `w`): with the residual
/// variance, the parameters' variances.
pub fn inverse_diagonal(cols: &[Vec<[f64; 6]>], w: &[f64; 6], axes: &[usize]) -> Vec<f64> {
    let p = cols.len();
    let n = cols.first().map_or(0, Vec::len);
    let mut a = vec![vec![0.0; p]; p];
    for i in 0..n {
        for &k in axes {
            for j in 0..p {
                for l in 0..p {
                    a[j][l] += w[k] * cols[j][i][k] * cols[l][i][k];
                }
            }
        }
    }
    (0..p)
        .map(|j| {
            let mut e = vec![0.0; p];
            e[j] = 1.0;
            crate::identify::measure::solve_linear(a.clone(), e)[j]
        })
        .collect()
}

/// A moving-block bootstrap of the fit of `res` on `cols`: `draws` refits to the fitted
/// values plus residual blocks of `block` samples drawn (with a fixed seed) from the same
/// run (`offsets`), so the residuals' serial correlation is kept. The standard deviation of
/// each parameter over the draws.
pub fn bootstrap_se(
    cols: &[Vec<[f64; 6]>],
    res: &[[f64; 6]],
    w: &[f64; 6],
    theta: &[f64],
    offsets: &[usize],
    block: usize,
    draws: usize,
) -> Vec<f64> {
    let axes = [0, 1, 2, 3, 4, 5];
    let fitted = correction(cols, theta, res.len());
    let resid = residual_after(res, cols, theta);
    // SplitMix64, seeded once: the report is the same on every run.
    let mut state: u64 = 0x005E_ED0F_B007;
    let mut next = move || {
        state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    };
    let block = block.max(1);
    let p = theta.len();
    let (mut sum, mut sq) = (vec![0.0; p], vec![0.0; p]);
    for _ in 0..draws {
        let mut star = fitted.clone();
        for seg in offsets.windows(2) {
            let (lo, hi) = (seg[0], seg[1]);
            let len = hi - lo;
            let mut i = lo;
            while i < hi {
                let start = lo + (next() % len.saturating_sub(block).max(1) as u64) as usize;
                for j in 0..block.min(hi - i) {
                    let src = (start + j).min(hi - 1);
                    for k in 0..6 {
                        star[i + j][k] += resid[src][k];
                    }
                }
                i += block;
            }
        }
        let (t, _) = fit(cols, &star, w, &axes);
        for j in 0..p {
            sum[j] += t[j];
            sq[j] += t[j] * t[j];
        }
    }
    let b = draws.max(2) as f64;
    (0..p)
        .map(|j| ((sq[j] - sum[j] * sum[j] / b) / (b - 1.0)).max(0.0).sqrt())
        .collect()
}

/// How far the weighted residuals `e` (per run: `offsets`) stand above the noise floor: the
/// variance of their moving average over `l` samples (the slow part, where a discrepancy the
/// fit did not explain lives), over the variance of what is left (the fast part, the
/// measurement noise through the reduction) divided by `l`, which is what white noise would
/// leave in the slow part. White noise gives about 1; the reduction's noise, mostly fast,
/// gives 0.1-0.3 on the seeded campaign; a smooth discrepancy, far more.
pub fn residual_over_noise(e: &[[f64; 6]], offsets: &[usize], l: usize) -> f64 {
    let (mut slow, mut fast, mut n) = (0.0, 0.0, 0usize);
    for w in offsets.windows(2) {
        let run = &e[w[0]..w[1]];
        if run.len() < 2 * l + 1 {
            continue;
        }
        let h = l / 2;
        for i in h..run.len() - h {
            for k in 0..6 {
                let m = (i - h..i - h + l).map(|j| run[j][k]).sum::<f64>() / l as f64;
                slow += m * m;
                fast += (run[i][k] - m).powi(2);
            }
            n += 1;
        }
    }
    if n == 0 {
        return 0.0;
    }
    (slow / n as f64) / ((fast / n as f64) / l as f64).max(1e-300)
}

/// The correlation of two corrections over all samples and the six axes (unweighted): near
/// 1, the data cannot tell the two effects apart.
pub fn correlation6(a: &[[f64; 6]], b: &[[f64; 6]]) -> f64 {
    let (mut ab, mut aa, mut bb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        for k in 0..6 {
            ab += x[k] * y[k];
            aa += x[k] * x[k];
            bb += y[k] * y[k];
        }
    }
    ab / (aa * bb).sqrt().max(1e-300)
}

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
/// factor.
pub fn hac_standard_errors(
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
                g[i][j] += w[k] * cols[j][i][k] * e[i][k];
                for l in 0..p {
                    a[(j, l)] += w[k] * cols[j][i][k] * cols[l][i][k];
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
    let cov = &inv * s * &inv;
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
        let mut state: u64 = 11;
        let mut gauss = move || {
            (0..12)
                .map(|_| {
                    state ^= state << 13;
                    state ^= state >> 7;
                    state ^= state << 17;
                    (state >> 11) as f64 / (1u64 << 53) as f64
                })
                .sum::<f64>()
                - 6.0
        };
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
            let andrews = hac_standard_errors(&own, &e, &w, &offsets, 0, 0.0);
            let hac = hac_standard_errors(&own, &e, &w, &offsets, 0, MIN_BANDWIDTH_RATIO);
            for j in 0..2 {
                old += (theta[j].abs() <= 1.96 * andrews.se[j]) as usize;
                own_in += (theta[j].abs() <= hac.critical_975[j] * hac.se[j]) as usize;
                excess_own += (hac.critical_975[j] - 1.96) / 2.0;
            }
            let (ts, _) = fit(&shared, &y, &w, &[0]);
            let es = residual_after(&y, &shared, &ts);
            let hs = hac_standard_errors(&shared, &es, &w, &offsets, 0, MIN_BANDWIDTH_RATIO);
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
        let mut state: u64 = 7;
        let mut gauss = move || {
            // Sum of 12 uniforms less 6: unit variance.
            (0..12)
                .map(|_| {
                    state ^= state << 13;
                    state ^= state >> 7;
                    state ^= state << 17;
                    (state >> 11) as f64 / (1u64 << 53) as f64
                })
                .sum::<f64>()
                - 6.0
        };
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
            hac += hac_standard_errors(&col, &e, &w, &[0, n], 0, 0.0).se[0] / draws as f64;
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
