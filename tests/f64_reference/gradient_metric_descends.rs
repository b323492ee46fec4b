//! The null-space gradient metric (issue 14): with J̄, φ = k_g H⁻¹ ∇S descends to first order because N̄ H⁻¹ is
//! symmetric positive semi-definite (while ∇Sᵀ N̄ ∇S, the diagonal metric's rate, takes either sign), and with J⁺,
//! K = I descends because N is an orthogonal projector; on random planar arms and on the Panda. Along unforced
//! runs with `metric = "inertia"` S decreases at every step; the controller's φ and φ̇ are k_g H⁻¹∇S and its
//! central difference along q̇; and the Panda case matches the independent Pinocchio figures.

use crate::common;

use forcesweep::cpu::arm::{Arm, OnChain, Task};
use forcesweep::cpu::control::{gradient_on, ControllerConfig, Metric, WeightedPoint};
use forcesweep::cpu::inverse::{condition_ratio, dyn_consistent, null_projector, pinv, Inverse};
use forcesweep::model::chain::ChainPoint;
use forcesweep::sim::{run, ForceSpec, GainStep, InverseName, Sim, SimConfig, TrajectorySpec};
use nalgebra::{DMatrix, DVector};
use rand::Rng;

/// The rates ∇Sᵀ N̄ H⁻¹ ∇S, ∇Sᵀ N̄ ∇S and ∇Sᵀ N ∇S (N for J⁺) at q, each over ‖∇S‖²‖H⁻¹‖ or ‖∇S‖² so that
/// they compare with a relative rounding bound; and the asymmetry of N̄ H⁻¹ relative to its norm.
struct Rates {
    inertia_dyn: f64,
    identity_dyn: f64,
    identity_pinv: f64,
    asymmetry: f64,
}

fn rates(arm: &Arm, q: &[f64], g: &DVector<f64>) -> Rates {
    let j = arm.jacobian(q);
    let h = arm.inertia(q);
    let hinv = h.clone().cholesky().unwrap().inverse();
    let nbar = null_projector(&j, &dyn_consistent(&j, &h).unwrap());
    let n = null_projector(&j, &pinv(&j).unwrap());
    let m = &nbar * &hinv;
    let g2 = g.norm_squared();
    let quad = |a: &DMatrix<f64>| (g.transpose() * a * g)[0];
    Rates {
        inertia_dyn: quad(&m) / (g2 * hinv.norm()),
        identity_dyn: quad(&nbar) / g2,
        identity_pinv: quad(&n) / g2,
        asymmetry: (&m - m.transpose()).norm() / m.norm(),
    }
}

/// Checks the rates over (arm, q, ∇S) cases; returns how many had ∇Sᵀ N̄ ∇S < 0 (the diagonal metric climbing).
fn check_rates(cases: &[(Arm, Vec<f64>, DVector<f64>)]) -> usize {
    let mut climbing = 0;
    for (k, (arm, q, g)) in cases.iter().enumerate() {
        let r = rates(arm, q, g);
        // rounding: a few ε times κ(H) and κ(J)² at these well-conditioned configurations
        assert!(
            r.asymmetry < 1e-9,
            "case {k}: N̄H⁻¹ asymmetric by {:e}",
            r.asymmetry
        );
        assert!(
            r.inertia_dyn >= -1e-10,
            "case {k}: ∇Sᵀ N̄ H⁻¹ ∇S = {:e}",
            r.inertia_dyn
        );
        assert!(
            r.identity_pinv >= -1e-10,
            "case {k}: ∇Sᵀ N ∇S = {:e}",
            r.identity_pinv
        );
        if r.identity_dyn < -1e-6 {
            climbing += 1;
        }
    }
    climbing
}

