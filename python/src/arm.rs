//! `Arm`: a planar n-link arm (forcesweep's `Model`) and the name it was given (`paper`, `paper:N`, a file); and
//! `UrdfArm`: a spatial chain from a URDF file (or the `panda` preset), for `evaluate`.

use std::path::PathBuf;

use forcesweep::model::Model;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::value_error;

/// A planar n-link arm: link lengths, masses, COMs, inertias, friction, payload and gravity.
///
/// Build one with `Arm.paper()` (the 4-link arm of the paper's Appendix A), `Arm.paper(n)` (n of its links) or
/// `Arm.from_toml(path)` (the arm file format of docs/reference.md). `Arm.from_urdf(path, tip)` gives a `UrdfArm`.
#[pyclass(name = "Arm", module = "forcesweep", frozen)]
#[derive(Clone)]
pub struct Arm {
    pub model: Model,
    /// The arm as the CLI's `--arm` names it (`paper`, `paper:N`, or the file's path).
    pub spec: String,
}

impl Arm {
    /// An arm from a `--arm` value; errors are the CLI's.
    pub fn from_spec_str(spec: &str) -> PyResult<Arm> {
        Ok(Arm {
            model: forcesweep::model::load_planar(spec).map_err(value_error)?,
            spec: spec.to_string(),
        })
    }
}

#[pymethods]
impl Arm {
    /// The paper's arm (Appendix A): 4 links, or its first `n` links (n ≥ 2).
    #[staticmethod]
    #[pyo3(signature = (n=None))]
    fn paper(n: Option<usize>) -> PyResult<Arm> {
        Arm::from_spec_str(&match n {
            None => "paper".to_string(),
            Some(n) => format!("paper:{n}"),
        })
    }

    /// An arm from a TOML arm file (gravity, payload, one [[links]] table per link).
    #[staticmethod]
    fn from_toml(path: PathBuf) -> PyResult<Arm> {
        Ok(Arm {
            model: Model::from_toml_file(&path).map_err(value_error)?,
            spec: path.display().to_string(),
        })
    }

    /// An arm from the CLI's `--arm` value: "paper", "paper:N" or a path to a TOML arm file.
    #[staticmethod]
    fn from_spec(spec: &str) -> PyResult<Arm> {
        Arm::from_spec_str(spec)
    }

    /// A spatial arm from a URDF file (or the preset "panda"): the chain from the root link to `tip` (default:
    /// the preset's tip, or the file's only leaf link), position task. `evaluate` takes it; the sweeps and
    /// studies are planar.
    #[staticmethod]
    #[pyo3(signature = (path, tip=None))]
    fn from_urdf(path: PathBuf, tip: Option<String>) -> PyResult<UrdfArm> {
        UrdfArm::load(&path.display().to_string(), tip.as_deref())
    }

    /// The number of links (joints).
    #[getter]
    fn n(&self) -> usize {
        self.model.n()
    }

    /// The arm as the CLI's `--arm` names it (what config dicts may give as "arm").
    #[getter]
    fn spec(&self) -> String {
        self.spec.clone()
    }

    /// The links, base first: dicts of length, mass, com, inertia, friction.
    #[getter]
    fn links<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
        self.model
            .links
            .iter()
            .map(|l| {
                let d = PyDict::new(py);
                d.set_item("length", l.length)?;
                d.set_item("mass", l.mass)?;
                d.set_item("com", l.com)?;
                d.set_item("inertia", l.inertia)?;
                d.set_item("friction", l.friction)?;
                Ok(d)
            })
            .collect()
    }

    /// Point mass at the end of the last link (kg).
    #[getter]
    fn payload(&self) -> f64 {
        self.model.payload
    }

    /// Gravity (m/s², along −y).
    #[getter]
    fn gravity(&self) -> f64 {
        self.model.gravity
    }

    /// The sum of the link lengths (m).
    #[getter]
    fn reach(&self) -> f64 {
        self.model.reach()
    }

    /// The arm in the TOML arm-file format.
    fn to_toml(&self) -> String {
        self.model.to_toml()
    }

    fn __repr__(&self) -> String {
        format!("Arm({:?}, n={})", self.spec, self.model.n())
    }
}

/// An `arm` argument: an `Arm`, or a `--arm` string.
pub fn arm_arg(obj: &Bound<'_, PyAny>) -> PyResult<Arm> {
    if let Ok(a) = obj.cast::<Arm>() {
        return Ok(a.get().clone());
    }
    if obj.cast::<UrdfArm>().is_ok() {
        return Err(pyo3::exceptions::PyValueError::new_err(
            "arm: a URDF arm runs on evaluate (and on the command line's eval and simulate); the sweeps and \
             Monte Carlo studies are planar (issues 12 and 13)",
        ));
    }
    match obj.extract::<String>() {
        Ok(s) => Arm::from_spec_str(&s),
        Err(_) => Err(pyo3::exceptions::PyTypeError::new_err(
            "arm: expected an Arm or a string (\"paper\", \"paper:N\" or a TOML arm file)",
        )),
    }
}

/// A spatial arm from URDF (`Arm.from_urdf(path, tip)`, `UrdfArm.panda()`): its moving joints (q in chain order,
/// root first), the tip link's origin as the task point (position task, m = 3) and force points given as
/// `"LINK:X,Y,Z"` in that link's frame.
#[pyclass(name = "UrdfArm", module = "forcesweep", frozen)]
#[derive(Clone)]
pub struct UrdfArm {
    pub arm: forcesweep::cpu::arm::Arm,
    /// The file or preset as given.
    pub spec: String,
}

impl UrdfArm {
    pub fn load(spec: &str, tip: Option<&str>) -> PyResult<UrdfArm> {
        let urdf = forcesweep::model::load_spatial(spec, tip).map_err(|e| value_error(e.into()))?;
        Ok(UrdfArm {
            arm: forcesweep::cpu::arm::Arm {
                chain: urdf.chain,
                task: forcesweep::cpu::arm::Task::Position,
            },
            spec: spec.to_string(),
        })
    }
}

#[pymethods]
impl UrdfArm {
    /// The Franka Panda of example-robot-data (compiled in), tip `panda_hand` unless `tip` is given.
    #[staticmethod]
    #[pyo3(signature = (tip=None))]
    fn panda(tip: Option<String>) -> PyResult<UrdfArm> {
        UrdfArm::load("panda", tip.as_deref())
    }

    /// The number of moving joints.
    #[getter]
    fn n(&self) -> usize {
        self.arm.n()
    }

    /// The file or preset it was loaded from.
    #[getter]
    fn spec(&self) -> String {
        self.spec.clone()
    }

    fn __repr__(&self) -> String {
        format!("UrdfArm({:?}, n={})", self.spec, self.arm.n())
    }
}
