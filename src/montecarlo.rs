//! Monte Carlo force studies: thousands of disturbed rollouts, each disturbance run **paired** without and with
//! optimisation of s (and per inverse if asked), on the GPU ([`crate::gpu::rollout`]) or on the f64 path
//! ([`crate::sim`], rayon across rollouts).
//!
//! **Determinism.** Disturbance k is drawn from its own ChaCha8 stream (seed, stream k), in a fixed order (free
//! joints — redrawn until the target is reachable — branch, link, position, magnitude, direction, onset,
//! duration), so it does not depend on the batch size, on resuming, or on how a study is split into shards.
//! Rollout index = (k · inverses + i) · 2 + optimised.
//!
//! **Faults.** A diverging rollout is flagged (time and reason) and the rest of its batch goes on. Batches of
//! disturbances are written atomically into `DIR.partial/batches/` as they finish; a killed run leaves them
//! there and `--resume` computes only the missing ones, giving the same outputs as an uninterrupted run.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use indicatif::{ProgressBar, ProgressStyle};
use nalgebra::Vector2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::cpu::control::PhiDot;
use crate::cpu::ik::{solve_last_two, Branch};
use crate::cpu::kinematics::BodyPoint;
use crate::gpu::rollout::{
    params, reason, GpuRolloutIn, RolloutKernel, FLAG_COMP_FRICTION, FLAG_DYN, FLAG_PHI_DOT_ZERO,
};
use crate::gpu::Gpu;
use crate::model::Model;
use crate::sim::{
    run as sim_run, step_at, ForceSpec, Gain, GainStep, Initial, InverseName, OptimisePoint, Sim,
    SimConfig, TrajectorySpec,
};
use crate::util::write_atomic;

/// A random quantity: a number, `{ uniform = [lo, hi] }`, `{ normal = [mean, sd] }` or `{ choice = [a, b, …] }`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Dist {
    Fixed(f64),
    Uniform { uniform: [f64; 2] },
    Normal { normal: [f64; 2] },
    Choice { choice: Vec<f64> },
}

impl Dist {
    fn check(&self, key: &str) -> anyhow::Result<()> {
        let ok = match self {
            Dist::Fixed(v) => v.is_finite(),
            Dist::Uniform { uniform: [a, b] } => a.is_finite() && b.is_finite() && a <= b,
            Dist::Normal { normal: [m, s] } => m.is_finite() && s.is_finite() && *s >= 0.0,
            Dist::Choice { choice } => !choice.is_empty() && choice.iter().all(|v| v.is_finite()),
        };
        if !ok {
            bail!("{key} = {self:?}: not a valid distribution (finite values, lo ≤ hi, sd ≥ 0, a non-empty choice)");
        }
        Ok(())
    }

