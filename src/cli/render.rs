//! `forcesweep render`: a sweep's output directory to PNGs (one per measure, branch and point, and the J⁺ | J̄
//! panel of ψ). Flags only; the drawing is [`crate::store::sweep_figures::draw_sweep_dir`].

use std::path::PathBuf;

use clap::Args;

use super::DeviceArgs;
use crate::store::sweep_figures::RenderOptions;

#[derive(Debug, Args, Clone)]
pub struct Render {
    /// A directory written by `forcesweep sweep`.
    pub dir: PathBuf,
    /// Where the PNGs go [default: DIR itself].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Replace PNGs already there.
    #[command(flatten)]
    pub overwrite: super::OverwriteArgs,
    #[command(flatten)]
    pub style: StyleArgs,
    #[command(flatten)]
    pub device: DeviceArgs,
}

/// How the maps are drawn (`render`, `sweep --png`).
#[derive(Debug, Args, Clone)]
pub struct StyleArgs {
    /// Colormap: viridis, magma or cividis.
    #[arg(long, default_value = "viridis")]
    pub cmap: String,
    /// Logarithmic colour scale.
    #[arg(long)]
    pub log: bool,
    /// Contour levels as multiples of each map's minimum (the paper's region ψ ≤ 1.2 ψ_min is 1.2; at most 8).
    #[arg(long, default_value = "1.2", allow_hyphen_values = true)]
    pub contours: String,
}

impl StyleArgs {
    pub fn options(&self) -> anyhow::Result<RenderOptions> {
        Ok(RenderOptions::parse(&self.cmap, self.log, &self.contours)?)
    }
}

impl Render {
    pub fn run(self) -> anyhow::Result<()> {
        let opts = self.style.options()?;
        let out = self.out.clone().unwrap_or_else(|| self.dir.clone());
        let overwrite = self.overwrite.get();
        crate::store::check_render_out(&self.dir, &out, overwrite)?;
        let gpu = self.device.open()?;
        for f in crate::store::render_to_dir(&self.dir, &out, gpu.as_ref(), &opts, overwrite)? {
            println!("{}", f.display());
        }
        Ok(())
    }
}
