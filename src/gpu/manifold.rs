//! Host side of `shaders/manifold.wgsl`: the sweep of a spatial arm's self-motion manifold on the GPU, one
//! invocation per sample (cell, seed), implementing [`ManifoldEngine`] beside the f64 twin. The coverage and
//! Newton's method are documented once, in [`crate::spec::manifold`].
//!
//! Keep the `Gpu*` structs in sync with `ManifoldParams`, `ManifoldJoint` and `ManifoldPoint` in
//! shaders/manifold.wgsl (tests/structure/gpu_layout.rs).

use anyhow::{bail, Context};
use bytemuck::{Pod, Zeroable};
use wgpu::util::DeviceExt;

use super::chain::{chain_kernel_source, pack};
use super::{Gpu, MAX_LINKS};
use crate::spec::manifold::{
    ManifoldChunk, ManifoldEngine, ManifoldSpec, STATUS_NOT_CONVERGED, STATUS_OUTSIDE_LIMITS,
    STATUS_SINGULAR, STATUS_VALID,
};
use crate::spec::MEASURES;

pub const SHADER: &str = include_str!("../../shaders/manifold.wgsl");

/// Samples per dispatch.
pub const CHUNK: usize = 1 << 16;

/// Words of one record of `run_reduced`: min, the offset of its sample (−1: none), max, count, sum (f32 each).
pub const RED_WORDS: usize = 5;

/// Consecutive samples one invocation reduces in `run_reduced` (LANE_SAMPLES in the kernel), by adapter: on a CPU
/// adapter 256, on a GPU 16. Under lavapipe the rate of `bench sweep --arm panda` grew with it — medians of six
/// alternating rounds 3.1 M/s at 16, 3.9 at 64, 4.6 at 256; 4.8 at 1024 and 4.0 at 4096 in four —, while a GPU
/// needs the invocations: a full dispatch has CHUNK of them for one force point whatever the value, but a sweep of
/// S samples has only S / LANE_SAMPLES in all (32768 for the benchmark's 2¹⁹ on a GPU). The GPU value is chosen by
/// that reasoning, not measured: no GPU was at hand.
pub fn lane_samples(gpu: &Gpu) -> usize {
    if gpu.adapter.device_type == "Cpu" {
        256
    } else {
        16
    }
}

/// Keep in sync with `struct ManifoldParams` in shaders/manifold.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct GpuManifoldParams {
    pub start: u32,
    pub count: u32,
    pub seeds: u32,
    pub points: u32,
    pub iterations: u32,
    /// 0: per-sample outputs; 1: the reductions of the measures only, per invocation (`run_reduced`).
    pub reduce: u32,
    pub _pad1: u32,
    pub _pad2: u32,
    /// λ², tol_pos, tol_rot, 0.
    pub newton: [f32; 4],
    pub goal: [f32; 4],
    /// R_d's rows (pose task).
    pub goal_rot: [[f32; 4]; 3],
    pub dir: [f32; 4],
}

/// Keep in sync with `struct ManifoldJoint` in shaders/manifold.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct GpuManifoldJoint {
    pub free: u32,
    pub count: u32,
    pub offset: u32,
    pub column: u32,
}

/// Keep in sync with `struct ManifoldPoint` in shaders/manifold.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct GpuManifoldPoint {
    pub offset: [f32; 3],
    pub body: u32,
}

/// The constants the kernel shares with the host, for `lanes` samples per invocation of the reduced mode and, with
/// `newton`, Newton's method compiled in (NEWTON = 1; 0 for a spec with no Newton step, whose samples are given
/// configurations: the benchmark's grid and the validation's).
pub fn wgsl_constants(lanes: usize, newton: bool) -> Vec<super::WgslConst> {
    vec![
        ("STATUS_VALID", STATUS_VALID as u32),
        ("STATUS_NOT_CONVERGED", STATUS_NOT_CONVERGED as u32),
        ("STATUS_OUTSIDE_LIMITS", STATUS_OUTSIDE_LIMITS as u32),
        ("STATUS_SINGULAR", STATUS_SINGULAR as u32),
        ("RED_WORDS", RED_WORDS as u32),
        ("LANE_SAMPLES", lanes as u32),
        ("NEWTON", newton as u32),
    ]
}

/// The specialised shader text for an n-joint chain with an m-dimensional task, `lanes` samples per invocation
/// of the reduced mode ([`lane_samples`]), with or without Newton's method ([`wgsl_constants`]).
pub fn specialise(n: usize, m: usize, lanes: usize, newton: bool) -> String {
    chain_kernel_source(SHADER, n, m, &wgsl_constants(lanes, newton))
}

