//! `forcesweep bench`: throughput figures (never asserted in tests; quoted in the README).

use std::time::Instant;

use clap::{Args, Subcommand};
use nalgebra::Vector2;
use serde_json::json;

use crate::cpu::ik::{Axis, Grid};
use crate::cpu::BodyPoint;
use crate::gpu::sweep::SweepKernel;
use crate::gpu::{Gpu, GpuOptions};
use crate::model::Model;
use crate::sweep::reference::Reference;
use crate::sweep::{run, SweepSpec};

#[derive(Debug, Args)]
pub struct Bench {
    #[command(subcommand)]
    pub what: What,
}

#[derive(Debug, Subcommand)]
pub enum What {
    /// Configurations per second of the paper sweep (cells × 2 branches / wall time; one force point, all five
    /// measures and the summary reductions; warm-up excluded).
    Sweep(BenchSweep),
    /// Rollout-steps per second of the single-threaded f64 closed loop (paper-hold with k_g = −20 from t = 0,
    /// so ∇s and φ̇ are evaluated at every step).
    Simulate(BenchSimulate),
    /// Rollout-steps per second of GPU rollouts (paper-hold controller, ∇s and φ̇ every step) and of the f64 path.
    Rollouts(BenchRollouts),
}

#[derive(Debug, Args)]
pub struct BenchRollouts {
    /// Rollouts on the GPU path.
    #[arg(long, default_value_t = 4096)]
    pub rollouts: usize,
    /// Simulated seconds per rollout (1 ms steps).
    #[arg(long, default_value_t = 0.5)]
    pub seconds: f64,
    /// Rollouts on the CPU path (rayon).
    #[arg(long, default_value_t = 32)]
    pub cpu_rollouts: usize,
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub gpu_opts: GpuOptions,
}

impl BenchRollouts {
    pub fn run(self) -> anyhow::Result<()> {
        use crate::montecarlo::{run_batch, Exec, Study, StudyConfig};
        // paper-hold: fixed q0 and force point, random force directions, k_g = −20 from t = 0
        let mk = |count: usize| -> anyhow::Result<Study> {
            let mut cfg = StudyConfig {
                rollouts: count,
                paired: false,
                duration: self.seconds,
                ..Default::default()
            };
            cfg.force.link = Some(crate::montecarlo::Dist::Fixed(2.0));
            cfg.force.position = crate::montecarlo::Dist::Fixed(1.0);
            Study::new(cfg)
        };
        let hidden = indicatif::ProgressBar::hidden();
        let mut out = serde_json::Map::new();
        if let Some(gpu) = Gpu::new(&self.gpu_opts)? {
            let study = mk(self.rollouts)?;
            let ks: Vec<usize> = (0..study.cfg.rollouts).collect();
            // the kernel is compiled once; a short warm-up run is excluded from the figure
            let exec = Exec::new(&study, Some(&gpu))?;
            run_batch(&study, &(0..32).collect::<Vec<_>>(), &exec, &hidden)?;
            let t = Instant::now();
            let (rows, _) = run_batch(&study, &ks, &exec, &hidden)?;
            let dt = t.elapsed().as_secs_f64();
            let steps = rows.len() as f64 * (study.templates[0].steps as f64 + 1.0);
            out.insert(
                "gpu".into(),
                json!({
                    "steps_per_s": steps / dt,
                    "adapter": gpu.describe(),
                    "rollouts": rows.len(),
                    "steps_per_rollout": study.templates[0].steps + 1,
                    "elapsed_s": dt,
                    "note": "every rollout optimises s (k_g = −20 from t = 0): ∇s and φ̇ at every step",
                }),
            );
        } else {
            eprintln!(
                "notice: {}; GPU figure skipped",
                crate::gpu::NO_ADAPTER_HINT
            );
            out.insert("gpu".into(), serde_json::Value::Null);
        }
        let study = mk(self.cpu_rollouts)?;
        let ks: Vec<usize> = (0..study.cfg.rollouts).collect();
        let t = Instant::now();
        let (rows, _) = run_batch(&study, &ks, &Exec::Cpu, &hidden)?;
        let dt = t.elapsed().as_secs_f64();
        let steps = rows.len() as f64 * (study.templates[0].steps as f64 + 1.0);
        out.insert(
            "cpu".into(),
            json!({"steps_per_s": steps / dt, "rollouts": rows.len(), "threads": rayon::current_num_threads(), "elapsed_s": dt}),
        );
        let v = serde_json::Value::Object(out);
        if self.json {
            println!("{}", serde_json::to_string_pretty(&v)?);
        } else {
            if let Some(g) = v.get("gpu").filter(|g| !g.is_null()) {
                println!(
                    "gpu: {:.3} M rollout-steps/s ({} rollouts) on {}",
                    g["steps_per_s"].as_f64().unwrap_or(0.0) / 1e6,
                    g["rollouts"],
                    g["adapter"].as_str().unwrap_or("")
                );
            }
            println!(
                "cpu: {:.3} M rollout-steps/s (f64, {} threads)",
                v["cpu"]["steps_per_s"].as_f64().unwrap_or(0.0) / 1e6,
                v["cpu"]["threads"]
            );
        }
        Ok(())
    }
}

