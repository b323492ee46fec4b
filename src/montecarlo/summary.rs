//! Reductions of a study's rows: quantiles, the (without, with) pairs of each disturbance, the improvement ratio
//! max ‖e‖ with / without and its histogram (computed once, here, for `summary.json` and for the figure), its
//! median over force direction × position along the arm, and `summary.json` itself ([`StudySummary`], one
//! struct to write and to read it). All of it is a pure function of the config and the rows, so a merged study
//! equals an unsplit one.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use anyhow::Context;
use serde::{Deserialize, Serialize};

use super::config::StudyConfig;
use super::table::{columns, Row};
use crate::model::Model;

/// Quantiles (0, 5, 25, 50, 75, 95, 100 %) of the finite values.
pub fn quantiles(values: &[f64]) -> BTreeMap<String, f64> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    let mut out = BTreeMap::new();
    if v.is_empty() {
        return out;
    }
    for (name, q) in [
        ("p00", 0.0),
        ("p05", 0.05),
        ("p25", 0.25),
        ("p50", 0.5),
        ("p75", 0.75),
        ("p95", 0.95),
        ("p100", 1.0),
    ] {
        let x = q * (v.len() - 1) as f64;
        let (i, f) = (x.floor() as usize, x.fract());
        let val = if i + 1 < v.len() {
            v[i] * (1.0 - f) + v[i + 1] * f
        } else {
            v[i]
        };
        out.insert(name.to_string(), val);
    }
    out
}

/// The upper median (the middle value of the sorted values, NaN for none).
pub fn upper_median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The pairs of one strategy: (without, with) rows of each disturbance.
pub fn pairs<'a>(rows: &'a [Row], strategy: &str) -> Vec<(&'a Row, &'a Row)> {
    let mut by: BTreeMap<usize, (Option<&Row>, Option<&Row>)> = BTreeMap::new();
    for r in rows.iter().filter(|r| r.strategy == strategy) {
        let e = by.entry(r.disturbance).or_default();
        if r.optimised {
            e.1 = Some(r);
        } else {
            e.0 = Some(r);
        }
    }
    by.into_values()
        .filter_map(|(a, b)| Some((a?, b?)))
        .collect()
}

/// The pairs of one strategy where neither run diverged, with their improvement ratio (max ‖e‖ with / without)
/// and the row without optimisation (it holds the disturbance).
pub fn finished_ratios<'a>(rows: &'a [Row], strategy: &str) -> Vec<(f64, &'a Row)> {
    pairs(rows, strategy)
        .into_iter()
        .filter(|(a, b)| !a.diverged && !b.diverged)
        .map(|(a, b)| (b.max_e / a.max_e, a))
        .collect()
}

/// Edges of the histogram of log10(max ‖e‖ with / without).
pub const RATIO_BINS: (f64, f64, usize) = (-1.0, 1.0, 40);

/// The histogram of log10 of the improvement ratio over [`RATIO_BINS`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RatioHistogram {
    pub lo: f64,
    pub hi: f64,
    pub bins: usize,
    pub counts: Vec<u64>,
    /// Values below `lo` and from `hi` on (not in `counts`).
    pub below: u64,
    pub above: u64,
}

impl RatioHistogram {
    pub fn of(ratios: &[f64]) -> RatioHistogram {
        let (lo, hi, nb) = RATIO_BINS;
        let mut counts = vec![0u64; nb];
        let (mut below, mut above) = (0u64, 0u64);
        for r in ratios {
            let x = r.log10();
            if x < lo {
                below += 1;
            } else if x >= hi {
                above += 1;
            } else {
                counts[((x - lo) / (hi - lo) * nb as f64) as usize] += 1;
            }
        }
        RatioHistogram {
            lo,
            hi,
            bins: nb,
            counts,
            below,
            above,
        }
    }

    /// The counts with the values below the range in the first bin and those above it in the last (as drawn).
    pub fn clamped_counts(&self) -> Vec<u64> {
        let mut c = self.counts.clone();
        if let Some(first) = c.first_mut() {
            *first += self.below;
        }
        if let Some(last) = c.last_mut() {
            *last += self.above;
        }
        c
    }
}

/// Bins of the map of the ratio: force direction (24 × 15°) × position of A_F along the arm (16 bins).
pub const MAP_BINS: (usize, usize) = (24, 16);

