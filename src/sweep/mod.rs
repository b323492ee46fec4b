//! The sweep driver shared by `forcesweep sweep`, `paper`, `validate` and `bench`: a grid over the redundant
//! space is cut into chunks, each chunk is computed by a [`ChunkEngine`] (the WGSL kernel of
//! [`crate::gpu::sweep`], or the f64 reference of [`mod@reference`]) into one field-major f32 block, and the block is
//! streamed into the exact reductions of [`reduce`] and into [`ChunkSink`]s (the `.npy` writers of [`fields`]).
//! Memory stays bounded by the chunk size whatever the grid size. The driver never names the GPU: whoever calls
//! it picks the engine.
//!
//! Field layout of a chunk: see [`Layout`]; `data[f·cells + c]`. Outside 𝒜 every field but `valid` is NaN;
//! where J is singular ψ and ψ_F are +∞. What `summary.json` holds is typed once in [`summary`].

use std::ops::Range;
use std::time::Instant;

use anyhow::{bail, Context};
use indicatif::ProgressBar;

pub mod budget;
pub mod config;
mod device;
pub mod exact;
pub mod fields;
pub mod manifold;
pub mod reduce;
pub mod reference;
pub mod shard;
pub mod summary;

pub use crate::spec::{ChunkEngine, Layout, SweepSpec, MEASURES};
pub use config::{SweepConfig, SweepJob};
pub use fields::{FieldSelection, MemoryFields, NpyFields};
pub use reduce::{Stat, StatPartial, SweepResult};
pub use reference::cpu_cell;
pub use summary::{results_json, PointJson, StatJson, SweepRun, SweepSummary};

/// Candidate values kept for `cells_within_1_2_min` before falling back to a counting pass (floats, all
/// statistics together): 64 Mi floats, 256 MiB.
pub const CANDIDATE_BUDGET: usize = 64 << 20;

/// Streaming consumer of chunks (the `.npy` writers; a sink's error stops the sweep).
pub trait ChunkSink {
    fn chunk(
        &mut self,
        spec: &SweepSpec,
        start: u64,
        cells: usize,
        data: &[f32],
    ) -> anyhow::Result<()>;

    /// Whether the sink reads the auxiliary fields (valid masks, solved joints); a sink that only watches the
    /// chunks go by (e.g. to stop the sweep on Ctrl-C) may say no and run beside an engine without them.
    fn needs_aux(&self) -> bool {
        true
    }
}

/// The sweep's progress: a bar on a terminal, plain lines every few seconds otherwise ([`progress::bar`]).
fn progress(total: u64, show: bool, msg: &str) -> ProgressBar {
    crate::util::progress::bar(total, msg, "cells", show)
}

/// How a chunk in flight is read: `(engine, slot, start, cells)`.
type ReadChunk<'a> = dyn FnMut(&mut dyn ChunkEngine, usize, u64, usize) -> anyhow::Result<()> + 'a;

/// Hands every chunk's fields to `f` (for [`for_each_chunk`]).
fn with_fields<'a>(
    mut f: impl FnMut(u64, usize, &[f32]) -> anyhow::Result<()> + 'a,
) -> impl FnMut(&mut dyn ChunkEngine, usize, u64, usize) -> anyhow::Result<()> + 'a {
    move |engine, slot, start, cells| engine.finish(slot, &mut |data| f(start, cells, data))
}

/// Calls `read` for every chunk of the grid in order. With two or more slots the next chunks are submitted
/// before the current one is read, so that the device computes while the host reduces and writes. Returns the
/// time spent in the engine's `submit` (s): encoding and handing over the commands, and on a CPU adapter
/// (lavapipe runs the commands inside the submission) the device's work itself.
fn for_each_chunk(
    spec: &SweepSpec,
    cells: &Range<u64>,
    engine: &mut dyn ChunkEngine,
    bar: &ProgressBar,
    read: &mut ReadChunk,
) -> anyhow::Result<f64> {
    let chunk = engine.max_chunk() as u64;
    // the chunks are computed, not listed: a grid of 10¹⁸ cells needs no table of its chunks
    let count = (cells.end - cells.start).div_ceil(chunk);
    let at = |i: u64| {
        let start = cells.start + i * chunk;
        (start, chunk.min(cells.end - start) as usize)
    };
    let slots = engine.slots().max(1) as u64;
    // keep up to `slots` chunks in flight: chunk i is read only after chunks i + 1 … i + slots − 1 are submitted
    let mut submitted = 0;
    let mut submit_s = 0.0;
    for i in 0..count {
        let t = Instant::now();
        while submitted < count && submitted < i + slots {
            let (start, cells) = at(submitted);
            engine.submit((submitted % slots) as usize, spec, start, cells);
            submitted += 1;
        }
        submit_s += t.elapsed().as_secs_f64();
        let ch = at(i);
        read(engine, (i % slots) as usize, ch.0, ch.1)
            .with_context(|| format!("cells {}..{}", ch.0, ch.0 + ch.1 as u64))?;
        bar.inc(ch.1 as u64);
    }
    Ok(submit_s)
}

