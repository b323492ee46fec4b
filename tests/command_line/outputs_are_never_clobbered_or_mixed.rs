//! Outputs are never clobbered or mixed silently: `--out` naming a regular file is refused before any work by
//! every subcommand that writes a directory (with or without `--overwrite`), leaving the file as it was and
//! nothing beside it; `render` refuses to replace PNGs without `--overwrite`; `--force` still overwrites, with a
//! note, and is hidden from the help; resuming a study on another device, and merging study or sweep shards of
//! different devices, are refused in one line unless `--allow-mixed-devices`, and then `run.json` and
//! `summary.json` name the devices.

use std::path::Path;
use std::process::{Command, Stdio};

fn run(args: &[&str], env: &[(&str, &str)]) -> (i32, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_forcesweep"))
        .args(args)
        .envs(env.iter().copied())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .output()
        .unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

fn ok(args: &[&str]) -> String {
    let (code, err) = run(args, &[]);
    assert_eq!(code, 0, "{args:?}: {err}");
    err
}

/// Exit status 1 and one line holding every needle.
fn refused(args: &[&str], env: &[(&str, &str)], needles: &[&str]) -> String {
    let (code, err) = run(args, env);
    assert_eq!(code, 1, "{args:?}: {err}");
    assert_eq!(
        err.trim_end().lines().count(),
        1,
        "{args:?}: one line: {err}"
    );
    for n in needles {
        assert!(err.contains(n), "{args:?}: {n:?} not in {err}");
    }
    err
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

fn write_json(p: &Path, v: &serde_json::Value) {
    std::fs::write(p, serde_json::to_string_pretty(v).unwrap()).unwrap();
}

fn out_naming_a_file_is_refused_before_any_work() {
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let file = t.join("afile");
    std::fs::write(&file, b"keep me").unwrap();
    let f = file.to_str().unwrap();
    let study = t.join("study.toml");
    std::fs::write(&study, "rollouts = 4\nbatch = 2\nduration = 0.25\n").unwrap();
    let st = study.to_str().unwrap();
    let before = names(t);
    let commands: Vec<Vec<&str>> = vec![
        vec![
            "sweep", "--target", "0,2.2", "--at", "2:1.0", "--grid", "8", "--cpu", "--out", f,
        ],
        vec!["simulate", "--scenario", "paper-hold", "--cpu", "--out", f],
        vec!["paper", "--grid", "16", "--cpu", "--out", f],
        vec!["montecarlo", "--config", st, "--cpu", "--out", f],
        vec!["merge", "nowhere-a", "nowhere-b", "--out", f],
        vec!["render", "nowhere", "--cpu", "--out", f],
    ];
    for c in commands {
        for extra in [&[][..], &["--overwrite"][..]] {
            let mut a = c.clone();
            a.extend_from_slice(extra);
            refused(&a, &[], &[&format!("--out {f}"), "names a file"]);
            assert_eq!(std::fs::read(&file).unwrap(), b"keep me", "{a:?}");
            assert_eq!(names(t), before, "{a:?} left something beside the file");
        }
    }
}

fn render_replaces_pngs_only_with_overwrite_and_force_is_its_hidden_old_name() {
    let tmp = tempfile::tempdir().unwrap();
    let s = tmp.path().join("s");
    let r = tmp.path().join("r");
    let (s, r) = (s.to_str().unwrap(), r.to_str().unwrap());
    ok(&[
        "sweep", "--target", "0,2.2", "--at", "2:1.0", "--grid", "12", "--cpu", "--out", s,
    ]);
    ok(&["render", s, "--cpu", "--out", r]);
    let png = Path::new(r).join("minus_s_p0.png");
    let first = std::fs::read(&png).unwrap();
    let err = refused(
        &["render", s, "--cpu", "--log", "--out", r],
        &[],
        &["--overwrite"],
    );
    assert!(err.contains(".png: already exists"), "{err}");
    assert_eq!(
        std::fs::read(&png).unwrap(),
        first,
        "a refused render changes no PNG"
    );
    ok(&["render", s, "--cpu", "--log", "--out", r, "--overwrite"]);
    assert_ne!(
        std::fs::read(&png).unwrap(),
        first,
        "--log drew another picture"
    );
    // --force: still overwrites, with a note naming --overwrite; not in the help
    let err = ok(&["render", s, "--cpu", "--out", r, "--force"]);
    assert!(err.contains("--force is now --overwrite"), "{err}");
    let err = ok(&[
        "sweep", "--target", "0,2.2", "--at", "2:1.0", "--grid", "12", "--cpu", "--out", s,
        "--force",
    ]);
    assert!(err.contains("--force is now --overwrite"), "{err}");
    for sub in [
        "sweep",
        "simulate",
        "paper",
        "montecarlo",
        "merge",
        "render",
    ] {
        let o = Command::new(env!("CARGO_BIN_EXE_forcesweep"))
            .args([sub, "--help"])
            .output()
            .unwrap();
        let help = String::from_utf8_lossy(&o.stdout);
        assert!(help.contains("--overwrite"), "{sub}: {help}");
        assert!(
            !help
                .lines()
                .any(|l| l.trim_start().starts_with("--force ") || l.trim() == "--force"),
            "{sub} --help shows --force: {help}"
        );
    }
}

/// A study of 8 rollouts in batches of 2 under `t`, stopped after two batches: its study file and its DIR.
fn interrupted_study(t: &Path) -> (String, String) {
    let study = t.join("study.toml");
    std::fs::write(&study, "rollouts = 8\nbatch = 2\nduration = 0.25\n").unwrap();
    let (st, o) = (
        study.display().to_string(),
        t.join("mc").display().to_string(),
    );
    let stop = [("FORCESWEEP_STOP_AFTER_BATCHES", "2")];
    let (code, _) = run(
        &["montecarlo", "--config", &st, "--cpu", "--out", &o],
        &stop,
    );
    assert_eq!(code, 1);
    (st, o)
}

fn a_study_resumed_on_another_device_is_refused_unless_allowed_and_then_recorded() {
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let (st, o) = interrupted_study(t);
    let (st, o) = (st.as_str(), o.as_str());
    let out = t.join("mc");
    // the batches done so far say they ran elsewhere (as a GPU study resumed with --cpu would)
    let batches = t.join("mc.partial/batches");
    let mut marked = 0;
    for e in std::fs::read_dir(&batches).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "device") {
            std::fs::write(&p, "gpu: another device").unwrap();
            marked += 1;
        }
    }
    assert_eq!(
        marked, 3,
        "one device file per finished batch, and the no-force baseline's"
    );
    let resume = [
        "montecarlo",
        "--config",
        st,
        "--cpu",
        "--out",
        o,
        "--resume",
    ];
    refused(
        &resume,
        &[],
        &["begun on gpu: another device", "--allow-mixed-devices"],
    );
    assert!(
        !out.exists() && batches.exists(),
        "nothing published, nothing lost"
    );
    let mut a = resume.to_vec();
    a.push("--allow-mixed-devices");
    let err = ok(&a);
    assert!(err.contains("2 devices"), "{err}");
    let run = json(&out.join("run.json"));
    assert_eq!(run["mixed_devices"], true);
    let devices = run["devices"].as_array().unwrap();
    assert!(
        devices.iter().any(|d| d == "gpu: another device") && devices.len() == 2,
        "{run}"
    );
    let summary = json(&out.join("summary.json"));
    assert_eq!(&summary["mixed_devices"], &run["devices"]);
    // an unmixed study says nothing of mixing in its summary
    let plain = t.join("plain");
    ok(&[
        "montecarlo",
        "--config",
        st,
        "--cpu",
        "--out",
        plain.to_str().unwrap(),
    ]);
    assert!(json(&plain.join("summary.json"))
        .get("mixed_devices")
        .is_none());
    assert_eq!(json(&plain.join("run.json"))["mixed_devices"], false);
}

