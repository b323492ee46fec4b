//! Property tests of the f64 reference path on seeded random arms (n = 3…8) and configurations. Every test
//! asserts an identity of the mathematics, with its tolerance stated where it is compared.

#![allow(clippy::needless_range_loop)]

use crate::common;

use common::{cases, max_abs, random_point, random_q, random_qd, rng};
use forcesweep::cpu::dynamics::{
    coriolis, external_torque, forward_dynamics, friction, gravity, inertia, kinetic_energy,
    potential_energy, PointForce,
};
use forcesweep::cpu::ik::{solve_last_two, wrap_angle, Branch};
use forcesweep::cpu::integrate::rk4_step;
use forcesweep::cpu::inverse::{
    dyn_consistent, generalized, null_projector, pinv, weighted_pinv, Inverse,
};
use forcesweep::cpu::kinematics::{
    jacobian, jdot_qdot, point, point_jacobian, point_jdot_qdot, tip, BodyPoint,
};
use forcesweep::cpu::measures::{
    equivalent_forces, evaluate, lemma2_holds, lemma3_holds, psi, psi_f, sensitivity, static_map,
};
use forcesweep::model::Model;
use nalgebra::{DMatrix, DVector, Vector2};
use rand::Rng;

const CASES: usize = 150;

fn shifted(q: &[f64], dir: &[f64], h: f64) -> Vec<f64> {
    q.iter().zip(dir).map(|(a, b)| a + h * b).collect()
}

fn unit(n: usize, k: usize) -> Vec<f64> {
    let mut e = vec![0.0; n];
    e[k] = 1.0;
    e
}

fn point_jacobians_match_central_differences_of_the_kinematics() {
    let mut r = rng(11);
    let h = 1e-6;
    for (m, q) in cases(1, CASES) {
        let n = m.n();
        for at in [random_point(&mut r, &m), BodyPoint::tip(&m)] {
            let jf = point_jacobian(&m, &q, at);
            for k in 0..n {
                let e = unit(n, k);
                let fd = (point(&m, &shifted(&q, &e, h), at) - point(&m, &shifted(&q, &e, -h), at))
                    / (2.0 * h);
                let err = (fd - Vector2::new(jf[(0, k)], jf[(1, k)])).norm();
                assert!(
                    err < 1e-8 * m.reach(),
                    "n={n} point {at:?} column {k}: |J - FD| = {err:e}"
                );
                if k > at.link {
                    assert_eq!(jf[(0, k)], 0.0, "eq. 8: columns beyond link i vanish");
                    assert_eq!(jf[(1, k)], 0.0);
                }
            }
        }
        assert_eq!(jacobian(&m, &q), point_jacobian(&m, &q, BodyPoint::tip(&m)));
    }
}

fn jdot_qdot_matches_a_finite_difference_of_j_along_qdot() {
    let mut r = rng(12);
    let h = 1e-6;
    for (m, q) in cases(2, CASES) {
        let qd = random_qd(&mut r, m.n());
        let at = random_point(&mut r, &m);
        let jp = point_jacobian(&m, &shifted(&q, &qd, h), at);
        let jm = point_jacobian(&m, &shifted(&q, &qd, -h), at);
        let v = DVector::from_column_slice(&qd);
        let fd = (jp - jm) / (2.0 * h) * v;
        let an = point_jdot_qdot(&m, &q, &qd, at);
        let err = (Vector2::new(fd[0], fd[1]) - an).norm();
        assert!(
            err < 1e-6 * (1.0 + an.norm()),
            "J̇q̇ vs FD: {err:e} (|J̇q̇| = {})",
            an.norm()
        );
        // the tip variant is the same function at the tip
        assert_eq!(
            jdot_qdot(&m, &q, &qd),
            point_jdot_qdot(&m, &q, &qd, BodyPoint::tip(&m))
        );
    }
}

