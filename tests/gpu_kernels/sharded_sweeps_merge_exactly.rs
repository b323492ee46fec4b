//! `sweep --shard I/N` + `merge` gives exactly the outputs of one unsplit sweep (every file but `run.json`, byte
//! for byte: fields, `summary.json` with its minima, ties, means and ≤ 1.2·min counts, `config.toml`, `arm.toml`),
//! for a 2-D and a 4-D grid, on the f64 path and on the GPU; and `merge` refuses shards of different sweeps,
//! overlaps, gaps and mixed devices, naming the shard.

use crate::common;

use std::path::{Path, PathBuf};

fn run(args: &[&str]) -> (i32, String, String) {
    common::run_cli(args)
}

fn ok(args: &[&str]) {
    let (code, _, err) = run(args);
    assert_eq!(code, 0, "{args:?}: {err}");
}

/// Every file of `dir` but run.json, by name.
fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.file_name().unwrap() != "run.json")
        .map(|p| {
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            (name, std::fs::read(&p).unwrap())
        })
        .collect();
    v.sort();
    v
}

/// The sweep `args` run whole and as `n` shards (merged in a scrambled order); asserts the outputs agree.
fn whole_equals_merged(args: &[&str], n: usize, tmp: &Path) -> (PathBuf, Vec<PathBuf>) {
    let whole = tmp.join("whole");
    let mut a = args.to_vec();
    a.extend(["--out", whole.to_str().unwrap()]);
    ok(&a);
    let shards: Vec<PathBuf> = (0..n).map(|i| tmp.join(format!("s{i}"))).collect();
    for (i, d) in shards.iter().enumerate() {
        let spec = format!("{i}/{n}");
        let mut a = args.to_vec();
        a.extend(["--shard", &spec, "--out", d.to_str().unwrap()]);
        ok(&a);
    }
    let merged = tmp.join("merged");
    let mut m = vec!["merge"];
    let order: Vec<&PathBuf> = shards.iter().rev().collect();
    m.extend(order.iter().map(|p| p.to_str().unwrap()));
    m.extend(["--out", merged.to_str().unwrap()]);
    ok(&m);
    let (fw, fm) = (files(&whole), files(&merged));
    assert_eq!(
        fw.iter().map(|f| &f.0).collect::<Vec<_>>(),
        fm.iter().map(|f| &f.0).collect::<Vec<_>>(),
        "the same files"
    );
    for ((name, a), (_, b)) in fw.iter().zip(&fm) {
        assert!(
            a == b,
            "{name} differs between the unsplit and the merged sweep"
        );
    }
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(merged.join("summary.json")).unwrap()).unwrap();
    let within = s["results"][0]["minus"]["psi_pinv"]["cells_within_1_2_min"]
        .as_u64()
        .unwrap();
    assert!(
        within > 1,
        "the merge counted the ≤ 1.2·min region ({within} cells)"
    );
    (merged, shards)
}

const PAPER_2D: &[&str] = &[
    "sweep", "--arm", "paper", "--target", "0,2.2", "--at", "2:1", "--at", "3:0.5", "--grid",
    "90,61",
];

fn a_2d_sweep_merges_exactly_on_the_f64_path() {
    let tmp = tempfile::tempdir().unwrap();
    let mut args = PAPER_2D.to_vec();
    args.push("--cpu");
    whole_equals_merged(&args, 3, tmp.path());
}

fn a_4d_sweep_merges_exactly_from_seven_shards() {
    let tmp = tempfile::tempdir().unwrap();
    let args = [
        "sweep", "--arm", "paper:6", "--target", "1,3", "--at", "3:0.5", "--grid", "7,6,5,4",
        "--cpu",
    ];
    // 840 cells in 7 shards of 120: a shard boundary in the middle of every axis's run
    whole_equals_merged(&args, 7, tmp.path());
}

