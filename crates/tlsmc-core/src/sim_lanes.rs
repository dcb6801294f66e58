//! Several runs side by side: [`Lanes`], an `f64` per run that the 2-DOF arm's formulas run on.
//!
//! One run's RK4 is a chain of dependent operations; `L` runs in lanes (structure of arrays)
//! let the compiler use SIMD instructions and the core overlap the chains. Every operation is the
//! `f64` operation lane by lane, so each lane gets exactly the numbers of its own run.

// Every operation of a lane number must inline into the formulas to become SIMD instructions.
#![allow(clippy::inline_always)]

use core::ops::{Add, Div, Mul, Neg, Sub};
use core::sync::atomic::{AtomicU8, Ordering};

/// The instruction set lanes run on. Every path does the same IEEE operations lane by lane, and
/// none fuses a multiply with an add, so each gives the same numbers bit for bit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Simd {
    /// The baseline build (on x86-64: SSE2, two lanes per register).
    Scalar,
    /// AVX2 (four lanes per register), chosen at run time where the CPU has it.
    Avx2,
}

impl Simd {
    pub fn name(self) -> &'static str {
        match self {
            Self::Scalar => "scalar",
            Self::Avx2 => "avx2",
        }
    }
}

/// What [`set_simd`] chose: 0 automatic, else `1 + Simd as u8`.
static CHOICE: AtomicU8 = AtomicU8::new(0);

/// Whether this CPU runs AVX2 instructions.
pub fn avx2_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// The instruction set lanes run on now: AVX2 where the CPU has it, unless [`set_simd`] chose.
pub fn simd() -> Simd {
    match CHOICE.load(Ordering::Relaxed) {
        1 => Simd::Scalar,
        2 => Simd::Avx2,
        _ if avx2_available() => Simd::Avx2,
        _ => Simd::Scalar,
    }
}

/// Chooses the instruction set of every lane run in the process (`None`: automatic). For
/// benchmarks and tests: the numbers are the same on every path.
pub fn set_simd(choice: Option<Simd>) -> Result<(), &'static str> {
    if choice == Some(Simd::Avx2) && !avx2_available() {
        return Err("this CPU has no AVX2");
    }
    CHOICE.store(choice.map_or(0, |c| 1 + c as u8), Ordering::Relaxed);
    Ok(())
}

/// `L` numbers, one per run; arithmetic is lane by lane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lanes<const L: usize>(pub [f64; L]);

impl<const L: usize> Lanes<L> {
    /// The same number in every lane.
    #[inline(always)]
    pub fn splat(v: f64) -> Self {
        Self([v; L])
    }

    /// Lane `l` of each is `f(l)`.
    #[inline(always)]
    pub fn from_fn(mut f: impl FnMut(usize) -> f64) -> Self {
        // A loop rather than `array::from_fn`, which does not always inline.
        let mut a = [0.0; L];
        for (l, v) in a.iter_mut().enumerate() {
            *v = f(l);
        }
        Self(a)
    }
}

macro_rules! lane_op {
    ($tr:ident, $f:ident) => {
        impl<const L: usize> $tr for Lanes<L> {
            type Output = Self;
            #[inline(always)]
            fn $f(mut self, o: Self) -> Self {
                // A plain loop over the lanes: the compiler turns it into SIMD instructions.
                for (a, b) in self.0.iter_mut().zip(o.0) {
                    *a = $tr::$f(*a, b);
                }
                self
            }
        }
        impl<const L: usize> $tr<f64> for Lanes<L> {
            type Output = Self;
            #[inline(always)]
            fn $f(mut self, o: f64) -> Self {
                for a in &mut self.0 {
                    *a = $tr::$f(*a, o);
                }
                self
            }
        }
    };
}
lane_op!(Add, add);
lane_op!(Sub, sub);
lane_op!(Mul, mul);
lane_op!(Div, div);

macro_rules! scalar_op {
    ($tr:ident, $f:ident) => {
        impl<const L: usize> $tr<Lanes<L>> for f64 {
            type Output = Lanes<L>;
            #[inline(always)]
            fn $f(self, mut o: Lanes<L>) -> Lanes<L> {
                for b in &mut o.0 {
                    *b = $tr::$f(self, *b);
                }
                o
            }
        }
    };
}
scalar_op!(Add, add);
scalar_op!(Sub, sub);
scalar_op!(Mul, mul);
scalar_op!(Div, div);

impl<const L: usize> Neg for Lanes<L> {
    type Output = Self;
    #[inline(always)]
    fn neg(mut self) -> Self {
        for a in &mut self.0 {
            *a = -*a;
        }
        self
    }
}

/// A pair of lane numbers (the two joints of the 2-DOF arm), added and scaled as a vector.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pair<const L: usize>(pub [Lanes<L>; 2]);

impl<const L: usize> Add for Pair<L> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        Self([self.0[0] + o.0[0], self.0[1] + o.0[1]])
    }
}

impl<const L: usize> Mul<f64> for Pair<L> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: f64) -> Self {
        Self([self.0[0] * o, self.0[1] * o])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lanes_are_the_f64_operations_lane_by_lane() {
        let a = Lanes([1.5, -0.1, 3e-300, f64::MAX]);
        let b = Lanes([0.3, 7.0, 1e-10, 2.0]);
        for l in 0..4 {
            let (x, y) = (a.0[l], b.0[l]);
            assert_eq!((a + b).0[l].to_bits(), (x + y).to_bits());
            assert_eq!((a - b).0[l].to_bits(), (x - y).to_bits());
            assert_eq!((a * b).0[l].to_bits(), (x * y).to_bits());
            assert_eq!((a / b).0[l].to_bits(), (x / y).to_bits());
            assert_eq!((a * 0.7).0[l].to_bits(), (x * 0.7).to_bits());
            assert_eq!((-a).0[l].to_bits(), (-x).to_bits());
        }
    }
}