fn inertia_is_symmetric_positive_definite() {
    for (m, q) in cases(3, CASES) {
        let h = inertia(&m, &q);
        assert!(
            max_abs(&(&h - h.transpose())) < 1e-12 * max_abs(&h),
            "H symmetric"
        );
        let eig = h.clone().symmetric_eigen();
        let min = eig.eigenvalues.min();
        assert!(min > 0.0, "H positive definite: smallest eigenvalue {min}");
        assert!(h.cholesky().is_some());
    }
}

/// ∂H/∂q_k by central differences.
fn dh_dq(m: &Model, q: &[f64], k: usize) -> DMatrix<f64> {
    let h = 1e-6;
    let e = unit(m.n(), k);
    (inertia(m, &shifted(q, &e, h)) - inertia(m, &shifted(q, &e, -h))) / (2.0 * h)
}

fn coriolis_equals_christoffel_form_and_hdot_minus_2c_is_skew() {
    let mut r = rng(14);
    for (m, q) in cases(4, 60) {
        let n = m.n();
        let qd = random_qd(&mut r, n);
        let dh: Vec<DMatrix<f64>> = (0..n).map(|k| dh_dq(&m, &q, k)).collect();
        // C_ij = Σ_k ½ (∂H_ij/∂q_k + ∂H_ik/∂q_j − ∂H_jk/∂q_i) q̇_k (Christoffel symbols of the first kind)
        let mut c = DMatrix::zeros(n, n);
        let mut hdot = DMatrix::zeros(n, n);
        for i in 0..n {
            for j in 0..n {
                for k in 0..n {
                    c[(i, j)] += 0.5 * (dh[k][(i, j)] + dh[j][(i, k)] - dh[i][(j, k)]) * qd[k];
                    hdot[(i, j)] += dh[k][(i, j)] * qd[k];
                }
            }
        }
        let v = DVector::from_column_slice(&qd);
        let h_an = coriolis(&m, &q, &qd);
        let err = (&c * &v - &h_an).norm();
        assert!(err < 1e-6 * (1.0 + h_an.norm()), "h = C q̇: {err:e}");
        let skew = &hdot - 2.0 * &c;
        let sym = max_abs(&(&skew + skew.transpose()));
        assert!(
            sym < 1e-6 * (1.0 + max_abs(&hdot)),
            "Ḣ − 2C skew-symmetric: {sym:e}"
        );
    }
}

fn forced_dynamics_obey_the_power_balance() {
    // dE/dt = q̇ᵀ H q̈ + ½ q̇ᵀ Ḣ q̇ + q̇ᵀ g must equal the power of τ, of friction and of the external force.
    let mut r = rng(15);
    for (m, q) in cases(5, 60) {
        let n = m.n();
        let qd = random_qd(&mut r, n);
        let tau = DVector::from_iterator(n, (0..n).map(|_| r.gen_range(-20.0..20.0)));
        let f = PointForce {
            at: random_point(&mut r, &m),
            force: Vector2::new(r.gen_range(-50.0..50.0), r.gen_range(-50.0..50.0)),
        };
        let qdd = forward_dynamics(&m, &q, &qd, &tau, &[f]).unwrap();
        let v = DVector::from_column_slice(&qd);
        let mut hdot = DMatrix::zeros(n, n);
        for k in 0..n {
            hdot += dh_dq(&m, &q, k) * qd[k];
        }
        let de =
            v.dot(&(inertia(&m, &q) * &qdd)) + 0.5 * v.dot(&(&hdot * &v)) + v.dot(&gravity(&m, &q));
        let power = v.dot(&tau) - v.dot(&friction(&m, &qd)) + v.dot(&external_torque(&m, &q, &[f]));
        assert!(
            (de - power).abs() < 1e-6 * (1.0 + power.abs()),
            "dE/dt = {de}, power = {power}"
        );
    }
}

