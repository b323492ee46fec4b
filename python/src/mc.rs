//! `montecarlo`: a Monte Carlo study run batch after batch in memory (the batches of `forcesweep montecarlo`,
//! checking for Ctrl-C between them), its rows as columns (those of `rollouts.csv`) and its summary.

use std::path::PathBuf;

use anyhow::Context;
use forcesweep::montecarlo::{
    column_values, run_baseline, run_batch, summary, Column, Exec, Row, SavedTrajectory, Study,
    StudyConfig, Table,
};
use indicatif::ProgressBar;
use numpy::PyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::{device, interrupted, json_config, json_to_py, value_error};

/// A study config: a TOML file (as `montecarlo --config` reads it), the JSON text of a dict, or the default.
fn study_config(path: Option<PathBuf>, json: Option<&str>) -> PyResult<StudyConfig> {
    match (path, json) {
        (Some(p), None) => {
            let text = std::fs::read_to_string(&p)
                .with_context(|| format!("--config {}: cannot read", p.display()))
                .map_err(value_error)?;
            // paths inside the study file are relative to its directory, as for the command line
            StudyConfig::from_toml(&text, &p.display().to_string())
                .map(|c| c.beside(p.parent().unwrap_or(std::path::Path::new(""))))
                .map_err(value_error)
        }
        (None, Some(j)) => json_config(j, "study"),
        (None, None) => Ok(StudyConfig::default()),
        _ => Err(PyValueError::new_err(
            "study: give a dict or the path of a TOML file",
        )),
    }
}

/// Every batch of the study in order (as `forcesweep montecarlo` cuts them), checking for Ctrl-C between.
fn run_all(study: &Study, exec: &Exec) -> PyResult<(Vec<Row>, Vec<SavedTrajectory>)> {
    let (total, b) = (study.cfg.rollouts, study.cfg.batch.max(1));
    let (mut rows, mut saved) = (Vec::new(), Vec::new());
    for a in (0..total).step_by(b) {
        let ks: Vec<usize> = (a..(a + b).min(total)).collect();
        let (r, t) = run_batch(study, &ks, exec, &ProgressBar::hidden()).map_err(value_error)?;
        rows.extend(r);
        saved.extend(t);
        if let Some(e) = interrupted() {
            return Err(e);
        }
    }
    rows.sort_by_key(|r| r.index);
    Ok((rows, saved))
}

/// The rows as columns, named and ordered as `rollouts.csv`'s header: int64, bool and float64 arrays, and lists
/// of text (`inverse`, `strategy`, `reason`), which the Python half turns into string arrays.
fn columns_dict<'py>(py: Python<'py>, rows: &[Row], n: Table) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (name, values) in column_values(rows, n) {
        let v: Bound<'py, PyAny> = match values {
            Column::Ints(v) => {
                PyArray1::from_vec(py, v.into_iter().map(|x| x as i64).collect()).into_any()
            }
            Column::Flags(v) => PyArray1::from_vec(py, v).into_any(),
            Column::Numbers(v) => PyArray1::from_vec(py, v).into_any(),
            Column::Texts(v) => v.into_pyobject(py)?.into_any(),
        };
        d.set_item(name, v)?;
    }
    Ok(d)
}

/// montecarlo(path=None, json=None, device="auto") → dict: the native half of `forcesweep.montecarlo`.
#[pyfunction]
#[pyo3(signature = (path=None, json=None, device="auto"))]
pub fn montecarlo<'py>(
    py: Python<'py>,
    path: Option<PathBuf>,
    json: Option<&str>,
    device: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let cfg = study_config(path, json)?;
    device::wants_gpu(device)?;
    let (study, rows, saved, gpu, elapsed) = py.detach(|| -> PyResult<_> {
        let study = Study::new(cfg).map_err(value_error)?;
        let gpu = device::open(device)?;
        let t0 = std::time::Instant::now();
        let exec = Exec::new(&study, gpu).map_err(value_error)?;
        let baseline = run_baseline(&study, &exec).map_err(value_error)?;
        let (rows, saved) = run_all(&study, &exec)?;
        Ok((
            study,
            (rows, baseline),
            saved,
            gpu,
            t0.elapsed().as_secs_f64(),
        ))
    })?;
    let (rows, baseline) = rows;
    let d = columns_dict(py, &rows, study.table())?;
    d.set_item(
        "summary",
        json_to_py(py, &summary(&study.cfg, &rows, &baseline, None))?,
    )?;
    d.set_item("trajectories", saved.into_iter().collect::<Vec<_>>())?;
    d.set_item("device", device::describe(gpu))?;
    d.set_item("engine", if gpu.is_some() { "gpu" } else { "cpu" })?;
    d.set_item("elapsed_s", elapsed)?;
    Ok(d)
}

/// The default study of an arm (every key of a study config with its default; `montecarlo --arm ARM`'s) as a
/// dict.
#[pyfunction]
#[pyo3(signature = (arm="paper"))]
pub fn default_study<'py>(py: Python<'py>, arm: &str) -> PyResult<Bound<'py, PyAny>> {
    json_to_py(py, &StudyConfig::default_for(arm))
}

/// The names of the columns of `rollouts.csv` (and of `montecarlo`'s result) for an n-joint arm, planar or
/// spatial.
#[pyfunction]
#[pyo3(signature = (n, spatial=false))]
pub fn columns(n: usize, spatial: bool) -> Vec<String> {
    forcesweep::montecarlo::columns(Table { n, spatial })
}
