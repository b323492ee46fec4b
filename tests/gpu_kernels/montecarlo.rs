//! Monte Carlo studies: GPU rollouts against the f64 path, determinism across batches, shards and resumes (of a
//! study of inverses and of one of several strategies), strategies that run the same disturbances, the change
//! of s and the no-force baseline in the summary, descent of S with the inertia metric in the rollout kernel,
//! and divergence that spares the rest of the batch.

use crate::common;

use std::path::Path;
use std::process::Command;

fn run(args: &[&str], env: &[(&str, &str)]) -> (i32, String) {
    let mut c = Command::new(env!("CARGO_BIN_EXE_forcesweep"));
    c.args(args).env("NODEVICE_SELECT", "1");
    for (k, v) in env {
        c.env(k, v);
    }
    let out = c.output().expect("runs the binary");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn ok(args: &[&str]) {
    let (code, err) = run(args, &[]);
    assert_eq!(code, 0, "{args:?}: {err}");
}

fn bytes(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

const STUDY: &str = "rollouts = 12\nduration = 0.6\nkg_on = 0.1\ninverses = [\"pinv\", \"dyn\"]\nsave_trajectories = [3]\n\
                     [force]\nmagnitude = { uniform = [40, 120] }\ndirection = { uniform = [0, 360] }\n\
                     position = { uniform = [0.1, 1.0] }\nonset = { uniform = [0.05, 0.2] }\nduration = { uniform = [0.2, 0.4] }\n";

fn study(dir: &Path, extra: &str) -> String {
    let p = dir.join(format!("study{}.toml", extra.len()));
    // extra top-level keys go before the tables of STUDY
    std::fs::write(&p, format!("{extra}{STUDY}")).unwrap();
    p.to_str().unwrap().to_string()
}

/// STUDY with three strategies instead of its two inverses (`inverses` must then be left out).
fn strategies_study(dir: &Path, extra: &str) -> String {
    let p = dir.join(format!("strategies{}.toml", extra.len()));
    let text = STUDY.replace(
        "inverses = [\"pinv\", \"dyn\"]\n",
        "strategies = [{ inverse = \"pinv\" }, { inverse = \"dyn\", metric = \"inertia\" }, \
         { inverse = \"dyn\", compensate_friction = true }]\n",
    );
    assert_ne!(text, STUDY);
    std::fs::write(&p, format!("{extra}{text}")).unwrap();
    p.to_str().unwrap().to_string()
}

/// `montecarlo --config cfg --out out` plus `extra`, on the GPU when there is one.
fn study_args<'a>(cfg: &'a str, out: &'a Path, extra: &[&'a str]) -> Vec<&'a str> {
    let mut a = vec![
        "montecarlo",
        "--config",
        cfg,
        "--out",
        out.to_str().unwrap(),
    ];
    a.extend_from_slice(extra);
    a.extend(engine());
    a
}

fn engine() -> Vec<&'static str> {
    if common::gpu().is_some() {
        vec![]
    } else {
        vec!["--cpu"]
    }
}

fn gpu_rollouts_agree_with_the_f64_path() {
    let Some(gpu) = common::gpu() else { return };
    let rep = forcesweep::validate::rollouts(&gpu, 3, 16).unwrap();
    let table: Vec<String> = rep
        .quantities
        .iter()
        .map(|q| {
            format!(
                "{} {:.3} (rollout {:?})",
                q.quantity, q.max_ratio, q.worst_rollout
            )
        })
        .collect();
    assert_eq!(rep.diverged_mismatches, 0);
    assert!(
        rep.compared * 4 >= rep.rollouts * 3,
        "{} of {} compared",
        rep.compared,
        rep.rollouts
    );
    assert!(rep.pass, "GPU vs f64 rollouts: {table:?}");
}

