//! Host side of `shaders/reduce.wgsl`: the reductions of a sweep chunk on the device (min and argmin, max,
//! valid and non-finite counts, the exact sum, the count of cells ≤ 1.2·min), run after the sweep kernel in the
//! same submission, so that the host reads [`RED_REC`] words per statistic and chunk instead of every cell. The
//! reduction kernel is appended to `shaders/sweep.wgsl` (it reads that kernel's output buffer); this file sizes
//! its buffers, binds them, records its three passes and reads its records into [`ChunkStat`]s.

use anyhow::Context;
use bytemuck::{Pod, Zeroable};
use wgpu::util::DeviceExt;

use super::Gpu;
use crate::spec::{ChunkStat, SUM_HALVES};

/// The WGSL of the reductions (appended to the sweep kernel by [`super::sweep::specialise`]).
pub const SHADER: &str = include_str!("../../shaders/reduce.wgsl");
/// Cells per workgroup of the first pass and of the count within 1.2·min (`RED_BLOCK` in the WGSL): 2¹⁵, so that
/// a block's digit columns (one row per invocation, [`super::SWEEP_WORKGROUP`] rows of RED_BLOCK / WG values' 16-bit
/// pieces, at most one piece per value and digit) stay near 2¹⁶ · RED_BLOCK = 2³¹, below 2³². Larger blocks mean
/// fewer workgroups, and lavapipe pays a fixed price per workgroup: 2¹⁵ against 2¹⁴ took the first pass of a
/// 2048² paper sweep from 45 to 31 ms here.
pub const RED_BLOCK: u32 = 32768;
/// Words per record (`RED_REC`): min, argmin, max, valid, non-finite, within, negative, the sum's digits.
pub const RED_REC: u32 = 32;
/// The constants the reduction shares with the WGSL header.
pub const WGSL_CONSTANTS: [super::WgslConst; 4] = [
    ("RED_BLOCK", RED_BLOCK),
    ("RED_REC", RED_REC),
    ("SUM_HALVES", SUM_HALVES as u32),
    ("SUM_ROWS", SUM_HALVES as u32 * super::SWEEP_WORKGROUP),
];
/// The entry points, in the order they run.
pub const ENTRIES: [&str; 3] = ["reduce_blocks", "reduce_totals", "reduce_within"];

/// Keep in sync with `struct Red` in shaders/reduce.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct GpuRedParams {
    pub cells: u32,
    pub points: u32,
    pub blocks: u32,
    pub inf_bits: u32,
    /// 1: the output holds the compacted columns of the cells of 𝒜 ([`super::compact`]).
    pub compacted: u32,
    pub _pad0: u32,
    pub _pad1: u32,
    pub _pad2: u32,
}

/// The reduction buffers of one chunk slot.
pub struct RedSlot {
    params: wgpu::Buffer,
    _blocks: wgpu::Buffer,
    totals: wgpu::Buffer,
    /// Where the totals are read from: `totals` itself on unified memory, else a copy.
    staging: Option<wgpu::Buffer>,
    binds: Vec<wgpu::BindGroup>,
    /// The compaction's indirect dispatches (the reductions' at [`super::compact::RED_ARGS_AT`]).
    args: wgpu::Buffer,
    /// Whether the chunk recorded last is compacted (its passes then dispatch one workgroup per block of listed
    /// cells, from `args`, instead of one per block of the chunk).
    compacted: bool,
    stats: usize,
    points: u32,
    cells: u32,
}

fn bind(
    gpu: &Gpu,
    pipeline: &wgpu::ComputePipeline,
    entries: &[(u32, &wgpu::Buffer)],
) -> anyhow::Result<wgpu::BindGroup> {
    let entries: Vec<wgpu::BindGroupEntry> = entries
        .iter()
        .map(|(binding, b)| wgpu::BindGroupEntry {
            binding: *binding,
            resource: b.as_entire_binding(),
        })
        .collect();
    gpu.checked("binding the reduction buffers", || {
        gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("sweep reductions"),
            layout: &pipeline.get_bind_group_layout(0),
            entries: &entries,
        })
    })
}

