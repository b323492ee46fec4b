//! End-to-end tests of `forcesweep sweep`: the files it writes, their agreement between the GPU and the f64
//! path, configs, reproducibility, and bad input.

use crate::common;

use std::path::Path;

fn run(args: &[&str]) -> (i32, String, String) {
    common::run_cli(args)
}

fn ok(args: &[&str]) {
    let (code, _, err) = run(args);
    assert_eq!(code, 0, "{args:?}: {err}");
}

fn npy<T: npyz::Deserialize>(path: &Path) -> (Vec<u64>, Vec<T>) {
    let f = npyz::NpyFile::new(std::fs::File::open(path).unwrap()).unwrap();
    let shape = f.shape().to_vec();
    (shape, f.into_vec().unwrap())
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

const PAPER: &[&str] = &[
    "sweep", "--arm", "paper", "--target", "0,2.2", "--at", "2:1.0", "--grid", "40",
];

fn writes_fields_numpy_reads_with_nan_exactly_outside_the_redundant_space() {
    let gpu_present = common::gpu().is_some();
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("s");
    let mut args = PAPER.to_vec();
    let d = dir.to_str().unwrap();
    args.extend(["--out", d]);
    if !gpu_present {
        args.push("--cpu");
    }
    ok(&args);
    for b in ["plus", "minus"] {
        let (shape, valid) = npy::<u8>(&dir.join(format!("{b}_valid.npy")));
        assert_eq!(shape, vec![40, 40]);
        let inside = valid.iter().filter(|&&v| v == 1).count();
        assert!(inside > 100 && inside < 1600, "{b}: {inside} cells in 𝒜");
        for m in ["psi_pinv", "psi_dyn", "psi_f_pinv", "psi_f_dyn", "s"] {
            let (shape, v) = npy::<f32>(&dir.join(format!("{b}_{m}_p0.npy")));
            assert_eq!(shape, vec![40, 40]);
            for (i, x) in v.iter().enumerate() {
                assert_eq!(
                    x.is_nan(),
                    valid[i] == 0,
                    "{b}_{m}[{i}] = {x}, valid {}",
                    valid[i]
                );
            }
        }
        let (qshape, q) = npy::<f32>(&dir.join(format!("{b}_q.npy")));
        assert_eq!(qshape, vec![40, 40, 4]);
        // the free joints follow linspace(−π, π, 40) with indexing ij: q1 varies along axis 0
        let pi = std::f32::consts::PI;
        let cell = valid.iter().position(|&v| v == 1).unwrap();
        let (i, j) = (cell / 40, cell % 40);
        let step = 2.0 * pi / 39.0;
        assert!((q[cell * 4] - (-pi + i as f32 * step)).abs() < 1e-5);
        assert!((q[cell * 4 + 1] - (-pi + j as f32 * step)).abs() < 1e-5);
    }
    let s = summary(&dir);
    let r = &s["results"][0];
    assert_eq!(r["link"], 2);
    for b in ["plus", "minus"] {
        for m in ["psi_pinv", "psi_dyn", "psi_f_pinv", "psi_f_dyn", "s"] {
            let st = &r[b][m];
            for key in [
                "min",
                "argmin",
                "q_at_min",
                "max",
                "valid_cells",
                "cells_within_1_2_min",
            ] {
                assert!(!st[key].is_null(), "{b} {m} {key}");
            }
            // the minimum stored in the field sits at argmin
            let (_, v) = npy::<f32>(&dir.join(format!("{b}_{m}_p0.npy")));
            let am = st["argmin"].as_array().unwrap();
            let idx = am[0].as_u64().unwrap() as usize * 40 + am[1].as_u64().unwrap() as usize;
            assert_eq!(v[idx] as f64, st["min"].as_f64().unwrap());
            let finite_min = v
                .iter()
                .filter(|x| x.is_finite())
                .fold(f32::INFINITY, |a, &b| a.min(b));
            assert_eq!(finite_min as f64, st["min"].as_f64().unwrap());
        }
    }
    assert!(dir.join("config.toml").exists() && dir.join("arm.toml").exists());
    // no temporary directory left beside the output
    let leftovers: Vec<_> = std::fs::read_dir(tmp.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(leftovers.len(), 1, "{leftovers:?}");
}

fn gpu_and_cpu_paths_agree_and_reruns_from_config_are_identical() {
    let gpu_present = common::gpu().is_some();
    let tmp = tempfile::tempdir().unwrap();
    let a = tmp.path().join("a");
    let c = tmp.path().join("c");
    let mut args = PAPER.to_vec();
    args.extend(["--out", a.to_str().unwrap(), "--fields", "none"]);
    if !gpu_present {
        args.push("--cpu");
    }
    ok(&args);
    let mut args = PAPER.to_vec();
    args.extend(["--out", c.to_str().unwrap(), "--fields", "none", "--cpu"]);
    ok(&args);
    let (sa, sc) = (summary(&a), summary(&c));
    for b in ["plus", "minus"] {
        for m in ["psi_pinv", "psi_dyn", "s"] {
            let (x, y) = (&sa["results"][0][b][m], &sc["results"][0][b][m]);
            assert_eq!(x["argmin"], y["argmin"], "{b} {m}");
            let (u, v) = (x["min"].as_f64().unwrap(), y["min"].as_f64().unwrap());
            assert!((u - v).abs() < 1e-4 * v, "{b} {m}: {u} vs {v}");
        }
    }
    // the recorded config reproduces the run
    let again = tmp.path().join("again");
    let cfg = a.join("config.toml");
    let mut args = vec![
        "sweep",
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        again.to_str().unwrap(),
    ];
    if !gpu_present {
        args.push("--cpu");
    }
    ok(&args);
    assert_eq!(summary(&again)["results"], sa["results"]);
    assert_eq!(summary(&again)["input"], sa["input"]);
}

fn higher_dimensional_grids_and_body_sweeps() {
    let gpu_present = common::gpu().is_some();
    let tmp = tempfile::tempdir().unwrap();
    let d6 = tmp.path().join("six");
    let mut args = vec![
        "sweep", "--arm", "paper:6", "--target", "1.0,3.0", "--at", "3:0.5", "--grid", "8,7,6,5",
    ];
    args.extend(["--out", d6.to_str().unwrap()]);
    if !gpu_present {
        args.push("--cpu");
    }
    ok(&args);
    let (shape, _) = npy::<f32>(&d6.join("minus_s_p0.npy"));
    assert_eq!(shape, vec![8, 7, 6, 5]);
    let (qshape, _) = npy::<f32>(&d6.join("plus_q.npy"));
    assert_eq!(qshape, vec![8, 7, 6, 5, 6]);
    let body = tmp.path().join("body");
    let mut args = PAPER.to_vec();
    args.extend(["--body", "3", "--out", body.to_str().unwrap()]);
    if !gpu_present {
        args.push("--cpu");
    }
    ok(&args);
    let s = summary(&body);
    // --at 2:1.0 plus 3 points on each of 4 links; no field files by default
    assert_eq!(s["results"].as_array().unwrap().len(), 13);
    assert!(!body.join("plus_s_p0.npy").exists());
    let last = &s["results"][12];
    assert_eq!(last["link"], 4);
    assert_eq!(last["dist"], 1.0);
    for key in ["min", "max", "mean", "argmin"] {
        assert!(!last["minus"]["s"][key].is_null(), "{key}");
    }
}

fn bad_sweep_input_is_one_line_naming_the_argument() {
    let tmp = tempfile::tempdir().unwrap();
    let existing = tmp.path().join("exists");
    std::fs::create_dir(&existing).unwrap();
    let cfg = tmp.path().join("bad.toml");
    std::fs::write(&cfg, "target = [0, 2.2]\ncolour = 3\n").unwrap();
    let base = ["sweep", "--cpu", "--at", "2:1"];
    let cases: &[(&[&str], &str)] = &[
        (&["--grid", "8"], "--target"),
        (&["--target", "0,2.2", "--grid", "0"], "--grid"),
        (&["--target", "0,2.2", "--grid", "4,4,4"], "--grid"),
        (&["--target", "0,2.2", "--grid", "2.5"], "--grid"),
        (&["--target", "0,2.2", "--range", "1,0"], "--range"),
        (&["--target", "0,nan"], "--target"),
        (&["--target", "0,2.2", "--force-dir", "0,0"], "--force-dir"),
        (&["--target", "0,2.2", "--fields", "psi,s"], "--fields"),
        (
            &[
                "--target",
                "0,2.2",
                "--grid",
                "4",
                "--out",
                existing.to_str().unwrap(),
            ],
            "--overwrite",
        ),
        (&["--config", cfg.to_str().unwrap()], "colour"),
        (&["--arm", "paper:2", "--target", "0,1"], "--arm"),
    ];
    for (args, needle) in cases {
        let mut full = base.to_vec();
        full.extend_from_slice(args);
        let (code, _, err) = run(&full);
        assert_eq!(code, 1, "{full:?}: {err}");
        assert!(!err.contains("panicked"), "{full:?}: {err}");
        assert!(err.contains(needle), "{full:?}: {err} should name {needle}");
    }
    assert!(
        std::fs::read_dir(&existing).unwrap().next().is_none(),
        "existing directory untouched"
    );
    // a value a flag's own parser refuses is named once, as the library's input error words it
    let (_, _, err) = run(&[
        "sweep", "--cpu", "--at", "2:1", "--target", "0,2.2", "--grid", "2.5",
    ]);
    assert_eq!(
        err,
        "error: --grid 2.5: 2.5 is not a whole number of cells ≥ 1\n"
    );
}

crate::common::tests!(
    cpu: [
        writes_fields_numpy_reads_with_nan_exactly_outside_the_redundant_space,
        gpu_and_cpu_paths_agree_and_reruns_from_config_are_identical,
        higher_dimensional_grids_and_body_sweeps,
        bad_sweep_input_is_one_line_naming_the_argument,
    ],
    gpu: [
    ],
);
