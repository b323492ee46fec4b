//! What a study draws and holds per arm family: a [`Disturbance`] (where, how hard, which way, when), its
//! [`ForcePoint`], the [`StudyArm`] with its templates ([`SpatialStudyArm`] for URDF arms, with each link's
//! [`Segment`]), and the pieces of a rollout's simulation config that do not depend on the family.

use glam::DVec3;
use rand_chacha::ChaCha8Rng;

use super::config::StudyConfig;
use crate::cpu::kinematics::BodyPoint;
use crate::model::SpatialArm;
use crate::model::{ChainPoint, Model};
use crate::sim::{ForceSpec, GainStep, Initial, OptimisePoint, Sim, SimConfig, TrajectorySpec};

/// Where a disturbance's force acts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ForcePoint {
    /// A planar arm's point: link and distance from its joint.
    Planar(BodyPoint),
    /// A URDF arm's point (its body and offset in that body's frame), at `dist` m along the body's segment
    /// (from its joint to the next, [`Segment`]) and `radius` m off it.
    Spatial {
        point: ChainPoint,
        dist: f64,
        radius: f64,
    },
}

impl ForcePoint {
    /// The link, from 0 (the body a spatial arm's joint k moves is link k).
    pub fn link(&self) -> usize {
        match self {
            ForcePoint::Planar(p) => p.link,
            ForcePoint::Spatial { point, .. } => point.body,
        }
    }

    /// The distance along the link (planar) or its segment (spatial), m.
    pub fn dist(&self) -> f64 {
        match self {
            ForcePoint::Planar(p) => p.dist,
            ForcePoint::Spatial { dist, .. } => *dist,
        }
    }
}

/// One drawn disturbance.
#[derive(Debug, Clone, PartialEq)]
pub struct Disturbance {
    pub k: usize,
    pub q0: Vec<f64>,
    pub at: ForcePoint,
    /// F₀ in the world (a planar arm's z is 0).
    pub force: [f64; 3],
    pub magnitude: f64,
    /// Planar: the direction from +x. Spatial: the azimuth of F₀ about z from +x.
    pub direction_deg: f64,
    /// Spatial: the elevation of F₀ above the xy-plane (planar: 0).
    pub elevation_deg: f64,
    pub onset: f64,
    pub off: Option<f64>,
}

/// A spatial link's segment, along which forces are drawn: from its joint's origin (the body frame's origin) to
/// the next joint's origin, or to the tip frame for the last link, in the body's frame. `axis` (the joint's axis)
/// stands in for the direction of a segment of zero length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    pub to: DVec3,
    pub axis: DVec3,
}

impl Segment {
    pub fn length(&self) -> f64 {
        self.to.length()
    }
}

/// The arm of a study, with one template simulation per strategy (its force, q0 and gains are replaced per
/// rollout); what the driver needs of it is its [`super::family::StudyFamily`] ([`StudyArm::family`]).
#[derive(Clone)]
pub enum StudyArm {
    Planar(PlanarStudyArm),
    Spatial(Box<SpatialStudyArm>),
}

/// A planar arm's study parts.
#[derive(Clone)]
pub struct PlanarStudyArm {
    pub model: Model,
    pub templates: Vec<Sim>,
}

/// A URDF arm's study parts.
#[derive(Clone)]
pub struct SpatialStudyArm {
    pub arm: SpatialArm,
    pub templates: Vec<Sim<3, SpatialArm>>,
    /// Each link's segment ([`Segment`]).
    pub segments: Vec<Segment>,
    /// The centre of the initial draws.
    pub centre: Vec<f64>,
    /// The link whose own frame is each body's (the name a force point is written with).
    pub link_names: Vec<String>,
}

/// The onset and the end of a disturbance's force (the last draws of its stream).
pub fn onset_and_off(f: &super::config::ForceDist, r: &mut ChaCha8Rng) -> (f64, Option<f64>) {
    let onset = f.onset.sample(r).max(0.0);
    let off = f.duration.as_ref().map(|d| onset + d.sample(r).max(0.0));
    (onset, off)
}

/// The simulation config of one rollout of a study of either family: strategy `st` from q0 along `trajectory`,
/// with the force `at` (a point as the family's configs write it) of disturbance `d`, optimised or not.
pub fn rollout_config<const D: usize>(
    cfg: &StudyConfig,
    st: &super::strategy::Strategy,
    (q0, trajectory): (&[f64], TrajectorySpec<D>),
    force: Option<(String, &Disturbance)>,
    optimised: bool,
) -> SimConfig<D> {
    SimConfig {
        arm: cfg.arm.clone(),
        tip: cfg.tip.clone(),
        dt: cfg.dt,
        duration: cfg.duration,
        inverse: st.inverse,
        weights: None,
        controller: st.controller(&cfg.controller),
        initial: Initial {
            q: Some(q0.to_vec()),
            ..Initial::default()
        },
        trajectory,
        forces: force
            .map(|(at, d)| ForceSpec {
                at,
                force: std::array::from_fn(|i| d.force[i]),
                on: d.onset,
                off: d.off,
            })
            .into_iter()
            .collect(),
        optimise: optimise_points(cfg),
        gain: gain(cfg, optimised),
    }
}

/// The points of S as a simulation takes them (weight 1 each).
pub fn optimise_points(cfg: &StudyConfig) -> Vec<OptimisePoint> {
    cfg.optimise
        .iter()
        .map(|a| OptimisePoint {
            at: a.clone(),
            weight: 1.0,
        })
        .collect()
}

/// The k_g schedule of a rollout: k_g from kg_on where it optimises, 0 where not.
pub fn gain(cfg: &StudyConfig, optimised: bool) -> Vec<GainStep> {
    vec![GainStep {
        t: cfg.kg_on,
        kg: if optimised { cfg.kg } else { 0.0 },
    }]
}
