//! Spatial arms from URDF (`urdf-rs` reads the XML): the chain from the URDF's root link to a tip link, as a
//! [`Chain`] (conventions in `docs/math.md#spatial-chains` and [`crate::model::chain`]).
//!
//! - Revolute, continuous and prismatic joints on the chain move (q in chain order, root first); fixed joints are
//!   merged into their parent; joints off the chain are held at 0 and their links rigidly attached to the chain
//!   link they hang from (their masses count in H, a force on one of them acts on that chain link). A floating,
//!   planar or spherical joint, or a mimic joint, on the chain is refused.
//! - Each link's `<inertial>` is used as given: mass, centre of mass and the full tensor, both rotated by the
//!   inertial `<origin rpy>` (R = R_z(yaw) R_y(pitch) R_x(roll), as URDF defines it). The root link is fixed to
//!   the world and its inertia never matters.
//! - `<limit>` and `<dynamics damping>` are kept; `<transmission>`, `<gazebo>`, meshes and unknown elements are
//!   ignored. Gravity is 9.81 m/s² along −z.
//!
//! Errors are neutral [`InputError`]s under the key `arm` (the file and what is wrong with which element and
//! value) or `tip`. The Panda preset (`robots/panda.urdf`, example-robot-data's, Apache 2.0) is compiled in.

use std::collections::{HashMap, HashSet};

use glam::{DAffine3, DMat3, DVec3};

use super::{Loader, Read, SpatialArm};
use crate::model::chain::{Chain, Joint, JointKind, Limits, LinkFrame, RigidInertia};
use crate::util::budget::MAX_ARM_LINKS;
use crate::util::InputError;

/// The Franka Emika Panda of example-robot-data 6.0.0 (`robots/panda.urdf`, licence in `robots/panda.LICENSE`).
pub const PANDA_URDF: &str = include_str!("../../../robots/panda.urdf");

/// The URDF presets: name, text and default tip link.
pub const PRESETS: [(&str, &str, &str); 1] = [("panda", PANDA_URDF, "panda_hand")];

/// Standard gravity of URDF arms (m/s², along −z).
pub const GRAVITY: f64 = 9.81;

/// The URDF format: the presets and `.urdf` files.
pub const LOADER: Loader = Loader {
    format: "URDF",
    presets: &["panda"],
    claims: is_spatial,
    copy_name: "arm.urdf",
    copy: |spec| {
        std::fs::read(spec).map_err(|e| anyhow::anyhow!("arm: {spec}: cannot read: {e}"))
    },
    read: Read::Spatial(from_spec),
};

/// Whether an `--arm` value names a URDF arm (a preset or a `.urdf` file).
fn is_spatial(spec: &str) -> bool {
    PRESETS.iter().any(|p| p.0 == spec) || spec.to_ascii_lowercase().ends_with(".urdf")
}

/// Loads a preset (`panda`) or a `.urdf` file, with the chain ending at `tip` (the preset's default tip, or for a
/// file the only leaf link, when `None`).
fn from_spec(spec: &str, tip: Option<&str>) -> Result<SpatialArm, InputError> {
    if let Some((_, text, default_tip)) = PRESETS.iter().find(|p| p.0 == spec) {
        return from_str(text, spec, Some(tip.unwrap_or(default_tip)));
    }
    let text = crate::util::read_text_file(spec.as_ref(), crate::util::MAX_INPUT_FILE_BYTES)
        .map_err(|e| InputError::new("arm", spec, format!("cannot read the URDF file: {e}")))?;
    from_str(&text, spec, tip)
}

/// Parses URDF text; `source` names it in errors.
pub fn from_str(text: &str, source: &str, tip: Option<&str>) -> Result<SpatialArm, InputError> {
    super::check_xml(text, source, "URDF")?;
    // a URDF may declare the xacro namespace (the Panda's does); an xacro element or property means unexpanded
    if text.contains("<xacro:") || text.contains("${") {
        return Err(InputError::new(
            "arm",
            source,
            "this is an unexpanded xacro file: expand it first (`xacro FILE.urdf.xacro > FILE.urdf`)",
        ));
    }
    let robot = urdf_rs::read_from_string(text)
        .map_err(|e| InputError::new("arm", source, format!("not a readable URDF file: {e}")))?;
    let tree = Tree::new(&robot, source)?;
    let tip = match tip {
        Some(t) => t.to_string(),
        None => tree.only_leaf()?,
    };
    let chain = tree.chain(&tip)?;
    Ok(SpatialArm {
        source: source.to_string(),
        root: tree.root.clone(),
        chain,
    })
}