    fn sample(&self, r: &mut ChaCha8Rng) -> f64 {
        match self {
            Dist::Fixed(v) => *v,
            Dist::Uniform { uniform: [a, b] } => a + (b - a) * r.gen::<f64>(),
            Dist::Normal { normal: [m, s] } => {
                // Box–Muller, two uniforms per draw
                let (u1, u2): (f64, f64) = (r.gen::<f64>().max(f64::MIN_POSITIVE), r.gen());
                m + s * (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
            }
            Dist::Choice { choice } => choice[r.gen_range(0..choice.len())],
        }
    }
}

/// The free joints of the initial configuration: one distribution for all, or one each.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum QFree {
    Each(Vec<Dist>),
    All(Dist),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BranchChoice {
    Plus,
    Minus,
    Random,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialDist {
    /// Free joints q1…q_{n−2}; the last two are solved onto the trajectory's start (redrawn where unreachable).
    pub q_free: QFree,
    pub branch: BranchChoice,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ForceDist {
    /// |F₀| (N).
    pub magnitude: Dist,
    /// Direction of F₀, degrees from +x.
    pub direction: Dist,
    /// Link of A_F, from 1 (default: every link equally likely).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub link: Option<Dist>,
    /// Position of A_F along its link, as a fraction of the link's length.
    pub position: Dist,
    /// Onset (s).
    pub onset: Dist,
    /// How long the force lasts (s); absent: to the end.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub duration: Option<Dist>,
}

fn d_arm() -> String {
    "paper".into()
}
fn d_dt() -> f64 {
    1e-3
}
fn d_duration() -> f64 {
    3.0
}
fn d_seed() -> u64 {
    1
}
fn d_rollouts() -> usize {
    1024
}
fn d_inverses() -> Vec<InverseName> {
    vec![InverseName::Dyn]
}
fn d_kp() -> Gain {
    Gain::Scalar(1000.0)
}
fn d_kv() -> Gain {
    Gain::Scalar(80.0)
}
fn d_kn() -> Gain {
    Gain::Scalar(50.0)
}
fn d_phi_dot() -> PhiDot {
    PhiDot::Hessian
}
fn d_kg() -> f64 {
    -20.0
}
fn d_paired() -> bool {
    true
}
fn d_optimise() -> Vec<String> {
    vec!["2:1.0".into()]
}
fn d_every() -> usize {
    10
}
fn d_batch() -> usize {
    512
}
fn d_trajectory() -> TrajectorySpec {
    TrajectorySpec::Hold { point: [0.0, 2.2] }
}
fn d_initial() -> InitialDist {
    InitialDist {
        q_free: QFree::Each(vec![Dist::Fixed(2.2), Dist::Fixed(-1.2)]),
        branch: BranchChoice::Minus,
    }
}
fn d_force() -> ForceDist {
    ForceDist {
        magnitude: Dist::Fixed(100.0),
        direction: Dist::Uniform {
            uniform: [0.0, 360.0],
        },
        link: None,
        position: Dist::Uniform {
            uniform: [0.05, 1.0],
        },
        onset: Dist::Fixed(0.2),
        duration: None,
    }
}

/// A study, as written in `--config` (every key optional; the defaults are the paper's case with random force
/// directions and application points).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudyConfig {
    #[serde(default = "d_arm")]
    pub arm: String,
    #[serde(default = "d_dt")]
    pub dt: f64,
    #[serde(default = "d_duration")]
    pub duration: f64,
    #[serde(default = "d_seed")]
    pub seed: u64,
    /// Number of disturbances; each is run without and with optimisation, per inverse.
    #[serde(default = "d_rollouts")]
    pub rollouts: usize,
    #[serde(default = "d_inverses")]
    pub inverses: Vec<InverseName>,
    #[serde(default = "d_kp")]
    pub kp: Gain,
    #[serde(default = "d_kv")]
    pub kv: Gain,
    #[serde(default = "d_kn")]
    pub kn: Gain,
    #[serde(default)]
    pub compensate_friction: bool,
    #[serde(default = "d_phi_dot")]
    pub phi_dot: PhiDot,
    /// k_g of the optimised runs (the paired runs have k_g = 0).
    #[serde(default = "d_kg")]
    pub kg: f64,
    /// Run every disturbance twice, without and with optimisation (false: only with).
    #[serde(default = "d_paired")]
    pub paired: bool,
    /// When the optimisation starts (s).
    #[serde(default)]
    pub kg_on: f64,
    /// The points of S (weight 1 each), LINK:DIST.
    #[serde(default = "d_optimise")]
    pub optimise: Vec<String>,
    /// Disturbances whose decimated trajectories are written (all their runs).
    #[serde(default)]
    pub save_trajectories: Vec<usize>,
    #[serde(default = "d_every")]
    pub trajectory_every: usize,
    /// Disturbances per batch (the unit of progress on disk).
    #[serde(default = "d_batch")]
    pub batch: usize,
    #[serde(default = "d_trajectory")]
    pub trajectory: TrajectorySpec,
    #[serde(default = "d_initial")]
    pub initial: InitialDist,
    #[serde(default = "d_force")]
    pub force: ForceDist,
}

impl Default for StudyConfig {
    fn default() -> Self {
        toml::from_str("").expect("every key has a default")
    }
}

/// One drawn disturbance.
#[derive(Debug, Clone, PartialEq)]
pub struct Disturbance {
    pub k: usize,
    pub q0: Vec<f64>,
    pub at: BodyPoint,
    pub force: Vector2<f64>,
    pub magnitude: f64,
    pub direction_deg: f64,
    pub onset: f64,
    pub off: Option<f64>,
}

/// A resolved study.
#[derive(Clone)]
pub struct Study {
    pub cfg: StudyConfig,
    pub model: Model,
    /// The template simulation of each inverse (its force, q0 and gains are replaced per rollout).
    pub templates: Vec<Sim>,
    /// ∇S step (0: analytic) and the step of its derivative along q̇ on the f64 path (the defaults of
    /// `crate::cpu::control`; validation also runs the GPU's).
    pub cd_steps: (f64, f64),
}

impl Study {
    pub fn new(cfg: StudyConfig) -> anyhow::Result<Study> {
        let model = Model::from_spec(&cfg.arm).map_err(|e| anyhow::anyhow!("arm: {e:#}"))?;
        let n = model.n();
        if n < 3 {
            bail!("arm: a study needs a redundant arm (at least 3 links), this one has {n}");
        }
        if cfg.rollouts == 0 {
            bail!("rollouts = 0: at least one disturbance is needed");
        }
        if cfg.inverses.is_empty() {
            bail!("inverses = []: give at least one of \"pinv\", \"dyn\"");
        }
        if cfg.inverses.contains(&InverseName::Weighted) {
            bail!(
                "inverses: \"weighted\" needs a weight matrix per study; use \"pinv\" or \"dyn\""
            );
        }
        if cfg.batch == 0 || cfg.trajectory_every == 0 {
            bail!("batch and trajectory_every must be ≥ 1");
        }
        if !cfg.kg.is_finite() || !cfg.kg_on.is_finite() || cfg.kg_on < 0.0 {
            bail!(
                "kg = {}, kg_on = {}: must be finite, kg_on ≥ 0",
                cfg.kg,
                cfg.kg_on
            );
        }
        for (key, d) in [
            ("force.magnitude", &cfg.force.magnitude),
            ("force.direction", &cfg.force.direction),
            ("force.position", &cfg.force.position),
            ("force.onset", &cfg.force.onset),
        ] {
            d.check(key)?;
        }
        if let Some(d) = &cfg.force.link {
            d.check("force.link")?;
            let values: Vec<f64> = match d {
                Dist::Fixed(v) => vec![*v],
                Dist::Choice { choice } => choice.clone(),
                _ => bail!("force.link: a link number or {{ choice = [...] }}"),
            };
            if let Some(v) = values
                .iter()
                .find(|v| v.fract() != 0.0 || **v < 1.0 || **v > n as f64)
            {
                bail!("force.link: {v} is not a link of the {n}-link arm (1…{n})");
            }
        }
        if let Some(d) = &cfg.force.duration {
            d.check("force.duration")?;
        }
        match &cfg.initial.q_free {
            QFree::Each(v) if v.len() != n - 2 => bail!(
                "initial.q_free: {} entries, the arm has {} free joints",
                v.len(),
                n - 2
            ),
            QFree::Each(v) => {
                for (i, d) in v.iter().enumerate() {
                    d.check(&format!("initial.q_free[{i}]"))?;
                }
            }
            QFree::All(d) => d.check("initial.q_free")?,
        }
        let mut templates = Vec::new();
        for &inv in &cfg.inverses {
            templates.push(Sim::new(&Self::sim_config(
                &cfg,
                inv,
                &vec![0.0; n],
                None,
                false,
            ))?);
        }
        // the template's q0 is a placeholder: check the trajectory's start can be reached at all by one draw
        let study = Study {
            cfg,
            model,
            templates,
            cd_steps: (
                crate::cpu::control::GRAD_STEP,
                crate::cpu::control::HESS_STEP,
            ),
        };
        study.disturbance(0)?;
        Ok(study)
    }

    fn sim_config(
        cfg: &StudyConfig,
        inv: InverseName,
        q0: &[f64],
        d: Option<&Disturbance>,
        optimised: bool,
    ) -> SimConfig {
        SimConfig {
            arm: cfg.arm.clone(),
            dt: cfg.dt,
            duration: cfg.duration,
            inverse: inv,
            weights: None,
            controller: crate::cpu::control::ControllerConfig {
                kp: cfg.kp.clone(),
                kv: cfg.kv.clone(),
                kn: cfg.kn.clone(),
                k: None,
                compensate_friction: cfg.compensate_friction,
                phi_dot: cfg.phi_dot,
                ..Default::default()
            },
            initial: Initial {
                q: Some(q0.to_vec()),
                ..Initial::default()
            },
            trajectory: cfg.trajectory.clone(),
            forces: d
                .map(|d| ForceSpec {
                    at: format!("{}:{}", d.at.link + 1, d.at.dist),
                    force: [d.force.x, d.force.y],
                    on: d.onset,
                    off: d.off,
                })
                .into_iter()
                .collect(),
            optimise: cfg
                .optimise
                .iter()
                .map(|a| OptimisePoint {
                    at: a.clone(),
                    weight: 1.0,
                })
                .collect(),
            gain: vec![GainStep {
                t: cfg.kg_on,
                kg: if optimised { cfg.kg } else { 0.0 },
            }],
        }
    }

    /// Disturbance k, from its own random stream.
    pub fn disturbance(&self, k: usize) -> anyhow::Result<Disturbance> {
        let cfg = &self.cfg;
        let n = self.model.n();
        let mut r = ChaCha8Rng::seed_from_u64(cfg.seed);
        r.set_stream(k as u64);
        let x0 = self.templates[0].trajectory.at(0.0).x;
        let mut q0 = None;
        for _ in 0..10_000 {
            let free: Vec<f64> = match &cfg.initial.q_free {
                QFree::Each(v) => v.iter().map(|d| d.sample(&mut r)).collect(),
                QFree::All(d) => (0..n - 2).map(|_| d.sample(&mut r)).collect(),
            };
            let branch = match cfg.initial.branch {
                BranchChoice::Plus => Branch::Plus,
                BranchChoice::Minus => Branch::Minus,
                BranchChoice::Random => {
                    if r.gen::<bool>() {
                        Branch::Plus
                    } else {
                        Branch::Minus
                    }
                }
            };
            if let Ok(q) = solve_last_two(&self.model, &free, x0, branch) {
                q0 = Some(q);
                break;
            }
        }
        let q0 = q0.ok_or_else(|| {
            anyhow::anyhow!(
                "initial.q_free: no draw in 10000 reaches the trajectory's start {:?}",
                [x0.x, x0.y]
            )
        })?;
        let link = match &cfg.force.link {
            Some(d) => d.sample(&mut r) as usize - 1,
            None => r.gen_range(0..n),
        };
        let frac = cfg.force.position.sample(&mut r).clamp(0.0, 1.0);
        let at = BodyPoint {
            link,
            dist: frac * self.model.links[link].length,
        };
        let magnitude = cfg.force.magnitude.sample(&mut r);
        let direction_deg = cfg.force.direction.sample(&mut r);
        let a = direction_deg.to_radians();
        let onset = cfg.force.onset.sample(&mut r).max(0.0);
        let off = cfg
            .force
            .duration
            .as_ref()
            .map(|d| onset + d.sample(&mut r).max(0.0));
        Ok(Disturbance {
            k,
            q0,
            at,
            force: magnitude * Vector2::new(a.cos(), a.sin()),
            magnitude,
            direction_deg,
            onset,
            off,
        })
    }

    /// The rollouts of disturbance k: (index, inverse position, optimised).
    pub fn variants(&self, k: usize) -> Vec<(usize, usize, bool)> {
        let ni = self.cfg.inverses.len();
        (0..ni)
            .flat_map(|i| [false, true].map(|o| ((k * ni + i) * 2 + o as usize, i, o)))
            .filter(|v| self.cfg.paired || v.2)
            .collect()
    }

    /// The f64 simulation of one rollout.
    pub fn sim(&self, d: &Disturbance, inv: usize, optimised: bool) -> anyhow::Result<Sim> {
        let mut sim = Sim::new(&Self::sim_config(
            &self.cfg,
            self.cfg.inverses[inv],
            &d.q0,
            Some(d),
            optimised,
        ))?;
        sim.controller.gradient = crate::cpu::control::Gradient::from_step(self.cd_steps.0);
        sim.controller.hess_step = self.cd_steps.1;
        Ok(sim)
    }
}

/// One rollout's outcome: the row of `rollouts.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    pub index: usize,
    pub disturbance: usize,
    pub inverse: String,
    pub optimised: bool,
    pub link: usize,
    pub dist: f64,
    pub fx: f64,
    pub fy: f64,
    pub magnitude: f64,
    pub direction_deg: f64,
    pub onset: f64,
    pub off: f64,
    pub q0: Vec<f64>,
    pub max_e: f64,
    pub t_max_e: f64,
    pub rms_e: f64,
    pub final_e: f64,
    /// ‖e‖ and s at the force's onset, the k_g step, the force's end and the end.
    pub e_at: [f64; 4],
    pub s_at: [f64; 4],
    pub diverged: bool,
    pub diverged_t: f64,
    pub reason: String,
}

fn inverse_name(i: InverseName) -> &'static str {
    match i {
        InverseName::Pinv => "pinv",
        InverseName::Dyn => "dyn",
        InverseName::Weighted => "weighted",
    }
}