/// Per joint, its role in the coverage; and the free axes' values, concatenated.
fn joints(spec: &ManifoldSpec) -> (Vec<GpuManifoldJoint>, Vec<f32>) {
    let mut axes = Vec::new();
    let js = (0..spec.arm.n())
        .map(|k| {
            if let Some(a) = spec.free.iter().position(|&f| f == k) {
                let axis = &spec.axes[a];
                let offset = axes.len() as u32;
                axes.extend((0..axis.count).map(|i| axis.value(i) as f32));
                GpuManifoldJoint {
                    free: 1,
                    count: axis.count as u32,
                    offset,
                    column: 0,
                }
            } else {
                let column = spec.solved.iter().position(|&s| s == k).unwrap_or(0) as u32;
                GpuManifoldJoint {
                    free: 0,
                    count: spec.solved.len() as u32,
                    offset: 0,
                    column,
                }
            }
        })
        .collect();
    // a storage binding may not be empty
    if axes.is_empty() {
        axes.push(0.0);
    }
    (js, axes)
}

/// The buffers that stay for the whole sweep.
struct Fixed {
    chain: wgpu::Buffer,
    joints: wgpu::Buffer,
    axes: wgpu::Buffer,
    seeds: wgpu::Buffer,
    points: wgpu::Buffer,
}

fn fixed_buffers(gpu: &Gpu, spec: &ManifoldSpec) -> Fixed {
    let init = |label, contents: &[u8]| {
        gpu.device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents,
                usage: wgpu::BufferUsages::STORAGE,
            })
    };
    let (js, axes) = joints(spec);
    let mut seeds: Vec<f32> = spec.seeds.iter().flatten().map(|&v| v as f32).collect();
    if seeds.is_empty() {
        seeds.push(0.0);
    }
    let points: Vec<GpuManifoldPoint> = spec
        .points
        .iter()
        .map(|p| GpuManifoldPoint {
            offset: p.offset.map(|v| v as f32),
            body: p.body as u32,
        })
        .collect();
    Fixed {
        chain: init(
            "manifold chain",
            bytemuck::cast_slice(&pack(&spec.arm.chain, &spec.limits)),
        ),
        joints: init("manifold joints", bytemuck::cast_slice(&js)),
        axes: init("manifold axes", bytemuck::cast_slice(&axes)),
        seeds: init("manifold seeds", bytemuck::cast_slice(&seeds)),
        points: init("manifold points", bytemuck::cast_slice(&points)),
    }
}

/// The compiled kernel for one manifold sweep.
pub struct ManifoldKernel<'g> {
    gpu: &'g Gpu,
    pipeline: wgpu::ComputePipeline,
    fixed: Fixed,
    /// The buffers of `run_reduced`, made at its first call.
    reduced: Option<Reduced>,
    params: GpuManifoldParams,
    n: usize,
    points: usize,
    /// Samples per invocation of the reduced mode ([`lane_samples`]).
    lanes: usize,
}

