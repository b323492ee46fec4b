//! The host loop shared by the rollout kernels (`shaders/rollout.wgsl`, planar, and `shaders/chain_rollout.wgsl`,
//! spatial): the inputs, the zeroed states and the trajectory buffer, one dispatch per group of rollouts (its own
//! pipeline and parameters), rounds of [`STEPS_PER_DISPATCH`] steps until the last step, and the read-back. Its
//! device side is [`SHADER`] (`shaders/rounds.wgsl`), the skeleton both kernels append: the step loop, the records
//! of a step and the fixed-point q, with each kernel supplying its control and its RK4 step.
//!
//! Each kernel binds its parameters at binding 0, then the buffers the caller passes (`leading`: the chain of a
//! spatial kernel; none for the planar one), then the inputs, the states and the trajectories.

use std::sync::Arc;

use anyhow::{bail, Context};
use bytemuck::Pod;
use indicatif::ProgressBar;
use wgpu::util::DeviceExt;

use super::Gpu;

/// The rollout skeleton both kernels append to their own WGSL (`shaders/rounds.wgsl`).
pub const SHADER: &str = include_str!("../../shaders/rounds.wgsl");

/// Steps per dispatch: short enough for a responsive device.
pub const STEPS_PER_DISPATCH: u32 = 100;

/// The parameters of a rollout kernel as the rounds set them.
pub trait RoundParams: Pod {
    /// The group's rollouts: invocation i runs rollout `first + i`, below `end`.
    fn set_range(&mut self, first: u32, end: u32);
    /// The round's first step and its number of steps.
    fn set_round(&mut self, begin: u32, count: u32);
    fn total_steps(&self) -> u32;
    /// Saved samples per selected rollout.
    fn traj_len(&self) -> u32;
}

/// A run of consecutive inputs with one pipeline and one set of parameters.
pub struct RoundGroup<P> {
    pub pipeline: Arc<wgpu::ComputePipeline>,
    pub range: std::ops::Range<usize>,
    pub params: P,
}

/// The buffers of one run of a rollout kernel.
pub struct RoundBuffers<'a, I> {
    /// Bound after the parameters, before the inputs.
    pub leading: &'a [&'a wgpu::Buffer],
    pub inputs: &'a [I],
    /// Saved trajectories and the floats of one sample (t, ‖e‖, s, q).
    pub slots: usize,
    pub sample_floats: usize,
}

/// Runs `groups` (covering the inputs, one trajectory length) to the end and returns the final states (of type
/// `S`, zeroed before the first dispatch) and the saved trajectories (`slots` × `traj_len` samples).
pub fn run_rounds<P: RoundParams, I: Pod, S: Pod>(
    gpu: &Gpu,
    label: &str,
    groups: &[RoundGroup<P>],
    bufs: RoundBuffers<I>,
    bar: &ProgressBar,
) -> anyhow::Result<(Vec<S>, Vec<f32>)> {
    let dev = &gpu.device;
    let inputs = bufs.inputs;
    if inputs.is_empty() {
        return Ok((Vec::new(), Vec::new()));
    }
    let traj_samples = groups.first().map_or(0, |g| g.params.traj_len() as usize);
    if groups
        .iter()
        .any(|g| g.params.traj_len() as usize != traj_samples)
        || groups.iter().map(|g| g.range.len()).sum::<usize>() != inputs.len()
    {
        bail!("the {label} groups do not cover the inputs with one trajectory length");
    }
    let n = inputs.len();
    let state_bytes = (n * std::mem::size_of::<S>()) as u64;
    if state_bytes > dev.limits().max_storage_buffer_binding_size {
        bail!("{n} rollouts do not fit one buffer; run them in smaller batches");
    }
    let in_buf = dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("rollout inputs"),
        contents: bytemuck::cast_slice(inputs),
        usage: wgpu::BufferUsages::STORAGE,
    });
    let zeros = vec![S::zeroed(); n];
    let state_buf = dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("rollout states"),
        contents: bytemuck::cast_slice(&zeros),
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
    });
    let traj_len = (bufs.slots * traj_samples * bufs.sample_floats).max(1);
    if (traj_len * 4) as u64 > dev.limits().max_storage_buffer_binding_size {
        bail!(
            "{} saved trajectories of {} samples do not fit one GPU buffer; save fewer \
             (save_trajectories) or decimate more (trajectory_every)",
            bufs.slots,
            traj_samples
        );
    }
    let traj_buf = dev.create_buffer(&wgpu::BufferDescriptor {
        label: Some("rollout trajectories"),
        size: (traj_len * 4) as u64,
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
        mapped_at_creation: false,
    });
    let mut shared: Vec<&wgpu::Buffer> = bufs.leading.to_vec();
    shared.extend([&in_buf, &state_buf, &traj_buf]);
    let mut dispatches = dispatches(gpu, label, groups, &shared)?;
    let total_steps = groups
        .iter()
        .map(|g| g.params.total_steps())
        .max()
        .unwrap_or(0);
    advance(gpu, label, &mut dispatches, total_steps, bar)?;
    let states: Vec<S> = read(gpu, &state_buf, state_bytes)?;
    let traj: Vec<f32> = if bufs.slots > 0 {
        read(gpu, &traj_buf, (traj_len * 4) as u64)?
    } else {
        Vec::new()
    };
    Ok((states, traj))
}

