//! Stage tests: each function of the WGSL prelude (shaders/arm.wgsl), run by the stage kernel
//! (shaders/stages.wgsl, crate::gpu::stages) on seeded random arms and inputs, against its f64 twin in src/cpu/,
//! so that a failure names the function ("H is off") instead of a measure at a grid cell.
//!
//! The f64 twin is evaluated at the kernel's own inputs, the f32-rounded arm, angles and vectors, so that only
//! the kernel's arithmetic is measured. Every tolerance is a first-order error bound in units of the f32
//! unit roundoff u = 2⁻²⁴, propagated through the function with its condition: lever arms and masses for the
//! kinematics and h, κ(H) and ‖H⁻¹‖ for everything that solves with H, the singular-value gap for the singular
//! vectors and ∇s. Each test prints its worst error-to-tolerance ratio per quantity and fails above 1.

use crate::common;

use std::sync::{Mutex, OnceLock};

use bytemuck::Zeroable;
use forcesweep::cpu::control::TaskRef;
use forcesweep::cpu::dynamics::{coriolis, forward_dynamics, inertia};
use forcesweep::cpu::inverse::singular_values2;
use forcesweep::cpu::kinematics::{jacobian, joint_positions, point, point_jacobian, BodyPoint};
use forcesweep::cpu::measures::{sensitivity_gradient, top_singular};
use forcesweep::gpu::stages::{GpuStageIn, GpuStageOut, Stage, StageKernel};
use forcesweep::gpu::{Gpu, MAX_LINKS};
use forcesweep::model::{Link, Model};
use forcesweep::sim::Trajectory;
use nalgebra::{DMatrix, DVector, Matrix2, Vector2};
use rand::Rng;

/// The unit roundoff of f32.
const U: f64 = f32::EPSILON as f64 / 2.0;
/// Random cases per arm size n = 3…8.
const PER_N: usize = 40;

fn r32(v: f64) -> f64 {
    v as f32 as f64
}

fn gpu() -> &'static Gpu {
    static GPU: OnceLock<Gpu> = OnceLock::new();
    GPU.get_or_init(|| common::gpu().expect("run_modules runs GPU tests only with an adapter"))
}

/// The compiled stage kernel for n links, compiled once per test binary.
fn kernel(n: usize) -> &'static StageKernel<'static> {
    static KERNELS: Mutex<Vec<(usize, &'static StageKernel<'static>)>> = Mutex::new(Vec::new());
    let mut ks = KERNELS.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(&(_, k)) = ks.iter().find(|(m, _)| *m == n) {
        return k;
    }
    let k: &'static StageKernel<'static> = Box::leak(Box::new(
        StageKernel::new(gpu(), n).expect("compiling the stage kernel"),
    ));
    ks.push((n, k));
    k
}

/// One random case: the arm and inputs as the kernel sees them (f32-rounded), in f64 for the twins.
struct Case {
    model: Model,
    q: Vec<f64>,
    qd: Vec<f64>,
    v: Vec<f64>,
    at: BodyPoint,
    input: GpuStageIn,
}

impl Case {
    fn n(&self) -> usize {
        self.model.n()
    }
    fn what(&self, i: usize) -> String {
        format!("case {i} (n = {}, q = {:?})", self.n(), self.q)
    }
    /// The reach L = Σ l_k, which bounds every lever arm.
    fn reach(&self) -> f64 {
        self.model.reach()
    }
    /// The total mass M + m_L.
    fn mass(&self) -> f64 {
        self.model.links.iter().map(|l| l.mass).sum::<f64>() + self.model.payload
    }
}

fn rounded(m: &Model) -> Model {
    let links = m
        .links
        .iter()
        .map(|l| Link {
            length: r32(l.length),
            mass: r32(l.mass),
            com: r32(l.com),
            inertia: r32(l.inertia),
            friction: r32(l.friction),
        })
        .collect();
    Model::new(links, r32(m.payload), r32(m.gravity)).expect("a rounded arm is valid")
}

fn case(model: Model, q: Vec<f64>, qd: Vec<f64>, v: Vec<f64>, at: BodyPoint) -> Case {
    let model = rounded(&model);
    let q: Vec<f64> = q.into_iter().map(r32).collect();
    let qd: Vec<f64> = qd.into_iter().map(r32).collect();
    let v: Vec<f64> = v.into_iter().map(r32).collect();
    let at = BodyPoint {
        link: at.link,
        dist: r32(at.dist),
    };
    let mut input = GpuStageIn::zeroed();
    for (k, l) in model.links.iter().enumerate() {
        input.links[k] = [
            l.length as f32,
            l.mass as f32,
            l.com as f32,
            l.inertia as f32,
        ];
        input.friction[k] = l.friction as f32;
        input.q[k] = q[k] as f32;
        input.qd[k] = qd[k] as f32;
        input.v[k] = v[k] as f32;
    }
    input.payload = model.payload as f32;
    input.gravity = model.gravity as f32;
    input.point_link = at.link as u32;
    input.point_dist = at.dist as f32;
    Case {
        model,
        q,
        qd,
        v,
        at,
        input,
    }
}

