//! Closed-loop simulation on the f64 reference path: the controller of eq. 33 ([`crate::cpu::control`]) driving the
//! plant of eq. 29 under external forces, integrated by classical RK4 with a fixed step.
//!
//! Conventions (`shared/paper.md`, "Control" and "The paper's simulations"):
//! - **zero-order hold**: τ and the external torque Σ J_Fᵀ F₀ are evaluated at the start of each step and held
//!   through the four RK4 stages (a 1/dt Hz digital controller; MuJoCo's semantics for `qfrc_applied`);
//! - **switches** (force on/off, k_g steps) take effect at the first step whose start time t_k = k·dt satisfies
//!   t_k ≥ t_switch (to within 10⁻⁹ dt, so that 0.2 s at dt = 1 ms is step 200);
//! - **samples**: the state at each switch time, before the switch acts (the start of that step), and at the end;
//! - the run **diverges** — and stops, keeping what it has — when J becomes singular (σ_min/σ_max < 10⁻¹⁰), H stops
//!   being positive definite, a state stops being finite, or a joint speed exceeds [`MAX_SPEED`].

use anyhow::{bail, Context};
use nalgebra::{DVector, Vector2};
use serde::{Deserialize, Serialize};

use crate::cpu::control::{objective, Controller, PhiDot, TaskRef, WeightedPoint};
use crate::cpu::dynamics::{external_torque, forward_dynamics, PointForce};
use crate::cpu::ik::{solve_last_two, Branch};
use crate::cpu::integrate::rk4_step;
use crate::cpu::inverse::Inverse;
use crate::cpu::kinematics::{tip, BodyPoint};
use crate::model::Model;

/// Joint speed (rad/s) past which a run counts as diverged.
pub const MAX_SPEED: f64 = 1e4;

/// A gain given as one value for every axis, or one per axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Gain {
    Scalar(f64),
    Diag(Vec<f64>),
}

impl Gain {
    fn expand(&self, key: &str, n: usize) -> anyhow::Result<DVector<f64>> {
        let v = match self {
            Gain::Scalar(g) => vec![*g; n],
            Gain::Diag(d) if d.len() == n => d.clone(),
            Gain::Diag(d) => bail!(
                "{key}: {} values given, {n} needed (or one for all)",
                d.len()
            ),
        };
        if let Some(bad) = v.iter().find(|g| !g.is_finite() || **g < 0.0) {
            bail!("{key} = {bad}: gains must be finite and ≥ 0");
        }
        Ok(DVector::from_vec(v))
    }
}

/// Which generalized inverse the controller uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum InverseName {
    Pinv,
    #[default]
    Dyn,
    Weighted,
}

/// The initial state: `q`, or `q_free` with a branch, solved so that the tip starts on the trajectory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct Initial {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub q: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub q_free: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub branch: Option<Branch>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub qd: Option<Vec<f64>>,
}

/// The desired end-effector motion.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum TrajectorySpec {
    /// Hold a point.
    Hold { point: [f64; 2] },
    /// A straight line with a trapezoidal velocity profile (|ẍ| = accel, |ẋ| ≤ vmax), moving from `start` s.
    Line {
        from: [f64; 2],
        to: [f64; 2],
        start: f64,
        accel: f64,
        vmax: f64,
    },
}

/// A force F₀ at a body point, on from `on` (s) until `off` (s, never if absent).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ForceSpec {
    pub at: String,
    pub force: [f64; 2],
    #[serde(default)]
    pub on: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub off: Option<f64>,
}

/// A point of the optimised objective (eq. 40).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OptimisePoint {
    pub at: String,
    #[serde(default = "one")]
    pub weight: f64,
}

/// k_g from time `t` on (k_g is 0 before the first step).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GainStep {
    pub t: f64,
    pub kg: f64,
}

fn one() -> f64 {
    1.0
}
fn default_arm() -> String {
    "paper".into()
}
fn default_dt() -> f64 {
    1e-3
}
fn default_kp() -> Gain {
    Gain::Scalar(1000.0)
}
fn default_kv() -> Gain {
    Gain::Scalar(80.0)
}
fn default_kn() -> Gain {
    Gain::Scalar(50.0)
}
fn default_phi_dot() -> PhiDot {
    PhiDot::Hessian
}

