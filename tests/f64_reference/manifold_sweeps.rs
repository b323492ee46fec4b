//! Sweeps of a URDF arm over the self-motion manifold of a target (`sweep --arm panda --target …`): what the f64
//! twin and the driver promise. Small grids throughout (the twin does a few 10⁴ samples/s here).

use crate::common;

use std::path::Path;

use forcesweep::cpu::arm::{Arm, Task};
use forcesweep::cpu::manifold::{residual, sample, Outcome, REFINE_TOL};
use forcesweep::cpu::measures::evaluate_arm;
use forcesweep::spec::manifold::{ManifoldEngine, STATUS_VALID};
use forcesweep::spec::MEASURES;
use forcesweep::sweep::config::GridCounts;
use forcesweep::sweep::manifold::config::ManifoldConfig;
use forcesweep::sweep::manifold::reference::Twin;
use forcesweep::sweep::manifold::summary::ManifoldSummary;
use glam::DQuat;

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4};

/// The Panda's ready configuration.
const READY: [f64; 7] = [
    0.0,
    -FRAC_PI_4,
    0.0,
    -3.0 * FRAC_PI_4,
    0.0,
    FRAC_PI_2,
    FRAC_PI_4,
];

fn panda(task: Task) -> Arm {
    Arm {
        chain: forcesweep::model::load_spatial("panda", None)
            .unwrap()
            .chain,
        task,
    }
}

/// A position sweep of the Panda holding 0.4, 0.1, 0.5 with a force at the elbow (link 4's origin).
fn position_config(grid: Option<usize>, seeds: Option<usize>) -> ManifoldConfig {
    ManifoldConfig {
        arm: Some("panda".into()),
        target: Some([0.4, 0.1, 0.5]),
        at: vec!["panda_link4:0,0,0".into(), "panda_link6:0,0,0.1".into()],
        grid: grid.map(GridCounts::One),
        seeds,
        force_dir: Some([0.0, 1.0, 0.0]),
        cpu: true,
        ..ManifoldConfig::default()
    }
}

/// The tip pose of the Panda at `q` as `--target-pose` takes it.
fn pose_at(q: &[f64]) -> [f64; 7] {
    let arm = panda(Task::Pose);
    let x = arm.tip(q);
    let r = arm.tip_rotation(q);
    let quat = DQuat::from_mat3(&r);
    [x[0], x[1], x[2], quat.x, quat.y, quat.z, quat.w]
}

/// Runs `spec` on the twin with chunks of `chunk` samples and summarises it.
fn summarise(cfg: &ManifoldConfig, chunk: usize) -> ManifoldSummary {
    let job = cfg.resolve().unwrap();
    let mut engine = Twin::with_chunk(chunk);
    let result = forcesweep::sweep::manifold::run(&job.spec, &mut engine, &mut [], false).unwrap();
    ManifoldSummary::new(&job, &result, Vec::new())
}

fn min_of(s: &ManifoldSummary, point: usize, measure: &str) -> f64 {
    s.results[point].measures[measure].min
}

/// Issue 12's done-when on a small case: the minimum of s that the default coverage finds (a grid over the free
/// joints, 8 seeds) is no higher than that of a dense f64 search of the same manifold (random
/// configurations within the limits projected onto it), for the pose task's one-dimensional manifold and for
/// the position task's four-dimensional one.
fn the_default_coverage_finds_a_panda_minimum_no_higher_than_a_dense_f64_search() {
    let pose = ManifoldConfig {
        target: None,
        target_pose: Some(pose_at(&READY)),
        ..position_config(None, None)
    };
    // the default 16⁴ grid: a 10⁴ grid misses the narrow valley of s (0.0154 against the search's 0.0097)
    let position = position_config(None, None);
    for (name, cfg, dense_count) in [("pose", pose, 3000), ("position", position, 3000)] {
        let job = cfg.resolve().unwrap();
        let s = summarise(&cfg, 1 << 14);
        let (dense, found) = common::chains::dense_search(&job.spec, dense_count, 12);
        let ours = min_of(&s, 0, "s");
        eprintln!("{name}: coverage min s = {ours}, dense search min s = {dense} over {found} points of 𝒜");
        assert!(found > 100, "{name}: the dense search found {found} points");
        assert!(
            ours <= dense,
            "{name}: coverage {ours} > dense search {dense}"
        );
    }
}