/// URDF rpy as a rotation: R_z(yaw) R_y(pitch) R_x(roll).
fn rpy(v: [f64; 3]) -> DMat3 {
    DMat3::from_rotation_z(v[2]) * DMat3::from_rotation_y(v[1]) * DMat3::from_rotation_x(v[0])
}

fn pose(p: &urdf_rs::Pose) -> DAffine3 {
    DAffine3::from_mat3_translation(rpy(p.rpy.0), DVec3::from_array(p.xyz.0))
}

/// The URDF's links and joints, checked, with the tree's parent relation.
struct Tree<'a> {
    robot: &'a urdf_rs::Robot,
    source: &'a str,
    /// The joint whose child each link is.
    parent: HashMap<&'a str, &'a urdf_rs::Joint>,
    /// Every link by name.
    links: HashMap<&'a str, &'a urdf_rs::Link>,
    /// The links that are the parent of some joint.
    parents: HashSet<&'a str>,
    root: String,
}

impl<'a> Tree<'a> {
    fn err(&self, problem: String) -> InputError {
        InputError::new("arm", self.source, problem)
    }

    fn new(robot: &'a urdf_rs::Robot, source: &'a str) -> Result<Tree<'a>, InputError> {
        let err = |p: String| InputError::new("arm", source, p);
        if robot.links.is_empty() {
            return Err(err("the URDF has no <link>".into()));
        }
        if robot.links.len() > MAX_ARM_LINKS {
            return Err(err(format!(
                "{} links exceed the {MAX_ARM_LINKS} an arm may have",
                robot.links.len()
            )));
        }
        let mut links = HashMap::new();
        for l in &robot.links {
            check_inertial(l).map_err(|p| err(format!("link {}: {p}", l.name)))?;
            if links.insert(l.name.as_str(), l).is_some() {
                return Err(err(format!(
                    "two links are named {:?}: link names must be unique",
                    l.name
                )));
            }
        }
        let mut joint_names = HashSet::new();
        let mut parent = HashMap::new();
        for j in &robot.joints {
            check_joint(j).map_err(|p| err(format!("joint {}: {p}", j.name)))?;
            if !joint_names.insert(j.name.as_str()) {
                return Err(err(format!(
                    "two joints are named {:?}: joint names must be unique",
                    j.name
                )));
            }
            for end in [&j.parent.link, &j.child.link] {
                if !links.contains_key(end.as_str()) {
                    return Err(err(format!("joint {}: no <link name=\"{end}\">", j.name)));
                }
            }
            if parent.insert(j.child.link.as_str(), j).is_some() {
                return Err(err(format!(
                    "link {} is the child of more than one joint",
                    j.child.link
                )));
            }
        }
        let roots: Vec<&str> = robot
            .links
            .iter()
            .map(|l| l.name.as_str())
            .filter(|n| !parent.contains_key(n))
            .collect();
        if roots.is_empty() {
            return Err(err("the joints form a loop: no root link".into()));
        }
        if let Some(link) = in_a_loop(&robot.links, &parent) {
            return Err(err(format!(
                "link {link} is on a loop of joints (each link must hang from the root by one path)"
            )));
        }
        let parents = robot.joints.iter().map(|j| j.parent.link.as_str()).collect();
        Ok(Tree {
            robot,
            source,
            parent,
            links,
            parents,
            root: roots[0].to_string(),
        })
    }

    /// The joints from the root down to `link` (root first), or the root the walk ended at if it is not ours.
    fn path(&self, link: &str) -> Result<Vec<&'a urdf_rs::Joint>, String> {
        let mut path = Vec::new();
        let mut at = link;
        // no loop to guard against: Tree::new refused any (in_a_loop)
        while let Some(j) = self.parent.get(at) {
            path.push(*j);
            at = j.parent.link.as_str();
        }
        if at != self.root {
            return Err(at.to_string());
        }
        path.reverse();
        Ok(path)
    }

    /// The tip when none is given: the only leaf link.
    fn only_leaf(&self) -> Result<String, InputError> {
        let leaves: Vec<&str> = self
            .robot
            .links
            .iter()
            .map(|l| l.name.as_str())
            .filter(|n| !self.parents.contains(n))
            .collect();
        match leaves.as_slice() {
            [one] => Ok(one.to_string()),
            _ => Err(InputError::new(
                "tip",
                "",
                format!(
                    "give the tip link of {} (its leaf links: {})",
                    self.source,
                    leaves.join(", ")
                ),
            )),
        }
    }

    /// The chain from the root to `tip`.
    fn chain(&self, tip: &str) -> Result<Chain, InputError> {
        let tip_err = |p: String| InputError::new("tip", tip, p);
        if !self.links.contains_key(tip) {
            let names: Vec<&str> = self.robot.links.iter().map(|l| l.name.as_str()).collect();
            return Err(tip_err(format!(
                "no such link in {} (links: {})",
                self.source,
                names.join(", ")
            )));
        }
        let path = self.path(tip).map_err(|other| {
            tip_err(format!(
                "not reachable from the root link {} of {}: it hangs from the root link {other}",
                self.root, self.source
            ))
        })?;
        for j in &path {
            self.check_on_chain(j, tip)?;
        }
        let moving: Vec<&urdf_rs::Joint> = path
            .iter()
            .copied()
            .filter(|j| j.joint_type != urdf_rs::JointType::Fixed)
            .collect();
        if moving.is_empty() {
            return Err(tip_err(format!(
                "no moving joint between the root link {} and the tip",
                self.root
            )));
        }
        self.assemble(&path, moving, tip)
    }

    fn check_on_chain(&self, j: &urdf_rs::Joint, tip: &str) -> Result<(), InputError> {
        use urdf_rs::JointType as T;
        if let Some(m) = &j.mimic {
            return Err(self.err(format!(
                "joint {} on the chain to {tip} mimics joint {}: mimic joints are not supported on the chain",
                j.name, m.joint
            )));
        }
        match j.joint_type {
            T::Revolute | T::Prismatic if j.limit.lower == 0.0 && j.limit.upper == 0.0 => {
                Err(self.err(format!(
                    "joint {} on the chain to {tip} is {} without a range (no <limit lower upper>, or \
                     both 0): it cannot move; give its limits, or make it continuous or fixed",
                    j.name,
                    if j.joint_type == T::Revolute { "revolute" } else { "prismatic" }
                )))
            }
            T::Revolute | T::Continuous | T::Prismatic | T::Fixed => Ok(()),
            ref t => Err(self.err(format!(
                "joint {} on the chain to {tip} has type=\"{}\": only revolute, continuous, prismatic and fixed \
                 joints can be on the chain",
                j.name,
                format!("{t:?}").to_lowercase()
            ))),
        }
    }

    /// The bodies, joints and link frames of the chain along `path`.
    fn assemble(
        &self,
        path: &[&urdf_rs::Joint],
        moving: Vec<&urdf_rs::Joint>,
        tip: &str,
    ) -> Result<Chain, InputError> {
        // every link's body (None: the world) and placement in it, chain links first, in path order
        let mut place: HashMap<&str, (Option<usize>, DAffine3)> = HashMap::new();
        place.insert(self.root.as_str(), (None, DAffine3::IDENTITY));
        let mut joints = Vec::new();
        let mut body: Option<usize> = None;
        for j in path {
            let (_, above) = place[j.parent.link.as_str()];
            let origin = above * pose(&j.origin);
            if j.joint_type == urdf_rs::JointType::Fixed {
                place.insert(j.child.link.as_str(), (body, origin));
                continue;
            }
            joints.push(joint(j, origin));
            body = Some(joints.len() - 1);
            place.insert(j.child.link.as_str(), (body, DAffine3::IDENTITY));
        }
        debug_assert_eq!(joints.len(), moving.len());
        for l in &self.robot.links {
            self.place_off_chain(l.name.as_str(), &mut place);
        }
        let mut bodies = vec![RigidInertia::ZERO; joints.len()];
        let mut links = Vec::new();
        let on_chain: HashSet<&str> = path.iter().map(|j| j.child.link.as_str()).collect();
        for l in &self.robot.links {
            let (b, placement) = place[l.name.as_str()];
            if let Some(b) = b {
                bodies[b] = bodies[b].combined(&link_inertia(l).transformed(&placement));
            }
            links.push(LinkFrame {
                name: l.name.clone(),
                body: b,
                placement,
                mass: l.inertial.mass.value,
                on_chain: l.name == self.root || on_chain.contains(&l.name.as_str()),
            });
        }
        let (_, tip_placement) = place[tip];
        Ok(Chain {
            name: self.robot.name.clone(),
            joints,
            bodies,
            links,
            tip: tip.to_string(),
            tip_placement,
            gravity: DVec3::new(0.0, 0.0, -GRAVITY),
        })
    }

    /// Places a link off the chain: on the body of the chain link it hangs from, its joints held at 0. A link on
    /// a second root (not connected to the chain) stays fixed to the world where it is. Iterative: a long branch
    /// off the chain never deepens the stack (the tree has no loops: [`in_a_loop`]).
    fn place_off_chain(
        &self,
        link: &'a str,
        place: &mut HashMap<&'a str, (Option<usize>, DAffine3)>,
    ) {
        // the links from `link` up to the first one already placed (or a root)
        let mut unplaced = Vec::new();
        let mut at = link;
        while !place.contains_key(at) {
            unplaced.push(at);
            match self.parent.get(at) {
                Some(j) => at = j.parent.link.as_str(),
                None => break,
            }
        }
        for l in unplaced.into_iter().rev() {
            let placed = match self.parent.get(l) {
                Some(j) => {
                    let (b, above) = place[j.parent.link.as_str()];
                    (b, above * pose(&j.origin))
                }
                None => (None, DAffine3::IDENTITY),
            };
            place.insert(l, placed);
        }
    }
}

