//! Host side of `shaders/capability.wgsl`: the capability map's volumes live on the device for the whole run
//! (per measure the least bit pattern, the bits its argmin belongs to and the argmin; per voxel the count), each
//! chunk of samples is three dispatches (`main`, `stale`, `claim`; see the shader's header), and the volumes are
//! read back once, by [`CapabilityEngine::volumes`].
//!
//! Keep [`GpuCapParams`] in sync with `struct CapParams` in the shader (tests/structure/gpu_layout.rs).

use anyhow::{bail, Context};
use bytemuck::{Pod, Zeroable};
use wgpu::util::DeviceExt;

use super::chain::{chain_kernel_source, pack};
use super::{Gpu, MAX_LINKS};
use crate::spec::capability::{CapabilityEngine, CapabilitySpec, Volumes, NO_SAMPLE};

pub const SHADER: &str = include_str!("../../shaders/capability.wgsl");

/// Samples per dispatch (at most; less where the device's storage bindings are smaller).
pub const CHUNK: usize = 1 << 20;

/// Keep in sync with `struct CapParams` in shaders/capability.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct GpuCapParams {
    pub start: u32,
    pub count: u32,
    pub voxels: u32,
    pub body: u32,
    pub nx: u32,
    pub ny: u32,
    pub nz: u32,
    pub _pad0: u32,
    /// The box's corner, w = the voxel edge (m).
    pub origin: [f32; 4],
    /// The force point in its body's frame.
    pub offset: [f32; 4],
    pub lo: [[f32; 4]; MAX_LINKS / 4],
    pub hi: [[f32; 4]; MAX_LINKS / 4],
    pub mult: [[u32; 4]; MAX_LINKS / 4],
}

/// The shader for an n-joint chain (position task).
pub fn specialise(n: usize) -> String {
    chain_kernel_source(SHADER, n, 3, &[("NONE", NO_SAMPLE)])
}

/// The kernel, its buffers and the parameters of the map.
pub struct CapabilityKernel<'g> {
    gpu: &'g Gpu,
    pipelines: Vec<wgpu::ComputePipeline>,
    binds: Vec<wgpu::BindGroup>,
    params: GpuCapParams,
    buffers: Buffers,
    chunk: usize,
    voxels: usize,
}

fn params(spec: &CapabilitySpec) -> GpuCapParams {
    let g = &spec.grid;
    let per_joint = |f: &dyn Fn(usize) -> f32| -> [[f32; 4]; MAX_LINKS / 4] {
        std::array::from_fn(|w| {
            std::array::from_fn(|c| {
                if w * 4 + c < spec.n() {
                    f(w * 4 + c)
                } else {
                    0.0
                }
            })
        })
    };
    let o = spec.point.offset;
    GpuCapParams {
        start: 0,
        count: 0,
        voxels: g.voxels() as u32,
        body: spec.point.body as u32,
        nx: g.shape[0] as u32,
        ny: g.shape[1] as u32,
        nz: g.shape[2] as u32,
        _pad0: 0,
        origin: [
            g.origin[0] as f32,
            g.origin[1] as f32,
            g.origin[2] as f32,
            g.size as f32,
        ],
        offset: [o[0] as f32, o[1] as f32, o[2] as f32, 0.0],
        lo: per_joint(&|k| spec.ranges[k][0] as f32),
        hi: per_joint(&|k| spec.ranges[k][1] as f32),
        mult: std::array::from_fn(|w| {
            std::array::from_fn(|c| spec.multipliers.get(w * 4 + c).copied().unwrap_or(0))
        }),
    }
}

/// A bind group of `buffers[b]` at binding b for every b in `used`.
fn bind(
    gpu: &Gpu,
    pipeline: &wgpu::ComputePipeline,
    buffers: &[&wgpu::Buffer],
    used: &[u32],
) -> anyhow::Result<wgpu::BindGroup> {
    let entries: Vec<wgpu::BindGroupEntry> = used
        .iter()
        .map(|&b| wgpu::BindGroupEntry {
            binding: b,
            resource: buffers[b as usize].as_entire_binding(),
        })
        .collect();
    gpu.checked("binding the capability buffers", || {
        gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("capability"),
            layout: &pipeline.get_bind_group_layout(0),
            entries: &entries,
        })
    })
}