/// A simulation, as written in a `--config` TOML file (every key is documented in the README).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimConfig {
    #[serde(default = "default_arm")]
    pub arm: String,
    #[serde(default = "default_dt")]
    pub dt: f64,
    pub duration: f64,
    #[serde(default)]
    pub inverse: InverseName,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub weights: Option<Vec<f64>>,
    #[serde(default = "default_kp")]
    pub kp: Gain,
    #[serde(default = "default_kv")]
    pub kv: Gain,
    #[serde(default = "default_kn")]
    pub kn: Gain,
    /// Diagonal of K in φ = k_g K ∇S (default I).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub k: Option<Gain>,
    #[serde(default)]
    pub compensate_friction: bool,
    #[serde(default = "default_phi_dot")]
    pub phi_dot: PhiDot,
    pub initial: Initial,
    pub trajectory: TrajectorySpec,
    #[serde(default)]
    pub forces: Vec<ForceSpec>,
    /// The points of S; default: the first force's point with weight 1.
    #[serde(default)]
    pub optimise: Vec<OptimisePoint>,
    #[serde(default)]
    pub gain: Vec<GainStep>,
}

impl SimConfig {
    /// The paper's hold run (Figs. 11–12): tip held at [0, 2.2], F₀ = [50, −86.6] N at the end of link 2 from
    /// 0.2 s, k_g = −20 from 3.5 s, 5 s.
    pub fn paper_hold() -> SimConfig {
        SimConfig {
            arm: "paper".into(),
            dt: 1e-3,
            duration: 5.0,
            inverse: InverseName::Dyn,
            weights: None,
            kp: default_kp(),
            kv: default_kv(),
            kn: default_kn(),
            k: None,
            compensate_friction: false,
            phi_dot: PhiDot::Hessian,
            initial: Initial {
                q_free: Some(vec![2.2, -1.2]),
                branch: Some(Branch::Minus),
                ..Initial::default()
            },
            trajectory: TrajectorySpec::Hold { point: [0.0, 2.2] },
            forces: vec![ForceSpec {
                at: "2:1.0".into(),
                force: [50.0, -86.6],
                on: 0.2,
                off: None,
            }],
            optimise: Vec::new(),
            gain: vec![GainStep { t: 3.5, kg: -20.0 }],
        }
    }

    /// The paper's line run (Fig. 13, forcesweep convention): [0, 2.2] → [1, 2.2] from 0.5 s (2 m/s², 0.5 m/s),
    /// the same force from 0.2 s, 4 s, with k_g constant throughout.
    pub fn paper_line(kg: f64) -> SimConfig {
        SimConfig {
            duration: 4.0,
            trajectory: TrajectorySpec::Line {
                from: [0.0, 2.2],
                to: [1.0, 2.2],
                start: 0.5,
                accel: 2.0,
                vmax: 0.5,
            },
            gain: if kg != 0.0 {
                vec![GainStep { t: 0.0, kg }]
            } else {
                Vec::new()
            },
            ..SimConfig::paper_hold()
        }
    }

    pub fn from_toml(text: &str, origin: &str) -> anyhow::Result<SimConfig> {
        toml::from_str(text).map_err(|e| anyhow::anyhow!("{origin}: {}", e.to_string().trim()))
    }
}

/// The desired motion, evaluated at any time.
#[derive(Debug, Clone)]
pub enum Trajectory {
    Hold(Vector2<f64>),
    Line {
        from: Vector2<f64>,
        dir: Vector2<f64>,
        length: f64,
        start: f64,
        accel: f64,
        /// Peak speed and the durations of the acceleration and cruise phases.
        vpeak: f64,
        t_acc: f64,
        t_cruise: f64,
    },
}

