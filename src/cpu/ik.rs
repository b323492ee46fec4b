//! Inverse kinematics of the redundant space 𝒜 (section 4 of the paper; `docs/math.md#the-redundant-space`).
//!
//! With the tip held at a target x_d, the first n−2 joints q1…q_{n−2} are free coordinates of the self-motion
//! manifold. They fix joint n−1 at p_{n−2} and the absolute angle θ_{n−2}; the last two links then close the
//! chain as a two-link arm with lengths a = l_{n−1}, b = l_n reaching r = x_d − p_{n−2}:
//!
//! c = (‖r‖² − a² − b²) / (2ab);  no solution when |c| > 1 (the cell lies outside 𝒜);
//! q_n = ±acos(c)  (branch `plus`: q_n ≥ 0, "elbow +"; `minus`: q_n ≤ 0, "elbow −");
//! q_{n−1} = atan2(r_y, r_x) − atan2(b sin q_n, a + b cos q_n) − θ_{n−2}, wrapped to [−π, π).
//!
//! Grids follow numpy: each axis is `linspace(lo, hi, count)` (endpoints included, the last value exactly `hi`),
//! flattened with `indexing = "ij"` in C order (the last axis varies fastest).

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use super::kinematics::joint_positions;
use crate::model::Model;

/// The two closures of the last two joints.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Branch {
    /// q_n = +acos(c).
    Plus,
    /// q_n = −acos(c) (the branch of the paper's q0).
    Minus,
}

impl Branch {
    pub const BOTH: [Branch; 2] = [Branch::Plus, Branch::Minus];

    pub fn name(self) -> &'static str {
        match self {
            Branch::Plus => "plus",
            Branch::Minus => "minus",
        }
    }

    pub fn sign(self) -> f64 {
        match self {
            Branch::Plus => 1.0,
            Branch::Minus => -1.0,
        }
    }

    pub fn parse(s: &str) -> Option<Branch> {
        match s {
            "plus" | "+" => Some(Branch::Plus),
            "minus" | "-" => Some(Branch::Minus),
            _ => None,
        }
    }
}

/// Wraps an angle to [−π, π).
pub fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::PI;
    (a + PI).rem_euclid(2.0 * PI) - PI
}

/// Why the last two joints cannot close the chain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Unreachable {
    /// Distance from joint n−1 to the target.
    pub distance: f64,
    /// Reachable annulus [|a − b|, a + b] of the last two links.
    pub min: f64,
    pub max: f64,
    /// Position of joint n−1.
    pub joint: Vector2<f64>,
}

/// Position of joint n−1 and the absolute angle θ_{n−2} for the free joints.
fn free_part(model: &Model, q_free: &[f64]) -> (Vector2<f64>, f64) {
    let n = model.n();
    let mut q = q_free.to_vec();
    q.extend([0.0, 0.0]);
    (joint_positions(model, &q)[n - 2], q_free.iter().sum())
}

/// c = cos q_n of the two-link closure; the cell lies in 𝒜 iff |c| ≤ 1, and |c| → 1 is its boundary (the last
/// two links stretched or folded), where acos is ill-conditioned.
pub fn closure_cosine(model: &Model, q_free: &[f64], target: Vector2<f64>) -> f64 {
    let n = model.n();
    let (base, _) = free_part(model, q_free);
    let (a, b) = (model.links[n - 2].length, model.links[n - 1].length);
    ((target - base).norm_squared() - a * a - b * b) / (2.0 * a * b)
}

/// Solves q_{n−1}, q_n for the free joints `q_free` (n−2 of them) and returns the full configuration.
pub fn solve_last_two(
    model: &Model,
    q_free: &[f64],
    target: Vector2<f64>,
    branch: Branch,
) -> Result<Vec<f64>, Unreachable> {
    let n = model.n();
    assert!(n >= 2, "inverse kinematics needs at least two links");
    assert_eq!(q_free.len(), n - 2, "q_free must hold n − 2 angles");
    let (base, theta_base) = free_part(model, q_free);
    let (a, b) = (model.links[n - 2].length, model.links[n - 1].length);
    let r = target - base;
    let c = (r.norm_squared() - a * a - b * b) / (2.0 * a * b);
    if c.is_nan() || c.abs() > 1.0 {
        return Err(Unreachable {
            distance: r.norm(),
            min: (a - b).abs(),
            max: a + b,
            joint: base,
        });
    }
    let mut q = q_free.to_vec();
    q.extend([0.0, 0.0]);
    let qn = branch.sign() * c.acos();
    let qn1 = r.y.atan2(r.x) - (b * qn.sin()).atan2(a + b * qn.cos()) - theta_base;
    q[n - 2] = wrap_angle(qn1);
    q[n - 1] = qn;
    Ok(q)
}

