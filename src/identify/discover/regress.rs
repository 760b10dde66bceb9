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
