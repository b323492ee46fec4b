//! Host side of `shaders/chain_rollout.wgsl`: disturbed closed-loop rollouts of a spatial (URDF) chain with the
//! position task, one per invocation, f32, advanced in rounds of [`STEPS_PER_DISPATCH`] steps by the loop the
//! planar kernel uses ([`super::rounds`]). The mathematics lives in [`crate::cpu::control`] and [`crate::sim`];
//! the kernel's header says where it differs for f32.
//!
//! Keep the `Gpu*` structs in sync with `Params`, `ChainRolloutIn` and `ChainRolloutState` in
//! shaders/chain_rollout.wgsl (tests/structure/gpu_layout.rs). The flag bits, the [`Spec`] of a pipeline, the trajectory
//! slot marker and the step of φ̇ are the planar kernel's ([`super::rollout`]).
//!
//! Divergence codes of [`GpuChainRolloutState::diverged`] (0: the rollout ran to the end):
//! - [`DIV_NONFINITE`] (1): a new q̇ or a step's increment of q stopped being finite; `div_step` is the step of
//!   the new state. The reasons of one new state are ranked as on the f64 path (`crate::sim::run::check_state`):
//!   not finite, too fast, then the fixed point's own ([`DIV_RANGE`]). Unlike the planar kernel an increment
//!   above 1 rad (m) is no divergence of its own: it is taken from q + dq in f32 (inexact, where the run is
//!   diverging anyway) so that such a run stops for the f64 path's reason;
//! - [`DIV_SINGULAR`] (2): J Jᵀ (or J H⁻¹ Jᵀ for J̄) failed the f32 rule of the spatial kernels (a Cholesky pivot
//!   below 1e-12 of its largest diagonal entry) at the start of `div_step`;
//! - [`DIV_INERTIA`] (3): H was not positive definite at the start of `div_step` (the controller's evaluation; a
//!   failure in a later RK4 stage is code 1, as planar, because its q̈ is not finite);
//! - [`DIV_SPEED`] (4): a joint speed passed [`crate::sim::MAX_SPEED`] in the new state;
//! - [`DIV_RANGE`] (5): a joint that does not wrap (prismatic, or revolute with limits) would pass ±7.5 rad (m),
//!   beyond which its fixed-point coordinate (2²⁸ per unit in an i32) cannot be held; the state is not updated
//!   and the rollout stops. Revolute joints without limits wrap by a turn beyond ±4 rad instead (as planar),
//!   which changes q by 2π and nothing else. [`reason`] maps it to [`Divergence::FixedPointRange`]. A joint with limits inside ±7.5 is flagged ([`GpuChainRolloutState::limit_joint`])
//!   before it gets there.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use anyhow::bail;
use bytemuck::{Pod, Zeroable};
use indicatif::ProgressBar;
use wgpu::util::DeviceExt;

use super::chain::{chain_kernel_source, pack, urdf_limits};
pub use super::rollout::{
    Spec, DIV_INERTIA, DIV_NONFINITE, DIV_SINGULAR, DIV_SPEED, FLAG_COMP_FRICTION, FLAG_DYN,
    FLAG_INERTIA, FLAG_PHI_DOT_ZERO, HESS_STEP_F32, MAX_POINTS, NO_TRAJ_SLOT,
};
pub use super::rounds::STEPS_PER_DISPATCH;
use super::rounds::{run_rounds, RoundBuffers, RoundGroup, RoundParams};
use super::Gpu;
use crate::model::chain::Chain;
use crate::model::SpatialArm;
use crate::sim::{Divergence, Sim, Trajectory};

pub const SHADER: &str = include_str!("../../shaders/chain_rollout.wgsl");
pub const MAX_LINKS: usize = super::MAX_LINKS;

/// A joint that does not wrap left the range of its fixed-point coordinate (module docs).
pub const DIV_RANGE: u32 = 5;
/// `GpuChainRolloutState::limit_joint` of a rollout that never left its limits.
pub const NO_LIMIT: u32 = u32::MAX;
/// Floats per case that the kernel's `probe` entry point writes (τ, ∇S, q̈ of MAX_LINKS each, then 4).
pub const PROBE_FLOATS: u32 = 3 * MAX_LINKS as u32 + 4;

