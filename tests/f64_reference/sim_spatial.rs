//! Closed-loop simulation of a URDF arm (the Panda, f64 reference path): eq. 36 at every control instant with
//! friction compensation, rest at a reachable target, the panda-hold narrative, and bad configs naming the key.

use forcesweep::cpu::control::ControllerConfig;
use forcesweep::cpu::dynamics::on_chain;
use forcesweep::sim::{run, ForceSpec, GainStep, InverseName, Sim, SimConfig, TrajectorySpec};
use nalgebra::DVector;

fn disturbed(inverse: InverseName) -> SimConfig<3> {
    let base = SimConfig::panda_hold();
    let TrajectorySpec::Hold { point } = base.trajectory else {
        unreachable!()
    };
    SimConfig {
        duration: 0.6,
        inverse,
        weights: Some(vec![1.0, 2.0, 0.5, 3.0, 1.0, 0.7, 2.0]),
        controller: ControllerConfig {
            compensate_friction: true,
            ..base.controller.clone()
        },
        trajectory: TrajectorySpec::Line {
            from: point,
            to: [point[0] + 0.1, point[1] - 0.1, point[2] + 0.05],
            start: 0.0,
            accel: 2.0,
            vmax: 0.3,
        },
        forces: vec![ForceSpec {
            at: "panda_link5:0.02,0.05,-0.1".into(),
            force: [20.0, -35.0, 15.0],
            on: 0.05,
            off: Some(0.5),
        }],
        gain: vec![GainStep { t: 0.1, kg: -10.0 }],
        ..base
    }
}

fn the_controller_obeys_eq_36_exactly_at_every_control_instant() {
    // ë + K_v ė + K_p e = −J H⁻¹ J_Fᵀ F₀ for J⁺, J̄ and J_W⁺ (J J# = I, J N = 0)
    for inv in [InverseName::Pinv, InverseName::Dyn, InverseName::Weighted] {
        let sim = Sim::new_spatial(&disturbed(inv)).unwrap();
        let res = run(&sim, 1);
        assert!(res.diverged.is_none(), "{:?}", res.diverged);
        let arm = &sim.arm;
        let mut checked = 0;
        for (k, row) in res.rows.iter().enumerate().step_by(23) {
            if k >= sim.steps {
                break;
            }
            let r = sim.trajectory.at(row.t);
            let (q, qd) = (&row.q, &row.qd);
            let forces = on_chain(&sim.forces_at(k));
            let tau = DVector::from_column_slice(&row.tau) + arm.external_torque(q, &forces);
            let qdd = arm.forward_dynamics(q, qd, &tau, &[]).unwrap();
            let j = arm.jacobian(q);
            let v = DVector::from_column_slice(qd);
            let xdd = &j * &qdd + arm.jdot_qdot(q, qd);
            let col = |a: &[f64]| DVector::from_column_slice(a);
            let e = col(r.x.as_slice()) - col(&row.x);
            let ed = col(r.xd.as_slice()) - &j * &v;
            let edd = col(r.xdd.as_slice()) - xdd;
            let h = arm.inertia(q).cholesky().unwrap();
            let mut dist = DVector::zeros(3);
            for f in &forces {
                let jf = arm.point_jacobian(q, f.at);
                dist += &j * h.solve(&(jf.transpose() * col(&f.force.to_array())));
            }
            let kv = col(sim.controller.kv.as_slice());
            let kp = col(sim.controller.kp.as_slice());
            let resid = &edd + kv.component_mul(&ed) + kp.component_mul(&e) + &dist;
            let scale = 1.0 + kp.component_mul(&e).norm() + dist.norm() + edd.norm();
            assert!(
                resid.norm() < 1e-8 * scale,
                "{inv:?} step {k}: residual {:e}",
                resid.norm()
            );
            checked += 1;
        }
        assert!(checked > 20);
    }
}

fn without_force_or_optimisation_the_panda_rests_at_its_target() {
    let cfg = SimConfig {
        duration: 0.5,
        forces: vec![],
        gain: vec![],
        ..SimConfig::panda_hold()
    };
    let sim = Sim::new_spatial(&cfg).unwrap();
    let res = run(&sim, 1);
    assert!(res.diverged.is_none());
    assert!(res.max_e_norm < 1e-12, "max ‖e‖ {}", res.max_e_norm);
    let vmax = res
        .rows
        .iter()
        .flat_map(|r| r.qd.iter())
        .fold(0.0f64, |a, v| a.max(v.abs()));
    assert!(vmax < 1e-9, "joint speed {vmax}");
}

fn panda_hold_pushes_the_arm_and_optimising_s_lowers_it() {
    let sim = Sim::new_spatial(&SimConfig::panda_hold()).unwrap();
    assert_eq!(
        sim.q0,
        SimConfig::PANDA_READY.to_vec(),
        "the ready pose holds its own tip"
    );
    let res = run(&sim, 1);
    assert!(res.diverged.is_none());
    let (tb, end) = (res.sample("k_g = -20").unwrap(), res.sample("end").unwrap());
    assert!(
        tb.e_norm > 1e-4,
        "the force is felt at the tip: ‖e‖ = {}",
        tb.e_norm
    );
    assert!(
        res.max_e_norm < 5e-3,
        "the task is held: max ‖e‖ = {}",
        res.max_e_norm
    );
    assert!(
        end.s < 0.97 * tb.s,
        "s {} at the end vs {} at t_b",
        end.s,
        tb.s
    );
}

