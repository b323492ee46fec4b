//! The `device` argument ("auto", "cpu", "gpu") and the GPU, opened once per process and shared by every call.

use std::sync::OnceLock;

use forcesweep::gpu::{Gpu, GpuOptions, NO_ADAPTER_HINT};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// The default adapter, or why there is none (an error opening it), found on first use.
static GPU: OnceLock<Result<Option<Gpu>, String>> = OnceLock::new();

/// The process's GPU (opened on first use; call without the GIL, opening takes a while).
fn shared_gpu() -> Result<Option<&'static Gpu>, String> {
    GPU.get_or_init(|| Gpu::new(&GpuOptions::default()).map_err(|e| forcesweep::cli::message(&e)))
        .as_ref()
        .map(Option::as_ref)
        .map_err(Clone::clone)
}

/// Which engine a `device` argument asks for (true: the GPU, if any).
pub(crate) fn wants_gpu(device: &str) -> PyResult<bool> {
    match device {
        "auto" | "gpu" => Ok(true),
        "cpu" => Ok(false),
        other => Err(PyValueError::new_err(format!(
            "device {other:?}: expected \"auto\", \"cpu\" or \"gpu\""
        ))),
    }
}

/// The GPU for `device` (call without the GIL): `None` for "cpu", and for "auto" without an adapter; "gpu"
/// without one is the CLI's `--gpu` error.
pub(crate) fn open(device: &str) -> PyResult<Option<&'static Gpu>> {
    if !wants_gpu(device)? {
        return Ok(None);
    }
    match shared_gpu().map_err(PyValueError::new_err)? {
        None if device == "gpu" => Err(PyValueError::new_err(format!("--gpu: {NO_ADAPTER_HINT}"))),
        g => Ok(g),
    }
}

/// The device a run used, in words, as the CLI records it beside its outputs.
pub(crate) fn describe(gpu: Option<&Gpu>) -> String {
    forcesweep::store::device(gpu)
}

/// The GPU adapter forcesweep uses ("name (backend, type)"), or None where there is none.
#[pyfunction]
pub fn gpu_adapter(py: Python<'_>) -> PyResult<Option<String>> {
    let gpu = py.detach(shared_gpu).map_err(PyValueError::new_err)?;
    Ok(gpu.map(Gpu::describe))
}
