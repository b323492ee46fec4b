//! `summary.json` of a spatial sweep, typed once ([`ManifoldSummary`]): the input, the coverage, the counts per
//! status and, per force point and measure, the statistics with the minimum's configuration refined in f64
//! ([`crate::cpu::manifold::refine`]: the free joints fixed, the solved ones to ‖e‖ ≤ 10⁻¹⁰) beside the engine's.
//! A pure function of the sweep; `run.json` ([`ManifoldRun`]) says where and how it ran.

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

/// One statistic over the samples in 𝒜.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MeasureSummary {
    /// The engine's least value (f32).
    pub min: f64,
    /// The flat sample index of the minimum (ties: the smallest), and its cell (grid multi-index) and seed.
    pub argmin: u64,
    pub argmin_cell: Vec<usize>,
    pub argmin_seed: usize,
    /// All n joints at the minimum, refined in f64 (the free joints as the grid has them).
    pub q_at_min: Vec<f64>,
    /// The engine's q at the minimum (f32), before the refinement.
    pub q_at_min_engine: Vec<f64>,
    /// ‖e‖ at the refined q (≤ 10⁻¹⁰ where the refinement converged).
    pub refined_residual: f64,
    /// The measure at the refined q, in f64.
    pub min_refined: f64,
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
    let min_refined = match &r.values {
        Ok(v) => v[p][m],
        Err(_) => f64::INFINITY,
    };
    let (cell, seed) = spec.cell_seed(i);
    Some(MeasureSummary {
        min: st.min as f64,
        argmin: i,
        argmin_cell: spec.unravel(cell),
        argmin_seed: seed,
        q_at_min: r.q.clone(),
        q_at_min_engine: engine_q,
        refined_residual: r.residual.norm,
        min_refined,
        max: st.max as f64,
        mean: st.mean().unwrap_or(0.0),
        valid: st.valid,
        not_converged: counts.not_converged,
        outside_limits: counts.outside_limits,
        singular: counts.singular + (counts.valid - st.valid),
        cells_within_1_2_min: st.cells_within_1_2_min,
    })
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
