//! Property tests of the chain algorithms on spatial arms: seeded random chains (n = 3…9, random joint kinds —
//! about one joint in five prismatic —, axes, origins, masses, centres of mass, full inertia tensors, damping)
//! and the Panda at random configurations within its limits. Every test asserts an identity of the mathematics
//! (the planar tests of `reference_math.rs`, in 3-D), with its tolerance stated where it is compared.

#![allow(clippy::needless_range_loop)]

use crate::common;

use common::chains::{panda, random_chain, random_point, random_q, random_qd, unit3};
use common::rng;
use forcesweep::cpu::arm::{Arm, ChainForce, Task};
use forcesweep::cpu::control::{ControllerConfig, TaskRef, WeightedPoint};
use forcesweep::cpu::inverse::{condition_ratio, generalized, null_projector, Inverse};
use forcesweep::cpu::measures::{psi, psi_f, sensitivity, sensitivity_gradient_arm, static_map};
use forcesweep::cpu::rigid::dynamics::world_inertia;
use forcesweep::cpu::rigid::{columns, frames};
use forcesweep::model::chain::ChainPoint;
use glam::DVec3;
use nalgebra::{DMatrix, DVector, Vector3};
use rand::Rng;

/// Random chains n = 3…9 and the Panda (every fourth case), with a configuration whose position Jacobian is
/// comfortably non-singular.
fn cases(seed: u64, count: usize) -> Vec<(Arm, Vec<f64>)> {
    let mut r = rng(seed);
    let mut out = Vec::new();
    while out.len() < count {
        let chain = if out.len() % 4 == 3 {
            panda()
        } else {
            let n = r.gen_range(3..=9);
            random_chain(&mut r, n)
        };
        let q = random_q(&mut r, &chain);
        let arm = Arm {
            chain,
            task: Task::Position,
        };
        if condition_ratio(&arm.jacobian(&q)) > 0.05 {
            out.push((arm, q));
        }
    }
    out
}

fn shifted(q: &[f64], dir: &[f64], h: f64) -> Vec<f64> {
    q.iter().zip(dir).map(|(a, b)| a + h * b).collect()
}

fn unit(n: usize, k: usize) -> Vec<f64> {
    let mut e = vec![0.0; n];
    e[k] = 1.0;
    e
}

fn v3(v: DVec3) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

fn jacobians_match_central_differences_of_the_kinematics() {
    let mut r = rng(101);
    let h = 1e-6;
    for (arm, q) in cases(1, 80) {
        let n = arm.n();
        let pose = Arm {
            chain: arm.chain.clone(),
            task: Task::Pose,
        };
        let j6 = pose.jacobian(&q);
        let at = random_point(&mut r, &arm.chain);
        let jf = arm.point_jacobian(&q, at);
        for k in 0..n {
            let (qp, qm) = (shifted(&q, &unit(n, k), h), shifted(&q, &unit(n, k), -h));
            let fd = (arm.point(&qp, at) - arm.point(&qm, at)) / (2.0 * h);
            assert!((fd - jf.column(k)).norm() < 1e-8, "J_F column {k}");
            if k > at.body {
                assert_eq!(
                    jf.column(k).norm(),
                    0.0,
                    "columns beyond the point's body vanish"
                );
            }
            let fd = (arm.tip(&qp) - arm.tip(&qm)) / (2.0 * h);
            assert!(
                (fd - j6.column(k).rows(0, 3)).norm() < 1e-8,
                "J linear column {k}"
            );
            // angular rows: Ṙ Rᵀ = [ω]ₓ
            let (rp, rm, r0) = (
                pose.tip_rotation(&qp),
                pose.tip_rotation(&qm),
                pose.tip_rotation(&q),
            );
            let w = (rp - rm) * (1.0 / (2.0 * h)) * r0.transpose();
            let omega = Vector3::new(w.y_axis.z, w.z_axis.x, w.x_axis.y);
            assert!(
                (omega - j6.column(k).rows(3, 3)).norm() < 1e-8,
                "J angular column {k}"
            );
        }
    }
}

