//! The flags of `forcesweep capability` and the keys of its `config.toml` ([`CapabilityConfig`]), and their
//! resolution into a checked [`CapabilityJob`]: the arm, the force point, the joint ranges, the voxel box, the
//! slices, and the run's needs against memory and disk (refused before anything is computed).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::cpu::arm::{parse_link_point, Arm, Task};
use crate::model::is_spatial;
use crate::spec::capability::{
    joint_ranges, multipliers, reach_bound, CapabilitySpec, VoxelGrid, MAX_SAMPLES,
};
use crate::util::budget::{bytes, Needs};
use crate::util::InputError;

/// The default number of samples.
pub const DEFAULT_SAMPLES: u64 = 10_000_000;
/// The default voxel edge (m).
pub const DEFAULT_VOXEL: f64 = 0.02;

/// The flags of a capability map and the keys of its `config.toml`, each optional (defaults applied by
/// [`CapabilityConfig::resolve`]).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct CapabilityConfig {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub arm: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tip: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub at: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub voxel: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub samples: Option<u64>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub slice: Vec<String>,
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
    /// Samples per chunk (results do not depend on it; not recorded).
    #[serde(skip)]
    pub chunk: Option<usize>,
}

/// A plane of voxels to draw: `axis` (0 = x, 1 = y, 2 = z) held at `value` (m), which lies in voxel layer `layer`.
#[derive(Debug, Clone, PartialEq)]
pub struct SliceAt {
    pub axis: usize,
    pub value: f64,
    pub layer: usize,
}

impl SliceAt {
    pub fn axis_name(&self) -> &'static str {
        ["x", "y", "z"][self.axis]
    }

    /// The PNG's name: `slice_z+0.500.png`.
    pub fn file(&self) -> String {
        format!("slice_{}{:+.3}.png", self.axis_name(), self.value)
    }
}

/// A resolved run: the spec, the slices and what is recorded beside the results.
#[derive(Debug, Clone)]
pub struct CapabilityJob {
    pub spec: CapabilitySpec,
    /// The force point as given (`panda_link4:0,0,0`).
    pub at: String,
    pub slices: Vec<SliceAt>,
    pub out: PathBuf,
    pub config: CapabilityConfig,
    pub chunk: Option<usize>,
}

/// Parses `--samples` (`10000000`, `1e7`): a whole number from 1 to 2³² − 1.
pub fn parse_samples(text: &str) -> Result<u64, InputError> {
    let err = || {
        InputError::new(
            "samples",
            text,
            format!("expected a whole number of samples from 1 to {MAX_SAMPLES} (2³² − 1; the stream indexes samples in 32 bits)"),
        )
    };
    let v: f64 = text.trim().parse().map_err(|_| err())?;
    if !(v.is_finite() && v >= 1.0 && v.fract() == 0.0 && v <= MAX_SAMPLES as f64) {
        return Err(err());
    }
    Ok(v as u64)
}

/// Refuses a voxel wider than the arm's reach (`reach`: the bound on the tip's distance from the first joint).
fn voxel_within_reach(voxel: f64, reach: f64) -> Result<(), InputError> {
    if voxel > 2.0 * reach {
        return Err(InputError::new(
            "voxel",
            crate::util::fmt_value(voxel),
            format!(
                "a voxel wider than the arm's reach ({:.3} m across) makes a map of one voxel",
                2.0 * reach
            ),
        ));
    }
    Ok(())
}

/// Parses `--voxel`: a finite edge length > 0 (m).
pub fn parse_voxel(text: &str) -> Result<f64, InputError> {
    match text.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(InputError::new(
            "voxel",
            text,
            "expected the voxel edge in metres, a finite number > 0",
        )),
    }
}

