//! Running a study resumably: batches of disturbances are written atomically into `DIR.partial/batches/` as they
//! finish; a killed run leaves them there and `--resume` computes only the missing ones, giving the same outputs
//! as an uninterrupted run. When every batch is done the outputs and `run.json` are written and `DIR.partial`
//! becomes `DIR` (an atomic exchange where DIR exists). `DIR.partial` is not removed by an interrupt: it is what
//! `--resume` continues. It holds `shard.txt` until it is published, which tells a complete study waiting to be
//! moved in (finished by `--resume`) from the replaced tree of an interrupted `--overwrite` (removed).

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context};

use super::batch::{run_baseline, run_batches as run_batches_at_once, Exec, SavedTrajectory};
use super::output::write_outputs;
use super::run::{RunRecord, RUN_FILE};
use super::shard::shard_range;
use super::study::Study;
use super::table::Table;
use super::table::{read_rows, rows_csv, Row};
use crate::gpu::Gpu;
use crate::util::provenance::Provenance;
use crate::util::{progress, write_atomic};

/// What a run is asked to do with its output directory.
#[derive(Debug, Clone, Copy, Default)]
pub struct RunMode {
    /// `--resume`: continue (or finish) `DIR.partial`.
    pub resume: bool,
    /// `--overwrite`: replace an existing DIR, or discard an interrupted run.
    pub overwrite: bool,
    /// `--allow-mixed-devices`: resume batches computed on another device.
    pub allow_mixed_devices: bool,
    /// Show progress on stderr.
    pub show: bool,
}

/// The file of a batch's device, beside its rows.
fn device_file(batches: &Path, a: usize, z: usize) -> PathBuf {
    batches.join(format!("{a:09}-{z:09}.device"))
}

/// The devices recorded by the finished batches in `batches` (sorted, each once).
fn batch_devices(batches: &Path) -> anyhow::Result<BTreeSet<String>> {
    let mut out = BTreeSet::new();
    let Ok(entries) = std::fs::read_dir(batches) else {
        return Ok(out);
    };
    for e in entries {
        let p = e?.path();
        if p.extension().is_some_and(|x| x == "device") && p.with_extension("csv").exists() {
            out.insert(std::fs::read_to_string(&p)?.trim().to_string());
        }
    }
    Ok(out)
}

/// Refuses to add rows from `device` to rows computed on `recorded` without `--allow-mixed-devices`.
fn check_devices(
    partial: &Path,
    recorded: &BTreeSet<String>,
    device: &str,
    allow: bool,
) -> anyhow::Result<()> {
    let kind = crate::util::provenance::device_kind(device);
    if let Some(other) = recorded
        .iter()
        .find(|d| crate::util::provenance::device_kind(d) != kind)
    {
        if !allow {
            bail!(
                "--resume: {} was begun on {other}, this run is on {device} (f32 GPU rows and f64 rows would mix); \
                 resume there, or add --allow-mixed-devices",
                partial.display()
            );
        }
    }
    Ok(())
}

/// The state of `DIR.partial` when a run starts.
#[derive(Debug, Clone, Copy, PartialEq)]
enum PartialState {
    /// Batches to compute (none yet, or some).
    Running,
    /// Every output written (and `run.json`), only the move into DIR left: `--resume` finishes it.
    Complete,
}

/// Whether a study partial holds finished batches (a published study, and so the old tree of a replacement,
/// holds none: its batches are folded into its outputs).
fn holds_batches(partial: &Path) -> bool {
    std::fs::read_dir(partial.join("batches"))
        .map(|mut es| es.next().is_some())
        .unwrap_or(false)
}

