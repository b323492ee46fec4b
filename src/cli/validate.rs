//! `forcesweep validate`: the GPU kernels against the f64 reference on random arms (see `crate::validate`).

use clap::Args;

use crate::gpu::{Gpu, GpuOptions};
use crate::validate::{run, BOUNDARY_MARGIN, SINGULAR_MARGIN};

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
            println!(
                "validate: sweep kernel on {} vs f64 reference, {} arms, seed {}",
                rep.adapter, rep.arms, rep.seed
            );
            println!(
                "compared {} cell-branches; excluded {} within {BOUNDARY_MARGIN:e} of the boundary of 𝒜 (|c| > 1 − margin) \
                 and {} near-singular (σmin/σmax(J) < {SINGULAR_MARGIN}); {} outside 𝒜",
                rep.compared, rep.excluded_boundary, rep.excluded_singular, rep.outside
            );
            println!(
                "{:<12} {:>10} {:>10} {:>9} {:>9} {:>7}  worst (error/tolerance) at",
                "quantity", "relative", "normwise", "err/tol", "tolerance", "result"
            );
            for q in &rep.quantities {
                let at = q
                    .worst
                    .as_ref()
                    .map(|w| {
                        format!(
                            "arm {} (n={}), {}, point {}, cell {:?}: gpu {:.7e} f64 {:.7e}",
                            w.arm, w.n, w.branch, w.point, w.cell, w.gpu, w.reference
                        )
                    })
                    .unwrap_or_default();
                println!(
                    "{:<12} {:>10.3e} {:>10.3e} {:>9.3} {:>9.0e} {:>7}  {at}",
                    q.quantity,
                    q.max_error,
                    q.max_normwise,
                    q.max_ratio,
                    q.tolerance,
                    if q.pass { "pass" } else { "FAIL" }
                );
            }
            println!(
                "validity mismatches away from the boundary: {}; non-finite values at compared cells: {}",
                rep.validity_mismatches, rep.nonfinite
            );
            println!("sweep: {}", if rep.pass { "PASS" } else { "FAIL" });
            if let Some(r) = &roll {
                println!(
                    "\nrollouts: {} GPU rollouts vs the f64 path; {} compared, {} excluded as sensitive (their f64 \
                     statistics move by more than the tolerance when only the finite-difference step of the \
                     derivative of ∇s along q̇ changes), \
                     {} diverged-flag mismatches",
                    r.rollouts, r.compared, r.excluded_sensitive, r.diverged_mismatches
                );
                println!(
                    "tolerance |GPU − f64| ≤ {:.0e}·|f64| + {:.0e}",
                    crate::validate::ROLLOUT_REL,
                    crate::validate::ROLLOUT_ABS
                );
                for q in &r.quantities {
                    println!(
                        "{:<10} err/tol {:>8.3}  max relative {:>10.3e}  {}",
                        q.quantity,
                        q.max_ratio,
                        q.max_rel,
                        if q.max_ratio <= 1.0 { "pass" } else { "FAIL" }
                    );
                }
                println!("rollouts: {}", if r.pass { "PASS" } else { "FAIL" });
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
