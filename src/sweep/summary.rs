//! `summary.json` of a sweep, typed once: [`SweepSummary`] is what `forcesweep sweep` writes and what the
//! figures and `forcesweep paper` read back ([`SweepSummary::read`]), so a renamed field fails to compile or to
//! parse instead of silently blanking a figure.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::Context;
use serde::{Deserialize, Serialize};

use super::reduce::{Stat, SweepResult};
use crate::cpu::ik::Grid;
use crate::cpu::BodyPoint;
use crate::model::Model;
use crate::spec::{SweepSpec, MEASURES};

/// The file's name in a sweep directory.
pub const FILE: &str = "summary.json";

/// Everything `summary.json` holds: a pure function of the sweep (its input and its results), so that a rerun,
/// a sweep split into shards and merged, or a run on another machine of the same device kind gives the same
/// bytes. Where, when and how fast it ran is in `run.json` ([`SweepRun`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepSummary {
    /// forcesweep's version.
    pub forcesweep: String,
    pub input: SweepInput,
    pub cells: usize,
    /// Cells × 2 branches.
    pub configurations: usize,
    /// The field files written (names in the directory).
    pub files: Vec<String>,
    /// One entry per force point.
    pub results: Vec<PointJson>,
    /// The devices of a merge of shards computed on more than one (`merge --allow-mixed-devices`; f32 results
    /// differ between devices); absent otherwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mixed_devices: Option<Vec<String>>,
}

/// `run.json` of a sweep: where and how it ran.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepRun {
    /// forcesweep's version and commit, the date (UTC) and the command line of the run (of the merge, for
    /// merged shards).
    #[serde(flatten)]
    pub provenance: crate::util::provenance::Provenance,
    /// `gpu` or `cpu`.
    pub engine: String,
    /// The device, in words.
    pub device: String,
    /// Wall time (for merged shards, the sum of the shards').
    pub elapsed_s: f64,
    pub chunk_cells: usize,
    /// 1, or 2 when `cells_within_1_2_min` needed a counting pass.
    pub passes: usize,
    /// The number of shards the sweep was merged from (absent for an unsplit run).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shards: Option<usize>,
    /// The shards' devices, where a merge allowed more than one (`--allow-mixed-devices`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mixed_devices: Option<Vec<String>>,
}

/// The file names in a sweep directory.
pub const RUN_FILE: &str = "run.json";

impl SweepRun {
    pub fn read(dir: &Path) -> anyhow::Result<SweepRun> {
        let path = dir.join(RUN_FILE);
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("{}: not a sweep output (no {RUN_FILE})", dir.display()))?;
        serde_json::from_str(&text).with_context(|| format!("{}", path.display()))
    }

    pub fn write(&self, dir: &Path) -> anyhow::Result<()> {
        crate::util::write_atomic(
            &dir.join(RUN_FILE),
            serde_json::to_string_pretty(self)?.as_bytes(),
        )
    }
}

/// The input of a sweep as recorded.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepInput {
    /// `--arm` as given.
    pub arm_spec: String,
    pub arm: Model,
    pub target: [f64; 2],
    pub grid: Grid,
    pub shape: Vec<usize>,
    pub force_dir: [f64; 2],
    /// Always `ij` (numpy's meshgrid indexing of the fields).
    pub indexing: String,
}

/// One statistic (`null` where no cell of 𝒜 has a finite value).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StatJson {
    pub min: Option<f64>,
    /// Grid multi-index of the minimum (ties: the smallest flat index).
    pub argmin: Option<Vec<usize>>,
    /// All n joints at the minimum.
    pub q_at_min: Option<Vec<f64>>,
    pub max: Option<f64>,
    pub mean: Option<f64>,
    pub valid_cells: u64,
    /// Cells of 𝒜 where the value is +∞ (J singular in f32).
    pub nonfinite_cells: u64,
    pub cells_within_1_2_min: u64,
}