/// The arms of every stage test: for n = 3…8, PER_N random arms, configurations, joint speeds, vectors and body
/// points, then the stretched arm along x (q = 0, exactly singular also in f32).
fn cases() -> &'static [Case] {
    static CASES: OnceLock<Vec<Case>> = OnceLock::new();
    CASES.get_or_init(|| {
        let mut r = common::rng(0x57a6e);
        let mut out = Vec::new();
        for n in 3..=8 {
            for i in 0..=PER_N {
                let m = common::random_arm(&mut r, n);
                let q = if i == PER_N {
                    vec![0.0; n]
                } else {
                    common::random_q(&mut r, n)
                };
                let qd = common::random_qd(&mut r, n);
                let v: Vec<f64> = (0..n).map(|_| r.gen_range(-20.0..20.0)).collect();
                let at = common::random_point(&mut r, &m);
                out.push(case(m, q, qd, v, at));
            }
        }
        out
    })
}

/// Runs `stage` on `cases` (grouped by arm size) and returns the outputs in the cases' order.
fn run(stage: Stage, cases: &[Case]) -> Vec<GpuStageOut> {
    let mut out = vec![GpuStageOut::zeroed(); cases.len()];
    for n in 1..=MAX_LINKS {
        let idx: Vec<usize> = (0..cases.len()).filter(|&i| cases[i].n() == n).collect();
        if idx.is_empty() {
            continue;
        }
        let inputs: Vec<GpuStageIn> = idx.iter().map(|&i| cases[i].input).collect();
        let res = kernel(n)
            .run(stage, &inputs)
            .expect("running the stage kernel");
        for (&i, o) in idx.iter().zip(res) {
            out[i] = o;
        }
    }
    out
}

/// The worst error-to-tolerance ratio of one quantity over the cases.
struct Check {
    name: &'static str,
    worst: f64,
    at: String,
    compared: usize,
}

impl Check {
    fn new(name: &'static str) -> Check {
        Check {
            name,
            worst: 0.0,
            at: String::new(),
            compared: 0,
        }
    }

    fn add(&mut self, err: f64, tol: f64, at: impl FnOnce() -> String) {
        self.compared += 1;
        // an exact result passes any tolerance, even 0; a NaN error or tolerance fails
        let ratio = if err == 0.0 {
            0.0
        } else if err.is_nan() || tol.is_nan() || tol == 0.0 {
            f64::INFINITY
        } else {
            err / tol
        };
        if ratio > self.worst || self.compared == 1 {
            self.worst = ratio;
            self.at = format!("{} (error {err:.3e}, tolerance {tol:.3e})", at());
        }
    }
}