/// A link on a loop of joints, if any: each link has at most one parent joint, so a walk up from a link either
/// reaches a root or comes back round. Linear in the links (each is walked once).
fn in_a_loop<'a>(
    links: &'a [urdf_rs::Link],
    parent: &HashMap<&'a str, &'a urdf_rs::Joint>,
) -> Option<&'a str> {
    // 1: on the walk now under way, 2: known to reach a root
    let mut state: HashMap<&str, u8> = HashMap::new();
    for l in links {
        let mut walk = Vec::new();
        let mut at = l.name.as_str();
        loop {
            match state.get(at) {
                Some(2) => break,
                Some(_) => return Some(at),
                None => {}
            }
            state.insert(at, 1);
            walk.push(at);
            match parent.get(at) {
                Some(j) => at = j.parent.link.as_str(),
                None => break,
            }
        }
        for w in walk {
            state.insert(w, 2);
        }
    }
    None
}

fn joint(j: &urdf_rs::Joint, origin: DAffine3) -> Joint {
    use urdf_rs::JointType as T;
    let limits = match j.joint_type {
        T::Continuous => None,
        _ => Some(Limits {
            lower: j.limit.lower,
            upper: j.limit.upper,
            velocity: j.limit.velocity,
            effort: j.limit.effort,
        }),
    };
    Joint {
        name: j.name.clone(),
        kind: if j.joint_type == T::Prismatic {
            JointKind::Prismatic
        } else {
            JointKind::Revolute
        },
        continuous: j.joint_type == T::Continuous,
        origin,
        // check_joint refused an axis that does not normalise
        axis: DVec3::from_array(j.axis.xyz.0)
            .try_normalize()
            .unwrap_or(DVec3::Z),
        damping: j.dynamics.as_ref().map_or(0.0, |d| d.damping),
        limits,
    }
}

