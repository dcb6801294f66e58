//! Which instructions the batch's SIMD lanes run on: `simd_path()` and `set_simd_path(path)`.

use pyo3::prelude::*;
use tlsmc_core::sim_lanes::{self, Simd};

/// The instruction set the lanes of `run_batch` use now: `"avx2"` (chosen at run time when the
/// CPU has it) or `"scalar"` (the baseline x86-64 build). Both give the same numbers.
#[pyfunction]
pub fn simd_path() -> &'static str {
    sim_lanes::simd().name()
}

/// Chooses the lanes' instruction set for the whole process: `"auto"` (AVX2 where the CPU has
/// it; the default), `"scalar"` or `"avx2"` (an error where the CPU lacks it). For benchmarks
/// and tests; every path gives the same numbers bit for bit.
#[pyfunction]
pub fn set_simd_path(path: &str) -> PyResult<()> {
    let choice = match path {
        "auto" => None,
        "scalar" => Some(Simd::Scalar),
        "avx2" => Some(Simd::Avx2),
        other => {
            return Err(crate::errors::parameter(
                "path",
                format!("parameter `path` = {other:?}: must be \"auto\", \"scalar\" or \"avx2\""),
            ))
        }
    };
    sim_lanes::set_simd(choice).map_err(|e| crate::errors::parameter("path", format!("parameter `path` = {path:?}: {e}")))
}
