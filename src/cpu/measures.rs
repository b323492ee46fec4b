//! Equivalent forces and the force sensitivity measures, for any task dimension m and point dimension d (2×2 in
//! the plane, m×3 in space; [`crate::cpu::arm`]).
//!
//! For a force F₀ at the body point A_F with point Jacobian J_F (eq. 8) and a generalized inverse J# of the tip
//! Jacobian J, with N = I − J# J:
//!
//! - F_eq = J#ᵀ J_Fᵀ F₀ (eq. 10), the equivalent task-space force at the end-effector;
//! - τ_eq = Nᵀ J_Fᵀ F₀ (eq. 11), the equivalent null-space torques; together Jᵀ F_eq + τ_eq = J_Fᵀ F₀ (eq. 12);
//! - ψ_F(q, A_F, F̃₀) = ‖J#ᵀ J_Fᵀ F̃₀‖ for the direction F̃₀ = F₀/‖F₀‖ (eq. 16);
//! - ψ(q, A_F) = σ_max(J#ᵀ J_Fᵀ) (eq. 18), the static force sensitivity; Lemma 6: ψ_F ≤ ψ, with equality for the
//!   right singular vector of the m×d matrix J#ᵀ J_Fᵀ;
//! - s(q, A_F) = σ_max(J H⁻¹ J_Fᵀ) (eq. 31), the dynamic force sensitivity, independent of J#; the reduced inertia
//!   H_R = (J H⁻¹ J_Fᵀ)⁻¹ where that square matrix is invertible.
//!
//! Special configurations (section 3):
//! - Lemma 2: J_Fᵀ F₀ = 0 — the part base…A_F is singular and F₀ lies along it; then F_eq = 0 and τ_eq = 0.
//! - Lemma 3: J_Bᵀ F₀ = 0 and r_B × f₀ = 0 — J_B, the columns of J for the joints after link i, and
//!   r_B = x − A_F: the part A_F…end-effector is stretched along F₀; then Jᵀ F₀ = J_Fᵀ F₀, so F_eq = F₀ and
//!   τ_eq = 0 for every right inverse J#.

use nalgebra::{DMatrix, DVector, Matrix2, SVector, Vector2};
use serde::Serialize;

use super::arm::{Arm, Task};
use super::inverse::{
    condition_ratio, generalized, null_projector, sigma_max, singular_values, Inverse,
};
use super::kinematics::BodyPoint;
use super::rigid::derivatives::{dinertia_form, djac_times};
use super::AlgoError;
use crate::model::{ChainPoint, Model};

/// A column vector of any dimension: the planar `Vector2`, a spatial `Vector3`, or a `DVector`.
pub trait Column {
    fn to_dvector(&self) -> DVector<f64>;
}

impl<const D: usize> Column for SVector<f64, D> {
    fn to_dvector(&self) -> DVector<f64> {
        DVector::from_column_slice(self.as_slice())
    }
}

impl Column for DVector<f64> {
    fn to_dvector(&self) -> DVector<f64> {
        self.clone()
    }
}

impl<T: Column> Column for &T {
    fn to_dvector(&self) -> DVector<f64> {
        (*self).to_dvector()
    }
}

/// J#ᵀ J_Fᵀ (m×d): maps F₀ to F_eq.
pub fn static_map(jsharp: &DMatrix<f64>, jf: &DMatrix<f64>) -> DMatrix<f64> {
    jsharp.transpose() * jf.transpose()
}

/// J H⁻¹ J_Fᵀ (m×d): maps F₀ to the task acceleration it causes (eq. 30).
pub fn dynamic_map(
    j: &DMatrix<f64>,
    h: &DMatrix<f64>,
    jf: &DMatrix<f64>,
) -> Result<DMatrix<f64>, AlgoError> {
    let chol = h.clone().cholesky().ok_or(AlgoError::InertiaNotPd)?;
    Ok(j * chol.solve(&jf.transpose()))
}

/// F_eq (eq. 10) and τ_eq (eq. 11).
pub fn equivalent_forces(
    j: &DMatrix<f64>,
    jsharp: &DMatrix<f64>,
    jf: &DMatrix<f64>,
    f0: impl Column,
) -> (DVector<f64>, DVector<f64>) {
    let tau_f = jf.transpose() * f0.to_dvector();
    let f_eq = jsharp.transpose() * &tau_f;
    let tau_eq = null_projector(j, jsharp).transpose() * &tau_f;
    (f_eq, tau_eq)
}

/// ψ (eq. 18).
pub fn psi(jsharp: &DMatrix<f64>, jf: &DMatrix<f64>) -> f64 {
    sigma_max(&static_map(jsharp, jf))
}

