//! The closed loop of a translational task on fixed-size types: the controller of eq. 33 with the analytic ∇S
//! ([`super::control`], [`super::measures::sensitivity_gradient_arm`]) and the plant's forward dynamics
//! ([`super::arm::Arm::forward_dynamics`]), for a chain of `N` joints known at compile time — nalgebra's
//! `SMatrix`/`SVector` and the stack arrays of [`super::rigid::fixed`], nothing allocated per step — so that the
//! f64 rollout loop ([`crate::sim::fixed`]) runs the same numbers as the definitions without their `DMatrix`
//! overhead. The formulas are not repeated here: each function names the one it twins, and
//! `tests/f64_reference/fixed_size_twins_agree.rs` holds them against each other on random chains and states.
//!
//! Covered: the plane task (D = 2) and the position task (D = 3), J⁺, J̄ and J_W⁺, the analytic ∇S of any number of
//! weighted points, φ̇ by the central difference along q̇ or zero, friction compensated or not, both gradient
//! metrics. The D×D steps keep the definitions' own forms: the 2×2 closed forms for D = 2, and for D = 3 the
//! definitions' `DMatrix` SVD and symmetric eigendecomposition themselves (a few small allocations per step there;
//! the kinematics, dynamics and derivatives stay on the stack). A controller this does not cover
//! ([`Gradient::CentralDifference`], the pose task) makes [`FixedController::new`] return `None`, and the caller
//! runs the definitions.

use glam::DVec3;
use nalgebra::{Cholesky, Const, DMatrix, Matrix2, SMatrix, SVector};

use super::arm::{Arm, OnChain, Task};
use super::control::{Controller, Gradient, Metric, PhiDot, TaskRef};
use super::dynamics::lift;
use super::inverse::{condition_ratio, condition_ratio_gram, inv2_checked, inv_gram, Inverse};
use super::measures::{top_singular, top_singular_any};
use super::rigid::fixed::{self as rf, FramesN};
use super::{AlgoError, SINGULAR_RATIO};
use crate::model::chain::{Chain, ChainPoint};

type MatN<const N: usize> = SMatrix<f64, N, N>;
type MatDN<const D: usize, const N: usize> = SMatrix<f64, D, N>;
type VecN<const N: usize> = SVector<f64, N>;
type CholN<const N: usize> = Cholesky<f64, Const<N>>;

/// The generalized inverse of eqs. 26–28 with its weight.
#[derive(Debug, Clone, Copy)]
enum InverseN<const N: usize> {
    Pinv,
    Dyn,
    Weighted(MatN<N>),
}

/// A [`Controller`] of a D-dimensional translational task on an N-joint chain, as fixed-size values.
#[derive(Debug, Clone)]
pub struct FixedController<const D: usize, const N: usize> {
    inverse: InverseN<N>,
    kp: SVector<f64, D>,
    kv: SVector<f64, D>,
    kn: VecN<N>,
    k: VecN<N>,
    metric: Metric,
    points: Vec<(ChainPoint, f64)>,
    phi_dot: PhiDot,
    compensate_friction: bool,
    hess_step: f64,
}

/// What [`FixedController::torque`] computed besides τ (as [`super::control::ControlOut`]), and what the plant
/// shares with it at the same state.
#[derive(Debug, Clone)]
pub struct FixedOut<const D: usize, const N: usize> {
    pub tau: [f64; N],
    pub e: [f64; D],
    pub x: [f64; D],
    pub s: f64,
    pub at_q: PlantAtQ<N>,
}

/// The frames, H's factor, h and g at the controller's state: the first RK4 stage and the external torque of
/// the step are evaluated there, so they reuse them (the same numbers [`forward_dynamics`] and
/// [`external_torque`] would form again).
#[derive(Debug, Clone)]
pub struct PlantAtQ<const N: usize> {
    fr: FramesN<N>,
    h_factor: Option<CholN<N>>,
    cor: VecN<N>,
    grav: VecN<N>,
}

impl<const N: usize> PlantAtQ<N> {
    /// [`forward_dynamics`] at this state.
    pub fn acceleration(
        &self,
        chain: &Chain,
        qd: &[f64; N],
        held: &[f64; N],
    ) -> Result<[f64; N], AlgoError> {
        let fric = VecN::from_fn(|i, _| chain.joints[i].damping * qd[i]);
        let rhs = VecN::from(*held) - self.cor - self.grav - fric;
        let chol = self.h_factor.as_ref().ok_or(AlgoError::InertiaNotPd)?;
        Ok(chol.solve(&rhs).into())
    }

