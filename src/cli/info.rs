//! `forcesweep info`: every GPU adapter visible here, with the limits that matter to the kernels; with `--arm`
//! a URDF arm's chain instead.

use clap::Args;

use crate::gpu::{list_adapters, GpuOptions, NO_ADAPTER_HINT};
use crate::model::urdf::UrdfArm;

#[derive(Debug, Args)]
pub struct Info {
    #[command(flatten)]
    pub gpu_opts: GpuOptions,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
    /// Print a URDF arm's chain (`panda` or a `.urdf` file): joints with types, axes, limits and damping, links
    /// with their masses.
    #[arg(long)]
    pub arm: Option<String>,
    /// With --arm: the tip link (default: the preset's, or the file's only leaf link).
    #[arg(long, requires = "arm")]
    pub tip: Option<String>,
}

impl Info {
    pub fn run(self) -> anyhow::Result<()> {
        if let Some(spec) = &self.arm {
            let arm = UrdfArm::from_spec(spec, self.tip.as_deref())?;
            print!("{}", arm.text());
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