impl Trajectory {
    fn new(spec: &TrajectorySpec) -> anyhow::Result<Trajectory> {
        let v2 = |a: [f64; 2], key: &str| -> anyhow::Result<Vector2<f64>> {
            if !a.iter().all(|v| v.is_finite()) {
                bail!("trajectory.{key} = {a:?}: not finite");
            }
            Ok(Vector2::new(a[0], a[1]))
        };
        Ok(match spec {
            TrajectorySpec::Hold { point } => Trajectory::Hold(v2(*point, "point")?),
            TrajectorySpec::Line {
                from,
                to,
                start,
                accel,
                vmax,
            } => {
                let (a, b) = (v2(*from, "from")?, v2(*to, "to")?);
                for (key, v) in [("start", *start), ("accel", *accel), ("vmax", *vmax)] {
                    if !v.is_finite() || (key != "start" && v <= 0.0) || v < 0.0 {
                        bail!(
                            "trajectory.{key} = {v}: must be finite and {}",
                            if key == "start" { "≥ 0" } else { "> 0" }
                        );
                    }
                }
                let length = (b - a).norm();
                let dir = if length > 0.0 {
                    (b - a) / length
                } else {
                    Vector2::zeros()
                };
                // trapezoid, or a triangle when the line is too short to reach vmax
                let (vpeak, t_acc, t_cruise) = if length >= vmax * vmax / accel {
                    (*vmax, vmax / accel, (length - vmax * vmax / accel) / vmax)
                } else {
                    let t = (length / accel).sqrt();
                    (accel * t, t, 0.0)
                };
                Trajectory::Line {
                    from: a,
                    dir,
                    length,
                    start: *start,
                    accel: *accel,
                    vpeak,
                    t_acc,
                    t_cruise,
                }
            }
        })
    }

    /// x_d, ẋ_d, ẍ_d at time t.
    pub fn at(&self, t: f64) -> TaskRef {
        match *self {
            Trajectory::Hold(p) => TaskRef {
                x: p,
                xd: Vector2::zeros(),
                xdd: Vector2::zeros(),
            },
            Trajectory::Line {
                from,
                dir,
                length,
                start,
                accel,
                vpeak,
                t_acc,
                t_cruise,
            } => {
                let tau = t - start;
                let total = 2.0 * t_acc + t_cruise;
                let (s, v, a) = if tau <= 0.0 {
                    (0.0, 0.0, 0.0)
                } else if tau < t_acc {
                    (0.5 * accel * tau * tau, accel * tau, accel)
                } else if tau < t_acc + t_cruise {
                    (
                        0.5 * accel * t_acc * t_acc + vpeak * (tau - t_acc),
                        vpeak,
                        0.0,
                    )
                } else if tau < total {
                    let r = total - tau;
                    (length - 0.5 * accel * r * r, accel * r, -accel)
                } else {
                    (length, 0.0, 0.0)
                };
                TaskRef {
                    x: from + s * dir,
                    xd: v * dir,
                    xdd: a * dir,
                }
            }
        }
    }

    /// When the motion ends (0 for a hold).
    pub fn end(&self) -> f64 {
        match *self {
            Trajectory::Hold(_) => 0.0,
            Trajectory::Line {
                start,
                t_acc,
                t_cruise,
                ..
            } => start + 2.0 * t_acc + t_cruise,
        }
    }
}

/// A switch of the schedules: its time, its step and what it does.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Switch {
    pub t: f64,
    pub step: usize,
    pub what: String,
}

/// A validated, resolved simulation.
#[derive(Debug, Clone)]
pub struct Sim {
    pub model: Model,
    pub dt: f64,
    pub steps: usize,
    pub controller: Controller,
    pub q0: Vec<f64>,
    pub qd0: Vec<f64>,
    pub trajectory: Trajectory,
    /// (point, force, first step on, first step off).
    pub forces: Vec<(BodyPoint, Vector2<f64>, usize, usize)>,
    /// (first step, k_g), in order.
    pub gains: Vec<(usize, f64)>,
    pub switches: Vec<Switch>,
}

/// The first step whose start time is at or after t.
pub fn step_at(t: f64, dt: f64) -> usize {
    (t / dt - 1e-9).ceil().max(0.0) as usize
}

