//! GPU-vs-f64 validation of the rollout kernel: a study that exercises both inverses and both gradient metrics
//! (strategies J⁺ with K = I, J̄ with K = I, J̄ with K = H⁻¹), the force's onset and end and a k_g step, run on
//! the GPU and on the f64 path, its statistics compared per rollout.

use serde::Serialize;

use crate::gpu::Gpu;

/// Tolerance of a rollout statistic: |GPU − f64| ≤ [`ROLLOUT_REL`]·|f64| + [`ROLLOUT_ABS`].
pub const ROLLOUT_REL: f64 = 2e-3;
pub const ROLLOUT_ABS: f64 = 1e-5;

/// The compared statistics of a rollout.
pub const ROLLOUT_QUANTITIES: [&str; 8] = [
    "max_e", "rms_e", "final_e", "e_onset", "e_kg", "e_off", "s_kg", "s_end",
];

fn rollout_values(r: &crate::montecarlo::Row) -> [f64; 8] {
    [
        r.max_e, r.rms_e, r.final_e, r.e_at[0], r.e_at[1], r.e_at[2], r.s_at[1], r.s_at[3],
    ]
}

#[derive(Debug, Clone, Serialize)]
pub struct RolloutQuantity {
    pub quantity: &'static str,
    /// Largest |GPU − f64| / tolerance over the compared rollouts.
    pub max_ratio: f64,
    /// Largest relative difference.
    pub max_rel: f64,
    pub worst_rollout: Option<usize>,
}

#[derive(Debug, Clone, Serialize)]
pub struct RolloutReport {
    pub rollouts: usize,
    pub compared: usize,
    /// Rollouts whose f64 statistics move by more than the tolerance when only the finite-difference step of the
    /// derivative of ∇S along q̇ changes (from the f64 path's to the GPU's): they sit at a bifurcation of the
    /// null-space flow, where any rounding picks the branch.
    pub excluded_sensitive: usize,
    pub diverged_mismatches: usize,
    /// Rollouts whose joint-limit flags (the joint and the step it was first outside) differ between the paths
    /// (spatial studies; planar arms have no limits).
    pub limit_mismatches: usize,
    pub quantities: Vec<RolloutQuantity>,
    pub pass: bool,
}

/// The study of [`rollouts`]: `count` disturbances that exercise both inverses and both metrics, the force's
/// onset and end and a k_g step.
fn rollout_study(seed: u64, count: usize) -> crate::montecarlo::StudyConfig {
    use crate::cpu::control::Metric;
    use crate::montecarlo::{Dist, StrategySpec, StudyConfig};
    use crate::sim::InverseName;
    let strategy = |inverse, metric| StrategySpec {
        inverse,
        metric: Some(metric),
        compensate_friction: None,
    };
    let mut cfg = StudyConfig {
        rollouts: count,
        seed,
        duration: 2.0,
        kg_on: 0.5,
        strategies: vec![
            strategy(InverseName::Pinv, Metric::Diagonal),
            strategy(InverseName::Dyn, Metric::Diagonal),
            strategy(InverseName::Dyn, Metric::Inertia),
        ],
        ..Default::default()
    };
    cfg.force.onset = Dist::Uniform {
        uniform: [0.1, 0.4],
    };
    cfg.force.duration = Some(Dist::Uniform {
        uniform: [0.5, 1.2],
    });
    cfg
}

/// GPU rollouts against the f64 path: `count` disturbances of a study that exercises both inverses and both
/// metrics, the force's
/// onset and end and a k_g step, each run without and with optimisation. Both paths form ∇S analytically; the
/// f64 path also runs with the GPU's step of the derivative of ∇S along q̇, to find the sensitive rollouts.
pub fn rollouts(gpu: &Gpu, seed: u64, count: usize) -> anyhow::Result<RolloutReport> {
    let [g, c, c2] = three_runs(gpu, &[rollout_study(seed, count)], "validate rollouts")?;
    Ok(compare_rollouts(&g, &c, &c2))
}

/// The report of GPU rows `g` against f64 rows `c` (and `c2`, the f64 rows with the GPU's step of φ̇).
fn compare_rollouts(
    g: &[crate::montecarlo::Row],
    c: &[crate::montecarlo::Row],
    c2: &[crate::montecarlo::Row],
) -> RolloutReport {
    let tol = |v: f64| ROLLOUT_REL * v.abs() + ROLLOUT_ABS;
    let mut rep = RolloutReport {
        rollouts: g.len(),
        compared: 0,
        excluded_sensitive: 0,
        diverged_mismatches: 0,
        limit_mismatches: 0,
        quantities: ROLLOUT_QUANTITIES
            .iter()
            .map(|q| RolloutQuantity {
                quantity: q,
                max_ratio: 0.0,
                max_rel: 0.0,
                worst_rollout: None,
            })
            .collect(),
        pass: true,
    };
    for ((a, b), b2) in g.iter().zip(c).zip(c2) {
        let (va, vb, vb2) = (rollout_values(a), rollout_values(b), rollout_values(b2));
        let both_nan = |x: f64, y: f64| x.is_nan() && y.is_nan();
        let sensitive = vb
            .iter()
            .zip(&vb2)
            .any(|(x, y)| !both_nan(*x, *y) && ((x - y).abs() > tol(*x) || (x - y).is_nan()));
        if sensitive {
            rep.excluded_sensitive += 1;
            continue;
        }
        if a.diverged != b.diverged {
            rep.diverged_mismatches += 1;
            continue;
        }
        if (a.limit_joint, a.limit_t.to_bits()) != (b.limit_joint, b.limit_t.to_bits()) {
            rep.limit_mismatches += 1;
            continue;
        }
        rep.compared += 1;
        for (k, q) in rep.quantities.iter_mut().enumerate() {
            let (x, y) = (va[k], vb[k]);
            if both_nan(x, y) {
                continue;
            }
            let d = (x - y).abs();
            let ratio = if d.is_nan() {
                f64::INFINITY
            } else {
                d / tol(y)
            };
            if ratio > q.max_ratio {
                q.max_ratio = ratio;
                q.worst_rollout = Some(a.index);
            }
            q.max_rel = q.max_rel.max(d / y.abs().max(1e-300));
        }
    }
    rep.pass = rep.diverged_mismatches == 0
        && rep.limit_mismatches == 0
        && rep.compared * 2 >= rep.rollouts
        && rep.quantities.iter().all(|q| q.max_ratio <= 1.0);
    rep
}

