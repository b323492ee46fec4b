//! Polished minima: the least value of a measure over the self-motion manifold near a start, in f64, within the
//! joint limits, with a certificate (`docs/math.md#polished-minima`).
//!
//! The measures are spectral norms, f(q) = σ₁(M(q)) of a small matrix M (3×3 for ψ⁺, ψ̄ and s, 3×1 for ψ_F⁺ and
//! ψ̄_F, whose σ₁ is the vector's norm). M is smooth in q; f is not where σ₁ = σ₂, and that is where the minima of
//! s lie. A method that steps along ∇σ₁ zig-zags across that kink and stops short of it. The method here models
//! the kink instead (the first-order model of λ_max used by Overton's SQP for eigenvalue optimisation, M. L.
//! Overton, "On minimizing the maximum eigenvalue of a symmetric matrix", SIAM J. Matrix Anal. Appl. 9(2), 1988):
//!
//! - With M = U Σ Vᵀ and Mⱼ = ∂M/∂qⱼ (central differences of the smooth M), to first order in a step d
//!   σ₁(M(q + d)) ≈ λ_max(diag(σ₁, σ₂) + Σⱼ dⱼ Sⱼ), Sⱼ = sym(U₁₂ᵀ Mⱼ V₁₂) (2×2), and σᵢ(M(q + d)) ≈
//!   σᵢ + Σⱼ dⱼ uᵢᵀ Mⱼ vᵢ for i ≥ 3. The 2×2 model is exact to first order whether σ₁ and σ₂ are apart or equal,
//!   so a step that keeps them together is seen as the descent it is.
//! - A step solves the convex subproblem: minimise t + ½ ρ ‖d‖² subject to λ_max(2×2 model) ≤ t (a second-order
//!   cone: t − tr/2 ≥ ‖((m₁₁ − m₂₂)/2, m₁₂)‖), the other σᵢ's models ≤ t, the task linearised (J d = e) and
//!   the box lo ≤ q + d ≤ hi intersected with ‖d‖_∞ ≤ Δ. Clarabel (an interior-point conic solver) solves it.
//! - The step is then pulled back onto the manifold by Newton's method on the joints not held at a limit (a
//!   joint that would leave its range is held at the bound and the rest solved again), and accepted when f
//!   falls by at least a tenth of what the model predicted; ρ and Δ adapt (a proximal bundle step with a trust
//!   region). Every iterate is on the manifold to ‖e‖ ≤ 10⁻¹⁰ and within the limits.
//! - **The certificate** at the end: the distance from 0 of the ε-subdifferential plus the normal cone,
//!   r = min ‖g(Z) − Jᵀy + Σ μ±ₖ eₖ‖ over Z ⪰ 0 with tr Z = 1 on the singular values within ε = 10⁻⁵ f of σ₁
//!   (gⱼ(Z) = ⟨Z, Sⱼ⟩, the gradients of those σᵢ and their convex combinations), y (the task's multipliers) and
//!   μ ≥ 0 on the joints at a limit (a lower bound's sign flipped). r = 0 is first-order (Clarke) stationarity
//!   of f on the manifold within the box; r is in the measure's unit per rad (or per m of a prismatic joint).
//!
//! A polish starts from a point of the manifold (a sweep's best samples, each from its own basin) and never
//! returns a point worse than its start.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::{DMatrix, DVector};

use super::arm::Arm;
use super::manifold::{converge, residual, within_limits, Target, REFINE_DAMPING, REFINE_TOL};

/// The most iterations of one polish.
pub const MAX_ITERATIONS: usize = 300;
/// The relative width of the cluster of singular values the certificate treats as one (ε = `CLUSTER` · f).
pub const CLUSTER: f64 = 1e-5;
/// The step of the central differences of M (rad, or m for a prismatic joint).
const DIFF_STEP: f64 = 1e-6;
/// A joint this close to a bound (rad or m) counts as at it.
const AT_BOUND: f64 = 1e-9;

/// One problem: the manifold (the arm's task held at `target`), the box, and the matrix whose σ₁ is the measure.
pub struct Polish<'a> {
    pub arm: &'a Arm,
    pub target: Target,
    /// Per joint [lower, upper] (±∞ where unlimited).
    pub limits: &'a [[f64; 2]],
    /// M(q), or None where the measure is undefined (J# or H⁻¹ does not exist).
    pub matrix: &'a (dyn Fn(&[f64]) -> Option<DMatrix<f64>> + Sync),
}

