//! The resolved system of a simulation: [`Sim`], a [`SimConfig`] checked key by key (errors name the key) and
//! turned into the arm, the controller, the reference, the forces and k_g schedules in steps, and the switch
//! times at which the run samples its state.
//!
//! `Sim<D, A>` holds either arm family: a planar [`Model`] (D = 2, the default; [`Sim::new`]) or a
//! [`SpatialArm`] (D = 3; [`Sim::new_spatial`]), through [`SimArm`], which says how the family reads its points
//! and its initial state. The algorithms see the resolved [`Arm`] only.

use anyhow::{bail, Context};
use nalgebra::SVector;
use serde::Serialize;

use super::config::{InverseName, SimConfig};
use super::trajectory::Trajectory;
use crate::cpu::arm::{Arm, OnChain, Task};
use crate::cpu::control::{Controller, WeightedPoint};
use crate::cpu::dynamics::PointForce;
use crate::cpu::ik::{damped_least_squares, solve_last_two, Branch};
use crate::cpu::inverse::Inverse;
use crate::cpu::kinematics::BodyPoint;
use crate::model::SpatialArm;
use crate::model::{ChainPoint, Model};
use crate::util::InputError;

/// A switch of the schedules: its time, its step and what it does.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct Switch {
    pub t: f64,
    pub step: usize,
    pub what: String,
}

/// A force of a resolved simulation: (point, force, first step on, first step off).
pub type StepForce<const D: usize = 2, P = BodyPoint> = (P, SVector<f64, D>, usize, usize);

/// An arm family a simulation runs: how it loads, its body points and its initial state.
pub trait SimArm<const D: usize>: Clone + std::fmt::Debug + Sized {
    /// A body point as the config names it.
    type Point: OnChain + Copy + std::fmt::Debug + PartialEq + Serialize;
    /// The arm of the config's `arm` (and `tip`) keys.
    fn load(cfg: &SimConfig<D>) -> anyhow::Result<Self>;
    /// The chain and its task.
    fn arm(&self) -> Arm;
    /// A body point of the config (`LINK:DIST` planar, `LINK:X,Y,Z` spatial).
    fn point(&self, spec: &str) -> Result<Self::Point, InputError>;
    /// q0 from `initial`, the tip starting at x0.
    fn initial_q(
        &self,
        arm: &Arm,
        cfg: &SimConfig<D>,
        x0: SVector<f64, D>,
    ) -> anyhow::Result<Vec<f64>>;
}

impl SimArm<2> for Model {
    type Point = BodyPoint;

    fn load(cfg: &SimConfig) -> anyhow::Result<Model> {
        crate::model::load_planar(&cfg.arm).map_err(|e| InputError::in_config(e, "arm"))
    }

    fn arm(&self) -> Arm {
        Arm::planar(self)
    }

    fn point(&self, spec: &str) -> Result<BodyPoint, InputError> {
        BodyPoint::parse(spec, self)
    }

    fn initial_q(&self, _: &Arm, cfg: &SimConfig, x0: SVector<f64, 2>) -> anyhow::Result<Vec<f64>> {
        planar_initial_q(cfg, self, x0)
    }
}

impl SimArm<3> for SpatialArm {
    type Point = ChainPoint;

    fn load(cfg: &SimConfig<3>) -> anyhow::Result<SpatialArm> {
        // the error names its own key: `arm` (the file) or `tip`
        crate::model::load_spatial(&cfg.arm, cfg.tip.as_deref()).map_err(|e| {
            let key = e.key;
            InputError::in_config(e.into(), key)
        })
    }

    fn arm(&self) -> Arm {
        Arm {
            chain: self.chain.clone(),
            task: Task::Position,
        }
    }

    fn point(&self, spec: &str) -> Result<ChainPoint, InputError> {
        crate::cpu::arm::parse_link_point("at", spec, &self.chain)
    }

    fn initial_q(
        &self,
        arm: &Arm,
        cfg: &SimConfig<3>,
        x0: SVector<f64, 3>,
    ) -> anyhow::Result<Vec<f64>> {
        let n = arm.n();
        let Some(q) = &cfg.initial.q else {
            bail!("initial.q: a URDF arm starts from initial.q ({n} joint values; q_free is for planar arms)");
        };
        if cfg.initial.q_free.is_some() {
            bail!("initial: give exactly one of q or q_free");
        }
        if q.len() != n || q.iter().any(|v| !v.is_finite()) {
            bail!("initial.q = {q:?}: {n} finite joint values needed");
        }
        // start on the trajectory: project q onto x(q) = x0 if it is not there already
        let target = nalgebra::DVector::from_column_slice(x0.as_slice());
        damped_least_squares(arm, q, &target).map_err(|f| {
            anyhow::anyhow!(
                "initial.q = {q:?}: the trajectory's start {:?} is out of reach from it (damped least squares \
                 stopped {:.3e} m away)",
                x0.as_slice(),
                f.residual
            )
        })
    }
}

