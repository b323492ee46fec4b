//! Figs. 11–13 of `forcesweep paper`: the closed-loop runs `paper-hold` (into `hold/`) and `paper-line`
//! (without and with optimisation, into `line/`), with their numbers for `index.html`.

use std::path::Path;

use super::index::{qfmt, Entry, Numbers};

/// Figs. 11–13: `paper-hold` into `hold/` and `paper-line` into `line/`.
pub fn simulations(root: &Path, gpu: Option<&crate::gpu::Gpu>) -> anyhow::Result<Vec<Entry>> {
    use crate::sim::SimConfig;
    use crate::store::sim::{write_pair, write_run};
    let hold = root.join("hold");
    std::fs::create_dir(&hold)?;
    let h = write_run(&SimConfig::paper_hold(), &hold, 1, gpu, true)?;
    let mut entries = Vec::new();
    let mut numbers: Numbers = Vec::new();
    for s in &h.result.samples {
        numbers.push((
            format!("t = {} s ({}): ‖e‖", s.t, s.what),
            format!("{:.6e} m", s.e_norm),
        ));
        numbers.push((
            format!("t = {} s ({}): s", s.t, s.what),
            format!("{:.6}", s.s),
        ));
        numbers.push((format!("t = {} s ({}): q", s.t, s.what), qfmt(&s.q)));
    }
    numbers.push((
        "max ‖e‖ and its time".into(),
        format!(
            "{:.6e} m at {:.3} s",
            h.result.max_e_norm, h.result.t_max_e_norm
        ),
    ));
    numbers.push(("RMS ‖e‖".into(), format!("{:.6e} m", h.result.rms_e_norm)));
    let (tb, end) = (h.result.sample("k_g = -20"), h.result.sample("end"));
    let verdict = match (tb, end) {
        (Some(a), Some(b)) => format!(
            "At t_b = 3.5 s the force has pushed the upper part of the arm close to a singular configuration              (q4 = {:.3}) and ‖e‖ = {:.4} m; once s is optimised (k_g = −20) the arm leaves the edge of 𝒜 and s falls              from {:.3} to {:.3} and ‖e‖ to {:.4} m at 5 s.",
            a.q[3], a.e_norm, a.s, b.s, b.e_norm
        ),
        _ => "The run did not reach t_b.".into(),
    };
    entries.push(Entry {
        file: "hold/fig11_run.png".into(),
        title: "Fig. 11: holding the tip at [0, 2.2] under the force, s optimised from t_b = 3.5 s".into(),
        caption: format!(
            "‖e‖(t) and s(t) with the switch times (F₀ = [50, −86.6] N at the end of link 2 from t_a = 0.2 s; k_g = −20              from t_b), and the arm at t_a, t_b and 5 s. {verdict}"
        ),
        numbers,
    });
    entries.push(Entry {
        file: "hold/fig12_path.png".into(),
        title: "Fig. 12: the path (q1(t), q2(t)) over the map of s".into(),
        caption: "The joint path of the hold run over s (elbow-minus branch): pushed from q0 towards the edge of 𝒜                   until t_b, then along the valley of s to the final configuration (a local optimum)."
            .into(),
        numbers: Vec::new(),
    });
    let line = root.join("line");
    let mut runs = Vec::new();
    for (name, kg) in [("without", 0.0), ("with", -20.0)] {
        let d = line.join(name);
        std::fs::create_dir_all(&d)?;
        runs.push((
            name.to_string(),
            write_run(&SimConfig::paper_line(kg), &d, 1, gpu, true)?,
        ));
    }
    write_pair(&line, &runs, true)?;
    let (a, b) = (&runs[0].1.result, &runs[1].1.result);
    entries.push(Entry {
        file: "line/fig13_line.png".into(),
        title: "Fig. 13: following a line, without and with optimisation of s".into(),
        caption: format!(
            "The tip moves from [0, 2.2] to [1, 2.2] from 0.5 s (trapezoidal profile, 2 m/s², 0.5 m/s) under the same              force. The largest error is {:.4} m without and {:.4} m with optimisation ({:+.1} %).",
            a.max_e_norm,
            b.max_e_norm,
            100.0 * (b.max_e_norm / a.max_e_norm - 1.0)
        ),
        numbers: vec![
            ("without: max ‖e‖".into(), format!("{:.6e} m at {:.3} s", a.max_e_norm, a.t_max_e_norm)),
            ("with: max ‖e‖".into(), format!("{:.6e} m at {:.3} s", b.max_e_norm, b.t_max_e_norm)),
            ("without: RMS ‖e‖".into(), format!("{:.6e} m", a.rms_e_norm)),
            ("with: RMS ‖e‖".into(), format!("{:.6e} m", b.rms_e_norm)),
        ],
    });
    Ok(entries)
}
