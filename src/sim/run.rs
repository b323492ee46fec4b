//! The run loop: the controller evaluated at the start of each step, τ and the external torque held through the
//! four stages of a classical RK4 step (zero-order hold), the logged rows and the samples at the switches, and
//! the reasons a run stops early ([`Divergence`], shared with the GPU rollouts).

use nalgebra::DVector;
use serde::{Deserialize, Serialize};

use super::system::{Sim, SimArm};
use super::MAX_SPEED;
use crate::cpu::control::ControlOut;
use crate::cpu::dynamics::on_chain;
use crate::cpu::integrate::rk4_step;
use crate::cpu::AlgoError;

/// One logged instant (x and e with the task's D coordinates).
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub t: f64,
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    pub x: Vec<f64>,
    pub e: Vec<f64>,
    pub e_norm: f64,
    pub s: f64,
    pub tau: Vec<f64>,
}

/// The state at a switch (before it acts) or at the end.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    pub t: f64,
    pub what: String,
    pub e_norm: f64,
    pub s: f64,
    pub q: Vec<f64>,
}

/// Why a run stopped early. The f64 path knows the details; the GPU rollout kernel reports only a code (its
/// host side maps the codes here), so the details are optional.
#[derive(Debug, Clone, PartialEq)]
pub enum Divergence {
    /// q or q̇ stopped being finite (GPU code 1).
    NotFinite,
    /// A matrix of the controller became singular (GPU code 2: the tip Jacobian J).
    Singular(Option<AlgoError>),
    /// The joint-space inertia H stopped being positive definite (GPU code 3).
    InertiaNotPd(Option<AlgoError>),
    /// A joint speed passed [`MAX_SPEED`] (GPU code 4); the f64 path gives the speed.
    Speed(Option<f64>),
    /// A joint that does not wrap left the range the GPU's fixed-point joint coordinates hold (±7.5 rad or m;
    /// the spatial kernel's code 5). The f64 path has no such limit.
    FixedPointRange,
    /// Any other failure of the controller or the plant on the f64 path.
    Other(AlgoError),
}

impl From<AlgoError> for Divergence {
    fn from(e: AlgoError) -> Self {
        match e {
            AlgoError::Singular { .. } => Divergence::Singular(Some(e)),
            AlgoError::InertiaNotPd => Divergence::InertiaNotPd(Some(e)),
            e => Divergence::Other(e),
        }
    }
}

impl std::fmt::Display for Divergence {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Divergence::NotFinite => write!(f, "the state stopped being finite"),
            Divergence::Singular(Some(e))
            | Divergence::InertiaNotPd(Some(e))
            | Divergence::Other(e) => write!(f, "{e}"),
            Divergence::Singular(None) => write!(f, "the tip Jacobian J became singular"),
            Divergence::InertiaNotPd(None) => write!(
                f,
                "the joint-space inertia H stopped being positive definite"
            ),
            Divergence::Speed(Some(v)) => write!(
                f,
                "a joint speed reached {v:.3e} rad/s (limit {MAX_SPEED:e})"
            ),
            Divergence::Speed(None) => write!(f, "a joint speed exceeded the limit"),
            Divergence::FixedPointRange => write!(
                f,
                "a joint left the ±7.5 (rad or m) its GPU fixed-point coordinate holds"
            ),
        }
    }
}

/// Where and why a run diverged; `reason` is the text of `cause` (what the outputs record).
#[derive(Debug, Clone, Serialize)]
pub struct Diverged {
    pub t: f64,
    pub step: usize,
    pub reason: String,
    #[serde(skip)]
    pub cause: Divergence,
}

impl Diverged {
    pub fn new(t: f64, step: usize, cause: Divergence) -> Diverged {
        Diverged {
            t,
            step,
            reason: cause.to_string(),
            cause,
        }
    }
}

/// The first instant a run's state was outside a joint's position limits (URDF `<limit lower upper>`): at the
/// start of step `step` (time `t`), joint `joint` (from 0; the smallest one outside where several are). Leaving
/// the limits only marks a run; it goes on (the plant has no limit stops, as the GPU kernel has none).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LimitExit {
    pub t: f64,
    pub step: usize,
    pub joint: usize,
}

/// The joint outside its limits at q, the smallest one (`limits[j]` = [lower, upper], None for none).
pub fn outside_limits(limits: &[Option<[f64; 2]>], q: &[f64]) -> Option<usize> {
    limits
        .iter()
        .zip(q)
        .position(|(l, &v)| l.is_some_and(|[lo, hi]| v < lo || v > hi))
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
    /// Where the run first left its joint limits ([`LimitExit`]); absent where it never did (and for arms
    /// without limits).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub limit: Option<LimitExit>,
}

impl SimResult {
    pub fn sample(&self, what: &str) -> Option<&Sample> {
        self.samples.iter().find(|s| s.what == what)
    }
}

/// What the controller returned at one step, as the log reads it (either loop's output).
pub(super) struct StepView<'a> {
    pub e_norm: f64,
    pub s: f64,
    pub x: &'a [f64],
    pub e: &'a [f64],
    pub tau: &'a [f64],
}

