//! Elementwise helpers of docs/model.md §1: signed and absolute fractional powers, sign, saturation.
//!
//! The paper's powers are ratios of odd integers. All powers of one base share a denominator, so
//! a step takes one root of `|e|` and one of `|s|` and raises each to small integer powers. With
//! the default denominators (3) that root is a cube root, which costs far less than `powf`.

// The root and its powers inline into the proposed step (see `FracPow::from_root`).
#![allow(clippy::inline_always)]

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

/// `|x|` and what its powers of one denominator are made from ([`Root::of`], then
/// [`FracPow::from_root`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rooted {
    a: f64,
    /// `|x|^(−1/3)` when `inverse` (a cube root of a normal `|x|`), else `|x|^(1/den)`.
    y: f64,
    inverse: bool,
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

    /// `|x|` with its root. A cube root of a normal number is kept as `|x|^(−1/3)`, from which
    /// every power `|x|^(n/3)` is one or two multiplications (see [`FracPow::from_root`]).
    #[inline]
    pub fn of(&self, x: f64) -> Rooted {
        let a = x.abs();
        match self.den {
            1 => Rooted { a, y: a, inverse: false },
            3 if (INV_CBRT_MIN..=INV_CBRT_MAX).contains(&a) => Rooted {
                a,
                y: inv_cbrt(a),
                inverse: true,
            },
            // Zero, the far ends of the range, infinity and NaN: libm.
            3 => Rooted {
                a,
                y: a.cbrt(),
                inverse: false,
            },
            _ => Rooted {
                a,
                y: a.powf(self.inv),
                inverse: false,
            },
        }
    }
}

/// The range of `|x|` whose cube root is kept as `|x|^(−1/3)`: there `|x|^3` and `|x|^(−1)` are
/// normal numbers, so the powers `|x|^(n/3)`, `n ≤ 8`, made from it neither overflow nor lose bits.
const INV_CBRT_MIN: f64 = 1e-90;
const INV_CBRT_MAX: f64 = 1e90;

/// The coefficients of `(1 − d)^(−1/3) = Σ c_k d^k`, `c_k = c_(k−1)·(3k − 2)/(3k)`.
const INV_CBRT_SERIES: [f64; 16] = {
    let mut c = [1.0; 16];
    let mut k = 1;
    while k < 16 {
        c[k] = c[k - 1] * (3.0 * k as f64 - 2.0) / (3.0 * k as f64);
        k += 1;
    }
    c
};

/// `a^(−1/3)` for `1e-90 ≤ a ≤ 1e90`, without a division and with a short dependency chain: a
/// bit-level first guess `y0` (within 3.5 %), then `y0·(1 − d)^(−1/3)` for `d = 1 − a·y0³`
/// (|d| < 0.11) by the series to `d^15`, whose first dropped term is below 1e-17, evaluated by
/// Estrin's scheme: four levels of multiply-add where Newton's iteration needs four dependent
/// rounds of four operations each. The proposed step takes two cube roots per joint one after
/// the other (`|e|`, then `|s|`, which needs `|e|`'s power), so this latency is most of a step
/// (BENCHMARKS.md §19). Its powers are within 1e-15 of libm's `cbrt` raised to them (tested).
#[inline]
pub fn inv_cbrt(a: f64) -> f64 {
    const C: [f64; 16] = INV_CBRT_SERIES;
    // The exponent divided by −3 in the bit pattern.
    let y = f64::from_bits(0x553e_f0ff_289d_d796 - a.to_bits() / 3);
    let d = 1.0 - (a * y) * (y * y);
    let (d2, yd) = (d * d, y * d);
    let d4 = d2 * d2;
    // y + y·d·Σ_(k≥1) c_k d^(k−1): the leading 1 stays exact.
    let p = |k: usize| C[k] + C[k + 1] * d;
    let q0 = p(1) + p(3) * d2;
    let q1 = p(5) + p(7) * d2;
    let q2 = p(9) + p(11) * d2;
    let q3 = p(13) + C[15] * d2;
    y + yd * ((q0 + q1 * d4) + (q2 + q3 * d4) * (d4 * d4))
}

/// The exponent `num/den` (a non-negative rational) of a fractional power.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FracPow {
    num: u32,
    root: Root,
    exp: f64,
    /// For a cube root kept as `y = |x|^(−1/3)`: `|x|^(num/3) = |x|^a_pow · y^y_pow` (bytes, so
    /// that the controller's five powers take no more room than before).
    a_pow: u8,
    y_pow: u8,
}

impl FracPow {
    /// `num/den` with `den > 0`. Used with the exponents of docs/model.md §1, all of which are ≥ 0.
    pub fn new(num: u32, den: u32) -> Self {
        // num = 3q + r: |x|^(num/3) = |x|^q (r = 0), else |x|^(q+1)·|x|^(−(3−r)/3).
        let (q, r) = (num / 3, num % 3);
        Self {
            num,
            root: Root::new(den),
            exp: f64::from(num) / f64::from(den),
            // Only read when a_pow ≤ 3 (`from_root`); larger values saturate harmlessly.
            a_pow: u8::try_from(if r == 0 { q } else { q + 1 }).unwrap_or(u8::MAX),
            y_pow: ((3 - r) % 3) as u8,
        }
    }

