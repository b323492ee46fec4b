//! Seeded random spatial chains, configurations and points shared by the spatial integration tests: random
//! joint kinds (about one joint in five prismatic), axes, origins, masses, centres of mass, full inertia tensors
//! and damping; and the Panda.

use forcesweep::model::chain::{Chain, ChainPoint, JointKind};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

#[allow(unused_imports)]
pub use forcesweep::model::random::{chain as random_chain, unit3};

pub fn panda() -> Chain {
    forcesweep::model::load_spatial("panda", None)
        .unwrap()
        .chain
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

/// The least s at point 0 over `count` random configurations within the limits, each projected onto 𝒜 moving
/// every joint (f64 damped least squares to 10⁻¹⁰), kept where the projection lands within the limits: a dense
/// f64 search of a manifold sweep's manifold. Returns the least s and how many points of 𝒜 it found.
pub fn dense_search(
    spec: &forcesweep::spec::manifold::ManifoldSpec,
    count: usize,
    seed: u64,
) -> (f64, usize) {
    use rand::SeedableRng;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let target = spec.twin_target();
    let mut best = (f64::INFINITY, 0);
    for _ in 0..count {
        let q0: Vec<f64> = spec
            .limits
            .iter()
            .map(|l| rng.gen_range(l[0].max(-3.2)..=l[1].min(3.2)))
            .collect();
        let Some(q) = forcesweep::cpu::manifold::project(&spec.arm, &target, &q0) else {
            continue;
        };
        if !forcesweep::cpu::manifold::within_limits(&spec.limits, &q) {
            continue;
        }
        let dir = glam::DVec3::from_array(spec.force_dir);
        if let Ok(v) = forcesweep::cpu::manifold::measures(&spec.arm, &q, &spec.points, dir) {
            best.1 += 1;
            best.0 = best.0.min(v[0][4]);
        }
    }
    best
}
