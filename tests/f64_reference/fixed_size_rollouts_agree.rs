//! The f64 rollout loop's fixed-size twin (`cpu::rigid::fixed`, `cpu::fixed_control`, `sim::fixed`: what
//! `simulate`, `montecarlo --cpu`, `validate` and `bench` run for arms of 2…8 joints with the plane or the
//! position task) gives the numbers of the readable `DMatrix` definitions (`cpu::rigid`,
//! `cpu::control::Controller::torque`, `cpu::arm::Arm::forward_dynamics`, `sim::run_general`) on seeded random
//! planar arms and on the Panda, random states, inverses and settings: every quantity to 1e-12 (relative, absolute
//! below 1), the same failures where the definitions fail, and whole closed-loop runs with the same rows, samples
//! and divergences.

use crate::common;

use forcesweep::cpu::arm::Arm;
use forcesweep::cpu::control::{ControllerConfig, Gain, Metric, PhiDot, TaskRef, WeightedPoint};
use forcesweep::cpu::fixed_control::{
    external_torque, forward_dynamics, sensitivity_gradient, FixedController,
};
use forcesweep::cpu::inverse::Inverse;
use forcesweep::cpu::measures::sensitivity_gradient_arm;
use forcesweep::cpu::rigid::{self, fixed as rf};
use forcesweep::cpu::BodyPoint;
use forcesweep::model::Model;
use forcesweep::sim::{run_general, InverseName, SimArm, SimConfig, SimResult};
use glam::DVec3;
use nalgebra::{DMatrix, DVector, Vector2};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// |a − b| ≤ 1e-12 · max(1, |b|).
fn close(a: f64, b: f64, what: &str) {
    assert!(
        (a - b).abs() <= 1e-12 * b.abs().max(1.0),
        "{what}: fixed {a:e}, definition {b:e}"
    );
}

fn close_all(a: &[f64], b: &[f64], what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        close(*x, *y, &format!("{what}[{i}]"));
    }
}

/// A random symmetric positive definite weight.
fn random_spd(r: &mut ChaCha8Rng, n: usize) -> DMatrix<f64> {
    let a = DMatrix::from_fn(n, n, |_, _| r.gen_range(-1.0..1.0));
    &a * a.transpose() + DMatrix::identity(n, n) * 0.5
}

fn random_points(r: &mut ChaCha8Rng, m: &Model) -> Vec<WeightedPoint> {
    (0..r.gen_range(0..3))
        .map(|_| WeightedPoint {
            at: common::random_point(r, m),
            weight: r.gen_range(0.2..2.0),
        })
        .collect()
}

/// Every rigid-body function of the fixed-size chain (the shared slice forms on stack arrays) against the `Vec` forms.
fn check_rigid<const N: usize>(arm: &Arm, q: &[f64], qd: &[f64], qdd: &[f64]) {
    let chain = &arm.chain;
    let (qn, qdn, qddn): ([f64; N], [f64; N], [f64; N]) = (
        q.try_into().unwrap(),
        qd.try_into().unwrap(),
        qdd.try_into().unwrap(),
    );
    let (fr, frn) = (rigid::frames(chain, q), rf::frames(chain, &qn));
    for k in 0..N {
        close_all(&frn.pos[k].to_array(), &fr.pos[k].to_array(), "origin");
        close_all(&frn.axis[k].to_array(), &fr.axis[k].to_array(), "axis");
    }
    for g in [false, true] {
        let want = rigid::dynamics::rnea(chain, &fr, qd, Some(qdd), g);
        close_all(&rf::rnea(chain, &frn, &qdn, Some(&qddn), g), &want, "rnea");
    }
    let h = rigid::dynamics::crba(chain, &fr);
    let hn = rf::crba(chain, &frn);
    for (i, row) in hn.iter().enumerate() {
        close_all(row, h.row(i).transpose().as_slice(), "crba");
    }
    let tip = chain.tip_point();
    let (lin, ang) = rigid::columns(chain, &fr, tip.body, fr.world(tip));
    let (linn, angn) = rf::columns(chain, &frn, tip.body, frn.world(tip));
    let (dl, da) = rigid::derivatives::djac_times(chain, &fr, &lin, &ang, qd);
    let (dln, dan) = rf::djac_times(chain, &frn, &linn, &angn, &qdn);
    for k in 0..N {
        close_all(&dln[k].to_array(), &dl[k].to_array(), "∂J_v w");
        close_all(&dan[k].to_array(), &da[k].to_array(), "∂J_ω w");
    }
    let want = rigid::derivatives::dinertia_form(chain, &fr, qd, qdd);
    close_all(
        &rf::dinertia_form(chain, &frn, &qdn, &qddn),
        &want,
        "bᵀ∂H a",
    );
    let m = rigid::motion(chain, &fr, qd, Some(qdd), DVec3::new(0.0, 9.81, 0.0));
    let mn = rf::motion(chain, &frn, &qdn, Some(&qddn), DVec3::new(0.0, 9.81, 0.0));
    let (a, _) = rigid::point_acceleration(&m, &fr, tip.body, fr.world(tip));
    let (an, _) = rf::point_acceleration(&mn, &frn, tip.body, frn.world(tip));
    close_all(&an.to_array(), &a.to_array(), "tip acceleration");
}

