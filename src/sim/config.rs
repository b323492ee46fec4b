//! What a simulation is asked to do: [`SimConfig`] (the `--config` TOML file of `simulate`, every key documented in
//! `docs/reference.md`), its parts, and the presets: the paper's two scenarios and the Panda's hold.
//!
//! One format for both arm families: `SimConfig<D>` with D = 2 (planar arms, the default) or D = 3 (URDF arms),
//! the dimension of every point and force in the file. [`AnySimConfig`] reads a file and picks D from its `arm`.
//!
//! The controller's settings are one [`ControllerConfig`], shared with the Monte Carlo studies; the file spells
//! them as top-level keys. `SimConfigFile` is the file's exact layout (key order, defaults, unknown keys
//! refused with the line they are on), converted to and from [`SimConfig`] by serde's `from`/`into`.

use serde::{Deserialize, Serialize};

use crate::cpu::control::{ControllerConfig, Gain, Metric, PhiDot};
use crate::cpu::ik::Branch;

/// Which generalized inverse the controller uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum InverseName {
    Pinv,
    #[default]
    Dyn,
    Weighted,
}

impl InverseName {
    /// The name as configs and output tables write it.
    pub fn as_str(self) -> &'static str {
        match self {
            InverseName::Pinv => "pinv",
            InverseName::Dyn => "dyn",
            InverseName::Weighted => "weighted",
        }
    }
}

/// The initial state: `q`, or `q_free` with a branch, solved so that the tip starts on the trajectory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct Initial {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub q: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub q_free: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub branch: Option<Branch>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub qd: Option<Vec<f64>>,
}

/// The desired end-effector motion (D coordinates per point).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum TrajectorySpec<const D: usize = 2> {
    /// Hold a point.
    Hold {
        #[serde(with = "crate::util::array")]
        point: [f64; D],
    },
    /// A straight line with a trapezoidal velocity profile (|ẍ| = accel, |ẋ| ≤ vmax), moving from `start` s.
    Line {
        #[serde(with = "crate::util::array")]
        from: [f64; D],
        #[serde(with = "crate::util::array")]
        to: [f64; D],
        start: f64,
        accel: f64,
        vmax: f64,
    },
}

/// A force F₀ at a body point, on from `on` (s) until `off` (s, never if absent).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ForceSpec<const D: usize = 2> {
    pub at: String,
    #[serde(with = "crate::util::array")]
    pub force: [f64; D],
    #[serde(default)]
    pub on: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub off: Option<f64>,
}

/// A point of the optimised objective (eq. 40).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OptimisePoint {
    pub at: String,
    #[serde(default = "one")]
    pub weight: f64,
}

/// k_g from time `t` on (k_g is 0 before the first step).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GainStep {
    pub t: f64,
    pub kg: f64,
}

fn one() -> f64 {
    1.0
}
fn default_arm() -> String {
    "paper".into()
}
fn default_dt() -> f64 {
    1e-3
}

/// A simulation, as written in a `--config` TOML file (every key is documented in `docs/reference.md`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(from = "SimConfigFile<D>", into = "SimConfigFile<D>")]
pub struct SimConfig<const D: usize = 2> {
    pub arm: String,
    /// The tip link of a URDF arm (default: the preset's, or the file's only leaf link).
    pub tip: Option<String>,
    pub dt: f64,
    pub duration: f64,
    pub inverse: InverseName,
    pub weights: Option<Vec<f64>>,
    /// Gains, K, φ̇, ∇S and friction compensation.
    pub controller: ControllerConfig,
    pub initial: Initial,
    pub trajectory: TrajectorySpec<D>,
    pub forces: Vec<ForceSpec<D>>,
    /// The points of S; default: the first force's point with weight 1.
    pub optimise: Vec<OptimisePoint>,
    pub gain: Vec<GainStep>,
}

