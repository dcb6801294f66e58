//! `search_space`: each controller's search space for equal-effort tuning, as the core declares
//! it beside the controller's parameters (`tlsmc_core::controller::*_SEARCH_SPACE`).

use pyo3::prelude::*;
use pyo3::types::PyDict;
use tlsmc_core::controller::{SearchRange, MLTDE_SEARCH_SPACE, PPPD_SEARCH_SPACE, PROPOSED_SEARCH_SPACE, RLTDE_SEARCH_SPACE};
use tlsmc_core::ControllerKind;

use crate::errors;

/// The search space of one controller: parameter name -> (low, high), in declaration order.
///
/// Each parameter is the scenario's value times a factor drawn log-uniformly from
/// [low, high] (a per-joint parameter keeps its ratio between joints).
#[pyfunction]
pub fn search_space<'py>(py: Python<'py>, controller: &str) -> PyResult<Bound<'py, PyDict>> {
    let kind = ControllerKind::parse(controller)
        .ok_or_else(|| errors::parameter("controller", format!("controller {controller:?}: {}", ControllerKind::rule())))?;
    let ranges: &[SearchRange] = match kind {
        ControllerKind::Proposed => PROPOSED_SEARCH_SPACE,
        ControllerKind::Rltde => RLTDE_SEARCH_SPACE,
        ControllerKind::Mltde => MLTDE_SEARCH_SPACE,
        ControllerKind::Pppd => PPPD_SEARCH_SPACE,
    };
    let out = PyDict::new(py);
    for r in ranges {
        out.set_item(r.name, (r.low, r.high))?;
    }
    Ok(out)
}