/// The controller, ∇s, the external torque and the plant of one random case against their definitions.
fn check_case<const N: usize>(r: &mut ChaCha8Rng, model: &Model, counts: &mut [usize; 2]) {
    let arm = Arm::planar(model);
    let (q, qd) = (common::random_q(r, N), common::random_qd(r, N));
    let qdd = common::random_qd(r, N);
    check_rigid::<N>(&arm, &q, &qd, &qdd);
    let inverse = match r.gen_range(0..3) {
        0 => Inverse::Pinv,
        1 => Inverse::Dyn,
        _ => Inverse::Weighted(random_spd(r, N)),
    };
    let inertia = r.gen_bool(0.4);
    let cfg = ControllerConfig {
        kn: Gain::Diag((0..N).map(|_| r.gen_range(1.0..80.0)).collect()),
        k: (!inertia).then(|| Gain::Diag((0..N).map(|_| r.gen_range(0.1..2.0)).collect())),
        metric: if inertia {
            Metric::Inertia
        } else {
            Metric::Diagonal
        },
        compensate_friction: r.gen_bool(0.5),
        phi_dot: if r.gen_bool(0.7) {
            PhiDot::Hessian
        } else {
            PhiDot::Zero
        },
        ..Default::default()
    };
    let points = random_points(r, model);
    let ctl = cfg
        .controller::<2, BodyPoint>(N, inverse, points.clone())
        .unwrap();
    let fixed = FixedController::<2, N>::new(&arm, &ctl).expect("covered");
    let reference = TaskRef {
        x: Vector2::new(r.gen_range(-1.0..1.0), r.gen_range(-1.0..1.0)),
        xd: Vector2::new(r.gen_range(-1.0..1.0), r.gen_range(-1.0..1.0)),
        xdd: Vector2::new(r.gen_range(-1.0..1.0), r.gen_range(-1.0..1.0)),
    };
    let kg = if r.gen_bool(0.8) { -20.0 } else { 0.0 };
    let (qn, qdn): ([f64; N], [f64; N]) = (
        q.clone().try_into().unwrap(),
        qd.clone().try_into().unwrap(),
    );
    let want = ctl.torque(&arm, &q, &qd, &reference, kg);
    let got = fixed.torque(&arm.chain, &qn, &qdn, &reference, kg);
    match (got, want) {
        (Ok(g), Ok(w)) => {
            close_all(&g.tau, w.tau.as_slice(), "τ");
            close_all(&g.e, w.e.as_slice(), "e");
            close_all(&g.x, w.x.as_slice(), "x");
            close(g.s, w.s, "S");
            counts[0] += 1;
        }
        (Err(g), Err(w)) => {
            assert_eq!(g, w, "the same failure");
            counts[1] += 1;
        }
        (g, w) => panic!("fixed {g:?} but definition {w:?}"),
    }
    for p in &points {
        if let Ok((s, grad)) = sensitivity_gradient_arm(&arm, &q, p.at.into()) {
            let (sn, gn) = sensitivity_gradient::<2, N>(&arm.chain, &qn, p.at.into()).unwrap();
            close(sn, s, "s");
            close_all(&gn, grad.as_slice(), "∇s");
        }
    }
    let f = [r.gen_range(-50.0..50.0), r.gen_range(-50.0..50.0)];
    let at = common::random_point(r, model);
    let force = forcesweep::cpu::arm::ChainForce {
        at: at.into(),
        force: DVec3::new(f[0], f[1], 0.0),
    };
    let ext = arm.external_torque(&q, &[force]);
    let extn = external_torque(&arm.chain, &qn, [(at.into(), force.force)].into_iter());
    close_all(&extn, ext.as_slice(), "J_Fᵀ F");
    let tau = DVector::from_fn(N, |_, _| r.gen_range(-30.0..30.0));
    let taun: [f64; N] = tau.as_slice().try_into().unwrap();
    let want = arm.forward_dynamics(&q, &qd, &tau, &[]).unwrap();
    close_all(
        &forward_dynamics(&arm.chain, &qn, &qdn, &taun).unwrap(),
        want.as_slice(),
        "q̈",
    );
}

