//! The sweep driver shared by `forcesweep sweep`, `validate` and `bench`: a grid over the redundant space is cut
//! into chunks, each chunk is computed by an engine (the WGSL kernel, or the f64 reference with rayon) into one
//! field-major f32 block, and the block is streamed into exact reductions and `.npy` writers. Memory stays
//! bounded by the chunk size whatever the grid size.
//!
//! Field layout of a chunk: see [`Layout`]; `data[f·cells + c]`. Outside 𝒜 every field but `valid` is NaN;
//! where J is singular ψ and ψ_F are +∞.
//!
//! Reductions are exact and deterministic: min/argmin (ties go to the smaller flat index), max over finite
//! values, counts, and a mean summed in f64 in cell order. `cells_within_1_2_min` counts cells with
//! value ≤ 1.2·min (in f64 from the f32 values); it keeps the candidates within 1.2× of the running minimum and
//! falls back to a second, counting pass over the grid when they would exceed a memory budget.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context};
use indicatif::{ProgressBar, ProgressStyle};
use nalgebra::Vector2;
use npyz::WriterBuilder;
use rayon::prelude::*;
use serde::Serialize;

use crate::cpu::ik::{solve_last_two, Branch, Grid};
use crate::cpu::measures::sweep_measures;
use crate::cpu::BodyPoint;
use crate::gpu::sweep::SweepKernel;
use crate::model::Model;

/// The measures of a sweep, in field order.
pub const MEASURES: [&str; 5] = ["psi_pinv", "psi_dyn", "psi_f_pinv", "psi_f_dyn", "s"];

/// Field layout of a computed chunk (both engines; keep in sync with the header of shaders/sweep.wgsl): first
/// the measures, field (b·points + k)·5 + m for branch b (0 = plus), point k and measure m of [`MEASURES`];
/// then, with `aux`, 10·points + 3b + [valid (1/0), q_{n−1}, q_n].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Layout {
    pub points: usize,
    pub aux: bool,
}

impl Layout {
    pub fn measure(&self, b: usize, p: usize, m: usize) -> usize {
        (b * self.points + p) * MEASURES.len() + m
    }

    /// The `valid` field of branch b (only with `aux`).
    pub fn valid(&self, b: usize) -> usize {
        assert!(self.aux, "the valid mask is an auxiliary field");
        2 * MEASURES.len() * self.points + 3 * b
    }

    /// The solved joint q_{n−1} (j = 0) or q_n (j = 1) of branch b (only with `aux`).
    pub fn q(&self, b: usize, j: usize) -> usize {
        self.valid(b) + 1 + j
    }

    pub fn fields(&self) -> usize {
        2 * MEASURES.len() * self.points + if self.aux { 6 } else { 0 }
    }
}

/// What to sweep.
#[derive(Debug, Clone)]
pub struct SweepSpec {
    pub model: Model,
    pub target: Vector2<f64>,
    pub grid: Grid,
    pub points: Vec<BodyPoint>,
    pub force_dir: Vector2<f64>,
}

impl SweepSpec {
    /// Checks the spec against the arm; errors name the flag.
    pub fn validate(&self) -> anyhow::Result<()> {
        let n = self.model.n();
        if n < 3 {
            bail!("--arm: a sweep of the redundant space needs at least 3 links, the arm has {n}");
        }
        if self.grid.axes.len() != n - 2 {
            bail!(
                "--grid: {} axes given, the {n}-link arm has {} free joints q1…q{}",
                self.grid.axes.len(),
                n - 2,
                n - 2
            );
        }
        for (k, a) in self.grid.axes.iter().enumerate() {
            if a.count == 0 {
                bail!("--grid: axis {} (q{}) has 0 cells", k + 1, k + 1);
            }
            if a.count > u32::MAX as usize {
                bail!(
                    "--grid: axis {} (q{}) has {} cells, more than 2³² − 1",
                    k + 1,
                    k + 1,
                    a.count
                );
            }
            if !(a.lo.is_finite() && a.hi.is_finite()) || a.lo > a.hi {
                bail!(
                    "--range: [{}, {}] for q{} must be finite with LO ≤ HI",
                    a.lo,
                    a.hi,
                    k + 1
                );
            }
        }
        self.grid
            .axes
            .iter()
            .try_fold(1usize, |acc, a| acc.checked_mul(a.count))
            .ok_or_else(|| anyhow::anyhow!("--grid: the number of cells overflows"))?;
        if !(self.target.x.is_finite() && self.target.y.is_finite()) {
            bail!("--target: not finite");
        }
        let d = self.force_dir;
        if !(d.x.is_finite() && d.y.is_finite()) || d.norm() == 0.0 {
            bail!(
                "--force-dir {},{}: must be a finite non-zero direction",
                d.x,
                d.y
            );
        }
        if self.points.is_empty() {
            bail!("--at: give at least one force point (or --body K)");
        }
        for p in &self.points {
            if p.link >= n
                || !p.dist.is_finite()
                || p.dist < 0.0
                || p.dist > self.model.links[p.link].length
            {
                bail!(
                    "--at {}:{}: not a point of the {n}-link arm",
                    p.link + 1,
                    p.dist
                );
            }
        }
        Ok(())
    }