    /// The exponent as a float.
    pub fn value(&self) -> f64 {
        self.exp
    }

    /// `|x|^(num/den)` given `|x|`'s root from [`Root::of`] (of this denominator).
    // Always inlined: as a call, its `Rooted` argument goes through memory on the step's chain.
    #[inline(always)]
    pub fn from_root(&self, root: Rooted) -> f64 {
        if root.inverse && self.a_pow <= 3 {
            powu(root.a, u32::from(self.a_pow)) * powu(root.y, u32::from(self.y_pow))
        } else if root.inverse {
            powu(root.a * (root.y * root.y), self.num)
        } else {
            powu(root.y, self.num)
        }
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
#[inline(always)]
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

    /// `(hi, lo)·x` as a double-double (exact products by `mul_add`).
    fn dd_mul((hi, lo): (f64, f64), x: f64) -> (f64, f64) {
        let p = hi * x;
        let e = hi.mul_add(x, -p) + lo * x;
        let s = p + e;
        (s, e - (s - p))
    }

    /// `a^(n/3)` to about 1e-30: libm's `cbrt` refined by one Newton step in double-double, then
    /// raised to `n` in double-double.
    fn pow_thirds_reference(a: f64, n: u32) -> f64 {
        let r = a.cbrt();
        let (c_hi, c_lo) = dd_mul(dd_mul((r, 0.0), r), r);
        // r_true = r·(1 + δ), δ = (a − r³)/(3r³).
        let delta = ((a - c_hi) - c_lo) / (3.0 * c_hi);
        let mut p = (1.0, 0.0);
        for _ in 0..n {
            p = dd_mul(p, r);
        }
        p.0 + (p.1 + p.0 * (f64::from(n) * delta))
    }

    #[test]
    fn cube_root_powers_agree_with_libm_everywhere() {
        let thirds: Vec<FracPow> = (0..=8).map(|n| FracPow::new(n, 3)).collect();
        let (mut worst_libm, mut worst_true, mut fast_true) = ([0.0_f64; 9], [0.0_f64; 9], [0.0_f64; 9]);
        let mut check = |x: f64| {
            for (n, f) in thirds.iter().enumerate() {
                let n = n as u32;
                let got = f.abs_pow(x);
                let libm = x.cbrt().powi(i32::try_from(n).unwrap());
                let truth = pow_thirds_reference(x, n);
                // Results near or past the ends of the normal numbers: both sides round to
                // subnormals, zero or infinity there, and the double-double reference cannot
                // carry its low part.
                if !(1e-290..=1e290).contains(&truth) {
                    let tiny = |v: f64| v.abs() < 1e-290;
                    assert!(
                        (tiny(got) && tiny(libm)) || got == libm || ((got - libm) / libm).abs() <= 1e-15,
                        "{n}/3 at {x:e}: {got:e} against {libm:e}"
                    );
                    continue;
                }
                let i = n as usize;
                if (INV_CBRT_MIN..=INV_CBRT_MAX).contains(&x) {
                    fast_true[i] = fast_true[i].max(((got - truth) / truth).abs());
                }
                worst_libm[i] = worst_libm[i].max(((got - libm) / libm).abs());
                worst_true[i] = worst_true[i].max(((got - truth) / truth).abs());
            }
        };
        // Every binade from subnormals to the top (the fast range and libm's ends on both sides),
        // then the errors and sliding variables the controllers see, finely.
        let mut x = 4e-320_f64;
        while x < 1e308 {
            check(x);
            x *= 1.000_731;
        }
        let mut x = 1e-12_f64;
        while x < 1e4 {
            check(x);
            x *= 1.000_013;
        }
        // Within 1e-15 of the truth (libm's cube root, refined) for every power up to 5/3, which
        // covers the proposed law's 1/3, 2/3, 4/3 and 5/3; in the range kept as |x|^(−1/3) (every
        // error and sliding variable a run sees) within 3 ulp for every power up to 8/3. Outside
        // it the powers are libm's root raised by multiplication, as before.
        for n in 0..=8 {
            if n <= 5 {
                assert!(worst_true[n] <= 1e-15, "{n}/3: worst relative error {:e}", worst_true[n]);
            }
            assert!(
                fast_true[n] <= 7e-16,
                "{n}/3: worst relative error in the fast range {:e}",
                fast_true[n]
            );
        }
        // Against libm's cube root raised by `powi`, which has up to 3 ulp of error of its own
        // from the fourth power on.
        for (n, w) in worst_libm.iter().enumerate().take(4) {
            assert!(*w <= 1e-15, "{n}/3: worst relative difference to libm {w:e}");
        }
        for x in [0.0, -0.0, f64::INFINITY] {
            assert_eq!(FracPow::new(1, 3).abs_pow(x), x.abs());
        }
        assert_eq!(FracPow::new(0, 3).abs_pow(0.0), 1.0);
        assert_eq!(FracPow::new(1, 3).abs_pow(8.0), 2.0);
        assert!(FracPow::new(2, 3).abs_pow(f64::NAN).is_nan());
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
