//! Writes the output directories of closed-loop runs: per run `trajectory.csv`, `summary.json`, `config.toml`
//! and the figures (Fig. 11, and Fig. 12 over an s map swept for it), and for a pair of runs their comparison
//! (`summary.json`, Fig. 13); and the one-line report of each run on stderr.

use std::path::{Path, PathBuf};
use std::time::Instant;

use nalgebra::Vector2;
use serde_json::json;

use crate::cpu::control::WeightedPoint;
use crate::cpu::ik::{Axis, Grid};
use crate::gpu::heatmap::HeatmapKernel;
use crate::gpu::Gpu;
use crate::model::Model;
use crate::render::heatmap::{Field, Renderer};
use crate::render::simfig::{pair_runs_figure, path_figure, run_figure};
use crate::sim::{csv, run, InverseName, Sim, SimConfig, SimResult, Trajectory};
use crate::sweep::{collect_field, SweepSpec};
use crate::util::write_atomic;
use crate::util::AtomicDir;

/// The outcome of one written run.
pub struct Written {
    pub sim: Sim,
    pub result: SimResult,
    pub elapsed_s: f64,
}

/// Writes named runs into `out` (each into its subdirectory, "" for `out` itself; a pair also gets its
/// comparison), atomically; returns the directory written.
pub fn write_runs(
    out: &Path,
    force: bool,
    runs: &[(String, SimConfig)],
    every: usize,
    gpu: Option<&Gpu>,
    png: bool,
) -> anyhow::Result<PathBuf> {
    let dir = AtomicDir::create(out, force)?;
    let mut written = Vec::new();
    for (name, cfg) in runs {
        let d = dir.path().join(name);
        std::fs::create_dir_all(&d)?;
        let w = write_run(cfg, &d, every, gpu, png)?;
        report(name, &w);
        written.push((name.clone(), w));
    }
    if written.len() == 2 {
        write_pair(dir.path(), &written, png)?;
    }
    dir.commit()
}

/// The one-line report of a run (stderr).
pub fn report(name: &str, w: &Written) {
    let r = &w.result;
    let label = if name.is_empty() {
        "run".to_string()
    } else {
        format!("run {name}")
    };
    eprintln!(
        "{label}: {} steps in {:.2} s ({:.0} steps/s); max ‖e‖ {:.6} m at {:.3} s; {}",
        r.steps,
        w.elapsed_s,
        r.steps as f64 / w.elapsed_s.max(1e-9),
        r.max_e_norm,
        r.t_max_e_norm,
        match &r.diverged {
            Some(d) => format!("DIVERGED at {:.4} s: {}", d.t, d.reason),
            None => "finished".into(),
        }
    );
}

/// Σ k_i s(A_F,i) over a count × count grid of (q1, q2) ∈ [−π, π]² on one branch, swept for a 4-link arm whose
/// tip is at `target` (the only use of the sweep engine here).
fn swept_s(
    model: &Model,
    target: Vector2<f64>,
    points: &[WeightedPoint],
    branch: usize,
    count: usize,
    gpu: Option<&Gpu>,
) -> anyhow::Result<Vec<f32>> {
    let pi = std::f64::consts::PI;
    let spec = SweepSpec {
        model: model.clone(),
        target,
        grid: Grid {
            axes: vec![
                Axis {
                    lo: -pi,
                    hi: pi,
                    count
                };
                2
            ],
        },
        points: points.iter().map(|p| p.at).collect(),
        force_dir: Vector2::new(1.0, 0.0),
    };
    let mut engine = super::sweep_engine(gpu, &spec, false)?;
    let mut values = vec![0f32; spec.cells()];
    for (k, p) in points.iter().enumerate() {
        let f = collect_field(&spec, engine.as_mut(), branch, k, 4)?;
        for (v, x) in values.iter_mut().zip(f) {
            *v += p.weight as f32 * x;
        }
    }
    Ok(values)
}

/// The s map of the redundant space for a hold trajectory of a 4-link arm (Fig. 12's background).
fn s_map(sim: &Sim, gpu: Option<&Gpu>) -> anyhow::Result<Option<Field>> {
    let Trajectory::Hold(target) = sim.trajectory else {
        return Ok(None);
    };
    let n = sim.model.n();
    if n != 4 || sim.controller.points.is_empty() {
        return Ok(None);
    }
    let pi = std::f64::consts::PI;
    let count = 256;
    let branch = if sim.q0[n - 1] >= 0.0 { 0 } else { 1 };
    let values = swept_s(
        &sim.model,
        target,
        &sim.controller.points,
        branch,
        count,
        gpu,
    )?;
    Ok(Some(Field {
        values,
        ni: count,
        nj: count,
        x: (-pi, pi),
        y: (-pi, pi),
    }))
}

