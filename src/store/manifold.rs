//! A spatial sweep's output directory: runs a [`ManifoldJob`] through the manifold driver with the chosen engine
//! ([`super::manifold_engine`]) and writes, atomically, `summary.json` ([`ManifoldSummary`]), `run.json`
//! ([`ManifoldRun`]), `config.toml` (the run, repeatable with `--config` from anywhere; a URDF file arm is copied
//! beside it as `arm.urdf`), the `.npy` fields and, with `--png`, the pictures:
//! `{measure}_p{k}.png` for s and ψ̄ (the min-projection onto the first two free joints, or the profile along
//! the one free joint) and `arm_s_p{k}.png` (the arm at the minimum of s).

use std::path::Path;

use anyhow::bail;

use crate::gpu::Gpu;
use crate::render::heatmap::{Field, Renderer};
use crate::render::manifold::{arm_figure, profile_figure, projection_figure, Profile, Projection};
use crate::render::plots::{SpatialPose, SPATIAL_ARROW};
use crate::spec::manifold::ManifoldSpec;
use crate::spec::MEASURES;
use crate::sweep::manifold::config::ManifoldJob;
use crate::sweep::manifold::fields::ManifoldFields;
use crate::sweep::manifold::summary::{ManifoldRun, ManifoldSummary, MeasureSummary};
use crate::sweep::manifold::{min_projection, ManifoldResult, SampleSink};
use crate::util::{write_atomic, AtomicDir};

/// The measures drawn with `--png`: s and ψ̄.
pub const DRAWN: [&str; 2] = ["s", "psi_dyn"];

/// `forcesweep sweep --arm panda|FILE.urdf …`: runs `job` into its output directory and reports it in one line.
pub fn manifold_to_dir(
    job: &ManifoldJob,
    gpu: Option<&Gpu>,
    overwrite: bool,
    png: bool,
) -> anyhow::Result<()> {
    job.check_output(&job.out)?;
    let dir = AtomicDir::create(&job.out, overwrite)?;
    let (summary, run, result) = write_manifold(job, gpu, dir.path(), true)?;
    if png {
        draw_manifold(job, &summary, &result, dir.path())?;
    }
    let out = dir.commit()?;
    eprintln!(
        "sweep: {} samples ({} cells × {} seeds) × {} point(s), {} in 𝒜, in {:.2} s on {} → {}",
        summary.samples,
        summary.cells,
        summary.seeds,
        job.spec.points.len(),
        summary.counts.valid,
        run.elapsed_s,
        run.device,
        out.display()
    );
    Ok(())
}

/// Runs `job` and writes its files into `dir`: the fields, `summary.json`, `run.json`, `config.toml` (and
/// `arm.urdf`). Refuses a sweep in which no sample lies in 𝒜.
pub fn write_manifold(
    job: &ManifoldJob,
    gpu: Option<&Gpu>,
    dir: &Path,
    show_progress: bool,
) -> anyhow::Result<(ManifoldSummary, ManifoldRun, ManifoldResult)> {
    let mut writers = ManifoldFields::create(dir, &job.spec, &job.fields)?;
    let (mut engine, device) = super::manifold_engine(gpu, &job.spec)?;
    let mut sinks: Vec<&mut dyn SampleSink> = Vec::new();
    if let Some(w) = writers.as_mut() {
        sinks.push(w);
    }
    let result =
        crate::sweep::manifold::run(&job.spec, engine.as_mut(), &mut sinks, show_progress)?;
    drop(engine);
    if result.counts.valid == 0 {
        let c = result.counts;
        bail!(
            "--target {}: no sample of the sweep lies in the redundant space 𝒜 ({} samples: {} did not converge, {} \
             outside the joint limits, {} singular; try more --seeds, a finer --grid or --limits none)",
            text_of(&job.spec.target),
            job.spec.samples(),
            c.not_converged,
            c.outside_limits,
            c.singular
        );
    }
    let files = writers.as_ref().map_or_else(Vec::new, |w| w.files.clone());
    if let Some(w) = writers {
        w.finish()?;
    }
    let summary = ManifoldSummary::new(job, &result, files);
    summary.write(dir)?;
    let run = ManifoldRun {
        provenance: crate::util::provenance::Provenance::now(),
        engine: if device.starts_with("cpu") {
            "cpu"
        } else {
            "gpu"
        }
        .into(),
        device,
        elapsed_s: result.elapsed_s,
        chunk_samples: result.chunk_samples,
        samples_per_s: job.spec.samples() as f64 / result.elapsed_s.max(1e-9),
        coverage: job.coverage.clone(),
    };
    run.write(dir)?;
    write_inputs(job, dir)?;
    Ok((summary, run, result))
}

fn text_of(v: &[f64]) -> String {
    v.iter()
        .map(|x| x.to_string())
        .collect::<Vec<_>>()
        .join(",")
}

/// `config.toml`, and the arm beside it when the arm is a file (its loader's copy).
fn write_inputs(job: &ManifoldJob, dir: &Path) -> anyhow::Result<()> {
    if crate::model::names_file(&job.arm_spec) {
        let loader = crate::model::load::loader(&job.arm_spec);
        write_atomic(&dir.join(loader.copy_name), &(loader.copy)(&job.arm_spec)?)?;
    }
    write_atomic(&dir.join("config.toml"), job.config.to_toml()?.as_bytes())
}