impl StatJson {
    pub fn new(st: &Stat, grid: &Grid) -> StatJson {
        let has = st.argmin.is_some();
        StatJson {
            min: has.then_some(st.min as f64),
            argmin: st.argmin.map(|a| grid.unravel(a as usize)),
            q_at_min: has.then(|| st.q_at_min.clone()),
            max: has.then_some(st.max as f64),
            mean: has.then(|| st.mean()),
            valid_cells: st.valid,
            nonfinite_cells: st.nonfinite,
            cells_within_1_2_min: st.within_1_2_min().unwrap_or(0),
        }
    }
}

/// The results of one force point: per branch, per measure (keys of [`MEASURES`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PointJson {
    pub index: usize,
    /// Link from 1, as on the command line.
    pub link: usize,
    pub dist: f64,
    pub plus: BTreeMap<String, StatJson>,
    pub minus: BTreeMap<String, StatJson>,
}

impl PointJson {
    /// The statistic of `measure` on `branch` (`plus` or `minus`).
    pub fn stat(&self, branch: &str, measure: &str) -> anyhow::Result<&StatJson> {
        let map = match branch {
            "plus" => &self.plus,
            "minus" => &self.minus,
            other => anyhow::bail!("summary.json: no branch {other:?} (plus, minus)"),
        };
        map.get(measure).with_context(|| {
            format!(
                "summary.json: results[{}].{branch} has no {measure:?}",
                self.index
            )
        })
    }

    /// The force point (link from 0, as the library counts).
    pub fn point(&self) -> BodyPoint {
        BodyPoint {
            link: self.link - 1,
            dist: self.dist,
        }
    }
}

/// Per-point results of a sweep in the form of `summary.json`.
pub fn results_json(spec: &SweepSpec, res: &SweepResult) -> Vec<PointJson> {
    spec.points
        .iter()
        .enumerate()
        .map(|(k, pt)| {
            let branch = |b: usize| {
                MEASURES
                    .iter()
                    .enumerate()
                    .map(|(m, name)| {
                        (
                            name.to_string(),
                            StatJson::new(res.stat(k, b, m), &spec.grid),
                        )
                    })
                    .collect()
            };
            PointJson {
                index: k,
                link: pt.link + 1,
                dist: pt.dist,
                plus: branch(0),
                minus: branch(1),
            }
        })
        .collect()
}

impl SweepSummary {
    /// Reads `summary.json` of the sweep directory `dir`.
    pub fn read(dir: &Path) -> anyhow::Result<SweepSummary> {
        let path = dir.join(FILE);
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("{}: not a sweep output (no {FILE})", dir.display()))?;
        let kind = serde_json::from_str::<serde_json::Value>(&text)
            .ok()
            .and_then(|v| v.get("kind").and_then(|k| k.as_str().map(String::from)));
        if kind.as_deref() == Some("manifold") {
            anyhow::bail!(
                "{}: a URDF arm's sweep over its self-motion manifold (planar sweeps only here; its pictures come \
                 with `sweep --png`)",
                dir.display()
            );
        }
        serde_json::from_str(&text).with_context(|| format!("{}", path.display()))
    }

    /// Writes `summary.json` into `dir` (atomically).
    pub fn write(&self, dir: &Path) -> anyhow::Result<()> {
        // a statistic is null only where no cell of 𝒜 has a finite value (documented); any other null would be
        // a NaN or an infinity that serde_json wrote as null
        let value = serde_json::to_value(self)?;
        if let Some(path) = crate::util::json::first_null(&value, &NULLABLE) {
            anyhow::bail!("summary.json: {path} is not a finite number");
        }
        crate::util::write_atomic(
            &dir.join(FILE),
            serde_json::to_string_pretty(self)?.as_bytes(),
        )
    }
}

/// The keys of `summary.json` that are null where no cell of 𝒜 has a finite value.
const NULLABLE: [&str; 5] = ["min", "argmin", "q_at_min", "max", "mean"];