fn params_of(spec: &ManifoldSpec) -> GpuManifoldParams {
    let nw = &spec.newton;
    let rot = spec
        .target_rot
        .unwrap_or([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
    let t = spec.target;
    let d = spec.force_dir;
    GpuManifoldParams {
        start: 0,
        count: 0,
        seeds: spec.seeds.len() as u32,
        points: spec.points.len() as u32,
        iterations: nw.iterations,
        reduce: 0,
        _pad1: 0,
        _pad2: 0,
        newton: [
            (nw.damping * nw.damping) as f32,
            nw.tol_pos as f32,
            nw.tol_rot as f32,
            0.0,
        ],
        goal: [t[0] as f32, t[1] as f32, t[2] as f32, 0.0],
        goal_rot: rot.map(|r| [r[0] as f32, r[1] as f32, r[2] as f32, 0.0]),
        dir: [d[0] as f32, d[1] as f32, d[2] as f32, 0.0],
    }
}

impl<'g> ManifoldKernel<'g> {
    pub fn new(gpu: &'g Gpu, spec: &ManifoldSpec) -> anyhow::Result<Self> {
        let (n, m) = (spec.arm.n(), spec.m());
        if !(1..=MAX_LINKS).contains(&n) || !(m == 3 || m == 6) {
            bail!("the manifold kernel takes 1 to {MAX_LINKS} joints and m = 3 or 6, not n = {n}, m = {m}");
        }
        if spec.samples() > u32::MAX as u64 || spec.seeds.is_empty() || spec.points.is_empty() {
            bail!(
                "the manifold kernel takes 1 to 2³² − 1 samples, at least one seed and one force point \
                 ({} samples, {} seeds, {} points)",
                spec.samples(),
                spec.seeds.len(),
                spec.points.len()
            );
        }
        if let Some(p) = spec.points.iter().find(|p| p.body >= n) {
            bail!("force point body {} on a {n}-joint chain", p.body);
        }
        // SAFETY: loops run to the compile-time N ≤ MAX_LINKS or M ≤ 6 (the per-joint and per-row arrays'
        // lengths); the chain buffer holds CHAIN_HEADER + CHAIN_STRIDE·N words (`pack`); JOINTS holds N entries,
        // a free joint's offset + count stays within AXES (built together in `joints`), a solved joint's
        // seed · count + column within SEEDS (seeds × solved values); point bodies are < N (checked above) and
        // p < points = POINTS' length; every sample index written is below `count` ≤ CHUNK, the output buffers'
        // capacity (checked in `run_unmasked`); in the reduced mode only invocations holding a sample of the chunk
        // (lane · LANE_SAMPLES < count) write, records below `records(count)`, within its buffer (`run_reduced`).
        let lanes = lane_samples(gpu);
        // the parameters' iteration count comes from the same spec (`params_of`), so a kernel without Newton's
        // method is only ever run with none
        let newton = spec.newton.iterations > 0;
        let source = specialise(n, m, lanes, newton);
        let pipeline = unsafe { gpu.trusted_compute_pipeline("manifold", source)? };
        Ok(ManifoldKernel {
            gpu,
            pipeline,
            fixed: fixed_buffers(gpu, spec),
            reduced: None,
            params: params_of(spec),
            n,
            points: spec.points.len(),
            lanes,
        })
    }
}

/// A storage buffer of `bytes` for results and its readback twin.
fn output(gpu: &Gpu, label: &str, bytes: u64) -> (wgpu::Buffer, wgpu::Buffer) {
    let dev = &gpu.device;
    let out = dev.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: bytes,
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
        mapped_at_creation: false,
    });
    let back = dev.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: bytes,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    (out, back)
}

/// Reads a mapped readback buffer as `T`s.
fn read<T: Pod>(
    gpu: &Gpu,
    buf: &wgpu::Buffer,
    idx: wgpu::SubmissionIndex,
    what: &str,
) -> anyhow::Result<Vec<T>> {
    read_prefix(gpu, buf, buf.size(), idx, what)
}

/// Reads the first `bytes` of a mapped readback buffer as `T`s.
fn read_prefix<T: Pod>(
    gpu: &Gpu,
    buf: &wgpu::Buffer,
    bytes: u64,
    idx: wgpu::SubmissionIndex,
    what: &str,
) -> anyhow::Result<Vec<T>> {
    let slice = buf.slice(..bytes);
    gpu.map_read(&slice, idx, what)?;
    let v = {
        let view = slice
            .get_mapped_range()
            .with_context(|| format!("reading the {what}"))?;
        bytemuck::cast_slice::<u8, T>(&view).to_vec()
    };
    buf.unmap();
    Ok(v)
}

impl ManifoldEngine for ManifoldKernel<'_> {
    fn max_chunk(&self) -> usize {
        CHUNK
    }

    fn run(
        &mut self,
        spec: &ManifoldSpec,
        start: u64,
        count: usize,
    ) -> anyhow::Result<ManifoldChunk> {
        let mut chunk = self.run_unmasked(spec, start, count)?;
        let per = self.points * MEASURES.len();
        for (i, &s) in chunk.status.iter().enumerate() {
            if s != STATUS_VALID {
                chunk.values[i * per..(i + 1) * per].fill(f32::NAN);
            }
        }
        Ok(chunk)
    }
}

