//! The planar n-link arm: geometry and inertial parameters, shared (immutably) by the CPU reference path, the GPU
//! kernels and the renderer.
//!
//! Conventions (`docs/math.md#planar-arms`, Appendix A of the paper): revolute joints with *relative* angles, the absolute
//! angle of link k is θ_k = q_1 + … + q_k, the base sits at the origin, the arm moves in the vertical x–y plane and
//! gravity acts along −y. Links are indexed from 1 in everything a user sees (CLI, files, messages) and from 0 in
//! code.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::util::budget::MAX_ARM_LINKS;

pub mod chain;
pub mod load;
pub mod random;

pub use chain::{Chain, ChainPoint};
pub use load::{
    family, is_spatial, load, load_planar, load_spatial, names_file, recorded_spec, spec_beside,
    AnyArm, Family, SpatialArm,
};

/// One rigid link, from its joint to the next joint.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Link {
    /// Length l (m), > 0.
    pub length: f64,
    /// Mass m (kg), ≥ 0.
    pub mass: f64,
    /// Distance of the centre of mass from the link's joint along the link, l_c (m), 0 ≤ l_c ≤ l.
    pub com: f64,
    /// Moment of inertia about the centre of mass (kg·m²), ≥ 0.
    pub inertia: f64,
    /// Joint viscous friction B_v (N·m·s): the joint feels the torque −B_v q̇_i.
    pub friction: f64,
}

impl Link {
    /// The link of the paper's Appendix A: a uniform 1 m, 1 kg rod with B_v = 5 N·m·s.
    pub const PAPER: Link = Link {
        length: 1.0,
        mass: 1.0,
        com: 0.5,
        inertia: 1.0 / 12.0,
        friction: 5.0,
    };
}

/// A validated planar arm. Construct it with [`Model::new`], a preset or [`Model::from_toml_file`]; the fields are
/// public for reading, and every constructor checks them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "ModelFields")]
pub struct Model {
    /// Links, base first.
    pub links: Vec<Link>,
    /// Point mass at the end of the last link (kg), ≥ 0.
    pub payload: f64,
    /// Gravitational acceleration along −y (m/s²), finite (0 switches gravity off).
    pub gravity: f64,
}

/// More links than the f64 paths take ([`MAX_ARM_LINKS`]), refused before anything is allocated for them.
fn too_many_links(field: &'static str, n: usize) -> ModelError {
    ModelError::Global {
        field,
        value: n as f64,
        rule: format!(
            "exceeds the {MAX_ARM_LINKS} links an arm may have (the f64 paths hold n×n matrices and take n³ steps per evaluation)"
        ),
    }
}

/// An invalid arm description. Every variant names the field (and the link, counted from 1) and the value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    #[error("the arm has no links (at least one [[links]] table is needed)")]
    NoLinks,
    #[error("link {link}: {field} = {value} is not a finite number")]
    NonFinite {
        link: usize,
        field: &'static str,
        value: f64,
    },
    #[error("link {link}: {field} = {value} {rule}")]
    OutOfRange {
        link: usize,
        field: &'static str,
        value: f64,
        rule: String,
    },
    #[error("{field} = {value} {rule}")]
    Global {
        field: &'static str,
        value: f64,
        rule: String,
    },
}

/// A model as serialized (in `summary.json`), validated again when read back.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ModelFields {
    links: Vec<Link>,
    payload: f64,
    gravity: f64,
}

impl TryFrom<ModelFields> for Model {
    type Error = ModelError;
    fn try_from(m: ModelFields) -> Result<Model, ModelError> {
        Model::new(m.links, m.payload, m.gravity)
    }
}

/// The on-disk arm format (`docs/reference.md`). Every link key is required; `gravity` and `payload` are optional.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ArmFile {
    #[serde(default = "default_gravity")]
    gravity: f64,
    #[serde(default)]
    payload: f64,
    #[serde(default)]
    links: Vec<toml::Table>,
}

fn default_gravity() -> f64 {
    9.81
}