impl Row {
    fn base(study: &Study, d: &Disturbance, index: usize, inv: usize, optimised: bool) -> Row {
        Row {
            index,
            disturbance: d.k,
            inverse: inverse_name(study.cfg.inverses[inv]).into(),
            optimised,
            link: d.at.link + 1,
            dist: d.at.dist,
            fx: d.force.x,
            fy: d.force.y,
            magnitude: d.magnitude,
            direction_deg: d.direction_deg,
            onset: d.onset,
            off: d.off.unwrap_or(f64::NAN),
            q0: d.q0.clone(),
            max_e: f64::NAN,
            t_max_e: f64::NAN,
            rms_e: f64::NAN,
            final_e: f64::NAN,
            e_at: [f64::NAN; 4],
            s_at: [f64::NAN; 4],
            diverged: false,
            diverged_t: f64::NAN,
            reason: String::new(),
        }
    }

    /// Distance of A_F from the base along the arm (m).
    pub fn arc(&self, model: &Model) -> f64 {
        model.links[..self.link - 1]
            .iter()
            .map(|l| l.length)
            .sum::<f64>()
            + self.dist
    }
}

/// Column names of `rollouts.csv` for an n-link arm.
pub fn columns(n: usize) -> Vec<String> {
    let mut c: Vec<String> = [
        "index",
        "disturbance",
        "inverse",
        "optimised",
        "link",
        "dist",
        "fx",
        "fy",
        "magnitude",
        "direction_deg",
        "onset",
        "off",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    c.extend((1..=n).map(|i| format!("q0_{i}")));
    c.extend(
        [
            "max_e",
            "t_max_e",
            "rms_e",
            "final_e",
            "e_onset",
            "e_kg",
            "e_off",
            "e_end",
            "s_onset",
            "s_kg",
            "s_off",
            "s_end",
            "diverged",
            "diverged_t",
            "reason",
        ]
        .iter()
        .map(|s| s.to_string()),
    );
    c
}

fn csv_line(r: &Row) -> String {
    let mut f: Vec<String> = vec![
        r.index.to_string(),
        r.disturbance.to_string(),
        r.inverse.clone(),
        (r.optimised as u8).to_string(),
        r.link.to_string(),
    ];
    let num = |v: f64| format!("{v}");
    f.extend(
        [
            r.dist,
            r.fx,
            r.fy,
            r.magnitude,
            r.direction_deg,
            r.onset,
            r.off,
        ]
        .map(num),
    );
    f.extend(r.q0.iter().map(|&v| num(v)));
    f.extend([r.max_e, r.t_max_e, r.rms_e, r.final_e].map(num));
    f.extend(r.e_at.map(num));
    f.extend(r.s_at.map(num));
    f.push((r.diverged as u8).to_string());
    f.push(num(r.diverged_t));
    f.push(r.reason.replace(',', ";"));
    f.join(",")
}

fn parse_line(line: &str, n: usize) -> anyhow::Result<Row> {
    let f: Vec<&str> = line.split(',').collect();
    let want = columns(n).len();
    if f.len() != want {
        bail!("{} fields, {want} expected", f.len());
    }
    let num = |i: usize| -> anyhow::Result<f64> {
        f[i].parse::<f64>()
            .with_context(|| format!("field {i}: {:?}", f[i]))
    };
    let int = |i: usize| -> anyhow::Result<usize> {
        f[i].parse::<usize>()
            .with_context(|| format!("field {i}: {:?}", f[i]))
    };
    let q = 12;
    let o = q + n;
    Ok(Row {
        index: int(0)?,
        disturbance: int(1)?,
        inverse: f[2].to_string(),
        optimised: f[3] == "1",
        link: int(4)?,
        dist: num(5)?,
        fx: num(6)?,
        fy: num(7)?,
        magnitude: num(8)?,
        direction_deg: num(9)?,
        onset: num(10)?,
        off: num(11)?,
        q0: (q..o).map(num).collect::<anyhow::Result<_>>()?,
        max_e: num(o)?,
        t_max_e: num(o + 1)?,
        rms_e: num(o + 2)?,
        final_e: num(o + 3)?,
        e_at: [num(o + 4)?, num(o + 5)?, num(o + 6)?, num(o + 7)?],
        s_at: [num(o + 8)?, num(o + 9)?, num(o + 10)?, num(o + 11)?],
        diverged: f[o + 12] == "1",
        diverged_t: num(o + 13)?,
        reason: f[o + 14].to_string(),
    })
}

/// The CSV text of rows (with its header).
pub fn rows_csv(rows: &[Row], n: usize) -> String {
    let mut s = columns(n).join(",");
    s.push('\n');
    for r in rows {
        s += &csv_line(r);
        s.push('\n');
    }
    s
}

/// Reads a CSV written by [`rows_csv`].
pub fn read_rows(path: &Path, n: usize) -> anyhow::Result<Vec<Row>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut lines = text.lines();
    let header = lines.next().unwrap_or_default();
    if header != columns(n).join(",") {
        bail!(
            "{}: not a rollouts table of this study (its header differs)",
            path.display()
        );
    }
    lines
        .enumerate()
        .map(|(i, l)| {
            parse_line(l, n).with_context(|| format!("{} line {}", path.display(), i + 2))
        })
        .collect()
}

