//! Monte Carlo force studies: thousands of disturbed rollouts, each disturbance run **paired** without and with
//! optimisation of s (and per inverse if asked), on the GPU ([`crate::gpu::rollout`]) or on the f64 path
//! ([`crate::sim`], rayon across rollouts).
//!
//! **Determinism.** Disturbance k is drawn from its own ChaCha8 stream (seed, stream k), in a fixed order (free
//! joints — redrawn until the target is reachable — branch, link, position, magnitude, direction, onset,
//! duration), so it does not depend on the batch size, on resuming, or on how a study is split into shards.
//! Rollout index = (k · strategies + i) · 2 + optimised ([`strategy`]: each disturbance runs once per strategy;
//! the no-force baseline, disturbance 0 with F₀ = 0, once more, into `baseline.csv`).
//!
//! **Faults.** A diverging rollout is flagged (time and reason) and the rest of its batch goes on. Batches of
//! disturbances are written atomically into `DIR.partial/batches/` as they finish; a killed run leaves them
//! there and `--resume` computes only the missing ones, giving the same outputs as an uninterrupted run.
//!
//! Modules, one concern each: [`config`] (the study file and its distributions), [`study`] (the resolved study
//! and its disturbances), [`disturbance`] (what a study draws and holds per arm family), [`table`] (the rows and their one column table), [`batch`] (running a batch on the
//! GPU or the f64 path), [`chain_batch`] (a URDF arm's batch on the GPU), [`outcome`] (a GPU rollout's row, saved trajectories' text), [`summary`](mod@summary) (quantiles, pairs, the ratio's histogram and map, `summary.json`),
//! [`strategy`] (the strategies compared), [`spatial`] (studies of URDF arms: their draws and simulations), [`output`] (the output directory and the figures), [`resume`]
//! (resumable runs), [`run`] (`run.json`), [`mod@report`] (a run from the command line and its report) and [`shard`]
//! (shards and merging them).

pub mod batch;
pub mod chain_batch;
pub mod config;
pub mod disturbance;
pub mod family;
pub mod outcome;
pub mod output;
pub mod report;
pub mod resume;
pub mod run;
pub mod shard;
pub mod spatial;
pub mod strategy;
pub mod study;
pub mod summary;
pub mod table;

pub use batch::{run_baseline, run_batch, run_batches, Exec, RolloutEngine, SavedTrajectory, F64};
pub use config::{
    BranchChoice, Cone, Dist, ForceDist, InitialDist, QFree, StudyConfig, StudyTrajectory,
};
pub use output::{figures, write_outputs};
pub use report::{report, run_and_report, RunMode, RunRecord};
pub use resume::run_study;
pub use shard::{is_study_dir, merge, shard_range};
pub use strategy::{Strategy, StrategySpec};
pub use study::{
    strategies, Disturbance, ForcePoint, Rollout, Segment, SpatialStudyArm, Study, StudyArm,
};
pub use summary::{pairs, quantiles, summary, RatioHistogram, StudySummary, RATIO_BINS};
pub use table::{column_values, columns, read_rows, rows_csv, rows_npy, Column, Row, Table};
