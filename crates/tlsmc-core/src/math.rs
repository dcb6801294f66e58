//! Elementwise helpers of docs/model.md §1: signed and absolute fractional powers, sign, saturation.
//!
//! The paper's powers are ratios of odd integers. All powers of one base share a denominator, so
//! a step takes one root of `|e|` and one of `|s|` and raises each to small integer powers. With
//! the default denominators (3) that root is a cube root, which costs far less than `powf`.

use crate::error::{invalid, Result};

/// `sgn(x)` with `sgn(0) = 0` (docs/model.md §1), and NaN kept out by the callers' input checks.
#[inline]
pub fn sgn(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// Saturation `sat(x) = clamp(x, -1, 1)`, the boundary-layer replacement for `sgn`.
#[inline]
pub fn sat(x: f64) -> f64 {
    x.clamp(-1.0, 1.0)
}

/// The `den`-th root of `|x|`, computed once and shared by every power with that denominator
/// (the manifold's two powers share `q1`, the learning laws' three share `q2`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Root {
    den: u32,
    inv: f64,
}

impl Root {
    /// `den > 0`.
    pub fn new(den: u32) -> Self {
        debug_assert!(den > 0, "root degree must be positive");
        Self {
            den,
            inv: 1.0 / f64::from(den),
        }
    }

    /// `|x|^(1/den)`.
    #[inline]
    pub fn of(&self, x: f64) -> f64 {
        let a = x.abs();
        match self.den {
            1 => a,
            3 => cbrt(a),
            _ => a.powf(self.inv),
        }
    }
}

/// Cube root of `a ≥ 0` without a division: Newton's iteration on `a^(−1/3)` from a bit-level
/// first guess, then `a·y²`. Within 1e-15 of libm's `cbrt` and about 2.5× its throughput, which
/// matters because the proposed step takes two cube roots per joint. Zero, subnormals, infinity
/// and NaN go to libm.
#[inline]
pub fn cbrt(a: f64) -> f64 {
    if !(f64::MIN_POSITIVE..f64::INFINITY).contains(&a) {
        return a.cbrt();
    }
    // First guess within ~3.5 % (the exponent divided by −3 in the bit pattern); each Newton
    // step squares the error, so four reach the last bit.
    let mut y = f64::from_bits(0x553e_f0ff_289d_d796 - a.to_bits() / 3);
    let a3 = a * (1.0 / 3.0);
    for _ in 0..4 {
        let y3 = y * y * y;
        y *= 4.0 / 3.0 - a3 * y3;
    }
    a * y * y
}

/// The exponent `num/den` (a non-negative rational) of a fractional power.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FracPow {
    num: u32,
    root: Root,
    exp: f64,
}

impl FracPow {
    /// `num/den` with `den > 0`. Used with the exponents of docs/model.md §1, all of which are ≥ 0.
    pub fn new(num: u32, den: u32) -> Self {
        Self {
            num,
            root: Root::new(den),
            exp: f64::from(num) / f64::from(den),
        }
    }

    /// The exponent as a float.
    pub fn value(&self) -> f64 {
        self.exp
    }

    /// `|x|^(num/den)` given `root = |x|^(1/den)` (from [`Root::of`]).
    #[inline]
    pub fn from_root(&self, root: f64) -> f64 {
        powu(root, self.num)
    }

    /// `|x|^(num/den)`; `0^0 = 1` as usual.
    #[inline]
    pub fn abs_pow(&self, x: f64) -> f64 {
        self.from_root(self.root.of(x))
    }

    /// `sig(x, num/den) = sign(x)·|x|^(num/den)`, the paper's real odd root `x^(p/q)`.
    #[inline]
    pub fn sig(&self, x: f64) -> f64 {
        sgn(x) * self.abs_pow(x)
    }

    /// The exponent's numerator and denominator.
    pub fn ratio(&self) -> (u32, u32) {
        (self.num, self.root.den)
    }
}

/// `a^n` for a small unsigned `n` by repeated squaring (exact for the exponents used here).
#[inline]
fn powu(a: f64, n: u32) -> f64 {
    match n {
        0 => 1.0,
        1 => a,
        2 => a * a,
        3 => a * a * a,
        4 => {
            let a2 = a * a;
            a2 * a2
        }
        5 => {
            let a2 = a * a;
            a2 * a2 * a
        }
        _ => a.powi(i32::try_from(n).unwrap_or(i32::MAX)),
    }
}

/// The four exponents of the proposed controller, validated against docs/model.md §1:
/// `p1, q1, p2, q2` positive odd integers, `q1 < p1 < 2 q1`, `p2 < q2`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Exponents {
    /// `r1 = p1/q1`, the manifold power of eq. (4).
    pub r1: FracPow,
    /// `r1 − 1 = (p1−q1)/q1`, used as `|e|^(r1−1)` in eqs. (5), (16), (17).
    pub r1_minus_1: FracPow,
    /// `r2 = p2/q2`, eq. (14).
    pub r2: FracPow,
    /// `1 + r2 = (p2+q2)/q2`, eq. (14).
    pub one_plus_r2: FracPow,
    /// `1 − r2 = (q2−p2)/q2`, eq. (17).
    pub one_minus_r2: FracPow,
    /// `|e|^(1/q1)` and `|s|^(1/q2)`: one root each per joint and step.
    pub root1: Root,
    pub root2: Root,
}