/// A saved trajectory: (file name, CSV text).
pub type SavedTrajectory = (String, String);

/// Who runs the rollouts: the compiled GPU kernel (built once per study), or the f64 path.
pub enum Exec<'g> {
    Gpu(RolloutKernel<'g>),
    Cpu,
}

impl<'g> Exec<'g> {
    pub fn new(study: &Study, gpu: Option<&'g Gpu>) -> anyhow::Result<Exec<'g>> {
        Ok(match gpu {
            Some(g) => Exec::Gpu(RolloutKernel::new(g, study.model.n())?),
            None => Exec::Cpu,
        })
    }
}

/// Runs the rollouts of disturbances `ks`.
pub fn run_batch(
    study: &Study,
    ks: &[usize],
    exec: &Exec,
    bar: &ProgressBar,
) -> anyhow::Result<(Vec<Row>, Vec<SavedTrajectory>)> {
    let ds: Vec<Disturbance> = ks
        .iter()
        .map(|&k| study.disturbance(k))
        .collect::<anyhow::Result<_>>()?;
    let n = study.model.n();
    let every = study.cfg.trajectory_every;
    let name = |d: usize, inv: &str, o: bool| {
        format!("d{d:06}_{inv}_{}.csv", if o { "with" } else { "without" })
    };
    let header = {
        let mut h = String::from("t,e_norm,s");
        for i in 1..=n {
            h += &format!(",q{i}");
        }
        h + "\n"
    };
    match exec {
        Exec::Gpu(kernel) => {
            let mut rows = Vec::new();
            let mut saved = Vec::new();
            for (ii, tmpl) in study.templates.iter().enumerate() {
                let traj_len = tmpl.steps / every + 1;
                let p = params(tmpl, 0, every, traj_len)?;
                let dt = tmpl.dt;
                let mut inputs = Vec::new();
                let mut meta = Vec::new();
                let mut slots = 0;
                for d in &ds {
                    for (index, inv, o) in study.variants(d.k) {
                        if inv != ii {
                            continue;
                        }
                        let mut q0 = [0f32; 16];
                        for (a, b) in q0.iter_mut().zip(&d.q0) {
                            *a = *b as f32;
                        }
                        let save = study.cfg.save_trajectories.contains(&d.k);
                        let inv_name = study.cfg.inverses[inv];
                        let mut flags = 0;
                        if inv_name == InverseName::Dyn {
                            flags |= FLAG_DYN;
                        }
                        if study.cfg.phi_dot == PhiDot::Zero {
                            flags |= FLAG_PHI_DOT_ZERO;
                        }
                        if study.cfg.compensate_friction {
                            flags |= FLAG_COMP_FRICTION;
                        }
                        inputs.push(GpuRolloutIn {
                            q0,
                            fx: d.force.x as f32,
                            fy: d.force.y as f32,
                            link: d.at.link as u32,
                            dist: d.at.dist as f32,
                            on: step_at(d.onset, dt) as u32,
                            off: d.off.map_or(u32::MAX, |o| step_at(o, dt) as u32),
                            kg: if o { study.cfg.kg as f32 } else { 0.0 },
                            kg_on: step_at(study.cfg.kg_on, dt) as u32,
                            flags,
                            traj_slot: if save { slots as u32 } else { u32::MAX },
                            _pad0: 0,
                            _pad1: 0,
                        });
                        if save {
                            slots += 1;
                        }
                        meta.push((d, index, inv, o, save.then_some(slots - 1)));
                    }
                }
                let (states, traj) = kernel.run(p, &inputs, slots, bar)?;
                for ((d, index, inv, o, slot), (st, inp)) in
                    meta.into_iter().zip(states.iter().zip(&inputs))
                {
                    let mut r = Row::base(study, d, index, inv, o);
                    let evaluated = if st.diverged != 0 {
                        st.div_step as f64
                    } else {
                        tmpl.steps as f64 + 1.0
                    };
                    r.max_e = st.max_e as f64;
                    r.t_max_e = st.max_step as f64 * dt;
                    r.rms_e = (st.sum_e2 as f64 / evaluated.max(1.0)).sqrt();
                    let reached = |step: u32| st.diverged == 0 || step < st.div_step;
                    let at_steps = [inp.on, inp.kg_on, inp.off, tmpl.steps as u32];
                    for j in 0..4 {
                        if at_steps[j] as usize <= tmpl.steps
                            && reached(at_steps[j])
                            && (j < 3 || st.diverged == 0)
                        {
                            r.e_at[j] = st.e_at[j] as f64;
                            r.s_at[j] = st.s_at[j] as f64;
                        }
                    }
                    r.final_e = r.e_at[3];
                    if st.diverged != 0 {
                        r.diverged = true;
                        r.diverged_t = st.div_step as f64 * dt;
                        r.reason = reason(st.diverged)
                            .map(|d| d.to_string())
                            .unwrap_or_default();
                    }
                    if let Some(slot) = slot {
                        let w = 3 + n;
                        let mut text = header.clone();
                        let last = if st.diverged != 0 {
                            st.div_step as usize
                        } else {
                            tmpl.steps
                        };
                        for k in 0..=(last / every).min(traj_len - 1) {
                            let v = &traj[(slot * traj_len + k) * w..][..w];
                            text += &v
                                .iter()
                                .map(|x| format!("{x}"))
                                .collect::<Vec<_>>()
                                .join(",");
                            text.push('\n');
                        }
                        saved.push((name(d.k, &r.inverse, o), text));
                    }
                    rows.push(r);
                }
            }
            rows.sort_by_key(|r| r.index);
            Ok((rows, saved))
        }
        Exec::Cpu => {
            let jobs: Vec<(&Disturbance, usize, usize, bool)> = ds
                .iter()
                .flat_map(|d| {
                    study
                        .variants(d.k)
                        .into_iter()
                        .map(move |(i, inv, o)| (d, i, inv, o))
                })
                .collect();
            let out: Vec<(Row, Option<SavedTrajectory>)> = jobs
                .par_iter()
                .map(
                    |&(d, index, inv, o)| -> anyhow::Result<(Row, Option<SavedTrajectory>)> {
                        let sim = study.sim(d, inv, o)?;
                        let res = sim_run(&sim, every);
                        bar.inc(res.steps as u64);
                        let mut r = Row::base(study, d, index, inv, o);
                        r.max_e = res.max_e_norm;
                        r.t_max_e = res.t_max_e_norm;
                        r.rms_e = res.rms_e_norm;
                        let by =
                            |prefix: &str| res.samples.iter().find(|s| s.what.starts_with(prefix));
                        for (j, key) in ["force 1 on", "k_g =", "force 1 off", "end"]
                            .iter()
                            .enumerate()
                        {
                            if let Some(s) = by(key) {
                                r.e_at[j] = s.e_norm;
                                r.s_at[j] = s.s;
                            }
                        }
                        r.final_e = r.e_at[3];
                        if let Some(dv) = &res.diverged {
                            r.diverged = true;
                            r.diverged_t = dv.t;
                            r.reason = dv.reason.clone();
                        }
                        let saved = study.cfg.save_trajectories.contains(&d.k).then(|| {
                            let mut text = header.clone();
                            for row in &res.rows {
                                let mut v = vec![row.t, row.e_norm, row.s];
                                v.extend(&row.q);
                                text += &v
                                    .iter()
                                    .map(|x| format!("{x}"))
                                    .collect::<Vec<_>>()
                                    .join(",");
                                text.push('\n');
                            }
                            (name(d.k, &r.inverse, o), text)
                        });
                        Ok((r, saved))
                    },
                )
                .collect::<anyhow::Result<_>>()?;
            let mut rows = Vec::new();
            let mut saved = Vec::new();
            for (r, s) in out {
                rows.push(r);
                saved.extend(s);
            }
            rows.sort_by_key(|r| r.index);
            Ok((rows, saved))
        }
    }
}

/// Quantiles (0, 5, 25, 50, 75, 95, 100 %) of the finite values.
pub fn quantiles(values: &[f64]) -> BTreeMap<String, f64> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    let mut out = BTreeMap::new();
    if v.is_empty() {
        return out;
    }
    for (name, q) in [
        ("p00", 0.0),
        ("p05", 0.05),
        ("p25", 0.25),
        ("p50", 0.5),
        ("p75", 0.75),
        ("p95", 0.95),
        ("p100", 1.0),
    ] {
        let x = q * (v.len() - 1) as f64;
        let (i, f) = (x.floor() as usize, x.fract());
        let val = if i + 1 < v.len() {
            v[i] * (1.0 - f) + v[i + 1] * f
        } else {
            v[i]
        };
        out.insert(name.to_string(), val);
    }
    out
}

