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
         {} diverged-flag mismatches",
        r.rollouts, r.compared, r.excluded_sensitive, r.diverged_mismatches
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
