//! Studies of URDF arms: the resolved arm ([`SpatialStudyArm`]: its templates, link segments and the centre of the
//! initial draws), the disturbances drawn for it and the f64 simulation of each rollout.
//!
//! A disturbance's stream (seed, stream k) is drawn in this order: the initial configuration (each joint of the
//! centre plus a draw of `initial.spread`, projected onto the trajectory's start by damped least squares
//! ([`crate::cpu::ik::damped_least_squares`]), redrawn up to 10 000 times where that fails or leaves a joint's
//! limits), then the link, the position along its segment (a fraction of it), the radius off the segment and the
//! angle about it, the magnitude, the direction (uniform on the sphere: z uniform in [−1, 1] and an azimuth; or
//! in `force.cone`: cos θ uniform in [cos half_angle, 1] about its axis), the onset and the duration.

use anyhow::bail;
use glam::DVec3;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::config::{StudyConfig, StudyTrajectory};
use super::disturbance::{
    onset_and_off, rollout_config, Disturbance, ForcePoint, Segment, SpatialStudyArm,
};
use super::strategy::Strategy;
use crate::cpu::arm::Arm;
use crate::model::ChainPoint;
use crate::model::SpatialArm;
use crate::sim::{Sim, SimConfig, TrajectorySpec};
use crate::util::InputError;

/// Draws of the initial configuration before a study gives up (as a planar study's).
const Q0_DRAWS: usize = 10_000;

/// Resolves a URDF arm's study: the arm, its defaults (the centre of the joint limits, holding the tip where the
/// centre puts it, both written into the config), the checks and one template per strategy.
pub fn resolve(
    mut cfg: StudyConfig,
    strategies: &[Strategy],
) -> anyhow::Result<(StudyConfig, SpatialStudyArm)> {
    let arm = crate::model::load_spatial(&cfg.arm, cfg.tip.as_deref()).map_err(|e| {
        let key = e.key;
        InputError::in_config(e.into(), key)
    })?;
    let chain = &arm.chain;
    let n = chain.n();
    cfg.check(n)?;
    let centre = cfg.initial.q.clone().unwrap_or_else(|| {
        chain
            .joints
            .iter()
            .map(|j| match j.limits {
                Some(l) if !j.continuous => 0.5 * (l.lower + l.upper),
                _ => 0.0,
            })
            .collect()
    });
    // the defaults are written into the study, so that its config.toml says what ran
    cfg.initial.q = Some(centre.clone());
    if cfg.trajectory.is_none() {
        let x = chain_arm(&arm).tip(&centre);
        cfg.trajectory = Some(StudyTrajectory::Spatial(TrajectorySpec::Hold {
            point: [x[0], x[1], x[2]],
        }));
    }
    let templates = strategies
        .iter()
        .map(|st| Sim::new_spatial(&sim_config(&cfg, st, &centre, None, false)))
        .collect::<anyhow::Result<_>>()?;
    let segments = (0..n)
        .map(|k| Segment {
            to: if k + 1 < n {
                chain.joints[k + 1].origin.translation
            } else {
                chain.tip_placement.translation
            },
            axis: chain.joints[k].axis,
        })
        .collect();
    let link_names = (0..n)
        .map(|k| {
            chain
                .links
                .iter()
                .find(|l| l.body == Some(k) && l.placement == glam::DAffine3::IDENTITY)
                .map(|l| l.name.clone())
                .ok_or_else(|| anyhow::anyhow!("arm: body {k} has no link of its own frame"))
        })
        .collect::<anyhow::Result<_>>()?;
    Ok((
        cfg,
        SpatialStudyArm {
            arm,
            templates,
            segments,
            centre,
            link_names,
        },
    ))
}

/// The chain and its position task, as the algorithms take them.
fn chain_arm(arm: &SpatialArm) -> Arm {
    use crate::sim::SimArm;
    arm.arm()
}

/// The simulation config of one rollout of strategy `st` from q0 (the template's without a disturbance).
fn sim_config(
    cfg: &StudyConfig,
    st: &Strategy,
    q0: &[f64],
    force: Option<(String, &Disturbance)>,
    optimised: bool,
) -> SimConfig<3> {
    let Some(StudyTrajectory::Spatial(trajectory)) = &cfg.trajectory else {
        unreachable!("a spatial study's trajectory is spatial (checked, or its default)");
    };
    rollout_config(cfg, st, (q0, trajectory.clone()), force, optimised)
}

