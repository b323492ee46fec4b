//! Derivatives of the chain's Jacobians and inertia with respect to q_k, for the analytic gradient of s
//! ([`crate::cpu::measures::sensitivity_gradient`]).
//!
//! For a point r on body b, column j of its linear Jacobian is c_j = a_j × (r − o_j) (revolute) or a_j
//! (prismatic). Joint k < j turns a_j, o_j and r rigidly about a_k (revolute: ∂c_j/∂q_k = a_k × c_j) or shifts them
//! together (prismatic: 0); for k ≥ j only r moves, by c_k, so ∂c_j/∂q_k = a_j × c_k for a revolute joint j and 0
//! for a prismatic one. The angular column w_j = a_j (revolute) turns only with the joints before it:
//! ∂w_j/∂q_k = a_k × w_j for a revolute k < j. Summed against a weight vector w:
//!
//! (∂J_v/∂q_k) w = [a_k × Σ_{j>k} w_j c_j] + (Σ_{j≤k} w_j w_j^ang) × c_k,  (∂J_ω/∂q_k) w = a_k × Σ_{j>k} w_j w_j^ang,
//!
//! (the bracket only for a revolute k), O(n) for all k. With H = Σ_bodies m J_cᵀ J_c + J_ωᵀ I_w J_ω and
//! ∂I_w/∂q_k = \[a_k\]ₓ I_w − I_w \[a_k\]ₓ (revolute k up to the body), bᵀ (∂H/∂q_k) a follows by the product rule.

use glam::DVec3;

use super::{columns_into, FrameView, Frames};
use crate::model::chain::{Chain, JointKind};

/// (∂J_v/∂q_k) w and (∂J_ω/∂q_k) w for every k, from a point's Jacobian columns `lin`, `ang`.
pub fn djac_times(
    chain: &Chain,
    fr: &Frames,
    lin: &[DVec3],
    ang: &[DVec3],
    w: &[f64],
) -> (Vec<DVec3>, Vec<DVec3>) {
    let n = chain.n();
    let (mut dl, mut da) = (vec![DVec3::ZERO; n], vec![DVec3::ZERO; n]);
    djac_times_into(chain, fr, (lin, ang), w, (&mut dl, &mut da));
    (dl, da)
}

/// [`djac_times`] into the caller's buffers (n each).
pub fn djac_times_into(
    chain: &Chain,
    fr: &impl FrameView,
    (lin, ang): (&[DVec3], &[DVec3]),
    w: &[f64],
    (dl, da): (&mut [DVec3], &mut [DVec3]),
) {
    let n = chain.n();
    let axis = fr.axis();
    let (mut after_lin, mut after_ang) = (DVec3::ZERO, DVec3::ZERO);
    for k in (0..n).rev() {
        (dl[k], da[k]) = (DVec3::ZERO, DVec3::ZERO);
        if chain.joints[k].kind == JointKind::Revolute {
            dl[k] = axis[k].cross(after_lin);
            da[k] = axis[k].cross(after_ang);
        }
        after_lin += lin[k] * w[k];
        after_ang += ang[k] * w[k];
    }
    let mut before = DVec3::ZERO;
    for k in 0..n {
        before += ang[k] * w[k];
        dl[k] += before.cross(lin[k]);
    }
}

/// J w for Jacobian columns and a weight vector.
pub fn jac_times(cols: &[DVec3], w: &[f64]) -> DVec3 {
    cols.iter()
        .zip(w)
        .fold(DVec3::ZERO, |acc, (c, x)| acc + *c * *x)
}

/// bᵀ (∂H/∂q_k) a for every k.
pub fn dinertia_form(chain: &Chain, fr: &Frames, a: &[f64], b: &[f64]) -> Vec<f64> {
    let n = chain.n();
    let mut out = vec![0.0; n];
    let mut scratch = [(); 6].map(|_| vec![DVec3::ZERO; n]);
    dinertia_form_into(chain, fr, (a, b), &mut scratch, &mut out);
    out
}

/// [`dinertia_form`] into `out` (n), with six scratch buffers of n columns.
pub fn dinertia_form_into<B: AsMut<[DVec3]> + AsRef<[DVec3]>>(
    chain: &Chain,
    fr: &impl FrameView,
    (a, b): (&[f64], &[f64]),
    scratch: &mut [B; 6],
    out: &mut [f64],
) {
    let n = chain.n();
    let [lin, ang, dla, daa, dlb, dab] = scratch;
    let (lin, ang) = (lin.as_mut(), ang.as_mut());
    let (dla, daa, dlb, dab) = (dla.as_mut(), daa.as_mut(), dlb.as_mut(), dab.as_mut());
    out.iter_mut().for_each(|o| *o = 0.0);
    for body in 0..n {
        let wi = fr.inertia(chain, body);
        if wi.mass == 0.0 && wi.inertia == glam::DMat3::ZERO {
            continue;
        }
        columns_into(chain, fr, body, wi.com, lin, ang);
        let (ja, jb) = (jac_times(lin, a), jac_times(lin, b));
        let (wa, wb) = (jac_times(ang, a), jac_times(ang, b));
        djac_times_into(chain, fr, (lin, ang), a, (dla, daa));
        djac_times_into(chain, fr, (lin, ang), b, (dlb, dab));
        let iwa = wi.inertia * wa;
        let iwb = wi.inertia * wb;
        for k in 0..n {
            let mut t = wi.mass * (dlb[k].dot(ja) + jb.dot(dla[k]));
            t += dab[k].dot(iwa) + iwb.dot(daa[k]);
            if k <= body && chain.joints[k].kind == JointKind::Revolute {
                let ak = fr.axis()[k];
                t += wb.dot(ak.cross(iwa)) - iwb.dot(ak.cross(wa));
            }
            out[k] += t;
        }
    }
}
