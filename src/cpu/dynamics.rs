//! Rigid-body dynamics of eq. 29 with the joints' viscous friction:
//!
//! H(q) q̈ + h(q, q̇) + g(q) + B_v q̇ = τ + Σ J_Fᵀ F₀,
//!
//! for the planar arm as the projection of the chain algorithms ([`crate::cpu::rigid::dynamics`]: H by CRBA, h and
//! g by RNEA, through [`Arm::planar`]). In the plane these are the terms of Kane's method, with c_k the centre of
//! mass of link k (link k, distance l_c,k) and ω_k = θ̇_k, whose Jacobian J_ω,k is the row [1 … 1 0 … 0]:
//!
//! - **H** = Σ_k (m_k J_c,kᵀ J_c,k + I_k J_ω,kᵀ J_ω,k) + m_L Jᵀ J (payload m_L at the tip);
//! - **h** = Σ_k m_k J_c,kᵀ (J̇_c,k q̇) + m_L Jᵀ (J̇ q̇) — in the plane J̇_ω = 0 and ω × Iω = 0, so the links'
//!   rotational inertia adds nothing to h;
//! - **g** = ∂V/∂q = g₀ (Σ_k m_k J_c,k,yᵀ + m_L J_yᵀ), gravity g₀ along −y, V = g₀ (Σ m_k y_c,k + m_L y_tip);
//! - friction: the joint torque −B_v,i q̇_i.
//!
//! The tests check h against the Christoffel symbols of H (by central differences), Ḣ − 2C for skew symmetry,
//! the energy balance dE/dt = q̇ᵀ(τ − B_v q̇) of the unforced plant, and these planar values against the closed
//! forms above.

use glam::DVec3;
use nalgebra::{DMatrix, DVector, SVector};

use super::arm::{Arm, ChainForce, OnChain};
use super::kinematics::BodyPoint;
use super::AlgoError;
use crate::model::Model;

/// Joint-space inertia matrix H(q), n×n, symmetric positive definite for any arm with mass or payload.
pub fn inertia(model: &Model, q: &[f64]) -> DMatrix<f64> {
    Arm::planar(model).inertia(q)
}

/// Coriolis and centrifugal torques h(q, q̇) = C(q, q̇) q̇.
pub fn coriolis(model: &Model, q: &[f64], qd: &[f64]) -> DVector<f64> {
    Arm::planar(model).coriolis(q, qd)
}

/// Gravity torques g(q) = ∂V/∂q (what the joints must supply to hold the arm still).
pub fn gravity(model: &Model, q: &[f64]) -> DVector<f64> {
    Arm::planar(model).gravity(q)
}

/// Viscous friction torques B_v q̇ (the joints feel their negative).
pub fn friction(model: &Model, qd: &[f64]) -> DVector<f64> {
    Arm::planar(model).friction(qd)
}

/// Kinetic energy ½ q̇ᵀ H q̇.
pub fn kinetic_energy(model: &Model, q: &[f64], qd: &[f64]) -> f64 {
    Arm::planar(model).kinetic_energy(q, qd)
}

/// Potential energy g₀ (Σ m_k y_c,k + m_L y_tip), zero at y = 0.
pub fn potential_energy(model: &Model, q: &[f64]) -> f64 {
    Arm::planar(model).potential_energy(q)
}

/// An external force F₀ (N, world frame; D = 2 in the plane, 3 in space) acting at a body point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointForce<const D: usize = 2, P = BodyPoint> {
    pub at: P,
    pub force: SVector<f64, D>,
}

/// A task vector of dimension D (2: in the plane z = 0) as a world vector.
pub fn lift<const D: usize>(v: &SVector<f64, D>) -> DVec3 {
    DVec3::new(v[0], v[1], if D > 2 { v[2] } else { 0.0 })
}

impl<const D: usize, P: OnChain> PointForce<D, P> {
    /// The force as the chain algorithms take it.
    pub fn on_chain(&self) -> ChainForce {
        ChainForce {
            at: self.at.chain_point(),
            force: lift(&self.force),
        }
    }
}

/// The forces as the chain algorithms take them.
pub fn on_chain<const D: usize, P: OnChain>(forces: &[PointForce<D, P>]) -> Vec<ChainForce> {
    forces.iter().map(PointForce::on_chain).collect()
}

/// Joint torques τ_F = J_Fᵀ F₀ of a set of external point forces (eq. 9).
pub fn external_torque(model: &Model, q: &[f64], forces: &[PointForce]) -> DVector<f64> {
    Arm::planar(model).external_torque(q, &on_chain(forces))
}

/// Forward dynamics q̈ = H⁻¹ (τ + Σ J_Fᵀ F₀ − h − g − B_v q̇) (eq. 29 solved for q̈, by Cholesky).
pub fn forward_dynamics(
    model: &Model,
    q: &[f64],
    qd: &[f64],
    tau: &DVector<f64>,
    forces: &[PointForce],
) -> Result<DVector<f64>, AlgoError> {
    Arm::planar(model).forward_dynamics(q, qd, tau, &on_chain(forces))
}