fn jdot_qdot_matches_a_finite_difference_of_j_along_qdot() {
    let mut r = rng(102);
    let h = 1e-6;
    for (arm, q) in cases(2, 80) {
        let qd = random_qd(&mut r, arm.n());
        let pose = Arm {
            chain: arm.chain.clone(),
            task: Task::Pose,
        };
        let v = DVector::from_column_slice(&qd);
        let fd = (pose.jacobian(&shifted(&q, &qd, h)) - pose.jacobian(&shifted(&q, &qd, -h)))
            / (2.0 * h)
            * &v;
        let an = pose.jdot_qdot(&q, &qd);
        assert!(
            (&fd - &an).norm() < 1e-6 * (1.0 + an.norm()),
            "J̇q̇ (pose) {fd} vs {an}"
        );
        let at = random_point(&mut r, &arm.chain);
        let fd = (arm.point_jacobian(&shifted(&q, &qd, h), at)
            - arm.point_jacobian(&shifted(&q, &qd, -h), at))
            / (2.0 * h)
            * &v;
        let an = arm.point_jdot_qdot(&q, &qd, at);
        assert!((&fd - &an).norm() < 1e-6 * (1.0 + an.norm()), "J̇_F q̇");
    }
}

/// ∂H/∂q_k by central differences.
fn dh_dq(arm: &Arm, q: &[f64], k: usize) -> DMatrix<f64> {
    let h = 1e-6;
    let e = unit(arm.n(), k);
    (arm.inertia(&shifted(q, &e, h)) - arm.inertia(&shifted(q, &e, -h))) / (2.0 * h)
}

fn inertia_is_spd_the_jacobian_sum_and_h_g_follow_from_christoffel_and_the_potential() {
    let mut r = rng(103);
    for (arm, q) in cases(3, 60) {
        let n = arm.n();
        let h = arm.inertia(&q);
        let scale = h.abs().max();
        assert!(
            (&h - h.transpose()).abs().max() <= 1e-14 * scale,
            "H symmetric"
        );
        assert!(
            h.clone().symmetric_eigen().eigenvalues.min() > 0.0,
            "H positive definite"
        );
        // CRBA equals Σ_bodies m J_cᵀ J_c + J_ωᵀ I_w J_ω
        let fr = frames(&arm.chain, &q);
        let mut sum = DMatrix::zeros(n, n);
        for b in 0..n {
            let wi = world_inertia(&arm.chain, &fr, b);
            let (lin, ang) = columns(&arm.chain, &fr, b, wi.com);
            let jc = DMatrix::from_fn(3, n, |i, j| lin[j][i]);
            let jw = DMatrix::from_fn(3, n, |i, j| ang[j][i]);
            let iw = DMatrix::from_fn(3, 3, |i, j| wi.inertia.col(j)[i]);
            sum += wi.mass * jc.transpose() * &jc + jw.transpose() * iw * &jw;
        }
        assert!((&h - &sum).abs().max() <= 1e-12 * scale, "CRBA vs Σ Jᵀ M J");
        // h = C q̇ with the Christoffel symbols of the first kind of H
        let qd = random_qd(&mut r, n);
        let dh: Vec<DMatrix<f64>> = (0..n).map(|k| dh_dq(&arm, &q, k)).collect();
        let mut c = DMatrix::<f64>::zeros(n, n);
        for i in 0..n {
            for j in 0..n {
                for k in 0..n {
                    c[(i, j)] += 0.5 * (dh[k][(i, j)] + dh[j][(i, k)] - dh[i][(j, k)]) * qd[k];
                }
            }
        }
        let h_an = arm.coriolis(&q, &qd);
        let err = (&c * DVector::from_column_slice(&qd) - &h_an).norm();
        assert!(err < 1e-6 * (1.0 + h_an.norm()), "h = C q̇: {err:e}");
        // g = ∂V/∂q
        let g = arm.gravity(&q);
        for k in 0..n {
            let e = unit(n, k);
            let fd = (arm.potential_energy(&shifted(&q, &e, 1e-6))
                - arm.potential_energy(&shifted(&q, &e, -1e-6)))
                / 2e-6;
            assert!(
                (fd - g[k]).abs() < 1e-6 * (1.0 + g.norm()),
                "g = ∂V/∂q, joint {k}"
            );
        }
    }
}