/// The arm's pose at q with the force point `p` (pushed along F̃₀) and the target.
fn pose_at(spec: &ManifoldSpec, q: &[f64], p: usize) -> SpatialPose {
    let fr = spec.arm.frames(q);
    let mut joints = vec![glam::DVec3::ZERO];
    joints.extend(fr.pos.iter().copied());
    joints.push(fr.world(spec.arm.chain.tip_point()));
    let a = fr.world(spec.points[p]);
    SpatialPose {
        joints,
        force: Some((a, glam::DVec3::from_array(spec.force_dir) * SPATIAL_ARROW)),
        target: Some(glam::DVec3::from_array(spec.target)),
    }
}

/// The pictures of every force point.
fn draw_manifold(
    job: &ManifoldJob,
    summary: &ManifoldSummary,
    result: &ManifoldResult,
    dir: &Path,
) -> anyhow::Result<()> {
    let spec = &job.spec;
    for (p, point) in summary.results.iter().enumerate() {
        for name in DRAWN {
            let m = MEASURES.iter().position(|x| *x == name).unwrap();
            let Some(ms) = point.measures.get(name) else {
                continue;
            };
            let title = format!(
                "{} of {}, force at {}",
                label(name),
                summary.input.robot,
                point.at
            );
            let cell_min = &result.stat(p, m).cell_min;
            let canvas = match spec.axes.len() {
                0 => None,
                1 => profile_figure(&profile(job, result, p, m, ms, title)),
                _ => {
                    projection_figure(&projection(job, cell_min, ms, title, name), &Renderer::Cpu)?
                }
            };
            if let Some(c) = canvas {
                c.save(&dir.join(format!("{name}_p{p}.png")))?;
            }
        }
        if let Some(ms) = point.measures.get("s") {
            let caption = format!(
                "least s = {} (polished in f64) at q = [{}]",
                significant(ms.min),
                ms.q_at_min
                    .iter()
                    .map(|v| format!("{v:.3}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            );
            let title = format!(
                "{} at the least s, force at {}",
                summary.input.robot, point.at
            );
            let c = arm_figure(
                &title,
                &pose_at(spec, &ms.q_at_min, p),
                &caption,
                &note(job),
            );
            c.save(&dir.join(format!("arm_s_p{p}.png")))?;
        }
    }
    Ok(())
}

fn label(measure: &str) -> &'static str {
    match measure {
        "s" => "s",
        "psi_dyn" => "ψ, J\\bar",
        _ => "value",
    }
}

fn note(job: &ManifoldJob) -> String {
    let c = &job.coverage;
    format!(
        "solved by Newton's method: {}; {} seeds × {} steps",
        c.solved.join(", "),
        c.seeds.len(),
        c.newton.iterations
    )
}

/// The min-projection onto the first two free joints.
fn projection(
    job: &ManifoldJob,
    cell_min: &[f32],
    ms: &MeasureSummary,
    title: String,
    name: &str,
) -> Projection {
    let spec = &job.spec;
    let values = min_projection(spec, cell_min, 0, 1);
    let (a, b) = (spec.axes[0], spec.axes[1]);
    let (ja, jb) = (spec.free[0], spec.free[1]);
    let others = job.coverage.free[2..].join(", ");
    let over = if others.is_empty() {
        String::new()
    } else {
        format!("{others} and ")
    };
    Projection {
        title,
        subtitle: format!(
            "least over {over}the {} seeds; hatched: no sample in the redundant space",
            spec.seeds.len()
        ),
        field: Field {
            values,
            ni: a.count,
            nj: b.count,
            x: (a.lo, a.hi),
            y: (b.lo, b.hi),
        },
        xlabel: format!("{} (rad)", job.coverage.free[0]),
        ylabel: format!("{} (rad)", job.coverage.free[1]),
        marker: (ms.q_at_min[ja], ms.q_at_min[jb]),
        colorbar_label: label(name).to_string(),
        note: format!("{}; ×: polished least {}", note(job), significant(ms.min)),
    }
}

/// A value to four significant digits (0.004874, 12.35).
fn significant(v: f64) -> String {
    if !v.is_finite() || v == 0.0 {
        return format!("{v}");
    }
    let digits = (3 - v.abs().log10().floor() as i32).max(0) as usize;
    format!("{v:.digits$}")
}

/// The profile along the one free joint: the least value over the seeds per grid value and every sample in 𝒜.
fn profile(
    job: &ManifoldJob,
    result: &ManifoldResult,
    p: usize,
    m: usize,
    ms: &MeasureSummary,
    title: String,
) -> Profile {
    let spec = &job.spec;
    let axis = spec.axes[0];
    let x: Vec<f64> = (0..axis.count).map(|i| axis.value(i)).collect();
    let least: Vec<f64> = result
        .stat(p, m)
        .cell_min
        .iter()
        .map(|&v| v as f64)
        .collect();
    let samples = x
        .iter()
        .zip(&least)
        .filter(|(_, v)| v.is_finite())
        .map(|(&a, &v)| (a, v))
        .collect();
    Profile {
        title,
        subtitle: format!(
            "least over the {} seeds; grey: no sample in the redundant space; marker: the polished least value, {}",
            spec.seeds.len(),
            significant(ms.min)
        ),
        x,
        least,
        samples,
        xlabel: format!("{} (rad)", job.coverage.free[0]),
        ylabel: label(MEASURES[m]).to_string(),
        marker: (ms.q_at_min[spec.free[0]], ms.min),
        note: note(job),
    }
}
