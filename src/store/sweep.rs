//! A sweep's output directory: runs a [`SweepJob`] through the sweep driver with the chosen engine and writes its
//! files — the `.npy` fields, `summary.json` ([`SweepSummary`]), `config.toml` (the run, repeatable with
//! `--config`) and `arm.toml`.

use std::path::Path;

use crate::gpu::Gpu;
use crate::render::figures::{draw_sweep_dir, RenderOptions};
use crate::sweep::summary::SweepInput;
use crate::sweep::{results_json, ChunkSink, NpyFields, SweepJob, SweepResult, SweepSummary};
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
    let dir = AtomicDir::create(&job.out, overwrite)?;
    let (result, device) = write_sweep(job, gpu, dir.path(), true)?;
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
    eprintln!(
        "sweep: {} cells × 2 branches × {} point(s) in {:.2} s on {device} → {}",
        job.spec.cells(),
        job.spec.points.len(),
        result.elapsed_s,
        out.display()
    );
    Ok(())
}

/// Runs `job` (on `gpu`, or the f64 reference) and writes its files into `dir`. Returns the result and the
/// device's description.
pub fn write_sweep(
    job: &SweepJob,
    gpu: Option<&Gpu>,
    dir: &Path,
    show_progress: bool,
) -> anyhow::Result<(SweepResult, String)> {
    let mut writers = NpyFields::create(dir, &job.spec, &job.fields)?;
    let mut engine = super::sweep_engine(gpu, &job.spec, job.fields.any())?;
    let chunk = engine.max_chunk();
    let mut sinks: Vec<&mut dyn ChunkSink> = Vec::new();
    if job.fields.any() {
        sinks.push(&mut writers);
    }
    let result = crate::sweep::run(&job.spec, engine.as_mut(), &mut sinks, show_progress)?;
    drop(engine);
    let device = super::device(gpu);
    let files: Vec<String> = writers
        .files
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    writers.finish()?;
    let spec = &job.spec;
    let summary = SweepSummary {
        forcesweep: env!("CARGO_PKG_VERSION").into(),
        command: std::env::args().collect(),
        input: SweepInput {
            arm_spec: job.arm_spec.clone(),
            arm: spec.model.clone(),
            target: [spec.target.x, spec.target.y],
            grid: spec.grid.clone(),
            shape: spec.grid.shape(),
            force_dir: [spec.force_dir.x, spec.force_dir.y],
            indexing: "ij".into(),
        },
        engine: if gpu.is_some() { "gpu" } else { "cpu" }.into(),
        device: device.clone(),
        elapsed_s: result.elapsed_s,
        cells: spec.cells(),
        configurations: 2 * spec.cells(),
        chunk_cells: chunk,
        passes: result.passes,
        files,
        results: results_json(spec, &result),
    };
    summary.write(dir)?;
    write_atomic(&dir.join("config.toml"), job.config.to_toml()?.as_bytes())?;
    write_atomic(&dir.join("arm.toml"), spec.model.to_toml().as_bytes())?;
    Ok((result, device))
}