/// A validated, resolved simulation.
#[derive(Debug, Clone)]
pub struct Sim<const D: usize = 2, A: SimArm<D> = Model> {
    pub model: A,
    /// The chain and its task, as the algorithms take them.
    pub arm: Arm,
    pub dt: f64,
    pub steps: usize,
    pub controller: Controller<D, A::Point>,
    pub q0: Vec<f64>,
    pub qd0: Vec<f64>,
    pub trajectory: Trajectory<D>,
    /// (point, force, first step on, first step off).
    pub forces: Vec<StepForce<D, A::Point>>,
    /// (first step, k_g), in order.
    pub gains: Vec<(usize, f64)>,
    pub switches: Vec<Switch>,
    /// Each joint's position limits [lower, upper] (None: a continuous joint, a planar arm's joints): where a
    /// run first leaves them is marked ([`super::run::LimitExit`]).
    pub limits: Vec<Option<[f64; 2]>>,
}

/// The first step whose start time is at or after t.
pub fn step_at(t: f64, dt: f64) -> usize {
    (t / dt - 1e-9).ceil().max(0.0) as usize
}

impl Sim {
    /// A planar arm's simulation.
    pub fn new(cfg: &SimConfig) -> anyhow::Result<Sim> {
        Sim::build(cfg)
    }
}

impl Sim<3, SpatialArm> {
    /// A URDF arm's simulation.
    pub fn new_spatial(cfg: &SimConfig<3>) -> anyhow::Result<Sim<3, SpatialArm>> {
        Sim::build(cfg)
    }
}

