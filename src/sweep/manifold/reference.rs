//! The f64 twin as a [`ManifoldEngine`]: every sample of a chunk by [`crate::cpu::manifold::sample`], in
//! parallel over the samples (rayon), its results rounded to f32 as [`ManifoldChunk`] holds them.

use rayon::prelude::*;

use crate::cpu::manifold::{sample, Outcome};
use crate::spec::manifold::{
    ManifoldChunk, ManifoldEngine, ManifoldSpec, STATUS_NOT_CONVERGED, STATUS_OUTSIDE_LIMITS,
    STATUS_SINGULAR, STATUS_VALID,
};
use crate::spec::MEASURES;

/// Most samples per chunk of the twin (a chunk's results are a few MB).
pub const TWIN_CHUNK: usize = 1 << 14;

/// The f64 engine of a manifold sweep.
#[derive(Debug, Clone)]
pub struct Twin {
    chunk: usize,
}

impl Twin {
    pub fn new() -> Twin {
        Twin { chunk: TWIN_CHUNK }
    }

    /// The twin with chunks of at most `chunk` samples (the tests vary it).
    pub fn with_chunk(chunk: usize) -> Twin {
        Twin {
            chunk: chunk.max(1),
        }
    }
}

impl Default for Twin {
    fn default() -> Self {
        Twin::new()
    }
}

/// One sample's status code, configuration and values.
fn one(spec: &ManifoldSpec, i: u64) -> (u8, Vec<f64>, Vec<[f64; 5]>) {
    let (outcome, q) = sample(&spec.problem(), &spec.start(i));
    match outcome {
        Outcome::Valid(v) => (STATUS_VALID, q, v),
        Outcome::NotConverged => (STATUS_NOT_CONVERGED, q, Vec::new()),
        Outcome::OutsideLimits => (STATUS_OUTSIDE_LIMITS, q, Vec::new()),
        Outcome::Singular => (STATUS_SINGULAR, q, Vec::new()),
    }
}

impl ManifoldEngine for Twin {
    fn max_chunk(&self) -> usize {
        self.chunk
    }

    fn run(
        &mut self,
        spec: &ManifoldSpec,
        start: u64,
        count: usize,
    ) -> anyhow::Result<ManifoldChunk> {
        let rows: Vec<_> = (0..count as u64)
            .into_par_iter()
            .map(|k| one(spec, start + k))
            .collect();
        let points = spec.points.len();
        let mut out = ManifoldChunk {
            start,
            status: Vec::with_capacity(count),
            q: Vec::with_capacity(count * spec.arm.n()),
            values: Vec::with_capacity(count * points * MEASURES.len()),
        };
        for (status, q, v) in rows {
            out.status.push(status);
            out.q.extend(q.iter().map(|&x| x as f32));
            if v.is_empty() {
                out.values
                    .extend(std::iter::repeat_n(f32::NAN, points * MEASURES.len()));
            } else {
                out.values.extend(v.iter().flatten().map(|&x| x as f32));
            }
        }
        Ok(out)
    }
}