/// `cfg` whole, in three shards merged, and with another batch size: the same bytes of `files`.
fn shards_merge_exactly(t: &Path, cfg: &str, cfg_b: &str, files: &[&str]) {
    let tag = Path::new(cfg).file_stem().unwrap().to_str().unwrap();
    let whole = t.join(format!("{tag}-whole"));
    let a = study_args(cfg, &whole, &[]);
    ok(&a);
    // another batch size: the same rollouts (only config.toml records the batch)
    let other = t.join(format!("{tag}-other"));
    let a = study_args(cfg_b, &other, &[]);
    ok(&a);
    for f in ["rollouts.csv", "baseline.csv"] {
        assert_eq!(bytes(&whole.join(f)), bytes(&other.join(f)), "{f}");
    }
    // three shards, merged
    let mut shards = Vec::new();
    for i in 0..3 {
        let d = t.join(format!("{tag}-s{i}"));
        let shard = format!("{i}/3");
        let a = study_args(cfg, &d, &["--shard", &shard]);
        ok(&a);
        shards.push(d);
    }
    let merged = t.join(format!("{tag}-merged"));
    let mut a = vec!["merge", "--out", merged.to_str().unwrap()];
    let names: Vec<String> = shards
        .iter()
        .map(|p| p.to_str().unwrap().to_string())
        .collect();
    a.extend(names.iter().map(|s| s.as_str()));
    ok(&a);
    for f in files {
        assert_eq!(
            bytes(&whole.join(f)),
            bytes(&merged.join(f)),
            "{f} of the merged shards"
        );
    }
    // a missing shard is refused
    let (code, err) = run(
        &[
            "merge",
            "--out",
            t.join(format!("{tag}-bad")).to_str().unwrap(),
            &names[0],
            &names[2],
        ],
        &[],
    );
    assert_eq!(code, 1);
    assert!(err.contains("disturbances"), "{err}");
}

fn batches_shards_and_merge_give_the_same_bytes() {
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let common = [
        "rollouts.csv",
        "rollouts.npy",
        "baseline.csv",
        "summary.json",
    ];
    let files: Vec<&str> = common
        .iter()
        .copied()
        .chain(["trajectories/d000003_dyn_with.csv"])
        .collect();
    shards_merge_exactly(t, &study(t, ""), &study(t, "batch = 5\n"), &files);
    let files: Vec<&str> = common
        .iter()
        .copied()
        .chain([
            "trajectories/d000003_dyn-inertia_with.csv",
            "trajectories/d000003_dyn-diagonal-compensated_without.csv",
        ])
        .collect();
    let (cfg, cfg_b) = (strategies_study(t, ""), strategies_study(t, "batch = 5\n"));
    shards_merge_exactly(t, &cfg, &cfg_b, &files);
}

/// Reads a rollouts table (header, then rows of fields).
fn table(p: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(p).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (header, rows)
}

fn strategies_run_the_same_disturbances_and_a_study_of_inverses_is_one_of_them() {
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    // the strategies J⁺, J̄ spelled as strategies give the numbers of the study of inverses = ["pinv", "dyn"]
    let legacy = t.join("legacy");
    ok(&study_args(&study(t, ""), &legacy, &[]));
    let cfg = t.join("two.toml");
    std::fs::write(
        &cfg,
        STUDY.replace(
            "inverses = [\"pinv\", \"dyn\"]\n",
            "strategies = [{ inverse = \"pinv\" }, { inverse = \"dyn\" }]\n",
        ),
    )
    .unwrap();
    let two = t.join("two");
    ok(&study_args(cfg.to_str().unwrap(), &two, &[]));
    let (h, a) = table(&legacy.join("rollouts.csv"));
    let (h2, b) = table(&two.join("rollouts.csv"));
    assert_eq!(h, h2);
    let col = |name: &str| h.iter().position(|c| c == name).unwrap();
    let strategy = col("strategy");
    assert_eq!(a.len(), b.len());
    for (ra, rb) in a.iter().zip(&b) {
        assert_eq!(rb[strategy], format!("{}-diagonal", ra[strategy]));
        for (j, (x, y)) in ra.iter().zip(rb).enumerate() {
            if j != strategy {
                assert_eq!(x, y, "column {}", h[j]);
            }
        }
    }
    // three strategies: every one of them meets the same disturbance (force, point, onset, end, q0) in order
    let three = t.join("three");
    ok(&study_args(&strategies_study(t, ""), &three, &[]));
    let (h, rows) = table(&three.join("rollouts.csv"));
    let col = |name: &str| h.iter().position(|c| c == name).unwrap();
    let drawn: Vec<usize> = [
        "disturbance",
        "link",
        "dist",
        "fx",
        "fy",
        "onset",
        "off",
        "q0_1",
        "q0_2",
        "q0_3",
        "q0_4",
    ]
    .iter()
    .map(|c| col(c))
    .collect();
    assert_eq!(rows.len(), 12 * 3 * 2);
    for k in 0..12 {
        let of_k: Vec<&Vec<String>> = rows[k * 6..(k + 1) * 6].iter().collect();
        let names: Vec<&str> = of_k.iter().map(|r| r[col("strategy")].as_str()).collect();
        assert_eq!(
            names,
            [
                "pinv-diagonal",
                "pinv-diagonal",
                "dyn-inertia",
                "dyn-inertia",
                "dyn-diagonal-compensated",
                "dyn-diagonal-compensated"
            ]
        );
        for r in &of_k {
            for &j in &drawn {
                assert_eq!(r[j], of_k[0][j], "disturbance {k}, column {}", h[j]);
            }
        }
        // and the study of inverses met the same disturbances too
        for &j in &drawn {
            assert_eq!(a[k * 4][j], of_k[0][j], "disturbance {k}, column {}", h[j]);
        }
    }
}

