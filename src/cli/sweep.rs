//! `forcesweep sweep`: the flags of a sweep over the redundant space. They become a
//! [`SweepConfig`] (over the `--config` file's, if one is given), which the library resolves and runs
//! ([`crate::store::sweep::sweep_to_dir`]).

use std::path::PathBuf;

use clap::Args;

use super::render::StyleArgs;
use super::DeviceArgs;
use crate::gpu::GpuOptions;
use crate::model::is_spatial;
use crate::store::manifold::manifold_to_dir;
use crate::store::sweep::{shard_to_dir, sweep_to_dir, Png};
use crate::sweep::config::{parse_direction, parse_pair, parse_range, GridCounts, SweepConfig};
use crate::sweep::manifold::config::{parse_direction3, parse_pose, parse_vec3, ManifoldConfig};
use crate::sweep::shard::Shard;
use crate::sweep::{FieldSelection, SweepJob};

/// The flags of `sweep`; a `--config FILE.toml` may give any of them under the same names (`grid = 512`,
/// `at = ["2:1.0"]`, `target = [0, 2.2]`). Flags given on the command line win.
#[derive(Debug, Args, Clone)]
pub struct Sweep {
    /// TOML file with any of these flags as keys (e.g. `grid = 512`, `at = ["2:1.0"]`, `target = [0, 2.2]`).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Arm: `paper`, `paper:N` or a TOML arm file [default: paper]; or a URDF arm (`panda`, FILE.urdf), swept
    /// over the self-motion manifold of --target or --target-pose.
    #[arg(long)]
    pub arm: Option<String>,
    /// The tip link of a URDF arm [default: the preset's, or the file's only leaf].
    #[arg(long)]
    pub tip: Option<String>,
    /// Tip target held fixed over the redundant space (required): X,Y for a planar arm, X,Y,Z for a URDF arm.
    #[arg(long, allow_hyphen_values = true)]
    pub target: Option<String>,
    /// A URDF arm's tip pose X,Y,Z,QX,QY,QZ,QW held fixed (the pose task; instead of --target).
    #[arg(long = "target-pose", allow_hyphen_values = true, value_parser = parse_pose)]
    pub target_pose: Option<[f64; 7]>,
    /// Force point LINK:DIST (link from 1; a URDF arm: LINK:X,Y,Z in that link's frame); repeatable.
    #[arg(long, allow_hyphen_values = true)]
    pub at: Vec<String>,
    /// Body sweep: K force points on every link, at (j/K)·length for j = 1…K (a URDF arm: along each link's
    /// segment from its joint to the next) (adds to --at).
    #[arg(long)]
    pub body: Option<usize>,
    /// A URDF arm's free joints J1,J2,… (the grid's axes; the others are solved by Newton's method)
    /// [default: the joints whose columns of J are not the best conditioned m].
    #[arg(long, allow_hyphen_values = true)]
    pub free: Option<String>,
    /// Cells per axis: N for every free joint, or N1,…,N_{n−2} [default: 256; a URDF arm: about 2¹⁶ cells].
    #[arg(long, value_parser = GridCounts::parse)]
    pub grid: Option<GridCounts>,
    /// A URDF arm's Newton seeds per cell [default: 8].
    #[arg(long)]
    pub seeds: Option<usize>,
    /// A URDF arm's joint limits: urdf (samples outside them are not in 𝒜) or none [default: urdf].
    #[arg(long)]
    pub limits: Option<String>,
    /// LO,HI of every free joint (rad, both included, numpy linspace) [default: −π,π] (planar arms).
    #[arg(long, allow_hyphen_values = true, value_parser = parse_range)]
    pub range: Option<[f64; 2]>,
    /// Force direction for ψ_F: FX,FY [default: 1,0]; a URDF arm FX,FY,FZ [default: 1,0,0].
    #[arg(long = "force-dir", allow_hyphen_values = true)]
    pub force_dir: Option<String>,
    /// Output directory [default: outputs/sweep].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Field files to write: all, none, or measures (psi_pinv,psi_dyn,psi_f_pinv,psi_f_dyn,s)
    /// [default: all; none with --body].
    #[arg(long, value_parser = FieldSelection::parse)]
    pub fields: Option<FieldSelection>,
    #[command(flatten)]
    pub overwrite: super::OverwriteArgs,
    /// Also draw the fields as PNGs (as `forcesweep render` does).
    #[arg(long)]
    pub png: bool,
    /// Compute only shard I of N (contiguous ranges of the grid's cells) into --out; `forcesweep merge` joins
    /// the shards into exactly the outputs of one unsplit run.
    #[arg(long, value_parser = |s: &str| crate::util::parse_shard(s), conflicts_with = "png")]
    pub shard: Option<(usize, usize)>,
    #[command(flatten)]
    pub style: StyleArgs,
    #[command(flatten)]
    pub device: DeviceArgs,
}