/// ψ_F (eq. 16) for a direction; `dir` is normalised here, so any non-zero F₀ may be passed.
pub fn psi_f(jsharp: &DMatrix<f64>, jf: &DMatrix<f64>, dir: impl Column) -> f64 {
    (static_map(jsharp, jf) * dir.to_dvector().normalize()).norm()
}

/// s (eq. 31).
pub fn sensitivity(
    j: &DMatrix<f64>,
    h: &DMatrix<f64>,
    jf: &DMatrix<f64>,
) -> Result<f64, AlgoError> {
    Ok(sigma_max(&dynamic_map(j, h, jf)?))
}

/// Lemma 2 holds (to a tolerance relative to the force and the lever arms): ‖J_Fᵀ F₀‖ ≤ tol ‖F₀‖ L, where L is
/// the arm's reach.
pub fn lemma2_holds(model: &Model, jf: &DMatrix<f64>, f0: impl Column, tol: f64) -> bool {
    lemma2_on(model.reach(), jf, &f0.to_dvector(), tol)
}

/// [`lemma2_holds`] for a reach `reach`.
pub fn lemma2_on(reach: f64, jf: &DMatrix<f64>, f0: &DVector<f64>, tol: f64) -> bool {
    (jf.transpose() * f0).norm() <= tol * f0.norm() * reach
}

/// Lemma 3's two conditions (to a tolerance relative to ‖F₀‖ and the reach): ‖J_Bᵀ F₀‖ ≤ tol ‖F₀‖ L and
/// |r_B × F₀| ≤ tol ‖F₀‖ L.
pub fn lemma3_holds(model: &Model, q: &[f64], at: BodyPoint, f0: impl Column, tol: f64) -> bool {
    lemma3_on(&Arm::planar(model), q, at.into(), &f0.to_dvector(), tol)
}

/// [`lemma3_holds`] on any arm with a translational task (J_B: the columns of J for the joints after A_F's body,
/// r_B = x − A_F, F₀ of dimension d).
pub fn lemma3_on(arm: &Arm, q: &[f64], at: ChainPoint, f0: &DVector<f64>, tol: f64) -> bool {
    let j = arm.linear_jacobian(q);
    let bound = tol * f0.norm() * arm.reach();
    let jb_t_f: f64 = ((at.body + 1)..arm.n())
        .map(|c| j.column(c).dot(f0).powi(2))
        .sum::<f64>()
        .sqrt();
    let r_b = arm.lift((arm.tip(q) - arm.point(q, at)).as_slice());
    let cross = r_b.cross(arm.lift(f0.as_slice())).length();
    jb_t_f <= bound && cross <= bound
}

/// One value per generalized inverse (`dyn` is J̄; `weighted` only when a W was given).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PerInverse<T> {
    pub pinv: T,
    #[serde(rename = "dyn")]
    pub dyn_: T,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub weighted: Option<T>,
}

impl<T> PerInverse<T> {
    fn build(
        mut f: impl FnMut(&Inverse) -> Result<T, AlgoError>,
        w: Option<&DMatrix<f64>>,
    ) -> Result<Self, AlgoError> {
        Ok(PerInverse {
            pinv: f(&Inverse::Pinv)?,
            dyn_: f(&Inverse::Dyn)?,
            weighted: match w {
                Some(w) => Some(f(&Inverse::Weighted(w.clone()))?),
                None => None,
            },
        })
    }

    /// The same function of each inverse's value.
    fn map<U>(&self, mut f: impl FnMut(&T) -> U) -> PerInverse<U> {
        PerInverse {
            pinv: f(&self.pinv),
            dyn_: f(&self.dyn_),
            weighted: self.weighted.as_ref().map(f),
        }
    }
}

fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|r| (0..m.ncols()).map(|c| m[(r, c)]).collect())
        .collect()
}

