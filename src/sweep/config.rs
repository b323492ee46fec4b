//! The configuration of a sweep, typed once: [`SweepConfig`] holds what the flags of `forcesweep sweep` say and
//! what its `config.toml` records (read back with `--config`), and [`SweepConfig::resolve`] checks it against the
//! arm and turns it into a [`SweepJob`]. Errors are neutral [`InputError`]s naming the key (`grid`); the command
//! line shows them under their flags (`--grid`).
//!
//! Numbers are stored as numbers (`grid = 512`, `target = [0.0, 2.2]`); the text forms of the command line
//! (`grid = "512"`, `target = "0,2.2"`) are read too, so config files written by earlier versions still work.

use std::path::{Path, PathBuf};

use nalgebra::Vector2;
use serde::{Deserialize, Deserializer, Serialize};

use super::FieldSelection;
use crate::cpu::ik::{Axis, Grid};
use crate::cpu::BodyPoint;
use crate::model::Model;
use crate::spec::SweepSpec;
use crate::util::budget::product;
use crate::util::{numbers, InputError};

use super::budget::SweepSize;

/// Cells per axis: one count for every free joint, or one per free joint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum GridCounts {
    One(usize),
    Each(Vec<usize>),
}

impl GridCounts {
    /// Parses `N` or `N1,…,Nk` (whole numbers ≥ 1).
    pub fn parse(text: &str) -> Result<GridCounts, InputError> {
        let err = |p: String| InputError::new("grid", text, p);
        let values = numbers("grid", text, None)?;
        let counts = values
            .iter()
            .map(|&c| {
                if c >= 1.0 && c.fract() == 0.0 && c <= u32::MAX as f64 {
                    Ok(c as usize)
                } else {
                    Err(err(format!("{c} is not a whole number of cells ≥ 1")))
                }
            })
            .collect::<Result<Vec<_>, _>>()?;
        match counts.len() {
            0 => Err(err("give a number of cells".into())),
            1 => Ok(GridCounts::One(counts[0])),
            _ => Ok(GridCounts::Each(counts)),
        }
    }

    /// The counts for `free` free joints.
    pub fn expand(&self, free: usize) -> Result<Vec<usize>, InputError> {
        match self {
            GridCounts::One(c) => Ok(vec![*c; free]),
            GridCounts::Each(v) if v.len() == free => Ok(v.clone()),
            GridCounts::Each(v) => Err(InputError::new(
                "grid",
                self.text(),
                format!(
                    "give one count or {free} (one per free joint), got {}",
                    v.len()
                ),
            )),
        }
    }

    pub fn text(&self) -> String {
        match self {
            GridCounts::One(c) => c.to_string(),
            GridCounts::Each(v) => v
                .iter()
                .map(|c| c.to_string())
                .collect::<Vec<_>>()
                .join(","),
        }
    }
}

/// Parses `A,B` into two finite numbers, for the key `key`.
pub fn parse_pair(key: &'static str, text: &str) -> Result<[f64; 2], InputError> {
    let v = numbers(key, text, Some(2))?;
    Ok([v[0], v[1]])
}

/// `--range LO,HI`: finite, LO ≤ HI, and HI − LO finite (the grid's spacing is (HI − LO)/(N − 1)).
pub fn parse_range(text: &str) -> Result<[f64; 2], InputError> {
    let r = parse_pair("range", text)?;
    if r[0] > r[1] {
        return Err(InputError::new("range", text, "LO must not exceed HI"));
    }
    if !(r[1] - r[0]).is_finite() {
        return Err(InputError::new(
            "range",
            text,
            "HI − LO overflows f64 (joint angles are in radians: −π,π covers every configuration)",
        ));
    }
    Ok(r)
}

/// `--force-dir FX,FY`: finite and non-zero.
pub fn parse_direction(text: &str) -> Result<[f64; 2], InputError> {
    let d = parse_pair("force-dir", text)?;
    if d == [0.0, 0.0] {
        return Err(InputError::new("force-dir", text, "must be non-zero"));
    }
    Ok(d)
}

