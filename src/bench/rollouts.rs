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

/// Both figures (`gpu` is `null` without an adapter).
#[derive(Debug, Clone, Serialize)]
pub struct RolloutFigures {
    pub cpu: CpuRolloutFigure,
    pub gpu: Option<GpuRolloutFigure>,
}

/// The benchmark's study: `count` rollouts of `seconds`, all optimised with the gradient metric `metric`.
fn study(count: usize, seconds: f64, metric: Metric) -> anyhow::Result<Study> {
    let mut cfg = StudyConfig {
        rollouts: count,
        paired: false,
        duration: seconds,
        ..Default::default()
    };
    cfg.controller.metric = metric;
    cfg.force.link = Some(Dist::Fixed(2.0));
    cfg.force.position = Dist::Fixed(1.0);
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
    metric: Metric,
) -> anyhow::Result<()> {
    study(rollouts, seconds, metric)?;
    study(cpu_rollouts, seconds, metric)?;
    Ok(())
}

/// `rollouts` GPU rollouts (skipped without `gpu`) and `cpu_rollouts` f64 ones, of `seconds` each.
pub fn run(
    gpu: Option<&Gpu>,
    rollouts: usize,
    cpu_rollouts: usize,
    seconds: f64,
    metric: Metric,
) -> anyhow::Result<RolloutFigures> {
    let gpu_figure = match gpu {
        Some(gpu) => {
            let s = study(rollouts, seconds, metric)?;
            // the kernel is compiled once; a short warm-up run is excluded from the figure
            let exec = Exec::new(&s, Some(gpu))?;
            let hidden = indicatif::ProgressBar::hidden();
            run_batch(&s, &(0..32).collect::<Vec<_>>(), &exec, &hidden)?;
            let (count, steps, dt) = time_study(&s, &exec)?;
            Some(GpuRolloutFigure {
                steps_per_s: steps / dt,
                adapter: gpu.describe(),
                rollouts: count,
                steps_per_rollout: s.steps() + 1,
                elapsed_s: dt,
                note: "every rollout optimises s (k_g = −20 from t = 0): ∇s and φ̇ at every step",
                metric: metric.name(),
            })
        }
        None => None,
    };
    let (count, steps, dt) = time_study(&study(cpu_rollouts, seconds, metric)?, &Exec::Cpu)?;
    Ok(RolloutFigures {
        cpu: CpuRolloutFigure {
            metric: metric.name(),
            steps_per_s: steps / dt,
            rollouts: count,
            threads: rayon::current_num_threads(),
            elapsed_s: dt,
        },
        gpu: gpu_figure,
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
        s + &format!(
            "cpu: {:.3} M rollout-steps/s (f64, {} threads)\n",
            self.cpu.steps_per_s / 1e6,
            self.cpu.threads
        )
    }
}
