//! `forcesweep render`: a sweep's output directory to PNGs (one per measure, branch and point, and the J⁺ | J̄
//! panel of ψ).

use std::path::PathBuf;

use anyhow::bail;
use clap::Args;

use crate::gpu::heatmap::HeatmapKernel;
use crate::gpu::GpuOptions;
use crate::render::colormap::Colormap;
use crate::render::figures::{render_dir, SweepDir};
use crate::render::heatmap::{Renderer, Scale};

#[derive(Debug, Args, Clone)]
pub struct Render {
    /// A directory written by `forcesweep sweep`.
    pub dir: PathBuf,
    /// Where the PNGs go [default: DIR itself].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Colormap: viridis, magma or cividis.
    #[arg(long, default_value = "viridis")]
    pub cmap: String,
    /// Logarithmic colour scale.
    #[arg(long)]
    pub log: bool,
    /// Contour levels as multiples of each map's minimum (the paper's region ψ ≤ 1.2 ψ_min is 1.2; at most 8).
    #[arg(long, default_value = "1.2", allow_hyphen_values = true)]
    pub contours: String,
    /// Draw with the CPU twin instead of the GPU.
    #[arg(long)]
    pub cpu: bool,
    /// Fail instead of falling back to the CPU when no GPU adapter is found.
    #[arg(long, conflicts_with = "cpu")]
    pub gpu: bool,
    #[command(flatten)]
    pub gpu_opts: GpuOptions,
}

impl Render {
    pub fn run(self) -> anyhow::Result<()> {
        let gpu = super::open_gpu(self.cpu, self.gpu, &self.gpu_opts)?;
        let files = self.draw(gpu.as_ref())?;
        for f in &files {
            println!("{}", f.display());
        }
        Ok(())
    }

    /// Draws with an already opened GPU (or the CPU twin).
    pub fn draw(&self, gpu: Option<&crate::gpu::Gpu>) -> anyhow::Result<Vec<PathBuf>> {
        let Some(cmap) = Colormap::parse(&self.cmap) else {
            bail!("--cmap {}: expected viridis, magma or cividis", self.cmap);
        };
        let scale = if self.log { Scale::Log } else { Scale::Linear };
        let contours = crate::util::parse_list("--contours", &self.contours, None, "")?;
        if contours.len() > crate::render::heatmap::MAX_LEVELS {
            bail!(
                "--contours {}: at most {} levels",
                self.contours,
                crate::render::heatmap::MAX_LEVELS
            );
        }
        let sd = SweepDir::open(&self.dir)?;
        if sd.shape.len() < 2 {
            bail!(
                "{}: a heatmap needs at least two free joints (an arm of 4 or more links)",
                self.dir.display()
            );
        }
        let out = self.out.clone().unwrap_or_else(|| self.dir.clone());
        std::fs::create_dir_all(&out)?;
        let kernel = gpu.map(HeatmapKernel::new).transpose()?;
        let renderer = match &kernel {
            Some(k) => Renderer::Gpu(k),
            None => Renderer::Cpu,
        };
        let files = render_dir(&sd, &out, &renderer, cmap, scale, &contours)?;
        if files.is_empty() {
            bail!(
                "{}: no field files to draw (was the sweep run with --fields none?)",
                self.dir.display()
            );
        }
        Ok(files)
    }
}
