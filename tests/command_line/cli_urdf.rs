//! End-to-end tests of URDF arms on the command line: `eval` (the issue's done-when command, its JSON keys and
//! values against Pinocchio, the pose task, `--target`), `info --arm`, `simulate --scenario panda-hold` and a
//! config rerun, and every bad input's one-line error naming the file, the element and the value.

use crate::common;

use std::path::Path;

fn run(args: &[&str]) -> (i32, String, String) {
    common::run_cli(args)
}

fn json(args: &[&str]) -> serde_json::Value {
    let (code, out, err) = run(args);
    assert_eq!(code, 0, "stderr: {err}");
    serde_json::from_str(&out).expect("one JSON object")
}

const READY: &str = "0,-0.785398,0,-2.356194,0,1.570796,0.785398";

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * (1.0 + b.abs())
}

fn the_done_when_command_prints_the_measures() {
    let v = json(&[
        "eval",
        "--arm",
        "panda",
        "--q",
        READY,
        "--at",
        "panda_link4:0,0,0",
        "--json",
    ]);
    assert_eq!(v["task"], "position");
    let dims = |key: &str| {
        let m = v[key].as_array().unwrap();
        (m.len(), m[0].as_array().unwrap().len())
    };
    assert_eq!(dims("jacobian"), (3, 7));
    assert_eq!(dims("force_jacobian"), (3, 7));
    assert_eq!(dims("inertia"), (7, 7));
    for key in ["q", "gravity_torque"] {
        assert_eq!(v[key].as_array().unwrap().len(), 7, "{key}");
    }
    for key in ["x", "point"] {
        assert_eq!(v[key].as_array().unwrap().len(), 3, "{key}");
    }
    // Pinocchio 4.1.0 at this configuration (tests/urdf_against_pinocchio.rs says how)
    assert!(close(v["s"].as_f64().unwrap(), 0.04240459043315091));
    assert!(close(
        v["psi"]["pinv"].as_f64().unwrap(),
        0.9833378225597562
    ));
    assert!(close(
        v["psi"]["dyn"].as_f64().unwrap(),
        0.15281162831530345
    ));
    assert!(close(v["x"][0].as_f64().unwrap(), 0.30689058567481214));
    assert!(close(
        v["gravity_torque"][3].as_f64().unwrap(),
        22.021018777058607
    ));
    assert!(v.get("psi_f").is_none() && v.get("psi_rot").is_none());
}

fn a_force_adds_psi_f_f_eq_and_tau_eq_and_the_pose_task_its_rotational_blocks() {
    let base = [
        "eval",
        "--arm",
        "panda",
        "--q",
        READY,
        "--at",
        "panda_link4:0.01,0,0.02",
    ];
    let mut args = base.to_vec();
    args.extend(["--force", "0,50,-10", "--json"]);
    let v = json(&args);
    for key in ["psi_f", "f_eq", "tau_eq"] {
        assert!(
            v[key]["pinv"].is_array() || v[key]["pinv"].is_number(),
            "{key}"
        );
    }
    assert_eq!(v["f_eq"]["dyn"].as_array().unwrap().len(), 3);
    assert_eq!(v["tau_eq"]["dyn"].as_array().unwrap().len(), 7);
    assert!(
        v["psi_f"]["pinv"].as_f64().unwrap() <= v["psi"]["pinv"].as_f64().unwrap() * (1.0 + 1e-12)
    );
    let mut args = base.to_vec();
    args.extend(["--task", "pose", "--json"]);
    let p = json(&args);
    assert_eq!(p["jacobian"].as_array().unwrap().len(), 6);
    assert!(p["psi_rot"]["pinv"].as_f64().unwrap() > 0.0 && p["s_rot"].as_f64().unwrap() > 0.0);
    // s is the translational block: the position task's s
    let mut args = base.to_vec();
    args.push("--json");
    let q = json(&args);
    assert!(close(p["s"].as_f64().unwrap(), q["s"].as_f64().unwrap()));
}

fn target_solves_the_position_by_damped_least_squares_or_says_it_did_not_converge() {
    let v = json(&[
        "eval",
        "--arm",
        "panda",
        "--q",
        READY,
        "--target",
        "0.4,0.1,0.5",
        "--at",
        "panda_link4:0,0,0",
        "--json",
    ]);
    for (i, want) in [0.4, 0.1, 0.5].iter().enumerate() {
        assert!(
            (v["x"][i].as_f64().unwrap() - want).abs() < 1e-9,
            "x = {}",
            v["x"]
        );
    }
    let (code, _, err) = run(&[
        "eval",
        "--arm",
        "panda",
        "--q",
        READY,
        "--target",
        "3,0,0.5",
        "--at",
        "panda_link4:0,0,0",
    ]);
    assert_eq!(code, 1);
    assert!(
        err.contains("--target 3,0,0.5") && err.contains("did not converge"),
        "{err}"
    );
}

