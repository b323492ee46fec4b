//! The sweep's per-cell mathematics on fixed-size arrays: the same formulas as the readable definitions in
//! [`super::ik`] (the two-link closure), [`super::kinematics`] (joint positions, point Jacobians, eq. 8),
//! [`super::dynamics`] (H), [`super::inverse`] (J⁺ eq. 26, J̄ eq. 28, with their singularity rules) and
//! [`super::measures`] (ψ eq. 18, ψ_F eq. 16, s eq. 31, with the 2×2 singular values of
//! [`super::inverse::singular_values2`]), written for an arm of `N` links known at compile time —
//! stack arrays, no allocation per cell — as the WGSL kernel is specialised per arm size. The f64 sweep engine
//! runs this; `tests/f64_reference/fixed_size_twins_agree.rs` holds it against the `DMatrix` definitions on random arms.

use nalgebra::Vector2;

use super::ik::{wrap_angle, Branch};
use super::kinematics::BodyPoint;
use super::SINGULAR_RATIO;
use crate::model::Model;

/// An arm of `N` links, as arrays.
#[derive(Debug, Clone, Copy)]
pub struct FixedArm<const N: usize> {
    pub length: [f64; N],
    pub mass: [f64; N],
    pub com: [f64; N],
    pub inertia: [f64; N],
    pub payload: f64,
}

impl<const N: usize> FixedArm<N> {
    /// The arm of `model`, which must have `N` links.
    pub fn new(model: &Model) -> FixedArm<N> {
        assert_eq!(model.n(), N, "a FixedArm<{N}> of a {}-link arm", model.n());
        let pick = |f: fn(&crate::model::Link) -> f64| std::array::from_fn(|k| f(&model.links[k]));
        FixedArm {
            length: pick(|l| l.length),
            mass: pick(|l| l.mass),
            com: pick(|l| l.com),
            inertia: pick(|l| l.inertia),
            payload: model.payload,
        }
    }
}

/// A 2×N matrix, row-major: `m[row][col]`.
type Mat2N<const N: usize> = [[f64; N]; 2];

/// Joint positions p_0 … p_{N} for absolute angles `theta` (as [`super::kinematics::joint_positions`]).
fn joints<const N: usize>(arm: &FixedArm<N>, cs: &[(f64, f64); N]) -> [[f64; 2]; N] {
    // p[k] is joint k+1 (p_1 … p_N); p_0 is the origin
    let mut p = [[0.0; 2]; N];
    let mut acc = [0.0f64; 2];
    for k in 0..N {
        acc = [
            acc[0] + arm.length[k] * cs[k].0,
            acc[1] + arm.length[k] * cs[k].1,
        ];
        p[k] = acc;
    }
    p
}

/// The world position of a point at `dist` on link `link` (as [`super::kinematics::point`]).
fn point<const N: usize>(
    arm: &FixedArm<N>,
    cs: &[(f64, f64); N],
    link: usize,
    dist: f64,
) -> [f64; 2] {
    let mut r = [0.0f64; 2];
    for k in 0..link {
        r = [
            r[0] + arm.length[k] * cs[k].0,
            r[1] + arm.length[k] * cs[k].1,
        ];
    }
    [r[0] + dist * cs[link].0, r[1] + dist * cs[link].1]
}

/// The point Jacobian (eq. 8) of the point `r` on link `link`, zero beyond it.
fn point_jacobian<const N: usize>(p: &[[f64; 2]; N], r: [f64; 2], link: usize) -> Mat2N<N> {
    let mut jac = [[0.0; N]; 2];
    for j in 0..=link {
        let base = if j == 0 { [0.0, 0.0] } else { p[j - 1] };
        jac[0][j] = -(r[1] - base[1]);
        jac[1][j] = r[0] - base[0];
    }
    jac
}

/// H(q) (as [`super::dynamics::inertia`]): Σ_k m_k J_ckᵀ J_ck + I_k on the block of joints 1…k, plus the payload.
fn inertia<const N: usize>(
    arm: &FixedArm<N>,
    cs: &[(f64, f64); N],
    p: &[[f64; 2]; N],
    jtip: &Mat2N<N>,
) -> [[f64; N]; N] {
    let mut h = [[0.0; N]; N];
    for k in 0..N {
        let jc = point_jacobian(p, point(arm, cs, k, arm.com[k]), k);
        for a in 0..=k {
            for b in 0..=k {
                h[a][b] += arm.mass[k] * (jc[0][a] * jc[0][b] + jc[1][a] * jc[1][b]);
                h[a][b] += arm.inertia[k];
            }
        }
    }
    if arm.payload != 0.0 {
        for a in 0..N {
            for b in 0..N {
                h[a][b] += arm.payload * (jtip[0][a] * jtip[0][b] + jtip[1][a] * jtip[1][b]);
            }
        }
    }
    h
}

