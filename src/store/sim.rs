//! Writes the output directories of closed-loop runs: per run `trajectory.csv`, `summary.json`, `config.toml`
//! and the figures (Fig. 11, and Fig. 12 over an s map swept for it), and for a pair of runs their comparison
//! (`summary.json`, Fig. 13); and the one-line report of each run on stderr. Both `summary.json` forms are typed
//! once ([`RunSummary`], [`PairSummary`]), for writing and for reading back. Runs of either arm family are
//! written by the same code ([`write_run_of`]); only their figures differ ([`RunFigures`]: the planar Figs. 11–12,
//! or the URDF arm's Fig. 11 with two orthographic views).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use crate::cpu::control::WeightedPoint;
use crate::cpu::ik::{Axis, Grid};
use crate::cpu::kinematics::BodyPoint;
use crate::gpu::heatmap::HeatmapKernel;
use crate::gpu::Gpu;
use crate::model::SpatialArm;
use crate::model::{ChainPoint, Model};
use crate::render::heatmap::{Field, Renderer};
use crate::render::simfig::{pair_runs_figure, path_figure, run_figure, spatial_run_figure};
use crate::sim::{
    csv, run, AnySimConfig, InverseName, Sample, Sim, SimArm, SimConfig, SimResult, Switch,
    Trajectory,
};
use crate::sweep::{collect_field, SweepSpec};
use crate::util::{write_atomic, AtomicDir, InputError};

/// The outcome of one written run.
pub struct Written<const D: usize = 2, A: SimArm<D> = Model> {
    pub sim: Sim<D, A>,
    pub result: SimResult,
    pub elapsed_s: f64,
}

/// An arm family whose runs the store writes: its figures, and how `summary.json` names its points.
pub trait RunFigures<const D: usize>: SimArm<D> {
    /// A force point as `summary.json` writes it.
    type SummaryPoint: Clone + std::fmt::Debug + PartialEq + Serialize + serde::de::DeserializeOwned;
    /// The summary's form of `p`.
    fn summary_point(p: &Self::Point) -> Self::SummaryPoint;
    /// Writes the run's figures into `dir`.
    fn write_figures(
        cfg: &SimConfig<D>,
        w: &Written<D, Self>,
        dir: &Path,
        gpu: Option<&Gpu>,
    ) -> anyhow::Result<()>;
}

/// A planar force point as `summary.json` writes it: the link counted from 1 (as `--at` and every other output
/// count it), the distance in metres from that link's joint.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LinkPoint {
    pub link: usize,
    pub dist: f64,
}

impl RunFigures<2> for Model {
    type SummaryPoint = LinkPoint;
    fn summary_point(p: &BodyPoint) -> LinkPoint {
        LinkPoint {
            link: p.link + 1,
            dist: p.dist,
        }
    }
    fn write_figures(
        cfg: &SimConfig,
        w: &Written,
        dir: &Path,
        gpu: Option<&Gpu>,
    ) -> anyhow::Result<()> {
        write_run_figures(cfg, w, dir, gpu)
    }
}

impl RunFigures<3> for SpatialArm {
    type SummaryPoint = ChainPoint;
    fn summary_point(p: &ChainPoint) -> ChainPoint {
        *p
    }
    fn write_figures(
        cfg: &SimConfig<3>,
        w: &Written<3, SpatialArm>,
        dir: &Path,
        _: Option<&Gpu>,
    ) -> anyhow::Result<()> {
        let title = format!(
            "{}: ‖e‖ and s over time, and the arm at the switches and at the end",
            w.sim.arm.chain.name
        );
        spatial_run_figure(&w.sim, &w.result, &title, &note(cfg.inverse, w.sim.dt))
            .save(&dir.join("fig11_run.png"))
    }
}

/// Writes named runs into `out` (each into its subdirectory, "" for `out` itself; a planar pair also gets its
/// comparison), atomically; returns the directory written.
pub fn write_runs(
    out: &Path,
    force: bool,
    runs: &[(String, AnySimConfig)],
    every: usize,
    gpu: Option<&Gpu>,
    png: bool,
) -> anyhow::Result<PathBuf> {
    let t0 = Instant::now();
    let dir = AtomicDir::create(out, force)?;
    let mut written = Vec::new();
    let mut timings = Vec::new();
    for (name, cfg) in runs {
        let d = dir.path().join(name);
        // not create_dir_all: a partial removed by an interrupt must not be created again
        if !name.is_empty() {
            std::fs::create_dir(&d)?;
        }
        match cfg {
            AnySimConfig::Planar(c) => {
                let w = write_run(c, &d, every, gpu, png)?;
                report(name, &w);
                timings.push(RunTiming::of(name, &w));
                written.push((name.clone(), w));
            }
            AnySimConfig::Spatial(c) => {
                let w = write_run_of::<3, SpatialArm>(c, &d, every, gpu, png)?;
                report(name, &w);
                timings.push(RunTiming::of(name, &w));
            }
        }
    }
    if written.len() == 2 {
        write_pair(dir.path(), &written, png)?;
    }
    let figures = match (png, gpu) {
        (false, _) => "none".to_string(),
        (true, Some(g)) => g.describe(),
        (true, None) => "the CPU renderer".to_string(),
    };
    let device = format!("simulation: f64 reference (single thread); figures: {figures}");
    let run = SimRunJson {
        run: crate::util::provenance::RunJson {
            provenance: crate::util::provenance::Provenance::now(),
            device,
            elapsed_s: t0.elapsed().as_secs_f64(),
        },
        runs: timings,
    };
    write_atomic(
        &dir.path().join("run.json"),
        serde_json::to_string_pretty(&run)?.as_bytes(),
    )?;
    dir.commit()
}

