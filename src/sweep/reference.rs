//! The f64 reference engine of a sweep: every cell solved and measured with [`crate::cpu`] (the two-link
//! closure of [`crate::cpu::ik`], the measures of [`crate::cpu::measures`]), in parallel over cells with rayon,
//! and rounded to f32 into the same [`Layout`] as the GPU kernel's chunks. It is the CPU twin of
//! [`crate::gpu::sweep`] and implements the same [`ChunkEngine`] trait.

use rayon::prelude::*;

use crate::cpu::ik::{solve_last_two, Branch};
use crate::cpu::measures::sweep_measures;
use crate::spec::{ChunkEngine, Layout, SweepSpec, MEASURES};

/// Cells per chunk on the CPU path.
const CPU_CHUNK: usize = 1 << 16;

/// One cell on the f64 reference path, both branches: the values of the cell in the full [`Layout`].
pub fn cpu_cell(spec: &SweepSpec, cell: usize) -> Vec<f64> {
    let lay = spec.layout();
    let n = spec.model.n();
    let free = spec.grid.q_free(cell);
    let mut row = vec![f64::NAN; lay.fields()];
    for (b, branch) in Branch::BOTH.iter().enumerate() {
        match solve_last_two(&spec.model, &free, spec.target, *branch) {
            Ok(q) => {
                row[lay.valid(b)] = 1.0;
                row[lay.q(b, 0)] = q[n - 2];
                row[lay.q(b, 1)] = q[n - 1];
                for (k, m) in sweep_measures(&spec.model, &q, &spec.points, spec.force_dir)
                    .iter()
                    .enumerate()
                {
                    let f0 = lay.measure(b, k, 0);
                    row[f0..f0 + MEASURES.len()].copy_from_slice(m);
                }
            }
            Err(_) => row[lay.valid(b)] = 0.0,
        }
    }
    row
}

fn cpu_chunk(spec: &SweepSpec, start: u64, cells: usize) -> Vec<f32> {
    let fields = spec.layout().fields();
    let rows: Vec<Vec<f64>> = (0..cells)
        .into_par_iter()
        .map(|c| cpu_cell(spec, start as usize + c))
        .collect();
    let mut out = vec![0f32; fields * cells];
    for (c, row) in rows.iter().enumerate() {
        for (f, v) in row.iter().enumerate() {
            out[f * cells + c] = *v as f32;
        }
    }
    out
}

/// The f64 reference as a [`ChunkEngine`]: one slot, computed on submission.
pub struct Reference {
    layout: Layout,
    pending: Option<Vec<f32>>,
}

impl Reference {
    /// The engine for `spec`, with the full layout (valid masks and solved joints included).
    pub fn new(spec: &SweepSpec) -> Reference {
        Reference {
            layout: spec.layout(),
            pending: None,
        }
    }
}

impl ChunkEngine for Reference {
    fn layout(&self) -> Layout {
        self.layout
    }

    fn max_chunk(&self) -> usize {
        CPU_CHUNK
    }

    fn slots(&self) -> usize {
        1
    }

    fn submit(&mut self, _slot: usize, spec: &SweepSpec, start: u64, cells: usize) {
        assert!(self.pending.is_none(), "the reference engine has one slot");
        self.pending = Some(cpu_chunk(spec, start, cells));
    }

    fn finish(
        &mut self,
        _slot: usize,
        f: &mut dyn FnMut(&[f32]) -> anyhow::Result<()>,
    ) -> anyhow::Result<()> {
        f(&self.pending.take().expect("finish() after submit()"))
    }
}