/// A joint at one of its limits at the polished point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct ActiveLimit {
    /// The joint (q index).
    pub joint: usize,
    /// Whether it is the upper limit.
    pub upper: bool,
}

/// What the polished point satisfies.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Certificate {
    /// The KKT residual r (module documentation): the measure's unit per rad.
    pub stationarity: f64,
    /// How many singular values lie within ε = `CLUSTER` · f of σ₁ (1: f is smooth there; 2: a kink).
    pub cluster: usize,
    /// (σ₁ − σ₂)/σ₁ (0 for a single column).
    pub gap: f64,
    /// ‖e‖ of the task at the point.
    pub task_error: f64,
    /// The joints at a limit.
    pub active_limits: Vec<ActiveLimit>,
}

/// A polished point.
#[derive(Debug, Clone, PartialEq)]
pub struct Polished {
    pub q: Vec<f64>,
    /// f(q) in f64.
    pub value: f64,
    /// f at the start.
    pub start_value: f64,
    pub iterations: usize,
    pub certificate: Certificate,
}

/// The singular values (descending) and vectors of M.
struct Spectrum {
    sigma: Vec<f64>,
    u: DMatrix<f64>,
    v: DMatrix<f64>,
}

fn spectrum(m: &DMatrix<f64>) -> Option<Spectrum> {
    if !super::inverse::all_finite(m) {
        return None;
    }
    let svd = m.clone().try_svd(
        true,
        true,
        f64::EPSILON,
        super::inverse::MAX_DECOMPOSITION_ITERATIONS,
    )?;
    let (u, vt) = (svd.u?, svd.v_t?);
    let mut order: Vec<usize> = (0..svd.singular_values.len()).collect();
    order.sort_by(|&a, &b| svd.singular_values[b].total_cmp(&svd.singular_values[a]));
    Some(Spectrum {
        sigma: order.iter().map(|&i| svd.singular_values[i]).collect(),
        u: DMatrix::from_columns(
            &order
                .iter()
                .map(|&i| u.column(i).into_owned())
                .collect::<Vec<_>>(),
        ),
        v: DMatrix::from_columns(
            &order
                .iter()
                .map(|&i| vt.row(i).transpose().into_owned())
                .collect::<Vec<_>>(),
        ),
    })
}

/// f = σ₁(M): the norm for one column, exactly as the sweep's measures compute it.
fn value_of(m: &DMatrix<f64>) -> f64 {
    if m.ncols() == 1 {
        m.norm()
    } else {
        super::inverse::sigma_max(m)
    }
}

/// The first-order model of the spectrum at q.
struct Model {
    /// 1/f at the start: the spectrum and its derivatives below are scaled by it.
    scale: f64,
    /// A one-column M (ψ_F): the vector and its derivatives per joint, scaled.
    column: Option<(DVector<f64>, Vec<DVector<f64>>)>,
    spectrum: Spectrum,
    /// Per joint, the 2×2 sym(U₁₂ᵀ Mⱼ V₁₂) as (s₁₁, s₂₂, s₁₂) (only where M has two singular values or more).
    pair: Vec<[f64; 3]>,
    /// Per singular value i (all of them), per joint, uᵢᵀ Mⱼ vᵢ.
    single: Vec<Vec<f64>>,
    /// The task Jacobian (m×n) and error (m).
    jacobian: DMatrix<f64>,
    error: DVector<f64>,
}