fn unforced_frictionless_plant_conserves_energy_to_rk4_accuracy() {
    let mut r = rng(16);
    for (mut m, q) in cases(6, 4) {
        for l in &mut m.links {
            l.friction = 0.0;
        }
        let n = m.n();
        let qd0 = random_qd(&mut r, n);
        let energy = |q: &[f64], qd: &[f64]| kinetic_energy(&m, q, qd) + potential_energy(&m, q);
        let e0 = energy(&q, &qd0);
        let drift = |dt: f64| {
            let (mut x, mut v) = (q.clone(), qd0.clone());
            let steps = (0.5 / dt).round() as usize;
            for _ in 0..steps {
                (x, v) = rk4_step(&x, &v, dt, |x, v| {
                    forward_dynamics(&m, x, v, &DVector::zeros(n), &[])
                        .map(|a| a.as_slice().to_vec())
                })
                .unwrap();
            }
            (energy(&x, &v) - e0).abs()
        };
        let (d1, d2) = (drift(1e-3), drift(5e-4));
        let scale = 1.0 + e0.abs() + kinetic_energy(&m, &q, &qd0);
        assert!(
            d1 < 1e-6 * scale,
            "energy drift over 0.5 s at dt = 1 ms: {d1:e} (scale {scale})"
        );
        // RK4 is 4th order: halving dt shrinks the error ~16×; allow 8…32 where the drift is above round-off
        if d1 > 1e-11 * scale {
            let ratio = d1 / d2;
            assert!(
                (8.0..32.0).contains(&ratio),
                "drift ratio {ratio} (d1 {d1:e}, d2 {d2:e})"
            );
        }
    }
}

fn generalized_inverses_are_right_inverses_and_jbar_is_dynamically_consistent() {
    let mut r = rng(17);
    for (m, q) in cases(7, CASES) {
        let n = m.n();
        let j = jacobian(&m, &q);
        let h = inertia(&m, &q);
        let w = DMatrix::from_diagonal(&DVector::from_iterator(
            n,
            (0..n).map(|_| r.gen_range(0.2..5.0)),
        ));
        let i2 = DMatrix::<f64>::identity(2, 2);
        for (name, js) in [
            ("J⁺", pinv(&j).unwrap()),
            ("J̄", dyn_consistent(&j, &h).unwrap()),
            ("J_W⁺", weighted_pinv(&j, &w).unwrap()),
        ] {
            let e = max_abs(&(&j * &js - &i2));
            assert!(e < 1e-10, "{name}: J J# = I, off by {e:e}");
            let nproj = null_projector(&j, &js);
            assert!(max_abs(&(&j * &nproj)) < 1e-10, "{name}: J N = 0");
            assert!(
                max_abs(&(&nproj * &nproj - &nproj)) < 1e-9,
                "{name}: N idempotent"
            );
        }
        let jp = pinv(&j).unwrap();
        // Moore–Penrose: J⁺ J symmetric
        let pj = &jp * &j;
        assert!(max_abs(&(&pj - pj.transpose())) < 1e-10);
        // dynamic consistency: J H⁻¹ N̄ᵀ = 0
        let jbar = dyn_consistent(&j, &h).unwrap();
        let nbar = null_projector(&j, &jbar);
        let hinv = h.clone().try_inverse().unwrap();
        let e = max_abs(&(&j * hinv * nbar.transpose()));
        assert!(e < 1e-10, "J H⁻¹ N̄ᵀ = 0, off by {e:e}");
        // J_W⁺ with W = H is J̄
        assert!(max_abs(&(weighted_pinv(&j, &h).unwrap() - &jbar)) < 1e-12);
    }
}

