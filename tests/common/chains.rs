//! Seeded random spatial chains, configurations and points shared by the spatial integration tests: random
//! joint kinds (about one joint in five prismatic), axes, origins, masses, centres of mass, full inertia tensors
//! and damping; and the Panda.

use forcesweep::model::chain::{Chain, ChainPoint, JointKind};
use forcesweep::model::urdf::UrdfArm;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

#[allow(unused_imports)]
pub use forcesweep::model::random::{chain as random_chain, unit3};

pub fn panda() -> Chain {
    UrdfArm::from_spec("panda", None).unwrap().chain
}

pub fn random_q(r: &mut ChaCha8Rng, chain: &Chain) -> Vec<f64> {
    chain
        .joints
        .iter()
        .map(|j| match (j.kind, j.limits) {
            (_, Some(l)) => r.gen_range(l.lower..l.upper),
            (JointKind::Prismatic, None) => r.gen_range(-0.3..0.3),
            _ => r.gen_range(-3.1..3.1),
        })
        .collect()
}

pub fn random_qd(r: &mut ChaCha8Rng, n: usize) -> Vec<f64> {
    (0..n).map(|_| r.gen_range(-1.5..1.5)).collect()
}

pub fn random_point(r: &mut ChaCha8Rng, chain: &Chain) -> ChainPoint {
    ChainPoint {
        body: r.gen_range(0..chain.n()),
        offset: [
            r.gen_range(-0.1..0.3),
            r.gen_range(-0.1..0.1),
            r.gen_range(-0.1..0.1),
        ],
    }
}
