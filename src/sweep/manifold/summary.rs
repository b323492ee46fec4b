//! `summary.json` of a spatial sweep, typed once ([`ManifoldSummary`]): the input, the coverage, the counts per
//! status and, per force point and measure, the statistics: the grid's minimum (the engine's value, and its
//! configuration refined in f64 by [`crate::cpu::manifold::refine`]: the free joints fixed, the solved ones to
//! ‖e‖ ≤ 10⁻¹⁰) and the polished minimum ([`super::polish`]: the least value of the measure on the manifold within
//! the limits from the grid's best basins, with its configuration and certificate). A pure function of the sweep;
//! `run.json` ([`ManifoldRun`]) says where and how it ran.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::Context;
use serde::{Deserialize, Serialize};

use super::config::ManifoldJob;
use super::coverage::CoverageRecord;
use super::{Counts, ManifoldResult, Stat};
use crate::cpu::manifold::refine;
use crate::spec::manifold::ManifoldSpec;
use crate::spec::MEASURES;

/// The file's name.
pub const FILE: &str = "summary.json";

/// Everything `summary.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ManifoldSummary {
    pub forcesweep: String,
    /// Always `manifold` (a planar sweep's summary has no `kind`).
    pub kind: String,
    pub input: ManifoldInput,
    pub coverage: CoverageRecord,
    pub cells: u64,
    pub seeds: usize,
    /// Cells × seeds; sample i is cell i / seeds, seed i % seeds.
    pub samples: u64,
    /// The fields' shape: the axes' counts, then the seeds.
    pub shape: Vec<u64>,
    /// Samples per status, over all samples.
    pub counts: Counts,
    pub files: Vec<String>,
    /// One entry per force point.
    pub results: Vec<PointSummary>,
}

/// The input of a spatial sweep as recorded.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ManifoldInput {
    /// `--arm` as config.toml names it.
    pub arm_spec: String,
    pub robot: String,
    pub tip: String,
    /// The moving joints, in the order of q.
    pub joints: Vec<String>,
    /// `position` or `pose`.
    pub task: String,
    pub target: [f64; 3],
    /// R_d (rows), pose task only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_rotation: Option<[[f64; 3]; 3]>,
    /// F̃₀ (unit).
    pub force_dir: [f64; 3],
    /// Where the measures of the pose task come from.
    pub measures_of: String,
}

/// The statistics of one force point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PointSummary {
    /// `LINK:X,Y,Z` (in that link's frame).
    pub at: String,
    pub body: usize,
    /// The point in its body's frame.
    pub offset: [f64; 3],
    /// Per measure of [`MEASURES`].
    pub measures: BTreeMap<String, MeasureSummary>,
}

/// The polished minimum's record: where it came from and what it satisfies.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolishRecord {
    /// How many starts were polished (the grid's minimum and the lowest other basins).
    pub starts: usize,
    /// The measure at the start the minimum was polished from, and the iterations it took.
    pub start_value: f64,
    pub iterations: usize,
    /// The KKT residual (the measure's unit per rad; 0 at a stationary point, `docs/math.md#polished-minima`).
    pub stationarity: f64,
    /// How many singular values lie within 10⁻⁵·min of the largest (2: the minimum is at a kink).
    pub cluster: usize,
    /// (σ₁ − σ₂)/σ₁ at the minimum.
    pub gap: f64,
    /// ‖e‖ of the task at the minimum.
    pub task_error: f64,
    /// The joints at a limit, as `NAME lower` or `NAME upper`.
    pub active_limits: Vec<String>,
}

/// One statistic over the samples in 𝒜.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MeasureSummary {
    /// The least value on the manifold within the limits (polished in f64 from the grid's best basins; the f64
    /// value at `q_at_min`).
    pub min: f64,
    /// All n joints at `min`.
    pub q_at_min: Vec<f64>,
    /// How `min` was found and what it satisfies; null where no start could be polished (the measure undefined
    /// at every start: `min` is then the grid's minimum in f64).
    pub polish: Option<PolishRecord>,
    /// The grid's least value (the engine's, f32).
    pub grid_min: f64,
    /// The flat sample index of the grid's minimum (ties: the smallest), and its cell (grid multi-index) and seed.
    pub argmin: u64,
    pub argmin_cell: Vec<usize>,
    pub argmin_seed: usize,
    /// All n joints at the grid's minimum, solved to the task in f64 (the free joints as the grid has them).
    pub q_at_grid_min: Vec<f64>,
    /// The engine's q at the grid's minimum (f32), before it was solved in f64.
    pub q_at_grid_min_engine: Vec<f64>,
    /// ‖e‖ at `q_at_grid_min` (≤ 10⁻¹⁰ where Newton's method converged).
    pub grid_min_residual: f64,
    /// The measure at `q_at_grid_min`, in f64.
    pub grid_min_f64: f64,
    pub max: f64,
    pub mean: f64,
    pub valid: u64,
    pub not_converged: u64,
    pub outside_limits: u64,
    pub singular: u64,
    /// Cells whose least value over the seeds is ≤ 1.2·min.
    pub cells_within_1_2_min: u64,
}

