//! The field files of a sweep: which measures are written ([`FieldSelection`]) and the streaming `.npy` writers
//! ([`NpyFields`], a [`ChunkSink`]) that numpy reads directly, without a field ever held in memory, and their
//! in-memory twin ([`MemoryFields`]) for callers that want the arrays themselves.

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::Context;
use npyz::WriterBuilder;

use super::ChunkSink;
use crate::cpu::ik::Branch;
use crate::spec::{Layout, SweepSpec, MEASURES};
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

    /// How many measures are written per point and branch.
    pub fn count(&self) -> usize {
        (0..MEASURES.len()).filter(|&m| self.wants(m)).count()
    }

    pub fn wants(&self, m: usize) -> bool {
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

/// An `.npy` file written in bulk: npyz's header for the dtype and shape, then the values as little-endian
/// bytes, a whole chunk of a field per write (no per-element call, no buffer copy for the measures).
pub(super) struct NpyOut<T> {
    file: File,
    path: PathBuf,
    expected: u64,
    written: u64,
    _t: std::marker::PhantomData<T>,
}

/// The plain values `.npy` files are written from, and their little-endian bytes.
pub(super) trait Plain: npyz::AutoSerialize + bytemuck::Pod {}
impl Plain for f32 {}
impl Plain for u8 {}

pub(super) fn npy<T: Plain>(path: &Path, shape: &[u64]) -> anyhow::Result<NpyOut<T>> {
    let mut header = Vec::new();
    {
        // npyz writes the header on begin; nothing else reaches `header` (dropping the writer flushes nothing)
        let w: npyz::NpyWriter<T, _> = npyz::WriteOptions::new()
            .default_dtype()
            .shape(shape)
            .writer(std::io::Cursor::new(&mut header))
            .begin_nd()
            .with_context(|| format!("cannot write {}", path.display()))?;
        drop(w);
    }
    let mut file =
        File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
    file.write_all(&header)
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(NpyOut {
        file,
        path: path.to_path_buf(),
        expected: shape.iter().product(),
        written: 0,
        _t: std::marker::PhantomData,
    })
}

impl<T: Plain> NpyOut<T> {
    pub(super) fn write(&mut self, values: &[T]) -> anyhow::Result<()> {
        self.written += values.len() as u64;
        let res = if cfg!(target_endian = "little") {
            self.file.write_all(bytemuck::cast_slice(values))
        } else {
            let mut bytes: Vec<u8> = bytemuck::cast_slice(values).to_vec();
            for v in bytes.chunks_exact_mut(std::mem::size_of::<T>()) {
                v.reverse();
            }
            self.file.write_all(&bytes)
        };
        res.with_context(|| format!("cannot write {}", self.path.display()))
    }

    pub(super) fn finish(self) -> anyhow::Result<()> {
        anyhow::ensure!(
            self.written == self.expected,
            "{}: the shape has {} item(s), but {} were written",
            self.path.display(),
            self.expected,
            self.written
        );
        Ok(())
    }
}

/// Streams the selected fields into `.npy` files in `dir` (numpy reads them directly; shape = the grid):
/// `{branch}_valid.npy` (u8), `{branch}_q.npy` (f32, grid × n: every joint, NaN outside 𝒜) and
/// `{branch}_{measure}_p{k}.npy` (f32, NaN exactly where valid is 0).
pub struct NpyFields {
    valid: Vec<NpyOut<u8>>,
    q: Vec<NpyOut<f32>>,
    measures: Vec<(usize, NpyOut<f32>)>,
    pub files: Vec<PathBuf>,
    /// Reused per chunk: the valid masks and joints as they are written.
    scratch_valid: Vec<u8>,
    scratch_q: Vec<f32>,
    /// Bytes of values written so far and the time spent writing them (forming the masks and joints and the
    /// `write` calls into the page cache; not synced), for [`NpyFields::written`].
    bytes: u64,
    write_s: f64,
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
            scratch_valid: Vec::new(),
            scratch_q: Vec::new(),
            bytes: 0,
            write_s: 0.0,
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

    /// The bytes of values written so far and the seconds spent writing them (the masks and joints formed and
    /// every `write` call, into the page cache: the files are not synced).
    pub fn written(&self) -> (u64, f64) {
        (self.bytes, self.write_s)
    }

    /// Flushes and closes every file.
    pub fn finish(self) -> anyhow::Result<()> {
        // every writer names its file in its errors (a full disk)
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

/// The `{branch}_valid` values of branch `b` in a chunk into `out`: 1 inside 𝒜, 0 outside.
fn chunk_valid(data: &[f32], b: usize, cells: usize, lay: Layout, out: &mut Vec<u8>) {
    out.clear();
    out.extend(
        data[lay.valid(b) * cells..][..cells]
            .iter()
            .map(|&v| (v == 1.0) as u8),
    );
}

/// The `{branch}_q` values of branch `b` in a chunk into `out`, cell after cell, all n joints of each: the
/// grid's free joints (as f32 of [`crate::cpu::ik::Axis::value`], the multi-index stepped in C order, nothing
/// allocated per cell) and the two solved ones, NaN outside 𝒜.
fn chunk_q(
    spec: &SweepSpec,
    data: &[f32],
    (b, start, cells): (usize, u64, usize),
    lay: Layout,
    out: &mut Vec<f32>,
) {
    let (fv, f0, f1) = (lay.valid(b), lay.q(b, 0), lay.q(b, 1));
    let axes = &spec.grid.axes;
    let nf = axes.len();
    let n = nf + 2;
    let mut idx = spec.grid.unravel(start as usize);
    let mut free: Vec<f32> = idx
        .iter()
        .zip(axes)
        .map(|(&i, a)| a.value(i) as f32)
        .collect();
    out.clear();
    out.resize(cells * n, f32::NAN);
    for (c, row) in out.chunks_exact_mut(n).enumerate() {
        if data[fv * cells + c] == 1.0 {
            row[..nf].copy_from_slice(&free);
        }
        row[nf] = data[f0 * cells + c];
        row[nf + 1] = data[f1 * cells + c];
        for k in (0..nf).rev() {
            idx[k] += 1;
            if idx[k] < axes[k].count {
                free[k] = axes[k].value(idx[k]) as f32;
                break;
            }
            idx[k] = 0;
            free[k] = axes[k].value(0) as f32;
        }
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
        let t = std::time::Instant::now();
        let lay = spec.layout();
        for (b, (vw, qw)) in self.valid.iter_mut().zip(self.q.iter_mut()).enumerate() {
            chunk_valid(data, b, cells, lay, &mut self.scratch_valid);
            vw.write(&self.scratch_valid)?;
            chunk_q(spec, data, (b, start, cells), lay, &mut self.scratch_q);
            qw.write(&self.scratch_q)?;
            self.bytes += (self.scratch_valid.len() + 4 * self.scratch_q.len()) as u64;
        }
        for (f, w) in self.measures.iter_mut() {
            w.write(&data[*f * cells..][..cells])?;
            self.bytes += 4 * cells as u64;
        }
        self.write_s += t.elapsed().as_secs_f64();
        Ok(())
    }
}

/// The fields of [`NpyFields`] collected in memory instead of files, for callers that hand them on as arrays
/// (the Python module): the same values in the same C order, so that each array has exactly the bytes of the
/// data of the `.npy` file of the same name. Holds every selected field of the grid at once.
#[derive(Debug, Clone, Default)]
pub struct MemoryFields {
    /// `{branch}_valid` per branch (0 = plus), `cells` values.
    pub valid: Vec<Vec<u8>>,
    /// `{branch}_q` per branch, `cells · n` values.
    pub q: Vec<Vec<f32>>,
    /// `{branch}_{measure}_p{k}`: ((branch, point, measure), values) for each selected measure.
    pub measures: Vec<((usize, usize, usize), Vec<f32>)>,
}

impl MemoryFields {
    /// Empty fields for `spec`; nothing is kept when `sel` selects no measure (as [`NpyFields`] writes none).
    pub fn new(spec: &SweepSpec, sel: &FieldSelection) -> MemoryFields {
        let mut out = MemoryFields::default();
        if !sel.any() {
            return out;
        }
        for b in 0..Branch::BOTH.len() {
            out.valid.push(Vec::new());
            out.q.push(Vec::new());
            for k in 0..spec.points.len() {
                for m in (0..MEASURES.len()).filter(|&m| sel.wants(m)) {
                    out.measures.push(((b, k, m), Vec::new()));
                }
            }
        }
        out
    }

    /// The values of measure `m` of point `k` on branch `b`, if it was selected.
    pub fn measure(&self, b: usize, k: usize, m: usize) -> Option<&[f32]> {
        self.measures
            .iter()
            .find(|(key, _)| *key == (b, k, m))
            .map(|(_, v)| v.as_slice())
    }
}

impl ChunkSink for MemoryFields {
    fn chunk(
        &mut self,
        spec: &SweepSpec,
        start: u64,
        cells: usize,
        data: &[f32],
    ) -> anyhow::Result<()> {
        let lay = spec.layout();
        let (mut sv, mut sq) = (Vec::new(), Vec::new());
        for (b, (v, q)) in self.valid.iter_mut().zip(self.q.iter_mut()).enumerate() {
            chunk_valid(data, b, cells, lay, &mut sv);
            v.extend_from_slice(&sv);
            chunk_q(spec, data, (b, start, cells), lay, &mut sq);
            q.extend_from_slice(&sq);
        }
        for ((b, k, m), w) in self.measures.iter_mut() {
            w.extend_from_slice(&data[lay.measure(*b, *k, *m) * cells..][..cells]);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::ChunkEngine;
    use crate::sweep::reference::Reference;
    use crate::sweep::SweepConfig;

    fn read<T: npyz::Deserialize>(path: &Path) -> (Vec<u64>, Vec<T>) {
        let f = npyz::NpyFile::new(std::io::BufReader::new(File::open(path).unwrap())).unwrap();
        (f.shape().to_vec(), f.into_vec().unwrap())
    }

    /// The in-memory fields hold exactly the values of the `.npy` files, over several chunks and two points.
    #[test]
    fn memory_fields_equal_the_npy_files() {
        let job = SweepConfig {
            target: Some([0.0, 2.2]),
            at: vec!["2:1.0".into(), "3:0.4".into()],
            grid: Some(crate::sweep::config::GridCounts::Each(vec![23, 17])),
            fields: Some(FieldSelection::parse("psi_dyn,s").unwrap()),
            ..SweepConfig::default()
        }
        .resolve()
        .unwrap();
        let spec = &job.spec;
        let dir = tempfile::tempdir().unwrap();
        let mut npy = NpyFields::create(dir.path(), spec, &job.fields).unwrap();
        let mut mem = MemoryFields::new(spec, &job.fields);
        let mut engine = Reference::new(spec);
        // 391 cells in chunks of 100: the sinks see four chunks
        for start in (0..spec.cells()).step_by(100) {
            let cells = 100.min(spec.cells() - start);
            engine
                .compute(spec, start as u64, cells, &mut |data| {
                    npy.chunk(spec, start as u64, cells, data)?;
                    mem.chunk(spec, start as u64, cells, data)
                })
                .unwrap();
        }
        npy.finish().unwrap();
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(mem.measures.len(), 2 * 2 * 2);
        for (b, branch) in Branch::BOTH.iter().enumerate() {
            let name = branch.name();
            let (shape, valid) = read::<u8>(&dir.path().join(format!("{name}_valid.npy")));
            assert_eq!(shape, vec![23, 17]);
            assert_eq!(valid, mem.valid[b]);
            assert!(valid.contains(&0) && valid.contains(&1));
            let (shape, q) = read::<f32>(&dir.path().join(format!("{name}_q.npy")));
            assert_eq!(shape, vec![23, 17, 4]);
            assert_eq!(bits(&q), bits(&mem.q[b]));
            for k in 0..2 {
                for (m, mname) in MEASURES.iter().enumerate() {
                    let path = dir.path().join(format!("{name}_{mname}_p{k}.npy"));
                    match mem.measure(b, k, m) {
                        Some(v) => assert_eq!(bits(&read::<f32>(&path).1), bits(v)),
                        None => assert!(!path.exists() && ![1, 4].contains(&m)),
                    }
                }
            }
        }
        assert!(MemoryFields::new(spec, &FieldSelection::None)
            .valid
            .is_empty());
    }
}
