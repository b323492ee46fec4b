//! `bench sweep --arm ARM`: configurations per second of the spatial kernel (shaders/manifold.wgsl on the spatial
//! prelude) for the position task, one force point at the origin of the chain's fourth body (`panda_link4` on
//! the Panda), all five measures and the summary reductions (min with argmin, max and mean of every measure,
//! on the device: `ManifoldKernel::run_reduced`); warm-up excluded; median of the repetitions. The
//! configurations are a grid over every joint within its limits (8 values per joint for the first six, 2 for the
//! seventh: 2¹⁹ on the Panda), taken with no Newton step, so that the work is the measures at given
//! configurations — the work of the peers (the project's Pinocchio peer `sweep_pinocchio_panda.py`, and `peers/sweep_numpy_panda.py`).
//! Beside it, the full manifold sweep
//! (40 Newton steps per sample, then the measures) in samples per second, and the f64 twin of the measures
//! (`crate::cpu::measures::sweep_measures_arm`, rayon) on a smaller set.

use rayon::prelude::*;
use serde::Serialize;

use super::{median, timed};
use crate::cpu::arm::{Arm, Task};
use crate::cpu::measures::sweep_measures_arm;
use crate::gpu::chain::urdf_limits;
use crate::gpu::manifold::{host_stats, ManifoldKernel, ManifoldStat};
use crate::gpu::Gpu;
use crate::model::chain::{Chain, ChainPoint};
use crate::spec::manifold::{joint_grid, solved_from_grid, ManifoldEngine, ManifoldSpec};
use crate::spec::MEASURES;

/// The spatial figures.
#[derive(Debug, Clone, Serialize)]
pub struct SpatialFigures {
    pub arm: String,
    pub joints: usize,
    /// Floating-point operations per configuration of the measures, counted in the WGSL for 7 joints (see
    /// `docs/benchmarks.md`); absent for other chain sizes.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub flops_per_config: Option<f64>,
    pub gpu: Option<SpatialGpuFigure>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cpu: Option<SpatialCpuFigure>,
}