/// Parses `--slice AXIS=VALUE` (`z=0.5`): the axis and the coordinate (m).
pub fn parse_slice(text: &str) -> Result<(usize, f64), InputError> {
    let err = |p: &str| InputError::new("slice", text, p);
    let (axis, value) = text
        .split_once('=')
        .ok_or_else(|| err("expected AXIS=VALUE with AXIS x, y or z, e.g. z=0.5 (m)"))?;
    let axis = match axis.trim() {
        "x" => 0,
        "y" => 1,
        "z" => 2,
        _ => return Err(err("the axis must be x, y or z (e.g. z=0.5)")),
    };
    match value.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok((axis, v)),
        _ => Err(err("the coordinate must be a finite number (m)")),
    }
}

impl CapabilityConfig {
    /// Reads a `config.toml`; paths in it (the arm file) are taken relative to its directory.
    pub fn read(path: &Path) -> anyhow::Result<CapabilityConfig> {
        let (cfg, dir): (CapabilityConfig, _) = crate::util::read_config_file(path)?;
        Ok(CapabilityConfig {
            arm: cfg.arm.map(|a| crate::model::spec_beside(&dir, &a)),
            out: cfg.out.map(|o| crate::util::path_beside(&dir, o)),
            ..cfg
        })
    }

    /// `self` with every value `over` gives replaced by it (flags over a file).
    pub fn overlay(self, over: &CapabilityConfig) -> CapabilityConfig {
        let o = over.clone();
        CapabilityConfig {
            arm: o.arm.or(self.arm),
            tip: o.tip.or(self.tip),
            at: o.at.or(self.at),
            voxel: o.voxel.or(self.voxel),
            samples: o.samples.or(self.samples),
            slice: if o.slice.is_empty() {
                self.slice
            } else {
                o.slice
            },
            out: o.out.or(self.out),
            cpu: o.cpu || self.cpu,
            gpu: o.gpu || self.gpu,
            overwrite: o.overwrite || self.overwrite,
            backend: o.backend.or(self.backend),
            adapter: o.adapter.or(self.adapter),
            chunk: o.chunk.or(self.chunk),
        }
    }

    /// The configuration as `config.toml` (without `out`, `overwrite` and the arm's path: `arm` names the copy
    /// beside it for a file arm).
    pub fn to_toml(&self) -> anyhow::Result<String> {
        let arm = self.arm.as_deref().map(crate::model::recorded_spec);
        let rec = CapabilityConfig {
            arm,
            out: None,
            overwrite: false,
            ..self.clone()
        };
        Ok(toml::to_string(&rec)?)
    }

    /// The arm with the position task, its force point and the job around them; every error names its key.
    pub fn resolve(&self) -> anyhow::Result<CapabilityJob> {
        let arm_spec = self.arm.clone().unwrap_or_else(|| "panda".into());
        if !is_spatial(&arm_spec) {
            return Err(InputError::new(
                "arm",
                &arm_spec,
                format!(
                    "capability maps take spatial arms: {}",
                    crate::model::load::spatial_formats()
                ),
            )
            .into());
        }
        let urdf = crate::model::load_spatial(&arm_spec, self.tip.as_deref())?;
        let arm = Arm {
            chain: urdf.chain,
            task: Task::Position,
        };
        let Some(at) = self.at.clone() else {
            anyhow::bail!("--at: give the force point LINK:X,Y,Z, e.g. panda_link4:0,0,0");
        };
        let point = parse_link_point("at", &at, &arm.chain)?;
        let ranges = joint_ranges(&arm).map_err(|p| InputError::new("arm", &arm_spec, p))?;
        if arm.n() > crate::util::budget::MAX_ARM_LINKS {
            return Err(InputError::new("arm", &arm_spec, "too many joints").into());
        }
        let voxel = self.voxel.unwrap_or(DEFAULT_VOXEL);
        parse_voxel(&voxel.to_string())?;
        let samples = self.samples.unwrap_or(DEFAULT_SAMPLES);
        parse_samples(&samples.to_string())?;
        let first = arm.chain.joints[0].origin.translation.to_array();
        let reach = reach_bound(&arm, &ranges);
        voxel_within_reach(voxel, reach)?;
        let grid = VoxelGrid::around(first, reach, [0.0; 3], voxel).ok_or_else(|| {
            InputError::new(
                "voxel",
                voxel,
                "the voxel box around the arm's reach would have more than 2³² − 1 voxels",
            )
        })?;
        let spec = CapabilitySpec {
            multipliers: multipliers(arm.n()),
            arm,
            point,
            ranges,
            grid,
            samples,
        };
        let out = self
            .out
            .clone()
            .unwrap_or_else(|| "outputs/capability".into());
        if let Some(c) = self.chunk {
            if c == 0 {
                return Err(InputError::new("chunk", c, "a chunk holds at least 1 sample").into());
            }
        }
        // config.toml records every value the run used, defaults included
        let config = CapabilityConfig {
            arm: Some(arm_spec),
            at: Some(at.clone()),
            voxel: Some(voxel),
            samples: Some(samples),
            ..self.clone()
        };
        let job = CapabilityJob {
            slices: self.slices(&spec.grid)?,
            spec,
            at,
            out,
            config,
            chunk: self.chunk,
        };
        job.needs()
            .check("voxel", voxel, "the capability map", Some(&job.out))?;
        Ok(job)
    }

