//! Every controller's search space (the `*_SEARCH_SPACE` tables beside its parameters) names real
//! parameters with finite ranges 0 < low <= high, and the controller builds at both ends of every
//! range, around the parameters of every built-in scenario (Table 2 on two joints; the joint-1 set).

use nalgebra::SVector;
use tlsmc_core::controller::{SearchRange, MLTDE_SEARCH_SPACE, PPPD_SEARCH_SPACE, PROPOSED_SEARCH_SPACE, RLTDE_SEARCH_SPACE};
use tlsmc_core::scenario::joint1_controllers;
use tlsmc_core::{ControllerKind, ControllerSet};

/// `set` with parameter `name` of `kind` scaled by `f`; `None` if `kind` has no such number.
fn scaled<const N: usize>(mut set: ControllerSet<N>, kind: ControllerKind, name: &str, f: f64) -> Option<ControllerSet<N>> {
    let v: &mut SVector<f64, N> = match (kind, name) {
        (ControllerKind::Proposed, "m_bar") => &mut set.proposed.m_bar,
        (ControllerKind::Proposed, "k0_bar") => &mut set.proposed.k0_bar,
        (ControllerKind::Proposed, "k1_bar") => &mut set.proposed.k1_bar,
        (ControllerKind::Proposed, "k2_bar") => &mut set.proposed.k2_bar,
        (ControllerKind::Proposed, "eta0") => &mut set.proposed.eta0,
        (ControllerKind::Proposed, "eta1") => &mut set.proposed.eta1,
        (ControllerKind::Proposed, "eta2") => &mut set.proposed.eta2,
        (ControllerKind::Proposed, "xi_s") => &mut set.proposed.xi_s,
        (ControllerKind::Proposed, "xi_e") => &mut set.proposed.xi_e,
        (ControllerKind::Proposed, "xi_0") => &mut set.proposed.xi_0,
        (ControllerKind::Rltde, "m_bar") => &mut set.rltde.m_bar,
        (ControllerKind::Rltde, "kc0") => &mut set.rltde.kc0,
        (ControllerKind::Rltde, "kc1") => &mut set.rltde.kc1,
        (ControllerKind::Rltde, "kc2_init") => &mut set.rltde.kc2_init,
        (ControllerKind::Rltde, "phi") => &mut set.rltde.phi,
        (ControllerKind::Rltde, "alpha") => &mut set.rltde.alpha,
        (ControllerKind::Rltde, "chi") => {
            set.rltde.chi *= f;
            return Some(set);
        }
        (ControllerKind::Mltde, "m_bar_min") => &mut set.mltde.m_bar_min,
        (ControllerKind::Mltde, "k0") => &mut set.mltde.k0,
        (ControllerKind::Mltde, "alpha") => &mut set.mltde.alpha,
        (ControllerKind::Mltde, "delta") => &mut set.mltde.delta,
        (ControllerKind::Pppd, "rho_inf") => &mut set.pppd.rho_inf,
        (ControllerKind::Pppd, "kv") => &mut set.pppd.kv,
        (ControllerKind::Pppd, "kp") => &mut set.pppd.kp,
        (ControllerKind::Pppd, "k_eps") => &mut set.pppd.k_eps,
        (ControllerKind::Pppd, "gamma") => {
            set.pppd.gamma *= f;
            return Some(set);
        }
        (ControllerKind::Pppd, "kappa") => {
            set.pppd.kappa *= f;
            return Some(set);
        }
        _ => return None,
    };
    *v *= f;
    Some(set)
}

fn space(kind: ControllerKind) -> &'static [SearchRange] {
    match kind {
        ControllerKind::Proposed => PROPOSED_SEARCH_SPACE,
        ControllerKind::Rltde => RLTDE_SEARCH_SPACE,
        ControllerKind::Mltde => MLTDE_SEARCH_SPACE,
        ControllerKind::Pppd => PPPD_SEARCH_SPACE,
    }
}

fn check_ends<const N: usize>(set: ControllerSet<N>, label: &str) {
    for kind in ControllerKind::ALL {
        let ranges = space(kind);
        assert!(!ranges.is_empty(), "{}: empty search space", kind.name());
        for (i, r) in ranges.iter().enumerate() {
            assert!(
                r.low.is_finite() && r.high.is_finite() && 0.0 < r.low && r.low <= r.high,
                "{} `{}`: {}..{} must be finite with 0 < low <= high",
                kind.name(),
                r.name,
                r.low,
                r.high
            );
            assert!(
                ranges[..i].iter().all(|o| o.name != r.name),
                "{} `{}` is declared twice",
                kind.name(),
                r.name
            );
            for f in [r.low, r.high] {
                let s = scaled(set, kind, r.name, f).unwrap_or_else(|| panic!("{}: `{}` is not a parameter", kind.name(), r.name));
                if let Err(e) = s.build(kind) {
                    panic!("{label}: {} `{}` × {f} breaks a validation rule: {e}", kind.name(), r.name);
                }
            }
        }
    }
}

#[test]
fn every_range_end_passes_validation_around_table_2() {
    check_ends(ControllerSet::<2>::default(), "Table 2, two joints");
    check_ends(ControllerSet::<1>::default(), "Table 2, one joint");
}

#[test]
fn every_range_end_passes_validation_around_the_joint1_set() {
    check_ends(joint1_controllers(), "joint-1 target");
}

#[test]
fn a_range_beyond_a_rule_is_caught_by_the_same_check() {
    // The check is not vacuous: PPPD's κ × 10 leaves (0, 1], RLTDE's m_bar × 0 is not > 0.
    let set = ControllerSet::<2>::default();
    assert!(scaled(set, ControllerKind::Pppd, "kappa", 10.0)
        .unwrap()
        .build(ControllerKind::Pppd)
        .is_err());
    assert!(scaled(set, ControllerKind::Rltde, "m_bar", 0.0)
        .unwrap()
        .build(ControllerKind::Rltde)
        .is_err());
    assert!(scaled(set, ControllerKind::Proposed, "eta2", 1000.0)
        .unwrap()
        .build(ControllerKind::Proposed)
        .is_err());
}