/// The Cholesky factor L of H (lower, H = L Lᵀ); `None` when H is not positive definite.
fn cholesky<const N: usize>(h: &[[f64; N]; N]) -> Option<[[f64; N]; N]> {
    let mut l = [[0.0; N]; N];
    for i in 0..N {
        for j in 0..=i {
            let mut s = h[i][j];
            for k in 0..j {
                s -= l[i][k] * l[j][k];
            }
            if i == j {
                if s <= 0.0 || !s.is_finite() {
                    return None;
                }
                l[i][i] = s.sqrt();
            } else {
                l[i][j] = s / l[j][j];
            }
        }
    }
    Some(l)
}

/// H⁻¹ Bᵀ for a 2×N B (an N×2 result, stored as its two columns).
fn solve<const N: usize>(l: &[[f64; N]; N], b: &Mat2N<N>) -> Mat2N<N> {
    let mut x = *b;
    for col in x.iter_mut() {
        for i in 0..N {
            let mut s = col[i];
            for k in 0..i {
                s -= l[i][k] * col[k];
            }
            col[i] = s / l[i][i];
        }
        for i in (0..N).rev() {
            let mut s = col[i];
            for k in i + 1..N {
                s -= l[k][i] * col[k];
            }
            col[i] = s / l[i][i];
        }
    }
    x
}

/// A · Bᵀ for 2×N A and B: a 2×2 `[[a00, a01], [a10, a11]]`.
fn mul_t<const N: usize>(a: &Mat2N<N>, b: &Mat2N<N>) -> [[f64; 2]; 2] {
    let dot = |u: &[f64; N], v: &[f64; N]| (0..N).map(|k| u[k] * v[k]).sum::<f64>();
    [
        [dot(&a[0], &b[0]), dot(&a[0], &b[1])],
        [dot(&a[1], &b[0]), dot(&a[1], &b[1])],
    ]
}

/// The inverse of a 2×2 with the singularity rule of [`super::inverse`] (κ below the square of the threshold).
fn inv2(m: [[f64; 2]; 2]) -> Option<[[f64; 2]; 2]> {
    let (smax, smin) = singular_values(m);
    let ratio = if smax > 0.0 { smin / smax } else { 0.0 };
    let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
    if ratio < SINGULAR_RATIO * SINGULAR_RATIO || det == 0.0 {
        return None;
    }
    Some([
        [m[1][1] / det, -m[0][1] / det],
        [-m[1][0] / det, m[0][0] / det],
    ])
}

/// σ_min/σ_max of J from its Gram matrix (as [`super::inverse::condition_ratio`]).
fn condition_ratio(g: [[f64; 2]; 2]) -> f64 {
    let tr = 0.5 * (g[0][0] + g[1][1]);
    let d = hypot(0.5 * (g[0][0] - g[1][1]), g[0][1]);
    let lmax = tr + d;
    if lmax <= 0.0 {
        return 0.0;
    }
    let det = g[0][0] * g[1][1] - g[0][1] * g[1][0];
    ((det / lmax).max(0.0) / lmax).sqrt()
}

/// J#ᵀ J_Fᵀ for J# = W Y with Y an N×2 given by its columns and W the 2×2 inverse: (Y W)ᵀ J_Fᵀ.
fn static_map<const N: usize>(y: &Mat2N<N>, w: &[[f64; 2]; 2], jf: &Mat2N<N>) -> [[f64; 2]; 2] {
    // J#[k][a] = Σ_c y[c][k] w[c][a]; (J#ᵀ J_Fᵀ)[a][b] = Σ_k J#[k][a] jf[b][k]
    let mut js = [[0.0; N]; 2];
    for k in 0..N {
        for a in 0..2 {
            js[a][k] = y[0][k] * w[0][a] + y[1][k] * w[1][a];
        }
    }
    mul_t(&js, jf)
}

/// √(x² + y²) without the overflow guard of `f64::hypot` (the values here are far from overflow), which costs
/// more than the rest of a measure.
#[inline]
fn hypot(x: f64, y: f64) -> f64 {
    (x * x + y * y).sqrt()
}

/// σ_max and σ_min of a 2×2 (the formulas of [`singular_values2`]).
fn singular_values(m: [[f64; 2]; 2]) -> (f64, f64) {
    let (p, q, r, s) = (m[0][0], m[0][1], m[1][0], m[1][1]);
    let half = 0.5 * (p * p + q * q + r * r + s * s);
    let d1 = 0.5 * (p * p + q * q - r * r - s * s);
    let smax = (half + hypot(d1, p * r + q * s)).sqrt();
    let det = (p * s - q * r).abs();
    (smax, if smax > 0.0 { det / smax } else { 0.0 })
}

fn sigma_max(m: [[f64; 2]; 2]) -> f64 {
    singular_values(m).0
}

/// ψ, ψ_F for the normalised direction `dir`.
fn psi_pair(map: [[f64; 2]; 2], dir: [f64; 2]) -> (f64, f64) {
    let v = [
        map[0][0] * dir[0] + map[0][1] * dir[1],
        map[1][0] * dir[0] + map[1][1] * dir[1],
    ];
    (sigma_max(map), hypot(v[0], v[1]))
}