/// The one-line report of a run (stderr).
pub fn report<const D: usize, A: SimArm<D>>(name: &str, w: &Written<D, A>) {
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

/// Runs one planar simulation and writes trajectory.csv, summary.json, config.toml and (with `png`) its figures.
pub fn write_run(
    cfg: &SimConfig,
    dir: &Path,
    every: usize,
    gpu: Option<&Gpu>,
    png: bool,
) -> anyhow::Result<Written> {
    write_run_of::<2, Model>(cfg, dir, every, gpu, png)
}

/// [`write_run`] for either arm family.
pub fn write_run_of<const D: usize, A: RunFigures<D>>(
    cfg: &SimConfig<D>,
    dir: &Path,
    every: usize,
    gpu: Option<&Gpu>,
    png: bool,
) -> anyhow::Result<Written<D, A>> {
    let sim = Sim::<D, A>::build(cfg)?;
    // a file arm is copied beside the config, which names the copy: the directory repeats its run from anywhere
    let recorded = write_arm_beside(cfg, dir)?;
    let t0 = Instant::now();
    let result = run(&sim, every);
    let w = Written {
        sim,
        result,
        elapsed_s: t0.elapsed().as_secs_f64(),
    };
    write_atomic(
        &dir.join("trajectory.csv"),
        csv(&w.result.rows, w.sim.arm.n(), D).as_bytes(),
    )?;
    write_atomic(
        &dir.join("config.toml"),
        toml::to_string(&recorded)?.as_bytes(),
    )?;
    write_sorted_json(&dir.join("summary.json"), &run_summary(&recorded, &w))?;
    if png {
        A::write_figures(cfg, &w, dir, gpu)?;
    }
    Ok(w)
}

/// Writes the arm of `cfg` into `dir` when it is a file (its loader's copy: `arm.toml` for a planar arm, the
/// URDF's bytes as `arm.urdf`) and returns the config naming that copy; a preset stays as it is.
fn write_arm_beside<const D: usize>(
    cfg: &SimConfig<D>,
    dir: &Path,
) -> anyhow::Result<SimConfig<D>> {
    if !crate::model::names_file(&cfg.arm) {
        return Ok(cfg.clone());
    }
    let loader = crate::model::load::loader(&cfg.arm);
    let name = loader.copy_name;
    let bytes = (loader.copy)(&cfg.arm).map_err(|e| InputError::in_config(e, "arm"))?;
    write_atomic(&dir.join(name), &bytes)?;
    Ok(SimConfig {
        arm: name.to_string(),
        ..cfg.clone()
    })
}

/// Where and why a run stopped early, as `summary.json` records it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DivergedRecord {
    pub reason: String,
    pub step: usize,
    pub t: f64,
}

/// What a run resolved its config into (the optimised points as the family's body points).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Resolved<P = LinkPoint> {
    pub dt: f64,
    pub optimised_points: Vec<WeightedPoint<P>>,
    pub q0: Vec<f64>,
    pub steps: usize,
    pub switches: Vec<Switch>,
}

/// `summary.json` of one run, typed once: written by [`write_run`], read by [`RunSummary::read`]. Keys are
/// written in sorted order (the file's layout since its first version). A pure function of the config: the
/// command line and the timing are in `run.json` ([`SimRunJson`]), so two identical runs write the same summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSummary<const D: usize = 2, P = LinkPoint> {
    pub diverged: Option<DivergedRecord>,
    pub forcesweep: String,
    pub input: SimConfig<D>,
    pub max_e_norm: f64,
    pub resolved: Resolved<P>,
    pub rms_e_norm: f64,
    pub samples: Vec<Sample>,
    pub steps_done: usize,
    pub t_max_e_norm: f64,
}

/// `run.json` of a `simulate` output: the provenance, the device, the whole elapsed time and each run's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimRunJson {
    #[serde(flatten)]
    pub run: crate::util::provenance::RunJson,
    pub runs: Vec<RunTiming>,
}

/// How long one run of a `simulate` output took (its name: "" for the output itself, or its subdirectory).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunTiming {
    pub name: String,
    pub steps: usize,
    pub elapsed_s: f64,
    pub steps_per_s: f64,
}