/// Why a planar-only path (a planar arm's loader, the Python module's `sweep`) refuses a URDF arm.
pub const SPATIAL_ONLY_F64: &str =
    "a spatial (URDF) arm where a planar one is needed; URDF arms run in eval, simulate, sweep, capability and montecarlo";

/// Standard gravity used by the presets and as the file default (m/s²).
pub const GRAVITY: f64 = 9.81;

impl Model {
    /// Builds and validates an arm.
    pub fn new(links: Vec<Link>, payload: f64, gravity: f64) -> Result<Model, ModelError> {
        let m = Model {
            links,
            payload,
            gravity,
        };
        m.validate()?;
        Ok(m)
    }

    /// The 4-link arm of the paper's Appendix A (1 kg payload, g = 9.81).
    pub fn paper() -> Model {
        Model::paper_n(4).expect("the paper preset is valid")
    }

    /// The paper's links, `n` of them (n ≥ 2), with the paper's payload and gravity.
    pub fn paper_n(n: usize) -> Result<Model, ModelError> {
        if n < 2 {
            return Err(ModelError::Global {
                field: "paper:N",
                value: n as f64,
                rule: "must be at least 2 links".into(),
            });
        }
        if n > MAX_ARM_LINKS {
            return Err(too_many_links("paper:N", n));
        }
        Model::new(vec![Link::PAPER; n], 1.0, GRAVITY)
    }

    /// A random valid arm with `n` links (lengths 0.3–1.5 m, masses 0.2–3 kg, COM anywhere on the link,
    /// inertias 0.001–0.4 kg·m², friction 0–6 N·m·s, payload 0–2 kg): the population the tests and
    /// `forcesweep validate` draw from.
    pub fn random(rng: &mut impl rand::Rng, n: usize) -> Model {
        let links = (0..n)
            .map(|_| {
                let length = rng.gen_range(0.3..1.5);
                Link {
                    length,
                    mass: rng.gen_range(0.2..3.0),
                    com: rng.gen_range(0.0..=1.0) * length,
                    inertia: rng.gen_range(0.001..0.4),
                    friction: rng.gen_range(0.0..6.0),
                }
            })
            .collect();
        Model::new(links, rng.gen_range(0.0..2.0), GRAVITY).expect("random arms are valid")
    }

    /// Number of links (= joints) n.
    pub fn n(&self) -> usize {
        self.links.len()
    }

    /// Sum of the link lengths: the arm's reach from the base.
    pub fn reach(&self) -> f64 {
        self.links.iter().map(|l| l.length).sum()
    }