#[derive(Debug, Clone, Serialize)]
pub struct SpatialGpuFigure {
    pub adapter: String,
    pub configurations: u64,
    pub configs_per_s: f64,
    pub best_configs_per_s: f64,
    pub elapsed_s: f64,
    pub repeats: usize,
    /// The manifold sweep with Newton's method: samples and samples per second (median).
    pub manifold_samples: u64,
    pub manifold_samples_per_s: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct SpatialCpuFigure {
    pub configurations: usize,
    pub configs_per_s: f64,
    pub threads: usize,
}

/// Counted in shaders/chain.wgsl and shaders/manifold.wgsl for n = 7, m = 3, one point, as the kernel runs them
/// (masked loops counted in full; `docs/benchmarks.md`): kinematics 1.1·10³ (and 7 sine–cosine pairs), CRBA
/// 2.1·10³, the Cholesky factor 0.7·10³, the tip, the force point and their columns 0.3·10³, the measures 2.5·10³
/// (six forward substitutions 0.6, the Gram products 0.5, the 3×3 factors and solves 0.4, three σ_max in closed
/// form 1.0, with 3 arc cosines and 6 cosines); besides about 30 square roots and 40 divisions.
pub const FLOPS_PER_CONFIG_PANDA: f64 = 6.7e3;

/// The benchmark's configurations of `chain`: every joint free on a grid over its limits (8 values, 2 for the
/// last), no Newton step, A_F at the origin of body 3 (of the last body on shorter chains).
pub fn spec(chain: &Chain) -> ManifoldSpec {
    let n = chain.n();
    grid(
        chain,
        &(0..n)
            .map(|k| if k + 1 == n { 2 } else { 8 })
            .collect::<Vec<_>>(),
    )
}

/// A grid of `counts` values per joint over the chain's limits ([−3.1, 3.1] where it has none), the force point
/// at the origin of body 3.
fn grid(chain: &Chain, counts: &[usize]) -> ManifoldSpec {
    let n = chain.n();
    let limits: Vec<[f64; 2]> = urdf_limits(chain)
        .into_iter()
        .map(|l| {
            if l[0].is_finite() && l[1].is_finite() {
                l
            } else {
                [-3.1, 3.1]
            }
        })
        .collect();
    let arm = Arm {
        chain: chain.clone(),
        task: Task::Position,
    };
    let point = ChainPoint {
        body: 3.min(n - 1),
        offset: [0.0; 3],
    };
    joint_grid(arm, limits, counts, point, [0.0, 0.6, -0.8])
}

/// The manifold sweep of the benchmark: the chain holding (0.4, 0.1, 0.5) m, joints 1, 2 and 4 solved from 8
/// Kronecker seeds over their limits, the others free on 8-value axes over their limits, 40 Newton steps.
pub fn manifold_spec(chain: &Chain) -> ManifoldSpec {
    solved_from_grid(
        grid(chain, &vec![8; chain.n()]),
        [0.4, 0.1, 0.5],
        &[0, 1, 3],
        8,
    )
}

/// One pass of the kernel over the whole spec with the summary reductions (min with argmin, max, mean of every
/// measure): `on_device` makes them on the device (`ManifoldKernel::run_reduced`, every sample's measures: the
/// benchmark's figure), else on the host from the samples in 𝒜 read back (`ManifoldEngine::run`, as a manifold
/// sweep does: the Newton figure). Returns the sum of the measures' sums (kept, so that nothing is optimised
/// away).
fn gpu_pass(k: &mut ManifoldKernel, spec: &ManifoldSpec, on_device: bool) -> anyhow::Result<f64> {
    let total = spec.samples();
    let mut stats = vec![ManifoldStat::default(); spec.points.len() * MEASURES.len()];
    let mut start = 0;
    while start < total {
        let most = if on_device {
            k.max_reduced_chunk()
        } else {
            k.max_chunk()
        };
        let count = (total - start).min(most as u64) as usize;
        let part = if on_device {
            k.run_reduced(spec, start, count)?
        } else {
            host_stats(&k.run(spec, start, count)?.values, start, stats.len())
        };
        for (s, p) in stats.iter_mut().zip(&part) {
            s.merge(p);
        }
        start += count as u64;
    }
    Ok(stats.iter().map(|r| r.sum).sum())
}

/// The GPU figures: the measures at the grid's configurations, and the default Panda manifold sweep.
fn gpu_figure(
    gpu: &Gpu,
    chain: &Chain,
    repeat: usize,
    manifold: &ManifoldSpec,
) -> anyhow::Result<SpatialGpuFigure> {
    let spec = spec(chain);
    let mut k = ManifoldKernel::new(gpu, &spec)?;
    gpu_pass(&mut k, &spec, true)?; // warm-up
    let (times, _) = timed(repeat, || gpu_pass(&mut k, &spec, true))?;
    let configs = spec.samples();
    let mut km = ManifoldKernel::new(gpu, manifold)?;
    gpu_pass(&mut km, manifold, false)?;
    let (mtimes, _) = timed(repeat, || gpu_pass(&mut km, manifold, false))?;
    Ok(SpatialGpuFigure {
        adapter: gpu.describe(),
        configurations: configs,
        configs_per_s: configs as f64 / median(&times),
        best_configs_per_s: configs as f64 / times[0],
        elapsed_s: median(&times),
        repeats: repeat,
        manifold_samples: manifold.samples(),
        manifold_samples_per_s: manifold.samples() as f64 / median(&mtimes),
    })
}

/// The f64 twin of the measures on the first `count` configurations of the grid (at most its size: the command
/// line refuses more).
fn cpu_figure(chain: &Chain, count: usize, repeat: usize) -> anyhow::Result<SpatialCpuFigure> {
    let spec = spec(chain);
    let dir = nalgebra::DVector::from_column_slice(&spec.force_dir);
    let (times, _) = timed(repeat, || {
        let total: f64 = (0..count as u64)
            .into_par_iter()
            .map(|i| sweep_measures_arm(&spec.arm, &spec.start(i), &spec.points, &dir)[0][4])
            .sum();
        Ok(total)
    })?;
    Ok(SpatialCpuFigure {
        configurations: count,
        configs_per_s: count as f64 / median(&times),
        threads: rayon::current_num_threads(),
    })
}

/// Runs the spatial benchmark of `arm` (its chain, and `manifold`: the sweep `forcesweep sweep` would run).
pub fn run(
    arm_name: &str,
    chain: &Chain,
    manifold: &ManifoldSpec,
    gpu: Option<&Gpu>,
    (repeat, cpu_configs): (usize, Option<usize>),
) -> anyhow::Result<SpatialFigures> {
    Ok(SpatialFigures {
        arm: arm_name.to_string(),
        joints: chain.n(),
        flops_per_config: (chain.n() == 7).then_some(FLOPS_PER_CONFIG_PANDA),
        gpu: gpu
            .map(|g| gpu_figure(g, chain, repeat, manifold))
            .transpose()?,
        cpu: cpu_configs
            .map(|c| cpu_figure(chain, c, repeat))
            .transpose()?,
    })
}

impl SpatialFigures {
    /// The one-line text forms.
    pub fn text(&self) -> String {
        let mut t = String::new();
        if let Some(g) = &self.gpu {
            t += &format!(
                "spatial sweep ({}, {} joints, position task, one force point, 5 measures + reductions) on {}: \
                 {:.3} M configurations/s (best {:.3}; {} configurations, median of {}); manifold sweep with \
                 Newton: {:.3} M samples/s\n",
                self.arm,
                self.joints,
                g.adapter,
                g.configs_per_s / 1e6,
                g.best_configs_per_s / 1e6,
                g.configurations,
                g.repeats,
                g.manifold_samples_per_s / 1e6
            );
        }
        if let Some(c) = &self.cpu {
            t += &format!(
                "spatial measures on the f64 path ({} threads): {:.3} M configurations/s ({} configurations)\n",
                c.threads,
                c.configs_per_s / 1e6,
                c.configurations
            );
        }
        t
    }
}
