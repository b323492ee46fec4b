//! Host side of `shaders/rollout.wgsl`: thousands of disturbed closed-loop rollouts at once, one per invocation,
//! advanced in dispatches of a bounded number of steps (so no dispatch runs long enough to trip a watchdog).
//! The mathematics lives in [`crate::cpu::control`] and [`crate::sim`].
//!
//! Keep the `Gpu*` structs in sync with `Params`, `RolloutIn` and `RolloutState` in shaders/rollout.wgsl
//! (tests/structure/gpu_layout.rs). The limits, flag and divergence codes are written into the WGSL from the constants
//! here ([`specialise`]).

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use anyhow::bail;
use bytemuck::{Pod, Zeroable};
use indicatif::ProgressBar;

use super::rounds::{run_rounds, RoundBuffers, RoundGroup, RoundParams};
use super::Gpu;
use crate::sim::{Divergence, Sim, Trajectory};

pub const SHADER: &str = include_str!("../../shaders/rollout.wgsl");
pub const MAX_LINKS: usize = super::MAX_LINKS;
/// Most optimised points (`MAX_POINTS` in the WGSL).
pub const MAX_POINTS: usize = 8;
/// ∇S is analytic in the kernel as on the f64 path (0 marks it, like `Gradient::from_step`); the derivative of
/// ∇S along q̇ is a central difference whose f32 step is larger than the f64 path's 1e-4, which would drown in
/// rounding.
pub const GRAD_STEP_F32: f32 = 0.0;
pub const HESS_STEP_F32: f32 = 1e-2;

/// Bits of `GpuRolloutIn::flags` (`FLAG_*` in the WGSL).
pub const FLAG_DYN: u32 = 1;
pub const FLAG_PHI_DOT_ZERO: u32 = 2;
pub const FLAG_COMP_FRICTION: u32 = 4;
/// The inertia metric K = H⁻¹ of φ = k_g K ∇S (`crate::cpu::control::Metric::Inertia`).
pub const FLAG_INERTIA: u32 = 8;

/// The kernel's codes in `GpuRolloutState::diverged` for why a rollout stopped early (`DIV_*` in the WGSL;
/// 0 = it did not).
pub const DIV_NONFINITE: u32 = 1;
pub const DIV_SINGULAR: u32 = 2;
pub const DIV_INERTIA: u32 = 3;
pub const DIV_SPEED: u32 = 4;

/// `GpuRolloutIn::traj_slot` of a rollout whose trajectory is not saved (`NO_TRAJ_SLOT` in the WGSL).
pub const NO_TRAJ_SLOT: u32 = u32::MAX;

/// The constants [`specialise`] writes into the kernel.
pub const WGSL_CONSTANTS: [super::WgslConst; 10] = [
    ("MAX_POINTS", MAX_POINTS as u32),
    ("FLAG_DYN", FLAG_DYN),
    ("FLAG_PHI_DOT_ZERO", FLAG_PHI_DOT_ZERO),
    ("FLAG_COMP_FRICTION", FLAG_COMP_FRICTION),
    ("FLAG_INERTIA", FLAG_INERTIA),
    ("DIV_NONFINITE", DIV_NONFINITE),
    ("DIV_SINGULAR", DIV_SINGULAR),
    ("DIV_INERTIA", DIV_INERTIA),
    ("DIV_SPEED", DIV_SPEED),
    ("NO_TRAJ_SLOT", NO_TRAJ_SLOT),
];

/// Keep in sync with `struct Params` in shaders/rollout.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct GpuRolloutParams {
    pub rollouts: u32,
    pub step_begin: u32,
    pub step_count: u32,
    pub total_steps: u32,
    pub dt: f32,
    pub hess_h: f32,
    pub gravity: f32,
    pub payload: f32,
    pub n_points: u32,
    pub traj_kind: u32,
    pub traj_every: u32,
    pub traj_len: u32,
    pub speed_limit: f32,
    /// The dispatch's first rollout (invocation i runs rollout `first + i`, below `rollouts`).
    pub first: u32,
    pub _pad1: u32,
    pub _pad2: u32,
    pub kp: [f32; 4],
    pub traj: [[f32; 4]; 3],
    pub kn: [[f32; 4]; MAX_LINKS / 4],
    pub kk: [[f32; 4]; MAX_LINKS / 4],
    pub friction: [[f32; 4]; MAX_LINKS / 4],
    pub links: [[f32; 4]; MAX_LINKS],
    pub points: [[f32; 4]; MAX_POINTS],
}

