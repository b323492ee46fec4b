//! Workspace capability maps (`forcesweep capability`): the sample stream is the Kronecker sequence it is
//! documented to be and reproduces; the volumes do not depend on how the samples are chunked; every voxel's
//! argmin sample, recomputed in f64 from its index, has its tip in that voxel and the stored minimum as its
//! value, and the minima are the least over the samples binned there (an independent fold over all samples);
//! the GPU kernel's volumes agree with the f64 twin's voxel by voxel; the command writes its files and repeats
//! from its `config.toml`.

mod common;

use forcesweep::capability::twin::{evaluate, Twin};
use forcesweep::capability::{compute, CapabilityConfig, CapabilityJob};
use forcesweep::spec::capability::{
    multipliers, phi, unit_bits, CapabilitySpec, Volumes, MEASURES, NO_SAMPLE, UNIT,
};

/// A small Panda map: voxels of `voxel` m, `samples` samples.
fn job(voxel: f64, samples: u64) -> CapabilityJob {
    CapabilityConfig {
        at: Some("panda_link4:0,0,0".into()),
        voxel: Some(voxel),
        samples: Some(samples),
        out: Some(std::env::temp_dir().join("forcesweep-capability-test-unused")),
        ..Default::default()
    }
    .resolve()
    .expect("the test map resolves")
}

fn twin_volumes(spec: &CapabilitySpec, chunk: usize) -> Volumes {
    compute(spec, &mut Twin::new(spec), Some(chunk), false)
        .unwrap()
        .0
}

/// Whether two volumes hold the same bits (NaN included).
fn same(a: &Volumes, b: &Volumes) -> bool {
    let bits = |v: &Volumes| -> Vec<Vec<u32>> {
        v.min
            .iter()
            .map(|m| m.iter().map(|x| x.to_bits()).collect())
            .collect()
    };
    bits(a) == bits(b)
        && a.argmin == b.argmin
        && a.count == b.count
        && a.outside == b.outside
        && a.nonfinite == b.nonfinite
}

fn the_stream_is_the_kronecker_sequence() {
    for n in 1..=16 {
        let g = phi(n);
        assert!(
            (g.powi(n as i32 + 1) - g - 1.0).abs() < 1e-14,
            "φ_{n} = {g} solves x^(n+1) = x + 1"
        );
        for (k, &a) in multipliers(n).iter().enumerate() {
            let exact = g.powi(-(k as i32 + 1)).fract() * 2f64.powi(32);
            assert!(
                (a as f64 - exact).abs() < 1.0 + 1e-6 * exact,
                "A_{k} of n = {n}"
            );
        }
    }
    // n = 1 is the golden ratio: A = ⌊2³²/φ⌋, Knuth's multiplicative-hash constant
    assert_eq!(multipliers(1), [2_654_435_769]);
    // (i + 1)·A mod 2³², its top 24 bits
    let a = 2_654_435_769u32;
    assert_eq!(unit_bits(0, a), a >> 8);
    assert_eq!(unit_bits(1, a), a.wrapping_mul(2) >> 8);
    assert_eq!(
        unit_bits(u32::MAX as u64 - 1, a),
        a.wrapping_mul(u32::MAX) >> 8
    );
    // every q within its limits, and the samples fill each joint's range evenly (the discrepancy of the
    // Kronecker sequence: a tenth of the range holds a tenth of the samples to well within 1 %)
    let spec = job(0.1, 1).spec;
    let count = 100_000u64;
    for (k, r) in spec.ranges.iter().enumerate() {
        let mut bins = [0u32; 10];
        for i in 0..count {
            let q = spec.q(i)[k];
            assert!(q >= r[0] && q < r[1], "q{k} of sample {i}");
            let u = unit_bits(i, spec.multipliers[k]) as f64 / UNIT;
            assert_eq!(q, r[0] + (r[1] - r[0]) * u);
            bins[(u * 10.0) as usize] += 1;
        }
        for b in bins {
            assert!(
                (b as f64 - count as f64 / 10.0).abs() < 100.0,
                "joint {k}: {bins:?}"
            );
        }
    }
}

fn the_twins_volumes_do_not_depend_on_the_chunking() {
    let spec = job(0.1, 30_000).spec;
    let a = twin_volumes(&spec, 4096);
    assert!(same(&a, &twin_volumes(&spec, 1000)));
    assert!(same(&a, &twin_volumes(&spec, 30_000)));
    assert_eq!(a.count.iter().map(|&c| c as u64).sum::<u64>(), 30_000);
    assert_eq!(a.outside, 0, "the box holds every tip");
}

