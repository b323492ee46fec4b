//! What a sweep computes and how its results are laid out: the [`SweepSpec`] (arm, held target, grid over the
//! free joints, force points, force direction), the field [`Layout`] of a computed chunk, and the
//! [`ChunkEngine`] trait that the WGSL kernel ([`crate::gpu::sweep`]) and the f64 reference
//! ([`crate::sweep::reference`]) implement, so that the sweep driver ([`crate::sweep`]) names neither.

pub mod capability;
pub mod manifold;

use anyhow::bail;
use nalgebra::Vector2;

use crate::cpu::ik::Grid;
use crate::cpu::BodyPoint;
use crate::model::Model;

/// The measures of a sweep, in field order.
pub const MEASURES: [&str; 5] = ["psi_pinv", "psi_dyn", "psi_f_pinv", "psi_f_dyn", "s"];

/// Field layout of a computed chunk (both engines; keep in sync with the header of shaders/sweep.wgsl): first
/// the measures, field (b·points + k)·5 + m for branch b (0 = plus), point k and measure m of [`MEASURES`];
/// then, with `aux`, 10·points + 3b + [valid (1/0), q_{n−1}, q_n].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Layout {
    pub points: usize,
    pub aux: bool,
}

impl Layout {
    pub fn measure(&self, b: usize, p: usize, m: usize) -> usize {
        (b * self.points + p) * MEASURES.len() + m
    }

    /// The `valid` field of branch b (only with `aux`).
    pub fn valid(&self, b: usize) -> usize {
        assert!(self.aux, "the valid mask is an auxiliary field");
        2 * MEASURES.len() * self.points + 3 * b
    }

    /// The solved joint q_{n−1} (j = 0) or q_n (j = 1) of branch b (only with `aux`).
    pub fn q(&self, b: usize, j: usize) -> usize {
        self.valid(b) + 1 + j
    }

    pub fn fields(&self) -> usize {
        2 * MEASURES.len() * self.points + if self.aux { 6 } else { 0 }
    }
}

/// What to sweep.
#[derive(Debug, Clone)]
pub struct SweepSpec {
    pub model: Model,
    pub target: Vector2<f64>,
    pub grid: Grid,
    pub points: Vec<BodyPoint>,
    pub force_dir: Vector2<f64>,
}

impl SweepSpec {
    /// Checks the spec against the arm; errors name the flag.
    pub fn validate(&self) -> anyhow::Result<()> {
        let n = self.model.n();
        if n < 3 {
            bail!("--arm: a sweep of the redundant space needs at least 3 links, the arm has {n}");
        }
        if self.grid.axes.len() != n - 2 {
            bail!(
                "--grid: {} axes given, the {n}-link arm has {} free joints q1…q{}",
                self.grid.axes.len(),
                n - 2,
                n - 2
            );
        }
        for (k, a) in self.grid.axes.iter().enumerate() {
            if a.count == 0 {
                bail!("--grid: axis {} (q{}) has 0 cells", k + 1, k + 1);
            }
            if a.count > u32::MAX as usize {
                bail!(
                    "--grid: axis {} (q{}) has {} cells, more than 2³² − 1",
                    k + 1,
                    k + 1,
                    a.count
                );
            }
            if !(a.lo.is_finite() && a.hi.is_finite()) || a.lo > a.hi {
                bail!(
                    "--range: [{}, {}] for q{} must be finite with LO ≤ HI",
                    a.lo,
                    a.hi,
                    k + 1
                );
            }
        }
        self.grid
            .axes
            .iter()
            .try_fold(1usize, |acc, a| acc.checked_mul(a.count))
            .ok_or_else(|| {
                let counts: Vec<String> =
                    self.grid.axes.iter().map(|a| a.count.to_string()).collect();
                anyhow::anyhow!(
                    "--grid {}: the number of cells ({}) overflows a 64-bit count",
                    counts.join(","),
                    counts.join(" × ")
                )
            })?;
        if !(self.target.x.is_finite() && self.target.y.is_finite()) {
            bail!("--target: not finite");
        }
        let d = self.force_dir;
        if !(d.x.is_finite() && d.y.is_finite()) || d.norm() == 0.0 {
            bail!(
                "--force-dir {},{}: must be a finite non-zero direction",
                d.x,
                d.y
            );
        }
        if self.points.is_empty() {
            bail!("--at: give at least one force point (or --body K)");
        }
        for p in &self.points {
            if p.link >= n
                || !p.dist.is_finite()
                || p.dist < 0.0
                || p.dist > self.model.links[p.link].length
            {
                bail!(
                    "--at {}:{}: not a point of the {n}-link arm",
                    p.link + 1,
                    p.dist
                );
            }
        }
        Ok(())
    }

