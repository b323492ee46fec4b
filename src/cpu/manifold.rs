//! The f64 twin of a manifold sweep's per-sample work (`crate::spec::manifold` says what a sweep computes; the
//! WGSL kernel ports the functions here, and this is where they are defined):
//!
//! - **Task error** ([`task_error`]): e = x_d − x(q) for the position task (m = 3), stacked with
//!   e_R = ½ vee(R_d Rᵀ − R R_dᵀ) for the pose task (m = 6; R the tip frame's world rotation, vee the vector of a
//!   skew matrix, vee(\[w\]ₓ) = w). With R_d Rᵀ = Rot(u, θ), e_R = sin θ · u: zero exactly where R = R_d within a
//!   half turn, and to first order the rotation the tip's angular velocity ω = J_ω q̇ has to make, so the angular
//!   rows of J are its Jacobian. The rotation residual is θ = atan2(‖e_R‖, (tr(R_d Rᵀ) − 1)/2).
//! - **Newton step** ([`newton_step`]): on the solved joints S only, q_S ← q_S + J_Sᵀ (J_S J_Sᵀ + λ² I)⁻¹ e(q),
//!   J_S the task Jacobian's columns of S (m × |S|; |S| = m when the free joints are n − m of them, more when
//!   fewer are free: the same step, minimum-norm). J_S J_Sᵀ + λ² I is symmetric positive definite for λ > 0 and is
//!   solved by Cholesky; the free joints stay where the grid put them.
//! - **Solve** ([`solve`]): exactly `iterations` steps from the start (no early exit, as on the GPU), then the
//!   residual at the end.
//! - **In 𝒜** ([`classify`]): ‖x_d − x(q)‖ ≤ tol_pos, θ ≤ tol_rot (pose task), every joint within its limits
//!   (closed intervals; ±∞ where unlimited), and the measures defined: J⁺, J̄ exist (σ_min(J)/σ_max(J) ≥
//!   [`crate::cpu::SINGULAR_RATIO`], `crate::cpu::inverse`) and H is positive definite (Cholesky). Otherwise the
//!   first failing test names the [`Outcome`]. In f64, J_S J_Sᵀ + λ² I is never singular.
//! - **Measures** ([`measures`]): per force point, in the order of [`crate::spec::MEASURES`], ψ⁺ = σ_max(J⁺ᵀ J_Fᵀ),
//!   ψ̄ = σ_max(J̄ᵀ J_Fᵀ), ψ_F⁺ = ‖J⁺ᵀ J_Fᵀ F̃₀‖, ψ̄_F = ‖J̄ᵀ J_Fᵀ F̃₀‖ and s = σ_max(J H⁻¹ J_Fᵀ), computed with the
//!   functions of [`crate::cpu::measures::evaluate_arm`] (so they are its numbers). For the pose task J and J#
//!   are those of the 6-row task, and ψ, ψ_F, s are of the **translational 3×3 block** (the first three rows of
//!   J#ᵀ J_Fᵀ and J H⁻¹ J_Fᵀ: forces to forces, forces to linear accelerations; `docs/math.md#dynamic-force-sensitivity`), as `eval`
//!   reports them.
//! - **Refine** ([`refine`]): from a sample's q, the free joints fixed, Newton steps on the solved joints with a
//!   small damping ([`REFINE_DAMPING`]) until ‖e‖ ≤ [`REFINE_TOL`], then the measures again in f64.

use glam::{DMat3, DVec3};
use nalgebra::DMatrix;

use super::arm::{Arm, Task};
use super::inverse::{generalized, sigma_max, Inverse};
use super::measures::{dynamic_map, static_map};
use super::rigid;
use super::AlgoError;
use crate::model::chain::{ChainPoint, JointKind};

/// ‖e‖ to which [`refine`] solves.
pub const REFINE_TOL: f64 = 1e-10;
/// λ of [`refine`]'s steps (small: near 𝒜 they are Gauss–Newton steps, quadratically convergent).
pub const REFINE_DAMPING: f64 = 1e-9;
/// The most steps of [`refine`] and [`project`].
pub const MAX_STEPS: usize = 500;