fn equivalent_forces_satisfy_eq_12() {
    let mut r = rng(18);
    for (m, q) in cases(8, CASES) {
        let j = jacobian(&m, &q);
        let h = inertia(&m, &q);
        let at = random_point(&mut r, &m);
        let jf = point_jacobian(&m, &q, at);
        let f0 = Vector2::new(r.gen_range(-100.0..100.0), r.gen_range(-100.0..100.0));
        for inv in [Inverse::Pinv, Inverse::Dyn] {
            let js = generalized(&inv, &j, &h).unwrap();
            let (fe, te) = equivalent_forces(&j, &js, &jf, f0);
            let lhs = j.transpose() * fe + te;
            let rhs = jf.transpose() * f0;
            assert!(
                (&lhs - &rhs).norm() < 1e-9 * (1.0 + rhs.norm()),
                "{inv:?}: Jᵀ F_eq + τ_eq = J_Fᵀ F₀"
            );
        }
    }
}

fn lemma_6_psi_f_is_bounded_by_psi_with_equality_at_the_maximising_direction() {
    let mut r = rng(19);
    for (m, q) in cases(9, CASES) {
        let j = jacobian(&m, &q);
        let h = inertia(&m, &q);
        let at = random_point(&mut r, &m);
        let jf = point_jacobian(&m, &q, at);
        for inv in [Inverse::Pinv, Inverse::Dyn] {
            let js = generalized(&inv, &j, &h).unwrap();
            let p = psi(&js, &jf);
            let mut best = 0.0f64;
            for k in 0..720 {
                let a = k as f64 * std::f64::consts::PI / 360.0;
                let pf = psi_f(&js, &jf, Vector2::new(a.cos(), a.sin()));
                assert!(pf <= p * (1.0 + 1e-12) + 1e-15, "ψ_F = {pf} > ψ = {p}");
                best = best.max(pf);
            }
            assert!(
                best >= p * (1.0 - 1e-4),
                "sampled max {best} far below ψ = {p}"
            );
            // equality at the right singular vector of J#ᵀ J_Fᵀ
            let svd = static_map(&js, &jf).svd(true, true);
            let vt = svd.v_t.unwrap();
            let i = svd.singular_values.imax();
            let v1 = Vector2::new(vt[(i, 0)], vt[(i, 1)]);
            let pf = psi_f(&js, &jf, v1);
            assert!(
                (pf - p).abs() <= 1e-12 * (1.0 + p),
                "ψ_F(v₁) = {pf} vs ψ = {p}"
            );
        }
    }
}

/// The torque of eq. 33 with friction compensation, for a given J#, desired task acceleration `a` and φ = 0.
fn controller_torque(
    m: &Model,
    q: &[f64],
    qd: &[f64],
    js: &DMatrix<f64>,
    a: Vector2<f64>,
) -> DVector<f64> {
    let j = jacobian(m, q);
    let v = DVector::from_column_slice(qd);
    let kn = 50.0;
    let task = js * (a - jdot_qdot(m, q, qd));
    let null = null_projector(&j, js) * (-kn * &v);
    inertia(m, q) * (task + null) + coriolis(m, q, qd) + gravity(m, q) + friction(m, qd)
}