    /// [`external_torque`] at this state.
    pub fn external_torque(
        &self,
        chain: &Chain,
        forces: impl Iterator<Item = (ChainPoint, DVec3)>,
    ) -> [f64; N] {
        external_torque_at(chain, &self.fr, forces)
    }
}

impl<const D: usize, const N: usize> FixedController<D, N> {
    /// The twin of `c` on `arm`, or `None` where this module does not cover it.
    pub fn new<P: OnChain>(arm: &Arm, c: &Controller<D, P>) -> Option<FixedController<D, N>> {
        let task = match D {
            2 => Task::Plane,
            3 => Task::Position,
            _ => return None,
        };
        if arm.n() != N || arm.task != task || c.gradient != Gradient::Analytic {
            return None;
        }
        let inverse = match &c.inverse {
            Inverse::Pinv => InverseN::Pinv,
            Inverse::Dyn => InverseN::Dyn,
            Inverse::Weighted(w) => InverseN::Weighted(MatN::from_fn(|i, j| w[(i, j)])),
        };
        Some(FixedController {
            inverse,
            kp: c.kp,
            kv: c.kv,
            kn: VecN::from_fn(|i, _| c.kn[i]),
            k: VecN::from_fn(|i, _| c.k[i]),
            metric: c.metric,
            points: c
                .points
                .iter()
                .map(|p| (p.at.chain_point(), p.weight))
                .collect(),
            phi_dot: c.phi_dot,
            compensate_friction: c.compensate_friction,
            hess_step: c.hess_step,
        })
    }
}

/// The first D rows (x, y or x, y, z) of 3-D Jacobian columns.
fn rows<const D: usize, const N: usize>(cols: &[DVec3; N]) -> MatDN<D, N> {
    MatDN::from_fn(|r, c| cols[c][r])
}

/// σ_min/σ_max of J ([`condition_ratio`]: the Gram closed form for two rows, the SVD otherwise).
fn condition_ratio_d<const D: usize, const N: usize>(j: &MatDN<D, N>) -> f64 {
    if D == 2 {
        let g = j * j.transpose();
        condition_ratio_gram(&Matrix2::from_fn(|r, c| g[(r, c)]))
    } else {
        condition_ratio(&DMatrix::from_fn(D, N, |r, c| j[(r, c)]))
    }
}

/// (J W⁻¹ Jᵀ)⁻¹ with its singularity rule ([`inv_gram`]).
fn inv_gram_d<const D: usize>(m: &SMatrix<f64, D, D>) -> Result<SMatrix<f64, D, D>, AlgoError> {
    if D == 2 {
        let inv = inv2_checked(&Matrix2::from_fn(|r, c| m[(r, c)]))?;
        Ok(SMatrix::from_fn(|r, c| inv[(r, c)]))
    } else {
        let inv = inv_gram(&DMatrix::from_fn(D, D, |r, c| m[(r, c)]))?;
        Ok(SMatrix::from_fn(|r, c| inv[(r, c)]))
    }
}

/// σ₁, u₁, v₁ of J H⁻¹ J_Fᵀ ([`top_singular`], [`top_singular_any`]).
fn top_singular_d<const D: usize>(
    d: &SMatrix<f64, D, D>,
) -> (f64, SVector<f64, D>, SVector<f64, D>) {
    if D == 2 {
        let (s, u, v) = top_singular(&Matrix2::from_fn(|r, c| d[(r, c)]));
        (
            s,
            SVector::from_fn(|i, _| u[i]),
            SVector::from_fn(|i, _| v[i]),
        )
    } else {
        let (s, u, v) = top_singular_any(&DMatrix::from_fn(D, D, |r, c| d[(r, c)]));
        (
            s,
            SVector::from_fn(|i, _| u[i]),
            SVector::from_fn(|i, _| v[i]),
        )
    }
}

/// σ_max ([`super::inverse::sigma_max`]).
fn sigma_max_d<const D: usize>(d: &SMatrix<f64, D, D>) -> f64 {
    if D == 2 {
        super::inverse::singular_values2(&Matrix2::from_fn(|r, c| d[(r, c)])).0
    } else {
        super::inverse::sigma_max(&DMatrix::from_fn(D, D, |r, c| d[(r, c)]))
    }
}

