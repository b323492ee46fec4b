//! A sweep's output directory: runs a [`SweepJob`] through the sweep driver with the chosen engine and writes its
//! files — the `.npy` fields, `summary.json` ([`SweepSummary`], a pure function of the sweep), `run.json`
//! ([`SweepRun`]: where and how it ran), `config.toml` (the run, repeatable with `--config`) and `arm.toml`.
//! A shard of a sweep ([`shard_to_dir`]) writes its part (see [`crate::sweep::shard`]), and [`merge_to_dir`] joins
//! the parts into exactly the directory of one unsplit run.

use std::io::{BufReader, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use npyz::WriterBuilder;

use crate::gpu::Gpu;
use crate::store::sweep_figures::{draw_sweep_dir, RenderOptions};
use crate::sweep::budget::SweepSize;
use crate::sweep::shard::{check_shards, merge_stats, Shard, SweepShard, CANDIDATES};
use crate::sweep::summary::SweepInput;
use crate::sweep::{
    reduce_cells, results_json, ChunkSink, NpyFields, SweepConfig, SweepJob, SweepResult, SweepRun,
    SweepSummary, CANDIDATE_BUDGET,
};
use crate::util::{write_atomic, AtomicDir};

/// Pictures drawn beside a sweep's fields (`sweep --png`).
#[derive(Debug, Clone)]
pub struct Png {
    pub opts: RenderOptions,
}

/// `forcesweep sweep`: runs `job` into its output directory, atomically (replacing an existing one only with
/// `overwrite`), with the PNGs of its fields if asked, and reports the run in one line on stderr.
pub fn sweep_to_dir(
    job: &SweepJob,
    gpu: Option<&Gpu>,
    overwrite: bool,
    png: Option<&Png>,
) -> anyhow::Result<()> {
    crate::gpu::check_gpu_arm(gpu, job.spec.model.n(), &job.arm_spec)?;
    job.check_output(&job.out)?;
    let dir = AtomicDir::create(&job.out, overwrite)?;
    let (result, device, (bytes, write_s)) = write_sweep(job, gpu, dir.path(), true)?;
    if result.stats.iter().all(|s| s.valid == 0) {
        let t = job.spec.target;
        bail!(
            "--target {},{}: no cell of the grid lies in the redundant space 𝒜 (the last two joints reach the \
             target from none of the {} cells; try another --range or a finer --grid)",
            t.x,
            t.y,
            job.spec.cells()
        );
    }
    match png {
        Some(_) if job.spec.grid.axes.len() < 2 => eprintln!(
            "notice: --png: heatmaps need two free joints; the {}-link arm's sweep is one-dimensional, no PNGs drawn",
            job.spec.model.n()
        ),
        Some(p) => {
            draw_sweep_dir(dir.path(), dir.path(), gpu, &p.opts)?;
        }
        None => {}
    }
    let out = dir.commit()?;
    // the field files' rate: their bytes over the time in their writes (into the page cache, not synced)
    let fields = match bytes {
        0 => String::new(),
        _ => format!(
            ", fields {:.0} MB at {:.0} MB/s",
            bytes as f64 / 1e6,
            bytes as f64 / 1e6 / write_s.max(1e-9)
        ),
    };
    eprintln!(
        "sweep: {} cells × 2 branches × {} point(s) in {:.2} s on {device}{fields} → {}",
        job.spec.cells(),
        job.spec.points.len(),
        result.elapsed_s,
        out.display()
    );
    Ok(())
}

/// The names of the files in `writers`.
fn file_names(writers: &NpyFields) -> Vec<String> {
    writers
        .files
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect()
}

/// `summary.json` of `job` with its field files and result.
fn summary(job: &SweepJob, files: Vec<String>, result: &SweepResult) -> SweepSummary {
    let spec = &job.spec;
    SweepSummary {
        forcesweep: env!("CARGO_PKG_VERSION").into(),
        input: SweepInput {
            // as config.toml names it: a file arm is the arm.toml beside it
            arm_spec: job
                .config
                .arm
                .clone()
                .unwrap_or_else(|| job.arm_spec.clone()),
            arm: spec.model.clone(),
            target: [spec.target.x, spec.target.y],
            grid: spec.grid.clone(),
            shape: spec.grid.shape(),
            force_dir: [spec.force_dir.x, spec.force_dir.y],
            indexing: "ij".into(),
        },
        cells: spec.cells(),
        configurations: 2 * spec.cells(),
        files,
        results: results_json(spec, result),
        mixed_devices: None,
    }
}

/// `run.json` of a run on `gpu` (or the f64 reference) that took `elapsed_s`.
fn run_record(gpu: Option<&Gpu>, elapsed_s: f64, chunk_cells: usize, passes: usize) -> SweepRun {
    SweepRun {
        provenance: crate::util::provenance::Provenance::now(),
        engine: if gpu.is_some() { "gpu" } else { "cpu" }.into(),
        device: super::device(gpu),
        elapsed_s,
        chunk_cells,
        passes,
        shards: None,
        mixed_devices: None,
    }
}

/// Writes `config.toml` and `arm.toml` of `job` into `dir`.
fn write_inputs(job: &SweepJob, dir: &Path) -> anyhow::Result<()> {
    write_atomic(&dir.join("config.toml"), job.config.to_toml()?.as_bytes())?;
    write_atomic(&dir.join("arm.toml"), job.spec.model.to_toml().as_bytes())
}

/// Runs `job` (on `gpu`, or the f64 reference) and writes its files into `dir`. Returns the result, the
/// device's description and what the field files took ([`NpyFields::written`]: bytes, seconds of writes).
pub fn write_sweep(
    job: &SweepJob,
    gpu: Option<&Gpu>,
    dir: &Path,
    show_progress: bool,
) -> anyhow::Result<(SweepResult, String, (u64, f64))> {
    let mut writers = NpyFields::create(dir, &job.spec, &job.fields)?;
    let mut engine = super::sweep_engine(gpu, &job.spec, job.fields.any())?;
    let chunk = engine.max_chunk();
    let mut sinks: Vec<&mut dyn ChunkSink> = Vec::new();
    if job.fields.any() {
        sinks.push(&mut writers);
    }
    let result = crate::sweep::run(&job.spec, engine.as_mut(), &mut sinks, show_progress)?;
    drop(engine);
    let files = file_names(&writers);
    let written = writers.written();
    writers.finish()?;
    summary(job, files, &result).write(dir)?;
    let run = run_record(gpu, result.elapsed_s, chunk, result.passes);
    run.write(dir)?;
    write_inputs(job, dir)?;
    Ok((result, run.device, written))
}

/// `forcesweep sweep --shard I/N`: computes shard `shard` of `job` into `job.out` (atomically): `shard.json`,
/// `candidates.npy`, the flat fields, `run.json`, `config.toml` and `arm.toml`.
pub fn shard_to_dir(
    job: &SweepJob,
    shard: Shard,
    gpu: Option<&Gpu>,
    overwrite: bool,
) -> anyhow::Result<()> {
    shard_to_dir_with_budget(job, shard, gpu, overwrite, CANDIDATE_BUDGET)
}

/// [`shard_to_dir`] with a candidate budget (floats) other than [`CANDIDATE_BUDGET`] (the tests use 0 to
/// exercise a shard whose candidates were dropped).
pub fn shard_to_dir_with_budget(
    job: &SweepJob,
    shard: Shard,
    gpu: Option<&Gpu>,
    overwrite: bool,
    budget: usize,
) -> anyhow::Result<()> {
    crate::gpu::check_gpu_arm(gpu, job.spec.model.n(), &job.arm_spec)?;
    let total = job.spec.cells() as u64;
    let cells = shard.cells(total);
    let (key, value) = &job.disk_input;
    let part = SweepSize {
        cells: cells.end - cells.start,
        ..job.size
    };
    part.check_output(key, value, &job.out)?;
    let out = AtomicDir::create(&job.out, overwrite)?;
    let dir = out.path();
    let mut writers = NpyFields::flat(dir, &job.spec, &job.fields, cells.end - cells.start)?;
    let mut engine = super::sweep_engine(gpu, &job.spec, job.fields.any())?;
    let chunk = engine.max_chunk();
    let mut sinks: Vec<&mut dyn ChunkSink> = Vec::new();
    if job.fields.any() {
        sinks.push(&mut writers);
    }
    let part = reduce_cells(&job.spec, &cells, engine.as_mut(), &mut sinks, true, budget)?;
    drop(engine);
    let files = file_names(&writers);
    writers.finish()?;
    let mut stats = Vec::new();
    let mut cands: Vec<f32> = Vec::new();
    for st in &part.stats {
        let (p, c) = st.partial(part.overflow);
        stats.push(p);
        cands.extend_from_slice(c);
    }
    write_flat_npy(&dir.join(CANDIDATES), &cands)?;
    let record = SweepShard {
        forcesweep: env!("CARGO_PKG_VERSION").into(),
        config: job.config.clone(),
        shard,
        cells: [cells.start, cells.end],
        total_cells: total,
        device: super::device(gpu),
        files,
        stats,
    };
    let text = serde_json::to_string_pretty(&record)?;
    write_atomic(&dir.join(crate::sweep::shard::FILE), text.as_bytes())?;
    run_record(gpu, part.elapsed_s, chunk, 1).write(dir)?;
    write_inputs(job, dir)?;
    let done = out.commit()?;
    eprintln!(
        "sweep shard {}/{}: cells {}..{} of {total} in {:.2} s on {} → {}",
        shard.index,
        shard.count,
        cells.start,
        cells.end,
        part.elapsed_s,
        record.device,
        done.display()
    );
    Ok(())
}

fn write_flat_npy(path: &Path, values: &[f32]) -> anyhow::Result<()> {
    let file =
        std::fs::File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
    let mut w = npyz::WriteOptions::new()
        .default_dtype()
        .shape(&[values.len() as u64])
        .writer(std::io::BufWriter::new(file))
        .begin_nd()?;
    w.extend(values.iter().copied())?;
    w.finish()?;
    Ok(())
}

/// `forcesweep merge` of sweep shards: checks them ([`check_shards`]) and writes into `out` (atomically) exactly
/// the files of one unsplit run — `summary.json`, the fields, `config.toml`, `arm.toml` — and a `run.json` naming
/// the shards.
pub fn merge_to_dir(
    dirs: &[PathBuf],
    out: &Path,
    overwrite: bool,
    allow_mixed_devices: bool,
) -> anyhow::Result<()> {
    let shards = check_shards(dirs, allow_mixed_devices)?;
    let devices: std::collections::BTreeSet<String> =
        shards.shards.iter().map(|s| s.device.clone()).collect();
    let mixed = (crate::util::provenance::device_kinds(&devices).len() > 1)
        .then(|| devices.iter().cloned().collect::<Vec<_>>());
    let s0 = &shards.shards[0];
    // the shards' config names a file arm as the arm.toml beside it
    let job = SweepConfig::resolve(&s0.config.clone().beside(&shards.dirs[0]))
        .context("merge: the shards' sweep")?;
    let result = merge_stats(&shards)?;
    let target = AtomicDir::create(out, overwrite)?;
    let dir = target.path();
    let shape = job.spec.grid.shape();
    for name in &s0.files {
        join_field(&shards.dirs, name, &shape, dir)?;
    }
    let mut sum = summary(&job, s0.files.clone(), &result);
    sum.mixed_devices = mixed.clone();
    sum.write(dir)?;
    // where the merged sweep ran: the shards' device and engine (checked alike unless mixed devices were
    // allowed), their summed time
    let runs = shards
        .dirs
        .iter()
        .map(|d| SweepRun::read(d))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let run = SweepRun {
        engine: if runs.iter().all(|r| r.engine == runs[0].engine) {
            runs[0].engine.clone()
        } else {
            "mixed".into()
        },
        device: mixed
            .as_ref()
            .map_or_else(|| s0.device.clone(), |m| m.join("; ")),
        shards: Some(runs.len()),
        mixed_devices: mixed,
        ..run_record(
            None,
            runs.iter().map(|r| r.elapsed_s).sum(),
            runs[0].chunk_cells,
            1,
        )
    };
    run.write(dir)?;
    write_inputs(&job, dir)?;
    target.commit()?;
    Ok(())
}

/// Joins the flat field `name` of every shard, in order, into one `.npy` of the grid's shape (× n for the
/// joints): the header npyz writes for that shape, then each shard's data bytes as they are.
fn join_field(dirs: &[PathBuf], name: &str, shape: &[usize], out: &Path) -> anyhow::Result<()> {
    let (dtype, first_shape) = {
        let f = open_npy(&dirs[0].join(name))?;
        (f.dtype(), f.shape().to_vec())
    };
    let mut full: Vec<u64> = shape.iter().map(|&c| c as u64).collect();
    full.extend(first_shape.iter().skip(1));
    let path = out.join(name);
    let mut w = std::io::BufWriter::with_capacity(
        1 << 20,
        std::fs::File::create(&path)
            .with_context(|| format!("cannot create {}", path.display()))?,
    );
    w.write_all(&npy_header(&dtype, &full)?)?;
    for d in dirs {
        let p = d.join(name);
        let f = open_npy(&p)?;
        if f.dtype() != dtype || f.shape().get(1..) != first_shape.get(1..) {
            bail!(
                "merge: {}: another data type or shape than the first shard's",
                p.display()
            );
        }
        let bytes = f.shape().iter().product::<u64>() * item_size(&dtype)?;
        let mut src = std::fs::File::open(&p)?;
        let len = src.metadata()?.len();
        src.seek(SeekFrom::Start(len - bytes))?;
        let copied = std::io::copy(&mut src, &mut w)?;
        if copied != bytes {
            bail!(
                "merge: {}: {copied} data bytes, {bytes} expected",
                p.display()
            );
        }
    }
    w.flush()?;
    Ok(())
}

/// The bytes per element of the field files (f32 fields, u8 masks).
fn item_size(dtype: &npyz::DType) -> anyhow::Result<u64> {
    match dtype.descr().as_str() {
        "'<f4'" => Ok(4),
        "'|u1'" => Ok(1),
        other => bail!("merge: a field file of type {other}, not f32 or u8"),
    }
}

/// The `.npy` header npyz writes for an array of `dtype` and `shape` (as the unsplit run's writer does).
fn npy_header(dtype: &npyz::DType, shape: &[u64]) -> anyhow::Result<Vec<u8>> {
    let mut buf = Vec::new();
    match item_size(dtype)? {
        4 => {
            let w = npyz::WriteOptions::<f32>::new()
                .default_dtype()
                .shape(shape)
                .writer(&mut buf)
                .begin_nd()?;
            drop(w); // no data: only the header is wanted (the shape check on drop is ignored)
        }
        _ => {
            let w = npyz::WriteOptions::<u8>::new()
                .default_dtype()
                .shape(shape)
                .writer(&mut buf)
                .begin_nd()?;
            drop(w);
        }
    }
    Ok(buf)
}

fn open_npy(path: &Path) -> anyhow::Result<npyz::NpyFile<BufReader<std::fs::File>>> {
    let file =
        std::fs::File::open(path).with_context(|| format!("cannot open {}", path.display()))?;
    npyz::NpyFile::new(BufReader::new(file))
        .with_context(|| format!("{}: not an .npy file", path.display()))
}
