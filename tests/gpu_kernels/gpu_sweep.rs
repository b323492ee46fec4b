//! The sweep kernel on the GPU (lavapipe in CI) against the f64 reference, and the sweep driver's guarantees:
//! chunking, the counting pass and repeated runs change no number.

use crate::common;

use forcesweep::cpu::ik::{Axis, Grid};
use forcesweep::cpu::BodyPoint;
use forcesweep::gpu::sweep::SweepKernel;
use forcesweep::model::Model;
use forcesweep::sweep::reference::Reference;
use forcesweep::sweep::{run, run_with_budget, SweepResult, SweepSpec, MEASURES};
use nalgebra::Vector2;

fn paper_spec(count: usize, points: Vec<BodyPoint>) -> SweepSpec {
    let pi = std::f64::consts::PI;
    SweepSpec {
        model: Model::paper(),
        target: Vector2::new(0.0, 2.2),
        grid: Grid {
            axes: vec![
                Axis {
                    lo: -pi,
                    hi: pi,
                    count
                };
                2
            ],
        },
        points,
        force_dir: Vector2::new(1.0, 0.0),
    }
}

fn kernel_matches_the_f64_reference_on_random_arms() {
    let Some(gpu) = common::gpu() else { return };
    let rep = forcesweep::validate::run(&gpu, 7, 12, 2048).unwrap();
    let mut msg = String::new();
    for q in &rep.quantities {
        if !q.pass {
            msg += &format!(
                "{}: error/tolerance {:.3} (relative {:.3e}, normwise {:.3e}) at {:?}\n",
                q.quantity, q.max_ratio, q.max_error, q.max_normwise, q.worst
            );
        }
    }
    assert!(
        rep.validity_mismatches == 0,
        "{} cells in 𝒜 on one path only",
        rep.validity_mismatches
    );
    assert!(
        rep.nonfinite == 0,
        "{} non-finite GPU values where the reference is finite",
        rep.nonfinite
    );
    assert!(rep.pass, "GPU vs f64 failures:\n{msg}");
    // the comparison is not vacuous
    assert!(
        rep.compared > 5000,
        "only {} cell-branches compared",
        rep.compared
    );
    for q in &rep.quantities {
        assert!(
            q.compared > 1000,
            "{}: {} comparisons",
            q.quantity,
            q.compared
        );
    }
}

fn same(a: &SweepResult, b: &SweepResult) {
    for (i, (x, y)) in a.stats.iter().zip(&b.stats).enumerate() {
        assert_eq!(x.min.to_bits(), y.min.to_bits(), "stat {i} min");
        assert_eq!(x.argmin, y.argmin, "stat {i} argmin");
        assert_eq!(x.max.to_bits(), y.max.to_bits(), "stat {i} max");
        assert_eq!(x.valid, y.valid, "stat {i} valid");
        assert_eq!(
            x.within_1_2_min(),
            y.within_1_2_min(),
            "stat {i} within 1.2 min"
        );
        assert_eq!(x.mean().to_bits(), y.mean().to_bits(), "stat {i} mean");
    }
}

fn chunking_the_counting_pass_and_reruns_change_nothing() {
    let Some(gpu) = common::gpu() else { return };
    let m = Model::paper();
    let spec = paper_spec(
        160,
        vec![BodyPoint::end_of(&m, 1), BodyPoint { link: 2, dist: 0.3 }],
    );
    let mut whole = SweepKernel::new(&gpu, &spec, false).unwrap();
    let a = run(&spec, &mut whole, &mut [], false).unwrap();
    let b = run(&spec, &mut whole, &mut [], false).unwrap();
    same(&a, &b);
    let mut k = SweepKernel::new(&gpu, &spec, true).unwrap();
    k.limit_chunk(777);
    let mut chunked = k;
    let c = run(&spec, &mut chunked, &mut [], false).unwrap();
    same(&a, &c);
    // (in one chunk, or in as many chunks as slots, the device counts; past that the host keeps candidates)
    let d = run_with_budget(&spec, &mut chunked, &mut [], false, 0).unwrap();
    assert_eq!(
        (a.passes, d.passes),
        (1, 2),
        "budget 0 forces the counting pass"
    );
    same(&a, &d);
    // the counts are real: ψ⁺ has a wide low region, and nothing counts outside 𝒜
    let st = a.stat(0, 1, 0);
    assert!(st.within_1_2_min().unwrap() > 10 && st.within_1_2_min().unwrap() < st.valid);
}

fn gpu_and_f64_sweeps_find_the_same_minima() {
    let Some(gpu) = common::gpu() else { return };
    let m = Model::paper();
    let spec = paper_spec(96, vec![BodyPoint::end_of(&m, 1)]);
    let mut g = SweepKernel::new(&gpu, &spec, false).unwrap();
    let rg = run(&spec, &mut g, &mut [], false).unwrap();
    let rc = run(&spec, &mut Reference::new(&spec), &mut [], false).unwrap();
    for b in 0..2 {
        for (mi, name) in MEASURES.iter().enumerate() {
            let (x, y) = (rg.stat(0, b, mi), rc.stat(0, b, mi));
            assert_eq!(x.valid, y.valid, "{name} branch {b}: cells in 𝒜");
            assert_eq!(x.argmin, y.argmin, "{name} branch {b}: argmin");
            let rel = (x.min as f64 - y.min as f64).abs() / y.min as f64;
            assert!(
                rel < 1e-4,
                "{name} branch {b}: min {} vs {} (rel {rel:e})",
                x.min,
                y.min
            );
            let (wx, wy) = (
                x.within_1_2_min().unwrap() as f64,
                y.within_1_2_min().unwrap() as f64,
            );
            assert!(
                (wx - wy).abs() <= 2.0 + 0.01 * wy,
                "{name} branch {b}: ≤1.2 min counts {wx} vs {wy}"
            );
        }
    }
}

crate::common::tests!(
    cpu: [
    ],
    gpu: [
        kernel_matches_the_f64_reference_on_random_arms,
        chunking_the_counting_pass_and_reruns_change_nothing,
        gpu_and_f64_sweeps_find_the_same_minima,
    ],
);
