//! `trajectory.csv`: the logged rows of a run, one column per quantity.

use super::run::Row;

/// The CSV of logged rows: t, q1…qn, qd1…qdn, x, y[, z], ex, ey[, ez], e_norm, s, tau1…taun, for a task of
/// dimension d (2 or 3).
pub fn csv(rows: &[Row], n: usize, d: usize) -> String {
    let mut out = String::from("t");
    for prefix in ["q", "qd"] {
        for i in 1..=n {
            out += &format!(",{prefix}{i}");
        }
    }
    let axes = &["x", "y", "z"][..d];
    for prefix in ["", "e"] {
        for a in axes {
            out += &format!(",{prefix}{a}");
        }
    }
    out += ",e_norm,s";
    for i in 1..=n {
        out += &format!(",tau{i}");
    }
    out += "\n";
    for r in rows {
        let mut line = format!("{}", r.t);
        for v in
            r.q.iter()
                .chain(&r.qd)
                .chain(&r.x)
                .chain(&r.e)
                .chain([&r.e_norm, &r.s])
                .chain(&r.tau)
        {
            line += &format!(",{v:.12e}");
        }
        out += &line;
        out += "\n";
    }
    out
}