fn shards_of_different_devices_merge_only_when_allowed_and_then_say_so() {
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let p = |n: &str| t.join(n).display().to_string();
    let study = t.join("study.toml");
    std::fs::write(&study, "rollouts = 6\nbatch = 3\nduration = 0.25\n").unwrap();
    let st = study.to_str().unwrap();
    // a study in two shards, one of which says it ran elsewhere
    for i in 0..2 {
        let shard = format!("{i}/2");
        ok(&[
            "montecarlo",
            "--config",
            st,
            "--cpu",
            "--shard",
            &shard,
            "--out",
            &p(&format!("m{i}")),
        ]);
    }
    let run1 = t.join("m1/run.json");
    let mut v = json(&run1);
    v["device"] = "gpu: another device".into();
    v["devices"] = serde_json::json!(["gpu: another device"]);
    write_json(&run1, &v);
    let (m0, m1, merged) = (p("m0"), p("m1"), p("merged"));
    refused(
        &["merge", &m0, &m1, "--out", &merged],
        &[],
        &["m1 ran on gpu: another device", "--allow-mixed-devices"],
    );
    assert!(!Path::new(&merged).exists());
    ok(&["merge", &m0, &m1, "--out", &merged, "--allow-mixed-devices"]);
    let run = json(&Path::new(&merged).join("run.json"));
    assert_eq!(run["mixed_devices"], true, "{run}");
    assert_eq!(
        json(&Path::new(&merged).join("summary.json"))["mixed_devices"]
            .as_array()
            .unwrap()
            .len(),
        2
    );
    // a sweep in two shards, likewise
    let sweep = [
        "sweep", "--target", "0,2.2", "--at", "2:1.0", "--grid", "10", "--cpu",
    ];
    for i in 0..2 {
        let mut a = sweep.to_vec();
        let (shard, out) = (format!("{i}/2"), p(&format!("w{i}")));
        a.extend(["--shard", &shard, "--out", &out]);
        ok(&a);
    }
    let sj = t.join("w1/shard.json");
    let mut v = json(&sj);
    v["device"] = "gpu: another device".into();
    write_json(&sj, &v);
    let (w0, w1, wm) = (p("w0"), p("w1"), p("wmerged"));
    refused(
        &["merge", &w0, &w1, "--out", &wm],
        &[],
        &["w1 ran on gpu: another device", "--allow-mixed-devices"],
    );
    assert!(!Path::new(&wm).exists());
    ok(&["merge", &w0, &w1, "--out", &wm, "--allow-mixed-devices"]);
    let summary = json(&Path::new(&wm).join("summary.json"));
    let mixed = summary["mixed_devices"].as_array().unwrap();
    assert!(
        mixed.iter().any(|d| d == "gpu: another device") && mixed.len() == 2,
        "{summary}"
    );
    let run = json(&Path::new(&wm).join("run.json"));
    assert_eq!(&run["mixed_devices"], &summary["mixed_devices"]);
}

