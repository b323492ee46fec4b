//! The rigid-body algorithms of a serial [`Chain`] (Featherstone, *Rigid Body Dynamics Algorithms*, 2008;
//! Pinocchio's `rnea.hpp` and `crba.hpp` document the same algorithms), in world coordinates, written once for
//! planar and URDF arms:
//!
//! - [`frames`]: forward kinematics, ᵂT_k(q) = ᵂT_{k−1} · origin_k · M_k(q_k), with every joint's world axis a_k
//!   and body origin o_k;
//! - [`columns`]: the geometric Jacobian of a point r on body b, column j ≤ b: [a_j × (r − o_j); a_j] for a
//!   revolute joint, [a_j; 0] for a prismatic one, zero beyond b (J_F = J_v − [R p]ₓ J_ω of `docs/math.md#spatial-chains`);
//! - [`motion`]: the forward recursion of angular velocity ω_k, angular acceleration α_k and the classical
//!   acceleration of each body origin, for given q̇, q̈ and base acceleration; J̇q̇ of a point is its
//!   acceleration with q̈ = 0 ([`point_acceleration`]);
//! - [`dynamics`]: the recursive Newton–Euler algorithm (h + g, g) and the composite rigid body algorithm (H);
//! - [`derivatives`]: ∂J/∂q_k and bᵀ (∂H/∂q_k) a, the pieces of the analytic ∇s;
//! - [`fixed`]: the same algorithms on stack arrays for a chain of N joints known at compile time (the f64
//!   rollout loop's): each algorithm is written once, over a [`FrameView`] and the caller's buffers.

use glam::{DMat3, DVec3};

use crate::model::chain::{Chain, ChainPoint, JointKind, RigidInertia};

pub mod derivatives;
pub mod dynamics;
pub mod fixed;

/// The chain's configuration in the world: per body, its rotation, its origin and its joint's world axis.
#[derive(Debug, Clone)]
pub struct Frames {
    pub rot: Vec<DMat3>,
    pub pos: Vec<DVec3>,
    pub axis: Vec<DVec3>,
}

/// What the algorithms read of a configuration, whichever storage holds it ([`Frames`] here, the stack arrays of
/// [`fixed::FramesN`] for the rollout loop): the algorithms are written once, over this.
pub trait FrameView {
    fn pos(&self) -> &[DVec3];
    fn rot(&self) -> &[DMat3];
    fn axis(&self) -> &[DVec3];
    /// Body k's inertia in the world ([`dynamics::world_inertia_of`]).
    fn inertia(&self, chain: &Chain, k: usize) -> RigidInertia;
}

impl FrameView for Frames {
    fn pos(&self) -> &[DVec3] {
        &self.pos
    }
    fn rot(&self) -> &[DMat3] {
        &self.rot
    }
    fn axis(&self) -> &[DVec3] {
        &self.axis
    }
    fn inertia(&self, chain: &Chain, k: usize) -> RigidInertia {
        dynamics::world_inertia_of(&chain.bodies[k], self.rot[k], self.pos[k])
    }
}

/// Forward kinematics of every body at q.
pub fn frames(chain: &Chain, q: &[f64]) -> Frames {
    let n = chain.n();
    let mut fr = Frames {
        rot: vec![DMat3::ZERO; n],
        pos: vec![DVec3::ZERO; n],
        axis: vec![DVec3::ZERO; n],
    };
    frames_into(chain, q, &mut fr.rot, &mut fr.pos, &mut fr.axis);
    fr
}

/// [`frames`] into the caller's buffers (n entries each).
pub fn frames_into(
    chain: &Chain,
    q: &[f64],
    rot: &mut [DMat3],
    pos: &mut [DVec3],
    axis: &mut [DVec3],
) {
    let mut t = glam::DAffine3::IDENTITY;
    for k in 0..chain.n() {
        t = t * chain.joints[k].origin * chain.motion(k, q[k]);
        rot[k] = t.matrix3;
        pos[k] = t.translation;
        axis[k] = t.matrix3 * chain.joints[k].axis;
    }
}

impl Frames {
    /// The world position of a body point.
    pub fn world(&self, p: ChainPoint) -> DVec3 {
        self.pos[p.body] + self.rot[p.body] * p.offset()
    }
}

