//! The task-space controller of eq. 33 with gradient projection of s in the null space (eqs. 39–40).
//!
//! τ = H ( J# (ẍ_d + K_v ė + K_p e − J̇q̇) + N (φ̇ + K_n (φ − q̇)) ) + h + g  [+ B_v q̇ with friction compensation],
//! e = x_d − x, ė = ẋ_d − J q̇, N = I − J# J, J# ∈ {J⁺ (26), J̄ (28), J_W⁺ (27)}.
//!
//! Null-space velocity (eq. 39/40): φ = k_g K ∇S with S(q) = Σ_i k_i s(q, A_F,i) (one point with k = 1 is eq. 39),
//! ∇S over all n joints analytic ([`crate::cpu::measures::sensitivity_gradient`]; central differences with a
//! step `grad_step` > 0 on request), and K diagonal (I by default).
//! φ̇ = k_g K (∇²S) q̇, the Hessian of S along q̇, by a central difference of ∇S along q̇ with step
//! [`HESS_STEP`] (forcesweep convention; `phi_dot = "zero"` drops it). φ and φ̇ are only evaluated where k_g ≠ 0.
//!
//! With friction compensation the closed loop obeys eq. 36 exactly: ë + K_v ė + K_p e = −J H⁻¹ J_Fᵀ F₀, for every
//! J#, because J J# = I and J N = 0 (the tests check it).

use nalgebra::{DMatrix, DVector, Vector2};
use serde::Serialize;

use super::dynamics::{coriolis, friction, gravity, inertia};
use super::inverse::{generalized, null_projector, Inverse};
use super::kinematics::{jacobian, jdot_qdot, point_jacobian, tip, BodyPoint};
use super::measures::{sensitivity, sensitivity_gradient};
use super::AlgoError;
use crate::model::Model;

/// Central-difference step of ∇S (rad).
pub const GRAD_STEP: f64 = 1e-5;
/// Central-difference step of the Hessian of S along q̇ (s: the displacement is HESS_STEP·q̇).
pub const HESS_STEP: f64 = 1e-4;

/// How φ̇ is formed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PhiDot {
    /// k_g K (∇²S) q̇.
    Hessian,
    /// 0.
    Zero,
}

/// One force point of the optimised objective S = Σ k_i s(A_F,i) (eq. 40).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct WeightedPoint {
    pub at: BodyPoint,
    pub weight: f64,
}

/// The controller's constant part.
#[derive(Debug, Clone)]
pub struct Controller {
    pub inverse: Inverse,
    /// Diagonal of K_p, K_v (task, 2) and K_n (joints, n).
    pub kp: Vector2<f64>,
    pub kv: Vector2<f64>,
    pub kn: DVector<f64>,
    /// Diagonal of K in φ = k_g K ∇S.
    pub k: DVector<f64>,
    pub points: Vec<WeightedPoint>,
    pub phi_dot: PhiDot,
    pub compensate_friction: bool,
    /// Step of ∇S by central differences; 0 (the default) for the analytic gradient.
    pub grad_step: f64,
    /// Step of the central difference of ∇S along q̇ ([`HESS_STEP`] by default).
    pub hess_step: f64,
}

/// The desired task motion at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskRef {
    pub x: Vector2<f64>,
    pub xd: Vector2<f64>,
    pub xdd: Vector2<f64>,
}

/// What the controller computed besides τ.
#[derive(Debug, Clone)]
pub struct ControlOut {
    pub tau: DVector<f64>,
    pub e: Vector2<f64>,
    pub x: Vector2<f64>,
    /// S(q) = Σ k_i s(q, A_F,i).
    pub s: f64,
}

/// S(q) = Σ k_i s(q, A_F,i).
pub fn objective(model: &Model, q: &[f64], points: &[WeightedPoint]) -> Result<f64, AlgoError> {
    let j = jacobian(model, q);
    let h = inertia(model, q);
    let mut acc = 0.0;
    for p in points {
        acc += p.weight * sensitivity(&j, &h, &point_jacobian(model, q, p.at))?;
    }
    Ok(acc)
}