/// The layout of a simulation's TOML file (the keys of [`SimConfig`], the controller's at the top level).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename = "SimConfig", deny_unknown_fields)]
struct SimConfigFile<const D: usize> {
    #[serde(default = "default_arm")]
    arm: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    tip: Option<String>,
    #[serde(default = "default_dt")]
    dt: f64,
    duration: f64,
    #[serde(default)]
    inverse: InverseName,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    weights: Option<Vec<f64>>,
    #[serde(default = "ControllerConfig::default_kp")]
    kp: Gain,
    #[serde(default = "ControllerConfig::default_kv")]
    kv: Gain,
    #[serde(default = "ControllerConfig::default_kn")]
    kn: Gain,
    /// Diagonal of K in φ = k_g K ∇S (default I).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    k: Option<Gain>,
    /// K = diag(k) ("diagonal", the default, not written) or H⁻¹ ("inertia").
    #[serde(default, skip_serializing_if = "Metric::is_default")]
    metric: Metric,
    #[serde(default)]
    compensate_friction: bool,
    #[serde(default = "ControllerConfig::default_phi_dot")]
    phi_dot: PhiDot,
    initial: Initial,
    trajectory: TrajectorySpec<D>,
    #[serde(default)]
    forces: Vec<ForceSpec<D>>,
    #[serde(default)]
    optimise: Vec<OptimisePoint>,
    #[serde(default)]
    gain: Vec<GainStep>,
}

impl<const D: usize> From<SimConfigFile<D>> for SimConfig<D> {
    fn from(f: SimConfigFile<D>) -> Self {
        SimConfig {
            arm: f.arm,
            tip: f.tip,
            dt: f.dt,
            duration: f.duration,
            inverse: f.inverse,
            weights: f.weights,
            controller: ControllerConfig {
                kp: f.kp,
                kv: f.kv,
                kn: f.kn,
                k: f.k,
                metric: f.metric,
                compensate_friction: f.compensate_friction,
                phi_dot: f.phi_dot,
                ..ControllerConfig::default()
            },
            initial: f.initial,
            trajectory: f.trajectory,
            forces: f.forces,
            optimise: f.optimise,
            gain: f.gain,
        }
    }
}

impl<const D: usize> From<SimConfig<D>> for SimConfigFile<D> {
    fn from(c: SimConfig<D>) -> Self {
        let ctl = c.controller;
        SimConfigFile {
            arm: c.arm,
            tip: c.tip,
            dt: c.dt,
            duration: c.duration,
            inverse: c.inverse,
            weights: c.weights,
            kp: ctl.kp,
            kv: ctl.kv,
            kn: ctl.kn,
            k: ctl.k,
            metric: ctl.metric,
            compensate_friction: ctl.compensate_friction,
            phi_dot: ctl.phi_dot,
            initial: c.initial,
            trajectory: c.trajectory,
            forces: c.forces,
            optimise: c.optimise,
            gain: c.gain,
        }
    }
}

impl SimConfig {
    /// The paper's hold run (Figs. 11–12): tip held at [0, 2.2], F₀ = [50, −86.6] N at the end of link 2 from
    /// 0.2 s, k_g = −20 from 3.5 s, 5 s.
    pub fn paper_hold() -> SimConfig {
        SimConfig {
            arm: "paper".into(),
            tip: None,
            dt: 1e-3,
            duration: 5.0,
            inverse: InverseName::Dyn,
            weights: None,
            controller: ControllerConfig::default(),
            initial: Initial {
                q_free: Some(vec![2.2, -1.2]),
                branch: Some(Branch::Minus),
                ..Initial::default()
            },
            trajectory: TrajectorySpec::Hold { point: [0.0, 2.2] },
            forces: vec![ForceSpec {
                at: "2:1.0".into(),
                force: [50.0, -86.6],
                on: 0.2,
                off: None,
            }],
            optimise: Vec::new(),
            gain: vec![GainStep { t: 3.5, kg: -20.0 }],
        }
    }

    /// The paper's line run (Fig. 13, forcesweep convention): [0, 2.2] → [1, 2.2] from 0.5 s (2 m/s², 0.5 m/s),
    /// the same force from 0.2 s, 4 s, with k_g constant throughout.
    pub fn paper_line(kg: f64) -> SimConfig {
        SimConfig {
            duration: 4.0,
            trajectory: TrajectorySpec::Line {
                from: [0.0, 2.2],
                to: [1.0, 2.2],
                start: 0.5,
                accel: 2.0,
                vmax: 0.5,
            },
            gain: if kg != 0.0 {
                vec![GainStep { t: 0.0, kg }]
            } else {
                Vec::new()
            },
            ..SimConfig::paper_hold()
        }
    }
}