fn the_summary_reports_the_change_of_s_and_the_no_force_baseline() {
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let out = t.join("o");
    ok(&study_args(&strategies_study(t, ""), &out, &[]));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let (h, rows) = table(&out.join("rollouts.csv"));
    let (hb, base) = table(&out.join("baseline.csv"));
    assert_eq!(h, hb);
    let col = |name: &str| h.iter().position(|c| c == name).unwrap();
    let num = |r: &Vec<String>, name: &str| r[col(name)].parse::<f64>().unwrap();
    assert_eq!(base.len(), 6, "one pair per strategy");
    let first: Vec<&Vec<String>> = rows
        .iter()
        .filter(|r| r[col("disturbance")] == "0")
        .collect();
    for (b, r) in base.iter().zip(&first) {
        // disturbance 0 with F₀ = 0: its initial state, strategy and side, no force
        for c in [
            "index",
            "strategy",
            "optimised",
            "q0_1",
            "q0_2",
            "q0_3",
            "q0_4",
            "onset",
        ] {
            assert_eq!(b[col(c)], r[col(c)], "baseline {c}");
        }
        assert_eq!(
            (num(b, "fx"), num(b, "fy"), num(b, "magnitude")),
            (0.0, 0.0, 0.0)
        );
    }
    for (name, v) in s["by_inverse"].as_object().unwrap() {
        let of = |o: &str| -> Vec<&Vec<String>> {
            rows.iter()
                .filter(|r| &r[col("strategy")] == name && r[col("optimised")] == o)
                .collect()
        };
        let (without, with) = (of("0"), of("1"));
        let mut ds: Vec<f64> = without
            .iter()
            .zip(&with)
            .map(|(a, b)| num(b, "s_end") - num(a, "s_end"))
            .collect();
        let lowered = ds.iter().filter(|d| **d < 0.0).count() as f64 / ds.len() as f64;
        assert_eq!(v["s_lowered_fraction"].as_f64().unwrap(), lowered, "{name}");
        ds.sort_by(f64::total_cmp);
        let q = &v["s_change"]["quantiles"];
        assert_eq!(q["p00"].as_f64().unwrap(), ds[0], "{name}");
        assert_eq!(q["p100"].as_f64().unwrap(), ds[ds.len() - 1], "{name}");
        // the baseline pair: without optimisation and without force the task is held exactly (to f32 on the
        // GPU), and the summary holds the baseline rows' numbers
        let bl = &v["baseline"];
        let brow = |o: &str| {
            base.iter()
                .find(|r| &r[col("strategy")] == name && r[col("optimised")] == o)
                .unwrap()
        };
        assert!(
            bl["without"]["max_e"].as_f64().unwrap() < 1e-6,
            "{name}: {bl}"
        );
        assert_eq!(
            bl["with"]["max_e"].as_f64().unwrap(),
            num(brow("1"), "max_e")
        );
        assert_eq!(
            bl["with"]["final_s"].as_f64().unwrap(),
            num(brow("1"), "s_end")
        );
        assert_eq!(bl["with"]["diverged"], false);
    }
}

