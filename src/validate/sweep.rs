//! GPU-vs-f64 validation of the sweep kernel, shared by `forcesweep validate` and the tests.
//!
//! Random arms (n cycling through 3…8, parameters from [`Model::random`]), each with a reachable random target,
//! a random force direction and one to three random force points, are swept over a grid of about `cells` cells
//! on the GPU (f32) and cell by cell with the f64 reference ([`crate::sweep::cpu_cell`]). Every cell and branch
//! is compared, except where an f32 answer is ill-conditioned, by this rule (stated in `docs/gpu.md`):
//!
//! - **boundary of 𝒜**: |c| > 1 − [`BOUNDARY_MARGIN`], with c = cos q_n of the two-link closure in f64. There
//!   the last two links are nearly stretched or folded; acos has slope 1/√(1 − c²), so the f32 rounding of c
//!   (~1e-7) is amplified without bound, and the two paths may even disagree on whether the cell is in 𝒜.
//! - **near-singular J**: σ_min/σ_max(J) < [`SINGULAR_MARGIN`] at the f64 configuration; ψ involves (J Jᵀ)⁻¹, whose
//!   f32 rounding error grows like κ(J)².
//!
//! Errors: the solved joints q_{n−1}, q_n as absolute angle differences (rad, modulo 2π). For each measure two
//! errors, both held to the tolerance: relative — to the f64 value for ψ and s, to ψ at the same cell for ψ_F
//! (ψ_F ≤ ψ by Lemma 6, and ψ_F itself passes through 0) — over cells whose value is at least [`SMALL_VALUE`] of
//! the field's largest value; and normwise — the error over the field's largest value — over every compared
//! cell.

use nalgebra::Vector2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::cpu::dynamics::inertia;
use crate::cpu::ik::{closure_cosine, wrap_angle, Axis, Grid};
use crate::cpu::inverse::condition_ratio;
use crate::cpu::kinematics::{jacobian, tip};
use crate::cpu::BodyPoint;
use crate::gpu::sweep::SweepKernel;
use crate::gpu::Gpu;
use crate::model::Model;
use crate::spec::ChunkEngine;
use crate::sweep::{cpu_cell, SweepSpec, MEASURES};

/// Cells with |c| > 1 − this are excluded (boundary of 𝒜).
pub const BOUNDARY_MARGIN: f64 = 1e-3;
/// Cells with σ_min/σ_max(J) below this are excluded (near-singular J).
pub const SINGULAR_MARGIN: f64 = 0.02;

/// Values below this fraction of their field's largest value get only the normwise check: near the zeros of a
/// measure (its valleys) f32 cancellation makes a relative error meaningless, while the error relative to the
/// field's scale stays ~1e-6.
pub const SMALL_VALUE: f64 = 1e-1;

/// The compared quantities: the two solved joints, then [`MEASURES`].
pub const QUANTITIES: [&str; 7] = [
    "q_n-1",
    "q_n",
    "psi_pinv",
    "psi_dyn",
    "psi_f_pinv",
    "psi_f_dyn",
    "s",
];

/// Tolerance of the solved joints (rad).
pub const JOINT_TOLERANCE: f64 = 1e-4;
/// Tolerance of the measures at well-conditioned cells.
pub const MEASURE_TOLERANCE: f64 = 5e-5;
/// f32 unit roundoff.
pub const EPS_F32: f64 = f32::EPSILON as f64 / 2.0;
/// Factor on ε₃₂·κ in the condition-aware tolerance.
pub const CONDITION_FACTOR: f64 = 16.0;

/// The tolerance of a measure at a cell whose governing condition number is `kappa`:
/// max([`MEASURE_TOLERANCE`], [`CONDITION_FACTOR`] · ε₃₂ · κ). κ is κ(J)² for ψ⁺ and ψ_F⁺ (they go through
/// (J Jᵀ)⁻¹), κ(H) for s (H⁻¹), and κ(J)²·κ(H) for ψ̄ and ψ_F̄ (both).
pub fn measure_tolerance(kappa: f64) -> f64 {
    MEASURE_TOLERANCE.max(CONDITION_FACTOR * EPS_F32 * kappa)
}