/// Refuses a target beyond the arm's reach: no configuration holds the tip there, so 𝒜 is empty.
fn check_reach(target: [f64; 2], model: &Model) -> Result<(), InputError> {
    let d = target[0].hypot(target[1]);
    if d > model.reach() {
        return Err(InputError::new(
            "target",
            format!("{},{}", target[0], target[1]),
            format!(
                "{d} m from the base, beyond the arm's reach of {} m: the redundant space 𝒜 is empty",
                model.reach()
            ),
        ));
    }
    Ok(())
}

/// A value of a config file given either as TOML numbers or as the command line's text.
#[derive(Deserialize)]
#[serde(untagged)]
enum NumbersOrText {
    Number(f64),
    Numbers(Vec<f64>),
    Text(String),
}

fn de_with<'de, D, T>(
    d: D,
    parse_text: impl Fn(&str) -> Result<T, InputError>,
) -> Result<Option<T>, D::Error>
where
    D: Deserializer<'de>,
{
    let text = match Option::<NumbersOrText>::deserialize(d)? {
        None => return Ok(None),
        Some(NumbersOrText::Text(t)) => t,
        Some(NumbersOrText::Number(x)) => x.to_string(),
        Some(NumbersOrText::Numbers(v)) => v
            .iter()
            .map(|x| x.to_string())
            .collect::<Vec<_>>()
            .join(","),
    };
    parse_text(&text)
        .map(Some)
        .map_err(serde::de::Error::custom)
}

fn de_target<'de, D: Deserializer<'de>>(d: D) -> Result<Option<[f64; 2]>, D::Error> {
    de_with(d, |t| parse_pair("target", t))
}
fn de_range<'de, D: Deserializer<'de>>(d: D) -> Result<Option<[f64; 2]>, D::Error> {
    de_with(d, parse_range)
}
fn de_direction<'de, D: Deserializer<'de>>(d: D) -> Result<Option<[f64; 2]>, D::Error> {
    de_with(d, parse_direction)
}
fn de_grid<'de, D: Deserializer<'de>>(d: D) -> Result<Option<GridCounts>, D::Error> {
    de_with(d, GridCounts::parse)
}
fn de_fields<'de, D: Deserializer<'de>>(d: D) -> Result<Option<FieldSelection>, D::Error> {
    Option::<String>::deserialize(d)?
        .map(|t| FieldSelection::parse(&t).map_err(serde::de::Error::custom))
        .transpose()
}
fn se_fields<S: serde::Serializer>(f: &Option<FieldSelection>, s: S) -> Result<S::Ok, S::Error> {
    match f {
        Some(f) => s.serialize_str(&f.text()),
        None => s.serialize_none(),
    }
}

/// One point or a list of points (`at = "2:1.0"` or `at = ["2:1.0", "3:0.5"]`).
fn de_points<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<String>, D::Error> {
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum OneOrMany {
        One(String),
        Many(Vec<String>),
    }
    Ok(match OneOrMany::deserialize(d)? {
        OneOrMany::One(s) => vec![s],
        OneOrMany::Many(v) => v,
    })
}

/// The flags of a sweep and the keys of its `config.toml`, each optional (the defaults are applied by
/// [`SweepConfig::resolve`]). Key names are the flags' (`force-dir`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct SweepConfig {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub arm: Option<String>,
    #[serde(
        default,
        deserialize_with = "de_target",
        skip_serializing_if = "Option::is_none"
    )]
    pub target: Option<[f64; 2]>,
    #[serde(
        default,
        deserialize_with = "de_points",
        skip_serializing_if = "Vec::is_empty"
    )]
    pub at: Vec<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub body: Option<usize>,
    #[serde(
        default,
        deserialize_with = "de_grid",
        skip_serializing_if = "Option::is_none"
    )]
    pub grid: Option<GridCounts>,
    #[serde(
        default,
        deserialize_with = "de_range",
        skip_serializing_if = "Option::is_none"
    )]
    pub range: Option<[f64; 2]>,
    #[serde(
        default,
        deserialize_with = "de_direction",
        skip_serializing_if = "Option::is_none"
    )]
    pub force_dir: Option<[f64; 2]>,
    #[serde(
        default,
        deserialize_with = "de_fields",
        serialize_with = "se_fields",
        skip_serializing_if = "Option::is_none"
    )]
    pub fields: Option<FieldSelection>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub out: Option<PathBuf>,
    #[serde(default)]
    pub cpu: bool,
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub gpu: bool,
    /// Replace an existing output (`--overwrite`; `force`, its old name, is read too).
    #[serde(default, alias = "force", skip_serializing_if = "std::ops::Not::not")]
    pub overwrite: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub backend: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub adapter: Option<String>,
}

