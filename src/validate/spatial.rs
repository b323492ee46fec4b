//! `forcesweep validate` for the spatial kernels (shaders/chain.wgsl through shaders/manifold.wgsl): the five
//! measures at grids of configurations over each joint's range, on the Panda (position and pose task) and on
//! seeded random chains (`crate::model::random`, n = 3…9), against the f64 definitions at the kernel's own
//! configurations; and the manifold sweep of the Panda: every sample the kernel puts in 𝒜 holds the target in
//! f64 and keeps the limits.
//!
//! The tolerance rule is the planar validation's ([`super::sweep::measure_tolerance`]): max(5·10⁻⁵,
//! 16 ε₃₂ κ) with κ = κ(J)² for ψ⁺ and ψ_F⁺, κ(J)²·κ(H) for ψ̄ and ψ̄_F, κ(H) for s; relative to the value for ψ
//! and s and to ψ for ψ_F (which passes through 0). Configurations with σ_min/σ_max(J) below
//! [`super::sweep::SINGULAR_MARGIN`] are excluded, as for planar arms.

use nalgebra::DVector;
use rand::Rng;
use serde::Serialize;

use super::sweep::{measure_tolerance, SINGULAR_MARGIN};
use crate::cpu::arm::{Arm, Task};
use crate::cpu::inverse::condition_ratio;
use crate::cpu::measures::{evaluate_arm, sweep_measures_arm};
use crate::gpu::chain::urdf_limits;
use crate::gpu::manifold::ManifoldKernel;
use crate::gpu::Gpu;
use crate::model::chain::{Chain, ChainPoint, JointKind};
use crate::spec::manifold::{joint_grid, solved_from_grid, ManifoldEngine, STATUS_VALID};
use crate::spec::MEASURES;

/// The largest error of one measure over every case.
#[derive(Debug, Clone, Serialize)]
pub struct SpatialQuantity {
    pub quantity: &'static str,
    pub max_error: f64,
    /// Largest error over its configuration's tolerance; passes when ≤ 1.
    pub max_ratio: f64,
    pub compared: u64,
    pub pass: bool,
    /// The case and configuration of the largest ratio.
    pub worst: Option<(String, Vec<f64>, f64, f64)>,
}

/// The manifold sweep's check.
#[derive(Debug, Clone, Serialize)]
pub struct ManifoldCheck {
    pub case: String,
    pub samples: u64,
    pub in_manifold: u64,
    /// The largest ‖x(q) − x_d‖ in f64 over the samples in 𝒜 (m), and what it may be: the kernel's tolerance
    /// plus the f32 rounding of q and of the kinematics.
    pub max_residual: f64,
    pub residual_bound: f64,
    pub outside_limits: u64,
    pub pass: bool,
}

#[derive(Debug, Clone, Serialize)]
pub struct SpatialReport {
    pub adapter: String,
    pub seed: u64,
    pub cases: Vec<String>,
    pub compared: u64,
    pub excluded_singular: u64,
    pub quantities: Vec<SpatialQuantity>,
    pub manifold: ManifoldCheck,
    pub pass: bool,
}

/// The validation's chains: the Panda with the position and the pose task, then `chains` random chains (n
/// cycling through 3…9, the pose task on every third chain of 6 joints or more), ranges [−π, π] (revolute) or
/// [−0.3, 0.3] m (prismatic) where the URDF gives none.
pub fn cases(seed: u64, chains: usize) -> Vec<(String, Arm, Vec<[f64; 2]>)> {
    let panda = crate::model::load_spatial("panda", None)
        .expect("the built-in Panda parses")
        .chain;
    let mut out = Vec::new();
    for task in [Task::Position, Task::Pose] {
        let arm = Arm {
            chain: panda.clone(),
            task,
        };
        out.push((format!("panda ({})", task.name()), arm, urdf_limits(&panda)));
    }
    let mut r = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(seed);
    for k in 0..chains {
        let n = 3 + k % 7;
        let chain = crate::model::random::chain(&mut r, n);
        let task = if n >= 6 && k % 3 == 2 {
            Task::Pose
        } else {
            Task::Position
        };
        let limits = ranges(&chain);
        out.push((
            format!("random #{k} (n = {n}, {})", task.name()),
            Arm { chain, task },
            limits,
        ));
    }
    out
}

