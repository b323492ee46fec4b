//! The configuration of a spatial sweep, typed once: [`ManifoldConfig`] holds what the flags of
//! `forcesweep sweep --arm panda|FILE.urdf …` say and what its `config.toml` records (read back with
//! `--config`); [`ManifoldConfig::resolve`] checks it against the arm, chooses the coverage ([`super::coverage`])
//! and returns a [`ManifoldJob`]. Errors are neutral [`InputError`]s naming the key (`free`); the command line
//! shows them under their flags (`--free`).

use std::path::{Path, PathBuf};

use glam::{DMat3, DQuat, DVec3};
use serde::{Deserialize, Serialize};

use super::coverage::{self, AxisRecord, CoverageRecord};
use crate::cpu::arm::{parse_link_point, Arm, Task};
use crate::model::chain::ChainPoint;
use crate::spec::manifold::{ManifoldSpec, Newton};
use crate::sweep::budget::ManifoldSize;
use crate::sweep::config::GridCounts;
use crate::sweep::FieldSelection;
use crate::util::budget::product;
use crate::util::InputError;

/// A rotation matrix by rows.
type Rows = [[f64; 3]; 3];

/// Most seeds per cell.
pub const MAX_SEEDS: usize = 1 << 16;
/// Most points per link of `--body`.
pub const MAX_BODY: usize = 1 << 12;

/// The flags of a spatial sweep and the keys of its `config.toml`, each optional (the defaults are applied by
/// [`ManifoldConfig::resolve`]). Key names are the flags' (`target-pose`, `force-dir`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct ManifoldConfig {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub arm: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tip: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub target: Option<[f64; 3]>,
    /// X, Y, Z, QX, QY, QZ, QW (the quaternion normalised).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub target_pose: Option<[f64; 7]>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub at: Vec<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub body: Option<usize>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub free: Vec<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub grid: Option<GridCounts>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub seeds: Option<usize>,
    /// `urdf` or `none`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub limits: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub force_dir: Option<[f64; 3]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fields: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub out: Option<PathBuf>,
    #[serde(default)]
    pub cpu: bool,
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub gpu: bool,
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub overwrite: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub backend: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub adapter: Option<String>,
}

