//! Host side of `shaders/compact.wgsl`: the sweep evaluates only the cells of 𝒜. A first pass decides membership
//! (the two-link closure alone), a count per block of cells, a prefix sum over the blocks and a scatter compact
//! the cells inside into an ascending list, and the measures pass runs on that list alone (an indirect dispatch
//! sized on the device). With field files it writes every field where the one-pass kernel would (the first pass
//! writes the outside values of the other cells); without, the measures stay in compacted columns and the
//! reductions read those alone. Summaries and fields are the same bytes either way
//! (`tests/gpu_kernels/compacted_sweeps_match.rs`); only the arithmetic (and, without field files, the stores and reads)
//! spent on cells outside 𝒜 goes. This file sizes the compaction's buffers, binds them, records its five passes
//! and reads the list back for the host.

use anyhow::Context;

use super::Gpu;

/// The WGSL of the compaction (appended to the sweep kernel by [`super::sweep::specialise`]).
pub const SHADER: &str = include_str!("../../shaders/compact.wgsl");
/// Most workgroups per dimension of the measures pass's indirect dispatch (`CMP_DIM` in the WGSL; WebGPU's
/// guaranteed minimum).
pub const CMP_DIM: u32 = 65535;
/// The constants the compaction shares with the WGSL header.
pub const WGSL_CONSTANTS: [super::WgslConst; 2] = [("CMP_DIM", CMP_DIM), ("CMP_BLOCK", CMP_BLOCK)];
/// Byte offset in the indirect-dispatch buffer of the reductions' workgroups (blocks of listed cells ×
/// statistics), which the scan writes beside the measures pass's.
pub const RED_ARGS_AT: u64 = 12;
/// Cells per block of the count and scatter passes (one invocation, one word of `counts` each; `CMP_BLOCK`).
pub const CMP_BLOCK: u32 = 64;
/// The entry points, in the order they run.
pub const ENTRIES: [&str; 5] = [
    "compact_mark",
    "compact_count",
    "compact_scan",
    "compact_scatter",
    "compact_measure",
];
/// The bindings each entry point uses (`P` 0, points 1, `out` 2, flags 6, counts 7, list 8, args 9), in the
/// order of [`ENTRIES`].
const BINDINGS: [&[u32]; 5] = [
    &[0, 2, 6],
    &[0, 6, 7],
    &[0, 7, 9],
    &[0, 6, 7, 8],
    &[0, 1, 2, 7, 8],
];

/// The compaction buffers of one chunk slot.
pub struct CompactSlot {
    _flags: wgpu::Buffer,
    counts: wgpu::Buffer,
    list: wgpu::Buffer,
    args: wgpu::Buffer,
    binds: Vec<wgpu::BindGroup>,
}