    /// The default slices (z and y through the base) and those of `slice`, each once per voxel layer.
    fn slices(&self, grid: &VoxelGrid) -> Result<Vec<SliceAt>, InputError> {
        let mut asked = vec![(2usize, 0.0f64), (1, 0.0)];
        for s in &self.slice {
            asked.push(parse_slice(s)?);
        }
        let mut out: Vec<SliceAt> = Vec::new();
        for (k, (axis, value)) in asked.into_iter().enumerate() {
            let c = ((value - grid.origin[axis]) / grid.size).floor();
            if !(c >= 0.0 && c < grid.shape[axis] as f64) {
                let lo = grid.origin[axis];
                let hi = lo + grid.shape[axis] as f64 * grid.size;
                let text = self
                    .slice
                    .get(k.saturating_sub(2))
                    .cloned()
                    .unwrap_or_default();
                return Err(InputError::new(
                    "slice",
                    text,
                    format!("outside the voxel box, which spans {lo:.3} … {hi:.3} m along that axis (the arm's reach)"),
                ));
            }
            let layer = c as usize;
            if !out.iter().any(|s| s.axis == axis && s.layer == layer) {
                out.push(SliceAt { axis, value, layer });
            }
        }
        Ok(out)
    }
}

/// Bytes per voxel held while a map runs: the engine's volumes (at most 3 f64 minima or 3 u32 bit patterns with
/// 3 u32 tie records, 3 u32 argmins, a u32 count), the volumes read back and the f32 copies written.
pub const HELD_PER_VOXEL: u64 = 3 * 8 + 3 * 4 + 3 * 4 + 4 + 28 + 28;
/// Bytes per voxel written: three f32 minima, three u32 argmins, a u32 count.
pub const WRITTEN_PER_VOXEL: u64 = 28;

impl CapabilityJob {
    /// What the run holds and writes: the volumes per voxel, a chunk's per-sample records (16 bytes a sample on
    /// the device, 40 on the twin) and the PNGs (at most 4 MB each).
    pub fn needs(&self) -> Needs {
        let v = self.spec.grid.voxels() as u64;
        let chunk = self
            .chunk
            .unwrap_or(1 << 20)
            .min(self.spec.samples as usize) as u64;
        Needs {
            memory: v.saturating_mul(HELD_PER_VOXEL).saturating_add(chunk * 40),
            disk: v
                .saturating_mul(WRITTEN_PER_VOXEL)
                .saturating_add(7 * 128 + (self.slices.len() as u64) * (4 << 20) + (1 << 16)),
            open_files: 4,
        }
    }

    /// The needs in words, for the run's line.
    pub fn needs_text(&self) -> String {
        let n = self.needs();
        format!("{} held, {} written", bytes(n.memory), bytes(n.disk))
    }
}