fn inertia_metric_descends_with_jbar_and_identity_with_jpinv_on_random_planar_arms() {
    let mut r = common::rng(1401);
    let mut cases = Vec::new();
    for (m, q) in common::cases(1400, 400) {
        let at = common::random_point(&mut r, &m);
        let arm = Arm::planar(&m);
        let pts = [WeightedPoint { at, weight: 1.0 }];
        if let Ok(g) = gradient_on(&arm, &q, &pts, 0.0) {
            if g.norm() > 1e-9 {
                cases.push((arm, q, g));
            }
        }
    }
    assert!(cases.len() > 300, "{} cases", cases.len());
    let climbing = check_rates(&cases);
    // the reason for the metric: with J̄ and K = I the first-order rate has either sign
    assert!(climbing > 0, "no case where ∇Sᵀ N̄ ∇S < 0");
}

fn panda() -> Arm {
    Arm {
        chain: forcesweep::model::load_spatial("panda", None)
            .unwrap()
            .chain,
        task: Task::Position,
    }
}

fn inertia_metric_descends_with_jbar_and_identity_with_jpinv_on_the_panda() {
    let arm = panda();
    let mut r = common::rng(1402);
    let mut cases = Vec::new();
    while cases.len() < 200 {
        let q: Vec<f64> = (0..7).map(|_| r.gen_range(-2.5..2.5)).collect();
        if condition_ratio(&arm.jacobian(&q)) < 0.05 {
            continue;
        }
        let at = ChainPoint {
            body: r.gen_range(2..7),
            offset: [0, 1, 2].map(|_| r.gen_range(-0.1..0.1)),
        };
        let pts = [WeightedPoint { at, weight: 1.0 }];
        if let Ok(g) = gradient_on(&arm, &q, &pts, 0.0) {
            if g.norm() > 1e-9 {
                cases.push((arm.clone(), q, g));
            }
        }
    }
    let climbing = check_rates(&cases);
    assert!(climbing > 0, "no Panda case where ∇Sᵀ N̄ ∇S < 0");
}

fn the_inertia_metric_sets_phi_to_kg_hinv_grad_s_and_phi_dot_to_its_central_difference() {
    for (m, q) in common::cases(1403, 20) {
        let mut r = common::rng(q.len() as u64);
        let arm = Arm::planar(&m);
        let qd = common::random_qd(&mut r, m.n());
        let pts = vec![WeightedPoint {
            at: common::random_point(&mut r, &m),
            weight: 1.0,
        }];
        let cfg = ControllerConfig {
            metric: Metric::Inertia,
            ..ControllerConfig::default()
        };
        let c = cfg
            .controller::<2, _>(m.n(), Inverse::Dyn, pts.clone())
            .unwrap();
        let Ok((phi, phid)) = c.null_velocity(&arm, &q, &qd, -20.0) else {
            continue;
        };
        let hg = |q: &[f64]| {
            let g = gradient_on(&arm, q, &pts, 0.0).unwrap();
            arm.inertia(q).cholesky().unwrap().solve(&g)
        };
        let expect = hg(&q) * -20.0;
        assert!((&phi - &expect).norm() <= 1e-12 * expect.norm());
        // φ̇ against a finer central difference of H⁻¹∇S along q̇ (the controller's step 1e-4: error O(h²))
        let h = 1e-5;
        let at =
            |sgn: f64| -> Vec<f64> { q.iter().zip(&qd).map(|(a, b)| a + sgn * h * b).collect() };
        let fine = (hg(&at(1.0)) - hg(&at(-1.0))) / (2.0 * h) * -20.0;
        assert!(
            (&phid - &fine).norm() <= 1e-5 * (1.0 + fine.norm()),
            "φ̇ {phid} vs {fine}"
        );
    }
    // `k` belongs to the diagonal metric
    let cfg = ControllerConfig {
        metric: Metric::Inertia,
        k: Some(forcesweep::cpu::control::Gain::Scalar(2.0)),
        ..ControllerConfig::default()
    };
    let pts: Vec<WeightedPoint> = vec![];
    let err = cfg.controller::<2, _>(4, Inverse::Dyn, pts).unwrap_err();
    assert!(format!("{err}").starts_with("k: "), "{err}");
}