/// Every sample the twin puts in 𝒜 holds the target to the tolerances and lies within the joint limits: in f64
/// where Newton's method ended, and in the engine's f32 output to its rounding; every other sample fails one of
/// the tests its status names.
fn every_sample_in_the_redundant_space_holds_the_target_and_the_limits() {
    let pose = ManifoldConfig {
        target: None,
        target_pose: Some(pose_at(&READY)),
        grid: Some(GridCounts::One(256)),
        ..position_config(None, None)
    };
    for cfg in [position_config(Some(5), None), pose] {
        let spec = cfg.resolve().unwrap().spec;
        let p = spec.problem();
        let target = spec.twin_target();
        let chunk = Twin::new().run(&spec, 0, spec.samples() as usize).unwrap();
        let n = spec.arm.n();
        let mut valid = 0;
        for i in 0..spec.samples() {
            let (outcome, q) = sample(&p, &spec.start(i));
            let r = residual(&spec.arm, &target, &q);
            let converged = r.pos <= p.tol_pos && (!spec.pose() || r.rot <= p.tol_rot);
            let inside = forcesweep::cpu::manifold::within_limits(&spec.limits, &q);
            let status = chunk.status[i as usize];
            match outcome {
                Outcome::Valid(_) => {
                    assert!(converged && inside, "sample {i}: {r:?}");
                    assert_eq!(status, STATUS_VALID);
                    valid += 1;
                    let q32: Vec<f64> = chunk.q[i as usize * n..][..n]
                        .iter()
                        .map(|&v| v as f64)
                        .collect();
                    let r32 = residual(&spec.arm, &target, &q32);
                    assert!(
                        r32.pos <= p.tol_pos + 1e-6,
                        "sample {i}: f32 q off the target by {}",
                        r32.pos
                    );
                    for (v, l) in q32.iter().zip(&spec.limits) {
                        assert!(
                            *v >= l[0] - 1e-6 && *v <= l[1] + 1e-6,
                            "sample {i}: {v} outside {l:?}"
                        );
                    }
                    // the free joints are the grid's
                    for (&j, v) in spec.free.iter().zip(spec.free_values(spec.cell_seed(i).0)) {
                        assert_eq!(q[j], v);
                    }
                }
                Outcome::NotConverged => assert!(!converged && status == 1),
                Outcome::OutsideLimits => assert!(converged && !inside && status == 2),
                Outcome::Singular => assert!(converged && inside && status == 3),
            }
        }
        assert!(valid > 0, "no sample in 𝒜");
    }
}

/// The grid minimum's configuration in `summary.json` is solved in f64: it holds the task to 10⁻¹⁰ with the
/// free joints of its cell, its measures are `eval`'s at that q (`evaluate_arm`, the translational block for the
/// pose task), and the engine's minimum agrees with them to f32 accuracy; the polished minimum holds the task and
/// the limits, is no higher, and is `eval`'s number at its own configuration.
fn the_refined_minimum_holds_the_task_to_1e_10_and_its_measures_are_evals() {
    let pose = ManifoldConfig {
        target: None,
        target_pose: Some(pose_at(&READY)),
        grid: Some(GridCounts::One(512)),
        ..position_config(None, None)
    };
    for cfg in [position_config(Some(6), None), pose] {
        let job = cfg.resolve().unwrap();
        let spec = &job.spec;
        let s = summarise(&cfg, 4096);
        for (p, point) in s.results.iter().enumerate() {
            for (m, name) in MEASURES.iter().enumerate() {
                let st = &point.measures[*name];
                let q = &st.q_at_grid_min;
                let r = residual(&spec.arm, &spec.twin_target(), q);
                assert!(
                    r.norm <= REFINE_TOL && st.grid_min_residual <= REFINE_TOL,
                    "{name}: {r:?}"
                );
                for (&j, v) in spec
                    .free
                    .iter()
                    .zip(spec.free_values(spec.cell_seed(st.argmin).0))
                {
                    assert_eq!(q[j], v, "{name}: free joint {j} moved");
                }
                // eval's measure m of point p at q
                let eval_at = |q: &[f64]| {
                    let dir = nalgebra::DVector::from_column_slice(&spec.force_dir);
                    let ev = evaluate_arm(&spec.arm, q, spec.points[p], Some(dir), None).unwrap();
                    let f = ev.psi_f.unwrap();
                    [ev.psi.pinv, ev.psi.dyn_, f.pinv, f.dyn_, ev.s][m]
                };
                let want = eval_at(q);
                assert!(
                    (st.grid_min_f64 - want).abs() <= 1e-12 * want.abs().max(1e-12),
                    "{name}: {} vs eval {want}",
                    st.grid_min_f64
                );
                assert!(
                    (st.grid_min - want).abs() <= 1e-4 * want.abs() + 1e-6,
                    "{name}: engine {} vs {want}",
                    st.grid_min
                );
                // the polished minimum: on the task to 10⁻¹⁰, within the limits, no worse than the grid's, and
                // eval's number at its configuration
                let qp = &st.q_at_min;
                let rp = residual(&spec.arm, &spec.twin_target(), qp);
                assert!(rp.norm <= REFINE_TOL, "{name}: polished {rp:?}");
                assert!(
                    forcesweep::cpu::manifold::within_limits(&spec.limits, qp),
                    "{name}: {qp:?}"
                );
                assert!(
                    st.min <= st.grid_min_f64,
                    "{name}: {} > grid {}",
                    st.min,
                    st.grid_min_f64
                );
                let want = eval_at(qp);
                assert!(
                    (st.min - want).abs() <= 1e-12 * want.abs().max(1e-12),
                    "{name}: polished {} vs eval {want}",
                    st.min
                );
            }
        }
    }
}

