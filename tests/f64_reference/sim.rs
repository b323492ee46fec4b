//! The closed-loop simulation (f64 reference path): the controller of eq. 33 against eq. 36, rest, the paper's
//! two scenarios, divergence and bad configs.

use forcesweep::cpu::control::{
    objective, objective_gradient, objective_gradient_analytic, ControllerConfig, WeightedPoint,
};
use forcesweep::cpu::dynamics::{external_torque, forward_dynamics, inertia};
use forcesweep::cpu::kinematics::{jacobian, jdot_qdot, point_jacobian, BodyPoint};
use forcesweep::sim::{run, GainStep, InverseName, Sim, SimConfig, TrajectorySpec};
use nalgebra::{DVector, Vector2};

fn disturbed_line(inverse: InverseName) -> SimConfig {
    let base = SimConfig::paper_line(0.0);
    SimConfig {
        duration: 1.2,
        inverse,
        weights: Some(vec![1.0, 2.0, 0.5, 3.0]),
        controller: ControllerConfig {
            compensate_friction: true,
            ..base.controller.clone()
        },
        forces: vec![forcesweep::sim::ForceSpec {
            at: "3:0.4".into(),
            force: [20.0, -35.0],
            on: 0.05,
            off: Some(0.9),
        }],
        gain: vec![GainStep { t: 0.1, kg: -10.0 }],
        ..base
    }
}

fn controller_obeys_eq_36_exactly_at_every_control_instant() {
    // with friction compensation: ë + K_v ė + K_p e = −J H⁻¹ J_Fᵀ F₀ for J⁺, J̄ and J_W⁺ (J J# = I, J N = 0)
    for inv in [InverseName::Pinv, InverseName::Dyn, InverseName::Weighted] {
        let cfg = SimConfig {
            trajectory: TrajectorySpec::Line {
                from: [0.0, 2.2],
                to: [0.6, 1.9],
                start: 0.0,
                accel: 2.0,
                vmax: 0.5,
            },
            ..disturbed_line(inv)
        };
        let sim = Sim::new(&cfg).unwrap();
        let res = run(&sim, 1);
        assert!(res.diverged.is_none());
        let m = &sim.model;
        let mut checked = 0;
        for (k, row) in res.rows.iter().enumerate().step_by(37) {
            if k >= sim.steps {
                break;
            }
            let r = sim.trajectory.at(row.t);
            let (q, qd) = (&row.q, &row.qd);
            let forces = sim.forces_at(k);
            let tau = DVector::from_column_slice(&row.tau) + external_torque(m, q, &forces);
            let qdd = forward_dynamics(m, q, qd, &tau, &[]).unwrap();
            let j = jacobian(m, q);
            let v = DVector::from_column_slice(qd);
            let xdd = {
                let a = &j * qdd;
                Vector2::new(a[0], a[1]) + jdot_qdot(m, q, qd)
            };
            let xdot = &j * &v;
            let e = r.x - Vector2::new(row.x[0], row.x[1]);
            let ed = r.xd - Vector2::new(xdot[0], xdot[1]);
            let edd = r.xdd - xdd;
            let mut dist = Vector2::zeros();
            let h = inertia(m, q).cholesky().unwrap();
            for f in &forces {
                let d = &j * h.solve(&(point_jacobian(m, q, f.at).transpose() * f.force));
                dist += Vector2::new(d[0], d[1]);
            }
            let resid = edd
                + sim.controller.kv.component_mul(&ed)
                + sim.controller.kp.component_mul(&e)
                + dist;
            let scale =
                1.0 + (sim.controller.kp.component_mul(&e)).norm() + dist.norm() + edd.norm();
            assert!(
                resid.norm() < 1e-8 * scale,
                "{inv:?} step {k}: eq. 36 residual {:e}",
                resid.norm()
            );
            checked += 1;
        }
        assert!(checked > 20);
    }
}

