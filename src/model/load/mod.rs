//! The one place forcesweep reads an arm: every driver (eval, sweep, capability, simulate, montecarlo, validate,
//! bench, the Python module) turns an `--arm` value (or a config's `arm` key) into a model through [`load`],
//! [`load_planar`] or [`load_spatial`], and tells the two families apart with [`family`].
//!
//! Each format is one loader file in this folder exposing a [`Loader`]; the `loaders!` line below declares the
//! files and lists them in the order they are asked. Adding a format is one new file and its name on that line.
//!
//! The families differ for a reason: a planar arm ([`Model`]) has the closed-form two-link closure of its redundant
//! space and the planar kernels; a spatial arm ([`SpatialArm`], a [`Chain`] to a tip) has the Newton manifold and
//! the chain kernels. Both run the one f64 reference (`cpu::arm::Arm` over a chain; [`Model::chain`]).

use std::path::Path;

use super::chain::{Joint, JointKind};
use super::{Chain, Model};
use crate::util::InputError;

/// The deepest element nesting an XML arm file may have: a URDF nests four deep, an MJCF body tree one level per
/// body. Checked before a parser that recurses sees the file, so a crafted file cannot overflow the stack.
pub const MAX_XML_DEPTH: usize = 256;

/// Refuses XML text that is not well-formed or is nested deeper than [`MAX_XML_DEPTH`] (a streaming read: it keeps
/// no tree and never recurses).
pub fn check_xml(text: &str, source: &str, format: &str) -> Result<(), InputError> {
    use quick_xml::events::Event;
    let mut reader = quick_xml::Reader::from_str(text);
    let mut depth = 0usize;
    loop {
        match reader.read_event() {
            Ok(Event::Start(_)) => {
                depth += 1;
                if depth > MAX_XML_DEPTH {
                    return Err(InputError::new(
                        "arm",
                        source,
                        format!(
                            "not a readable {format} file: its elements nest more than {MAX_XML_DEPTH} deep \
                             (at byte {})",
                            reader.buffer_position()
                        ),
                    ));
                }
            }
            Ok(Event::End(_)) => depth = depth.saturating_sub(1),
            Ok(Event::Eof) => return Ok(()),
            Err(e) => {
                return Err(InputError::new(
                    "arm",
                    source,
                    format!(
                        "not a readable {format} file: {e} (at byte {})",
                        reader.error_position()
                    ),
                ))
            }
            Ok(_) => {}
        }
    }
}

/// The two families of arm the drivers tell apart.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Family {
    /// An n-link arm in the vertical plane ([`Model`]).
    Planar,
    /// A spatial chain from a root link to a tip ([`SpatialArm`]).
    Spatial,
}

/// An arm of either family, as [`load`] returns it.
#[derive(Debug, Clone, PartialEq)]
pub enum AnyArm {
    Planar(Model),
    Spatial(Box<SpatialArm>),
}

impl AnyArm {
    /// The arm as `forcesweep info --arm` prints it: a spatial arm's chain ([`SpatialArm::text`]), a planar arm's
    /// TOML file.
    pub fn text(&self) -> String {
        match self {
            AnyArm::Planar(m) => format!("planar arm, {} links:\n{}", m.n(), m.to_toml()),
            AnyArm::Spatial(a) => a.text(),
        }
    }
}

/// A spatial arm: where it came from, its root link and the chain to its tip.
#[derive(Debug, Clone, PartialEq)]
pub struct SpatialArm {
    /// The preset name or the file as given.
    pub source: String,
    pub root: String,
    pub chain: Chain,
}

/// How a loader reads an arm of its family.
pub enum Read {
    /// A planar arm: errors name the key `arm`.
    Planar(fn(&str) -> anyhow::Result<Model>),
    /// A spatial arm with its chain ending at the tip (the format's default tip when `None`): errors name `arm` or
    /// `tip`.
    Spatial(fn(&str, Option<&str>) -> Result<SpatialArm, InputError>),
}

/// One arm format: which `--arm` values it claims, its presets, and how it reads them.
pub struct Loader {
    /// The format's name in messages (`URDF`).
    pub format: &'static str,
    /// The presets it has (names that are not files).
    pub presets: &'static [&'static str],
    /// Whether an `--arm` value is this format's (a preset, or a file of its kind).
    pub claims: fn(&str) -> bool,
    /// The name of the copy of a file arm that a run writes beside its `config.toml` (`arm.urdf`).
    pub copy_name: &'static str,
    /// The bytes of that copy (the file's own, or the arm written out again); errors name `arm`.
    pub copy: fn(&str) -> anyhow::Result<Vec<u8>>,
    /// How it reads an arm.
    pub read: Read,
}

impl Loader {
    /// The family of the arms it reads.
    pub fn family(&self) -> Family {
        match self.read {
            Read::Planar(_) => Family::Planar,
            Read::Spatial(_) => Family::Spatial,
        }
    }
}

/// Declares the loader files and lists their [`Loader`]s in the order they are asked; the last one (the planar
/// loader, which takes any other file as a TOML arm) claims every value.
macro_rules! loaders {
    ($($format:ident),+) => {
        $(pub mod $format;)+
        /// Every format, in the order [`loader`] asks them.
        pub const LOADERS: &[&Loader] = &[$(&$format::LOADER),+];
    };
}

loaders!(urdf, planar);