/// The five sweep measures (ψ⁺, ψ̄, ψ_F⁺, ψ_F̄, s) for each point, into `out` (5 per point, as
/// [`super::measures::sweep_measures`]), at the configuration whose absolute link angles θ_k have the
/// (cos θ_k, sin θ_k) `cs` (from [`free_part`] and [`close`]).
pub fn measures<const N: usize>(
    arm: &FixedArm<N>,
    cs: &[(f64, f64); N],
    points: &[BodyPoint],
    dir: Vector2<f64>,
    out: &mut [[f64; 5]],
) {
    let cs = *cs;
    let p = joints(arm, &cs);
    let jtip = point_jacobian(&p, p[N - 1], N - 1);
    let h = inertia(arm, &cs, &p, &jtip);
    let chol = cholesky(&h);
    let g = mul_t(&jtip, &jtip);
    let regular = condition_ratio(g) >= SINGULAR_RATIO && condition_ratio(g).is_finite();
    let gi = if regular { inv2(g) } else { None };
    let x = chol.as_ref().map(|l| solve(l, &jtip)); // H⁻¹ Jᵀ
    let mi = match (&x, regular) {
        (Some(x), true) => inv2(mul_t(&jtip, x)),
        _ => None,
    };
    let d = {
        let n = dir.norm();
        [dir.x / n, dir.y / n]
    };
    for (o, at) in out.iter_mut().zip(points) {
        let jf = point_jacobian(&p, point(arm, &cs, at.link, at.dist), at.link);
        let s = match &chol {
            Some(l) => sigma_max(mul_t(&jtip, &solve(l, &jf))),
            None => f64::NAN,
        };
        *o = match (gi, mi, &x) {
            (Some(gi), Some(mi), Some(x)) => {
                let (pp, pfp) = psi_pair(static_map(&jtip, &gi, &jf), d);
                let (pd, pfd) = psi_pair(static_map(x, &mi, &jf), d);
                [pp, pd, pfp, pfd, s]
            }
            _ => [
                f64::INFINITY,
                f64::INFINITY,
                f64::INFINITY,
                f64::INFINITY,
                s,
            ],
        };
    }
}

/// The two-link closure (as [`super::ik::solve_last_two`]): q with the last two joints solved, or `None`
/// outside 𝒜. `base` and `theta_base` are joint n−1's position and θ_{n−2}, and `atan_r` the direction of the
/// target from it, shared by both branches. The cos/sin of the last two absolute angles go into `cs[N−2..]`,
/// from the closure's geometry instead of trigonometry: with w = (a + b cos q_n, b sin q_n), |w| = |r| and
/// θ_{n−1} = ∠r − ∠w.
#[allow(clippy::too_many_arguments)]
pub fn close<const N: usize>(
    arm: &FixedArm<N>,
    q_free: &[f64],
    base: [f64; 2],
    theta_base: f64,
    atan_r: f64,
    target: Vector2<f64>,
    branch: Branch,
    cs: &mut [(f64, f64); N],
) -> Option<[f64; N]> {
    let (a, b) = (arm.length[N - 2], arm.length[N - 1]);
    let r = [target.x - base[0], target.y - base[1]];
    let r2 = r[0] * r[0] + r[1] * r[1];
    let c = (r2 - a * a - b * b) / (2.0 * a * b);
    if c.is_nan() || c.abs() > 1.0 {
        return None;
    }
    let sn = branch.sign() * (1.0 - c * c).max(0.0).sqrt();
    let w = [a + b * c, b * sn];
    let qn = branch.sign() * c.acos();
    let qn1 = atan_r - w[1].atan2(w[0]) - theta_base;
    let (cu, su) = (
        (r[0] * w[0] + r[1] * w[1]) / r2,
        (r[1] * w[0] - r[0] * w[1]) / r2,
    );
    cs[N - 2] = (cu, su);
    cs[N - 1] = (cu * c - su * sn, su * c + cu * sn);
    let mut q = [0.0; N];
    q[..N - 2].copy_from_slice(q_free);
    q[N - 2] = wrap_angle(qn1);
    q[N - 1] = qn;
    Some(q)
}

/// Joint n−1's position and θ_{n−2} for the free joints (as the closure's reference computes them), with
/// (cos θ_k, sin θ_k) of the free joints' absolute angles into `cs`.
pub fn free_part<const N: usize>(
    arm: &FixedArm<N>,
    q_free: &[f64],
    cs: &mut [(f64, f64)],
) -> ([f64; 2], f64) {
    let mut theta = 0.0;
    let mut p = [0.0f64; 2];
    for k in 0..N - 2 {
        theta += q_free[k];
        cs[k] = (theta.cos(), theta.sin());
        p = [
            p[0] + arm.length[k] * cs[k].0,
            p[1] + arm.length[k] * cs[k].1,
        ];
    }
    // the reference extends q with two zeros: links n−1 and n add nothing before joint n−1
    (p, q_free.iter().sum())
}
