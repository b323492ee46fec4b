//! `forcesweep capability`: workspace capability maps. The joint space inside its limits is sampled by a fixed
//! low-discrepancy stream ([`crate::spec::capability`]), every sample's tip is binned into a voxel, and per voxel
//! the least s, ψ⁺ and ψ̄ (with the sample that attains it) and the sample count are kept — "where in its
//! workspace can this arm hold its tip while least sensitive to a push at A_F?". The driver runs the chunks
//! through a [`CapabilityEngine`] (the WGSL kernel or the f64 twin [`twin`]; it names neither) and writes the
//! directory: the volumes as `.npy`, `summary.json` (a pure function of the run's input and its results),
//! `run.json` (provenance), `config.toml` and PNG slices.

pub mod config;
pub mod twin;

use std::path::Path;
use std::time::Instant;

use serde::Serialize;

use crate::spec::capability::{
    CapabilityEngine, CapabilitySpec, Volumes, MEASURES, NO_SAMPLE, UNIT,
};
use crate::util::{write_atomic, AtomicDir};
pub use config::{CapabilityConfig, CapabilityJob, SliceAt};

/// Runs every chunk of `spec` through `engine` (chunks of `chunk` samples, at most the engine's) and returns the
/// volumes and the seconds it took; `progress` shows a bar or plain lines on stderr.
pub fn compute(
    spec: &CapabilitySpec,
    engine: &mut dyn CapabilityEngine,
    chunk: Option<usize>,
    progress: bool,
) -> anyhow::Result<(Volumes, f64)> {
    let t0 = Instant::now();
    let chunk = chunk.unwrap_or(usize::MAX).min(engine.max_chunk()).max(1) as u64;
    let pb = crate::util::progress::bar(spec.samples, "capability", "samples", progress);
    let mut start = 0u64;
    while start < spec.samples {
        let count = chunk.min(spec.samples - start);
        engine.run(start, count as usize)?;
        start += count;
        pb.set_position(start);
    }
    let volumes = engine.volumes()?;
    pb.finish_and_clear();
    Ok((volumes, t0.elapsed().as_secs_f64()))
}

/// The least value of one measure over the whole map, its voxel and the sample there, recomputed in f64.
#[derive(Debug, Clone, Serialize)]
pub struct GlobalMin {
    /// The stored minimum (the engine's precision: f32 on the GPU).
    pub min: f64,
    pub sample: u64,
    pub voxel: [usize; 3],
    pub voxel_centre: [f64; 3],
    /// The sample's joint values, recomputed in f64 from its index.
    pub q: Vec<f64>,
    /// The tip and the measure at q, in f64.
    pub tip: [f64; 3],
    pub value_f64: f64,
}

/// Per measure: the voxels that hold a finite value, the samples whose value was not finite, the minimum.
#[derive(Debug, Clone, Serialize)]
pub struct MeasureSummary {
    pub voxels_with_value: u64,
    pub nonfinite_samples: u64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub global_min: Option<GlobalMin>,
}

/// `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct CapabilitySummary {
    pub forcesweep: String,
    pub input: serde_json::Value,
    pub voxels: serde_json::Value,
    pub stream: serde_json::Value,
    pub samples: u64,
    pub binned: u64,
    pub outside: u64,
    pub occupied_voxels: u64,
    pub files: Vec<String>,
    pub results: std::collections::BTreeMap<String, MeasureSummary>,
}

/// The global minimum of measure `m` (ties: the smallest sample index), recomputed in f64.
pub fn global_min(spec: &CapabilitySpec, vol: &Volumes, m: usize) -> Option<GlobalMin> {
    let mut best: Option<(f32, u32, usize)> = None;
    for (v, (&x, &i)) in vol.min[m].iter().zip(&vol.argmin[m]).enumerate() {
        if x.is_nan() || i == NO_SAMPLE {
            continue;
        }
        if best.is_none_or(|(bx, bi, _)| x < bx || (x == bx && i < bi)) {
            best = Some((x, i, v));
        }
    }
    let (x, i, v) = best?;
    let s = twin::evaluate(spec, i as u64);
    let c = spec.grid.unflatten(v);
    Some(GlobalMin {
        min: x as f64,
        sample: i as u64,
        voxel: c,
        voxel_centre: spec.grid.centre(c),
        q: s.q,
        tip: s.tip,
        value_f64: s.values[m],
    })
}

