//! `forcesweep bench`: the flags of the throughput figures; the work is [`crate::bench`].

use clap::{Args, Subcommand};
use serde::Serialize;

use crate::bench::check_sizes;
use crate::bench::sweep::SweepBench;
use crate::cpu::control::Metric;
use crate::gpu::{Gpu, GpuOptions};

#[derive(Debug, Args)]
pub struct Bench {
    #[command(subcommand)]
    pub what: What,
}

#[derive(Debug, Subcommand)]
pub enum What {
    /// Configurations per second of the paper sweep (cells × 2 branches / wall time; one force point, all five
    /// measures and the summary reductions; warm-up excluded).
    Sweep(BenchSweep),
    /// Rollout-steps per second of the single-threaded f64 closed loop (paper-hold with k_g = −20 from t = 0,
    /// so ∇s and φ̇ are evaluated at every step).
    Simulate(BenchSimulate),
    /// Rollout-steps per second of GPU rollouts (paper-hold controller, ∇s and φ̇ every step) and of the f64 path.
    Rollouts(BenchRollouts),
}

#[derive(Debug, Args)]
pub struct BenchRollouts {
    /// Rollouts on the GPU path.
    #[arg(long, default_value_t = 4096)]
    pub rollouts: usize,
    /// Simulated seconds per rollout (1 ms steps).
    #[arg(long, default_value_t = 0.5)]
    pub seconds: f64,
    /// Rollouts on the CPU path (rayon).
    #[arg(long, default_value_t = 32)]
    pub cpu_rollouts: usize,
    /// The arm: `paper` (the paper-hold controller, every rollout optimising) or a URDF arm (`panda`, a file: its
    /// default study, paired, and every rollout optimising).
    #[arg(long, default_value = "paper", allow_hyphen_values = true)]
    pub arm: String,
    /// The gradient metric K of φ = k_g K ∇S: `diagonal` (K = I) or `inertia` (K = H⁻¹).
    #[arg(long, default_value = "diagonal", value_parser = parse_metric)]
    pub metric: Metric,
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub gpu_opts: GpuOptions,
}

#[derive(Debug, Args)]
pub struct BenchSimulate {
    /// Simulated seconds (1 ms steps).
    #[arg(long, default_value_t = 1.0)]
    pub seconds: f64,
    /// Timed repetitions; the figure is their median.
    #[arg(long, default_value_t = 3)]
    pub repeat: usize,
    /// The gradient metric K of φ = k_g K ∇S: `diagonal` (K = I) or `inertia` (K = H⁻¹).
    #[arg(long, default_value = "diagonal", value_parser = parse_metric)]
    pub metric: Metric,
    #[arg(long)]
    pub json: bool,
}

/// `--metric`'s value.
fn parse_metric(v: &str) -> Result<Metric, String> {
    match v {
        "diagonal" => Ok(Metric::Diagonal),
        "inertia" => Ok(Metric::Inertia),
        _ => Err(format!("{v:?} is not a metric (diagonal or inertia)")),
    }
}

#[derive(Debug, Args)]
pub struct BenchSweep {
    /// Cells per axis on the GPU path.
    #[arg(long, default_value_t = 2048)]
    pub grid: usize,
    /// Cells per axis on the CPU path (kept smaller: it is ~100× slower).
    #[arg(long, default_value_t = 256)]
    pub cpu_grid: usize,
    /// Skip the CPU path.
    #[arg(long)]
    pub no_cpu: bool,
    /// Tip target X,Y of the benchmarked sweep (the paper's 0,2.2 puts 31 % of the cells in 𝒜, 0,3.9 about 1 %).
    #[arg(long, allow_hyphen_values = true, default_value = "0,2.2",
          value_parser = |s: &str| crate::sweep::config::parse_pair("target", s))]
    pub target: [f64; 2],
    /// Evaluate every cell on the GPU, inside 𝒜 or not (the one-pass kernel before compaction; for comparison).
    #[arg(long)]
    pub no_compaction: bool,
    /// Timed repetitions of each path; the figure is their median (this machine's speed varies run to run).
    #[arg(long, default_value_t = 5)]
    pub repeat: usize,
    /// Time the spatial kernel on this URDF arm instead (`panda` or a URDF file): the measures at a grid of
    /// configurations over the joint limits, and a manifold sweep.
    #[arg(long)]
    pub arm: Option<String>,
    /// The URDF arm's tip link (default: the preset's, or the URDF's last link).
    #[arg(long, requires = "arm")]
    pub tip: Option<String>,
    /// Configurations of the f64 path of the spatial benchmark.
    #[arg(long, default_value_t = 1 << 14, requires = "arm")]
    pub cpu_configs: usize,
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub gpu_opts: GpuOptions,
}