/// Cleans what interrupted runs left around `out`: `.DIR.partial-PID*` of processes gone, a `shard.txt` in DIR
/// from a kill right after publishing, and a `DIR.partial` without `shard.txt` and without batches — the old tree
/// of an interrupted replacement (a partial holds `shard.txt` until it is published). A partial with finished
/// batches is never removed here, whatever else it lacks.
fn clean_leftovers(out: &Path, partial: &Path) -> anyhow::Result<()> {
    crate::util::atomic::remove_stale_partials(out);
    if out.join(SHARD_FILE).is_file() {
        std::fs::remove_file(out.join(SHARD_FILE))?;
    }
    if partial.is_dir() && !partial.join(SHARD_FILE).exists() && !holds_batches(partial) {
        eprintln!(
            "notice: {}: the replaced study of an interrupted --overwrite; removed",
            partial.display()
        );
        std::fs::remove_dir_all(partial)?;
    }
    Ok(())
}

/// Checks `out` and `partial` against the request, and opens `partial` for the study (its config and shard).
fn open_partial(
    out: &Path,
    partial: &Path,
    cfg_text: &str,
    shard: Option<(usize, usize)>,
    device: &str,
    mode: RunMode,
) -> anyhow::Result<PartialState> {
    crate::util::check_out_dir(out)?;
    // a partial another run holds (in any PID namespace, on any host sharing the locks) is that run's
    if partial.exists() && crate::util::atomic::locked_elsewhere(partial) {
        bail!(
            "{}: another run is writing this study now (it holds the partial's lock); wait for it to end, or \
             write elsewhere",
            partial.display()
        );
    }
    // first what interrupted runs left (it may move an old DIR back), then whether DIR may be written
    clean_leftovers(out, partial)?;
    if out.exists() && !mode.overwrite {
        return Err(crate::util::OutputExists(out.to_path_buf()).into());
    }
    let mut state = PartialState::Running;
    if partial.exists() {
        if !mode.resume {
            if mode.overwrite {
                std::fs::remove_dir_all(partial)?;
            } else {
                bail!(
                    "{}: an interrupted run is there; --resume continues it, --overwrite starts afresh",
                    partial.display()
                );
            }
        } else {
            if !partial.join(SHARD_FILE).exists() {
                bail!(
                    "--resume: {} has finished batches but no {SHARD_FILE}, so which disturbances they hold is \
                     unknown; --overwrite starts afresh",
                    partial.display()
                );
            }
            let old = std::fs::read_to_string(partial.join("config.toml")).unwrap_or_default();
            let old_shard = std::fs::read_to_string(partial.join(SHARD_FILE)).unwrap_or_default();
            if old != cfg_text || old_shard != format!("{shard:?}") {
                bail!(
                    "--resume: {} holds a different study (config or shard); --overwrite starts afresh",
                    partial.display()
                );
            }
            let batches = partial.join("batches");
            if !batches.exists() && partial.join(RUN_FILE).exists() {
                return Ok(PartialState::Complete);
            }
            check_devices(
                partial,
                &batch_devices(&batches)?,
                device,
                mode.allow_mixed_devices,
            )?;
            state = PartialState::Running;
        }
    } else if mode.resume {
        bail!("--resume: nothing to resume at {}", partial.display());
    }
    std::fs::create_dir_all(partial.join("batches"))?;
    write_atomic(&partial.join("config.toml"), cfg_text.as_bytes())?;
    write_atomic(&partial.join(SHARD_FILE), format!("{shard:?}").as_bytes())?;
    Ok(state)
}

