//! `forcesweep capability`: the flags of a workspace capability map. They become a [`CapabilityConfig`] (over
//! the `--config` file's), which the library resolves and runs ([`crate::capability::run_to_dir`]).

use std::path::PathBuf;

use clap::Args;

use super::DeviceArgs;
use crate::capability::config::{parse_samples, parse_voxel};
use crate::capability::{run_to_dir, CapabilityConfig, Runner};
use crate::gpu::GpuOptions;

/// The flags of `capability`; a `--config FILE.toml` may give any of them under the same names.
#[derive(Debug, Args, Clone)]
pub struct Capability {
    /// TOML file with any of these flags as keys (`voxel = 0.02`, `at = "panda_link4:0,0,0"`).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Arm: `panda` or a `.urdf` file [default: panda].
    #[arg(long)]
    pub arm: Option<String>,
    /// The tip link (default: the preset's, or the file's only leaf link).
    #[arg(long)]
    pub tip: Option<String>,
    /// Force point LINK:X,Y,Z (in that link's frame, m).
    #[arg(long, allow_hyphen_values = true)]
    pub at: Option<String>,
    /// Voxel edge (m) [default: 0.02].
    #[arg(long, allow_hyphen_values = true, value_parser = |s: &str| parse_voxel(s))]
    pub voxel: Option<f64>,
    /// Samples of the joint space, below 2³² (`1e7` is read) [default: 1e7].
    #[arg(long, allow_hyphen_values = true, value_parser = |s: &str| parse_samples(s))]
    pub samples: Option<u64>,
    /// Another slice to draw, AXIS=VALUE (m), repeatable (z and y through the base are always drawn).
    #[arg(long, allow_hyphen_values = true)]
    pub slice: Vec<String>,
    /// Output directory [default: outputs/capability].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Samples per chunk (the results do not depend on it).
    #[arg(long, hide = true)]
    pub chunk: Option<usize>,
    #[command(flatten)]
    pub overwrite: super::OverwriteArgs,
    #[command(flatten)]
    pub device: DeviceArgs,
}

impl Capability {
    /// The flags as a configuration, over the `--config` file's.
    pub fn config(&self) -> anyhow::Result<CapabilityConfig> {
        let flags = CapabilityConfig {
            arm: self.arm.clone(),
            tip: self.tip.clone(),
            at: self.at.clone(),
            voxel: self.voxel,
            samples: self.samples,
            slice: self.slice.clone(),
            out: self.out.clone(),
            cpu: self.device.cpu,
            gpu: self.device.gpu,
            overwrite: self.overwrite.get(),
            backend: self.device.gpu_opts.backend.clone(),
            adapter: self.device.gpu_opts.adapter.clone(),
            chunk: self.chunk,
        };
        let merged = match &self.config {
            Some(path) => CapabilityConfig::read(path)?.overlay(&flags),
            None => flags,
        };
        if merged.cpu && merged.gpu {
            anyhow::bail!("--cpu and --gpu exclude each other");
        }
        Ok(merged)
    }

    pub fn run(self) -> anyhow::Result<()> {
        let cfg = self.config()?;
        let job = cfg.resolve()?;
        let gpu = super::open_gpu(
            cfg.cpu,
            cfg.gpu,
            &GpuOptions {
                backend: cfg.backend.clone(),
                adapter: cfg.adapter.clone(),
            },
        )?;
        let arm = cfg.arm.as_deref().unwrap_or("panda");
        crate::gpu::check_gpu_arm(gpu.as_ref(), job.spec.n(), arm)?;
        crate::util::check_out_dir(&job.out)?;
        if job.out.exists() && !cfg.overwrite {
            return Err(crate::util::OutputExists(job.out.clone()).into());
        }
        let mut engine = crate::store::capability_engine(gpu.as_ref(), &job.spec)?;
        let runner = Runner {
            engine: engine.as_mut(),
            kind: if gpu.is_some() { "gpu" } else { "cpu" },
            device: crate::store::device(gpu.as_ref()),
        };
        run_to_dir(&job, runner, cfg.overwrite)
    }
}