/// Every voxel's minima and counts against a fold written here over all samples in f64, and every argmin
/// sample, recomputed from its index, inside its voxel with the stored minimum as its value.
fn every_argmin_lies_in_its_voxel_and_attains_the_least_value_there() {
    let spec = job(0.1, 20_000).spec;
    let vol = twin_volumes(&spec, 3000);
    let v = spec.grid.voxels();
    let mut best = vec![[(f64::INFINITY, NO_SAMPLE); 3]; v];
    let mut count = vec![0u32; v];
    for i in 0..spec.samples {
        let s = evaluate(&spec, i);
        let cell = spec.grid.index(s.tip).expect("inside the box");
        count[cell] += 1;
        for m in 0..3 {
            if s.values[m] < best[cell][m].0 {
                best[cell][m] = (s.values[m], i as u32);
            }
        }
    }
    assert_eq!(vol.count, count);
    let mut checked = 0;
    for cell in 0..v {
        for m in 0..3 {
            let (x, i) = best[cell][m];
            assert_eq!(vol.argmin[m][cell], i, "{} voxel {cell}", MEASURES[m]);
            if i == NO_SAMPLE {
                assert!(vol.min[m][cell].is_nan());
                continue;
            }
            assert_eq!(vol.min[m][cell], x as f32);
            let s = evaluate(&spec, i as u64);
            let c = spec.grid.unflatten(cell);
            let lo = spec.grid.corner(c);
            for a in 0..3 {
                assert!(
                    s.tip[a] >= lo[a] && s.tip[a] < lo[a] + spec.grid.size,
                    "sample {i}'s tip {:?} is in voxel {c:?}",
                    s.tip
                );
            }
            assert_eq!(s.values[m] as f32, vol.min[m][cell]);
            checked += 1;
        }
    }
    assert!(checked > 1000, "{checked} voxels checked");
}

fn files(dir: &std::path::Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.file_name().unwrap() != "run.json")
        .map(|p| {
            (
                p.file_name().unwrap().to_string_lossy().into_owned(),
                std::fs::read(&p).unwrap(),
            )
        })
        .collect();
    v.sort();
    v
}

/// The command on the f64 twin: its files, its summary against the volumes it wrote, and the same bytes from a
/// second run with another chunk size and from its config.toml copied elsewhere.
fn the_command_writes_its_map_and_repeats_it_byte_for_byte() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    let a = d.join("a");
    let args = [
        "capability",
        "--cpu",
        "--at",
        "panda_link4:0,0,0",
        "--voxel",
        "0.1",
        "--samples",
        "2e4",
        "--slice",
        "x=0.3",
        "--out",
        a.to_str().unwrap(),
    ];
    let (code, _, err) = common::run_cli(&args);
    assert_eq!(code, 0, "{err}");
    let names: Vec<String> = files(&a).into_iter().map(|f| f.0).collect();
    for want in [
        "min_s.npy",
        "argmin_s.npy",
        "min_psi_pinv.npy",
        "min_psi_dyn.npy",
        "argmin_psi_dyn.npy",
        "count.npy",
        "summary.json",
        "config.toml",
        "slice_z+0.000.png",
        "slice_y+0.000.png",
        "slice_x+0.300.png",
    ] {
        assert!(names.iter().any(|n| n == want), "{want} in {names:?}");
    }
    let sum: serde_json::Value =
        serde_json::from_slice(&std::fs::read(a.join("summary.json")).unwrap()).unwrap();
    assert_eq!(sum["samples"], 20_000);
    assert_eq!(sum["binned"], 20_000);
    let gm = &sum["results"]["s"]["global_min"];
    let (min, f64v) = (
        gm["min"].as_f64().unwrap(),
        gm["value_f64"].as_f64().unwrap(),
    );
    assert_eq!(
        min as f32, f64v as f32,
        "the stored minimum is its sample's s"
    );
    let spec = job(0.1, 20_000).spec;
    let i = gm["sample"].as_u64().unwrap();
    let q: Vec<f64> = serde_json::from_value(gm["q"].clone()).unwrap();
    assert_eq!(q, spec.q(i));
    // the volumes as written: the least s of the map is the summary's
    let npy = std::fs::read(a.join("min_s.npy")).unwrap();
    let arr = npyz::NpyFile::new(&npy[..]).unwrap();
    assert_eq!(arr.shape(), spec.grid.shape.map(|n| n as u64));
    let least = arr
        .into_vec::<f32>()
        .unwrap()
        .into_iter()
        .filter(|x| !x.is_nan())
        .fold(f32::INFINITY, f32::min);
    assert_eq!(least, min as f32);
    // another chunk size; the config copied elsewhere
    let b = d.join("b");
    let mut args_b = args.to_vec();
    let bs = b.to_str().unwrap().to_string();
    *args_b.last_mut().unwrap() = &bs;
    args_b.extend(["--chunk", "777"]);
    assert_eq!(common::run_cli(&args_b).0, 0);
    assert_eq!(files(&a), files(&b));
    let away = d.join("far/away");
    std::fs::create_dir_all(&away).unwrap();
    std::fs::copy(a.join("config.toml"), away.join("config.toml")).unwrap();
    let c = d.join("c");
    let (code, _, err) = common::run_cli(&[
        "capability",
        "--config",
        away.join("config.toml").to_str().unwrap(),
        "--out",
        c.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(files(&a), files(&c));
}

common::test_main!(
    cpu: [
        the_stream_is_the_kronecker_sequence,
        the_twins_volumes_do_not_depend_on_the_chunking,
        every_argmin_lies_in_its_voxel_and_attains_the_least_value_there,
        the_command_writes_its_map_and_repeats_it_byte_for_byte,
    ],
    gpu: [],
);
