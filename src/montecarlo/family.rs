//! What a study needs of its arm's family, written once per family as [`crate::sim::SimArm`] is for a
//! simulation: the size of the arm and of a rollout, how a disturbance is drawn, one rollout on the f64 path and
//! the GPU engine of its rollouts. [`StudyArm::family`] is the one place a study tells the families apart; the
//! driver asks the trait.
//!
//! The families differ for a reason: a planar arm draws its initial configurations on the two-link closure of
//! its redundant space and pushes in the plane; a chain draws on its self-motion manifold by Newton and pushes on
//! link segments in 3-D ([`super::spatial`]); each has its own rollout kernel.

use rand_chacha::ChaCha8Rng;

use super::batch::RolloutEngine;
use super::disturbance::{Disturbance, PlanarStudyArm, SpatialStudyArm, StudyArm};
use super::study::{Rollout, Study};
use crate::gpu::chain_rollout::ChainRolloutKernel;
use crate::gpu::rollout::RolloutKernel;
use crate::gpu::Gpu;
use crate::sim::{run as sim_run, SimResult};

/// An arm family's part of a study.
pub trait StudyFamily: Sync {
    /// The arm's joints.
    fn n(&self) -> usize;
    /// Steps of a rollout.
    fn steps(&self) -> usize;
    /// Disturbance k of `study`, drawn from its own random stream `r`.
    fn disturbance(
        &self,
        study: &Study,
        k: usize,
        r: &mut ChaCha8Rng,
    ) -> anyhow::Result<Disturbance>;
    /// One rollout of disturbance `d` on the f64 path, logging every `every`-th step.
    fn rollout_f64(
        &self,
        study: &Study,
        d: &Disturbance,
        rollout: Rollout,
        every: usize,
    ) -> anyhow::Result<SimResult>;
    /// The family's rollout kernel on `gpu`.
    fn gpu_engine<'g>(&self, gpu: &'g Gpu) -> anyhow::Result<Box<dyn RolloutEngine + 'g>>;
}

impl StudyArm {
    /// The arm's family, as the driver asks it.
    pub fn family(&self) -> &dyn StudyFamily {
        match self {
            StudyArm::Planar(p) => p,
            StudyArm::Spatial(s) => s.as_ref(),
        }
    }
}

impl StudyFamily for PlanarStudyArm {
    fn n(&self) -> usize {
        self.model.n()
    }

    fn steps(&self) -> usize {
        self.templates[0].steps
    }

    fn disturbance(
        &self,
        study: &Study,
        k: usize,
        r: &mut ChaCha8Rng,
    ) -> anyhow::Result<Disturbance> {
        let x0 = self.templates[0].trajectory.at(0.0).x;
        let q0 = study.draw_q0(&self.model, x0, r)?;
        Ok(study.planar_force(&self.model, k, q0, r))
    }

    fn rollout_f64(
        &self,
        study: &Study,
        d: &Disturbance,
        rollout: Rollout,
        every: usize,
    ) -> anyhow::Result<SimResult> {
        Ok(sim_run(
            &study.sim(d, rollout.strategy, rollout.optimised)?,
            every,
        ))
    }

    fn gpu_engine<'g>(&self, gpu: &'g Gpu) -> anyhow::Result<Box<dyn RolloutEngine + 'g>> {
        Ok(Box::new(RolloutKernel::new(gpu, self.model.n())?))
    }
}

impl StudyFamily for SpatialStudyArm {
    fn n(&self) -> usize {
        self.arm.chain.n()
    }

    fn steps(&self) -> usize {
        self.templates[0].steps
    }

    fn disturbance(
        &self,
        study: &Study,
        k: usize,
        r: &mut ChaCha8Rng,
    ) -> anyhow::Result<Disturbance> {
        super::spatial::disturbance(&study.cfg, self, k, r)
    }

    fn rollout_f64(
        &self,
        study: &Study,
        d: &Disturbance,
        rollout: Rollout,
        every: usize,
    ) -> anyhow::Result<SimResult> {
        let strategy = &study.strategies[rollout.strategy];
        let sim = super::spatial::sim(&study.cfg, strategy, self, d, rollout.optimised)?;
        Ok(sim_run(&sim, every))
    }

    fn gpu_engine<'g>(&self, gpu: &'g Gpu) -> anyhow::Result<Box<dyn RolloutEngine + 'g>> {
        Ok(Box::new(ChainRolloutKernel::new(gpu, &self.arm.chain)?))
    }
}
