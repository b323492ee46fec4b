//! What a sweep of a spatial arm's self-motion manifold computes (`docs/math.md#the-redundant-space`, "The redundant space of a
//! target"), and the [`ManifoldEngine`] trait that the WGSL kernel ([`crate::gpu::manifold`]) and the f64 twin
//! implement, so that the driver names neither.
//!
//! **Coverage.** A spatial chain has no closed form for its redundant space 𝒜(x_d), so it is covered by a grid
//! over chosen *free* joints (C order, numpy's `linspace` per axis, [`Axis`]), and at every cell the other,
//! *solved* joints are found by Newton's method from each of a fixed list of *seeds* (several seeds reach the
//! several branches). A *sample* is one (cell, seed) pair, flat index `cell · seeds + seed`.
//!
//! **Newton's method** ([`Newton`]; the same on both engines, the f64 twin in `crate::cpu::manifold` documents
//! it once): starting from q = (free values of the cell, solved values of the seed), `iterations` damped
//! least-squares steps on the solved joints only, q_S ← q_S + J_Sᵀ (J_S J_Sᵀ + λ² I)⁻¹ e(q), where J_S holds the
//! task Jacobian's columns of the solved joints and e is the task error: x_d − x(q) (position task), stacked with
//! ½ vee(R_d Rᵀ − R R_dᵀ) (pose task; zero exactly where R = R_d within a half turn). Every sample runs the same
//! number of steps (no early exit: on a GPU the whole SIMD group would wait for its slowest lane anyway). A
//! sample is in 𝒜 when, after the steps, ‖x_d − x(q)‖ ≤ `tol_pos`, the rotation angle of R_d Rᵀ is ≤ `tol_rot`
//! (pose task), every joint is within its limits and H is positive definite; its measures are then those of
//! [`crate::spec::MEASURES`] at q, for each force point.

use crate::cpu::arm::{Arm, Task};
use crate::cpu::ik::Axis;
use crate::model::chain::ChainPoint;

/// A sample in 𝒜.
pub const STATUS_VALID: u8 = 0;
/// Newton's method did not reach the target within the tolerances.
pub const STATUS_NOT_CONVERGED: u8 = 1;
/// It did, outside the joint limits.
pub const STATUS_OUTSIDE_LIMITS: u8 = 2;
/// It did, within the limits, where the measures are undefined (J_S J_Sᵀ, J Jᵀ or H singular in the engine's precision).
pub const STATUS_SINGULAR: u8 = 3;

/// The parameters of Newton's method on the solved joints.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Newton {
    /// Steps per sample (all of them taken).
    pub iterations: u32,
    /// λ of the damped least-squares step (m).
    pub damping: f64,
    /// The largest position residual of a sample in 𝒜 (m).
    pub tol_pos: f64,
    /// The largest rotation angle residual of a sample in 𝒜 (rad, pose task).
    pub tol_rot: f64,
}

/// What a manifold sweep computes.
#[derive(Debug, Clone)]
pub struct ManifoldSpec {
    /// The chain and its task ([`Task::Position`] or [`Task::Pose`]).
    pub arm: Arm,
    /// The held tip position x_d (world, m).
    pub target: [f64; 3],
    /// The held tip orientation R_d (world; rows), pose task only.
    pub target_rot: Option<[[f64; 3]; 3]>,
    /// The free joints (indices into q, ascending) and their grid axes, one per free joint.
    pub free: Vec<usize>,
    pub axes: Vec<Axis>,
    /// The solved joints (the others, ascending).
    pub solved: Vec<usize>,
    /// The seeds: each the start values of the solved joints, in the order of `solved`.
    pub seeds: Vec<Vec<f64>>,
    /// Per joint, [lower, upper] (±∞ where unlimited or with `--limits none`).
    pub limits: Vec<[f64; 2]>,
    /// The force points.
    pub points: Vec<ChainPoint>,
    /// The unit force direction F̃₀ of ψ_F (world).
    pub force_dir: [f64; 3],
    pub newton: Newton,
}

impl ManifoldSpec {
    /// Grid cells (the product of the axes' counts).
    pub fn cells(&self) -> u64 {
        self.axes.iter().map(|a| a.count as u64).product()
    }

    /// Samples: cells × seeds.
    pub fn samples(&self) -> u64 {
        self.cells() * self.seeds.len() as u64
    }

    /// The free joints' values at flat cell `cell` (C order, the last axis fastest).
    pub fn free_values(&self, mut cell: u64) -> Vec<f64> {
        let mut v = vec![0.0; self.axes.len()];
        for (k, a) in self.axes.iter().enumerate().rev() {
            v[k] = a.value((cell % a.count as u64) as usize);
            cell /= a.count as u64;
        }
        v
    }

    /// The configuration at which Newton's method starts for sample `i`.
    pub fn start(&self, i: u64) -> Vec<f64> {
        let s = self.seeds.len() as u64;
        let mut q = vec![0.0; self.arm.n()];
        for (&j, v) in self.free.iter().zip(self.free_values(i / s)) {
            q[j] = v;
        }
        for (&j, &v) in self.solved.iter().zip(&self.seeds[(i % s) as usize]) {
            q[j] = v;
        }
        q
    }

    /// The task dimension m (3 or 6).
    pub fn m(&self) -> usize {
        self.arm.task.m()
    }

    /// Whether the task holds the orientation too.
    pub fn pose(&self) -> bool {
        self.arm.task == Task::Pose
    }

    /// The held tip as the f64 twin reads it.
    pub fn twin_target(&self) -> crate::cpu::manifold::Target {
        crate::cpu::manifold::Target {
            pos: glam::DVec3::from_array(self.target),
            rot: self
                .target_rot
                .map(|rows| glam::DMat3::from_cols_array_2d(&rows).transpose()),
        }
    }