fn merge_refuses_other_sweeps_overlaps_and_gaps() {
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let mut args = PAPER_2D.to_vec();
    args.push("--cpu");
    let (_, shards) = whole_equals_merged(&args, 3, t);
    let other = t.join("other");
    let mut a: Vec<&str> = args.clone();
    a[4] = "0,2.1"; // another target
    a.extend(["--shard", "1/3", "--out", other.to_str().unwrap()]);
    ok(&a);
    let s = |p: &PathBuf| p.to_str().unwrap().to_string();
    let out = t.join("bad").to_str().unwrap().to_string();
    let cases: Vec<(Vec<String>, String)> = vec![
        (
            vec![s(&shards[0]), s(&other), s(&shards[2])],
            format!("{} is not a shard", s(&other)),
        ),
        (
            vec![s(&shards[0]), s(&shards[1]), s(&shards[1]), s(&shards[2])],
            "overlap".into(),
        ),
        (
            vec![s(&shards[0]), s(&shards[2])],
            "shard 1/3 is missing".into(),
        ),
    ];
    for (dirs, needle) in cases {
        let mut m = vec!["merge".to_string()];
        m.extend(dirs);
        m.extend(["--out".to_string(), out.clone()]);
        let refs: Vec<&str> = m.iter().map(String::as_str).collect();
        let (code, _, err) = run(&refs);
        assert_eq!(code, 1, "{m:?}: {err}");
        assert!(err.contains(&needle), "{m:?}: {err} should say {needle:?}");
        assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
        assert!(!Path::new(&out).exists(), "nothing written");
    }
}

fn a_shard_that_dropped_its_candidates_is_refused_by_name() {
    use forcesweep::store::sweep::{merge_to_dir, shard_to_dir_with_budget};
    use forcesweep::sweep::shard::Shard;
    use forcesweep::sweep::SweepConfig;
    let tmp = tempfile::tempdir().unwrap();
    let cfg = SweepConfig {
        target: Some([0.0, 2.2]),
        at: vec!["2:1".into()],
        grid: Some(forcesweep::sweep::config::GridCounts::One(40)),
        fields: Some(forcesweep::sweep::FieldSelection::None),
        cpu: true,
        ..SweepConfig::default()
    };
    let dirs: Vec<PathBuf> = (0..2).map(|i| tmp.path().join(format!("s{i}"))).collect();
    for (i, d) in dirs.iter().enumerate() {
        let mut job = cfg.resolve().unwrap();
        job.out = d.clone();
        // shard 1 keeps no candidate (budget 0): the merge cannot count its ≤ 1.2·min cells
        let budget = if i == 1 { 0 } else { usize::MAX };
        shard_to_dir_with_budget(&job, Shard { index: i, count: 2 }, None, false, budget).unwrap();
    }
    let err = merge_to_dir(&dirs, &tmp.path().join("m"), false, false).unwrap_err();
    let msg = format!("{err:#}");
    assert!(
        msg.contains(dirs[1].to_str().unwrap()) && msg.contains("more shards"),
        "{msg}"
    );
    assert!(!tmp.path().join("m").exists());
}

fn a_2d_sweep_merges_exactly_on_the_gpu_and_devices_do_not_mix() {
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let (_, shards) = whole_equals_merged(PAPER_2D, 4, t);
    let cpu = t.join("cpu1");
    let mut a = PAPER_2D.to_vec();
    a.extend(["--cpu", "--shard", "1/4", "--out", cpu.to_str().unwrap()]);
    ok(&a);
    let s = |p: &PathBuf| p.to_str().unwrap().to_string();
    let out = t.join("mixed");
    let m = [
        "merge".to_string(),
        s(&shards[0]),
        s(&cpu),
        s(&shards[2]),
        s(&shards[3]),
        "--out".into(),
        s(&out),
    ];
    let refs: Vec<&str> = m.iter().map(String::as_str).collect();
    let (code, _, err) = run(&refs);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains(&s(&cpu)), "{err} names the CPU shard");
    // refused for the devices, not as another sweep, and merged when allowed (issue 33: the cpu key of the
    // config made a CPU shard look like another sweep, so --allow-mixed-devices could never merge it)
    assert!(err.contains("--allow-mixed-devices"), "{err}");
    let mut allowed = refs.clone();
    allowed.push("--allow-mixed-devices");
    let (code, _, err) = run(&allowed);
    assert_eq!(code, 0, "{err}");
    let run_json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).unwrap()).unwrap();
    assert!(
        run_json["mixed_devices"].as_bool() == Some(true) || run_json["mixed_devices"].is_array(),
        "{run_json}"
    );
}

crate::common::tests!(
    cpu: [
        a_2d_sweep_merges_exactly_on_the_f64_path,
        a_4d_sweep_merges_exactly_from_seven_shards,
        merge_refuses_other_sweeps_overlaps_and_gaps,
        a_shard_that_dropped_its_candidates_is_refused_by_name,
    ],
    gpu: [
        a_2d_sweep_merges_exactly_on_the_gpu_and_devices_do_not_mix,
    ],
);
