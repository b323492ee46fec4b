//! [`Arm`]: a [`Chain`] with its task — the one object every f64 algorithm of forcesweep takes, for planar and
//! URDF arms alike.
//!
//! **Task dimension.** The task is chosen at run time, with its dimension m, rather than by a trait per arm
//! family: [`Task::Plane`] (a planar arm: the tip's x, y; m = 2), [`Task::Position`] (the tip link origin's
//! position; m = 3) and [`Task::Pose`] (position and orientation, linear rows first, then angular, world-aligned;
//! m = 6). Points and forces have dimension d = 2 in the plane and 3 otherwise: a planar force (F_x, F_y) is the
//! world force (F_x, F_y, 0), and a point's Jacobian J_F keeps the d rows of its linear velocity. Every matrix of
//! the task (J: m×n, J_F: d×n, J# : n×m, J H⁻¹ J_Fᵀ: m×d) is a dynamically sized nalgebra matrix, so the inverses,
//! measures and the controller are written once for every m; 2×2 products keep their closed forms
//! ([`crate::cpu::inverse`]).

use glam::{DMat3, DVec3};
use nalgebra::{DMatrix, DVector};

use super::rigid::{self, dynamics, Frames};
use super::AlgoError;
use crate::model::chain::{Chain, ChainPoint};
use crate::model::Model;

/// What the end-effector task controls.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Task {
    /// The tip's x, y (planar arms, m = 2).
    Plane,
    /// The tip link origin's position (m = 3).
    Position,
    /// Position and orientation (m = 6: linear rows, then angular).
    Pose,
}

impl Task {
    /// The task dimension m.
    pub fn m(self) -> usize {
        match self {
            Task::Plane => 2,
            Task::Position => 3,
            Task::Pose => 6,
        }
    }

    /// The dimension d of points and forces.
    pub fn d(self) -> usize {
        match self {
            Task::Plane => 2,
            _ => 3,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Task::Plane => "plane",
            Task::Position => "position",
            Task::Pose => "pose",
        }
    }
}

/// A point the algorithms can place on the chain: planar body points and chain points both are.
pub trait OnChain {
    fn chain_point(&self) -> ChainPoint;
}

impl OnChain for ChainPoint {
    fn chain_point(&self) -> ChainPoint {
        *self
    }
}

/// An external force F₀ (a world vector, N) at a body point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChainForce {
    pub at: ChainPoint,
    pub force: DVec3,
}

/// A chain and its task.
#[derive(Debug, Clone, PartialEq)]
pub struct Arm {
    pub chain: Chain,
    pub task: Task,
}

fn to_dmatrix(rows: &[&[DVec3]], pick: &[usize], n: usize) -> DMatrix<f64> {
    let mut m = DMatrix::zeros(rows.len() * pick.len(), n);
    for (b, cols) in rows.iter().enumerate() {
        for (i, &axis) in pick.iter().enumerate() {
            for (j, c) in cols.iter().enumerate() {
                m[(b * pick.len() + i, j)] = c[axis];
            }
        }
    }
    m
}

impl Arm {
    /// A planar arm as a chain with the plane task.
    pub fn planar(model: &Model) -> Arm {
        Arm {
            chain: model.chain(),
            task: Task::Plane,
        }
    }

    /// The number of joints n.
    pub fn n(&self) -> usize {
        self.chain.n()
    }

    /// A length scale of the arm: the distances between successive joints and from the last joint to the tip,
    /// summed (a planar arm's reach Σ l_k).
    pub fn reach(&self) -> f64 {
        let joints: f64 = self.chain.joints[1..]
            .iter()
            .map(|j| j.origin.translation.length())
            .sum();
        joints + self.chain.tip_placement.translation.length()
    }

