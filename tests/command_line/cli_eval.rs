//! End-to-end tests of `forcesweep eval`: the JSON contract, values against an independent implementation, and
//! the one-line errors for bad input.

use crate::common;

fn run(args: &[&str]) -> (i32, String, String) {
    common::run_cli(args)
}

fn json(args: &[&str]) -> serde_json::Value {
    let (code, out, err) = run(args);
    assert_eq!(code, 0, "stderr: {err}");
    serde_json::from_str(&out).expect("one JSON object")
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * a.abs().max(b.abs())
}

fn paper_q0_values_and_keys() {
    let v = json(&[
        "eval",
        "--arm",
        "paper",
        "--q",
        "2.2,-1.2,1.77,-2.58",
        "--at",
        "2:1.0",
        "--force",
        "50,-86.6",
        "--json",
    ]);
    // reference values from an independent numpy implementation (central-difference Jacobians, numpy.linalg);
    // its own accuracy is ~1e-10, hence the 1e-8 tolerance
    let psi = &v["psi"];
    assert!(close(
        psi["pinv"].as_f64().unwrap(),
        0.7203441596770402,
        1e-8
    ));
    assert!(close(psi["dyn"].as_f64().unwrap(), 0.617920217582145, 1e-8));
    assert!(close(v["s"].as_f64().unwrap(), 0.22336030938411763, 1e-8));
    assert!(close(
        v["psi_f"]["pinv"].as_f64().unwrap(),
        0.4117486571846761,
        1e-8
    ));
    assert!(close(
        v["psi_f"]["dyn"].as_f64().unwrap(),
        0.5759312323341321,
        1e-8
    ));
    assert!(close(
        v["inertia"][0][0].as_f64().unwrap(),
        15.34351304,
        1e-8
    ));
    // the paper's q0 puts the tip at ≈ [0.002, 2.202]
    assert!((v["x"][0].as_f64().unwrap() - 0.002).abs() < 1e-3);
    assert!((v["x"][1].as_f64().unwrap() - 2.202).abs() < 1e-3);
    for key in ["jacobian", "force_jacobian"] {
        assert_eq!(v[key].as_array().unwrap().len(), 2);
        assert_eq!(v[key][0].as_array().unwrap().len(), 4);
    }
    assert_eq!(v["inertia"].as_array().unwrap().len(), 4);
    assert_eq!(v["f_eq"]["pinv"].as_array().unwrap().len(), 2);
    assert_eq!(v["tau_eq"]["dyn"].as_array().unwrap().len(), 4);
    // J_F on link 2: columns 3 and 4 are zero (eq. 8)
    assert_eq!(v["force_jacobian"][0][2].as_f64().unwrap(), 0.0);
    assert_eq!(v["force_jacobian"][1][3].as_f64().unwrap(), 0.0);
}

fn target_form_solves_the_last_two_joints() {
    let v = json(&[
        "eval", "--target", "0,2.2", "--q-free", "2.2,-1.2", "--branch", "minus", "--at", "2:1",
        "--json",
    ]);
    assert!(v["x"][0].as_f64().unwrap().abs() < 1e-12);
    assert!((v["x"][1].as_f64().unwrap() - 2.2).abs() < 1e-12);
    assert!(v["q"][3].as_f64().unwrap() < 0.0, "minus branch");
    let p = json(&[
        "eval", "--target", "0,2.2", "--q-free", "2.2,-1.2", "--branch", "plus", "--at", "2:1",
        "--json",
    ]);
    assert!(p["q"][3].as_f64().unwrap() > 0.0, "plus branch");
    assert!(v.get("psi_f").is_none(), "no force, no ψ_F");
}

fn arm_from_toml_and_weighted_inverse() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("arm.toml");
    std::fs::write(
        &path,
        "payload = 0.5\n[[links]]\nlength = 0.8\nmass = 2\ncom = 0.3\ninertia = 0.1\nfriction = 1\n\
         [[links]]\nlength = 0.6\nmass = 1\ncom = 0.3\ninertia = 0.03\nfriction = 1\n\
         [[links]]\nlength = 0.4\nmass = 0.5\ncom = 0.2\ninertia = 0.007\nfriction = 1\n",
    )
    .unwrap();
    let p = path.to_str().unwrap();
    let v = json(&[
        "eval",
        "--arm",
        p,
        "--q",
        "0.3,0.5,-0.4",
        "--at",
        "3:0.2",
        "--weights",
        "1,1,1",
        "--json",
    ]);
    // W = I makes J_W⁺ the Moore–Penrose inverse
    assert!(close(
        v["psi"]["weighted"].as_f64().unwrap(),
        v["psi"]["pinv"].as_f64().unwrap(),
        1e-12
    ));
    assert_eq!(v["jacobian"][0].as_array().unwrap().len(), 3);
    // a bad file names file, link and field
    std::fs::write(
        &path,
        "[[links]]\nlength = 0.8\nmass = -2\ncom = 0.3\ninertia = 0.1\nfriction = 1\n",
    )
    .unwrap();
    let (code, _, err) = run(&["eval", "--arm", p, "--q", "0.3", "--at", "1:0.2"]);
    assert_ne!(code, 0);
    assert!(
        err.contains("arm.toml") && err.contains("link 1") && err.contains("mass"),
        "{err}"
    );
}

