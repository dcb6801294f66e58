//! `tlsmc._tlsmc`: the Python face of tlsmc-core. Conversion code only; every law, plant and
//! simulation step is the core's. One file per area: controllers, plants (the built-in ones) and
//! arm (any serial arm from a URDF), signals (reference, disturbance, sensor), scenario (runs and
//! the built-ins), record (a run's samples), batch (many runs on every core), wire (the frame
//! codec), rt (the virtual target of tlsmc-rt), control (the loop state machine both real-time
//! loops run), errors (the exceptions, and the one mapping to them).

mod arm;
mod batch;
mod control;
mod controllers;
mod convert;
mod errors;
mod limits;
mod live;
mod overrides;
mod plants;
mod record;
mod rt;
mod scenario;
mod search;
mod signals;
mod simd;
mod wire;

use pyo3::prelude::*;

#[pymodule]
mod _tlsmc {
    use pyo3::prelude::*;

    #[pymodule_export]
    use crate::arm::PyArm;
    #[pymodule_export]
    use crate::batch::{records_bytes, run_batch};
    #[pymodule_export]
    use crate::control::{cli_help, log_columns, rt_mode, window_bounds, write_loop_mcap};
    #[pymodule_export]
    use crate::control::{run_loop, PyLoopState};
    #[pymodule_export]
    use crate::controllers::{PyController, PyMltde, PyPppd, PyProposed, PyRltde};
    #[pymodule_export]
    use crate::limits::{PyLimits, PyLinkWatchdog, PyStop};
    #[pymodule_export]
    use crate::live::PyLogChannels;
    #[pymodule_export]
    use crate::plants::{PyJointOne, PyTwoLink};
    #[pymodule_export]
    use crate::record::PyRecord;
    #[pymodule_export]
    use crate::rt::{check_baud, check_priority, make_realtime, PyTarget};
    #[pymodule_export]
    use crate::scenario::{builtin, PyRawScenario};
    #[pymodule_export]
    use crate::search::search_space;
    #[pymodule_export]
    use crate::signals::{PyPulseTrain, PySensor, PySinusoid};
    #[pymodule_export]
    use crate::simd::{set_simd_path, simd_path};
    #[pymodule_export]
    use crate::wire::{crc32, decode, encode_command, encode_state, reseal, PyFrame, PyFrameKey, PyStreamDecoder};

    #[pymodule_init]
    fn init(m: &Bound<'_, PyModule>) -> PyResult<()> {
        crate::errors::register(m)?;
        m.add("MAX_JOINTS", crate::convert::MAX_JOINTS)?;
        m.add("SIGNALS", crate::record::SIGNALS.to_vec())?;
        m.add("TABLE3_WINDOW", crate::record::TABLE3_WINDOW)?;
        m.add("MAX_SUBSTEPS", tlsmc_core::sim::MAX_SUBSTEPS)?;
        m.add("MAX_RECORD_BYTES", tlsmc_core::sim::MAX_RECORD_BYTES)?;
        m.add("MAX_DELAY", tlsmc_core::sensor::MAX_DELAY)?;
        m.add("MAX_PPR", tlsmc_core::sensor::MAX_PPR)?;
        m.add("MAX_NAME", crate::scenario::MAX_NAME)?;
        m.add("BUILTIN", pyo3::types::PyTuple::new(m.py(), crate::scenario::BUILTIN)?)?;
        // The four controllers by name, in Table 3's order, and the class of each.
        m.add(
            "CONTROLLERS",
            pyo3::types::PyTuple::new(m.py(), tlsmc_core::ControllerKind::ALL.map(tlsmc_core::ControllerKind::name))?,
        )?;
        m.add("CONTROLLER_CLASSES", crate::controllers::classes(m.py())?)?;
        m.add("METRIC_NAMES", tlsmc_core::metrics::METRIC_NAMES.to_vec())?;
        m.add("SCENARIO_OPTIONS", crate::overrides::SCENARIO_OPTIONS.to_vec())?;
        m.add("MAX_WORKERS", crate::batch::MAX_WORKERS)?;
        m.add("__version__", env!("CARGO_PKG_VERSION"))?;
        m.add("FRAME_LEN", crate::wire::FRAME_BYTES)?;
        m.add("PROTOCOL_VERSION", crate::wire::PROTOCOL_VERSION)?;
        // The sample-log columns of both loops (LoopState.log() has them in this order).
        // The loops' exit statuses, one table for the binary and `tlsmc bridge`: a reason's status,
        // not in control, and a lost output (after the report).
        let exit = pyo3::types::PyDict::new(m.py());
        for r in tlsmc_rt::report::ExitReason::ALL {
            exit.set_item(r.name(), r.exit_status())?;
        }
        m.add("EXIT_STATUS", exit)?;
        m.add("EXIT_NOT_IN_CONTROL", tlsmc_rt::report::EXIT_NOT_IN_CONTROL)?;
        m.add("EXIT_OUTPUT_FAILED", tlsmc_rt::outputs::EXIT_OUTPUT_FAILED)?;
        m.add("LOG_COLUMNS", pyo3::types::PyTuple::new(m.py(), tlsmc_rt::log::LOG_COLUMNS)?)?;
        // The one option spec of each real-time CLI, and the old spellings each still takes.
        m.add("LOOP_OPTIONS", crate::control::option_table(m.py(), &tlsmc_rt::options::LOOP)?)?;
        m.add("TARGET_OPTIONS", crate::control::option_table(m.py(), &tlsmc_rt::options::TARGET)?)?;
        m.add(
            "LOOP_DEPRECATED",
            crate::control::deprecated_table(m.py(), &tlsmc_rt::options::LOOP)?,
        )?;
        m.add(
            "TARGET_DEPRECATED",
            crate::control::deprecated_table(m.py(), &tlsmc_rt::options::TARGET)?,
        )?;
        // `--window`'s rule in words (the CLIs read the flag in Python; the loop checks it in Rust).
        m.add("WINDOW_RULE", tlsmc_rt::options::WINDOW.rule())?;
        for (name, bit) in crate::wire::STATUS_BITS {
            m.add(name, bit)?;
        }
        Ok(())
    }
}