impl ManifoldKernel<'_> {
    /// [`ManifoldEngine::run`] with every sample's measures as the kernel computed them, whatever its status
    /// (the benchmark times the measures at configurations that need not hold a target).
    pub fn run_unmasked(
        &mut self,
        spec: &ManifoldSpec,
        start: u64,
        count: usize,
    ) -> anyhow::Result<ManifoldChunk> {
        if count == 0 || count > CHUNK || start + count as u64 > spec.samples() {
            bail!(
                "samples {start} + {count} of {}: at most {CHUNK} per call, within the sweep",
                spec.samples()
            );
        }
        let gpu = self.gpu;
        let mut params = self.params;
        params.start = start as u32;
        params.count = count as u32;
        let params_buf = gpu
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("manifold params"),
                contents: bytemuck::bytes_of(&params),
                usage: wgpu::BufferUsages::UNIFORM,
            });
        let sizes = [
            (count * 4) as u64,
            (count * self.n * 4) as u64,
            (count * self.points * MEASURES.len() * 4) as u64,
        ];
        let (status, status_back) = output(gpu, "manifold status", sizes[0]);
        let (q, q_back) = output(gpu, "manifold q", sizes[1]);
        let (values, values_back) = output(gpu, "manifold values", sizes[2]);
        let f = &self.fixed;
        let layout = self.pipeline.get_bind_group_layout(0);
        let bind = gpu.bind_buffers(
            "manifold",
            &layout,
            &[
                &params_buf,
                &f.chain,
                &f.joints,
                &f.axes,
                &f.seeds,
                &f.points,
                &status,
                &q,
                &values,
            ],
        )?;
        let mut enc = gpu.dispatch("manifold", &self.pipeline, &bind, count as u32);
        for ((src, dst), size) in [
            (&status, &status_back),
            (&q, &q_back),
            (&values, &values_back),
        ]
        .into_iter()
        .zip(sizes)
        {
            enc.copy_buffer_to_buffer(src, 0, dst, 0, size);
        }
        let idx = gpu.queue.submit([enc.finish()]);
        let st: Vec<u32> = read(gpu, &status_back, idx.clone(), "manifold status")?;
        Ok(ManifoldChunk {
            start,
            status: st.into_iter().map(|s| s as u8).collect(),
            q: read(gpu, &q_back, idx.clone(), "manifold configurations")?,
            values: read(gpu, &values_back, idx, "manifold measures")?,
        })
    }
}

/// The buffers of the reduced mode, kept from one chunk to the next: the parameters (rewritten per chunk), one
/// word for each per-sample output it does not write, the records and their readback twin, and the bind group.
struct Reduced {
    params: wgpu::Buffer,
    values: wgpu::Buffer,
    back: wgpu::Buffer,
    bind: wgpu::BindGroup,
}

/// The reductions of one statistic (force point, measure) over samples: the least finite value with the index of
/// its first occurrence, the greatest, their count and sum.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ManifoldStat {
    pub min: f32,
    pub argmin: Option<u64>,
    pub max: f32,
    pub count: u64,
    pub sum: f64,
}

impl Default for ManifoldStat {
    fn default() -> Self {
        ManifoldStat {
            min: f32::INFINITY,
            argmin: None,
            max: f32::NEG_INFINITY,
            count: 0,
            sum: 0.0,
        }
    }
}

impl ManifoldStat {
    /// Folds a finite value of sample `i`, in sample order.
    pub fn add(&mut self, i: u64, v: f32) {
        self.merge(&ManifoldStat {
            min: v,
            argmin: Some(i),
            max: v,
            count: 1,
            sum: v as f64,
        });
    }

    /// Folds the statistic of later samples (ties of the minimum keep the earlier index).
    pub fn merge(&mut self, o: &ManifoldStat) {
        if o.count == 0 {
            return;
        }
        if self.count == 0 || o.min < self.min {
            self.min = o.min;
            self.argmin = o.argmin;
        }
        self.max = self.max.max(o.max);
        self.count += o.count;
        self.sum += o.sum;
    }
}

