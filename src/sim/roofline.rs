//! What bounds the CPU kernels: the floating-point work of one RK4 step, counted from the
//! code, and this core's measured arithmetic peak and memory bandwidth, for `spinx bench`'s
//! roofline.

use std::hint::black_box;
use std::time::Instant;

use crate::model::lanes::Lanes;
use crate::sim::ensemble::Kernel;

/// Floating-point operations per lane, counted from the code (`model::aero_lanes`,
/// `sim::ensemble`; the scalar path does the same operations) for HY-KAL with the
/// traditional lookup, no effects. Adds, subtractions, multiplies, divisions and square roots
/// count one each; comparisons, selects and the integer cell arithmetic count none. libm's
/// atan2 and asin are counted apart, as calls.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlopCount {
    /// Airspeed, direction cosines, alpha and beta from (u, v, w): 6 for |V|, 1 for 1/|V|,
    /// 1 for sin beta, 4 for |(u, w)|, 2 divisions, 1 for cos beta, 2 degree conversions.
    pub aero_state: usize,
    /// The cell searches: alpha and beta once each (2 + 2), the fractions of their seven
    /// member axes (3 each), and four rate axes (5 each).
    pub lookups: usize,
    /// HY-KAL: the direction (2), cases 2, 1 and 3 (6 each), all computed in every lane.
    pub blending: usize,
    /// kb, kc, the steady and oscillatory and full nondimensional rates.
    pub nondimensional: usize,
    /// Four (alpha, x) tables, 60 each (weights 12, six outputs at four corners 48), and the
    /// rotary (alpha, Omega, beta) table, 132 (weights 36, six outputs at eight corners 96).
    pub interpolation: usize,
    /// The moments moved to the CG: a cross product (9) and three scaled subtractions (6).
    pub cg_transfer: usize,
    /// Force and moment from the coefficients (12) and the rigid-body equations: the
    /// direction cosines (45), gravity (3), omega x v (9), dv/dt (9), I omega, omega x h,
    /// I^-1 (...) (15 + 9 + 3 + 15), the quaternion rate (24), the position rate (15).
    pub dynamics: usize,
    /// RK4's stage states (80), weights (1) and combination (91), and the quaternion's
    /// renormalization (12).
    pub rk4: usize,
    /// libm calls per model evaluation (atan2 for alpha, asin for beta).
    pub libm_per_eval: usize,
}

impl FlopCount {
    pub const HYKAL: FlopCount = FlopCount {
        aero_state: 17,
        lookups: 45,
        blending: 20,
        nondimensional: 11,
        interpolation: 4 * 60 + 132,
        cg_transfer: 15,
        dynamics: 12 + 45 + 3 + 9 + 9 + 15 + 9 + 3 + 15 + 24 + 15,
        rk4: 80 + 1 + 91 + 12,
        libm_per_eval: 2,
    };

    /// One derivative: the model and the equations of motion.
    pub fn per_derivative(&self) -> usize {
        self.aero_state
            + self.lookups
            + self.blending
            + self.nondimensional
            + self.interpolation
            + self.cg_transfer
            + self.dynamics
    }

    /// One RK4 step: four derivatives and the combination.
    pub fn per_step(&self) -> usize {
        4 * self.per_derivative() + self.rk4
    }

    /// Bytes of table values one derivative reads per lane: six f64 at each corner, four
    /// corners of four 2-D tables and eight of the rotary table.
    pub fn table_bytes_per_derivative(&self) -> usize {
        (4 * 4 + 8) * 6 * 8
    }
}

/// This core's multiply-add peak with `kernel`'s lanes, one thread, in flop/s: sixteen
/// independent chains of `x = x * m + a` (a multiply and an add, not fused: the kernels
/// never fuse). A fused multiply-add would double it; the kernels cannot use that.
pub fn peak_flops(kernel: Kernel) -> f64 {
    #[cfg(target_arch = "x86_64")]
    {
        let (avx2, avx512) = (
            kernel.runs_here(Kernel::Avx2x4),
            kernel.runs_here(Kernel::Avx512x8),
        );
        if avx2 {
            // SAFETY: the CPU has AVX2 and FMA (`runs_here` checked).
            return unsafe { peak_avx2() };
        }
        if avx512 {
            // SAFETY: the CPU has AVX-512F (`runs_here` checked).
            return unsafe { peak_avx512() };
        }
    }
    match kernel {
        Kernel::Scalar => peak::<1>(),
        Kernel::Avx2x4 => peak::<4>(),
        Kernel::Avx512x8 => peak::<8>(),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn peak_avx2() -> f64 {
    peak::<4>()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
fn peak_avx512() -> f64 {
    peak::<8>()
}

#[inline(always)]
fn peak<const L: usize>() -> f64 {
    const CHAINS: usize = 16;
    let m = black_box(Lanes::<L>::splat(0.999_999));
    let a = black_box(Lanes::<L>::splat(1e-7));
    let mut best = f64::INFINITY;
    let iterations = 2_000_000 / L.max(1);
    for _ in 0..5 {
        let mut x = [Lanes::<L>::splat(1.0); CHAINS];
        let t0 = Instant::now();
        for _ in 0..iterations {
            for c in &mut x {
                *c = *c * m + a;
            }
        }
        black_box(&x);
        best = best.min(t0.elapsed().as_secs_f64());
    }
    (iterations * CHAINS * L * 2) as f64 / best
}

/// Memory bandwidth of one thread, bytes/s, by the triad a = b + s c over arrays of
/// `bytes` in all (counting the three arrays' traffic, 24 bytes per element), best of five.
pub fn triad_bandwidth(bytes: usize) -> f64 {
    let n = (bytes / 24).max(1024);
    let b = vec![1.0f64; n];
    let c = vec![2.0f64; n];
    let mut a = vec![0.0f64; n];
    let passes = (256 << 20) / (24 * n) + 1;
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let t0 = Instant::now();
        for _ in 0..passes {
            let s = black_box(0.5);
            for ((x, y), z) in a.iter_mut().zip(&b).zip(&c) {
                *x = y + s * z;
            }
            black_box(&a);
        }
        best = best.min(t0.elapsed().as_secs_f64());
    }
    (24 * n * passes) as f64 / best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_counts_add_up() {
        let f = FlopCount::HYKAL;
        assert_eq!(f.interpolation, 372);
        assert_eq!(f.dynamics, 159);
        assert_eq!(f.per_derivative(), 639);
        assert_eq!(f.per_step(), 2740);
    }
}