fn task_error_follows_eq_36_along_the_integrated_trajectory() {
    // the same identity from finite differences of the logged error: it holds up to the integrator and the
    // zero-order hold (both O(dt))
    let cfg = disturbed_line(InverseName::Dyn);
    let sim = Sim::new(&cfg).unwrap();
    let res = run(&sim, 1);
    let m = &sim.model;
    let dt = sim.dt;
    let (mut worst, mut scale_max) = (0.0f64, 0.0f64);
    for k in (300..1100).step_by(7) {
        let row = &res.rows[k];
        // skip the switch instants of the force (step changes of F₀)
        if (k as i64 - 50).abs() < 3 || (k as i64 - 900).abs() < 3 {
            continue;
        }
        let e = |i: usize| Vector2::new(res.rows[i].e[0], res.rows[i].e[1]);
        let edd = (e(k + 1) - 2.0 * e(k) + e(k - 1)) / (dt * dt);
        let ed = (e(k + 1) - e(k - 1)) / (2.0 * dt);
        let q = &row.q;
        let j = jacobian(m, q);
        let h = inertia(m, q).cholesky().unwrap();
        let mut dist = Vector2::zeros();
        for f in sim.forces_at(k) {
            let d = &j * h.solve(&(point_jacobian(m, q, f.at).transpose() * f.force));
            dist += Vector2::new(d[0], d[1]);
        }
        let resid = edd + 80.0 * ed + 1000.0 * e(k) + dist;
        let scale = (1000.0 * e(k)).norm() + dist.norm();
        worst = worst.max(resid.norm() / scale);
        scale_max = scale_max.max(scale);
    }
    assert!(scale_max > 1.0, "the disturbance is felt ({scale_max})");
    assert!(
        worst < 0.05,
        "eq. 36 residual {worst:.3} of the terms' size"
    );
}

fn without_force_or_optimisation_the_arm_rests_at_a_reachable_target() {
    let cfg = SimConfig {
        duration: 1.0,
        forces: vec![],
        gain: vec![],
        ..SimConfig::paper_hold()
    };
    let sim = Sim::new(&cfg).unwrap();
    let res = run(&sim, 1);
    assert!(res.diverged.is_none());
    assert!(res.max_e_norm < 1e-12, "max ‖e‖ {}", res.max_e_norm);
    let vmax = res
        .rows
        .iter()
        .flat_map(|r| r.qd.iter())
        .fold(0.0f64, |a, v| a.max(v.abs()));
    assert!(vmax < 1e-9, "joint speed {vmax}");
    let dq = res
        .rows
        .last()
        .unwrap()
        .q
        .iter()
        .zip(&sim.q0)
        .fold(0.0f64, |a, (x, y)| a.max((x - y).abs()));
    assert!(dq < 1e-9, "drift {dq}");
}

fn paper_hold_follows_the_papers_narrative() {
    let sim = Sim::new(&SimConfig::paper_hold()).unwrap();
    let res = run(&sim, 1);
    assert!(res.diverged.is_none());
    let tb = res.sample("k_g = -20").expect("a sample at t_b");
    let end = res.sample("end").unwrap();
    assert!((tb.t - 3.5).abs() < 1e-12 && (end.t - 5.0).abs() < 1e-12);
    // the force pushes the upper part of the arm towards a singular configuration (q4 near 0) …
    assert!(tb.q[3].abs() < 0.2, "q4 at t_b = {}", tb.q[3]);
    // … then optimising s moves it away: s and ‖e‖ drop
    assert!(
        end.e_norm < tb.e_norm,
        "‖e‖ {} at the end vs {} at t_b",
        end.e_norm,
        tb.e_norm
    );
    assert!(
        end.s < 0.6 * tb.s,
        "s {} at the end vs {} at t_b",
        end.s,
        tb.s
    );
    let after: Vec<_> = res.rows.iter().filter(|r| r.t > 3.5).collect();
    let s_min_after = after.iter().map(|r| r.s).fold(f64::INFINITY, f64::min);
    assert!(s_min_after < tb.s);
    // before t_b, s is not optimised: k_g = 0 keeps φ = 0
    let s_before: Vec<f64> = res
        .rows
        .iter()
        .filter(|r| r.t > 2.5 && r.t < 3.5)
        .map(|r| r.s)
        .collect();
    assert!(s_before.iter().all(|&s| s > 0.29), "s stays high until t_b");
}

fn paper_line_optimisation_lowers_the_maximum_error() {
    let without = run(&Sim::new(&SimConfig::paper_line(0.0)).unwrap(), 10);
    let with = run(&Sim::new(&SimConfig::paper_line(-20.0)).unwrap(), 10);
    assert!(without.diverged.is_none() && with.diverged.is_none());
    assert!(
        with.max_e_norm < without.max_e_norm,
        "max ‖e‖ with {} vs without {}",
        with.max_e_norm,
        without.max_e_norm
    );
}