/// A resolved spatial sweep: the spec plus what is recorded beside its results.
#[derive(Debug, Clone)]
pub struct ManifoldJob {
    pub spec: ManifoldSpec,
    /// The arm as it was named (`panda`, a file).
    pub arm_spec: String,
    /// The force points as `LINK:X,Y,Z` (in the link's frame).
    pub point_names: Vec<String>,
    pub fields: FieldSelection,
    pub out: PathBuf,
    /// The sweep in config-file form (without `out`; a file arm named as the `arm.urdf` beside it).
    pub config: ManifoldConfig,
    pub coverage: CoverageRecord,
    pub size: ManifoldSize,
    /// The input named when the sweep would not fit (`grid` or `seeds`).
    pub size_input: (&'static str, String),
}

impl ManifoldJob {
    /// Refuses the sweep before anything is written when its files would not fit the free space at `out`.
    pub fn check_output(&self, out: &Path) -> Result<(), InputError> {
        let n = self.size.needs();
        let (k, v) = &self.size_input;
        crate::util::budget::Needs { memory: 0, ..n }.check(k, v, "the sweep", Some(out))
    }
}

/// Parses `--target-pose X,Y,Z,QX,QY,QZ,QW`: finite, the quaternion not zero.
pub fn parse_pose(text: &str) -> Result<[f64; 7], InputError> {
    let v = crate::util::numbers("target-pose", text, Some(7))?;
    let norm = (v[3] * v[3] + v[4] * v[4] + v[5] * v[5] + v[6] * v[6]).sqrt();
    if !(norm > 1e-12 && norm.is_finite()) {
        return Err(InputError::new(
            "target-pose",
            text,
            "the quaternion QX,QY,QZ,QW must be non-zero (it is normalised)",
        ));
    }
    Ok([v[0], v[1], v[2], v[3], v[4], v[5], v[6]])
}

/// Parses a 3-vector for `key` (`target`, `force-dir`).
pub fn parse_vec3(key: &'static str, text: &str) -> Result<[f64; 3], InputError> {
    let v = crate::util::numbers(key, text, Some(3))?;
    Ok([v[0], v[1], v[2]])
}

/// Parses `--force-dir FX,FY,FZ`: finite and non-zero.
pub fn parse_direction3(text: &str) -> Result<[f64; 3], InputError> {
    let d = parse_vec3("force-dir", text)?;
    let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    if !(n > 0.0 && n.is_finite()) {
        return Err(InputError::new("force-dir", text, "must be non-zero"));
    }
    Ok(d)
}

/// `a,b,c` of a vector, as the command line writes it.
fn text_of(v: &[f64]) -> String {
    v.iter()
        .map(|x| x.to_string())
        .collect::<Vec<_>>()
        .join(",")
}

/// The K points of `--body` along every body's segment from its joint to the next (the tip for the last), at
/// j/K of it, j = 1…K, with their `LINK:X,Y,Z` names (in the body's own link frame).
fn body_points(arm: &Arm, k: usize) -> Vec<(ChainPoint, String)> {
    let chain = &arm.chain;
    let n = chain.n();
    let mut out = Vec::new();
    for b in 0..n {
        let end = if b + 1 < n {
            chain.joints[b + 1].origin.translation
        } else {
            chain.tip_placement.translation
        };
        let link = chain
            .links
            .iter()
            .find(|l| l.body == Some(b) && l.on_chain && l.placement == glam::DAffine3::IDENTITY);
        for j in 1..=k {
            let p = end * (j as f64 / k as f64);
            let local = link.map_or(p, |l| l.placement.inverse().transform_point3(p));
            let name = link.map_or_else(|| format!("body{b}"), |l| l.name.clone());
            out.push((
                ChainPoint {
                    body: b,
                    offset: p.to_array(),
                },
                format!("{name}:{}", text_of(&local.to_array())),
            ));
        }
    }
    out
}

/// The names of joints `js`.
fn joint_names(arm: &Arm, js: &[usize]) -> Vec<String> {
    js.iter()
        .map(|&j| arm.chain.joints[j].name.clone())
        .collect()
}

/// The grid's axes as recorded, with their joints' names.
fn axis_records(arm: &Arm, free: &[usize], axes: &[crate::cpu::ik::Axis]) -> Vec<AxisRecord> {
    free.iter()
        .zip(axes)
        .map(|(&j, a)| AxisRecord {
            joint: arm.chain.joints[j].name.clone(),
            lo: a.lo,
            hi: a.hi,
            count: a.count,
        })
        .collect()
}

impl ManifoldConfig {
    /// Reads a config file; errors name the file. Relative paths in it are taken relative to its directory.
    pub fn read(path: &Path) -> anyhow::Result<ManifoldConfig> {
        let (cfg, dir): (ManifoldConfig, _) = crate::util::read_config_file(path)?;
        Ok(ManifoldConfig {
            arm: cfg.arm.map(|a| crate::model::spec_beside(&dir, &a)),
            out: cfg.out.map(|o| crate::util::path_beside(&dir, o)),
            ..cfg
        })
    }

    /// `self` with every value that `over` gives replaced by it (flags on the command line over a file). A
    /// target of either form on the command line replaces the file's target of both forms.
    pub fn overlay(self, over: &ManifoldConfig) -> ManifoldConfig {
        let o = over.clone();
        let new_target = o.target.is_some() || o.target_pose.is_some();
        ManifoldConfig {
            arm: o.arm.or(self.arm),
            tip: o.tip.or(self.tip),
            target: if new_target { o.target } else { self.target },
            target_pose: if new_target {
                o.target_pose
            } else {
                self.target_pose
            },
            at: if o.at.is_empty() { self.at } else { o.at },
            body: o.body.or(self.body),
            free: if o.free.is_empty() { self.free } else { o.free },
            grid: o.grid.or(self.grid),
            seeds: o.seeds.or(self.seeds),
            limits: o.limits.or(self.limits),
            force_dir: o.force_dir.or(self.force_dir),
            fields: o.fields.or(self.fields),
            out: o.out.or(self.out),
            cpu: o.cpu || self.cpu,
            gpu: o.gpu || self.gpu,
            overwrite: o.overwrite || self.overwrite,
            backend: o.backend.or(self.backend),
            adapter: o.adapter.or(self.adapter),
        }
    }

