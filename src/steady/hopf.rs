//! Branch switching at a Hopf point of the steady spins: the direction in which the small
//! periodic orbits born there leave it, the first step of their cycle branch
//! (`continue_from_hopf` of the cycle module).
//!
//! At a Hopf point the linearization J of the reduced state ([`crate::steady::stability`]) has a
//! pair mu +- i w with mu = 0. Its eigenvector q = a + i b, J q = (mu + i w) q, spans the plane
//! of the small orbits: to first order in their amplitude eps,
//!
//! ```text
//!   x(t) = x_H + eps Re(e^{i (w t + theta)} q),   T = 2 pi / w,   lambda - lambda_H = O(eps^2)
//! ```
//!
//! (the normal form's square-root law, where the first Lyapunov coefficient is not zero). The
//! branch is entered as AUTO enters it (Doedel, 1981): from (x_H, T_H, lambda_H) along the
//! tangent (p, 0, 0), p = Re(e^{i theta} q), with theta chosen so that alpha crosses alpha_H
//! upward at x_H + eps p (the section of the cycles), and a corrector that holds the projection
//! on p at eps, leaving T and lambda free.
//!
//! Two kinds of Hopf point are refused, each with its reason:
//! - **at a table breakpoint.** The tables are piecewise linear, so where alpha or beta sits on
//!   a breakpoint the linearization jumps: the pair leaps across the imaginary axis instead of
//!   crossing it, and neither the eigenvector nor the square-root law describes what is born.
//!   Seen as one-sided linearizations whose pairs differ.
//! - **too stiff for single shooting.** When another eigenvalue grows by more than
//!   [`MAX_GROWTH`] over one period, the shooting Jacobian is lost in rounding (the high-alpha
//!   branches, with real eigenvalues of 10 to 780 /s); multiple shooting would be needed.

use nalgebra::{DMatrix, SMatrix};

use crate::sim::dynamics::{State, norm3};
use crate::steady::equilibrium::{Unknowns, down_axis, state};
use crate::steady::plant::Plant;
use crate::steady::reduced::{Chart, Reduced};
use crate::steady::stability::{Difference, eigen_stability, jacobian_sided};

/// The largest growth over one period, exp(re T), of any eigenvalue but the Hopf pair that
/// single shooting is trusted with (a relative rounding of 1e-16 grows to 1e-8).
pub const MAX_GROWTH: f64 = 1e8;
/// One-sided linearizations whose Hopf pairs' real parts differ by more than this fraction of
/// the frequency put the point on a breakpoint (smooth, they differ by the differences' O(h)).
const BREAKPOINT_JUMP: f64 = 1e-3;
/// An oscillation whose alpha moves less than this (rad per unit of scaled amplitude) cannot
/// be held by the section alpha = alpha_H.
const MIN_ALPHA_SHARE: f64 = 1e-3;

/// Where the small orbits leave a Hopf point.
#[derive(Debug, Clone, PartialEq)]
pub struct HopfSeed {
    /// The parameter at the Hopf point.
    pub lambda: f64,
    /// The steady spin there (heading 0, at the origin).
    pub state: State,
    /// The chart of the down axis centred on the steady spin's.
    pub chart: Chart,
    /// The steady spin's reduced state in that chart.
    pub x: Reduced,
    /// The pair's frequency, rad/s (the period of the orbits born there tends to 2 pi / w).
    pub omega_rad_s: f64,
    /// The pair's real part at the located point, 1/s (zero up to the location's accuracy).
    pub mu_per_s: f64,
    /// The direction p of the small orbits' section point (reduced units), scaled so that
    /// alpha's amplitude along the orbit is 1 rad per unit.
    pub direction: Reduced,
    /// alpha at the steady spin, deg: the section of the orbits born there.
    pub alpha_deg: f64,
    /// The largest exp(re T) of the other eigenvalues over one period.
    pub growth: f64,
}