impl Sim {
    pub fn new(cfg: &SimConfig) -> anyhow::Result<Sim> {
        let model = Model::from_spec(&cfg.arm).map_err(|e| anyhow::anyhow!("arm: {e:#}"))?;
        let n = model.n();
        for (key, v) in [("dt", cfg.dt), ("duration", cfg.duration)] {
            if !v.is_finite() || v <= 0.0 {
                bail!("{key} = {v}: must be a finite number > 0 (s)");
            }
        }
        let steps = (cfg.duration / cfg.dt - 1e-9).ceil() as usize;
        let inverse = match cfg.inverse {
            InverseName::Pinv => Inverse::Pinv,
            InverseName::Dyn => Inverse::Dyn,
            InverseName::Weighted => {
                let w = cfg
                    .weights
                    .as_ref()
                    .context("weights: needed with inverse = \"weighted\" (one per joint)")?;
                if w.len() != n || w.iter().any(|v| !v.is_finite() || *v <= 0.0) {
                    bail!("weights = {w:?}: {n} finite values > 0 needed");
                }
                Inverse::Weighted(crate::cpu::control::diag(w))
            }
        };
        let point = |key: String, spec: &str| -> anyhow::Result<BodyPoint> {
            BodyPoint::parse(spec, &model)
                .map_err(|e| anyhow::anyhow!("{key}: {}", format!("{e:#}").replace("--at ", "")))
        };
        let mut forces = Vec::new();
        for (i, f) in cfg.forces.iter().enumerate() {
            let at = point(format!("forces[{i}].at"), &f.at)?;
            if !f.force.iter().all(|v| v.is_finite()) {
                bail!("forces[{i}].force = {:?}: not finite", f.force);
            }
            if !f.on.is_finite() || f.on < 0.0 {
                bail!("forces[{i}].on = {}: must be ≥ 0", f.on);
            }
            let off = match f.off {
                Some(o) if !o.is_finite() || o < f.on => {
                    bail!("forces[{i}].off = {o}: must be ≥ on = {}", f.on)
                }
                Some(o) => step_at(o, cfg.dt),
                None => usize::MAX,
            };
            forces.push((
                at,
                Vector2::new(f.force[0], f.force[1]),
                step_at(f.on, cfg.dt),
                off,
            ));
        }
        let points: Vec<WeightedPoint> = if cfg.optimise.is_empty() {
            forces
                .first()
                .map(|f| WeightedPoint {
                    at: f.0,
                    weight: 1.0,
                })
                .into_iter()
                .collect()
        } else {
            cfg.optimise
                .iter()
                .enumerate()
                .map(|(i, o)| {
                    if !o.weight.is_finite() {
                        bail!("optimise[{i}].weight = {}: not finite", o.weight);
                    }
                    Ok(WeightedPoint {
                        at: point(format!("optimise[{i}].at"), &o.at)?,
                        weight: o.weight,
                    })
                })
                .collect::<anyhow::Result<_>>()?
        };
        let mut gains = Vec::new();
        for (i, g) in cfg.gain.iter().enumerate() {
            if !g.t.is_finite() || g.t < 0.0 || !g.kg.is_finite() {
                bail!(
                    "gain[{i}]: t = {}, kg = {} must be finite with t ≥ 0",
                    g.t,
                    g.kg
                );
            }
            if i > 0 && g.t < cfg.gain[i - 1].t {
                bail!("gain[{i}].t = {}: the steps must be in time order", g.t);
            }
            gains.push((step_at(g.t, cfg.dt), g.kg));
        }
        let kp = cfg.kp.expand("kp", 2)?;
        let kv = cfg.kv.expand("kv", 2)?;
        let controller = Controller {
            inverse,
            kp: Vector2::new(kp[0], kp[1]),
            kv: Vector2::new(kv[0], kv[1]),
            kn: cfg.kn.expand("kn", n)?,
            k: cfg
                .k
                .as_ref()
                .map_or(Ok(DVector::from_element(n, 1.0)), |k| k.expand("k", n))?,
            points,
            phi_dot: cfg.phi_dot,
            compensate_friction: cfg.compensate_friction,
            grad_step: 0.0,
            hess_step: crate::cpu::control::HESS_STEP,
        };
        let trajectory = Trajectory::new(&cfg.trajectory)?;
        let x0 = trajectory.at(0.0).x;
        let q0 = match (&cfg.initial.q, &cfg.initial.q_free) {
            (Some(q), None) => {
                if q.len() != n || q.iter().any(|v| !v.is_finite()) {
                    bail!("initial.q = {q:?}: {n} finite angles needed");
                }
                q.clone()
            }
            (None, Some(free)) => {
                if free.len() + 2 != n || free.iter().any(|v| !v.is_finite()) {
                    bail!(
                        "initial.q_free = {free:?}: {} finite angles needed (q1…q{})",
                        n - 2,
                        n - 2
                    );
                }
                let b = cfg.initial.branch.unwrap_or(Branch::Minus);
                solve_last_two(&model, free, x0, b).map_err(|u| {
                    anyhow::anyhow!(
                        "initial.q_free = {free:?}: the trajectory's start {:?} is out of reach ({:.4} m from joint {}, \
                         the last two links reach [{:.4}, {:.4}])",
                        [x0.x, x0.y],
                        u.distance,
                        n - 1,
                        u.min,
                        u.max
                    )
                })?
            }
            _ => bail!("initial: give exactly one of q or q_free"),
        };
        let qd0 = match &cfg.initial.qd {
            Some(v) if v.len() != n || v.iter().any(|x| !x.is_finite()) => {
                bail!("initial.qd = {v:?}: {n} finite speeds needed")
            }
            Some(v) => v.clone(),
            None => vec![0.0; n],
        };
        let mut switches = Vec::new();
        for (i, f) in cfg.forces.iter().enumerate() {
            switches.push(Switch {
                t: f.on,
                step: step_at(f.on, cfg.dt),
                what: format!("force {} on", i + 1),
            });
            if let Some(o) = f.off {
                switches.push(Switch {
                    t: o,
                    step: step_at(o, cfg.dt),
                    what: format!("force {} off", i + 1),
                });
            }
        }
        for g in &cfg.gain {
            switches.push(Switch {
                t: g.t,
                step: step_at(g.t, cfg.dt),
                what: format!("k_g = {}", g.kg),
            });
        }
        switches.retain(|s| s.step <= steps);
        switches.sort_by_key(|s| s.step);
        Ok(Sim {
            model,
            dt: cfg.dt,
            steps,
            controller,
            q0,
            qd0,
            trajectory,
            forces,
            gains,
            switches,
        })
    }

