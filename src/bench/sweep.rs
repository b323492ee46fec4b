//! `bench sweep`: configurations per second of the paper sweep (cells × 2 branches / wall time; one force point,
//! all five measures and the summary reductions; warm-up excluded; median of the repetitions), on the GPU and on
//! the f64 reference path.

use nalgebra::Vector2;
use serde::Serialize;

use super::{median, timed};
use crate::cpu::ik::{Axis, Grid};
use crate::cpu::BodyPoint;
use crate::gpu::sweep::SweepKernel;
use crate::gpu::Gpu;
use crate::model::Model;
use crate::spec::ChunkEngine;
use crate::sweep::reference::Reference;
use crate::sweep::{run, SweepSpec};

/// What to time.
#[derive(Debug, Clone)]
pub struct SweepBench {
    /// Cells per axis on the GPU path.
    pub grid: usize,
    /// Cells per axis on the CPU path.
    pub cpu_grid: usize,
    /// Skip the CPU path.
    pub no_cpu: bool,
    /// Timed repetitions of each path.
    pub repeat: usize,
    /// Tip target of the sweep (the paper's is 0, 2.2).
    pub target: [f64; 2],
    /// Whether the GPU evaluates only the cells of 𝒜 ([`SweepKernel::compaction`]).
    pub compaction: bool,
}

/// The GPU figure.
#[derive(Debug, Clone, Serialize)]
pub struct GpuSweepFigure {
    pub adapter: String,
    pub best_configs_per_s: f64,
    pub configs_per_s: f64,
    pub configurations: f64,
    pub elapsed_s: f64,
    pub grid: usize,
    pub passes: usize,
    pub repeats: usize,
    /// The sweep's tip target and the share of its cells that lie in 𝒜 (the cells the kernel evaluates with
    /// compaction on).
    pub target: [f64; 2],
    pub valid_fraction: f64,
    pub compaction: bool,
    /// Host time on per-chunk work (folding the device's statistics, reducing, reading and writing fields,
    /// scattering compacted columns back to their cells when a caller reads them; not waiting, and not the
    /// `submit` calls), median over the runs (s). With compaction every pass — membership, counts, prefix sum,
    /// list, measures, reductions — is the device's.
    pub host_busy_s: f64,
    /// configurations / `host_busy_s`: the rate at which the host could feed an infinitely fast device.
    pub host_ceiling_configs_per_s: f64,
    /// Time in submissions and waiting for the device's results, median over the runs (s); on lavapipe the
    /// device is the same cores and runs the passes inside the submission.
    pub device_s: f64,
}

/// The f64 reference figure.
#[derive(Debug, Clone, Serialize)]
pub struct CpuSweepFigure {
    pub best_configs_per_s: f64,
    pub configs_per_s: f64,
    pub configurations: f64,
    pub elapsed_s: f64,
    pub grid: usize,
    pub repeats: usize,
    pub threads: usize,
}

/// Both figures (`null` for a path not run).
#[derive(Debug, Clone, Serialize)]
pub struct SweepFigures {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cpu: Option<CpuSweepFigure>,
    pub gpu: Option<GpuSweepFigure>,
}

/// The paper's sweep on a `grid`² grid with A_F at the end of link 2.
pub fn paper_spec(grid: usize) -> SweepSpec {
    target_spec(grid, [0.0, 2.2])
}

/// [`paper_spec`] with another tip target.
pub fn target_spec(grid: usize, target: [f64; 2]) -> SweepSpec {
    let model = Model::paper();
    let at = BodyPoint::end_of(&model, 1);
    let pi = std::f64::consts::PI;
    SweepSpec {
        model,
        target: Vector2::new(target[0], target[1]),
        grid: Grid {
            axes: vec![
                Axis {
                    lo: -pi,
                    hi: pi,
                    count: grid
                };
                2
            ],
        },
        points: vec![at],
        force_dir: Vector2::new(1.0, 0.0),
    }
}

/// What the runs of [`time_engine`] took: sorted wall times, the passes and valid cells of the last run, and the
/// sorted host busy and device wait times.
struct Timings {
    times: Vec<f64>,
    passes: usize,
    valid: u64,
    host_busy: Vec<f64>,
    device: Vec<f64>,
}

