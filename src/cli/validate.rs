//! `forcesweep validate`: the GPU kernels against the f64 reference on random arms (see `crate::validate`).

use clap::Args;

use crate::gpu::{Gpu, GpuOptions};
use crate::validate::run;

#[derive(Debug, Args)]
pub struct Validate {
    /// Number of arms: the paper's case, then random ones (n cycles through 3…8); 0 skips the sweep check.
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
    /// Disturbances of the spatial rollout check per arm (the Panda, then each of --spatial-chains random
    /// chains; each run per strategy, without and with optimisation); 0 skips it.
    #[arg(long, default_value_t = 16)]
    pub spatial_rollouts: usize,
    /// Random spatial chains of the spatial checks (besides the Panda's position and pose tasks).
    #[arg(long, default_value_t = 4)]
    pub spatial_chains: usize,
    /// Configurations per chain of the spatial check (about; a grid over every joint's range); 0 skips it.
    #[arg(long, default_value_t = 2048)]
    pub spatial_configs: usize,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub gpu_opts: GpuOptions,
}

impl Validate {
    pub fn run(self) -> anyhow::Result<()> {
        crate::validate::check_sizes(
            self.seed,
            self.arms,
            self.cells,
            (
                self.rollouts,
                self.spatial_configs,
                self.spatial_rollouts,
                self.spatial_chains,
            ),
        )?;
        let gpu = Gpu::require(&self.gpu_opts)?;
        let rep = (self.arms > 0)
            .then(|| run(&gpu, self.seed, self.arms, self.cells))
            .transpose()?;
        let roll = (self.rollouts > 0)
            .then(|| crate::validate::rollouts(&gpu, self.seed, self.rollouts))
            .transpose()?;
        let spatial = (self.spatial_configs > 0)
            .then(|| {
                crate::validate::spatial::run(
                    &gpu,
                    self.seed,
                    self.spatial_chains,
                    self.spatial_configs,
                )
            })
            .transpose()?;
        let spatial_roll = (self.spatial_rollouts > 0)
            .then(|| {
                crate::validate::rollouts::spatial_rollouts(
                    &gpu,
                    self.seed,
                    self.spatial_rollouts,
                    self.spatial_chains,
                )
            })
            .transpose()?;
        print_reports(self.json, (&rep, &roll), (&spatial, &spatial_roll))?;
        if spatial_roll.as_ref().is_some_and(|r| !r.pass) {
            anyhow::bail!("the spatial rollout validation failed (see the table above)");
        }
        if spatial.as_ref().is_some_and(|s| !s.pass) {
            anyhow::bail!("the spatial validation failed (see the table above)");
        }
        if roll.as_ref().is_some_and(|r| !r.pass) {
            anyhow::bail!("the rollout validation failed (see the table above)");
        }
        if let Some(rep) = &rep {
            if rep.compared == 0 {
                anyhow::bail!(
                    "--cells {}: the sweep check compared no cell (every one was excluded or outside 𝒜), so it does not pass",
                    self.cells
                );
            }
            if !rep.pass {
                anyhow::bail!("validation failed (see the table above)");
            }
        }
        Ok(())
    }
}

type SpatialReports<'a> = (
    &'a Option<crate::validate::spatial::SpatialReport>,
    &'a Option<crate::validate::RolloutReport>,
);

/// The reports as JSON or as text (a line for each check that did not run).
fn print_reports(
    json: bool,
    (rep, roll): (
        &Option<crate::validate::Report>,
        &Option<crate::validate::RolloutReport>,
    ),
    (spatial, spatial_roll): SpatialReports,
) -> anyhow::Result<()> {
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(
                &serde_json::json!({"sweep": rep, "rollouts": roll, "spatial": spatial,
                    "spatial_rollouts": spatial_roll})
            )?
        );
    } else {
        match &rep {
            Some(rep) => print!("{}", crate::validate::report::sweep_text(rep)),
            None => println!("sweep: not checked (--arms 0)"),
        }
        match &roll {
            Some(r) => print!("{}", crate::validate::report::rollouts_text(r)),
            None => println!("rollouts: not checked (--rollouts 0)"),
        }
        match &spatial {
            Some(s) => print!("{}", crate::validate::report::spatial_text(s)),
            None => println!("spatial: not checked (--spatial-configs 0)"),
        }
        match &spatial_roll {
            Some(r) => print!(
                "{}",
                crate::validate::report::rollouts_text(r).replace("rollouts:", "spatial rollouts:")
            ),
            None => println!("spatial rollouts: not checked (--spatial-rollouts 0)"),
        }
    }
    Ok(())
}
