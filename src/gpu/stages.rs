//! Host side of `shaders/stages.wgsl`: runs one group of the prelude's functions (`shaders/arm.wgsl`) per case,
//! one case per invocation, and reads back what they computed. It exists for `tests/gpu_kernels/gpu_stages.rs`, which holds
//! each function against its f64 twin in [`crate::cpu`], so that a failure names the function ("H is off")
//! rather than a measure at a grid cell.
//!
//! Keep the `Gpu*` structs in sync with `StageParams`, `StageIn` and `StageOut` in shaders/stages.wgsl
//! (tests/structure/gpu_layout.rs).

use anyhow::{bail, Context};
use bytemuck::{Pod, Zeroable};
use wgpu::util::DeviceExt;

use super::{Gpu, MAX_LINKS};

pub const SHADER: &str = include_str!("../../shaders/stages.wgsl");

/// Which of the prelude's functions a dispatch runs (`STAGE_*` in the WGSL), and what it writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum Stage {
    /// `kinematics`, `body_point`, `jac_x`, `gram`, `singular_f32`, `force_sums`, `sigma_max` of K: p, J, X,
    /// and in `small` [r, s, singular], [G, det G], [M, det M], K, A.
    Kinematics = 0,
    /// `inertia`, `h_entry`, `solve`, `h_mul`: H, L, H⁻¹ v, H v, ok.
    Inertia = 1,
    /// `sigma_max` and `top_singular` of `m`: `small` [σ_max, σ₁], [u₁, v₁].
    Singular = 2,
    /// `atan2_acc(m.x, m.y)` and `acos_acc(m.z)`: `small[0]`.
    Angles = 3,
    /// `grad_s` at the body point: ∇s in `vec`.
    Gradient = 4,
    /// `coriolis`: h(q, q̇) in `vec`.
    Coriolis = 5,
    /// `accel`: q̈ in `vec`, ok.
    Dynamics = 6,
    /// `reference`: `small` \[x, ẋ\], \[ẍ\].
    Reference = 7,
}

impl Stage {
    pub const ALL: [Stage; 8] = [
        Stage::Kinematics,
        Stage::Inertia,
        Stage::Singular,
        Stage::Angles,
        Stage::Gradient,
        Stage::Coriolis,
        Stage::Dynamics,
        Stage::Reference,
    ];

    /// The name of its constant in the WGSL.
    pub fn wgsl_name(self) -> &'static str {
        match self {
            Stage::Kinematics => "STAGE_KINEMATICS",
            Stage::Inertia => "STAGE_INERTIA",
            Stage::Singular => "STAGE_SINGULAR",
            Stage::Angles => "STAGE_ANGLES",
            Stage::Gradient => "STAGE_GRADIENT",
            Stage::Coriolis => "STAGE_CORIOLIS",
            Stage::Dynamics => "STAGE_DYNAMICS",
            Stage::Reference => "STAGE_REFERENCE",
        }
    }
}

/// Keep in sync with `struct StageParams` in shaders/stages.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct GpuStageParams {
    pub stage: u32,
    pub cases: u32,
    pub _pad0: u32,
    pub _pad1: u32,
}

/// One case: an arm and the inputs of every stage. Keep in sync with `struct StageIn` in shaders/stages.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct GpuStageIn {
    /// length, mass, com, inertia of each link
    pub links: [[f32; 4]; MAX_LINKS],
    pub q: [f32; MAX_LINKS],
    pub qd: [f32; MAX_LINKS],
    /// The right-hand side of the solve ([`Stage::Inertia`]) or the joint torques ([`Stage::Dynamics`]).
    pub v: [f32; MAX_LINKS],
    pub friction: [f32; MAX_LINKS],
    /// The reference as [`super::rollout::trajectory_params`] packs it.
    pub traj: [[f32; 4]; 3],
    /// [`Stage::Singular`]: the 2×2 matrix [[m0, m1], [m2, m3]]; [`Stage::Angles`]: atan2(m0, m1), acos(m2).
    pub m: [f32; 4],
    pub payload: f32,
    pub gravity: f32,
    /// The body point of [`Stage::Kinematics`] and [`Stage::Gradient`], link from 0 (< n).
    pub point_link: u32,
    pub point_dist: f32,
    /// The time of [`Stage::Reference`].
    pub t: f32,
    pub traj_kind: u32,
    pub _pad0: u32,
    pub _pad1: u32,
}