/// Prints every check's worst ratio and fails on any above 1.
fn verdict(checks: &[Check]) {
    let mut bad = Vec::new();
    for c in checks {
        eprintln!(
            "  {}: worst error/tolerance {:.3} over {} cases, at {}",
            c.name, c.worst, c.compared, c.at
        );
        assert!(c.compared > 0, "{}: nothing compared", c.name);
        if c.worst > 1.0 {
            bad.push(format!("{} is off: {}", c.name, c.at));
        }
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

fn v2(a: &[f32], k: usize) -> Vector2<f64> {
    Vector2::new(a[2 * k] as f64, a[2 * k + 1] as f64)
}

/// H, its condition and ‖H⁻¹‖ (2-norms, from the symmetric eigenvalues).
struct HInfo {
    h: DMatrix<f64>,
    kappa: f64,
    inv_norm: f64,
    norm: f64,
    /// A first-order bound on the kernel's error in each entry of H, 10 n u times the largest possible entry
    /// (M + m_L) L² + Σ I_k: the joint positions' errors (4 n u L) on levers 2 (M + m_L) L, and n-term suffix
    /// sums of terms up to that entry.
    entry_err: f64,
}

fn h_info(c: &Case) -> HInfo {
    let h = inertia(&c.model, &c.q);
    let eig = h.clone().symmetric_eigen().eigenvalues;
    let (lo, hi) = (eig.min(), eig.max());
    let n = c.n() as f64;
    let big = c.mass() * c.reach().powi(2) + c.model.links.iter().map(|l| l.inertia).sum::<f64>();
    HInfo {
        h,
        kappa: hi / lo,
        inv_norm: 1.0 / lo,
        norm: hi,
        entry_err: 10.0 * n * U * big,
    }
}

/// A bound on the kernel's error in each joint position (and body point): e(θ_k) is k composed rotations by
/// f32 (cos q, sin q) pairs, each off by ~3 u (two products and a sum, and the driver's cos/sin, which this
/// assumes accurate to about an ulp, as on lavapipe: Vulkan allows 2⁻¹¹, and on such a driver this test
/// rightly fails here first), and p_k sums k of them, l_i e_i with one more rounding each: 4 n u L.
fn pos_err(c: &Case) -> f64 {
    4.0 * c.n() as f64 * U * c.reach()
}

fn kinematics_body_point_and_jacobian() {
    let cases = cases();
    let out = run(Stage::Kinematics, cases);
    let mut cp = Check::new("joint positions p_k");
    let mut cr = Check::new("body point r");
    let mut cj = Check::new("tip Jacobian J");
    for (i, (c, o)) in cases.iter().zip(&out).enumerate() {
        let n = c.n();
        let e = pos_err(c);
        let p = joint_positions(&c.model, &c.q);
        let pe = (0..=n)
            .map(|k| (v2(&o.p, k) - p[k]).norm())
            .fold(0.0, f64::max);
        cp.add(pe, e, || c.what(i));
        let r = point(&c.model, &c.q, c.at);
        let rg = Vector2::new(o.small[0][0] as f64, o.small[0][1] as f64);
        cr.add((rg - r).norm(), e, || c.what(i));
        // a column is the difference of two points
        let j = jacobian(&c.model, &c.q);
        let je = (0..n)
            .map(|k| (v2(&o.j, k) - Vector2::new(j[(0, k)], j[(1, k)])).norm())
            .fold(0.0, f64::max);
        cj.add(je, 2.0 * e, || c.what(i));
    }
    verdict(&[cp, cr, cj]);
}

/// The f64 quantities of the kinematics stage and first-order bounds on the kernel's errors in them.
struct Jx {
    j: DMatrix<f64>,
    jf: DMatrix<f64>,
    x: DMatrix<f64>,
    /// Frobenius-norm error bounds on J and J_F (√n columns of 2 × pos_err) and on X = H⁻¹ Jᵀ:
    /// ‖H⁻¹‖ (‖ΔJ‖ + ‖ΔH‖ ‖X‖) + 4 n u κ(H) ‖X‖ (perturbation of the solve, then its own rounding).
    ej: f64,
    ex: f64,
}

fn jx(c: &Case) -> Jx {
    let n = c.n() as f64;
    let hi = h_info(c);
    let j = jacobian(&c.model, &c.q);
    let jf = point_jacobian(&c.model, &c.q, c.at);
    let x =
        hi.h.clone()
            .cholesky()
            .expect("H is positive definite")
            .solve(&j.transpose());
    let ej = n.sqrt() * 2.0 * pos_err(c);
    let eh = n * hi.entry_err;
    let ex = hi.inv_norm * (ej + eh * x.norm()) + 4.0 * n * U * hi.kappa * x.norm();
    Jx { j, jf, x, ej, ex }
}

fn h_inverse_jt_gram_and_the_singular_rule() {
    let cases = cases();
    let out = run(Stage::Kinematics, cases);
    let mut cx = Check::new("X = H⁻¹Jᵀ");
    let mut cg = Check::new("G = J Jᵀ");
    let mut cm = Check::new("M = J H⁻¹ Jᵀ");
    let mut cgd = Check::new("det G");
    let mut cmd = Check::new("det M");
    let mut cs = Check::new("f32 singular rule (where its margin exceeds the error bound)");
    for (i, (c, o)) in cases.iter().zip(&out).enumerate() {
        let n = c.n();
        let nf = n as f64;
        let r = jx(c);
        let xg = DMatrix::from_fn(n, 2, |k, col| o.x[2 * k + col] as f64);
        cx.add((&xg - &r.x).norm(), r.ex, || c.what(i));
        let g = &r.j * r.j.transpose();
        let m = &r.j * &r.x;
        // products of two factors with bounded errors, then n-term sums
        let (nj, nx) = (r.j.norm(), r.x.norm());
        let eg = 2.0 * nj * r.ej + 2.0 * nf * U * nj * nj;
        let em = nj * r.ex + nx * r.ej + 2.0 * nf * U * nj * nx;
        let gg = [o.small[1][0], o.small[1][1], o.small[1][2]].map(|v| v as f64);
        let mg = [o.small[2][0], o.small[2][1], o.small[2][2]].map(|v| v as f64);
        let ge = [g[(0, 0)], g[(0, 1)], g[(1, 1)]];
        let me = [m[(0, 0)], m[(0, 1)], m[(1, 1)]];
        let maxdiff =
            |a: [f64; 3], b: [f64; 3]| (0..3).map(|k| (a[k] - b[k]).abs()).fold(0.0, f64::max);
        cg.add(maxdiff(gg, ge), eg, || c.what(i));
        cm.add(maxdiff(mg, me), em, || c.what(i));
        // a determinant of a symmetric 2×2 moves by up to 2 ‖·‖_F times an entry's error, plus its rounding
        let edg = 2.0 * g.norm() * eg * 2.0 + 4.0 * U * g.norm().powi(2);
        let edm = 2.0 * m.norm() * em * 2.0 + 4.0 * U * m.norm().powi(2);
        cgd.add((o.small[1][3] as f64 - g.determinant()).abs(), edg, || {
            c.what(i)
        });
        cmd.add((o.small[2][3] as f64 - m.determinant()).abs(), edm, || {
            c.what(i)
        });
        // the rule det G ≤ 1e-12 tr(G)² or M not positive definite, in f64: decided by the kernel only where
        // the f64 margin exceeds the error bound (the stretched arm along x is exact in f32)
        let gpu_singular = o.small[0][3] == 1.0;
        let tr = g[(0, 0)] + g[(1, 1)];
        let margin = (g.determinant() - 1e-12 * tr * tr).abs();
        let singular = g.determinant() <= 1e-12 * tr * tr || m.determinant() <= 0.0;
        if c.q.iter().all(|&v| v == 0.0) {
            cs.add(if gpu_singular { 0.0 } else { f64::INFINITY }, 1.0, || {
                format!("{}: the stretched arm along x is singular", c.what(i))
            });
        } else if margin > edg + 1e-12 * 4.0 * tr * eg {
            cs.add(
                if gpu_singular == singular {
                    0.0
                } else {
                    f64::INFINITY
                },
                1.0,
                || format!("{}: kernel says singular = {gpu_singular}", c.what(i)),
            );
        }
    }
    verdict(&[cx, cg, cm, cgd, cmd, cs]);
}

fn force_sums_and_s() {
    let cases = cases();
    let out = run(Stage::Kinematics, cases);
    let mut ck = Check::new("K = J_F H⁻¹Jᵀ");
    let mut ca = Check::new("A = J J_Fᵀ");
    let mut cs = Check::new("s = σ_max(J H⁻¹ J_Fᵀ)");
    for (i, (c, o)) in cases.iter().zip(&out).enumerate() {
        let nf = c.n() as f64;
        let r = jx(c);
        let k = &r.jf * &r.x;
        let a = &r.j * r.jf.transpose();
        let (nj, njf, nx) = (r.j.norm(), r.jf.norm(), r.x.norm());
        // J_F's columns are differences of points, like J's
        let ek = njf * r.ex + nx * r.ej + 2.0 * nf * U * njf * nx;
        let ea = nj * r.ej + njf * r.ej + 2.0 * nf * U * nj * njf;
        let kg = Matrix2::new(
            o.small[3][0] as f64,
            o.small[3][1] as f64,
            o.small[3][2] as f64,
            o.small[3][3] as f64,
        );
        let ag = Matrix2::new(
            o.small[4][0] as f64,
            o.small[4][1] as f64,
            o.small[4][2] as f64,
            o.small[4][3] as f64,
        );
        let k2 = Matrix2::new(k[(0, 0)], k[(0, 1)], k[(1, 0)], k[(1, 1)]);
        let a2 = Matrix2::new(a[(0, 0)], a[(0, 1)], a[(1, 0)], a[(1, 1)]);
        ck.add((kg - k2).norm(), ek, || c.what(i));
        ca.add((ag - a2).norm(), ea, || c.what(i));
        // σ_max is 1-Lipschitz in the matrix, plus its own rounding
        let s = singular_values2(&k2.transpose()).0;
        cs.add((o.small[0][2] as f64 - s).abs(), ek + 8.0 * U * s, || {
            c.what(i)
        });
    }
    verdict(&[ck, ca, cs]);
}

fn inertia_cholesky_and_solve() {
    let cases = cases();
    let out = run(Stage::Inertia, cases);
    let mut ch = Check::new("H");
    let mut cl = Check::new("Cholesky factor L");
    let mut cb = Check::new("L Lᵀ − H (backward error)");
    let mut cx = Check::new("H⁻¹ b");
    let mut cv = Check::new("H v");
    let mut cok = Check::new("H positive definite");
    for (i, (c, o)) in cases.iter().zip(&out).enumerate() {
        let n = c.n();
        let nf = n as f64;
        let hi = h_info(c);
        let hg = DMatrix::from_fn(n, n, |a, b| o.h[a * MAX_LINKS + b] as f64);
        let lg = DMatrix::from_fn(n, n, |a, b| o.l[a * MAX_LINKS + b] as f64);
        let he = (&hg - &hi.h).iter().fold(0.0f64, |m, v| m.max(v.abs()));
        ch.add(he, hi.entry_err, || c.what(i));
        cok.add(if o.ok == 1 { 0.0 } else { f64::INFINITY }, 1.0, || {
            c.what(i)
        });
        let chol = hi.h.clone().cholesky().expect("H is positive definite");
        let l = chol.l();
        // ΔH (entries) and Cholesky's own backward error γ_{n+1} |L||Lᵀ| ≤ (n + 1) u ‖H‖_F
        let eh = nf * hi.entry_err;
        let eb = eh + 2.0 * (nf + 1.0) * U * hi.h.norm();
        cb.add((&lg * lg.transpose() - &hi.h).norm(), eb, || c.what(i));
        // forward error of the factor: ‖ΔL‖_F ≤ κ(H) (‖ΔH‖_F / ‖H‖₂) ‖L‖₂ to first order
        let l_norm = hi.norm.sqrt();
        cl.add((&lg - &l).norm(), hi.kappa * eb / hi.norm * l_norm, || {
            c.what(i)
        });
        let b = DVector::from_column_slice(&c.v);
        let x = chol.solve(&b);
        let xg = DVector::from_fn(n, |k, _| o.vec[k] as f64);
        let ex = hi.inv_norm * eh * x.norm() + 4.0 * nf * U * hi.kappa * x.norm();
        cx.add((&xg - &x).norm(), ex, || c.what(i));
        // n-term sums of entries off by entry_err each, on the same vector
        let hv = &hi.h * &b;
        let hvg = DVector::from_fn(n, |k, _| o.hv[k] as f64);
        let ev = (hi.entry_err + 2.0 * nf * U * hi.h.amax()) * b.lp_norm(1);
        cv.add((&hvg - &hv).amax(), ev, || c.what(i));
    }
    verdict(&[ch, cl, cb, cx, cv, cok]);
}

/// Random 2×2 matrices: entries in [−1, 1] at scales 1e-3…1e3, some of rank one, some with σ₁ ≈ σ₂.
fn matrices() -> Vec<Case> {
    let mut r = common::rng(0x2b2);
    let base = &cases()[0];
    (0..400)
        .map(|i| {
            let scale = 10f64.powf(r.gen_range(-3.0..3.0));
            let mut m: [f64; 4] = std::array::from_fn(|_| r.gen_range(-1.0..1.0) * scale);
            match i % 8 {
                // rank one
                6 => {
                    let t = r.gen_range(-2.0..2.0);
                    m[2] = t * m[0];
                    m[3] = t * m[1];
                }
                // a scaled rotation: σ₁ = σ₂
                7 => {
                    m[2] = -m[1];
                    m[3] = m[0];
                }
                _ => {}
            }
            let mut c = case(
                base.model.clone(),
                base.q.clone(),
                base.qd.clone(),
                base.v.clone(),
                base.at,
            );
            c.input.m = m.map(|v| v as f32);
            c
        })
        .collect()
}

fn sigma_max_and_the_top_singular_triplet() {
    let ms = matrices();
    let out = run(Stage::Singular, &ms);
    let mut cs = Check::new("σ_max");
    let mut ct = Check::new("σ₁ of top_singular");
    let mut cuv = Check::new("u₁, v₁ of top_singular (up to a common sign)");
    for (i, (c, o)) in ms.iter().zip(&out).enumerate() {
        let m = c.input.m.map(|v| v as f64);
        let a = Matrix2::new(m[0], m[1], m[2], m[3]);
        let what = || format!("matrix {i} {m:?}");
        let (s1, s2) = singular_values2(&a);
        // sums of squares and square roots of positive terms: a few u relative to ‖A‖_F
        let es = 8.0 * U * a.norm();
        cs.add((o.small[0][0] as f64 - s1).abs(), es, what);
        ct.add((o.small[0][1] as f64 - s1).abs(), es, what);
        // singular vectors move by ‖ΔAᵀA‖ / (σ₁² − σ₂²) with ‖ΔAᵀA‖ ≈ 4 u ‖A‖_F²; the two formulas of v₁ may
        // pick opposite signs where pp ≈ rr, and u₁ v₁ᵀ (all that ∇s uses) does not change with the sign
        let (_, u, v) = top_singular(&a);
        let ug = Vector2::new(o.small[1][0] as f64, o.small[1][1] as f64);
        let vg = Vector2::new(o.small[1][2] as f64, o.small[1][3] as f64);
        let d = ((ug - u).norm() + (vg - v).norm()).min((ug + u).norm() + (vg + v).norm());
        let gap = s1 * s1 - s2 * s2;
        let euv = 2.0 * 16.0 * U * a.norm().powi(2) / gap + 8.0 * U;
        cuv.add(d, euv, what);
    }
    verdict(&[cs, ct, cuv]);
}

fn accurate_atan2_and_acos() {
    let mut r = common::rng(0xa7a2);
    let base = &cases()[0];
    let mut ins = Vec::new();
    for i in 0..600 {
        let th: f64 = r.gen_range(-std::f64::consts::PI..std::f64::consts::PI);
        let rad = 10f64.powf(r.gen_range(-3.0..3.0));
        let (mut y, mut x) = (rad * th.sin(), rad * th.cos());
        let mut cc = r.gen_range(-1.0..1.0);
        match i {
            0 => (y, x, cc) = (0.0, 1.0, 1.0),
            1 => (y, x, cc) = (0.0, -1.0, -1.0),
            2 => (y, x, cc) = (1.0, 0.0, 0.0),
            3 => (y, x, cc) = (-1.0, 0.0, 1.0 - 2f64.powi(-24)),
            4 => (y, x, cc) = (0.0, 0.0, -1.0 + 2f64.powi(-24)),
            5 => (y, x, cc) = (1.0, 1.0, 1.0 - 1e-6),
            _ => {}
        }
        let mut c = case(
            base.model.clone(),
            base.q.clone(),
            base.qd.clone(),
            base.v.clone(),
            base.at,
        );
        c.input.m = [y as f32, x as f32, cc as f32, 0.0];
        ins.push(c);
    }
    let out = run(Stage::Angles, &ins);
    let mut ct = Check::new("atan2_acc");
    let mut cc = Check::new("acos_acc");
    for (c, o) in ins.iter().zip(&out) {
        let [y, x, cv, _] = c.input.m.map(|v| v as f64);
        // Cephes atanf: ~3.4 u relative error of the polynomial, plus an absolute rounding of u per
        // reduction step it took: π/4 + atan((t − 1)/(t + 1)) for t > tan(π/8), π/2 − a where |y| > |x|,
        // π − a where x < 0
        let th = y.atan2(x);
        let pi = std::f64::consts::PI;
        let t = y.abs().min(x.abs()) / y.abs().max(x.abs()).max(f64::MIN_POSITIVE);
        let steps = [
            (t > 0.41421356, pi / 4.0),
            (y.abs() > x.abs(), pi / 2.0),
            (x < 0.0, pi),
        ];
        let et = 4.0 * U * th.abs()
            + steps
                .iter()
                .map(|&(taken, v)| if taken { 2.0 * U * v } else { 0.0 })
                .sum::<f64>();
        ct.add((o.small[0][0] as f64 - th).abs(), et, || {
            format!("atan2({y:e}, {x:e})")
        });
        // acos(c) = atan2(√(1 − c²), c): atan2's error, plus the rounding of 1 − c², which moves the angle by
        // about u |c| / sin θ near c = ±1
        let a = cv.acos();
        let sin = a.sin();
        let ea =
            4.0 * U * (a + std::f64::consts::PI) + if sin > 0.0 { U * cv.abs() / sin } else { 0.0 };
        cc.add((o.small[0][1] as f64 - a).abs(), ea, || {
            format!("acos({cv:e})")
        });
    }
    verdict(&[ct, cc]);
}

/// D = J H⁻¹ J_Fᵀ in f64, for the derivative scale of ∇s.
fn d_matrix(c: &Case, q: &[f64]) -> Matrix2<f64> {
    let j = jacobian(&c.model, q);
    let jf = point_jacobian(&c.model, q, c.at);
    let xf = inertia(&c.model, q)
        .cholesky()
        .expect("H is positive definite")
        .solve(&jf.transpose());
    let d = &j * xf;
    Matrix2::new(d[(0, 0)], d[(0, 1)], d[(1, 0)], d[(1, 1)])
}

fn gradient_of_s() {
    let cases = cases();
    let out = run(Stage::Gradient, cases);
    let mut cg = Check::new("∇s");
    for (i, (c, o)) in cases.iter().zip(&out).enumerate() {
        let n = c.n();
        let nf = n as f64;
        let (_, g) = sensitivity_gradient(&c.model, &c.q, c.at).expect("H is positive definite");
        let gg = DVector::from_fn(n, |k, _| o.vec[k] as f64);
        // ∂s/∂q_k = u₁ᵀ (∂D/∂q_k) v₁: the kernel's D and its derivative terms are off by ~n u κ(H) relative
        // (solves with H), and u₁, v₁ by that over the relative gap (σ₁² − σ₂²)/σ₁²; the scale is the largest
        // ‖∂D/∂q_k‖ (f64 central differences)
        let d = d_matrix(c, &c.q);
        let (s1, s2) = singular_values2(&d);
        let hi = h_info(c);
        let dmax = (0..n)
            .map(|k| {
                let h = 1e-6;
                let mut qp = c.q.clone();
                let mut qm = c.q.clone();
                qp[k] += h;
                qm[k] -= h;
                ((d_matrix(c, &qp) - d_matrix(c, &qm)) / (2.0 * h)).norm()
            })
            .fold(0.0, f64::max);
        let gap = s1 * s1 / (s1 * s1 - s2 * s2);
        let eg = 16.0 * nf * U * (hi.kappa + gap) * dmax;
        cg.add((&gg - &g).amax(), eg, || c.what(i));
    }
    verdict(&[cg]);
}

/// θ̇_k = q̇_1 + … + q̇_k, the largest in magnitude.
fn max_theta_dot(qd: &[f64]) -> f64 {
    qd.iter()
        .scan(0.0, |t, v| {
            *t += v;
            Some(f64::abs(*t))
        })
        .fold(0.0, f64::max)
}

/// A bound on the kernel's error in h: h_j sums the terms m_k (c_k − p_j) × a_k with |c_k − p_j| ≤ L and
/// |a_k| ≤ L θ̇², at most (M + m_L) L² θ̇² in all, each off by a few u from its own rounding and the positions'
/// (4 n u L on the same levers): 8 n u (M + m_L) L² θ̇².
fn h_err(c: &Case) -> f64 {
    let nf = c.n() as f64;
    8.0 * nf * U * c.mass() * c.reach().powi(2) * max_theta_dot(&c.qd).powi(2)
}

fn coriolis_and_centrifugal_h() {
    let cases = cases();
    let out = run(Stage::Coriolis, cases);
    let mut ch = Check::new("h(q, q̇)");
    for (i, (c, o)) in cases.iter().zip(&out).enumerate() {
        let n = c.n();
        let h = coriolis(&c.model, &c.q, &c.qd);
        let hg = DVector::from_fn(n, |k, _| o.vec[k] as f64);
        ch.add((&hg - &h).amax(), h_err(c), || c.what(i));
    }
    verdict(&[ch]);
}

fn forward_dynamics_q_ddot() {
    let cases = cases();
    let out = run(Stage::Dynamics, cases);
    let mut cq = Check::new("q̈ = H⁻¹ (τ − h − g − B q̇)");
    let mut cok = Check::new("H positive definite");
    for (i, (c, o)) in cases.iter().zip(&out).enumerate() {
        let n = c.n();
        let nf = n as f64;
        let tau = DVector::from_column_slice(&c.v);
        let qdd =
            forward_dynamics(&c.model, &c.q, &c.qd, &tau, &[]).expect("H is positive definite");
        let qg = DVector::from_fn(n, |k, _| o.vec[k] as f64);
        let hi = h_info(c);
        // the right-hand side: h's bound, gravity torques g₀ (M + m_L) L off by n u relative, and the rounding
        // of τ − … − B q̇; then the solve as for H⁻¹ b
        let fr: f64 = c
            .model
            .links
            .iter()
            .zip(&c.qd)
            .map(|(l, v)| (l.friction * v).abs())
            .fold(0.0, f64::max);
        let erhs = h_err(c)
            + 16.0 * nf * U * c.model.gravity * c.mass() * c.reach()
            + 4.0 * U * (tau.amax() + fr);
        let eq = hi.inv_norm * (nf.sqrt() * erhs + nf * hi.entry_err * qdd.norm())
            + 4.0 * nf * U * hi.kappa * qdd.norm();
        cq.add((&qg - &qdd).norm(), eq, || c.what(i));
        cok.add(if o.ok == 1 { 0.0 } else { f64::INFINITY }, 1.0, || {
            c.what(i)
        });
    }
    verdict(&[cq, cok]);
}

fn the_trajectory_reference() {
    let mut r = common::rng(0x7ef);
    let base = &cases()[0];
    let mut ins = Vec::new();
    let mut refs = Vec::new();
    for i in 0..400 {
        let from = Vector2::new(r32(r.gen_range(-2.0..2.0)), r32(r.gen_range(-2.0..2.0)));
        let tr = if i % 5 == 0 {
            Trajectory::Hold(from)
        } else {
            // a line as crate::sim builds it: a trapezoid, or a triangle when too short to reach vmax
            let to = Vector2::new(r.gen_range(-2.0..2.0), r.gen_range(-2.0..2.0));
            let (accel, vmax, start): (f64, f64, f64) = (
                r.gen_range(0.2..5.0),
                r.gen_range(0.1..2.0),
                r.gen_range(0.0..0.5),
            );
            let length = (to - from).norm();
            let dir = (to - from) / length;
            let (vpeak, t_acc, t_cruise) = if length >= vmax * vmax / accel {
                (vmax, vmax / accel, (length - vmax * vmax / accel) / vmax)
            } else {
                let t = (length / accel).sqrt();
                (accel * t, t, 0.0)
            };
            Trajectory::Line {
                from,
                dir: dir.map(r32),
                length: r32(length),
                start: r32(start),
                accel: r32(accel),
                vpeak: r32(vpeak),
                t_acc: r32(t_acc),
                t_cruise: r32(t_cruise),
            }
        };
        let t = r32(r.gen_range(0.0..6.0));
        let mut c = case(
            base.model.clone(),
            base.q.clone(),
            base.qd.clone(),
            base.v.clone(),
            base.at,
        );
        (c.input.traj_kind, c.input.traj) = forcesweep::gpu::rollout::trajectory_params(&tr);
        c.input.t = t as f32;
        ins.push(c);
        refs.push((tr, t));
    }
    let out = run(Stage::Reference, &ins);
    let mut cx = Check::new("x_d");
    let mut cv = Check::new("ẋ_d");
    let mut ca = Check::new("ẍ_d (away from the phase switches)");
    for (i, (o, (tr, t))) in out.iter().zip(&refs).enumerate() {
        let want: TaskRef = tr.at(*t);
        let got = |a: [f32; 4], k: usize| Vector2::new(a[k] as f64, a[k + 1] as f64);
        let what = || format!("trajectory {i} {tr:?} at t = {t}");
        // a handful of f32 products and sums of magnitudes up to |from| + length, vpeak, accel
        let (len, vpeak, accel, switches) = match *tr {
            Trajectory::Hold(_) => (0.0, 0.0, 0.0, vec![]),
            Trajectory::Line {
                length,
                start,
                accel,
                vpeak,
                t_acc,
                t_cruise,
                ..
            } => (
                length,
                vpeak,
                accel,
                vec![
                    start,
                    start + t_acc,
                    start + t_acc + t_cruise,
                    start + 2.0 * t_acc + t_cruise,
                ],
            ),
        };
        let from = match *tr {
            Trajectory::Hold(x) => x,
            Trajectory::Line { from, .. } => from,
        };
        let ex = 8.0 * U * (from.norm() + len);
        // near a switch the f32 time may fall in the other phase: s and v are continuous there (their
        // slopes are at most vpeak and accel), ẍ jumps
        let near = switches
            .iter()
            .map(|s| (t - s).abs())
            .fold(f64::INFINITY, f64::min);
        let et = 8.0 * U * (t + switches.last().copied().unwrap_or(0.0));
        cx.add((got(o.small[0], 0) - want.x).norm(), ex + vpeak * et, what);
        cv.add(
            (got(o.small[0], 2) - want.xd).norm(),
            8.0 * U * vpeak + accel * et,
            what,
        );
        if near > et {
            ca.add(
                (got(o.small[1], 0) - want.xdd).norm(),
                8.0 * U * accel,
                what,
            );
        }
    }
    verdict(&[cx, cv, ca]);
}

crate::common::tests!(
    cpu: [
    ],
    gpu: [
        kinematics_body_point_and_jacobian,
        h_inverse_jt_gram_and_the_singular_rule,
        force_sums_and_s,
        inertia_cholesky_and_solve,
        sigma_max_and_the_top_singular_triplet,
        accurate_atan2_and_acos,
        gradient_of_s,
        coriolis_and_centrifugal_h,
        forward_dynamics_q_ddot,
        the_trajectory_reference,
    ],
);