fn readable_table_without_json() {
    let (code, out, _) = run(&[
        "eval",
        "--q",
        "2.2,-1.2,1.77,-2.58",
        "--at",
        "2:1.0",
        "--force",
        "50,-86.6",
    ]);
    assert_eq!(code, 0);
    for label in ["ψ (eq. 18)", "s (eq. 31)", "F_eq", "τ_eq", "Lemma 2"] {
        assert!(out.contains(label), "{label} missing from\n{out}");
    }
}

fn bad_input_is_one_line_naming_the_argument() {
    let cases: &[(&[&str], &str)] = &[
        (&["--q", "1,2", "--at", "2:1"], "--q"),
        (&["--q", "1,2,3,nan", "--at", "2:1"], "--q"),
        (&["--q", "1,2,3,inf", "--at", "2:1"], "finite"),
        (&["--q", "1,2,3,4", "--at", "5:1"], "--at"),
        (&["--q", "1,2,3,4", "--at", "0:1"], "--at"),
        (&["--q", "1,2,3,4", "--at", "2:1.5"], "--at"),
        (&["--q", "1,2,3,4", "--at", "2:-0.1"], "--at"),
        (&["--q", "1,2,3,4", "--at", "2"], "--at"),
        (
            &["--q", "1,2,3,4", "--at", "2:1", "--force", "1"],
            "--force",
        ),
        (
            &["--q", "1,2,3,4", "--at", "2:1", "--force", "0,0"],
            "--force",
        ),
        (
            &["--q", "1,2,3,4", "--at", "2:1", "--force", "1,nan"],
            "--force",
        ),
        (
            &["--target", "5,5", "--q-free", "0,0", "--at", "2:1"],
            "--target",
        ),
        (
            &["--target", "0,2", "--q-free", "0", "--at", "2:1"],
            "--q-free",
        ),
        (&["--q", "0,0,0,0", "--at", "2:1"], "singular"),
        (&["--arm", "paper:1", "--q", "0", "--at", "1:1"], "--arm"),
        (
            &["--arm", "/no/such.toml", "--q", "0", "--at", "1:1"],
            "--arm",
        ),
        (
            &["--q", "1,2,3,4", "--at", "2:1", "--weights", "1,1,0,1"],
            "--weights",
        ),
    ];
    for (args, needle) in cases {
        let mut full = vec!["eval"];
        full.extend_from_slice(args);
        let (code, out, err) = run(&full);
        assert_eq!(code, 1, "{full:?} should fail with exit 1; stdout {out}");
        assert!(!err.contains("panicked"), "{full:?} panicked: {err}");
        assert_eq!(
            err.trim().lines().count(),
            1,
            "{full:?}: one line, got {err}"
        );
        assert!(err.contains(needle), "{full:?}: {err} should name {needle}");
        assert!(out.is_empty(), "{full:?}: nothing on stdout");
    }
}

fn a_closed_stdout_ends_eval_quietly() {
    // the reader goes away before eval prints (`forcesweep eval --json | head -c 0`): no panic, no message
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_forcesweep"))
        .args([
            "eval",
            "--q",
            "2.2,-1.2,1.77,-2.58",
            "--at",
            "2:1.0",
            "--json",
        ])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("runs the binary");
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !err.contains("panicked") && !err.contains("Broken pipe"),
        "{err}"
    );
    assert!(err.is_empty(), "nothing on stderr: {err}");
}

crate::common::tests!(
    cpu: [
        paper_q0_values_and_keys,
        target_form_solves_the_last_two_joints,
        arm_from_toml_and_weighted_inverse,
        readable_table_without_json,
        bad_input_is_one_line_naming_the_argument,
        a_closed_stdout_ends_eval_quietly,
    ],
    gpu: [
    ],
);
