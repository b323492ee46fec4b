//! The f64 sweep engine's fixed-size twin (`cpu::fixed`, stack arrays, what `--cpu` sweeps run) gives the values
//! of the readable `DMatrix` definitions (`sweep::cpu_cell`: `cpu::ik`, `kinematics`, `dynamics`, `inverse`,
//! `measures`) on seeded random arms of 3…8 and 12 links, random targets, grids, force points and directions:
//! the same cells in 𝒜, the solved joints and every measure to 1e-12 (relative, absolute below 1), and +∞
//! (singular J) at the same cells.

use crate::common;

use forcesweep::cpu::ik::{Axis, Grid};
use forcesweep::cpu::inverse::condition_ratio;
use forcesweep::cpu::kinematics::jacobian;
use forcesweep::sweep::reference::cell_into;
use forcesweep::sweep::{cpu_cell, SweepSpec};
use nalgebra::Vector2;
use rand::Rng;

fn the_fixed_size_sweep_cell_equals_the_readable_definition() {
    let mut r = common::rng(18);
    let (mut compared, mut inside, mut singular) = (0usize, 0usize, 0usize);
    for (case, n) in [3, 4, 5, 6, 7, 8, 12, 3, 4, 5].into_iter().enumerate() {
        let model = common::random_arm(&mut r, n);
        let reach: f64 = model.links.iter().map(|l| l.length).sum();
        let rad = r.gen_range(0.2..0.9) * reach;
        let ang = r.gen_range(0.0..std::f64::consts::TAU);
        let points = (0..r.gen_range(1..4))
            .map(|_| common::random_point(&mut r, &model))
            .collect();
        let counts = if n - 2 <= 2 { 24 } else { 5 };
        let spec = SweepSpec {
            target: Vector2::new(rad * ang.cos(), rad * ang.sin()),
            grid: Grid {
                axes: vec![
                    Axis {
                        lo: -3.1,
                        hi: 3.1,
                        count: counts
                    };
                    n - 2
                ],
            },
            points,
            force_dir: Vector2::new(r.gen_range(-1.0..1.0), r.gen_range(-1.0..1.0)),
            model,
        };
        let lay = spec.layout();
        let mut fast = vec![0.0; lay.fields()];
        for cell in 0..spec.cells().min(600) {
            let want = cpu_cell(&spec, cell);
            cell_into(&spec, cell, &mut fast);
            for b in 0..2 {
                let v = lay.valid(b);
                assert_eq!(
                    fast[v], want[v],
                    "case {case} (n = {n}) cell {cell} branch {b}: in 𝒜"
                );
                if want[v] != 1.0 {
                    continue;
                }
                inside += 1;
                let mut q = spec.grid.q_free(cell);
                q.extend([want[lay.q(b, 0)], want[lay.q(b, 1)]]);
                // near a singular J both paths decide at a threshold; compare where the decision is clear
                let ratio = condition_ratio(&jacobian(&spec.model, &q));
                let clear = ratio > 1e-6;
                let fields = (0..spec.points.len())
                    .flat_map(|p| (0..5).map(move |m| (p, m)))
                    .map(|(p, m)| lay.measure(b, p, m))
                    .chain([lay.q(b, 0), lay.q(b, 1)]);
                for f in fields {
                    let (a, w) = (fast[f], want[f]);
                    if w == f64::INFINITY {
                        singular += 1;
                        assert!(
                            !clear || a == w,
                            "case {case} cell {cell} field {f}: {a} vs {w}"
                        );
                        continue;
                    }
                    if !clear {
                        continue;
                    }
                    compared += 1;
                    // relative for values of order 1 and more, absolute below (where a measure passes near 0,
                    // cancellation in the 2×2 maps makes a relative error meaningless)
                    let tol = 1e-12 * w.abs().max(1.0);
                    assert!(
                        (a - w).abs() <= tol,
                        "case {case} (n = {n}) cell {cell} field {f}: fixed {a:e}, definition {w:e}"
                    );
                }
            }
        }
    }
    assert!(
        compared > 10_000 && inside > 1000,
        "{compared} values, {inside} cells compared"
    );
    eprintln!("compared {compared} values in {inside} cell-branches ({singular} singular)");
}

crate::common::tests!(
    cpu: [
        the_fixed_size_sweep_cell_equals_the_readable_definition,
    ],
    gpu: [
    ],
);