impl<const D: usize> SimConfig<D> {
    pub fn from_toml(text: &str, origin: &str) -> anyhow::Result<SimConfig<D>> {
        toml::from_str(text).map_err(|e| anyhow::anyhow!(crate::util::toml_error(origin, text, &e)))
    }
}

impl SimConfig<3> {
    /// The Panda's ready pose q = [0, −π/4, 0, −3π/4, 0, π/2, π/4].
    pub const PANDA_READY: [f64; 7] = [
        0.0,
        -std::f64::consts::FRAC_PI_4,
        0.0,
        -3.0 * std::f64::consts::FRAC_PI_4,
        0.0,
        std::f64::consts::FRAC_PI_2,
        std::f64::consts::FRAC_PI_4,
    ];

    /// `panda-hold`: the Panda at its ready pose holding its tip (the held point is the tip's position there),
    /// 50 N pushing on `panda_link4` (at its frame's origin, along +y, across the arm's plane) from 0.2 s,
    /// k_g = −20 from 1.5 s, 3 s; J̄, the default gains.
    pub fn panda_hold() -> SimConfig<3> {
        let panda = crate::model::load_spatial("panda", None).expect("the Panda preset loads");
        let arm = crate::cpu::arm::Arm {
            chain: panda.chain,
            task: crate::cpu::arm::Task::Position,
        };
        let x = arm.tip(&Self::PANDA_READY);
        let point = [x[0], x[1], x[2]];
        SimConfig {
            arm: "panda".into(),
            tip: None,
            dt: 1e-3,
            duration: 3.0,
            inverse: InverseName::Dyn,
            weights: None,
            controller: ControllerConfig::default(),
            initial: Initial {
                q: Some(Self::PANDA_READY.to_vec()),
                ..Initial::default()
            },
            trajectory: TrajectorySpec::Hold { point },
            forces: vec![ForceSpec {
                at: "panda_link4:0,0,0".into(),
                force: [0.0, 50.0, 0.0],
                on: 0.2,
                off: None,
            }],
            optimise: Vec::new(),
            gain: vec![GainStep { t: 1.5, kg: -20.0 }],
        }
    }
}

/// A simulation config of either arm family, told apart by its `arm` key (a URDF preset or `.urdf` file, or a
/// planar arm).
#[derive(Debug, Clone, PartialEq)]
pub enum AnySimConfig {
    Planar(SimConfig),
    Spatial(SimConfig<3>),
}

impl AnySimConfig {
    /// Reads a config file's text; `origin` names it in errors.
    pub fn from_toml(text: &str, origin: &str) -> anyhow::Result<AnySimConfig> {
        let table: toml::Table = toml::from_str(text)
            .map_err(|e| anyhow::anyhow!(crate::util::toml_error(origin, text, &e)))?;
        let spatial = table
            .get("arm")
            .and_then(|a| a.as_str())
            .is_some_and(crate::model::is_spatial);
        Ok(if spatial {
            AnySimConfig::Spatial(SimConfig::from_toml(text, origin)?)
        } else {
            AnySimConfig::Planar(SimConfig::from_toml(text, origin)?)
        })
    }

    /// The arm path of a config read from directory `dir`, taken relative to `dir` (see
    /// [`crate::model::spec_beside`]).
    pub fn beside(self, dir: &std::path::Path) -> AnySimConfig {
        match self {
            AnySimConfig::Planar(mut c) => {
                c.arm = crate::model::spec_beside(dir, &c.arm);
                AnySimConfig::Planar(c)
            }
            AnySimConfig::Spatial(mut c) => {
                c.arm = crate::model::spec_beside(dir, &c.arm);
                AnySimConfig::Spatial(c)
            }
        }
    }

    /// The config's inverse.
    pub fn set_inverse(&mut self, inverse: InverseName) {
        match self {
            AnySimConfig::Planar(c) => c.inverse = inverse,
            AnySimConfig::Spatial(c) => c.inverse = inverse,
        }
    }
}