/// The pairs of one inverse: (without, with) rows of each disturbance.
pub fn pairs<'a>(rows: &'a [Row], inverse: &str) -> Vec<(&'a Row, &'a Row)> {
    let mut by: BTreeMap<usize, (Option<&Row>, Option<&Row>)> = BTreeMap::new();
    for r in rows.iter().filter(|r| r.inverse == inverse) {
        let e = by.entry(r.disturbance).or_default();
        if r.optimised {
            e.1 = Some(r);
        } else {
            e.0 = Some(r);
        }
    }
    by.into_values()
        .filter_map(|(a, b)| Some((a?, b?)))
        .collect()
}

/// Edges of the histogram of log10(max ‖e‖ with / without).
pub const RATIO_BINS: (f64, f64, usize) = (-1.0, 1.0, 40);

/// summary.json: a pure function of the config and the rows (so a merged study equals an unsplit one).
pub fn summary(
    cfg: &StudyConfig,
    rows: &[Row],
    shard: Option<(usize, usize)>,
) -> serde_json::Value {
    let mut by_inverse = serde_json::Map::new();
    for inv in &cfg.inverses {
        let name = inverse_name(*inv);
        let ps = pairs(rows, name);
        let finished: Vec<_> = ps
            .iter()
            .filter(|(a, b)| !a.diverged && !b.diverged)
            .collect();
        let ratio: Vec<f64> = finished.iter().map(|(a, b)| b.max_e / a.max_e).collect();
        let (lo, hi, nb) = RATIO_BINS;
        let mut counts = vec![0u64; nb];
        let (mut below, mut above) = (0u64, 0u64);
        for r in &ratio {
            let x = r.log10();
            if x < lo {
                below += 1;
            } else if x >= hi {
                above += 1;
            } else {
                counts[((x - lo) / (hi - lo) * nb as f64) as usize] += 1;
            }
        }
        let side = |o: bool| {
            let rs: Vec<&Row> = rows
                .iter()
                .filter(|r| r.inverse == name && r.optimised == o)
                .collect();
            let max: Vec<f64> = rs.iter().filter(|r| !r.diverged).map(|r| r.max_e).collect();
            let fin: Vec<f64> = rs
                .iter()
                .filter(|r| !r.diverged)
                .map(|r| r.final_e)
                .collect();
            serde_json::json!({
                "rollouts": rs.len(),
                "diverged": rs.iter().filter(|r| r.diverged).count(),
                "max_e": quantiles(&max),
                "final_e": quantiles(&fin),
            })
        };
        let worse = ratio.iter().filter(|r| **r > 1.0).count();
        by_inverse.insert(
            name.into(),
            serde_json::json!({
                "without": side(false),
                "with": side(true),
                "pairs": ps.len(),
                "pairs_finished": finished.len(),
                "improvement_ratio_max_e": {
                    "definition": "max ‖e‖ with optimisation / max ‖e‖ without, per disturbance (< 1: optimisation helped)",
                    "quantiles": quantiles(&ratio),
                    "histogram_log10": {"lo": lo, "hi": hi, "bins": nb, "counts": counts, "below": below, "above": above},
                },
                "fraction_worse": if finished.is_empty() { serde_json::Value::Null } else { (worse as f64 / finished.len() as f64).into() },
            }),
        );
    }
    let mut s = serde_json::json!({
        "forcesweep": env!("CARGO_PKG_VERSION"),
        "input": cfg,
        "disturbances": rows.iter().map(|r| r.disturbance).collect::<std::collections::BTreeSet<_>>().len(),
        "rollouts": rows.len(),
        "diverged": rows.iter().filter(|r| r.diverged).count(),
        "columns": columns(rows.first().map_or(0, |r| r.q0.len())),
        "by_inverse": by_inverse,
    });
    if let Some((i, n)) = shard {
        s["shard"] = serde_json::json!({"index": i, "count": n});
    }
    s
}

