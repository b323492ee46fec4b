//! The command-line interface: one module per subcommand, each a clap `Args` struct with `run(self)`.

use clap::{Parser, Subcommand};

use crate::gpu::{Gpu, GpuOptions, NO_ADAPTER_HINT};

pub mod bench;
pub mod capability;
pub mod eval;
pub mod info;
pub mod merge;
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
    about = "Force sensitivity of redundant manipulators, planar and from URDF (Žlajpah & Nemec): ψ, ψ_F and s at a \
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
    /// ψ, ψ_F and s over a grid of the redundant space, or a URDF arm's self-motion manifold (GPU, or --cpu).
    Sweep(Box<sweep::Sweep>),
    /// Closed-loop runs of the eq. 33 controller under external forces (f64 reference path).
    Simulate(simulate::Simulate),
    /// Workspace capability maps of a URDF arm: the least s and ψ reachable in every voxel (GPU, or --cpu).
    Capability(capability::Capability),
    /// Monte Carlo force studies: paired rollouts without and with optimisation (GPU, or --cpu).
    Montecarlo(montecarlo::MonteCarlo),
    /// Combine the shards of a sweep or of a study into the outputs of one unsplit run.
    Merge(merge::Merge),
    /// GPU kernels against the f64 reference: random planar arms, rollouts, the Panda and random spatial chains.
    Validate(validate::Validate),
    /// Throughput figures.
    Bench(bench::Bench),
    /// The paper's figures 2–13 with an index.html (sweeps, maps and closed-loop runs).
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
            Command::Capability(c) => c.run(),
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

/// The device flags of every subcommand that computes or draws: `--cpu`, `--gpu`, `--backend`, `--adapter`.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct DeviceArgs {
    /// Use the f64 reference path (and the CPU renderer) instead of the GPU.
    #[arg(long)]
    pub cpu: bool,
    /// Fail instead of falling back to the CPU when no GPU adapter is found.
    #[arg(long, conflicts_with = "cpu")]
    pub gpu: bool,
    #[command(flatten)]
    pub gpu_opts: GpuOptions,
}

impl DeviceArgs {
    /// The GPU: `None` with `--cpu`; with no adapter, an error under `--gpu`, otherwise a one-line notice and
    /// `None` (the caller falls back to the CPU path).
    pub fn open(&self) -> anyhow::Result<Option<Gpu>> {
        open_gpu(self.cpu, self.gpu, &self.gpu_opts)
    }
}

/// `--overwrite` of every subcommand that writes an output directory, with `--force`, its old spelling, as a
/// hidden alias for one release (`eval --force` is the external force).
#[derive(Debug, Clone, Default, clap::Args)]
pub struct OverwriteArgs {
    /// Replace an existing output.
    #[arg(long)]
    pub overwrite: bool,
    /// The old spelling of --overwrite, kept for one release.
    #[arg(long, hide = true)]
    pub force: bool,
}

impl OverwriteArgs {
    /// Whether to overwrite; a note on stderr when the old spelling was used.
    pub fn get(&self) -> bool {
        if self.force {
            eprintln!(
                "note: --force is now --overwrite (--force, for overwriting, goes in the next release)"
            );
        }
        self.overwrite || self.force
    }
}

/// [`DeviceArgs::open`] from its parts.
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

/// An error as the command line shows it: the chain of contexts joined by ": ", with the library's neutral input
/// errors shown under their flags (`grid 2.5: …` becomes `--grid 2.5: …`).
pub fn message(e: &anyhow::Error) -> String {
    e.chain()
        .map(|cause| {
            if let Some(ie) = cause.downcast_ref::<crate::util::InputError>() {
                ie.as_flag()
            } else if let Some(o) = cause.downcast_ref::<crate::util::OutputExists>() {
                format!("--out {o} (add --overwrite to replace it)")
            } else {
                cause.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join(": ")
}

/// What to do with a command line clap refused: help and version as clap prints them; a flag's value that its
/// parser refused as one line naming the flag, with exit status 1 (as for every other bad input); anything else
/// (an unknown flag, a missing value) as clap reports it, with clap's exit status 2.
pub fn parse_failure(e: clap::Error) -> std::process::ExitCode {
    use clap::error::{ContextKind, ContextValue, ErrorKind};
    if !matches!(
        e.kind(),
        ErrorKind::ValueValidation | ErrorKind::InvalidValue
    ) {
        e.exit();
    }
    let text = |kind| match e.get(kind) {
        Some(ContextValue::String(s)) => s.clone(),
        _ => String::new(),
    };
    // the library's neutral input errors already name their key and value: show them under the flag, once
    if let Some(ie) =
        std::error::Error::source(&e).and_then(|s| s.downcast_ref::<crate::util::InputError>())
    {
        eprintln!("error: {}", ie.as_flag());
        return std::process::ExitCode::FAILURE;
    }
    let arg = text(ContextKind::InvalidArg);
    let flag = arg.split_whitespace().next().unwrap_or("").to_string();
    let value = text(ContextKind::InvalidValue);
    let why = std::error::Error::source(&e).map_or_else(
        || {
            e.to_string()
                .lines()
                .next()
                .unwrap_or("")
                .trim_start_matches("error: ")
                .to_string()
        },
        |s| s.to_string(),
    );
    eprintln!("error: {flag} {value}: {why}");
    std::process::ExitCode::FAILURE
}
