//! Sweeps split into shards and merged: shard i of n is the i-th of n contiguous ranges of the grid's cells (flat
//! C order, any dimension, both branches and every force point). A shard's directory holds `shard.json`
//! ([`SweepShard`]: which sweep, which cells, the partial statistics), `candidates.npy` (the candidate values of
//! `cells_within_1_2_min`, every statistic's in turn) and its fields as flat `.npy` files. Merging the shards gives
//! exactly the outputs of one unsplit run: minima with their ties (the earlier shard holds the smaller index),
//! counts, the mean from exact sums, the ≤ 1.2·min counts from the candidates against the global minimum.

use std::ops::Range;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use serde::{Deserialize, Serialize};

use super::reduce::{finish_within, new_stats, Stat, StatPartial};
use super::{SweepConfig, SweepResult};

/// The file naming a shard.
pub const FILE: &str = "shard.json";
/// The candidate values of every statistic, concatenated in the order of [`SweepShard::stats`].
pub const CANDIDATES: &str = "candidates.npy";

/// Shard `index` of `count`, as `--shard I/N` gives it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    /// The cells of this shard out of `total`.
    pub fn cells(&self, total: u64) -> Range<u64> {
        let (i, n) = (self.index as u128, self.count as u128);
        let at = |k: u128| (k * total as u128 / n) as u64;
        at(i)..at(i + 1)
    }
}

/// `shard.json`: the partial result of one shard.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepShard {
    pub forcesweep: String,
    /// The sweep (resolved; without `out`), which every shard of it shares.
    pub config: SweepConfig,
    pub shard: Shard,
    /// The shard's cells, `[start, end)` of `total_cells`.
    pub cells: [u64; 2],
    pub total_cells: u64,
    /// The device, in words: shards of one sweep must share it (f32 results differ between devices).
    pub device: String,
    /// The field files, flat, of the shard's cells.
    pub files: Vec<String>,
    /// One partial statistic per (point, branch, measure), in the order of [`SweepResult::stat`].
    pub stats: Vec<StatPartial>,
}

impl SweepShard {
    pub fn read(dir: &Path) -> anyhow::Result<SweepShard> {
        let path = dir.join(FILE);
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("{}: not a sweep shard (no {FILE})", dir.display()))?;
        serde_json::from_str(&text).with_context(|| format!("{}", path.display()))
    }

    /// Whether `dir` holds a sweep shard.
    pub fn is_shard(dir: &Path) -> bool {
        dir.join(FILE).is_file()
    }
}

/// The shards of one sweep, checked and put in order.
pub struct Shards {
    pub dirs: Vec<PathBuf>,
    pub shards: Vec<SweepShard>,
}

/// Checks that `dirs` hold every shard of one sweep once (same sweep, version and device — another device only
/// with `allow_mixed_devices`; no overlap, no gap), naming the directory at fault; returns them in shard order.
pub fn check_shards(dirs: &[PathBuf], allow_mixed_devices: bool) -> anyhow::Result<Shards> {
    let mut all: Vec<(PathBuf, SweepShard)> = Vec::new();
    for d in dirs {
        all.push((d.clone(), SweepShard::read(d)?));
    }
    let (d0, s0) = all
        .first()
        .context("merge: no shard directories given")?
        .clone();
    for (d, s) in &all {
        let differ = |what: &str| -> anyhow::Result<()> {
            bail!(
                "merge: {} is not a shard of the sweep in {} ({what} differs)",
                d.display(),
                d0.display()
            )
        };
        // the engine (`cpu`) is not the sweep: the device check below decides whether shards of two may mix
        let sweep = |c: &SweepConfig| SweepConfig {
            cpu: false,
            ..c.clone()
        };
        if sweep(&s.config) != sweep(&s0.config)
            || s.total_cells != s0.total_cells
            || s.files != s0.files
        {
            differ("the sweep")?;
        }
        if s.shard.count != s0.shard.count {
            differ("the number of shards")?;
        }
        if s.forcesweep != s0.forcesweep {
            differ("forcesweep's version")?;
        }
        let kind = crate::util::provenance::device_kind;
        if kind(&s.device) != kind(&s0.device) && !allow_mixed_devices {
            bail!(
                "merge: {} ran on {}, {} on {} (f32 results differ between devices); add \
                 --allow-mixed-devices to merge them anyway",
                d.display(),
                s.device,
                d0.display(),
                s0.device
            );
        }
    }
    all.sort_by_key(|(_, s)| s.shard.index);
    let n = s0.shard.count;
    for w in all.windows(2) {
        if w[0].1.shard.index == w[1].1.shard.index {
            bail!(
                "merge: {} and {} are both shard {}/{n} (overlap)",
                w[0].0.display(),
                w[1].0.display(),
                w[0].1.shard.index
            );
        }
    }
    for i in 0..n {
        let Some((d, s)) = all.iter().find(|(_, s)| s.shard.index == i) else {
            bail!("merge: shard {i}/{n} is missing (gap)");
        };
        let want = s.shard.cells(s.total_cells);
        if s.cells != [want.start, want.end] {
            bail!(
                "merge: {} holds cells {:?}, shard {i}/{n} is cells {want:?}",
                d.display(),
                s.cells
            );
        }
    }
    let (dirs, shards) = all.into_iter().unzip();
    Ok(Shards { dirs, shards })
}

/// Reads one shard's candidate values.
fn candidates(dir: &Path) -> anyhow::Result<Vec<f32>> {
    let path = dir.join(CANDIDATES);
    let file =
        std::fs::File::open(&path).with_context(|| format!("cannot open {}", path.display()))?;
    npyz::NpyFile::new(std::io::BufReader::new(file))
        .and_then(|f| f.into_vec())
        .with_context(|| format!("reading {}", path.display()))
}

/// The statistics of the whole grid from its shards, `cells_within_1_2_min` included.
pub fn merge_stats(shards: &Shards) -> anyhow::Result<SweepResult> {
    let s0 = &shards.shards[0];
    let points = s0.config.at.len();
    let mut stats: Vec<Stat> = new_stats(points);
    if s0.stats.len() != stats.len() {
        bail!(
            "merge: {}: {} statistics for {points} force points",
            FILE,
            s0.stats.len()
        );
    }
    for (dir, s) in shards.dirs.iter().zip(&shards.shards) {
        let cands = candidates(dir)?;
        let mut at = 0usize;
        for (st, p) in stats.iter_mut().zip(&s.stats) {
            let Some(k) = p.candidates else {
                bail!(
                    "merge: {}: the candidate values for cells ≤ 1.2·min exceeded the memory budget in this shard \
                     and were dropped; split the sweep into more shards",
                    dir.display()
                );
            };
            let slice = cands
                .get(at..at + k as usize)
                .with_context(|| format!("{}: fewer candidates than {FILE} says", dir.display()))?;
            st.absorb(p, slice);
            at += k as usize;
        }
    }
    finish_within(&mut stats, None);
    Ok(SweepResult {
        stats,
        points,
        elapsed_s: 0.0,
        passes: 1,
        host_busy_s: 0.0,
        device_s: 0.0,
    })
}