fn ranges(chain: &Chain) -> Vec<[f64; 2]> {
    let pi = std::f64::consts::PI;
    chain
        .joints
        .iter()
        .zip(urdf_limits(chain))
        .map(
            |(j, l)| match (l[0].is_finite() && l[1].is_finite(), j.kind) {
                (true, _) => l,
                (false, JointKind::Prismatic) => [-0.3, 0.3],
                (false, JointKind::Revolute) => [-pi, pi],
            },
        )
        .collect()
}

/// The five measures at q in f64: [`sweep_measures_arm`] for the position task, the translational blocks of
/// [`evaluate_arm`] for the pose task.
pub fn twin(arm: &Arm, q: &[f64], at: ChainPoint, dir: &DVector<f64>) -> Option<[f64; 5]> {
    if arm.task == Task::Position {
        return Some(sweep_measures_arm(arm, q, &[at], dir)[0]);
    }
    let ev = evaluate_arm(arm, q, at, Some(dir.clone()), None).ok()?;
    let f = ev.psi_f?;
    Some([ev.psi.pinv, ev.psi.dyn_, f.pinv, f.dyn_, ev.s])
}

/// Grid counts per joint so that the grid has at least `configs` configurations (at least 3 per joint, so that
/// every joint takes a value inside its range, not only its two ends).
fn counts(n: usize, configs: usize) -> Vec<usize> {
    let per = ((configs as f64).powf(1.0 / n as f64) - 1e-9)
        .ceil()
        .max(3.0) as usize;
    vec![per; n]
}

/// Scores one case's measures into `qs`; returns (compared, excluded).
fn measure_case(
    gpu: &Gpu,
    (label, arm, limits): &(String, Arm, Vec<[f64; 2]>),
    r: &mut impl Rng,
    configs: usize,
    qs: &mut [SpatialQuantity],
) -> anyhow::Result<(u64, u64)> {
    let n = arm.n();
    let at = ChainPoint {
        body: r.gen_range(n / 2..n),
        offset: [r.gen_range(-0.05..0.1), r.gen_range(-0.05..0.05), 0.0],
    };
    let dir = crate::model::random::unit3(r).to_array();
    let spec = joint_grid(arm.clone(), limits.clone(), &counts(n, configs), at, dir);
    let mut k = ManifoldKernel::new(gpu, &spec)?;
    let total = spec.samples() as usize;
    let (mut compared, mut excluded) = (0, 0);
    let dv = DVector::from_column_slice(&dir);
    let mut start = 0;
    while start < total {
        let count = (total - start).min(k.max_chunk());
        let c = k.run_unmasked(&spec, start as u64, count)?;
        for i in 0..count {
            let q: Vec<f64> = c.q[i * n..(i + 1) * n].iter().map(|&v| v as f64).collect();
            let j = arm.jacobian(&q);
            let ratio = condition_ratio(&j);
            let Some(want) = twin(arm, &q, at, &dv).filter(|_| ratio >= SINGULAR_MARGIN) else {
                excluded += 1;
                continue;
            };
            compared += 1;
            let eig = arm.inertia(&q).symmetric_eigen().eigenvalues;
            let (kj, kh) = (1.0 / ratio, eig.max() / eig.min());
            let kappa = [kj * kj, kj * kj * kh, kj * kj, kj * kj * kh, kh];
            let got = &c.values[i * 5..i * 5 + 5];
            for m in 0..5 {
                let scale = match m {
                    2 => want[0],
                    3 => want[1],
                    _ => want[m],
                }
                .abs()
                .max(f64::MIN_POSITIVE);
                let err = (got[m] as f64 - want[m]).abs() / scale;
                let err = if err.is_nan() { f64::INFINITY } else { err };
                let ratio = err / measure_tolerance(kappa[m]);
                let qr = &mut qs[m];
                qr.compared += 1;
                qr.max_error = qr.max_error.max(err);
                if ratio > qr.max_ratio {
                    qr.max_ratio = ratio;
                    qr.worst = Some((label.clone(), q.clone(), got[m] as f64, want[m]));
                }
            }
        }
        start += count;
    }
    Ok((compared, excluded))
}