/// The constants the kernel is compiled with besides the specialisation.
pub const WGSL_CONSTANTS: [super::WgslConst; 13] = [
    ("MAX_POINTS", MAX_POINTS as u32),
    ("FLAG_DYN", FLAG_DYN),
    ("FLAG_PHI_DOT_ZERO", FLAG_PHI_DOT_ZERO),
    ("FLAG_COMP_FRICTION", FLAG_COMP_FRICTION),
    ("FLAG_INERTIA", FLAG_INERTIA),
    ("DIV_NONFINITE", DIV_NONFINITE),
    ("DIV_SINGULAR", DIV_SINGULAR),
    ("DIV_INERTIA", DIV_INERTIA),
    ("DIV_SPEED", DIV_SPEED),
    ("DIV_RANGE", DIV_RANGE),
    ("NO_TRAJ_SLOT", NO_TRAJ_SLOT),
    ("NO_LIMIT", NO_LIMIT),
    ("PROBE_FLOATS", PROBE_FLOATS),
];

/// Keep in sync with `struct Params` in shaders/chain_rollout.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct GpuChainRolloutParams {
    pub rollouts: u32,
    pub step_begin: u32,
    pub step_count: u32,
    pub total_steps: u32,
    pub dt: f32,
    pub hess_h: f32,
    pub speed_limit: f32,
    pub n_points: u32,
    /// 0 hold, 1 line ([`trajectory_params`]).
    pub traj_kind: u32,
    pub traj_every: u32,
    pub traj_len: u32,
    /// The dispatch's first rollout (invocation i runs rollout `first + i`, below `rollouts`).
    pub first: u32,
    /// Diagonals of K_p and K_v (xyz, w = 0).
    pub kp: [f32; 4],
    pub kv: [f32; 4],
    pub traj: [[f32; 4]; 4],
    pub kn: [[f32; 4]; MAX_LINKS / 4],
    /// The diagonal of K (diagonal metric).
    pub kk: [[f32; 4]; MAX_LINKS / 4],
    /// The optimised points: offset in the body's frame (xyz), weight (w).
    pub points: [[f32; 4]; MAX_POINTS],
    /// Their bodies, four to a word.
    pub point_body: [[u32; 4]; MAX_POINTS / 4],
}

/// One rollout. Keep in sync with `struct ChainRolloutIn` in shaders/chain_rollout.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct GpuChainRolloutIn {
    pub q0: [f32; MAX_LINKS],
    /// The world force (N; w = 0).
    pub force: [f32; 4],
    /// The force point in its body's frame (m; w = 0).
    pub offset: [f32; 4],
    /// The force point's body (< n).
    pub body: u32,
    /// The force acts during steps on ≤ k < off (`u32::MAX`: never off).
    pub on: u32,
    pub off: u32,
    /// k_g from step `kg_on` (0 before).
    pub kg: f32,
    pub kg_on: u32,
    /// Where its trajectory is saved ([`NO_TRAJ_SLOT`]: not saved).
    pub traj_slot: u32,
    pub _pad0: u32,
    pub _pad1: u32,
}

/// A rollout's state, and at the end its result. Keep in sync with `struct ChainRolloutState` in
/// shaders/chain_rollout.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct GpuChainRolloutState {
    /// q in units of 2⁻²⁸ rad (m) ([`q_of`]).
    pub q_fix: [i32; MAX_LINKS],
    pub qd: [f32; MAX_LINKS],
    /// The last evaluated step (the end, or where it stopped).
    pub step: u32,
    /// 0, or the code of why it stopped (module docs), at `div_step`.
    pub diverged: u32,
    pub div_step: u32,
    /// max ‖e‖ over the evaluated steps and its step; Σ ‖e‖² over them.
    pub max_step: u32,
    pub max_e: f32,
    pub sum_e2: f32,
    /// The smallest joint outside its limits at the start of `limit_step`, the first evaluated step where one
    /// was ([`NO_LIMIT`]: none). The rollout runs on.
    pub limit_joint: u32,
    pub limit_step: u32,
    pub done: u32,
    pub _pad0: u32,
    pub _pad1: u32,
    pub _pad2: u32,
    /// ‖e‖ and S at the force's onset, the k_g step, the force's end and the end (before each acts).
    pub e_at: [f32; 4],
    pub s_at: [f32; 4],
}