    /// Checks every parameter; the error names the link (from 1), the field and the value.
    pub fn validate(&self) -> Result<(), ModelError> {
        if self.links.is_empty() {
            return Err(ModelError::NoLinks);
        }
        if self.links.len() > MAX_ARM_LINKS {
            return Err(too_many_links("links", self.links.len()));
        }
        for (field, value) in [("gravity", self.gravity), ("payload", self.payload)] {
            if !value.is_finite() {
                return Err(ModelError::Global {
                    field,
                    value,
                    rule: "is not a finite number".into(),
                });
            }
        }
        if self.payload < 0.0 {
            return Err(ModelError::Global {
                field: "payload",
                value: self.payload,
                rule: "must be ≥ 0 (kg)".into(),
            });
        }
        for (i, l) in self.links.iter().enumerate() {
            let link = i + 1;
            let fields = [
                ("length", l.length),
                ("mass", l.mass),
                ("com", l.com),
                ("inertia", l.inertia),
                ("friction", l.friction),
            ];
            for (field, value) in fields {
                if !value.is_finite() {
                    return Err(ModelError::NonFinite { link, field, value });
                }
            }
            let bad = |field: &'static str, value: f64, rule: &str| ModelError::OutOfRange {
                link,
                field,
                value,
                rule: rule.to_string(),
            };
            if l.length <= 0.0 {
                return Err(bad("length", l.length, "must be > 0 (m)"));
            }
            for (field, value) in [
                ("mass", l.mass),
                ("inertia", l.inertia),
                ("friction", l.friction),
            ] {
                if value < 0.0 {
                    return Err(bad(field, value, "must be ≥ 0"));
                }
            }
            if l.com < 0.0 || l.com > l.length {
                return Err(bad(
                    "com",
                    l.com,
                    &format!("must lie on the link: 0 ≤ com ≤ length = {}", l.length),
                ));
            }
        }
        Ok(())
    }

    /// Parses the TOML arm format. `origin` names the source in error messages (usually the file name).
    pub fn from_toml_str(text: &str, origin: &str) -> anyhow::Result<Model> {
        let file: ArmFile = toml::from_str(text)
            .map_err(|e| anyhow::anyhow!(crate::util::toml_error(origin, text, &e)))?;
        let mut links = Vec::with_capacity(file.links.len());
        for (i, table) in file.links.into_iter().enumerate() {
            let link: Link = Link::deserialize(toml::Value::Table(table))
                .map_err(|e| anyhow::anyhow!("{origin}: link {}: {}", i + 1, e.message()))?;
            links.push(link);
        }
        Model::new(links, file.payload, file.gravity).map_err(|e| anyhow::anyhow!("{origin}: {e}"))
    }

    /// Reads an arm from a TOML file (format in `docs/reference.md`).
    pub fn from_toml_file(path: &Path) -> anyhow::Result<Model> {
        let text = crate::util::read_text_file(path, crate::util::MAX_INPUT_FILE_BYTES)
            .map_err(|e| anyhow::anyhow!("{}: cannot read the arm file: {e}", path.display()))?;
        Model::from_toml_str(&text, &path.display().to_string())
    }

    /// The arm as a spatial chain (`chain`): n revolute joints about ẑ, link k's frame at joint k with its x axis
    /// along the link (joint k+1 at x = l_k), the centre of mass at x = l_c,k with the tensor diag(0, I_k, I_k) (a
    /// rod along x; only I_zz acts in the plane), the payload a point mass merged into the last body at x = l_n,
    /// the tip at x = l_n on the last link, friction as joint damping and gravity −g ŷ.
    pub fn chain(&self) -> Chain {
        use glam::{DAffine3, DMat3, DVec3};
        let n = self.n();
        let joints = (0..n)
            .map(|k| chain::Joint {
                name: format!("joint{}", k + 1),
                kind: chain::JointKind::Revolute,
                continuous: true,
                origin: match k {
                    0 => DAffine3::IDENTITY,
                    _ => DAffine3::from_translation(DVec3::new(self.links[k - 1].length, 0.0, 0.0)),
                },
                axis: DVec3::Z,
                damping: self.links[k].friction,
                limits: None,
            })
            .collect();
        let mut bodies: Vec<chain::RigidInertia> = self
            .links
            .iter()
            .map(|l| chain::RigidInertia {
                mass: l.mass,
                com: DVec3::new(l.com, 0.0, 0.0),
                inertia: DMat3::from_diagonal(DVec3::new(0.0, l.inertia, l.inertia)),
            })
            .collect();
        let end = DVec3::new(self.links[n - 1].length, 0.0, 0.0);
        if self.payload != 0.0 {
            let payload = chain::RigidInertia {
                mass: self.payload,
                com: end,
                inertia: DMat3::ZERO,
            };
            bodies[n - 1] = bodies[n - 1].combined(&payload);
        }
        let links = (0..n)
            .map(|k| chain::LinkFrame {
                name: format!("{}", k + 1),
                body: Some(k),
                placement: DAffine3::IDENTITY,
                mass: self.links[k].mass,
                on_chain: true,
            })
            .collect();
        Chain {
            name: "planar".into(),
            joints,
            bodies,
            links,
            tip: format!("{n}"),
            tip_placement: DAffine3::from_translation(end),
            gravity: DVec3::new(0.0, -self.gravity, 0.0),
        }
    }

    /// The arm in the TOML format that [`Model::from_toml_str`] reads (used to record inputs next to outputs).
    pub fn to_toml(&self) -> String {
        #[derive(Serialize)]
        struct Out<'a> {
            gravity: f64,
            payload: f64,
            links: &'a [Link],
        }
        toml::to_string(&Out {
            gravity: self.gravity,
            payload: self.payload,
            links: &self.links,
        })
        .expect("an arm always serialises")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"