/// Everything `forcesweep eval` reports at one configuration (vectors of the task's dimension, matrices as
/// arrays of rows).
#[derive(Debug, Clone, Serialize)]
pub struct Evaluation {
    /// The task (`position` or `pose`; absent for planar arms, whose task is the plane).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub task: Option<Task>,
    pub q: Vec<f64>,
    /// End-effector position.
    pub x: Vec<f64>,
    /// Position of the force point A_F.
    pub point: Vec<f64>,
    pub jacobian: Vec<Vec<f64>>,
    pub force_jacobian: Vec<Vec<f64>>,
    pub inertia: Vec<Vec<f64>>,
    /// g(q), the joint torques that hold the arm against gravity.
    pub gravity_torque: Vec<f64>,
    /// σ_min(J)/σ_max(J).
    pub jacobian_condition: f64,
    /// ψ; for the pose task of the translational block (forces to forces).
    pub psi: PerInverse<f64>,
    /// s; for the pose task of the translational block (forces to linear accelerations).
    pub s: f64,
    /// The pose task's rotational blocks: ψ of forces to moments (m), s of forces to angular accelerations.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub psi_rot: Option<PerInverse<f64>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub s_rot: Option<f64>,
    /// H_R = (J H⁻¹ J_Fᵀ)⁻¹ of the translational block, absent where it is singular (e.g. A_F on link 1).
    pub reduced_inertia: Option<Vec<Vec<f64>>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub force: Option<Vec<f64>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub psi_f: Option<PerInverse<f64>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub f_eq: Option<PerInverse<Vec<f64>>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tau_eq: Option<PerInverse<Vec<f64>>>,
    /// Lemma 2 (J_Fᵀ F₀ = 0) at relative tolerance [`LEMMA_TOL`].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lemma2: Option<bool>,
    /// Lemma 3 (J_Bᵀ F₀ = 0 and r_B × f₀ = 0) at relative tolerance [`LEMMA_TOL`] (not for the pose task).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lemma3: Option<bool>,
}

/// Relative tolerance of the Lemma 2 / Lemma 3 predicates reported by [`evaluate`].
pub const LEMMA_TOL: f64 = 1e-9;

/// All measures at configuration `q` for a force point `at`, optionally with a force F₀ and a weight matrix W
/// for J_W⁺. Fails where J is singular (J# undefined) or the dimensions do not match the arm.
pub fn evaluate(
    model: &Model,
    q: &[f64],
    at: BodyPoint,
    force: Option<Vector2<f64>>,
    w: Option<&DMatrix<f64>>,
) -> Result<Evaluation, AlgoError> {
    let mut ev = evaluate_arm(
        &Arm::planar(model),
        q,
        at.into(),
        force.map(|f| f.to_dvector()),
        w,
    )?;
    ev.task = None;
    Ok(ev)
}

/// The rows `r0..r1` of a matrix.
fn block(m: &DMatrix<f64>, r0: usize, r1: usize) -> DMatrix<f64> {
    m.rows(r0, r1 - r0).into_owned()
}

/// H_R of a square translational block, where it is well conditioned enough for its inverse to mean something.
fn reduced_inertia(d: &DMatrix<f64>) -> Option<Vec<Vec<f64>>> {
    let (smax, smin) = singular_values(d);
    if smin > 1e-12 * smax {
        d.clone().try_inverse().map(|m| rows(&m))
    } else {
        None
    }
}

/// [`evaluate`] on any arm: `at` a body point, F₀ of the task's point dimension d. For the pose task ψ and s are
/// the translational blocks' and `psi_rot`, `s_rot` the rotational blocks'.
pub fn evaluate_arm(
    arm: &Arm,
    q: &[f64],
    at: ChainPoint,
    force: Option<DVector<f64>>,
    w: Option<&DMatrix<f64>>,
) -> Result<Evaluation, AlgoError> {
    arm.check("q", q)?;
    let d = arm.task.d();
    let j = arm.jacobian(q);
    let jf = arm.point_jacobian(q, at);
    let h = arm.inertia(q);
    let dmap = dynamic_map(&j, &h, &jf)?;
    let inverses = PerInverse::build(|inv| generalized(inv, &j, &h), w)?;
    let maps = inverses.map(|js| static_map(js, &jf));
    let pose = arm.task == Task::Pose;
    let mut ev = Evaluation {
        task: Some(arm.task),
        q: q.to_vec(),
        x: arm.tip(q).as_slice().to_vec(),
        point: arm.point(q, at).as_slice().to_vec(),
        jacobian: rows(&j),
        force_jacobian: rows(&jf),
        inertia: rows(&h),
        gravity_torque: arm.gravity(q).as_slice().to_vec(),
        jacobian_condition: condition_ratio(&j),
        psi: maps.map(|m| sigma_max(&block(m, 0, d))),
        s: sigma_max(&block(&dmap, 0, d)),
        psi_rot: pose.then(|| maps.map(|m| sigma_max(&block(m, 3, 6)))),
        s_rot: pose.then(|| sigma_max(&block(&dmap, 3, 6))),
        reduced_inertia: reduced_inertia(&block(&dmap, 0, d)),
        force: None,
        psi_f: None,
        f_eq: None,
        tau_eq: None,
        lemma2: None,
        lemma3: None,
    };
    if let Some(f0) = force {
        let m = Maps {
            j: &j,
            jf: &jf,
            inverses: &inverses,
            maps: &maps,
        };
        with_force(&mut ev, arm, m, at, &f0);
    }
    Ok(ev)
}

