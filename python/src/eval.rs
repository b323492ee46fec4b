//! `evaluate`: every measure of `forcesweep eval` (and ∇s) at a batch of configurations, on the f64 path, in
//! parallel over rows (rayon) with the GIL released.

use forcesweep::cpu::arm::{parse_link_point, Arm};
use forcesweep::cpu::measures::{
    evaluate as evaluate_one, evaluate_arm, sensitivity_gradient, sensitivity_gradient_arm,
    Evaluation, PerInverse,
};
use forcesweep::cpu::BodyPoint;
use forcesweep::model::chain::ChainPoint;
use forcesweep::model::Model;
use nalgebra::{DMatrix, DVector, Vector2};
use numpy::{IntoPyArray, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;

use crate::arm::{arm_arg, UrdfArm};
use crate::{interrupted, value_error};

/// Rows evaluated between two checks for Ctrl-C.
const BLOCK: usize = 4096;

/// The output keys and the shape of one entry: those of a configuration, and those of a configuration and a
/// force point. The values of a row are emitted in this order by [`row_values`].
struct Schema {
    common: Vec<(String, Vec<usize>)>,
    point: Vec<(String, Vec<usize>)>,
}

/// The keys of an arm of `n` joints, `m` task rows and points of dimension `d` (planar: m = d = 2; a URDF arm's
/// position task: m = d = 3).
fn schema(n: usize, m: usize, d: usize, force: bool, weighted: bool) -> Schema {
    let mut inv = vec!["pinv", "dyn"];
    if weighted {
        inv.push("weighted");
    }
    let key = |name: &str, shape: &[usize]| (name.to_string(), shape.to_vec());
    let common = vec![
        key("x", &[m]),
        key("jacobian", &[m, n]),
        key("inertia", &[n, n]),
        key("jacobian_condition", &[]),
    ];
    let mut point = vec![key("point", &[d]), key("force_jacobian", &[d, n])];
    point.extend(inv.iter().map(|i| key(&format!("psi_{i}"), &[])));
    point.extend([
        key("s", &[]),
        key("grad_s", &[n]),
        key("reduced_inertia", &[d, d]),
    ]);
    if force {
        point.extend(inv.iter().map(|i| key(&format!("psi_f_{i}"), &[])));
        point.extend(inv.iter().map(|i| key(&format!("f_eq_{i}"), &[d])));
        point.extend(inv.iter().map(|i| key(&format!("tau_eq_{i}"), &[n])));
        point.extend([key("lemma2", &[]), key("lemma3", &[])]);
    }
    Schema { common, point }
}

fn size(shape: &[usize]) -> usize {
    shape.iter().product()
}

fn each<T>(p: &PerInverse<T>) -> impl Iterator<Item = &T> {
    [&p.pinv, &p.dyn_].into_iter().chain(p.weighted.as_ref())
}

/// The values of one force point, in the order of [`Schema::point`].
fn point_values(ev: &Evaluation, grad: &[f64], out: &mut Vec<f64>) {
    out.extend(ev.point.iter().copied());
    out.extend(ev.force_jacobian.iter().flatten());
    out.extend(each(&ev.psi).copied());
    out.push(ev.s);
    out.extend(grad);
    match &ev.reduced_inertia {
        Some(m) => out.extend(m.iter().flatten()),
        None => out.extend(std::iter::repeat_n(f64::NAN, ev.point.len().pow(2))),
    }
    if let (Some(pf), Some(fe), Some(te)) = (&ev.psi_f, &ev.f_eq, &ev.tau_eq) {
        out.extend(each(pf).copied());
        out.extend(each(fe).flatten());
        out.extend(each(te).flatten());
        let flag = |b: Option<bool>| b.unwrap_or(false) as u8 as f64;
        out.extend([flag(ev.lemma2), flag(ev.lemma3)]);
    }
}

/// The arm of a batch: planar (the `eval` path of planar arms) or a URDF chain.
enum Which {
    Planar(Model, Vec<BodyPoint>, Option<Vector2<f64>>),
    Urdf(Box<Arm>, Vec<ChainPoint>, Option<DVector<f64>>),
}

/// What a batch is evaluated with.
struct Inputs {
    which: Which,
    weights: Option<DMatrix<f64>>,
}

impl Inputs {
    fn points(&self) -> usize {
        match &self.which {
            Which::Planar(_, p, _) => p.len(),
            Which::Urdf(_, p, _) => p.len(),
        }
    }

    fn n(&self) -> usize {
        match &self.which {
            Which::Planar(m, ..) => m.n(),
            Which::Urdf(a, ..) => a.n(),
        }
    }

    /// The evaluation and ∇s of row `q` at point `k`.
    fn eval(&self, q: &[f64], k: usize) -> Result<(Evaluation, DVector<f64>), String> {
        let w = self.weights.as_ref();
        let r = match &self.which {
            Which::Planar(model, points, force) => evaluate_one(model, q, points[k], *force, w)
                .and_then(|ev| Ok((ev, sensitivity_gradient(model, q, points[k])?.1))),
            Which::Urdf(arm, points, force) => evaluate_arm(arm, q, points[k], force.clone(), w)
                .and_then(|ev| Ok((ev, sensitivity_gradient_arm(arm, q, points[k])?.1))),
        };
        r.map_err(|e| e.to_string())
    }
}

/// One row: (the configuration's values, the values of each point); errors as the CLI words them, with the
/// row in place of `--q`.
fn row_values(inp: &Inputs, i: usize, q: &[f64]) -> Result<(Vec<f64>, Vec<Vec<f64>>), String> {
    let fail = |e: &dyn std::fmt::Display| format!("q[{i}] (q = {q:?}): {e}");
    if let Some((j, v)) = q.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(format!(
            "q[{i}]: entry {} ({v}) is not a finite number",
            j + 1
        ));
    }
    let mut common = Vec::new();
    let mut per_point = Vec::with_capacity(inp.points());
    for k in 0..inp.points() {
        let (ev, grad) = inp.eval(q, k).map_err(|e| fail(&e))?;
        if k == 0 {
            common.extend(ev.x.iter().copied());
            common.extend(ev.jacobian.iter().flatten());
            common.extend(ev.inertia.iter().flatten());
            common.push(ev.jacobian_condition);
        }
        let mut v = Vec::new();
        point_values(&ev, grad.as_slice(), &mut v);
        per_point.push(v);
    }
    Ok((common, per_point))
}

