//! Host side of `shaders/sweep.wgsl`: the redundant-space sweep kernel (ψ, ψ_F, s over grid cells × branches ×
//! force points). The mathematics lives in [`crate::cpu`]; this file only lays out buffers and dispatches.
//!
//! Keep the `Gpu*` structs in sync with the WGSL structs of the same name (without the prefix) in
//! `shaders/sweep.wgsl`; `tests/structure/gpu_layout.rs` checks sizes and offsets against naga's layouter.

use anyhow::{bail, Context};
use bytemuck::{Pod, Zeroable};
use wgpu::util::DeviceExt;

use super::compact::{self, CompactSlot};
use super::reduce::{self, RedSlot};
use super::Gpu;
use crate::spec::{ChunkEngine, ChunkStat, Layout, SweepSpec};

/// The kernel source, specialised per arm by [`specialise`].
pub const SHADER: &str = include_str!("../../shaders/sweep.wgsl");
/// Most free axes (n − 2) and links the kernel's parameter block holds (`MAX_AXES`, `MAX_LINKS` in the WGSL).
pub const MAX_AXES: usize = 14;
pub const MAX_LINKS: usize = super::MAX_LINKS;
/// Invocations per workgroup (`@workgroup_size(WG)` in the shader).
pub const WORKGROUP: u32 = super::SWEEP_WORKGROUP;
/// Upper bound on one chunk's output buffer, to keep memory bounded on any device.
const MAX_CHUNK_BYTES: u64 = 256 << 20;

/// Keep in sync with `struct Axis` in shaders/sweep.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct GpuAxis {
    pub lo: f32,
    pub step: f32,
    pub hi: f32,
    pub count: u32,
    /// Multi-index of the chunk's first cell along this axis.
    pub start: u32,
    /// `count` as a [`super::udiv::Divisor`]: the kernel unravels cells without a division.
    pub div_magic: u32,
    pub div_sh1: u32,
    pub div_sh2: u32,
}

/// Keep in sync with `struct Link` in shaders/sweep.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct GpuLink {
    pub length: f32,
    pub mass: f32,
    pub com: f32,
    pub inertia: f32,
}

/// Keep in sync with `struct Point` in shaders/sweep.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct GpuPoint {
    pub link: u32,
    pub dist: f32,
    pub _pad0: u32,
    pub _pad1: u32,
}

/// Keep in sync with `struct Params` in shaders/sweep.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct GpuSweepParams {
    pub chunk_cells: u32,
    pub n_points: u32,
    pub payload: f32,
    pub nan_bits: u32,
    pub inf_bits: u32,
    pub write_aux: u32,
    pub tip_target: [f32; 2],
    pub force_dir: [f32; 2],
    /// 1: the measures of the i-th listed cell of 𝒜 go to column i ([`SweepKernel::compaction`]).
    pub compact_out: u32,
    pub _pad2: u32,
    pub axes: [GpuAxis; MAX_AXES],
    pub links: [GpuLink; MAX_LINKS],
}

/// Chunks in flight at once: one computing, one being read back, one being written.
pub const SLOTS: usize = 3;

/// The constants the kernel for `points` force points shares with this file (and its reductions with [`reduce`]).
/// `POINTS` is a constant of the kernel, not a parameter, so that the loop over the points has a compile-time
/// bound and the driver can unroll it: 94 → 78 ms for the measures pass of a 2048² paper sweep under lavapipe
/// (medians of six alternating rounds, timestamp queries), the same bytes.
pub fn wgsl_constants(points: usize) -> Vec<super::WgslConst> {
    let mut c = vec![("MAX_AXES", MAX_AXES as u32), ("POINTS", points as u32)];
    c.extend(reduce::WGSL_CONSTANTS);
    c.extend(compact::WGSL_CONSTANTS);
    c
}

/// The shader text for an n-link arm and `points` force points (the sweep kernel and, after it, the reductions of
/// `shaders/reduce.wgsl` and the compaction of `shaders/compact.wgsl`), with the constants it shares with this
/// file.
pub fn specialise(n: usize, points: usize) -> String {
    super::kernel_source_wg(
        &format!(
            "{SHADER}\n{}\n{}\n{}",
            reduce::SHADER,
            compact::SHADER,
            super::udiv::SHADER
        ),
        n,
        WORKGROUP,
        &wgsl_constants(points),
    )
}

