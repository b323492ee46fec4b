//! Workspace capability maps (`forcesweep capability`): the sample stream is the Kronecker sequence it is
//! documented to be and reproduces; the volumes do not depend on how the samples are chunked; every voxel's
//! argmin sample, recomputed in f64 from its index, has its tip in that voxel and the stored minimum as its
//! value, and the minima are the least over the samples binned there (an independent fold over all samples);
//! the GPU kernel's volumes agree with the f64 twin's voxel by voxel; the command writes its files and repeats
//! from its `config.toml`.

// voxels and measures are indexed by position on purpose, as in the volumes
#![allow(clippy::needless_range_loop)]

use crate::common;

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

/// The f32 tolerance of a measure at q (as `forcesweep validate` states it for the sweep kernel): max(5·10⁻⁵,
/// 16·ε₃₂·κ) with κ = κ(H) for s, κ(J)² for ψ⁺ and κ(J)²κ(H) for ψ̄.
fn tolerance(spec: &CapabilitySpec, q: &[f64], m: usize) -> f64 {
    let j = spec.arm.jacobian(q);
    let sv = j.clone().svd(false, false).singular_values;
    let kj = sv.max() / sv.min();
    let ev = spec.arm.inertia(q).symmetric_eigen().eigenvalues;
    let kh = ev.max() / ev.min();
    let kappa = [kh, kj * kj, kj * kj * kh][m];
    (16.0 * 6e-8 * kappa).max(5e-5)
}

/// Tips this close to a voxel face (m) may bin either way in f32.
const NEAR: f64 = 1e-5;

/// Per voxel, the samples whose tip lies within [`NEAR`] of it (so that f32 rounding may bin them there), and the
/// number of samples within [`NEAR`] of any face.
fn near_boundary(spec: &CapabilitySpec) -> (Vec<u32>, u64) {
    let g = &spec.grid;
    let mut near = vec![0u32; g.voxels()];
    let mut total = 0;
    for i in 0..spec.samples {
        let tip = evaluate(spec, i).tip;
        let cands: Vec<Vec<usize>> = (0..3)
            .map(|a| {
                let mut c: Vec<usize> = [-NEAR, 0.0, NEAR]
                    .iter()
                    .map(|d| ((tip[a] + d - g.origin[a]) / g.size).floor() as usize)
                    .collect();
                c.dedup();
                c
            })
            .collect();
        if cands.iter().all(|c| c.len() == 1) {
            continue;
        }
        total += 1;
        for &x in &cands[0] {
            for &y in &cands[1] {
                for &z in &cands[2] {
                    near[(x * g.shape[1] + y) * g.shape[2] + z] += 1;
                }
            }
        }
    }
    (near, total)
}

fn gpu_volumes(spec: &CapabilitySpec, gpu: &forcesweep::gpu::Gpu, chunk: usize) -> Volumes {
    let mut k = forcesweep::gpu::capability::CapabilityKernel::new(gpu, spec).unwrap();
    compute(spec, &mut k, Some(chunk), false).unwrap().0
}

/// The GPU's volumes against the f64 twin's, voxel by voxel: counts differ only by samples within 10⁻⁵ m of a
/// voxel face; where the argmins agree the minima agree to the measure's f32 tolerance at that sample; where
/// they differ (near-ties in f32) the GPU's argmin is, in f64, within that tolerance of the twin's minimum; and
/// every GPU argmin, recomputed in f64, lies within 10⁻⁵ m of its voxel with the stored minimum as its value.
fn the_gpu_volumes_agree_with_the_f64_twin() {
    let gpu = common::gpu().expect("a GPU");
    let spec = job(0.05, 100_000).spec;
    let twin = twin_volumes(&spec, 8192);
    let dev = gpu_volumes(&spec, &gpu, 8192);
    let (near, near_total) = near_boundary(&spec);
    assert!(
        near_total < spec.samples / 100,
        "{near_total} samples near a face"
    );
    let mut moved = 0;
    for v in 0..spec.grid.voxels() {
        let d = (dev.count[v] as i64 - twin.count[v] as i64).unsigned_abs();
        assert!(
            d <= near[v] as u64,
            "voxel {v}: counts {} vs {}",
            dev.count[v],
            twin.count[v]
        );
        moved += d;
    }
    let (mut agree, mut differ) = (0, 0);
    for m in 0..3 {
        for v in 0..spec.grid.voxels() {
            let (a, b) = (twin.argmin[m][v], dev.argmin[m][v]);
            if a == NO_SAMPLE || b == NO_SAMPLE {
                assert!(
                    near[v] > 0 || a == b,
                    "{} voxel {v}: one engine has no value",
                    MEASURES[m]
                );
                continue;
            }
            let at_dev = evaluate(&spec, b as u64);
            let tol = tolerance(&spec, &at_dev.q, m);
            let got = dev.min[m][v] as f64;
            assert!(
                (got - at_dev.values[m]).abs() <= tol * at_dev.values[m],
                "{} voxel {v}: stored {got} vs {} at its argmin {b} (tolerance {tol:.1e})",
                MEASURES[m],
                at_dev.values[m]
            );
            let c = spec.grid.unflatten(v);
            let lo = spec.grid.corner(c);
            for ax in 0..3 {
                let (p, l) = (at_dev.tip[ax], lo[ax]);
                assert!(
                    p >= l - NEAR && p < l + spec.grid.size + NEAR,
                    "argmin {b} outside voxel {c:?}"
                );
            }
            let want = twin.min[m][v] as f64;
            if a == b {
                agree += 1;
                assert!(
                    (got - want).abs() <= tol * want,
                    "{} voxel {v}: {got} vs {want}",
                    MEASURES[m]
                );
            } else if near[v] == 0 {
                differ += 1;
                assert!(
                    at_dev.values[m] <= want * (1.0 + tol),
                    "{} voxel {v}: the GPU's argmin {b} has {} in f64, the twin's minimum is {want} (tolerance {tol:.1e})",
                    MEASURES[m],
                    at_dev.values[m]
                );
            }
        }
    }
    eprintln!(
        "{} samples: {near_total} within {NEAR} m of a face, {moved} binned elsewhere; argmins agree in {agree} \
         voxel-measures, differ (near-ties) in {differ}",
        spec.samples
    );
    assert!(differ * 20 < agree, "argmins differ in {differ} of {agree}");
}

/// The GPU's volumes are the same bits from two runs and from two chunk sizes.
fn the_gpu_stream_reproduces_across_runs_and_chunk_sizes() {
    let gpu = common::gpu().expect("a GPU");
    let spec = job(0.05, 50_000).spec;
    let a = gpu_volumes(&spec, &gpu, 4096);
    assert!(same(&a, &gpu_volumes(&spec, &gpu, 4096)));
    assert!(same(&a, &gpu_volumes(&spec, &gpu, 50_000)));
    assert!(same(&a, &gpu_volumes(&spec, &gpu, 777)));
    assert_eq!(a.count.iter().map(|&c| c as u64).sum::<u64>(), 50_000);
}

crate::common::tests!(
    cpu: [
        the_stream_is_the_kronecker_sequence,
        the_twins_volumes_do_not_depend_on_the_chunking,
        every_argmin_lies_in_its_voxel_and_attains_the_least_value_there,
        the_command_writes_its_map_and_repeats_it_byte_for_byte,
    ],
    gpu: [
        the_gpu_volumes_agree_with_the_f64_twin,
        the_gpu_stream_reproduces_across_runs_and_chunk_sizes,
    ],
);