    /// The sweep as the f64 twin reads it ([`crate::cpu::manifold::Problem`]).
    pub fn problem(&self) -> crate::cpu::manifold::Problem<'_> {
        crate::cpu::manifold::Problem {
            arm: &self.arm,
            target: self.twin_target(),
            solved: &self.solved,
            limits: &self.limits,
            points: &self.points,
            force_dir: glam::DVec3::from_array(self.force_dir),
            iterations: self.newton.iterations,
            damping: self.newton.damping,
            tol_pos: self.newton.tol_pos,
            tol_rot: self.newton.tol_rot,
        }
    }

    /// The flat cell and seed of sample `i`.
    pub fn cell_seed(&self, i: u64) -> (u64, usize) {
        let s = self.seeds.len() as u64;
        (i / s, (i % s) as usize)
    }

    /// The grid multi-index of flat cell `cell` (C order).
    pub fn unravel(&self, mut cell: u64) -> Vec<usize> {
        let mut idx = vec![0; self.axes.len()];
        for (k, a) in self.axes.iter().enumerate().rev() {
            idx[k] = (cell % a.count as u64) as usize;
            cell /= a.count as u64;
        }
        idx
    }
}

impl Newton {
    /// The defaults of a sweep, chosen to converge in f32 on the GPU as in f64: 40 steps, λ = 10⁻³ m,
    /// 10⁻⁵ m and 10⁻⁴ rad.
    pub const DEFAULT: Newton = Newton {
        iterations: 40,
        damping: 1e-3,
        tol_pos: 1e-5,
        tol_rot: 1e-4,
    };
}

/// What an engine computed for samples `start .. start + count`: per sample its status, its configuration q
/// (n values: where Newton's method ended, whatever the status) and, per force point, the five measures
/// (`values[(i · points + p) · 5 + m]`, NaN unless the status is [`STATUS_VALID`]).
#[derive(Debug, Clone, PartialEq)]
pub struct ManifoldChunk {
    pub start: u64,
    pub status: Vec<u8>,
    pub q: Vec<f32>,
    pub values: Vec<f32>,
}

/// Who computes the samples of a manifold sweep: the GPU kernel or the f64 twin.
pub trait ManifoldEngine {
    /// The most samples one call may ask for.
    fn max_chunk(&self) -> usize;
    /// Computes samples `start .. start + count` of `spec`.
    fn run(
        &mut self,
        spec: &ManifoldSpec,
        start: u64,
        count: usize,
    ) -> anyhow::Result<ManifoldChunk>;
}

/// The configurations of a grid over every joint of `arm` within `limits` (`counts` values per joint, C order),
/// as a manifold spec with every joint free, one empty seed and no Newton step: the spatial kernel then evaluates
/// the measures at given configurations (the benchmark and the validation). Its statuses say whether each
/// configuration holds `target`, which is irrelevant there; the measures come from
/// `crate::gpu::manifold::ManifoldKernel::run_unmasked`.
pub fn joint_grid(
    arm: Arm,
    limits: Vec<[f64; 2]>,
    counts: &[usize],
    point: ChainPoint,
    force_dir: [f64; 3],
) -> ManifoldSpec {
    let n = arm.n();
    let axes = (0..n)
        .map(|k| Axis {
            lo: limits[k][0],
            hi: limits[k][1],
            count: counts[k],
        })
        .collect();
    ManifoldSpec {
        arm,
        target: [0.0; 3],
        target_rot: None,
        free: (0..n).collect(),
        axes,
        solved: Vec::new(),
        seeds: vec![Vec::new()],
        limits,
        points: vec![point],
        force_dir,
        newton: Newton {
            iterations: 0,
            damping: 1e-3,
            tol_pos: 1e-5,
            tol_rot: 1e-4,
        },
    }
}

/// The manifold sweep of a [`joint_grid`] `grid` holding `target`: the `solved` joints (ascending) solved from
/// `seeds` [`kronecker_seeds`] over their limits, the others free on their axes of the grid, 40 Newton steps (the
/// benchmark's and the validation's sweep of the Panda).
pub fn solved_from_grid(
    mut grid: ManifoldSpec,
    target: [f64; 3],
    solved: &[usize],
    seeds: usize,
) -> ManifoldSpec {
    let n = grid.arm.n();
    grid.target = target;
    grid.free = (0..n).filter(|k| !solved.contains(k)).collect();
    grid.solved = (0..n).filter(|k| solved.contains(k)).collect();
    grid.axes = grid.free.iter().map(|&k| grid.axes[k]).collect();
    grid.seeds = kronecker_seeds(&grid.solved, &grid.limits, seeds);
    grid.newton.iterations = 40;
    grid
}

/// `count` seeds for the `solved` joints within `limits`: the Kronecker (R_d) sequence u_c = frac((i + ½) α_c)
/// with α_c = 1/φ_d^(c+1), φ_d the positive root of x^(d+1) = x + 1 (Roberts 2018), mapped onto each joint's
/// range. Deterministic, with no random state.
pub fn kronecker_seeds(solved: &[usize], limits: &[[f64; 2]], count: usize) -> Vec<Vec<f64>> {
    let d = solved.len().max(1);
    let mut phi: f64 = 2.0;
    for _ in 0..64 {
        phi = (1.0 + phi).powf(1.0 / (d as f64 + 1.0));
    }
    (0..count)
        .map(|i| {
            solved
                .iter()
                .enumerate()
                .map(|(c, &k)| {
                    let u = ((i as f64 + 0.5) / phi.powi(c as i32 + 1)).fract();
                    limits[k][0] + (limits[k][1] - limits[k][0]) * u
                })
                .collect()
        })
        .collect()
}
