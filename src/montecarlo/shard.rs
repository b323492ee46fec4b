//! Splitting a study into shards (disjoint ranges of disturbances, run anywhere) and merging their output
//! directories into the outputs of one unsplit run.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context};

use super::batch::SavedTrajectory;
use super::config::StudyConfig;
use super::output::write_outputs;
use super::run::{RunRecord, RUN_FILE};
use super::study::Study;
use super::table::Table;
use super::table::{read_rows, Row};
use crate::util::provenance::{device_kind, Provenance};
use crate::util::write_atomic;

/// The disturbances of shard i of n (all of them without a shard).
pub fn shard_range(total: usize, shard: Option<(usize, usize)>) -> std::ops::Range<usize> {
    match shard {
        Some((i, n)) => (i * total / n)..((i + 1) * total / n),
        None => 0..total,
    }
}

/// The rows and saved trajectories of shard directories, checked to be shards of the study in `cfg_text`.
fn read_shards(
    dirs: &[PathBuf],
    cfg_text: &str,
    n: Table,
) -> anyhow::Result<(Vec<Row>, Vec<SavedTrajectory>)> {
    let mut rows = Vec::new();
    let mut saved = Vec::new();
    for d in dirs {
        let t = std::fs::read_to_string(d.join("config.toml"))
            .with_context(|| format!("{}: no config.toml", d.display()))?;
        if t != cfg_text {
            bail!(
                "merge: {} is a shard of a different study (config.toml differs)",
                d.display()
            );
        }
        rows.extend(read_rows(&d.join("rollouts.csv"), n)?);
        let tdir = d.join("trajectories");
        if tdir.exists() {
            for e in std::fs::read_dir(&tdir)? {
                let e = e?;
                saved.push((
                    e.file_name().to_string_lossy().into_owned(),
                    std::fs::read_to_string(e.path())?,
                ));
            }
        }
    }
    rows.sort_by_key(|r| r.index);
    saved.sort();
    Ok((rows, saved))
}

/// The no-force baseline of the shards: every shard ran it, and they must agree byte for byte (they do when the
/// shards ran on the same kind of device).
fn read_baseline(dirs: &[PathBuf], n: Table) -> anyhow::Result<Vec<Row>> {
    let text = |d: &PathBuf| {
        std::fs::read(d.join("baseline.csv"))
            .with_context(|| format!("merge: {}: no baseline.csv", d.display()))
    };
    let first = text(&dirs[0])?;
    for d in &dirs[1..] {
        if text(d)? != first {
            bail!(
                "merge: {}: its no-force baseline (baseline.csv) differs from {}'s (shards run on different devices?)",
                d.display(),
                dirs[0].display()
            );
        }
    }
    read_rows(&dirs[0].join("baseline.csv"), n)
}

/// Checks that sorted rows hold every rollout of the study exactly once.
fn check_complete(study: &Study, rows: &[Row]) -> anyhow::Result<()> {
    let ks: Vec<usize> = rows
        .iter()
        .map(|r| r.disturbance)
        .collect::<BTreeSet<_>>()
        .into_iter()
        .collect();
    let expect = study.cfg.rollouts;
    if ks.len() != expect || ks.first() != Some(&0) || ks.last() != Some(&(expect - 1)) {
        bail!(
            "merge: the shards hold {} of the study's {expect} disturbances",
            ks.len()
        );
    }
    if rows.windows(2).any(|w| w[0].index == w[1].index) {
        bail!("merge: some rollouts appear in more than one shard");
    }
    if rows.len() != expect * study.variants(0).len() {
        bail!(
            "merge: {} rollouts, {} expected",
            rows.len(),
            expect * study.variants(0).len()
        );
    }
    Ok(())
}