    /// k_g during step k.
    pub fn kg(&self, k: usize) -> f64 {
        self.gains
            .iter()
            .rev()
            .find(|(s, _)| *s <= k)
            .map_or(0.0, |g| g.1)
    }

    /// The external forces acting during step k.
    pub fn forces_at(&self, k: usize) -> Vec<PointForce> {
        self.forces
            .iter()
            .filter(|(_, _, on, off)| *on <= k && k < *off)
            .map(|(at, f, _, _)| PointForce { at: *at, force: *f })
            .collect()
    }
}

/// One logged instant.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub t: f64,
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    pub x: [f64; 2],
    pub e: [f64; 2],
    pub e_norm: f64,
    pub s: f64,
    pub tau: Vec<f64>,
}

/// The state at a switch (before it acts) or at the end.
#[derive(Debug, Clone, Serialize)]
pub struct Sample {
    pub t: f64,
    pub what: String,
    pub e_norm: f64,
    pub s: f64,
    pub q: Vec<f64>,
}

#[derive(Debug, Clone, Serialize)]
pub struct Diverged {
    pub t: f64,
    pub step: usize,
    pub reason: String,
}

/// What a run produced.
#[derive(Debug, Clone, Serialize)]
pub struct SimResult {
    #[serde(skip)]
    pub rows: Vec<Row>,
    pub samples: Vec<Sample>,
    pub max_e_norm: f64,
    pub t_max_e_norm: f64,
    pub rms_e_norm: f64,
    pub steps: usize,
    pub diverged: Option<Diverged>,
}

impl SimResult {
    pub fn sample(&self, what: &str) -> Option<&Sample> {
        self.samples.iter().find(|s| s.what == what)
    }
}

