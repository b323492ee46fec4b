//! Rigid-body dynamics of the planar arm (eq. 29 with the Appendix's viscous friction):
//!
//! H(q) q̈ + h(q, q̇) + g(q) + B_v q̇ = τ + Σ J_Fᵀ F₀.
//!
//! The terms come from projecting the Newton–Euler equations of every body onto the joint space (Kane's method),
//! with c_k the centre of mass of link k (link k, distance l_c,k) and ω_k = θ̇_k, whose Jacobian J_ω,k is the row
//! [1 … 1 0 … 0] (ones in the first k entries):
//!
//! - **H** = Σ_k (m_k J_c,kᵀ J_c,k + I_k J_ω,kᵀ J_ω,k) + m_L Jᵀ J (payload m_L at the tip);
//! - **h** = Σ_k m_k J_c,kᵀ (J̇_c,k q̇) + m_L Jᵀ (J̇ q̇) — in the plane J̇_ω = 0 and ω × Iω = 0, so the links'
//!   rotational inertia adds nothing to h;
//! - **g** = ∂V/∂q = g₀ (Σ_k m_k J_c,k,yᵀ + m_L J_yᵀ), gravity g₀ along −y, V = g₀ (Σ m_k y_c,k + m_L y_tip);
//! - friction: the joint torque −B_v,i q̇_i.
//!
//! The tests check h against the Christoffel symbols of H (by central differences), Ḣ − 2C for skew symmetry,
//! and the energy balance dE/dt = q̇ᵀ(τ − B_v q̇) of the unforced plant.

use nalgebra::{DMatrix, DVector, Vector2};

use super::kinematics::{jacobian, jdot_qdot, point, point_jacobian, point_jdot_qdot, BodyPoint};
use super::AlgoError;
use crate::model::Model;

fn com(model: &Model, k: usize) -> BodyPoint {
    BodyPoint {
        link: k,
        dist: model.links[k].com,
    }
}

/// Joint-space inertia matrix H(q), n×n, symmetric positive definite for any arm with mass or payload.
pub fn inertia(model: &Model, q: &[f64]) -> DMatrix<f64> {
    let n = model.n();
    let mut h = DMatrix::zeros(n, n);
    for (k, link) in model.links.iter().enumerate() {
        let jc = point_jacobian(model, q, com(model, k));
        h += link.mass * jc.transpose() * &jc;
        for a in 0..=k {
            for b in 0..=k {
                h[(a, b)] += link.inertia;
            }
        }
    }
    if model.payload != 0.0 {
        let j = jacobian(model, q);
        h += model.payload * j.transpose() * &j;
    }
    h
}

/// Coriolis and centrifugal torques h(q, q̇) = C(q, q̇) q̇.
pub fn coriolis(model: &Model, q: &[f64], qd: &[f64]) -> DVector<f64> {
    let n = model.n();
    let mut out = DVector::zeros(n);
    for (k, link) in model.links.iter().enumerate() {
        if link.mass == 0.0 {
            continue;
        }
        let c = com(model, k);
        let jc = point_jacobian(model, q, c);
        let a = point_jdot_qdot(model, q, qd, c);
        out += link.mass * jc.transpose() * a;
    }
    if model.payload != 0.0 {
        let j = jacobian(model, q);
        out += model.payload * j.transpose() * jdot_qdot(model, q, qd);
    }
    out
}

/// Gravity torques g(q) = ∂V/∂q (what the joints must supply to hold the arm still).
pub fn gravity(model: &Model, q: &[f64]) -> DVector<f64> {
    let n = model.n();
    let mut out = DVector::zeros(n);
    let up = Vector2::new(0.0, model.gravity);
    for (k, link) in model.links.iter().enumerate() {
        let jc = point_jacobian(model, q, com(model, k));
        out += link.mass * jc.transpose() * up;
    }
    if model.payload != 0.0 {
        out += model.payload * jacobian(model, q).transpose() * up;
    }
    out
}

/// Viscous friction torques B_v q̇ (the joints feel their negative).
pub fn friction(model: &Model, qd: &[f64]) -> DVector<f64> {
    DVector::from_iterator(
        model.n(),
        model.links.iter().zip(qd).map(|(l, &v)| l.friction * v),
    )
}

/// Kinetic energy ½ q̇ᵀ H q̇.
pub fn kinetic_energy(model: &Model, q: &[f64], qd: &[f64]) -> f64 {
    let v = DVector::from_column_slice(qd);
    0.5 * v.dot(&(inertia(model, q) * &v))
}

/// Potential energy g₀ (Σ m_k y_c,k + m_L y_tip), zero at y = 0.
pub fn potential_energy(model: &Model, q: &[f64]) -> f64 {
    let mut v = 0.0;
    for (k, link) in model.links.iter().enumerate() {
        v += link.mass * point(model, q, com(model, k)).y;
    }
    let tip = point(model, q, BodyPoint::tip(model));
    model.gravity * (v + model.payload * tip.y)
}

/// An external force F₀ (N, world frame) acting at a body point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointForce {
    pub at: BodyPoint,
    pub force: Vector2<f64>,
}

/// Joint torques τ_F = J_Fᵀ F₀ of a set of external point forces (eq. 9).
pub fn external_torque(model: &Model, q: &[f64], forces: &[PointForce]) -> DVector<f64> {
    let mut out = DVector::zeros(model.n());
    for f in forces {
        out += point_jacobian(model, q, f.at).transpose() * f.force;
    }
    out
}

/// Forward dynamics q̈ = H⁻¹ (τ + Σ J_Fᵀ F₀ − h − g − B_v q̇) (eq. 29 solved for q̈, by Cholesky).
pub fn forward_dynamics(
    model: &Model,
    q: &[f64],
    qd: &[f64],
    tau: &DVector<f64>,
    forces: &[PointForce],
) -> Result<DVector<f64>, AlgoError> {
    let n = model.n();
    for (what, got) in [("q", q.len()), ("q̇", qd.len()), ("τ", tau.len())] {
        if got != n {
            return Err(AlgoError::Dimension {
                what,
                got,
                expected: n,
            });
        }
    }
    let rhs = tau + external_torque(model, q, forces)
        - coriolis(model, q, qd)
        - gravity(model, q)
        - friction(model, qd);
    let chol = inertia(model, q)
        .cholesky()
        .ok_or(AlgoError::InertiaNotPd)?;
    Ok(chol.solve(&rhs))
}