/// The compiled kernel for one arm size plus its buffers, sized for chunks of up to `max_chunk` cells and reused
/// for every chunk of a sweep.
pub struct SweepKernel<'g> {
    gpu: &'g Gpu,
    pipeline: wgpu::ComputePipeline,
    /// The reductions' entry points ([`reduce::ENTRIES`]).
    reductions: Vec<wgpu::ComputePipeline>,
    /// The compaction's entry points ([`compact::ENTRIES`]).
    compaction: Vec<wgpu::ComputePipeline>,
    params: GpuSweepParams,
    /// [`SLOTS`] sets of buffers, so that one chunk computes while earlier ones are read and written.
    slots: Vec<Slot>,
    layout: Layout,
    max_chunk: usize,
    /// Whether chunks are reduced on the device ([`SweepKernel::device_reductions`]).
    device_reduce: bool,
    /// Whether only the cells of 𝒜 are evaluated ([`SweepKernel::compaction`]).
    compact: bool,
    /// A compacted chunk's fields scattered to their cells, for a caller that reads them.
    scattered: Vec<f32>,
    /// Host time spent scattering them since [`ChunkEngine::take_host_s`] was last called.
    scatter_s: f64,
}

/// The buffers of one chunk in flight.
struct Slot {
    params_buf: wgpu::Buffer,
    out_buf: wgpu::Buffer,
    /// Where results are read back from: `out_buf` itself on unified memory, else a copy.
    staging: Option<wgpu::Buffer>,
    bind_group: wgpu::BindGroup,
    red: RedSlot,
    cmp: CompactSlot,
    /// The chunk in flight in this slot.
    pending: Option<Pending>,
}

/// A submitted chunk: the submission computing it, its size, whether its fields were copied for reading, and
/// whether its measures are in compacted columns ([`SweepKernel::compaction`]).
struct Pending {
    index: wgpu::SubmissionIndex,
    cells: usize,
    copied: bool,
    compacted: bool,
}

/// The largest chunk (cells, a multiple of the workgroup size) whose results fit one buffer of `gpu`.
fn chunk_capacity(gpu: &Gpu, layout: &Layout, points: usize) -> anyhow::Result<usize> {
    let bytes_per_cell = 4 * layout.fields() as u64;
    let limits = gpu.device.limits();
    let cap = limits
        .max_storage_buffer_binding_size
        .min(limits.max_buffer_size)
        .min(MAX_CHUNK_BYTES);
    let max_chunk =
        ((cap / bytes_per_cell).min(1 << 22) as usize) / WORKGROUP as usize * WORKGROUP as usize;
    if max_chunk == 0 {
        bail!(
            "{points} force points (--at, --body) need {bytes_per_cell} bytes per cell, more than one GPU buffer \
             holds ({cap} bytes): fewer points, or --cpu"
        );
    }
    Ok(max_chunk)
}

/// The parameter block of `spec` (the chunk's start and size are set per submission).
fn params(spec: &SweepSpec, aux: bool) -> GpuSweepParams {
    let mut params = GpuSweepParams::zeroed();
    params.n_points = spec.points.len() as u32;
    params.payload = spec.model.payload as f32;
    params.nan_bits = f32::NAN.to_bits();
    params.inf_bits = f32::INFINITY.to_bits();
    params.write_aux = aux as u32;
    params.tip_target = [spec.target.x as f32, spec.target.y as f32];
    let d = spec.force_dir.normalize();
    params.force_dir = [d.x as f32, d.y as f32];
    for (k, a) in spec.grid.axes.iter().enumerate() {
        let div = super::udiv::Divisor::new(a.count as u32);
        params.axes[k] = GpuAxis {
            lo: a.lo as f32,
            step: a.step() as f32,
            hi: a.hi as f32,
            count: a.count as u32,
            start: 0,
            div_magic: div.magic,
            div_sh1: div.sh1,
            div_sh2: div.sh2,
        };
    }
    for (k, l) in spec.model.links.iter().enumerate() {
        params.links[k] = GpuLink {
            length: l.length as f32,
            mass: l.mass as f32,
            com: l.com as f32,
            inertia: l.inertia as f32,
        };
    }
    params
}

