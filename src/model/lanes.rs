//! `Lanes<L>`: L f64 values computed together, the number type of the CPU ensemble kernel
//! (`sim::ensemble`). Each operation is the IEEE operation of the scalar path applied lane by
//! lane, written as a plain loop over a fixed-size array: compiled inside a function with AVX2
//! or AVX-512 enabled, LLVM turns the loops into vector instructions. Rust never fuses a
//! multiply and an add, so a lane computes bit for bit what the scalar code computes when the
//! formulas are written in the same order; that is what makes the agreement tests exact.

// The lane loops index several arrays by the lane number, as vectorized code reads.
#![allow(clippy::needless_range_loop)]

use std::ops::{Add, Div, Mul, Neg, Not, Sub};

/// L lanes of f64.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(transparent)]
pub struct Lanes<const L: usize>(pub [f64; L]);

/// L lanes of truth values (the result of a comparison), each all ones or all zeros as a
/// vector compare leaves it (an array of `bool` cost a conversion at every compare).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(transparent)]
pub struct Mask<const L: usize>(pub [u64; L]);

impl<const L: usize> Default for Lanes<L> {
    fn default() -> Self {
        Lanes::ZERO
    }
}

macro_rules! lanewise {
    ($trait:ident, $method:ident, $op:tt) => {
        impl<const L: usize> $trait for Lanes<L> {
            type Output = Lanes<L>;
            #[inline(always)]
            fn $method(self, o: Lanes<L>) -> Lanes<L> {
                let mut r = [0.0; L];
                for l in 0..L {
                    r[l] = self.0[l] $op o.0[l];
                }
                Lanes(r)
            }
        }
        impl<const L: usize> $trait<f64> for Lanes<L> {
            type Output = Lanes<L>;
            #[inline(always)]
            fn $method(self, o: f64) -> Lanes<L> {
                let mut r = [0.0; L];
                for l in 0..L {
                    r[l] = self.0[l] $op o;
                }
                Lanes(r)
            }
        }
        impl<const L: usize> $trait<Lanes<L>> for f64 {
            type Output = Lanes<L>;
            #[inline(always)]
            fn $method(self, o: Lanes<L>) -> Lanes<L> {
                let mut r = [0.0; L];
                for l in 0..L {
                    r[l] = self $op o.0[l];
                }
                Lanes(r)
            }
        }
    };
}

lanewise!(Add, add, +);
lanewise!(Sub, sub, -);
lanewise!(Mul, mul, *);
lanewise!(Div, div, /);

impl<const L: usize> Not for Mask<L> {
    type Output = Mask<L>;
    #[inline(always)]
    fn not(self) -> Mask<L> {
        Mask(array(|l| !self.0[l]))
    }
}

impl<const L: usize> Neg for Lanes<L> {
    type Output = Lanes<L>;
    #[inline(always)]
    fn neg(self) -> Lanes<L> {
        self.map(|x| -x)
    }
}

macro_rules! compare {
    ($name:ident, $op:tt) => {
        #[inline(always)]
        pub fn $name(self, o: Lanes<L>) -> Mask<L> {
            let mut r = [0u64; L];
            for l in 0..L {
                r[l] = 0u64.wrapping_sub((self.0[l] $op o.0[l]) as u64);
            }
            Mask(r)
        }
    };
}

impl<const L: usize> Lanes<L> {
    pub const ZERO: Lanes<L> = Lanes([0.0; L]);

    #[inline(always)]
    pub fn splat(x: f64) -> Lanes<L> {
        Lanes([x; L])
    }

    /// From a function of the lane index (a gather, or a per-lane parameter).
    #[inline(always)]
    pub fn from_fn(mut f: impl FnMut(usize) -> f64) -> Lanes<L> {
        // A plain loop: `std::array::from_fn` goes through closures LLVM does not always
        // inline, and what is not inlined is compiled without the kernel's instructions.
        let mut r = [0.0; L];
        for (l, x) in r.iter_mut().enumerate() {
            *x = f(l);
        }
        Lanes(r)
    }

    /// A function applied lane by lane (libm's transcendental functions stay scalar, so both
    /// paths call the same ones).
    #[inline(always)]
    pub fn map(self, f: impl Fn(f64) -> f64) -> Lanes<L> {
        let mut r = self.0;
        for x in &mut r {
            *x = f(*x);
        }
        Lanes(r)
    }

    #[inline(always)]
    pub fn sqrt(self) -> Lanes<L> {
        self.map(f64::sqrt)
    }