    pub fn cells(&self) -> usize {
        self.grid.cells()
    }

    /// The full layout (with the auxiliary fields), as the CPU path produces it.
    pub fn layout(&self) -> Layout {
        Layout {
            points: self.points.len(),
            aux: true,
        }
    }
}

/// 16-bit digits of the exact sum a device reduction returns per statistic (320 bits in units of 2⁻¹⁴⁹: room
/// for 2⁴² values of up to 2¹²⁸).
pub const SUM_HALVES: usize = 20;

/// The statistics of one field over one chunk, as an engine that reduces on the device returns them
/// ([`ChunkEngine::chunk_stats`]); the host folds them exactly into its running statistics.
#[derive(Debug, Clone, PartialEq)]
pub struct ChunkStat {
    /// The least finite value (+∞: none) and its cell index within the chunk (ties: the smallest).
    pub min: f32,
    pub argmin: Option<u32>,
    /// The largest finite value (−∞: none).
    pub max: f32,
    pub valid: u64,
    pub nonfinite: u64,
    /// Cells with value ≤ 1.2 · this chunk's `min` (as `(v as f64) <= 1.2 * min as f64`), where the chunk is
    /// the whole grid (0 otherwise: [`ChunkEngine::count_within`] counts against the grid's minima).
    pub within: u64,
    /// Negative finite values (never, for norms; the host refuses them rather than sum them wrongly).
    pub negative: u64,
    /// The exact sum of the finite values in units of 2⁻¹⁴⁹, 16-bit digits, least significant first.
    pub sum: [u32; SUM_HALVES],
}

/// Who computes the chunks of a sweep: the GPU kernel or the f64 reference. A chunk is submitted into one of
/// [`ChunkEngine::slots`] buffer slots and read back with [`ChunkEngine::finish`]; with two or more slots the
/// driver submits the next chunk before reducing the current one, so that the device computes while the host
/// reduces.
pub trait ChunkEngine {
    /// The field layout of the chunks this engine produces.
    fn layout(&self) -> Layout;
    /// Largest number of cells one chunk may hold.
    fn max_chunk(&self) -> usize;
    /// Buffer slots that may be in flight at once (at least 1).
    fn slots(&self) -> usize;
    /// Starts computing cells `start .. start + cells` (flat C-order indices of the grid) in `slot`.
    fn submit(&mut self, slot: usize, spec: &SweepSpec, start: u64, cells: usize);
    /// Waits for the chunk in `slot` and hands its results to `f`, field-major: `data[field · cells + c]` in the
    /// order of [`Layout`].
    fn finish(
        &mut self,
        slot: usize,
        f: &mut dyn FnMut(&[f32]) -> anyhow::Result<()>,
    ) -> anyhow::Result<()>;

    /// Whether [`ChunkEngine::chunk_stats`] reduces chunks on the device.
    fn reduces(&self) -> bool {
        false
    }

    /// Waits for the chunk in `slot` and returns the statistics of every (point, branch, measure), in the order
    /// of `SweepResult::stat`, computed on the device. The slot stays in flight: [`ChunkEngine::finish`] still
    /// reads its fields, [`ChunkEngine::release`] frees it without.
    fn chunk_stats(&mut self, _slot: usize) -> anyhow::Result<Vec<ChunkStat>> {
        bail!("this engine does not reduce on the device")
    }

    /// Counts, for the chunk still held in `slot` after [`ChunkEngine::chunk_stats`], the cells of every
    /// statistic s with value ≤ 1.2·`mins[s]` (as `(v as f64) <= 1.2 * mins[s] as f64`), on the device.
    fn count_within(&mut self, _slot: usize, _mins: &[f32]) -> anyhow::Result<Vec<u64>> {
        bail!("this engine does not reduce on the device")
    }

    /// Frees `slot` after [`ChunkEngine::chunk_stats`] without reading its fields.
    fn release(&mut self, _slot: usize) {}

    /// Host time (s) spent inside [`ChunkEngine::finish`] on the caller's behalf since the last call (a GPU
    /// engine scattering compacted columns to their cells), so that the driver counts it as the host's work,
    /// not as waiting for the device.
    fn take_host_s(&mut self) -> f64 {
        0.0
    }

    /// Computes one chunk in slot 0 and hands it to `f` (for callers that need no overlap).
    fn compute(
        &mut self,
        spec: &SweepSpec,
        start: u64,
        cells: usize,
        f: &mut dyn FnMut(&[f32]) -> anyhow::Result<()>,
    ) -> anyhow::Result<()> {
        self.submit(0, spec, start, cells);
        self.finish(0, f)
    }
}