/// What one case's stage computed; see [`Stage`] for which fields each writes. Keep in sync with
/// `struct StageOut` in shaders/stages.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct GpuStageOut {
    pub small: [[f32; 4]; 5],
    /// p_0…p_n as (x, y) pairs.
    pub p: [f32; 2 * MAX_LINKS + 2],
    /// J, column k at 2k, 2k + 1.
    pub j: [f32; 2 * MAX_LINKS],
    /// X = H⁻¹ Jᵀ, row k at 2k, 2k + 1.
    pub x: [f32; 2 * MAX_LINKS],
    /// H, row-major with a row stride of MAX_LINKS.
    pub h: [f32; MAX_LINKS * MAX_LINKS],
    /// The Cholesky factor L of H, laid out as `h`.
    pub l: [f32; MAX_LINKS * MAX_LINKS],
    pub vec: [f32; MAX_LINKS],
    /// [`Stage::Inertia`]: H v (`h_mul`).
    pub hv: [f32; MAX_LINKS],
    /// H positive definite (1/0).
    pub ok: u32,
    pub _pad0: u32,
}

/// The constants [`specialise`] writes into the kernel.
pub fn wgsl_constants() -> Vec<super::WgslConst> {
    Stage::ALL
        .iter()
        .map(|&s| (s.wgsl_name(), s as u32))
        .collect()
}

/// The specialised shader text for an n-link arm.
pub fn specialise(n: usize) -> String {
    super::kernel_source(SHADER, n, &wgsl_constants())
}

/// The compiled stage kernel for one arm size.
pub struct StageKernel<'g> {
    gpu: &'g Gpu,
    pipeline: wgpu::ComputePipeline,
    n: usize,
}

impl<'g> StageKernel<'g> {
    pub fn new(gpu: &'g Gpu, n: usize) -> anyhow::Result<Self> {
        if !(1..=MAX_LINKS).contains(&n) {
            bail!("the stage kernel takes arms of 1 to {MAX_LINKS} links, not {n}");
        }
        // SAFETY: every index is in bounds by construction: loops run to the compile-time N ≤ MAX_LINKS (the
        // length of every per-joint array), the case index is below `cases` (the buffers' length, set in
        // `run`), and point links are < N (checked in `run`). Compiled like the production kernels, so that the
        // tests see the same code generation.
        let pipeline = unsafe { gpu.trusted_compute_pipeline("stages", specialise(n))? };
        Ok(StageKernel { gpu, pipeline, n })
    }

    /// Runs `stage` on every case and returns what it computed, one [`GpuStageOut`] per case.
    pub fn run(&self, stage: Stage, cases: &[GpuStageIn]) -> anyhow::Result<Vec<GpuStageOut>> {
        if cases.is_empty() {
            return Ok(Vec::new());
        }
        if let Some(c) = cases.iter().find(|c| c.point_link as usize >= self.n) {
            bail!(
                "point link {} on a {}-link arm",
                c.point_link as usize,
                self.n
            );
        }
        let gpu = self.gpu;
        let dev = &gpu.device;
        let params = GpuStageParams {
            stage: stage as u32,
            cases: cases.len() as u32,
            _pad0: 0,
            _pad1: 0,
        };
        let params_buf = dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("stage params"),
            contents: bytemuck::bytes_of(&params),
            usage: wgpu::BufferUsages::UNIFORM,
        });
        let in_buf = dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("stage inputs"),
            contents: bytemuck::cast_slice(cases),
            usage: wgpu::BufferUsages::STORAGE,
        });
        let size = (cases.len() * std::mem::size_of::<GpuStageOut>()) as u64;
        // poisoned: an output the stage forgets to write reads back as NaN
        let out_buf = gpu.poisoned_output("stage results", size);
        let staging = dev.create_buffer(&wgpu::BufferDescriptor {
            label: Some("stage readback"),
            size,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let layout = self.pipeline.get_bind_group_layout(0);
        let bind = gpu.bind_buffers("stages", &layout, &[&params_buf, &in_buf, &out_buf])?;
        let mut enc = gpu.dispatch("stages", &self.pipeline, &bind, cases.len() as u32);
        enc.copy_buffer_to_buffer(&out_buf, 0, &staging, 0, size);
        let idx = gpu.queue.submit([enc.finish()]);
        let slice = staging.slice(..);
        gpu.map_read(&slice, idx, "stage results")?;
        let out = {
            let view = slice
                .get_mapped_range()
                .context("reading the stage results")?;
            bytemuck::cast_slice::<u8, GpuStageOut>(&view).to_vec()
        };
        staging.unmap();
        Ok(out)
    }
}