    /// The configuration as `config.toml`.
    pub fn to_toml(&self) -> anyhow::Result<String> {
        Ok(toml::to_string(self)?)
    }

    /// The arm with its task, and the held target (position, rotation).
    fn arm_and_target(&self) -> anyhow::Result<(String, Arm, [f64; 3], Option<Rows>)> {
        let arm_spec = self
            .arm
            .clone()
            .ok_or_else(|| InputError::new("arm", "", "give a URDF arm (panda or FILE.urdf)"))?;
        let urdf = crate::model::load_spatial(&arm_spec, self.tip.as_deref())?;
        let (task, target, rot) = match (self.target, self.target_pose) {
            (Some(_), Some(p)) => {
                return Err(InputError::new(
                    "target-pose",
                    text_of(&p),
                    "give --target (a position) or --target-pose (a pose), not both",
                )
                .into())
            }
            (None, None) => {
                return Err(InputError::new(
                    "target",
                    "",
                    "X,Y,Z is required (or --target-pose X,Y,Z,QX,QY,QZ,QW)",
                )
                .into())
            }
            (Some(t), None) => (Task::Position, t, None),
            (None, Some(p)) => {
                let q = DQuat::from_xyzw(p[3], p[4], p[5], p[6]).normalize();
                let r = DMat3::from_quat(q).transpose().to_cols_array_2d();
                (Task::Pose, [p[0], p[1], p[2]], Some(r))
            }
        };
        let arm = Arm {
            chain: urdf.chain,
            task,
        };
        let (n, m) = (arm.n(), task.m());
        if n < m {
            return Err(InputError::new(
                "arm",
                &arm_spec,
                format!(
                    "{n} moving joints cannot hold the {} task (m = {m})",
                    task.name()
                ),
            )
            .into());
        }
        Ok((arm_spec, arm, target, rot))
    }

    /// The force points (`at`, then `body`) and their names.
    fn points(&self, arm: &Arm) -> anyhow::Result<Vec<(ChainPoint, String)>> {
        let mut out = Vec::new();
        for s in &self.at {
            let p = parse_link_point("at", s, &arm.chain)?;
            out.push((p, s.trim().to_string()));
        }
        if let Some(k) = self.body {
            if k == 0 || k > MAX_BODY {
                return Err(InputError::new(
                    "body",
                    k,
                    format!("give 1 to {MAX_BODY} points per link"),
                )
                .into());
            }
            out.extend(body_points(arm, k));
        }
        if out.is_empty() {
            return Err(InputError::new(
                "at",
                "",
                "LINK:X,Y,Z is required (or --body K), e.g. panda_link4:0,0,0",
            )
            .into());
        }
        Ok(out)
    }

    /// Per joint, the limits a sample must respect.
    fn limits(&self, arm: &Arm) -> Result<(String, Vec<[f64; 2]>), InputError> {
        let mode = self.limits.clone().unwrap_or_else(|| "urdf".into());
        let inf = [f64::NEG_INFINITY, f64::INFINITY];
        let l = match mode.as_str() {
            "urdf" => arm
                .chain
                .joints
                .iter()
                .map(|j| match (j.continuous, j.limits) {
                    (false, Some(l)) => [l.lower, l.upper],
                    _ => inf,
                })
                .collect(),
            "none" => vec![inf; arm.n()],
            _ => return Err(InputError::new("limits", &mode, "expected urdf or none")),
        };
        Ok((mode, l))
    }