impl Polish<'_> {
    fn n(&self) -> usize {
        self.arm.n()
    }

    /// f(q), +∞ where the measure is undefined.
    pub fn value(&self, q: &[f64]) -> f64 {
        match (self.matrix)(q) {
            Some(m) => {
                let v = value_of(&m);
                if v.is_finite() {
                    v
                } else {
                    f64::INFINITY
                }
            }
            None => f64::INFINITY,
        }
    }

    fn model(&self, q: &[f64], scale: f64) -> Option<Model> {
        let m = (self.matrix)(q)?;
        let spectrum = spectrum(&m)?;
        let n = self.n();
        let mut derivs = Vec::with_capacity(n);
        for j in 0..n {
            let (mut a, mut b) = (q.to_vec(), q.to_vec());
            a[j] += DIFF_STEP;
            b[j] -= DIFF_STEP;
            let d = ((self.matrix)(&a)? - (self.matrix)(&b)?) / (2.0 * DIFF_STEP);
            if !super::inverse::all_finite(&d) {
                return None;
            }
            derivs.push(d);
        }
        let k = spectrum.sigma.len();
        let uv = |mj: &DMatrix<f64>, a: usize, b: usize| {
            (spectrum.u.column(a).transpose() * mj * spectrum.v.column(b))[(0, 0)]
        };
        let pair: Vec<[f64; 3]> = match k >= 2 {
            true => derivs
                .iter()
                .map(|mj| {
                    [
                        uv(mj, 0, 0),
                        uv(mj, 1, 1),
                        0.5 * (uv(mj, 0, 1) + uv(mj, 1, 0)),
                    ]
                })
                .collect(),
            false => Vec::new(),
        };
        let single: Vec<Vec<f64>> = (0..k)
            .map(|i| derivs.iter().map(|mj| uv(mj, i, i)).collect())
            .collect();
        let column = (m.ncols() == 1).then(|| {
            (
                m.column(0) * scale,
                derivs.iter().map(|d| d.column(0) * scale).collect(),
            )
        });
        let (e, _) = super::manifold::task_error(self.arm, &self.target, &self.arm.frames(q));
        let mt = self.arm.task.m();
        let spectrum = Spectrum {
            sigma: spectrum.sigma.iter().map(|v| v * scale).collect(),
            ..spectrum
        };
        let pair = pair
            .into_iter()
            .map(|p: [f64; 3]| p.map(|v| v * scale))
            .collect();
        let single = single
            .into_iter()
            .map(|g: Vec<f64>| g.into_iter().map(|v| v * scale).collect())
            .collect();
        Some(Model {
            scale,
            column,
            spectrum,
            pair,
            single,
            jacobian: self.arm.jacobian(q),
            error: DVector::from_column_slice(&e[..mt]),
        })
    }

    /// The step subproblem (module documentation) with proximal weight `rho` and trust radius `delta`: the step
    /// and the model's value t there.
    fn step(&self, q: &[f64], md: &Model, rho: f64, delta: f64) -> Option<(Vec<f64>, f64)> {
        let n = self.n();
        let mt = md.jacobian.nrows();
        let sigma = &md.spectrum.sigma;
        let mut rows: Vec<Vec<f64>> = Vec::new();
        let mut b = Vec::new();
        let mut cones = Vec::new();
        // the task: J d = e
        for r in 0..mt {
            let mut row: Vec<f64> = (0..n).map(|c| md.jacobian[(r, c)]).collect();
            row.push(0.0);
            rows.push(row);
            b.push(md.error[r]);
        }
        cones.push(SupportedConeT::ZeroConeT(mt));
        // the box and the trust region
        let mut nonneg = 0;
        for j in 0..n {
            let hi = (self.limits[j][1] - q[j]).min(delta).max(0.0);
            let lo = (self.limits[j][0] - q[j]).max(-delta).min(0.0);
            let mut up = vec![0.0; n + 1];
            up[j] = 1.0;
            rows.push(up);
            b.push(hi);
            let mut down = vec![0.0; n + 1];
            down[j] = -1.0;
            rows.push(down);
            b.push(-lo);
            nonneg += 2;
        }
        // the singular values outside the pair (or the one of a column), linearised: σᵢ + gᵢ·d ≤ t
        let first_single = match (&md.column, sigma.len() >= 2) {
            (Some(_), _) => sigma.len(),
            (None, true) => 2,
            (None, false) => 0,
        };
        for i in first_single..sigma.len() {
            let mut row = md.single[i].clone();
            row.push(-1.0);
            rows.push(row);
            b.push(-sigma[i]);
            nonneg += 1;
        }
        cones.push(SupportedConeT::NonnegativeConeT(nonneg));
        objective_cone(md, n, &mut rows, &mut b, &mut cones);
        let mut p = DMatrix::zeros(n + 1, n + 1);
        for j in 0..n {
            p[(j, j)] = rho;
        }
        let mut c = vec![0.0; n + 1];
        c[n] = 1.0;
        let x = solve_conic(&p, &c, &rows, &b, &cones)?;
        Some((x[..n].to_vec(), x[n]))
    }

    /// Pulls `q` back onto the manifold within the box: Newton's method on the joints not held at a bound, a
    /// joint that leaves its range held at the bound it crossed and the rest solved again. None where it does not
    /// converge.
    fn restore(&self, q: &mut [f64]) -> Option<()> {
        let n = self.n();
        let mut held = vec![false; n];
        for j in 0..n {
            let [lo, hi] = self.limits[j];
            q[j] = q[j].clamp(lo, hi);
            held[j] = q[j] == lo || q[j] == hi;
        }
        for _ in 0..=n {
            let solved: Vec<usize> = (0..n).filter(|&j| !held[j]).collect();
            if solved.len() < self.arm.task.m() {
                return None;
            }
            let r = converge(
                self.arm,
                &self.target,
                &solved,
                REFINE_DAMPING,
                REFINE_TOL,
                q,
            );
            // a NaN residual is not converged either
            if r.norm.is_nan() || r.norm > REFINE_TOL {
                return None;
            }
            if within_limits(self.limits, q) {
                return Some(());
            }
            for j in 0..n {
                let [lo, hi] = self.limits[j];
                if q[j] < lo || q[j] > hi {
                    q[j] = q[j].clamp(lo, hi);
                    held[j] = true;
                }
            }
        }
        None
    }

    /// The joints within [`AT_BOUND`] of a limit at q.
    fn active_limits(&self, q: &[f64]) -> Vec<ActiveLimit> {
        (0..self.n())
            .filter_map(|j| {
                let [lo, hi] = self.limits[j];
                if q[j] >= hi - AT_BOUND {
                    Some(ActiveLimit {
                        joint: j,
                        upper: true,
                    })
                } else if q[j] <= lo + AT_BOUND {
                    Some(ActiveLimit {
                        joint: j,
                        upper: false,
                    })
                } else {
                    None
                }
            })
            .collect()
    }

    /// The certificate at q (module documentation), with the model in units of 1/`scale`.
    fn certificate(&self, q: &[f64], scale: f64) -> Option<Certificate> {
        let md = self.model(q, scale)?;
        let sigma = &md.spectrum.sigma;
        let eps = CLUSTER * sigma[0];
        let cluster = sigma.iter().filter(|&&s| s >= sigma[0] - eps).count();
        let gap = match sigma.len() >= 2 && sigma[0] > 0.0 {
            true => (sigma[0] - sigma[1]) / sigma[0],
            false => 0.0,
        };
        let active = self.active_limits(q);
        let pair = cluster >= 2 && !md.pair.is_empty() && md.column.is_none();
        let r = match &md.column {
            Some(_) => column_stationarity(&md, &active)?,
            None => stationarity(&md, pair, &active)?,
        };
        Some(Certificate {
            // back from units of the start's f to the measure's
            stationarity: r / md.scale,
            cluster,
            gap,
            task_error: residual(self.arm, &self.target, q).norm,
            active_limits: active,
        })
    }

    /// Polishes from `q0` (a point of the manifold within the limits): None where f is undefined there or the
    /// start cannot be put on the manifold within the box.
    pub fn run(&self, q0: &[f64]) -> Option<Polished> {
        let mut q = q0.to_vec();
        self.restore(&mut q)?;
        let start_value = self.value(&q);
        if !start_value.is_finite() {
            return None;
        }
        let mut f = start_value;
        // the subproblems in units of the start's f (their numbers about 1), ρ in those units per rad²
        let scale = if start_value > 0.0 {
            1.0 / start_value
        } else {
            1.0
        };
        let mut rho = 1.0;
        let mut delta = 0.1;
        let mut iterations = 0;
        while iterations < MAX_ITERATIONS && delta > 1e-12 {
            iterations += 1;
            let Some(md) = self.model(&q, scale) else {
                break;
            };
            let Some((d, t)) = self.step(&q, &md, rho, delta) else {
                delta *= 0.25;
                continue;
            };
            let predicted = f - t / md.scale;
            if predicted.is_nan() || predicted <= 1e-13 * f {
                break;
            }
            let mut trial: Vec<f64> = q.iter().zip(&d).map(|(a, b)| a + b).collect();
            let ft = match self.restore(&mut trial) {
                Some(()) => self.value(&trial),
                None => f64::INFINITY,
            };
            if f - ft >= 0.1 * predicted {
                let good = f - ft >= 0.75 * predicted;
                q = trial;
                f = ft;
                if good {
                    rho *= 0.5;
                    delta = (delta * 2.0).min(1.0);
                }
            } else {
                rho *= 4.0;
                delta *= 0.25;
            }
        }
        let certificate = self.certificate(&q, scale)?;
        Some(Polished {
            value: f,
            q,
            start_value,
            iterations,
            certificate,
        })
    }
}