/// The median log10 ratio in each bin of [`MAP_BINS`] (NaN where a bin has no samples), direction-major.
pub fn ratio_map(ratios: &[(f64, &Row)], model: &Model) -> Vec<f32> {
    let (ni, nj) = MAP_BINS;
    let reach = model.reach();
    let mut bins: Vec<Vec<f64>> = vec![Vec::new(); ni * nj];
    for (r, row) in ratios {
        let i = ((row.direction_deg.rem_euclid(360.0) / 360.0 * ni as f64) as usize).min(ni - 1);
        let j = ((row.arc(model) / reach * nj as f64) as usize).min(nj - 1);
        bins[i * nj + j].push(r.log10());
    }
    medians(bins)
}

/// Bins of a spatial study's map over the force's elevation (15° each, −90° to 90°); its other axis is the link.
pub const SPATIAL_ELEVATION_BINS: usize = 12;

/// The median log10 ratio in each bin of elevation × link of a spatial study (NaN where a bin has no samples),
/// elevation-major.
pub fn spatial_ratio_map(ratios: &[(f64, &Row)], n: usize) -> Vec<f32> {
    let ni = SPATIAL_ELEVATION_BINS;
    let mut bins: Vec<Vec<f64>> = vec![Vec::new(); ni * n];
    for (r, row) in ratios {
        let i = (((row.elevation_deg + 90.0) / 180.0 * ni as f64) as usize).min(ni - 1);
        let j = (row.link - 1).min(n - 1);
        bins[i * n + j].push(r.log10());
    }
    medians(bins)
}

/// The upper median of every bin (NaN where a bin is empty).
fn medians(bins: Vec<Vec<f64>>) -> Vec<f32> {
    bins.into_iter()
        .map(|b| {
            if b.is_empty() {
                f32::NAN
            } else {
                upper_median(b) as f32
            }
        })
        .collect()
}

/// `summary.json` of a study. The file's keys are sorted (it is written through a `serde_json::Value`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StudySummary {
    pub forcesweep: String,
    pub input: StudyConfig,
    pub disturbances: usize,
    pub rollouts: usize,
    pub diverged: usize,
    pub columns: Vec<String>,
    /// Per strategy, by its name (a study of `inverses` names each by its inverse).
    pub by_inverse: BTreeMap<String, InverseSummary>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shard: Option<ShardInfo>,
    /// The devices, where the study's rows came from more than one (`--allow-mixed-devices`: f32 GPU rows and
    /// f64 rows differ); absent otherwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mixed_devices: Option<Vec<String>>,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ShardInfo {
    pub index: usize,
    pub count: usize,
}

/// The runs of one strategy.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InverseSummary {
    pub without: SideSummary,
    pub with: SideSummary,
    pub pairs: usize,
    pub pairs_finished: usize,
    pub improvement_ratio_max_e: RatioSummary,
    /// The fraction of finished pairs where optimisation made max ‖e‖ larger (null: none finished).
    pub fraction_worse: Option<f64>,
    /// s at the end with optimisation minus without, over the finished pairs.
    #[serde(default)]
    pub s_change: SChangeSummary,
    /// The fraction of finished pairs where optimisation lowered s at the end (null: none finished).
    #[serde(default)]
    pub s_lowered_fraction: Option<f64>,
    /// The no-force baseline ([`crate::montecarlo::Study::baseline`]): what the optimisation alone leaks into the
    /// task.
    #[serde(default)]
    pub baseline: BaselineSummary,
}

/// The runs of one strategy without or with optimisation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SideSummary {
    pub rollouts: usize,
    pub diverged: usize,
    /// Quantiles of max ‖e‖, of the final ‖e‖ and of the final s of the runs that finished.
    pub max_e: BTreeMap<String, f64>,
    pub final_e: BTreeMap<String, f64>,
    #[serde(default)]
    pub final_s: BTreeMap<String, f64>,
}

/// The change of s at the end that optimisation makes, per disturbance.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct SChangeSummary {
    pub definition: String,
    pub quantiles: BTreeMap<String, f64>,
}

/// The baseline pair of one strategy (a run absent where the study is not paired).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct BaselineSummary {
    pub definition: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub without: Option<BaselineRun>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub with: Option<BaselineRun>,
}

/// One baseline run: its max and final ‖e‖ (m) and final s (absent where it diverged).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BaselineRun {
    pub diverged: bool,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_e: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub final_e: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub final_s: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RatioSummary {
    pub definition: String,
    pub quantiles: BTreeMap<String, f64>,
    pub histogram_log10: RatioHistogram,
}

const RATIO_DEFINITION: &str =
    "max ‖e‖ with optimisation / max ‖e‖ without, per disturbance (< 1: optimisation helped)";
const S_CHANGE_DEFINITION: &str =
    "s at the end with optimisation − s at the end without, per disturbance (< 0: optimisation lowered s)";
