//! What the tests of the planar sweep's engines share: the GPU kernel with its device reductions hidden, and the
//! README's sweeps as resolved jobs.

use forcesweep::gpu::sweep::SweepKernel;
use forcesweep::spec::{ChunkEngine, Layout};
use forcesweep::sweep::config::GridCounts;
use forcesweep::sweep::{SweepConfig, SweepJob, SweepSpec};

/// The GPU kernel with its device reductions hidden: the driver reads every chunk's fields and reduces them on
/// the host.
pub struct HostReduced<'g>(pub SweepKernel<'g>);

impl ChunkEngine for HostReduced<'_> {
    fn layout(&self) -> Layout {
        self.0.layout()
    }
    fn max_chunk(&self) -> usize {
        self.0.max_chunk()
    }
    fn slots(&self) -> usize {
        self.0.slots()
    }
    fn submit(&mut self, slot: usize, spec: &SweepSpec, start: u64, cells: usize) {
        self.0.submit(slot, spec, start, cells)
    }
    fn finish(
        &mut self,
        slot: usize,
        f: &mut dyn FnMut(&[f32]) -> anyhow::Result<()>,
    ) -> anyhow::Result<()> {
        self.0.finish(slot, f)
    }
}

/// A planar sweep of `arm` holding `target`, force points `at` (or `body` points per link), `grid` cells per axis.
pub fn job(arm: &str, target: [f64; 2], at: &[&str], body: Option<usize>, grid: usize) -> SweepJob {
    SweepConfig {
        arm: Some(arm.into()),
        target: Some(target),
        at: at.iter().map(|s| s.to_string()).collect(),
        body,
        grid: Some(GridCounts::One(grid)),
        ..SweepConfig::default()
    }
    .resolve()
    .unwrap()
}

/// The README's sweeps (the paper case at 512², the 6-link arm at 32⁴, the body sweep of Fig. 10 at 256²) and
/// two force points at 64².
pub fn readme_cases() -> Vec<(&'static str, SweepJob)> {
    vec![
        (
            "paper 512²",
            job("paper", [0.0, 2.2], &["2:1.0"], None, 512),
        ),
        (
            "paper:6 32⁴",
            job("paper:6", [1.0, 3.0], &["3:0.5"], None, 32),
        ),
        ("body 8, 256²", job("paper", [0.0, 2.2], &[], Some(8), 256)),
        (
            "two points 64²",
            job("paper", [0.0, 2.2], &["2:1.0", "3:0.5"], None, 64),
        ),
    ]
}
