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
        if self.json {
            println!("{}", serde_json::to_string_pretty(&rep)?);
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
            println!("{}", if rep.pass { "PASS" } else { "FAIL" });
        }
        if !rep.pass {
            anyhow::bail!("validation failed (see the table above)");
        }
        Ok(())
    }
}