/// The Panda's manifold sweep (as `crate::bench::spatial`'s, on 6-value axes: (0.4, 0.1, 0.5) m, joints 1, 2, 4
/// solved): every
/// sample in 𝒜 holds the target in f64 and keeps its limits.
fn manifold_check(gpu: &Gpu, arm: &Arm, limits: &[[f64; 2]]) -> anyhow::Result<ManifoldCheck> {
    let n = arm.n();
    let grid = joint_grid(
        arm.clone(),
        limits.to_vec(),
        &vec![6; n],
        ChainPoint {
            body: 3,
            offset: [0.0; 3],
        },
        [0.0, 0.6, -0.8],
    );
    let spec = solved_from_grid(grid, [0.4, 0.1, 0.5], &[0, 1, 3], 8);
    let mut k = ManifoldKernel::new(gpu, &spec)?;
    let total = spec.samples() as usize;
    let c = k.run(&spec, 0, total)?;
    let bound = spec.newton.tol_pos + 2e-6;
    let target = DVector::from_column_slice(&spec.target);
    let (mut inside, mut worst, mut outside) = (0u64, 0.0f64, 0u64);
    for i in (0..total).filter(|&i| c.status[i] == STATUS_VALID) {
        inside += 1;
        let q: Vec<f64> = c.q[i * n..(i + 1) * n].iter().map(|&v| v as f64).collect();
        worst = worst.max((arm.tip(&q) - &target).norm());
        let off = q
            .iter()
            .zip(limits)
            .any(|(v, l)| *v < l[0] as f32 as f64 || *v > l[1] as f32 as f64);
        outside += off as u64;
    }
    Ok(ManifoldCheck {
        case: "panda (position), target (0.4, 0.1, 0.5) m".into(),
        samples: total as u64,
        in_manifold: inside,
        max_residual: worst,
        residual_bound: bound,
        outside_limits: outside,
        pass: inside > 0 && worst <= bound && outside == 0,
    })
}

/// Runs the spatial validation: `chains` random chains besides the Panda's two tasks, about `configs`
/// configurations each.
pub fn run(gpu: &Gpu, seed: u64, chains: usize, configs: usize) -> anyhow::Result<SpatialReport> {
    let cs = cases(seed, chains);
    let mut qs: Vec<SpatialQuantity> = MEASURES
        .iter()
        .map(|&quantity| SpatialQuantity {
            quantity,
            max_error: 0.0,
            max_ratio: 0.0,
            compared: 0,
            pass: false,
            worst: None,
        })
        .collect();
    let mut r = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(seed ^ 0x5bd1_e995);
    let (mut compared, mut excluded) = (0, 0);
    for case in &cs {
        let (c, e) = measure_case(gpu, case, &mut r, configs, &mut qs)?;
        compared += c;
        excluded += e;
    }
    for q in &mut qs {
        q.pass = q.compared > 0 && q.max_ratio <= 1.0;
    }
    let manifold = manifold_check(gpu, &cs[0].1, &cs[0].2)?;
    let pass = qs.iter().all(|q| q.pass) && manifold.pass;
    Ok(SpatialReport {
        adapter: gpu.describe(),
        seed,
        cases: cs.into_iter().map(|c| c.0).collect(),
        compared,
        excluded_singular: excluded,
        quantities: qs,
        manifold,
        pass,
    })
}
