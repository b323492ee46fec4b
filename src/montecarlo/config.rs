//! What a study is asked to do: [`StudyConfig`] (the `--config` TOML file of `montecarlo`, every key optional),
//! the random quantities it draws from ([`Dist`] and the distributions of the initial state and of the force),
//! and their validation (errors name the key).
//!
//! The controller's settings are the [`ControllerConfig`] that `simulate` uses too, spelled as top-level keys;
//! `StudyConfigFile` is the file's exact layout (key order, defaults, unknown keys refused with their line),
//! converted to and from [`StudyConfig`] by serde's `from`/`into`.

use anyhow::bail;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::cpu::control::{ControllerConfig, Gain, Metric, PhiDot};
use crate::sim::{InverseName, TrajectorySpec};
use crate::util::budget::{self, product, Needs};

/// The largest force a study draws (N): a giganewton is far beyond any push on an arm (a study of divergence
/// needs a few meganewtons), and forces much larger overflow the rollouts' numbers.
pub const MAX_FORCE: f64 = 1e9;

/// A random quantity: a number, `{ uniform = [lo, hi] }`, `{ normal = [mean, sd] }` or `{ choice = [a, b, …] }`
/// (exactly one of the three keys: a table with two of them, or another key, is refused).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Dist {
    Fixed(f64),
    Uniform { uniform: [f64; 2] },
    Normal { normal: [f64; 2] },
    Choice { choice: Vec<f64> },
}

impl<'de> Deserialize<'de> for Dist {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Dist, D::Error> {
        d.deserialize_any(DistVisitor)
    }
}

struct DistVisitor;

impl<'de> serde::de::Visitor<'de> for DistVisitor {
    type Value = Dist;

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str(
            "a number, { uniform = [lo, hi] }, { normal = [mean, sd] } or { choice = [a, b, …] }",
        )
    }

    fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<Dist, E> {
        Ok(Dist::Fixed(v))
    }
    fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<Dist, E> {
        Ok(Dist::Fixed(v as f64))
    }
    fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<Dist, E> {
        Ok(Dist::Fixed(v as f64))
    }

    fn visit_map<A: serde::de::MapAccess<'de>>(self, mut map: A) -> Result<Dist, A::Error> {
        use serde::de::Error;
        let mut found: Vec<(String, Dist)> = Vec::new();
        while let Some(key) = map.next_key::<String>()? {
            let d = match key.as_str() {
                "uniform" => Dist::Uniform {
                    uniform: map.next_value()?,
                },
                "normal" => Dist::Normal {
                    normal: map.next_value()?,
                },
                "choice" => Dist::Choice {
                    choice: map.next_value()?,
                },
                other => {
                    return Err(A::Error::custom(format!(
                        "unknown key `{other}` of a distribution (uniform, normal or choice)"
                    )))
                }
            };
            found.push((key, d));
        }
        match found.len() {
            1 => Ok(found.pop().expect("one").1),
            0 => Err(A::Error::custom(
                "an empty distribution: give one of uniform, normal or choice",
            )),
            _ => Err(A::Error::custom(format!(
                "a distribution with {}: give exactly one of uniform, normal or choice",
                found
                    .iter()
                    .map(|(k, _)| k.as_str())
                    .collect::<Vec<_>>()
                    .join(" and ")
            ))),
        }
    }
}