/// The seed of the cycle branch born at the Hopf point `z` of `plant` (parameter `lambda`), or
/// why none can be started there.
pub fn hopf_seed(plant: &Plant, z: &Unknowns, lambda: f64) -> Result<HopfSeed, String> {
    let central = jacobian_sided(plant, z, Difference::Central);
    let eig = eigen_stability(&central).ok_or("its eigenvalues could not be found")?;
    let (mu, w) = eig
        .eigenvalues
        .iter()
        .filter(|e| e[1] > 1e-6)
        .map(|e| (e[0], e[1]))
        .min_by(|a, b| a.0.abs().total_cmp(&b.0.abs()))
        .ok_or("it has no complex pair")?;
    // The same pair on either side of the point.
    let pair_re = |j: &SMatrix<f64, 8, 8>| {
        eigen_stability(j).and_then(|s| {
            s.eigenvalues
                .iter()
                .filter(|e| e[1] > 1e-6)
                .min_by(|a, b| (a[1] - w).abs().total_cmp(&(b[1] - w).abs()))
                .map(|e| e[0])
        })
    };
    let (fwd, bwd) = (
        pair_re(&jacobian_sided(plant, z, Difference::Forward)),
        pair_re(&jacobian_sided(plant, z, Difference::Backward)),
    );
    match (fwd, bwd) {
        (Some(f), Some(b)) if (f - b).abs() <= BREAKPOINT_JUMP * w => {}
        (Some(f), Some(b)) => {
            return Err(format!(
                "it lies on a table breakpoint: the pair's real part is {f:.4} /s on one side \
                 and {b:.4} /s on the other (a nonsmooth Hopf point, where the normal form does \
                 not hold)"
            ));
        }
        _ => return Err("its one-sided eigenvalues could not be found".into()),
    }
    let period = std::f64::consts::TAU / w;
    // Every eigenvalue but the pair (one of each conjugate pair of the two).
    let mut others = eig.eigenvalues.clone();
    for sign in [1.0, -1.0] {
        if let Some(i) = (0..others.len()).min_by(|&a, &b| {
            let d = |e: &[f64; 2]| (e[0] - mu).hypot(e[1] - sign * w);
            d(&others[a]).total_cmp(&d(&others[b]))
        }) {
            others.remove(i);
        }
    }
    let top = others
        .iter()
        .map(|e| e[0])
        .fold(f64::NEG_INFINITY, f64::max);
    let growth = (top * period).exp();
    if growth > MAX_GROWTH {
        return Err(format!(
            "single shooting cannot follow its orbits: an eigenvalue of {top:.1} /s grows by \
             e^{:.0} over the period of {period:.3} s (multiple shooting would be needed)",
            top * period
        ));
    }
    let (a, b) = eigenvector(&central, mu, w).ok_or("its eigenvector could not be found")?;
    let s = state(z, plant.b_ft());
    let chart = Chart::at(down_axis(z));
    let x = chart.reduce(&s);
    // alpha = atan2(w, u): its gradient in the reduced state.
    let uw = x[0] * x[0] + x[2] * x[2];
    let mut grad = [0.0; 8];
    grad[0] = -x[2] / uw;
    grad[2] = x[0] / uw;
    let dot8 = |g: &[f64; 8], v: &[f64; 8]| (0..8).map(|i| g[i] * v[i]).sum::<f64>();
    let (ca, cb) = (dot8(&grad, &a), dot8(&grad, &b));
    // p(theta) = cos(theta) a - sin(theta) b: alpha's share cos c.a - sin c.b is zero at
    // theta = atan2(c.a, c.b), and rises there when -sin c.a - cos c.b > 0.
    let amp = ca.hypot(cb);
    let scale = [
        s.speed(),
        s.speed(),
        s.speed(),
        norm3(s.omega).max(0.1),
        norm3(s.omega).max(0.1),
        norm3(s.omega).max(0.1),
        1.0,
        1.0,
    ];
    let size = (0..8)
        .map(|i| (a[i] / scale[i]).powi(2) + (b[i] / scale[i]).powi(2))
        .sum::<f64>()
        .sqrt();
    if amp.is_nan() || amp <= MIN_ALPHA_SHARE * size {
        return Err(
            "its oscillation barely moves alpha, and the orbits' section is alpha = alpha_H".into(),
        );
    }
    let mut theta = ca.atan2(cb);
    if -theta.sin() * ca - theta.cos() * cb < 0.0 {
        theta += std::f64::consts::PI;
    }
    let direction: Reduced =
        std::array::from_fn(|i| (theta.cos() * a[i] - theta.sin() * b[i]) / amp);
    Ok(HopfSeed {
        lambda,
        state: s,
        chart,
        x,
        omega_rad_s: w,
        mu_per_s: mu,
        direction,
        alpha_deg: z[0].to_degrees(),
        growth,
    })
}

/// The real and imaginary parts (a, b) of the eigenvector of `j` for mu + i w: the null vector
/// of [[J - mu, w], [-w, J - mu]] (J a = mu a - w b, J b = w a + mu b), from the SVD.
fn eigenvector(j: &SMatrix<f64, 8, 8>, mu: f64, w: f64) -> Option<([f64; 8], [f64; 8])> {
    let mut m = DMatrix::<f64>::zeros(16, 16);
    for r in 0..8 {
        for c in 0..8 {
            let v = j[(r, c)] - if r == c { mu } else { 0.0 };
            m[(r, c)] = v;
            m[(r + 8, c + 8)] = v;
        }
        m[(r, r + 8)] = w;
        m[(r + 8, r)] = -w;
    }
    let svd = m.svd(false, true);
    let v_t = svd.v_t?;
    let k = (0..16).min_by(|&a, &b| svd.singular_values[a].total_cmp(&svd.singular_values[b]))?;
    let a = std::array::from_fn(|i| v_t[(k, i)]);
    let b = std::array::from_fn(|i| v_t[(k, i + 8)]);
    Some((a, b))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_eigenvector_of_a_rotation_block_is_found() {
        // A pair 0.1 +- 3i in the (u, w) plane, five stable reals elsewhere.
        let mut j = SMatrix::<f64, 8, 8>::zeros();
        j[(0, 0)] = 0.1;
        j[(0, 2)] = -3.0;
        j[(2, 0)] = 3.0;
        j[(2, 2)] = 0.1;
        for i in [1, 3, 4, 5, 6, 7] {
            j[(i, i)] = -(i as f64);
        }
        let (a, b) = eigenvector(&j, 0.1, 3.0).unwrap();
        // J q = (mu + i w) q, residual in both parts.
        for r in 0..8 {
            let ja: f64 = (0..8).map(|c| j[(r, c)] * a[c]).sum();
            let jb: f64 = (0..8).map(|c| j[(r, c)] * b[c]).sum();
            assert!((ja - (0.1 * a[r] - 3.0 * b[r])).abs() < 1e-12, "{r}");
            assert!((jb - (3.0 * a[r] + 0.1 * b[r])).abs() < 1e-12, "{r}");
        }
        let n: f64 = a.iter().chain(b.iter()).map(|x| x * x).sum();
        assert!((n - 1.0).abs() < 1e-12);
        assert!(a[1].abs() + b[1].abs() + a[7].abs() < 1e-12);
    }
}
