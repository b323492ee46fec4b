//! Equivalent forces and the force sensitivity measures.
//!
//! For a force F₀ at the body point A_F with point Jacobian J_F (eq. 8) and a generalized inverse J# of the tip
//! Jacobian J, with N = I − J# J:
//!
//! - F_eq = J#ᵀ J_Fᵀ F₀ (eq. 10), the equivalent task-space force at the end-effector;
//! - τ_eq = Nᵀ J_Fᵀ F₀ (eq. 11), the equivalent null-space torques; together Jᵀ F_eq + τ_eq = J_Fᵀ F₀ (eq. 12);
//! - ψ_F(q, A_F, F̃₀) = ‖J#ᵀ J_Fᵀ F̃₀‖ for the direction F̃₀ = F₀/‖F₀‖ (eq. 16);
//! - ψ(q, A_F) = σ_max(J#ᵀ J_Fᵀ) (eq. 18), the static force sensitivity; Lemma 6: ψ_F ≤ ψ, with equality for the
//!   right singular vector of the 2×2 matrix J#ᵀ J_Fᵀ;
//! - s(q, A_F) = σ_max(J H⁻¹ J_Fᵀ) (eq. 31), the dynamic force sensitivity, independent of J#; the reduced inertia
//!   H_R = (J H⁻¹ J_Fᵀ)⁻¹ where that 2×2 matrix is invertible.
//!
//! Special configurations (section 3):
//! - Lemma 2: J_Fᵀ F₀ = 0 — the part base…A_F is singular and F₀ lies along it; then F_eq = 0 and τ_eq = 0.
//! - Lemma 3: J_Bᵀ F₀ = 0 and r_B × f₀ = 0 — J_B, the columns of J for the joints after link i, and
//!   r_B = x − A_F: the part A_F…end-effector is stretched along F₀; then Jᵀ F₀ = J_Fᵀ F₀, so F_eq = F₀ and
//!   τ_eq = 0 for every right inverse J#.

use nalgebra::{DMatrix, DVector, Matrix2, Vector2};
use serde::Serialize;

use super::dynamics::inertia;
use super::inverse::{
    condition_ratio, generalized, null_projector, sigma_max2, singular_values2, Inverse,
};
use super::kinematics::{jacobian, point, point_jacobian, tip, BodyPoint};
use super::AlgoError;
use crate::model::Model;

/// A 2×2 product as a fixed-size matrix.
fn to2(m: &DMatrix<f64>) -> Matrix2<f64> {
    Matrix2::new(m[(0, 0)], m[(0, 1)], m[(1, 0)], m[(1, 1)])
}

/// J#ᵀ J_Fᵀ (2×2): maps F₀ to F_eq.
pub fn static_map(jsharp: &DMatrix<f64>, jf: &DMatrix<f64>) -> Matrix2<f64> {
    to2(&(jsharp.transpose() * jf.transpose()))
}

/// J H⁻¹ J_Fᵀ (2×2): maps F₀ to the task acceleration it causes (eq. 30).
pub fn dynamic_map(
    j: &DMatrix<f64>,
    h: &DMatrix<f64>,
    jf: &DMatrix<f64>,
) -> Result<Matrix2<f64>, AlgoError> {
    let chol = h.clone().cholesky().ok_or(AlgoError::InertiaNotPd)?;
    Ok(to2(&(j * chol.solve(&jf.transpose()))))
}

/// F_eq (eq. 10) and τ_eq (eq. 11).
pub fn equivalent_forces(
    j: &DMatrix<f64>,
    jsharp: &DMatrix<f64>,
    jf: &DMatrix<f64>,
    f0: Vector2<f64>,
) -> (Vector2<f64>, DVector<f64>) {
    let tau_f = jf.transpose() * f0;
    let f_eq = jsharp.transpose() * &tau_f;
    let tau_eq = null_projector(j, jsharp).transpose() * &tau_f;
    (Vector2::new(f_eq[0], f_eq[1]), tau_eq)
}

/// ψ (eq. 18).
pub fn psi(jsharp: &DMatrix<f64>, jf: &DMatrix<f64>) -> f64 {
    sigma_max2(&static_map(jsharp, jf))
}

/// ψ_F (eq. 16) for a direction; `dir` is normalised here, so any non-zero F₀ may be passed.
pub fn psi_f(jsharp: &DMatrix<f64>, jf: &DMatrix<f64>, dir: Vector2<f64>) -> f64 {
    (static_map(jsharp, jf) * dir.normalize()).norm()
}

/// s (eq. 31).
pub fn sensitivity(
    j: &DMatrix<f64>,
    h: &DMatrix<f64>,
    jf: &DMatrix<f64>,
) -> Result<f64, AlgoError> {
    Ok(sigma_max2(&dynamic_map(j, h, jf)?))
}