/// The held tip: its position and, for the pose task, its world rotation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Target {
    pub pos: DVec3,
    pub rot: Option<DMat3>,
}

/// One manifold problem as the twin reads it (what [`crate::spec::manifold::ManifoldSpec`] holds, by reference).
#[derive(Debug, Clone, Copy)]
pub struct Problem<'a> {
    pub arm: &'a Arm,
    pub target: Target,
    /// The joints Newton's method moves (ascending).
    pub solved: &'a [usize],
    /// Per joint [lower, upper].
    pub limits: &'a [[f64; 2]],
    pub points: &'a [ChainPoint],
    /// F̃₀ (unit, world).
    pub force_dir: DVec3,
    pub iterations: u32,
    pub damping: f64,
    pub tol_pos: f64,
    pub tol_rot: f64,
}

/// How far a configuration is from the target: ‖x_d − x‖ (m), θ of R_d Rᵀ (rad; 0 for the position task) and
/// ‖e‖ (the stacked error's norm).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Residual {
    pub pos: f64,
    pub rot: f64,
    pub norm: f64,
}

/// What a sample came to.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// In 𝒜: the five measures per force point.
    Valid(Vec<[f64; 5]>),
    NotConverged,
    OutsideLimits,
    Singular,
}

/// The tip frame's world position and rotation at the frames `fr`.
fn tip_frame(arm: &Arm, fr: &rigid::Frames) -> (DVec3, DMat3) {
    let last = arm.n() - 1;
    let p = arm.chain.tip_point();
    (fr.world(p), fr.rot[last] * arm.chain.tip_placement.matrix3)
}

/// The task error e (m entries) at the frames `fr`, and the residual.
pub fn task_error(arm: &Arm, target: &Target, fr: &rigid::Frames) -> ([f64; 6], Residual) {
    let (x, r) = tip_frame(arm, fr);
    let dp = target.pos - x;
    let mut e = [dp.x, dp.y, dp.z, 0.0, 0.0, 0.0];
    let mut rot = 0.0;
    if let (Task::Pose, Some(rd)) = (arm.task, target.rot) {
        let a = rd * r.transpose();
        // a.col(c)[r] is the entry (r, c); ½ vee(A − Aᵀ)
        let w = 0.5
            * DVec3::new(
                a.col(1)[2] - a.col(2)[1],
                a.col(2)[0] - a.col(0)[2],
                a.col(0)[1] - a.col(1)[0],
            );
        e[3..].copy_from_slice(&w.to_array());
        let cos = 0.5 * (a.col(0)[0] + a.col(1)[1] + a.col(2)[2] - 1.0);
        rot = w.length().atan2(cos);
    }
    let norm = e.iter().map(|v| v * v).sum::<f64>().sqrt();
    let res = Residual {
        pos: dp.length(),
        rot,
        norm,
    };
    (e, res)
}

/// Column `j` of the task Jacobian (m entries) of the tip `x` at the frames `fr`.
fn task_column(arm: &Arm, fr: &rigid::Frames, x: DVec3, j: usize) -> [f64; 6] {
    let a = fr.axis[j];
    let (lin, ang) = match arm.chain.joints[j].kind {
        JointKind::Revolute => (a.cross(x - fr.pos[j]), a),
        JointKind::Prismatic => (a, DVec3::ZERO),
    };
    [lin.x, lin.y, lin.z, ang.x, ang.y, ang.z]
}

/// Solves the m×m symmetric positive definite system `a y = b` in place (Cholesky); false where it is not.
fn spd_solve(a: &mut [[f64; 6]; 6], b: &mut [f64; 6], m: usize) -> bool {
    // the lower triangle becomes L (column by column), L Lᵀ = a
    for i in 0..m {
        let mut d = a[i][i];
        for k in 0..i {
            d -= a[i][k] * a[i][k];
        }
        if d <= 0.0 || !d.is_finite() {
            return false;
        }
        let d = d.sqrt();
        a[i][i] = d;
        for r in i + 1..m {
            let mut s = a[r][i];
            for k in 0..i {
                s -= a[r][k] * a[i][k];
            }
            a[r][i] = s / d;
        }
    }
    for i in 0..m {
        let mut s = b[i];
        for k in 0..i {
            s -= a[i][k] * b[k];
        }
        b[i] = s / a[i][i];
    }
    for i in (0..m).rev() {
        let mut s = b[i];
        for k in i + 1..m {
            s -= a[k][i] * b[k];
        }
        b[i] = s / a[i][i];
    }
    true
}