/// Runs the simulation, logging every `every`-th step (and the last state).
pub fn run(sim: &Sim, every: usize) -> SimResult {
    let every = every.max(1);
    let model = &sim.model;
    let (mut q, mut qd) = (sim.q0.clone(), sim.qd0.clone());
    let mut rows = Vec::new();
    let mut samples = Vec::new();
    let (mut max_e, mut t_max, mut sum_e2, mut count) = (0.0f64, 0.0, 0.0, 0usize);
    let mut diverged = None;
    let mut k = 0;
    loop {
        let t = k as f64 * sim.dt;
        let last = k == sim.steps;
        let r = sim.trajectory.at(t);
        let out = match sim.controller.torque(model, &q, &qd, &r, sim.kg(k)) {
            Ok(o) => o,
            Err(e) => {
                diverged = Some(Diverged {
                    t,
                    step: k,
                    reason: e.to_string(),
                });
                break;
            }
        };
        let e_norm = out.e.norm();
        if e_norm > max_e {
            max_e = e_norm;
            t_max = t;
        }
        sum_e2 += e_norm * e_norm;
        count += 1;
        for sw in sim.switches.iter().filter(|s| s.step == k) {
            samples.push(Sample {
                t: sw.t,
                what: sw.what.clone(),
                e_norm,
                s: out.s,
                q: q.clone(),
            });
        }
        if k % every == 0 || last {
            rows.push(Row {
                t,
                q: q.clone(),
                qd: qd.clone(),
                x: [out.x.x, out.x.y],
                e: [out.e.x, out.e.y],
                e_norm,
                s: out.s,
                tau: out.tau.iter().copied().collect(),
            });
        }
        if last {
            samples.push(Sample {
                t,
                what: "end".into(),
                e_norm,
                s: out.s,
                q: q.clone(),
            });
            break;
        }
        // zero-order hold: τ and Σ J_Fᵀ F₀ from the start of the step
        let held = &out.tau + external_torque(model, &q, &sim.forces_at(k));
        let step = rk4_step(&q, &qd, sim.dt, |x, v| {
            forward_dynamics(model, x, v, &held, &[]).map(|a| a.as_slice().to_vec())
        });
        match step {
            Ok((q1, v1)) => {
                q = q1;
                qd = v1;
            }
            Err(e) => {
                diverged = Some(Diverged {
                    t,
                    step: k,
                    reason: e.to_string(),
                });
                break;
            }
        }
        k += 1;
        let bad = |v: &[f64]| v.iter().any(|x| !x.is_finite());
        if bad(&q) || bad(&qd) {
            diverged = Some(Diverged {
                t: k as f64 * sim.dt,
                step: k,
                reason: "the state stopped being finite".into(),
            });
            break;
        }
        if let Some(v) = qd.iter().find(|v| v.abs() > MAX_SPEED) {
            diverged = Some(Diverged {
                t: k as f64 * sim.dt,
                step: k,
                reason: format!("a joint speed reached {v:.3e} rad/s (limit {MAX_SPEED:e})"),
            });
            break;
        }
    }
    SimResult {
        rows,
        samples,
        max_e_norm: max_e,
        t_max_e_norm: t_max,
        rms_e_norm: (sum_e2 / count.max(1) as f64).sqrt(),
        steps: k,
        diverged,
    }
}

/// The CSV of logged rows: t, q1…qn, qd1…qdn, x, y, ex, ey, e_norm, s, tau1…taun.
pub fn csv(rows: &[Row], n: usize) -> String {
    let mut out = String::from("t");
    for prefix in ["q", "qd"] {
        for i in 1..=n {
            out += &format!(",{prefix}{i}");
        }
    }
    out += ",x,y,ex,ey,e_norm,s";
    for i in 1..=n {
        out += &format!(",tau{i}");
    }
    out += "\n";
    for r in rows {
        let mut line = format!("{}", r.t);
        for v in
            r.q.iter()
                .chain(&r.qd)
                .chain(&r.x)
                .chain(&r.e)
                .chain([&r.e_norm, &r.s])
                .chain(&r.tau)
        {
            line += &format!(",{v:.12e}");
        }
        out += &line;
        out += "\n";
    }
    out
}

/// S at a configuration (re-exported for the figures).
pub fn s_at(sim: &Sim, q: &[f64]) -> f64 {
    objective(&sim.model, q, &sim.controller.points).unwrap_or(f64::NAN)
}

/// The tip of the arm at q.
pub fn tip_at(sim: &Sim, q: &[f64]) -> Vector2<f64> {
    tip(&sim.model, q)
}