fn bad_spatial_configs_name_the_key() {
    let base = toml::to_string(&SimConfig::panda_hold()).unwrap();
    assert!(base.contains("arm = \"panda\""), "{base}");
    let q = "q = [0.0, -0.7853981633974483, 0.0, -2.356194490192345, 0.0, 1.5707963267948966, 0.7853981633974483]";
    assert!(base.contains(q), "{base}");
    let cases: &[(String, &str)] = &[
        (base.replace(q, "q = [0.0, 1.0]"), "initial.q"),
        (base.replace(q, "q_free = [0.0, 1.0]"), "initial.q"),
        (
            base.replace("panda_link4:0,0,0", "panda_link9:0,0,0"),
            "forces[0].at",
        ),
        (
            base.replace("panda_link4:0,0,0", "panda_link4:0,0"),
            "forces[0].at",
        ),
        (
            base.replace("force = [0.0, 50.0, 0.0]", "force = [0.0, 50.0]"),
            "expected 3 numbers",
        ),
        (
            base.replace("arm = \"panda\"", "arm = \"panda\"\ntip = \"nowhere\""),
            "tip",
        ),
        (
            base.replace("arm = \"panda\"", "arm = \"/no/such/arm.urdf\""),
            "arm",
        ),
    ];
    for (text, key) in cases {
        let err = SimConfig::<3>::from_toml(text, "sim.toml")
            .and_then(|c| Sim::new_spatial(&c).map(|_| ()));
        let msg = format!("{:#}", err.expect_err(key));
        assert!(msg.contains(key), "{key}: {msg}");
    }
    // the Panda preset's chain: seven joints, fingers off the chain
    assert_eq!(
        forcesweep::model::load_spatial("panda", None)
            .unwrap()
            .chain
            .n(),
        7
    );
}

/// A run that leaves a joint's limits is marked at the first step whose state is outside them (the joint, from 0,
/// and the time) and runs on to its end; one that starts outside is marked at step 0; one that stays inside is not.
/// q7 is redundant for the Panda's position task (its axis passes through the tip), so a tangential push on the
/// hand turns it freely.
fn leaving_a_joint_limit_marks_the_run_and_it_goes_on() {
    let mut q = SimConfig::PANDA_READY.to_vec();
    let upper = 2.8973;
    let mut cfg = |q7: f64, fy: f64| {
        q[6] = q7;
        SimConfig {
            duration: 0.4,
            initial: forcesweep::sim::Initial {
                q: Some(q.clone()),
                ..Default::default()
            },
            forces: vec![ForceSpec {
                at: "panda_link7:0.06,0,0.05".into(),
                force: [0.0, fy, 0.0],
                on: 0.0,
                off: Some(0.2),
            }],
            gain: vec![],
            ..SimConfig::panda_hold()
        }
    };
    let inside = Sim::new_spatial(&cfg(upper - 0.01, 0.0)).unwrap();
    let res = run(&inside, 1);
    assert!(
        res.limit.is_none() && res.diverged.is_none(),
        "{:?}",
        res.limit
    );
    for fy in [30.0, -30.0] {
        let sim = Sim::new_spatial(&cfg(upper - 0.01, fy)).unwrap();
        let res = run(&sim, 1);
        assert!(res.diverged.is_none(), "{:?}", res.diverged);
        assert_eq!(res.rows.len(), sim.steps + 1, "the run goes on to its end");
        let first = res.rows.iter().position(|r| r.q[6] > upper);
        match (fy > 0.0, res.limit, first) {
            (true, Some(l), Some(k)) => {
                assert_eq!((l.joint, l.step), (6, k), "{l:?}");
                assert!((l.t - k as f64 * sim.dt).abs() < 1e-12 && k > 0);
            }
            // pushed the other way q7 moves away from the upper limit and stays above the lower one
            (false, None, None) => assert!(res.rows.iter().all(|r| r.q[6] > -upper)),
            other => panic!("fy = {fy}: {other:?}"),
        }
    }
    let outside = Sim::new_spatial(&cfg(upper + 0.05, 0.0)).unwrap();
    let l = run(&outside, 1).limit.expect("starts outside");
    assert_eq!((l.joint, l.step, l.t), (6, 0, 0.0));
}

crate::common::tests!(
    cpu: [
        the_controller_obeys_eq_36_exactly_at_every_control_instant,
        without_force_or_optimisation_the_panda_rests_at_its_target,
        panda_hold_pushes_the_arm_and_optimising_s_lowers_it,
        bad_spatial_configs_name_the_key,
        leaving_a_joint_limit_marks_the_run_and_it_goes_on,
    ],
    gpu: [
    ],
);