/// The joint coordinates of a fixed-point state.
pub fn q_of(st: &GpuChainRolloutState, n: usize) -> Vec<f64> {
    st.q_fix[..n]
        .iter()
        .map(|&v| v as f64 / (1u64 << 28) as f64)
        .collect()
}

/// Why a GPU rollout stopped early, as the kernel codes it (`None` for 0: it did not).
pub fn reason(code: u32) -> Option<Divergence> {
    match code {
        DIV_RANGE => Some(Divergence::FixedPointRange),
        c => super::rollout::reason(c),
    }
}

/// The kernel's text for an n-joint chain and the pipeline `spec`.
/// The `probe` entry point of `shaders/chain_probe.wgsl` (`test-kernels` feature; its host is
/// `super::chain_probe`, which reads it from here so that the two modules import one way).
#[cfg(feature = "test-kernels")]
pub const PROBE_SHADER: &str = include_str!("../../shaders/chain_probe.wgsl");

/// The kernel's WGSL: `shaders/chain_rollout.wgsl`, the rollout skeleton `shaders/rounds.wgsl` after it, and with
/// the `test-kernels` feature the `probe` entry point of `shaders/chain_probe.wgsl`.
fn source() -> String {
    let kernel = format!("{SHADER}\n{}", super::rounds::SHADER);
    #[cfg(feature = "test-kernels")]
    return format!("{kernel}\n{PROBE_SHADER}");
    #[cfg(not(feature = "test-kernels"))]
    kernel
}

pub fn specialise_for(n: usize, spec: Spec) -> String {
    let mut consts = WGSL_CONSTANTS.to_vec();
    consts.push(("SPEC_FLAGS", spec.flags));
    consts.push(("OPTIMISED", spec.optimised as u32));
    consts.push(("N_POINTS", spec.points.min(MAX_POINTS as u32)));
    chain_kernel_source(&source(), n, 3, &consts)
}

/// The variant with the most code (optimised J̄ with the inertia metric, one point).
pub fn specialise(n: usize) -> String {
    specialise_for(n, Spec::new(FLAG_DYN | FLAG_INERTIA, true, 1))
}

/// The task reference as the kernel reads it: the kind (0 hold, 1 line) and [from, 0], [dir, 0],
/// [length, start, accel, vpeak], [t_acc, t_cruise, 0, 0] (the spatial [`super::rollout::trajectory_params`]).
pub fn trajectory_params(trajectory: &Trajectory<3>) -> (u32, [[f32; 4]; 4]) {
    let mut traj = [[0.0; 4]; 4];
    let v4 = |v: &nalgebra::SVector<f64, 3>| [v.x as f32, v.y as f32, v.z as f32, 0.0];
    match trajectory {
        Trajectory::Hold(x) => {
            traj[0] = v4(x);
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
            traj[0] = v4(from);
            traj[1] = v4(dir);
            traj[2] = [*length as f32, *start as f32, *accel as f32, *vpeak as f32];
            traj[3] = [*t_acc as f32, *t_cruise as f32, 0.0, 0.0];
            (1, traj)
        }
    }
}

