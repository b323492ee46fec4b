//! Seeded random spatial chains (the spatial counterpart of [`super::Model::random`]): random joint kinds (about
//! one joint in five prismatic), axes, origins (0.05–0.4 m along x), masses (0.2–3 kg), centres of mass, full
//! inertia tensors (principal moments satisfying the triangle inequality, rotated) and damping (0–2), no limits,
//! gravity −9.81 ẑ.

use glam::{DAffine3, DMat3, DQuat, DVec3};
use rand::Rng;

use super::chain::{Chain, Joint, JointKind, LinkFrame, RigidInertia};

/// A random unit vector (rejection sampling in the unit ball).
pub fn unit3(r: &mut impl Rng) -> DVec3 {
    loop {
        let v = DVec3::new(
            r.gen_range(-1.0..1.0),
            r.gen_range(-1.0..1.0),
            r.gen_range(-1.0..1.0),
        );
        if v.length() > 0.2 && v.length() < 1.0 {
            return v.normalize();
        }
    }
}

fn rotation(r: &mut impl Rng) -> DMat3 {
    DMat3::from_quat(DQuat::from_axis_angle(unit3(r), r.gen_range(-3.1..3.1)))
}

/// A random physically valid body: principal moments satisfying the triangle inequality, rotated.
fn body(r: &mut impl Rng) -> RigidInertia {
    let (a, b): (f64, f64) = (r.gen_range(0.002..0.05), r.gen_range(0.002..0.05));
    let c = r.gen_range((a - b).abs() + 1e-4..a + b);
    let rot = rotation(r);
    RigidInertia {
        mass: r.gen_range(0.2..3.0),
        com: DVec3::new(
            r.gen_range(-0.1..0.3),
            r.gen_range(-0.1..0.1),
            r.gen_range(-0.1..0.1),
        ),
        inertia: rot * DMat3::from_diagonal(DVec3::new(a, b, c)) * rot.transpose(),
    }
}

/// A random spatial chain with n joints: the population the spatial tests and `forcesweep validate` draw from.
pub fn chain(r: &mut impl Rng, n: usize) -> Chain {
    let joints = (0..n)
        .map(|k| Joint {
            name: format!("j{}", k + 1),
            kind: if r.gen_bool(0.2) {
                JointKind::Prismatic
            } else {
                JointKind::Revolute
            },
            continuous: false,
            origin: DAffine3::from_mat3_translation(
                rotation(r),
                DVec3::new(
                    r.gen_range(0.05..0.4),
                    r.gen_range(-0.1..0.1),
                    r.gen_range(-0.1..0.1),
                ),
            ),
            axis: unit3(r),
            damping: r.gen_range(0.0..2.0),
            limits: None,
        })
        .collect();
    let links = (0..n)
        .map(|k| LinkFrame {
            name: format!("b{}", k + 1),
            body: Some(k),
            placement: DAffine3::IDENTITY,
            mass: 0.0,
            on_chain: true,
        })
        .collect();
    Chain {
        name: "random".into(),
        joints,
        bodies: (0..n).map(|_| body(r)).collect(),
        links,
        tip: format!("b{n}"),
        tip_placement: DAffine3::from_translation(DVec3::new(r.gen_range(0.05..0.3), 0.02, -0.03)),
        gravity: DVec3::new(0.0, 0.0, -9.81),
    }
}

/// A chain as URDF text (a root link `base`, the chain's links and joints, and its tip as a link `tip` fixed to
/// the last body), so that random chains run wherever a URDF file is taken: studies, peers. Supports the chains
/// [`chain`] draws: every body's link in its own frame (identity placements), revolute joints without limits
/// (written `continuous`), prismatic joints (written with limits ±5 m, which no run of theirs reaches).
/// Numbers are written shortest-round-trip; the joint rotations as URDF roll-pitch-yaw (R = R_z R_y R_x).
pub fn urdf(chain: &Chain) -> String {
    use std::fmt::Write;
    let v3 = |v: DVec3| format!("{} {} {}", v.x, v.y, v.z);
    let mut s = format!(
        "<?xml version=\"1.0\"?>\n<robot name=\"{}\">\n  <link name=\"base\"/>\n",
        chain.name
    );
    for (k, (j, b)) in chain.joints.iter().zip(&chain.bodies).enumerate() {
        let i = b.inertia;
        let _ = write!(
            s,
            "  <link name=\"{}\">\n    <inertial>\n      <origin xyz=\"{}\" rpy=\"0 0 0\"/>\n      <mass value=\"{}\"/>\n      \
             <inertia ixx=\"{}\" ixy=\"{}\" ixz=\"{}\" iyy=\"{}\" iyz=\"{}\" izz=\"{}\"/>\n    </inertial>\n  </link>\n",
            chain.links[k].name, v3(b.com), b.mass, i.x_axis.x, i.y_axis.x, i.z_axis.x, i.y_axis.y, i.z_axis.y, i.z_axis.z
        );
        let parent = if k == 0 {
            "base".to_string()
        } else {
            chain.links[k - 1].name.clone()
        };
        let (kind, limit) = match j.kind {
            JointKind::Revolute => ("continuous", String::new()),
            JointKind::Prismatic => (
                "prismatic",
                "\n    <limit lower=\"-5\" upper=\"5\" effort=\"1000\" velocity=\"100\"/>"
                    .to_string(),
            ),
        };
        let (rz, ry, rx) = DQuat::from_mat3(&j.origin.matrix3).to_euler(glam::EulerRot::ZYX);
        let _ = write!(
            s,
            "  <joint name=\"{}\" type=\"{kind}\">\n    <parent link=\"{parent}\"/>\n    <child link=\"{}\"/>\n    \
             <origin xyz=\"{}\" rpy=\"{rx} {ry} {rz}\"/>\n    <axis xyz=\"{}\"/>{limit}\n    <dynamics damping=\"{}\"/>\n  </joint>\n",
            j.name, chain.links[k].name, v3(j.origin.translation), v3(j.axis), j.damping
        );
    }
    let _ = write!(
        s,
        "  <link name=\"tip\"/>\n  <joint name=\"tip_joint\" type=\"fixed\">\n    <parent link=\"{}\"/>\n    <child link=\"tip\"/>\n    \
         <origin xyz=\"{}\" rpy=\"0 0 0\"/>\n  </joint>\n</robot>\n",
        chain.links[chain.n() - 1].name,
        v3(chain.tip_placement.translation)
    );
    s
}
