//! Generalized inverses of the m×n tip Jacobian (m = 2 in the plane, 3 or 6 in space) and their null-space
//! projectors. 2×2 Gram matrices keep their closed forms; larger ones go through nalgebra's symmetric
//! eigendecomposition (conditioning) and Cholesky factor (inverse).
//!
//! - Moore–Penrose J⁺ = Jᵀ (J Jᵀ)⁻¹ (eq. 26);
//! - weighted J_W⁺ = W⁻¹ Jᵀ (J W⁻¹ Jᵀ)⁻¹ (eq. 27), W symmetric positive definite;
//! - dynamically consistent J̄ = H⁻¹ Jᵀ (J H⁻¹ Jᵀ)⁻¹ (eq. 28), i.e. J_W⁺ with W = H;
//! - null-space projector N = I − J# J, so that J N = 0 for every right inverse J# (J J# = I).
//!
//! Each inverse is refused (an [`AlgoError::Singular`]) where σ_min(J)/σ_max(J) < [`SINGULAR_RATIO`].

use nalgebra::{DMatrix, Matrix2};

use super::{AlgoError, SINGULAR_RATIO};

/// The most iterations an f64 SVD or symmetric eigendecomposition may take (nalgebra's own loops run until they
/// converge, which a matrix holding an infinity never does): far more than any finite matrix of the sizes here
/// needs.
pub const MAX_DECOMPOSITION_ITERATIONS: usize = 10_000;

/// Whether every entry of a matrix is finite: the iterative decompositions are refused anything else.
pub fn all_finite(a: &DMatrix<f64>) -> bool {
    a.iter().all(|x| x.is_finite())
}

/// Singular values (σ_max, σ_min over min(rows, cols) values) of any matrix: the closed form for 2×2, nalgebra's
/// SVD otherwise; NaN for a matrix with a non-finite entry (or one whose SVD did not converge within
/// [`MAX_DECOMPOSITION_ITERATIONS`]), never a loop without end.
pub fn singular_values(a: &DMatrix<f64>) -> (f64, f64) {
    if !all_finite(a) {
        return (f64::NAN, f64::NAN);
    }
    if a.nrows() == 2 && a.ncols() == 2 {
        return singular_values2(&Matrix2::new(a[(0, 0)], a[(0, 1)], a[(1, 0)], a[(1, 1)]));
    }
    if a.is_empty() {
        return (0.0, 0.0);
    }
    match a
        .clone()
        .try_svd(false, false, f64::EPSILON, MAX_DECOMPOSITION_ITERATIONS)
    {
        Some(svd) => (svd.singular_values.max(), svd.singular_values.min()),
        None => (f64::NAN, f64::NAN),
    }
}

/// The eigenvalues of a symmetric matrix, or None for one with a non-finite entry or whose decomposition did not
/// converge within [`MAX_DECOMPOSITION_ITERATIONS`].
pub fn symmetric_eigenvalues(m: &DMatrix<f64>) -> Option<nalgebra::DVector<f64>> {
    if !all_finite(m) {
        return None;
    }
    m.clone()
        .try_symmetric_eigen(f64::EPSILON, MAX_DECOMPOSITION_ITERATIONS)
        .map(|e| e.eigenvalues)
}

/// σ_max of any matrix (its spectral norm).
pub fn sigma_max(a: &DMatrix<f64>) -> f64 {
    singular_values(a).0
}

/// Which generalized inverse J# a measure or controller uses.
#[derive(Debug, Clone, PartialEq)]
pub enum Inverse {
    /// J⁺ (eq. 26).
    Pinv,
    /// J̄ (eq. 28).
    Dyn,
    /// J_W⁺ (eq. 27) with the given symmetric positive definite W (n×n).
    Weighted(DMatrix<f64>),
}

/// Singular values (σ_max, σ_min) of a 2×2 matrix, in closed form.
pub fn singular_values2(a: &Matrix2<f64>) -> (f64, f64) {
    let (p, q, r, s) = (a[(0, 0)], a[(0, 1)], a[(1, 0)], a[(1, 1)]);
    // σ² are the eigenvalues of AᵀA: (‖A‖_F² ± √((‖A‖_F²)² − 4 det²)) / 2, written without cancellation.
    let half = 0.5 * (p * p + q * q + r * r + s * s);
    let d1 = 0.5 * (p * p + q * q - r * r - s * s);
    let off = p * r + q * s;
    let root = d1.hypot(off);
    let smax2 = half + root;
    let smax = smax2.sqrt();
    let det = (p * s - q * r).abs();
    let smin = if smax > 0.0 { det / smax } else { 0.0 };
    (smax, smin)
}

/// Largest singular value (spectral norm) of a 2×2 matrix.
pub fn sigma_max2(a: &Matrix2<f64>) -> f64 {
    singular_values2(a).0
}

/// σ_min(J)/σ_max(J) of an m×n Jacobian (for m = 2 from the 2×2 Gram matrix J Jᵀ in closed form); 0 for J = 0
/// and for m > n.
pub fn condition_ratio(j: &DMatrix<f64>) -> f64 {
    if j.nrows() != 2 {
        if j.nrows() > j.ncols() {
            return 0.0;
        }
        let (smax, smin) = singular_values(j);
        return if smax > 0.0 { smin / smax } else { 0.0 };
    }
    let g = j * j.transpose();
    condition_ratio_gram(&Matrix2::new(g[(0, 0)], g[(0, 1)], g[(1, 0)], g[(1, 1)]))
}