/// The cone that bounds the model of σ₁ by t: a column's norm (the second-order cone of (t, v + Σ dⱼ vⱼ)) or the
/// 2×2 kink model's λ_max (module documentation), appended to the subproblem's rows over x = (d, t).
fn objective_cone(
    md: &Model,
    n: usize,
    rows: &mut Vec<Vec<f64>>,
    b: &mut Vec<f64>,
    cones: &mut Vec<SupportedConeT<f64>>,
) {
    let sigma = &md.spectrum.sigma;
    if let Some((v, dv)) = &md.column {
        // a column's norm exactly to first order: (t, v + Σ dⱼ vⱼ) in the second-order cone
        let mut r0 = vec![0.0; n];
        r0.push(-1.0);
        rows.push(r0);
        b.push(0.0);
        for i in 0..v.len() {
            let mut row: Vec<f64> = dv.iter().map(|d| -d[i]).collect();
            row.push(0.0);
            rows.push(row);
            b.push(v[i]);
        }
        cones.push(SupportedConeT::SecondOrderConeT(v.len() + 1));
    } else if sigma.len() >= 2 {
        // (t − (m₁₁ + m₂₂)/2, (m₁₁ − m₂₂)/2, m₁₂) in the second-order cone
        let mut r0: Vec<f64> = md.pair.iter().map(|p| 0.5 * (p[0] + p[1])).collect();
        r0.push(-1.0);
        let mut r1: Vec<f64> = md.pair.iter().map(|p| -0.5 * (p[0] - p[1])).collect();
        r1.push(0.0);
        let mut r2: Vec<f64> = md.pair.iter().map(|p| -p[2]).collect();
        r2.push(0.0);
        rows.extend([r0, r1, r2]);
        b.extend([
            -0.5 * (sigma[0] + sigma[1]),
            0.5 * (sigma[0] - sigma[1]),
            0.0,
        ]);
        cones.push(SupportedConeT::SecondOrderConeT(3));
    }
}