impl<const D: usize, A: SimArm<D>> Sim<D, A> {
    /// Resolves a config of this family.
    pub fn build(cfg: &SimConfig<D>) -> anyhow::Result<Sim<D, A>> {
        let model = A::load(cfg)?;
        let arm = model.arm();
        let n = arm.n();
        for (key, v) in [("dt", cfg.dt), ("duration", cfg.duration)] {
            if !v.is_finite() || v <= 0.0 {
                bail!("{key} = {v}: must be a finite number > 0 (s)");
            }
        }
        check_steps(cfg.duration, cfg.dt)?;
        let steps = (cfg.duration / cfg.dt - 1e-9).ceil() as usize;
        let inverse = inverse(cfg, n)?;
        let forces = forces(cfg, &model)?;
        let points = optimised_points(cfg, &model, &forces)?;
        let gains = gains(cfg)?;
        let controller = cfg.controller.controller(n, inverse, points)?;
        let trajectory = Trajectory::new(&cfg.trajectory)?;
        let q0 = model.initial_q(&arm, cfg, trajectory.at(0.0).x)?;
        let limits = joint_limits(&arm);
        let qd0 = match &cfg.initial.qd {
            Some(v) if v.len() != n || v.iter().any(|x| !x.is_finite()) => {
                bail!("initial.qd = {v:?}: {n} finite speeds needed")
            }
            Some(v) => v.clone(),
            None => vec![0.0; n],
        };
        Ok(Sim {
            model,
            arm,
            dt: cfg.dt,
            steps,
            controller,
            q0,
            qd0,
            trajectory,
            forces,
            gains,
            switches: switches(cfg, steps),
            limits,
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
    pub fn forces_at(&self, k: usize) -> Vec<PointForce<D, A::Point>> {
        self.forces
            .iter()
            .filter(|(_, _, on, off)| *on <= k && k < *off)
            .map(|(at, f, _, _)| PointForce { at: *at, force: *f })
            .collect()
    }
}

/// The position limits of the arm's joints (none for continuous joints).
fn joint_limits(arm: &Arm) -> Vec<Option<[f64; 2]>> {
    arm.chain
        .joints
        .iter()
        .map(|j| {
            j.limits
                .filter(|_| !j.continuous)
                .map(|l| [l.lower, l.upper])
        })
        .collect()
}

fn inverse<const D: usize>(cfg: &SimConfig<D>, n: usize) -> anyhow::Result<Inverse> {
    Ok(match cfg.inverse {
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
    })
}

/// A body point of the config, its key in the message.
fn point<const D: usize, A: SimArm<D>>(
    model: &A,
    key: String,
    spec: &str,
) -> anyhow::Result<A::Point> {
    model
        .point(spec)
        .map_err(|e| InputError::in_config(e.into(), &key))
}

/// Refuses a run of more than [`crate::util::budget::MAX_STEPS`] steps (`dt = 1e-300`, `duration = 1e12`)
/// before anything is allocated for it, naming the key that made it long.
fn check_steps(duration: f64, dt: f64) -> anyhow::Result<()> {
    use crate::util::budget;
    let (key, v) = if dt < 1e-6 {
        ("dt", dt)
    } else {
        ("duration", duration)
    };
    budget::steps(key, "", duration, dt)
        .map_err(|e| anyhow::anyhow!("{key} = {}: {}", budget::number(v), e.problem))?;
    Ok(())
}

/// Refuses a force that would never act: one that starts at or after the end of the run, or ends where it
/// starts.
fn check_force_times(i: usize, on: f64, off: Option<f64>, duration: f64) -> anyhow::Result<()> {
    if on >= duration {
        bail!("forces[{i}].on = {on}: at or after the end of the run (duration = {duration} s), the force never acts");
    }
    if off == Some(on) {
        bail!("forces[{i}].off = {on}: equal to on, the force never acts");
    }
    Ok(())
}

fn forces<const D: usize, A: SimArm<D>>(
    cfg: &SimConfig<D>,
    model: &A,
) -> anyhow::Result<Vec<StepForce<D, A::Point>>> {
    let mut forces = Vec::new();
    for (i, f) in cfg.forces.iter().enumerate() {
        let at = point(model, format!("forces[{i}].at"), &f.at)?;
        if !f.force.iter().all(|v| v.is_finite()) {
            bail!("forces[{i}].force = {:?}: not finite", f.force);
        }
        if !f.on.is_finite() || f.on < 0.0 {
            bail!("forces[{i}].on = {}: must be ≥ 0", f.on);
        }
        check_force_times(i, f.on, f.off, cfg.duration)?;
        let off = match f.off {
            Some(o) if !o.is_finite() || o < f.on => {
                bail!("forces[{i}].off = {o}: must be ≥ on = {}", f.on)
            }
            Some(o) => step_at(o, cfg.dt),
            None => usize::MAX,
        };
        forces.push((at, SVector::from(f.force), step_at(f.on, cfg.dt), off));
    }
    Ok(forces)
}

/// The points of S: `optimise`, or the first force's point with weight 1.
fn optimised_points<const D: usize, A: SimArm<D>>(
    cfg: &SimConfig<D>,
    model: &A,
    forces: &[StepForce<D, A::Point>],
) -> anyhow::Result<Vec<WeightedPoint<A::Point>>> {
    if cfg.optimise.is_empty() {
        return Ok(forces
            .first()
            .map(|f| WeightedPoint {
                at: f.0,
                weight: 1.0,
            })
            .into_iter()
            .collect());
    }
    cfg.optimise
        .iter()
        .enumerate()
        .map(|(i, o)| {
            if !o.weight.is_finite() {
                bail!("optimise[{i}].weight = {}: not finite", o.weight);
            }
            Ok(WeightedPoint {
                at: point(model, format!("optimise[{i}].at"), &o.at)?,
                weight: o.weight,
            })
        })
        .collect()
}

fn gains<const D: usize>(cfg: &SimConfig<D>) -> anyhow::Result<Vec<(usize, f64)>> {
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
    Ok(gains)
}

/// q0 of a planar arm: `initial.q`, or `initial.q_free` with the last two joints solved onto the trajectory's
/// start x0.
fn planar_initial_q(
    cfg: &SimConfig,
    model: &Model,
    x0: SVector<f64, 2>,
) -> anyhow::Result<Vec<f64>> {
    let n = model.n();
    match (&cfg.initial.q, &cfg.initial.q_free) {
        (Some(q), None) => {
            if q.len() != n || q.iter().any(|v| !v.is_finite()) {
                bail!("initial.q = {q:?}: {n} finite angles needed");
            }
            Ok(q.clone())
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
            solve_last_two(model, free, x0, b).map_err(|u| {
                anyhow::anyhow!(
                    "initial.q_free = {free:?}: the trajectory's start {:?} is out of reach ({:.4} m from joint {}, \
                     the last two links reach [{:.4}, {:.4}])",
                    [x0.x, x0.y],
                    u.distance,
                    n - 1,
                    u.min,
                    u.max
                )
            })
        }
        _ => bail!("initial: give exactly one of q or q_free"),
    }
}

/// The switches of the schedules within the run, in step order.
fn switches<const D: usize>(cfg: &SimConfig<D>, steps: usize) -> Vec<Switch> {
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
    switches
}
