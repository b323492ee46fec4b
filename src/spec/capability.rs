//! What a workspace capability map computes (`forcesweep capability`), the sample stream both engines draw, the
//! voxel grid the tips are binned into, and the [`CapabilityEngine`] trait that the WGSL kernel
//! ([`crate::gpu::capability`]) and the f64 twin ([`crate::capability::twin`]) implement, so that the driver
//! ([`crate::capability`]) names neither.
//!
//! **The sample stream.** Sample i (0-based, below 2³²) has the joint values q_k = lo_k + (hi_k − lo_k)·u_k,
//! k = 0…n−1, with u_k the Kronecker (R_n) low-discrepancy sequence of Roberts (2018) in 32-bit fixed point:
//! x_k = (i + 1)·A_k mod 2³² (a wrapping u32 multiply), u_k = (x_k >> 8) / 2²⁴ (exact in f32 and f64), and
//! A_k = ⌊frac(φ_n^−(k+1))·2³²⌋ with φ_n the positive root of x^(n+1) = x + 1. The f32 kernel forms q_k in f32,
//! the f64 twin in f64, from the same u_k. [lo_k, hi_k] is the URDF `<limit>` of joint k; a continuous joint
//! (no limits) spans [−π, π].
//!
//! **Voxels.** The tip position p (the tip frame's origin) falls in voxel (⌊(p_x − o_x)/h⌋, ⌊(p_y − o_y)/h⌋,
//! ⌊(p_z − o_z)/h⌋) of a box with corner o, edge h and shape (nx, ny, nz), flat index (ix·ny + iy)·nz + iz
//! (C order over x, y, z). The box covers every reachable tip ([`VoxelGrid::around`]), and the base (the world
//! origin) sits at a voxel centre.
//!
//! **Per voxel** the engines keep, for each of [`MEASURES`] (s, ψ⁺, ψ̄ at the force point), the least finite
//! value over the samples binned there and the smallest sample index that attains it, and the number of samples
//! binned there. Both are independent of how the samples are split into chunks.

use std::f64::consts::PI;

use crate::cpu::arm::Arm;
use crate::model::chain::{ChainPoint, JointKind};

/// The measures of a capability map, in volume order: s (eq. 31), ψ for J⁺ and ψ for J̄ (eq. 18).
pub const MEASURES: [&str; 3] = ["s", "psi_pinv", "psi_dyn"];

/// No sample: the argmin of a voxel without a finite value.
pub const NO_SAMPLE: u32 = u32::MAX;

/// The most samples one run may take: indices below 2³² − 1, so that i + 1 fits the u32 multiply.
pub const MAX_SAMPLES: u64 = u32::MAX as u64;

/// The positive root φ_n of x^(n+1) = x + 1 (the generalised golden ratio of R_n; φ_1 is the golden ratio).
pub fn phi(n: usize) -> f64 {
    let e = (n + 1) as f64;
    let mut x = 2.0f64;
    for _ in 0..200 {
        x = (1.0 + x).powf(1.0 / e);
    }
    x
}

/// The stream's multipliers A_k = ⌊frac(φ_n^−(k+1))·2³²⌋, k = 0…n−1.
pub fn multipliers(n: usize) -> Vec<u32> {
    let g = phi(n);
    (0..n)
        .map(|k| {
            let a = g.powi(-(k as i32 + 1));
            ((a - a.floor()) * 4_294_967_296.0).floor() as u32
        })
        .collect()
}

/// u_k of sample `i` for multiplier `a`, as the 24-bit integer (x >> 8) (u = that / 2²⁴).
pub fn unit_bits(i: u64, a: u32) -> u32 {
    ((i as u32).wrapping_add(1)).wrapping_mul(a) >> 8
}

/// 2²⁴.
pub const UNIT: f64 = 16_777_216.0;

/// The voxel box: corner `origin` (m), edge `size` (m) and `shape` (nx, ny, nz).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct VoxelGrid {
    pub origin: [f64; 3],
    pub size: f64,
    pub shape: [usize; 3],
}

impl VoxelGrid {
    /// The box of edge `size` around every point within `reach` of `centre`, with `base` at a voxel centre and
    /// one voxel of margin on every side; `None` where its voxel count overflows.
    pub fn around(centre: [f64; 3], reach: f64, base: [f64; 3], size: f64) -> Option<VoxelGrid> {
        let mut origin = [0.0; 3];
        let mut shape = [0usize; 3];
        for a in 0..3 {
            let (lo, hi) = (centre[a] - reach - size, centre[a] + reach + size);
            let below = ((base[a] - lo) / size - 0.5).ceil().max(0.0);
            origin[a] = base[a] - (below + 0.5) * size;
            let n = ((hi - origin[a]) / size).ceil().max(1.0);
            if !n.is_finite() || n > u32::MAX as f64 {
                return None;
            }
            shape[a] = n as usize;
        }
        let g = VoxelGrid {
            origin,
            size,
            shape,
        };
        g.checked_voxels().map(|_| g)
    }