/// The stationarity residual r of the model `md` (module documentation): over the cluster of σ₁ and σ₂ where
/// `pair`, else σ₁'s gradient alone, with multipliers for the task and the `active` limits.
fn stationarity(md: &Model, pair: bool, active: &[ActiveLimit]) -> Option<f64> {
    let n = md.jacobian.ncols();
    // the residual g0 + K x over x = (a, b | y | μ): K's columns are g_a, g_b (a kink), −J's rows, ±e_k
    let g0: Vec<f64> = match pair {
        true => md.pair.iter().map(|p| 0.5 * (p[0] + p[1])).collect(),
        false => md.single[0].clone(),
    };
    let mut cols: Vec<Vec<f64>> = Vec::new();
    if pair {
        cols.push(md.pair.iter().map(|p| 0.5 * (p[0] - p[1])).collect());
        cols.push(md.pair.iter().map(|p| p[2]).collect());
    }
    cols.extend(multiplier_columns(md, active));
    let nx = cols.len();
    let k = DMatrix::from_fn(n, nx, |r, c| cols[c][r]);
    let g0 = DVector::from_vec(g0);
    let mut rows: Vec<Vec<f64>> = Vec::new();
    let mut b = Vec::new();
    let mut cones = Vec::new();
    if !active.is_empty() {
        for i in nx - active.len()..nx {
            let mut row = vec![0.0; nx];
            row[i] = -1.0;
            rows.push(row);
            b.push(0.0);
        }
        cones.push(SupportedConeT::NonnegativeConeT(active.len()));
    }
    if pair {
        // (1, a, b) in the second-order cone: Z = ½[[1 + a, b], [b, 1 − a]] ⪰ 0 with tr Z = 1
        let mut r1 = vec![0.0; nx];
        r1[0] = -1.0;
        let mut r2 = vec![0.0; nx];
        r2[1] = -1.0;
        rows.extend([vec![0.0; nx], r1, r2]);
        b.extend([1.0, 0.0, 0.0]);
        cones.push(SupportedConeT::SecondOrderConeT(3));
    }
    let x: Vec<f64> = match rows.is_empty() {
        // nothing but free multipliers: least squares
        true => k
            .clone()
            .svd(true, true)
            .solve(&(-&g0), 1e-14)
            .ok()?
            .iter()
            .copied()
            .collect(),
        false => {
            let p = k.transpose() * &k;
            let c: Vec<f64> = (k.transpose() * &g0).iter().copied().collect();
            solve_conic(&p, &c, &rows, &b, &cones)?
        }
    };
    Some((&g0 + &k * DVector::from_vec(x)).norm())
}

