//! Host side of `shaders/chain_stages.wgsl`: runs every function of the spatial prelude (`shaders/chain.wgsl`)
//! once per case, on one chain, and reads back what they computed. It exists for `tests/gpu_kernels/gpu_chain_stages.rs`,
//! which holds each function against its f64 twin in [`crate::cpu`], so that a failure names the function.
//!
//! Keep the `Gpu*` structs in sync with `ChainStageParams`, `ChainStageIn` and `ChainStageOut` in
//! shaders/chain_stages.wgsl (tests/structure/gpu_layout.rs).

use anyhow::{bail, Context};
use bytemuck::{Pod, Zeroable};
use wgpu::util::DeviceExt;

use super::chain::{chain_kernel_source, pack};
use super::{Gpu, MAX_LINKS};
use crate::model::chain::Chain;

pub const SHADER: &str = include_str!("../../shaders/chain_stages.wgsl");

/// Keep in sync with `struct ChainStageParams` in shaders/chain_stages.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct GpuChainStageParams {
    pub cases: u32,
    pub _pad0: u32,
    pub _pad1: u32,
    pub _pad2: u32,
}

/// One case. Keep in sync with `struct ChainStageIn` in shaders/chain_stages.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct GpuChainStageIn {
    pub q: [f32; MAX_LINKS],
    pub qd: [f32; MAX_LINKS],
    /// The right-hand side of `chain_solve`, and the torques of `chain_accel`.
    pub v: [f32; MAX_LINKS],
    /// A 3×3 matrix (rows, w unused) for `sigma_max3`.
    pub m: [[f32; 4]; 3],
    /// The force point's offset in its body's frame (w unused) and the unit force direction.
    pub offset: [f32; 4],
    pub dir: [f32; 4],
    /// The force point's body (< n).
    pub body: u32,
    pub _pad0: u32,
    pub _pad1: u32,
    pub _pad2: u32,
}

/// What one case computed. Keep in sync with `struct ChainStageOut` in shaders/chain_stages.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct GpuChainStageOut {
    /// `chain_frames`: each body's world origin (w = 0).
    pub pos: [[f32; 4]; MAX_LINKS],
    /// `chain_columns` of the tip (linear, angular) and of the force point (linear).
    pub jt_lin: [[f32; 4]; MAX_LINKS],
    pub jt_ang: [[f32; 4]; MAX_LINKS],
    pub jf_lin: [[f32; 4]; MAX_LINKS],
    /// `chain_tip_rotation`, rows.
    pub tip_rot: [[f32; 4]; 3],
    pub tip: [f32; 4],
    pub point: [f32; 4],
    /// `chain_measures`: ψ⁺, ψ̄, ψ_F⁺, ψ̄_F.
    pub measures: [f32; 4],
    /// [s, sigma_max3(m), chain_inertia ok (1/0), singular (1/0)].
    pub small: [f32; 4],
    /// `chain_h`, row-major with a row stride of MAX_LINKS.
    pub h: [f32; MAX_LINKS * MAX_LINKS],
    /// `chain_solve(v)`.
    pub hinv_v: [f32; MAX_LINKS],
    /// `chain_rnea` with gravity (h + g) and without (h).
    pub rnea_g: [f32; MAX_LINKS],
    pub rnea_h: [f32; MAX_LINKS],
    /// `chain_point_acceleration` of the tip after `chain_motion` without gravity: J̇q̇ of the tip (w = 0).
    pub tip_acc: [f32; 4],
    /// `chain_accel(qd, v)`: q̈ under the torques v.
    pub qdd: [f32; MAX_LINKS],
}

/// The specialised shader text for an n-joint chain with an m-dimensional task.
pub fn specialise(n: usize, m: usize) -> String {
    chain_kernel_source(SHADER, n, m, &[])
}

/// The compiled stage kernel for one chain and task dimension.
pub struct ChainStageKernel<'g> {
    gpu: &'g Gpu,
    pipeline: wgpu::ComputePipeline,
    chain: Vec<[f32; 4]>,
    n: usize,
}

impl<'g> ChainStageKernel<'g> {
    /// The kernel for `chain` with an m-dimensional task (3 or 6) and per-joint `limits`.
    pub fn new(gpu: &'g Gpu, chain: &Chain, m: usize, limits: &[[f64; 2]]) -> anyhow::Result<Self> {
        let n = chain.n();
        if !(1..=MAX_LINKS).contains(&n) || !(m == 3 || m == 6) {
            bail!("the chain stage kernel takes 1 to {MAX_LINKS} joints and m = 3 or 6, not n = {n}, m = {m}");
        }
        // SAFETY: loops run to the compile-time N ≤ MAX_LINKS (every per-joint array's length) or M ≤ 6, the
        // chain buffer holds CHAIN_HEADER + CHAIN_STRIDE·N words (`pack`), the case index is below `cases` (the
        // buffers' length) and point bodies are < N (checked in `run`).
        let pipeline = unsafe { gpu.trusted_compute_pipeline("chain_stages", specialise(n, m))? };
        Ok(ChainStageKernel {
            gpu,
            pipeline,
            chain: pack(chain, limits),
            n,
        })
    }

    /// Runs the prelude on every case and returns what it computed.
    pub fn run(&self, cases: &[GpuChainStageIn]) -> anyhow::Result<Vec<GpuChainStageOut>> {
        if cases.is_empty() {
            return Ok(Vec::new());
        }
        if let Some(c) = cases.iter().find(|c| c.body as usize >= self.n) {
            bail!("force point body {} on a {}-joint chain", c.body, self.n);
        }
        let gpu = self.gpu;
        let dev = &gpu.device;
        let params = GpuChainStageParams {
            cases: cases.len() as u32,
            _pad0: 0,
            _pad1: 0,
            _pad2: 0,
        };
        let init = |label, contents: &[u8], usage| {
            dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents,
                usage,
            })
        };
        let params_buf = init(
            "chain stage params",
            bytemuck::bytes_of(&params),
            wgpu::BufferUsages::UNIFORM,
        );
        let chain_buf = init(
            "chain",
            bytemuck::cast_slice(&self.chain),
            wgpu::BufferUsages::STORAGE,
        );
        let in_buf = init(
            "chain stage inputs",
            bytemuck::cast_slice(cases),
            wgpu::BufferUsages::STORAGE,
        );
        let size = (cases.len() * std::mem::size_of::<GpuChainStageOut>()) as u64;
        // poisoned: an output the stage forgets to write reads back as NaN
        let out_buf = gpu.poisoned_output("chain stage results", size);
        let staging = dev.create_buffer(&wgpu::BufferDescriptor {
            label: Some("chain stage readback"),
            size,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let layout = self.pipeline.get_bind_group_layout(0);
        let bind = gpu.bind_buffers(
            "chain_stages",
            &layout,
            &[&params_buf, &chain_buf, &in_buf, &out_buf],
        )?;
        let mut enc = gpu.dispatch("chain_stages", &self.pipeline, &bind, cases.len() as u32);
        enc.copy_buffer_to_buffer(&out_buf, 0, &staging, 0, size);
        let idx = gpu.queue.submit([enc.finish()]);
        let slice = staging.slice(..);
        gpu.map_read(&slice, idx, "chain stage results")?;
        let out = {
            let view = slice
                .get_mapped_range()
                .context("reading the chain stage results")?;
            bytemuck::cast_slice::<u8, GpuChainStageOut>(&view).to_vec()
        };
        staging.unmap();
        Ok(out)
    }
}