fn forced_dynamics_obey_the_power_balance() {
    // dE/dt = q̇ᵀ H q̈ + ½ q̇ᵀ Ḣ q̇ + q̇ᵀ g = q̇ᵀ (τ − B q̇ + J_Fᵀ F₀)
    let mut r = rng(104);
    for (arm, q) in cases(4, 60) {
        let n = arm.n();
        let qd = random_qd(&mut r, n);
        let tau = DVector::from_iterator(n, (0..n).map(|_| r.gen_range(-10.0..10.0)));
        let f = ChainForce {
            at: random_point(&mut r, &arm.chain),
            force: DVec3::new(
                r.gen_range(-30.0..30.0),
                r.gen_range(-30.0..30.0),
                r.gen_range(-30.0..30.0),
            ),
        };
        let qdd = arm.forward_dynamics(&q, &qd, &tau, &[f]).unwrap();
        let v = DVector::from_column_slice(&qd);
        let mut hdot = DMatrix::zeros(n, n);
        for k in 0..n {
            hdot += dh_dq(&arm, &q, k) * qd[k];
        }
        let de =
            v.dot(&(arm.inertia(&q) * &qdd)) + 0.5 * v.dot(&(&hdot * &v)) + v.dot(&arm.gravity(&q));
        let power = v.dot(&tau) - v.dot(&arm.friction(&qd)) + v.dot(&arm.external_torque(&q, &[f]));
        assert!(
            (de - power).abs() < 1e-6 * (1.0 + power.abs()),
            "dE/dt = {de}, power = {power}"
        );
    }
}

fn generalized_inverses_are_right_inverses_for_position_and_pose_tasks() {
    let mut r = rng(105);
    for (arm, q) in cases(5, 80) {
        let n = arm.n();
        for task in [Task::Position, Task::Pose] {
            if task == Task::Pose && n < 7 {
                continue;
            }
            let a = Arm {
                chain: arm.chain.clone(),
                task,
            };
            let j = a.jacobian(&q);
            if condition_ratio(&j) < 1e-3 {
                continue;
            }
            let h = a.inertia(&q);
            let w = DMatrix::from_diagonal(&DVector::from_iterator(
                n,
                (0..n).map(|_| r.gen_range(0.2..5.0)),
            ));
            for inv in [Inverse::Pinv, Inverse::Dyn, Inverse::Weighted(w)] {
                let js = generalized(&inv, &j, &h).unwrap();
                let m = task.m();
                let err = (&j * &js - DMatrix::identity(m, m)).abs().max();
                assert!(err < 1e-9, "{task:?} {inv:?}: J J# = I ({err:e})");
                let nproj = null_projector(&j, &js);
                assert!((&j * &nproj).abs().max() < 1e-9, "J N = 0");
            }
        }
    }
}

