//! Seeded random arms and configurations shared by the integration tests.
#![allow(dead_code)]

use forcesweep::cpu::BodyPoint;
use forcesweep::model::Model;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// A random arm with n links (the library's population, see `Model::random`).
pub fn random_arm(r: &mut ChaCha8Rng, n: usize) -> Model {
    Model::random(r, n)
}

pub fn random_q(r: &mut ChaCha8Rng, n: usize) -> Vec<f64> {
    (0..n)
        .map(|_| r.gen_range(-std::f64::consts::PI..std::f64::consts::PI))
        .collect()
}

pub fn random_qd(r: &mut ChaCha8Rng, n: usize) -> Vec<f64> {
    (0..n).map(|_| r.gen_range(-2.0..2.0)).collect()
}

pub fn random_point(r: &mut ChaCha8Rng, m: &Model) -> BodyPoint {
    let link = r.gen_range(0..m.n());
    BodyPoint {
        link,
        dist: r.gen_range(0.0..=1.0) * m.links[link].length,
    }
}

/// Random arms n = 3…8 with a configuration whose Jacobian is comfortably non-singular.
pub fn cases(seed: u64, count: usize) -> Vec<(Model, Vec<f64>)> {
    let mut r = rng(seed);
    let mut out = Vec::new();
    while out.len() < count {
        let n = r.gen_range(3..=8);
        let m = random_arm(&mut r, n);
        let q = random_q(&mut r, n);
        let j = forcesweep::cpu::kinematics::jacobian(&m, &q);
        if forcesweep::cpu::inverse::condition_ratio(&j) > 0.05 {
            out.push((m, q));
        }
    }
    out
}

/// Largest absolute entry of a matrix difference.
pub fn max_abs(m: &nalgebra::DMatrix<f64>) -> f64 {
    m.iter().fold(0.0, |a, v| a.max(v.abs()))
}

/// The GPU for a test. Without an adapter the test fails when `FORCESWEEP_REQUIRE_GPU=1` (CI sets it), and
/// otherwise says loudly on stderr that it checked nothing.
pub fn gpu() -> Option<forcesweep::gpu::Gpu> {
    std::env::set_var("NODEVICE_SELECT", "1");
    let g = forcesweep::gpu::Gpu::new(&Default::default()).expect("opening the GPU");
    if g.is_none() {
        if std::env::var("FORCESWEEP_REQUIRE_GPU").as_deref() == Ok("1") {
            panic!(
                "FORCESWEEP_REQUIRE_GPU=1 but {}",
                forcesweep::gpu::NO_ADAPTER_HINT
            );
        }
        eprintln!("GPU TEST NOT RUN: {}", forcesweep::gpu::NO_ADAPTER_HINT);
    }
    g
}

/// Runs the forcesweep binary: (exit code, stdout, stderr).
pub fn run_cli(args: &[&str]) -> (i32, String, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_forcesweep"))
        .args(args)
        .env("NODEVICE_SELECT", "1")
        .output()
        .expect("runs the binary");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}