/// Lemma 2 holds (to a tolerance relative to the force and the lever arms): ‖J_Fᵀ F₀‖ ≤ tol ‖F₀‖ L, where L is
/// the arm's reach.
pub fn lemma2_holds(model: &Model, jf: &DMatrix<f64>, f0: Vector2<f64>, tol: f64) -> bool {
    (jf.transpose() * f0).norm() <= tol * f0.norm() * model.reach()
}

/// Lemma 3's two conditions (to a tolerance relative to ‖F₀‖ and the reach): ‖J_Bᵀ F₀‖ ≤ tol ‖F₀‖ L and
/// |r_B × F₀| ≤ tol ‖F₀‖ L.
pub fn lemma3_holds(model: &Model, q: &[f64], at: BodyPoint, f0: Vector2<f64>, tol: f64) -> bool {
    let j = jacobian(model, q);
    let bound = tol * f0.norm() * model.reach();
    let jb_t_f: f64 = ((at.link + 1)..model.n())
        .map(|c| (j[(0, c)] * f0.x + j[(1, c)] * f0.y).powi(2))
        .sum::<f64>()
        .sqrt();
    let r_b = tip(model, q) - point(model, q, at);
    let cross = r_b.x * f0.y - r_b.y * f0.x;
    jb_t_f <= bound && cross.abs() <= bound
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
}

fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|r| (0..m.ncols()).map(|c| m[(r, c)]).collect())
        .collect()
}