/// The largest chunk of samples the device takes for `spec`, after refusing (naming `--voxel`) volumes that
/// exceed the device's storage bindings or 32-bit indices.
fn device_chunk(gpu: &Gpu, spec: &CapabilitySpec) -> anyhow::Result<usize> {
    let (n, voxels) = (spec.n(), spec.grid.voxels());
    let limits = gpu.device.limits();
    let limit = limits
        .max_storage_buffer_binding_size
        .min(limits.max_buffer_size);
    let volume_bytes = (3 * voxels as u64).saturating_mul(4);
    if !(1..=MAX_LINKS).contains(&n) || spec.point.body >= n {
        bail!(
            "the capability kernel takes 1 to {MAX_LINKS} joints and a force point on one of them"
        );
    }
    if 3 * voxels as u64 + 4 > u32::MAX as u64 || volume_bytes > limit {
        return Err(crate::util::InputError::new(
            "voxel",
            spec.grid.size,
            format!(
                "the {voxels} voxels' volumes need {} per buffer on the device, {} holds at most {}",
                crate::util::budget::bytes(volume_bytes),
                gpu.adapter.name,
                crate::util::budget::bytes(limit)
            ),
        )
        .into());
    }
    Ok(CHUNK
        .min((limit / 16) as usize)
        .min(spec.samples as usize)
        .max(1))
}

/// The kernel's buffers: parameters, chain, the three volumes (minima, ties, argmins), counts, a chunk's pairs.
struct Buffers {
    params: wgpu::Buffer,
    chain: wgpu::Buffer,
    volumes: [wgpu::Buffer; 3],
    counts: wgpu::Buffer,
    pairs: wgpu::Buffer,
}

impl Buffers {
    fn new(gpu: &Gpu, spec: &CapabilitySpec, p: &GpuCapParams, chunk: usize) -> Buffers {
        let dev = &gpu.device;
        let voxels = spec.grid.voxels();
        let storage = wgpu::BufferUsages::STORAGE
            | wgpu::BufferUsages::COPY_SRC
            | wgpu::BufferUsages::COPY_DST;
        let init = |label, contents: &[u8], usage| {
            dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents,
                usage,
            })
        };
        let filled = |label, word: u32, len: usize| {
            init(label, bytemuck::cast_slice(&vec![word; len]), storage)
        };
        let chain = pack(&spec.arm.chain, &spec.ranges);
        Buffers {
            params: init(
                "capability params",
                bytemuck::bytes_of(p),
                wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            ),
            chain: init(
                "chain",
                bytemuck::cast_slice(&chain),
                wgpu::BufferUsages::STORAGE,
            ),
            volumes: [
                filled("capability minima", f32::INFINITY.to_bits(), 3 * voxels),
                filled("capability ties", NO_SAMPLE, 3 * voxels),
                filled("capability argmins", NO_SAMPLE, 3 * voxels),
            ],
            counts: filled("capability counts", 0, voxels + 4),
            pairs: dev.create_buffer(&wgpu::BufferDescriptor {
                label: Some("capability pairs"),
                size: (chunk * 16) as u64,
                usage: wgpu::BufferUsages::STORAGE,
                mapped_at_creation: false,
            }),
        }
    }

    /// In binding order.
    fn all(&self) -> [&wgpu::Buffer; 7] {
        let v = &self.volumes;
        [
            &self.params,
            &self.chain,
            &v[0],
            &v[1],
            &v[2],
            &self.counts,
            &self.pairs,
        ]
    }
}