/// The per-key output buffers of a batch.
struct Outputs {
    schema: Schema,
    common: Vec<Vec<f64>>,
    point: Vec<Vec<f64>>,
}

impl Outputs {
    fn push(&mut self, common: &[f64], per_point: &[Vec<f64>]) {
        let mut at = 0;
        for ((_, shape), buf) in self.schema.common.iter().zip(&mut self.common) {
            buf.extend_from_slice(&common[at..at + size(shape)]);
            at += size(shape);
        }
        for vals in per_point {
            let mut at = 0;
            for ((_, shape), buf) in self.schema.point.iter().zip(&mut self.point) {
                buf.extend_from_slice(&vals[at..at + size(shape)]);
                at += size(shape);
            }
        }
    }

    /// A failed row under errors="nan": NaN everywhere, lemma flags false.
    fn push_nan(&mut self, points: usize) {
        let nan = |s: &Schema, common: bool| -> Vec<f64> {
            let keys = if common { &s.common } else { &s.point };
            keys.iter()
                .flat_map(|(name, shape)| {
                    let v = if name.starts_with("lemma") {
                        0.0
                    } else {
                        f64::NAN
                    };
                    std::iter::repeat_n(v, size(shape))
                })
                .collect()
        };
        let (c, p) = (nan(&self.schema, true), nan(&self.schema, false));
        self.push(&c, &vec![p; points]);
    }
}

/// Evaluates every row, block after block, checking for Ctrl-C between blocks; returns the buffers and which
/// rows succeeded.
fn run_rows(
    inp: &Inputs,
    q: &[f64],
    rows: usize,
    raise: bool,
    out: &mut Outputs,
) -> PyResult<Vec<bool>> {
    let n = inp.n();
    let mut ok = Vec::with_capacity(rows);
    for start in (0..rows).step_by(BLOCK) {
        let end = (start + BLOCK).min(rows);
        let block: Vec<_> = (start..end)
            .into_par_iter()
            .map(|i| row_values(inp, i, &q[i * n..(i + 1) * n]))
            .collect();
        for r in block {
            ok.push(r.is_ok());
            match r {
                Ok((c, p)) => out.push(&c, &p),
                Err(e) if raise => return Err(PyValueError::new_err(e)),
                Err(_) => out.push_nan(inp.points()),
            }
        }
        if let Some(e) = interrupted() {
            return Err(e);
        }
    }
    Ok(ok)
}