/// Keep in sync with `struct RolloutIn` in shaders/rollout.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct GpuRolloutIn {
    pub q0: [f32; MAX_LINKS],
    pub fx: f32,
    pub fy: f32,
    pub link: u32,
    pub dist: f32,
    pub on: u32,
    pub off: u32,
    pub kg: f32,
    pub kg_on: u32,
    pub flags: u32,
    pub traj_slot: u32,
    pub _pad0: u32,
    pub _pad1: u32,
}

/// Keep in sync with `struct RolloutState` in shaders/rollout.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct GpuRolloutState {
    pub q_fix: [i32; MAX_LINKS],
    pub qd: [f32; MAX_LINKS],
    pub step: u32,
    pub diverged: u32,
    pub div_step: u32,
    pub max_step: u32,
    pub max_e: f32,
    pub sum_e2: f32,
    pub _pad0: u32,
    pub done: u32,
    pub e_at: [f32; 4],
    pub s_at: [f32; 4],
}

/// Why a GPU rollout stopped early, as the kernel codes it (`None` for 0: it did not).
pub fn reason(code: u32) -> Option<Divergence> {
    match code {
        DIV_NONFINITE => Some(Divergence::NotFinite),
        DIV_SINGULAR => Some(Divergence::Singular(None)),
        DIV_INERTIA => Some(Divergence::InertiaNotPd(None)),
        DIV_SPEED => Some(Divergence::Speed(None)),
        _ => None,
    }
}

/// What a pipeline of the rollout kernel is specialised on: the `FLAG_*` bits shared by every rollout of its
/// dispatches (`SPEC_FLAGS` in the WGSL), their number of optimised points (`N_POINTS`) and whether they optimise (`OPTIMISED`; without, the kernel has no
/// gradient code, and the flags that only the gradient reads are dropped from the key).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Spec {
    pub flags: u32,
    pub optimised: bool,
    /// The optimised points (`N_POINTS`: their loops are unrolled; ≤ [`MAX_POINTS`]).
    pub points: u32,
}

impl Spec {
    /// The specialisation of rollouts with `flags` and `points` optimised points, optimising or not (the key
    /// of one pipeline).
    pub fn new(flags: u32, optimised: bool, points: usize) -> Spec {
        let flags = if optimised {
            flags
        } else {
            flags & (FLAG_DYN | FLAG_COMP_FRICTION)
        };
        Spec {
            flags,
            optimised,
            points: points as u32,
        }
    }
}

/// The specialised shader text for an n-link arm, with [`WGSL_CONSTANTS`], for optimised rollouts of J̄ with the
/// inertia metric (the variant with the most code; [`specialise_for`] gives any other).
pub fn specialise(n: usize) -> String {
    specialise_for(n, Spec::new(FLAG_DYN | FLAG_INERTIA, true, 1))
}

/// The shader text of the pipeline `spec` for an n-link arm: [`WGSL_CONSTANTS`], then `SPEC_FLAGS`,
/// `OPTIMISED` and `N_POINTS`.
pub fn specialise_for(n: usize, spec: Spec) -> String {
    let mut consts = WGSL_CONSTANTS.to_vec();
    consts.push(("SPEC_FLAGS", spec.flags));
    consts.push(("OPTIMISED", spec.optimised as u32));
    consts.push(("N_POINTS", spec.points.min(MAX_POINTS as u32)));
    super::kernel_source(&format!("{SHADER}\n{}", super::rounds::SHADER), n, &consts)
}