impl Slot {
    /// The buffers of one chunk in flight: parameters, results (read in place on unified memory, else through a
    /// staging copy) and their bind group.
    fn new(
        gpu: &Gpu,
        pipelines: (
            &wgpu::ComputePipeline,
            &[wgpu::ComputePipeline],
            &[wgpu::ComputePipeline],
        ),
        params: &GpuSweepParams,
        points_buf: &wgpu::Buffer,
        (max_chunk, layout): (usize, Layout),
    ) -> anyhow::Result<Slot> {
        let (pipeline, reductions, compaction) = pipelines;
        let out_size = max_chunk as u64 * 4 * layout.fields() as u64;
        let dev = &gpu.device;
        let params_buf = dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("sweep params"),
            contents: bytemuck::bytes_of(params),
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        });
        let out_usage = if gpu.unified_memory {
            // read the results where the kernel wrote them: no copy on CPU and integrated adapters
            wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::MAP_READ
        } else {
            wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC
        };
        let out_buf = dev.create_buffer(&wgpu::BufferDescriptor {
            label: Some("sweep out"),
            size: out_size,
            usage: out_usage,
            mapped_at_creation: false,
        });
        let staging = (!gpu.unified_memory).then(|| {
            dev.create_buffer(&wgpu::BufferDescriptor {
                label: Some("sweep staging"),
                size: out_size,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        });
        let bind_group = gpu.bind_buffers(
            "sweep",
            &pipeline.get_bind_group_layout(0),
            &[&params_buf, points_buf, &out_buf],
        )?;
        let cmp = CompactSlot::new(
            gpu,
            compaction,
            [&params_buf, points_buf, &out_buf],
            max_chunk,
        )?;
        let (counts, list, args) = cmp.lists();
        let red = RedSlot::new(
            gpu,
            reductions,
            (&out_buf, counts, list, args),
            max_chunk,
            layout.points,
        )?;
        Ok(Slot {
            params_buf,
            out_buf,
            staging,
            bind_group,
            red,
            cmp,
            pending: None,
        })
    }
}

impl<'g> SweepKernel<'g> {
    /// Compiles the kernel for `spec`'s arm and sizes its buffers; `aux` adds the valid masks and solved joints
    /// to the output (needed for field files and validation, not for summaries).
    pub fn new(gpu: &'g Gpu, spec: &SweepSpec, aux: bool) -> anyhow::Result<Self> {
        let n = spec.model.n();
        if n < 3 {
            bail!("the GPU sweep needs a redundant arm (at least 3 links), this one has {n}");
        }
        if n > MAX_LINKS {
            bail!("the GPU sweep kernel holds at most {MAX_LINKS} links, this arm has {n}");
        }
        if spec.points.is_empty() {
            bail!("a sweep needs at least one force point (--at or --body)");
        }
        let layout = Layout {
            points: spec.points.len(),
            aux,
        };
        let max_chunk = chunk_capacity(gpu, &layout, spec.points.len())?;
        let source = specialise(n, spec.points.len());
        spec.validate()?;
        // SAFETY: every index in the kernel is in bounds by construction: loops run to the compile-time N or to
        // `n_points` or POINTS (both the length of the points buffer), point links are < N (checked by
        // `SweepSpec::validate` above), and `out` is indexed below fields × chunk_cells, its size.
        // The reductions index `out` below fields × chunk_cells (their statistics map to the measure fields of
        // `n_points` points), `blocks` below blocks × statistics × RED_REC and `totals` below statistics ×
        // RED_REC, the sizes RedSlot gives them.
        // The compaction indexes `flags` below chunk_cells, `counts` at most at the chunk's workgroup count,
        // `list` below the number of flags set (≤ chunk_cells) and `args` below 3, the sizes CompactSlot gives
        // them; the cells it hands `evaluate` are list entries, < chunk_cells.
        let mut entries = vec!["main"];
        entries.extend(reduce::ENTRIES);
        entries.extend(compact::ENTRIES);
        let mut pipelines = unsafe { gpu.trusted_compute_pipelines("sweep", source, &entries)? };
        let pipeline = pipelines.remove(0);
        let compaction = pipelines.split_off(reduce::ENTRIES.len());
        let reductions = pipelines;
        let params = params(spec, aux);
        let points: Vec<GpuPoint> = spec
            .points
            .iter()
            .map(|p| GpuPoint {
                link: p.link as u32,
                dist: p.dist as f32,
                _pad0: 0,
                _pad1: 0,
            })
            .collect();
        let points_buf = gpu
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("sweep points"),
                contents: bytemuck::cast_slice(&points),
                usage: wgpu::BufferUsages::STORAGE,
            });
        let slots = (0..SLOTS)
            .map(|_| {
                Slot::new(
                    gpu,
                    (&pipeline, &reductions, &compaction),
                    &params,
                    &points_buf,
                    (max_chunk, layout),
                )
            })
            .collect::<anyhow::Result<Vec<_>>>()?;
        Ok(SweepKernel {
            gpu,
            pipeline,
            reductions,
            compaction,
            params,
            slots,
            layout,
            max_chunk,
            device_reduce: gpu.adapter.device_type != "Cpu",
            compact: true,
            scattered: Vec::new(),
            scatter_s: 0.0,
        })
    }

    /// Reduce each chunk on the device (the default on a GPU, where the host would otherwise read every cell
    /// back and reduce it on a few cores) or on the host (the default on a CPU adapter such as lavapipe, where
    /// the "device" is the same cores: the reduction passes there read every field again and cost more than
    /// the host's one pass; measured: 25.6 M/s host-reduced against 16–18 M/s device-reduced on a 2048² sweep,
    /// before compaction). This applies to chunks whose fields are at their cells (field files, or compaction
    /// off); compacted columns are always reduced on the device ([`SweepKernel::compaction`]).
    /// The summaries are the same bytes either way (`tests/gpu_kernels/device_reductions_match_the_host.rs`).
    pub fn device_reductions(&mut self, on: bool) {
        self.device_reduce = on;
    }

    /// Evaluate only the cells of 𝒜 (the default: a membership pass, a compaction and the measures on the
    /// compacted cells, `shaders/compact.wgsl`) or every cell in one pass (`main`, the kernel before compaction;
    /// kept to test that the two give the same bytes). The fields are the same either way. Without the
    /// auxiliary fields (no field files) the measures stay compacted on the device: the reductions run there on
    /// the cells of 𝒜 alone, whatever [`SweepKernel::device_reductions`] says, and the fields are scattered to
    /// their cells on the host only if a caller reads them ([`ChunkEngine::finish`]).
    pub fn compaction(&mut self, on: bool) {
        self.compact = on;
    }

    /// Whether the measures of a chunk stay in compacted columns (compaction on and no auxiliary fields); such a
    /// chunk is reduced on the device, whatever the adapter (the host's reductions read cells, not columns; on
    /// lavapipe, side by side, 2048² paper grid: 9.8–13.3 M/s reduced on the device from compacted columns
    /// against 8.8–11.3 M/s with the fields at their cells reduced on the host, and 24–34 against 15–19 M/s on a
    /// grid with 1 % of its cells in 𝒜).
    fn compact_out(&self) -> bool {
        self.compact && !self.layout.aux
    }

    /// Lowers the chunk size (cells per dispatch and readback), e.g. to test that chunking changes nothing.
    pub fn limit_chunk(&mut self, cells: usize) {
        self.max_chunk = self.max_chunk.min(cells.max(1));
    }
}