/// `summary.json` is a pure function of the sweep: the same bytes for chunks of 7 samples and of 4096 (the
/// statistics are folded in sample order, the mean from an exact sum).
fn summaries_are_identical_for_two_chunk_sizes() {
    let cfg = position_config(Some(4), Some(5));
    let a = serde_json::to_string(&summarise(&cfg, 7)).unwrap();
    let b = serde_json::to_string(&summarise(&cfg, 4096)).unwrap();
    assert_eq!(a, b);
}

/// The pose task on the 7-joint Panda: the manifold is one-dimensional (one free joint, six solved), the
/// default coverage records it, and the samples in 𝒜 hold the orientation to the rotation tolerance.
fn the_pose_task_on_a_seven_joint_chain_sweeps_a_one_dimensional_manifold() {
    let cfg = ManifoldConfig {
        target: None,
        target_pose: Some(pose_at(&READY)),
        grid: Some(GridCounts::One(300)),
        ..position_config(None, None)
    };
    let job = cfg.resolve().unwrap();
    let spec = &job.spec;
    assert_eq!((spec.free.len(), spec.solved.len()), (1, 6));
    assert_eq!(job.coverage.free.len(), 1);
    assert_eq!(job.coverage.axes[0].count, 300);
    let target = spec.twin_target();
    // R_d is the rotation at READY, so READY is in 𝒜 with zero residual
    assert!(residual(&spec.arm, &target, &READY).norm < 1e-9);
    let s = summarise(&cfg, 1 << 14);
    assert!(s.counts.valid > 0);
    let chunk = Twin::new().run(spec, 0, spec.samples() as usize).unwrap();
    for (i, &st) in chunk.status.iter().enumerate() {
        if st == STATUS_VALID {
            let q: Vec<f64> = chunk.q[i * 7..][..7].iter().map(|&v| v as f64).collect();
            let r = residual(&spec.arm, &target, &q);
            assert!(r.rot <= spec.newton.tol_rot + 1e-6, "sample {i}: {r:?}");
        }
    }
    // the default coverage with one free joint: 4096 values
    let default = ManifoldConfig { grid: None, ..cfg };
    assert_eq!(default.resolve().unwrap().coverage.axes[0].count, 4096);
}

/// The default coverage, as `summary.json` records it: the solved joints are the best conditioned m columns of
/// J at the reference point (no other m-subset has a larger σ_min there), the reference point is on 𝒜 and is
/// seed 0, the grid has 16 values per free joint spanning its limits, and there are 8 seeds within the limits.
fn the_default_coverage_solves_the_best_conditioned_joints_from_the_reference_point() {
    let job = position_config(None, None).resolve().unwrap();
    let spec = &job.spec;
    let cov = &job.coverage;
    assert_eq!(cov.chosen, "default");
    assert!(residual(&spec.arm, &spec.twin_target(), &cov.reference).norm <= REFINE_TOL);
    let j = spec.arm.jacobian(&cov.reference);
    let smin = |cols: &[usize]| j.select_columns(cols).singular_values().min();
    let ours = smin(&spec.solved);
    for a in 0..7 {
        for b in a + 1..7 {
            for c in b + 1..7 {
                assert!(
                    smin(&[a, b, c]) <= ours,
                    "{a},{b},{c} better than {:?}",
                    spec.solved
                );
            }
        }
    }
    assert_eq!(spec.axes.len(), 4);
    for (a, &f) in spec.axes.iter().zip(&spec.free) {
        assert_eq!(a.count, 16);
        assert_eq!([a.lo, a.hi], spec.limits[f]);
    }
    assert_eq!(spec.seeds.len(), 8);
    let seed0: Vec<f64> = spec.solved.iter().map(|&k| cov.reference[k]).collect();
    assert_eq!(spec.seeds[0], seed0);
    for seed in &spec.seeds[1..] {
        for (v, &k) in seed.iter().zip(&spec.solved) {
            assert!(*v >= spec.limits[k][0] && *v <= spec.limits[k][1]);
        }
    }
}

fn npy_shape(path: &Path) -> Vec<u64> {
    let f = std::fs::File::open(path).unwrap();
    npyz::NpyFile::new(std::io::BufReader::new(f))
        .unwrap()
        .shape()
        .to_vec()
}