    /// The free joints named by `free` (indices, ascending), checked against the arm.
    fn named_free(&self, arm: &Arm) -> Result<Vec<usize>, InputError> {
        let text = self.free.join(",");
        let err = |p: String| InputError::new("free", &text, p);
        let names: Vec<&str> = arm.chain.joints.iter().map(|j| j.name.as_str()).collect();
        let mut free = Vec::new();
        for f in &self.free {
            let f = f.trim();
            let j = names.iter().position(|n| *n == f).ok_or_else(|| {
                err(format!(
                    "no moving joint {f:?} (joints: {})",
                    names.join(", ")
                ))
            })?;
            if free.contains(&j) {
                return Err(err(format!("joint {f} is named twice")));
            }
            free.push(j);
        }
        let most = arm.n() - arm.task.m();
        if free.len() > most {
            return Err(err(format!(
                "at most n − m = {most} joints can be free ({} joints, the {} task holds {})",
                arm.n(),
                arm.task.name(),
                arm.task.m()
            )));
        }
        free.sort_unstable();
        Ok(free)
    }

    /// The fields to write: as for planar sweeps, every field by default and none with `--body` (K points per
    /// link would write 5·K·n files).
    fn field_selection(&self) -> anyhow::Result<FieldSelection> {
        let default = if self.body.is_some() { "none" } else { "all" };
        Ok(FieldSelection::parse(
            self.fields.as_deref().unwrap_or(default),
        )?)
    }

    /// Checks the configuration, chooses the coverage and returns the job.
    pub fn resolve(&self) -> anyhow::Result<ManifoldJob> {
        let (arm_spec, arm, target, target_rot) = self.arm_and_target()?;
        let (limits_mode, limits) = self.limits(&arm)?;
        let named = self.named_free(&arm)?;
        let fields = self.field_selection()?;
        let seed_count = self.seeds.unwrap_or(coverage::DEFAULT_SEEDS);
        if seed_count == 0 || seed_count > MAX_SEEDS {
            let problem = format!("give 1 to {MAX_SEEDS} seeds per cell");
            return Err(InputError::new("seeds", seed_count, problem).into());
        }
        let force_dir = self.force_dir.unwrap_or([1.0, 0.0, 0.0]);
        let points = self.points(&arm)?;
        let reference = self.reference(&arm, target, target_rot)?;
        let chosen = if self.free.is_empty() {
            "default"
        } else {
            "flags"
        };
        let free = if self.free.is_empty() {
            let solved = coverage::default_solved(&arm, &reference);
            (0..arm.n()).filter(|j| !solved.contains(j)).collect()
        } else {
            named
        };
        let solved: Vec<usize> = (0..arm.n()).filter(|j| !free.contains(j)).collect();
        let counts = self.counts(free.len())?;
        let grid_text = GridCounts::Each(counts.clone()).text();
        let size = self.size(&arm, &counts, seed_count, points.len(), &fields);
        let size_input = self.size_input(&grid_text, seed_count);
        let (k, v) = &size_input;
        crate::util::budget::Needs {
            disk: 0,
            ..size.needs()
        }
        .check(k, v, "the sweep", None)?;
        let axes = coverage::axes(&arm, &limits, &free, &counts);
        let seeds = coverage::seeds(&arm, &limits, &solved, &reference, seed_count);
        let newton = Newton::DEFAULT;
        let coverage = CoverageRecord {
            chosen: chosen.into(),
            free: joint_names(&arm, &free),
            solved: joint_names(&arm, &solved),
            axes: axis_records(&arm, &free, &axes),
            seeds: seeds.clone(),
            seed_rule: coverage::SEED_RULE.into(),
            reference,
            newton: newton.into(),
            limits: limits_mode.clone(),
        };
        let dir = DVec3::from_array(force_dir).normalize().to_array();
        let spec = ManifoldSpec {
            arm,
            target,
            target_rot,
            free,
            axes,
            solved,
            seeds,
            limits,
            points: points.iter().map(|p| p.0).collect(),
            force_dir: dir,
            newton,
        };
        let config = self.recorded(&arm_spec, limits_mode, force_dir, &fields);
        Ok(ManifoldJob {
            spec,
            arm_spec,
            point_names: points.into_iter().map(|p| p.1).collect(),
            fields,
            out: self
                .out
                .clone()
                .unwrap_or_else(|| PathBuf::from("outputs/sweep")),
            config,
            coverage,
            size,
            size_input,
        })
    }

