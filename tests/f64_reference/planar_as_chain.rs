//! The planar arm expressed as a spatial chain (`Model::chain`, the one model every algorithm runs on) gives the
//! planar values: positions, J, J_F, J̇q̇, H, h, g, ψ, s and ∇s agree to 1e-12 (relative to each quantity's scale)
//! with the planar closed forms, written out here independently of the library (the formulas forcesweep used
//! before the chain: cumulative angles, ẑ × (r − p) columns, Kane's method for H, h and g, and the planar
//! derivative of the point Jacobians for ∇s).

#![allow(clippy::needless_range_loop)]

use crate::common;

use common::{cases, random_point, random_qd, rng};
use forcesweep::cpu::arm::Arm;
use forcesweep::cpu::inverse::{generalized, Inverse};
use forcesweep::cpu::kinematics::BodyPoint;
use forcesweep::cpu::measures::{psi, sensitivity, sensitivity_gradient_arm};
use forcesweep::model::Model;
use nalgebra::{DMatrix, DVector, Vector2};

/// The planar closed forms.
mod closed {
    use super::*;

    pub fn e(t: f64) -> Vector2<f64> {
        Vector2::new(t.cos(), t.sin())
    }

    pub fn theta(q: &[f64]) -> Vec<f64> {
        let mut acc = 0.0;
        q.iter()
            .map(|v| {
                acc += v;
                acc
            })
            .collect()
    }

    pub fn joints(m: &Model, q: &[f64]) -> Vec<Vector2<f64>> {
        let th = theta(q);
        let mut p = vec![Vector2::zeros()];
        for k in 0..m.n() {
            p.push(p[k] + m.links[k].length * e(th[k]));
        }
        p
    }

    pub fn point(m: &Model, q: &[f64], at: BodyPoint) -> Vector2<f64> {
        let th = theta(q);
        joints(m, q)[at.link] + at.dist * e(th[at.link])
    }

    pub fn jac(m: &Model, q: &[f64], at: BodyPoint) -> DMatrix<f64> {
        let p = joints(m, q);
        let r = point(m, q, at);
        let mut j = DMatrix::zeros(2, m.n());
        for c in 0..=at.link {
            j[(0, c)] = -(r.y - p[c].y);
            j[(1, c)] = r.x - p[c].x;
        }
        j
    }

    pub fn jdot_qdot(m: &Model, q: &[f64], qd: &[f64], at: BodyPoint) -> Vector2<f64> {
        let (th, thd) = (theta(q), theta(qd));
        let mut a = Vector2::zeros();
        for k in 0..=at.link {
            let l = if k == at.link {
                at.dist
            } else {
                m.links[k].length
            };
            a -= l * thd[k] * thd[k] * e(th[k]);
        }
        a
    }

    fn com(m: &Model, k: usize) -> BodyPoint {
        BodyPoint {
            link: k,
            dist: m.links[k].com,
        }
    }

    /// Kane's method: H = Σ m Jcᵀ Jc + I Jωᵀ Jω + m_L Jᵀ J, h = Σ m Jcᵀ J̇c q̇ + m_L Jᵀ J̇ q̇, g = g₀ Σ m Jc,yᵀ.
    pub fn hhg(m: &Model, q: &[f64], qd: &[f64]) -> (DMatrix<f64>, DVector<f64>, DVector<f64>) {
        let n = m.n();
        let (mut h, mut c, mut g) = (DMatrix::zeros(n, n), DVector::zeros(n), DVector::zeros(n));
        let up = Vector2::new(0.0, m.gravity);
        let mut bodies: Vec<(BodyPoint, f64, f64)> = (0..n)
            .map(|k| (com(m, k), m.links[k].mass, m.links[k].inertia))
            .collect();
        bodies.push((BodyPoint::tip(m), m.payload, 0.0));
        for (k, (at, mass, inertia)) in bodies.into_iter().enumerate() {
            let jc = jac(m, q, at);
            h += mass * jc.transpose() * &jc;
            if k < n {
                for a in 0..=k {
                    for b in 0..=k {
                        h[(a, b)] += inertia;
                    }
                }
            }
            c += mass * jc.transpose() * jdot_qdot(m, q, qd, at);
            g += mass * jc.transpose() * up;
        }
        (h, c, g)
    }