impl Exponents {
    /// Checks the docs/model.md §1 rules and prepares the powers.
    pub fn new(p1: u32, q1: u32, p2: u32, q2: u32) -> Result<Self> {
        const ODD: &str = "must be a positive odd integer";
        for (name, v) in [("p1", p1), ("q1", q1), ("p2", p2), ("q2", q2)] {
            if v == 0 || v % 2 == 0 {
                return Err(invalid(name, None, f64::from(v), ODD));
            }
        }
        if !(q1 < p1 && p1 < 2 * q1) {
            return Err(invalid("p1", None, f64::from(p1), "must satisfy q1 < p1 < 2·q1"));
        }
        if p2 >= q2 {
            return Err(invalid("p2", None, f64::from(p2), "must satisfy p2 < q2"));
        }
        Ok(Self {
            r1: FracPow::new(p1, q1),
            r1_minus_1: FracPow::new(p1 - q1, q1),
            r2: FracPow::new(p2, q2),
            one_plus_r2: FracPow::new(p2 + q2, q2),
            one_minus_r2: FracPow::new(q2 - p2, q2),
            root1: Root::new(q1),
            root2: Root::new(q2),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * (1.0 + b.abs())
    }

    #[test]
    fn sgn_of_zero_is_zero() {
        assert_eq!(sgn(0.0), 0.0);
        assert_eq!(sgn(-0.0), 0.0);
        assert_eq!(sgn(2.5), 1.0);
        assert_eq!(sgn(-1e-300), -1.0);
    }

    #[test]
    fn sig_is_an_odd_real_root_on_both_signs() {
        let r = FracPow::new(5, 3);
        for x in [0.3_f64, 2.0, 1e-6, 17.0] {
            let want = x.powf(5.0 / 3.0);
            assert!(close(r.sig(x), want), "x={x}");
            assert!(close(r.sig(-x), -want), "x=-{x}");
            assert!(close(r.abs_pow(-x), want), "x=-{x}");
        }
        assert_eq!(r.sig(0.0), 0.0);
    }

    #[test]
    fn every_method_agrees_with_powf() {
        for (n, d) in [(2, 3), (4, 3), (1, 3), (7, 5), (9, 7), (3, 1), (8, 3)] {
            let r = FracPow::new(n, d);
            for x in [0.0_f64, 1e-9, 0.01, 0.5, 1.0, 3.7, 250.0] {
                let want = x.powf(f64::from(n) / f64::from(d));
                assert!(close(r.abs_pow(x), want), "{n}/{d} at {x}");
                assert!(close(r.abs_pow(-x), want), "{n}/{d} at -{x}");
            }
        }
    }

    #[test]
    fn fast_cbrt_agrees_with_libm_everywhere() {
        let mut worst: f64 = 0.0;
        let mut x = 1e-310_f64;
        while x < 1e308 {
            let r = x.cbrt();
            worst = worst.max(((cbrt(x) - r) / r).abs());
            x *= 1.000_731;
        }
        let mut x = 0.5_f64;
        while x < 8.0 {
            let r = x.cbrt();
            worst = worst.max(((cbrt(x) - r) / r).abs());
            x += 3.1e-5;
        }
        assert!(worst < 2e-15, "worst relative error {worst:e}");
        assert_eq!(cbrt(0.0), 0.0);
        assert_eq!(cbrt(8.0), 2.0);
        assert_eq!(cbrt(f64::INFINITY), f64::INFINITY);
        assert!(cbrt(f64::NAN).is_nan());
    }

    #[test]
    fn exponent_rules_are_enforced_with_names() {
        assert!(Exponents::new(5, 3, 1, 3).is_ok());
        assert!(Exponents::new(7, 5, 3, 5).is_ok());
        let msg = |r: Result<Exponents>| r.unwrap_err().to_string();
        assert!(msg(Exponents::new(4, 3, 1, 3)).contains("`p1` = 4: must be a positive odd integer"));
        assert!(msg(Exponents::new(5, 0, 1, 3)).contains("`q1` = 0"));
        assert!(msg(Exponents::new(3, 3, 1, 3)).contains("q1 < p1 < 2·q1"));
        assert!(msg(Exponents::new(7, 3, 1, 3)).contains("q1 < p1 < 2·q1"));
        assert!(msg(Exponents::new(5, 3, 3, 3)).contains("`p2` = 3: must satisfy p2 < q2"));
        assert!(msg(Exponents::new(5, 3, 1, 2)).contains("`q2` = 2"));
    }

    #[test]
    fn derived_exponents_match_the_spec() {
        let e = Exponents::new(5, 3, 1, 3).unwrap();
        assert_eq!(e.r1.ratio(), (5, 3));
        assert_eq!(e.r1_minus_1.ratio(), (2, 3));
        assert_eq!(e.r2.ratio(), (1, 3));
        assert_eq!(e.one_plus_r2.ratio(), (4, 3));
        assert_eq!(e.one_minus_r2.ratio(), (2, 3));
    }
}
