//! An interrupted or killed run never loses or half-writes its output: after SIGINT, SIGTERM or SIGKILL at
//! varied points of `sweep`, `simulate`, `paper` and `montecarlo` (each replacing an old DIR with `--overwrite`),
//! DIR is either the old one or the complete new one; SIGINT/SIGTERM leave no partial directory and exit 130/143;
//! after SIGKILL the next run leaves none. A signal during the publishing step lands before or after it; a kill
//! between the fallback's two renames is repaired by the next run; a Monte Carlo study killed just before it was
//! moved into place is finished by `--resume`.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_forcesweep"));
    c.stdout(Stdio::null());
    c
}

/// The subcommands interrupted, each writing a directory `out` (arguments relative to `root`).
fn scenarios(root: &Path) -> Vec<(&'static str, Vec<String>)> {
    let study = root.join("study.toml");
    std::fs::write(&study, "rollouts = 48\nbatch = 8\nduration = 1.0\n").unwrap();
    let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    vec![
        (
            "sweep",
            s(&[
                "sweep", "--arm", "paper", "--target", "0,2.2", "--at", "2:1.0", "--grid", "768",
                "--fields", "s", "--cpu",
            ]),
        ),
        (
            "simulate",
            s(&["simulate", "--scenario", "paper-line", "--cpu"]),
        ),
        (
            "paper",
            s(&[
                "paper",
                "--grid",
                "64",
                "--body",
                "2",
                "--body-grid",
                "32",
                "--cpu",
            ]),
        ),
        (
            "montecarlo",
            s(&["montecarlo", "--config", study.to_str().unwrap(), "--cpu"]),
        ),
        (
            "capability",
            s(&[
                "capability",
                "--at",
                "panda_link4:0,0,0",
                "--voxel",
                "0.05",
                "--samples",
                "1e5",
                "--cpu",
            ]),
        ),
    ]
}

fn with_out(args: &[String], out: &Path, extra: &[&str]) -> Vec<String> {
    let mut a = args.to_vec();
    a.extend(["--out".to_string(), out.display().to_string()]);
    a.extend(extra.iter().map(|s| s.to_string()));
    a
}

fn spawn(args: &[String], env: &[(&str, &str)], err: &Path) -> Child {
    let mut c = bin();
    c.args(args)
        .stderr(std::fs::File::create(err).unwrap())
        .envs(env.iter().copied());
    c.spawn().unwrap()
}

fn run_ok(args: &[String]) {
    let st = bin().args(args).stderr(Stdio::null()).status().unwrap();
    assert!(st.success(), "{args:?}");
}

/// Every file under `dir`, relative.
fn files(dir: &Path) -> BTreeSet<String> {
    crate::common::tree(dir)
        .iter()
        .map(|p| p.display().to_string())
        .collect()
}

/// The hidden partials of `name` in `parent` (`.NAME.partial-…`).
fn hidden_partials(parent: &Path, name: &str) -> Vec<String> {
    std::fs::read_dir(parent)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(&format!(".{name}.partial-")))
        .collect()
}

/// An old output: a directory holding only `OLD`.
fn make_old(out: &Path) {
    let _ = std::fs::remove_dir_all(out);
    std::fs::create_dir_all(out).unwrap();
    std::fs::write(out.join("OLD"), b"old").unwrap();
}

/// DIR is the old output or the complete new one.
fn old_or_new(out: &Path, complete: &BTreeSet<String>, what: &str) -> &'static str {
    assert!(out.is_dir(), "{what}: {} is absent", out.display());
    let got = files(out);
    if got == BTreeSet::from(["OLD".to_string()]) {
        "old"
    } else {
        assert_eq!(
            &got,
            complete,
            "{what}: {} is neither old nor complete",
            out.display()
        );
        "new"
    }
}

fn signal(child: &Child, sig: i32) {
    // SAFETY: sending a signal to our own child process.
    unsafe {
        libc::kill(child.id() as libc::pid_t, sig);
    }
}

