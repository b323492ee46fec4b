//! `forcesweep sweep`: ψ, ψ_F and s over a grid of the redundant space, on the GPU (or `--cpu`, the f64
//! reference), written as `.npy` fields plus `summary.json` and the `config.toml` that reproduces the run.

use std::path::PathBuf;

use anyhow::{bail, Context};
use clap::Args;
use serde::Serialize;

use crate::cpu::ik::{Axis, Grid};
use crate::cpu::BodyPoint;
use crate::gpu::sweep::SweepKernel;
use crate::gpu::GpuOptions;
use crate::model::Model;
use crate::sweep::{
    results_json, AtomicDir, Engine, FieldSelection, NpyFields, PointJson, SweepSpec,
};
use crate::util::{parse_list, parse_vec2, write_atomic};

/// The flags of `sweep`; a `--config FILE.toml` may give any of them under the same names (values as on the
/// command line, or as TOML numbers, arrays and booleans). Flags given on the command line win.
#[derive(Debug, Args, Clone, Default)]
pub struct Sweep {
    /// TOML file with any of these flags as keys (e.g. `grid = 512`, `at = ["2:1.0"]`, `target = [0, 2.2]`).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Arm: `paper`, `paper:N` or a TOML arm file [default: paper].
    #[arg(long)]
    pub arm: Option<String>,
    /// Tip target X,Y held fixed over the redundant space (required).
    #[arg(long, allow_hyphen_values = true)]
    pub target: Option<String>,
    /// Force point LINK:DIST (link from 1); repeat for several points in one pass.
    #[arg(long, allow_hyphen_values = true)]
    pub at: Vec<String>,
    /// Body sweep: K force points on every link, at (j/K)·length for j = 1…K (adds to --at).
    #[arg(long)]
    pub body: Option<usize>,
    /// Cells per axis: N for every free joint, or N1,…,N_{n−2} [default: 256].
    #[arg(long)]
    pub grid: Option<String>,
    /// LO,HI of every free joint (rad, both included, numpy linspace) [default: −π,π].
    #[arg(long, allow_hyphen_values = true)]
    pub range: Option<String>,
    /// Force direction FX,FY for ψ_F [default: 1,0].
    #[arg(long = "force-dir", allow_hyphen_values = true)]
    pub force_dir: Option<String>,
    /// Output directory [default: outputs/sweep].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Field files to write: all, none, or measures (psi_pinv,psi_dyn,psi_f_pinv,psi_f_dyn,s)
    /// [default: all; none with --body].
    #[arg(long)]
    pub fields: Option<String>,
    /// Use the f64 reference path (rayon) instead of the GPU.
    #[arg(long)]
    pub cpu: bool,
    /// Fail instead of falling back to the CPU when no GPU adapter is found.
    #[arg(long, conflicts_with = "cpu")]
    pub gpu: bool,
    /// Replace an existing output directory.
    #[arg(long)]
    pub force: bool,
    /// Also draw the fields as PNGs (as `forcesweep render` does).
    #[arg(long)]
    pub png: bool,
    /// With --png: colormap (viridis, magma, cividis).
    #[arg(long, default_value = "viridis")]
    pub cmap: String,
    /// With --png: logarithmic colour scale.
    #[arg(long)]
    pub log: bool,
    #[command(flatten)]
    pub gpu_opts: GpuOptions,
}

/// Keys a sweep config file may hold.
const CONFIG_KEYS: &[&str] = &[
    "arm",
    "target",
    "at",
    "body",
    "grid",
    "range",
    "force-dir",
    "out",
    "fields",
    "cpu",
    "gpu",
    "force",
    "backend",
    "adapter",
];