impl<'a, const D: usize> From<&'a ControlOut<D>> for StepView<'a> {
    fn from(out: &'a ControlOut<D>) -> Self {
        StepView {
            e_norm: out.e.norm(),
            s: out.s,
            x: out.x.as_slice(),
            e: out.e.as_slice(),
            tau: out.tau.as_slice(),
        }
    }
}

/// What the loop accumulates: the logged rows, the samples and the statistics of ‖e‖.
pub(super) struct Log {
    every: usize,
    rows: Vec<Row>,
    samples: Vec<Sample>,
    max_e: f64,
    t_max: f64,
    sum_e2: f64,
    count: usize,
    limit: Option<LimitExit>,
}

impl Log {
    /// Records the state at the start of step k (the last step also as the "end" sample).
    pub(super) fn record<const D: usize, A: SimArm<D>>(
        &mut self,
        sim: &Sim<D, A>,
        k: usize,
        q: &[f64],
        qd: &[f64],
        out: StepView,
    ) {
        let t = k as f64 * sim.dt;
        let last = k == sim.steps;
        if self.limit.is_none() {
            if let Some(joint) = outside_limits(&sim.limits, q) {
                self.limit = Some(LimitExit { t, step: k, joint });
            }
        }
        let e_norm = out.e_norm;
        if e_norm > self.max_e {
            self.max_e = e_norm;
            self.t_max = t;
        }
        self.sum_e2 += e_norm * e_norm;
        self.count += 1;
        let sample = |t: f64, what: String| Sample {
            t,
            what,
            e_norm,
            s: out.s,
            q: q.to_vec(),
        };
        for sw in sim.switches.iter().filter(|s| s.step == k) {
            self.samples.push(sample(sw.t, sw.what.clone()));
        }
        if k.is_multiple_of(self.every) || last {
            self.rows.push(Row {
                t,
                q: q.to_vec(),
                qd: qd.to_vec(),
                x: out.x.to_vec(),
                e: out.e.to_vec(),
                e_norm,
                s: out.s,
                tau: out.tau.to_vec(),
            });
        }
        if last {
            self.samples.push(sample(t, "end".into()));
        }
    }

    pub(super) fn new(every: usize) -> Log {
        Log {
            every: every.max(1),
            rows: Vec::new(),
            samples: Vec::new(),
            max_e: 0.0,
            t_max: 0.0,
            sum_e2: 0.0,
            count: 0,
            limit: None,
        }
    }

    pub(super) fn finish(self, steps: usize, diverged: Option<Diverged>) -> SimResult {
        SimResult {
            rows: self.rows,
            samples: self.samples,
            max_e_norm: self.max_e,
            t_max_e_norm: self.t_max,
            rms_e_norm: (self.sum_e2 / self.count.max(1) as f64).sqrt(),
            steps,
            diverged,
            limit: self.limit,
        }
    }
}

/// One RK4 step from (q, q̇) under τ and Σ J_Fᵀ F₀ held from the start of step k.
fn advance<const D: usize, A: SimArm<D>>(
    sim: &Sim<D, A>,
    k: usize,
    q: &[f64],
    qd: &[f64],
    tau: &DVector<f64>,
) -> Result<(Vec<f64>, Vec<f64>), AlgoError> {
    let arm = &sim.arm;
    let held = tau + arm.external_torque(q, &on_chain(&sim.forces_at(k)));
    rk4_step(q, qd, sim.dt, |x, v| {
        arm.forward_dynamics(x, v, &held, &[])
            .map(|a| a.as_slice().to_vec())
    })
}

/// Why a new state ends the run, if it does.
pub(super) fn check_state(q: &[f64], qd: &[f64]) -> Option<Divergence> {
    let bad = |v: &[f64]| v.iter().any(|x| !x.is_finite());
    if bad(q) || bad(qd) {
        return Some(Divergence::NotFinite);
    }
    qd.iter()
        .find(|v| v.abs() > MAX_SPEED)
        .map(|v| Divergence::Speed(Some(*v)))
}

/// Runs the simulation, logging every `every`-th step (and the last state), on the definitions
/// ([`crate::cpu::control::Controller::torque`],
/// [`crate::cpu::arm::Arm::forward_dynamics`], `DMatrix` throughout).
pub fn run_general<const D: usize, A: SimArm<D>>(sim: &Sim<D, A>, every: usize) -> SimResult {
    let (mut q, mut qd) = (sim.q0.clone(), sim.qd0.clone());
    let mut log = Log::new(every);
    let mut k = 0;
    let diverged = loop {
        let t = k as f64 * sim.dt;
        let r = sim.trajectory.at(t);
        let out = match sim.controller.torque(&sim.arm, &q, &qd, &r, sim.kg(k)) {
            Ok(o) => o,
            Err(e) => break Some(Diverged::new(t, k, e.into())),
        };
        log.record(sim, k, &q, &qd, (&out).into());
        if k == sim.steps {
            break None;
        }
        match advance(sim, k, &q, &qd, &out.tau) {
            Ok((q1, v1)) => (q, qd) = (q1, v1),
            Err(e) => break Some(Diverged::new(t, k, e.into())),
        }
        k += 1;
        if let Some(cause) = check_state(&q, &qd) {
            break Some(Diverged::new(k as f64 * sim.dt, k, cause));
        }
    };
    log.finish(k, diverged)
}
