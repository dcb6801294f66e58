//! Controller parameters by name: the one table of each controller's parameter names, used by
//! the Python keyword arguments, run overrides and the loops' `--param NAME=VALUE`.

use nalgebra::SVector;

/// One controller parameter, borrowed by name ([`NamedParams::param_mut`]); how it is stored
/// says what value it takes.
#[derive(Debug)]
pub enum ParamMut<'a, const N: usize> {
    /// One number for the whole controller (`ts`, `chi`).
    Real(&'a mut f64),
    /// An integer (the proposed controller's exponents).
    Count(&'a mut u32),
    /// One number per joint.
    PerJoint(&'a mut SVector<f64, N>),
    /// One number per joint, or none (an optional bound, off in the paper).
    Optional(&'a mut Option<SVector<f64, N>>),
}

/// One controller parameter's value, read by name ([`NamedParams::param`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ParamRef<'a, const N: usize> {
    Real(f64),
    Count(u32),
    PerJoint(&'a SVector<f64, N>),
    Optional(Option<&'a SVector<f64, N>>),
}

impl<'a, const N: usize> From<&'a mut f64> for ParamMut<'a, N> {
    fn from(v: &'a mut f64) -> Self {
        Self::Real(v)
    }
}
impl<'a, const N: usize> From<&'a mut u32> for ParamMut<'a, N> {
    fn from(v: &'a mut u32) -> Self {
        Self::Count(v)
    }
}
impl<'a, const N: usize> From<&'a mut SVector<f64, N>> for ParamMut<'a, N> {
    fn from(v: &'a mut SVector<f64, N>) -> Self {
        Self::PerJoint(v)
    }
}
impl<'a, const N: usize> From<&'a mut Option<SVector<f64, N>>> for ParamMut<'a, N> {
    fn from(v: &'a mut Option<SVector<f64, N>>) -> Self {
        Self::Optional(v)
    }
}
impl<'a, const N: usize> From<&'a f64> for ParamRef<'a, N> {
    fn from(v: &'a f64) -> Self {
        Self::Real(*v)
    }
}
impl<'a, const N: usize> From<&'a u32> for ParamRef<'a, N> {
    fn from(v: &'a u32) -> Self {
        Self::Count(*v)
    }
}
impl<'a, const N: usize> From<&'a SVector<f64, N>> for ParamRef<'a, N> {
    fn from(v: &'a SVector<f64, N>) -> Self {
        Self::PerJoint(v)
    }
}
impl<'a, const N: usize> From<&'a Option<SVector<f64, N>>> for ParamRef<'a, N> {
    fn from(v: &'a Option<SVector<f64, N>>) -> Self {
        Self::Optional(v.as_ref())
    }
}

/// The rule a parameter's value as text broke ([`ParamMut::set_text`]); its `Display` is the
/// rule in words, with the joint count where the value is per joint.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TextRule {
    Real,
    Count,
    PerJoint { joints: usize },
    Optional { joints: usize },
}

impl core::fmt::Display for TextRule {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let per_joint = |f: &mut core::fmt::Formatter<'_>, joints: usize| match joints {
            1 => write!(f, "must be a number (the controller has one joint)"),
            n => write!(
                f,
                "must be a number (every joint) or {n} numbers separated by commas (one per joint)"
            ),
        };
        match *self {
            Self::Real => write!(f, "must be a number"),
            Self::Count => write!(f, "must be an integer in 0..=4294967295"),
            Self::PerJoint { joints } => per_joint(f, joints),
            Self::Optional { joints } => {
                per_joint(f, joints)?;
                write!(f, ", or `none`")
            }
        }
    }
}

impl<const N: usize> ParamMut<'_, N> {
    /// Sets the parameter from text (a command-line value): a number, one per joint separated
    /// by commas, or `none` for an optional bound. On `Err` (the rule the text broke) nothing
    /// is changed. Whether the value itself is allowed is the controller's rule, checked when
    /// it is built.
    pub fn set_text(self, text: &str) -> Result<(), TextRule> {
        let per_joint = |rule| -> Result<SVector<f64, N>, TextRule> {
            let parts: Vec<&str> = text.split(',').map(str::trim).collect();
            let nums: Vec<f64> = parts.iter().map(|p| p.parse::<f64>()).collect::<Result<_, _>>().map_err(|_| rule)?;
            match nums.len() {
                1 => Ok(SVector::repeat(nums[0])),
                n if n == N => Ok(SVector::from_column_slice(&nums)),
                _ => Err(rule),
            }
        };
        match self {
            Self::Real(v) => *v = text.trim().parse().map_err(|_| TextRule::Real)?,
            Self::Count(v) => *v = text.trim().parse().map_err(|_| TextRule::Count)?,
            Self::PerJoint(v) => *v = per_joint(TextRule::PerJoint { joints: N })?,
            Self::Optional(v) if text.trim().eq_ignore_ascii_case("none") => *v = None,
            Self::Optional(v) => *v = Some(per_joint(TextRule::Optional { joints: N })?),
        }
        Ok(())
    }
}

