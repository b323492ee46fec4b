//! `forcesweep simulate`: closed-loop runs of the eq. 33 controller on the f64 reference path (`crate::sim`), with
//! the paper's two scenarios as presets.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context};
use clap::Args;
use nalgebra::Vector2;
use serde_json::json;

use crate::cpu::ik::{Axis, Grid};
use crate::gpu::heatmap::HeatmapKernel;
use crate::gpu::{Gpu, GpuOptions};
use crate::render::heatmap::{Field, Renderer};
use crate::render::simfig::{pair_runs_figure, path_figure, run_figure};
use crate::sim::{csv, run, InverseName, Sim, SimConfig, SimResult, Trajectory};
use crate::sweep::{collect_field, SweepSpec};
use crate::util::write_atomic;
use crate::util::AtomicDir;

#[derive(Debug, Args)]
pub struct Simulate {
    /// A simulation config (TOML; keys in the README).
    #[arg(long, conflicts_with = "scenario")]
    pub config: Option<PathBuf>,
    /// A preset: paper-hold (Figs. 11–12) or paper-line (Fig. 13: with and without optimisation).
    #[arg(long, value_parser = ["paper-hold", "paper-line"])]
    pub scenario: Option<String>,
    /// Generalized inverse of the controller (overrides the config).
    #[arg(long, value_parser = ["pinv", "dyn", "weighted"])]
    pub inverse: Option<String>,
    /// Log every K-th step (and the last).
    #[arg(long, default_value_t = 1)]
    pub every: usize,
    /// Output directory [default: outputs/simulate].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Replace an existing output directory.
    #[arg(long)]
    pub force: bool,
    /// Skip the PNGs.
    #[arg(long)]
    pub no_png: bool,
    /// Draw the s map of Fig. 12 with the f64 path and the CPU renderer.
    #[arg(long)]
    pub cpu: bool,
    #[arg(long, conflicts_with = "cpu")]
    pub gpu: bool,
    #[command(flatten)]
    pub gpu_opts: GpuOptions,
}

/// The outcome of one written run.
pub struct Written {
    pub sim: Sim,
    pub result: SimResult,
    pub elapsed_s: f64,
}

impl Simulate {
    fn configs(&self) -> anyhow::Result<Vec<(String, SimConfig)>> {
        let mut runs = match (&self.config, self.scenario.as_deref()) {
            (Some(path), None) => {
                let text = std::fs::read_to_string(path)
                    .with_context(|| format!("--config {}: cannot read", path.display()))?;
                vec![(
                    String::new(),
                    SimConfig::from_toml(&text, &path.display().to_string())?,
                )]
            }
            (None, Some("paper-hold")) => vec![(String::new(), SimConfig::paper_hold())],
            (None, Some("paper-line")) => vec![
                ("without".to_string(), SimConfig::paper_line(0.0)),
                ("with".to_string(), SimConfig::paper_line(-20.0)),
            ],
            _ => bail!("give --config FILE.toml or --scenario paper-hold|paper-line"),
        };
        if let Some(inv) = &self.inverse {
            for (_, c) in runs.iter_mut() {
                c.inverse = match inv.as_str() {
                    "pinv" => InverseName::Pinv,
                    "weighted" => InverseName::Weighted,
                    _ => InverseName::Dyn,
                };
            }
        }
        Ok(runs)
    }

    pub fn run(self) -> anyhow::Result<()> {
        let runs = self.configs()?;
        // validate every config before writing anything
        for (_, c) in &runs {
            Sim::new(c)?;
        }
        let gpu = if self.no_png {
            None
        } else {
            super::open_gpu(self.cpu, self.gpu, &self.gpu_opts)?
        };
        let out = self
            .out
            .clone()
            .unwrap_or_else(|| PathBuf::from("outputs/simulate"));
        let dir = AtomicDir::create(&out, self.force)?;
        let mut written = Vec::new();
        for (name, cfg) in &runs {
            let d = dir.path().join(name);
            std::fs::create_dir_all(&d)?;
            let w = write_run(cfg, &d, self.every, gpu.as_ref(), !self.no_png)?;
            report(name, &w);
            written.push((name.clone(), w));
        }
        if written.len() == 2 {
            write_pair(dir.path(), &written, !self.no_png)?;
        }
        let final_dir = dir.commit()?;
        eprintln!("simulate → {}", final_dir.display());
        Ok(())
    }
}

fn report(name: &str, w: &Written) {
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
    let spec = SweepSpec {
        model: sim.model.clone(),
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
        points: sim.controller.points.iter().map(|p| p.at).collect(),
        force_dir: Vector2::new(1.0, 0.0),
    };
    let branch = if sim.q0[n - 1] >= 0.0 { 0 } else { 1 };
    let mut engine = crate::store::sweep_engine(gpu, &spec, false)?;
    let mut values = vec![0f32; spec.cells()];
    for (k, p) in sim.controller.points.iter().enumerate() {
        let f = collect_field(&spec, engine.as_mut(), branch, k, 4)?;
        for (v, x) in values.iter_mut().zip(f) {
            *v += p.weight as f32 * x;
        }
    }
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
    let elapsed_s = t0.elapsed().as_secs_f64();
    write_atomic(
        &dir.join("trajectory.csv"),
        csv(&result.rows, sim.model.n()).as_bytes(),
    )?;
    write_atomic(&dir.join("config.toml"), toml::to_string(cfg)?.as_bytes())?;
    let summary = json!({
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
    });
    write_atomic(
        &dir.join("summary.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;
    if png {
        let note = format!(
            "forcesweep simulate: {} inverse, dt = {} s, RK4 with zero-order hold; f64 reference path",
            match cfg.inverse {
                InverseName::Pinv => "J⁺",
                InverseName::Dyn => "J̄",
                InverseName::Weighted => "J_W⁺",
            }
            .replace('⁺', "^{+}")
            .replace("J̄", "J\\bar"),
            sim.dt
        );
        run_figure(
            &sim,
            &result,
            "‖e‖ and s over time, and the arm at the switches and at the end",
            &note,
        )
        .save(&dir.join("fig11_run.png"))?;
        if let Some(field) = s_map(&sim, gpu)? {
            let kernel = gpu.map(HeatmapKernel::new).transpose()?;
            let renderer = match &kernel {
                Some(k) => Renderer::Gpu(k),
                None => Renderer::Cpu,
            };
            path_figure(&result, &field, &renderer, &note)?.save(&dir.join("fig12_path.png"))?;
        }
    }
    Ok(Written {
        sim,
        result,
        elapsed_s,
    })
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