/// The numeric table as a 2-D f64 `.npy` (the columns of the CSV but `inverse` (0 pinv, 1 dyn) and `reason`).
pub fn rows_npy(rows: &[Row]) -> anyhow::Result<Vec<u8>> {
    let n = rows.first().map_or(0, |r| r.q0.len());
    let width = columns(n).len() - 1;
    let mut data = Vec::with_capacity(rows.len() * width);
    for r in rows {
        data.extend([
            r.index as f64,
            r.disturbance as f64,
            if r.inverse == "dyn" { 1.0 } else { 0.0 },
            r.optimised as u8 as f64,
            r.link as f64,
        ]);
        data.extend([
            r.dist,
            r.fx,
            r.fy,
            r.magnitude,
            r.direction_deg,
            r.onset,
            r.off,
        ]);
        data.extend(&r.q0);
        data.extend([r.max_e, r.t_max_e, r.rms_e, r.final_e]);
        data.extend(r.e_at);
        data.extend(r.s_at);
        data.extend([r.diverged as u8 as f64, r.diverged_t]);
    }
    let mut buf = std::io::Cursor::new(Vec::new());
    {
        use npyz::WriterBuilder;
        let mut w = npyz::WriteOptions::new()
            .default_dtype()
            .shape(&[rows.len() as u64, width as u64])
            .writer(&mut buf)
            .begin_nd()?;
        w.extend(data)?;
        w.finish()?;
    }
    Ok(buf.into_inner())
}