impl BenchSweep {
    /// `bench sweep --arm`: the spatial benchmark.
    fn run_spatial(&self, arm: &str) -> anyhow::Result<()> {
        check_sizes(
            &[],
            &[("repeat", self.repeat), ("cpu-configs", self.cpu_configs)],
            None,
        )?;
        let chain = crate::model::load_spatial(arm, self.tip.as_deref())?.chain;
        if chain.n() < 4 || chain.n() > crate::gpu::MAX_LINKS {
            return Err(crate::util::InputError::new(
                "arm",
                arm,
                format!(
                    "the spatial benchmark takes chains of 4 to {} joints, this one has {}",
                    crate::gpu::MAX_LINKS,
                    chain.n()
                ),
            )
            .into());
        }
        let grid = crate::bench::spatial::spec(&chain).samples();
        if self.cpu_configs as u64 > grid {
            return Err(crate::util::InputError::new(
                "cpu-configs",
                self.cpu_configs,
                format!("the benchmark's grid of this arm has {grid} configurations"),
            )
            .into());
        }
        let manifold = crate::bench::spatial::manifold_spec(&chain);
        let g = gpu(&self.gpu_opts)?;
        let cpu = (!self.no_cpu).then_some(self.cpu_configs);
        let f = crate::bench::spatial::run(arm, &chain, &manifold, g.as_ref(), (self.repeat, cpu))?;
        print(self.json, &f, f.text())
    }
}

/// Prints a figure as JSON or as its text form.
fn print<T: Serialize>(json: bool, v: &T, text: String) -> anyhow::Result<()> {
    if json {
        println!("{}", serde_json::to_string_pretty(v)?);
    } else {
        print!("{text}");
    }
    Ok(())
}

/// The GPU of a benchmark: none (and a notice) without an adapter.
fn gpu(opts: &GpuOptions) -> anyhow::Result<Option<Gpu>> {
    let gpu = Gpu::new(opts)?;
    if gpu.is_none() {
        eprintln!(
            "notice: {}; GPU figure skipped",
            crate::gpu::NO_ADAPTER_HINT
        );
    }
    Ok(gpu)
}

impl Bench {
    pub fn run(self) -> anyhow::Result<()> {
        match self.what {
            What::Sweep(b) if b.arm.is_some() => {
                let arm = b.arm.clone().unwrap_or_default();
                b.run_spatial(&arm)
            }
            What::Sweep(b) => {
                check_sizes(
                    &[("grid", b.grid), ("cpu-grid", b.cpu_grid)],
                    &[("repeat", b.repeat)],
                    None,
                )?;
                let bench = SweepBench {
                    grid: b.grid,
                    cpu_grid: b.cpu_grid,
                    no_cpu: b.no_cpu,
                    repeat: b.repeat,
                    target: b.target,
                    compaction: !b.no_compaction,
                };
                let f = bench.run(gpu(&b.gpu_opts)?.as_ref())?;
                print(b.json, &f, f.text())
            }
            What::Simulate(b) => {
                check_sizes(&[], &[("repeat", b.repeat)], Some(b.seconds))?;
                let f = crate::bench::simulate::run(b.seconds, b.repeat, b.metric)?;
                print(b.json, &f, f.text())
            }
            What::Rollouts(b) => {
                check_sizes(
                    &[],
                    &[("rollouts", b.rollouts), ("cpu-rollouts", b.cpu_rollouts)],
                    Some(b.seconds),
                )?;
                let w = crate::bench::rollouts::Workload {
                    arm: &b.arm,
                    metric: b.metric,
                    paired: true,
                };
                crate::bench::rollouts::check(b.rollouts, b.cpu_rollouts, b.seconds, w)?;
                let g = gpu(&b.gpu_opts)?;
                let f = crate::bench::rollouts::run(
                    g.as_ref(),
                    b.rollouts,
                    b.cpu_rollouts,
                    b.seconds,
                    w,
                )?;
                print(b.json, &f, f.text())
            }
        }
    }
}
