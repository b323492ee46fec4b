//! The text form of `forcesweep eval`'s evaluation (its JSON form is the serde form of
//! [`crate::cpu::measures::Evaluation`]).

use crate::cpu::measures::{Evaluation, PerInverse};

fn fmt_vec(v: &[f64]) -> String {
    let parts: Vec<String> = v.iter().map(|x| format!("{x:>12.6}")).collect();
    format!("[{}]", parts.join(" "))
}

fn fmt_matrix(name: &str, m: &[Vec<f64>]) -> String {
    let mut s = String::new();
    for (r, row) in m.iter().enumerate() {
        let label = if r == 0 { name } else { "" };
        s += &format!("{label:<16}{}\n", fmt_vec(row));
    }
    s
}

fn per_inverse_line<T>(name: &str, v: &PerInverse<T>, f: impl Fn(&T) -> String) -> String {
    let mut s = format!("{name:<16}J⁺: {}   J̄: {}", f(&v.pinv), f(&v.dyn_));
    if let Some(w) = &v.weighted {
        s += &format!("   J_W⁺: {}", f(w));
    }
    s + "\n"
}

/// The human-readable form of an evaluation.
pub fn table(ev: &Evaluation) -> String {
    let mut s = String::new();
    s += &format!("{:<16}{}\n", "q (rad)", fmt_vec(&ev.q));
    s += &format!("{:<16}{}\n", "x (m)", fmt_vec(&ev.x));
    s += &format!("{:<16}{}\n", "A_F (m)", fmt_vec(&ev.point));
    s += &fmt_matrix("J", &ev.jacobian);
    s += &fmt_matrix("J_F", &ev.force_jacobian);
    s += &fmt_matrix("H", &ev.inertia);
    s += &format!("{:<16}{}\n", "g(q)", fmt_vec(&ev.gravity_torque));
    s += &format!("{:<16}{:.6e}\n", "σmin/σmax(J)", ev.jacobian_condition);
    s += &per_inverse_line("ψ (eq. 18)", &ev.psi, |v| format!("{v:.9}"));
    s += &format!("{:<16}{:.9}\n", "s (eq. 31)", ev.s);
    if let (Some(pr), Some(sr)) = (&ev.psi_rot, ev.s_rot) {
        s += &per_inverse_line("ψ_rot (m)", pr, |v| format!("{v:.9}"));
        s += &format!("{:<16}{:.9}\n", "s_rot (1/(kg·m))", sr);
    }
    match &ev.reduced_inertia {
        Some(m) => s += &fmt_matrix("H_R", m),
        None => {
            s += &format!(
                "{:<16}singular (J H⁻¹ J_Fᵀ has rank < {})\n",
                "H_R",
                ev.x.len()
            )
        }
    }
    if let (Some(f), Some(pf), Some(fe), Some(te)) = (&ev.force, &ev.psi_f, &ev.f_eq, &ev.tau_eq) {
        s += &format!("{:<16}{}\n", "F₀ (N)", fmt_vec(f));
        s += &per_inverse_line("ψ_F (eq. 16)", pf, |v| format!("{v:.9}"));
        s += &per_inverse_line("F_eq (eq. 10)", fe, |v| fmt_vec(v));
        s += &per_inverse_line("τ_eq (eq. 11)", te, |v| fmt_vec(v));
        s += &format!(
            "{:<16}Lemma 2 (J_Fᵀ F₀ = 0): {}   Lemma 3 (F_eq = F₀): {}\n",
            "special",
            ev.lemma2.unwrap_or(false),
            ev.lemma3.unwrap_or(false)
        );
    }
    s
}