/// The task reference as the kernels read it (arm.wgsl's `reference`): the kind (0 hold, 1 line) and
/// [from.x, from.y, dir.x, dir.y], [length, start, accel, vpeak], [t_acc, t_cruise, 0, 0].
pub fn trajectory_params(trajectory: &Trajectory) -> (u32, [[f32; 4]; 3]) {
    let mut traj = [[0.0; 4]; 3];
    match *trajectory {
        Trajectory::Hold(x) => {
            traj[0] = [x.x as f32, x.y as f32, 0.0, 0.0];
            (0, traj)
        }
        Trajectory::Line {
            from,
            dir,
            length,
            start,
            accel,
            vpeak,
            t_acc,
            t_cruise,
        } => {
            traj[0] = [from.x as f32, from.y as f32, dir.x as f32, dir.y as f32];
            traj[1] = [length as f32, start as f32, accel as f32, vpeak as f32];
            traj[2] = [t_acc as f32, t_cruise as f32, 0.0, 0.0];
            (1, traj)
        }
    }
}

/// The parameters shared by every rollout of a batch, from a template simulation.
pub fn params(
    sim: &Sim,
    rollouts: usize,
    traj_every: usize,
    traj_len: usize,
) -> anyhow::Result<GpuRolloutParams> {
    let m = &sim.model;
    let n = m.n();
    if !(3..=MAX_LINKS).contains(&n) {
        bail!("the rollout kernel takes arms of 3 to {MAX_LINKS} links, this one has {n}");
    }
    let c = &sim.controller;
    if c.points.len() > MAX_POINTS {
        bail!(
            "the rollout kernel optimises at most {MAX_POINTS} points, {} given",
            c.points.len()
        );
    }
    if matches!(c.inverse, crate::cpu::inverse::Inverse::Weighted(_)) {
        bail!(
            "the rollout kernel implements J⁺ and J̄; run weighted inverses on the CPU path (--cpu)"
        );
    }
    let mut p = GpuRolloutParams::zeroed();
    p.rollouts = rollouts as u32;
    p.total_steps = sim.steps as u32;
    p.dt = sim.dt as f32;
    p.hess_h = HESS_STEP_F32;
    p.gravity = m.gravity as f32;
    p.payload = m.payload as f32;
    p.n_points = c.points.len() as u32;
    p.traj_every = traj_every.max(1) as u32;
    p.traj_len = traj_len as u32;
    p.speed_limit = crate::sim::MAX_SPEED as f32;
    p.kp = [c.kp.x as f32, c.kp.y as f32, c.kv.x as f32, c.kv.y as f32];
    (p.traj_kind, p.traj) = trajectory_params(&sim.trajectory);
    for k in 0..n {
        p.kn[k / 4][k % 4] = c.kn[k] as f32;
        p.kk[k / 4][k % 4] = c.k[k] as f32;
        p.friction[k / 4][k % 4] = m.links[k].friction as f32;
        let l = &m.links[k];
        p.links[k] = [
            l.length as f32,
            l.mass as f32,
            l.com as f32,
            l.inertia as f32,
        ];
    }
    for (i, wp) in c.points.iter().enumerate() {
        p.points[i] = [wp.at.link as f32, wp.at.dist as f32, wp.weight as f32, 0.0];
    }
    Ok(p)
}

/// The rollout kernel for one arm size: its pipelines, compiled on first use per [`Spec`].
pub struct RolloutKernel<'g> {
    gpu: &'g Gpu,
    pipelines: Mutex<HashMap<Spec, Arc<wgpu::ComputePipeline>>>,
    n: usize,
}

pub use super::rounds::STEPS_PER_DISPATCH;

/// Rollouts that keep a discrete GPU busy in one dispatch: 2¹⁷. An H100 holds 132 SMs × 2048 resident
/// invocations = 270 k, and this kernel's registers (its private arrays: positions, H's factor, three gradients)
/// leave it about half of them, ~128 k, so that a study of 64 k paired disturbances fills it and one of 512 (1 024
/// rollouts) fills under 1 %.
pub const DISCRETE_ROLLOUTS: usize = 1 << 17;
/// The same for an integrated GPU: 2¹⁵.
pub const INTEGRATED_ROLLOUTS: usize = 1 << 15;
/// Per CPU core for a CPU adapter (lavapipe: 8-wide SIMD across invocations, a few workgroups per thread): 4 096.
pub const CPU_ROLLOUTS_PER_CORE: usize = 4096;