/// A resolved sweep: the spec plus what is recorded beside its results.
#[derive(Debug, Clone)]
pub struct SweepJob {
    pub spec: SweepSpec,
    /// The arm as it was named (`paper`, `paper:N` or a file).
    pub arm_spec: String,
    pub fields: FieldSelection,
    /// Where the outputs go.
    pub out: PathBuf,
    /// The sweep in config-file form (without `out`), written as `config.toml`.
    pub config: SweepConfig,
    /// Its sizes (what it needs: [`SweepSize::needs`]).
    pub size: SweepSize,
    /// The input named when its files would not fit the disk (`grid` and its counts, or the points).
    pub disk_input: (&'static str, String),
}

impl SweepJob {
    /// Refuses the sweep when its fields, held in memory instead of written, would not fit the memory available.
    pub fn check_held(&self) -> Result<(), InputError> {
        let (key, value) = &self.disk_input;
        self.size.check_held(key, value)
    }

    /// Refuses the sweep before anything is written when its files would not fit the free space at `out`.
    pub fn check_output(&self, out: &Path) -> Result<(), InputError> {
        let (key, value) = &self.disk_input;
        self.size.check_output(key, value, out)
    }
}

impl SweepConfig {
    /// Reads a config file; errors name the file.
    pub fn read(path: &Path) -> anyhow::Result<SweepConfig> {
        let (cfg, dir): (SweepConfig, _) = crate::util::read_config_file(path)?;
        Ok(cfg.beside(&dir))
    }

    /// The paths of a config read from directory `dir` (the arm file, `out`) taken relative to `dir`.
    pub fn beside(self, dir: &Path) -> SweepConfig {
        SweepConfig {
            arm: self.arm.map(|a| crate::model::spec_beside(dir, &a)),
            out: self.out.map(|o| crate::util::path_beside(dir, o)),
            ..self
        }
    }