#[derive(Debug, Args)]
pub struct BenchSimulate {
    /// Simulated seconds (1 ms steps).
    #[arg(long, default_value_t = 1.0)]
    pub seconds: f64,
    /// Timed repetitions; the figure is their median.
    #[arg(long, default_value_t = 3)]
    pub repeat: usize,
    #[arg(long)]
    pub json: bool,
}

impl BenchSimulate {
    pub fn run(self) -> anyhow::Result<()> {
        use crate::sim::{GainStep, Sim, SimConfig};
        let cfg = SimConfig {
            duration: self.seconds,
            gain: vec![GainStep { t: 0.0, kg: -20.0 }],
            ..SimConfig::paper_hold()
        };
        let sim = Sim::new(&cfg)?;
        let mut times = Vec::new();
        let mut steps = 0;
        for _ in 0..self.repeat.max(1) {
            let t = Instant::now();
            let res = crate::sim::run(&sim, 1000);
            times.push(t.elapsed().as_secs_f64());
            steps = res.steps;
        }
        times.sort_by(f64::total_cmp);
        let v = json!({
            "cpu": {
                "steps_per_s": steps as f64 / median(&times),
                "best_steps_per_s": steps as f64 / times[0],
                "steps": steps,
                "threads": 1,
                "controller": "eq. 33, J̄, ∇s and φ̇ by central differences every step",
            }
        });
        if self.json {
            println!("{}", serde_json::to_string_pretty(&v)?);
        } else {
            println!(
                "simulate: {:.0} steps/s (median of {}; best {:.0}) on one core, f64, full controller every step",
                v["cpu"]["steps_per_s"].as_f64().unwrap_or(0.0),
                times.len(),
                v["cpu"]["best_steps_per_s"].as_f64().unwrap_or(0.0)
            );
        }
        Ok(())
    }
}

#[derive(Debug, Args)]
pub struct BenchSweep {
    /// Cells per axis on the GPU path.
    #[arg(long, default_value_t = 2048)]
    pub grid: usize,
    /// Cells per axis on the CPU path (kept smaller: it is ~100× slower).
    #[arg(long, default_value_t = 256)]
    pub cpu_grid: usize,
    /// Skip the CPU path.
    #[arg(long)]
    pub no_cpu: bool,
    /// Timed repetitions of each path; the figure is their median (this machine's speed varies run to run).
    #[arg(long, default_value_t = 5)]
    pub repeat: usize,
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub gpu_opts: GpuOptions,
}

fn paper_spec(grid: usize) -> SweepSpec {
    let model = Model::paper();
    let at = BodyPoint::end_of(&model, 1);
    let pi = std::f64::consts::PI;
    SweepSpec {
        model,
        target: Vector2::new(0.0, 2.2),
        grid: Grid {
            axes: vec![
                Axis {
                    lo: -pi,
                    hi: pi,
                    count: grid
                };
                2
            ],
        },
        points: vec![at],
        force_dir: Vector2::new(1.0, 0.0),
    }
}

