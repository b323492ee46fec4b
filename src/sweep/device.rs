//! The per-chunk work of the sweep driver: the running statistics of [`reduce`], fed either from the device's
//! statistics of each chunk ([`ChunkEngine::chunk_stats`], O(1) words per statistic; the fields are read only
//! when a sink writes them or when candidates of `cells_within_1_2_min` lie in the chunk) or, for an engine that
//! does not reduce, from the chunk's values as before. Both give the same statistics, bit for bit.

use std::time::Instant;

use super::reduce::{self, Stat};
use super::{ChunkSink, PartialResult};
use crate::spec::{ChunkEngine, Layout, SweepSpec};

/// How `cells_within_1_2_min` is counted on an engine that reduces on the device.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Within {
    /// One chunk holds every cell: the device's count against its own minimum.
    Device,
    /// Every chunk stays on the device (no sink reads them, at most one chunk per slot): counted again there
    /// against the whole sweep's minima once they are known.
    Recount,
    /// Candidates kept on the host from the values of the chunks near the minimum (shards, field files, sweeps
    /// of more chunks than slots).
    Candidates,
}

/// The running reduction of a sweep (or a range of its cells) and its timers.
pub(super) struct Reduction<'a, 'b> {
    spec: &'a SweepSpec,
    lay: Layout,
    stats: Vec<Stat>,
    sinks: &'a mut [&'b mut dyn ChunkSink],
    budget: usize,
    overflow: bool,
    mode: Within,
    /// Slots held for [`Within::Recount`].
    held: Vec<usize>,
    within: Option<Vec<u64>>,
    host_s: f64,
    device_s: f64,
}

impl<'a, 'b> Reduction<'a, 'b> {
    pub(super) fn new(
        spec: &'a SweepSpec,
        lay: Layout,
        sinks: &'a mut [&'b mut dyn ChunkSink],
        budget: usize,
        mode: Within,
    ) -> Self {
        Reduction {
            spec,
            lay,
            stats: reduce::new_stats(spec.points.len()),
            sinks,
            budget,
            overflow: false,
            mode,
            held: Vec::new(),
            within: None,
            host_s: 0.0,
            device_s: 0.0,
        }
    }

    /// Drops the candidates once they exceed the budget (a counting pass follows).
    fn check_budget(&mut self) {
        self.overflow = self.overflow || reduce::candidates(&self.stats) > self.budget;
        if self.overflow {
            reduce::drop_candidates(&mut self.stats);
        }
    }

    /// A chunk reduced on the host from its values.
    pub(super) fn host_chunk(
        &mut self,
        engine: &mut dyn ChunkEngine,
        slot: usize,
        start: u64,
        n: usize,
    ) -> anyhow::Result<()> {
        self.read_chunk(engine, slot, (start, n), |red, data| {
            reduce::reduce_chunk(&mut red.stats, red.spec, &red.lay, start, n, data);
            red.check_budget();
        })
    }

    /// Waits for the chunk in `slot` and reads its values: `host` does this reduction's part, then the field
    /// sinks write them; the time inside counts as the host's, the rest as the device's.
    fn read_chunk(
        &mut self,
        engine: &mut dyn ChunkEngine,
        slot: usize,
        (start, n): (u64, usize),
        mut host: impl FnMut(&mut Self, &[f32]),
    ) -> anyhow::Result<()> {
        let t = Instant::now();
        let mut inside = 0.0;
        engine.finish(slot, &mut |data| {
            let t1 = Instant::now();
            host(self, data);
            for sink in self.sinks.iter_mut() {
                sink.chunk(self.spec, start, n, data)?;
            }
            inside += t1.elapsed().as_secs_f64();
            Ok(())
        })?;
        let inside = inside + engine.take_host_s();
        self.host_s += inside;
        self.device_s += t.elapsed().as_secs_f64() - inside;
        Ok(())
    }

    /// A chunk reduced on the device: its statistics folded in, its values read only where needed.
    pub(super) fn device_chunk(
        &mut self,
        engine: &mut dyn ChunkEngine,
        slot: usize,
        start: u64,
        n: usize,
    ) -> anyhow::Result<()> {
        let t = Instant::now();
        let chunk = engine.chunk_stats(slot)?;
        let t1 = Instant::now();
        self.device_s += (t1 - t).as_secs_f64();
        let wanted = reduce::absorb_device(&mut self.stats, start, &chunk)?;
        let cands = self.mode == Within::Candidates && !self.overflow && wanted.iter().any(|&w| w);
        if self.mode == Within::Device {
            self.within = Some(chunk.iter().map(|c| c.within).collect());
        }
        self.host_s += t1.elapsed().as_secs_f64();
        if self.mode == Within::Recount {
            self.held.push(slot);
            return Ok(());
        }
        if !cands && self.sinks.is_empty() {
            engine.release(slot);
            return Ok(());
        }
        self.read_chunk(engine, slot, (start, n), |red, data| {
            if cands {
                for i in (0..wanted.len()).filter(|&i| wanted[i]) {
                    reduce::extend_candidates(&mut red.stats, i, &red.lay, n, data);
                }
                red.check_budget();
            }
        })
    }

    /// [`Within::Recount`]: counts the held chunks against the final minima and frees their slots.
    pub(super) fn recount(&mut self, engine: &mut dyn ChunkEngine) -> anyhow::Result<()> {
        if self.mode != Within::Recount {
            return Ok(());
        }
        let t = Instant::now();
        let mins: Vec<f32> = self.stats.iter().map(|s| s.min).collect();
        let mut counts = vec![0u64; mins.len()];
        for slot in std::mem::take(&mut self.held) {
            let c = engine.count_within(slot, &mins)?;
            engine.release(slot);
            counts.iter_mut().zip(c).for_each(|(a, b)| *a += b);
        }
        self.within = Some(counts);
        self.device_s += t.elapsed().as_secs_f64();
        Ok(())
    }

    /// The statistics (with the configurations at the minima), with the run's elapsed time and the time spent in the engine's `submit` (counted as the
    /// device's: lavapipe runs the commands inside the submission, a GPU takes them in microseconds).
    pub(super) fn finish(mut self, elapsed_s: f64, submit_s: f64) -> PartialResult {
        // once per sweep, not per chunk: the configurations at the minima
        reduce::solve_minima(&mut self.stats, self.spec);
        PartialResult {
            stats: self.stats,
            overflow: self.overflow,
            elapsed_s,
            within: self.within,
            host_busy_s: self.host_s,
            device_s: self.device_s + submit_s,
        }
    }
}