/// Waits until `err` holds `needle` (a run's stderr), at most 60 s.
fn wait_for(err: &Path, needle: &str) {
    let t0 = Instant::now();
    while !std::fs::read_to_string(err)
        .unwrap_or_default()
        .contains(needle)
    {
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "no {needle:?} in {}",
            err.display()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn exit_of(st: std::process::ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (st.code(), st.signal()) {
        (Some(c), _) => c.to_string(),
        (None, Some(s)) => format!("signal {s}"),
        _ => "?".into(),
    }
}

fn sigint_sigterm_and_sigkill_leave_the_old_or_the_complete_new_dir() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path();
    for (name, args) in scenarios(root) {
        let reference = root.join(format!("{name}-ref"));
        run_ok(&with_out(&args, &reference, &[]));
        let complete = files(&reference);
        let out = root.join(name);
        let err = root.join(format!("{name}.err"));
        let mut interrupted = 0;
        // SIGINT and SIGTERM after varied delays: old or new, exit 130/143, no partial left
        for (sig, delay, code) in [
            (libc::SIGINT, 0.05, "130"),
            (libc::SIGINT, 0.45, "130"),
            (libc::SIGTERM, 0.2, "143"),
        ] {
            make_old(&out);
            let mut child = spawn(&with_out(&args, &out, &["--overwrite"]), &[], &err);
            std::thread::sleep(Duration::from_secs_f64(delay));
            signal(&child, sig);
            let st = exit_of(child.wait().unwrap());
            let text = std::fs::read_to_string(&err).unwrap();
            assert!(!text.contains("panicked"), "{name}: {text}");
            // (a signal before main installed the handler ends the process by the default action, before it
            // wrote anything)
            let early = format!("signal {sig}");
            assert!(
                st == code || st == "0" || st == early,
                "{name} after {delay} s: exit {st}: {text}"
            );
            interrupted += usize::from(st == code);
            let state = old_or_new(&out, &complete, name);
            // a run that finished is the new DIR; one interrupted may be either (a signal right after the
            // publishing step only removes the replaced tree)
            assert!(
                st != "0" || state == "new",
                "{name}: exit 0 with the {state} DIR"
            );
            assert_eq!(
                hidden_partials(root, name),
                Vec::<String>::new(),
                "{name} after {sig}"
            );
            // Monte Carlo's resumable DIR.partial survives (that is what --resume continues); drop it
            let _ = std::fs::remove_dir_all(root.join(format!("{name}.partial")));
        }
        assert!(
            interrupted > 0,
            "{name}: no run was still going when signalled"
        );
        // SIGKILL: old or new, and the next run (replacing it) leaves no partial
        make_old(&out);
        let mut child = spawn(&with_out(&args, &out, &["--overwrite"]), &[], &err);
        std::thread::sleep(Duration::from_secs_f64(0.4));
        child.kill().unwrap();
        child.wait().unwrap();
        old_or_new(&out, &complete, name);
        run_ok(&with_out(&args, &out, &["--overwrite"]));
        assert_eq!(old_or_new(&out, &complete, name), "new");
        assert_eq!(
            hidden_partials(root, name),
            Vec::<String>::new(),
            "{name} after a kill"
        );
        assert!(!root.join(format!("{name}.partial")).exists());
    }
}

/// The arguments of a small sweep into `out`.
fn small_sweep(out: &Path) -> Vec<String> {
    [
        "sweep", "--arm", "paper", "--target", "0,2.2", "--at", "2:1.0", "--grid", "16", "--cpu",
        "--out",
    ]
    .iter()
    .map(|s| s.to_string())
    .chain([out.display().to_string()])
    .collect()
}

fn a_signal_during_the_replacement_lands_after_it_and_a_kill_in_the_fallback_is_repaired() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path();
    let reference = root.join("ref");
    run_ok(&small_sweep(&reference));
    let complete = files(&reference);
    let out = root.join("s");
    let err = root.join("err");
    let pause = [("FORCESWEEP_TEST_PAUSE_IN_PUBLISH", "1.5")];
    // SIGINT while the exchange is about to happen: it waits for it, then DIR is the new one
    make_old(&out);
    let mut a = small_sweep(&out);
    a.push("--overwrite".into());
    let mut child = spawn(&a, &pause, &err);
    wait_for(&err, "test hook: pausing");
    signal(&child, libc::SIGINT);
    assert_eq!(exit_of(child.wait().unwrap()), "130");
    assert_eq!(old_or_new(&out, &complete, "exchange"), "new");
    assert!(
        hidden_partials(root, "s").is_empty(),
        "{:?}",
        hidden_partials(root, "s")
    );
    // SIGKILL between the fallback's two renames (no exchange): DIR is briefly absent; the next run for DIR
    // moves the old one back and removes the dead run's partial
    make_old(&out);
    let fallback = [pause[0], ("FORCESWEEP_NO_EXCHANGE", "1")];
    let mut child = spawn(&a, &fallback, &err);
    wait_for(&err, "test hook: pausing");
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(
        !out.exists(),
        "the kill landed between the fallback's renames"
    );
    assert_eq!(
        hidden_partials(root, "s").len(),
        2,
        "the new tree and the old one"
    );
    let st = bin()
        .args(small_sweep(&out))
        .stderr(Stdio::piped())
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&st.stderr);
    assert_eq!(
        st.status.code(),
        Some(1),
        "DIR is back, so it is not replaced: {text}"
    );
    assert!(text.contains("already exists"), "{text}");
    assert!(text.contains("cleaned up"), "the repair says so: {text}");
    assert_eq!(old_or_new(&out, &complete, "fallback"), "old");
    assert!(
        hidden_partials(root, "s").is_empty(),
        "{:?}",
        hidden_partials(root, "s")
    );
    // with the fallback and no kill, --overwrite replaces DIR and leaves nothing beside it
    let mut child = spawn(&a, &[("FORCESWEEP_NO_EXCHANGE", "1")], &err);
    assert!(child.wait().unwrap().success());
    assert_eq!(old_or_new(&out, &complete, "fallback"), "new");
    assert!(hidden_partials(root, "s").is_empty());
}

