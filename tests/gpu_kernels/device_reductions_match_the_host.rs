//! The sweep's statistics reduced on the device (shaders/reduce.wgsl) are, byte for byte in `summary.json`'s
//! results, those the host computes from the same f32 fields (the path every sweep took before): for the paper
//! case and the README's sweep examples, at chunk sizes that take each way of counting `cells_within_1_2_min`
//! (one chunk, a few chunks counted again on the device, many chunks with candidates from the host), with and
//! without field files; and one chunk's statistics against a scan of its values.

use crate::common;

use common::sweeps::{job, readme_cases, HostReduced};

use forcesweep::gpu::sweep::SweepKernel;
use forcesweep::gpu::Gpu;
use forcesweep::spec::{ChunkEngine, ChunkStat};
use forcesweep::sweep::{results_json, run, MemoryFields, SweepJob, SweepSpec};

/// The README's sweeps (`common::sweeps::readme_cases`).
fn cases() -> Vec<(&'static str, SweepJob)> {
    readme_cases()
}

fn results(spec: &SweepSpec, engine: &mut dyn ChunkEngine, fields: bool) -> String {
    let mut mem = MemoryFields::new(spec, &forcesweep::sweep::FieldSelection::All);
    let r = if fields {
        run(spec, engine, &mut [&mut mem], false).unwrap()
    } else {
        run(spec, engine, &mut [], false).unwrap()
    };
    serde_json::to_string_pretty(&results_json(spec, &r)).unwrap()
}

fn kernel<'g>(gpu: &'g Gpu, spec: &SweepSpec, aux: bool, chunk: usize) -> SweepKernel<'g> {
    let mut k = SweepKernel::new(gpu, spec, aux).unwrap();
    k.limit_chunk(chunk);
    // on a CPU adapter (CI's lavapipe) the kernel reduces on the host by default: test the device's passes
    k.device_reductions(true);
    k
}

/// The same kernel reducing on the host (the fields read back, whatever the adapter).
fn host_kernel<'g>(gpu: &'g Gpu, spec: &SweepSpec, aux: bool, chunk: usize) -> SweepKernel<'g> {
    let mut k = kernel(gpu, spec, aux, chunk);
    k.device_reductions(false);
    k
}

fn summaries_are_the_host_reductions_bytes_for_any_chunk_size() {
    let Some(gpu) = common::gpu() else { return };
    for (name, job) in cases() {
        let spec = &job.spec;
        let cells = spec.cells();
        let full = SweepKernel::new(&gpu, spec, false).unwrap().max_chunk();
        let host = results(
            spec,
            &mut HostReduced(host_kernel(&gpu, spec, false, full)),
            false,
        );
        // one chunk (the device's own count), 2–3 chunks (counted again on the device), many chunks (candidates
        // from the host), and an odd size
        let small = if cells <= 1 << 18 { 777 } else { 65536 + 13 };
        let mut sizes = vec![full, cells.div_ceil(2) + 1, cells.div_ceil(3) + 64, small];
        sizes.retain(|&s| s <= full);
        assert!(sizes.len() >= 4, "{name}: chunk sizes {sizes:?}");
        for &chunk in &sizes {
            let dev = results(spec, &mut kernel(&gpu, spec, false, chunk), false);
            assert!(
                dev == host,
                "{name}: device reductions in chunks of {chunk} differ"
            );
        }
        // with field files the fields are read anyway: the same bytes, and the host path agrees with itself
        for &chunk in &[full, small] {
            let dev = results(spec, &mut kernel(&gpu, spec, true, chunk), true);
            assert!(dev == host, "{name}: with fields, chunks of {chunk} differ");
            let h = results(
                spec,
                &mut HostReduced(host_kernel(&gpu, spec, true, chunk)),
                true,
            );
            assert!(h == host, "{name}: host path, chunks of {chunk}");
        }
    }
}

/// The device's statistics of one chunk against the host's reading of the same values: every count, the
/// extrema and the exact sum, so that a disagreement names its field.
fn chunk_statistics_equal_a_scan_of_the_values() {
    let Some(gpu) = common::gpu() else { return };
    let job = job("paper", [0.0, 2.2], &["2:1.0", "3:0.25"], None, 300);
    let spec = &job.spec;
    let mut k = SweepKernel::new(&gpu, spec, false).unwrap();
    k.device_reductions(true);
    let cells = spec.cells().min(k.max_chunk());
    k.submit(0, spec, 0, cells);
    let stats: Vec<ChunkStat> = k.chunk_stats(0).unwrap();
    let lay = k.layout();
    k.finish(0, &mut |data| {
        for (i, cs) in stats.iter().enumerate() {
            let (p, b, m) = (i / 10, (i / 5) % 2, i % 5);
            let vals = &data[lay.measure(b, p, m) * cells..][..cells];
            let valid = vals.iter().filter(|v| !v.is_nan()).count() as u64;
            let inf = vals.iter().filter(|v| **v == f32::INFINITY).count() as u64;
            let finite: Vec<(usize, f32)> = vals
                .iter()
                .copied()
                .enumerate()
                .filter(|(_, v)| v.is_finite())
                .collect();
            let (amin, min) = finite
                .iter()
                .fold((None, f32::INFINITY), |(a, m), &(c, v)| {
                    if v < m {
                        (Some(c as u32), v)
                    } else {
                        (a, m)
                    }
                });
            let max = finite.iter().fold(f32::NEG_INFINITY, |a, &(_, v)| a.max(v));
            let t = 1.2 * min as f64;
            let within = vals.iter().filter(|&&v| (v as f64) <= t).count() as u64;
            let mut sum = forcesweep::sweep::exact::ExactSum::default();
            finite.iter().for_each(|&(_, v)| sum.add(v));
            let mut dsum = forcesweep::sweep::exact::ExactSum::default();
            dsum.add_digits(&cs.sum);
            assert_eq!(
                (cs.valid, cs.nonfinite, cs.negative),
                (valid, inf, 0),
                "stat {i}: counts"
            );
            assert_eq!(
                (cs.argmin, cs.min.to_bits()),
                (amin, min.to_bits()),
                "stat {i}: min"
            );
            assert_eq!(cs.max.to_bits(), max.to_bits(), "stat {i}: max");
            assert_eq!(cs.within, within, "stat {i}: ≤ 1.2·min");
            assert_eq!(dsum.to_hex(), sum.to_hex(), "stat {i}: exact sum");
            assert!(valid > 1000 && within > 0, "stat {i}: a vacuous comparison");
        }
        Ok(())
    })
    .unwrap();
}

crate::common::tests!(
    cpu: [
    ],
    gpu: [
        summaries_are_the_host_reductions_bytes_for_any_chunk_size,
        chunk_statistics_equal_a_scan_of_the_values,
    ],
);
