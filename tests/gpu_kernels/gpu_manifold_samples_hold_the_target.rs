//! The GPU sweep of a self-motion manifold (shaders/manifold.wgsl, crate::gpu::manifold) on the Panda: every
//! sample it puts in 𝒜 holds the target in f64 to the tolerance (plus f32 rounding), keeps its free joints at
//! the cell's grid values and its joints within the limits, and its five measures agree with the f64
//! definitions at its configuration to f32 accuracy; and for the position and the pose task it finds samples in
//! 𝒜 at all (a reachable target must not come out empty).

use crate::common;

use std::sync::OnceLock;

use forcesweep::cpu::arm::{Arm, Task};
use forcesweep::cpu::ik::Axis;
use forcesweep::gpu::chain::urdf_limits;
use forcesweep::gpu::manifold::ManifoldKernel;
use forcesweep::gpu::Gpu;
use forcesweep::spec::manifold::{ManifoldEngine, ManifoldSpec, Newton, STATUS_VALID};
use forcesweep::validate::spatial::twin;
use glam::{DMat3, DQuat, DVec3};
use nalgebra::DVector;

fn gpu() -> &'static Gpu {
    static GPU: OnceLock<Gpu> = OnceLock::new();
    GPU.get_or_init(|| common::gpu().expect("run_modules runs GPU tests only with an adapter"))
}

/// The Panda holding `target` (and `rot` for the pose task): free joints `free` on `count`-sample axes over
/// their limits, `seeds` seeds spread over the solved joints' limits, a force point at panda_link4's origin.
fn panda_spec(
    task: Task,
    free: &[usize],
    count: usize,
    seeds: usize,
    rot: Option<DMat3>,
) -> ManifoldSpec {
    let chain = forcesweep::model::load_spatial("panda", None)
        .unwrap()
        .chain;
    let limits = urdf_limits(&chain);
    let solved: Vec<usize> = (0..chain.n()).filter(|k| !free.contains(k)).collect();
    let at = chain
        .link_point(chain.link("panda_link4").unwrap(), DVec3::ZERO)
        .unwrap();
    let axes = free
        .iter()
        .map(|&k| Axis {
            lo: limits[k][0],
            hi: limits[k][1],
            count,
        })
        .collect();
    let seeds = (0..seeds)
        .map(|s| {
            solved
                .iter()
                .enumerate()
                .map(|(c, &k)| {
                    let u = ((s as f64 + 0.5) * (0.618_033_988_75 + 0.1 * c as f64)).fract();
                    limits[k][0] + (limits[k][1] - limits[k][0]) * u
                })
                .collect()
        })
        .collect();
    ManifoldSpec {
        arm: Arm { chain, task },
        target: [0.4, 0.1, 0.5],
        target_rot: rot.map(|r| {
            [
                r.row(0).to_array(),
                r.row(1).to_array(),
                r.row(2).to_array(),
            ]
        }),
        free: free.to_vec(),
        axes,
        solved,
        seeds,
        limits,
        points: vec![at],
        force_dir: [0.0, 0.6, -0.8],
        newton: Newton {
            iterations: 40,
            damping: 1e-3,
            tol_pos: 1e-5,
            tol_rot: 1e-4,
        },
    }
}

