//! The planar arm's kinematics (eq. 1, eq. 8, J̇q̇), as the planar projection of the chain algorithms of
//! [`crate::cpu::rigid`] (through [`Arm::planar`]): the planar arm is a chain of revolute joints about ẑ, and these
//! functions keep the x, y rows.
//!
//! With θ_k = q_1 + … + q_k and e(θ) = [cos θ, sin θ], the joint positions are p_0 = 0,
//! p_k = p_{k−1} + l_k e(θ_k), the tip is x = p_n, and a body point A on link i at distance d from joint i is
//! r_A = p_{i−1} + d e(θ_i) (the chain point on body i at x = d in its frame).
//!
//! **Point Jacobian** (eq. 8, J_F = ∂r_A/∂q, 2×n): column j ≤ i is ẑ × (r_A − p_{j−1}) = [−(r_y − p_{j−1,y}),
//! r_x − p_{j−1,x}]; columns j > i are zero, because joints beyond link i do not move A. The tip Jacobian J is the
//! point Jacobian of (link n, d = l_n).
//!
//! **J̇q̇** (the acceleration of A at q̈ = 0): with θ̇_k = q̇_1 + … + q̇_k and l'_k = l_k for k < i, l'_i = d,
//! r̈_A|_{q̈=0} = −Σ_{k ≤ i} l'_k θ̇_k² e(θ_k).

use nalgebra::{DMatrix, DVector, Vector2};

use super::arm::{Arm, OnChain};
use crate::model::{ChainPoint, Model};
use crate::util::InputError;

/// A point on the body: `link` counted from 0 in code (from 1 in the CLI), `dist` metres from that link's joint
/// along the link (0 ≤ dist ≤ length).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BodyPoint {
    pub link: usize,
    pub dist: f64,
}

impl BodyPoint {
    /// The end-effector (end of the last link).
    pub fn tip(model: &Model) -> BodyPoint {
        let n = model.n();
        BodyPoint {
            link: n - 1,
            dist: model.links[n - 1].length,
        }
    }

    /// The end of link `link` (0-based).
    pub fn end_of(model: &Model, link: usize) -> BodyPoint {
        BodyPoint {
            link,
            dist: model.links[link].length,
        }
    }

    /// Parses the CLI form `LINK:DIST` (link from 1) and checks it against the arm. The error is neutral: it
    /// names the key `at` (the command line shows it as `--at`, a config file under its own key).
    pub fn parse(spec: &str, model: &Model) -> Result<BodyPoint, InputError> {
        let err = |problem: String| InputError::new("at", spec, problem);
        let (l, d) = spec.split_once(':').ok_or_else(|| {
            err("expected LINK:DIST, e.g. 2:1.0 (link from 1, metres from its joint)".into())
        })?;
        let link: usize = l
            .trim()
            .parse()
            .map_err(|_| err(format!("LINK {l:?} is not a whole number")))?;
        let dist: f64 = d
            .trim()
            .parse()
            .map_err(|_| err(format!("DIST {d:?} is not a number")))?;
        BodyPoint::checked(model, link, dist).map_err(|e| err(format!("{e:#}")))
    }

    /// A point from a 1-based link index, with the range checks of the CLI.
    pub fn checked(model: &Model, link_from_1: usize, dist: f64) -> anyhow::Result<BodyPoint> {
        let n = model.n();
        if link_from_1 < 1 || link_from_1 > n {
            anyhow::bail!("link {link_from_1} is out of range: the arm has links 1..={n}");
        }
        if !dist.is_finite() {
            anyhow::bail!("distance {dist} is not a finite number");
        }
        let len = model.links[link_from_1 - 1].length;
        if !(0.0..=len).contains(&dist) {
            anyhow::bail!("distance {dist} lies outside link {link_from_1}, whose length is {len} (0 ≤ DIST ≤ {len})");
        }
        Ok(BodyPoint {
            link: link_from_1 - 1,
            dist,
        })
    }
}

/// Unit vector e(θ) = [cos θ, sin θ].
#[inline]
pub fn dir(theta: f64) -> Vector2<f64> {
    Vector2::new(theta.cos(), theta.sin())
}

/// Absolute link angles θ_k = q_1 + … + q_k.
pub fn absolute_angles(q: &[f64]) -> Vec<f64> {
    q.iter()
        .scan(0.0, |acc, &qi| {
            *acc += qi;
            Some(*acc)
        })
        .collect()
}

impl OnChain for BodyPoint {
    /// Link k's body, x = dist in its frame.
    fn chain_point(&self) -> ChainPoint {
        ChainPoint {
            body: self.link,
            offset: [self.dist, 0.0, 0.0],
        }
    }
}

impl From<BodyPoint> for ChainPoint {
    fn from(p: BodyPoint) -> ChainPoint {
        p.chain_point()
    }
}

fn v2(v: DVector<f64>) -> Vector2<f64> {
    Vector2::new(v[0], v[1])
}

/// Joint positions p_0 = 0, …, p_n (p_n is the tip).
pub fn joint_positions(model: &Model, q: &[f64]) -> Vec<Vector2<f64>> {
    let arm = Arm::planar(model);
    let fr = arm.frames(q);
    let mut p: Vec<Vector2<f64>> = fr.pos.iter().map(|o| Vector2::new(o.x, o.y)).collect();
    p.push(v2(arm.tip(q)));
    p
}

/// Position of a body point (or of any chain point of the planar arm).
pub fn point(model: &Model, q: &[f64], at: impl Into<ChainPoint>) -> Vector2<f64> {
    v2(Arm::planar(model).point(q, at.into()))
}

/// End-effector position x = f(q) (eq. 1).
pub fn tip(model: &Model, q: &[f64]) -> Vector2<f64> {
    point(model, q, BodyPoint::tip(model))
}

/// Point Jacobian J_F(q, A) (eq. 8), 2×n, zero beyond the point's link.
pub fn point_jacobian(model: &Model, q: &[f64], at: impl Into<ChainPoint>) -> DMatrix<f64> {
    Arm::planar(model).point_jacobian(q, at.into())
}

/// Tip Jacobian J = ∂x/∂q (eq. 2), 2×n.
pub fn jacobian(model: &Model, q: &[f64]) -> DMatrix<f64> {
    Arm::planar(model).jacobian(q)
}

/// J̇_A q̇ of a body point: its acceleration when q̈ = 0.
pub fn point_jdot_qdot(
    model: &Model,
    q: &[f64],
    qd: &[f64],
    at: impl Into<ChainPoint>,
) -> Vector2<f64> {
    v2(Arm::planar(model).point_jdot_qdot(q, qd, at.into()))
}

/// J̇q̇ of the tip (used by the controller, eq. 33).
pub fn jdot_qdot(model: &Model, q: &[f64], qd: &[f64]) -> Vector2<f64> {
    v2(Arm::planar(model).jdot_qdot(q, qd))
}
