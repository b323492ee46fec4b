//! The f64 twin of the capability kernel: every sample evaluated with the reference mathematics of
//! [`crate::cpu`] (the chain's frames for the tip, [`crate::cpu::measures::sweep_measures_arm`] for ψ⁺, ψ̄ and
//! s), rayon over the samples of a chunk, and the per-voxel reduction on the host in sample order (strictly
//! smaller values replace, so ties keep the smallest index whatever the chunking).

use nalgebra::DVector;
use rayon::prelude::*;

use crate::cpu::measures::sweep_measures_arm;
use crate::spec::capability::{CapabilityEngine, CapabilitySpec, Volumes, NO_SAMPLE};

/// One sample evaluated in f64.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    pub q: Vec<f64>,
    /// The tip position (world, m).
    pub tip: [f64; 3],
    /// s, ψ⁺, ψ̄ (the order of [`crate::spec::capability::MEASURES`]); ψ is +∞ where J is singular.
    pub values: [f64; 3],
}

/// Sample `i` of `spec`, in f64.
pub fn evaluate(spec: &CapabilitySpec, i: u64) -> Sample {
    let q = spec.q(i);
    let t = spec.arm.tip(&q);
    let dir = DVector::from_vec(vec![1.0, 0.0, 0.0]);
    let m = sweep_measures_arm(&spec.arm, &q, &[spec.point], &dir)[0];
    Sample {
        q,
        tip: [t[0], t[1], t[2]],
        values: [m[4], m[0], m[1]],
    }
}

/// The f64 engine: the volumes on the host, in f64 until they are read.
pub struct Twin {
    spec: CapabilitySpec,
    min: [Vec<f64>; 3],
    argmin: [Vec<u32>; 3],
    count: Vec<u32>,
    outside: u64,
    nonfinite: [u64; 3],
}

impl Twin {
    pub fn new(spec: &CapabilitySpec) -> Twin {
        let v = spec.grid.voxels();
        Twin {
            spec: spec.clone(),
            min: std::array::from_fn(|_| vec![f64::INFINITY; v]),
            argmin: std::array::from_fn(|_| vec![NO_SAMPLE; v]),
            count: vec![0; v],
            outside: 0,
            nonfinite: [0; 3],
        }
    }

    fn fold(&mut self, i: u64, voxel: Option<usize>, values: [f64; 3]) {
        let Some(v) = voxel else {
            self.outside += 1;
            return;
        };
        self.count[v] += 1;
        for m in 0..3 {
            let x = values[m];
            if !x.is_finite() {
                self.nonfinite[m] += 1;
            } else if x < self.min[m][v] {
                self.min[m][v] = x;
                self.argmin[m][v] = i as u32;
            }
        }
    }
}

impl CapabilityEngine for Twin {
    fn max_chunk(&self) -> usize {
        1 << 16
    }

    fn run(&mut self, start: u64, count: usize) -> anyhow::Result<()> {
        let spec = &self.spec;
        let rows: Vec<(Option<usize>, [f64; 3])> = (start..start + count as u64)
            .into_par_iter()
            .map(|i| {
                let s = evaluate(spec, i);
                (spec.grid.index(s.tip), s.values)
            })
            .collect();
        for (k, (voxel, values)) in rows.into_iter().enumerate() {
            self.fold(start + k as u64, voxel, values);
        }
        Ok(())
    }

    fn volumes(&mut self) -> anyhow::Result<Volumes> {
        let min = std::array::from_fn(|m| {
            self.min[m]
                .iter()
                .map(|&x| if x.is_finite() { x as f32 } else { f32::NAN })
                .collect()
        });
        Ok(Volumes {
            min,
            argmin: self.argmin.clone(),
            count: self.count.clone(),
            outside: self.outside,
            nonfinite: self.nonfinite,
        })
    }
}