/// J (the tip point's linear rows) at the given frames.
fn tip_jacobian<const D: usize, const N: usize>(chain: &Chain, fr: &FramesN<N>) -> MatDN<D, N> {
    let tip = chain.tip_point();
    rows(&rf::columns(chain, fr, tip.body, fr.world(tip)).0)
}

/// J_F of a body point.
fn point_jacobian<const D: usize, const N: usize>(
    chain: &Chain,
    fr: &FramesN<N>,
    p: ChainPoint,
) -> MatDN<D, N> {
    rows(&rf::columns(chain, fr, p.body, fr.world(p)).0)
}

/// H's Cholesky factor ([`Arm::inertia`], then `cholesky`).
fn inertia_factor<const N: usize>(chain: &Chain, fr: &FramesN<N>) -> Result<CholN<N>, AlgoError> {
    let h = rf::crba(chain, fr);
    MatN::<N>::from_fn(|i, j| h[i][j])
        .cholesky()
        .ok_or(AlgoError::InertiaNotPd)
}

/// The singularity check of J ([`super::inverse::check_jacobian`]).
fn check_jacobian<const D: usize, const N: usize>(j: &MatDN<D, N>) -> Result<(), AlgoError> {
    let ratio = condition_ratio_d(j);
    if ratio < SINGULAR_RATIO || !ratio.is_finite() {
        return Err(AlgoError::Singular {
            what: "the tip Jacobian J",
            ratio,
            threshold: SINGULAR_RATIO,
        });
    }
    Ok(())
}

/// J# for the controller's inverse ([`super::inverse::generalized`]).
fn generalized<const D: usize, const N: usize>(
    inv: &InverseN<N>,
    j: &MatDN<D, N>,
    h_factor: &Option<CholN<N>>,
) -> Result<SMatrix<f64, N, D>, AlgoError> {
    check_jacobian(j)?;
    let weighted = |chol: Option<&CholN<N>>| -> Result<SMatrix<f64, N, D>, AlgoError> {
        let chol = chol.ok_or(AlgoError::InertiaNotPd)?;
        let y = chol.solve(&j.transpose());
        Ok(y * inv_gram_d(&(j * y))?)
    };
    match inv {
        InverseN::Pinv => {
            let jt = j.transpose();
            Ok(jt * inv_gram_d(&(j * jt))?)
        }
        InverseN::Dyn => weighted(h_factor.as_ref()),
        InverseN::Weighted(w) => weighted(w.cholesky().as_ref()),
    }
}

/// s at A_F and its analytic gradient ([`super::measures::sensitivity_gradient_arm`]).
pub fn sensitivity_gradient<const D: usize, const N: usize>(
    chain: &Chain,
    q: &[f64; N],
    at: ChainPoint,
) -> Result<(f64, [f64; N]), AlgoError> {
    let at_q = AtQ::<D, N>::new(chain, q)?;
    Ok(at_q.sensitivity_gradient(chain, at))
}

/// What every ∇s at one configuration shares: the frames, J and H's factor.
struct AtQ<const D: usize, const N: usize> {
    fr: FramesN<N>,
    j: MatDN<D, N>,
    chol: CholN<N>,
}

impl<const D: usize, const N: usize> AtQ<D, N> {
    fn new(chain: &Chain, q: &[f64; N]) -> Result<AtQ<D, N>, AlgoError> {
        let fr = rf::frames(chain, q);
        let j = tip_jacobian(chain, &fr);
        let chol = inertia_factor(chain, &fr)?;
        Ok(AtQ { fr, j, chol })
    }