/// The f64 simulation of one rollout (as `simulate` would run its config).
pub fn sim(
    cfg: &StudyConfig,
    st: &Strategy,
    s: &SpatialStudyArm,
    d: &Disturbance,
    optimised: bool,
) -> anyhow::Result<Sim<3, SpatialArm>> {
    let ForcePoint::Spatial { point, .. } = d.at else {
        unreachable!("a spatial study's disturbances act at chain points");
    };
    let [x, y, z] = point.offset;
    let at = format!("{}:{x},{y},{z}", s.link_names[point.body]);
    Sim::new_spatial(&sim_config(cfg, st, &d.q0, Some((at, d)), optimised))
}

/// Disturbance k of a spatial study from its stream `r` (the order in the module docs).
pub fn disturbance(
    cfg: &StudyConfig,
    s: &SpatialStudyArm,
    k: usize,
    r: &mut ChaCha8Rng,
) -> anyhow::Result<Disturbance> {
    let f = &cfg.force;
    let q0 = draw_q0(cfg, s, r)?;
    let n = s.centre.len();
    let link = match &f.link {
        Some(d) => d.sample(r) as usize - 1,
        None => r.gen_range(0..n),
    };
    let seg = s.segments[link];
    let frac = f.position.sample(r);
    let radius = f.radius.as_ref().map_or(0.0, |d| d.sample(r));
    let about = std::f64::consts::TAU * r.gen::<f64>();
    let along = if seg.length() > 1e-9 {
        seg.to / seg.length()
    } else {
        seg.axis.normalize()
    };
    let (e1, e2) = along.any_orthonormal_pair();
    let p = seg.to * frac + (e1 * about.cos() + e2 * about.sin()) * radius;
    let magnitude = f.magnitude.sample(r);
    let u = direction(f.cone.as_ref(), r);
    let (onset, off) = onset_and_off(f, r);
    Ok(Disturbance {
        k,
        q0,
        at: ForcePoint::Spatial {
            point: ChainPoint {
                body: link,
                offset: p.to_array(),
            },
            dist: frac * seg.length(),
            radius,
        },
        force: (u * magnitude).to_array(),
        magnitude,
        direction_deg: u.y.atan2(u.x).to_degrees(),
        elevation_deg: u.z.clamp(-1.0, 1.0).asin().to_degrees(),
        onset,
        off,
    })
}

/// A unit direction: uniform on the sphere, or on the cap of `cone`.
fn direction(cone: Option<&super::config::Cone>, r: &mut ChaCha8Rng) -> DVec3 {
    let lo = cone.map_or(-1.0, |c| c.half_angle.to_radians().cos());
    let z = lo + (1.0 - lo) * r.gen::<f64>();
    let a = std::f64::consts::TAU * r.gen::<f64>();
    let rho = (1.0 - z * z).max(0.0).sqrt();
    let local = DVec3::new(rho * a.cos(), rho * a.sin(), z);
    match cone {
        None => local,
        Some(c) => {
            let axis = DVec3::from_array(c.axis).normalize();
            glam::DQuat::from_rotation_arc(DVec3::Z, axis) * local
        }
    }
}

/// q0 of a disturbance: the centre plus a draw of the spread per joint, projected onto the trajectory's start,
/// redrawn until the projection converges within the joint limits.
fn draw_q0(cfg: &StudyConfig, s: &SpatialStudyArm, r: &mut ChaCha8Rng) -> anyhow::Result<Vec<f64>> {
    let spread = cfg
        .initial
        .spread
        .as_ref()
        .expect("a spatial study has initial.spread (checked)");
    let tmpl = &s.templates[0];
    let x0 = tmpl.trajectory.at(0.0).x;
    let target = nalgebra::DVector::from_column_slice(x0.as_slice());
    for _ in 0..Q0_DRAWS {
        let q: Vec<f64> = s.centre.iter().map(|c| c + spread.sample(r)).collect();
        if let Ok(q) = crate::cpu::ik::damped_least_squares(&tmpl.arm, &q, &target) {
            if crate::sim::outside_limits(&tmpl.limits, &q).is_none() {
                return Ok(q);
            }
        }
    }
    bail!(
        "initial: no draw in {Q0_DRAWS} of initial.q + initial.spread reaches the trajectory's start {:?} within the joint limits",
        x0.as_slice()
    )
}