/// A render that fails midway (as on a full disk, FORCESWEEP_FAIL_AFTER_PNGS=3) leaves none of its PNGs in
/// `--out` and no staging directory, so its retry without `--overwrite` is not blocked; before, the PNGs written
/// so far stayed and the retry was refused.
fn an_interrupted_render_leaves_no_pngs_to_block_its_retry() {
    let tmp = tempfile::tempdir().unwrap();
    let (s, r) = (tmp.path().join("s"), tmp.path().join("r"));
    let (s, r) = (s.to_str().unwrap(), r.to_str().unwrap());
    ok(&[
        "sweep", "--cpu", "--target", "0,2.2", "--at", "2:1.0", "--grid", "16", "--out", s,
    ]);
    let o = Command::new(env!("CARGO_BIN_EXE_forcesweep"))
        .args(["render", s, "--cpu", "--out", r])
        .env("FORCESWEEP_FAIL_AFTER_PNGS", "3")
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let pngs = |d: &str| -> Vec<String> {
        std::fs::read_dir(d)
            .map(|es| {
                es.filter_map(|e| e.ok())
                    .map(|e| e.file_name().to_string_lossy().into_owned())
                    .filter(|n| n.ends_with(".png"))
                    .collect()
            })
            .unwrap_or_default()
    };
    assert!(pngs(r).is_empty(), "left in --out: {:?}", pngs(r));
    let left: Vec<String> = std::fs::read_dir(tmp.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(left.is_empty(), "staging left: {left:?}");
    ok(&["render", s, "--cpu", "--out", r]);
    assert_eq!(pngs(r).len(), 12);
}

/// `--overwrite` whose new tree is in place but whose replaced tree cannot be deleted exits 0 with a warning (it
/// used to exit 1 after it had succeeded), leaves the old tree under its partial name, and the next run for DIR
/// removes it.
fn an_overwrite_that_cannot_delete_the_old_tree_succeeds_with_a_warning() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("s");
    let o = out.to_str().unwrap();
    let sweep = [
        "sweep", "--cpu", "--target", "0,2.2", "--at", "2:1.0", "--grid", "16", "--out", o,
    ];
    ok(&sweep);
    let mut again = sweep.to_vec();
    again.push("--overwrite");
    let run = Command::new(env!("CARGO_BIN_EXE_forcesweep"))
        .args(&again)
        .env("FORCESWEEP_UNDELETABLE_REPLACED", "1")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(0), "{stderr}");
    assert!(
        stderr.contains("warning:") && stderr.contains("could not be deleted"),
        "{stderr}"
    );
    assert!(out.join("summary.json").is_file());
    let hidden = |d: &Path| -> Vec<String> {
        std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.starts_with(".s.partial-"))
            .collect()
    };
    assert_eq!(
        hidden(tmp.path()).len(),
        1,
        "the old tree keeps its partial name"
    );
    ok(&again);
    assert!(hidden(tmp.path()).is_empty(), "the next run removes it");
}