    pub fn cells(&self) -> usize {
        self.grid.cells()
    }

    /// The full layout (with the auxiliary fields), as the CPU path produces it.
    pub fn layout(&self) -> Layout {
        Layout {
            points: self.points.len(),
            aux: true,
        }
    }
}

/// Who computes the chunks.
pub enum Engine<'g> {
    Gpu(Box<SweepKernel<'g>>),
    /// The f64 reference, in parallel over cells with rayon; results rounded to f32 for the same layout.
    Cpu,
}

/// Cells per chunk on the CPU path.
const CPU_CHUNK: usize = 1 << 16;

impl Engine<'_> {
    pub fn max_chunk(&self) -> usize {
        match self {
            Engine::Gpu(k) => k.max_chunk(),
            Engine::Cpu => CPU_CHUNK,
        }
    }

    /// The layout of the chunks this engine produces for `spec`.
    pub fn layout(&self, spec: &SweepSpec) -> Layout {
        match self {
            Engine::Gpu(k) => k.layout(),
            Engine::Cpu => spec.layout(),
        }
    }

    /// Computes a chunk and hands it to `f` (see [`Layout`]).
    pub fn compute(
        &mut self,
        spec: &SweepSpec,
        start: u64,
        cells: usize,
        f: &mut dyn FnMut(&[f32]) -> anyhow::Result<()>,
    ) -> anyhow::Result<()> {
        match self {
            Engine::Gpu(k) => k.compute(spec, start, cells, f),
            Engine::Cpu => f(&cpu_chunk(spec, start, cells)),
        }
    }
}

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

/// Exact running statistics of one field (one branch, point and measure) over 𝒜.
#[derive(Debug, Clone)]
pub struct Stat {
    pub min: f32,
    pub argmin: Option<u64>,
    pub q_at_min: Vec<f64>,
    pub max: f32,
    pub valid: u64,
    pub nonfinite: u64,
    sum: f64,
    cands: Vec<f32>,
    within: Option<u64>,
}

impl Stat {
    fn new() -> Stat {
        Stat {
            min: f32::INFINITY,
            argmin: None,
            q_at_min: Vec::new(),
            max: f32::NEG_INFINITY,
            valid: 0,
            nonfinite: 0,
            sum: 0.0,
            cands: Vec::new(),
            within: None,
        }
    }

    fn threshold(&self) -> f64 {
        1.2 * self.min as f64
    }

    /// Mean over the finite values.
    pub fn mean(&self) -> f64 {
        let finite = self.valid - self.nonfinite;
        if finite == 0 {
            f64::NAN
        } else {
            self.sum / finite as f64
        }
    }

    /// Cells with value ≤ 1.2·min, once known.
    pub fn within_1_2_min(&self) -> Option<u64> {
        self.within
    }
}

/// The outcome of a sweep: one [`Stat`] per (point, branch, measure), indexed by [`SweepResult::stat`].
#[derive(Debug, Clone)]
pub struct SweepResult {
    pub stats: Vec<Stat>,
    pub points: usize,
    pub elapsed_s: f64,
    pub passes: usize,
}

impl SweepResult {
    pub fn stat(&self, point: usize, branch: usize, measure: usize) -> &Stat {
        &self.stats[(point * 2 + branch) * MEASURES.len() + measure]
    }
}

/// Cells per block of the candidate scan: blocks whose minimum exceeds 1.2·min are skipped.
const BLOCK: usize = 4096;