fn bad_strategies_are_refused_by_name() {
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let cases = [
        (
            "strategies = [{ inverse = \"dyn\" }, { inverse = \"dyn\" }]\n",
            "strategies[1]: the same strategy as strategies[0] (dyn-diagonal)",
        ),
        (
            "strategies = [{ inverse = \"weighted\" }]\n",
            "strategies[0].inverse = \"weighted\"",
        ),
        (
            "inverses = [\"pinv\"]\nstrategies = [{ inverse = \"dyn\" }]\n",
            "inverses: a study with strategies",
        ),
        (
            "k = [1, 2, 3, 4]\nstrategies = [{ inverse = \"dyn\", metric = \"inertia\" }]\n",
            "strategies[0]: k (the diagonal of K)",
        ),
        ("k = 2\nmetric = \"inertia\"\n", "k: the diagonal of K"),
    ];
    for (text, msg) in cases {
        let p = t.join("bad.toml");
        std::fs::write(&p, format!("rollouts = 2\n{text}")).unwrap();
        let out = t.join("x");
        let (code, err) = run(
            &[
                "montecarlo",
                "--config",
                p.to_str().unwrap(),
                "--cpu",
                "--out",
                out.to_str().unwrap(),
            ],
            &[],
        );
        assert_eq!(code, 1, "{text}: {err}");
        assert!(err.contains(msg), "{text}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{text}: one line: {err}");
    }
    // unknown keys and values of a strategy are named by the TOML reader
    for (text, word) in [
        (
            "strategies = [{ inverse = \"dyn\", metrc = \"inertia\" }]\n",
            "metrc",
        ),
        ("metric = \"inertial\"\n", "inertial"),
    ] {
        let p = t.join("bad2.toml");
        std::fs::write(&p, format!("rollouts = 2\n{text}")).unwrap();
        let (code, err) = run(
            &[
                "montecarlo",
                "--config",
                p.to_str().unwrap(),
                "--cpu",
                "--out",
                t.join("y").to_str().unwrap(),
            ],
            &[],
        );
        assert_eq!(code, 1, "{text}: {err}");
        assert!(err.contains(word), "{text}: {err}");
    }
}

/// σ₂/σ₁ of J H⁻¹ J_Fᵀ at q for the point `at` of the paper arm (near 1: the kink of s = σ₁).
fn gap_ratio(m: &forcesweep::model::Model, q: &[f64], at: forcesweep::cpu::BodyPoint) -> f64 {
    let arm = forcesweep::cpu::arm::Arm::planar(m);
    let j = arm.linear_jacobian(q);
    let h = arm.inertia(q).cholesky().unwrap();
    let d = &j * h.solve(&arm.point_jacobian(q, at.into()).transpose());
    let sv = d.singular_values();
    sv.min() / sv.max()
}

fn s_decreases_along_unforced_gpu_rollouts_with_the_inertia_metric() {
    // the rollout kernel's twin of the f64 test (tests/gradient_metric_descends.rs): the paper arm at q0, no
    // force (magnitude 0), J̄ with K = H⁻¹, friction compensated, k_g = −20 from t = 0; S at every saved sample
    // (every 10 steps) is below the one before for as long as s is smooth (σ₂/σ₁ ≤ 0.99; there the descent
    // meets the kink of s = σ_max, see the f64 test)
    let Some(gpu) = common::gpu() else { return };
    use forcesweep::montecarlo::{run_batch, Exec, Study, StudyConfig};
    let cfg = StudyConfig::from_toml(
        "rollouts = 1\nduration = 1.9\nmetric = \"inertia\"\ncompensate_friction = true\n\
         save_trajectories = [0]\ntrajectory_every = 10\n[force]\nmagnitude = 0\ndirection = 0\n\
         position = 1.0\nonset = 0.2\n",
        "test",
    )
    .unwrap();
    let study = Study::new(cfg).unwrap();
    let (rows, saved) = run_batch(
        &study,
        &[0],
        &Exec::new(&study, Some(&gpu)).unwrap(),
        &indicatif::ProgressBar::hidden(),
    )
    .unwrap();
    assert!(rows.iter().all(|r| !r.diverged));
    let (_, text) = saved
        .iter()
        .find(|(n, _)| n == "d000000_dyn_with.csv")
        .unwrap();
    let samples: Vec<Vec<f64>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    let at = forcesweep::cpu::BodyPoint { link: 1, dist: 1.0 };
    let mut stretch = 0;
    for w in samples.windows(2) {
        if gap_ratio(study.planar().unwrap(), &w[1][3..], at) > 0.99 {
            break;
        }
        assert!(
            w[1][2] < w[0][2],
            "S rose at t = {}: {} → {}",
            w[1][0],
            w[0][2],
            w[1][2]
        );
        stretch += 1;
    }
    let (s0, s1) = (samples[0][2], samples[stretch][2]);
    assert!(
        stretch >= 150 && s1 < 0.5 * s0,
        "{stretch} samples, S {s0} → {s1}"
    );
    // the task is held while S falls (f32: within a few µm)
    assert!(
        rows.iter().all(|r| r.max_e < 1e-4),
        "max ‖e‖ {:?}",
        rows.iter().map(|r| r.max_e).collect::<Vec<_>>()
    );
}