/// The parameters shared by every rollout of a batch, from a template simulation (its controller, dt, steps and
/// reference; its forces, gains and q0 are per rollout, in [`GpuChainRolloutIn`]). The step of φ̇ is
/// [`HESS_STEP_F32`], the planar kernel's (the f64 path's 1e-4 would drown in f32 rounding).
pub fn params(
    sim: &Sim<3, SpatialArm>,
    rollouts: usize,
    traj_every: usize,
    traj_len: usize,
) -> anyhow::Result<GpuChainRolloutParams> {
    let n = sim.arm.n();
    if !(3..=MAX_LINKS).contains(&n) {
        bail!("the chain rollout kernel takes chains of 3 to {MAX_LINKS} joints, this one has {n}");
    }
    let c = &sim.controller;
    if c.points.len() > MAX_POINTS {
        bail!(
            "the chain rollout kernel optimises at most {MAX_POINTS} points, {} given",
            c.points.len()
        );
    }
    if matches!(c.inverse, crate::cpu::inverse::Inverse::Weighted(_)) {
        bail!("the chain rollout kernel implements J⁺ and J̄; run weighted inverses on the CPU path (--cpu)");
    }
    let mut p = GpuChainRolloutParams::zeroed();
    p.rollouts = rollouts as u32;
    p.total_steps = sim.steps as u32;
    p.dt = sim.dt as f32;
    p.hess_h = HESS_STEP_F32;
    p.speed_limit = crate::sim::MAX_SPEED as f32;
    p.n_points = c.points.len() as u32;
    p.traj_every = traj_every.max(1) as u32;
    p.traj_len = traj_len as u32;
    p.kp = [c.kp.x as f32, c.kp.y as f32, c.kp.z as f32, 0.0];
    p.kv = [c.kv.x as f32, c.kv.y as f32, c.kv.z as f32, 0.0];
    (p.traj_kind, p.traj) = trajectory_params(&sim.trajectory);
    for k in 0..n {
        p.kn[k / 4][k % 4] = c.kn[k] as f32;
        p.kk[k / 4][k % 4] = c.k[k] as f32;
    }
    for (i, wp) in c.points.iter().enumerate() {
        let o = wp.at.offset;
        p.points[i] = [o[0] as f32, o[1] as f32, o[2] as f32, wp.weight as f32];
        p.point_body[i / 4][i % 4] = wp.at.body as u32;
    }
    Ok(p)
}

/// The pipeline flags of a controller ([`Spec::new`] takes them with the optimisation and the points).
pub fn flags(c: &crate::cpu::control::Controller<3, crate::model::ChainPoint>) -> u32 {
    use crate::cpu::control::{Metric, PhiDot};
    let mut f = 0;
    if matches!(c.inverse, crate::cpu::inverse::Inverse::Dyn) {
        f |= FLAG_DYN;
    }
    if c.phi_dot == PhiDot::Zero {
        f |= FLAG_PHI_DOT_ZERO;
    }
    if c.compensate_friction {
        f |= FLAG_COMP_FRICTION;
    }
    if c.metric == Metric::Inertia {
        f |= FLAG_INERTIA;
    }
    f
}

/// A run of consecutive inputs that share one pipeline and one set of parameters (their `rollouts` and `first`
/// are set by [`ChainRolloutKernel::run`]; `traj_len` must be the same in every group of a run).
#[derive(Debug, Clone)]
pub struct ChainGroup {
    pub spec: Spec,
    pub range: std::ops::Range<usize>,
    pub params: GpuChainRolloutParams,
}