fn the_line_reference_is_a_trapezoid() {
    let sim = Sim::new(&SimConfig::paper_line(0.0)).unwrap();
    let tr = &sim.trajectory;
    // 1 m at 2 m/s² and 0.5 m/s: 0.25 s up, 1.75 s cruise, 0.25 s down, from 0.5 s
    assert!((tr.end() - 2.75).abs() < 1e-12);
    let mid = tr.at(1.5);
    assert!((mid.xd.x - 0.5).abs() < 1e-12 && mid.xdd.norm() == 0.0);
    assert!((tr.at(0.6).xdd.x - 2.0).abs() < 1e-12 && (tr.at(2.7).xdd.x + 2.0).abs() < 1e-12);
    assert!((tr.at(3.0).x.x - 1.0).abs() < 1e-12 && tr.at(3.0).xd.norm() == 0.0);
    // position is the integral of velocity
    let h = 1e-6;
    for t in [0.55, 0.8, 1.9, 2.6] {
        let v = (tr.at(t + h).x - tr.at(t - h).x) / (2.0 * h);
        assert!((v - tr.at(t).xd).norm() < 1e-6, "t = {t}");
    }
}

fn the_gradient_of_s_agrees_with_directional_differences() {
    let m = forcesweep::model::Model::paper();
    let pts = [
        WeightedPoint {
            at: BodyPoint::end_of(&m, 1),
            weight: 1.0,
        },
        WeightedPoint {
            at: BodyPoint { link: 2, dist: 0.3 },
            weight: 0.5,
        },
    ];
    for q in [
        [2.2, -1.2, 1.77, -2.58],
        [0.4, 1.1, -0.7, 2.0],
        [1.0, -2.0, 0.5, -0.3],
    ] {
        let g = objective_gradient_analytic(&m, &q, &pts).unwrap();
        // the central-difference variant agrees with it
        let gc = objective_gradient(&m, &q, &pts).unwrap();
        assert!(
            (&g - &gc).norm() < 1e-6 * (1.0 + g.norm()),
            "analytic {g} vs central differences {gc}"
        );
        for d in [
            [1.0, 0.0, 0.0, 0.0],
            [0.3, -0.5, 0.7, 0.2],
            [0.0, 0.0, -1.0, 1.0],
        ] {
            let h = 1e-3;
            let plus: Vec<f64> = q.iter().zip(&d).map(|(a, b)| a + h * b).collect();
            let minus: Vec<f64> = q.iter().zip(&d).map(|(a, b)| a - h * b).collect();
            let fd = (objective(&m, &plus, &pts).unwrap() - objective(&m, &minus, &pts).unwrap())
                / (2.0 * h);
            let an = g.dot(&DVector::from_column_slice(&d));
            assert!(
                (fd - an).abs() < 1e-5 * (1.0 + an.abs()),
                "q {q:?} d {d:?}: {fd} vs {an}"
            );
        }
    }
}

fn a_diverging_run_stops_cleanly_with_its_time_and_reason() {
    // a stretched arm is singular at once
    let cfg = SimConfig {
        initial: forcesweep::sim::Initial {
            q: Some(vec![1.0, 0.0, 0.0, 0.0]),
            ..Default::default()
        },
        trajectory: TrajectorySpec::Hold { point: [0.5, 1.0] },
        ..SimConfig::paper_hold()
    };
    let res = run(&Sim::new(&cfg).unwrap(), 1);
    let d = res.diverged.expect("diverged");
    assert_eq!(d.step, 0);
    assert!(d.reason.contains("singular"), "{}", d.reason);
    // a huge force through a huge step blows the state up; the run keeps what it had
    let cfg = SimConfig {
        dt: 0.05,
        forces: vec![forcesweep::sim::ForceSpec {
            at: "2:1.0".into(),
            force: [5e6, 0.0],
            on: 0.1,
            off: None,
        }],
        ..SimConfig::paper_hold()
    };
    let res = run(&Sim::new(&cfg).unwrap(), 1);
    let d = res.diverged.expect("diverged");
    assert!(d.t > 0.0 && d.t < 5.0, "{d:?}");
    assert!(!res.rows.is_empty() && res.rows.iter().all(|r| r.q.iter().all(|v| v.is_finite())));
}

