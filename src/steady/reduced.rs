//! The reduced state of the equations of motion: what a spin's future depends on.
//!
//! Heading and position do not feed back into section 6 (flat earth, still air), so the motion
//! is decided by x = (u, v, w, p, q, r, a1, a2): body velocity (ft/s), body rates (rad/s) and
//! two coordinates of the earth's down axis k in body axes. A steady spin is a fixed point of
//! x, an oscillatory spin that repeats in x a periodic orbit (MODEL.md section 11).
//!
//! k is a unit vector (two degrees of freedom), placed by its central projection on the plane
//! tangent at a chart centre k0: a_i = (t_i . k) / (k0 . k), with t1, t2 orthonormal to k0, and
//! back by k = (k0 + a1 t1 + a2 t2) / |...|. The chart holds while k stays in k0's hemisphere;
//! orbits and linearizations move k by far less. The attitude of x is the one of
//! [`attitude_of_down_axis`] at heading 0.

use crate::sim::dynamics::{State, cross, norm3};
use crate::sim::initial::attitude_of_down_axis;
use crate::steady::plant::Plant;

/// The reduced state (see the module's documentation).
pub type Reduced = [f64; 8];

/// The earth's down axis in the body axes of `s`: the third column of its DCM.
pub fn down_axis_of(s: &State) -> [f64; 3] {
    let c = s.dcm();
    [c[0][2], c[1][2], c[2][2]]
}

pub fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// A chart of the down axis centred on `k0` (see the module's documentation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Chart {
    pub k0: [f64; 3],
    pub t: [[f64; 3]; 2],
}

impl Chart {
    /// The chart centred on the unit vector `k0`.
    pub fn at(k0: [f64; 3]) -> Chart {
        // Cross with the body axis least aligned with k0.
        let a = if k0[0].abs() < 0.6 {
            [1.0, 0.0, 0.0]
        } else {
            [0.0, 1.0, 0.0]
        };
        let c = cross(k0, a);
        let n = norm3(c);
        let t1 = c.map(|x| x / n);
        Chart {
            k0,
            t: [t1, cross(k0, t1)],
        }
    }

    /// The unit down axis at chart coordinates `a`.
    pub fn down_axis(&self, a: [f64; 2]) -> [f64; 3] {
        let kk = [0, 1, 2].map(|i| self.k0[i] + a[0] * self.t[0][i] + a[1] * self.t[1][i]);
        let n = norm3(kk);
        kk.map(|v| v / n)
    }

    /// The chart coordinates of the unit vector `k`.
    pub fn coords(&self, k: [f64; 3]) -> [f64; 2] {
        let c = dot(self.k0, k);
        [dot(self.t[0], k) / c, dot(self.t[1], k) / c]
    }

    /// The 6-DOF state of `x`: at the earth origin, heading 0.
    pub fn state(&self, x: &Reduced) -> State {
        State {
            pos: [0.0; 3],
            vel: [x[0], x[1], x[2]],
            quat: attitude_of_down_axis(self.down_axis([x[6], x[7]]), 0.0),
            omega: [x[3], x[4], x[5]],
        }
    }

    /// The reduced state of `s` in this chart.
    pub fn reduce(&self, s: &State) -> Reduced {
        let a = self.coords(down_axis_of(s));
        [
            s.vel[0], s.vel[1], s.vel[2], s.omega[0], s.omega[1], s.omega[2], a[0], a[1],
        ]
    }

    /// dx/dt at `x`: the derivative `run` integrates, and dk/dt = k x omega in the chart.
    pub fn derivative(&self, plant: &Plant, x: &Reduced) -> Reduced {
        let k = self.down_axis([x[6], x[7]]);
        let s = self.state(x);
        let d = plant.derivative(&s);
        let kdot = cross(k, s.omega);
        let ck = dot(self.k0, k);
        let ckd = dot(self.k0, kdot);
        let adot =
            [0, 1].map(|i| (dot(self.t[i], kdot) * ck - dot(self.t[i], k) * ckd) / (ck * ck));
        [
            d.vel[0], d.vel[1], d.vel[2], d.omega[0], d.omega[1], d.omega[2], adot[0], adot[1],
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_chart_of_the_down_axis_is_orthonormal() {
        for k in [
            [1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.6, 0.0, 0.8],
            [0.36, 0.48, 0.8],
        ] {
            let Chart { t: [t1, t2], .. } = Chart::at(k);
            assert!(dot(t1, k).abs() < 1e-15 && dot(t2, k).abs() < 1e-15);
            assert!(dot(t1, t2).abs() < 1e-15);
            assert!((dot(t1, t1) - 1.0).abs() < 1e-15 && (dot(t2, t2) - 1.0).abs() < 1e-15);
        }
    }

    #[test]
    fn a_state_reduces_back_to_its_chart_coordinates() {
        let chart = Chart::at([0.36, 0.48, 0.8]);
        let x: Reduced = [50.0, -3.0, 40.0, -1.5, 0.4, -2.0, 0.12, -0.07];
        let y = chart.reduce(&chart.state(&x));
        for i in 0..8 {
            assert!((x[i] - y[i]).abs() < 1e-12, "{i}: {} vs {}", x[i], y[i]);
        }
    }
}
