//! The text form of the validation reports, as `forcesweep validate` prints them (its JSON form is their serde
//! form).

use std::fmt::Write as _;

use super::rollouts::{RolloutReport, ROLLOUT_ABS, ROLLOUT_REL};
use super::sweep::{Report, BOUNDARY_MARGIN, SINGULAR_MARGIN};

/// The sweep kernel's report: what was compared and excluded, and per quantity its errors and verdict.
pub fn sweep_text(rep: &Report) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "validate: sweep kernel on {} vs f64 reference, {} arms, seed {}",
        rep.adapter, rep.arms, rep.seed
    );
    let _ = writeln!(
        out,
        "compared {} cell-branches; excluded {} within {BOUNDARY_MARGIN:e} of the boundary of 𝒜 (|c| > 1 − margin) \
         and {} near-singular (σmin/σmax(J) < {SINGULAR_MARGIN}); {} outside 𝒜",
        rep.compared, rep.excluded_boundary, rep.excluded_singular, rep.outside
    );
    let _ = writeln!(
        out,
        "{:<12} {:>10} {:>10} {:>9} {:>9} {:>7}  worst (error/tolerance) at",
        "quantity", "relative", "normwise", "err/tol", "tolerance", "result"
    );
    for q in &rep.quantities {
        let at = q
            .worst
            .as_ref()
            .map(|w| {
                format!(
                    "arm {} (n={}), {}, point {}, cell {:?}: gpu {:.7e} f64 {:.7e}",
                    w.arm, w.n, w.branch, w.point, w.cell, w.gpu, w.reference
                )
            })
            .unwrap_or_default();
        let _ = writeln!(
            out,
            "{:<12} {:>10.3e} {:>10.3e} {:>9.3} {:>9.0e} {:>7}  {at}",
            q.quantity,
            q.max_error,
            q.max_normwise,
            q.max_ratio,
            q.tolerance,
            if q.pass { "pass" } else { "FAIL" }
        );
    }
    let _ = writeln!(
        out,
        "validity mismatches away from the boundary: {}; non-finite values at compared cells: {}",
        rep.validity_mismatches, rep.nonfinite
    );
    let _ = writeln!(out, "sweep: {}", if rep.pass { "PASS" } else { "FAIL" });
    out
}

/// The rollout kernel's report.
pub fn rollouts_text(r: &RolloutReport) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "\nrollouts: {} GPU rollouts vs the f64 path; {} compared, {} excluded as sensitive (their f64 \
         statistics move by more than the tolerance when only the finite-difference step of the \
         derivative of ∇s along q̇ changes), \
         {} diverged-flag mismatches{}",
        r.rollouts,
        r.compared,
        r.excluded_sensitive,
        r.diverged_mismatches,
        if r.limit_mismatches > 0 {
            format!(", {} joint-limit-flag mismatches", r.limit_mismatches)
        } else {
            String::new()
        }
    );
    let _ = writeln!(
        out,
        "tolerance |GPU − f64| ≤ {:.0e}·|f64| + {:.0e}",
        ROLLOUT_REL, ROLLOUT_ABS
    );
    for q in &r.quantities {
        let _ = writeln!(
            out,
            "{:<10} err/tol {:>8.3}  max relative {:>10.3e}  {}",
            q.quantity,
            q.max_ratio,
            q.max_rel,
            if q.max_ratio <= 1.0 { "pass" } else { "FAIL" }
        );
    }
    let _ = writeln!(out, "rollouts: {}", if r.pass { "PASS" } else { "FAIL" });
    out
}

/// The spatial kernels' report: the measures per quantity, and the manifold sweep's check.
pub fn spatial_text(rep: &super::spatial::SpatialReport) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "validate: spatial kernel on {} vs f64, {} cases ({}), seed {}",
        rep.adapter,
        rep.cases.len(),
        rep.cases.join(", "),
        rep.seed
    );
    let _ = writeln!(
        out,
        "compared {} configurations; excluded {} near-singular (σmin/σmax(J) < {SINGULAR_MARGIN})",
        rep.compared, rep.excluded_singular
    );
    let _ = writeln!(
        out,
        "{:<12} {:>10} {:>9} {:>7}  worst (error/tolerance) at",
        "quantity", "relative", "err/tol", "result"
    );
    for q in &rep.quantities {
        let at = q
            .worst
            .as_ref()
            .map(|(case, _, g, r)| format!("{case}: gpu {g:.7e} f64 {r:.7e}"))
            .unwrap_or_default();
        let _ = writeln!(
            out,
            "{:<12} {:>10.2e} {:>9.3} {:>7}  {at}",
            q.quantity,
            q.max_error,
            q.max_ratio,
            if q.pass { "pass" } else { "FAIL" }
        );
    }
    let m = &rep.manifold;
    let _ = writeln!(
        out,
        "manifold sweep, {}: {} of {} samples in 𝒜, largest f64 residual {:.2e} m (bound {:.2e}), {} outside the \
         limits: {}",
        m.case,
        m.in_manifold,
        m.samples,
        m.max_residual,
        m.residual_bound,
        m.outside_limits,
        if m.pass { "pass" } else { "FAIL" }
    );
    out
}