/// The Panda's controller (position task) and ∇s at random states within its limits against the definitions.
fn check_panda_case(r: &mut ChaCha8Rng, counts: &mut [usize; 2]) {
    const N: usize = 7;
    let panda = forcesweep::model::load_spatial("panda", None).unwrap();
    let arm = Arm {
        chain: panda.chain.clone(),
        task: forcesweep::cpu::arm::Task::Position,
    };
    let q: Vec<f64> = arm
        .chain
        .joints
        .iter()
        .map(|j| {
            let l = j.limits.unwrap();
            r.gen_range(l.lower..l.upper)
        })
        .collect();
    let qd = common::random_qd(r, N);
    check_rigid::<N>(&arm, &q, &qd, &common::random_qd(r, N));
    let inverse = match r.gen_range(0..3) {
        0 => Inverse::Pinv,
        1 => Inverse::Dyn,
        _ => Inverse::Weighted(random_spd(r, N)),
    };
    let inertia = r.gen_bool(0.5);
    let cfg = ControllerConfig {
        metric: if inertia {
            Metric::Inertia
        } else {
            Metric::Diagonal
        },
        compensate_friction: r.gen_bool(0.5),
        ..Default::default()
    };
    let names = [
        "panda_link3:0,0,0",
        "panda_link4:0.05,0.02,-0.1",
        "panda_link6:0,0,0.03",
    ];
    let points: Vec<_> = names[..r.gen_range(1..=3)]
        .iter()
        .map(|s| WeightedPoint {
            at: panda.point(s).unwrap(),
            weight: r.gen_range(0.5..2.0),
        })
        .collect();
    let ctl = cfg.controller::<3, _>(N, inverse, points.clone()).unwrap();
    let fixed = FixedController::<3, N>::new(&arm, &ctl).expect("covered");
    let x = arm.tip(&q);
    let reference = TaskRef {
        x: nalgebra::Vector3::new(x[0] + 0.01, x[1] - 0.02, x[2]),
        xd: nalgebra::Vector3::new(0.1, 0.0, -0.1),
        xdd: nalgebra::Vector3::new(0.0, 0.3, 0.0),
    };
    let (qn, qdn): ([f64; N], [f64; N]) = (
        q.clone().try_into().unwrap(),
        qd.clone().try_into().unwrap(),
    );
    match (
        fixed.torque(&arm.chain, &qn, &qdn, &reference, -20.0),
        ctl.torque(&arm, &q, &qd, &reference, -20.0),
    ) {
        (Ok(g), Ok(w)) => {
            close_all(&g.tau, w.tau.as_slice(), "Panda τ");
            close_all(&g.e, w.e.as_slice(), "Panda e");
            close(g.s, w.s, "Panda S");
            counts[0] += 1;
        }
        (Err(g), Err(w)) => {
            assert_eq!(g, w, "the same failure");
            counts[1] += 1;
        }
        (g, w) => panic!("fixed {g:?} but definition {w:?}"),
    }
    for p in &points {
        let (s, grad) = sensitivity_gradient_arm(&arm, &q, p.at).unwrap();
        let (sn, gn) = sensitivity_gradient::<3, N>(&arm.chain, &qn, p.at).unwrap();
        close(sn, s, "Panda s");
        close_all(&gn, grad.as_slice(), "Panda ∇s");
    }
}

fn the_fixed_size_controller_and_plant_equal_the_definitions() {
    let mut r = common::rng(1818);
    let mut counts = [0usize; 2];
    for _ in 0..12 {
        macro_rules! sizes {
            ($($n:literal)*) => {$(
                let model = common::random_arm(&mut r, $n);
                check_case::<$n>(&mut r, &model, &mut counts);
            )*};
        }
        sizes!(2 3 4 5 6 7 8);
    }
    assert!(counts[0] >= 70, "{counts:?}: most random cases are regular");
    let mut counts = [0usize; 2];
    for _ in 0..24 {
        check_panda_case(&mut r, &mut counts);
    }
    assert!(counts[0] >= 20, "{counts:?}: most Panda states are regular");
}