fn summary(job: &CapabilityJob, vol: &Volumes, files: Vec<String>) -> CapabilitySummary {
    let spec = &job.spec;
    let joints: Vec<serde_json::Value> = spec
        .arm
        .chain
        .joints
        .iter()
        .zip(&spec.ranges)
        .map(|(j, r)| serde_json::json!({"name": j.name, "lo": r[0], "hi": r[1], "continuous": j.continuous}))
        .collect();
    let results = (0..3)
        .map(|m| {
            let s = MeasureSummary {
                voxels_with_value: vol.min[m].iter().filter(|x| !x.is_nan()).count() as u64,
                nonfinite_samples: vol.nonfinite[m],
                global_min: global_min(spec, vol, m),
            };
            (MEASURES[m].to_string(), s)
        })
        .collect();
    CapabilitySummary {
        forcesweep: env!("CARGO_PKG_VERSION").into(),
        input: serde_json::json!({
            "arm": job.config.arm.as_deref().map(crate::model::recorded_spec).unwrap_or_else(|| "panda".into()),
            "chain": spec.arm.chain.name,
            "tip": spec.arm.chain.tip,
            "at": job.at,
            "point": spec.point,
            "task": "position",
            "joints": joints,
        }),
        voxels: serde_json::json!({
            "origin": spec.grid.origin,
            "size": spec.grid.size,
            "shape": spec.grid.shape,
            "order": "C over (x, y, z): voxel (ix, iy, iz) spans origin + [i, i + 1)·size; flat index (ix·ny + iy)·nz + iz",
            "base": [0.0, 0.0, 0.0],
        }),
        stream: serde_json::json!({
            "kind": "Kronecker R_n (Roberts 2018), 32-bit fixed point",
            "definition": "q_k = lo_k + (hi_k − lo_k)·u_k, u_k = (((i + 1)·A_k mod 2³²) >> 8) / 2²⁴, A_k = floor(frac(φ^−(k+1))·2³²), φ^(n+1) = φ + 1",
            "n": spec.n(),
            "multipliers": spec.multipliers,
            "unit": UNIT,
        }),
        samples: spec.samples,
        binned: vol.count.iter().map(|&c| c as u64).sum(),
        outside: vol.outside,
        occupied_voxels: vol.count.iter().filter(|&&c| c > 0).count() as u64,
        files,
        results,
    }
}

/// `.npy` bytes of `data` with `shape`.
fn npy<T: npyz::AutoSerialize + Clone>(shape: &[u64], data: &[T]) -> anyhow::Result<Vec<u8>> {
    use npyz::WriterBuilder;
    let mut buf = std::io::Cursor::new(Vec::new());
    {
        let mut w = npyz::WriteOptions::new()
            .default_dtype()
            .shape(shape)
            .writer(&mut buf)
            .begin_nd()?;
        w.extend(data.iter().cloned())?;
        w.finish()?;
    }
    Ok(buf.into_inner())
}

/// Writes the volumes into `dir` and returns the file names.
fn write_volumes(dir: &Path, spec: &CapabilitySpec, vol: &Volumes) -> anyhow::Result<Vec<String>> {
    let shape: Vec<u64> = spec.grid.shape.iter().map(|&n| n as u64).collect();
    let mut files = Vec::new();
    let mut put = |name: String, bytes: Vec<u8>| -> anyhow::Result<()> {
        write_atomic(&dir.join(&name), &bytes)?;
        files.push(name);
        Ok(())
    };
    for m in 0..3 {
        put(
            format!("min_{}.npy", MEASURES[m]),
            npy(&shape, &vol.min[m])?,
        )?;
        put(
            format!("argmin_{}.npy", MEASURES[m]),
            npy(&shape, &vol.argmin[m])?,
        )?;
    }
    put("count.npy".into(), npy(&shape, &vol.count)?)?;
    Ok(files)
}

/// `run.json`: provenance, engine, device, time and rate.
#[derive(Debug, Clone, Serialize)]
pub struct CapabilityRun {
    #[serde(flatten)]
    pub provenance: crate::util::provenance::Provenance,
    pub engine: String,
    pub device: String,
    pub elapsed_s: f64,
    pub samples_per_s: f64,
    pub chunk_samples: usize,
}

/// What ran the map: `gpu` or `cpu`, the device in words, and the engine.
pub struct Runner<'e> {
    pub engine: &'e mut dyn CapabilityEngine,
    pub kind: &'static str,
    pub device: String,
}

