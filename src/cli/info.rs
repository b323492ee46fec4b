//! `forcesweep info`: every GPU adapter visible here, with the limits that matter to the kernels; with `--arm`
//! an arm instead (a spatial arm's chain, a planar arm's links).

use clap::Args;

use crate::gpu::{list_adapters, GpuOptions, NO_ADAPTER_HINT};

#[derive(Debug, Args)]
pub struct Info {
    #[command(flatten)]
    pub gpu_opts: GpuOptions,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
    /// Print an arm: a spatial arm's chain (`panda`, a `.urdf` file) with its joints' types, axes, limits and
    /// damping and its links' masses; a planar arm (`paper`, `paper:N`, a TOML file) as its TOML arm file.
    #[arg(long)]
    pub arm: Option<String>,
    /// With --arm: the tip link (default: the preset's, or the file's only leaf link).
    #[arg(long, requires = "arm")]
    pub tip: Option<String>,
}

impl Info {
    pub fn run(self) -> anyhow::Result<()> {
        if let Some(spec) = &self.arm {
            print!("{}", crate::model::load(spec, self.tip.as_deref())?.text());
            return Ok(());
        }
        let adapters = list_adapters(&self.gpu_opts)?;
        if self.json {
            println!("{}", serde_json::to_string_pretty(&adapters)?);
            return Ok(());
        }
        if adapters.is_empty() {
            println!("{NO_ADAPTER_HINT}");
        }
        for (i, a) in adapters.iter().enumerate() {
            print!("{}", a.text(i));
        }
        Ok(())
    }
}
