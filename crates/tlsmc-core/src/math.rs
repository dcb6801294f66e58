//! Elementwise helpers of SPEC §1: signed and absolute fractional powers, sign, saturation.
//!
//! The paper's powers are ratios of odd integers. With the default denominators (3) a power is
//! a cube root raised to a small integer, which costs far less than `powf`; `FracPow` picks that
//! path once, when a controller is built, so the step does no branching on the exponent's form.

use crate::error::{invalid, Result};

/// `sgn(x)` with `sgn(0) = 0` (SPEC §1), and NaN kept out by the callers' input checks.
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

/// How a power `|x|^(num/den)` is evaluated.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Method {
    /// `den == 1`: an integer power.
    Integer,
    /// `den == 3`: `cbrt(|x|)^num`.
    CubeRoot,
    /// Anything else: `powf`.
    General,
}

/// The exponent `num/den` (a non-negative rational) of a fractional power.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FracPow {
    num: u32,
    den: u32,
    exp: f64,
    method: Method,
}

impl FracPow {
    /// `num/den` with `den > 0`. Used with the exponents of SPEC §1, all of which are ≥ 0.
    pub fn new(num: u32, den: u32) -> Self {
        debug_assert!(den > 0, "FracPow denominator must be positive");
        let method = match den {
            1 => Method::Integer,
            3 => Method::CubeRoot,
            _ => Method::General,
        };
        Self {
            num,
            den,
            exp: f64::from(num) / f64::from(den),
            method,
        }
    }

    /// The exponent as a float.
    pub fn value(&self) -> f64 {
        self.exp
    }

    /// `|x|^(num/den)`; `0^0 = 1` as usual.
    #[inline]
    pub fn abs_pow(&self, x: f64) -> f64 {
        let a = x.abs();
        match self.method {
            Method::Integer => powu(a, self.num),
            Method::CubeRoot => powu(a.cbrt(), self.num),
            Method::General => a.powf(self.exp),
        }
    }

    /// `sig(x, num/den) = sign(x)·|x|^(num/den)`, the paper's real odd root `x^(p/q)`.
    #[inline]
    pub fn sig(&self, x: f64) -> f64 {
        sgn(x) * self.abs_pow(x)
    }

    /// The exponent's numerator and denominator.
    pub fn ratio(&self) -> (u32, u32) {
        (self.num, self.den)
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
        _ => a.powi(n as i32),
    }
}

/// The four exponents of the proposed controller, validated against SPEC §1:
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
}

impl Exponents {
    /// Checks the SPEC §1 rules and prepares the powers.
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