    /// The world axes a point's d rows keep.
    fn axes(&self) -> &'static [usize] {
        match self.task {
            Task::Plane => &[0, 1],
            _ => &[0, 1, 2],
        }
    }

    /// Checks the length of a joint vector.
    pub fn check(&self, what: &'static str, v: &[f64]) -> Result<(), AlgoError> {
        if v.len() != self.n() {
            return Err(AlgoError::Dimension {
                what,
                got: v.len(),
                expected: self.n(),
            });
        }
        Ok(())
    }

    pub fn frames(&self, q: &[f64]) -> Frames {
        rigid::frames(&self.chain, q)
    }

    /// A world vector's d rows.
    pub fn rows(&self, v: DVec3) -> DVector<f64> {
        DVector::from_iterator(self.task.d(), self.axes().iter().map(|&a| v[a]))
    }

    /// A d-vector of the task as a world vector (a planar one lies in z = 0).
    pub fn lift(&self, v: &[f64]) -> DVec3 {
        match self.task {
            Task::Plane => DVec3::new(v[0], v[1], 0.0),
            _ => DVec3::new(v[0], v[1], v[2]),
        }
    }

    /// The world position of a body point.
    pub fn point_world(&self, q: &[f64], p: ChainPoint) -> DVec3 {
        self.frames(q).world(p)
    }

    /// A body point's d coordinates.
    pub fn point(&self, q: &[f64], p: ChainPoint) -> DVector<f64> {
        self.rows(self.point_world(q, p))
    }

    /// The tip position's d coordinates (the translational part of the task).
    pub fn tip(&self, q: &[f64]) -> DVector<f64> {
        self.point(q, self.chain.tip_point())
    }

    /// The tip frame's world rotation.
    pub fn tip_rotation(&self, q: &[f64]) -> DMat3 {
        let fr = self.frames(q);
        fr.rot[self.n() - 1] * self.chain.tip_placement.matrix3
    }

    /// A point's linear and angular Jacobian columns at the given frames.
    pub fn columns(&self, fr: &Frames, p: ChainPoint) -> (Vec<DVec3>, Vec<DVec3>) {
        rigid::columns(&self.chain, fr, p.body, fr.world(p))
    }

    /// J_F of a body point (d×n): the d rows of its linear velocity, zero beyond its body.
    pub fn point_jacobian(&self, q: &[f64], p: ChainPoint) -> DMatrix<f64> {
        let (lin, _) = self.columns(&self.frames(q), p);
        to_dmatrix(&[&lin], self.axes(), self.n())
    }

    /// The tip Jacobian J (m×n): the tip point's linear rows, and for the pose task the angular rows below them.
    pub fn jacobian(&self, q: &[f64]) -> DMatrix<f64> {
        let (lin, ang) = self.columns(&self.frames(q), self.chain.tip_point());
        match self.task {
            Task::Pose => to_dmatrix(&[&lin, &ang], &[0, 1, 2], self.n()),
            _ => to_dmatrix(&[&lin], self.axes(), self.n()),
        }
    }

    /// The translational rows of J (d×n), the J of s.
    pub fn linear_jacobian(&self, q: &[f64]) -> DMatrix<f64> {
        self.point_jacobian(q, self.chain.tip_point())
    }

    /// J̇_A q̇ of a body point (its acceleration at q̈ = 0), d rows.
    pub fn point_jdot_qdot(&self, q: &[f64], qd: &[f64], p: ChainPoint) -> DVector<f64> {
        let fr = self.frames(q);
        let m = rigid::motion(&self.chain, &fr, qd, None, DVec3::ZERO);
        self.rows(rigid::point_acceleration(&m, &fr, p.body, fr.world(p)).0)
    }

    /// J̇q̇ of the task (m rows: for the pose task the tip body's angular acceleration at q̈ = 0 below).
    pub fn jdot_qdot(&self, q: &[f64], qd: &[f64]) -> DVector<f64> {
        let fr = self.frames(q);
        let m = rigid::motion(&self.chain, &fr, qd, None, DVec3::ZERO);
        let p = self.chain.tip_point();
        let (lin, ang) = rigid::point_acceleration(&m, &fr, p.body, fr.world(p));
        match self.task {
            Task::Pose => {
                DVector::from_iterator(6, lin.to_array().into_iter().chain(ang.to_array()))
            }
            _ => self.rows(lin),
        }
    }

    /// H(q) (CRBA).
    pub fn inertia(&self, q: &[f64]) -> DMatrix<f64> {
        dynamics::crba(&self.chain, &self.frames(q))
    }

    /// h(q, q̇) = C(q, q̇) q̇ (RNEA with q̈ = 0, without gravity).
    pub fn coriolis(&self, q: &[f64], qd: &[f64]) -> DVector<f64> {
        let v = dynamics::rnea(&self.chain, &self.frames(q), qd, None, false);
        DVector::from_vec(v)
    }

    /// g(q) (RNEA with q̇ = q̈ = 0).
    pub fn gravity(&self, q: &[f64]) -> DVector<f64> {
        let zero = vec![0.0; self.n()];
        DVector::from_vec(dynamics::rnea(
            &self.chain,
            &self.frames(q),
            &zero,
            None,
            true,
        ))
    }

    /// B q̇ (the joints feel its negative).
    pub fn friction(&self, qd: &[f64]) -> DVector<f64> {
        DVector::from_iterator(
            self.n(),
            self.chain
                .joints
                .iter()
                .zip(qd)
                .map(|(j, &v)| j.damping * v),
        )
    }

    /// Σ J_Fᵀ F₀ of external point forces (eq. 9).
    pub fn external_torque(&self, q: &[f64], forces: &[ChainForce]) -> DVector<f64> {
        let mut out = DVector::zeros(self.n());
        if forces.is_empty() {
            return out;
        }
        let fr = self.frames(q);
        for f in forces {
            let (lin, _) = self.columns(&fr, f.at);
            for (k, c) in lin.iter().enumerate() {
                out[k] += c.dot(f.force);
            }
        }
        out
    }

    /// q̈ = H⁻¹ (τ + Σ J_Fᵀ F₀ − h − g − B q̇) (eq. 29 solved for q̈, by Cholesky).
    pub fn forward_dynamics(
        &self,
        q: &[f64],
        qd: &[f64],
        tau: &DVector<f64>,
        forces: &[ChainForce],
    ) -> Result<DVector<f64>, AlgoError> {
        self.check("q", q)?;
        self.check("q̇", qd)?;
        if tau.len() != self.n() {
            return Err(AlgoError::Dimension {
                what: "τ",
                got: tau.len(),
                expected: self.n(),
            });
        }
        let rhs = tau + self.external_torque(q, forces)
            - self.coriolis(q, qd)
            - self.gravity(q)
            - self.friction(qd);
        let chol = self.inertia(q).cholesky().ok_or(AlgoError::InertiaNotPd)?;
        Ok(chol.solve(&rhs))
    }

    /// ½ q̇ᵀ H q̇.
    pub fn kinetic_energy(&self, q: &[f64], qd: &[f64]) -> f64 {
        let v = DVector::from_column_slice(qd);
        0.5 * v.dot(&(self.inertia(q) * &v))
    }

    /// −Σ m_k γ · c_k (γ the gravity vector), zero at the world origin's height.
    pub fn potential_energy(&self, q: &[f64]) -> f64 {
        let fr = self.frames(q);
        (0..self.n())
            .map(|k| {
                let b = dynamics::world_inertia(&self.chain, &fr, k);
                -b.mass * self.chain.gravity.dot(b.com)
            })
            .sum()
    }
}