fn s_does_not_depend_on_the_generalized_inverse() {
    // Under eq. 33 the task acceleration a force adds is J H⁻¹ J_Fᵀ F₀ (eq. 36) whatever J# is, and its largest
    // gain over unit forces is s (eq. 31). Check it through the forward dynamics for three different J#.
    let mut r = rng(20);
    for (m, q) in cases(10, 60) {
        let n = m.n();
        let qd = random_qd(&mut r, n);
        let at = random_point(&mut r, &m);
        let j = jacobian(&m, &q);
        let h = inertia(&m, &q);
        let jf = point_jacobian(&m, &q, at);
        let s = sensitivity(&j, &h, &jf).unwrap();
        let a = Vector2::new(r.gen_range(-3.0..3.0), r.gen_range(-3.0..3.0));
        let w = DMatrix::from_diagonal(&DVector::from_iterator(
            n,
            (0..n).map(|_| r.gen_range(0.2..5.0)),
        ));
        let mut gains = Vec::new();
        for inv in [Inverse::Pinv, Inverse::Dyn, Inverse::Weighted(w)] {
            let js = generalized(&inv, &j, &h).unwrap();
            let tau = controller_torque(&m, &q, &qd, &js, a);
            let mut gain = 0.0f64;
            for k in 0..360 {
                let ang = k as f64 * std::f64::consts::PI / 180.0;
                let f0 = Vector2::new(ang.cos(), ang.sin());
                let qdd =
                    forward_dynamics(&m, &q, &qd, &tau, &[PointForce { at, force: f0 }]).unwrap();
                let xdd = &j * qdd;
                let xdd = Vector2::new(xdd[0], xdd[1]) + jdot_qdot(&m, &q, &qd);
                let expected = a + {
                    let d = &j * h.clone().cholesky().unwrap().solve(&(jf.transpose() * f0));
                    Vector2::new(d[0], d[1])
                };
                assert!(
                    (xdd - expected).norm() < 1e-8 * (1.0 + expected.norm()),
                    "{inv:?}: ẍ = a + J H⁻¹ J_Fᵀ F₀"
                );
                gain = gain.max((xdd - a).norm());
            }
            assert!(
                gain <= s * (1.0 + 1e-9) && gain >= s * (1.0 - 1e-4),
                "{inv:?}: max gain {gain} vs s {s}"
            );
            gains.push(gain);
        }
        let spread = (gains[0] - gains[1]).abs().max((gains[0] - gains[2]).abs());
        assert!(
            spread < 1e-7 * (1.0 + s),
            "gain spread across J# {spread:e}"
        );
    }
}

fn inverse_kinematics_reaches_the_target_on_both_branches() {
    let mut r = rng(21);
    for n in 2..=8 {
        for _ in 0..40 {
            let m = common::random_arm(&mut r, n);
            let q = random_q(&mut r, n);
            let target = tip(&m, &q);
            let free = &q[..n - 2];
            let mut matched = false;
            for b in Branch::BOTH {
                let sol = solve_last_two(&m, free, target, b)
                    .expect("the target of a real configuration is reachable");
                assert_eq!(&sol[..n - 2], free, "free joints untouched");
                let err = (tip(&m, &sol) - target).norm();
                assert!(
                    err < 1e-12 * m.reach().max(1.0) * 10.0,
                    "n={n} {b:?}: tip off by {err:e}"
                );
                assert!(b.sign() * sol[n - 1] >= 0.0, "branch sign of q_n");
                assert!((-std::f64::consts::PI..std::f64::consts::PI).contains(&sol[n - 2]));
                matched |= (wrap_angle(sol[n - 1] - q[n - 1])).abs() < 1e-6
                    && (wrap_angle(sol[n - 2] - q[n - 2])).abs() < 1e-6;
            }
            assert!(
                matched,
                "one branch recovers the configuration the target came from"
            );
            // far away: unreachable on both branches
            let far = target + Vector2::new(3.0 * m.reach(), 0.0);
            for b in Branch::BOTH {
                assert!(solve_last_two(&m, free, far, b).is_err());
            }
        }
    }
}

