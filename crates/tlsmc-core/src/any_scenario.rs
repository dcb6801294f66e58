//! [`AnyScenario`]: a scenario of any core plant and joint count, as one value (what a
//! resolved-scenario file holds and a binary runs). Its own module, beside `scenario`: an arm's
//! scenario needs [`Arm`], and arm.rs already builds on scenario.rs.

use crate::arm::Arm;
use crate::plant::{JointOne, TwoLink};
use crate::scenario::Scenario;

/// A scenario of the joint-1 plant, the 2-DOF arm, or an arm of 1 to 7 joints from a model file.
/// [`on_any_scenario!`](crate::on_any_scenario) runs code on the scenario inside, whatever its type.
// One value per run, never moved in a loop: boxing the large variants would only add an indirection.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug, PartialEq)]
pub enum AnyScenario {
    JointOne(Scenario<1, JointOne>),
    TwoLink(Scenario<2, TwoLink>),
    Arm1(Scenario<1, Arm<1>>),
    Arm2(Scenario<2, Arm<2>>),
    Arm3(Scenario<3, Arm<3>>),
    Arm4(Scenario<4, Arm<4>>),
    Arm5(Scenario<5, Arm<5>>),
    Arm6(Scenario<6, Arm<6>>),
    Arm7(Scenario<7, Arm<7>>),
}

/// The most joints an [`AnyScenario`] arm has (the wire's `MAX_JOINTS`, the bindings' arms).
pub const MAX_ARM_JOINTS: usize = 7;

/// `on_any_scenario!(value, s => body)`: runs `body` with `s` bound to the [`Scenario`] inside an
/// [`AnyScenario`] (or a reference to one), whatever its plant; the body is monomorphised for
/// each variant, so generic functions called on `s` see its joint count and plant type.
#[macro_export]
macro_rules! on_any_scenario {
    ($e:expr, $s:ident => $body:expr) => {
        match $e {
            $crate::any_scenario::AnyScenario::JointOne($s) => $body,
            $crate::any_scenario::AnyScenario::TwoLink($s) => $body,
            $crate::any_scenario::AnyScenario::Arm1($s) => $body,
            $crate::any_scenario::AnyScenario::Arm2($s) => $body,
            $crate::any_scenario::AnyScenario::Arm3($s) => $body,
            $crate::any_scenario::AnyScenario::Arm4($s) => $body,
            $crate::any_scenario::AnyScenario::Arm5($s) => $body,
            $crate::any_scenario::AnyScenario::Arm6($s) => $body,
            $crate::any_scenario::AnyScenario::Arm7($s) => $body,
        }
    };
}

/// What kind of plant an [`AnyScenario`] has.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlantKind {
    JointOne,
    TwoLink,
    /// An arm from a model file.
    Arm,
}

impl PlantKind {
    /// As a resolved-scenario file and docs/glossary.md spell it: `joint-one`, `two-link`, `arm`.
    pub fn name(self) -> &'static str {
        match self {
            Self::JointOne => "joint-one",
            Self::TwoLink => "two-link",
            Self::Arm => "arm",
        }
    }
}

impl AnyScenario {
    pub fn name(&self) -> &str {
        on_any_scenario!(self, s => &s.name)
    }

    /// The joint count `N`.
    pub fn joints(&self) -> usize {
        on_any_scenario!(self, s => s.config.tau_max.len())
    }

    pub fn plant_kind(&self) -> PlantKind {
        match self {
            Self::JointOne(_) => PlantKind::JointOne,
            Self::TwoLink(_) => PlantKind::TwoLink,
            _ => PlantKind::Arm,
        }
    }
}

macro_rules! from_scenario {
    ($($variant:ident: $n:literal, $p:ty;)*) => {
        $(impl From<Scenario<$n, $p>> for AnyScenario {
            fn from(s: Scenario<$n, $p>) -> Self {
                Self::$variant(s)
            }
        })*
    };
}

from_scenario! {
    JointOne: 1, JointOne;
    TwoLink: 2, TwoLink;
    Arm1: 1, Arm<1>;
    Arm2: 2, Arm<2>;
    Arm3: 3, Arm<3>;
    Arm4: 4, Arm<4>;
    Arm5: 5, Arm<5>;
    Arm6: 6, Arm<6>;
    Arm7: 7, Arm<7>;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::{experiment, sim1};

    #[test]
    fn the_macro_reaches_every_variant_with_its_joint_count() {
        let a: AnyScenario = sim1().into();
        let b: AnyScenario = experiment().into();
        assert_eq!((a.joints(), a.plant_kind(), a.name()), (2, PlantKind::TwoLink, "sim1"));
        assert_eq!((b.joints(), b.plant_kind(), b.name()), (1, PlantKind::JointOne, "experiment"));
        // Generic code runs on the scenario inside.
        let n = on_any_scenario!(&a, s => s.config.initial.theta.len());
        assert_eq!(n, 2);
        assert_ne!(a, b);
    }
}