fn planar_evaluations_report_the_gravity_torque_too() {
    let v = json(&[
        "eval",
        "--arm",
        "paper",
        "--q",
        "2.2,-1.2,1.77,-2.58",
        "--at",
        "2:1.0",
        "--json",
    ]);
    assert_eq!(v["gravity_torque"].as_array().unwrap().len(), 4);
    assert!(v.get("task").is_none());
}

fn info_prints_the_chain() {
    let (code, out, err) = run(&["info", "--arm", "panda"]);
    assert_eq!(code, 0, "{err}");
    for needle in [
        "7 moving joints",
        "panda_link0",
        "panda_hand",
        "panda_joint4",
        "revolute",
        "limits [-3.0718, -0.0698] rad",
        "damping 0.003",
        "3.587895 kg",
        "panda_leftfinger",
        "off the chain",
    ] {
        assert!(out.contains(needle), "{needle} missing from\n{out}");
    }
}

fn simulate_panda_hold_writes_its_outputs_and_figure_and_repeats_from_its_config() {
    let tmp = tempfile::tempdir().unwrap();
    let a = tmp.path().join("a");
    let (code, _, err) = run(&[
        "simulate",
        "--scenario",
        "panda-hold",
        "--every",
        "10",
        "--cpu",
        "--out",
        a.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let csv = std::fs::read_to_string(a.join("trajectory.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    assert_eq!(header.len(), 1 + 7 + 7 + 3 + 3 + 1 + 1 + 7);
    assert!(header.contains(&"z") && header.contains(&"ez") && header.contains(&"tau7"));
    assert_eq!(
        csv.lines().count(),
        1 + 301,
        "every 10th of 3000 steps and the last state"
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(a.join("summary.json")).unwrap()).unwrap();
    let times: Vec<f64> = s["samples"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x["t"].as_f64().unwrap())
        .collect();
    assert_eq!(times, vec![0.2, 1.5, 3.0]);
    assert!(s["diverged"].is_null());
    assert_eq!(s["input"]["arm"], "panda");
    let img = image::open(a.join("fig11_run.png")).unwrap();
    assert_eq!((img.width(), img.height()), (1100, 900));
    let typed = forcesweep::store::sim::RunSummary::read_spatial(&a).unwrap();
    assert_eq!(typed.input, forcesweep::sim::SimConfig::panda_hold());
    let b = tmp.path().join("b");
    let cfg = a.join("config.toml");
    let (code, _, err) = run(&[
        "simulate",
        "--config",
        cfg.to_str().unwrap(),
        "--every",
        "10",
        "--no-png",
        "--out",
        b.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(
        std::fs::read_to_string(b.join("trajectory.csv")).unwrap(),
        csv
    );
}

/// A small URDF to break in the bad-input cases: base → (revolute) l1 → (revolute) l2 → (fixed) tool, and an
/// off-chain link.
const GOOD: &str = r#"<?xml version="1.0"?>
<robot name="small">
  <link name="base"/>
  <link name="l1">
    <inertial><origin xyz="0 0 0.1" rpy="0 0 0"/><mass value="1.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
  </link>
  <link name="l2">
    <inertial><origin xyz="0.1 0 0" rpy="0 0 0"/><mass value="0.5"/>
      <inertia ixx="0.002" ixy="0" ixz="0" iyy="0.004" iyz="0" izz="0.004"/></inertial>
  </link>
  <link name="l3">
    <inertial><origin xyz="0.1 0 0" rpy="0 0 0"/><mass value="0.5"/>
      <inertia ixx="0.002" ixy="0" ixz="0" iyy="0.004" iyz="0" izz="0.004"/></inertial>
  </link>
  <link name="tool"/>
  <link name="camera"/>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="l1"/><origin xyz="0 0 0.2" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="2"/>
  </joint>
  <joint name="j2" type="revolute">
    <parent link="l1"/><child link="l2"/><origin xyz="0 0 0.3" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="10" velocity="2"/>
  </joint>
  <joint name="j3" type="revolute">
    <parent link="l2"/><child link="l3"/><origin xyz="0.25 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="10" velocity="2"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <parent link="l3"/><child link="tool"/><origin xyz="0.2 0 0" rpy="0 0 0"/>
  </joint>
  <joint name="camera_joint" type="fixed">
    <parent link="l1"/><child link="camera"/><origin xyz="0.05 0 0.1" rpy="0 0 0"/>
  </joint>
</robot>
"#;

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_string()
}

/// eval on a URDF file with these extra flags: exit 1, one line on stderr containing every needle.
fn refused(file: &str, extra: &[&str], needles: &[&str]) {
    let mut args = vec!["eval", "--arm", file];
    let has = |f: &str| extra.contains(&f);
    if !has("--q") {
        args.extend(["--q", "0.1,0.2,0.3"]);
    }
    if !has("--at") {
        args.extend(["--at", "l2:0.1,0,0"]);
    }
    if !has("--tip") {
        args.extend(["--tip", "tool"]);
    }
    args.extend_from_slice(extra);
    let (code, out, err) = run(&args);
    assert_eq!(code, 1, "{args:?} should fail with exit 1; stdout {out}");
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    assert_eq!(
        err.trim().lines().count(),
        1,
        "{args:?}: one line, got {err}"
    );
    for n in needles {
        assert!(err.contains(n), "{args:?}: {err} should name {n}");
    }
    assert!(out.is_empty());
}

fn bad_urdf_input_is_one_line_naming_the_file_the_element_and_the_value() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    let good = write(d, "good.urdf", GOOD);
    let (code, _, err) = run(&[
        "eval",
        "--arm",
        &good,
        "--tip",
        "tool",
        "--q",
        "0.1,0.2,0.3",
        "--at",
        "l2:0.1,0,0",
    ]);
    assert_eq!(code, 0, "the good file loads: {err}");
    let bad = |name: &str, from: &str, to: &str| {
        assert!(GOOD.contains(from), "{from}");
        write(d, name, &GOOD.replacen(from, to, 1))
    };
    refused(
        "/no/such/arm.urdf",
        &[],
        &["--arm /no/such/arm.urdf", "cannot read"],
    );
    refused(
        &write(d, "broken.urdf", &GOOD[..GOOD.len() / 2]),
        &[],
        &["broken.urdf", "not a readable URDF"],
    );
    refused(
        &good,
        &["--tip", "gripper"],
        &["--tip gripper", "no such link", "good.urdf"],
    );
    refused(
        &good,
        &["--at", "l9:0,0,0"],
        &["--at l9:0,0,0", "no link \"l9\""],
    );
    refused(
        &good,
        &["--at", "base:0,0,0"],
        &["--at base:0,0,0", "fixed to the world"],
    );
    refused(
        &good,
        &["--at", "l2:0,nan,0"],
        &["--at l2:0,nan,0", "finite"],
    );
    refused(&good, &["--at", "l2:0,0"], &["--at l2:0,0", "expected 3"]);
    refused(&good, &["--q", "0.1,0.2"], &["--q 0.1,0.2", "expected 3"]);
    refused(&good, &["--q", "0.1,inf,0.2"], &["--q", "finite"]);
    refused(&good, &["--force", "1,2"], &["--force 1,2", "expected 3"]);
    refused(&good, &["--force", "0,0,0"], &["--force 0,0,0", "non-zero"]);
    let two_roots = bad("roots.urdf", "<link name=\"camera\"/>", "<link name=\"camera\"/><link name=\"island\"/><link name=\"stray\"/><joint name=\"jx\" type=\"fixed\"><parent link=\"island\"/><child link=\"stray\"/></joint>");
    refused(
        &two_roots,
        &["--tip", "stray"],
        &["--tip stray", "not reachable from the root link base"],
    );
    let floating = bad(
        "floating.urdf",
        "<joint name=\"j2\" type=\"revolute\">",
        "<joint name=\"j2\" type=\"floating\">",
    );
    refused(
        &floating,
        &[],
        &["floating.urdf", "joint j2", "type=\"floating\""],
    );
    let planar = bad(
        "planar.urdf",
        "<joint name=\"j2\" type=\"revolute\">",
        "<joint name=\"j2\" type=\"planar\">",
    );
    refused(
        &planar,
        &[],
        &["planar.urdf", "joint j2", "type=\"planar\""],
    );
    let mimic = bad(
        "mimic.urdf",
        "<axis xyz=\"0 1 0\"/>",
        "<axis xyz=\"0 1 0\"/><mimic joint=\"j1\"/>",
    );
    refused(&mimic, &[], &["mimic.urdf", "joint j2", "mimics joint j1"]);
    let negative = bad(
        "negative.urdf",
        "<mass value=\"0.5\"/>",
        "<mass value=\"-0.5\"/>",
    );
    refused(
        &negative,
        &[],
        &["negative.urdf", "link l2", "mass value=\"-0.5\""],
    );
    let nan = bad("nan.urdf", "<mass value=\"0.5\"/>", "<mass value=\"nan\"/>");
    refused(&nan, &[], &["nan.urdf", "link l2", "mass value=\"NaN\""]);
    let tensor = bad(
        "tensor.urdf",
        "ixx=\"0.002\" ixy=\"0\"",
        "ixx=\"0.002\" ixy=\"0.05\"",
    );
    refused(
        &tensor,
        &[],
        &["tensor.urdf", "link l2", "ixy=\"0.05\"", "not positive"],
    );
    let axis = bad(
        "axis.urdf",
        "<axis xyz=\"0 0 1\"/>",
        "<axis xyz=\"0 0 0\"/>",
    );
    refused(&axis, &[], &["axis.urdf", "joint j1", "axis"]);
    // a mimic joint off the chain is held at 0 like every other joint there
    let off = bad(
        "off.urdf",
        "<joint name=\"camera_joint\" type=\"fixed\">",
        "<joint name=\"camera_joint\" type=\"revolute\"><mimic joint=\"j1\"/><axis xyz=\"0 0 1\"/>",
    );
    let (code, _, err) = run(&[
        "eval",
        "--arm",
        &off,
        "--tip",
        "tool",
        "--q",
        "0.1,0.2,0.3",
        "--at",
        "camera:0,0,0",
    ]);
    assert_eq!(code, 0, "{err}");
}

/// A Monte Carlo study of a URDF arm refuses a planar arm's keys (naming them) in one line; `sweep` takes one (the
/// self-motion manifold, `tests/manifold_sweeps.rs`) and refuses a planar arm's target and force point for it,
/// naming the flag.
fn a_urdf_study_refuses_planar_keys_and_sweep_reads_its_inputs_as_spatial() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("x");
    let out = out.to_str().unwrap();
    for (text, says) in [
        (
            "arm = \"panda\"\n[initial]\nq_free = [0.1]\nbranch = \"plus\"\n",
            "initial.q_free: for planar arms",
        ),
        (
            "arm = \"panda\"\ntrajectory = { kind = \"hold\", point = [0.5, 0.0] }\n",
            "trajectory: 2-D points, but the arm is spatial",
        ),
        (
            "arm = \"panda\"\noptimise = []\n",
            "optimise: a URDF arm's study names the points of S",
        ),
    ] {
        let study = write(tmp.path(), "study.toml", text);
        let (code, _, err) = run(&["montecarlo", "--config", &study, "--out", out]);
        assert_eq!(code, 1, "{err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert!(err.contains(says), "{text}: {err}");
    }
    for (args, says) in [
        (
            vec![
                "sweep", "--arm", "panda", "--target", "0,2", "--at", "2:1", "--out", out,
            ],
            "--target 0,2: expected 3 values, got 2",
        ),
        (
            vec![
                "sweep",
                "--arm",
                "robots/panda.urdf",
                "--tip",
                "panda_hand",
                "--target",
                "0.4,0.1,0.5",
                "--at",
                "2:1",
                "--out",
                out,
            ],
            "--at 2:1: no link \"2\" in panda",
        ),
    ] {
        let (code, _, err) = run(&args);
        assert_eq!(code, 1, "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
        assert!(!std::path::Path::new(out).exists());
    }
}

crate::common::tests!(
    cpu: [
        the_done_when_command_prints_the_measures,
        a_force_adds_psi_f_f_eq_and_tau_eq_and_the_pose_task_its_rotational_blocks,
        target_solves_the_position_by_damped_least_squares_or_says_it_did_not_converge,
        planar_evaluations_report_the_gravity_torque_too,
        info_prints_the_chain,
        simulate_panda_hold_writes_its_outputs_and_figure_and_repeats_from_its_config,
        bad_urdf_input_is_one_line_naming_the_file_the_element_and_the_value,
        a_urdf_study_refuses_planar_keys_and_sweep_reads_its_inputs_as_spatial,
    ],
    gpu: [
    ],
);