/// Tolerance per quantity at well-conditioned cells (same order as [`QUANTITIES`]).
pub const TOLERANCES: [f64; 7] = [
    JOINT_TOLERANCE,
    JOINT_TOLERANCE,
    MEASURE_TOLERANCE,
    MEASURE_TOLERANCE,
    MEASURE_TOLERANCE,
    MEASURE_TOLERANCE,
    MEASURE_TOLERANCE,
];

/// Where the largest error of a quantity was found.
#[derive(Debug, Clone, Serialize)]
pub struct Worst {
    pub arm: usize,
    pub n: usize,
    pub branch: &'static str,
    pub point: usize,
    /// Grid multi-index of the cell.
    pub cell: Vec<usize>,
    pub gpu: f64,
    pub reference: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct QuantityReport {
    pub quantity: &'static str,
    /// Largest relative error (absolute, in rad, for the joints) over the cells with a value of at least
    /// [`SMALL_VALUE`] × the field's largest value.
    pub max_error: f64,
    /// Largest error relative to the field's largest value, over all compared cells (0 for the joints).
    pub max_normwise: f64,
    /// Largest error over its cell's tolerance (relative and normwise); the quantity passes when ≤ 1.
    pub max_ratio: f64,
    /// The tolerance at well-conditioned cells.
    pub tolerance: f64,
    pub pass: bool,
    pub compared: u64,
    /// Cells left to the normwise check only (value below [`SMALL_VALUE`] × the field's largest value).
    pub small_values: u64,
    /// The cell with the largest error-to-tolerance ratio.
    pub worst: Option<Worst>,
}

#[derive(Debug, Clone, Serialize)]
pub struct Report {
    pub adapter: String,
    pub seed: u64,
    pub arms: usize,
    /// Cell-branches compared (inside 𝒜 on both paths, away from the excluded regions).
    pub compared: u64,
    pub excluded_boundary: u64,
    pub excluded_singular: u64,
    /// Cell-branches outside 𝒜 on both paths.
    pub outside: u64,
    /// Cells classified differently (in 𝒜 on one path only) away from the boundary margin: must be 0.
    pub validity_mismatches: u64,
    /// Non-finite GPU values at compared cells: must be 0.
    pub nonfinite: u64,
    pub quantities: Vec<QuantityReport>,
    pub pass: bool,
}

/// The sweep of arm `k` of a validation run with `seed`: arm 0 is the paper's case (the paper arm, tip at
/// [0, 2.2], A_F at the end of link 2, F₀ along x); the others are random.
pub fn random_spec(seed: u64, k: usize, cells: usize) -> SweepSpec {
    if k == 0 {
        let model = Model::paper();
        let per_axis = ((cells as f64).sqrt().round() as usize).max(2);
        let axis = Axis {
            lo: -std::f64::consts::PI,
            hi: std::f64::consts::PI,
            count: per_axis,
        };
        return SweepSpec {
            points: vec![BodyPoint::end_of(&model, 1)],
            model,
            target: Vector2::new(0.0, 2.2),
            grid: Grid {
                axes: vec![axis; 2],
            },
            force_dir: Vector2::new(1.0, 0.0),
        };
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed.wrapping_mul(1_000_003).wrapping_add(k as u64));
    let n = 3 + k % 6;
    let model = Model::random(&mut rng, n);
    let q: Vec<f64> = (0..n).map(|_| rng.gen_range(-3.0..3.0)).collect();
    let target = tip(&model, &q);
    let per_axis = ((cells as f64).powf(1.0 / (n - 2) as f64).round() as usize).max(2);
    let grid = Grid {
        axes: vec![
            Axis {
                lo: -std::f64::consts::PI,
                hi: std::f64::consts::PI,
                count: per_axis,
            };
            n - 2
        ],
    };
    let points = (0..rng.gen_range(1..=3))
        .map(|_| {
            let link = rng.gen_range(0..n);
            BodyPoint {
                link,
                dist: rng.gen_range(0.05..=1.0) * model.links[link].length,
            }
        })
        .collect();
    let a: f64 = rng.gen_range(0.0..std::f64::consts::TAU);
    SweepSpec {
        model,
        target,
        grid,
        points,
        force_dir: Vector2::new(a.cos(), a.sin()),
    }
}

/// Runs the validation on `arms` random arms.
pub fn run(gpu: &Gpu, seed: u64, arms: usize, cells: usize) -> anyhow::Result<Report> {
    let mut rep = Report {
        adapter: gpu.describe(),
        seed,
        arms,
        compared: 0,
        excluded_boundary: 0,
        excluded_singular: 0,
        outside: 0,
        validity_mismatches: 0,
        nonfinite: 0,
        quantities: QUANTITIES
            .iter()
            .zip(TOLERANCES)
            .map(|(q, t)| QuantityReport {
                quantity: q,
                max_error: 0.0,
                max_normwise: 0.0,
                max_ratio: 0.0,
                tolerance: t,
                pass: true,
                compared: 0,
                small_values: 0,
                worst: None,
            })
            .collect(),
        pass: true,
    };
    let bar = crate::util::progress::bar(arms as u64, "validate sweeps", "arms", true);
    for k in 0..arms {
        bar.inc(1);
        let spec = random_spec(seed, k, cells);
        spec.validate()?;
        let total = spec.cells();
        let mut kernel = SweepKernel::new(gpu, &spec, true)?;
        let fields = kernel.layout().fields();
        let mut got = vec![0f32; fields * total];
        let mut start = 0;
        while start < total {
            let c = kernel.max_chunk().min(total - start);
            kernel.compute(&spec, start as u64, c, &mut |data| {
                for f in 0..fields {
                    got[f * total + start..][..c].copy_from_slice(&data[f * c..][..c]);
                }
                Ok(())
            })?;
            start += c;
        }
        compare(&spec, k, &got, &mut rep);
    }
    bar.finish_and_clear();
    for q in rep.quantities.iter_mut() {
        q.pass = q.max_ratio <= 1.0;
    }
    // a validation that compared nothing does not pass
    rep.pass = rep.quantities.iter().all(|q| q.pass)
        && rep.validity_mismatches == 0
        && rep.nonfinite == 0
        && rep.compared > 0;
    Ok(rep)
}

struct Cmp {
    arm: usize,
    branch: usize,
    point: usize,
    cell: usize,
    /// index into [`QUANTITIES`]
    quantity: usize,
    gpu: f64,
    reference: f64,
    /// denominator of the relative error (None: value too small for a relative error)
    rel_scale: Option<f64>,
    /// the quantity's tolerance at this cell
    tol: f64,
}

fn compare(spec: &SweepSpec, arm: usize, got: &[f32], rep: &mut Report) {
    let mut cmps: Vec<Cmp> = Vec::new();
    for cell in 0..spec.cells() {
        compare_cell(spec, arm, got, cell, rep, &mut cmps);
    }
    score(spec, &cmps, rep);
}

/// The comparisons of one cell, both branches: counted as excluded, outside 𝒜 or compared (then pushed onto
/// `cmps`, the joints and every measure with its tolerance).
fn compare_cell(
    spec: &SweepSpec,
    arm: usize,
    got: &[f32],
    cell: usize,
    rep: &mut Report,
    cmps: &mut Vec<Cmp>,
) {
    let (np, lay, total) = (spec.points.len(), spec.layout(), spec.cells());
    let free = spec.grid.q_free(cell);
    let c = closure_cosine(&spec.model, &free, spec.target);
    let reference = cpu_cell(spec, cell);
    for b in 0..2 {
        let fv = lay.valid(b);
        let g = |f: usize| got[f * total + cell] as f64;
        let ref_valid = reference[fv] == 1.0;
        let gpu_valid = g(fv) == 1.0;
        if c.abs() > 1.0 - BOUNDARY_MARGIN && c.abs() <= 1.0 + BOUNDARY_MARGIN {
            rep.excluded_boundary += 1;
            continue;
        }
        if ref_valid != gpu_valid {
            rep.validity_mismatches += 1;
            continue;
        }
        if !ref_valid {
            rep.outside += 1;
            // outside 𝒜 every field but `valid` must be NaN
            let fields = (0..np).flat_map(|p| (0..MEASURES.len()).map(move |m| (p, m)));
            if fields
                .map(|(p, m)| lay.measure(b, p, m))
                .chain([lay.q(b, 0), lay.q(b, 1)])
                .any(|f| !g(f).is_nan())
            {
                rep.nonfinite += 1;
            }
            continue;
        }
        let mut q = free.clone();
        q.extend([reference[lay.q(b, 0)], reference[lay.q(b, 1)]]);
        if condition_ratio(&jacobian(&spec.model, &q)) < SINGULAR_MARGIN {
            rep.excluded_singular += 1;
            continue;
        }
        rep.compared += 1;
        push_comparisons(spec, arm, cell, b, &q, &reference, &g, cmps);
    }
}

/// The joints and every measure of branch `b` at a compared cell (full configuration `q`), with tolerances from
/// the condition numbers that bound each measure's f32 error.
#[allow(clippy::too_many_arguments)]
fn push_comparisons(
    spec: &SweepSpec,
    arm: usize,
    cell: usize,
    b: usize,
    q: &[f64],
    reference: &[f64],
    g: &dyn Fn(usize) -> f64,
    cmps: &mut Vec<Cmp>,
) {
    let lay = spec.layout();
    let kj = 1.0 / condition_ratio(&jacobian(&spec.model, q));
    let eig = inertia(&spec.model, q).symmetric_eigen().eigenvalues;
    let kh = eig.max() / eig.min();
    // (J Jᵀ)⁻¹ for J⁺, H⁻¹ for s, both for J̄
    let kappa = [kj * kj, kj * kj * kh, kj * kj, kj * kj * kh, kh];
    let cmp = |point, quantity, gpu, reference, rel_scale, tol| Cmp {
        arm,
        branch: b,
        point,
        cell,
        quantity,
        gpu,
        reference,
        rel_scale,
        tol,
    };
    for j in 0..2 {
        let (gv, rv) = (g(lay.q(b, j)), reference[lay.q(b, j)]);
        cmps.push(cmp(0, j, gv, rv, None, JOINT_TOLERANCE));
    }
    for p in 0..spec.points.len() {
        let f = |m: usize| lay.measure(b, p, m);
        for m in 0..MEASURES.len() {
            let (gv, rv) = (g(f(m)), reference[f(m)]);
            let rel_scale = match m {
                2 => Some(reference[f(0)]),
                3 => Some(reference[f(1)]),
                _ => Some(rv.abs()),
            };
            cmps.push(cmp(
                p,
                2 + m,
                gv,
                rv,
                rel_scale,
                measure_tolerance(kappa[m]),
            ));
        }
    }
}

/// Scores the comparisons of one arm into the report: per quantity the largest error, relative where the value
/// is not small against its field's largest, normwise always, and the worst error-to-tolerance ratio.
fn score(spec: &SweepSpec, cmps: &[Cmp], rep: &mut Report) {
    // the largest |value| of every compared field (arm, branch, point, measure): the normwise scale
    let key = |c: &Cmp| (c.branch, c.point, c.quantity);
    let mut fmax = std::collections::HashMap::new();
    for c in cmps {
        let e = fmax.entry(key(c)).or_insert(0.0f64);
        *e = e.max(c.reference.abs());
    }
    for c in cmps {
        if !c.gpu.is_finite() {
            rep.nonfinite += 1;
        }
        let diff = if c.quantity < 2 {
            wrap_angle(c.gpu - c.reference).abs()
        } else {
            (c.gpu - c.reference).abs()
        };
        let diff = if diff.is_nan() { f64::INFINITY } else { diff };
        let worst = || Worst {
            arm: c.arm,
            n: spec.model.n(),
            branch: if c.branch == 0 { "plus" } else { "minus" },
            point: c.point,
            cell: spec.grid.unravel(c.cell),
            gpu: c.gpu,
            reference: c.reference,
        };
        let qr = &mut rep.quantities[c.quantity];
        qr.compared += 1;
        if c.quantity < 2 {
            qr.max_error = qr.max_error.max(diff);
            if diff / c.tol > qr.max_ratio {
                qr.max_ratio = diff / c.tol;
                qr.worst = Some(worst());
            }
            continue;
        }
        let scale = fmax[&key(c)].max(f64::MIN_POSITIVE);
        let norm = diff / scale;
        qr.max_normwise = qr.max_normwise.max(norm);
        let mut ratio = norm / c.tol;
        match c.rel_scale {
            Some(s) if s >= SMALL_VALUE * scale && s > 0.0 => {
                let rel = diff / s;
                qr.max_error = qr.max_error.max(rel);
                ratio = ratio.max(rel / c.tol);
            }
            _ => qr.small_values += 1,
        }
        if ratio > qr.max_ratio {
            qr.max_ratio = ratio;
            qr.worst = Some(worst());
        }
    }
}