/// Runs a sweep: computes every chunk, reduces it, and hands it to `sinks`.
pub fn run(
    spec: &SweepSpec,
    engine: &mut dyn ChunkEngine,
    sinks: &mut [&mut dyn ChunkSink],
    show_progress: bool,
) -> anyhow::Result<SweepResult> {
    run_with_budget(spec, engine, sinks, show_progress, CANDIDATE_BUDGET)
}

/// [`run`] with an explicit candidate budget (floats) for `cells_within_1_2_min`; past it, a second pass counts.
pub fn run_with_budget(
    spec: &SweepSpec,
    engine: &mut dyn ChunkEngine,
    sinks: &mut [&mut dyn ChunkSink],
    show_progress: bool,
    budget: usize,
) -> anyhow::Result<SweepResult> {
    let all = 0..spec.cells() as u64;
    let part = reduce_range(spec, &all, engine, sinks, show_progress, budget, false)?;
    let mut stats = part.stats;
    let counts = if part.overflow {
        Some(count_pass(spec, engine, &stats, show_progress)?)
    } else {
        part.within
    };
    let passes = if part.overflow { 2 } else { 1 };
    reduce::finish_within(&mut stats, counts);
    Ok(SweepResult {
        stats,
        points: spec.points.len(),
        elapsed_s: part.elapsed_s,
        passes,
        host_busy_s: part.host_busy_s,
        device_s: part.device_s,
    })
}

/// The statistics of a range of a grid's cells, before `cells_within_1_2_min` is counted.
#[derive(Debug, Clone)]
pub struct PartialResult {
    pub stats: Vec<Stat>,
    /// The candidates exceeded the budget and were dropped.
    pub overflow: bool,
    pub elapsed_s: f64,
    /// The device's counts of cells ≤ 1.2·min, where one chunk held every cell and no candidates were kept.
    pub within: Option<Vec<u64>>,
    /// Host time on per-chunk work (submitting, reductions, copies, writes; not waiting), and time waiting for
    /// the device's results (s).
    pub host_busy_s: f64,
    pub device_s: f64,
}

/// Computes the cells `cells` of the grid (flat C-order indices), reduces them and hands them to `sinks`; the
/// candidate values of `cells_within_1_2_min` are kept up to `budget` floats (then dropped: `overflow`).
pub fn reduce_cells(
    spec: &SweepSpec,
    cells: &Range<u64>,
    engine: &mut dyn ChunkEngine,
    sinks: &mut [&mut dyn ChunkSink],
    show_progress: bool,
    budget: usize,
) -> anyhow::Result<PartialResult> {
    reduce_range(spec, cells, engine, sinks, show_progress, budget, true)
}

/// [`reduce_cells`]; without `keep` (an unsplit sweep) an engine that reduces on the device counts the cells
/// ≤ 1.2·min itself where it can ([`device::Within`]), and no candidates are kept.
fn reduce_range(
    spec: &SweepSpec,
    cells: &Range<u64>,
    engine: &mut dyn ChunkEngine,
    sinks: &mut [&mut dyn ChunkSink],
    show_progress: bool,
    budget: usize,
    keep: bool,
) -> anyhow::Result<PartialResult> {
    spec.validate()?;
    let t0 = Instant::now();
    let lay = engine.layout();
    if sinks.iter().any(|s| s.needs_aux()) && !lay.aux {
        bail!("writing fields needs the auxiliary fields (valid masks, solved joints)");
    }
    let chunks = (cells.end - cells.start).div_ceil(engine.max_chunk() as u64);
    let device = engine.reduces();
    let mode = if keep {
        device::Within::Candidates
    } else if chunks <= 1 {
        device::Within::Device
    } else if sinks.is_empty() && chunks <= engine.slots() as u64 {
        device::Within::Recount
    } else {
        device::Within::Candidates
    };
    let mut red = device::Reduction::new(spec, lay, sinks, budget, mode);
    let bar = progress(cells.end - cells.start, show_progress, "sweep");
    let submit_s = for_each_chunk(spec, cells, engine, &bar, &mut |e, slot, start, n| {
        if device {
            red.device_chunk(e, slot, start, n)
        } else {
            red.host_chunk(e, slot, start, n)
        }
    })?;
    bar.finish_and_clear();
    if device {
        red.recount(engine)?;
    }
    Ok(red.finish(t0.elapsed().as_secs_f64(), submit_s))
}