/// Runs the whole sweep on the GPU and checks every sample in 𝒜; returns how many there were.
fn check_sweep(spec: &ManifoldSpec) -> usize {
    let mut k = ManifoldKernel::new(gpu(), spec).expect("compiling the manifold kernel");
    let total = spec.samples() as usize;
    let chunk = k.run(spec, 0, total).expect("running the manifold kernel");
    let n = spec.arm.n();
    let dir = DVector::from_column_slice(&spec.force_dir);
    let mut valid = 0;
    let mut worst = [0.0f64; 5];
    for i in 0..total {
        if chunk.status[i] != STATUS_VALID {
            assert!(
                chunk.values[i * 5..i * 5 + 5].iter().all(|v| v.is_nan()),
                "sample {i}: values outside 𝒜"
            );
            continue;
        }
        valid += 1;
        let q: Vec<f64> = chunk.q[i * n..(i + 1) * n]
            .iter()
            .map(|&v| v as f64)
            .collect();
        let start = spec.start(i as u64);
        for &f in &spec.free {
            assert_eq!(
                q[f], start[f] as f32 as f64,
                "sample {i}: free joint {f} moved"
            );
        }
        for (k, l) in spec.limits.iter().enumerate() {
            assert!(
                q[k] >= l[0] as f32 as f64 && q[k] <= l[1] as f32 as f64,
                "sample {i}: joint {k} outside"
            );
        }
        let tip = spec.arm.tip(&q);
        let err = (tip - DVector::from_column_slice(&spec.target)).norm();
        // the tolerance the kernel checked in f32, plus the f32 rounding of q and of the kinematics
        assert!(
            err <= spec.newton.tol_pos + 2e-6,
            "sample {i}: ‖x − x_d‖ = {err:e}"
        );
        if let Some(r) = spec.target_rot {
            let rd = DMat3::from_cols_array_2d(&r).transpose();
            let rq = spec.arm.tip_rotation(&q);
            let angle = DQuat::from_mat3(&(rd * rq.transpose())).angle_between(DQuat::IDENTITY);
            assert!(
                angle <= spec.newton.tol_rot + 2e-5,
                "sample {i}: rotation residual {angle:e} rad"
            );
        }
        let want = twin(&spec.arm, &q, spec.points[0], &dir).expect("the f64 measures at q");
        for m in 0..5 {
            let got = chunk.values[i * 5 + m] as f64;
            let rel = (got - want[m]).abs() / want[m].abs().max(1e-12);
            worst[m] = worst[m].max(rel);
        }
    }
    let hist: Vec<usize> = (0..4u8)
        .map(|c| chunk.status.iter().filter(|&&s| s == c).count())
        .collect();
    eprintln!("statuses (valid, not converged, outside limits, singular): {hist:?}");
    eprintln!(
        "{} of {total} samples in 𝒜; worst relative error per measure {worst:?}",
        valid
    );
    // f32 accuracy on the Panda's configurations in 𝒜 (κ(H) ≲ 10³, κ(J) ≲ 10²: about 10⁻⁵ measured)
    for (m, w) in worst.iter().enumerate() {
        assert!(*w <= 1e-4, "measure {m}: worst relative error {w:e}");
    }
    valid
}

fn position_samples_hold_the_target() {
    let spec = panda_spec(Task::Position, &[2, 4, 5, 6], 4, 4, None);
    let valid = check_sweep(&spec);
    // a 4⁴ grid over the full limits reaches the target from about one sample in ten
    assert!(
        valid >= spec.samples() as usize / 20,
        "only {valid} samples in 𝒜"
    );
}

fn pose_samples_hold_the_target() {
    // the pose of the hand at a configuration q* on the position manifold, so that it is reachable; the free
    // joint q3 on an axis through q*'s value, and q*'s solved joints as the first seed
    let spec = panda_spec(Task::Position, &[2, 4, 5, 6], 1, 1, None);
    let q = [0.2, -0.3, 0.1, -2.0, 0.2, 1.9, 0.6];
    let pos = spec.arm.tip(&q);
    let rot = spec.arm.tip_rotation(&q);
    let mut spec = panda_spec(Task::Pose, &[2], 11, 6, Some(rot));
    spec.target = [pos[0], pos[1], pos[2]];
    spec.axes[0] = Axis {
        lo: -0.4,
        hi: 0.6,
        count: 11,
    };
    spec.seeds[0] = spec.solved.iter().map(|&k| q[k]).collect();
    let valid = check_sweep(&spec);
    // the cell q3 = 0.1 from the first seed lands on q* itself (the pose task's solutions are isolated)
    let mut k = ManifoldKernel::new(gpu(), &spec).unwrap();
    let sample = 5 * spec.seeds.len() as u64;
    let c = k.run(&spec, sample, 1).unwrap();
    assert_eq!(c.status[0], STATUS_VALID);
    for (j, &v) in q.iter().enumerate() {
        assert!(
            (c.q[j] as f64 - v).abs() < 1e-4,
            "joint {j}: {} vs q* {v}",
            c.q[j]
        );
    }
    assert!(valid >= 5, "only {valid} samples in 𝒜");
}