/// One damped least-squares step on the joints `solved` with damping `lambda`; returns the residual before it
/// (and leaves q unchanged where the step is not finite).
pub fn newton_step(
    arm: &Arm,
    target: &Target,
    solved: &[usize],
    lambda: f64,
    q: &mut [f64],
) -> Residual {
    let fr = arm.frames(q);
    let (mut e, res) = task_error(arm, target, &fr);
    let m = arm.task.m();
    let x = tip_frame(arm, &fr).0;
    let cols: Vec<[f64; 6]> = solved
        .iter()
        .map(|&j| task_column(arm, &fr, x, j))
        .collect();
    let mut a = [[0.0; 6]; 6];
    for (r, row) in a.iter_mut().enumerate().take(m) {
        for (c, v) in row.iter_mut().enumerate().take(r + 1) {
            *v = cols.iter().map(|col| col[r] * col[c]).sum::<f64>();
        }
        row[r] += lambda * lambda;
    }
    if !spd_solve(&mut a, &mut e, m) {
        return res;
    }
    for (&j, col) in solved.iter().zip(&cols) {
        let dq: f64 = (0..m).map(|r| col[r] * e[r]).sum();
        if dq.is_finite() {
            q[j] += dq;
        }
    }
    res
}

/// The residual of `q`.
pub fn residual(arm: &Arm, target: &Target, q: &[f64]) -> Residual {
    task_error(arm, target, &arm.frames(q)).1
}

/// Newton's method of a sweep: exactly `p.iterations` steps from `q`, then the residual where it ended.
pub fn solve(p: &Problem, q: &mut [f64]) -> Residual {
    for _ in 0..p.iterations {
        newton_step(p.arm, &p.target, p.solved, p.damping, q);
    }
    residual(p.arm, &p.target, q)
}

/// Steps on `solved` with damping `lambda` until ‖e‖ ≤ `tol` (at most [`MAX_STEPS`]); the residual at the end.
pub fn converge(
    arm: &Arm,
    target: &Target,
    solved: &[usize],
    lambda: f64,
    tol: f64,
    q: &mut [f64],
) -> Residual {
    for _ in 0..MAX_STEPS {
        let r = newton_step(arm, target, solved, lambda, q);
        if r.norm <= tol || !r.norm.is_finite() {
            return residual(arm, target, q);
        }
    }
    residual(arm, target, q)
}

/// Whether every joint lies within its limits.
pub fn within_limits(limits: &[[f64; 2]], q: &[f64]) -> bool {
    q.iter().zip(limits).all(|(&v, l)| v >= l[0] && v <= l[1])
}

/// The rows `0..3` of a matrix: the translational block.
fn translational(m: &DMatrix<f64>) -> DMatrix<f64> {
    m.rows(0, 3).into_owned()
}

/// The five measures at `q` for every force point (see the module's documentation); an error where J# or H⁻¹
/// is undefined.
pub fn measures(
    arm: &Arm,
    q: &[f64],
    points: &[ChainPoint],
    dir: DVec3,
) -> Result<Vec<[f64; 5]>, AlgoError> {
    let j = arm.jacobian(q);
    let h = arm.inertia(q);
    let jp = generalized(&Inverse::Pinv, &j, &h)?;
    let jb = generalized(&Inverse::Dyn, &j, &h)?;
    let dir = nalgebra::DVector::from_column_slice(&dir.to_array());
    points
        .iter()
        .map(|&at| {
            let jf = arm.point_jacobian(q, at);
            let sp = translational(&static_map(&jp, &jf));
            let sb = translational(&static_map(&jb, &jf));
            let dm = translational(&dynamic_map(&j, &h, &jf)?);
            Ok([
                sigma_max(&sp),
                sigma_max(&sb),
                (&sp * &dir).norm(),
                (&sb * &dir).norm(),
                sigma_max(&dm),
            ])
        })
        .collect()
}

