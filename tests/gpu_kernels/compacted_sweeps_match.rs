//! A sweep that evaluates only the cells of 𝒜 (shaders/compact.wgsl: a membership pass, a prefix sum, a scatter
//! of the valid cells and the measures on them alone) gives the same bytes as the kernel that evaluates every
//! cell (`main`, the path before compaction): `summary.json`'s results and every field, for the paper case, the
//! README's sweep examples, two force points and a grid with about 1 % of its cells in 𝒜, at chunk sizes from the
//! whole grid down to a few hundred cells (chunks with no valid cell among them), with and without field files,
//! with the reductions on the device and on the host; and the compacted columns scattered back on the host (a
//! caller reading the fields of a sweep without field files) are the fields themselves.

use crate::common;

use common::sweeps::{job, readme_cases, HostReduced};

use forcesweep::gpu::sweep::SweepKernel;
use forcesweep::gpu::Gpu;
use forcesweep::spec::ChunkEngine;
use forcesweep::sweep::{
    collect_field, results_json, run, FieldSelection, MemoryFields, SweepJob, SweepSpec,
};

/// The README's sweeps (`common::sweeps::readme_cases`) and the paper arm reaching for (0, 3.9), where 1.1 % of
/// the cells lie in 𝒜.
fn cases() -> Vec<(&'static str, SweepJob)> {
    let mut c = readme_cases();
    c.push((
        "1 % valid, 512²",
        job("paper", [0.0, 3.9], &["2:1.0"], None, 512),
    ));
    c
}

/// The sweep's results as `summary.json` holds them, and the bits of every field (with fields).
fn sweep(spec: &SweepSpec, engine: &mut dyn ChunkEngine, fields: bool) -> (String, Vec<u32>) {
    let mut mem = MemoryFields::new(spec, &FieldSelection::All);
    let r = if fields {
        run(spec, engine, &mut [&mut mem], false).unwrap()
    } else {
        run(spec, engine, &mut [], false).unwrap()
    };
    let mut bits: Vec<u32> = mem.valid.iter().flatten().map(|&v| v as u32).collect();
    bits.extend(mem.q.iter().flatten().map(|v| v.to_bits()));
    for (_, values) in &mem.measures {
        bits.extend(values.iter().map(|v| v.to_bits()));
    }
    let json = serde_json::to_string_pretty(&results_json(spec, &r)).unwrap();
    (json, bits)
}

/// The kernel with compaction on or off, in chunks of at most `chunk` cells, reducing on the device or not.
fn kernel<'g>(
    gpu: &'g Gpu,
    spec: &SweepSpec,
    (aux, chunk): (bool, usize),
    (compact, device): (bool, bool),
) -> SweepKernel<'g> {
    let mut k = SweepKernel::new(gpu, spec, aux).unwrap();
    k.limit_chunk(chunk);
    k.compaction(compact);
    k.device_reductions(device);
    k
}

fn compacted_sweeps_are_the_same_bytes_for_any_chunk_size() {
    let Some(gpu) = common::gpu() else { return };
    for (name, job) in cases() {
        let spec = &job.spec;
        let cells = spec.cells();
        let full = SweepKernel::new(&gpu, spec, true).unwrap().max_chunk();
        // today's path: every cell evaluated, the host reducing the whole grid in one chunk
        let (want, want_fields) = sweep(
            spec,
            &mut HostReduced(kernel(&gpu, spec, (true, full), (false, false))),
            true,
        );
        assert!(
            want_fields.len() >= 11 * cells,
            "{name}: fields were collected"
        );
        let small = if cells <= 1 << 18 { 777 } else { 65536 + 13 };
        let mut sizes = vec![full, cells.div_ceil(2) + 1, cells.div_ceil(3) + 64, small];
        sizes.retain(|&s| s <= full);
        assert!(sizes.len() >= 4, "{name}: chunk sizes {sizes:?}");
        for &chunk in &sizes {
            // no field files: the measures stay compacted and are reduced on the device
            let (got, _) = sweep(
                spec,
                &mut kernel(&gpu, spec, (false, chunk), (true, false)),
                false,
            );
            assert!(got == want, "{name}: compacted, chunks of {chunk}");
            // field files: every field scattered to its cell by the kernel, reduced on the device and on the
            // host
            for device in [true, false] {
                let (got, fields) = sweep(
                    spec,
                    &mut kernel(&gpu, spec, (true, chunk), (true, device)),
                    true,
                );
                assert!(
                    got == want,
                    "{name}: with fields, chunks of {chunk}, device reductions {device}"
                );
                assert!(
                    fields == want_fields,
                    "{name}: fields in chunks of {chunk} (device reductions {device})"
                );
            }
        }
        // compacted columns scattered back on the host and reduced there
        for &chunk in &[full, small] {
            let mut k = HostReduced(kernel(&gpu, spec, (false, chunk), (true, false)));
            let (got, _) = sweep(spec, &mut k, false);
            assert!(
                got == want,
                "{name}: scattered on the host, chunks of {chunk}"
            );
        }
    }
}