fn an_interrupted_study_resumes_to_the_same_result() {
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let cfg = strategies_study(t, "batch = 4\n");
    let whole = t.join("whole");
    let a = study_args(&cfg, &whole, &[]);
    ok(&a);
    let cut = t.join("cut");
    let mut a = study_args(&cfg, &cut, &[]);
    let (code, err) = run(&a, &[("FORCESWEEP_STOP_AFTER_BATCHES", "2")]);
    assert_eq!(code, 1, "{err}");
    assert!(!cut.exists(), "no output until the study is complete");
    let partial = t.join("cut.partial/batches");
    assert_eq!(
        std::fs::read_dir(&partial).unwrap().count(),
        8,
        "two finished batches (rows, trajectories and device) and the no-force baseline (rows and device) kept"
    );
    // without --resume it refuses to overwrite the interrupted run
    let (code, err) = run(&a, &[]);
    assert_eq!(code, 1);
    assert!(err.contains("--resume"), "{err}");
    a.push("--resume");
    ok(&a);
    for f in [
        "rollouts.csv",
        "rollouts.npy",
        "baseline.csv",
        "summary.json",
        "trajectories/d000003_dyn-inertia_with.csv",
    ] {
        assert_eq!(
            bytes(&whole.join(f)),
            bytes(&cut.join(f)),
            "{f} after resuming"
        );
    }
    assert!(!t.join("cut.partial").exists());
}

