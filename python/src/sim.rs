//! `simulate` and `scenario`: closed-loop runs on the f64 path, their trajectories as arrays (the columns of
//! the CLI's `trajectory.csv`) and their summary (`summary.json`).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use forcesweep::sim::{run, Row, Sim, SimConfig};
use forcesweep::store::sim::{run_summary, Written};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::{json_config, json_to_py, value_error};

/// A simulation config: a TOML file (as `simulate --config` reads it), or the JSON text of a dict.
pub fn sim_config(path: Option<PathBuf>, json: Option<&str>) -> PyResult<SimConfig> {
    match (path, json) {
        (Some(p), None) => {
            let text = std::fs::read_to_string(&p)
                .with_context(|| format!("--config {}: cannot read", p.display()))
                .map_err(value_error)?;
            // paths inside the config are relative to its directory, as for the command line
            SimConfig::from_toml(&text, &p.display().to_string())
                .map(|mut c: SimConfig| {
                    let dir = p.parent().unwrap_or(std::path::Path::new(""));
                    c.arm = forcesweep::model::spec_beside(dir, &c.arm);
                    c
                })
                .map_err(value_error)
        }
        (None, Some(j)) => json_config(j, "config"),
        _ => Err(PyValueError::new_err(
            "config: give a dict or the path of a TOML file",
        )),
    }
}

/// One column of the logged rows as an array: (T,) or (T, width).
fn column<'py>(
    py: Python<'py>,
    rows: &[Row],
    width: Option<usize>,
    get: impl Fn(&Row) -> Vec<f64>,
) -> PyResult<Bound<'py, PyAny>> {
    let flat: Vec<f64> = rows.iter().flat_map(&get).collect();
    Ok(match width {
        None => PyArray1::from_vec(py, flat).into_any(),
        Some(w) => Array2::from_shape_vec((rows.len(), w), flat)
            .map_err(|e| PyValueError::new_err(e.to_string()))?
            .into_pyarray(py)
            .into_any(),
    })
}

/// simulate(path=None, json=None, every=1) → dict: the native half of `forcesweep.simulate`.
#[pyfunction]
#[pyo3(signature = (path=None, json=None, every=1))]
pub fn simulate<'py>(
    py: Python<'py>,
    path: Option<PathBuf>,
    json: Option<&str>,
    every: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let cfg = sim_config(path, json)?;
    if every == 0 {
        return Err(PyValueError::new_err("every: log every K-th step, K ≥ 1"));
    }
    let w = py.detach(|| -> PyResult<Written> {
        let sim = Sim::new(&cfg).map_err(value_error)?;
        let t0 = Instant::now();
        let result = run(&sim, every);
        Ok(Written {
            sim,
            result,
            elapsed_s: t0.elapsed().as_secs_f64(),
        })
    })?;
    let n = w.sim.model.n();
    let rows = &w.result.rows;
    let d = PyDict::new(py);
    d.set_item("t", column(py, rows, None, |r| vec![r.t])?)?;
    d.set_item("q", column(py, rows, Some(n), |r| r.q.clone())?)?;
    d.set_item("qd", column(py, rows, Some(n), |r| r.qd.clone())?)?;
    d.set_item("x", column(py, rows, Some(2), |r| r.x.to_vec())?)?;
    d.set_item("e", column(py, rows, Some(2), |r| r.e.to_vec())?)?;
    d.set_item("e_norm", column(py, rows, None, |r| vec![r.e_norm])?)?;
    d.set_item("s", column(py, rows, None, |r| vec![r.s])?)?;
    d.set_item("tau", column(py, rows, Some(n), |r| r.tau.clone())?)?;
    // the summary is the command line's, a pure function of the config; the timing sits beside it
    d.set_item("summary", json_to_py(py, &run_summary(&cfg, &w))?)?;
    d.set_item("elapsed_s", w.elapsed_s)?;
    Ok(d)
}

/// scenario(name) → the config of one of the CLI's presets ("paper-hold", "paper-line" for the run with
/// optimisation, "paper-line-without" for the one without) as a dict.
#[pyfunction]
pub fn scenario<'py>(py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyAny>> {
    let cfg = match name {
        "paper-hold" => SimConfig::paper_hold(),
        "paper-line" => SimConfig::paper_line(-20.0),
        "paper-line-without" => SimConfig::paper_line(0.0),
        other => {
            return Err(PyValueError::new_err(format!(
            "scenario {other:?}: expected \"paper-hold\", \"paper-line\" or \"paper-line-without\""
        )))
        }
    };
    json_to_py(py, &cfg)
}
