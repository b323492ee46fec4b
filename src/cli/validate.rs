//! `forcesweep validate`: the GPU kernels against the f64 reference on random arms (see `crate::validate`).

use clap::Args;

use crate::gpu::{Gpu, GpuOptions};
use crate::validate::run;

#[derive(Debug, Args)]
pub struct Validate {
    /// Number of random arms (n cycles through 3…8).
    #[arg(long, default_value_t = 12)]
    pub arms: usize,
    /// Seed of the random arms, targets and force points.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Grid cells per arm (about; per axis ⌈cells^(1/(n−2))⌉).
    #[arg(long, default_value_t = 4096)]
    pub cells: usize,
    /// Disturbances of the rollout check (each run per inverse, without and with optimisation); 0 skips it.
    #[arg(long, default_value_t = 24)]
    pub rollouts: usize,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub gpu_opts: GpuOptions,
}

impl Validate {
    pub fn run(self) -> anyhow::Result<()> {
        let gpu = Gpu::require(&self.gpu_opts)?;
        let rep = run(&gpu, self.seed, self.arms, self.cells)?;
        let roll = if self.rollouts > 0 {
            Some(crate::validate::rollouts(&gpu, self.seed, self.rollouts)?)
        } else {
            None
        };
        if self.json {
            println!(
                "{}",
                serde_json::to_string_pretty(&serde_json::json!({"sweep": rep, "rollouts": roll}))?
            );
        } else {
            print!("{}", crate::validate::report::sweep_text(&rep));
            if let Some(r) = &roll {
                print!("{}", crate::validate::report::rollouts_text(r));
            }
        }
        if roll.as_ref().is_some_and(|r| !r.pass) {
            anyhow::bail!("the rollout validation failed (see the table above)");
        }
        if !rep.pass {
            anyhow::bail!("validation failed (see the table above)");
        }
        Ok(())
    }
}