/// `forcesweep capability`: computes `job` with `runner` into its directory, atomically (replacing an existing
/// one only with `overwrite`), and reports the run in one line on stderr.
pub fn run_to_dir(job: &CapabilityJob, runner: Runner, overwrite: bool) -> anyhow::Result<()> {
    let dir = AtomicDir::create(&job.out, overwrite)?;
    let chunk = job
        .chunk
        .unwrap_or(usize::MAX)
        .min(runner.engine.max_chunk());
    let (vol, elapsed) = compute(&job.spec, runner.engine, Some(chunk), true)?;
    let mut files = write_volumes(dir.path(), &job.spec, &vol)?;
    let t_png = Instant::now();
    for s in &job.slices {
        draw_slice(dir.path(), job, &vol, s)?;
        files.push(s.file());
    }
    let png_s = t_png.elapsed().as_secs_f64();
    let sum = summary(job, &vol, files);
    let value = serde_json::to_value(&sum)?;
    if let Some(p) = crate::util::json::first_null(&value, &[]) {
        anyhow::bail!("summary.json: {p} is not a finite number");
    }
    write_atomic(
        &dir.path().join("summary.json"),
        serde_json::to_string_pretty(&value)?.as_bytes(),
    )?;
    write_config(dir.path(), job)?;
    let rate = job.spec.samples as f64 / elapsed;
    let run = CapabilityRun {
        provenance: crate::util::provenance::Provenance::now(),
        engine: runner.kind.into(),
        device: runner.device.clone(),
        elapsed_s: elapsed,
        samples_per_s: rate,
        chunk_samples: chunk,
    };
    write_atomic(
        &dir.path().join("run.json"),
        serde_json::to_string_pretty(&run)?.as_bytes(),
    )?;
    let out = dir.commit()?;
    eprintln!(
        "capability: {} samples into {} voxels ({} occupied) in {elapsed:.2} s ({:.3} M samples/s) on {}, \
         {} slices in {png_s:.2} s → {}",
        job.spec.samples,
        job.spec.grid.voxels(),
        sum.occupied_voxels,
        rate / 1e6,
        runner.device,
        job.slices.len(),
        out.display()
    );
    Ok(())
}

/// `config.toml`, and the arm beside it when the arm is a file (its loader's copy).
fn write_config(dir: &Path, job: &CapabilityJob) -> anyhow::Result<()> {
    if let Some(a) = job
        .config
        .arm
        .as_deref()
        .filter(|a| crate::model::names_file(a))
    {
        let loader = crate::model::load::loader(a);
        write_atomic(&dir.join(loader.copy_name), &(loader.copy)(a)?)?;
    }
    write_atomic(&dir.join("config.toml"), job.config.to_toml()?.as_bytes())
}

/// The 2-D field of slice `s` of the least-s volume: the plane's two other axes, in order (x, y), (x, z) or
/// (y, z), as the field's horizontal and vertical axes.
pub fn slice_field(
    spec: &CapabilitySpec,
    values: &[f32],
    s: &SliceAt,
) -> crate::colour::heat::Field {
    let g = &spec.grid;
    let (a, b) = match s.axis {
        0 => (1, 2),
        1 => (0, 2),
        _ => (0, 1),
    };
    let (ni, nj) = (g.shape[a], g.shape[b]);
    let mut out = Vec::with_capacity(ni * nj);
    for i in 0..ni {
        for j in 0..nj {
            let mut c = [0usize; 3];
            c[s.axis] = s.layer;
            c[a] = i;
            c[b] = j;
            out.push(values[(c[0] * g.shape[1] + c[1]) * g.shape[2] + c[2]]);
        }
    }
    let centre = |axis: usize, k: usize| g.origin[axis] + (k as f64 + 0.5) * g.size;
    crate::colour::heat::Field {
        values: out,
        ni,
        nj,
        x: (centre(a, 0), centre(a, ni - 1)),
        y: (centre(b, 0), centre(b, nj - 1)),
    }
}

fn draw_slice(dir: &Path, job: &CapabilityJob, vol: &Volumes, s: &SliceAt) -> anyhow::Result<()> {
    let spec = &job.spec;
    let field = slice_field(spec, &vol.min[0], s);
    let names = ["x", "y", "z"];
    let others: Vec<usize> = (0..3).filter(|&k| k != s.axis).collect();
    let lo = spec.grid.origin[s.axis] + s.layer as f64 * spec.grid.size;
    let filled = field.values.iter().filter(|v| !v.is_nan()).count();
    // the base (the world origin) is drawn where this layer holds it
    let through_base = lo <= 0.0 && 0.0 < lo + spec.grid.size;
    let caption = vec![
        format!(
            "Colour: the least s among the samples whose tip ({}) lies in the voxel (an upper bound on the least s there); hatched: no sample.",
            spec.arm.chain.tip
        ),
        format!(
            "{} samples of the joint space within its limits (Kronecker stream), voxels of {} m; this layer: {} ≤ {} < {:.3} m, {filled} of {} voxels reached.",
            spec.samples,
            spec.grid.size,
            format_args!("{lo:.3}"),
            names[s.axis],
            lo + spec.grid.size,
            field.values.len()
        ),
        if through_base {
            "× the least s in this layer; ○ the base (the world origin).".to_string()
        } else {
            "× the least s in this layer.".to_string()
        },
    ];
    let picture = crate::render::capability::Slice {
        labels: (
            format!("{} (m)", names[others[0]]),
            format!("{} (m)", names[others[1]]),
        ),
        title: format!(
            "{}: least s for a push at {}, {} = {} m",
            spec.arm.chain.name, job.at, names[s.axis], s.value
        ),
        colorbar: "s (m/s² per N)".into(),
        base: through_base.then_some((0.0, 0.0)),
        caption,
        field,
    };
    crate::render::capability::draw_slice(&picture)?.save(&dir.join(s.file()))
}