/// Runs (or reads back, where a finished batch is on disk) every batch of `range`, recording each batch's
/// device beside its rows. Consecutive missing batches run together, as many as fill the device
/// ([`Exec::disturbances_per_run`]), and are written one file each.
fn run_batches(
    study: &Study,
    batches: &Path,
    range: std::ops::Range<usize>,
    exec: &Exec,
    device: &str,
    show: bool,
) -> anyhow::Result<(Vec<Row>, Vec<SavedTrajectory>)> {
    let b = study.cfg.batch;
    let n = study.table();
    let per = (study.steps() as u64 + 1) * study.variants(0).len() as u64;
    let pb = progress::bar(
        per * (range.end - range.start) as u64,
        "rollouts",
        "steps",
        show,
    );
    let stop_after: Option<usize> = std::env::var("FORCESWEEP_STOP_AFTER_BATCHES")
        .ok()
        .and_then(|v| v.parse().ok());
    let per_run = exec.disturbances_per_run(study).max(b);
    let files = |a: usize| batch_files(batches, a, (a + b).min(range.end));
    let on_disk = |a: usize| {
        let (_, file, tfile) = files(a);
        file.exists() && tfile.exists()
    };
    let starts: Vec<usize> = range.clone().step_by(b).collect();
    let (mut rows, mut saved, mut done, mut i) = (Vec::new(), Vec::new(), 0usize, 0usize);
    while i < starts.len() {
        let a = starts[i];
        if on_disk(a) {
            let (z, file, tfile) = files(a);
            let (r, t) = read_batch(&file, &tfile, n)?;
            rows.extend(r);
            saved.extend(t);
            pb.inc(per * (z - a) as u64);
            i += 1;
            continue;
        }
        let mut group: Vec<Vec<usize>> = Vec::new();
        let mut count = 0;
        while i < starts.len() && !on_disk(starts[i]) && (group.is_empty() || count + b <= per_run)
        {
            let ks: Vec<usize> = (starts[i]..files(starts[i]).0).collect();
            count += ks.len();
            group.push(ks);
            i += 1;
        }
        let firsts: Vec<usize> = group.iter().map(|ks| ks[0]).collect();
        if stop_after == Some(done) {
            return Err(stop(done));
        }
        for (a, (r, t)) in firsts
            .into_iter()
            .zip(run_batches_at_once(study, &group, exec, &pb)?)
        {
            if stop_after == Some(done) {
                return Err(stop(done));
            }
            let (z, file, tfile) = files(a);
            done += 1;
            write_batch(
                &[&device_file(batches, a, z), &tfile, &file],
                device,
                &t,
                &r,
                n,
            )?;
            rows.extend(r);
            saved.extend(t);
        }
    }
    pb.finish_and_clear();
    Ok((rows, saved))
}

/// The end of the batch that starts at `a` and its rows' and trajectories' files.
fn batch_files(batches: &Path, a: usize, z: usize) -> (usize, PathBuf, PathBuf) {
    let stem = batches.join(format!("{a:09}-{z:09}"));
    (
        z,
        stem.with_extension("csv"),
        stem.with_extension("traj.json"),
    )
}

/// The error of the test hook `FORCESWEEP_STOP_AFTER_BATCHES` (it simulates a kill after `done` batches).
fn stop(done: usize) -> anyhow::Error {
    anyhow::anyhow!(
        "stopped after {done} batches (FORCESWEEP_STOP_AFTER_BATCHES, a test hook that simulates a kill)"
    )
}

/// A finished batch read back: its rows and its saved trajectories.
fn read_batch(
    file: &Path,
    tfile: &Path,
    n: Table,
) -> anyhow::Result<(Vec<Row>, Vec<SavedTrajectory>)> {
    let t: Vec<SavedTrajectory> = serde_json::from_str(&std::fs::read_to_string(tfile)?)?;
    Ok((read_rows(file, n)?, t))
}

/// A finished batch's files, `paths` = [device, trajectories, rows], the rows last: a batch counts as done once
/// its rows are on disk, so everything it needs is there before.
fn write_batch(
    paths: &[&Path; 3],
    device: &str,
    saved: &[SavedTrajectory],
    rows: &[Row],
    n: Table,
) -> anyhow::Result<()> {
    write_atomic(paths[0], device.as_bytes())?;
    write_atomic(paths[1], serde_json::to_string(saved)?.as_bytes())?;
    write_atomic(paths[2], rows_csv(rows, n).as_bytes())
}

/// The no-force baseline's rows: read back from `batches/baseline.csv`, or run and written there (every shard
/// runs it, so that each shard's outputs are complete and a merge can check that they agree), with its device.
fn baseline_batch(
    study: &Study,
    batches: &Path,
    exec: &Exec,
    device: &str,
) -> anyhow::Result<Vec<Row>> {
    let file = batches.join("baseline.csv");
    let n = study.table();
    if file.exists() {
        return read_rows(&file, n);
    }
    let rows = run_baseline(study, exec)?;
    write_atomic(&batches.join("baseline.device"), device.as_bytes())?;
    write_atomic(&file, rows_csv(&rows, n).as_bytes())?;
    Ok(rows)
}

