//! Every output follows the umask, like any file a Unix tool creates: under umask 022 every file that sweep
//! (with PNGs), render, simulate, montecarlo and paper write — PNG, JSON, CSV, TOML, HTML and `.npy` — is 0644 and
//! every directory 0755; under umask 027 a sweep's are 0640 and 0750 (so the mode is the umask's, not fixed).

use std::collections::BTreeSet;
use std::os::unix::fs::PermissionsExt;
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Command, Stdio};

fn run(args: &[&str], umask: libc::mode_t) {
    let mut c = Command::new(env!("CARGO_BIN_EXE_forcesweep"));
    c.args(args).stdout(Stdio::null()).stderr(Stdio::null());
    // SAFETY: umask is async-signal-safe and has no preconditions.
    unsafe {
        c.pre_exec(move || {
            libc::umask(umask);
            Ok(())
        });
    }
    assert!(c.status().unwrap().success(), "{args:?}");
}

/// (mode, path) of every file and directory under `root`, and the extensions of the files.
fn modes(root: &Path) -> (Vec<(u32, String, bool)>, BTreeSet<String>) {
    let (mut out, mut exts) = (Vec::new(), BTreeSet::new());
    let mut stack = vec![root.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            let m = std::fs::symlink_metadata(&p).unwrap();
            let mode = m.permissions().mode() & 0o777;
            out.push((mode, p.display().to_string(), m.is_dir()));
            if m.is_dir() {
                stack.push(p);
            } else if let Some(x) = p.extension() {
                exts.insert(x.to_string_lossy().into_owned());
            }
        }
    }
    (out, exts)
}

fn check(root: &Path, file_mode: u32, dir_mode: u32) -> BTreeSet<String> {
    let (all, exts) = modes(root);
    assert!(!all.is_empty());
    for (mode, path, is_dir) in all {
        let want = if is_dir { dir_mode } else { file_mode };
        assert_eq!(mode, want, "{path}: {mode:o}, not {want:o}");
    }
    exts
}

fn every_output_kind_is_0644_under_umask_022_and_follows_another_umask() {
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let p = |name: &str| t.join(name).display().to_string();
    let sweep = |out: &str| {
        vec![
            "sweep".to_string(),
            "--arm".into(),
            "paper".into(),
            "--target".into(),
            "0,2.2".into(),
            "--at".into(),
            "2:1.0".into(),
            "--grid".into(),
            "16".into(),
            "--cpu".into(),
            "--png".into(),
            "--out".into(),
            out.to_string(),
        ]
    };
    let a = sweep(&p("022/sweep"));
    run(&a.iter().map(|s| s.as_str()).collect::<Vec<_>>(), 0o022);
    let (sw, rd) = (p("022/sweep"), p("022/render"));
    run(&["render", &sw, "--cpu", "--out", &rd], 0o022);
    run(
        &[
            "simulate",
            "--scenario",
            "paper-hold",
            "--cpu",
            "--out",
            &p("022/hold"),
        ],
        0o022,
    );
    let study = t.join("study.toml");
    std::fs::write(
        &study,
        "rollouts = 4\nbatch = 2\nduration = 0.25\nsave_trajectories = [1]\n",
    )
    .unwrap();
    let st = study.display().to_string();
    run(
        &[
            "montecarlo",
            "--config",
            &st,
            "--cpu",
            "--out",
            &p("022/mc"),
        ],
        0o022,
    );
    run(
        &[
            "paper",
            "--grid",
            "32",
            "--body",
            "2",
            "--body-grid",
            "16",
            "--cpu",
            "--out",
            &p("022/paper"),
        ],
        0o022,
    );
    run(
        &[
            "capability",
            "--at",
            "panda_link4:0,0,0",
            "--voxel",
            "0.1",
            "--samples",
            "2000",
            "--cpu",
            "--out",
            &p("022/capability"),
        ],
        0o022,
    );
    let exts = check(&t.join("022"), 0o644, 0o755);
    for x in ["png", "json", "csv", "toml", "html", "npy"] {
        assert!(exts.contains(x), "no .{x} file was checked: {exts:?}");
    }
    let b = sweep(&p("027/sweep"));
    run(&b.iter().map(|s| s.as_str()).collect::<Vec<_>>(), 0o027);
    check(&t.join("027"), 0o640, 0o750);
}

crate::common::tests!(
    cpu: [
        every_output_kind_is_0644_under_umask_022_and_follows_another_umask,
    ],
    gpu: [
    ],
);