/// σ₂/σ₁ of J H⁻¹ J_Fᵀ (J the translational rows): near 1 the top singular value is nearly double and s = σ₁
/// has a kink there (its gradient turns within a tiny distance).
fn gap_ratio(arm: &Arm, q: &[f64], at: ChainPoint) -> f64 {
    let j = arm.linear_jacobian(q);
    let h = arm.inertia(q).cholesky().unwrap();
    let d = &j * h.solve(&arm.point_jacobian(q, at).transpose());
    let mut sv: Vec<f64> = d.singular_values().iter().copied().collect();
    sv.sort_by(|a, b| b.total_cmp(a));
    sv[1] / sv[0]
}

/// Along the run S decreases at every step (to rounding) for as long as s is smooth, i.e. until σ₂/σ₁ first
/// exceeds 0.99; returns the number of steps of that stretch and whether S ever rose in it.
///
/// Why the stretch ends there: the minimum of s = σ_max over the self-motion manifold is typically a minimax
/// point where σ₁ = σ₂ (both runs here approach σ₂/σ₁ ≈ 0.997), a kink of s. Near it ∇s turns sharply, the
/// central difference of φ̇ sees the turn as a large acceleration, and the discrete flow chatters about the kink
/// (S rises by ~5·10⁻⁴ relative for a few steps on the paper arm); no metric makes a gradient flow of a
/// non-smooth function descend monotonically through its kink.
fn smooth_stretch(arm: &Arm, at: ChainPoint, rows: &[forcesweep::sim::Row]) -> (usize, bool) {
    let mut rose = false;
    for (k, w) in rows.windows(2).enumerate() {
        if gap_ratio(arm, &w[1].q, at) > 0.99 {
            return (k, rose);
        }
        rose |= w[1].s > w[0].s * (1.0 + 1e-12);
    }
    (rows.len() - 1, rose)
}

fn unforced(mut cfg: SimConfig<2>, inverse: InverseName, metric: Metric) -> SimConfig<2> {
    cfg.inverse = inverse;
    cfg.controller.metric = metric;
    cfg
}

fn s_decreases_along_unforced_runs_with_the_inertia_metric() {
    // the paper's arm at q0 and the Panda at its ready pose, no force, k_g = −20 from t = 0, friction
    // compensated (so that the task is held and S moves only through the null-space flow)
    let mut planar = SimConfig::paper_hold();
    planar.duration = 2.0;
    planar.forces.clear();
    planar.optimise = vec![forcesweep::sim::OptimisePoint {
        at: "2:1.0".into(),
        weight: 1.0,
    }];
    planar.gain = vec![GainStep { t: 0.0, kg: -20.0 }];
    planar.controller.compensate_friction = true;
    let at = forcesweep::cpu::BodyPoint { link: 1, dist: 1.0 }.into();
    let stretch = |inverse, metric| {
        let sim = Sim::new(&unforced(planar.clone(), inverse, metric)).unwrap();
        let res = run(&sim, 1);
        assert!(res.diverged.is_none(), "{:?}", res.diverged);
        let (steps, rose) = smooth_stretch(&sim.arm, at, &res.rows);
        (steps, rose, res.rows[0].s, res.rows[steps].s)
    };
    let (steps, rose, s0, s1) = stretch(InverseName::Dyn, Metric::Inertia);
    assert!(
        !rose && steps > 1500 && s1 < 0.5 * s0,
        "J̄, K = H⁻¹: {steps} steps, S {s0} → {s1}"
    );
    let (steps, rose, s0, s1) = stretch(InverseName::Pinv, Metric::Diagonal);
    assert!(
        !rose && steps > 1500 && s1 < 0.5 * s0,
        "J⁺, K = I: {steps} steps, S {s0} → {s1}"
    );
    // the reason for the inertia metric: from the same start J̄ with K = I climbs
    let (_, rose, ..) = stretch(InverseName::Dyn, Metric::Diagonal);
    assert!(rose, "J̄, K = I: S never rose");

    let mut spatial = SimConfig::panda_hold();
    spatial.duration = 2.0;
    spatial.forces.clear();
    spatial.optimise = vec![forcesweep::sim::OptimisePoint {
        at: "panda_link4:0,0,0".into(),
        weight: 1.0,
    }];
    spatial.gain = vec![GainStep { t: 0.0, kg: -20.0 }];
    spatial.controller.metric = Metric::Inertia;
    spatial.controller.compensate_friction = true;
    let sim = Sim::new_spatial(&spatial).unwrap();
    let res = run(&sim, 1);
    assert!(res.diverged.is_none(), "{:?}", res.diverged);
    let at = sim.controller.points[0].at.chain_point();
    let (steps, rose) = smooth_stretch(&sim.arm, at, &res.rows);
    let (s0, s1) = (res.rows[0].s, res.rows[steps].s);
    assert!(
        !rose && steps > 1500 && s1 < 0.9 * s0,
        "Panda: {steps} steps, S {s0} → {s1}"
    );
}

