//! The field files of a manifold sweep, streamed as the chunks come (numpy reads them directly): `status.npy`
//! (u8, shape [axes…, seeds]: the codes of `crate::spec::manifold`), `q.npy` (f32, [axes…, seeds, n]: where
//! Newton's method ended, whatever the status) and `{measure}_p{k}.npy` (f32, [axes…, seeds]; NaN outside 𝒜) for
//! the selected measures.

use std::path::Path;

use super::SampleSink;
use crate::spec::manifold::{ManifoldChunk, ManifoldSpec};
use crate::spec::MEASURES;
use crate::sweep::fields::{npy, NpyOut};
use crate::sweep::FieldSelection;

/// The open `.npy` writers of a manifold sweep.
pub struct ManifoldFields {
    status: NpyOut<u8>,
    q: NpyOut<f32>,
    /// (statistic index p · 5 + m, writer)
    measures: Vec<(usize, NpyOut<f32>)>,
    /// The names of the files, in the order written.
    pub files: Vec<String>,
}

/// The shape of a per-sample field: the grid's axes, then the seeds.
pub fn sample_shape(spec: &ManifoldSpec) -> Vec<u64> {
    let mut shape: Vec<u64> = spec.axes.iter().map(|a| a.count as u64).collect();
    shape.push(spec.seeds.len() as u64);
    shape
}

/// The number of files a selection writes for `points` force points.
pub fn file_count(sel: &FieldSelection, points: usize) -> usize {
    if sel.any() {
        2 + points * sel.count()
    } else {
        0
    }
}

impl ManifoldFields {
    /// Creates the selected files in `dir` (none with `--fields none`: then `None`).
    pub fn create(
        dir: &Path,
        spec: &ManifoldSpec,
        sel: &FieldSelection,
    ) -> anyhow::Result<Option<ManifoldFields>> {
        if !sel.any() {
            return Ok(None);
        }
        let shape = sample_shape(spec);
        let mut qshape = shape.clone();
        qshape.push(spec.arm.n() as u64);
        let mut files = vec!["status.npy".to_string(), "q.npy".to_string()];
        let status = npy(&dir.join("status.npy"), &shape)?;
        let q = npy(&dir.join("q.npy"), &qshape)?;
        let mut measures = Vec::new();
        for p in 0..spec.points.len() {
            for (m, name) in MEASURES.iter().enumerate() {
                if sel.wants(m) {
                    let file = format!("{name}_p{p}.npy");
                    measures.push((p * MEASURES.len() + m, npy(&dir.join(&file), &shape)?));
                    files.push(file);
                }
            }
        }
        Ok(Some(ManifoldFields {
            status,
            q,
            measures,
            files,
        }))
    }

    /// Checks that every file got its whole shape.
    pub fn finish(self) -> anyhow::Result<()> {
        self.status.finish()?;
        self.q.finish()?;
        for (_, w) in self.measures {
            w.finish()?;
        }
        Ok(())
    }
}

impl SampleSink for ManifoldFields {
    fn chunk(&mut self, _: &ManifoldSpec, ch: &ManifoldChunk) -> anyhow::Result<()> {
        self.status.write(&ch.status)?;
        self.q.write(&ch.q)?;
        let per = if ch.status.is_empty() {
            0
        } else {
            ch.values.len() / ch.status.len()
        };
        let mut buf = Vec::with_capacity(ch.status.len());
        for (s, w) in &mut self.measures {
            buf.clear();
            buf.extend(ch.values.iter().skip(*s).step_by(per.max(1)));
            w.write(&buf)?;
        }
        Ok(())
    }
}