fn bad_configs_name_the_key() {
    let base = toml::to_string(&SimConfig::paper_hold()).unwrap();
    let cases: &[(String, &str)] = &[
        (
            base.replace("duration = 5.0", "duration = -1.0"),
            "duration",
        ),
        (base.replace("dt = 0.001", "dt = 0.0"), "dt"),
        (base.replace("duration = 5.0\n", ""), "duration"),
        (format!("{base}\nwheels = 3\n"), "wheels"),
        (
            base.replace("at = \"2:1.0\"", "at = \"7:1.0\""),
            "forces[0].at",
        ),
        (base.replace("kp = 1000.0", "kp = [1.0, 2.0, 3.0]"), "kp"),
        (
            base.replace("q_free = [2.2, -1.2]", "q_free = [2.2]"),
            "initial.q_free",
        ),
        (
            base.replace("point = [0.0, 2.2]", "point = [9.0, 9.0]"),
            "initial.q_free",
        ),
        (base.replace("kg = -20.0", "kg = nan"), "gain[0]"),
    ];
    for (text, key) in cases {
        let err = SimConfig::from_toml(text, "sim.toml").and_then(|c| Sim::new(&c).map(|_| ()));
        let msg = format!("{:#}", err.expect_err(key));
        assert!(msg.contains(key), "{key}: {msg}");
    }
}

mod cli {
    use std::process::Command;

