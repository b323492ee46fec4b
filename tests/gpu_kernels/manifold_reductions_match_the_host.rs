//! The manifold kernel's device reductions (shaders/manifold.wgsl's `main_reduced`, folded by
//! `ManifoldKernel::run_reduced`: the benchmark's mode) equal the host's fold of the same kernel's per-sample
//! measures (`run_unmasked`, then `host_stats`): the same minimum to the bit at the same first sample, the same
//! maximum, the same count of finite values, and the sum to the f32 rounding of the invocations' partial sums; on
//! the benchmark's Panda grid (a full chunk, a chunk that ends inside a workgroup, the last chunk of the grid) and
//! on the Panda's manifold sweep with three force points (Newton's method, many samples off the manifold, +∞
//! where a Gram matrix is singular). Min and max are compared to the bit: both entry points run the same WGSL
//! functions of one module, so a driver would have to compile the two call sites differently to break it.

use crate::common;

use std::sync::OnceLock;

use common::chains::panda;
use forcesweep::bench::spatial::{manifold_spec, spec};
use forcesweep::gpu::manifold::{host_stats, lane_samples, ManifoldKernel, CHUNK};
use forcesweep::gpu::Gpu;
use forcesweep::model::chain::ChainPoint;
use forcesweep::spec::manifold::ManifoldSpec;
use forcesweep::spec::MEASURES;

fn gpu() -> &'static Gpu {
    static GPU: OnceLock<Gpu> = OnceLock::new();
    GPU.get_or_init(|| common::gpu().expect("run_modules runs GPU tests only with an adapter"))
}

/// The unit roundoff of f32.
const U: f64 = f32::EPSILON as f64 / 2.0;

/// Compares the two ways over samples `start .. start + count`; returns how many values were compared.
fn compare(spec: &ManifoldSpec, start: u64, count: usize) -> u64 {
    let mut k = ManifoldKernel::new(gpu(), spec).expect("compiling the manifold kernel");
    let stats = spec.points.len() * MEASURES.len();
    let dev = k.run_reduced(spec, start, count).expect("the reduced run");
    let chunk = k
        .run_unmasked(spec, start, count)
        .expect("the per-sample run");
    let host = host_stats(&chunk.values, start, stats);
    assert_eq!(dev.len(), stats);
    let mut compared = 0;
    for (s, (d, h)) in dev.iter().zip(&host).enumerate() {
        let what = format!("samples {start} + {count}, statistic {s}");
        assert_eq!(d.count, h.count, "{what}: count");
        assert_eq!(d.argmin, h.argmin, "{what}: argmin");
        assert_eq!(d.min.to_bits(), h.min.to_bits(), "{what}: min");
        assert_eq!(d.max.to_bits(), h.max.to_bits(), "{what}: max");
        // every value is a norm (≥ 0): each invocation's f32 partial of its samples is within (samples) u of its
        // exact sum
        let tol = lane_samples(gpu()) as f64 * U * h.sum;
        assert!(
            (d.sum - h.sum).abs() <= tol,
            "{what}: sum {} against {} (tolerance {tol:e})",
            d.sum,
            h.sum
        );
        compared += h.count;
    }
    compared
}

fn benchmark_grid_reduces_as_the_host() {
    let s = spec(&panda());
    let total = s.samples();
    let mut compared = 0;
    for (start, count) in [
        (0, CHUNK),
        (3 * CHUNK as u64 + 5, 1000 + 17),
        (total - 4099, 4099),
    ] {
        compared += compare(&s, start, count);
    }
    assert!(
        compared > 5 * (CHUNK as u64),
        "only {compared} values compared"
    );
}

fn manifold_sweep_with_three_points_reduces_as_the_host() {
    let mut s = manifold_spec(&panda());
    s.points.push(ChainPoint {
        body: 6,
        offset: [0.0, 0.05, 0.1],
    });
    s.points.push(ChainPoint {
        body: 1,
        offset: [0.02, 0.0, -0.05],
    });
    let compared = compare(&s, 64 * 7 + 3, 20_000);
    assert!(compared > 3 * 5 * 10_000, "only {compared} values compared");
}

crate::common::tests!(
    cpu: [
    ],
    gpu: [
        benchmark_grid_reduces_as_the_host,
        manifold_sweep_with_three_points_reduces_as_the_host,
    ],
);