/// `forcesweep sweep --arm panda …` end to end: the files with their shapes, the status counts of
/// `status.npy` equal to `summary.json`'s, the pictures, and `config.toml` repeating the run byte for byte
/// from another directory.
fn the_cli_writes_a_spatial_sweep_and_its_config_repeats_it() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("panda");
    let bin = env!("CARGO_BIN_EXE_forcesweep");
    let run = |args: &[&str]| {
        let o = std::process::Command::new(bin).args(args).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    let o = out.to_str().unwrap();
    run(&[
        "sweep",
        "--arm",
        "panda",
        "--target",
        "0.4,0.1,0.5",
        "--at",
        "panda_link4:0,0,0",
        "--grid",
        "5",
        "--seeds",
        "4",
        "--cpu",
        "--png",
        "--out",
        o,
    ]);
    let s = ManifoldSummary::read(&out).unwrap();
    assert_eq!(s.shape, vec![5, 5, 5, 5, 4]);
    assert_eq!(npy_shape(&out.join("status.npy")), s.shape);
    assert_eq!(npy_shape(&out.join("q.npy")), vec![5, 5, 5, 5, 4, 7]);
    assert_eq!(npy_shape(&out.join("s_p0.npy")), s.shape);
    let f = std::fs::File::open(out.join("status.npy")).unwrap();
    let status: Vec<u8> = npyz::NpyFile::new(std::io::BufReader::new(f))
        .unwrap()
        .into_vec()
        .unwrap();
    let count = |k: u8| status.iter().filter(|&&v| v == k).count() as u64;
    assert_eq!(
        [count(0), count(1), count(2), count(3)],
        [
            s.counts.valid,
            s.counts.not_converged,
            s.counts.outside_limits,
            s.counts.singular
        ]
    );
    for png in ["s_p0.png", "psi_dyn_p0.png", "arm_s_p0.png"] {
        assert!(
            std::fs::metadata(out.join(png)).unwrap().len() > 1000,
            "{png}"
        );
    }
    let again = tmp.path().join("again");
    let cfg = tmp.path().join("copy.toml");
    std::fs::copy(out.join("config.toml"), &cfg).unwrap();
    run(&[
        "sweep",
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        again.to_str().unwrap(),
    ]);
    assert_eq!(
        std::fs::read(out.join("summary.json")).unwrap(),
        std::fs::read(again.join("summary.json")).unwrap()
    );
    // the one-dimensional pose manifold draws profiles
    let pose = pose_at(&READY).map(|v| v.to_string()).join(",");
    let p = tmp.path().join("pose");
    run(&[
        "sweep",
        "--arm",
        "panda",
        "--target-pose",
        &pose,
        "--at",
        "panda_link4:0,0,0",
        "--grid",
        "64",
        "--cpu",
        "--png",
        "--out",
        p.to_str().unwrap(),
    ]);
    assert!(std::fs::metadata(p.join("s_p0.png")).unwrap().len() > 1000);
}

/// As for planar sweeps, `--body` writes no field by default (K points per link would be 5·K·n files), and
/// `--fields` still asks for them.
fn body_points_write_no_fields_unless_asked() {
    let tmp = tempfile::tempdir().unwrap();
    let bin = env!("CARGO_BIN_EXE_forcesweep");
    let npys = |extra: &[&str], name: &str| {
        let out = tmp.path().join(name);
        let mut args = vec![
            "sweep",
            "--arm",
            "panda",
            "--target",
            "0.4,0.1,0.5",
            "--body",
            "2",
        ];
        args.extend([
            "--grid",
            "3",
            "--seeds",
            "1",
            "--cpu",
            "--out",
            out.to_str().unwrap(),
        ]);
        args.extend(extra);
        let o = std::process::Command::new(bin)
            .args(&args)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let mut names: Vec<String> = std::fs::read_dir(&out)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".npy"))
            .collect();
        names.sort();
        names
    };
    assert_eq!(npys(&[], "default"), Vec::<String>::new());
    let asked = npys(&["--fields", "s"], "asked");
    assert!(
        asked.contains(&"s_p0.npy".to_string()) && asked.contains(&"q.npy".to_string()),
        "{asked:?}"
    );
}

crate::common::tests!(
    cpu: [
        the_default_coverage_finds_a_panda_minimum_no_higher_than_a_dense_f64_search,
        every_sample_in_the_redundant_space_holds_the_target_and_the_limits,
        the_refined_minimum_holds_the_task_to_1e_10_and_its_measures_are_evals,
        summaries_are_identical_for_two_chunk_sizes,
        the_pose_task_on_a_seven_joint_chain_sweeps_a_one_dimensional_manifold,
        the_default_coverage_solves_the_best_conditioned_joints_from_the_reference_point,
        the_cli_writes_a_spatial_sweep_and_its_config_repeats_it,
        body_points_write_no_fields_unless_asked,
    ],
    gpu: [
    ],
);