    #[inline(always)]
    pub fn abs(self) -> Lanes<L> {
        self.map(f64::abs)
    }

    /// `f64::max` lane by lane (a NaN lane takes the other operand, as `f64::max` does).
    #[inline(always)]
    pub fn max(self, o: f64) -> Lanes<L> {
        self.map(|x| x.max(o))
    }

    /// `f64::clamp` lane by lane (NaN stays NaN).
    #[inline(always)]
    pub fn clamp(self, lo: f64, hi: f64) -> Lanes<L> {
        self.map(|x| x.clamp(lo, hi))
    }

    #[inline(always)]
    pub fn to_degrees(self) -> Lanes<L> {
        self.map(f64::to_degrees)
    }

    /// `atan2(self, x)` lane by lane, through libm.
    #[inline(always)]
    pub fn atan2(self, x: Lanes<L>) -> Lanes<L> {
        Lanes::from_fn(|l| self.0[l].atan2(x.0[l]))
    }

    compare!(lt, <);
    compare!(le, <=);
    compare!(gt, >);
    compare!(ge, >=);
    compare!(ne, !=);

    /// Lanes that are finite.
    #[inline(always)]
    pub fn is_finite(self) -> Mask<L> {
        each(|l| self.0[l].is_finite())
    }
}

/// A mask from a function of the lane index (a plain loop, as [`Lanes::from_fn`]).
#[inline(always)]
fn each<const L: usize>(mut f: impl FnMut(usize) -> bool) -> Mask<L> {
    let mut r = [0u64; L];
    for (l, x) in r.iter_mut().enumerate() {
        *x = 0u64.wrapping_sub(f(l) as u64);
    }
    Mask(r)
}

/// `[f(0), ..., f(L - 1)]` by a plain loop (see [`Lanes::from_fn`]), for the kernel's arrays
/// of indices and references.
#[inline(always)]
pub fn array<T: Copy + Default, const L: usize>(mut f: impl FnMut(usize) -> T) -> [T; L] {
    let mut r = [T::default(); L];
    for (l, x) in r.iter_mut().enumerate() {
        *x = f(l);
    }
    r
}

impl<const L: usize> Mask<L> {
    /// `if self { a } else { b }` lane by lane.
    #[inline(always)]
    pub fn select(self, a: Lanes<L>, b: Lanes<L>) -> Lanes<L> {
        let mut r = [0.0; L];
        for l in 0..L {
            let m = self.0[l];
            r[l] = f64::from_bits((a.0[l].to_bits() & m) | (b.0[l].to_bits() & !m));
        }
        Lanes(r)
    }

    #[inline(always)]
    pub fn and(self, o: Mask<L>) -> Mask<L> {
        Mask(array(|l| self.0[l] & o.0[l]))
    }

    #[inline(always)]
    pub fn or(self, o: Mask<L>) -> Mask<L> {
        Mask(array(|l| self.0[l] | o.0[l]))
    }

    #[inline(always)]
    pub fn splat(b: bool) -> Mask<L> {
        Mask([0u64.wrapping_sub(b as u64); L])
    }

    /// Lane `l`'s truth.
    #[inline(always)]
    pub fn get(self, l: usize) -> bool {
        self.0[l] != 0
    }

    /// Sets lane `l`.
    #[inline(always)]
    pub fn set(&mut self, l: usize, b: bool) {
        self.0[l] = 0u64.wrapping_sub(b as u64);
    }

    pub fn any(self) -> bool {
        self.0.iter().any(|&b| b != 0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lanes_compute_what_the_scalar_operations_compute() {
        let a = Lanes([1.5, -0.0, f64::NAN, 3.0]);
        let b = Lanes([2.0, 0.0, 1.0, -7.0]);
        for l in 0..4 {
            let bits = |x: f64| x.to_bits();
            assert_eq!(bits((a + b).0[l]), bits(a.0[l] + b.0[l]));
            assert_eq!(bits((a * b).0[l]), bits(a.0[l] * b.0[l]));
            assert_eq!(bits((a / b).0[l]), bits(a.0[l] / b.0[l]));
            assert_eq!(bits((a - 1.0).0[l]), bits(a.0[l] - 1.0));
            assert_eq!(bits(a.max(0.5).0[l]), bits(a.0[l].max(0.5)));
        }
        let m = a.lt(b);
        assert_eq!([0, 1, 2, 3].map(|l| m.get(l)), [true, false, false, false]);
        assert_eq!(m.select(a, b).0[1].to_bits(), 0.0f64.to_bits());
    }
}