/// σ_min/σ_max of a 2-row J from its Gram matrix J Jᵀ (the closed form of [`condition_ratio`]).
pub fn condition_ratio_gram(g: &Matrix2<f64>) -> f64 {
    // eigenvalues of the SPD Gram matrix are the squared singular values of J
    let tr = 0.5 * (g[(0, 0)] + g[(1, 1)]);
    let d = (0.5 * (g[(0, 0)] - g[(1, 1)])).hypot(g[(0, 1)]);
    let lmax = tr + d;
    if lmax <= 0.0 {
        return 0.0;
    }
    let det = g[(0, 0)] * g[(1, 1)] - g[(0, 1)] * g[(1, 0)];
    let lmin = (det / lmax).max(0.0);
    (lmin / lmax).sqrt()
}

fn check_jacobian(j: &DMatrix<f64>) -> Result<(), AlgoError> {
    let ratio = condition_ratio(j);
    if ratio < SINGULAR_RATIO || !ratio.is_finite() {
        return Err(AlgoError::Singular {
            what: "the tip Jacobian J",
            ratio,
            threshold: SINGULAR_RATIO,
        });
    }
    Ok(())
}

/// The inverse of the m×m Gram matrix J W⁻¹ Jᵀ, refused where its condition is below the squared threshold.
pub fn inv_gram(m: &DMatrix<f64>) -> Result<DMatrix<f64>, AlgoError> {
    if m.nrows() == 2 {
        return inv2(m);
    }
    let sing = |ratio: f64| AlgoError::Singular {
        what: "J W⁻¹ Jᵀ",
        ratio,
        threshold: SINGULAR_RATIO * SINGULAR_RATIO,
    };
    let Some(ev) = symmetric_eigenvalues(m) else {
        return Err(sing(f64::NAN));
    };
    let (lmax, lmin) = (ev.max(), ev.min());
    let ratio = if lmax > 0.0 {
        (lmin / lmax).max(0.0)
    } else {
        0.0
    };
    if ratio < SINGULAR_RATIO * SINGULAR_RATIO || !ratio.is_finite() {
        return Err(sing(ratio));
    }
    let chol = m.clone().cholesky().ok_or(sing(ratio))?;
    Ok(chol.inverse())
}

fn inv2(m: &DMatrix<f64>) -> Result<DMatrix<f64>, AlgoError> {
    let inv = inv2_checked(&Matrix2::new(m[(0, 0)], m[(0, 1)], m[(1, 0)], m[(1, 1)]))?;
    Ok(DMatrix::from_row_slice(
        2,
        2,
        &[inv[(0, 0)], inv[(0, 1)], inv[(1, 0)], inv[(1, 1)]],
    ))
}

/// The inverse of a 2×2 Gram-type matrix J W⁻¹ Jᵀ, refused as singular below the square of [`SINGULAR_RATIO`].
pub fn inv2_checked(m2: &Matrix2<f64>) -> Result<Matrix2<f64>, AlgoError> {
    let (smax, smin) = singular_values2(m2);
    let ratio = if smax > 0.0 { smin / smax } else { 0.0 };
    // (J W⁻¹ Jᵀ) has the squared condition of J, so compare against the square of the threshold
    if ratio < SINGULAR_RATIO * SINGULAR_RATIO {
        return Err(AlgoError::Singular {
            what: "J W⁻¹ Jᵀ",
            ratio,
            threshold: SINGULAR_RATIO * SINGULAR_RATIO,
        });
    }
    m2.try_inverse().ok_or(AlgoError::Singular {
        what: "J W⁻¹ Jᵀ",
        ratio,
        threshold: SINGULAR_RATIO * SINGULAR_RATIO,
    })
}

/// J⁺ = Jᵀ (J Jᵀ)⁻¹ (eq. 26), n×m.
pub fn pinv(j: &DMatrix<f64>) -> Result<DMatrix<f64>, AlgoError> {
    check_jacobian(j)?;
    let jt = j.transpose();
    Ok(&jt * inv_gram(&(j * &jt))?)
}

/// W⁻¹ Jᵀ (J W⁻¹ Jᵀ)⁻¹ for an SPD `w` (eq. 27; eq. 28 with W = H).
pub fn weighted_pinv(j: &DMatrix<f64>, w: &DMatrix<f64>) -> Result<DMatrix<f64>, AlgoError> {
    check_jacobian(j)?;
    let chol = w.clone().cholesky().ok_or(AlgoError::InertiaNotPd)?;
    let y = chol.solve(&j.transpose()); // W⁻¹ Jᵀ, n×m
    let m = j * &y;
    Ok(y * inv_gram(&m)?)
}

/// J̄ = H⁻¹ Jᵀ (J H⁻¹ Jᵀ)⁻¹ (eq. 28), n×m.
pub fn dyn_consistent(j: &DMatrix<f64>, h: &DMatrix<f64>) -> Result<DMatrix<f64>, AlgoError> {
    weighted_pinv(j, h)
}

/// The chosen J# at a configuration, given J and H.
pub fn generalized(
    inv: &Inverse,
    j: &DMatrix<f64>,
    h: &DMatrix<f64>,
) -> Result<DMatrix<f64>, AlgoError> {
    match inv {
        Inverse::Pinv => pinv(j),
        Inverse::Dyn => dyn_consistent(j, h),
        Inverse::Weighted(w) => {
            if w.nrows() != j.ncols() || w.ncols() != j.ncols() {
                return Err(AlgoError::Dimension {
                    what: "W",
                    got: w.nrows(),
                    expected: j.ncols(),
                });
            }
            weighted_pinv(j, w)
        }
    }
}

/// Null-space projector N = I − J# J (n×n).
pub fn null_projector(j: &DMatrix<f64>, jsharp: &DMatrix<f64>) -> DMatrix<f64> {
    let n = j.ncols();
    DMatrix::identity(n, n) - jsharp * j
}