    fn checked_voxels(&self) -> Option<usize> {
        self.shape
            .iter()
            .try_fold(1usize, |acc, &n| acc.checked_mul(n))
            .filter(|&v| v <= u32::MAX as usize)
    }

    /// nx · ny · nz.
    pub fn voxels(&self) -> usize {
        self.shape.iter().product()
    }

    /// The voxel of a point (f64), as a flat index; `None` outside the box.
    pub fn index(&self, p: [f64; 3]) -> Option<usize> {
        let mut flat = 0usize;
        for a in 0..3 {
            let c = ((p[a] - self.origin[a]) / self.size).floor();
            if !(c >= 0.0 && c < self.shape[a] as f64) {
                return None;
            }
            flat = flat * self.shape[a] + c as usize;
        }
        Some(flat)
    }

    /// The (ix, iy, iz) of a flat index.
    pub fn unflatten(&self, mut v: usize) -> [usize; 3] {
        let [_, ny, nz] = self.shape;
        let iz = v % nz;
        v /= nz;
        [v / ny, v % ny, iz]
    }

    /// The lower corner of voxel (ix, iy, iz).
    pub fn corner(&self, c: [usize; 3]) -> [f64; 3] {
        [0, 1, 2].map(|a| self.origin[a] + c[a] as f64 * self.size)
    }

    /// The centre of voxel (ix, iy, iz).
    pub fn centre(&self, c: [usize; 3]) -> [f64; 3] {
        [0, 1, 2].map(|a| self.origin[a] + (c[a] as f64 + 0.5) * self.size)
    }
}

/// Joint k's sampled range: its URDF limits, or [−π, π] for a continuous joint; `Err` names a joint that has
/// neither.
pub fn joint_ranges(arm: &Arm) -> Result<Vec<[f64; 2]>, String> {
    arm.chain
        .joints
        .iter()
        .map(|j| match (&j.limits, j.continuous, j.kind) {
            (_, true, JointKind::Revolute) => Ok([-PI, PI]),
            (Some(l), _, _) if l.lower.is_finite() && l.upper.is_finite() && l.lower <= l.upper => {
                Ok([l.lower, l.upper])
            }
            _ => Err(format!(
                "joint {} has no finite <limit lower upper>: the joint space to sample is unbounded",
                j.name
            )),
        })
        .collect()
}

/// An upper bound on the distance of the tip from the first joint's origin: the distances between successive
/// joints and to the tip, summed, plus the largest travel of every prismatic joint.
pub fn reach_bound(arm: &Arm, ranges: &[[f64; 2]]) -> f64 {
    let travel: f64 = arm
        .chain
        .joints
        .iter()
        .zip(ranges)
        .filter(|(j, _)| j.kind == JointKind::Prismatic)
        .map(|(_, r)| r[0].abs().max(r[1].abs()))
        .sum();
    arm.reach() + travel
}

/// What a capability map computes.
#[derive(Debug, Clone)]
pub struct CapabilitySpec {
    /// The chain (its task is the tip position).
    pub arm: Arm,
    /// The force point A_F.
    pub point: ChainPoint,
    /// Per joint, the sampled range [lo, hi].
    pub ranges: Vec<[f64; 2]>,
    /// The stream's multipliers ([`multipliers`]).
    pub multipliers: Vec<u32>,
    pub grid: VoxelGrid,
    /// Samples 0 … samples − 1 are taken.
    pub samples: u64,
}

impl CapabilitySpec {
    pub fn n(&self) -> usize {
        self.arm.n()
    }

    /// Sample `i`'s joint values in f64.
    pub fn q(&self, i: u64) -> Vec<f64> {
        self.ranges
            .iter()
            .zip(&self.multipliers)
            .map(|(r, &a)| r[0] + (r[1] - r[0]) * (unit_bits(i, a) as f64 / UNIT))
            .collect()
    }
}

/// The volumes of a map: per measure of [`MEASURES`] and voxel the least finite value (NaN where the voxel has
/// none) and the smallest sample index attaining it ([`NO_SAMPLE`] where none), and per voxel the samples binned
/// there; with the samples that fell outside the box and, per measure, the samples whose value was not finite.
#[derive(Debug, Clone, PartialEq)]
pub struct Volumes {
    pub min: [Vec<f32>; 3],
    pub argmin: [Vec<u32>; 3],
    pub count: Vec<u32>,
    pub outside: u64,
    pub nonfinite: [u64; 3],
}

/// Who computes a map: the WGSL kernel or the f64 twin. Chunks are computed in any order of calls to
/// [`CapabilityEngine::run`]; the volumes, read once at the end, do not depend on how the samples were split.
pub trait CapabilityEngine {
    /// The most samples one call of [`CapabilityEngine::run`] takes.
    fn max_chunk(&self) -> usize;
    /// Computes samples `start .. start + count` into the volumes.
    fn run(&mut self, start: u64, count: usize) -> anyhow::Result<()>;
    /// The volumes so far.
    fn volumes(&mut self) -> anyhow::Result<Volumes>;
}