/// The sparse case is sparse and the dense one is not: the grids above test what they say.
fn the_sparse_grid_has_one_percent_of_its_cells_in_a() {
    let Some(gpu) = common::gpu() else { return };
    for (name, lo, hi) in [("1 % valid, 512²", 0.005, 0.02), ("paper 512²", 0.25, 0.4)] {
        let job = cases().into_iter().find(|c| c.0 == name).unwrap().1;
        let spec = &job.spec;
        let mut k = kernel(&gpu, spec, (false, spec.cells()), (true, false));
        let r = run(spec, &mut k, &mut [], false).unwrap();
        let share = r.stat(0, 0, 0).valid as f64 / spec.cells() as f64;
        assert!(
            share > lo && share < hi,
            "{name}: {share} of the cells in 𝒜"
        );
    }
}

/// A field read from a sweep without field files (compacted on the device, scattered to its cells on the
/// host) is, bit for bit, the field of the kernel that evaluates every cell, NaN outside 𝒜 included.
fn fields_read_from_a_compacted_sweep_are_the_fields() {
    let Some(gpu) = common::gpu() else { return };
    for (name, job) in cases() {
        let spec = &job.spec;
        for chunk in [spec.cells(), 1000] {
            let mut every = kernel(&gpu, spec, (false, chunk), (false, false));
            let mut compacted = kernel(&gpu, spec, (false, chunk), (true, false));
            for (b, m) in [(0, 0), (1, 4), (1, 3)] {
                let want = collect_field(spec, &mut every, b, 0, m).unwrap();
                let got = collect_field(spec, &mut compacted, b, 0, m).unwrap();
                let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert!(
                    bits(&got) == bits(&want),
                    "{name}: field ({b}, {m}) in chunks of {chunk}"
                );
                assert!(want.iter().any(|v| v.is_nan()) && want.iter().any(|v| v.is_finite()));
            }
        }
    }
}

/// `bench sweep --target` beyond the arm's reach is refused, naming the target, instead of timing an empty 𝒜;
/// the 1 % target is timed and says so.
fn the_benchmark_refuses_an_empty_redundant_space() {
    use forcesweep::bench::sweep::SweepBench;
    let Some(gpu) = common::gpu() else { return };
    let bench = |target| SweepBench {
        grid: 64,
        cpu_grid: 16,
        no_cpu: true,
        repeat: 1,
        target,
        compaction: true,
    };
    let err = bench([0.0, 9.0]).run(Some(&gpu)).unwrap_err();
    let e = err
        .downcast_ref::<forcesweep::util::InputError>()
        .expect("an input error");
    assert_eq!((e.key, e.value.as_str()), ("target", "0,9"), "{err}");
    let f = bench([0.0, 3.9]).run(Some(&gpu)).unwrap().gpu.unwrap();
    assert!(f.valid_fraction > 0.005 && f.valid_fraction < 0.02, "{f:?}");
    assert!(f.compaction && f.target == [0.0, 3.9]);
}

crate::common::tests!(
    cpu: [
    ],
    gpu: [
        compacted_sweeps_are_the_same_bytes_for_any_chunk_size,
        the_sparse_grid_has_one_percent_of_its_cells_in_a,
        fields_read_from_a_compacted_sweep_are_the_fields,
        the_benchmark_refuses_an_empty_redundant_space,
    ],
);