/// Everything `forcesweep eval` reports at one configuration (matrices as arrays of rows).
#[derive(Debug, Clone, Serialize)]
pub struct Evaluation {
    pub q: Vec<f64>,
    /// End-effector position.
    pub x: [f64; 2],
    /// Position of the force point A_F.
    pub point: [f64; 2],
    pub jacobian: Vec<Vec<f64>>,
    pub force_jacobian: Vec<Vec<f64>>,
    pub inertia: Vec<Vec<f64>>,
    /// σ_min(J)/σ_max(J).
    pub jacobian_condition: f64,
    pub psi: PerInverse<f64>,
    pub s: f64,
    /// H_R = (J H⁻¹ J_Fᵀ)⁻¹, absent where that matrix is singular (e.g. A_F on link 1).
    pub reduced_inertia: Option<[[f64; 2]; 2]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub force: Option<[f64; 2]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub psi_f: Option<PerInverse<f64>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub f_eq: Option<PerInverse<[f64; 2]>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tau_eq: Option<PerInverse<Vec<f64>>>,
    /// Lemma 2 (J_Fᵀ F₀ = 0) at relative tolerance [`LEMMA_TOL`].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lemma2: Option<bool>,
    /// Lemma 3 (J_Bᵀ F₀ = 0 and r_B × f₀ = 0) at relative tolerance [`LEMMA_TOL`].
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
    let n = model.n();
    if q.len() != n {
        return Err(AlgoError::Dimension {
            what: "q",
            got: q.len(),
            expected: n,
        });
    }
    let j = jacobian(model, q);
    let jf = point_jacobian(model, q, at);
    let h = inertia(model, q);
    let dmap = dynamic_map(&j, &h, &jf)?;
    let mut sharp = |inv: &Inverse| generalized(inv, &j, &h);
    let inverses = PerInverse::build(&mut sharp, w)?;
    let get = |inv: &Inverse| -> &DMatrix<f64> {
        match inv {
            Inverse::Pinv => &inverses.pinv,
            Inverse::Dyn => &inverses.dyn_,
            Inverse::Weighted(_) => inverses.weighted.as_ref().expect("built with W"),
        }
    };
    let psi_v = PerInverse::build(|inv| Ok(psi(get(inv), &jf)), w)?;
    let (smax, smin) = singular_values2(&dmap);
    // H_R only where J H⁻¹ J_Fᵀ is well conditioned enough for its inverse to mean something
    let reduced_inertia = if smin > 1e-12 * smax {
        dmap.try_inverse()
            .map(|m| [[m[(0, 0)], m[(0, 1)]], [m[(1, 0)], m[(1, 1)]]])
    } else {
        None
    };
    let x = tip(model, q);
    let p = point(model, q, at);
    let mut ev = Evaluation {
        q: q.to_vec(),
        x: [x.x, x.y],
        point: [p.x, p.y],
        jacobian: rows(&j),
        force_jacobian: rows(&jf),
        inertia: rows(&h),
        jacobian_condition: condition_ratio(&j),
        psi: psi_v,
        s: smax,
        reduced_inertia,
        force: None,
        psi_f: None,
        f_eq: None,
        tau_eq: None,
        lemma2: None,
        lemma3: None,
    };
    if let Some(f0) = force {
        ev.force = Some([f0.x, f0.y]);
        ev.psi_f = Some(PerInverse::build(|inv| Ok(psi_f(get(inv), &jf, f0)), w)?);
        ev.f_eq = Some(PerInverse::build(
            |inv| {
                let (fe, _) = equivalent_forces(&j, get(inv), &jf, f0);
                Ok([fe.x, fe.y])
            },
            w,
        )?);
        ev.tau_eq = Some(PerInverse::build(
            |inv| {
                let (_, te) = equivalent_forces(&j, get(inv), &jf, f0);
                Ok(te.iter().copied().collect())
            },
            w,
        )?);
        ev.lemma2 = Some(lemma2_holds(model, &jf, f0, LEMMA_TOL));
        ev.lemma3 = Some(lemma3_holds(model, q, at, f0, LEMMA_TOL));
    }
    Ok(ev)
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
    let j = jacobian(model, q);
    let h = inertia(model, q);
    let chol = h.clone().cholesky();
    let inverses = pinv_and_dyn(&j, &h);
    points
        .iter()
        .map(|&at| {
            let jf = point_jacobian(model, q, at);
            let s = match &chol {
                Some(c) => sigma_max2(&to2(&(&j * c.solve(&jf.transpose())))),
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

/// s(q, A_F) (eq. 31) and its gradient over all n joints, analytic: with D = J H⁻¹ J_Fᵀ = σ₁ u₁ v₁ᵀ + …,
/// ∂s/∂q_k = u₁ᵀ (∂D/∂q_k) v₁ = u₁ᵀ (∂J/∂q_k) a + v₁ᵀ (∂J_F/∂q_k) b − bᵀ (∂H/∂q_k) a, a = H⁻¹ J_Fᵀ v₁,
/// b = H⁻¹ Jᵀ u₁. For a body point r on link i, column j ≤ i of its Jacobian is ẑ × (r − p_j), so
/// (∂J_r/∂q_k) w = −Σ_{j ≤ i} w_j (r − p_max(j,k)) for k ≤ i (and 0 beyond), and bᵀ(∂H/∂q_k)a sums
/// m [(∂J_c/∂q_k b)·(J_c a) + (J_c b)·(∂J_c/∂q_k a)] over the COMs and the payload (the rotational terms of H
/// do not depend on q). Where σ₁ = σ₂ s is not differentiable and this returns one of its one-sided slopes.
pub fn sensitivity_gradient(
    model: &Model,
    q: &[f64],
    at: BodyPoint,
) -> Result<(f64, DVector<f64>), AlgoError> {
    use super::kinematics::joint_positions;
    let n = model.n();
    let pos = joint_positions(model, q);
    let j = jacobian(model, q);
    let chol = inertia(model, q)
        .cholesky()
        .ok_or(AlgoError::InertiaNotPd)?;
    let jf = point_jacobian(model, q, at);
    let xf = chol.solve(&jf.transpose());
    let (s, u, v) = top_singular(&to2(&(&j * &xf)));
    let a = &xf * v;
    let b = chol.solve(&(j.transpose() * u));
    // J_r w for a point r on link `link`, and (∂J_r/∂q_k) w
    let jw = |r: Vector2<f64>, link: usize, w: &DVector<f64>| -> Vector2<f64> {
        (0..=link).fold(Vector2::zeros(), |acc, c| {
            let d = r - pos[c];
            acc + w[c] * Vector2::new(-d.y, d.x)
        })
    };
    let djw = |r: Vector2<f64>, link: usize, w: &DVector<f64>, k: usize| -> Vector2<f64> {
        if k > link {
            return Vector2::zeros();
        }
        (0..=link).fold(Vector2::zeros(), |acc, c| acc - w[c] * (r - pos[c.max(k)]))
    };
    let tip_pt = pos[n];
    let r_f = point(model, q, at);
    let mut bodies: Vec<(Vector2<f64>, usize, f64)> = model
        .links
        .iter()
        .enumerate()
        .map(|(m, l)| {
            (
                point(
                    model,
                    q,
                    BodyPoint {
                        link: m,
                        dist: l.com,
                    },
                ),
                m,
                l.mass,
            )
        })
        .collect();
    bodies.push((tip_pt, n - 1, model.payload));
    let body_v: Vec<(Vector2<f64>, Vector2<f64>)> = bodies
        .iter()
        .map(|&(c, m, _)| (jw(c, m, &a), jw(c, m, &b)))
        .collect();
    let mut g = DVector::zeros(n);
    for k in 0..n {
        let mut dk = u.dot(&djw(tip_pt, n - 1, &a, k)) + v.dot(&djw(r_f, at.link, &b, k));
        for (&(c, m, mass), (ja, jb)) in bodies.iter().zip(&body_v) {
            if mass != 0.0 {
                dk -= mass * (djw(c, m, &b, k).dot(ja) + jb.dot(&djw(c, m, &a, k)));
            }
        }
        g[k] = dk;
    }
    Ok((s, g))
}
