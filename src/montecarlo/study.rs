//! A resolved study: [`Study`] (the config checked, the arm, its strategies and one template simulation per
//! strategy), its disturbances — each drawn from its own ChaCha8 stream (seed, stream k) in a fixed order — and
//! the simulation of each rollout (index = (k · strategies + i) · 2 + optimised). The no-force baseline is
//! disturbance 0 with F₀ = 0 ([`Study::baseline`]).

use anyhow::bail;
use nalgebra::Vector2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::config::{BranchChoice, QFree, StudyConfig, StudyTrajectory};
use super::disturbance::{onset_and_off, rollout_config};
pub use super::disturbance::{
    Disturbance, ForcePoint, PlanarStudyArm, Segment, SpatialStudyArm, StudyArm,
};
use super::strategy::{resolve, Strategy};
use crate::cpu::ik::{solve_last_two, Branch};
use crate::cpu::kinematics::BodyPoint;
use crate::model::Model;
use crate::sim::{Sim, SimConfig};

/// A resolved study.
#[derive(Clone)]
pub struct Study {
    pub cfg: StudyConfig,
    pub arm: StudyArm,
    /// The strategies each disturbance runs with, in index order.
    pub strategies: Vec<Strategy>,
}

/// One rollout of a study: its row's index (over every disturbance, strategy and side), the position of its
/// strategy, and whether it optimises (k_g ≠ 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rollout {
    pub index: usize,
    pub strategy: usize,
    pub optimised: bool,
}

/// The strategies of a study, in the order the rollouts index them ([`super::strategy`]).
pub fn strategies(cfg: &StudyConfig) -> Vec<Strategy> {
    resolve(&cfg.strategies, &cfg.inverses, &cfg.controller)
}

/// Draws of the initial configuration before a study gives up on reaching the trajectory's start.
const Q0_DRAWS: usize = 10_000;

impl Study {
    pub fn new(cfg: StudyConfig) -> anyhow::Result<Study> {
        if cfg.is_spatial() {
            let strategies = strategies(&cfg);
            let (cfg, arm) = super::spatial::resolve(cfg, &strategies)?;
            let study = Study {
                cfg,
                arm: StudyArm::Spatial(Box::new(arm)),
                strategies,
            };
            study.disturbance(0)?;
            return Ok(study);
        }
        let model = crate::model::load_planar(&cfg.arm)
            .map_err(|e| crate::util::InputError::in_config(e, "arm"))?;
        let n = model.n();
        cfg.check(n)?;
        let strategies = strategies(&cfg);
        let templates = strategies
            .iter()
            .map(|st| Sim::new(&Self::sim_config(&cfg, st, &vec![0.0; n], None, false)))
            .collect::<anyhow::Result<_>>()?;
        // the template's q0 is a placeholder: check the trajectory's start can be reached at all by one draw
        let study = Study {
            cfg,
            arm: StudyArm::Planar(PlanarStudyArm { model, templates }),
            strategies,
        };
        study.disturbance(0)?;
        Ok(study)
    }

    /// The arm's joints.
    pub fn n(&self) -> usize {
        self.arm.family().n()
    }

    /// The planar arm, for a planar study.
    pub fn planar(&self) -> Option<&Model> {
        match &self.arm {
            StudyArm::Planar(p) => Some(&p.model),
            StudyArm::Spatial(_) => None,
        }
    }

    /// Whether the study's arm is a URDF arm.
    pub fn is_spatial(&self) -> bool {
        matches!(self.arm, StudyArm::Spatial(_))
    }

    /// The steps of every rollout (duration / dt, the same for every strategy).
    pub fn steps(&self) -> usize {
        self.arm.family().steps()
    }

    /// The simulation time step (s).
    pub fn dt(&self) -> f64 {
        self.cfg.dt
    }

    fn sim_config(
        cfg: &StudyConfig,
        st: &Strategy,
        q0: &[f64],
        d: Option<&Disturbance>,
        optimised: bool,
    ) -> SimConfig {
        let trajectory = match &cfg.trajectory {
            Some(StudyTrajectory::Planar(t)) => t.clone(),
            _ => unreachable!("a planar study's trajectory is planar (checked)"),
        };
        let force = d.map(|d| (format!("{}:{}", d.at.link() + 1, d.at.dist()), d));
        rollout_config(cfg, st, (q0, trajectory), force, optimised)
    }