impl SweepKernel<'_> {
    /// Copies the fields of the chunk in `slot` to its staging buffer if the submission did not (a discrete
    /// device, no field files, and the host asks for the values after all).
    fn ensure_copied(&mut self, slot: usize) {
        let gpu = self.gpu;
        let fields = self.layout.fields();
        let sl = &mut self.slots[slot];
        let (Some(p), Some(staging)) = (sl.pending.as_mut(), sl.staging.as_ref()) else {
            return;
        };
        if !p.copied {
            let mut enc = gpu
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                    label: Some("copy"),
                });
            enc.copy_buffer_to_buffer(&sl.out_buf, 0, staging, 0, (p.cells * fields * 4) as u64);
            p.index = gpu.queue.submit([enc.finish()]);
            p.copied = true;
        }
    }
}

/// [`SLOTS`] buffer slots: the next chunks compute while the earlier ones are read back and written.
impl ChunkEngine for SweepKernel<'_> {
    /// The field layout of the results.
    fn layout(&self) -> Layout {
        self.layout
    }

    /// Largest number of cells one chunk takes.
    fn max_chunk(&self) -> usize {
        self.max_chunk
    }

    fn slots(&self) -> usize {
        self.slots.len()
    }

    /// Starts computing cells `start .. start + cells` of the grid (flat C-order indices) in buffer slot
    /// `slot` (0 or 1); [`SweepKernel::finish`] waits for it and reads it.
    fn submit(&mut self, slot: usize, spec: &SweepSpec, start: u64, cells: usize) {
        assert!(
            cells > 0 && cells <= self.max_chunk,
            "chunk of {cells} cells"
        );
        assert!(
            self.slots[slot].pending.is_none(),
            "slot {slot} is still in flight"
        );
        let first = spec.grid.unravel(start as usize);
        for (k, i) in first.iter().enumerate() {
            self.params.axes[k].start = *i as u32;
        }
        self.params.chunk_cells = cells as u32;
        self.params.compact_out = self.compact_out() as u32;
        let (compact_out, reduces) = (self.compact_out(), self.reduces());
        let gpu = self.gpu;
        let sl = &mut self.slots[slot];
        gpu.queue
            .write_buffer(&sl.params_buf, 0, bytemuck::bytes_of(&self.params));
        let size = (cells * self.layout.fields() * 4) as u64;
        let mut enc = if self.compact {
            let mut enc = gpu
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                    label: Some("sweep"),
                });
            sl.cmp.record(gpu, &self.compaction, &mut enc, cells);
            enc
        } else {
            gpu.dispatch_wg(
                "sweep",
                &self.pipeline,
                &sl.bind_group,
                (cells as u32, WORKGROUP),
            )
        };
        let whole = start == 0 && cells == spec.cells();
        if reduces {
            sl.red
                .record(gpu, &self.reductions, &mut enc, (cells, whole, compact_out));
        }
        // the fields cross to the host only when they are written (the auxiliary fields are asked for then) or
        // reduced there
        let copied = match &sl.staging {
            Some(staging) if self.layout.aux || !reduces => {
                enc.copy_buffer_to_buffer(&sl.out_buf, 0, staging, 0, size);
                true
            }
            Some(_) => false,
            None => true,
        };
        let index = gpu.queue.submit([enc.finish()]);
        sl.pending = Some(Pending {
            index,
            cells,
            copied,
            compacted: compact_out,
        });
    }

    fn reduces(&self) -> bool {
        self.device_reduce || self.compact_out()
    }

    fn chunk_stats(&mut self, slot: usize) -> anyhow::Result<Vec<ChunkStat>> {
        let sl = &self.slots[slot];
        let p = sl.pending.as_ref().expect("chunk_stats() after submit()");
        sl.red.read(self.gpu, p.index.clone())
    }

    fn count_within(&mut self, slot: usize, mins: &[f32]) -> anyhow::Result<Vec<u64>> {
        let sl = &self.slots[slot];
        anyhow::ensure!(sl.pending.is_some(), "count_within() on a free slot");
        sl.red.recount(self.gpu, &self.reductions, mins)
    }

    fn release(&mut self, slot: usize) {
        self.slots[slot].pending = None;
    }

    fn take_host_s(&mut self) -> f64 {
        std::mem::take(&mut self.scatter_s)
    }

    /// Waits for the chunk in `slot` and hands its results to `f`, field-major: `data[field * cells + c]` in the
    /// order of [`Layout`].
    fn finish(
        &mut self,
        slot: usize,
        f: &mut dyn FnMut(&[f32]) -> anyhow::Result<()>,
    ) -> anyhow::Result<()> {
        self.ensure_copied(slot);
        let gpu = self.gpu;
        let sl = &mut self.slots[slot];
        let Pending {
            index,
            cells,
            compacted,
            ..
        } = sl.pending.take().expect("finish() after submit()");
        let fields = self.layout.fields();
        let size = (cells * fields * 4) as u64;
        let read = sl.staging.as_ref().unwrap_or(&sl.out_buf);
        let slice = read.slice(..size);
        gpu.map_read(&slice, index, "sweep results")?;
        let list = match compacted {
            true => Some(sl.cmp.read_list(gpu, cells)?),
            false => None,
        };
        let result = {
            let view = slice
                .get_mapped_range()
                .context("reading the sweep results")?;
            let data: &[f32] = bytemuck::cast_slice(&view);
            match &list {
                Some(list) => {
                    let t = std::time::Instant::now();
                    scatter_columns(data, list, (cells, fields), &mut self.scattered);
                    self.scatter_s += t.elapsed().as_secs_f64();
                    f(&self.scattered)
                }
                None => f(data),
            }
        };
        read.unmap();
        result
    }
}

/// The fields of a compacted chunk at their cells: column i of every field (of `cells` columns) to cell
/// `list[i]`, NaN at the cells outside 𝒜 (what the kernel writes there when it does not compact).
fn scatter_columns(
    data: &[f32],
    list: &[u32],
    (cells, fields): (usize, usize),
    out: &mut Vec<f32>,
) {
    out.clear();
    out.resize(cells * fields, f32::NAN);
    for (dst, src) in out.chunks_exact_mut(cells).zip(data.chunks_exact(cells)) {
        for (&cell, &v) in list.iter().zip(src) {
            dst[cell as usize] = v;
        }
    }
}