fn lemma_6_psi_f_is_bounded_by_psi_with_equality_at_the_maximising_direction() {
    let mut r = rng(106);
    for (arm, q) in cases(6, 80) {
        let j = arm.jacobian(&q);
        let h = arm.inertia(&q);
        let at = random_point(&mut r, &arm.chain);
        let jf = arm.point_jacobian(&q, at);
        for inv in [Inverse::Pinv, Inverse::Dyn] {
            let js = generalized(&inv, &j, &h).unwrap();
            let p = psi(&js, &jf);
            for _ in 0..400 {
                let d = unit3(&mut r);
                let pf = psi_f(&js, &jf, v3(d));
                assert!(pf <= p * (1.0 + 1e-12) + 1e-15, "ψ_F = {pf} > ψ = {p}");
            }
            let svd = static_map(&js, &jf).svd(true, true);
            let i = svd.singular_values.imax();
            let v1 = svd.v_t.unwrap().row(i).transpose();
            let pf = psi_f(&js, &jf, v1);
            assert!(
                (pf - p).abs() <= 1e-12 * (1.0 + p),
                "ψ_F(v₁) = {pf} vs ψ = {p}"
            );
        }
    }
}

fn the_controller_obeys_eq_36_with_friction_compensation() {
    // ë + K_v ė + K_p e = −J H⁻¹ J_Fᵀ F₀ at every instant, for every J#, with a null-space motion (k_g ≠ 0)
    let mut r = rng(107);
    for (arm, q) in cases(7, 40) {
        let n = arm.n();
        let qd = random_qd(&mut r, n);
        let at = random_point(&mut r, &arm.chain);
        let cfg = ControllerConfig {
            compensate_friction: true,
            ..ControllerConfig::default()
        };
        let w = DMatrix::from_diagonal(&DVector::from_iterator(
            n,
            (0..n).map(|_| r.gen_range(0.2..5.0)),
        ));
        for inv in [Inverse::Pinv, Inverse::Dyn, Inverse::Weighted(w)] {
            let points = vec![WeightedPoint { at, weight: 1.0 }];
            let ctl = cfg
                .controller::<3, ChainPoint>(n, inv.clone(), points)
                .unwrap();
            let x = arm.tip(&q);
            let rf = TaskRef::<3> {
                x: Vector3::new(x[0] + 0.01, x[1] - 0.02, x[2] + 0.005),
                xd: Vector3::new(0.1, 0.0, -0.05),
                xdd: Vector3::new(0.5, -0.3, 0.2),
            };
            let out = ctl.torque(&arm, &q, &qd, &rf, -5.0).unwrap();
            let f0 = DVec3::new(
                r.gen_range(-20.0..20.0),
                r.gen_range(-20.0..20.0),
                r.gen_range(-20.0..20.0),
            );
            let force = ChainForce { at, force: f0 };
            let qdd = arm.forward_dynamics(&q, &qd, &out.tau, &[force]).unwrap();
            let j = arm.jacobian(&q);
            let v = DVector::from_column_slice(&qd);
            let xdd = &j * &qdd + arm.jdot_qdot(&q, &qd);
            let ed = DVector::from_column_slice(rf.xd.as_slice()) - &j * &v;
            let edd = DVector::from_column_slice(rf.xdd.as_slice()) - xdd;
            let e = DVector::from_column_slice(out.e.as_slice());
            let kv = DVector::from_column_slice(ctl.kv.as_slice());
            let kp = DVector::from_column_slice(ctl.kp.as_slice());
            let chol = arm.inertia(&q).cholesky().unwrap();
            let dist = &j
                * chol.solve(
                    &(arm.point_jacobian(&q, at).transpose()
                        * DVector::from_column_slice(&f0.to_array())),
                );
            let resid = &edd + kv.component_mul(&ed) + kp.component_mul(&e) + &dist;
            let scale = 1.0 + kp.component_mul(&e).norm() + dist.norm() + edd.norm();
            assert!(
                resid.norm() < 1e-8 * scale,
                "{inv:?}: eq. 36 residual {:e}",
                resid.norm()
            );
        }
    }
}