impl CompactSlot {
    /// Buffers for chunks of up to `max_chunk` cells; `sweep` holds the sweep kernel's parameter, points and
    /// output buffers (bindings 0, 1, 2).
    pub fn new(
        gpu: &Gpu,
        pipelines: &[wgpu::ComputePipeline],
        sweep: [&wgpu::Buffer; 3],
        max_chunk: usize,
    ) -> anyhow::Result<CompactSlot> {
        let dev = &gpu.device;
        let storage = |label, words: usize, extra| {
            dev.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: (words.max(1) * 4) as u64,
                usage: wgpu::BufferUsages::STORAGE | extra,
                mapped_at_creation: false,
            })
        };
        let none = wgpu::BufferUsages::empty();
        let src = wgpu::BufferUsages::COPY_SRC;
        let flags = storage("compaction flags", max_chunk, none);
        let counts = storage(
            "compaction counts",
            max_chunk.div_ceil(CMP_BLOCK as usize) + 1,
            src,
        );
        let list = storage("compaction list", max_chunk, src);
        // words 0..3 the measures pass's workgroups, 3..6 the reductions' (RED_ARGS_AT)
        let args = storage("compaction dispatch", 6, wgpu::BufferUsages::INDIRECT);
        let buffer = |b: u32| match b {
            0..=2 => sweep[b as usize],
            6 => &flags,
            7 => &counts,
            8 => &list,
            _ => &args,
        };
        let binds = pipelines
            .iter()
            .zip(BINDINGS)
            .map(|(pipeline, used)| {
                let entries: Vec<wgpu::BindGroupEntry> = used
                    .iter()
                    .map(|&b| wgpu::BindGroupEntry {
                        binding: b,
                        resource: buffer(b).as_entire_binding(),
                    })
                    .collect();
                gpu.checked("binding the compaction buffers", || {
                    dev.create_bind_group(&wgpu::BindGroupDescriptor {
                        label: Some("sweep compaction"),
                        layout: &pipeline.get_bind_group_layout(0),
                        entries: &entries,
                    })
                })
            })
            .collect::<anyhow::Result<Vec<_>>>()?;
        Ok(CompactSlot {
            _flags: flags,
            counts,
            list,
            args,
            binds,
        })
    }

    /// The buffers of the workgroup prefixes (and the count of cells in 𝒜), of the list of those cells and of the
    /// indirect dispatches, which the reductions of a compacted chunk read (the reductions' workgroups, one per
    /// block of listed cells, at byte [`RED_ARGS_AT`] of the last).
    pub fn lists(&self) -> (&wgpu::Buffer, &wgpu::Buffer, &wgpu::Buffer) {
        (&self.counts, &self.list, &self.args)
    }

    /// The chunk's cells of 𝒜 (indices in the chunk, ascending), once the chunk of `cells` cells recorded last in
    /// this slot has run: read back for the host to scatter compacted columns to their cells.
    pub fn read_list(&self, gpu: &Gpu, cells: usize) -> anyhow::Result<Vec<u32>> {
        let at = cells.div_ceil(CMP_BLOCK as usize) as u64 * 4;
        let size = 4 + cells as u64 * 4;
        let read = gpu.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("compaction list readback"),
            size,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut enc = gpu
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("compaction list"),
            });
        enc.copy_buffer_to_buffer(&self.counts, at, &read, 0, 4);
        enc.copy_buffer_to_buffer(&self.list, 0, &read, 4, size - 4);
        let index = gpu.queue.submit([enc.finish()]);
        let slice = read.slice(..);
        gpu.map_read(&slice, index, "the compaction list")?;
        let list = {
            let view = slice
                .get_mapped_range()
                .context("reading the compaction list")?;
            let words: &[u32] = bytemuck::cast_slice(&view);
            let total = (words[0] as usize).min(cells);
            words[1..1 + total].to_vec()
        };
        read.unmap();
        Ok(list)
    }

    /// Records the five passes over a chunk of `cells` cells into `enc`, in one compute pass (the chunk's
    /// parameters must already be written).
    pub fn record(
        &self,
        gpu: &Gpu,
        pipelines: &[wgpu::ComputePipeline],
        enc: &mut wgpu::CommandEncoder,
        cells: usize,
    ) {
        let max_x = gpu.device.limits().max_compute_workgroups_per_dimension;
        let over = |invocations: u32| {
            let groups = invocations.div_ceil(super::SWEEP_WORKGROUP);
            let gx = groups.min(max_x);
            (gx, groups.div_ceil(gx))
        };
        let per_block = over((cells as u32).div_ceil(CMP_BLOCK));
        let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some("sweep compaction"),
            timestamp_writes: None,
        });
        let dims = [over(cells as u32), per_block, (1, 1), per_block];
        for (k, dims) in dims.into_iter().enumerate() {
            pass.set_pipeline(&pipelines[k]);
            pass.set_bind_group(0, &self.binds[k], &[]);
            pass.dispatch_workgroups(dims.0, dims.1, 1);
        }
        pass.set_pipeline(&pipelines[4]);
        pass.set_bind_group(0, &self.binds[4], &[]);
        pass.dispatch_workgroups_indirect(&self.args, 0);
    }
}