/// One group's dispatch: its pipeline, parameters and bindings.
struct Dispatch<P> {
    pipeline: Arc<wgpu::ComputePipeline>,
    params_buf: wgpu::Buffer,
    bind: wgpu::BindGroup,
    params: P,
    count: u32,
}

/// One [`Dispatch`] per non-empty group: its parameters (`first` and `rollouts` its range) and their buffer,
/// bound before the `shared` buffers.
fn dispatches<P: RoundParams>(
    gpu: &Gpu,
    label: &str,
    groups: &[RoundGroup<P>],
    shared: &[&wgpu::Buffer],
) -> anyhow::Result<Vec<Dispatch<P>>> {
    let dev = &gpu.device;
    let mut out = Vec::new();
    for g in groups.iter().filter(|g| !g.range.is_empty()) {
        let params_buf = dev.create_buffer(&wgpu::BufferDescriptor {
            label: Some("rollout params"),
            size: std::mem::size_of::<P>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let layout = g.pipeline.get_bind_group_layout(0);
        let mut all: Vec<&wgpu::Buffer> = vec![&params_buf];
        all.extend(shared);
        let bind = gpu.bind_buffers(label, &layout, &all)?;
        let mut p = g.params;
        p.set_range(g.range.start as u32, g.range.end as u32);
        out.push(Dispatch {
            pipeline: g.pipeline.clone(),
            params_buf,
            bind,
            params: p,
            count: g.range.len() as u32,
        });
    }
    Ok(out)
}

/// Submits rounds until every rollout reached the last step: each round advances every group
/// [`STEPS_PER_DISPATCH`] steps (one dispatch per group, one submission), and the one that reaches the last
/// step also evaluates the final state.
fn advance<P: RoundParams>(
    gpu: &Gpu,
    label: &str,
    dispatches: &mut [Dispatch<P>],
    total_steps: u32,
    bar: &ProgressBar,
) -> anyhow::Result<()> {
    let dev = &gpu.device;
    let mut begin = 0u32;
    loop {
        let mut enc =
            dev.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some(label) });
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some(label),
                timestamp_writes: None,
            });
            for d in dispatches.iter_mut() {
                d.params.set_round(begin, STEPS_PER_DISPATCH);
                gpu.queue
                    .write_buffer(&d.params_buf, 0, bytemuck::bytes_of(&d.params));
                let groups = d.count.div_ceil(super::WORKGROUP);
                let gx = groups.min(dev.limits().max_compute_workgroups_per_dimension);
                pass.set_pipeline(&d.pipeline);
                pass.set_bind_group(0, &d.bind, &[]);
                pass.dispatch_workgroups(gx, groups.div_ceil(gx), 1);
            }
        }
        let idx = gpu.queue.submit([enc.finish()]);
        dev.poll(wgpu::PollType::Wait {
            submission_index: Some(idx),
            timeout: None,
        })
        .with_context(|| format!("waiting for the {label} kernel"))?;
        let steps = STEPS_PER_DISPATCH.min(total_steps.saturating_sub(begin));
        let n: u64 = dispatches.iter().map(|d| d.count as u64).sum();
        bar.inc(steps as u64 * n);
        begin += STEPS_PER_DISPATCH;
        if begin >= total_steps {
            break;
        }
    }
    Ok(())
}

/// Copies `size` bytes of `buf` back to the host.
pub fn read<T: Pod>(gpu: &Gpu, buf: &wgpu::Buffer, size: u64) -> anyhow::Result<Vec<T>> {
    let dev = &gpu.device;
    let staging = dev.create_buffer(&wgpu::BufferDescriptor {
        label: Some("rollout readback"),
        size,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let mut enc = dev.create_command_encoder(&wgpu::CommandEncoderDescriptor {
        label: Some("rollout readback"),
    });
    enc.copy_buffer_to_buffer(buf, 0, &staging, 0, size);
    let idx = gpu.queue.submit([enc.finish()]);
    let slice = staging.slice(..);
    gpu.map_read(&slice, idx, "rollout results")?;
    let out = {
        let view = slice
            .get_mapped_range()
            .context("reading the rollout results")?;
        bytemuck::cast_slice::<u8, T>(&view).to_vec()
    };
    staging.unmap();
    Ok(out)
}