/// evaluate(arm, q, at, force=None, weights=None, errors="raise") → dict of arrays, shapes (N, P, …): the
/// native half of `forcesweep.evaluate` (which takes one point or q of shape (n,) and drops those axes). `arm`
/// is an `Arm` (or a `--arm` string) or a `UrdfArm`.
#[pyfunction]
#[pyo3(signature = (arm, q, at, force=None, weights=None, errors="raise"))]
pub fn evaluate<'py>(
    py: Python<'py>,
    arm: &Bound<'py, PyAny>,
    q: PyReadonlyArray2<'py, f64>,
    at: Vec<String>,
    force: Option<Vec<f64>>,
    weights: Option<Vec<f64>>,
    errors: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let raise = match errors {
        "raise" => true,
        "nan" => false,
        other => {
            return Err(PyValueError::new_err(format!(
                "errors {other:?}: expected \"raise\" or \"nan\""
            )))
        }
    };
    if at.is_empty() {
        return Err(PyValueError::new_err("at: give at least one force point"));
    }
    let fmt = |v: &[f64]| {
        v.iter()
            .map(|x| x.to_string())
            .collect::<Vec<_>>()
            .join(",")
    };
    let which = match arm.cast::<UrdfArm>() {
        Ok(u) => urdf_inputs(&u.get().arm, &at, force.as_deref())?,
        Err(_) => planar_inputs(arm_arg(arm)?.model, &at, force.as_deref(), &fmt)?,
    };
    let (n, m, d) = match &which {
        Which::Planar(model, ..) => (model.n(), 2, 2),
        Which::Urdf(a, ..) => (a.n(), a.task.m(), a.task.d()),
    };
    let shape = q.shape().to_vec();
    if shape[1] != n {
        return Err(PyValueError::new_err(format!(
            "q: shape ({}, {}), but the arm has {n} joints (give shape (N, {n}) or ({n},))",
            shape[0], shape[1]
        )));
    }
    let weights = weights
        .map(|w| forcesweep::cli::eval::parse_weights(&fmt(&w), n))
        .transpose()
        .map_err(value_error)?;
    let s = schema(n, m, d, force.is_some(), weights.is_some());
    let inp = Inputs { which, weights };
    let qv = q.as_slice()?.to_vec();
    let rows = shape[0];
    let mut out = Outputs {
        common: vec![Vec::new(); s.common.len()],
        point: vec![Vec::new(); s.point.len()],
        schema: s,
    };
    let ok = py.detach(|| run_rows(&inp, &qv, rows, raise, &mut out))?;
    to_dict(py, out, rows, inp.points(), ok)
}

/// A planar arm's points (`LINK:DIST`) and force (`FX,FY`), parsed as the CLI does.
fn planar_inputs(
    model: Model,
    at: &[String],
    force: Option<&[f64]>,
    fmt: &dyn Fn(&[f64]) -> String,
) -> PyResult<Which> {
    let points = at
        .iter()
        .map(|s| BodyPoint::parse(s, &model).map_err(|e| value_error(e.into())))
        .collect::<PyResult<Vec<_>>>()?;
    let force = force
        .map(|f| forcesweep::cli::eval::parse_force(&fmt(f)))
        .transpose()
        .map_err(value_error)?;
    Ok(Which::Planar(model, points, force))
}

/// A URDF arm's points (`LINK:X,Y,Z` in that link's frame) and force (`FX,FY,FZ`, non-zero).
fn urdf_inputs(arm: &Arm, at: &[String], force: Option<&[f64]>) -> PyResult<Which> {
    let points = at
        .iter()
        .map(|s| parse_link_point("at", s, &arm.chain).map_err(|e| value_error(e.into())))
        .collect::<PyResult<Vec<_>>>()?;
    let d = arm.task.d();
    let force = match force {
        Some(f) if f.len() != d || f.iter().any(|v| !v.is_finite()) => {
            return Err(PyValueError::new_err(format!(
                "force: {d} finite components FX,FY,FZ, got {f:?}"
            )))
        }
        Some(f) if f.iter().all(|v| *v == 0.0) => {
            return Err(PyValueError::new_err(
                "force: the force must be non-zero (ψ_F needs its direction)",
            ))
        }
        Some(f) => Some(DVector::from_column_slice(f)),
        None => None,
    };
    Ok(Which::Urdf(Box::new(arm.clone()), points, force))
}

/// The buffers as numpy arrays: (N, …) for the configuration's keys, (N, P, …) for the points'.
fn to_dict(
    py: Python<'_>,
    out: Outputs,
    rows: usize,
    points: usize,
    ok: Vec<bool>,
) -> PyResult<Bound<'_, PyDict>> {
    let d = PyDict::new(py);
    let array = |buf: Vec<f64>, lead: &[usize], shape: &[usize]| -> PyResult<Bound<'_, PyAny>> {
        let full: Vec<usize> = lead.iter().chain(shape).copied().collect();
        let a = numpy::ndarray::ArrayD::from_shape_vec(full, buf)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok(a.into_pyarray(py).into_any())
    };
    for ((name, shape), buf) in out.schema.common.iter().zip(out.common) {
        d.set_item(name, array(buf, &[rows], shape)?)?;
    }
    for ((name, shape), buf) in out.schema.point.iter().zip(out.point) {
        let a = array(buf, &[rows, points], shape)?;
        let a = if name.starts_with("lemma") {
            a.call_method1("astype", ("bool",))?
        } else {
            a
        };
        d.set_item(name, a)?;
    }
    d.set_item("ok", numpy::PyArray1::from_vec(py, ok))?;
    Ok(d)
}
