//! The field files of a sweep: which measures are written ([`FieldSelection`]) and the streaming `.npy` writers
//! ([`NpyFields`], a [`ChunkSink`]) that numpy reads directly, without a field ever held in memory.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use anyhow::Context;
use npyz::WriterBuilder;

use super::ChunkSink;
use crate::cpu::ik::Branch;
use crate::spec::{SweepSpec, MEASURES};
use crate::util::InputError;

/// Which field files `sweep` writes.
#[derive(Debug, Clone, PartialEq)]
pub enum FieldSelection {
    All,
    None,
    Only(Vec<usize>),
}

impl FieldSelection {
    pub fn parse(text: &str) -> Result<FieldSelection, InputError> {
        match text {
            "all" => Ok(FieldSelection::All),
            "none" => Ok(FieldSelection::None),
            list => {
                let mut idx = Vec::new();
                for name in list.split(',') {
                    let name = name.trim();
                    match MEASURES.iter().position(|m| *m == name) {
                        Some(i) => idx.push(i),
                        None => {
                            return Err(InputError::new(
                                "fields",
                                text,
                                format!(
                                    "unknown measure {name:?} (all, none, or a list of {})",
                                    MEASURES.join(", ")
                                ),
                            ))
                        }
                    }
                }
                Ok(FieldSelection::Only(idx))
            }
        }
    }

    /// The selection as `--fields` takes it.
    pub fn text(&self) -> String {
        match self {
            FieldSelection::All => "all".into(),
            FieldSelection::None => "none".into(),
            FieldSelection::Only(v) => v.iter().map(|&m| MEASURES[m]).collect::<Vec<_>>().join(","),
        }
    }

    fn wants(&self, m: usize) -> bool {
        match self {
            FieldSelection::All => true,
            FieldSelection::None => false,
            FieldSelection::Only(v) => v.contains(&m),
        }
    }

    /// Whether the valid masks and solved joints are written (whenever any measure is).
    pub fn any(&self) -> bool {
        !matches!(self, FieldSelection::None)
            && !matches!(self, FieldSelection::Only(v) if v.is_empty())
    }
}

type NpyOut<T> = npyz::NpyWriter<T, BufWriter<File>>;

fn npy<T: npyz::AutoSerialize>(path: &Path, shape: &[u64]) -> anyhow::Result<NpyOut<T>> {
    let file = File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
    npyz::WriteOptions::new()
        .default_dtype()
        .shape(shape)
        .writer(BufWriter::with_capacity(1 << 20, file))
        .begin_nd()
        .with_context(|| format!("cannot write {}", path.display()))
}

/// Streams the selected fields into `.npy` files in `dir` (numpy reads them directly; shape = the grid):
/// `{branch}_valid.npy` (u8), `{branch}_q.npy` (f32, grid × n: every joint, NaN outside 𝒜) and
/// `{branch}_{measure}_p{k}.npy` (f32, NaN exactly where valid is 0).
pub struct NpyFields {
    valid: Vec<NpyOut<u8>>,
    q: Vec<NpyOut<f32>>,
    measures: Vec<(usize, NpyOut<f32>)>,
    pub files: Vec<PathBuf>,
}

impl NpyFields {
    pub fn create(dir: &Path, spec: &SweepSpec, sel: &FieldSelection) -> anyhow::Result<NpyFields> {
        let shape: Vec<u64> = spec.grid.shape().iter().map(|&c| c as u64).collect();
        Self::with_shape(dir, spec, sel, shape)
    }

    /// The same files for a run of `cells` consecutive cells of the grid (a shard): flat, of shape `[cells]`
    /// (`[cells, n]` for the joints), to be joined by a merge.
    pub fn flat(
        dir: &Path,
        spec: &SweepSpec,
        sel: &FieldSelection,
        cells: u64,
    ) -> anyhow::Result<NpyFields> {
        Self::with_shape(dir, spec, sel, vec![cells])
    }

    fn with_shape(
        dir: &Path,
        spec: &SweepSpec,
        sel: &FieldSelection,
        shape: Vec<u64>,
    ) -> anyhow::Result<NpyFields> {
        let mut qshape = shape.clone();
        qshape.push(spec.model.n() as u64);
        let np = spec.points.len();
        let lay = spec.layout();
        let mut out = NpyFields {
            valid: Vec::new(),
            q: Vec::new(),
            measures: Vec::new(),
            files: Vec::new(),
        };
        if !sel.any() {
            return Ok(out);
        }
        for (b, branch) in Branch::BOTH.iter().enumerate() {
            let name = branch.name();
            let p = dir.join(format!("{name}_valid.npy"));
            out.valid.push(npy(&p, &shape)?);
            out.files.push(p);
            let p = dir.join(format!("{name}_q.npy"));
            out.q.push(npy(&p, &qshape)?);
            out.files.push(p);
            for k in 0..np {
                for (m, mname) in MEASURES.iter().enumerate() {
                    if sel.wants(m) {
                        let p = dir.join(format!("{name}_{mname}_p{k}.npy"));
                        out.measures.push((lay.measure(b, k, m), npy(&p, &shape)?));
                        out.files.push(p);
                    }
                }
            }
        }
        Ok(out)
    }

    /// Flushes and closes every file.
    pub fn finish(self) -> anyhow::Result<()> {
        for w in self.valid {
            w.finish()?;
        }
        for w in self.q {
            w.finish()?;
        }
        for (_, w) in self.measures {
            w.finish()?;
        }
        Ok(())
    }
}

impl ChunkSink for NpyFields {
    fn chunk(
        &mut self,
        spec: &SweepSpec,
        start: u64,
        cells: usize,
        data: &[f32],
    ) -> anyhow::Result<()> {
        let lay = spec.layout();
        for (b, (vw, qw)) in self.valid.iter_mut().zip(self.q.iter_mut()).enumerate() {
            let fv = lay.valid(b);
            let valid = &data[fv * cells..][..cells];
            vw.extend(valid.iter().map(|&v| (v == 1.0) as u8))?;
            for c in 0..cells {
                let ok = valid[c] == 1.0;
                for v in spec.grid.q_free(start as usize + c) {
                    qw.push(&if ok { v as f32 } else { f32::NAN })?;
                }
                qw.push(&data[lay.q(b, 0) * cells + c])?;
                qw.push(&data[lay.q(b, 1) * cells + c])?;
            }
        }
        for (f, w) in self.measures.iter_mut() {
            w.extend(data[*f * cells..][..cells].iter().copied())?;
        }
        Ok(())
    }
}