/// The matrix of measure `m` (in the order of [`crate::spec::MEASURES`]) of the point `at` at `q`: its σ_max
/// (ψ⁺, ψ̄, s; 3×3) or its norm (ψ_F⁺, ψ̄_F; 3×1) is what [`measures`] reports. None where [`measures`] fails
/// (J# or H⁻¹ undefined), so that a polish stays where the measures are defined.
pub fn measure_matrix(
    arm: &Arm,
    q: &[f64],
    at: ChainPoint,
    dir: DVec3,
    m: usize,
) -> Option<DMatrix<f64>> {
    let j = arm.jacobian(q);
    let h = arm.inertia(q);
    let jp = generalized(&Inverse::Pinv, &j, &h).ok()?;
    let jb = generalized(&Inverse::Dyn, &j, &h).ok()?;
    let jf = arm.point_jacobian(q, at);
    let dir = nalgebra::DVector::from_column_slice(&dir.to_array());
    Some(match m {
        0 => translational(&static_map(&jp, &jf)),
        1 => translational(&static_map(&jb, &jf)),
        2 => column(translational(&static_map(&jp, &jf)) * &dir),
        3 => column(translational(&static_map(&jb, &jf)) * &dir),
        _ => translational(&dynamic_map(&j, &h, &jf).ok()?),
    })
}

/// A vector as a one-column matrix.
fn column(v: nalgebra::DVector<f64>) -> DMatrix<f64> {
    DMatrix::from_column_slice(v.len(), 1, v.as_slice())
}

/// Whether `q` (where Newton's method ended, with residual `r`) lies in 𝒜, and its measures there.
pub fn classify(p: &Problem, q: &[f64], r: Residual) -> Outcome {
    let pose = p.arm.task == Task::Pose;
    // NaN residuals (a diverged solve) are not converged
    let within = |v: f64, tol: f64| v <= tol;
    if !within(r.pos, p.tol_pos) || (pose && !within(r.rot, p.tol_rot)) {
        return Outcome::NotConverged;
    }
    if !within_limits(p.limits, q) {
        return Outcome::OutsideLimits;
    }
    match measures(p.arm, q, p.points, p.force_dir) {
        Ok(v) if v.iter().flatten().all(|x| x.is_finite()) => Outcome::Valid(v),
        _ => Outcome::Singular,
    }
}

/// One sample: Newton's method from `start`, then the test of 𝒜. Returns the outcome and where it ended.
pub fn sample(p: &Problem, start: &[f64]) -> (Outcome, Vec<f64>) {
    let mut q = start.to_vec();
    let r = solve(p, &mut q);
    (classify(p, &q, r), q)
}

/// A sample's configuration solved to [`REFINE_TOL`] in f64 ([`refine`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Refined {
    pub q: Vec<f64>,
    pub residual: Residual,
    /// The measures at `q` (an error where they are undefined there).
    pub values: Result<Vec<[f64; 5]>, AlgoError>,
}

impl Refined {
    /// Whether the refinement reached [`REFINE_TOL`].
    pub fn converged(&self) -> bool {
        self.residual.norm <= REFINE_TOL
    }
}

/// From `q`, the free joints fixed, Newton steps on the solved joints to ‖e‖ ≤ [`REFINE_TOL`], then the
/// measures in f64.
pub fn refine(p: &Problem, q: &[f64]) -> Refined {
    let mut q = q.to_vec();
    let residual = converge(
        p.arm,
        &p.target,
        p.solved,
        REFINE_DAMPING,
        REFINE_TOL,
        &mut q,
    );
    let values = measures(p.arm, &q, p.points, p.force_dir);
    Refined {
        q,
        residual,
        values,
    }
}