impl Sweep {
    /// The flags as a configuration, over the `--config` file's.
    pub fn config(&self) -> anyhow::Result<SweepConfig> {
        self.refuse_spatial_flags()?;
        let flags = SweepConfig {
            arm: self.arm.clone(),
            target: self
                .target
                .as_deref()
                .map(|t| parse_pair("target", t))
                .transpose()?,
            at: self.at.clone(),
            body: self.body,
            grid: self.grid.clone(),
            range: self.range,
            force_dir: self.force_dir.as_deref().map(parse_direction).transpose()?,
            fields: self.fields.clone(),
            out: self.out.clone(),
            cpu: self.device.cpu,
            gpu: self.device.gpu,
            overwrite: self.overwrite.get(),
            backend: self.device.gpu_opts.backend.clone(),
            adapter: self.device.gpu_opts.adapter.clone(),
        };
        let merged = match &self.config {
            Some(path) => SweepConfig::read(path)?.overlay(&flags),
            None => flags,
        };
        if merged.cpu && merged.gpu {
            anyhow::bail!("--cpu and --gpu exclude each other");
        }
        Ok(merged)
    }

    /// Resolves flags (and config) into a validated job.
    pub fn resolve(&self) -> anyhow::Result<(SweepJob, SweepConfig)> {
        let cfg = self.config()?;
        Ok((cfg.resolve()?, cfg))
    }

    pub fn run(self) -> anyhow::Result<()> {
        if self.is_spatial()? {
            return self.run_spatial();
        }
        let (job, cfg) = self.resolve()?;
        let png = self.png.then(|| self.style.options()).transpose()?;
        let gpu = super::open_gpu(
            cfg.cpu,
            cfg.gpu,
            &GpuOptions {
                backend: cfg.backend.clone(),
                adapter: cfg.adapter.clone(),
            },
        )?;
        if let Some((index, count)) = self.shard {
            let shard = Shard { index, count };
            return shard_to_dir(&job, shard, gpu.as_ref(), cfg.overwrite);
        }
        let png = png.map(|opts| Png { opts });
        sweep_to_dir(&job, gpu.as_ref(), cfg.overwrite, png.as_ref())
    }

    /// Whether the sweep is of a URDF arm: `--arm`, or else the `--config` file's `arm`, names one.
    fn is_spatial(&self) -> anyhow::Result<bool> {
        if let Some(a) = &self.arm {
            return Ok(is_spatial(a));
        }
        let Some(path) = &self.config else {
            return Ok(false);
        };
        // a file that cannot be read or parsed is reported by the reader of its kind (the planar one)
        let table: Option<toml::Table> =
            crate::util::read_text_file(path, crate::util::MAX_INPUT_FILE_BYTES)
                .ok()
                .and_then(|t| toml::from_str(&t).ok());
        Ok(table
            .and_then(|t| t.get("arm").and_then(|a| a.as_str().map(is_spatial)))
            .unwrap_or(false))
    }

    /// A planar sweep refuses the flags of URDF arms, naming the flag.
    fn refuse_spatial_flags(&self) -> anyhow::Result<()> {
        let given = [
            ("tip", self.tip.is_some()),
            ("target-pose", self.target_pose.is_some()),
            ("free", self.free.is_some()),
            ("seeds", self.seeds.is_some()),
            ("limits", self.limits.is_some()),
        ];
        if let Some((flag, _)) = given.iter().find(|g| g.1) {
            anyhow::bail!(
                "--{flag}: only for URDF arms (--arm panda or FILE.urdf); a planar arm's free joints are \
                 q1…q_(n−2), the last two solved in closed form"
            );
        }
        Ok(())
    }

    /// The flags of a URDF arm's sweep as a configuration, over the `--config` file's.
    pub fn manifold_config(&self) -> anyhow::Result<ManifoldConfig> {
        if self.range.is_some() {
            anyhow::bail!(
                "--range: planar arms only (a URDF arm's grid spans each free joint's limits)"
            );
        }
        if self.shard.is_some() {
            anyhow::bail!("--shard: planar sweeps only (a URDF arm's sweep runs unsplit)");
        }
        let vec3 = |key, t: &Option<String>| t.as_deref().map(|t| parse_vec3(key, t)).transpose();
        let flags = ManifoldConfig {
            arm: self.arm.clone(),
            tip: self.tip.clone(),
            target: vec3("target", &self.target)?,
            target_pose: self.target_pose,
            at: self.at.clone(),
            body: self.body,
            free: self.free.as_deref().map_or_else(Vec::new, |f| {
                f.split(',').map(|s| s.trim().to_string()).collect()
            }),
            grid: self.grid.clone(),
            seeds: self.seeds,
            limits: self.limits.clone(),
            force_dir: self
                .force_dir
                .as_deref()
                .map(parse_direction3)
                .transpose()?,
            fields: self.fields.as_ref().map(|f| f.text()),
            out: self.out.clone(),
            cpu: self.device.cpu,
            gpu: self.device.gpu,
            overwrite: self.overwrite.get(),
            backend: self.device.gpu_opts.backend.clone(),
            adapter: self.device.gpu_opts.adapter.clone(),
        };
        let merged = match &self.config {
            Some(path) => ManifoldConfig::read(path)?.overlay(&flags),
            None => flags,
        };
        if merged.cpu && merged.gpu {
            anyhow::bail!("--cpu and --gpu exclude each other");
        }
        Ok(merged)
    }

    /// `sweep` of a URDF arm over the self-motion manifold.
    fn run_spatial(self) -> anyhow::Result<()> {
        let cfg = self.manifold_config()?;
        let job = cfg.resolve()?;
        let gpu = super::open_gpu(
            cfg.cpu,
            cfg.gpu,
            &GpuOptions {
                backend: cfg.backend.clone(),
                adapter: cfg.adapter.clone(),
            },
        )?;
        manifold_to_dir(&job, gpu.as_ref(), cfg.overwrite, self.png)
    }
}
