//! The polished minima of a manifold sweep ([`crate::cpu::polish`]): per force point and measure, polishes from
//! the best sample of each of the best basins the grid saw and keeps the least value.
//!
//! A basin is a local minimum of the per-cell least value over the grid of free joints (a cell no finite
//! neighbour along any axis undercuts; ties go to the lower cell index). The grid's own minimum is always a start;
//! [`STARTS`] − 1 more come from the lowest other basins, each from the best of its cell's seeds, recomputed in
//! f64 on the host (the same Newton's method and start as the sweep's sample). The starts are polished in
//! parallel and the least polished value wins (ties: the earlier start).

use rayon::prelude::*;

use super::Stat;
use crate::cpu::manifold::{measure_matrix, sample, Outcome};
use crate::cpu::polish::{Polish, Polished};
use crate::spec::manifold::ManifoldSpec;

/// How many starts a minimum is polished from (the grid's minimum and the lowest other basins). The Panda's s has
/// dozens of local minima within a few tens of per cent of each other (on the README's example, of the grid's
/// 203 basins the first sixteen polish to sixteen different minima, 0.00504–0.00593, and the least, 0.0048740,
/// is reached from the one ranked 27th, whose sample has s = 0.0202), so the count is generous: 64 polishes per
/// measure take a few seconds of the host's time.
pub const STARTS: usize = 64;

/// The cells that are basins of `cell_min` (local minima over the grid), lowest first.
pub fn basins(spec: &ManifoldSpec, cell_min: &[f32]) -> Vec<u64> {
    let counts: Vec<usize> = spec.axes.iter().map(|a| a.count).collect();
    let mut strides = vec![1usize; counts.len()];
    for k in (0..counts.len().saturating_sub(1)).rev() {
        strides[k] = strides[k + 1] * counts[k + 1];
    }
    let mut out: Vec<u64> = (0..cell_min.len())
        .filter(|&c| {
            let v = cell_min[c];
            if !v.is_finite() {
                return false;
            }
            let idx = spec.unravel(c as u64);
            (0..counts.len()).all(|a| {
                let mut ok = true;
                for step in [-1i64, 1] {
                    let i = idx[a] as i64 + step;
                    if i < 0 || i >= counts[a] as i64 {
                        continue;
                    }
                    let nb = (c as i64 + step * strides[a] as i64) as usize;
                    let w = cell_min[nb];
                    if w.is_finite() && (w < v || (w == v && nb < c)) {
                        ok = false;
                    }
                }
                ok
            })
        })
        .map(|c| c as u64)
        .collect();
    out.sort_by(|&a, &b| {
        cell_min[a as usize]
            .total_cmp(&cell_min[b as usize])
            .then(a.cmp(&b))
    });
    out
}

/// The best sample of `cell` for measure `m` of point `p`, recomputed in f64: its configuration.
fn best_in_cell(spec: &ManifoldSpec, cell: u64, p: usize, m: usize) -> Option<Vec<f64>> {
    let problem = spec.problem();
    let seeds = spec.seeds.len() as u64;
    (0..seeds)
        .filter_map(|s| match sample(&problem, &spec.start(cell * seeds + s)) {
            (Outcome::Valid(v), q) => Some((v[p][m], q)),
            _ => None,
        })
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, q)| q)
}

/// The polished minimum of measure `m` of point `p` from `refined` (the grid's minimum, solved to the task in
/// f64) and the other basins of `st`; None where no start polishes (the measure undefined at all of them).
pub fn polished_min(
    spec: &ManifoldSpec,
    st: &Stat,
    refined: &[f64],
    p: usize,
    m: usize,
) -> Option<(Polished, usize)> {
    let best_cell = st.argmin.map(|i| spec.cell_seed(i).0);
    let mut starts = vec![refined.to_vec()];
    starts.extend(
        basins(spec, &st.cell_min)
            .into_iter()
            .filter(|&c| Some(c) != best_cell)
            .filter_map(|c| best_in_cell(spec, c, p, m))
            .take(STARTS - 1),
    );
    let point = spec.points[p];
    let dir = glam::DVec3::from_array(spec.force_dir);
    let matrix = |q: &[f64]| measure_matrix(&spec.arm, q, point, dir, m);
    let polish = Polish {
        arm: &spec.arm,
        target: spec.twin_target(),
        limits: &spec.limits,
        matrix: &matrix,
    };
    let count = starts.len();
    let results: Vec<Option<Polished>> = starts.par_iter().map(|q| polish.run(q)).collect();
    results
        .into_iter()
        .flatten()
        .reduce(|a, b| if b.value < a.value { b } else { a })
        .map(|best| (best, count))
}
