//! `forcesweep montecarlo` and `forcesweep merge`: Monte Carlo force studies (see `crate::montecarlo`).

use std::path::PathBuf;

use anyhow::{bail, Context};
use clap::Args;

use crate::gpu::GpuOptions;
use crate::montecarlo::{merge, run_study, Study, StudyConfig};

#[derive(Debug, Args)]
pub struct MonteCarlo {
    /// The study (TOML; every key optional, see the README). Without it: the default study.
    #[arg(long)]
    pub config: Option<PathBuf>,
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
    /// Replace an existing output (or discard an interrupted one).
    #[arg(long)]
    pub force: bool,
    /// Run on the f64 reference path (rayon across rollouts).
    #[arg(long)]
    pub cpu: bool,
    #[arg(long, conflicts_with = "cpu")]
    pub gpu: bool,
    #[command(flatten)]
    pub gpu_opts: GpuOptions,
}

pub fn parse_shard(s: &str) -> anyhow::Result<(usize, usize)> {
    let (i, n) = s
        .split_once('/')
        .ok_or_else(|| anyhow::anyhow!("--shard {s}: expected I/N, e.g. 0/4"))?;
    let (i, n): (usize, usize) = (
        i.trim()
            .parse()
            .map_err(|_| anyhow::anyhow!("--shard {s}: I is not a whole number"))?,
        n.trim()
            .parse()
            .map_err(|_| anyhow::anyhow!("--shard {s}: N is not a whole number"))?,
    );
    if n == 0 || i >= n {
        bail!("--shard {s}: need 0 ≤ I < N");
    }
    Ok((i, n))
}

impl MonteCarlo {
    pub fn study(&self) -> anyhow::Result<Study> {
        let mut cfg = match &self.config {
            Some(p) => {
                let text = std::fs::read_to_string(p)
                    .with_context(|| format!("--config {}: cannot read", p.display()))?;
                toml::from_str::<StudyConfig>(&text)
                    .map_err(|e| anyhow::anyhow!("{}: {}", p.display(), e.to_string().trim()))?
            }
            None => StudyConfig::default(),
        };
        if let Some(r) = self.rollouts {
            cfg.rollouts = r;
        }
        if let Some(s) = self.seed {
            cfg.seed = s;
        }
        Study::new(cfg)
    }

    pub fn run(self) -> anyhow::Result<()> {
        let study = self.study()?;
        let shard = self.shard.as_deref().map(parse_shard).transpose()?;
        let gpu = super::open_gpu(self.cpu, self.gpu, &self.gpu_opts)?;
        let out = self
            .out
            .clone()
            .unwrap_or_else(|| PathBuf::from("outputs/montecarlo"));
        let t0 = std::time::Instant::now();
        let rows = run_study(
            &study,
            &out,
            gpu.as_ref(),
            shard,
            self.resume,
            self.force,
            true,
        )?;
        let elapsed = t0.elapsed().as_secs_f64();
        let steps: f64 = rows.len() as f64 * (study.templates[0].steps as f64 + 1.0);
        let device = gpu
            .as_ref()
            .map_or_else(crate::store::cpu_device, |g| g.describe());
        // timing and device go beside the results, which stay a pure function of the study
        let run = serde_json::json!({
            "device": device,
            "elapsed_s": elapsed,
            "rollout_steps": steps,
            "steps_per_s": steps / elapsed.max(1e-9),
            "command": std::env::args().collect::<Vec<_>>(),
            "resumed": self.resume,
        });
        crate::util::write_atomic(
            &out.join("run.json"),
            serde_json::to_string_pretty(&run)?.as_bytes(),
        )?;
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json"))?)?;
        for (inv, v) in s["by_inverse"].as_object().into_iter().flatten() {
            eprintln!(
                "{inv}: {} pairs; median max ‖e‖ without {:.4} m, with {:.4} m; optimisation worse in {:.1} % ; diverged {} / {}",
                v["pairs"],
                v["without"]["max_e"]["p50"].as_f64().unwrap_or(f64::NAN),
                v["with"]["max_e"]["p50"].as_f64().unwrap_or(f64::NAN),
                100.0 * v["fraction_worse"].as_f64().unwrap_or(f64::NAN),
                v["without"]["diverged"],
                v["with"]["diverged"],
            );
        }
        eprintln!(
            "montecarlo: {} rollouts in {elapsed:.1} s on {device} → {}",
            rows.len(),
            out.display()
        );
        Ok(())
    }
}

#[derive(Debug, Args)]
pub struct Merge {
    /// Shard directories written by `montecarlo --shard I/N`.
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// Output directory of the merged study.
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long)]
    pub force: bool,
}

impl Merge {
    pub fn run(self) -> anyhow::Result<()> {
        merge(&self.dirs, &self.out, self.force)?;
        eprintln!("merge: {} shards → {}", self.dirs.len(), self.out.display());
        Ok(())
    }
}
