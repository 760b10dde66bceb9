//! The stability of a steady spin: the eigenvalues of the equations of motion linearized about
//! it, as a fixed point in the frame turning with the spin (MODEL.md section 11).
//!
//! The state of the linearization is the reduced state x = (u, v, w, p, q, r, a1, a2) of
//! [`crate::steady::reduced`], in the chart centred on the equilibrium's down axis. Heading and
//! position are left out: nothing depends on them, so they add only zero eigenvalues.
//! The Jacobian is a central difference of the derivative `run` integrates; the eigenvalues
//! (1/s) come from nalgebra's real Schur decomposition.

use nalgebra::SMatrix;
use serde::Serialize;

use crate::steady::equilibrium::{Unknowns, down_axis, state};
use crate::steady::plant::Plant;
use crate::steady::reduced::Chart;

/// An eigenvalue's real part above this (1/s) is unstable; time to double over 7 hours.
pub const UNSTABLE_RE: f64 = 1e-5;
/// An imaginary part above this (rad/s) makes an oscillation, not a divergence.
const COMPLEX_IM: f64 = 1e-6;

/// How an unstable eigenvalue (or pair) departs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Departure {
    /// "divergence" (a real eigenvalue) or "oscillatory" (a complex pair: a Hopf candidate).
    pub kind: &'static str,
    /// Growth rate, 1/s.
    pub re: f64,
    /// Angular frequency, rad/s (0 for a divergence).
    pub im: f64,
}

/// The eigenvalues of one steady spin and what they say.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Stability {
    /// All eight, (re, im) in 1/s, sorted by real part, largest first.
    pub eigenvalues: Vec<[f64; 2]>,
    pub stable: bool,
    /// The unstable ones, a complex pair once (with im > 0).
    pub departures: Vec<Departure>,
}

impl Stability {
    /// The largest real part, 1/s.
    pub fn max_re(&self) -> f64 {
        self.eigenvalues.first().map_or(f64::NAN, |e| e[0])
    }

    /// The largest real part among the complex pairs (NaN when there is none): the test
    /// function of a Hopf point.
    pub fn max_complex_re(&self) -> f64 {
        self.eigenvalues
            .iter()
            .filter(|e| e[1].abs() > COMPLEX_IM)
            .map(|e| e[0])
            .fold(f64::NAN, f64::max)
    }

    /// The number of unstable real eigenvalues and of unstable complex pairs.
    pub fn unstable_counts(&self) -> (usize, usize) {
        let real = self.departures.iter().filter(|d| d.im == 0.0).count();
        (real, self.departures.len() - real)
    }
}

/// The 8 x 8 Jacobian of the reduced equations at the steady spin `z` (central differences).
pub fn jacobian(plant: &Plant, z: &Unknowns) -> SMatrix<f64, 8, 8> {
    jacobian_sided(plant, z, Difference::Central)
}

/// How [`jacobian_sided`] differences: at a table breakpoint the two one-sided linearizations
/// differ.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Difference {
    /// (f(x + h) - f(x - h)) / 2h.
    Central,
    /// (f(x + h) - f(x)) / h.
    Forward,
    /// (f(x) - f(x - h)) / h.
    Backward,
}

/// As [`jacobian`], by the differences `d`.
pub fn jacobian_sided(plant: &Plant, z: &Unknowns, d: Difference) -> SMatrix<f64, 8, 8> {
    let s = state(z, plant.b_ft());
    let chart = Chart::at(down_axis(z));
    let x0 = [
        s.vel[0], s.vel[1], s.vel[2], s.omega[0], s.omega[1], s.omega[2], 0.0, 0.0,
    ];
    let v = z[2].abs().max(1.0);
    let w = crate::sim::dynamics::norm3(s.omega).max(0.1);
    let h = [
        1e-6 * v,
        1e-6 * v,
        1e-6 * v,
        1e-6 * w,
        1e-6 * w,
        1e-6 * w,
        1e-6,
        1e-6,
    ];
    // The difference spans (x + hi h, x - lo h).
    let (hi, lo) = match d {
        Difference::Central => (1.0, 1.0),
        Difference::Forward => (1.0, 0.0),
        Difference::Backward => (0.0, 1.0),
    };
    let mut j = SMatrix::<f64, 8, 8>::zeros();
    for c in 0..8 {
        let mut xp = x0;
        let mut xm = x0;
        xp[c] += hi * h[c];
        xm[c] -= lo * h[c];
        let fp = chart.derivative(plant, &xp);
        let fm = chart.derivative(plant, &xm);
        for i in 0..8 {
            j[(i, c)] = (fp[i] - fm[i]) / ((hi + lo) * h[c]);
        }
    }
    j
}

/// The stability of the steady spin `z`; None when the eigenvalues cannot be found (a
/// non-finite Jacobian, or a Schur iteration that does not converge).
pub fn stability(plant: &Plant, z: &Unknowns) -> Option<Stability> {
    let j = jacobian(plant, z);
    eigen_stability(&j)
}

/// The eigenvalues of `j` and what they say.
pub fn eigen_stability(j: &SMatrix<f64, 8, 8>) -> Option<Stability> {
    if j.iter().any(|x| !x.is_finite()) {
        return None;
    }
    let schur = j.try_schur(1e-14, 10_000)?;
    let mut eig: Vec<[f64; 2]> = schur
        .complex_eigenvalues()
        .iter()
        .map(|c| [c.re, c.im])
        .collect();
    eig.sort_by(|a, b| b[0].total_cmp(&a[0]).then(b[1].total_cmp(&a[1])));
    let departures = eig
        .iter()
        .filter(|e| e[0] > UNSTABLE_RE && e[1] >= -COMPLEX_IM)
        .filter(|e| e[1].abs() <= COMPLEX_IM || e[1] > 0.0)
        .map(|e| {
            if e[1].abs() <= COMPLEX_IM {
                Departure {
                    kind: "divergence",
                    re: e[0],
                    im: 0.0,
                }
            } else {
                Departure {
                    kind: "oscillatory",
                    re: e[0],
                    im: e[1],
                }
            }
        })
        .collect::<Vec<_>>();
    Some(Stability {
        stable: departures.is_empty(),
        eigenvalues: eig,
        departures,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eigenvalues_of_a_known_matrix_are_classified() {
        // Block diagonal: a pair 0.5 +- 2i, a real 0.3, and five stable reals.
        let mut j = SMatrix::<f64, 8, 8>::zeros();
        j[(0, 0)] = 0.5;
        j[(0, 1)] = -2.0;
        j[(1, 0)] = 2.0;
        j[(1, 1)] = 0.5;
        j[(2, 2)] = 0.3;
        for i in 3..8 {
            j[(i, i)] = -(i as f64);
        }
        let s = eigen_stability(&j).unwrap();
        assert!(!s.stable);
        assert_eq!(s.unstable_counts(), (1, 1));
        let osc = s
            .departures
            .iter()
            .find(|d| d.kind == "oscillatory")
            .unwrap();
        assert!((osc.re - 0.5).abs() < 1e-12 && (osc.im - 2.0).abs() < 1e-12);
        assert!((s.max_re() - 0.5).abs() < 1e-12);
        assert!((s.max_complex_re() - 0.5).abs() < 1e-12);
        let div = s
            .departures
            .iter()
            .find(|d| d.kind == "divergence")
            .unwrap();
        assert!((div.re - 0.3).abs() < 1e-12);
    }
}