/// Folds one field of a chunk into its statistic. Fields are NaN exactly outside 𝒜, so the value alone tells
/// validity; +∞ (singular J) counts as a valid, non-finite cell.
fn reduce_field(
    st: &mut Stat,
    spec: &SweepSpec,
    start: u64,
    cells: usize,
    data: &[f32],
    field: usize,
    branch: Branch,
) {
    let vals = &data[field * cells..][..cells];
    let (mut valid, mut nonfinite, mut sum, mut max) = (0u64, 0u64, 0f64, st.max);
    let mut local_min = (f32::INFINITY, usize::MAX);
    let mut block_min = Vec::with_capacity(cells.div_ceil(BLOCK));
    for (bi, block) in vals.chunks(BLOCK).enumerate() {
        let mut bmin = f32::INFINITY;
        for (o, &v) in block.iter().enumerate() {
            if v.is_nan() {
                continue;
            }
            valid += 1;
            if v == f32::INFINITY {
                nonfinite += 1;
                continue;
            }
            sum += v as f64;
            max = max.max(v);
            if v < bmin {
                bmin = v;
                if v < local_min.0 {
                    local_min = (v, bi * BLOCK + o);
                }
            }
        }
        block_min.push(bmin);
    }
    st.valid += valid;
    st.nonfinite += nonfinite;
    st.sum += sum;
    st.max = max;
    let old_min = st.min;
    if local_min.0 < st.min {
        let c = local_min.1;
        st.min = local_min.0;
        st.argmin = Some(start + c as u64);
        // the configuration at the minimum, solved in f64 from the grid cell
        let free = spec.grid.q_free(start as usize + c);
        st.q_at_min = solve_last_two(&spec.model, &free, spec.target, branch).unwrap_or_default();
    }
    let t = st.threshold();
    if st.min < old_min {
        st.cands.retain(|&v| (v as f64) <= t);
    }
    for (bi, block) in vals.chunks(BLOCK).enumerate() {
        if (block_min[bi] as f64) <= t {
            st.cands
                .extend(block.iter().copied().filter(|&v| (v as f64) <= t));
        }
    }
}

/// Candidate values kept for `cells_within_1_2_min` before falling back to a counting pass (floats, all
/// statistics together): 64 Mi floats, 256 MiB.
pub const CANDIDATE_BUDGET: usize = 64 << 20;

/// Streaming consumer of chunks (the `.npy` writers).
pub trait ChunkSink {
    fn chunk(
        &mut self,
        spec: &SweepSpec,
        start: u64,
        cells: usize,
        data: &[f32],
    ) -> anyhow::Result<()>;
}