    /// ∂s/∂q_k = u₁ᵀ (∂J/∂q_k) a + v₁ᵀ (∂J_F/∂q_k) b − bᵀ (∂H/∂q_k) a with the planar (∂J_r/∂q_k) w =
    /// −Σ_{j ≤ i} w_j (r − p_max(j,k)), k ≤ i.
    pub fn grad_s(m: &Model, q: &[f64], at: BodyPoint) -> DVector<f64> {
        let n = m.n();
        let pos = joints(m, q);
        let tipp = BodyPoint::tip(m);
        let j = jac(m, q, tipp);
        let (h, _, _) = hhg(m, q, &vec![0.0; n]);
        let chol = h.cholesky().unwrap();
        let jf = jac(m, q, at);
        let xf = chol.solve(&jf.transpose());
        // the top singular pair from the eigenproblem of DᵀD, u = D v / ‖D v‖
        let d = &j * &xf;
        let eig = (d.transpose() * &d).symmetric_eigen();
        let v = eig.eigenvectors.column(eig.eigenvalues.imax()).into_owned();
        let u = (&d * &v).normalize();
        let a = &xf * &v;
        let b = chol.solve(&(j.transpose() * &u));
        let djw = |r: Vector2<f64>, link: usize, w: &DVector<f64>, k: usize| -> Vector2<f64> {
            if k > link {
                return Vector2::zeros();
            }
            (0..=link).fold(Vector2::zeros(), |acc, c| acc - w[c] * (r - pos[c.max(k)]))
        };
        let mut bodies: Vec<(BodyPoint, f64)> =
            (0..n).map(|k| (com(m, k), m.links[k].mass)).collect();
        bodies.push((tipp, m.payload));
        let (u2, v2) = (Vector2::new(u[0], u[1]), Vector2::new(v[0], v[1]));
        DVector::from_iterator(
            n,
            (0..n).map(|k| {
                let mut d = u2.dot(&djw(pos[n], n - 1, &a, k))
                    + v2.dot(&djw(point(m, q, at), at.link, &b, k));
                for &(c, mass) in &bodies {
                    let jc = jac(m, q, c);
                    let (ja, jb) = (&jc * &a, &jc * &b);
                    let r = point(m, q, c);
                    d -= mass
                        * (djw(r, c.link, &b, k).dot(&Vector2::new(ja[0], ja[1]))
                            + Vector2::new(jb[0], jb[1]).dot(&djw(r, c.link, &a, k)));
                }
                d
            }),
        )
    }
}

fn close(what: &str, a: &DMatrix<f64>, b: &DMatrix<f64>) {
    let scale = 1.0 + b.abs().max();
    let err = (a - b).abs().max();
    assert!(
        err <= 1e-12 * scale,
        "{what}: chain {a} vs closed form {b} (err {err:e})"
    );
}

fn dv(v: DVector<f64>) -> DMatrix<f64> {
    DMatrix::from_column_slice(v.len(), 1, v.as_slice())
}

fn col(v: Vector2<f64>) -> DMatrix<f64> {
    DMatrix::from_column_slice(2, 1, v.as_slice())
}

fn the_planar_arm_as_a_chain_gives_the_planar_values_to_1e_12() {
    let mut r = rng(0x9a1);
    let mut smooth = 0;
    for (m, q) in cases(31, 120) {
        let arm = Arm::planar(&m);
        let n = m.n();
        let qd = random_qd(&mut r, n);
        let at = random_point(&mut r, &m);
        let tipp = BodyPoint::tip(&m);
        let fr = arm.frames(&q);
        let pos = closed::joints(&m, &q);
        for k in 0..n {
            close(
                "joint position",
                &col(Vector2::new(fr.pos[k].x, fr.pos[k].y)),
                &col(pos[k]),
            );
        }
        let x = arm.tip(&q);
        close("tip", &col(Vector2::new(x[0], x[1])), &col(pos[n]));
        let p = arm.point(&q, at.into());
        close(
            "body point",
            &col(Vector2::new(p[0], p[1])),
            &col(closed::point(&m, &q, at)),
        );
        close("J", &arm.jacobian(&q), &closed::jac(&m, &q, tipp));
        close(
            "J_F",
            &arm.point_jacobian(&q, at.into()),
            &closed::jac(&m, &q, at),
        );
        let a = arm.point_jdot_qdot(&q, &qd, at.into());
        close(
            "J̇_F q̇",
            &col(Vector2::new(a[0], a[1])),
            &col(closed::jdot_qdot(&m, &q, &qd, at)),
        );
        let (h, c, g) = closed::hhg(&m, &q, &qd);
        close("H", &arm.inertia(&q), &h);
        close("h", &dv(arm.coriolis(&q, &qd)), &dv(c));
        close("g", &dv(arm.gravity(&q)), &dv(g));
        let (j, jf) = (closed::jac(&m, &q, tipp), closed::jac(&m, &q, at));
        let s = sensitivity(&j, &h, &jf).unwrap();
        let (s_chain, grad) = sensitivity_gradient_arm(&arm, &q, at.into()).unwrap();
        assert!(
            (s_chain - s).abs() <= 1e-12 * (1.0 + s),
            "s: {s_chain} vs {s}"
        );
        // ∇s where it is defined: away from the kinks σ₁ = σ₂ of s (there the two pick different one-sided slopes)
        let sv = forcesweep::cpu::measures::dynamic_map(&j, &h, &jf)
            .unwrap()
            .singular_values();
        if sv.max() - sv.min() > 1e-3 * sv.max() {
            let gcl = closed::grad_s(&m, &q, at);
            close("∇s", &dv(grad), &dv(gcl));
            smooth += 1;
        }
        for inv in [Inverse::Pinv, Inverse::Dyn] {
            let ps = psi(
                &generalized(&inv, &arm.jacobian(&q), &arm.inertia(&q)).unwrap(),
                &arm.point_jacobian(&q, at.into()),
            );
            let pc = psi(&generalized(&inv, &j, &h).unwrap(), &jf);
            assert!(
                (ps - pc).abs() <= 1e-12 * (1.0 + pc),
                "ψ {inv:?}: {ps} vs {pc}"
            );
        }
    }
    assert!(smooth > 90, "{smooth} cases away from the kinks of s");
}

crate::common::tests!(
    cpu: [
        the_planar_arm_as_a_chain_gives_the_planar_values_to_1e_12,
    ],
    gpu: [
    ],
);