/// The columns of the task's multipliers (−J's rows) and of the active limits' (±e_k), over the joints.
fn multiplier_columns(md: &Model, active: &[ActiveLimit]) -> Vec<Vec<f64>> {
    let n = md.jacobian.ncols();
    let mut cols: Vec<Vec<f64>> = (0..md.jacobian.nrows())
        .map(|r| (0..n).map(|c| -md.jacobian[(r, c)]).collect())
        .collect();
    for a in active {
        let mut e = vec![0.0; n];
        e[a.joint] = if a.upper { 1.0 } else { -1.0 };
        cols.push(e);
    }
    cols
}

/// The stationarity residual of a column's norm f = ‖v‖ (module documentation): over the ε-subdifferential
/// {Vᵀw : ‖w‖ ≤ 1, wᵀv ≥ ‖v‖ − ε} with ε = `CLUSTER` in the units of the start's f (so a norm polished to about 0
/// has the whole ball, and r = 0: the least value a norm can have), the task's multipliers and the `active` limits.
fn column_stationarity(md: &Model, active: &[ActiveLimit]) -> Option<f64> {
    let (v, dv) = md.column.as_ref()?;
    let n = md.jacobian.ncols();
    let d = v.len();
    // x = (w | y | μ): the residual K x
    let mut cols: Vec<Vec<f64>> = (0..d).map(|i| dv.iter().map(|g| g[i]).collect()).collect();
    cols.extend(multiplier_columns(md, active));
    let nx = cols.len();
    let k = DMatrix::from_fn(n, nx, |r, c| cols[c][r]);
    let mut rows: Vec<Vec<f64>> = Vec::new();
    let mut b = Vec::new();
    // wᵀv ≥ ‖v‖ − ε, and μ ≥ 0
    let mut row = vec![0.0; nx];
    for i in 0..d {
        row[i] = -v[i];
    }
    rows.push(row);
    b.push(-(v.norm() - CLUSTER));
    for i in nx - active.len()..nx {
        let mut row = vec![0.0; nx];
        row[i] = -1.0;
        rows.push(row);
        b.push(0.0);
    }
    // (1, w) in the second-order cone
    rows.push(vec![0.0; nx]);
    b.push(1.0);
    for i in 0..d {
        let mut row = vec![0.0; nx];
        row[i] = -1.0;
        rows.push(row);
        b.push(0.0);
    }
    let cones = [
        SupportedConeT::NonnegativeConeT(1 + active.len()),
        SupportedConeT::SecondOrderConeT(d + 1),
    ];
    let p = k.transpose() * &k;
    let x = solve_conic(&p, &vec![0.0; nx], &rows, &b, &cones)?;
    Some((&k * DVector::from_vec(x)).norm())
}

/// Solves min ½ xᵀPx + cᵀx subject to b − A x in `cones` (rows of A dense; P symmetric, its upper triangle used)
/// with Clarabel; the solution, or None where it is not solved.
fn solve_conic(
    p: &DMatrix<f64>,
    c: &[f64],
    rows: &[Vec<f64>],
    b: &[f64],
    cones: &[SupportedConeT<f64>],
) -> Option<Vec<f64>> {
    let nx = c.len();
    let upper: Vec<Vec<f64>> = (0..nx)
        .map(|r| {
            (0..nx)
                .map(|col| if col >= r { p[(r, col)] } else { 0.0 })
                .collect()
        })
        .collect();
    let pm = CscMatrix::from(upper.iter().map(|r| r.iter()));
    let am = CscMatrix::from(rows.iter().map(|r| r.iter()));
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .max_iter(200)
        .tol_gap_abs(1e-12)
        .tol_gap_rel(1e-12)
        .tol_feas(1e-12)
        .build()
        .ok()?;
    let mut solver = DefaultSolver::new(&pm, c, &am, b, cones, settings).ok()?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {}
        _ => return None,
    }
    let x = solver.solution.x.clone();
    x.iter().all(|v| v.is_finite()).then_some(x)
}
