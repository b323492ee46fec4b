//! Seeded random arms and configurations shared by the integration tests.
#![allow(dead_code)]

pub mod chains;
pub mod sweeps;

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
/// otherwise says on stderr that the GPU path was not exercised. Tests that need a GPU are run by
/// [`run_modules`], which reports them as ignored (or failed) before they get here without an adapter; tests
/// that take the GPU path when there is one and the CPU path otherwise call this directly.
pub fn gpu() -> Option<forcesweep::gpu::Gpu> {
    std::env::set_var("NODEVICE_SELECT", "1");
    let g = forcesweep::gpu::Gpu::new(&Default::default()).expect("opening the GPU");
    if g.is_none() {
        if require_gpu() {
            panic!(
                "FORCESWEEP_REQUIRE_GPU=1 but {}",
                forcesweep::gpu::NO_ADAPTER_HINT
            );
        }
        eprintln!("GPU PATH NOT RUN: {}", forcesweep::gpu::NO_ADAPTER_HINT);
    }
    g
}

fn require_gpu() -> bool {
    std::env::var("FORCESWEEP_REQUIRE_GPU").as_deref() == Ok("1")
}

/// Whether an adapter can be opened (checked once per test binary).
fn gpu_present() -> bool {
    static PRESENT: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *PRESENT.get_or_init(|| {
        forcesweep::gpu::Gpu::new(&Default::default())
            .expect("opening the GPU")
            .is_some()
    })
}

/// A test: its name and body (a plain `fn()` that panics on failure, as a `#[test]` would).
pub type TestFn = (&'static str, fn());

/// The tests of one module of a test binary (one property's file): its CPU tests, and its GPU tests, which need
/// an adapter. [`tests!`] writes it as the module's `TESTS`.
pub struct Tests {
    pub file: &'static str,
    pub cpu: &'static [TestFn],
    pub gpu: &'static [TestFn],
}

/// The module's tests by function name, as its `TESTS`: `common::tests!(cpu: [a, b, cli::c], gpu: [d]);`, run
/// by [`run_modules`].
#[allow(unused_macros)]
macro_rules! tests {
    (cpu: [$($($c:ident)::+),* $(,)?], gpu: [$($($g:ident)::+),* $(,)?] $(,)?) => {
        pub const TESTS: $crate::common::Tests = $crate::common::Tests {
            file: file!(),
            cpu: &[$((stringify!($($c)::+), $($c)::+ as fn())),*],
            gpu: &[$((stringify!($($g)::+), $($g)::+ as fn())),*],
        };
    };
}
#[allow(unused_imports)]
pub(crate) use tests;

/// The `main` of a test binary: runs the tests of its modules on libtest-mimic, with libtest's command line and
/// output, each named `module::test`. A CPU test runs as a `#[test]` would. A GPU test runs where an adapter can
/// be opened; without one it is reported as **ignored** (with the reason), or as **failed** when
/// `FORCESWEEP_REQUIRE_GPU=1` (CI sets it), which libtest's own harness cannot do at run time. A module's file
/// must hold no `#[test]`: in such a binary it would never run.
pub fn run_modules(modules: &[(&str, Tests)]) -> ! {
    use libtest_mimic::{Arguments, Completion, Failed, Trial};
    // before any test thread starts: the tests' GPU and child processes read it
    std::env::set_var("NODEVICE_SELECT", "1");
    let args = Arguments::from_args();
    let mut trials = Vec::new();
    for (module, t) in modules {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(t.file);
        let src = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", t.file));
        assert!(
            !src.contains(&format!("#[{}]", "test")),
            "{} runs on libtest-mimic: list its tests in common::tests! instead of marking them #[test], \
             which would never run",
            t.file
        );
        let name = |f: &str| format!("{module}::{}", f.replace(' ', ""));
        trials.extend(t.cpu.iter().map(|&(f, body)| {
            Trial::test(name(f), move || {
                body();
                Ok(())
            })
        }));
        trials.extend(t.gpu.iter().map(|&(f, body)| {
            Trial::ignorable_test(name(f), move || {
                if !gpu_present() {
                    if require_gpu() {
                        return Err(Failed::from(format!(
                            "FORCESWEEP_REQUIRE_GPU=1 but {}",
                            forcesweep::gpu::NO_ADAPTER_HINT
                        )));
                    }
                    return Ok(Completion::ignored_with("no GPU adapter"));
                }
                body();
                Ok(Completion::Completed)
            })
            .with_kind("gpu")
        }));
    }
    libtest_mimic::run(&args, trials).exit()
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

/// Every file under `dir` (recursively), relative to it, sorted.
#[allow(dead_code)] // not every test binary walks trees
pub fn tree(dir: &std::path::Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push(p.strip_prefix(dir).unwrap().to_path_buf());
            }
        }
    }
    out.sort();
    out
}