/// Writes a study's outputs into `dir` (rows sorted by index): rollouts.csv, rollouts.npy, summary.json,
/// config.toml, trajectories/ and the PNGs.
pub fn write_outputs(
    dir: &Path,
    study: &Study,
    rows: &[Row],
    saved: &[SavedTrajectory],
    shard: Option<(usize, usize)>,
) -> anyhow::Result<()> {
    let n = study.model.n();
    write_atomic(&dir.join("rollouts.csv"), rows_csv(rows, n).as_bytes())?;
    write_atomic(&dir.join("rollouts.npy"), &rows_npy(rows)?)?;
    write_atomic(
        &dir.join("summary.json"),
        serde_json::to_string_pretty(&summary(&study.cfg, rows, shard))?.as_bytes(),
    )?;
    write_atomic(
        &dir.join("config.toml"),
        toml::to_string(&study.cfg)?.as_bytes(),
    )?;
    if !saved.is_empty() {
        let t = dir.join("trajectories");
        std::fs::create_dir_all(&t)?;
        for (name, text) in saved {
            write_atomic(&t.join(name), text.as_bytes())?;
        }
    }
    crate::render::mcfig::figures(dir, study, rows)?;
    Ok(())
}

fn bar(total: u64, show: bool) -> ProgressBar {
    if !show {
        return ProgressBar::hidden();
    }
    let b = ProgressBar::new(total);
    b.set_style(
        ProgressStyle::with_template(
            "rollouts [{bar:40}] {human_pos}/{human_len} steps ({per_sec}, eta {eta})",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    b
}

/// The disturbances of shard i of n (all of them without a shard).
pub fn shard_range(total: usize, shard: Option<(usize, usize)>) -> std::ops::Range<usize> {
    match shard {
        Some((i, n)) => (i * total / n)..((i + 1) * total / n),
        None => 0..total,
    }
}

/// Runs a study into `out`, resumable through `out.partial`.
pub fn run_study(
    study: &Study,
    out: &Path,
    gpu: Option<&Gpu>,
    shard: Option<(usize, usize)>,
    resume: bool,
    force: bool,
    show: bool,
) -> anyhow::Result<Vec<Row>> {
    let partial = PathBuf::from(format!("{}.partial", out.display()));
    let cfg_text = toml::to_string(&study.cfg)?;
    if out.exists() && !force {
        bail!(
            "--out {}: already exists (add --force to replace it)",
            out.display()
        );
    }
    if partial.exists() {
        if !resume {
            if force {
                std::fs::remove_dir_all(&partial)?;
            } else {
                bail!(
                    "{}: an interrupted run is there; --resume continues it, --force starts afresh",
                    partial.display()
                );
            }
        } else {
            let old = std::fs::read_to_string(partial.join("config.toml")).unwrap_or_default();
            let old_shard = std::fs::read_to_string(partial.join("shard.txt")).unwrap_or_default();
            if old != cfg_text || old_shard != format!("{shard:?}") {
                bail!(
                    "--resume: {} holds a different study (config or shard); --force starts afresh",
                    partial.display()
                );
            }
        }
    } else if resume {
        bail!("--resume: nothing to resume at {}", partial.display());
    }
    let batches = partial.join("batches");
    std::fs::create_dir_all(&batches)?;
    write_atomic(&partial.join("config.toml"), cfg_text.as_bytes())?;
    write_atomic(&partial.join("shard.txt"), format!("{shard:?}").as_bytes())?;
    let range = shard_range(study.cfg.rollouts, shard);
    let b = study.cfg.batch;
    let chunks: Vec<(usize, usize)> = (range.start..range.end)
        .step_by(b)
        .map(|s| (s, (s + b).min(range.end)))
        .collect();
    let steps = study.templates[0].steps as u64 + 1;
    let per = steps * study.variants(0).len() as u64;
    let pb = bar(per * (range.end - range.start) as u64, show);
    let exec = Exec::new(study, gpu)?;
    let mut rows = Vec::new();
    let mut saved = Vec::new();
    let stop_after: Option<usize> = std::env::var("FORCESWEEP_STOP_AFTER_BATCHES")
        .ok()
        .and_then(|v| v.parse().ok());
    let mut done = 0usize;
    for &(a, z) in &chunks {
        let file = batches.join(format!("{a:09}-{z:09}.csv"));
        let tfile = batches.join(format!("{a:09}-{z:09}.traj.json"));
        if file.exists() && tfile.exists() {
            rows.extend(read_rows(&file, study.model.n())?);
            let t: Vec<SavedTrajectory> = serde_json::from_str(&std::fs::read_to_string(&tfile)?)?;
            saved.extend(t);
            pb.inc(per * (z - a) as u64);
            continue;
        }
        if stop_after == Some(done) {
            bail!("stopped after {done} batches (FORCESWEEP_STOP_AFTER_BATCHES, a test hook that simulates a kill)");
        }
        let ks: Vec<usize> = (a..z).collect();
        let (r, t) = run_batch(study, &ks, &exec, &pb)?;
        done += 1;
        write_atomic(&tfile, serde_json::to_string(&t)?.as_bytes())?;
        write_atomic(&file, rows_csv(&r, study.model.n()).as_bytes())?;
        rows.extend(r);
        saved.extend(t);
    }
    pb.finish_and_clear();
    rows.sort_by_key(|r| r.index);
    write_outputs(&partial, study, &rows, &saved, shard)?;
    std::fs::remove_dir_all(&batches)?;
    std::fs::remove_file(partial.join("shard.txt"))?;
    if out.exists() {
        std::fs::remove_dir_all(out)?;
    }
    std::fs::rename(&partial, out)
        .with_context(|| format!("cannot move the results to {}", out.display()))?;
    Ok(rows)
}

/// Combines shard directories into the outputs of one unsplit run.
pub fn merge(dirs: &[PathBuf], out: &Path, force: bool) -> anyhow::Result<()> {
    if dirs.is_empty() {
        bail!("merge: give the shard directories");
    }
    let cfg_text = std::fs::read_to_string(dirs[0].join("config.toml"))
        .with_context(|| format!("{}: no config.toml", dirs[0].display()))?;
    let cfg: StudyConfig =
        toml::from_str(&cfg_text).with_context(|| format!("{}/config.toml", dirs[0].display()))?;
    let study = Study::new(cfg)?;
    let mut rows = Vec::new();
    let mut saved = Vec::new();
    for d in dirs {
        let t = std::fs::read_to_string(d.join("config.toml"))
            .with_context(|| format!("{}: no config.toml", d.display()))?;
        if t != cfg_text {
            bail!(
                "merge: {} is a shard of a different study (config.toml differs)",
                d.display()
            );
        }
        rows.extend(read_rows(&d.join("rollouts.csv"), study.model.n())?);
        let tdir = d.join("trajectories");
        if tdir.exists() {
            for e in std::fs::read_dir(&tdir)? {
                let e = e?;
                saved.push((
                    e.file_name().to_string_lossy().into_owned(),
                    std::fs::read_to_string(e.path())?,
                ));
            }
        }
    }
    rows.sort_by_key(|r| r.index);
    saved.sort();
    let ks: Vec<usize> = rows
        .iter()
        .map(|r| r.disturbance)
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect();
    let expect = study.cfg.rollouts;
    if ks.len() != expect || ks.first() != Some(&0) || ks.last() != Some(&(expect - 1)) {
        bail!(
            "merge: the shards hold {} of the study's {expect} disturbances",
            ks.len()
        );
    }
    if rows.windows(2).any(|w| w[0].index == w[1].index) {
        bail!("merge: some rollouts appear in more than one shard");
    }
    if rows.len() != expect * study.variants(0).len() {
        bail!(
            "merge: {} rollouts, {} expected",
            rows.len(),
            expect * study.variants(0).len()
        );
    }
    let dir = crate::sweep::AtomicDir::create(out, force)?;
    write_outputs(dir.path(), &study, &rows, &saved, None)?;
    dir.commit()?;
    Ok(())
}
