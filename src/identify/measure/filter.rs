//! Signal processing of the reduction: a zero-phase Fourier low-pass with a smooth end
//! treatment, local polynomial derivatives, small linear solves and angle unwrapping.

use rustfft::{FftPlanner, num_complex::Complex};

/// Zero-phase low-pass by a global Fourier transform. A cubic through the end values with the
/// end slopes (from local fits) is removed first and the rest extended by its mirror image, so
/// the periodic signal the transform sees is smooth to the first derivative: no ringing from
/// the ends leaks into the record. Then everything above `cutoff` (Hz) is cut and the cubic
/// added back.
pub fn fourier_lowpass(x: &[f64], rate_hz: f64, cutoff_hz: f64) -> Vec<f64> {
    let n = x.len();
    if n < 16 {
        return x.to_vec();
    }
    let dt = 1.0 / rate_hz;
    // End slopes from quadratic fits over the first and last 0.1 s (at least 5 samples).
    let half = ((0.05 * rate_hz).round() as usize).max(2).min((n - 1) / 2);
    let (d1, _) = local_poly(x, dt, half, 2);
    let (t_end, x0, x1, s0, s1) = ((n - 1) as f64 * dt, x[0], x[n - 1], d1[0], d1[n - 1]);
    let cubic = |t: f64| {
        // Hermite basis on [0, t_end].
        let u = t / t_end;
        let (h00, h10, h01, h11) = (
            2.0 * u * u * u - 3.0 * u * u + 1.0,
            u * u * u - 2.0 * u * u + u,
            -2.0 * u * u * u + 3.0 * u * u,
            u * u * u - u * u,
        );
        h00 * x0 + h10 * t_end * s0 + h01 * x1 + h11 * t_end * s1
    };
    let base: Vec<f64> = (0..n).map(|i| cubic(i as f64 * dt)).collect();
    let rest: Vec<f64> = x.iter().zip(&base).map(|(v, b)| v - b).collect();
    // Even extension: r0 .. r(n-1) r(n-2) .. r1.
    let mut buf: Vec<Complex<f64>> = rest
        .iter()
        .chain(rest[1..n - 1].iter().rev())
        .map(|&v| Complex::new(v, 0.0))
        .collect();
    let len = buf.len();
    let mut planner = FftPlanner::new();
    planner.plan_fft_forward(len).process(&mut buf);
    let df = rate_hz / len as f64;
    for (k, c) in buf.iter_mut().enumerate() {
        let f = k.min(len - k) as f64 * df;
        if f > cutoff_hz {
            *c = Complex::new(0.0, 0.0);
        }
    }
    planner.plan_fft_inverse(len).process(&mut buf);
    (0..n).map(|i| buf[i].re / len as f64 + base[i]).collect()
}

/// First and second derivatives by local quadratic least-squares fits over 2 `half` + 1
/// samples (one-sided near the ends).
pub fn local_quadratic(x: &[f64], dt: f64, half: usize) -> (Vec<f64>, Vec<f64>) {
    local_poly(x, dt, half, 2)
}

/// First and second derivatives by local least-squares polynomial fits of `degree` over
/// 2 `half` + 1 samples (the window slides inward at the ends).
pub fn local_poly(x: &[f64], dt: f64, half: usize, degree: usize) -> (Vec<f64>, Vec<f64>) {
    let n = x.len();
    let w = (2 * half + 1).min(n);
    let deg = degree.min(w.saturating_sub(1)).max(1);
    let k = deg + 1;
    let mut d1 = vec![0.0; n];
    let mut d2 = vec![0.0; n];
    for i in 0..n {
        let lo = i.saturating_sub(half).min(n - w);
        // Normal equations in tau = (j - i) dt for c0 + c1 tau + c2 tau^2 + ...
        let mut a = vec![vec![0.0; k]; k];
        let mut b = vec![0.0; k];
        for (j, &xj) in x.iter().enumerate().skip(lo).take(w) {
            let tau = (j as f64 - i as f64) * dt;
            let mut pw = vec![1.0; 2 * k];
            for e in 1..2 * k {
                pw[e] = pw[e - 1] * tau;
            }
            for r in 0..k {
                b[r] += xj * pw[r];
                for c in 0..k {
                    a[r][c] += pw[r + c];
                }
            }
        }
        let c = solve_linear(a, b);
        d1[i] = c.get(1).copied().unwrap_or(0.0);
        d2[i] = 2.0 * c.get(2).copied().unwrap_or(0.0);
    }
    (d1, d2)
}

/// Solves a small linear system by Gaussian elimination with partial pivoting. A parameter
/// the system carries no information on (its column is zero, or zero relative to its own
/// size after elimination) is pinned at zero instead of dividing by nothing. Used by the local
/// polynomial fits here and by the least-squares fits of `discover`.
pub(crate) fn solve_linear(mut a: Vec<Vec<f64>>, mut y: Vec<f64>) -> Vec<f64> {
    let n = y.len();
    let col_size: Vec<f64> = (0..n)
        .map(|c| (0..n).map(|r| a[r][c].abs()).fold(0.0, f64::max))
        .collect();
    for col in 0..n {
        let piv = (col..n)
            .max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))
            .unwrap_or(col);
        a.swap(col, piv);
        y.swap(col, piv);
        let pivot = a[col][col].abs();
        if pivot.is_nan() || pivot <= 1e-14 * col_size[col] {
            for (c, x) in a[col].iter_mut().enumerate() {
                *x = if c == col { 1.0 } else { 0.0 };
            }
            y[col] = 0.0;
            continue;
        }
        let pivot_row = a[col].clone();
        for r in col + 1..n {
            let f = a[r][col] / pivot_row[col];
            for (x, p) in a[r].iter_mut().zip(&pivot_row).skip(col) {
                *x -= f * p;
            }
            y[r] -= f * y[col];
        }
    }
    let mut x = vec![0.0; n];
    for r in (0..n).rev() {
        let s: f64 = (r + 1..n).map(|c| a[r][c] * x[c]).sum();
        x[r] = (y[r] - s) / a[r][r];
    }
    x
}

/// Unwraps an angle sequence (deg) so it has no jumps of more than 180 deg.
pub fn unwrap_deg(x: &[f64]) -> Vec<f64> {
    let mut out: Vec<f64> = Vec::with_capacity(x.len());
    let mut offset = 0.0f64;
    for (i, &v) in x.iter().enumerate() {
        if i > 0 {
            let d = v + offset - out[i - 1];
            if d > 180.0 {
                offset -= 360.0 * ((d + 180.0) / 360.0).floor();
            } else if d < -180.0 {
                offset += 360.0 * ((-d + 180.0) / 360.0).floor();
            }
        }
        out.push(v + offset);
    }
    out
}