impl Bench {
    pub fn run(self) -> anyhow::Result<()> {
        match self.what {
            What::Sweep(b) => b.run(),
            What::Simulate(b) => b.run(),
            What::Rollouts(b) => b.run(),
        }
    }
}

fn median(sorted: &[f64]) -> f64 {
    sorted[sorted.len() / 2]
}

impl BenchSweep {
    /// Runs `f` `repeat` times; returns the sorted wall times and the last result.
    fn timed<T>(&self, mut f: impl FnMut() -> anyhow::Result<T>) -> anyhow::Result<(Vec<f64>, T)> {
        let mut times = Vec::new();
        let mut last = None;
        for _ in 0..self.repeat.max(1) {
            let t = Instant::now();
            last = Some(f()?);
            times.push(t.elapsed().as_secs_f64());
        }
        times.sort_by(f64::total_cmp);
        Ok((times, last.expect("at least one repetition")))
    }

    pub fn run(self) -> anyhow::Result<()> {
        let mut out = serde_json::Map::new();
        if let Some(gpu) = Gpu::new(&self.gpu_opts)? {
            let spec = paper_spec(self.grid);
            let mut engine = SweepKernel::new(&gpu, &spec, false)?;
            // warm-up: pipeline compilation and first dispatch
            let warm = paper_spec(64);
            run(&warm, &mut engine, &mut [], false)?;
            let (times, passes) =
                self.timed(|| run(&spec, &mut engine, &mut [], false).map(|r| r.passes))?;
            let configs = 2.0 * spec.cells() as f64;
            out.insert(
                "gpu".into(),
                json!({
                    "configs_per_s": configs / median(&times),
                    "best_configs_per_s": configs / times[0],
                    "adapter": gpu.describe(),
                    "grid": self.grid,
                    "configurations": configs,
                    "elapsed_s": median(&times),
                    "repeats": times.len(),
                    "passes": passes,
                }),
            );
        } else {
            eprintln!(
                "notice: {}; GPU figure skipped",
                crate::gpu::NO_ADAPTER_HINT
            );
            out.insert("gpu".into(), serde_json::Value::Null);
        }
        if !self.no_cpu {
            let spec = paper_spec(self.cpu_grid);
            let mut engine = Reference::new(&spec);
            run(&paper_spec(16), &mut engine, &mut [], false)?;
            let (times, _) = self.timed(|| run(&spec, &mut engine, &mut [], false).map(|_| ()))?;
            let configs = 2.0 * spec.cells() as f64;
            out.insert(
                "cpu".into(),
                json!({
                    "configs_per_s": configs / median(&times),
                    "best_configs_per_s": configs / times[0],
                    "grid": self.cpu_grid,
                    "threads": rayon::current_num_threads(),
                    "configurations": configs,
                    "elapsed_s": median(&times),
                    "repeats": times.len(),
                }),
            );
        }
        let v = serde_json::Value::Object(out);
        if self.json {
            println!("{}", serde_json::to_string_pretty(&v)?);
        } else {
            if let Some(g) = v.get("gpu").filter(|g| !g.is_null()) {
                println!(
                    "gpu: {:.2} M configurations/s (median of {}; best {:.2} M/s) on {} ({}² grid, {:.3} s)",
                    g["configs_per_s"].as_f64().unwrap_or(0.0) / 1e6,
                    self.repeat,
                    g["best_configs_per_s"].as_f64().unwrap_or(0.0) / 1e6,
                    g["adapter"].as_str().unwrap_or(""),
                    self.grid,
                    g["elapsed_s"].as_f64().unwrap_or(0.0)
                );
            }
            if let Some(c) = v.get("cpu") {
                println!(
                    "cpu: {:.3} M configurations/s (f64 reference, {} threads, {}² grid)",
                    c["configs_per_s"].as_f64().unwrap_or(0.0) / 1e6,
                    c["threads"],
                    self.cpu_grid
                );
            }
        }
        Ok(())
    }
}