fn analytic_gradient_of_s_matches_central_differences() {
    let mut r = rng(108);
    let mut checked = 0;
    for (arm, q) in cases(8, 100) {
        let at = random_point(&mut r, &arm.chain);
        let s_of = |q: &[f64]| {
            sensitivity(
                &arm.jacobian(q),
                &arm.inertia(q),
                &arm.point_jacobian(q, at),
            )
            .unwrap()
        };
        let d = &arm.jacobian(&q)
            * arm
                .inertia(&q)
                .cholesky()
                .unwrap()
                .solve(&arm.point_jacobian(&q, at).transpose());
        let sv = d.singular_values();
        let mut sorted: Vec<f64> = sv.iter().copied().collect();
        sorted.sort_by(|a, b| b.total_cmp(a));
        // away from the kinks σ₁ = σ₂
        if sorted[0] - sorted[1] < 1e-3 * sorted[0] {
            continue;
        }
        let (s, g) = sensitivity_gradient_arm(&arm, &q, at).unwrap();
        assert!(
            (s - sorted[0]).abs() < 1e-12 * (1.0 + s),
            "s = {s} vs σ₁ = {}",
            sorted[0]
        );
        let h = 1e-6;
        for k in 0..arm.n() {
            let e = unit(arm.n(), k);
            let fd = (s_of(&shifted(&q, &e, h)) - s_of(&shifted(&q, &e, -h))) / (2.0 * h);
            assert!(
                (fd - g[k]).abs() < 1e-6 * (1.0 + g.norm()),
                "n={} ∂s/∂q{}: analytic {} vs FD {fd}",
                arm.n(),
                k + 1,
                g[k]
            );
        }
        checked += 1;
    }
    assert!(checked > 80, "{checked} cases");
}

/// A random chain written as URDF (`model::random::urdf`) reads back as the same chain: kinds, origins, axes,
/// damping, bodies and the tip, to rounding (the joint rotations pass through roll-pitch-yaw).
fn random_chains_round_trip_through_urdf() {
    use rand::SeedableRng;
    let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    for n in 3..=8 {
        let c = forcesweep::model::random::chain(&mut r, n);
        let back = forcesweep::model::load::urdf::from_str(
            &forcesweep::model::random::urdf(&c),
            "random",
            Some("tip"),
        )
        .expect("the written URDF reads")
        .chain;
        assert_eq!(back.n(), n);
        let close = |a: f64, b: f64, what: &str| {
            assert!((a - b).abs() < 1e-12, "n = {n} {what}: {a} vs {b}")
        };
        for (a, b) in c.joints.iter().zip(&back.joints) {
            assert_eq!(a.kind, b.kind);
            close(a.damping, b.damping, "damping");
            for i in 0..3 {
                close(a.axis[i], b.axis[i], "axis");
                close(a.origin.translation[i], b.origin.translation[i], "origin");
                for j in 0..3 {
                    close(
                        a.origin.matrix3.col(j)[i],
                        b.origin.matrix3.col(j)[i],
                        "rotation",
                    );
                }
            }
        }
        for (a, b) in c.bodies.iter().zip(&back.bodies) {
            close(a.mass, b.mass, "mass");
            for i in 0..3 {
                close(a.com[i], b.com[i], "com");
                for j in 0..3 {
                    close(a.inertia.col(j)[i], b.inertia.col(j)[i], "inertia");
                }
            }
        }
        for i in 0..3 {
            close(
                c.tip_placement.translation[i],
                back.tip_placement.translation[i],
                "tip",
            );
        }
    }
}

crate::common::tests!(
    cpu: [
        jacobians_match_central_differences_of_the_kinematics,
        jdot_qdot_matches_a_finite_difference_of_j_along_qdot,
        inertia_is_spd_the_jacobian_sum_and_h_g_follow_from_christoffel_and_the_potential,
        forced_dynamics_obey_the_power_balance,
        generalized_inverses_are_right_inverses_for_position_and_pose_tasks,
        lemma_6_psi_f_is_bounded_by_psi_with_equality_at_the_maximising_direction,
        the_controller_obeys_eq_36_with_friction_compensation,
        analytic_gradient_of_s_matches_central_differences,
        random_chains_round_trip_through_urdf,
    ],
    gpu: [
    ],
);