fn value_text(key: &str, v: &toml::Value, origin: &str) -> anyhow::Result<String> {
    Ok(match v {
        toml::Value::String(s) => s.clone(),
        toml::Value::Integer(i) => i.to_string(),
        toml::Value::Float(f) => f.to_string(),
        toml::Value::Boolean(b) => b.to_string(),
        toml::Value::Array(a) => a
            .iter()
            .map(|x| value_text(key, x, origin))
            .collect::<anyhow::Result<Vec<_>>>()?
            .join(","),
        other => bail!("{origin}: key `{key}` has an unsupported value {other}"),
    })
}

/// A resolved sweep: the spec plus what surrounds it.
pub struct Resolved {
    pub spec: SweepSpec,
    pub arm_spec: String,
    pub out: PathBuf,
    pub fields: FieldSelection,
    /// The flags as resolved, in config-file form.
    pub config: toml::Table,
}

impl Sweep {
    /// Merges `--config` under the command-line flags.
    pub fn merged(&self) -> anyhow::Result<Sweep> {
        let Some(path) = &self.config else {
            return Ok(self.clone());
        };
        let origin = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("--config {origin}: cannot read"))?;
        let table: toml::Table =
            toml::from_str(&text).map_err(|e| anyhow::anyhow!("{origin}: {}", e.message()))?;
        let mut out = self.clone();
        for (key, v) in &table {
            if !CONFIG_KEYS.contains(&key.as_str()) {
                bail!(
                    "{origin}: unknown key `{key}` (known: {})",
                    CONFIG_KEYS.join(", ")
                );
            }
            let t = || value_text(key, v, &origin);
            let flag = |name: &str| -> anyhow::Result<bool> {
                match v {
                    toml::Value::Boolean(b) => Ok(*b),
                    _ => bail!("{origin}: `{name}` must be true or false"),
                }
            };
            match key.as_str() {
                "arm" => out.arm = out.arm.or(Some(t()?)),
                "target" => out.target = out.target.or(Some(t()?)),
                "grid" => out.grid = out.grid.or(Some(t()?)),
                "range" => out.range = out.range.or(Some(t()?)),
                "force-dir" => out.force_dir = out.force_dir.or(Some(t()?)),
                "out" => out.out = out.out.or(Some(PathBuf::from(t()?))),
                "fields" => out.fields = out.fields.or(Some(t()?)),
                "backend" => out.gpu_opts.backend = out.gpu_opts.backend.or(Some(t()?)),
                "adapter" => out.gpu_opts.adapter = out.gpu_opts.adapter.or(Some(t()?)),
                "body" => {
                    if out.body.is_none() {
                        let b = t()?;
                        out.body =
                            Some(b.parse().map_err(|_| {
                                anyhow::anyhow!("{origin}: body = {b} is not a count")
                            })?);
                    }
                }
                "at" => {
                    if out.at.is_empty() {
                        out.at = match v {
                            toml::Value::Array(a) => a
                                .iter()
                                .map(|x| value_text(key, x, &origin))
                                .collect::<anyhow::Result<_>>()?,
                            _ => vec![t()?],
                        };
                    }
                }
                "cpu" => out.cpu |= flag("cpu")?,
                "png" => out.png |= flag("png")?,
                "log" => out.log |= flag("log")?,
                "cmap" => {
                    if out.cmap == "viridis" {
                        out.cmap = t()?;
                    }
                }
                "gpu" => out.gpu |= flag("gpu")?,
                "force" => out.force |= flag("force")?,
                _ => unreachable!("checked against CONFIG_KEYS"),
            }
        }
        if out.cpu && out.gpu {
            bail!("--cpu and --gpu exclude each other");
        }
        Ok(out)
    }

    /// Resolves flags (and config) into a validated spec.
    pub fn resolve(&self) -> anyhow::Result<Resolved> {
        let a = self.merged()?;
        let arm_spec = a.arm.clone().unwrap_or_else(|| "paper".into());
        let model = Model::from_spec(&arm_spec)?;
        let n = model.n();
        if n < 3 {
            bail!("--arm {arm_spec}: the redundant space needs at least 3 links, the arm has {n}");
        }
        let target_text = a
            .target
            .clone()
            .ok_or_else(|| anyhow::anyhow!("--target X,Y is required"))?;
        let target = parse_vec2("--target", &target_text, "coordinates X,Y")?;
        let grid_text = a.grid.clone().unwrap_or_else(|| "256".into());
        let counts = parse_list("--grid", &grid_text, None, "")?;
        let counts: Vec<usize> = match counts.len() {
            1 => vec![counts[0]; n - 2],
            k if k == n - 2 => counts,
            k => bail!(
                "--grid {grid_text}: give one count or {} (one per free joint), got {k}",
                n - 2
            ),
        }
        .iter()
        .map(|&c| {
            if c >= 1.0 && c.fract() == 0.0 && c <= u32::MAX as f64 {
                Ok(c as usize)
            } else {
                bail!("--grid {grid_text}: {c} is not a whole number of cells ≥ 1")
            }
        })
        .collect::<anyhow::Result<_>>()?;
        let range_text = a
            .range
            .clone()
            .unwrap_or_else(|| format!("{},{}", -std::f64::consts::PI, std::f64::consts::PI));
        let r = parse_list("--range", &range_text, Some(2), "values LO,HI")?;
        if r[0] > r[1] {
            bail!("--range {range_text}: LO must not exceed HI");
        }
        let grid = Grid {
            axes: counts
                .iter()
                .map(|&count| Axis {
                    lo: r[0],
                    hi: r[1],
                    count,
                })
                .collect(),
        };
        let mut points =
            a.at.iter()
                .map(|s| BodyPoint::parse(s, &model))
                .collect::<anyhow::Result<Vec<_>>>()?;
        if let Some(k) = a.body {
            if k == 0 {
                bail!("--body 0: give at least one point per link");
            }
            for (i, l) in model.links.iter().enumerate() {
                for j in 1..=k {
                    points.push(BodyPoint {
                        link: i,
                        dist: l.length * j as f64 / k as f64,
                    });
                }
            }
        }
        if points.is_empty() {
            bail!("--at LINK:DIST is required (or --body K)");
        }
        let fd_text = a.force_dir.clone().unwrap_or_else(|| "1,0".into());
        let force_dir = parse_vec2("--force-dir", &fd_text, "components FX,FY")?;
        if force_dir.norm() == 0.0 {
            bail!("--force-dir {fd_text}: must be non-zero");
        }
        let fields_text = a.fields.clone().unwrap_or_else(|| {
            if a.body.is_some() {
                "none".into()
            } else {
                "all".into()
            }
        });
        let fields = FieldSelection::parse(&fields_text)?;
        let out = a
            .out
            .clone()
            .unwrap_or_else(|| PathBuf::from("outputs/sweep"));
        let spec = SweepSpec {
            model,
            target,
            grid,
            points,
            force_dir,
        };
        spec.validate()?;
        let mut config = toml::Table::new();
        let s = |v: &str| toml::Value::String(v.to_string());
        config.insert("arm".into(), s(&arm_spec));
        config.insert("target".into(), s(&target_text));
        config.insert(
            "at".into(),
            toml::Value::Array(
                spec.points
                    .iter()
                    .map(|p| s(&format!("{}:{}", p.link + 1, p.dist)))
                    .collect(),
            ),
        );
        config.insert("grid".into(), s(&grid_text));
        config.insert("range".into(), s(&range_text));
        config.insert("force-dir".into(), s(&fd_text));
        config.insert("fields".into(), s(&fields_text));
        config.insert("out".into(), s(&out.display().to_string()));
        config.insert("cpu".into(), toml::Value::Boolean(a.cpu));
        Ok(Resolved {
            spec,
            arm_spec,
            out,
            fields,
            config,
        })
    }

    pub fn run(self) -> anyhow::Result<()> {
        let r = self.resolve()?;
        let a = self.merged()?;
        let gpu = super::open_gpu(a.cpu, a.gpu, &a.gpu_opts)?;
        let dir = AtomicDir::create(&r.out, a.force)?;
        let (result, device) = write_sweep(&r, gpu.as_ref(), dir.path(), true)?;
        if a.png && r.spec.grid.axes.len() < 2 {
            eprintln!(
                "notice: --png: heatmaps need two free joints; the {}-link arm's sweep is one-dimensional, no PNGs drawn",
                r.spec.model.n()
            );
        } else if a.png {
            let render = super::render::Render {
                dir: dir.path().to_path_buf(),
                out: None,
                cmap: a.cmap.clone(),
                log: a.log,
                contours: "1.2".into(),
                cpu: a.cpu,
                gpu: a.gpu,
                gpu_opts: a.gpu_opts.clone(),
            };
            render.draw(gpu.as_ref())?;
        }
        let out = dir.commit()?;
        eprintln!(
            "sweep: {} cells × 2 branches × {} point(s) in {:.2} s on {device} → {}",
            r.spec.cells(),
            r.spec.points.len(),
            result.elapsed_s,
            out.display()
        );
        Ok(())
    }
}