/// The marker of an unpublished study inside `DIR.partial` (its shard), removed once the study is in DIR.
const SHARD_FILE: &str = "shard.txt";

/// Moves the complete `partial` into `out` (an atomic exchange where `out` exists) and deletes what it replaced.
fn publish(partial: &Path, out: &Path) -> anyhow::Result<()> {
    let old = crate::util::interrupt::critical(|| -> anyhow::Result<_> {
        let old = crate::util::atomic::replace_dir(partial, out)?;
        // the replaced tree (now at DIR.partial, or beside it) is deleted by an interrupt from here on
        Ok(old.map(|o| {
            let p = crate::util::interrupt::Pending::new(&o);
            (o, p)
        }))
    })?;
    if let Some((o, _pending)) = old {
        std::fs::remove_dir_all(&o)
            .with_context(|| format!("cannot delete the replaced {}", o.display()))?;
    }
    let _ = std::fs::remove_file(out.join(SHARD_FILE));
    Ok(())
}

/// Runs a study into `out`, resumable through `out.partial` (see the module's documentation): `device` names
/// where this run computes. `run.json` is written into the partial before it is published, so DIR appears with
/// all its files at once; a complete partial (a kill just before the move) is finished by `--resume`.
pub fn run_study(
    study: &Study,
    out: &Path,
    gpu: Option<&Gpu>,
    device: &str,
    shard: Option<(usize, usize)>,
    mode: RunMode,
) -> anyhow::Result<RunRecord> {
    let t0 = Instant::now();
    let partial = PathBuf::from(format!("{}.partial", out.display()));
    let cfg_text = toml::to_string(&study.cfg)?;
    let state = open_partial(out, &partial, &cfg_text, shard, device, mode)?;
    // held until this run ends: another run for DIR refuses the partial instead of discarding or mixing it
    let _lock = crate::util::atomic::Lock::try_take(&partial)
        .with_context(|| format!("cannot lock {}", partial.display()))?
        .ok_or_else(|| anyhow::anyhow!("{}: another run took it first", partial.display()))?;
    if state == PartialState::Complete {
        eprintln!(
            "notice: {}: the study is complete; moving it into place",
            partial.display()
        );
        let text = std::fs::read_to_string(partial.join(RUN_FILE))?;
        let run: RunRecord = serde_json::from_str(&text)
            .with_context(|| format!("{}/{RUN_FILE}", partial.display()))?;
        publish(&partial, out)?;
        return Ok(run);
    }
    let batches = partial.join("batches");
    let range = shard_range(study.cfg.rollouts, shard);
    let exec = Exec::new(study, gpu)?;
    let baseline = baseline_batch(study, &batches, &exec, device)?;
    let (mut rows, saved) = run_batches(study, &batches, range, &exec, device, mode.show)?;
    rows.sort_by_key(|r| r.index);
    let devices: Vec<String> = batch_devices(&batches)?.into_iter().collect();
    let mixed = crate::util::provenance::device_kinds(&devices).len() > 1;
    write_outputs(&partial, study, &rows, &baseline, &saved, shard, &devices)?;
    let elapsed = t0.elapsed().as_secs_f64();
    let steps: f64 = rows.len() as f64 * (study.steps() as f64 + 1.0);
    let run = RunRecord {
        provenance: Provenance::now(),
        device: device.to_string(),
        mixed_devices: mixed,
        devices,
        elapsed_s: elapsed,
        rollout_steps: steps,
        steps_per_s: steps / elapsed.max(1e-9),
        resumed: mode.resume,
        shard,
    };
    write_atomic(
        &partial.join(RUN_FILE),
        serde_json::to_string_pretty(&serde_json::to_value(&run)?)?.as_bytes(),
    )?;
    std::fs::remove_dir_all(&batches)?;
    publish(&partial, out)?;
    Ok(run)
}