/// The matrices an evaluation shares with its force-dependent part: J, J_F, each J# and each J#ᵀ J_Fᵀ.
struct Maps<'a> {
    j: &'a DMatrix<f64>,
    jf: &'a DMatrix<f64>,
    inverses: &'a PerInverse<DMatrix<f64>>,
    maps: &'a PerInverse<DMatrix<f64>>,
}

/// The force-dependent part of an evaluation: ψ_F, F_eq, τ_eq and the lemmas.
fn with_force(ev: &mut Evaluation, arm: &Arm, m: Maps, at: ChainPoint, f0: &DVector<f64>) {
    let d = arm.task.d();
    let dir = f0.normalize();
    ev.force = Some(f0.as_slice().to_vec());
    ev.psi_f = Some(m.maps.map(|s| (block(s, 0, d) * &dir).norm()));
    let eq = |js: &DMatrix<f64>| equivalent_forces(m.j, js, m.jf, f0);
    ev.f_eq = Some(m.inverses.map(|js| eq(js).0.as_slice().to_vec()));
    ev.tau_eq = Some(m.inverses.map(|js| eq(js).1.as_slice().to_vec()));
    ev.lemma2 = Some(lemma2_on(arm.reach(), m.jf, f0, LEMMA_TOL));
    if arm.task != Task::Pose {
        ev.lemma3 = Some(lemma3_on(arm, &ev.q, at, f0, LEMMA_TOL));
    }
}

/// The five sweep measures at one configuration and force point, in the order of [`crate::sweep::MEASURES`]:
/// ψ for J⁺, ψ for J̄, ψ_F for J⁺ and J̄ (direction `dir`), and s. Where J is singular ψ and ψ_F are +∞
/// (their supremum), s stays finite.
pub fn sweep_measures(
    model: &Model,
    q: &[f64],
    points: &[BodyPoint],
    dir: Vector2<f64>,
) -> Vec<[f64; 5]> {
    let points: Vec<ChainPoint> = points.iter().map(|&p| p.into()).collect();
    sweep_measures_arm(&Arm::planar(model), q, &points, &dir.to_dvector())
}

/// [`sweep_measures`] on any arm with a translational task.
pub fn sweep_measures_arm(
    arm: &Arm,
    q: &[f64],
    points: &[ChainPoint],
    dir: &DVector<f64>,
) -> Vec<[f64; 5]> {
    let j = arm.jacobian(q);
    let h = arm.inertia(q);
    let chol = h.clone().cholesky();
    let inverses = pinv_and_dyn(&j, &h);
    points
        .iter()
        .map(|&at| {
            let jf = arm.point_jacobian(q, at);
            let s = match &chol {
                Some(c) => sigma_max(&(&j * c.solve(&jf.transpose()))),
                None => f64::NAN,
            };
            match &inverses {
                Ok((jp, jb)) => [
                    psi(jp, &jf),
                    psi(jb, &jf),
                    psi_f(jp, &jf, dir),
                    psi_f(jb, &jf, dir),
                    s,
                ],
                Err(_) => [
                    f64::INFINITY,
                    f64::INFINITY,
                    f64::INFINITY,
                    f64::INFINITY,
                    s,
                ],
            }
        })
        .collect()
}

fn pinv_and_dyn(
    j: &DMatrix<f64>,
    h: &DMatrix<f64>,
) -> Result<(DMatrix<f64>, DMatrix<f64>), AlgoError> {
    Ok((
        generalized(&Inverse::Pinv, j, h)?,
        generalized(&Inverse::Dyn, j, h)?,
    ))
}

/// The largest singular triplet (σ₁, u₁, v₁) of a 2×2 matrix, D v₁ = σ₁ u₁; v₁ from the symmetric eigenproblem of
/// DᵀD (the same formulas as the GPU kernels).
pub fn top_singular(d: &Matrix2<f64>) -> (f64, Vector2<f64>, Vector2<f64>) {
    let m = d.transpose() * d;
    let (p, q, r) = (m[(0, 0)], m[(0, 1)], m[(1, 1)]);
    let lam = 0.5 * (p + r) + (0.5 * (p - r)).hypot(q);
    let v = if p >= r {
        Vector2::new(lam - r, q)
    } else {
        Vector2::new(q, lam - p)
    };
    let v = if v.norm() > 0.0 {
        v.normalize()
    } else {
        Vector2::new(1.0, 0.0)
    };
    let dv = d * v;
    let s = dv.norm();
    let u = if s > 0.0 {
        dv / s
    } else {
        Vector2::new(1.0, 0.0)
    };
    (s, u, v)
}