/// ∇S by central differences with step [`GRAD_STEP`].
pub fn objective_gradient(
    model: &Model,
    q: &[f64],
    points: &[WeightedPoint],
) -> Result<DVector<f64>, AlgoError> {
    objective_gradient_step(model, q, points, GRAD_STEP)
}

/// ∇S analytic ([`sensitivity_gradient`]).
pub fn objective_gradient_analytic(
    model: &Model,
    q: &[f64],
    points: &[WeightedPoint],
) -> Result<DVector<f64>, AlgoError> {
    let mut g = DVector::zeros(q.len());
    for p in points {
        g += p.weight * sensitivity_gradient(model, q, p.at)?.1;
    }
    Ok(g)
}

/// ∇S by central differences with step `h`, or analytic for `h = 0`.
pub fn objective_gradient_step(
    model: &Model,
    q: &[f64],
    points: &[WeightedPoint],
    h: f64,
) -> Result<DVector<f64>, AlgoError> {
    if h == 0.0 {
        return objective_gradient_analytic(model, q, points);
    }
    let n = q.len();
    let mut g = DVector::zeros(n);
    let mut x = q.to_vec();
    for k in 0..n {
        x[k] = q[k] + h;
        let up = objective(model, &x, points)?;
        x[k] = q[k] - h;
        let down = objective(model, &x, points)?;
        x[k] = q[k];
        g[k] = (up - down) / (2.0 * h);
    }
    Ok(g)
}

impl Controller {
    /// φ = k_g K ∇S and φ̇ (zero where k_g = 0).
    pub fn null_velocity(
        &self,
        model: &Model,
        q: &[f64],
        qd: &[f64],
        kg: f64,
    ) -> Result<(DVector<f64>, DVector<f64>), AlgoError> {
        let n = q.len();
        if kg == 0.0 || self.points.is_empty() {
            return Ok((DVector::zeros(n), DVector::zeros(n)));
        }
        let scale = |v: DVector<f64>| v.component_mul(&self.k) * kg;
        let phi = scale(objective_gradient_step(
            model,
            q,
            &self.points,
            self.grad_step,
        )?);
        let phid = match self.phi_dot {
            PhiDot::Zero => DVector::zeros(n),
            PhiDot::Hessian => {
                let hs = self.hess_step;
                let shift = |sgn: f64| -> Vec<f64> {
                    q.iter().zip(qd).map(|(a, b)| a + sgn * hs * b).collect()
                };
                let up = objective_gradient_step(model, &shift(1.0), &self.points, self.grad_step)?;
                let down =
                    objective_gradient_step(model, &shift(-1.0), &self.points, self.grad_step)?;
                scale((up - down) / (2.0 * hs))
            }
        };
        Ok((phi, phid))
    }

    /// τ of eq. 33 at state (q, q̇) for the reference `r` and gain k_g.
    pub fn torque(
        &self,
        model: &Model,
        q: &[f64],
        qd: &[f64],
        r: &TaskRef,
        kg: f64,
    ) -> Result<ControlOut, AlgoError> {
        let j = jacobian(model, q);
        let h = inertia(model, q);
        let js = generalized(&self.inverse, &j, &h)?;
        let v = DVector::from_column_slice(qd);
        let x = tip(model, q);
        let xdot = &j * &v;
        let e = r.x - x;
        let ed = r.xd - Vector2::new(xdot[0], xdot[1]);
        let task = r.xdd + self.kv.component_mul(&ed) + self.kp.component_mul(&e)
            - jdot_qdot(model, q, qd);
        let (phi, phid) = self.null_velocity(model, q, qd, kg)?;
        let null = null_projector(&j, &js) * (phid + self.kn.component_mul(&(phi - &v)));
        let mut tau = &h * (&js * task + null) + coriolis(model, q, qd) + gravity(model, q);
        if self.compensate_friction {
            tau += friction(model, qd);
        }
        let s = objective(model, q, &self.points)?;
        Ok(ControlOut { tau, e, x, s })
    }
}

/// A diagonal matrix as a vector (helper for configs).
pub fn diag(v: &[f64]) -> DMatrix<f64> {
    DMatrix::from_diagonal(&DVector::from_column_slice(v))
}
