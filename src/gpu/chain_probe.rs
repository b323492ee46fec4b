//! Host side of `shaders/chain_probe.wgsl`, the chain rollout kernel's test entry point (`test-kernels` feature):
//! one controller evaluation per case, the stages of a rollout's first step, for
//! `tests/gpu_kernels/gpu_chain_rollouts_match_the_f64_path.rs`.

use anyhow::{bail, Context};
use bytemuck::Zeroable;
use wgpu::util::DeviceExt;

use super::chain_rollout::{
    ChainRolloutKernel, GpuChainRolloutIn, GpuChainRolloutParams, GpuChainRolloutState, Spec,
    PROBE_FLOATS,
};
use super::MAX_LINKS;

/// The probe's entry point, appended to `shaders/chain_rollout.wgsl` in builds with the feature.
pub use super::chain_rollout::PROBE_SHADER as SHADER;

/// What the `probe` entry point computed for one case (one controller evaluation at t = 0).
#[derive(Debug, Clone, PartialEq)]
pub struct ChainProbe {
    pub tau: Vec<f32>,
    /// ∇S at q (the weighted sum over the optimised points, before K).
    pub grad: Vec<f32>,
    /// q̈ of the first RK4 stage under τ + J_Fᵀ F₀ (the force where `on` = 0).
    pub qdd: Vec<f32>,
    pub e_norm: f32,
    pub s: f32,
    /// 0, or the divergence code of the controller.
    pub code: u32,
}

impl ChainRolloutKernel<'_> {
    /// One controller evaluation per input at q0, q̇ = `qd[i]`, t = 0 and k_g = `kg` (the kernel's `probe` entry:
    /// the stages of the first step, for the tests).
    pub fn probe(
        &self,
        spec: Spec,
        params: &GpuChainRolloutParams,
        inputs: &[GpuChainRolloutIn],
        qd: &[[f32; MAX_LINKS]],
    ) -> anyhow::Result<Vec<ChainProbe>> {
        if inputs.len() != qd.len() {
            bail!("{} probe inputs with {} speeds", inputs.len(), qd.len());
        }
        if inputs.is_empty() {
            return Ok(Vec::new());
        }
        self.check_bodies(inputs)?;
        let (gpu, dev) = (self.gpu, &self.gpu.device);
        let pipeline = self.pipeline(spec, "probe")?;
        let mut p = *params;
        p.first = 0;
        p.rollouts = inputs.len() as u32;
        let init = |label, contents: &[u8], usage| {
            dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents,
                usage,
            })
        };
        let states: Vec<GpuChainRolloutState> = qd
            .iter()
            .map(|v| GpuChainRolloutState {
                qd: *v,
                ..Zeroable::zeroed()
            })
            .collect();
        let storage = wgpu::BufferUsages::STORAGE;
        let params_buf = init(
            "chain probe params",
            bytemuck::bytes_of(&p),
            wgpu::BufferUsages::UNIFORM,
        );
        let in_buf = init("chain probe inputs", bytemuck::cast_slice(inputs), storage);
        let state_buf = init("chain probe states", bytemuck::cast_slice(&states), storage);
        let size = (inputs.len() * PROBE_FLOATS as usize * 4) as u64;
        // poisoned: an output the stage forgets to write reads back as NaN
        let out_buf = gpu.poisoned_output("chain probe results", size);
        let layout = pipeline.get_bind_group_layout(0);
        let bind = gpu.bind_buffers(
            "chain probe",
            &layout,
            &[&params_buf, &self.chain_buf, &in_buf, &state_buf, &out_buf],
        )?;
        let enc = gpu.dispatch("chain probe", &pipeline, &bind, inputs.len() as u32);
        gpu.queue.submit([enc.finish()]);
        let out: Vec<f32> = super::rounds::read(gpu, &out_buf, size).context("the chain probe")?;
        let n = self.n;
        Ok(out
            .chunks(PROBE_FLOATS as usize)
            .map(|c| ChainProbe {
                tau: c[..n].to_vec(),
                grad: c[n..2 * n].to_vec(),
                qdd: c[2 * n..3 * n].to_vec(),
                e_norm: c[3 * n],
                s: c[3 * n + 1],
                code: c[3 * n + 2] as u32,
            })
            .collect())
    }
}
