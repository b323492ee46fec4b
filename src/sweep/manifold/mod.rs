//! The sweep driver of a spatial arm's self-motion manifold (`crate::spec::manifold` says what it computes): the
//! samples (cell, seed) are cut into chunks, each chunk is computed by a [`ManifoldEngine`] (the WGSL kernel, or
//! the f64 twin of [`mod@reference`]), and the chunks are reduced in sample order into the statistics of
//! `summary.json` and handed to [`SampleSink`]s (the `.npy` writers of [`fields`]). Like the planar driver it
//! never names the GPU: whoever calls it picks the engine (`crate::store::manifold_engine`).
//!
//! - [`coverage`]: the default coverage (which joints are free, the grid, the seeds) and its record;
//! - [`config`]: `ManifoldConfig`, the flags and `config.toml` of a spatial sweep, resolved into a
//!   [`config::ManifoldJob`];
//! - [`summary`]: the typed `summary.json`, with the minima's configurations refined in f64.
//!
//! **Statistics**, per force point and measure over the samples in 𝒜: min with the flat sample index of its
//! first occurrence (ties go to the smallest index) and the engine's q there, max, the exact sum of the f32
//! values ([`ExactSum`]: the mean does not depend on the chunk size), the counts per status, and per cell the
//! least value over its seeds (held: cells × points × 5 floats), from which `cells_within_1_2_min` (cells whose
//! least value v satisfies v ≤ 1.2·min, compared as `(v as f64) <= 1.2 * (min as f64)`) and the pictures'
//! min-projections come.
//!
//! **What it shares with the planar driver, and why it is a driver of its own.** It shares the exact sum of the
//! mean ([`ExactSum`]), the measures' order ([`MEASURES`]), the arm seam (`crate::model::load_spatial`), the
//! atomic output directory and the provenance of `run.json`. It differs where the redundant space does: a
//! planar arm's 𝒜 is a grid of cells closed in closed form (two branches, one configuration per cell and
//! branch, every cell's fate known before any is evaluated, so the statistics reduce on the device in any order);
//! a chain's is found by Newton from several seeds per cell (a sample can fail to converge, leave the limits or
//! land on another component; a cell keeps its least value over seeds), so its samples carry a status, its
//! fields have a seed axis, and its minima are refined on the manifold in f64 afterwards. Its summary, fields and
//! pictures follow from those differences, not from a copy of the planar ones.

use std::time::Instant;

use crate::spec::manifold::{ManifoldChunk, ManifoldEngine, ManifoldSpec, STATUS_VALID};
use crate::spec::MEASURES;

use super::exact::ExactSum;

pub mod config;
pub mod coverage;
pub mod fields;
pub mod polish;
pub mod reference;
pub mod summary;

/// Streaming consumer of computed chunks (a sink's error stops the sweep).
pub trait SampleSink {
    fn chunk(&mut self, spec: &ManifoldSpec, chunk: &ManifoldChunk) -> anyhow::Result<()>;
}

/// One statistic of one force point and measure.
#[derive(Debug, Clone)]
pub struct Stat {
    pub min: f32,
    /// Flat sample index of the minimum (the smallest where tied); `None` while no sample is in 𝒜.
    pub argmin: Option<u64>,
    /// The engine's configuration at the minimum.
    pub q_at_min: Vec<f32>,
    pub max: f32,
    pub sum: ExactSum,
    pub valid: u64,
    /// Per cell, the least value over its seeds (NaN where no seed is in 𝒜).
    pub cell_min: Vec<f32>,
    pub cells_within_1_2_min: u64,
}

impl Stat {
    fn new(cells: usize) -> Stat {
        Stat {
            min: f32::INFINITY,
            argmin: None,
            q_at_min: Vec::new(),
            max: f32::NEG_INFINITY,
            sum: ExactSum::default(),
            valid: 0,
            cell_min: vec![f32::NAN; cells],
            cells_within_1_2_min: 0,
        }
    }

    /// Folds value `v` of sample `i` (cell `cell`), in sample order.
    fn add(&mut self, i: u64, cell: usize, v: f32, q: &[f32]) {
        if v < self.min || self.argmin.is_none() {
            self.min = v;
            self.argmin = Some(i);
            self.q_at_min = q.to_vec();
        }
        self.max = self.max.max(v);
        self.sum.add(v);
        self.valid += 1;
        let c = &mut self.cell_min[cell];
        if c.is_nan() || *c > v {
            *c = v;
        }
    }

    /// The mean of the values in 𝒜.
    pub fn mean(&self) -> Option<f64> {
        (self.valid > 0).then(|| self.sum.value() / self.valid as f64)
    }

    fn count_within(&mut self) {
        let min = self.min as f64;
        self.cells_within_1_2_min = self
            .cell_min
            .iter()
            .filter(|&&v| (v as f64) <= 1.2 * min)
            .count() as u64;
    }
}