fn progress(total: u64, show: bool, msg: &str) -> ProgressBar {
    if !show {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(total);
    bar.set_style(
        ProgressStyle::with_template(
            "{msg} [{bar:40}] {human_pos}/{human_len} cells ({per_sec}, eta {eta})",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    bar.set_message(msg.to_string());
    bar
}

/// Calls `f` for every chunk of the grid in order. On the GPU the next chunk computes while `f` reduces the
/// current one.
fn for_each_chunk(
    spec: &SweepSpec,
    engine: &mut Engine,
    bar: &ProgressBar,
    mut f: impl FnMut(u64, usize, &[f32]) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    let total = spec.cells() as u64;
    let chunk = engine.max_chunk() as u64;
    let chunks: Vec<(u64, usize)> = (0..total.div_ceil(chunk))
        .map(|i| (i * chunk, chunk.min(total - i * chunk) as usize))
        .collect();
    let context =
        |&(start, cells): &(u64, usize)| format!("cells {start}..{}", start + cells as u64);
    match engine {
        Engine::Gpu(k) => {
            if let Some(first) = chunks.first() {
                k.submit(0, spec, first.0, first.1);
            }
            for (i, ch) in chunks.iter().enumerate() {
                if let Some(next) = chunks.get(i + 1) {
                    k.submit((i + 1) % 2, spec, next.0, next.1);
                }
                k.finish(i % 2, &mut |data| f(ch.0, ch.1, data))
                    .with_context(|| context(ch))?;
                bar.inc(ch.1 as u64);
            }
        }
        Engine::Cpu => {
            for ch in &chunks {
                f(ch.0, ch.1, &cpu_chunk(spec, ch.0, ch.1)).with_context(|| context(ch))?;
                bar.inc(ch.1 as u64);
            }
        }
    }
    Ok(())
}

/// Runs a sweep: computes every chunk, reduces it, and hands it to `sinks`.
pub fn run(
    spec: &SweepSpec,
    engine: &mut Engine,
    sinks: &mut [&mut dyn ChunkSink],
    show_progress: bool,
) -> anyhow::Result<SweepResult> {
    run_with_budget(spec, engine, sinks, show_progress, CANDIDATE_BUDGET)
}

/// [`run`] with an explicit candidate budget (floats) for `cells_within_1_2_min`; past it, a second pass counts.
pub fn run_with_budget(
    spec: &SweepSpec,
    engine: &mut Engine,
    sinks: &mut [&mut dyn ChunkSink],
    show_progress: bool,
    budget: usize,
) -> anyhow::Result<SweepResult> {
    spec.validate()?;
    let t0 = Instant::now();
    let np = spec.points.len();
    let nm = MEASURES.len();
    let mut stats = vec![Stat::new(); np * 2 * nm];
    let mut overflow = false;
    let lay = engine.layout(spec);
    if !sinks.is_empty() && !lay.aux {
        bail!("writing fields needs the auxiliary fields (valid masks, solved joints)");
    }
    let bar = progress(spec.cells() as u64, show_progress, "sweep");
    for_each_chunk(spec, engine, &bar, |start, cells, data| {
        // one statistic per task; each scans its field in cell order, so results do not depend on threads
        stats.par_iter_mut().enumerate().for_each(|(i, st)| {
            let (p, b, m) = (i / (2 * nm), (i / nm) % 2, i % nm);
            reduce_field(
                st,
                spec,
                start,
                cells,
                data,
                lay.measure(b, p, m),
                Branch::BOTH[b],
            );
        });
        if !overflow && stats.iter().map(|s| s.cands.len()).sum::<usize>() > budget {
            overflow = true;
        }
        if overflow {
            for s in stats.iter_mut() {
                s.cands = Vec::new();
            }
        }
        for sink in sinks.iter_mut() {
            sink.chunk(spec, start, cells, data)?;
        }
        Ok(())
    })?;
    bar.finish_and_clear();
    let mut passes = 1;
    if overflow {
        // second pass: count against the final minima
        passes = 2;
        let mut counts = vec![0u64; stats.len()];
        let thresholds: Vec<f64> = stats.iter().map(Stat::threshold).collect();
        let bar = progress(spec.cells() as u64, show_progress, "count ≤ 1.2·min");
        for_each_chunk(spec, engine, &bar, |_, cells, data| {
            counts.par_iter_mut().enumerate().for_each(|(i, cnt)| {
                let (p, b, m) = (i / (2 * nm), (i / nm) % 2, i % nm);
                let vals = &data[lay.measure(b, p, m) * cells..][..cells];
                // NaN (outside 𝒜) compares false
                *cnt += vals
                    .iter()
                    .filter(|&&v| (v as f64) <= thresholds[i])
                    .count() as u64;
            });
            Ok(())
        })?;
        bar.finish_and_clear();
        for (s, c) in stats.iter_mut().zip(counts) {
            s.within = Some(c);
        }
    } else {
        for s in stats.iter_mut() {
            let t = s.threshold();
            s.within = Some(s.cands.iter().filter(|&&v| (v as f64) <= t).count() as u64);
            s.cands = Vec::new();
        }
    }
    Ok(SweepResult {
        stats,
        points: np,
        elapsed_s: t0.elapsed().as_secs_f64(),
        passes,
    })
}

/// Which field files `sweep` writes.
#[derive(Debug, Clone, PartialEq)]
pub enum FieldSelection {
    All,
    None,
    Only(Vec<usize>),
}

impl FieldSelection {
    pub fn parse(text: &str) -> anyhow::Result<FieldSelection> {
        match text {
            "all" => Ok(FieldSelection::All),
            "none" => Ok(FieldSelection::None),
            list => {
                let mut idx = Vec::new();
                for name in list.split(',') {
                    let name = name.trim();
                    match MEASURES.iter().position(|m| *m == name) {
                        Some(i) => idx.push(i),
                        None => bail!(
                            "--fields {text}: unknown measure {name:?} (all, none, or a list of {})",
                            MEASURES.join(", ")
                        ),
                    }
                }
                Ok(FieldSelection::Only(idx))
            }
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

/// An output directory written atomically: everything goes into a temporary sibling, renamed over the target
/// only when complete. An existing target is replaced only with `force`.
pub struct AtomicDir {
    target: PathBuf,
    tmp: PathBuf,
    force: bool,
}

impl AtomicDir {
    pub fn create(target: &Path, force: bool) -> anyhow::Result<AtomicDir> {
        if target.exists() && !force {
            bail!(
                "--out {}: already exists (add --force to replace it)",
                target.display()
            );
        }
        let parent = target
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        std::fs::create_dir_all(parent)
            .with_context(|| format!("--out: cannot create {}", parent.display()))?;
        let name = target
            .file_name()
            .ok_or_else(|| anyhow::anyhow!("--out {}: not a directory name", target.display()))?
            .to_string_lossy()
            .into_owned();
        let tmp = parent.join(format!(".{name}.partial-{}", std::process::id()));
        if tmp.exists() {
            std::fs::remove_dir_all(&tmp)?;
        }
        std::fs::create_dir(&tmp)
            .with_context(|| format!("--out: cannot create {}", tmp.display()))?;
        Ok(AtomicDir {
            target: target.to_path_buf(),
            tmp,
            force,
        })
    }

    /// Where to write the files.
    pub fn path(&self) -> &Path {
        &self.tmp
    }

    /// Moves the finished directory into place.
    pub fn commit(self) -> anyhow::Result<PathBuf> {
        if self.target.exists() {
            if !self.force {
                bail!(
                    "--out {}: appeared while running (add --force to replace it)",
                    self.target.display()
                );
            }
            let old = PathBuf::from(format!("{}.old", self.tmp.display()));
            std::fs::rename(&self.target, &old)?;
            std::fs::rename(&self.tmp, &self.target)?;
            std::fs::remove_dir_all(&old)?;
        } else {
            std::fs::rename(&self.tmp, &self.target)
                .with_context(|| format!("cannot move the results to {}", self.target.display()))?;
        }
        Ok(self.target.clone())
    }
}

impl Drop for AtomicDir {
    fn drop(&mut self) {
        // an unfinished run leaves nothing behind
        if self.tmp.exists() {
            let _ = std::fs::remove_dir_all(&self.tmp);
        }
    }
}

/// One statistic as written to `summary.json` (`null` where no cell of 𝒜 has a finite value).
#[derive(Debug, Clone, Serialize)]
pub struct StatJson {
    pub min: Option<f64>,
    /// Grid multi-index of the minimum (ties: the smallest flat index).
    pub argmin: Option<Vec<usize>>,
    /// All n joints at the minimum.
    pub q_at_min: Option<Vec<f64>>,
    pub max: Option<f64>,
    pub mean: Option<f64>,
    pub valid_cells: u64,
    /// Cells of 𝒜 where the value is +∞ (J singular in f32).
    pub nonfinite_cells: u64,
    pub cells_within_1_2_min: u64,
}

impl StatJson {
    pub fn new(st: &Stat, grid: &Grid) -> StatJson {
        let has = st.argmin.is_some();
        StatJson {
            min: has.then_some(st.min as f64),
            argmin: st.argmin.map(|a| grid.unravel(a as usize)),
            q_at_min: has.then(|| st.q_at_min.clone()),
            max: has.then_some(st.max as f64),
            mean: has.then(|| st.mean()),
            valid_cells: st.valid,
            nonfinite_cells: st.nonfinite,
            cells_within_1_2_min: st.within_1_2_min().unwrap_or(0),
        }
    }
}

/// The results of one force point: per branch, per measure.
#[derive(Debug, Clone, Serialize)]
pub struct PointJson {
    pub index: usize,
    /// Link from 1, as on the command line.
    pub link: usize,
    pub dist: f64,
    pub plus: std::collections::BTreeMap<&'static str, StatJson>,
    pub minus: std::collections::BTreeMap<&'static str, StatJson>,
}

/// Per-point results of a sweep in the form of `summary.json`.
pub fn results_json(spec: &SweepSpec, res: &SweepResult) -> Vec<PointJson> {
    spec.points
        .iter()
        .enumerate()
        .map(|(k, pt)| {
            let branch = |b: usize| {
                MEASURES
                    .iter()
                    .enumerate()
                    .map(|(m, name)| (*name, StatJson::new(res.stat(k, b, m), &spec.grid)))
                    .collect()
            };
            PointJson {
                index: k,
                link: pt.link + 1,
                dist: pt.dist,
                plus: branch(0),
                minus: branch(1),
            }
        })
        .collect()
}

/// One field of a sweep (branch `b`, point `p`, measure `m`) collected into memory in C order — for maps drawn
/// beside other results (e.g. the s map under a simulated path). Needs the engine's layout to hold the field.
pub fn collect_field(
    spec: &SweepSpec,
    engine: &mut Engine,
    b: usize,
    p: usize,
    m: usize,
) -> anyhow::Result<Vec<f32>> {
    spec.validate()?;
    let lay = engine.layout(spec);
    let mut out = vec![f32::NAN; spec.cells()];
    for_each_chunk(
        spec,
        engine,
        &ProgressBar::hidden(),
        |start, cells, data| {
            out[start as usize..start as usize + cells]
                .copy_from_slice(&data[lay.measure(b, p, m) * cells..][..cells]);
            Ok(())
        },
    )?;
    Ok(out)
}