/// A link's inertial in its own frame: the centre of mass at the inertial origin, the tensor rotated by its rpy.
fn link_inertia(l: &urdf_rs::Link) -> RigidInertia {
    let i = &l.inertial.inertia;
    let tensor = DMat3::from_cols(
        DVec3::new(i.ixx, i.ixy, i.ixz),
        DVec3::new(i.ixy, i.iyy, i.iyz),
        DVec3::new(i.ixz, i.iyz, i.izz),
    );
    let r = rpy(l.inertial.origin.rpy.0);
    RigidInertia {
        mass: l.inertial.mass.value,
        com: DVec3::from_array(l.inertial.origin.xyz.0),
        inertia: r * tensor * r.transpose(),
    }
}

fn finite3(what: &str, v: [f64; 3]) -> Result<(), String> {
    match v.iter().find(|x| !x.is_finite()) {
        Some(_) => Err(format!(
            "{what}=\"{} {} {}\" is not finite",
            v[0], v[1], v[2]
        )),
        None => Ok(()),
    }
}

/// A link's `<inertial>`: finite, mass ≥ 0, the tensor positive semi-definite.
fn check_inertial(l: &urdf_rs::Link) -> Result<(), String> {
    let m = l.inertial.mass.value;
    if !m.is_finite() || m < 0.0 {
        return Err(format!(
            "<inertial><mass value=\"{m}\">: the mass must be a finite number ≥ 0 (kg)"
        ));
    }
    finite3("<inertial><origin> xyz", l.inertial.origin.xyz.0)?;
    finite3("<inertial><origin> rpy", l.inertial.origin.rpy.0)?;
    let i = &l.inertial.inertia;
    let all = [i.ixx, i.ixy, i.ixz, i.iyy, i.iyz, i.izz];
    let text = format!(
        "<inertia ixx=\"{}\" ixy=\"{}\" ixz=\"{}\" iyy=\"{}\" iyz=\"{}\" izz=\"{}\">",
        i.ixx, i.ixy, i.ixz, i.iyy, i.iyz, i.izz
    );
    if all.iter().any(|v| !v.is_finite()) {
        return Err(format!("{text}: not finite"));
    }
    let t = nalgebra::Matrix3::new(
        i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
    );
    let low = t.symmetric_eigenvalues().min();
    let scale = all.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    if low < -1e-12 * scale {
        return Err(format!(
            "{text}: the inertia tensor is not positive (semi-)definite (smallest eigenvalue {low:.6e} kg·m²)"
        ));
    }
    Ok(())
}