/// The spatial study of [`spatial_rollouts`] on `arm` (`panda` or a URDF file, `tip`, the optimised point):
/// `count` disturbances, J⁺ with K = I, J̄ with K = I and with K = H⁻¹, the force's onset and end and a k_g step.
fn spatial_study(
    (arm, tip, at): (&str, Option<&str>, &str),
    seed: u64,
    count: usize,
) -> crate::montecarlo::StudyConfig {
    use crate::montecarlo::{Dist, StudyConfig};
    let mut cfg = StudyConfig::default_for(arm);
    let planar = rollout_study(seed, count);
    cfg.tip = tip.map(str::to_string);
    cfg.rollouts = count;
    cfg.seed = seed;
    cfg.duration = 1.0;
    cfg.kg_on = 0.3;
    cfg.strategies = planar.strategies;
    cfg.optimise = vec![at.to_string()];
    cfg.force.onset = Dist::Uniform {
        uniform: [0.05, 0.3],
    };
    cfg.force.duration = Some(Dist::Uniform {
        uniform: [0.2, 0.5],
    });
    cfg
}

/// Spatial GPU rollouts against the f64 path with the planar check's statistics and tolerance rule
/// (`compare_rollouts`, the sensitive rollouts found the same way), and the joint-limit flags, which must
/// agree: `count` disturbances of a Panda study and of a study on each of `chains` random chains (n = 4…7,
/// written as URDF files, [`crate::model::random::urdf`]).
pub fn spatial_rollouts(
    gpu: &Gpu,
    seed: u64,
    count: usize,
    chains: usize,
) -> anyhow::Result<RolloutReport> {
    use rand::SeedableRng;
    let dir = tempfile::tempdir()?;
    // an interrupt removes the random chains' URDF files too (the TempDir's drop does otherwise)
    let _pending = crate::util::interrupt::Pending::new(dir.path());
    let mut arms = vec![(
        "panda".to_string(),
        None::<String>,
        crate::montecarlo::config::PANDA_FOREARM.to_string(),
    )];
    let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    for i in 0..chains {
        let n = 4 + i % 4;
        let path = dir.path().join(format!("chain{i}.urdf"));
        std::fs::write(
            &path,
            crate::model::random::urdf(&crate::model::random::chain(&mut r, n)),
        )?;
        let at = format!("b{}:0.1,0.02,0", n - 1);
        arms.push((path.to_string_lossy().into_owned(), Some("tip".into()), at));
    }
    let cfgs: Vec<_> = arms
        .iter()
        .map(|(a, t, at)| spatial_study((a, t.as_deref(), at), seed, count))
        .collect();
    let [g, c, c2] = three_runs(gpu, &cfgs, "validate spatial rollouts")?;
    Ok(compare_rollouts(&g, &c, &c2))
}

/// Every study of `cfgs` on the GPU, on the f64 path and on the f64 path with the GPU's step of φ̇: the rows of
/// each run, the studies one after another.
fn three_runs(
    gpu: &Gpu,
    cfgs: &[crate::montecarlo::StudyConfig],
    what: &str,
) -> anyhow::Result<[Vec<crate::montecarlo::Row>; 3]> {
    use crate::cpu::control::Gradient;
    use crate::montecarlo::{run_batch, Exec, Study};
    let studies = cfgs
        .iter()
        .map(|cfg| {
            let mut alt = cfg.clone();
            alt.controller.gradient =
                Gradient::from_step(crate::gpu::rollout::GRAD_STEP_F32 as f64);
            alt.controller.hess_step = crate::gpu::rollout::HESS_STEP_F32 as f64;
            Ok((Study::new(cfg.clone())?, Study::new(alt)?))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let per: u64 = studies
        .iter()
        .map(|(s, _)| (s.steps() as u64 + 1) * s.variants(0).len() as u64 * s.cfg.rollouts as u64)
        .sum();
    let bar = crate::util::progress::bar(3 * per, what, "steps", true);
    let mut out: [Vec<crate::montecarlo::Row>; 3] = Default::default();
    for (study, alt) in &studies {
        let ks: Vec<usize> = (0..study.cfg.rollouts).collect();
        out[0].extend(run_batch(study, &ks, &Exec::new(study, Some(gpu))?, &bar)?.0);
        out[1].extend(run_batch(study, &ks, &Exec::f64(), &bar)?.0);
        out[2].extend(run_batch(alt, &ks, &Exec::f64(), &bar)?.0);
    }
    bar.finish_and_clear();
    Ok(out)
}