impl RunTiming {
    fn of<const D: usize, A: SimArm<D>>(name: &str, w: &Written<D, A>) -> RunTiming {
        RunTiming {
            name: name.to_string(),
            steps: w.result.steps,
            elapsed_s: w.elapsed_s,
            steps_per_s: w.result.steps as f64 / w.elapsed_s.max(1e-9),
        }
    }
}

/// One run of a pair, in the pair's `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PairRun {
    pub diverged: Option<DivergedRecord>,
    pub max_e_norm: f64,
    pub rms_e_norm: f64,
    pub t_max_e_norm: f64,
}

/// `summary.json` of a pair of runs (`paper-line`: without and with optimisation).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PairSummary {
    pub max_e_ratio_with_over_without: f64,
    pub runs: std::collections::BTreeMap<String, PairRun>,
}

fn diverged(r: &crate::sim::SimResult) -> Option<DivergedRecord> {
    r.diverged.as_ref().map(|d| DivergedRecord {
        reason: d.reason.clone(),
        step: d.step,
        t: d.t,
    })
}

/// Writes `value` as pretty JSON with every object's keys sorted (as `serde_json::Value` holds them).
fn write_sorted_json<T: Serialize>(path: &Path, value: &T) -> anyhow::Result<()> {
    let v = serde_json::to_value(value)?;
    write_atomic(path, serde_json::to_string_pretty(&v)?.as_bytes())
}

/// Reads a typed `summary.json` of a run directory.
fn read_json<T: serde::de::DeserializeOwned>(dir: &Path) -> anyhow::Result<T> {
    let path = dir.join("summary.json");
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("cannot read {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{}", path.display()))
}

impl RunSummary {
    /// The summary of a planar run written by `simulate`.
    pub fn read(dir: &Path) -> anyhow::Result<RunSummary> {
        read_json(dir)
    }
}

impl RunSummary<3, ChainPoint> {
    /// The summary of a URDF arm's run written by `simulate`.
    pub fn read_spatial(dir: &Path) -> anyhow::Result<RunSummary<3, ChainPoint>> {
        read_json(dir)
    }
}

impl PairSummary {
    /// The summary of a pair written by `simulate --scenario paper-line`.
    pub fn read(dir: &Path) -> anyhow::Result<PairSummary> {
        read_json(dir)
    }
}

/// summary.json of one run (also the summary the Python module returns beside a run's arrays).
pub fn run_summary<const D: usize, A: RunFigures<D>>(
    cfg: &SimConfig<D>,
    w: &Written<D, A>,
) -> RunSummary<D, A::SummaryPoint> {
    let (sim, result) = (&w.sim, &w.result);
    RunSummary {
        forcesweep: env!("CARGO_PKG_VERSION").into(),
        input: cfg.clone(),
        resolved: Resolved {
            q0: sim.q0.clone(),
            dt: sim.dt,
            steps: sim.steps,
            switches: sim.switches.clone(),
            optimised_points: sim
                .controller
                .points
                .iter()
                .map(|p| WeightedPoint {
                    at: A::summary_point(&p.at),
                    weight: p.weight,
                })
                .collect(),
        },
        samples: result.samples.clone(),
        max_e_norm: result.max_e_norm,
        t_max_e_norm: result.t_max_e_norm,
        rms_e_norm: result.rms_e_norm,
        steps_done: result.steps,
        diverged: diverged(result),
    }
}

/// The footnote of a run's figures.
fn note(inverse: InverseName, dt: f64) -> String {
    format!(
        "forcesweep simulate: {} inverse, dt = {} s, RK4 with zero-order hold; f64 reference path",
        match inverse {
            InverseName::Pinv => "J⁺",
            InverseName::Dyn => "J̄",
            InverseName::Weighted => "J_W⁺",
        }
        .replace('⁺', "^{+}")
        .replace("J̄", "J\\bar"),
        dt
    )
}

/// Fig. 11 (fig11_run.png) and, where there is an s map for the run, Fig. 12 (fig12_path.png).
fn write_run_figures(
    cfg: &SimConfig,
    w: &Written,
    dir: &Path,
    gpu: Option<&Gpu>,
) -> anyhow::Result<()> {
    let note = note(cfg.inverse, w.sim.dt);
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
    let run = |w: &Written| PairRun {
        diverged: diverged(&w.result),
        max_e_norm: w.result.max_e_norm,
        rms_e_norm: w.result.rms_e_norm,
        t_max_e_norm: w.result.t_max_e_norm,
    };
    let summary = PairSummary {
        runs: [(a.0.clone(), run(&a.1)), (b.0.clone(), run(&b.1))].into(),
        max_e_ratio_with_over_without: b.1.result.max_e_norm / a.1.result.max_e_norm,
    };
    write_sorted_json(&dir.join("summary.json"), &summary)?;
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
