//! How a manifold sweep covers 𝒜(x_d) when the flags do not say: which joints are free (the grid's axes) and
//! which are solved, the grid, and the seeds.
//!
//! - **Reference point.** The mid-limit configuration (the middle of each joint's URDF limits, 0 where a joint
//!   has none) projected onto 𝒜 by f64 damped least squares on every joint ([`crate::cpu::manifold::project`]).
//! - **Solved joints** (without `--free`): the m-subset of the joints whose columns of J at the reference point
//!   are best conditioned (the largest σ_min, [`crate::cpu::manifold::best_conditioned_columns`]): Newton's
//!   method on them is best conditioned there, and the free ones move the arm through 𝒜 most independently. The
//!   free joints are the others. With `--free`, the solved ones are the joints not named (more than m when fewer
//!   than n − m are named: the seeds then sample the rest of the manifold).
//! - **Grid** (without `--grid`): d = |free| axes of G = ⌊2^(16/d)⌋ values each (clamped to 2…4096), about 2¹⁶
//!   cells: 16 per axis for d = 4, 256 for d = 2, 4096 for d = 1. Each axis spans its joint's range.
//! - **Range** of a joint: its limits (with `--limits urdf`, where it has them), otherwise [−π, π] for a revolute
//!   joint and [−1, 1] m for a prismatic one.
//! - **Seeds** (8 without `--seeds`): the reference point's solved values first, then points k = 1, 2, … of the
//!   Halton sequence (bases 2, 3, 5, … per solved joint) scaled into the solved joints' ranges: deterministic,
//!   low-discrepancy, no random state.

use serde::Serialize;

use crate::cpu::arm::Arm;
use crate::cpu::ik::Axis;
use crate::cpu::manifold::{best_conditioned_columns, halton, project, Target, PRIMES};
use crate::model::chain::JointKind;
use crate::spec::manifold::Newton;

/// The seeds without `--seeds`.
pub const DEFAULT_SEEDS: usize = 8;
/// The grid's size without `--grid`: about 2¹⁶ cells.
pub const DEFAULT_CELLS_LOG2: f64 = 16.0;
/// Most values per axis of the default grid.
pub const DEFAULT_AXIS_MAX: usize = 4096;

/// The coverage of a sweep, as `summary.json` and `run.json` record it.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct CoverageRecord {
    /// `default` (chosen as the module says) or `flags` (`--free` given).
    pub chosen: String,
    pub free: Vec<String>,
    pub solved: Vec<String>,
    pub axes: Vec<AxisRecord>,
    /// Each seed's start values of the solved joints (in the order of `solved`).
    pub seeds: Vec<Vec<f64>>,
    pub seed_rule: String,
    /// The reference point (all n joints, on 𝒜 to 10⁻¹⁰).
    pub reference: Vec<f64>,
    pub newton: NewtonRecord,
    /// `urdf` or `none`.
    pub limits: String,
}

/// One grid axis: the joint and numpy's `linspace(lo, hi, count)`.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct AxisRecord {
    pub joint: String,
    pub lo: f64,
    pub hi: f64,
    pub count: usize,
}

/// [`Newton`] as recorded.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct NewtonRecord {
    pub iterations: u32,
    pub damping: f64,
    pub tol_pos: f64,
    pub tol_rot: f64,
}

impl From<Newton> for NewtonRecord {
    fn from(n: Newton) -> Self {
        NewtonRecord {
            iterations: n.iterations,
            damping: n.damping,
            tol_pos: n.tol_pos,
            tol_rot: n.tol_rot,
        }
    }
}

/// The mid-limit configuration (0 for joints without limits).
pub fn mid_limits(arm: &Arm) -> Vec<f64> {
    arm.chain
        .joints
        .iter()
        .map(|j| j.limits.map_or(0.0, |l| 0.5 * (l.lower + l.upper)))
        .collect()
}

/// The reference point: the mid-limit configuration projected onto 𝒜; `None` where the projection fails.
pub fn reference_point(arm: &Arm, target: &Target) -> Option<Vec<f64>> {
    project(arm, target, &mid_limits(arm))
}

/// The solved joints of the default coverage: the best conditioned m columns of J at `reference`.
pub fn default_solved(arm: &Arm, reference: &[f64]) -> Vec<usize> {
    best_conditioned_columns(&arm.jacobian(reference))
}

/// Joint `j`'s range: `limits[j]` where finite, else [−π, π] (revolute) or [−1, 1] m (prismatic).
pub fn joint_range(arm: &Arm, limits: &[[f64; 2]], j: usize) -> [f64; 2] {
    let l = limits[j];
    if l[0].is_finite() && l[1].is_finite() {
        return l;
    }
    match arm.chain.joints[j].kind {
        JointKind::Revolute => [-std::f64::consts::PI, std::f64::consts::PI],
        JointKind::Prismatic => [-1.0, 1.0],
    }
}

/// Values per axis of the default grid for `d` free joints.
pub fn default_count(d: usize) -> usize {
    if d == 0 {
        return 1;
    }
    let g = (2f64.powf(DEFAULT_CELLS_LOG2 / d as f64) + 1e-9).floor() as usize;
    g.clamp(2, DEFAULT_AXIS_MAX)
}

/// The grid's axes over the free joints, `counts` values each.
pub fn axes(arm: &Arm, limits: &[[f64; 2]], free: &[usize], counts: &[usize]) -> Vec<Axis> {
    free.iter()
        .zip(counts)
        .map(|(&j, &count)| {
            let [lo, hi] = joint_range(arm, limits, j);
            Axis { lo, hi, count }
        })
        .collect()
}

/// `count` seeds: the reference point's solved values, then Halton points in the solved joints' ranges.
pub fn seeds(
    arm: &Arm,
    limits: &[[f64; 2]],
    solved: &[usize],
    reference: &[f64],
    count: usize,
) -> Vec<Vec<f64>> {
    let mut out = vec![solved.iter().map(|&j| reference[j]).collect::<Vec<f64>>()];
    for k in 1..count as u64 {
        out.push(
            solved
                .iter()
                .enumerate()
                .map(|(i, &j)| {
                    let [lo, hi] = joint_range(arm, limits, j);
                    lo + halton(k, PRIMES[i % PRIMES.len()]) * (hi - lo)
                })
                .collect(),
        );
    }
    out.truncate(count.max(1));
    out
}

/// The seed rule, in words, for the record.
pub const SEED_RULE: &str =
    "seed 0: the reference point's solved joints; seed k ≥ 1: point k of the Halton \
    sequence (bases 2, 3, 5, … per solved joint) in the solved joints' ranges";