    fn run(args: &[&str]) -> (i32, String) {
        let out = Command::new(env!("CARGO_BIN_EXE_forcesweep"))
            .args(args)
            .env("NODEVICE_SELECT", "1")
            .output()
            .expect("runs the binary");
        (
            out.status.code().unwrap_or(-1),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    }

    pub fn simulate_writes_the_trajectory_summary_and_figures_and_repeats_from_its_config() {
        let tmp = tempfile::tempdir().unwrap();
        let a = tmp.path().join("a");
        let (code, err) = run(&[
            "simulate",
            "--scenario",
            "paper-hold",
            "--every",
            "10",
            "--cpu",
            "--out",
            a.to_str().unwrap(),
        ]);
        assert_eq!(code, 0, "{err}");
        let csv = std::fs::read_to_string(a.join("trajectory.csv")).unwrap();
        let mut lines = csv.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        assert_eq!(header.len(), 1 + 4 + 4 + 2 + 2 + 1 + 1 + 4);
        assert_eq!(&header[..3], &["t", "q1", "q2"]);
        assert!(header.contains(&"e_norm") && header.contains(&"s") && header.contains(&"tau4"));
        assert_eq!(
            lines.count(),
            501,
            "every 10th of 5000 steps and the last state"
        );
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(a.join("summary.json")).unwrap())
                .unwrap();
        let samples = s["samples"].as_array().unwrap();
        let times: Vec<f64> = samples.iter().map(|x| x["t"].as_f64().unwrap()).collect();
        assert_eq!(times, vec![0.2, 3.5, 5.0]);
        for x in samples {
            for key in ["e_norm", "s", "q"] {
                assert!(!x[key].is_null(), "{key}");
            }
        }
        assert!(s["diverged"].is_null());
        assert!(s["input"]["trajectory"]["kind"] == "hold");
        for f in ["fig11_run.png", "fig12_path.png"] {
            assert!(image::open(a.join(f)).is_ok(), "{f}");
        }
        let b = tmp.path().join("b");
        let cfg = a.join("config.toml");
        let (code, err) = run(&[
            "simulate",
            "--config",
            cfg.to_str().unwrap(),
            "--every",
            "10",
            "--no-png",
            "--out",
            b.to_str().unwrap(),
        ]);
        assert_eq!(code, 0, "{err}");
        let t: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(b.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(
            t["samples"], s["samples"],
            "the recorded config repeats the run"
        );
        assert_eq!(
            std::fs::read_to_string(b.join("trajectory.csv")).unwrap(),
            csv
        );
        // the typed summary reads back what was written: the same samples, and its input is the run's config
        let typed = forcesweep::store::sim::RunSummary::read(&a).unwrap();
        let again: serde_json::Value = serde_json::to_value(&typed).unwrap();
        assert_eq!(again["samples"], s["samples"]);
        assert_eq!(typed.input, forcesweep::sim::SimConfig::paper_hold());
        assert_eq!(typed.samples.len(), 3);
    }

    pub fn simulate_summary_counts_the_optimised_points_link_from_1() {
        // the links of `at = "L:D"` are counted from 1 everywhere; summary.json's resolved points too
        let tmp = tempfile::tempdir().unwrap();
        let cfg = tmp.path().join("run.toml");
        std::fs::write(
            &cfg,
            "arm = \"paper\"\nduration = 0.01\n[initial]\nq_free = [2.2, -1.2]\n\
             [trajectory]\nkind = \"hold\"\npoint = [0.0, 2.2]\n\
             [[forces]]\nat = \"2:1.0\"\nforce = [50.0, -86.6]\n\
             [[optimise]]\nat = \"3:0.25\"\nweight = 2.0\n[[optimise]]\nat = \"1:1.0\"\n",
        )
        .unwrap();
        for (args, want) in [
            (
                vec!["--config", cfg.to_str().unwrap()],
                vec![(3, 0.25, 2.0), (1, 1.0, 1.0)],
            ),
            (vec!["--scenario", "paper-hold"], vec![(2, 1.0, 1.0)]),
        ] {
            let out = tmp.path().join(format!("o{}", want.len()));
            let mut a = vec![
                "simulate",
                "--no-png",
                "--cpu",
                "--out",
                out.to_str().unwrap(),
            ];
            a.extend(args);
            let (code, err) = run(&a);
            assert_eq!(code, 0, "{err}");
            let s: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                    .unwrap();
            let got: Vec<(u64, f64, f64)> = s["resolved"]["optimised_points"]
                .as_array()
                .unwrap()
                .iter()
                .map(|p| {
                    (
                        p["at"]["link"].as_u64().unwrap(),
                        p["at"]["dist"].as_f64().unwrap(),
                        p["weight"].as_f64().unwrap(),
                    )
                })
                .collect();
            assert_eq!(got, want, "{}", s["resolved"]);
        }
    }

    pub fn simulate_line_writes_both_runs_and_bad_input_is_refused() {
        let tmp = tempfile::tempdir().unwrap();
        let d = tmp.path().join("line");
        let (code, err) = run(&[
            "simulate",
            "--scenario",
            "paper-line",
            "--every",
            "20",
            "--cpu",
            "--out",
            d.to_str().unwrap(),
        ]);
        assert_eq!(code, 0, "{err}");
        for f in [
            "without/trajectory.csv",
            "with/trajectory.csv",
            "summary.json",
            "fig13_line.png",
        ] {
            assert!(d.join(f).exists(), "{f}");
        }
        let bad = tmp.path().join("bad.toml");
        std::fs::write(&bad, "duration = 1.0\ncolour = 2\n").unwrap();
        let (code, err) = run(&[
            "simulate",
            "--config",
            bad.to_str().unwrap(),
            "--out",
            tmp.path().join("x").to_str().unwrap(),
        ]);
        assert_eq!(code, 1);
        assert!(err.contains("colour") && err.contains("bad.toml"), "{err}");
        assert!(
            !tmp.path().join("x").exists(),
            "nothing written for a bad config"
        );
        let (code, err) = run(&["simulate", "--out", tmp.path().join("y").to_str().unwrap()]);
        assert_eq!(code, 1);
        assert!(err.contains("--scenario"), "{err}");
    }
}

crate::common::tests!(
    cpu: [
        controller_obeys_eq_36_exactly_at_every_control_instant,
        task_error_follows_eq_36_along_the_integrated_trajectory,
        without_force_or_optimisation_the_arm_rests_at_a_reachable_target,
        paper_hold_follows_the_papers_narrative,
        paper_line_optimisation_lowers_the_maximum_error,
        the_line_reference_is_a_trapezoid,
        the_gradient_of_s_agrees_with_directional_differences,
        a_diverging_run_stops_cleanly_with_its_time_and_reason,
        bad_configs_name_the_key,
        cli::simulate_writes_the_trajectory_summary_and_figures_and_repeats_from_its_config,
        cli::simulate_summary_counts_the_optimised_points_link_from_1,
        cli::simulate_line_writes_both_runs_and_bad_input_is_refused,
    ],
    gpu: [
    ],
);
