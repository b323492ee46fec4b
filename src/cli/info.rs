//! `forcesweep info`: every GPU adapter visible here, with the limits that matter to the kernels.

use clap::Args;

use crate::gpu::{list_adapters, GpuOptions, NO_ADAPTER_HINT};

#[derive(Debug, Args)]
pub struct Info {
    #[command(flatten)]
    pub gpu_opts: GpuOptions,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

impl Info {
    pub fn run(self) -> anyhow::Result<()> {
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