fn paper_inertia_at_q0_matches_an_independent_closed_form() {
    // Uniform rods l = 1, m = 1, l_c = 0.5, I = 1/12, payload 1 kg at the tip. Written from the dot products of
    // link vectors: for body k (COM of link k, or the payload) and joints i, j ≤ k,
    //   H_ij += m (Σ_{a=i..k} l'_a e_a) · (Σ_{b=j..k} l'_b e_b) = m Σ_a Σ_b l'_a l'_b cos(θ_a − θ_b),
    // with l'_a = 1 for a < k and l'_k = 0.5 (COM) or 1 (payload), plus I for every i, j ≤ k.
    let q = [2.2, -1.2, 1.77, -2.58];
    let th: Vec<f64> = q
        .iter()
        .scan(0.0, |s, v| {
            *s += v;
            Some(*s)
        })
        .collect();
    let mut expect = [[0.0f64; 4]; 4];
    for i in 0..4 {
        for jj in 0..4 {
            for k in i.max(jj)..4 {
                for (mass, last) in [(1.0, 0.5), (if k == 3 { 1.0 } else { 0.0 }, 1.0)] {
                    let mut dot = 0.0;
                    for a in i..=k {
                        for b in jj..=k {
                            let la = if a == k { last } else { 1.0 };
                            let lb = if b == k { last } else { 1.0 };
                            dot += la * lb * (th[a] - th[b]).cos();
                        }
                    }
                    expect[i][jj] += mass * dot;
                }
                expect[i][jj] += 1.0 / 12.0;
            }
        }
    }
    let h = inertia(&Model::paper(), &q);
    for i in 0..4 {
        for jj in 0..4 {
            assert!(
                (h[(i, jj)] - expect[i][jj]).abs() < 1e-12,
                "H[{i}][{jj}] = {} vs {}",
                h[(i, jj)],
                expect[i][jj]
            );
        }
    }
}

fn lemma_2_configuration_sends_the_force_to_the_base() {
    // A_F at the end of link 2, link 2 aligned with link 1 (q2 = 0), F₀ along the links: J_Fᵀ F₀ = 0.
    let m = Model::paper();
    let q = [0.7, 0.0, 1.0, -0.5];
    let at = BodyPoint::end_of(&m, 1);
    let f0 = 30.0 * Vector2::new(0.7f64.cos(), 0.7f64.sin());
    let ev = evaluate(&m, &q, at, Some(f0), None).unwrap();
    assert_eq!(ev.lemma2, Some(true));
    assert_eq!(ev.lemma3, Some(false));
    let fe = ev.f_eq.unwrap();
    let te = ev.tau_eq.unwrap();
    for v in fe
        .pinv
        .iter()
        .chain(&fe.dyn_)
        .chain(&te.pinv)
        .chain(&te.dyn_)
    {
        assert!(v.abs() < 1e-12, "F_eq = 0 and τ_eq = 0 (got {v})");
    }
    // perturb the direction: no longer detected, and F_eq is no longer zero
    let f1 = 30.0 * Vector2::new(0.8f64.cos(), 0.8f64.sin());
    let jf = point_jacobian(&m, &q, at);
    assert!(!lemma2_holds(&m, &jf, f1, 1e-9));
    let ev = evaluate(&m, &q, at, Some(f1), None).unwrap();
    assert!(ev.f_eq.unwrap().pinv.iter().any(|v| v.abs() > 1e-3));
}

fn lemma_3_configuration_passes_the_force_to_the_end_effector_unchanged() {
    // A_F at the end of link 2, links 3 and 4 stretched along link 2 (q3 = q4 = 0), F₀ along them:
    // J_Bᵀ F₀ = 0 and r_B × f₀ = 0, so F_eq = F₀ and τ_eq = 0 for every J#.
    let m = Model::paper();
    let q = [0.4, 1.1, 0.0, 0.0];
    let at = BodyPoint::end_of(&m, 1);
    let f0 = -25.0 * Vector2::new(1.5f64.cos(), 1.5f64.sin());
    let ev = evaluate(&m, &q, at, Some(f0), None).unwrap();
    assert_eq!(ev.lemma3, Some(true));
    assert_eq!(ev.lemma2, Some(false));
    let fe = ev.f_eq.unwrap();
    let te = ev.tau_eq.unwrap();
    for f in [fe.pinv, fe.dyn_] {
        assert!(
            (f[0] - f0.x).abs() < 1e-9 && (f[1] - f0.y).abs() < 1e-9,
            "F_eq = F₀: {f:?} vs {f0:?}"
        );
    }
    for t in te.pinv.iter().chain(&te.dyn_) {
        assert!(t.abs() < 1e-9, "τ_eq = 0 (got {t})");
    }
    assert!(lemma3_holds(&m, &q, at, f0, 1e-9));
    // bend link 4: condition 1 fails
    assert!(!lemma3_holds(&m, &[0.4, 1.1, 0.0, 0.3], at, f0, 1e-9));
}