    /// The reference point of the coverage: the mid-limit configuration projected onto 𝒜; refused (naming the
    /// target) where the projection fails.
    fn reference(
        &self,
        arm: &Arm,
        target: [f64; 3],
        target_rot: Option<[[f64; 3]; 3]>,
    ) -> Result<Vec<f64>, InputError> {
        let probe = crate::cpu::manifold::Target {
            pos: DVec3::from_array(target),
            rot: target_rot.map(|r| DMat3::from_cols_array_2d(&r).transpose()),
        };
        coverage::reference_point(arm, &probe).ok_or_else(|| {
            let value = self.target_pose.map_or_else(|| text_of(&target), |p| text_of(&p));
            let key = if self.target_pose.is_some() { "target-pose" } else { "target" };
            InputError::new(
                key,
                value,
                "damped least squares from the mid-limit configuration does not reach it (it may be out of \
                 reach): the redundant space 𝒜 is empty",
            )
        })
    }

    /// The grid's counts for `d` free joints (`grid`, or the default).
    fn counts(&self, d: usize) -> Result<Vec<usize>, InputError> {
        let Some(g) = &self.grid else {
            return Ok(vec![coverage::default_count(d); d]);
        };
        let c = g.expand(d)?;
        if let Some(bad) = c.iter().find(|&&c| c == 0) {
            let problem = format!("{bad} is not a whole number of cells ≥ 1");
            return Err(InputError::new("grid", g.text(), problem));
        }
        Ok(c)
    }

    /// The configuration as `config.toml` records it (without `out`; a file arm as the `arm.urdf` beside it).
    fn recorded(
        &self,
        arm_spec: &str,
        limits: String,
        force_dir: [f64; 3],
        fields: &FieldSelection,
    ) -> ManifoldConfig {
        ManifoldConfig {
            arm: Some(crate::model::recorded_spec(arm_spec)),
            tip: self.tip.clone(),
            target: self.target,
            target_pose: self.target_pose,
            at: self.at.clone(),
            body: self.body,
            free: self.free.clone(),
            grid: self.grid.clone(),
            seeds: self.seeds,
            limits: Some(limits),
            force_dir: Some(force_dir),
            fields: Some(fields.text()),
            cpu: self.cpu,
            ..ManifoldConfig::default()
        }
    }

    /// The sizes of the sweep (saturating).
    fn size(
        &self,
        arm: &Arm,
        counts: &[usize],
        seeds: usize,
        points: usize,
        fields: &FieldSelection,
    ) -> ManifoldSize {
        let cells = product(&counts.iter().map(|&c| c as u64).collect::<Vec<_>>());
        let points = points as u64;
        ManifoldSize {
            cells,
            samples: product(&[cells, seeds as u64]),
            points,
            joints: arm.n() as u64,
            chunk: super::reference::TWIN_CHUNK as u64,
            measures_written: fields.count() as u64,
            pictures: product(&[points, 4]),
        }
    }

    /// The input named when the sweep would not fit: `seeds` where they were given and the grid was not, else
    /// the grid (as given, or its default counts).
    fn size_input(&self, grid: &str, seeds: usize) -> (&'static str, String) {
        match (&self.grid, self.seeds) {
            (Some(g), _) => ("grid", g.text()),
            (None, Some(_)) => ("seeds", seeds.to_string()),
            (None, None) => ("grid", grid.to_string()),
        }
    }
}