/// The Panda case: ready pose, tip held, F₀ = [0, 30, −20] N at the origin of panda_link4 from 0.2 s,
/// k_g = −20 from 1.5 s on s at that point, J̄, the URDF's damping as friction (not compensated), 3 s.
fn panda_push(gain: bool, metric: Metric) -> (f64, f64) {
    let base = SimConfig::panda_hold();
    let TrajectorySpec::Hold { point } = base.trajectory else {
        unreachable!()
    };
    let mut cfg = SimConfig {
        inverse: InverseName::Dyn,
        trajectory: TrajectorySpec::Hold { point },
        forces: vec![ForceSpec {
            at: "panda_link4:0,0,0".into(),
            force: [0.0, 30.0, -20.0],
            on: 0.2,
            off: None,
        }],
        gain: if gain {
            vec![GainStep { t: 1.5, kg: -20.0 }]
        } else {
            vec![]
        },
        ..base
    };
    cfg.controller.metric = metric;
    let sim = Sim::new_spatial(&cfg).unwrap();
    let res = run(&sim, 1);
    assert!(res.diverged.is_none());
    let end = res.sample("end").unwrap();
    (end.e_norm, end.s)
}

fn the_panda_push_matches_an_independent_pinocchio_implementation() {
    // ‖e‖ (mm) and s at 3 s as the issue quotes them, computed with Pinocchio by an implementation written from the
    // paper independently of forcesweep. They are given to three significant figures, so the tolerance is half a
    // unit of the last figure (0.005 mm, 0.00005 and 0.00005); the two implementations agree far more closely
    // elsewhere (the closed-loop runs to 6e-10 m), so this is the rounding of the quoted numbers, not a model gap.
    let cases = [
        ("without", false, Metric::Diagonal, 1.58, 0.0735),
        ("K = I", true, Metric::Diagonal, 1.44, 0.0608),
        ("K = H⁻¹", true, Metric::Inertia, 0.72, 0.0276),
    ];
    for (name, gain, metric, e_mm, s) in cases {
        let (e, got_s) = panda_push(gain, metric);
        assert!(
            (e * 1e3 - e_mm).abs() <= 0.005,
            "{name}: ‖e‖ {} mm vs {e_mm}",
            e * 1e3
        );
        assert!((got_s - s).abs() <= 0.00005, "{name}: s {got_s} vs {s}");
    }
}

crate::common::tests!(
    cpu: [
        inertia_metric_descends_with_jbar_and_identity_with_jpinv_on_random_planar_arms,
        inertia_metric_descends_with_jbar_and_identity_with_jpinv_on_the_panda,
        the_inertia_metric_sets_phi_to_kg_hinv_grad_s_and_phi_dot_to_its_central_difference,
        s_decreases_along_unforced_runs_with_the_inertia_metric,
        the_panda_push_matches_an_independent_pinocchio_implementation,
    ],
    gpu: [
    ],
);