gravity = 9.81
payload = 1.0
[[links]]
length = 1.0
mass = 1.0
com = 0.5
inertia = 0.0833333333
friction = 5.0
[[links]]
length = 0.5
mass = 2.0
com = 0.1
inertia = 0.01
friction = 0.0
"#;

    #[test]
    fn parses_the_documented_format_and_round_trips() {
        let m = Model::from_toml_str(GOOD, "arm.toml").unwrap();
        assert_eq!(m.n(), 2);
        assert_eq!(m.links[1].length, 0.5);
        assert_eq!(m.links[1].mass, 2.0);
        let again = Model::from_toml_str(&m.to_toml(), "x").unwrap();
        assert_eq!(m, again);
    }

    #[test]
    fn optional_keys_take_their_defaults() {
        let text = "[[links]]\nlength = 1\nmass = 1\ncom = 0.5\ninertia = 0.1\nfriction = 0\n";
        let m = Model::from_toml_str(text, "a.toml").unwrap();
        assert_eq!(m.gravity, 9.81);
        assert_eq!(m.payload, 0.0);
    }

    fn err(text: &str) -> String {
        format!("{:#}", Model::from_toml_str(text, "arm.toml").unwrap_err())
    }

    #[test]
    fn bad_files_name_the_file_link_and_field() {
        let e = err(&GOOD.replace("mass = 2.0", "mass = -2.0"));
        assert!(
            e.contains("arm.toml")
                && e.contains("link 2")
                && e.contains("mass")
                && e.contains("-2"),
            "{e}"
        );
        let e = err(&GOOD.replace("length = 0.5", "length = 0.0"));
        assert!(e.contains("link 2") && e.contains("length"), "{e}");
        let e = err(&GOOD.replace("com = 0.1", "com = 0.7"));
        assert!(e.contains("link 2") && e.contains("com"), "{e}");
        let e = err(&GOOD.replace("friction = 0.0", "friction = nan"));
        assert!(
            e.contains("link 2") && e.contains("friction") && e.contains("finite"),
            "{e}"
        );
        let e = err(&GOOD.replace("inertia = 0.01", "inertia = inf"));
        assert!(e.contains("inertia") && e.contains("finite"), "{e}");
        let e = err(&GOOD.replace("com = 0.1\n", ""));
        assert!(
            e.contains("link 2") && e.contains("com") && e.contains("missing"),
            "{e}"
        );
        let e = err(&GOOD.replace("com = 0.1\n", "com = 0.1\ncolour = 3\n"));
        assert!(e.contains("link 2") && e.contains("colour"), "{e}");
        let e = err(&GOOD.replace("payload = 1.0", "payload = -1.0"));
        assert!(e.contains("payload"), "{e}");
        let e = err(&GOOD.replace("payload = 1.0", "payload = 1.0\nwheels = 2"));
        assert!(e.contains("wheels"), "{e}");
        let e = err("gravity = 9.81\n");
        assert!(e.contains("no links"), "{e}");
        let e = err("[[links]\nlength = 1");
        assert!(e.contains("arm.toml"), "{e}");
    }

    #[test]
    fn presets() {
        assert_eq!(Model::paper().n(), 4);
        assert_eq!(crate::model::load_planar("paper:7").unwrap().n(), 7);
        assert!(crate::model::load_planar("paper:1").is_err());
        assert!(crate::model::load_planar("paper:x").is_err());
        let e = format!(
            "{:#}",
            crate::model::load_planar("/nonexistent/arm.toml").unwrap_err()
        );
        assert!(e.contains("/nonexistent/arm.toml"), "{e}");
    }
}