/// Samples per status ([`crate::spec::manifold`]'s codes: valid, not converged, outside the limits, singular).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Counts {
    pub valid: u64,
    pub not_converged: u64,
    pub outside_limits: u64,
    pub singular: u64,
}

impl Counts {
    fn add(&mut self, status: u8) {
        match status {
            STATUS_VALID => self.valid += 1,
            crate::spec::manifold::STATUS_NOT_CONVERGED => self.not_converged += 1,
            crate::spec::manifold::STATUS_OUTSIDE_LIMITS => self.outside_limits += 1,
            _ => self.singular += 1,
        }
    }
}

/// What a manifold sweep found.
#[derive(Debug, Clone)]
pub struct ManifoldResult {
    /// `stats[p · 5 + m]`: point p, measure m of [`MEASURES`].
    pub stats: Vec<Stat>,
    pub counts: Counts,
    pub elapsed_s: f64,
    /// Samples per chunk.
    pub chunk_samples: usize,
}

impl ManifoldResult {
    pub fn stat(&self, point: usize, measure: usize) -> &Stat {
        &self.stats[point * MEASURES.len() + measure]
    }
}

/// Checks a chunk's sizes against what was asked.
fn check_chunk(
    spec: &ManifoldSpec,
    ch: &ManifoldChunk,
    start: u64,
    count: usize,
) -> anyhow::Result<()> {
    let (n, p) = (spec.arm.n(), spec.points.len());
    anyhow::ensure!(
        ch.start == start
            && ch.status.len() == count
            && ch.q.len() == count * n
            && ch.values.len() == count * p * MEASURES.len(),
        "the engine returned a chunk of the wrong size for samples {start}..{}",
        start + count as u64
    );
    Ok(())
}

/// Folds a chunk into the statistics, in sample order.
fn fold(spec: &ManifoldSpec, ch: &ManifoldChunk, stats: &mut [Stat], counts: &mut Counts) {
    let (n, p, k) = (spec.arm.n(), spec.points.len(), MEASURES.len());
    for (off, &status) in ch.status.iter().enumerate() {
        counts.add(status);
        if status != STATUS_VALID {
            continue;
        }
        let i = ch.start + off as u64;
        let cell = spec.cell_seed(i).0 as usize;
        let q = &ch.q[off * n..][..n];
        for (s, st) in stats.iter_mut().enumerate() {
            let v = ch.values[(off * p + s / k) * k + s % k];
            if v.is_finite() {
                st.add(i, cell, v, q);
            }
        }
    }
}

/// Runs a manifold sweep: computes every chunk, reduces it, and hands it to `sinks`.
pub fn run(
    spec: &ManifoldSpec,
    engine: &mut dyn ManifoldEngine,
    sinks: &mut [&mut dyn SampleSink],
    show_progress: bool,
) -> anyhow::Result<ManifoldResult> {
    let t0 = Instant::now();
    let total = spec.samples();
    let cells = spec.cells() as usize;
    let mut stats: Vec<Stat> = (0..spec.points.len() * MEASURES.len())
        .map(|_| Stat::new(cells))
        .collect();
    let mut counts = Counts::default();
    let chunk = engine.max_chunk().max(1) as u64;
    let bar = crate::util::progress::bar(total, "sweep", "samples", show_progress);
    let mut start = 0;
    while start < total {
        let count = chunk.min(total - start) as usize;
        let ch = engine.run(spec, start, count)?;
        check_chunk(spec, &ch, start, count)?;
        fold(spec, &ch, &mut stats, &mut counts);
        for s in sinks.iter_mut() {
            s.chunk(spec, &ch)?;
        }
        bar.inc(count as u64);
        start += count as u64;
    }
    bar.finish_and_clear();
    for st in &mut stats {
        st.count_within();
    }
    Ok(ManifoldResult {
        stats,
        counts,
        elapsed_s: t0.elapsed().as_secs_f64(),
        chunk_samples: chunk as usize,
    })
}

/// The min-projection of a per-cell field onto free axes `a` < `b`: per (i_a, i_b), the least value over the
/// other axes (NaN where none is finite), row-major `[count_a][count_b]`.
pub fn min_projection(spec: &ManifoldSpec, cell_min: &[f32], a: usize, b: usize) -> Vec<f32> {
    let (na, nb) = (spec.axes[a].count, spec.axes[b].count);
    let mut out = vec![f32::NAN; na * nb];
    for (cell, &v) in cell_min.iter().enumerate() {
        if !v.is_finite() {
            continue;
        }
        let idx = spec.unravel(cell as u64);
        let o = &mut out[idx[a] * nb + idx[b]];
        if o.is_nan() || *o > v {
            *o = v;
        }
    }
    out
}