/// Times `engine` on `spec` after a warm-up on `warm`.
fn time_engine(
    engine: &mut dyn ChunkEngine,
    spec: &SweepSpec,
    warm: &SweepSpec,
    repeat: usize,
) -> anyhow::Result<Timings> {
    run(warm, engine, &mut [], false)?;
    let (mut host_busy, mut device, mut valid) = (Vec::new(), Vec::new(), 0);
    let (times, passes) = timed(repeat, || {
        let r = run(spec, engine, &mut [], false)?;
        host_busy.push(r.host_busy_s);
        device.push(r.device_s);
        valid = r.stat(0, 0, 0).valid;
        Ok(r.passes)
    })?;
    host_busy.sort_by(f64::total_cmp);
    device.sort_by(f64::total_cmp);
    Ok(Timings {
        times,
        passes,
        valid,
        host_busy,
        device,
    })
}

impl SweepBench {
    /// Runs the benchmark: the GPU path on `gpu` (none: skipped), the f64 path unless `no_cpu`.
    pub fn run(&self, gpu: Option<&Gpu>) -> anyhow::Result<SweepFigures> {
        let gpu_figure = match gpu {
            Some(gpu) => {
                let spec = target_spec(self.grid, self.target);
                let mut engine = SweepKernel::new(gpu, &spec, false)?;
                engine.compaction(self.compaction);
                // warm-up: pipeline compilation and first dispatch
                let warm = target_spec(64, self.target);
                let t = time_engine(&mut engine, &spec, &warm, self.repeat)?;
                if t.valid == 0 {
                    let [x, y] = self.target;
                    return Err(crate::util::InputError::new(
                        "target",
                        format!("{x},{y}"),
                        "no cell of the grid lies in the redundant space 𝒜: nothing to benchmark",
                    )
                    .into());
                }
                let (times, passes) = (t.times, t.passes);
                let configs = 2.0 * spec.cells() as f64;
                let host_busy_s = median(&t.host_busy);
                Some(GpuSweepFigure {
                    host_busy_s,
                    host_ceiling_configs_per_s: configs / host_busy_s,
                    device_s: median(&t.device),
                    configs_per_s: configs / median(&times),
                    best_configs_per_s: configs / times[0],
                    adapter: gpu.describe(),
                    grid: self.grid,
                    configurations: configs,
                    elapsed_s: median(&times),
                    repeats: times.len(),
                    passes,
                    target: self.target,
                    valid_fraction: t.valid as f64 / spec.cells() as f64,
                    compaction: self.compaction,
                })
            }
            None => None,
        };
        let cpu = (!self.no_cpu).then(|| self.cpu_figure()).transpose()?;
        Ok(SweepFigures {
            cpu,
            gpu: gpu_figure,
        })
    }

    fn cpu_figure(&self) -> anyhow::Result<CpuSweepFigure> {
        let spec = paper_spec(self.cpu_grid);
        let mut engine = Reference::new(&spec);
        let times = time_engine(&mut engine, &spec, &paper_spec(16), self.repeat)?.times;
        let configs = 2.0 * spec.cells() as f64;
        Ok(CpuSweepFigure {
            configs_per_s: configs / median(&times),
            best_configs_per_s: configs / times[0],
            grid: self.cpu_grid,
            threads: rayon::current_num_threads(),
            configurations: configs,
            elapsed_s: median(&times),
            repeats: times.len(),
        })
    }
}

impl SweepFigures {
    /// One line per path.
    pub fn text(&self) -> String {
        let mut s = String::new();
        if let Some(g) = &self.gpu {
            s += &format!(
                "gpu: {:.2} M configurations/s (median of {}; best {:.2} M/s) on {} ({}² grid, {:.3} s)\n",
                g.configs_per_s / 1e6,
                g.repeats,
                g.best_configs_per_s / 1e6,
                g.adapter,
                g.grid,
                g.elapsed_s
            );
            s += &format!(
                "gpu host: {:.6} s busy per run (ceiling {:.3e} configurations/s), {:.3} s waiting for the device\n",
                g.host_busy_s, g.host_ceiling_configs_per_s, g.device_s
            );
        }
        if let Some(c) = &self.cpu {
            s += &format!(
                "cpu: {:.3} M configurations/s (f64 reference, {} threads, {}² grid)\n",
                c.configs_per_s / 1e6,
                c.threads,
                c.grid
            );
        }
        s
    }
}