fn fixed_size_panda_runs_equal_runs_of_the_definitions() {
    use forcesweep::sim::{GainStep, Sim};
    let base = SimConfig::panda_hold();
    let cases = [
        ("panda-hold", base.clone()),
        (
            "J⁺, inertia metric, compensated",
            SimConfig {
                inverse: InverseName::Pinv,
                controller: ControllerConfig {
                    metric: Metric::Inertia,
                    compensate_friction: true,
                    ..base.controller.clone()
                },
                gain: vec![GainStep { t: 0.0, kg: -20.0 }],
                ..base.clone()
            },
        ),
    ];
    for (what, mut cfg) in cases {
        cfg.duration = 0.4;
        let sim = Sim::new_spatial(&cfg).unwrap();
        let fast = forcesweep::sim::fixed::run(&sim, 5).expect("covered");
        assert_same_run(&fast, &run_general(&sim, 5), what);
    }
}

/// The paper-hold config with a few settings changed.
fn hold(edit: impl FnOnce(&mut SimConfig)) -> SimConfig {
    let mut cfg = SimConfig::paper_hold();
    edit(&mut cfg);
    cfg
}

fn assert_same_run(fast: &SimResult, slow: &SimResult, what: &str) {
    assert_eq!(fast.steps, slow.steps, "{what}: steps");
    assert_eq!(fast.rows.len(), slow.rows.len(), "{what}: rows");
    for (a, b) in fast.rows.iter().zip(&slow.rows) {
        close_all(&a.q, &b.q, &format!("{what} q at t = {}", b.t));
        close_all(&a.qd, &b.qd, &format!("{what} q̇ at t = {}", b.t));
        close_all(&a.tau, &b.tau, &format!("{what} τ at t = {}", b.t));
        close(a.s, b.s, &format!("{what} S at t = {}", b.t));
    }
    assert_eq!(fast.samples.len(), slow.samples.len(), "{what}: samples");
    close(fast.max_e_norm, slow.max_e_norm, "max ‖e‖");
    close(fast.rms_e_norm, slow.rms_e_norm, "rms ‖e‖");
    assert_eq!(
        fast.diverged.as_ref().map(|d| (d.step, d.reason.clone())),
        slow.diverged.as_ref().map(|d| (d.step, d.reason.clone())),
        "{what}: divergence"
    );
}

fn fixed_size_runs_equal_runs_of_the_definitions() {
    let cases = [
        ("paper-hold", hold(|_| {})),
        ("pinv", hold(|c| c.inverse = InverseName::Pinv)),
        (
            "compensated, no φ̇",
            hold(|c| {
                c.controller.compensate_friction = true;
                c.controller.phi_dot = PhiDot::Zero;
            }),
        ),
        ("line", SimConfig::paper_line(-20.0)),
        (
            "inertia metric",
            hold(|c| c.controller.metric = Metric::Inertia),
        ),
        // gains far beyond what RK4 at 1 ms integrates: both loops must stop at the same step, for the same reason
        (
            "diverging",
            hold(|c| {
                c.controller.kp = Gain::Scalar(1e9);
                c.controller.kv = Gain::Scalar(0.0);
            }),
        ),
    ];
    for (what, mut cfg) in cases {
        cfg.duration = cfg.duration.min(1.5);
        let sim = forcesweep::sim::Sim::new(&cfg).unwrap();
        let fast = forcesweep::sim::fixed::run(&sim, 7).expect("covered");
        let slow = run_general(&sim, 7);
        assert_same_run(&fast, &slow, what);
        assert_eq!(
            slow.diverged.is_some(),
            what == "diverging",
            "{what}: diverges"
        );
        // and `sim::run` is the fixed loop
        assert_eq!(forcesweep::sim::run(&sim, 7).rows.len(), fast.rows.len());
    }
}

fn the_fixed_size_loop_declines_what_it_does_not_cover() {
    let mut cfg = hold(|_| {});
    cfg.controller.gradient = forcesweep::cpu::control::Gradient::CentralDifference { step: 1e-5 };
    let sim = forcesweep::sim::Sim::new(&cfg).unwrap();
    assert!(forcesweep::sim::fixed::run(&sim, 10).is_none());
}

crate::common::tests!(
    cpu: [
        the_fixed_size_controller_and_plant_equal_the_definitions,
        fixed_size_panda_runs_equal_runs_of_the_definitions,
        fixed_size_runs_equal_runs_of_the_definitions,
        the_fixed_size_loop_declines_what_it_does_not_cover,
    ],
    gpu: [
    ],
);