    fn sensitivity_gradient(&self, chain: &Chain, at: ChainPoint) -> (f64, [f64; N]) {
        let (fr, j, chol) = (&self.fr, &self.j, &self.chol);
        let jf = point_jacobian::<D, N>(chain, fr, at);
        let xf = chol.solve(&jf.transpose());
        let d = j * xf;
        let (s, u, v) = top_singular_d(&d);
        let a = xf * v;
        let b = chol.solve(&(j.transpose() * u));
        let tip = chain.tip_point();
        let (lt, at_) = rf::columns(chain, fr, tip.body, fr.world(tip));
        let (lf, af) = rf::columns(chain, fr, at.body, fr.world(at));
        let (a, b): ([f64; N], [f64; N]) = (a.into(), b.into());
        let (dta, _) = rf::djac_times(chain, fr, &lt, &at_, &a);
        let (dfb, _) = rf::djac_times(chain, fr, &lf, &af, &b);
        let dh = rf::dinertia_form(chain, fr, &a, &b);
        let (u3, v3) = (lift(&u), lift(&v));
        (
            s,
            std::array::from_fn(|k| u3.dot(dta[k]) + v3.dot(dfb[k]) - dh[k]),
        )
    }
}

impl<const D: usize, const N: usize> FixedController<D, N> {
    /// ∇S = Σ k_i ∇s(A_F,i) ([`super::control::gradient_on`], analytic).
    fn gradient(&self, chain: &Chain, q: &[f64; N]) -> Result<VecN<N>, AlgoError> {
        Ok(self.gradient_at(chain, &AtQ::<D, N>::new(chain, q)?))
    }

    fn gradient_at(&self, chain: &Chain, at_q: &AtQ<D, N>) -> VecN<N> {
        let mut g = VecN::zeros();
        for &(at, w) in &self.points {
            g += w * VecN::from(at_q.sensitivity_gradient(chain, at).1);
        }
        g
    }

    /// H(q)⁻¹∇S(q) ([`Controller::metric_gradient`] with the inertia metric).
    fn inertia_gradient(&self, chain: &Chain, q: &[f64; N]) -> Result<VecN<N>, AlgoError> {
        let at_q = AtQ::<D, N>::new(chain, q)?;
        Ok(at_q.chol.solve(&self.gradient_at(chain, &at_q)))
    }

    /// K∇S without k_g ([`Controller::metric_gradient`]) from what the configuration shares.
    fn metric_gradient(&self, chain: &Chain, at_q: &AtQ<D, N>) -> VecN<N> {
        let g = self.gradient_at(chain, at_q);
        match self.metric {
            Metric::Diagonal => g.component_mul(&self.k),
            Metric::Inertia => at_q.chol.solve(&g),
        }
    }

    /// φ and φ̇ ([`Controller::null_velocity`]).
    fn null_velocity(
        &self,
        chain: &Chain,
        (q, qd): (&[f64; N], &[f64; N]),
        (fr, j, h_factor): (&FramesN<N>, &MatDN<D, N>, &Option<CholN<N>>),
        kg: f64,
    ) -> Result<(VecN<N>, VecN<N>), AlgoError> {
        if kg == 0.0 || self.points.is_empty() {
            return Ok((VecN::zeros(), VecN::zeros()));
        }
        let at_q = AtQ {
            fr: *fr,
            j: *j,
            chol: (*h_factor).ok_or(AlgoError::InertiaNotPd)?,
        };
        let phi = self.metric_gradient(chain, &at_q) * kg;
        let phid = match self.phi_dot {
            PhiDot::Zero => VecN::zeros(),
            PhiDot::Hessian => {
                let hs = self.hess_step;
                let shift =
                    |sgn: f64| -> [f64; N] { std::array::from_fn(|i| q[i] + sgn * hs * qd[i]) };
                let (up, down) = match self.metric {
                    Metric::Diagonal => (
                        self.gradient(chain, &shift(1.0))?,
                        self.gradient(chain, &shift(-1.0))?,
                    ),
                    Metric::Inertia => (
                        self.inertia_gradient(chain, &shift(1.0))?,
                        self.inertia_gradient(chain, &shift(-1.0))?,
                    ),
                };
                let d = (up - down) / (2.0 * hs);
                match self.metric {
                    Metric::Diagonal => d.component_mul(&self.k) * kg,
                    Metric::Inertia => d * kg,
                }
            }
        };
        Ok((phi, phid))
    }

    /// S(q) ([`super::control::objective_on`]; H is factored only when there are points, as there).
    fn objective(
        &self,
        chain: &Chain,
        fr: &FramesN<N>,
        j: &MatDN<D, N>,
        h_factor: &Option<CholN<N>>,
    ) -> Result<f64, AlgoError> {
        let mut acc = 0.0;
        if self.points.is_empty() {
            return Ok(acc);
        }
        let chol = h_factor.as_ref().ok_or(AlgoError::InertiaNotPd)?;
        for &(at, w) in &self.points {
            let d = j * chol.solve(&point_jacobian::<D, N>(chain, fr, at).transpose());
            acc += w * sigma_max_d(&d);
        }
        Ok(acc)
    }

