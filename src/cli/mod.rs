//! The command-line interface: one module per subcommand, each a clap `Args` struct with `run(self)`.

use clap::{Parser, Subcommand};

use crate::gpu::{Gpu, GpuOptions, NO_ADAPTER_HINT};

pub mod bench;
pub mod eval;
pub mod info;
pub mod montecarlo;
pub mod paper;
pub mod render;
pub mod simulate;
pub mod sweep;
pub mod validate;

#[derive(Debug, Parser)]
#[command(
    name = "forcesweep",
    version,
    about = "Force sensitivity of redundant planar manipulators (Žlajpah & Nemec): ψ, ψ_F and s at a \
             configuration, over grids of the redundant space, and in closed-loop simulation"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// The measures at one configuration (f64 reference path).
    Eval(eval::Eval),
    /// ψ, ψ_F and s over a grid of the redundant space (GPU, or --cpu).
    Sweep(sweep::Sweep),
    /// Closed-loop runs of the eq. 33 controller under external forces (f64 reference path).
    Simulate(simulate::Simulate),
    /// Monte Carlo force studies: paired rollouts without and with optimisation (GPU, or --cpu).
    Montecarlo(montecarlo::MonteCarlo),
    /// Combine the shards of a study into the outputs of one unsplit run.
    Merge(montecarlo::Merge),
    /// GPU kernels against the f64 reference on random arms.
    Validate(validate::Validate),
    /// Throughput figures.
    Bench(bench::Bench),
    /// The paper's figures 6–13 with an index.html (sweeps, maps and closed-loop runs).
    Paper(paper::Paper),
    /// PNGs of a sweep's fields.
    Render(render::Render),
    /// The GPU adapters visible here.
    Info(info::Info),
}

impl Cli {
    pub fn run(self) -> anyhow::Result<()> {
        match self.command {
            Command::Eval(c) => c.run(),
            Command::Sweep(c) => c.run(),
            Command::Simulate(c) => c.run(),
            Command::Montecarlo(c) => c.run(),
            Command::Merge(c) => c.run(),
            Command::Validate(c) => c.run(),
            Command::Bench(c) => c.run(),
            Command::Paper(c) => c.run(),
            Command::Render(c) => c.run(),
            Command::Info(c) => c.run(),
        }
    }
}

/// The GPU for a command: `None` with `--cpu`; with no adapter, an error under `--gpu`, otherwise a one-line
/// notice and `None` (the caller falls back to the CPU path).
pub fn open_gpu(cpu: bool, require: bool, opts: &GpuOptions) -> anyhow::Result<Option<Gpu>> {
    if cpu {
        return Ok(None);
    }
    match Gpu::new(opts)? {
        Some(g) => Ok(Some(g)),
        None if require => anyhow::bail!("--gpu: {NO_ADAPTER_HINT}"),
        None => {
            eprintln!("notice: {NO_ADAPTER_HINT}; using the f64 CPU path instead");
            Ok(None)
        }
    }
}

/// How the CPU path describes itself in summaries.
pub fn cpu_device() -> String {
    format!(
        "cpu: f64 reference (nalgebra), rayon on {} threads",
        rayon::current_num_threads()
    )
}