/// One axis of a redundant-space grid: numpy `linspace(lo, hi, count)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Axis {
    pub lo: f64,
    pub hi: f64,
    pub count: usize,
}

impl Axis {
    /// Spacing between samples (0 for a single sample).
    pub fn step(&self) -> f64 {
        if self.count > 1 {
            (self.hi - self.lo) / (self.count - 1) as f64
        } else {
            0.0
        }
    }

    /// The i-th sample, as numpy computes it (`lo + i·step`, the last one exactly `hi`).
    pub fn value(&self, i: usize) -> f64 {
        if self.count > 1 && i == self.count - 1 {
            self.hi
        } else {
            self.lo + i as f64 * self.step()
        }
    }
}

/// A grid over q1…q_{n−2}, flattened in C order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Grid {
    pub axes: Vec<Axis>,
}

impl Grid {
    /// Total number of cells (1 for a zero-dimensional grid, i.e. a 2-link arm).
    pub fn cells(&self) -> usize {
        self.axes.iter().map(|a| a.count).product()
    }

    /// The shape, one entry per axis.
    pub fn shape(&self) -> Vec<usize> {
        self.axes.iter().map(|a| a.count).collect()
    }

    /// Multi-index of flat cell `cell` (C order).
    pub fn unravel(&self, mut cell: usize) -> Vec<usize> {
        let mut idx = vec![0; self.axes.len()];
        for (k, axis) in self.axes.iter().enumerate().rev() {
            idx[k] = cell % axis.count;
            cell /= axis.count;
        }
        idx
    }

    /// The free joint angles at flat cell `cell`.
    pub fn q_free(&self, cell: usize) -> Vec<f64> {
        self.unravel(cell)
            .iter()
            .zip(&self.axes)
            .map(|(&i, a)| a.value(i))
            .collect()
    }
}

/// Why [`damped_least_squares`] stopped short of the target.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NotConverged {
    /// ‖x_d − x(q)‖ where it stopped (m).
    pub residual: f64,
    pub iterations: usize,
}

/// Damping λ of [`damped_least_squares`] (m).
pub const DLS_DAMPING: f64 = 1e-2;
/// The residual at which [`damped_least_squares`] stops (m).
pub const DLS_TOLERANCE: f64 = 1e-12;
/// The most iterations of [`damped_least_squares`].
pub const DLS_ITERATIONS: usize = 500;

/// The redundant space of a spatial chain has no closed form (`docs/math.md#the-redundant-space`): this projects a configuration
/// onto it by damped least-squares Newton steps on the tip position, q ← q + Jᵀ (J Jᵀ + λ² I)⁻¹ (x_d − x(q)),
/// from `q0`, until ‖x_d − x(q)‖ ≤ [`DLS_TOLERANCE`] (joint limits are not enforced).
pub fn damped_least_squares(
    arm: &crate::cpu::arm::Arm,
    q0: &[f64],
    target: &nalgebra::DVector<f64>,
) -> Result<Vec<f64>, NotConverged> {
    let mut q = q0.to_vec();
    let d = target.len();
    let scale = 1.0 + target.norm();
    for it in 0..=DLS_ITERATIONS {
        let e = target - arm.tip(&q);
        if e.norm() <= DLS_TOLERANCE * scale {
            return Ok(q);
        }
        if it == DLS_ITERATIONS || !e.norm().is_finite() {
            return Err(NotConverged {
                residual: e.norm(),
                iterations: it,
            });
        }
        let j = arm.linear_jacobian(&q);
        let g = &j * j.transpose() + nalgebra::DMatrix::identity(d, d) * DLS_DAMPING.powi(2);
        let Some(chol) = g.cholesky() else {
            return Err(NotConverged {
                residual: e.norm(),
                iterations: it,
            });
        };
        let dq = j.transpose() * chol.solve(&e);
        for (qi, di) in q.iter_mut().zip(dq.iter()) {
            *qi += di;
        }
    }
    unreachable!("the loop returns")
}