/// How far from its link's frame a force point may lie (m): far beyond any arm's reach, and near enough that J_F,
/// H⁻¹ J_Fᵀ and s stay finite in f64 and in the GPU's f32 (a point at 1e308 m overflows them to infinity).
pub const MAX_POINT_DISTANCE: f64 = 1e3;

/// Parses a force point `LINK:X,Y,Z` (the point in that link's own frame, metres) on a chain. The error is
/// neutral: it names the key `key` and the value.
pub fn parse_link_point(
    key: &'static str,
    spec: &str,
    chain: &Chain,
) -> Result<ChainPoint, crate::util::InputError> {
    let err = |p: String| crate::util::InputError::new(key, spec, p);
    let (name, xyz) = spec.rsplit_once(':').ok_or_else(|| {
        err(
            "expected LINK:X,Y,Z, e.g. panda_link4:0,0,0 (the point in that link's frame, m)"
                .into(),
        )
    })?;
    let link = chain.link(name.trim()).ok_or_else(|| {
        let names: Vec<&str> = chain.links.iter().map(|l| l.name.as_str()).collect();
        err(format!(
            "no link {:?} in {} (links: {})",
            name.trim(),
            chain.name,
            names.join(", ")
        ))
    })?;
    let p = crate::util::numbers(key, xyz, Some(3)).map_err(|e| err(e.problem))?;
    // the largest coordinate first: the length of a point at 1e308 overflows
    let far = p.iter().any(|c| c.abs() > MAX_POINT_DISTANCE);
    if far || DVec3::new(p[0], p[1], p[2]).length() > MAX_POINT_DISTANCE {
        return Err(err(format!(
            "a force point must lie within {MAX_POINT_DISTANCE} m of its link's frame; this one is farther from \
             {}'s",
            link.name
        )));
    }
    chain
        .link_point(link, DVec3::new(p[0], p[1], p[2]))
        .ok_or_else(|| {
            err(format!(
                "link {} is fixed to the world: a force on it does not reach the joints",
                link.name
            ))
        })
}