/// Issue 12's done-when on the GPU: the default coverage of the Panda's position manifold (`sweep --arm panda
/// --target 0.4,0.1,0.5 --at panda_link4:0,0,0`, 16⁴ cells × 8 seeds) run by the kernel through the driver finds
/// a least s that (a) agrees with the f64 value at its own argmin, refined onto 𝒜 to 10⁻¹⁰, to f32 accuracy;
/// (b) is no higher than the f64 twin's on the same coverage (to f32 accuracy); and (c) is no higher than the
/// least s of a dense f64 search of the same manifold (3000 random configurations within the limits projected
/// onto it: tests/manifold_sweeps.rs's search). The polished minimum is the same from either engine's grid, and
/// the manifold's least (issue 27).
fn gpu_minimum_agrees_with_f64_and_beats_a_dense_search() {
    use forcesweep::sweep::manifold::config::ManifoldConfig;
    use forcesweep::sweep::manifold::summary::ManifoldSummary;
    let cfg = ManifoldConfig {
        arm: Some("panda".into()),
        target: Some([0.4, 0.1, 0.5]),
        at: vec!["panda_link4:0,0,0".into()],
        ..ManifoldConfig::default()
    };
    let job = cfg.resolve().expect("resolving the default coverage");
    let mut gpu_engine =
        ManifoldKernel::new(gpu(), &job.spec).expect("compiling the manifold kernel");
    let on_gpu =
        forcesweep::sweep::manifold::run(&job.spec, &mut gpu_engine, &mut [], false).unwrap();
    let g = &ManifoldSummary::new(&job, &on_gpu, Vec::new()).results[0].measures["s"];
    let mut twin = forcesweep::sweep::manifold::reference::Twin::with_chunk(1 << 14);
    let on_cpu = forcesweep::sweep::manifold::run(&job.spec, &mut twin, &mut [], false).unwrap();
    let c = &ManifoldSummary::new(&job, &on_cpu, Vec::new()).results[0].measures["s"];
    let (dense, _) = common::chains::dense_search(&job.spec, 3000, 12);
    eprintln!(
        "GPU min s {} (refined {}), twin {} (refined {}), dense f64 search {dense}",
        g.grid_min, g.grid_min_f64, c.grid_min, c.grid_min_f64
    );
    assert!(
        (g.grid_min - g.grid_min_f64).abs() <= 1e-5 * g.grid_min_f64,
        "GPU min vs its refined value"
    );
    assert!(
        g.grid_min_f64 <= c.grid_min_f64 * (1.0 + 1e-5),
        "GPU {} above the twin's {}",
        g.grid_min_f64,
        c.grid_min_f64
    );
    assert!(
        g.grid_min_f64 <= dense,
        "GPU {} above the dense search's {dense}",
        g.grid_min_f64
    );
    // the polished minimum: the same from either engine's grid, and the manifold's least s (0.004874, found by
    // many-start SLSQP with Pinocchio), 1.82× below the grid's
    eprintln!("polished: GPU {} twin {}", g.min, c.min);
    assert!(
        (g.min - c.min).abs() <= 1e-6 * c.min,
        "polished GPU {} vs twin {}",
        g.min,
        c.min
    );
    assert!(g.min <= 0.004874 * 1.001, "polished {}", g.min);
}

crate::common::tests!(
    cpu: [
    ],
    gpu: [
        position_samples_hold_the_target,
        pose_samples_hold_the_target,
        gpu_minimum_agrees_with_f64_and_beats_a_dense_search,
    ],
);