fn diverging_rollouts_are_flagged_and_the_rest_of_the_batch_survives() {
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let cfg = study(t, "dt = 0.02\n");
    // a huge force on half the disturbances (the [force] table is replaced)
    let text = std::fs::read_to_string(&cfg).unwrap().replace(
        "magnitude = { uniform = [40, 120] }",
        "magnitude = { choice = [60, 3e6] }",
    );
    std::fs::write(&cfg, text).unwrap();
    let out = t.join("div");
    let a = study_args(&cfg, &out, &[]);
    ok(&a);
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let diverged = s["diverged"].as_u64().unwrap();
    let total = s["rollouts"].as_u64().unwrap();
    assert!(
        diverged > 0 && diverged < total,
        "{diverged} of {total} diverged"
    );
    let csv = std::fs::read_to_string(out.join("rollouts.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    for line in csv.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let max_e: f64 = f[col("max_e")].parse().unwrap();
        if f[col("diverged")] == "1" {
            assert!(
                f[col("magnitude")].parse::<f64>().unwrap() > 1e6,
                "only the huge forces diverge: {line}"
            );
            assert!(
                !f[col("reason")].is_empty() && f[col("diverged_t")].parse::<f64>().unwrap() > 0.0
            );
        } else {
            assert!(
                max_e.is_finite() && f[col("final_e")].parse::<f64>().unwrap().is_finite(),
                "{line}"
            );
        }
    }
}

fn outputs_and_bad_input() {
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let cfg = study(t, "");
    let out = t.join("o");
    let a = study_args(&cfg, &out, &[]);
    ok(&a);
    for f in [
        "rollouts.csv",
        "rollouts.npy",
        "summary.json",
        "config.toml",
        "run.json",
        "hist_ratio_dyn.png",
        "map_ratio_pinv.png",
    ] {
        assert!(out.join(f).exists(), "{f}");
    }
    let npy = npyz::NpyFile::new(std::fs::File::open(out.join("rollouts.npy")).unwrap()).unwrap();
    assert_eq!(
        npy.shape(),
        &[48, 30],
        "12 disturbances × 2 inverses × 2, and the 30 numeric columns"
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    for inv in ["pinv", "dyn"] {
        let v = &s["by_inverse"][inv];
        assert_eq!(v["pairs"], 12);
        for side in ["without", "with"] {
            assert!(v[side]["max_e"]["p50"].as_f64().unwrap() > 0.0);
        }
        assert!(v["fraction_worse"].as_f64().unwrap() >= 0.0);
        assert!(v["improvement_ratio_max_e"]["quantiles"]["p50"]
            .as_f64()
            .is_some());
    }
    let bad = t.join("bad.toml");
    std::fs::write(&bad, "rollouts = 4\nwheels = 2\n").unwrap();
    let (code, err) = run(
        &[
            "montecarlo",
            "--config",
            bad.to_str().unwrap(),
            "--cpu",
            "--out",
            t.join("x").to_str().unwrap(),
        ],
        &[],
    );
    assert_eq!(code, 1);
    assert!(err.contains("wheels"), "{err}");
    std::fs::write(
        &bad,
        "[force]\nmagnitude = 1\ndirection = 0\nposition = 0.5\nonset = 0.1\nlink = 9\n",
    )
    .unwrap();
    let (code, err) = run(
        &[
            "montecarlo",
            "--config",
            bad.to_str().unwrap(),
            "--cpu",
            "--out",
            t.join("x").to_str().unwrap(),
        ],
        &[],
    );
    assert_eq!(code, 1);
    assert!(err.contains("force.link"), "{err}");
    let (code, err) = run(
        &[
            "montecarlo",
            "--config",
            &cfg,
            "--shard",
            "3/3",
            "--cpu",
            "--out",
            t.join("y").to_str().unwrap(),
        ],
        &[],
    );
    assert_eq!(code, 1);
    assert!(err.contains("--shard"), "{err}");
}

fn batches_run_together_on_the_device_give_each_batch_alone() {
    // the GPU runs as many disk batches at once as fill a dispatch (run_batches); each batch's rows and
    // trajectories are the bytes of that batch run on its own, for a study of three strategies (six pipelines:
    // strategy × optimised) with a force that switches off and a k_g step; and a dispatch holds every rollout of
    // many default batches (the device rule: 2¹⁷ on a discrete GPU, 4 096 per core on a CPU adapter)
    let Some(gpu) = common::gpu() else { return };
    use forcesweep::montecarlo::{rows_csv, run_batch, run_batches, Exec, Study, StudyConfig};
    let cfg = StudyConfig::from_toml(
        "rollouts = 12\nduration = 0.4\nkg_on = 0.1\nsave_trajectories = [1, 7]\n\
         strategies = [{ inverse = \"pinv\" }, { inverse = \"dyn\", metric = \"inertia\" }, \
         { inverse = \"dyn\", compensate_friction = true }]\n[force]\nmagnitude = 100\ndirection = { uniform = [0, 360] }\n\
         position = { uniform = [0.05, 1.0] }\nonset = 0.05\nduration = 0.2\n",
        "test",
    )
    .unwrap();
    let study = Study::new(cfg).unwrap();
    let exec = Exec::new(&study, Some(&gpu)).unwrap();
    let per_run = exec.disturbances_per_run(&study);
    let rollouts = forcesweep::gpu::rollout::device_rollouts(&gpu);
    assert_eq!(per_run, rollouts / study.variants(0).len());
    assert!(rollouts >= 4096, "{rollouts} rollouts per dispatch");
    let bar = indicatif::ProgressBar::hidden();
    let batches: Vec<Vec<usize>> = vec![(0..5).collect(), (5..9).collect(), (9..12).collect()];
    let together = run_batches(&study, &batches, &exec, &bar).unwrap();
    assert_eq!(together.len(), 3);
    let n = study.table();
    for (ks, (rows, saved)) in batches.iter().zip(&together) {
        let (alone, alone_saved) = run_batch(&study, ks, &exec, &bar).unwrap();
        assert_eq!(rows.len(), ks.len() * study.variants(0).len());
        assert_eq!(rows_csv(rows, n), rows_csv(&alone, n), "batch {ks:?}");
        assert_eq!(saved, &alone_saved, "batch {ks:?}");
    }
    let names: Vec<&str> = together
        .iter()
        .flat_map(|(_, t)| t.iter().map(|(n, _)| n.as_str()))
        .collect();
    assert_eq!(names.len(), 2 * 3 * 2, "{names:?}");
    assert!(names
        .iter()
        .all(|n| n.starts_with("d000001_") || n.starts_with("d000007_")));
}

/// A reduced Panda study: 9 disturbances of 0.3 s, two strategies, pushes that end, one saved trajectory.
const PANDA: &str = "arm = \"panda\"\nrollouts = 9\nduration = 0.3\nkg_on = 0.05\nsave_trajectories = [4]\n\
                     strategies = [{ inverse = \"dyn\" }, { inverse = \"pinv\", metric = \"inertia\" }]\n\
                     [force]\nmagnitude = { uniform = [10, 40] }\nposition = { uniform = [0, 1] }\n\
                     radius = { uniform = [0, 0.06] }\nonset = { uniform = [0.02, 0.1] }\nduration = 0.1\n";

/// The Panda study with `extra` top-level keys, in a file of its own.
fn panda_study(dir: &Path, extra: &str) -> String {
    let p = dir.join(format!("panda{}.toml", extra.len()));
    std::fs::write(&p, format!("{extra}{PANDA}")).unwrap();
    p.to_str().unwrap().to_string()
}

/// A Panda study gives the same bytes whole, with another batch size, in three shards merged, and killed after
/// two batches and resumed (issue 13's done-when); its table is the spatial one.
fn panda_studies_resume_and_merge_byte_for_byte() {
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let files = [
        "rollouts.csv",
        "rollouts.npy",
        "baseline.csv",
        "summary.json",
        "config.toml",
        "trajectories/d000004_pinv-inertia_with.csv",
    ];
    let (cfg, cfg_b) = (
        panda_study(t, "batch = 2\n"),
        panda_study(t, "batch = 4 # another\n"),
    );
    shards_merge_exactly(t, &cfg, &cfg_b, &files[..4]);
    let whole = t.join("panda10-whole");
    let header = std::fs::read_to_string(whole.join("rollouts.csv")).unwrap();
    let header = header.lines().next().unwrap();
    assert!(
        header.contains(",px,py,pz,fx,fy,fz,magnitude,azimuth_deg,elevation_deg,")
            && header.ends_with(",reason,limit_joint,limit_t"),
        "{header}"
    );
    let cut = t.join("panda-cut");
    let mut a = study_args(&cfg, &cut, &[]);
    let (code, err) = run(&a, &[("FORCESWEEP_STOP_AFTER_BATCHES", "2")]);
    assert_eq!(code, 1, "{err}");
    assert!(!cut.exists(), "no output until the study is complete");
    a.push("--resume");
    ok(&a);
    for f in files {
        assert_eq!(
            bytes(&whole.join(f)),
            bytes(&cut.join(f)),
            "{f} after resuming"
        );
    }
}

crate::common::tests!(
    cpu: [
        panda_studies_resume_and_merge_byte_for_byte,
        batches_shards_and_merge_give_the_same_bytes,
        strategies_run_the_same_disturbances_and_a_study_of_inverses_is_one_of_them,
        the_summary_reports_the_change_of_s_and_the_no_force_baseline,
        bad_strategies_are_refused_by_name,
        an_interrupted_study_resumes_to_the_same_result,
        diverging_rollouts_are_flagged_and_the_rest_of_the_batch_survives,
        outputs_and_bad_input,
    ],
    gpu: [
        gpu_rollouts_agree_with_the_f64_path,
        s_decreases_along_unforced_gpu_rollouts_with_the_inertia_metric,
        batches_run_together_on_the_device_give_each_batch_alone,
    ],
);