/// The largest singular triplet of any matrix: [`top_singular`] for 2×2; otherwise v₁ the top eigenvector of
/// DᵀD (nalgebra's symmetric eigendecomposition) and u₁ = D v₁ / ‖D v₁‖, consistent by construction (D v₁ = σ₁ u₁
/// also where D is rank-deficient, as it is for a force on the first links).
pub fn top_singular_any(d: &DMatrix<f64>) -> (f64, DVector<f64>, DVector<f64>) {
    if d.nrows() == 2 && d.ncols() == 2 {
        let (s, u, v) = top_singular(&Matrix2::new(d[(0, 0)], d[(0, 1)], d[(1, 0)], d[(1, 1)]));
        return (s, u.to_dvector(), v.to_dvector());
    }
    let dtd = d.transpose() * d;
    let eig = crate::cpu::inverse::all_finite(&dtd)
        .then(|| {
            dtd.try_symmetric_eigen(
                f64::EPSILON,
                crate::cpu::inverse::MAX_DECOMPOSITION_ITERATIONS,
            )
        })
        .flatten();
    let Some(eig) = eig else {
        // a non-finite D (or one whose decomposition did not converge): no triplet, never a loop without end
        let nan = |k| DVector::from_element(k, f64::NAN);
        return (f64::NAN, nan(d.nrows()), nan(d.ncols()));
    };
    let v = eig.eigenvectors.column(eig.eigenvalues.imax()).into_owned();
    let dv = d * &v;
    let s = dv.norm();
    let u = if s > 0.0 {
        dv / s
    } else {
        let mut e = DVector::zeros(d.nrows());
        e[0] = 1.0;
        e
    };
    (s, u, v)
}

/// s(q, A_F) (eq. 31) and its gradient over all n joints, analytic: with D = J H⁻¹ J_Fᵀ = σ₁ u₁ v₁ᵀ + …,
/// ∂s/∂q_k = u₁ᵀ (∂J/∂q_k) a + v₁ᵀ (∂J_F/∂q_k) b − bᵀ (∂H/∂q_k) a, a = H⁻¹ J_Fᵀ v₁, b = H⁻¹ Jᵀ u₁ (J the
/// translational rows of the task). The derivatives of the point Jacobians and of H are those of
/// [`crate::cpu::rigid::derivatives`]; in the plane (∂J_r/∂q_k) w = −Σ_{j ≤ i} w_j (r − p_max(j,k)) for k ≤ i.
/// Where σ₁ = σ₂ s is not differentiable and this returns one of its one-sided slopes.
pub fn sensitivity_gradient(
    model: &Model,
    q: &[f64],
    at: BodyPoint,
) -> Result<(f64, DVector<f64>), AlgoError> {
    sensitivity_gradient_arm(&Arm::planar(model), q, at.into())
}

/// [`sensitivity_gradient`] on any arm.
pub fn sensitivity_gradient_arm(
    arm: &Arm,
    q: &[f64],
    at: ChainPoint,
) -> Result<(f64, DVector<f64>), AlgoError> {
    arm.check("q", q)?;
    let fr = arm.frames(q);
    let chain = &arm.chain;
    let j = arm.linear_jacobian(q);
    let chol = arm.inertia(q).cholesky().ok_or(AlgoError::InertiaNotPd)?;
    let jf = arm.point_jacobian(q, at);
    let xf = chol.solve(&jf.transpose());
    let (s, u, v) = top_singular_any(&(&j * &xf));
    let a = &xf * &v;
    let b = chol.solve(&(j.transpose() * &u));
    let (lt, at_) = arm.columns(&fr, chain.tip_point());
    let (lf, af) = arm.columns(&fr, at);
    let (dta, _) = djac_times(chain, &fr, &lt, &at_, a.as_slice());
    let (dfb, _) = djac_times(chain, &fr, &lf, &af, b.as_slice());
    let dh = dinertia_form(chain, &fr, a.as_slice(), b.as_slice());
    let (u3, v3) = (arm.lift(u.as_slice()), arm.lift(v.as_slice()));
    let g = DVector::from_iterator(
        arm.n(),
        (0..arm.n()).map(|k| u3.dot(dta[k]) + v3.dot(dfb[k]) - dh[k]),
    );
    Ok((s, g))
}
