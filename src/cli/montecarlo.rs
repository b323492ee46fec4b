//! `forcesweep montecarlo` and `forcesweep merge`: the flags of Monte Carlo force studies; the studies, their
//! outputs and merging are `crate::montecarlo`'s.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;

use crate::montecarlo::{run_and_report, RunMode, Study, StudyConfig};

#[derive(Debug, Args)]
pub struct MonteCarlo {
    /// The study (TOML; every key optional, see docs/reference.md). Without it: the default study.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// The arm: `paper`, `paper:N`, an arm TOML file, `panda` or a URDF file (overrides the study's `arm`;
    /// without --config, that arm's default study).
    #[arg(long, allow_hyphen_values = true)]
    pub arm: Option<String>,
    /// Override the number of disturbances.
    #[arg(long)]
    pub rollouts: Option<usize>,
    /// Override the seed.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Output directory [default: outputs/montecarlo].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Run the I-th of N disjoint slices of the disturbances (0 ≤ I < N), e.g. 3/8.
    #[arg(long)]
    pub shard: Option<String>,
    /// Continue an interrupted run (DIR.partial) where it stopped.
    #[arg(long)]
    pub resume: bool,
    /// With --overwrite: replace an existing output, or discard an interrupted run (DIR.partial).
    #[command(flatten)]
    pub overwrite: super::OverwriteArgs,
    /// Let --resume add rows computed on this device to batches computed on another (f32 GPU rows and f64 rows
    /// differ); run.json and summary.json then say so.
    #[arg(long)]
    pub allow_mixed_devices: bool,
    /// `--cpu`: the f64 reference path (and the CPU renderer); `--gpu`: fail without a GPU adapter.
    #[command(flatten)]
    pub device: super::DeviceArgs,
}

/// `--shard I/N` (see [`crate::util::parse_shard`]).
pub fn parse_shard(s: &str) -> anyhow::Result<(usize, usize)> {
    Ok(crate::util::parse_shard(s)?)
}

impl MonteCarlo {
    pub fn study(&self) -> anyhow::Result<Study> {
        Study::new(self.study_config()?)
    }

    /// The study file's config (or the default) with the flags' overrides.
    fn study_config(&self) -> anyhow::Result<StudyConfig> {
        let mut cfg = match &self.config {
            Some(p) => {
                let text = crate::util::read_text_file(p, crate::util::MAX_INPUT_FILE_BYTES)
                    .with_context(|| format!("--config {}: cannot read", p.display()))?;
                // paths inside the study file are its own: relative to its directory
                StudyConfig::from_toml(&text, &p.display().to_string())?
                    .beside(p.parent().unwrap_or(std::path::Path::new("")))
            }
            None => StudyConfig::default_for(self.arm.as_deref().unwrap_or("paper")),
        };
        if let Some(a) = &self.arm {
            cfg.arm = a.clone();
        }
        if let Some(r) = self.rollouts {
            cfg.rollouts = r;
        }
        if let Some(s) = self.seed {
            cfg.seed = s;
        }
        Ok(cfg)
    }

    pub fn run(self) -> anyhow::Result<()> {
        // the study is checked (sizes included) before the adapter is opened; an arm the rollout kernel cannot
        // hold is refused by run_and_report before any kernel is compiled
        let study = self.study()?;
        let shard = self.shard.as_deref().map(parse_shard).transpose()?;
        let gpu = self.device.open()?;
        let out = self
            .out
            .clone()
            .unwrap_or_else(|| PathBuf::from("outputs/montecarlo"));
        let device = gpu
            .as_ref()
            .map_or_else(crate::store::cpu_device, |g| g.describe());
        let mode = RunMode {
            resume: self.resume,
            overwrite: self.overwrite.get(),
            allow_mixed_devices: self.allow_mixed_devices,
            show: true,
        };
        run_and_report(&study, &out, gpu.as_ref(), &device, shard, mode)
    }
}