impl<'g> CapabilityKernel<'g> {
    pub fn new(gpu: &'g Gpu, spec: &CapabilitySpec) -> anyhow::Result<Self> {
        let chunk = device_chunk(gpu, spec)?;
        // SAFETY: loops run to the compile-time N ≤ MAX_LINKS or M = 3; the chain buffer holds CHAIN_HEADER +
        // CHAIN_STRIDE·N words (`pack`); the force point's body is < N (checked by `device_chunk`); an
        // invocation's sample g is below `count` ≤ `chunk`, the length of PAIRS; a voxel index is used only after
        // the check that its three coordinates are within the shape, so m · voxels + v < 3 · voxels (the volumes'
        // length) and the counts are indexed below voxels + 4 (their length).
        let pipelines = unsafe {
            gpu.trusted_compute_pipelines(
                "capability",
                specialise(spec.n()),
                &["main", "stale", "claim"],
            )?
        };
        let p = params(spec);
        let b = Buffers::new(gpu, spec, &p, chunk);
        // each entry point's layout holds only the bindings it uses
        let used: [&[u32]; 3] = [&[0, 1, 2, 5, 6], &[0, 2, 3, 4, 6], &[0, 2, 4, 6]];
        let binds = pipelines
            .iter()
            .zip(used)
            .map(|(pl, used)| bind(gpu, pl, &b.all(), used))
            .collect::<anyhow::Result<Vec<_>>>()?;
        Ok(CapabilityKernel {
            gpu,
            pipelines,
            binds,
            params: p,
            buffers: b,
            chunk,
            voxels: spec.grid.voxels(),
        })
    }

    /// Copies `buf` back to the host as u32 words.
    fn read(&self, buf: &wgpu::Buffer, what: &str) -> anyhow::Result<Vec<u32>> {
        let gpu = self.gpu;
        let size = buf.size();
        let staging = gpu.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("capability readback"),
            size,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut enc = gpu
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("capability readback"),
            });
        enc.copy_buffer_to_buffer(buf, 0, &staging, 0, size);
        let idx = gpu.queue.submit([enc.finish()]);
        let slice = staging.slice(..);
        gpu.map_read(&slice, idx, what)?;
        let out = bytemuck::cast_slice::<u8, u32>(
            &slice.get_mapped_range().context("reading the volumes")?,
        )
        .to_vec();
        staging.unmap();
        Ok(out)
    }
}

impl CapabilityEngine for CapabilityKernel<'_> {
    fn max_chunk(&self) -> usize {
        self.chunk
    }

    fn run(&mut self, start: u64, count: usize) -> anyhow::Result<()> {
        if count == 0 {
            return Ok(());
        }
        if count > self.chunk || start + count as u64 > crate::spec::capability::MAX_SAMPLES {
            bail!(
                "capability chunk of {count} samples from {start}: past the kernel's {} or 2³² − 1",
                self.chunk
            );
        }
        let gpu = self.gpu;
        self.params.start = start as u32;
        self.params.count = count as u32;
        gpu.queue
            .write_buffer(&self.buffers.params, 0, bytemuck::bytes_of(&self.params));
        let encoders: Vec<wgpu::CommandBuffer> = ["main", "stale", "claim"]
            .iter()
            .zip(self.pipelines.iter().zip(&self.binds))
            .map(|(label, (pl, bind))| gpu.dispatch(label, pl, bind, count as u32).finish())
            .collect();
        let idx = gpu.queue.submit(encoders);
        gpu.device
            .poll(wgpu::PollType::Wait {
                submission_index: Some(idx),
                timeout: None,
            })
            .context("waiting for the capability chunk")?;
        Ok(())
    }

    fn volumes(&mut self) -> anyhow::Result<Volumes> {
        let v = self.voxels;
        let mins = self.read(&self.buffers.volumes[0], "capability minima")?;
        let args = self.read(&self.buffers.volumes[2], "capability argmins")?;
        let counts = self.read(&self.buffers.counts, "capability counts")?;
        let min = std::array::from_fn(|m| {
            mins[m * v..(m + 1) * v]
                .iter()
                .map(|&b| {
                    if b < 0x7f80_0000 {
                        f32::from_bits(b)
                    } else {
                        f32::NAN
                    }
                })
                .collect()
        });
        let argmin = std::array::from_fn(|m| args[m * v..(m + 1) * v].to_vec());
        Ok(Volumes {
            min,
            argmin,
            count: counts[..v].to_vec(),
            outside: counts[v] as u64,
            nonfinite: [
                counts[v + 1] as u64,
                counts[v + 2] as u64,
                counts[v + 3] as u64,
            ],
        })
    }
}