impl ManifoldKernel<'_> {
    /// Makes the buffers of the reduced mode, once.
    fn ensure_reduced(&mut self) -> anyhow::Result<()> {
        if self.reduced.is_none() {
            let gpu = self.gpu;
            let dev = &gpu.device;
            let params = dev.create_buffer(&wgpu::BufferDescriptor {
                label: Some("manifold params (reduced)"),
                size: std::mem::size_of::<GpuManifoldParams>() as u64,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            let bytes = (self.records(self.max_reduced_chunk()) * RED_WORDS * 4) as u64;
            let (values, back) = output(gpu, "manifold reductions", bytes);
            // STATUS and QOUT are bound but not written in this mode
            let (status, _) = output(gpu, "manifold status (unused)", 4);
            let (q, _) = output(gpu, "manifold q (unused)", 4 * self.n as u64);
            let f = &self.fixed;
            let layout = self.pipeline.get_bind_group_layout(0);
            let bind = gpu.bind_buffers(
                "manifold (reduced)",
                &layout,
                &[
                    &params, &f.chain, &f.joints, &f.axes, &f.seeds, &f.points, &status, &q,
                    &values,
                ],
            )?;
            self.reduced = Some(Reduced {
                params,
                values,
                back,
                bind,
            });
        }
        Ok(())
    }

    /// The records of a chunk of `count` samples: one per invocation and statistic.
    fn records(&self, count: usize) -> usize {
        count.div_ceil(self.lanes) * self.points * MEASURES.len()
    }

    /// The most samples one `run_reduced` call takes: CHUNK invocations of [`lane_samples`] samples for one
    /// force point, fewer for more points, so that the records stay within CHUNK · 5 of RED_WORDS words (6.5 MB);
    /// a multiple of the lane samples.
    pub fn max_reduced_chunk(&self) -> usize {
        (CHUNK / self.points).max(1) * self.lanes
    }

    /// The reductions of [`ManifoldKernel::run_unmasked`]'s measures over samples `start .. start + count` (at
    /// most [`ManifoldKernel::max_reduced_chunk`]), made on the device (the kernel's `main_reduced`: per
    /// invocation of [`lane_samples`] consecutive samples and statistic, min with its first sample, max, count
    /// and f32 sum of the finite values), folded here in sample order: `stats[p · 5 + m]` for force point p and
    /// measure m. The host reads 20 bytes per statistic and invocation; a full call dispatches CHUNK / points
    /// invocations.
    pub fn run_reduced(
        &mut self,
        spec: &ManifoldSpec,
        start: u64,
        count: usize,
    ) -> anyhow::Result<Vec<ManifoldStat>> {
        let most = self.max_reduced_chunk();
        if count == 0 || count > most || start + count as u64 > spec.samples() {
            bail!(
                "samples {start} + {count} of {}: at most {most} per reduced call, within the sweep",
                spec.samples()
            );
        }
        let mut params = self.params;
        params.start = start as u32;
        params.count = count as u32;
        params.reduce = 1;
        let records = self.records(count);
        self.ensure_reduced()?;
        let gpu = self.gpu;
        let r = self.reduced.as_ref().expect("made by ensure_reduced");
        gpu.queue
            .write_buffer(&r.params, 0, bytemuck::bytes_of(&params));
        let bytes = (records * RED_WORDS * 4) as u64;
        let lanes = count.div_ceil(self.lanes) as u32;
        let mut enc = gpu.dispatch("manifold (reduced)", &self.pipeline, &r.bind, lanes);
        enc.copy_buffer_to_buffer(&r.values, 0, &r.back, 0, bytes);
        let idx = gpu.queue.submit([enc.finish()]);
        let words: Vec<f32> = read_prefix(gpu, &r.back, bytes, idx, "manifold reductions")?;
        Ok(fold_records(
            &words,
            start,
            self.points * MEASURES.len(),
            self.lanes,
        ))
    }
}

/// The statistics of a chunk's per-sample measures (`stats` per sample: `ManifoldChunk::values`), folded on the
/// host: the CPU twin of `run_reduced` (tests/gpu_kernels/manifold_reductions_match_the_host.rs).
pub fn host_stats(values: &[f32], start: u64, stats: usize) -> Vec<ManifoldStat> {
    let mut out = vec![ManifoldStat::default(); stats];
    for (i, v) in values.chunks_exact(stats).enumerate() {
        for (r, &x) in out.iter_mut().zip(v) {
            if x.is_finite() {
                r.add(start + i as u64, x);
            }
        }
    }
    out
}

/// Folds the kernel's records (per invocation of `lanes` samples, `stats` statistics of RED_WORDS words) of a
/// chunk from `start`.
fn fold_records(words: &[f32], start: u64, stats: usize, lanes: usize) -> Vec<ManifoldStat> {
    let mut out = vec![ManifoldStat::default(); stats];
    let lane = lanes as u64;
    for (g, group) in words.chunks_exact(stats * RED_WORDS).enumerate() {
        for (s, rec) in group.chunks_exact(RED_WORDS).enumerate() {
            let count = rec[3] as u64;
            if count == 0 {
                continue;
            }
            out[s].merge(&ManifoldStat {
                min: rec[0],
                argmin: Some(start + g as u64 * lane + rec[1] as u64),
                max: rec[2],
                count,
                sum: rec[4] as f64,
            });
        }
    }
    out
}