fn a_complete_study_killed_before_it_was_moved_in_is_finished_by_resume() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path();
    let study = root.join("study.toml");
    std::fs::write(&study, "rollouts = 12\nbatch = 4\nduration = 0.3\n").unwrap();
    let args = |out: &PathBuf, extra: &[&str]| {
        let mut a: Vec<String> = ["montecarlo", "--cpu", "--config", study.to_str().unwrap()]
            .iter()
            .map(|s| s.to_string())
            .collect();
        a.extend(["--out".into(), out.display().to_string()]);
        a.extend(extra.iter().map(|s| s.to_string()));
        a
    };
    let reference = root.join("ref");
    run_ok(&args(&reference, &[]));
    // killed in the publishing step of an --overwrite: the old DIR stays, the complete study in DIR.partial
    let out = root.join("mc");
    make_old(&out);
    let err = root.join("err");
    let pause = [("FORCESWEEP_TEST_PAUSE_IN_PUBLISH", "30")];
    let mut child = spawn(&args(&out, &["--overwrite"]), &pause, &err);
    wait_for(&err, "test hook: pausing");
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(out.join("OLD").exists());
    let partial = root.join("mc.partial");
    assert!(partial.join("summary.json").exists() && !partial.join("batches").exists());
    // --resume recognises it and moves it in, without computing
    let o = bin()
        .args(args(&out, &["--resume", "--overwrite"]))
        .stderr(Stdio::piped())
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{text}");
    assert!(text.contains("the study is complete"), "{text}");
    assert!(!partial.exists() && hidden_partials(root, "mc").is_empty());
    assert_eq!(files(&out), files(&reference));
    for f in files(&reference) {
        if f != "run.json" {
            assert_eq!(
                std::fs::read(out.join(&f)).unwrap(),
                std::fs::read(reference.join(&f)).unwrap(),
                "{f}"
            );
        }
    }
}

/// A PID no process has here.
fn dead_pid() -> u32 {
    (1_000_000..4_000_000)
        .rev()
        .find(|&p| !forcesweep::util::interrupt::process_alive(p))
        .expect("a free PID")
}

/// A partial whose PID is not alive here but whose lock is held — a run in another PID namespace (a container,
/// or another node on a shared filesystem, as in the Slurm workflow) — is left alone by a run for the same DIR,
/// which still writes DIR; once its lock is free (that run gone) the next run removes it. Before the lock, the
/// second run judged the partial by kill(PID, 0) alone and deleted a live run's work.
fn a_partial_locked_by_a_run_elsewhere_is_left_alone_until_its_lock_is_free() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("c6");
    let partial = tmp.path().join(format!(".c6.partial-{}", dead_pid()));
    std::fs::create_dir(&partial).unwrap();
    std::fs::write(partial.join("work"), b"a live run's work").unwrap();
    // this test's process stands for the run elsewhere: it holds the lock, and its PID is not the partial's
    let lock = forcesweep::util::atomic::Lock::try_take(&partial)
        .unwrap()
        .expect("the lock is free");
    run_ok(&small_sweep(&out));
    assert!(
        out.join("summary.json").is_file(),
        "the second run wrote DIR"
    );
    assert!(
        partial.join("work").is_file(),
        "the locked partial was removed"
    );
    drop(lock);
    let mut again = small_sweep(&out);
    again.push("--overwrite".into());
    run_ok(&again);
    assert!(
        !partial.exists(),
        "a partial with a free lock and a dead PID stays"
    );
    assert!(hidden_partials(tmp.path(), "c6").is_empty());
}

/// A Monte Carlo study's `DIR.partial` is held by its run: a second run for DIR while the lock is held refuses in
/// one line (it neither resumes, discards nor mixes into a live run's batches); with the lock free it proceeds.
fn a_study_partial_held_by_another_run_is_refused_not_discarded() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("mc");
    let partial = tmp.path().join("mc.partial");
    std::fs::create_dir_all(partial.join("batches")).unwrap();
    std::fs::write(partial.join("batches/live"), b"a live run's batch").unwrap();
    let lock = forcesweep::util::atomic::Lock::try_take(&partial)
        .unwrap()
        .expect("the lock is free");
    let args: Vec<String> = [
        "montecarlo",
        "--cpu",
        "--rollouts",
        "4",
        "--overwrite",
        "--out",
    ]
    .iter()
    .map(|s| s.to_string())
    .chain([out.display().to_string()])
    .collect();
    let o = bin().args(&args).output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("another run is writing this study now"),
        "{stderr}"
    );
    assert!(
        partial.join("batches/live").is_file(),
        "the live run's batch was discarded"
    );
    drop(lock);
    run_ok(&args);
    assert!(out.join("summary.json").is_file());
    assert!(!partial.exists());
}

crate::common::tests!(
    cpu: [
        a_study_partial_held_by_another_run_is_refused_not_discarded,
        sigint_sigterm_and_sigkill_leave_the_old_or_the_complete_new_dir,
        a_partial_locked_by_a_run_elsewhere_is_left_alone_until_its_lock_is_free,
        a_signal_during_the_replacement_lands_after_it_and_a_kill_in_the_fallback_is_repaired,
        a_complete_study_killed_before_it_was_moved_in_is_finished_by_resume,
    ],
    gpu: [
    ],
);