/// Runs one simulation and writes trajectory.csv, summary.json, config.toml and (with `png`) its figures.
pub fn write_run(
    cfg: &SimConfig,
    dir: &Path,
    every: usize,
    gpu: Option<&Gpu>,
    png: bool,
) -> anyhow::Result<Written> {
    let sim = Sim::new(cfg)?;
    let t0 = Instant::now();
    let result = run(&sim, every);
    let w = Written {
        sim,
        result,
        elapsed_s: t0.elapsed().as_secs_f64(),
    };
    write_atomic(
        &dir.join("trajectory.csv"),
        csv(&w.result.rows, w.sim.model.n()).as_bytes(),
    )?;
    write_atomic(&dir.join("config.toml"), toml::to_string(cfg)?.as_bytes())?;
    write_atomic(
        &dir.join("summary.json"),
        serde_json::to_string_pretty(&run_summary(cfg, &w))?.as_bytes(),
    )?;
    if png {
        write_run_figures(cfg, &w, dir, gpu)?;
    }
    Ok(w)
}

/// summary.json of one run.
fn run_summary(cfg: &SimConfig, w: &Written) -> serde_json::Value {
    let (sim, result, elapsed_s) = (&w.sim, &w.result, w.elapsed_s);
    json!({
        "forcesweep": env!("CARGO_PKG_VERSION"),
        "command": std::env::args().collect::<Vec<_>>(),
        "input": cfg,
        "resolved": {
            "q0": sim.q0,
            "dt": sim.dt,
            "steps": sim.steps,
            "switches": sim.switches,
            "optimised_points": sim.controller.points,
        },
        "samples": result.samples,
        "max_e_norm": result.max_e_norm,
        "t_max_e_norm": result.t_max_e_norm,
        "rms_e_norm": result.rms_e_norm,
        "steps_done": result.steps,
        "diverged": result.diverged,
        "elapsed_s": elapsed_s,
        "steps_per_s": result.steps as f64 / elapsed_s.max(1e-9),
    })
}

/// Fig. 11 (fig11_run.png) and, where there is an s map for the run, Fig. 12 (fig12_path.png).
fn write_run_figures(
    cfg: &SimConfig,
    w: &Written,
    dir: &Path,
    gpu: Option<&Gpu>,
) -> anyhow::Result<()> {
    let note = format!(
        "forcesweep simulate: {} inverse, dt = {} s, RK4 with zero-order hold; f64 reference path",
        match cfg.inverse {
            InverseName::Pinv => "J⁺",
            InverseName::Dyn => "J̄",
            InverseName::Weighted => "J_W⁺",
        }
        .replace('⁺', "^{+}")
        .replace("J̄", "J\\bar"),
        w.sim.dt
    );
    run_figure(
        &w.sim,
        &w.result,
        "‖e‖ and s over time, and the arm at the switches and at the end",
        &note,
    )
    .save(&dir.join("fig11_run.png"))?;
    if let Some(field) = s_map(&w.sim, gpu)? {
        let kernel = gpu.map(HeatmapKernel::new).transpose()?;
        let renderer = match &kernel {
            Some(k) => Renderer::Gpu(k),
            None => Renderer::Cpu,
        };
        path_figure(&w.result, &field, &renderer, &note)?.save(&dir.join("fig12_path.png"))?;
    }
    Ok(())
}

/// The comparison of two runs (Fig. 13 and a summary).
pub fn write_pair(dir: &Path, runs: &[(String, Written)], png: bool) -> anyhow::Result<()> {
    let (a, b) = (&runs[0], &runs[1]);
    let summary = json!({
        "runs": {
            a.0.clone(): {"max_e_norm": a.1.result.max_e_norm, "t_max_e_norm": a.1.result.t_max_e_norm, "rms_e_norm": a.1.result.rms_e_norm, "diverged": a.1.result.diverged},
            b.0.clone(): {"max_e_norm": b.1.result.max_e_norm, "t_max_e_norm": b.1.result.t_max_e_norm, "rms_e_norm": b.1.result.rms_e_norm, "diverged": b.1.result.diverged},
        },
        "max_e_ratio_with_over_without": b.1.result.max_e_norm / a.1.result.max_e_norm,
    });
    write_atomic(
        &dir.join("summary.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;
    if png {
        pair_runs_figure(
            [
                (&a.1.sim, &a.1.result, "without optimisation (k_{g} = 0)"),
                (&b.1.sim, &b.1.result, "with optimisation (k_{g} = −20)"),
            ],
            "Tracking a line under the force: ‖e‖ without and with optimisation of s",
            "forcesweep simulate --scenario paper-line: J\\bar, dt = 1 ms, RK4 with zero-order hold; f64 reference path",
        )
        .save(&dir.join("fig13_line.png"))?;
    }
    Ok(())
}