/// One measure's summary (the refinement at its argmin included); `None` where no sample is in 𝒜.
fn measure(
    spec: &ManifoldSpec,
    st: &Stat,
    counts: &Counts,
    p: usize,
    m: usize,
) -> Option<MeasureSummary> {
    let i = st.argmin?;
    let engine_q: Vec<f64> = st.q_at_min.iter().map(|&v| v as f64).collect();
    let mut start = engine_q.clone();
    // the free joints exactly as the grid has them (the engine's are their f32 roundings)
    for (&j, v) in spec.free.iter().zip(spec.free_values(spec.cell_seed(i).0)) {
        start[j] = v;
    }
    let r = refine(&spec.problem(), &start);
    let grid_min_f64 = match &r.values {
        Ok(v) => v[p][m],
        Err(_) => f64::INFINITY,
    };
    let (cell, seed) = spec.cell_seed(i);
    let (min, q_at_min, polish) = polished(spec, st, &r.q, p, m, grid_min_f64);
    Some(MeasureSummary {
        min,
        q_at_min,
        polish,
        grid_min: st.min as f64,
        argmin: i,
        argmin_cell: spec.unravel(cell),
        argmin_seed: seed,
        q_at_grid_min: r.q.clone(),
        q_at_grid_min_engine: engine_q,
        grid_min_residual: r.residual.norm,
        grid_min_f64,
        max: st.max as f64,
        mean: st.mean().unwrap_or(0.0),
        valid: st.valid,
        not_converged: counts.not_converged,
        outside_limits: counts.outside_limits,
        singular: counts.singular + (counts.valid - st.valid),
        cells_within_1_2_min: st.cells_within_1_2_min,
    })
}

/// The polished minimum (value, configuration, record); where no start polishes (the measure undefined at every
/// one), the grid's minimum in f64 and no record.
fn polished(
    spec: &ManifoldSpec,
    st: &Stat,
    refined: &[f64],
    p: usize,
    m: usize,
    grid_min_f64: f64,
) -> (f64, Vec<f64>, Option<PolishRecord>) {
    let joint = |j: usize| spec.arm.chain.joints[j].name.clone();
    match super::polish::polished_min(spec, st, refined, p, m) {
        Some((best, starts)) => {
            let c = best.certificate;
            let record = PolishRecord {
                starts,
                start_value: best.start_value,
                iterations: best.iterations,
                stationarity: c.stationarity,
                cluster: c.cluster,
                gap: c.gap,
                task_error: c.task_error,
                active_limits: c
                    .active_limits
                    .iter()
                    .map(|a| {
                        format!(
                            "{} {}",
                            joint(a.joint),
                            if a.upper { "upper" } else { "lower" }
                        )
                    })
                    .collect(),
            };
            (best.value, best.q, Some(record))
        }
        None => (grid_min_f64, refined.to_vec(), None),
    }
}

impl ManifoldSummary {
    /// The summary of `job`'s result (with the field files `files`).
    pub fn new(job: &ManifoldJob, result: &ManifoldResult, files: Vec<String>) -> ManifoldSummary {
        let spec = &job.spec;
        let chain = &spec.arm.chain;
        let results = spec
            .points
            .iter()
            .enumerate()
            .map(|(p, pt)| PointSummary {
                at: job.point_names[p].clone(),
                body: pt.body,
                offset: pt.offset,
                measures: MEASURES
                    .iter()
                    .enumerate()
                    .filter_map(|(m, name)| {
                        let st = result.stat(p, m);
                        measure(spec, st, &result.counts, p, m).map(|s| (name.to_string(), s))
                    })
                    .collect(),
            })
            .collect();
        ManifoldSummary {
            forcesweep: env!("CARGO_PKG_VERSION").into(),
            kind: "manifold".into(),
            input: ManifoldInput {
                arm_spec: job.config.arm.clone().unwrap_or_else(|| job.arm_spec.clone()),
                robot: chain.name.clone(),
                tip: chain.tip.clone(),
                joints: chain.joints.iter().map(|j| j.name.clone()).collect(),
                task: spec.arm.task.name().into(),
                target: spec.target,
                target_rotation: spec.target_rot,
                force_dir: spec.force_dir,
                measures_of: if spec.pose() {
                    "the translational 3×3 blocks of J#ᵀ J_Fᵀ and J H⁻¹ J_Fᵀ (J, J# of the 6-row pose task)"
                } else {
                    "J#ᵀ J_Fᵀ and J H⁻¹ J_Fᵀ of the 3-row position task"
                }
                .into(),
            },
            coverage: job.coverage.clone(),
            cells: spec.cells(),
            seeds: spec.seeds.len(),
            samples: spec.samples(),
            shape: super::fields::sample_shape(spec),
            counts: result.counts,
            files,
            results,
        }
    }

    pub fn write(&self, dir: &Path) -> anyhow::Result<()> {
        crate::util::write_atomic(
            &dir.join(FILE),
            serde_json::to_string_pretty(self)?.as_bytes(),
        )
    }

    pub fn read(dir: &Path) -> anyhow::Result<ManifoldSummary> {
        let path = dir.join(FILE);
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("{}: cannot read", path.display()))?;
        serde_json::from_str(&text).with_context(|| format!("{}", path.display()))
    }
}

/// `run.json` of a spatial sweep: where and how it ran, and the coverage it used.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ManifoldRun {
    #[serde(flatten)]
    pub provenance: crate::util::provenance::Provenance,
    /// `gpu` or `cpu`.
    pub engine: String,
    pub device: String,
    pub elapsed_s: f64,
    pub chunk_samples: usize,
    /// Samples per second of the engine (the reductions and writes included).
    pub samples_per_s: f64,
    pub coverage: CoverageRecord,
}

impl ManifoldRun {
    pub fn write(&self, dir: &Path) -> anyhow::Result<()> {
        crate::util::write_atomic(
            &dir.join(crate::sweep::summary::RUN_FILE),
            serde_json::to_string_pretty(self)?.as_bytes(),
        )
    }
}
