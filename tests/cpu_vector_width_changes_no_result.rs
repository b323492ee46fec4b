//! The command line asks lavapipe for 512-bit vectors on CPUs with AVX-512 (forcesweep::gpu::
//! prefer_wide_cpu_vectors), and that changes no result: a planar sweep (summary and field files), a Monte Carlo
//! study on the rollout kernel (summary and table) and a Panda sweep on the spatial kernels (summary) are the same
//! bytes with `LP_NATIVE_VECTOR_WIDTH=256` as with the width the command line chooses, and the adapter's name
//! says which width ran ("512 bits" exactly where the CPU has AVX-512 F, BW, DQ and VL, else "256 bits").

#[allow(dead_code)]
mod common;

use std::path::Path;
use std::process::Command;

/// Runs the CLI with `args` + `--out DIR`, with `LP_NATIVE_VECTOR_WIDTH` set to `width` or unset (None).
fn run(args: &[&str], out: &Path, width: Option<&str>) {
    let mut c = Command::new(env!("CARGO_BIN_EXE_forcesweep"));
    c.args(args)
        .arg("--out")
        .arg(out)
        .env("NODEVICE_SELECT", "1");
    match width {
        Some(w) => c.env("LP_NATIVE_VECTOR_WIDTH", w),
        None => c.env_remove("LP_NATIVE_VECTOR_WIDTH"),
    };
    let o = c.output().unwrap();
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).unwrap())
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn avx512() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512bw")
            && std::arch::is_x86_feature_detected!("avx512dq")
            && std::arch::is_x86_feature_detected!("avx512vl")
    }
    #[cfg(not(target_arch = "x86_64"))]
    false
}

/// The result files of each run compared byte for byte (`summary.json` holds no device: that is in `run.json`),
/// and the device names checked.
fn same_results(args: &[&str], files: &[&str]) {
    let root = tempfile::tempdir().unwrap();
    let (narrow, chosen) = (root.path().join("narrow"), root.path().join("chosen"));
    run(args, &narrow, Some("256"));
    run(args, &chosen, None);
    for f in files {
        let a = std::fs::read(narrow.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        assert!(a.len() > 100, "{args:?}: {f} is nearly empty");
        assert!(
            a == std::fs::read(chosen.join(f)).unwrap(),
            "{args:?}: {f} differs"
        );
    }
    let device = |d: &Path| json(&d.join("run.json")).to_string();
    assert!(device(&narrow).contains("256 bits"), "{}", device(&narrow));
    let want = if avx512() { "512 bits" } else { "256 bits" };
    assert!(
        device(&chosen).contains(want),
        "want {want}: {}",
        device(&chosen)
    );
}

fn a_planar_sweep_is_the_same_at_either_width() {
    same_results(
        &[
            "sweep", "--arm", "paper", "--target", "0,2.2", "--at", "2:1.0", "--grid", "256",
            "--fields", "s",
        ],
        &[
            "summary.json",
            "minus_s_p0.npy",
            "plus_s_p0.npy",
            "minus_q.npy",
        ],
    );
}

fn a_study_of_rollouts_is_the_same_at_either_width() {
    same_results(
        &["montecarlo", "--rollouts", "64"],
        &[
            "summary.json",
            "rollouts.csv",
            "rollouts.npy",
            "baseline.csv",
        ],
    );
}

fn a_panda_sweep_is_the_same_at_either_width() {
    same_results(
        &[
            "sweep",
            "--arm",
            "panda",
            "--target",
            "0.4,0.1,0.5",
            "--at",
            "panda_link4:0,0,0",
            "--grid",
            "6",
            "--fields",
            "none",
        ],
        &["summary.json"],
    );
}

common::test_main!(
    cpu: [],
    gpu: [
        a_planar_sweep_is_the_same_at_either_width,
        a_study_of_rollouts_is_the_same_at_either_width,
        a_panda_sweep_is_the_same_at_either_width
    ]
);