impl Dist {
    /// The smallest and largest value a draw can take (±∞ for a normal distribution).
    pub(crate) fn support(&self) -> (f64, f64) {
        match self {
            Dist::Fixed(v) => (*v, *v),
            Dist::Uniform { uniform: [a, b] } => (*a, *b),
            Dist::Normal { normal: [m, s] } if *s == 0.0 => (*m, *m),
            Dist::Normal { .. } => (f64::NEG_INFINITY, f64::INFINITY),
            Dist::Choice { choice } => choice
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
                    (lo.min(v), hi.max(v))
                }),
        }
    }

    /// Refuses a distribution whose draws can fall outside [lo, hi] (`what` says why the range), instead of
    /// clamping them quietly.
    pub(crate) fn check_within(
        &self,
        key: &str,
        lo: f64,
        hi: f64,
        what: &str,
    ) -> anyhow::Result<()> {
        let (a, b) = self.support();
        if a < lo || b > hi {
            let f = crate::util::fmt_value;
            bail!(
                "{key} = {}: draws from [{}, {}] fall outside [{}, {}] ({what})",
                self.text(),
                f(a),
                f(b),
                f(lo),
                f(hi)
            );
        }
        Ok(())
    }

    /// The distribution as it is written in a study file.
    pub(crate) fn text(&self) -> String {
        match self {
            Dist::Fixed(v) => crate::util::fmt_value(*v),
            Dist::Uniform { uniform: [a, b] } => {
                let f = crate::util::fmt_value;
                format!("{{ uniform = [{}, {}] }}", f(*a), f(*b))
            }
            Dist::Normal { normal: [m, s] } => {
                let f = crate::util::fmt_value;
                format!("{{ normal = [{}, {}] }}", f(*m), f(*s))
            }
            Dist::Choice { choice } => format!(
                "{{ choice = [{}] }}",
                choice
                    .iter()
                    .map(|v| v.to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        }
    }

    pub(crate) fn check(&self, key: &str) -> anyhow::Result<()> {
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

    pub(crate) fn sample(&self, r: &mut ChaCha8Rng) -> f64 {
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

/// The initial configuration of every disturbance. A planar arm's: the free joints `q_free` (q1…q_{n−2}) drawn
/// and the last two solved onto the trajectory's start on `branch` (redrawn where unreachable). A spatial (URDF)
/// arm's: `q` (its centre, n values) plus a draw of `spread` per joint, projected onto the self-motion manifold
/// of the trajectory's start by damped least squares, redrawn where that fails or leaves the joint limits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialDist {
    /// Free joints q1…q_{n−2} (planar arms).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub q_free: Option<QFree>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub branch: Option<BranchChoice>,
    /// The centre of the drawn configurations (spatial arms; default: the arm's centre of its limits, or 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub q: Option<Vec<f64>>,
    /// What is added to each joint of `q` before the projection (spatial arms; rad or m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spread: Option<Dist>,
}

/// A cone of force directions (spatial arms): directions uniform on the cap of the unit sphere within
/// `half_angle` degrees of `axis` (a world vector, normalised).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cone {
    pub axis: [f64; 3],
    pub half_angle: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ForceDist {
    /// |F₀| (N).
    pub magnitude: Dist,
    /// Direction of F₀, degrees from +x (planar arms; a spatial arm's directions are uniform on the sphere, or
    /// from `cone`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub direction: Option<Dist>,
    /// The cone of directions (spatial arms; absent: the whole sphere).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cone: Option<Cone>,
    /// Link of A_F, from 1 (default: every link equally likely). On a spatial arm link k is the body that
    /// joint k moves.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub link: Option<Dist>,
    /// Position of A_F along its link, as a fraction of the link's length (spatial arms: of the segment from its
    /// joint to the next joint, or to the tip frame on the last link).
    pub position: Dist,
    /// Distance of A_F off that segment (spatial arms, m; default 0), in a direction uniform about it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius: Option<Dist>,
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
/// A seed is any u64, but TOML integers stop at 2⁶³ − 1: larger seeds are written as text
/// (`seed = "18446744073709551615"`), and both forms are read.
mod seed_serde {
    use serde::de::Error;
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(seed: &u64, s: S) -> Result<S::Ok, S::Error> {
        match i64::try_from(*seed) {
            Ok(v) => s.serialize_i64(v),
            Err(_) => s.serialize_str(&seed.to_string()),
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<u64, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Seed {
            Int(u64),
            Text(String),
        }
        match Seed::deserialize(d).map_err(|_| {
            D::Error::custom("a seed is a whole number from 0 to 18446744073709551615")
        })? {
            Seed::Int(v) => Ok(v),
            Seed::Text(t) => t.trim().parse().map_err(|_| {
                D::Error::custom(format!(
                    "{t:?} is not a seed (a whole number from 0 to 18446744073709551615)"
                ))
            }),
        }
    }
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
        q_free: Some(QFree::Each(vec![Dist::Fixed(2.2), Dist::Fixed(-1.2)])),
        branch: Some(BranchChoice::Minus),
        q: None,
        spread: None,
    }
}
/// A spatial arm's initial draw: the centre given by the study (or the arm's), ±0.3 rad on every joint.
fn d_initial_spatial() -> InitialDist {
    InitialDist {
        q_free: None,
        branch: None,
        q: None,
        spread: Some(Dist::Uniform {
            uniform: [-0.3, 0.3],
        }),
    }
}
fn d_force() -> ForceDist {
    ForceDist {
        magnitude: Dist::Fixed(100.0),
        direction: Some(Dist::Uniform {
            uniform: [0.0, 360.0],
        }),
        cone: None,
        link: None,
        position: Dist::Uniform {
            uniform: [0.05, 1.0],
        },
        radius: None,
        onset: Dist::Fixed(0.2),
        duration: None,
    }
}
/// A spatial arm's force: 30 N uniform on the sphere at a random point of a random link, 6 cm off its segment
/// (about the radius of a Panda's links), from 0.2 s.
fn d_force_spatial() -> ForceDist {
    ForceDist {
        magnitude: Dist::Fixed(30.0),
        direction: None,
        cone: None,
        link: None,
        position: Dist::Uniform {
            uniform: [0.0, 1.0],
        },
        radius: Some(Dist::Fixed(0.06)),
        onset: Dist::Fixed(0.2),
        duration: None,
    }
}

/// A study, as written in `--config` (every key optional; the defaults are the paper's case with random force
/// directions and application points).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(from = "StudyConfigFile", into = "StudyConfigFile")]
pub struct StudyConfig {
    pub arm: String,
    /// The tip link of a URDF arm (default: the URDF's own, as `simulate` takes it).
    pub tip: Option<String>,
    pub dt: f64,
    pub duration: f64,
    pub seed: u64,
    /// Number of disturbances; each is run without and with optimisation, per inverse.
    pub rollouts: usize,
    pub inverses: Vec<InverseName>,
    /// The strategies to compare ([`super::strategy`]); empty: one per inverse of `inverses`.
    pub strategies: Vec<super::strategy::StrategySpec>,
    /// Gains, K, φ̇, ∇S and friction compensation (as in `simulate`).
    pub controller: ControllerConfig,
    /// k_g of the optimised runs (the paired runs have k_g = 0).
    pub kg: f64,
    /// Run every disturbance twice, without and with optimisation (false: only with).
    pub paired: bool,
    /// When the optimisation starts (s).
    pub kg_on: f64,
    /// The points of S (weight 1 each), LINK:DIST.
    pub optimise: Vec<String>,
    /// Disturbances whose decimated trajectories are written (all their runs).
    pub save_trajectories: Vec<usize>,
    pub trajectory_every: usize,
    /// Disturbances per batch (the unit of progress on disk).
    pub batch: usize,
    /// The task reference; None only before a spatial study resolves its default (hold the tip where the
    /// centre of `initial` puts it).
    pub trajectory: Option<StudyTrajectory>,
    pub initial: InitialDist,
    pub force: ForceDist,
}

/// The task reference of a study: in the plane (planar arms) or in space (URDF arms). The file spells both as
/// `simulate` does (`[trajectory] kind = "hold"`, …); which it is follows from the length of its points.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum StudyTrajectory {
    Planar(TrajectorySpec),
    Spatial(TrajectorySpec<3>),
}

impl<'de> Deserialize<'de> for StudyTrajectory {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<StudyTrajectory, D::Error> {
        use serde::de::Error;
        let v = toml::Value::deserialize(d)?;
        match TrajectorySpec::<2>::deserialize(v.clone()) {
            Ok(t) => Ok(StudyTrajectory::Planar(t)),
            Err(planar) => TrajectorySpec::<3>::deserialize(v)
                .map(StudyTrajectory::Spatial)
                .map_err(|_| D::Error::custom(planar)),
        }
    }
}

impl Default for StudyConfig {
    fn default() -> Self {
        toml::from_str("").expect("every key has a default")
    }
}

/// The point of S of the Panda's default study: the middle of its forearm (the segment from the elbow, joint 4,
/// to the wrist, joint 5, in panda_link4's frame).
pub const PANDA_FOREARM: &str = "panda_link4:-0.04125,0.192,0";

/// k_g of the Panda's default study: −200 lowers s at the end of every one of 32 trial pairs (median −0.018
/// from 0.11), where the paper's −20 moves it by 10⁻⁴ in a second.
pub const PANDA_KG: f64 = -200.0;

impl StudyConfig {
    /// The default study of an arm (`montecarlo --arm ARM` without `--config`; a study file that names only its
    /// arm): the paper's for planar arms; for URDF arms 30 N pushes from 0.2 s uniform on the sphere at random
    /// points of random links, 6 cm off their segments, initial configurations ±0.3 rad about the centre of the
    /// limits; for the Panda also 1 s runs, k_g = [`PANDA_KG`] and S at the middle of the forearm
    /// ([`PANDA_FOREARM`]); another URDF arm's study names its points of S itself.
    pub fn default_for(arm: &str) -> StudyConfig {
        let mut file: toml::Table = toml::Table::new();
        file.insert("arm".into(), toml::Value::String(arm.into()));
        file.try_into().expect("every key but arm has a default")
    }
}

/// The layout of a study's TOML file (the keys of [`StudyConfig`], the controller's at the top level; `k`, the
/// diagonal of K, is written only where it is set).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename = "StudyConfig", deny_unknown_fields)]
struct StudyConfigFile {
    #[serde(default = "d_arm")]
    arm: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    tip: Option<String>,
    #[serde(default = "d_dt")]
    dt: f64,
    /// Default: 3 s (1 s for the Panda).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    duration: Option<f64>,
    #[serde(default = "d_seed", with = "seed_serde")]
    seed: u64,
    #[serde(default = "d_rollouts")]
    rollouts: usize,
    #[serde(default = "d_inverses")]
    inverses: Vec<InverseName>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    strategies: Vec<super::strategy::StrategySpec>,
    #[serde(default = "ControllerConfig::default_kp")]
    kp: Gain,
    #[serde(default = "ControllerConfig::default_kv")]
    kv: Gain,
    #[serde(default = "ControllerConfig::default_kn")]
    kn: Gain,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    k: Option<Gain>,
    /// K = diag(k) ("diagonal", the default, not written) or H⁻¹ ("inertia").
    #[serde(default, skip_serializing_if = "Metric::is_default")]
    metric: Metric,
    #[serde(default)]
    compensate_friction: bool,
    #[serde(default = "ControllerConfig::default_phi_dot")]
    phi_dot: PhiDot,
    /// Default: −20 ([`PANDA_KG`] for the Panda).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    kg: Option<f64>,
    #[serde(default = "d_paired")]
    paired: bool,
    #[serde(default)]
    kg_on: f64,
    /// Default: the paper's point for a planar arm; a spatial arm's study names its own.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    optimise: Option<Vec<String>>,
    #[serde(default)]
    save_trajectories: Vec<usize>,
    #[serde(default = "d_every")]
    trajectory_every: usize,
    #[serde(default = "d_batch")]
    batch: usize,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    trajectory: Option<StudyTrajectory>,
    /// Defaults by arm family: [`d_initial`], [`d_initial_spatial`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    initial: Option<InitialDist>,
    /// Defaults by arm family: [`d_force`], [`d_force_spatial`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    force: Option<ForceDist>,
}

impl From<StudyConfigFile> for StudyConfig {
    fn from(f: StudyConfigFile) -> Self {
        // the keys a file leaves out default by the arm's family (a planar study's file is read as it always was)
        let spatial = crate::model::is_spatial(&f.arm);
        let panda = f.arm == "panda";
        let planar =
            |t: Option<StudyTrajectory>| t.or(Some(StudyTrajectory::Planar(d_trajectory())));
        StudyConfig {
            tip: f.tip,
            dt: f.dt,
            duration: f.duration.unwrap_or(if panda { 1.0 } else { d_duration() }),
            seed: f.seed,
            rollouts: f.rollouts,
            inverses: f.inverses,
            strategies: f.strategies,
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
            kg: f.kg.unwrap_or(if panda { PANDA_KG } else { d_kg() }),
            paired: f.paired,
            kg_on: f.kg_on,
            optimise: f.optimise.unwrap_or_else(|| match (spatial, panda) {
                (false, _) => d_optimise(),
                (true, true) => vec![PANDA_FOREARM.into()],
                (true, false) => Vec::new(),
            }),
            save_trajectories: f.save_trajectories,
            trajectory_every: f.trajectory_every,
            batch: f.batch,
            trajectory: if spatial {
                f.trajectory
            } else {
                planar(f.trajectory)
            },
            initial: f.initial.unwrap_or_else(if spatial {
                d_initial_spatial
            } else {
                d_initial
            }),
            force: f
                .force
                .unwrap_or_else(if spatial { d_force_spatial } else { d_force }),
            arm: f.arm,
        }
    }
}

impl From<StudyConfig> for StudyConfigFile {
    fn from(c: StudyConfig) -> Self {
        let ctl = c.controller;
        StudyConfigFile {
            arm: c.arm,
            tip: c.tip,
            dt: c.dt,
            duration: Some(c.duration),
            seed: c.seed,
            rollouts: c.rollouts,
            inverses: c.inverses,
            strategies: c.strategies,
            kp: ctl.kp,
            kv: ctl.kv,
            kn: ctl.kn,
            k: ctl.k,
            metric: ctl.metric,
            compensate_friction: ctl.compensate_friction,
            phi_dot: ctl.phi_dot,
            kg: Some(c.kg),
            paired: c.paired,
            kg_on: c.kg_on,
            optimise: Some(c.optimise),
            save_trajectories: c.save_trajectories,
            trajectory_every: c.trajectory_every,
            batch: c.batch,
            trajectory: c.trajectory,
            initial: Some(c.initial),
            force: Some(c.force),
        }
    }
}

impl StudyConfig {
    /// A study from the text of its TOML file (`origin` names the file in errors).
    pub fn from_toml(text: &str, origin: &str) -> anyhow::Result<StudyConfig> {
        toml::from_str(text).map_err(|e| anyhow::anyhow!(crate::util::toml_error(origin, text, &e)))
    }

    /// Checks the keys a study adds to a simulation, for an n-link arm (the rest is checked by [`crate::sim::Sim`]).
    pub fn check(&self, n: usize) -> anyhow::Result<()> {
        if n < 3 {
            bail!("arm: a study needs a redundant arm (at least 3 links), this one has {n}");
        }
        self.check_size(n)?;
        if self.rollouts == 0 {
            bail!("rollouts = 0: at least one disturbance is needed");
        }
        if self.inverses.is_empty() {
            bail!("inverses = []: give at least one of \"pinv\", \"dyn\"");
        }
        if self.inverses.contains(&InverseName::Weighted) {
            bail!(
                "inverses: \"weighted\" needs a weight matrix per study; use \"pinv\" or \"dyn\""
            );
        }
        if self.batch == 0 || self.trajectory_every == 0 {
            bail!("batch and trajectory_every must be ≥ 1");
        }
        if !self.kg.is_finite() || !self.kg_on.is_finite() || self.kg_on < 0.0 {
            bail!(
                "kg = {}, kg_on = {}: must be finite, kg_on ≥ 0",
                self.kg,
                self.kg_on
            );
        }
        super::strategy::check(&self.strategies, &self.inverses, &self.controller)?;
        self.force.check(n, self.duration)?;
        self.check_lists()?;
        if self.is_spatial() {
            self.check_spatial(n)
        } else {
            self.check_planar(n)
        }
    }

    /// Whether the study's arm is a URDF arm.
    pub fn is_spatial(&self) -> bool {
        crate::model::is_spatial(&self.arm)
    }

    /// The keys only a planar arm's study takes, and the ones it needs.
    fn check_planar(&self, n: usize) -> anyhow::Result<()> {
        let f = &self.force;
        if self.tip.is_some() {
            bail!("tip: a planar arm's tip is the end of its last link (tip is for URDF arms)");
        }
        if matches!(self.trajectory, Some(StudyTrajectory::Spatial(_))) {
            bail!("trajectory: 3-D points, but the arm is planar (x, y)");
        }
        let i = &self.initial;
        for (key, given) in [
            ("initial.q", i.q.is_some()),
            ("initial.spread", i.spread.is_some()),
            ("force.cone", f.cone.is_some()),
            ("force.radius", f.radius.is_some()),
        ] {
            if given {
                bail!("{key}: for URDF arms; a planar arm's study draws initial.q_free and force.direction");
            }
        }
        let Some(d) = &f.direction else {
            bail!("force.direction: missing (degrees from +x, e.g. {{ uniform = [0, 360] }})");
        };
        d.check("force.direction")?;
        let (Some(q_free), Some(_)) = (&i.q_free, &i.branch) else {
            bail!("initial: a planar arm's study gives q_free and branch (\"plus\", \"minus\" or \"random\")");
        };
        match q_free {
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
        Ok(())
    }

    /// The keys only a URDF arm's study takes, and the ones it needs.
    fn check_spatial(&self, n: usize) -> anyhow::Result<()> {
        let (f, i) = (&self.force, &self.initial);
        if matches!(self.trajectory, Some(StudyTrajectory::Planar(_))) {
            bail!("trajectory: 2-D points, but the arm is spatial (x, y, z)");
        }
        for (key, given) in [
            ("initial.q_free", i.q_free.is_some()),
            ("initial.branch", i.branch.is_some()),
            ("force.direction", f.direction.is_some()),
        ] {
            if given {
                bail!("{key}: for planar arms; a URDF arm's study draws initial.q + initial.spread onto the manifold and directions on the sphere (or force.cone)");
            }
        }
        if self.optimise.is_empty() {
            bail!("optimise: a URDF arm's study names the points of S (LINK:X,Y,Z in that link's frame)");
        }
        if let Some(q) = &i.q {
            if q.len() != n || q.iter().any(|v| !v.is_finite()) {
                bail!("initial.q = {q:?}: {n} finite joint values needed");
            }
        }
        match &i.spread {
            Some(d) => d.check("initial.spread")?,
            None => bail!("initial.spread: missing (what is added to each joint of initial.q, e.g. {{ uniform = [-0.3, 0.3] }})"),
        }
        if let Some(r) = &f.radius {
            r.check("force.radius")?;
            r.check_within(
                "force.radius",
                0.0,
                crate::cpu::arm::MAX_POINT_DISTANCE,
                "a distance off the link, in m",
            )?;
        }
        if let Some(c) = &f.cone {
            let len = c.axis.iter().map(|v| v * v).sum::<f64>().sqrt();
            if !(len.is_finite() && len > 0.0) {
                bail!(
                    "force.cone.axis = {:?}: a finite non-zero vector needed",
                    c.axis
                );
            }
            if !(c.half_angle.is_finite() && (0.0..=180.0).contains(&c.half_angle)) {
                bail!(
                    "force.cone.half_angle = {}: degrees from 0 to 180",
                    c.half_angle
                );
            }
        }
        Ok(())
    }
}

/// An upper bound of the columns of `rollouts.csv` for an n-link arm (the table itself, `table::columns`, sits
/// above this module; its test holds the bound).
pub fn max_columns(n: usize) -> u64 {
    64 + 2 * n as u64
}

impl StudyConfig {
    /// The study as its output's `config.toml` records it: a file arm named as the `arm.toml` written beside.
    pub fn recorded(&self) -> StudyConfig {
        StudyConfig {
            arm: crate::model::recorded_spec(&self.arm),
            ..self.clone()
        }
    }

    /// The name of the copy of a file arm beside the outputs (its loader's: `arm.toml`, `arm.urdf`).
    pub fn arm_file(&self) -> &'static str {
        crate::model::load::loader(&self.arm).copy_name
    }

    /// The arm path of a study read from directory `dir`, taken relative to `dir`.
    pub fn beside(self, dir: &std::path::Path) -> StudyConfig {
        StudyConfig {
            arm: crate::model::spec_beside(dir, &self.arm),
            ..self
        }
    }

    /// The strategies the study compares (one per inverse where none are given).
    fn strategy_count(&self) -> u64 {
        if self.strategies.is_empty() {
            self.inverses.len() as u64
        } else {
            self.strategies.len() as u64
        }
    }

    /// The rollouts of the study: disturbances × strategies × (2 when paired), and each strategy's no-force
    /// baseline pair.
    pub fn runs(&self) -> u64 {
        let s = self.strategy_count();
        product(&[self.rollouts as u64, s, if self.paired { 2 } else { 1 }]).saturating_add(2 * s)
    }

    /// What the study needs, for an n-link arm (the one place that says it): every row is held (for the
    /// summary's quantiles) and written twice (`rollouts.csv` and `rollouts.npy`, and the batches' files until
    /// the end); each f64 rollout in flight logs every `trajectory_every`-th step; saved trajectories are
    /// held and written as text. `steps` is duration / dt.
    pub fn needs(&self, n: usize, steps: u64) -> Needs {
        let cols = max_columns(n);
        let samples = steps / self.trajectory_every.max(1) as u64 + 1;
        let runs_per_disturbance = product(&[self.strategy_count(), 2]);
        let saved = product(&[
            self.save_trajectories.len() as u64,
            runs_per_disturbance,
            samples,
            24 * (3 + n as u64),
        ]);
        let in_flight = product(&[
            rayon::current_num_threads() as u64,
            samples,
            8 * (6 * n as u64 + 10),
        ]);
        Needs {
            memory: product(&[self.runs(), 48 * cols])
                .saturating_add(in_flight)
                .saturating_add(saved),
            disk: product(&[self.runs(), 64 * cols])
                .saturating_add(saved)
                .saturating_add(1 << 20),
            open_files: 4,
        }
    }

    /// Refuses, before anything is drawn, a study whose runs would take more steps than one run may
    /// ([`crate::util::budget::MAX_STEPS`]) or hold more than the memory available.
    fn check_size(&self, n: usize) -> anyhow::Result<()> {
        for (key, v) in [("dt", self.dt), ("duration", self.duration)] {
            if !(v.is_finite() && v > 0.0) {
                bail!("{key} = {v}: must be a finite number > 0 (s)");
            }
        }
        let steps = self.steps()?;
        let needs = Needs {
            disk: 0,
            ..self.needs(n, steps)
        };
        if self.runs() >= steps {
            needs.check("rollouts", self.rollouts, "the study", None)?;
        } else if let Err(e) = needs.check("duration", "", "the study", None) {
            bail!(
                "duration = {}: {}",
                budget::number(self.duration),
                e.problem
            );
        }
        Ok(())
    }

    /// The steps of one run (duration / dt), refused past the ceiling under the key that made it long (a
    /// key of the study file: `dt = 1e-300: …`).
    pub fn steps(&self) -> anyhow::Result<u64> {
        let key = if self.dt < 1e-6 { "dt" } else { "duration" };
        budget::steps(key, "", self.duration, self.dt).map_err(|e| {
            anyhow::anyhow!(
                "{key} = {}: {}",
                budget::number(if key == "dt" { self.dt } else { self.duration }),
                e.problem
            )
        })
    }

    /// Refuses a repeated inverse (every run would be made twice) and saved trajectories of disturbances the
    /// study does not draw (they would be ignored).
    fn check_lists(&self) -> anyhow::Result<()> {
        for (i, inv) in self.inverses.iter().enumerate() {
            if self.inverses[..i].contains(inv) {
                bail!(
                    "inverses: \"{}\" is given twice (each inverse runs once per disturbance)",
                    inv.as_str()
                );
            }
        }
        for (i, k) in self.save_trajectories.iter().enumerate() {
            if *k >= self.rollouts {
                bail!(
                    "save_trajectories: disturbance {k} is not drawn (the study has rollouts = {}: 0…{})",
                    self.rollouts,
                    self.rollouts - 1
                );
            }
            if self.save_trajectories[..i].contains(k) {
                bail!("save_trajectories: disturbance {k} is given twice");
            }
        }
        Ok(())
    }
}

impl ForceDist {
    /// Refuses draws that would be clamped or never act: a position off the link, an onset before 0 or at or
    /// after the end of the run (`duration`), a force duration that is not positive.
    fn check_ranges(&self, duration: f64) -> anyhow::Result<()> {
        self.magnitude.check_within(
            "force.magnitude",
            0.0,
            MAX_FORCE,
            "newtons, at most a giganewton: the direction is drawn apart",
        )?;
        self.position.check_within(
            "force.position",
            0.0,
            1.0,
            "a fraction of the link's length",
        )?;
        self.onset
            .check_within("force.onset", 0.0, duration, "from 0 to the run's duration")?;
        if self.onset.support().0 >= duration {
            bail!(
                "force.onset = {}: at or after the end of the run (duration = {duration} s), the force never acts",
                self.onset.text()
            );
        }
        if let Some(d) = &self.duration {
            d.check_within(
                "force.duration",
                0.0,
                f64::INFINITY,
                "how long the force lasts",
            )?;
            if d.support().0 <= 0.0 && matches!(d, Dist::Fixed(_) | Dist::Choice { .. }) {
                bail!(
                    "force.duration = {}: a force that lasts 0 s never acts",
                    d.text()
                );
            }
        }
        Ok(())
    }

    fn check(&self, n: usize, duration: f64) -> anyhow::Result<()> {
        for (key, d) in [
            ("force.magnitude", &self.magnitude),
            ("force.position", &self.position),
            ("force.onset", &self.onset),
        ] {
            d.check(key)?;
        }
        if let Some(d) = &self.link {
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
        if let Some(d) = &self.duration {
            d.check("force.duration")?;
        }
        self.check_ranges(duration)
    }
}