/// Projects `q0` onto 𝒜 moving every joint (damped least squares with λ = [`crate::cpu::ik::DLS_DAMPING`], then
/// [`refine`]'s steps), to ‖e‖ ≤ [`REFINE_TOL`]; `None` where it does not get there.
pub fn project(arm: &Arm, target: &Target, q0: &[f64]) -> Option<Vec<f64>> {
    let all: Vec<usize> = (0..arm.n()).collect();
    let mut q = q0.to_vec();
    converge(arm, target, &all, super::ik::DLS_DAMPING, 1e-6, &mut q);
    let r = converge(arm, target, &all, REFINE_DAMPING, REFINE_TOL, &mut q);
    (r.norm <= REFINE_TOL).then_some(q)
}

/// σ_min of the columns `cols` of `j` (m × |cols|, |cols| ≥ m).
fn sigma_min_of(j: &DMatrix<f64>, cols: &[usize]) -> f64 {
    let sub = j.select_columns(cols);
    if !super::inverse::all_finite(&sub) {
        return f64::NAN;
    }
    sub.try_svd(
        false,
        false,
        f64::EPSILON,
        super::inverse::MAX_DECOMPOSITION_ITERATIONS,
    )
    .map_or(f64::NAN, |s| s.singular_values.min())
}

/// The m-subset of the joints whose columns of `j` (m×n) are best conditioned: the largest σ_min (ties: the
/// first in lexicographic order).
pub fn best_conditioned_columns(j: &DMatrix<f64>) -> Vec<usize> {
    let (m, n) = (j.nrows(), j.ncols());
    let mut subset: Vec<usize> = (0..m).collect();
    let mut best = (sigma_min_of(j, &subset), subset.clone());
    loop {
        // the next m-subset in lexicographic order
        let Some(i) = (0..m).rev().find(|&i| subset[i] < n - m + i) else {
            return best.1;
        };
        subset[i] += 1;
        for k in i + 1..m {
            subset[k] = subset[k - 1] + 1;
        }
        let s = sigma_min_of(j, &subset);
        if s > best.0 {
            best = (s, subset.clone());
        }
    }
}

/// The radical inverse of `index` in `base` (the Halton sequence's coordinate), in [0, 1).
pub fn halton(mut index: u64, base: u64) -> f64 {
    let (mut f, mut r) = (1.0, 0.0);
    while index > 0 {
        f /= base as f64;
        r += f * (index % base) as f64;
        index /= base;
    }
    r
}

/// The first primes, one Halton base per solved joint (at most 16 joints).
pub const PRIMES: [u64; 16] = [2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37, 41, 43, 47, 53];

#[cfg(test)]
mod tests {
    use super::*;

    fn panda(task: Task) -> Arm {
        Arm {
            chain: crate::model::load_spatial("panda", None).unwrap().chain,
            task,
        }
    }

    const Q: [f64; 7] = [0.3, -0.5, 0.4, -2.0, 0.2, 1.4, 0.6];

    /// The Newton step's columns are −∂e/∂q_j (central differences), for the position rows and, near R = R_d,
    /// for the rotation rows of the pose error.
    #[test]
    fn task_columns_are_minus_the_derivative_of_the_task_error() {
        let arm = panda(Task::Pose);
        let mut q_target = Q;
        q_target[2] += 1e-3;
        let target = Target {
            pos: DVec3::from_array(arm.tip(&q_target).as_slice().try_into().unwrap()),
            rot: Some(arm.tip_rotation(&q_target)),
        };
        let fr = arm.frames(&Q);
        let x = tip_frame(&arm, &fr).0;
        for j in 0..7 {
            let col = task_column(&arm, &fr, x, j);
            let h = 1e-6;
            let (mut a, mut b) = (Q, Q);
            a[j] += h;
            b[j] -= h;
            let ea = task_error(&arm, &target, &arm.frames(&a)).0;
            let eb = task_error(&arm, &target, &arm.frames(&b)).0;
            for r in 0..6 {
                let d = -(ea[r] - eb[r]) / (2.0 * h);
                // the rotation rows hold to first order in the residual rotation (10⁻³ rad here)
                let tol = if r < 3 { 1e-8 } else { 2e-3 };
                assert!(
                    (d - col[r]).abs() <= tol,
                    "joint {j} row {r}: {d} vs {}",
                    col[r]
                );
            }
        }
    }