impl<const N: usize> ParamRef<'_, N> {
    /// Joint `i`'s value (`None`: an optional bound that is off).
    pub fn joint(&self, i: usize) -> Option<f64> {
        match self {
            Self::Real(v) => Some(*v),
            Self::Count(v) => Some(f64::from(*v)),
            Self::PerJoint(v) => Some(v[i]),
            Self::Optional(v) => v.map(|v| v[i]),
        }
    }
}

/// A controller's parameters, each reachable by its field name (the one list of the names).
pub trait NamedParams<const N: usize> {
    /// Field names in declaration order.
    const NAMES: &'static [&'static str];
    /// Parameter `name`, to set; `None` if there is no such parameter.
    fn param_mut(&mut self, name: &str) -> Option<ParamMut<'_, N>>;
    /// Parameter `name`'s value; `None` if there is no such parameter.
    fn param(&self, name: &str) -> Option<ParamRef<'_, N>>;
}

/// Implements [`NamedParams`] for a parameter struct from its field list (written once, beside
/// the struct).
macro_rules! named_params {
    ($ty:ident, [$($field:ident),* $(,)?]) => {
        impl<const N: usize> $crate::controller::NamedParams<N> for $ty<N> {
            const NAMES: &'static [&'static str] = &[$(stringify!($field)),*];
            fn param_mut(&mut self, name: &str) -> Option<$crate::controller::ParamMut<'_, N>> {
                match name {
                    $(stringify!($field) => Some((&mut self.$field).into()),)*
                    _ => None,
                }
            }
            fn param(&self, name: &str) -> Option<$crate::controller::ParamRef<'_, N>> {
                match name {
                    $(stringify!($field) => Some((&self.$field).into()),)*
                    _ => None,
                }
            }
        }
    };
}
pub(crate) use named_params;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::{MltdeParams, PppdParams, ProposedParams, RltdeParams};

    /// Every name reaches a field, and setting one through its name changes exactly that field.
    fn each_name_is_its_field<P: NamedParams<2> + Default + PartialEq + Clone + core::fmt::Debug>() {
        for &name in P::NAMES {
            let mut p = P::default();
            let (text, value) = match p.param(name) {
                Some(ParamRef::Count(_)) => ("77", 77.0),
                Some(_) => ("7.25", 7.25),
                None => panic!("{name} reaches no field"),
            };
            p.param_mut(name).unwrap().set_text(text).unwrap();
            assert_ne!(p, P::default(), "{name}: setting it changed nothing");
            assert_eq!(p.param(name).unwrap().joint(1), Some(value), "{name}");
            let d = P::default();
            for &other in P::NAMES.iter().filter(|&&o| o != name) {
                let (now, was) = (p.param(other).unwrap(), d.param(other).unwrap());
                assert_eq!(
                    (now.joint(0), now.joint(1)),
                    (was.joint(0), was.joint(1)),
                    "setting {name} changed {other}"
                );
            }
        }
        assert!(P::default().param("nope").is_none());
    }

    #[test]
    fn names_reach_their_fields() {
        each_name_is_its_field::<ProposedParams<2>>();
        each_name_is_its_field::<RltdeParams<2>>();
        each_name_is_its_field::<MltdeParams<2>>();
        each_name_is_its_field::<PppdParams<2>>();
    }

    #[test]
    fn text_values_and_their_rules() {
        let mut p = RltdeParams::<2>::default();
        p.param_mut("kc0").unwrap().set_text("1, 2").unwrap();
        assert_eq!(p.kc0, SVector::<f64, 2>::new(1.0, 2.0));
        assert_eq!(p.param_mut("kc0").unwrap().set_text("1,2,3"), Err(TextRule::PerJoint { joints: 2 }));
        assert_eq!(p.param_mut("chi").unwrap().set_text("x"), Err(TextRule::Real));
        p.param_mut("kc2_max").unwrap().set_text("100").unwrap();
        assert_eq!(p.kc2_max, Some(SVector::<f64, 2>::repeat(100.0)));
        p.param_mut("kc2_max").unwrap().set_text("None").unwrap();
        assert_eq!(p.kc2_max, None);
        assert_eq!(p.param_mut("kc2_max").unwrap().set_text(""), Err(TextRule::Optional { joints: 2 }));
        let mut q = ProposedParams::<1>::default();
        assert_eq!(q.param_mut("p1").unwrap().set_text("-1"), Err(TextRule::Count));
        assert_eq!(q, ProposedParams::<1>::default(), "a refused text changes nothing");
        // The rule names the joint count where it matters.
        assert_eq!(
            TextRule::PerJoint { joints: 2 }.to_string(),
            "must be a number (every joint) or 2 numbers separated by commas (one per joint)"
        );
        assert_eq!(
            TextRule::Optional { joints: 1 }.to_string(),
            "must be a number (the controller has one joint), or `none`"
        );
    }
}