/// The second pass: counts the cells ≤ 1.2·min against the final minima.
fn count_pass(
    spec: &SweepSpec,
    engine: &mut dyn ChunkEngine,
    stats: &[Stat],
    show_progress: bool,
) -> anyhow::Result<Vec<u64>> {
    let lay = engine.layout();
    let mut counts = vec![0u64; stats.len()];
    let thresholds = reduce::thresholds(stats);
    let bar = progress(spec.cells() as u64, show_progress, "count ≤ 1.2·min");
    let all = 0..spec.cells() as u64;
    let mut read = with_fields(|_, cells, data| {
        reduce::count_chunk(&mut counts, &thresholds, &lay, cells, data);
        Ok(())
    });
    for_each_chunk(spec, &all, engine, &bar, &mut read)?;
    drop(read);
    bar.finish_and_clear();
    Ok(counts)
}

/// One field of a sweep (branch `b`, point `p`, measure `m`) collected into memory in C order — for maps drawn
/// beside other results (e.g. the s map under a simulated path). Needs the engine's layout to hold the field.
pub fn collect_field(
    spec: &SweepSpec,
    engine: &mut dyn ChunkEngine,
    b: usize,
    p: usize,
    m: usize,
) -> anyhow::Result<Vec<f32>> {
    spec.validate()?;
    let lay = engine.layout();
    let mut out = vec![f32::NAN; spec.cells()];
    let mut read = with_fields(|start, cells, data| {
        out[start as usize..start as usize + cells]
            .copy_from_slice(&data[lay.measure(b, p, m) * cells..][..cells]);
        Ok(())
    });
    for_each_chunk(
        spec,
        &(0..spec.cells() as u64),
        engine,
        &ProgressBar::hidden(),
        &mut read,
    )?;
    drop(read);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The f64 engine reporting no auxiliary fields, as the GPU kernel does when no field is written.
    struct NoAux(reference::Reference);

    impl ChunkEngine for NoAux {
        fn layout(&self) -> Layout {
            Layout {
                aux: false,
                ..self.0.layout()
            }
        }
        fn max_chunk(&self) -> usize {
            50
        }
        fn slots(&self) -> usize {
            1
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

    struct Watch {
        chunks: usize,
        aux: bool,
    }

    impl ChunkSink for Watch {
        fn chunk(&mut self, _: &SweepSpec, _: u64, _: usize, _: &[f32]) -> anyhow::Result<()> {
            self.chunks += 1;
            Ok(())
        }
        fn needs_aux(&self) -> bool {
            self.aux
        }
    }

    /// A sink that reads no auxiliary field runs beside an engine without them and sees every chunk; one that
    /// reads them is refused there.
    #[test]
    fn sinks_without_aux_run_beside_engines_without_aux() {
        let job = SweepConfig {
            target: Some([0.0, 2.2]),
            at: vec!["2:1.0".into()],
            grid: Some(config::GridCounts::One(12)),
            ..SweepConfig::default()
        }
        .resolve()
        .unwrap();
        let mut engine = NoAux(reference::Reference::new(&job.spec));
        let mut watch = Watch {
            chunks: 0,
            aux: false,
        };
        run(&job.spec, &mut engine, &mut [&mut watch], false).unwrap();
        assert_eq!(watch.chunks, 3, "144 cells in chunks of 50");
        watch.aux = true;
        let e = run(&job.spec, &mut engine, &mut [&mut watch], false).unwrap_err();
        assert!(e.to_string().contains("auxiliary fields"), "{e}");
    }
}