impl RedSlot {
    /// Buffers for chunks of up to `max_chunk` cells with `points` force points, reading the sweep's `out` and
    /// the compaction's `counts` and `list` ([`super::compact::CompactSlot::lists`]).
    pub fn new(
        gpu: &Gpu,
        pipelines: &[wgpu::ComputePipeline],
        (out, counts, list, args): (&wgpu::Buffer, &wgpu::Buffer, &wgpu::Buffer, &wgpu::Buffer),
        max_chunk: usize,
        points: usize,
    ) -> anyhow::Result<RedSlot> {
        let dev = &gpu.device;
        let stats = 10 * points;
        let blocks_max = max_chunk.div_ceil(RED_BLOCK as usize);
        let params = dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("reduction params"),
            contents: bytemuck::bytes_of(&GpuRedParams::zeroed()),
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        });
        let blocks = dev.create_buffer(&wgpu::BufferDescriptor {
            label: Some("reduction blocks"),
            size: (blocks_max * stats * RED_REC as usize * 4) as u64,
            usage: wgpu::BufferUsages::STORAGE,
            mapped_at_creation: false,
        });
        let totals_size = (stats * RED_REC as usize * 4) as u64;
        let totals = dev.create_buffer(&wgpu::BufferDescriptor {
            label: Some("reduction totals"),
            size: totals_size,
            usage: wgpu::BufferUsages::COPY_DST
                | if gpu.unified_memory {
                    wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::MAP_READ
                } else {
                    wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC
                },
            mapped_at_creation: false,
        });
        let staging = (!gpu.unified_memory).then(|| {
            dev.create_buffer(&wgpu::BufferDescriptor {
                label: Some("reduction staging"),
                size: totals_size,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        });
        let binds = vec![
            bind(
                gpu,
                &pipelines[0],
                &[(2, out), (3, &params), (4, &blocks), (7, counts), (8, list)],
            )?,
            bind(
                gpu,
                &pipelines[1],
                &[(3, &params), (4, &blocks), (5, &totals), (7, counts)],
            )?,
            bind(
                gpu,
                &pipelines[2],
                &[
                    (2, out),
                    (3, &params),
                    (4, &blocks),
                    (5, &totals),
                    (7, counts),
                ],
            )?,
        ];
        Ok(RedSlot {
            params,
            _blocks: blocks,
            totals,
            staging,
            binds,
            args: args.clone(),
            compacted: false,
            stats,
            points: points as u32,
            cells: 0,
        })
    }

    /// Records the passes over a chunk of `cells` cells into `enc` (after the sweep's pass), and the copy of the
    /// totals to where they are read; the count of cells ≤ 1.2·min only with `within` (a chunk that is the whole
    /// grid: otherwise its own minimum is not the one that counts, and [`RedSlot::recount`] counts later);
    /// `compacted`: the chunk's output holds the compacted columns of its cells of 𝒜.
    pub fn record(
        &mut self,
        gpu: &Gpu,
        pipelines: &[wgpu::ComputePipeline],
        enc: &mut wgpu::CommandEncoder,
        (cells, within, compacted): (usize, bool, bool),
    ) {
        let blocks = (cells as u32).div_ceil(RED_BLOCK);
        let p = GpuRedParams {
            cells: cells as u32,
            points: self.points,
            blocks,
            inf_bits: f32::INFINITY.to_bits(),
            compacted: compacted as u32,
            ..GpuRedParams::zeroed()
        };
        self.cells = cells as u32;
        self.compacted = compacted;
        gpu.queue
            .write_buffer(&self.params, 0, bytemuck::bytes_of(&p));
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("sweep reductions"),
                timestamp_writes: None,
            });
            let stats = self.stats as u32;
            let passes = if within { 3 } else { 2 };
            for (k, groups) in [(blocks, stats), (1, stats), (blocks, stats)]
                .into_iter()
                .enumerate()
                .take(passes)
            {
                pass.set_pipeline(&pipelines[k]);
                pass.set_bind_group(0, &self.binds[k], &[]);
                self.dispatch_blocks(&mut pass, k != 1, groups);
            }
        }
        if let Some(staging) = &self.staging {
            enc.copy_buffer_to_buffer(&self.totals, 0, staging, 0, staging.size());
        }
    }

    /// Dispatches `groups` (blocks × statistics) of a pass over blocks, or, for a compacted chunk, only the
    /// blocks that hold listed cells (the count the compaction's scan left in `args`: on a CPU adapter an empty
    /// workgroup costs about as much as a full one's barriers). `per_block`: false for the totals' pass.
    fn dispatch_blocks(&self, pass: &mut wgpu::ComputePass, per_block: bool, groups: (u32, u32)) {
        if per_block && self.compacted {
            pass.dispatch_workgroups_indirect(&self.args, super::compact::RED_ARGS_AT);
        } else {
            pass.dispatch_workgroups(groups.0, groups.1, 1);
        }
    }

    /// Counts again, on the device, the cells of the chunk still held in this slot with value ≤ 1.2·`mins[s]`
    /// for every statistic s (the last pass alone, against the whole sweep's minima).
    pub fn recount(
        &self,
        gpu: &Gpu,
        pipelines: &[wgpu::ComputePipeline],
        mins: &[f32],
    ) -> anyhow::Result<Vec<u64>> {
        anyhow::ensure!(mins.len() == self.stats, "one minimum per statistic");
        let mut words = vec![0u32; self.stats * RED_REC as usize];
        for (r, m) in words.chunks_exact_mut(RED_REC as usize).zip(mins) {
            r[0] = m.to_bits();
        }
        gpu.queue
            .write_buffer(&self.totals, 0, bytemuck::cast_slice(&words));
        let mut enc = gpu
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("sweep recount"),
            });
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("sweep recount"),
                timestamp_writes: None,
            });
            pass.set_pipeline(&pipelines[2]);
            pass.set_bind_group(0, &self.binds[2], &[]);
            let groups = (self.cells.div_ceil(RED_BLOCK), self.stats as u32);
            self.dispatch_blocks(&mut pass, true, groups);
        }
        if let Some(staging) = &self.staging {
            enc.copy_buffer_to_buffer(&self.totals, 0, staging, 0, staging.size());
        }
        let index = gpu.queue.submit([enc.finish()]);
        Ok(self.read(gpu, index)?.iter().map(|c| c.within).collect())
    }

    /// Waits for `index` and reads the statistics of the chunk, in the order of `SweepResult::stat`.
    pub fn read(&self, gpu: &Gpu, index: wgpu::SubmissionIndex) -> anyhow::Result<Vec<ChunkStat>> {
        let buf = self.staging.as_ref().unwrap_or(&self.totals);
        let slice = buf.slice(..);
        gpu.map_read(&slice, index, "sweep reductions")?;
        let stats = {
            let view = slice
                .get_mapped_range()
                .context("reading the sweep reductions")?;
            let words: &[u32] = bytemuck::cast_slice(&view);
            words
                .chunks_exact(RED_REC as usize)
                .map(parse)
                .collect::<Vec<_>>()
        };
        buf.unmap();
        anyhow::ensure!(stats.len() == self.stats, "reduction records");
        Ok(stats)
    }
}

/// One record of the totals.
fn parse(r: &[u32]) -> ChunkStat {
    let mut sum = [0u32; SUM_HALVES];
    sum.copy_from_slice(&r[7..7 + SUM_HALVES]);
    ChunkStat {
        min: f32::from_bits(r[0]),
        argmin: (r[1] != u32::MAX).then_some(r[1]),
        max: f32::from_bits(r[2]),
        valid: r[3] as u64,
        nonfinite: r[4] as u64,
        within: r[5] as u64,
        negative: r[6] as u64,
        sum,
    }
}
