//! Off a terminal the streams stay useful: with stderr a pipe, long runs print a plain progress line every few
//! seconds (`FORCESWEEP_PROGRESS_SECONDS` sets the interval; here 0.05 s) — `sweep` its cells and `montecarlo` on
//! the f64 path its rollout-steps, with the position counting up to the total — and `forcesweep eval … --json |
//! head -c 10` ends without a panic or a message when the reader goes away.

use std::process::{Command, Stdio};

fn stderr_of(args: &[&str]) -> String {
    let o = Command::new(env!("CARGO_BIN_EXE_forcesweep"))
        .args(args)
        .env("FORCESWEEP_PROGRESS_SECONDS", "0.05")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(o.status.success(), "{args:?}: {err}");
    err
}

/// The (position, total) of every plain progress line of `label`.
fn progress(err: &str, label: &str, unit: &str) -> Vec<(u64, u64)> {
    err.lines()
        .filter_map(|l| l.strip_prefix(&format!("{label}: ")))
        .filter_map(|rest| {
            let (frac, tail) = rest.split_once(' ')?;
            tail.starts_with(&format!("{unit} (")).then_some(())?;
            let (a, b) = frac.split_once('/')?;
            Some((a.parse().ok()?, b.parse().ok()?))
        })
        .collect()
}

fn check(lines: &[(u64, u64)], total: u64, what: &str, err: &str) {
    assert!(!lines.is_empty(), "{what}: no plain progress line: {err}");
    for w in lines.windows(2) {
        assert!(
            w[0].0 <= w[1].0,
            "{what}: the position goes back: {lines:?}"
        );
    }
    assert!(
        lines.iter().all(|&(p, t)| t == total && p <= t),
        "{what}: {lines:?} of {total}"
    );
}

fn plain_progress_lines_when_stderr_is_not_a_terminal() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("s");
    let err = stderr_of(&[
        "sweep",
        "--target",
        "0,2.2",
        "--at",
        "2:1.0",
        "--grid",
        "1500",
        "--fields",
        "none",
        "--cpu",
        "--out",
        out.to_str().unwrap(),
    ]);
    check(
        &progress(&err, "sweep", "cells"),
        1500 * 1500,
        "sweep",
        &err,
    );
    assert!(
        !err.contains('\r') && !err.contains('\u{1b}'),
        "no terminal control codes: {err:?}"
    );
    let study = tmp.path().join("study.toml");
    std::fs::write(&study, "rollouts = 32\nbatch = 8\nduration = 1.0\n").unwrap();
    let mc = tmp.path().join("mc");
    let err = stderr_of(&[
        "montecarlo",
        "--config",
        study.to_str().unwrap(),
        "--cpu",
        "--out",
        mc.to_str().unwrap(),
    ]);
    // 32 disturbances × 2 (without and with optimisation) × 1001 steps
    check(
        &progress(&err, "rollouts", "steps"),
        32 * 2 * 1001,
        "montecarlo",
        &err,
    );
}

fn eval_into_a_closed_pipe_ends_without_a_panic() {
    let bin = env!("CARGO_BIN_EXE_forcesweep");
    let o = Command::new("bash")
        .arg("-c")
        .arg(format!(
            "set -o pipefail; '{bin}' eval --arm paper --q 2.2,-1.2,1.77,-2.58 --at 2:1.0 --force 50,-86.6 --json \
             | head -c 10; echo \" status=$?\""
        ))
        .stderr(Stdio::piped())
        .output()
        .unwrap();
    let (out, err) = (
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr),
    );
    assert!(out.starts_with('{') && out.len() >= 10, "{out}");
    // the JSON is larger than the pipe takes at once only sometimes: exit 0, or SIGPIPE's 141, never a panic (101)
    let status = out.rsplit("status=").next().unwrap().trim();
    assert!(status == "0" || status == "141", "status {status}: {err}");
    assert!(
        !err.contains("panicked") && !err.contains("Broken pipe") && err.is_empty(),
        "{err}"
    );
}

crate::common::tests!(
    cpu: [
        plain_progress_lines_when_stderr_is_not_a_terminal,
        eval_into_a_closed_pipe_ends_without_a_panic,
    ],
    gpu: [
    ],
);