/// A joint's numbers: finite origin, a non-zero finite axis, finite limits and damping ≥ 0.
fn check_joint(j: &urdf_rs::Joint) -> Result<(), String> {
    finite3("<origin> xyz", j.origin.xyz.0)?;
    finite3("<origin> rpy", j.origin.rpy.0)?;
    let a = j.axis.xyz.0;
    finite3("<axis> xyz", a)?;
    if j.joint_type != urdf_rs::JointType::Fixed && DVec3::from_array(a).try_normalize().is_none() {
        return Err(format!(
            "<axis xyz=\"{:?} {:?} {:?}\">: the axis must be a direction (non-zero, and long enough to \
             normalise)",
            a[0], a[1], a[2]
        ));
    }
    let l = &j.limit;
    for (name, v) in [("velocity", l.velocity), ("effort", l.effort)] {
        if !v.is_finite() {
            return Err(format!("<limit {name}=\"{v}\">: not finite"));
        }
    }
    if l.lower.is_nan() || l.upper.is_nan() || l.lower > l.upper {
        return Err(format!(
            "<limit lower=\"{}\" upper=\"{}\">: lower must not exceed upper",
            l.lower, l.upper
        ));
    }
    if let Some(d) = &j.dynamics {
        if !d.damping.is_finite() || d.damping < 0.0 {
            return Err(format!(
                "<dynamics damping=\"{}\">: the damping must be a finite number ≥ 0",
                d.damping
            ));
        }
    }
    Ok(())
}