fn evaluate_refuses_singular_configurations() {
    let m = Model::paper();
    let e = evaluate(
        &m,
        &[0.3, 0.0, 0.0, 0.0],
        BodyPoint::end_of(&m, 1),
        None,
        None,
    )
    .unwrap_err();
    assert!(e.to_string().contains("singular"), "{e}");
}

fn analytic_gradient_of_s_matches_central_differences() {
    use forcesweep::cpu::measures::sensitivity_gradient;
    let mut r = rng(22);
    let mut checked = 0;
    for (m, q) in cases(12, CASES) {
        let at = random_point(&mut r, &m);
        let j = jacobian(&m, &q);
        let h = inertia(&m, &q);
        let jf = point_jacobian(&m, &q, at);
        // skip near-degenerate σ₁ ≈ σ₂, where s has a kink
        let svd = forcesweep::cpu::measures::dynamic_map(&j, &h, &jf)
            .unwrap()
            .svd(false, false);
        let (s1, s2) = (svd.singular_values.max(), svd.singular_values.min());
        if s1 - s2 < 1e-3 * s1 {
            continue;
        }
        let (s, g) = sensitivity_gradient(&m, &q, at).unwrap();
        assert!((s - s1).abs() < 1e-12 * (1.0 + s1), "s = {s} vs σ₁ = {s1}");
        let hstep = 1e-6;
        for k in 0..m.n() {
            let e = unit(m.n(), k);
            let sp = sensitivity(
                &jacobian(&m, &shifted(&q, &e, hstep)),
                &inertia(&m, &shifted(&q, &e, hstep)),
                &point_jacobian(&m, &shifted(&q, &e, hstep), at),
            )
            .unwrap();
            let sm = sensitivity(
                &jacobian(&m, &shifted(&q, &e, -hstep)),
                &inertia(&m, &shifted(&q, &e, -hstep)),
                &point_jacobian(&m, &shifted(&q, &e, -hstep), at),
            )
            .unwrap();
            let fd = (sp - sm) / (2.0 * hstep);
            assert!(
                (fd - g[k]).abs() < 1e-6 * (1.0 + g.norm()),
                "n={} {at:?} ∂s/∂q{}: analytic {} vs FD {fd}",
                m.n(),
                k + 1,
                g[k]
            );
        }
        checked += 1;
    }
    assert!(checked > 100, "{checked} cases");
}

crate::common::tests!(
    cpu: [
        point_jacobians_match_central_differences_of_the_kinematics,
        jdot_qdot_matches_a_finite_difference_of_j_along_qdot,
        inertia_is_symmetric_positive_definite,
        coriolis_equals_christoffel_form_and_hdot_minus_2c_is_skew,
        forced_dynamics_obey_the_power_balance,
        unforced_frictionless_plant_conserves_energy_to_rk4_accuracy,
        generalized_inverses_are_right_inverses_and_jbar_is_dynamically_consistent,
        equivalent_forces_satisfy_eq_12,
        lemma_6_psi_f_is_bounded_by_psi_with_equality_at_the_maximising_direction,
        s_does_not_depend_on_the_generalized_inverse,
        inverse_kinematics_reaches_the_target_on_both_branches,
        paper_inertia_at_q0_matches_an_independent_closed_form,
        lemma_2_configuration_sends_the_force_to_the_base,
        lemma_3_configuration_passes_the_force_to_the_end_effector_unchanged,
        evaluate_refuses_singular_configurations,
        analytic_gradient_of_s_matches_central_differences,
    ],
    gpu: [
    ],
);
