//! `forcesweep._forcesweep`: the native half of the Python module `forcesweep` (python/forcesweep/__init__.py
//! holds the Python half: argument normalisation, docstrings, the public names).
//!
//! Every function calls the forcesweep library in memory (no subprocess, no temporary file), releases the GIL
//! while it computes, and checks for Ctrl-C between chunks, row blocks or batches (KeyboardInterrupt). Library
//! errors become `ValueError` with the command line's one-line message ([`forcesweep::cli::message`]).

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

mod arm;
mod device;
mod eval;
mod mc;
mod sim;
mod sweep;

/// A library error as a `ValueError` carrying the CLI's one-line message.
pub(crate) fn value_error(e: anyhow::Error) -> PyErr {
    PyValueError::new_err(forcesweep::cli::message(&e))
}

/// Ctrl-C pressed since the last check, seen from a thread that released the GIL: takes the GIL for the check
/// and returns the KeyboardInterrupt (or whatever a signal handler raised).
pub(crate) fn interrupted() -> Option<PyErr> {
    Python::attach(|py| py.check_signals().err())
}

/// Text parsed by the Python `json` module: the exact values serde_json wrote (its floats round-trip).
pub(crate) fn json_to_py<'py>(
    py: Python<'py>,
    value: &impl serde::Serialize,
) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(value).map_err(|e| value_error(e.into()))?;
    py.import("json")?.call_method1("loads", (text,))
}

/// A JSON text from Python (`json.dumps` of a config dict) as a typed config; errors name `origin`.
pub(crate) fn json_config<T: serde::de::DeserializeOwned>(text: &str, origin: &str) -> PyResult<T> {
    let value: serde_json::Value =
        serde_json::from_str(text).map_err(|e| PyValueError::new_err(format!("{origin}: {e}")))?;
    serde_json::from_value(value).map_err(|e| PyValueError::new_err(format!("{origin}: {e}")))
}

#[pymodule]
fn _forcesweep(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("MEASURES", forcesweep::sweep::MEASURES.to_vec())?;
    m.add_class::<arm::Arm>()?;
    m.add_class::<arm::UrdfArm>()?;
    m.add_class::<sweep::SweepResult>()?;
    m.add_function(wrap_pyfunction!(device::gpu_adapter, m)?)?;
    m.add_function(wrap_pyfunction!(eval::evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::sweep, m)?)?;
    m.add_function(wrap_pyfunction!(sim::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(sim::scenario, m)?)?;
    m.add_function(wrap_pyfunction!(mc::montecarlo, m)?)?;
    m.add_function(wrap_pyfunction!(mc::default_study, m)?)?;
    m.add_function(wrap_pyfunction!(mc::columns, m)?)?;
    Ok(())
}