/// Runs a resolved sweep and writes its files (fields, summary.json, config.toml, arm.toml) into `dir`.
/// Returns the result and the device's description.
pub fn write_sweep(
    r: &Resolved,
    gpu: Option<&crate::gpu::Gpu>,
    dir: &std::path::Path,
    show_progress: bool,
) -> anyhow::Result<(crate::sweep::SweepResult, String)> {
    let mut writers = NpyFields::create(dir, &r.spec, &r.fields)?;
    let mut engine = match gpu {
        Some(g) => Engine::Gpu(Box::new(SweepKernel::new(g, &r.spec, r.fields.any())?)),
        None => Engine::Cpu,
    };
    let chunk = engine.max_chunk();
    let mut sinks: Vec<&mut dyn crate::sweep::ChunkSink> = Vec::new();
    if r.fields.any() {
        sinks.push(&mut writers);
    }
    let result = crate::sweep::run(&r.spec, &mut engine, &mut sinks, show_progress)?;
    drop(engine);
    let device = match gpu {
        Some(g) => g.describe(),
        None => super::cpu_device(),
    };
    let files: Vec<String> = writers
        .files
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    writers.finish()?;
    let summary = Summary {
        forcesweep: env!("CARGO_PKG_VERSION"),
        command: std::env::args().collect(),
        input: Input {
            arm_spec: &r.arm_spec,
            arm: &r.spec.model,
            target: [r.spec.target.x, r.spec.target.y],
            grid: &r.spec.grid,
            shape: r.spec.grid.shape(),
            force_dir: [r.spec.force_dir.x, r.spec.force_dir.y],
            indexing: "ij",
        },
        engine: if gpu.is_some() { "gpu" } else { "cpu" },
        device: device.clone(),
        elapsed_s: result.elapsed_s,
        cells: r.spec.cells(),
        configurations: 2 * r.spec.cells(),
        chunk_cells: chunk,
        passes: result.passes,
        files,
        results: results_json(&r.spec, &result),
    };
    write_atomic(
        &dir.join("summary.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;
    write_atomic(
        &dir.join("config.toml"),
        toml::to_string(&r.config)?.as_bytes(),
    )?;
    write_atomic(&dir.join("arm.toml"), r.spec.model.to_toml().as_bytes())?;
    Ok((result, device))
}

#[derive(Serialize)]
struct Input<'a> {
    arm_spec: &'a str,
    arm: &'a Model,
    target: [f64; 2],
    grid: &'a Grid,
    shape: Vec<usize>,
    force_dir: [f64; 2],
    indexing: &'static str,
}

#[derive(Serialize)]
struct Summary<'a> {
    forcesweep: &'static str,
    command: Vec<String>,
    input: Input<'a>,
    engine: &'static str,
    device: String,
    elapsed_s: f64,
    cells: usize,
    configurations: usize,
    chunk_cells: usize,
    passes: usize,
    files: Vec<String>,
    results: Vec<PointJson>,
}