    /// `self` with every value that `over` gives replaced by it (flags on the command line over a file).
    pub fn overlay(self, over: &SweepConfig) -> SweepConfig {
        let o = over.clone();
        SweepConfig {
            arm: o.arm.or(self.arm),
            target: o.target.or(self.target),
            at: if o.at.is_empty() { self.at } else { o.at },
            body: o.body.or(self.body),
            grid: o.grid.or(self.grid),
            range: o.range.or(self.range),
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

    /// The force points: `at` parsed against the arm, then `body` points on every link.
    fn points(&self, model: &Model) -> anyhow::Result<Vec<BodyPoint>> {
        let mut points = self
            .at
            .iter()
            .map(|s| BodyPoint::parse(s, model))
            .collect::<Result<Vec<_>, _>>()?;
        if let Some(k) = self.body {
            if k == 0 {
                return Err(InputError::new("body", 0, "give at least one point per link").into());
            }
            for (i, l) in model.links.iter().enumerate() {
                points.extend((1..=k).map(|j| BodyPoint {
                    link: i,
                    dist: l.length * j as f64 / k as f64,
                }));
            }
        }
        if points.is_empty() {
            return Err(InputError::new("at", "", "LINK:DIST is required (or --body K)").into());
        }
        Ok(points)
    }

    /// Checks the configuration against the arm, applies the defaults and returns the job; its `config` is this
    /// one resolved (every point listed, the defaults written out), as `config.toml` records it.
    pub fn resolve(&self) -> anyhow::Result<SweepJob> {
        let arm_spec = self.arm.clone().unwrap_or_else(|| "paper".into());
        let model = crate::model::load_planar(&arm_spec)?;
        let n = model.n();
        if n < 3 {
            return Err(InputError::new(
                "arm",
                &arm_spec,
                format!("the redundant space needs at least 3 links, the arm has {n}"),
            )
            .into());
        }
        let target = self
            .target
            .ok_or_else(|| InputError::new("target", "", "X,Y is required"))?;
        check_reach(target, &model)?;
        let counts = self.grid.clone().unwrap_or(GridCounts::One(256));
        let range = self
            .range
            .unwrap_or([-std::f64::consts::PI, std::f64::consts::PI]);
        let grid = Grid {
            axes: counts
                .expand(n - 2)?
                .into_iter()
                .map(|count| Axis {
                    lo: range[0],
                    hi: range[1],
                    count,
                })
                .collect(),
        };
        let fields = self.fields.clone().unwrap_or(if self.body.is_some() {
            FieldSelection::None
        } else {
            FieldSelection::All
        });
        let (size, disk_input) = self.check_size(&grid, n, &fields, &counts)?;
        let points = self.points(&model)?;
        let force_dir = self.force_dir.unwrap_or([1.0, 0.0]);
        let out = self
            .out
            .clone()
            .unwrap_or_else(|| PathBuf::from("outputs/sweep"));
        let spec = SweepSpec {
            model,
            target: Vector2::from(target),
            grid,
            points,
            force_dir: Vector2::from(force_dir),
        };
        spec.validate()?;
        let config = SweepConfig {
            // a file arm is recorded as the copy written beside the config (`arm.toml`)
            arm: Some(crate::model::recorded_spec(&arm_spec)),
            target: Some(target),
            at: spec
                .points
                .iter()
                .map(|p| format!("{}:{}", p.link + 1, p.dist))
                .collect(),
            grid: Some(counts),
            range: Some(range),
            force_dir: Some(force_dir),
            fields: Some(fields.clone()),
            // where the outputs go is the command line's business: the config repeats the sweep from anywhere
            out: None,
            cpu: self.cpu,
            ..SweepConfig::default()
        };
        Ok(SweepJob {
            spec,
            arm_spec,
            fields,
            out,
            config,
            size,
            disk_input,
        })
    }

    /// Refuses a sweep whose buffers would not fit the memory available, from the counts alone (before a
    /// force point is built); returns its sizes and the input to name if its files would not fit the disk.
    fn check_size(
        &self,
        grid: &Grid,
        n: usize,
        fields: &FieldSelection,
        counts: &GridCounts,
    ) -> Result<(SweepSize, (&'static str, String)), InputError> {
        let size = self.size(grid, n, fields);
        let (key, value) = self.points_input();
        size.check_memory(key, &value)?;
        // the disk fills with cells × points: name whichever is the larger
        let disk_input = if size.cells >= size.points {
            ("grid", counts.text())
        } else {
            self.points_input()
        };
        Ok((size, disk_input))
    }

    /// The sizes of the sweep on `grid` for an n-link arm, from the counts alone (saturating).
    fn size(&self, grid: &Grid, n: usize, fields: &FieldSelection) -> SweepSize {
        let body = self.body.unwrap_or(0) as u64;
        let points = product(&[body, n as u64]).saturating_add(self.at.len() as u64);
        SweepSize {
            cells: product(&grid.axes.iter().map(|a| a.count as u64).collect::<Vec<_>>()),
            points,
            links: n as u64,
            measures_written: fields.count() as u64,
        }
    }

    /// The input named when a sweep's buffers are too big: the points (`body`, or `at`) that set their size.
    fn points_input(&self) -> (&'static str, String) {
        match self.body {
            Some(k) => ("body", k.to_string()),
            None => ("at", self.at.join(" ")),
        }
    }

    /// The configuration as `config.toml`.
    pub fn to_toml(&self) -> anyhow::Result<String> {
        Ok(toml::to_string(self)?)
    }
}