/// The linear and angular Jacobian columns of the world point `r` on body `body` (n of each).
pub fn columns(chain: &Chain, fr: &Frames, body: usize, r: DVec3) -> (Vec<DVec3>, Vec<DVec3>) {
    let n = chain.n();
    let mut lin = vec![DVec3::ZERO; n];
    let mut ang = vec![DVec3::ZERO; n];
    columns_into(chain, fr, body, r, &mut lin, &mut ang);
    (lin, ang)
}

/// [`columns`] into the caller's buffers (n each; the columns beyond `body` are set to zero).
pub fn columns_into(
    chain: &Chain,
    fr: &impl FrameView,
    body: usize,
    r: DVec3,
    lin: &mut [DVec3],
    ang: &mut [DVec3],
) {
    let (axis, pos) = (fr.axis(), fr.pos());
    for j in 0..lin.len() {
        (lin[j], ang[j]) = (DVec3::ZERO, DVec3::ZERO);
        if j > body {
            continue;
        }
        let a = axis[j];
        match chain.joints[j].kind {
            JointKind::Revolute => {
                lin[j] = a.cross(r - pos[j]);
                ang[j] = a;
            }
            JointKind::Prismatic => lin[j] = a,
        }
    }
}

/// Angular velocity, angular acceleration and the classical acceleration of each body origin.
#[derive(Debug, Clone)]
pub struct Motion {
    pub omega: Vec<DVec3>,
    pub alpha: Vec<DVec3>,
    pub acc: Vec<DVec3>,
}

/// The forward recursion: ω_k = ω_{k−1} + a_k q̇_k (revolute), α_k = α_{k−1} + a_k q̈_k + ω_{k−1} × a_k q̇_k, and
/// the origin's acceleration a_k = a_{k−1} + α_{k−1} × d + ω_{k−1} × (ω_{k−1} × d), d = o_k − o_{k−1}, plus
/// a_k q̈_k + 2 ω_{k−1} × a_k q̇_k for a prismatic joint. The base (o_{−1} = 0) accelerates with `base_acc`
/// (−gravity puts gravity into every body).
pub fn motion(
    chain: &Chain,
    fr: &Frames,
    qd: &[f64],
    qdd: Option<&[f64]>,
    base_acc: DVec3,
) -> Motion {
    let n = chain.n();
    let mut m = Motion {
        omega: vec![DVec3::ZERO; n],
        alpha: vec![DVec3::ZERO; n],
        acc: vec![DVec3::ZERO; n],
    };
    motion_into(
        chain,
        fr,
        (qd, qdd),
        base_acc,
        (&mut m.omega, &mut m.alpha, &mut m.acc),
    );
    m
}

/// [`motion`] into the caller's buffers (ω, α, origin accelerations; n each).
pub fn motion_into(
    chain: &Chain,
    fr: &impl FrameView,
    (qd, qdd): (&[f64], Option<&[f64]>),
    base_acc: DVec3,
    (omega, alpha, acc): (&mut [DVec3], &mut [DVec3], &mut [DVec3]),
) {
    let (axis, pos) = (fr.axis(), fr.pos());
    let (mut w, mut al, mut ac, mut o) = (DVec3::ZERO, DVec3::ZERO, base_acc, DVec3::ZERO);
    for k in 0..chain.n() {
        let a = axis[k];
        let dd = qdd.map_or(0.0, |v| v[k]);
        let d = pos[k] - o;
        ac += al.cross(d) + w.cross(w.cross(d));
        match chain.joints[k].kind {
            JointKind::Revolute => {
                al += a * dd + w.cross(a * qd[k]);
                w += a * qd[k];
            }
            JointKind::Prismatic => ac += a * dd + 2.0 * w.cross(a * qd[k]),
        }
        o = pos[k];
        omega[k] = w;
        alpha[k] = al;
        acc[k] = ac;
    }
}

/// The classical acceleration of the world point `r` on body `body` and the body's angular acceleration.
pub fn point_acceleration(m: &Motion, fr: &Frames, body: usize, r: DVec3) -> (DVec3, DVec3) {
    point_acceleration_of((&m.omega, &m.alpha, &m.acc), &fr.pos, body, r)
}

/// [`point_acceleration`] from the recursion's buffers (ω, α, origin accelerations) and the body origins.
pub fn point_acceleration_of(
    (omega, alpha, acc): (&[DVec3], &[DVec3], &[DVec3]),
    pos: &[DVec3],
    body: usize,
    r: DVec3,
) -> (DVec3, DVec3) {
    let d = r - pos[body];
    let w = omega[body];
    (
        acc[body] + alpha[body].cross(d) + w.cross(w.cross(d)),
        alpha[body],
    )
}
