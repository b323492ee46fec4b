//! The f64 reference path (nalgebra). Every number forcesweep produces elsewhere — the WGSL kernels, the renderer's
//! annotations, the rollouts — is a port of, or is checked against, the functions here. The mathematics is
//! documented once, in these modules, with the equation numbers of Žlajpah & Nemec (stated in the project's words in `docs/math.md`).
//!
//! - [`kinematics`]: forward kinematics of joints, tip and body points; point Jacobians (eq. 8); J̇q̇.
//! - [`dynamics`]: H(q), h(q, q̇), g(q), friction, forward dynamics of eq. 29, energies.
//! - [`inverse`]: J⁺ (26), J_W⁺ (27), J̄ (28) and the null-space projector N = I − J#J.
//! - [`measures`]: F_eq (10), τ_eq (11), ψ_F (16), ψ (18), s (31), H_R, the Lemma 2 / Lemma 3 predicates, and
//!   [`measures::evaluate`], everything at one configuration.
//! - [`control`]: the controller of eq. 33 with null-space gradient projection of s (eqs. 39–40).
//! - [`integrate`]: fixed-step RK4 with the input held over the step.
//! - [`ik`]: the redundant space 𝒜: grids over q1…q_{n−2} and the two-link closure of the last two joints.
//! - [`fixed`]: the sweep's per-cell mathematics again on fixed-size arrays (no allocation), for the f64 sweep
//!   engine; held against the definitions above by a test.
//! - [`fixed_control`]: the controller and the plant of a planar task again on fixed-size types, for the f64
//!   rollout loop; held against [`control`] and [`arm`] by the same test.

pub mod arm;
pub mod control;
pub mod dynamics;
pub mod fixed;
pub mod fixed_control;
pub mod ik;
pub mod integrate;
pub mod inverse;
pub mod kinematics;
pub mod manifold;
pub mod measures;
pub mod polish;
pub mod rigid;

pub use kinematics::BodyPoint;

/// Failures of the reference algorithms that depend on the configuration, not on a bug.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AlgoError {
    #[error(
        "{what} is singular at this configuration (σ_min/σ_max = {ratio:.3e} < {threshold:.0e})"
    )]
    Singular {
        what: &'static str,
        ratio: f64,
        threshold: f64,
    },
    #[error("the joint-space inertia H is not positive definite at this configuration")]
    InertiaNotPd,
    #[error("{what} has {got} entries, the arm has {expected} joints")]
    Dimension {
        what: &'static str,
        got: usize,
        expected: usize,
    },
}

/// Configurations whose tip Jacobian has σ_min/σ_max below this are treated as singular by the f64 path:
/// J⁺, J̄ and J_W⁺ are not formed there (their entries would grow like 1/σ_min).
pub const SINGULAR_RATIO: f64 = 1e-10;