/// `--resume` of a study partial whose shard record is gone but whose batches are there refuses in one line and
/// keeps the batches (it used to take the partial for the old tree of an interrupted --overwrite and delete it,
/// then say there was nothing to resume).
fn a_study_partial_with_batches_but_no_shard_record_is_kept() {
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let (st, o) = interrupted_study(t);
    let (st, o) = (st.as_str(), o.as_str());
    let partial = t.join("mc.partial");
    std::fs::remove_file(partial.join("shard.txt")).unwrap();
    let before = std::fs::read_dir(partial.join("batches")).unwrap().count();
    assert!(before > 0);
    refused(
        &[
            "montecarlo",
            "--config",
            st,
            "--cpu",
            "--resume",
            "--out",
            o,
        ],
        &[],
        &["--resume", "no shard.txt", "--overwrite"],
    );
    assert_eq!(
        std::fs::read_dir(partial.join("batches")).unwrap().count(),
        before
    );
}

crate::common::tests!(
    cpu: [
        out_naming_a_file_is_refused_before_any_work,
        render_replaces_pngs_only_with_overwrite_and_force_is_its_hidden_old_name,
        an_interrupted_render_leaves_no_pngs_to_block_its_retry,
        an_overwrite_that_cannot_delete_the_old_tree_succeeds_with_a_warning,
        a_study_partial_with_batches_but_no_shard_record_is_kept,
        a_study_resumed_on_another_device_is_refused_unless_allowed_and_then_recorded,
        shards_of_different_devices_merge_only_when_allowed_and_then_say_so,
    ],
    gpu: [
    ],
);