    /// q0 of a disturbance: free joints (and branch) drawn until the last two joints reach the trajectory's start.
    pub(super) fn draw_q0(
        &self,
        model: &Model,
        x0: Vector2<f64>,
        r: &mut ChaCha8Rng,
    ) -> anyhow::Result<Vec<f64>> {
        let cfg = &self.cfg;
        let n = model.n();
        let (Some(q_free), Some(branch)) = (&cfg.initial.q_free, cfg.initial.branch) else {
            unreachable!("a planar study gives initial.q_free and initial.branch (checked)");
        };
        for _ in 0..Q0_DRAWS {
            let free: Vec<f64> = match q_free {
                QFree::Each(v) => v.iter().map(|d| d.sample(r)).collect(),
                QFree::All(d) => (0..n - 2).map(|_| d.sample(r)).collect(),
            };
            let branch = match branch {
                BranchChoice::Plus => Branch::Plus,
                BranchChoice::Minus => Branch::Minus,
                BranchChoice::Random => {
                    if r.gen::<bool>() {
                        Branch::Plus
                    } else {
                        Branch::Minus
                    }
                }
            };
            if let Ok(q) = solve_last_two(model, &free, x0, branch) {
                return Ok(q);
            }
        }
        bail!(
            "initial.q_free: no draw in {Q0_DRAWS} reaches the trajectory's start {:?}",
            [x0.x, x0.y]
        )
    }

    /// Disturbance k, from its own random stream.
    pub fn disturbance(&self, k: usize) -> anyhow::Result<Disturbance> {
        let mut r = ChaCha8Rng::seed_from_u64(self.cfg.seed);
        r.set_stream(k as u64);
        self.arm.family().disturbance(self, k, &mut r)
    }

    /// The force of a planar disturbance (after its q0, from the same stream).
    pub(super) fn planar_force(
        &self,
        model: &Model,
        k: usize,
        q0: Vec<f64>,
        r: &mut ChaCha8Rng,
    ) -> Disturbance {
        let f = &self.cfg.force;
        let link = match &f.link {
            Some(d) => d.sample(r) as usize - 1,
            None => r.gen_range(0..model.n()),
        };
        let frac = f.position.sample(r).clamp(0.0, 1.0);
        let at = BodyPoint {
            link,
            dist: frac * model.links[link].length,
        };
        let magnitude = f.magnitude.sample(r);
        let direction_deg = f
            .direction
            .as_ref()
            .expect("a planar study has force.direction (checked)")
            .sample(r);
        let a = direction_deg.to_radians();
        let (onset, off) = onset_and_off(f, r);
        Disturbance {
            k,
            q0,
            at: ForcePoint::Planar(at),
            force: [magnitude * a.cos(), magnitude * a.sin(), 0.0],
            magnitude,
            direction_deg,
            elevation_deg: 0.0,
            onset,
            off,
        }
    }

    /// The rollouts of disturbance k, per strategy without and with optimisation (only with it in an unpaired
    /// study).
    pub fn variants(&self, k: usize) -> Vec<Rollout> {
        let ns = self.strategies.len();
        (0..ns)
            .flat_map(|strategy| {
                [false, true].map(|optimised| Rollout {
                    index: (k * ns + strategy) * 2 + optimised as usize,
                    strategy,
                    optimised,
                })
            })
            .filter(|r| self.cfg.paired || r.optimised)
            .collect()
    }

    /// The no-force baseline: disturbance 0 (its initial state, its onset) with F₀ = 0 (a force of zero adds
    /// exactly nothing to the joint torques, on either path), so that its rollouts
    /// show what the optimisation alone (null-space motion through the uncompensated friction, the controller's
    /// discretisation) leaks into the task.
    pub fn baseline(&self) -> anyhow::Result<Disturbance> {
        let d = self.disturbance(0)?;
        Ok(Disturbance {
            force: [0.0; 3],
            magnitude: 0.0,
            ..d
        })
    }

    /// The f64 simulation of one rollout, with the strategy's controller (as `simulate` runs it: ∇S analytic
    /// unless `cfg.controller.gradient` says otherwise).
    pub fn sim(&self, d: &Disturbance, strategy: usize, optimised: bool) -> anyhow::Result<Sim> {
        debug_assert!(
            !self.is_spatial(),
            "a spatial study's rollouts are spatial::sim's"
        );
        Sim::new(&Self::sim_config(
            &self.cfg,
            &self.strategies[strategy],
            &d.q0,
            Some(d),
            optimised,
        ))
    }
}