const BASELINE_DEFINITION: &str =
    "disturbance 0 with F₀ = 0, without and with optimisation: the error the optimisation alone leaks into the task";

fn side(rows: &[Row], strategy: &str, optimised: bool) -> SideSummary {
    let rs: Vec<&Row> = rows
        .iter()
        .filter(|r| r.strategy == strategy && r.optimised == optimised)
        .collect();
    let finished = || rs.iter().filter(|r| !r.diverged);
    SideSummary {
        rollouts: rs.len(),
        diverged: rs.iter().filter(|r| r.diverged).count(),
        max_e: quantiles(&finished().map(|r| r.max_e).collect::<Vec<_>>()),
        final_e: quantiles(&finished().map(|r| r.final_e).collect::<Vec<_>>()),
        final_s: quantiles(&finished().map(|r| r.s_at[3]).collect::<Vec<_>>()),
    }
}

fn baseline_run(r: &Row) -> BaselineRun {
    let finite = |v: f64| (!r.diverged && v.is_finite()).then_some(v);
    BaselineRun {
        diverged: r.diverged,
        max_e: finite(r.max_e),
        final_e: finite(r.final_e),
        final_s: finite(r.s_at[3]),
    }
}

fn baseline_summary(baseline: &[Row], strategy: &str) -> BaselineSummary {
    let run = |o: bool| {
        baseline
            .iter()
            .find(|r| r.strategy == strategy && r.optimised == o)
            .map(baseline_run)
    };
    BaselineSummary {
        definition: BASELINE_DEFINITION.into(),
        without: run(false),
        with: run(true),
    }
}

fn inverse_summary(rows: &[Row], baseline: &[Row], strategy: &str) -> InverseSummary {
    let ratio: Vec<f64> = finished_ratios(rows, strategy)
        .iter()
        .map(|x| x.0)
        .collect();
    let worse = ratio.iter().filter(|r| **r > 1.0).count();
    let ds: Vec<f64> = pairs(rows, strategy)
        .into_iter()
        .filter(|(a, b)| !a.diverged && !b.diverged)
        .map(|(a, b)| b.s_at[3] - a.s_at[3])
        .collect();
    let lowered = ds.iter().filter(|d| **d < 0.0).count();
    InverseSummary {
        without: side(rows, strategy, false),
        with: side(rows, strategy, true),
        pairs: pairs(rows, strategy).len(),
        pairs_finished: ratio.len(),
        improvement_ratio_max_e: RatioSummary {
            definition: RATIO_DEFINITION.into(),
            quantiles: quantiles(&ratio),
            histogram_log10: RatioHistogram::of(&ratio),
        },
        fraction_worse: (!ratio.is_empty()).then(|| worse as f64 / ratio.len() as f64),
        s_change: SChangeSummary {
            definition: S_CHANGE_DEFINITION.into(),
            quantiles: quantiles(&ds),
        },
        s_lowered_fraction: (!ds.is_empty()).then(|| lowered as f64 / ds.len() as f64),
        baseline: baseline_summary(baseline, strategy),
    }
}

/// The summary of a study's rows (of one shard, or of all) and of its no-force baseline's rows.
pub fn summary(
    cfg: &StudyConfig,
    rows: &[Row],
    baseline: &[Row],
    shard: Option<(usize, usize)>,
) -> StudySummary {
    StudySummary {
        forcesweep: env!("CARGO_PKG_VERSION").into(),
        input: cfg.clone(),
        disturbances: rows
            .iter()
            .map(|r| r.disturbance)
            .collect::<BTreeSet<_>>()
            .len(),
        rollouts: rows.len(),
        diverged: rows.iter().filter(|r| r.diverged).count(),
        columns: columns(super::table::Table {
            n: rows.first().map_or(0, |r| r.q0.len()),
            spatial: cfg.is_spatial(),
        }),
        by_inverse: super::study::strategies(cfg)
            .iter()
            .map(|st| (st.name.clone(), inverse_summary(rows, baseline, &st.name)))
            .collect(),
        shard: shard.map(|(index, count)| ShardInfo { index, count }),
        mixed_devices: None,
    }
}

impl StudySummary {
    /// The text of `summary.json`.
    pub fn to_json(&self) -> anyhow::Result<String> {
        Ok(serde_json::to_string_pretty(&serde_json::to_value(self)?)?)
    }

    /// Reads `dir/summary.json`.
    pub fn read(dir: &Path) -> anyhow::Result<StudySummary> {
        let path = dir.join("summary.json");
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        serde_json::from_str(&text).with_context(|| format!("{}", path.display()))
    }
}