/// The loader that claims an `--arm` value (the planar one claims whatever no other loader does).
pub fn loader(spec: &str) -> &'static Loader {
    LOADERS
        .iter()
        .find(|l| (l.claims)(spec))
        .copied()
        .unwrap_or(LOADERS[LOADERS.len() - 1])
}

/// The family of the arm an `--arm` value names.
pub fn family(spec: &str) -> Family {
    loader(spec).family()
}

/// Whether an `--arm` value names a spatial arm.
pub fn is_spatial(spec: &str) -> bool {
    family(spec) == Family::Spatial
}

/// Whether an arm argument names a file rather than a preset of any format.
pub fn names_file(spec: &str) -> bool {
    !(spec.starts_with("paper:") || LOADERS.iter().any(|l| l.presets.contains(&spec)))
}

/// An arm argument read from a config file in `dir`: a relative file path is taken relative to the config's
/// directory (so that a config repeats its run from any working directory); presets and absolute paths stay.
pub fn spec_beside(dir: &Path, spec: &str) -> String {
    if names_file(spec) && Path::new(spec).is_relative() && !dir.as_os_str().is_empty() {
        dir.join(spec).display().to_string()
    } else {
        spec.to_string()
    }
}

/// How a run's `config.toml` names its arm: a file arm as the copy written beside the config (its loader's
/// [`Loader::copy_name`], e.g. `arm.toml`), a preset by its name.
pub fn recorded_spec(spec: &str) -> String {
    if names_file(spec) {
        loader(spec).copy_name.to_string()
    } else {
        spec.to_string()
    }
}

/// Reads the arm an `--arm` value names, of either family (`tip` is for spatial arms).
pub fn load(spec: &str, tip: Option<&str>) -> anyhow::Result<AnyArm> {
    match loader(spec).read {
        Read::Planar(read) => read(spec).map(AnyArm::Planar),
        Read::Spatial(read) => Ok(AnyArm::Spatial(Box::new(read(spec, tip)?))),
    }
}

/// Reads a planar arm; a spatial arm's value is refused with the paths that take it
/// ([`super::SPATIAL_ONLY_F64`]).
pub fn load_planar(spec: &str) -> anyhow::Result<Model> {
    match loader(spec).read {
        Read::Planar(read) => read(spec),
        Read::Spatial(_) => {
            Err(InputError::new("arm", spec, super::SPATIAL_ONLY_F64.to_string()).into())
        }
    }
}

/// Reads a spatial arm with its chain ending at `tip` (the format's default when `None`); a planar arm's value is
/// refused naming the spatial formats.
pub fn load_spatial(spec: &str, tip: Option<&str>) -> Result<SpatialArm, InputError> {
    match loader(spec).read {
        Read::Spatial(read) => read(spec, tip),
        Read::Planar(_) => Err(InputError::new(
            "arm",
            spec,
            format!("not a spatial arm: {}", spatial_formats()),
        )),
    }
}

/// The spatial arms there are, for messages: `a preset (panda) or a .urdf file`.
pub fn spatial_formats() -> String {
    let spatial = || LOADERS.iter().filter(|l| l.family() == Family::Spatial);
    let presets: Vec<&str> = spatial().flat_map(|l| l.presets.iter().copied()).collect();
    let files: Vec<String> = spatial()
        .map(|l| format!(".{} file", l.format.to_ascii_lowercase()))
        .collect();
    format!(
        "a preset ({}) or a {}",
        presets.join(", "),
        files.join(" or a ")
    )
}

impl SpatialArm {
    /// The chain as `forcesweep info --arm` prints it: the joints in q order with their types, axes, limits and
    /// damping, and every link with its body and mass.
    pub fn text(&self) -> String {
        let c = &self.chain;
        let g = c.gravity;
        let mut s = format!(
            "{} ({}): {} moving joints from {} to the tip {}; gravity ({}, {}, {}) m/s²\njoints (q order; axes in \
             the joint frame):\n",
            c.name,
            self.source,
            c.n(),
            self.root,
            c.tip,
            g.x,
            g.y,
            g.z
        );
        for (k, j) in c.joints.iter().enumerate() {
            s += &format!("  q{:<3}{:<22}{}\n", k + 1, j.name, joint_text(j));
        }
        s += "links:\n";
        for l in &c.links {
            let place = match (l.body, l.on_chain) {
                (None, _) => "fixed to the world".to_string(),
                (Some(b), true) => format!("moves with q{} ({})", b + 1, c.joints[b].name),
                (Some(b), false) => format!("off the chain, rigidly on q{}'s body", b + 1),
            };
            s += &format!("  {:<24}{:>10.6} kg   {place}\n", l.name, l.mass);
        }
        s + &format!("moving mass {:.6} kg\n", c.moving_mass())
    }
}

fn joint_text(j: &Joint) -> String {
    let (kind, unit) = match (j.kind, j.continuous) {
        (JointKind::Prismatic, _) => ("prismatic", ("m", "m/s", "N")),
        (_, true) => ("continuous", ("rad", "rad/s", "N·m")),
        _ => ("revolute", ("rad", "rad/s", "N·m")),
    };
    let a = j.axis;
    let limits = match j.limits {
        Some(l) => format!(
            "limits [{}, {}] {}, {} {}, {} {}",
            l.lower, l.upper, unit.0, l.velocity, unit.1, l.effort, unit.2
        ),
        None => "no position limits".into(),
    };
    format!(
        "{kind:<11} axis [{:.4}, {:.4}, {:.4}]   {limits}   damping {}",
        a.x, a.y, a.z, j.damping
    )
}