    /// τ of eq. 33 ([`Controller::torque`]).
    pub fn torque(
        &self,
        chain: &Chain,
        q: &[f64; N],
        qd: &[f64; N],
        r: &TaskRef<D>,
        kg: f64,
    ) -> Result<FixedOut<D, N>, AlgoError> {
        let fr = rf::frames(chain, q);
        let j = tip_jacobian::<D, N>(chain, &fr);
        let hrows = rf::crba(chain, &fr);
        let h = MatN::<N>::from_fn(|i, c| hrows[i][c]);
        // H's factor, formed once for every use at q (each use fails where the definitions fail)
        let h_factor = h.cholesky();
        let js = generalized(&self.inverse, &j, &h_factor)?;
        let v = VecN::from(*qd);
        let tip = fr.world(chain.tip_point());
        let x = SVector::<f64, D>::from_fn(|i, _| tip[i]);
        let e = r.x - x;
        let ed = r.xd - j * v;
        let m = rf::motion(chain, &fr, qd, None, DVec3::ZERO);
        let tp = chain.tip_point();
        let acc = rf::point_acceleration(&m, &fr, tp.body, fr.world(tp)).0;
        let task = r.xdd + self.kv.component_mul(&ed) + self.kp.component_mul(&e)
            - SVector::<f64, D>::from_fn(|i, _| acc[i]);
        let (phi, phid) = self.null_velocity(chain, (q, qd), (&fr, &j, &h_factor), kg)?;
        let null = (MatN::identity() - js * j) * (phid + self.kn.component_mul(&(phi - v)));
        let cor = VecN::from(rf::rnea(chain, &fr, qd, None, false));
        let grav = VecN::from(rf::rnea(chain, &fr, &[0.0; N], None, true));
        let mut tau = h * (js * task + null) + cor + grav;
        if self.compensate_friction {
            tau += VecN::from_fn(|i, _| chain.joints[i].damping * qd[i]);
        }
        let s = self.objective(chain, &fr, &j, &h_factor)?;
        Ok(FixedOut {
            tau: tau.into(),
            e: e.into(),
            x: x.into(),
            s,
            at_q: PlantAtQ {
                fr,
                h_factor,
                cor,
                grav,
            },
        })
    }
}

/// Σ J_Fᵀ F₀ of point forces, world vectors ([`Arm::external_torque`]).
pub fn external_torque<const N: usize>(
    chain: &Chain,
    q: &[f64; N],
    forces: impl Iterator<Item = (ChainPoint, DVec3)>,
) -> [f64; N] {
    let mut forces = forces.peekable();
    if forces.peek().is_none() {
        return [0.0; N];
    }
    external_torque_at(chain, &rf::frames(chain, q), forces)
}

fn external_torque_at<const N: usize>(
    chain: &Chain,
    fr: &FramesN<N>,
    forces: impl Iterator<Item = (ChainPoint, DVec3)>,
) -> [f64; N] {
    let mut out = [0.0; N];
    for (at, f) in forces {
        let (lin, _) = rf::columns(chain, fr, at.body, fr.world(at));
        for (k, c) in lin.iter().enumerate() {
            out[k] += c.dot(f);
        }
    }
    out
}

/// q̈ = H⁻¹ (τ − h − g − B q̇) under a held torque that already holds the external forces
/// ([`Arm::forward_dynamics`] with no forces).
pub fn forward_dynamics<const N: usize>(
    chain: &Chain,
    q: &[f64; N],
    qd: &[f64; N],
    held: &[f64; N],
) -> Result<[f64; N], AlgoError> {
    let fr = rf::frames(chain, q);
    let cor = VecN::from(rf::rnea(chain, &fr, qd, None, false));
    let grav = VecN::from(rf::rnea(chain, &fr, &[0.0; N], None, true));
    let fric = VecN::from_fn(|i, _| chain.joints[i].damping * qd[i]);
    let rhs = VecN::from(*held) - cor - grav - fric;
    Ok(inertia_factor(chain, &fr)?.solve(&rhs).into())
}
