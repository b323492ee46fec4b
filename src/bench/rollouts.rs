//! `bench rollouts`: rollout-steps per second of GPU rollouts and of the f64 path (rayon across rollouts), every
//! rollout optimising s (paper-hold controller, k_g = −20 from t = 0: ∇s and φ̇ at every step; random force
//! directions at the end of link 2). The kernel's compilation and a short warm-up run are excluded.

use std::time::Instant;

use serde::Serialize;

use crate::cpu::control::Metric;
use crate::gpu::Gpu;
use crate::montecarlo::{run_batch, Dist, Exec, Study, StudyConfig};

/// The GPU figure.
#[derive(Debug, Clone, Serialize)]
pub struct GpuRolloutFigure {
    pub adapter: String,
    pub elapsed_s: f64,
    pub note: &'static str,
    /// The gradient metric (`diagonal` or `inertia`).
    pub metric: &'static str,
    pub rollouts: usize,
    pub steps_per_rollout: usize,
    pub steps_per_s: f64,
}

/// The f64 figure.
#[derive(Debug, Clone, Serialize)]
pub struct CpuRolloutFigure {
    pub elapsed_s: f64,
    pub metric: &'static str,
    pub rollouts: usize,
    pub steps_per_s: f64,
    pub threads: usize,
}

/// Both figures (`gpu` is `null` without an adapter); for a URDF arm `gpu` is its default study's paired
/// rollouts and `gpu_optimised` the same with every rollout optimising.
#[derive(Debug, Clone, Serialize)]
pub struct RolloutFigures {
    pub cpu: CpuRolloutFigure,
    pub gpu: Option<GpuRolloutFigure>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gpu_optimised: Option<GpuRolloutFigure>,
}

/// What a benchmark runs: the arm, the gradient metric and whether its rollouts are paired.
#[derive(Debug, Clone, Copy)]
pub struct Workload<'a> {
    pub arm: &'a str,
    pub metric: Metric,
    /// Paired (half the rollouts without optimisation, as a study runs them) or every rollout optimising.
    pub paired: bool,
}

/// The benchmark's study: `count` rollouts of `seconds`, optimised with the gradient metric `metric`. A planar
/// arm's: the paper-hold controller, pushes at the end of link 2, every rollout optimising. A URDF arm's: its
/// default study (the Panda's: 30 N pushes at random points from 0.2 s, k_g = −200 from 0), paired or not.
fn study(count: usize, seconds: f64, w: Workload) -> anyhow::Result<Study> {
    let mut cfg = StudyConfig {
        rollouts: count,
        paired: w.paired,
        duration: seconds,
        ..StudyConfig::default_for(w.arm)
    };
    cfg.controller.metric = w.metric;
    if !cfg.is_spatial() {
        cfg.force.link = Some(Dist::Fixed(2.0));
        cfg.force.position = Dist::Fixed(1.0);
    }
    Study::new(cfg)
}

/// Runs every rollout of `study` on `exec`: (rollouts, rollout-steps, seconds).
fn time_study(study: &Study, exec: &Exec) -> anyhow::Result<(usize, f64, f64)> {
    let ks: Vec<usize> = (0..study.cfg.rollouts).collect();
    let t = Instant::now();
    let (rows, _) = run_batch(study, &ks, exec, &indicatif::ProgressBar::hidden())?;
    let dt = t.elapsed().as_secs_f64();
    let steps = rows.len() as f64 * (study.steps() as f64 + 1.0);
    Ok((rows.len(), steps, dt))
}

/// Refuses, before the adapter is opened, rollout counts whose studies would not fit the memory available.
pub fn check(
    rollouts: usize,
    cpu_rollouts: usize,
    seconds: f64,
    w: Workload,
) -> anyhow::Result<()> {
    study(rollouts, seconds, w)?;
    study(cpu_rollouts, seconds, w)?;
    Ok(())
}

/// `rollouts` GPU rollouts (skipped without `gpu`) and `cpu_rollouts` f64 ones, of `seconds` each; for a URDF
/// arm also every rollout optimising (`gpu_optimised`).
pub fn run(
    gpu: Option<&Gpu>,
    rollouts: usize,
    cpu_rollouts: usize,
    seconds: f64,
    w: Workload,
) -> anyhow::Result<RolloutFigures> {
    let spatial = crate::model::is_spatial(w.arm);
    let planar = Workload { paired: false, ..w };
    let first = if spatial { w } else { planar };
    let main_figure = gpu
        .map(|g| gpu_figure(g, rollouts, seconds, first))
        .transpose()?;
    let gpu_optimised = match gpu {
        Some(g) if spatial => Some(gpu_figure(g, rollouts, seconds, planar)?),
        _ => None,
    };
    let (count, steps, dt) = time_study(&study(cpu_rollouts, seconds, first)?, &Exec::f64())?;
    Ok(RolloutFigures {
        cpu: CpuRolloutFigure {
            metric: w.metric.name(),
            steps_per_s: steps / dt,
            rollouts: count,
            threads: rayon::current_num_threads(),
            elapsed_s: dt,
        },
        gpu: main_figure,
        gpu_optimised,
    })
}

/// The GPU figure of a workload: the kernel compiled once and a short warm-up run excluded.
fn gpu_figure(
    gpu: &Gpu,
    rollouts: usize,
    seconds: f64,
    w: Workload,
) -> anyhow::Result<GpuRolloutFigure> {
    let s = study(rollouts, seconds, w)?;
    let exec = Exec::new(&s, Some(gpu))?;
    let hidden = indicatif::ProgressBar::hidden();
    run_batch(&s, &(0..32).collect::<Vec<_>>(), &exec, &hidden)?;
    let (count, steps, dt) = time_study(&s, &exec)?;
    Ok(GpuRolloutFigure {
        steps_per_s: steps / dt,
        adapter: gpu.describe(),
        rollouts: count,
        steps_per_rollout: s.steps() + 1,
        elapsed_s: dt,
        note: match (s.is_spatial(), w.paired) {
            (false, _) => "every rollout optimises s (k_g = −20 from t = 0): ∇s and φ̇ at every step",
            (true, true) => "the arm's default study, paired: half the rollouts optimise s (∇s and φ̇ at every step), half do not",
            (true, false) => "the arm's default study, every rollout optimising s: ∇s and φ̇ at every step",
        },
        metric: w.metric.name(),
    })
}

impl RolloutFigures {
    pub fn text(&self) -> String {
        let mut s = String::new();
        if let Some(g) = &self.gpu {
            s += &format!(
                "gpu: {:.3} M rollout-steps/s ({} rollouts) on {}\n",
                g.steps_per_s / 1e6,
                g.rollouts,
                g.adapter
            );
        }
        if let Some(g) = &self.gpu_optimised {
            s += &format!(
                "gpu, every rollout optimising: {:.3} M rollout-steps/s ({} rollouts)\n",
                g.steps_per_s / 1e6,
                g.rollouts
            );
        }
        s + &format!(
            "cpu: {:.3} M rollout-steps/s (f64, {} threads)\n",
            self.cpu.steps_per_s / 1e6,
            self.cpu.threads
        )
    }
}
