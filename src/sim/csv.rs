//! `trajectory.csv`: the logged rows of a run, one column per quantity.

use super::run::Row;

/// The CSV of logged rows: t, q1…qn, qd1…qdn, x, y, ex, ey, e_norm, s, tau1…taun.
pub fn csv(rows: &[Row], n: usize) -> String {
    let mut out = String::from("t");
    for prefix in ["q", "qd"] {
        for i in 1..=n {
            out += &format!(",{prefix}{i}");
        }
    }
    out += ",x,y,ex,ey,e_norm,s";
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