    /// The rotation residual is the angle of R_d Rᵀ and e_R = sin θ · u.
    #[test]
    fn the_rotation_error_is_sine_times_the_axis() {
        let arm = panda(Task::Pose);
        let fr = arm.frames(&Q);
        let r = tip_frame(&arm, &fr).1;
        let u = DVec3::new(1.0, -2.0, 0.5).normalize();
        let theta = 0.7;
        let target = Target {
            pos: tip_frame(&arm, &fr).0,
            rot: Some(DMat3::from_axis_angle(u, theta) * r),
        };
        let (e, res) = task_error(&arm, &target, &fr);
        assert!((res.rot - theta).abs() < 1e-12);
        let w = DVec3::new(e[3], e[4], e[5]);
        assert!((w - u * theta.sin()).length() < 1e-12, "{w}");
        assert!(res.pos < 1e-15);
    }

    /// The in-place Cholesky solve agrees with nalgebra's.
    #[test]
    fn spd_solve_agrees_with_nalgebra() {
        let m = 5;
        let b = DMatrix::from_fn(m, m, |r, c| ((r * 7 + c * 3) % 5) as f64 - 2.0);
        let a = &b * b.transpose() + DMatrix::identity(m, m) * 0.1;
        let rhs = nalgebra::DVector::from_fn(m, |r, _| r as f64 + 1.0);
        let want = a.clone().cholesky().unwrap().solve(&rhs);
        let mut aa = [[0.0; 6]; 6];
        let mut bb = [0.0; 6];
        for r in 0..m {
            for c in 0..=r {
                aa[r][c] = a[(r, c)];
            }
            bb[r] = rhs[r];
        }
        assert!(spd_solve(&mut aa, &mut bb, m));
        for r in 0..m {
            assert!((bb[r] - want[r]).abs() < 1e-12);
        }
    }

    /// Newton's method from the target's own configuration with the free joints moved a little converges to
    /// the tolerance in its fixed steps, and a refinement then reaches 10⁻¹⁰.
    #[test]
    fn newton_converges_and_refine_reaches_its_tolerance() {
        let arm = panda(Task::Position);
        let target = Target {
            pos: DVec3::from_array(arm.tip(&Q).as_slice().try_into().unwrap()),
            rot: None,
        };
        let solved = [1, 2, 3];
        let limits = vec![[f64::NEG_INFINITY, f64::INFINITY]; 7];
        let p = Problem {
            arm: &arm,
            target,
            solved: &solved,
            limits: &limits,
            points: &[],
            force_dir: DVec3::X,
            iterations: 40,
            damping: 1e-3,
            tol_pos: 1e-5,
            tol_rot: 1e-4,
        };
        let mut q = Q.to_vec();
        q[0] += 0.1;
        q[5] -= 0.1;
        let start = q.clone();
        let r = solve(&p, &mut q);
        assert!(r.pos <= 1e-5, "{r:?}");
        assert_eq!(
            (q[0], q[4], q[5], q[6]),
            (start[0], start[4], start[5], start[6])
        );
        let refined = refine(&p, &q);
        assert!(refined.converged() && refined.residual.norm <= REFINE_TOL);
    }

    /// The best conditioned m columns by exhaustive comparison, and the Halton sequence's first values.
    #[test]
    fn best_columns_and_halton() {
        let j = DMatrix::from_row_slice(2, 4, &[1.0, 0.0, 1.0, 0.1, 0.0, 0.01, 1.0, 1.0]);
        assert_eq!(best_conditioned_columns(&j), vec![0, 3]);
        let h: Vec<f64> = (1..5).map(|k| halton(k, 2)).collect();
        assert_eq!(h, vec![0.5, 0.25, 0.75, 0.125]);
        assert!((halton(1, 3) - 1.0 / 3.0).abs() < 1e-15);
    }
}
