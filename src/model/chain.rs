//! The one rigid-body model every f64 algorithm runs on: a serial chain of revolute and prismatic joints from a
//! base fixed to the world to a tip frame (`docs/math.md#spatial-chains`). Planar arms
//! ([`super::Model::chain`]) and URDF arms ([`super::load::urdf`]) are both converted into it.
//!
//! Conventions:
//! - **Bodies.** Body k is everything that moves rigidly with joint k (its URDF link, the links merged into it
//!   by fixed joints, and the subtrees of joints off the chain, held at 0). Its frame is joint k's frame after the
//!   joint's motion: ᵂT_k(q) = ᵂT_{k−1}(q) · `origin_k` · M_k(q_k), with ᵂT_{−1} = I (the world) and M_k a rotation
//!   by q_k about `axis_k` (revolute) or a translation by q_k along it (prismatic). A URDF link's frame is the frame
//!   of the joint that ends in it, so body k's frame is the frame of the chain link that joint k moves.
//! - **Inertia.** Each body's [`RigidInertia`] (mass, centre of mass, inertia tensor about the centre of mass)
//!   is expressed in the body's frame, composite over everything attached to it.
//! - **Points.** A [`ChainPoint`] is a point fixed on a body, given in the body's frame; named links are
//!   [`LinkFrame`]s (their body and their placement in it), so `LINK:X,Y,Z` resolves to a body point.
//! - **Gravity** is a world vector (−9.81 ẑ for URDF arms, −g ŷ for planar arms).
//!
//! glam (`DVec3`, `DMat3`, `DAffine3`, `DQuat`) holds the 3-D rigid transforms; the n×n algebra of the
//! algorithms is nalgebra's (`crate::cpu`).

use glam::{DAffine3, DMat3, DVec3};
use serde::Serialize;

/// How a joint moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum JointKind {
    /// A rotation by q (rad) about the axis.
    Revolute,
    /// A translation by q (m) along the axis.
    Prismatic,
}

/// A joint's `<limit>`: position range (rad or m), speed and effort.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Limits {
    pub lower: f64,
    pub upper: f64,
    pub velocity: f64,
    pub effort: f64,
}

/// A moving joint of the chain.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    pub name: String,
    pub kind: JointKind,
    /// A revolute joint without position limits (URDF `continuous`).
    pub continuous: bool,
    /// The joint frame in the frame of the previous body (of the world for the first joint), at q = 0.
    pub origin: DAffine3,
    /// Unit axis in the joint frame.
    pub axis: DVec3,
    /// Viscous friction B (N·m·s, or N·s for a prismatic joint): the joint feels −B q̇.
    pub damping: f64,
    pub limits: Option<Limits>,
}

/// Mass, centre of mass and the inertia tensor about the centre of mass, in one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidInertia {
    pub mass: f64,
    pub com: DVec3,
    pub inertia: DMat3,
}

/// The inertia tensor of a point mass `m` at `d` from the reference point: m (|d|² E − d dᵀ).
fn point_tensor(m: f64, d: DVec3) -> DMat3 {
    let dd = d.dot(d);
    DMat3::from_cols(
        DVec3::new(dd - d.x * d.x, -d.y * d.x, -d.z * d.x),
        DVec3::new(-d.x * d.y, dd - d.y * d.y, -d.z * d.y),
        DVec3::new(-d.x * d.z, -d.y * d.z, dd - d.z * d.z),
    ) * m
}

impl RigidInertia {
    pub const ZERO: RigidInertia = RigidInertia {
        mass: 0.0,
        com: DVec3::ZERO,
        inertia: DMat3::ZERO,
    };

    /// The same body expressed in the frame in which `t` places the current frame: com ↦ t·com, I ↦ R I Rᵀ.
    pub fn transformed(&self, t: &DAffine3) -> RigidInertia {
        let r = t.matrix3;
        RigidInertia {
            mass: self.mass,
            com: t.transform_point3(self.com),
            inertia: r * self.inertia * r.transpose(),
        }
    }

    /// Two bodies (in the same frame) as one: the masses add, the centre of mass is their weighted mean and the
    /// tensors move to it by the parallel-axis theorem.
    pub fn combined(&self, other: &RigidInertia) -> RigidInertia {
        let mass = self.mass + other.mass;
        if mass == 0.0 {
            return RigidInertia {
                mass,
                com: self.com,
                inertia: self.inertia + other.inertia,
            };
        }
        if other.mass == 0.0 && other.inertia == DMat3::ZERO {
            return *self;
        }
        if self.mass == 0.0 && self.inertia == DMat3::ZERO {
            return *other;
        }
        let com = (self.com * self.mass + other.com * other.mass) / mass;
        let inertia = self.inertia
            + point_tensor(self.mass, self.com - com)
            + other.inertia
            + point_tensor(other.mass, other.com - com);
        RigidInertia { mass, com, inertia }
    }
}

/// A point fixed on body `body` (0-based, in joint order), `offset` in the body's frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct ChainPoint {
    pub body: usize,
    pub offset: [f64; 3],
}

impl ChainPoint {
    pub fn offset(&self) -> DVec3 {
        DVec3::from_array(self.offset)
    }
}

/// A named link of the arm: the body it moves with (`None`: fixed to the world) and its frame in that body's
/// frame (or in the world), with its own mass.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkFrame {
    pub name: String,
    pub body: Option<usize>,
    pub placement: DAffine3,
    pub mass: f64,
    /// On the chain from the root to the tip (otherwise hanging off it, its joints held at 0).
    pub on_chain: bool,
}

/// The serial chain: moving joints root first (the coordinates q), the bodies they move, the named links, the
/// tip frame (on the last body) and gravity.
#[derive(Debug, Clone, PartialEq)]
pub struct Chain {
    /// The arm's name (the URDF robot's, or `planar`).
    pub name: String,
    pub joints: Vec<Joint>,
    /// Body k's composite inertia, in body k's frame.
    pub bodies: Vec<RigidInertia>,
    /// Every named link, the root and the off-chain ones included.
    pub links: Vec<LinkFrame>,
    /// The tip link's name and its frame in the last body's frame.
    pub tip: String,
    pub tip_placement: DAffine3,
    /// Gravitational acceleration, a world vector (m/s²).
    pub gravity: DVec3,
}

impl Chain {
    /// The number of moving joints n.
    pub fn n(&self) -> usize {
        self.joints.len()
    }

    /// The link called `name`.
    pub fn link(&self, name: &str) -> Option<&LinkFrame> {
        self.links.iter().find(|l| l.name == name)
    }

    /// The body point of the point `p` given in link `link`'s frame; `None` for a link fixed to the world.
    pub fn link_point(&self, link: &LinkFrame, p: DVec3) -> Option<ChainPoint> {
        link.body.map(|body| ChainPoint {
            body,
            offset: link.placement.transform_point3(p).to_array(),
        })
    }

    /// The tip frame's origin as a body point.
    pub fn tip_point(&self) -> ChainPoint {
        ChainPoint {
            body: self.n() - 1,
            offset: self.tip_placement.translation.to_array(),
        }
    }

    /// The joint motion M_k(q): a rotation about the axis or a translation along it.
    pub fn motion(&self, k: usize, q: f64) -> DAffine3 {
        let j = &self.joints[k];
        match j.kind {
            JointKind::Revolute => DAffine3::from_axis_angle(j.axis, q),
            JointKind::Prismatic => DAffine3::from_translation(j.axis * q),
        }
    }

    /// The total mass of the moving bodies.
    pub fn moving_mass(&self) -> f64 {
        self.bodies.iter().map(|b| b.mass).sum()
    }
}