/// The devices the shards ran on (each shard's `run.json`), sorted, each once; refused when there is more than
/// one, unless `allow`, naming the first shard that differs.
fn shard_devices(dirs: &[PathBuf], allow: bool) -> anyhow::Result<Vec<String>> {
    let mut first: Option<(PathBuf, String)> = None;
    let mut all = BTreeSet::new();
    for d in dirs {
        let path = d.join(RUN_FILE);
        let text = std::fs::read_to_string(&path).with_context(|| {
            format!(
                "merge: {}: no {RUN_FILE} (which device did it run on?)",
                d.display()
            )
        })?;
        let run: RunRecord =
            serde_json::from_str(&text).with_context(|| format!("merge: {}", path.display()))?;
        let devs = if run.devices.is_empty() {
            vec![run.device.clone()]
        } else {
            run.devices.clone()
        };
        for dev in devs {
            match &first {
                None => first = Some((d.clone(), dev.clone())),
                Some((d0, dev0)) if device_kind(dev0) != device_kind(&dev) && !allow => bail!(
                    "merge: {} ran on {dev}, {} on {dev0} (f32 GPU rows and f64 rows differ); add \
                     --allow-mixed-devices to merge them anyway",
                    d.display(),
                    d0.display()
                ),
                _ => {}
            }
            all.insert(dev);
        }
    }
    Ok(all.into_iter().collect())
}

/// Whether `dir` holds a study's outputs (its `config.toml` is a study's): what `merge` takes when the directory
/// is not a sweep's shard.
pub fn is_study_dir(dir: &Path) -> bool {
    std::fs::read_to_string(dir.join("config.toml"))
        .ok()
        .is_some_and(|t| toml::from_str::<StudyConfig>(&t).is_ok())
}

/// Combines shard directories into the outputs of one unsplit run, with a `run.json` (who merged, when, the
/// shards' devices and summed time). Shards from different devices are refused unless `allow_mixed_devices`,
/// and then `run.json` and `summary.json` say so.
pub fn merge(
    dirs: &[PathBuf],
    out: &Path,
    overwrite: bool,
    allow_mixed_devices: bool,
) -> anyhow::Result<()> {
    if dirs.is_empty() {
        bail!("merge: give the shard directories");
    }
    crate::util::check_out_dir(out)?;
    let cfg_text = std::fs::read_to_string(dirs[0].join("config.toml"))
        .with_context(|| format!("{}: no config.toml", dirs[0].display()))?;
    let cfg: StudyConfig =
        toml::from_str(&cfg_text).with_context(|| format!("{}/config.toml", dirs[0].display()))?;
    // a file arm is the arm.toml beside the shard's config
    let study = Study::new(cfg.beside(&dirs[0]))?;
    let (rows, saved) = read_shards(dirs, &cfg_text, study.table())?;
    check_complete(&study, &rows)?;
    let baseline = read_baseline(dirs, study.table())?;
    let devices = shard_devices(dirs, allow_mixed_devices)?;
    let dir = crate::util::AtomicDir::create(out, overwrite)?;
    write_outputs(dir.path(), &study, &rows, &baseline, &saved, None, &devices)?;
    let runs: Vec<RunRecord> = dirs
        .iter()
        .map(|d| {
            Ok(serde_json::from_str(&std::fs::read_to_string(
                d.join(RUN_FILE),
            )?)?)
        })
        .collect::<anyhow::Result<_>>()?;
    let (elapsed, steps) = runs.iter().fold((0.0, 0.0), |(e, s), r| {
        (e + r.elapsed_s, s + r.rollout_steps)
    });
    let run = RunRecord {
        provenance: Provenance::now(),
        device: devices.join("; "),
        mixed_devices: crate::util::provenance::device_kinds(&devices).len() > 1,
        devices,
        elapsed_s: elapsed,
        rollout_steps: steps,
        steps_per_s: steps / f64::max(elapsed, 1e-9),
        resumed: false,
        shard: None,
    };
    write_atomic(
        &dir.path().join(RUN_FILE),
        serde_json::to_string_pretty(&serde_json::to_value(&run)?)?.as_bytes(),
    )?;
    dir.commit()?;
    Ok(())
}