/// Rollouts per dispatch on `gpu` (the rule of [`DISCRETE_ROLLOUTS`] and its siblings by device type, capped by the
/// adapter's limits: one storage binding holds every state, and the workgroups fit two grid dimensions).
pub fn device_rollouts(gpu: &Gpu) -> usize {
    let target = match gpu.adapter.device_type.as_str() {
        "IntegratedGpu" => INTEGRATED_ROLLOUTS,
        "Cpu" => {
            let cores = std::thread::available_parallelism().map_or(1, |c| c.get());
            CPU_ROLLOUTS_PER_CORE * cores
        }
        _ => DISCRETE_ROLLOUTS,
    };
    let l = gpu.device.limits();
    let by_binding =
        l.max_storage_buffer_binding_size / std::mem::size_of::<GpuRolloutState>() as u64;
    let wg = super::WORKGROUP as u64;
    let by_grid = (l.max_compute_workgroups_per_dimension as u64).pow(2) * wg;
    (target as u64).min(by_binding).min(by_grid).max(wg) as usize
}

/// A run of consecutive kernel inputs that share one pipeline and one set of parameters (their `rollouts`
/// and `first` are set by [`RolloutKernel::run`]; `traj_len` must be the same in every group of a run).
#[derive(Debug, Clone)]
pub struct Group {
    pub spec: Spec,
    pub range: std::ops::Range<usize>,
    pub params: GpuRolloutParams,
}

impl<'g> RolloutKernel<'g> {
    pub fn new(gpu: &'g Gpu, n: usize) -> anyhow::Result<Self> {
        Ok(RolloutKernel {
            gpu,
            pipelines: Mutex::new(HashMap::new()),
            n,
        })
    }

    /// Rollouts per dispatch on this kernel's device ([`device_rollouts`]).
    pub fn capacity(&self) -> usize {
        device_rollouts(self.gpu)
    }

    fn pipeline(&self, spec: Spec) -> anyhow::Result<Arc<wgpu::ComputePipeline>> {
        let mut cache = self.pipelines.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(p) = cache.get(&spec) {
            return Ok(p.clone());
        }
        // SAFETY: every index is in bounds by construction: loops run to the compile-time N or to n_points
        // (≤ MAX_POINTS, checked in `params`), point links are < N (checked when the study is resolved), rollout
        // ids are < the buffers' lengths (`rollouts` of each dispatch ≤ the inputs), and trajectory slots index a
        // buffer sized for them.
        let p = Arc::new(unsafe {
            self.gpu
                .trusted_compute_pipeline("rollout", specialise_for(self.n, spec))?
        });
        cache.insert(spec, p.clone());
        Ok(p)
    }

    /// Runs `inputs` to the end and returns their final states and the saved trajectories (`slots` ×
    /// `traj_len` samples of 3 + n floats: t, ‖e‖, s, q). `groups` cut the inputs into runs of one pipeline and
    /// one set of parameters each (covering them); each group is dispatched on its own, so that no workgroup
    /// mixes two specialisations, and every group advances in the same submissions ([`super::rounds`]).
    pub fn run(
        &self,
        inputs: &[GpuRolloutIn],
        groups: &[Group],
        slots: usize,
        bar: &ProgressBar,
    ) -> anyhow::Result<(Vec<GpuRolloutState>, Vec<f32>)> {
        if inputs.is_empty() || groups.is_empty() {
            return Ok((Vec::new(), Vec::new()));
        }
        let mut rounds = Vec::with_capacity(groups.len());
        // an empty group is never dispatched, so its pipeline is not compiled
        for g in groups.iter().filter(|g| !g.range.is_empty()) {
            rounds.push(RoundGroup {
                pipeline: self.pipeline(g.spec)?,
                range: g.range.clone(),
                params: g.params,
            });
        }
        let bufs = RoundBuffers {
            leading: &[],
            inputs,
            slots,
            sample_floats: 3 + self.n,
        };
        run_rounds(self.gpu, "rollout", &rounds, bufs, bar)
    }
}

impl RoundParams for GpuRolloutParams {
    fn set_range(&mut self, first: u32, end: u32) {
        self.first = first;
        self.rollouts = end;
    }

    fn set_round(&mut self, begin: u32, count: u32) {
        self.step_begin = begin;
        self.step_count = count;
    }

    fn total_steps(&self) -> u32 {
        self.total_steps
    }

    fn traj_len(&self) -> u32 {
        self.traj_len
    }
}