impl RoundParams for GpuChainRolloutParams {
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

/// The rollout kernel for one chain: its packed words (with the URDF limits) and its pipelines, compiled on
/// first use per [`Spec`] and entry point.
pub struct ChainRolloutKernel<'g> {
    pub(super) gpu: &'g Gpu,
    pub(super) chain_buf: wgpu::Buffer,
    pipelines: Mutex<HashMap<(Spec, &'static str), Arc<wgpu::ComputePipeline>>>,
    pub(super) n: usize,
}

impl<'g> ChainRolloutKernel<'g> {
    pub fn new(gpu: &'g Gpu, chain: &Chain) -> anyhow::Result<Self> {
        let n = chain.n();
        if !(3..=MAX_LINKS).contains(&n) {
            bail!("the chain rollout kernel takes chains of 3 to {MAX_LINKS} joints, this one has {n}");
        }
        let words = pack(chain, &urdf_limits(chain));
        let chain_buf = gpu
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("chain"),
                contents: bytemuck::cast_slice(&words),
                // the kernel's `var<uniform> CHAIN` (sized CHAIN_HEADER + CHAIN_STRIDE·N words, what `pack` writes)
                usage: wgpu::BufferUsages::UNIFORM,
            });
        Ok(ChainRolloutKernel {
            gpu,
            chain_buf,
            pipelines: Mutex::new(HashMap::new()),
            n,
        })
    }

    /// Rollouts per dispatch on this kernel's device (the planar rule, [`super::rollout::device_rollouts`],
    /// capped by one storage binding of these states).
    pub fn capacity(&self) -> usize {
        let l = self.gpu.device.limits();
        let by_binding =
            l.max_storage_buffer_binding_size / std::mem::size_of::<GpuChainRolloutState>() as u64;
        let wg = super::WORKGROUP as usize;
        super::rollout::device_rollouts(self.gpu)
            .min(by_binding as usize)
            .max(wg)
    }

    pub(super) fn pipeline(
        &self,
        spec: Spec,
        entry: &'static str,
    ) -> anyhow::Result<Arc<wgpu::ComputePipeline>> {
        let mut cache = self.pipelines.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(p) = cache.get(&(spec, entry)) {
            return Ok(p.clone());
        }
        // SAFETY: every index is in bounds by construction: loops run to the compile-time N ≤ MAX_LINKS, M = 3
        // or N_POINTS ≤ MAX_POINTS (`params`), the chain buffer holds CHAIN_HEADER + CHAIN_STRIDE·N words
        // (`pack`), bodies are < N (the sim's points are resolved on the chain; `run` and `probe` check the
        // inputs'), rollout ids are below `rollouts` ≤ the buffers' lengths, trajectory slots and probe cases
        // index buffers sized for them.
        let mut p = unsafe {
            self.gpu.trusted_compute_pipelines(
                "chain_rollout",
                specialise_for(self.n, spec),
                &[entry],
            )?
        };
        let p = Arc::new(p.remove(0));
        cache.insert((spec, entry), p.clone());
        Ok(p)
    }

    /// Rollouts per dispatch ([`ChainRolloutKernel::capacity`]) are the caller's to respect; `run` refuses more
    /// than one buffer holds.
    pub(super) fn check_bodies(&self, inputs: &[GpuChainRolloutIn]) -> anyhow::Result<()> {
        if let Some(i) = inputs.iter().position(|i| i.body as usize >= self.n) {
            bail!(
                "rollout {i}: force point body {} on a {}-joint chain",
                inputs[i].body,
                self.n
            );
        }
        Ok(())
    }

    /// Runs `inputs` to the end and returns their final states and the saved trajectories (`slots` ×
    /// `traj_len` samples of 3 + n floats: t, ‖e‖, S, q), as [`super::rollout::RolloutKernel::run`].
    pub fn run(
        &self,
        inputs: &[GpuChainRolloutIn],
        groups: &[ChainGroup],
        slots: usize,
        bar: &ProgressBar,
    ) -> anyhow::Result<(Vec<GpuChainRolloutState>, Vec<f32>)> {
        if inputs.is_empty() || groups.is_empty() {
            return Ok((Vec::new(), Vec::new()));
        }
        self.check_bodies(inputs)?;
        let mut rounds = Vec::with_capacity(groups.len());
        for g in groups.iter().filter(|g| !g.range.is_empty()) {
            rounds.push(RoundGroup {
                pipeline: self.pipeline(g.spec, "main")?,
                range: g.range.clone(),
                params: g.params,
            });
        }
        let bufs = RoundBuffers {
            leading: &[&self.chain_buf],
            inputs,
            slots,
            sample_floats: 3 + self.n,
        };
        run_rounds(self.gpu, "chain rollout", &rounds, bufs, bar)
    }
}
