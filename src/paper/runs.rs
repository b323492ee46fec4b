//! Figs. 11–13 of `forcesweep paper`: the closed-loop runs `paper-hold` (into `hold/`) and `paper-line`
//! (without and with optimisation, into `line/`), with their numbers for `index.html`; the hold run continued to
//! its balance point (Fig. 12), and the line runs continued to 8 s to compare their maximum errors over the run
//! length (Fig. 13).

use std::path::Path;

use super::index::{qfmt, Entry, Numbers};
use crate::render::heatmap::{Field, Renderer};
use crate::sim::{run, Sim, SimConfig, SimResult};
use crate::store::sweep_figures::SweepDir;

/// How long the hold run is continued to find where it settles (it is still for 10⁻¹² rad from about 18 s).
pub const BALANCE_RUN_S: f64 = 20.0;
/// How long the line runs are continued for the comparison over run lengths.
pub const LINE_RUN_S: f64 = 8.0;

/// Figs. 11–13: `paper-hold` into `hold/` and `paper-line` into `line/`; Fig. 12 over the maps sweep's s
/// (A_F at the end of link 2), drawn with `renderer`.
pub fn simulations(
    root: &Path,
    gpu: Option<&crate::gpu::Gpu>,
    sd: &SweepDir,
    renderer: &Renderer,
) -> anyhow::Result<Vec<Entry>> {
    let mut entries = hold_entries(root, gpu, sd, renderer)?;
    entries.extend(line_entries(root, gpu)?);
    Ok(entries)
}

/// A run of `cfg` continued to `duration` seconds, in memory.
fn continued(mut cfg: SimConfig, duration: f64) -> anyhow::Result<(Sim, SimResult)> {
    cfg.duration = duration;
    let sim = Sim::build(&cfg)?;
    let res = run(&sim, 1);
    Ok((sim, res))
}

/// Where the hold run settles: the state at the end of the continued run, how far it still moves in its last
/// second, and the nearest local minimum of the s map (the valley) reached by steepest descent over the map's
/// cells from that point.
pub struct Balance {
    pub q: Vec<f64>,
    pub s: f64,
    pub e_norm: f64,
    pub qd_norm: f64,
    pub drift_last_s: f64,
    /// (q1, q2) of the valley's cell and s there (the f32 map's value).
    pub valley: (f64, f64, f64),
}

/// [`Balance`] of the continued `paper-hold` run over the map `field` of s.
pub fn balance(field: &Field) -> anyhow::Result<Balance> {
    let (_, res) = continued(SimConfig::paper_hold(), BALANCE_RUN_S)?;
    let last = res
        .rows
        .last()
        .ok_or_else(|| anyhow::anyhow!("the continued hold run logged nothing"))?;
    let before = res
        .rows
        .iter()
        .rev()
        .find(|r| r.t <= last.t - 1.0 + 1e-9)
        .unwrap_or(last);
    let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    let dq: Vec<f64> = last.q.iter().zip(&before.q).map(|(a, b)| a - b).collect();
    let wrap = crate::cpu::ik::wrap_angle;
    Ok(Balance {
        q: last.q.clone(),
        s: last.s,
        e_norm: last.e_norm,
        qd_norm: norm(&last.qd),
        drift_last_s: norm(&dq),
        valley: descend(field, wrap(last.q[0]), wrap(last.q[1])),
    })
}

/// Steepest descent over the cells of `f` (8 neighbours, finite values) from the cell nearest (a, b): the local
/// minimum's (q1, q2) and value.
pub fn descend(f: &Field, a: f64, b: f64) -> (f64, f64, f64) {
    let idx = |v: f64, (lo, hi): (f64, f64), n: usize| -> usize {
        (((v - lo) / (hi - lo) * (n - 1) as f64).round().max(0.0) as usize).min(n - 1)
    };
    let (mut i, mut j) = (idx(a, f.x, f.ni), idx(b, f.y, f.nj));
    loop {
        let mut best = (i, j, f.at(i, j));
        for di in -1i64..=1 {
            for dj in -1i64..=1 {
                let (p, q) = (i as i64 + di, j as i64 + dj);
                if p < 0 || q < 0 || p >= f.ni as i64 || q >= f.nj as i64 {
                    continue;
                }
                let v = f.at(p as usize, q as usize);
                if v.is_finite() && (best.2.is_nan() || v < best.2) {
                    best = (p as usize, q as usize, v);
                }
            }
        }
        if (best.0, best.1) == (i, j) {
            break;
        }
        (i, j) = (best.0, best.1);
    }
    let at = |k: usize, (lo, hi): (f64, f64), n: usize| lo + (hi - lo) * k as f64 / (n - 1) as f64;
    (at(i, f.x, f.ni), at(j, f.y, f.nj), f.at(i, j) as f64)
}

/// The numbers of Fig. 11: ‖e‖, s and q at every sample, max and RMS ‖e‖.
fn hold_numbers(res: &SimResult) -> Numbers {
    let mut numbers: Numbers = Vec::new();
    for s in &res.samples {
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
        format!("{:.6e} m at {:.3} s", res.max_e_norm, res.t_max_e_norm),
    ));
    numbers.push(("RMS ‖e‖".into(), format!("{:.6e} m", res.rms_e_norm)));
    numbers
}

/// Figs. 11 and 12: the hold run, and its path over s with the balance point and the valley marked.
fn hold_entries(
    root: &Path,
    gpu: Option<&crate::gpu::Gpu>,
    sd: &SweepDir,
    renderer: &Renderer,
) -> anyhow::Result<Vec<Entry>> {
    use crate::store::sim::write_run;
    let hold = root.join("hold");
    std::fs::create_dir(&hold)?;
    let h = write_run(&SimConfig::paper_hold(), &hold, 1, gpu, true)?;
    let (tb, end) = (h.result.sample("k_g = -20"), h.result.sample("end"));
    let verdict = match (tb, end) {
        (Some(a), Some(b)) => format!(
            "At t_b = 3.5 s the force has pushed the upper part of the arm close to a singular configuration \
             (q4 = {:.3}) and ‖e‖ = {:.4} m; once s is optimised (k_g = −20) the arm leaves the edge of 𝒜, s falls \
             from {:.4} to {:.4} and ‖e‖ to {:.4} m at 5 s.",
            a.q[3], a.e_norm, a.s, b.s, b.e_norm
        ),
        _ => "The run did not reach t_b.".into(),
    };
    let mut entries = vec![Entry {
        file: "hold/fig11_run.png".into(),
        title: "Fig. 11: holding the tip at [0, 2.2] under the force, s optimised from t_b = 3.5 s".into(),
        caption: format!(
            "‖e‖(t) and s(t) with the switch times (F₀ = [50, −86.6] N at the end of link 2 from t_a = 0.2 s; k_g = \
             −20 from t_b), and the arm at t_a, t_b and 5 s. {verdict}"
        ),
        source: "hold/ (simulate --scenario paper-hold, f64, dt = 1 ms)".into(),
        numbers: hold_numbers(&h.result),
    }];
    let field = sd.field("minus", "s", 1, &[])?;
    let b = balance(&field)?;
    let marks = [
        (b.q[0], b.q[1], "balance".to_string()),
        (b.valley.0, b.valley.1, "valley of s".to_string()),
    ];
    let note = format!(
        "forcesweep paper: the paper-hold run over s ({}² cells, sweep/); balance: the run continued to {} s",
        field.ni, BALANCE_RUN_S
    );
    crate::render::simfig::path_figure_marked(&h.result, &field, renderer, &note, &marks)?
        .save(&hold.join("fig12_path.png"))?;
    entries.push(fig12_entry(&h.result, &b, field.ni));
    Ok(entries)
}

/// The index entry of Fig. 12: where the run settles, against the valley of s.
fn fig12_entry(res: &SimResult, b: &Balance, grid: usize) -> Entry {
    let end = res.sample("end");
    let wrap = crate::cpu::ik::wrap_angle;
    let dist = ((wrap(b.q[0]) - b.valley.0).powi(2) + (wrap(b.q[1]) - b.valley.1).powi(2)).sqrt();
    let caption = format!(
        "The joint path of the hold run over s (elbow-minus branch, A_F at the end of link 2): pushed from q0 \
         towards the edge of 𝒜 until t_b, then down the slope of s. It does not reach the local optimum of s (the \
         paper's sentence is wrong here): with the force still on and not compensated, the arm settles where the \
         optimisation's pull balances the force's null-space torque. At 5 s s = {:.4}; continued to {} s the run \
         comes to rest ({}, ‖q̇‖ = {:.1e} rad/s) at s = {:.4}, ‖e‖ = {:.4} m \
         (white diamond, “balance”), while the valley of s reached by steepest descent on the map from there \
         (white ring) has s = {:.4}, {:.2} rad away in (q1, q2). Right: a zoom around the balance point on the same \
         colour scale. White: the region s ≤ 1.2 s_min.",
        end.map_or(f64::NAN, |e| e.s),
        BALANCE_RUN_S,
        if b.drift_last_s == 0.0 {
            "its state does not change in its last second".to_string()
        } else {
            format!("it moves {:.1e} rad in its last second", b.drift_last_s)
        },
        b.qd_norm,
        b.s,
        b.e_norm,
        b.valley.2,
        dist
    );
    Entry {
        file: "hold/fig12_path.png".into(),
        title: "Fig. 12: the path (q1(t), q2(t)) over the map of s".into(),
        caption,
        source: format!(
            "hold/ (the run), the hold run continued to {BALANCE_RUN_S} s in memory (the balance), sweep/ ({grid}² \
             cells: the map and the valley)"
        ),
        numbers: vec![
            ("balance: q".into(), qfmt(&b.q)),
            ("balance: s".into(), format!("{:.6}", b.s)),
            ("balance: ‖e‖".into(), format!("{:.6e} m", b.e_norm)),
            ("balance: ‖q̇‖ and the motion in the last second".into(), format!("{:.1e} rad/s, {:.1e} rad", b.qd_norm, b.drift_last_s)),
            ("valley: (q1, q2) and s".into(), format!("({:.4}, {:.4}), {:.6}", b.valley.0, b.valley.1, b.valley.2)),
            ("distance balance → valley in (q1, q2)".into(), format!("{dist:.3} rad")),
        ],
    }
}

/// The maximum of ‖e‖ over t ≤ `t_end`.
fn max_until(res: &SimResult, t_end: f64) -> f64 {
    res.rows
        .iter()
        .take_while(|r| r.t <= t_end + 1e-9)
        .map(|r| r.e_norm)
        .fold(0.0, f64::max)
}

/// The max-error comparison over run lengths 2, 2.5, …, [`LINE_RUN_S`] s: (length, max without, max with).
pub fn max_error_over_lengths(without: &SimResult, with: &SimResult) -> Vec<(f64, f64, f64)> {
    let steps = ((LINE_RUN_S - 2.0) / 0.5).round() as usize;
    (0..=steps)
        .map(|k| {
            let t = 2.0 + 0.5 * k as f64;
            (t, max_until(without, t), max_until(with, t))
        })
        .collect()
}

/// `paper-line` without and with optimisation into `line/`, with their comparison.
fn write_line_runs(
    line: &Path,
    gpu: Option<&crate::gpu::Gpu>,
) -> anyhow::Result<Vec<(String, crate::store::sim::Written)>> {
    use crate::store::sim::{write_pair, write_run};
    let mut runs = Vec::new();
    for (name, kg) in [("without", 0.0), ("with", -20.0)] {
        let d = line.join(name);
        std::fs::create_dir_all(&d)?;
        runs.push((
            name.to_string(),
            write_run(&SimConfig::paper_line(kg), &d, 1, gpu, true)?,
        ));
    }
    write_pair(line, &runs, true)?;
    Ok(runs)
}

/// The numbers of the 4 s line runs: max ‖e‖ with its time and RMS ‖e‖, without and with optimisation.
fn line_numbers(a: &SimResult, b: &SimResult) -> Numbers {
    vec![
        (
            "without: max ‖e‖ (4 s run)".into(),
            format!("{:.6e} m at {:.3} s", a.max_e_norm, a.t_max_e_norm),
        ),
        (
            "with: max ‖e‖ (4 s run)".into(),
            format!("{:.6e} m at {:.3} s", b.max_e_norm, b.t_max_e_norm),
        ),
        (
            "without: RMS ‖e‖ (4 s run)".into(),
            format!("{:.6e} m", a.rms_e_norm),
        ),
        (
            "with: RMS ‖e‖ (4 s run)".into(),
            format!("{:.6e} m", b.rms_e_norm),
        ),
    ]
}

/// Fig. 13: the two line runs, and their comparison over run lengths.
fn line_entries(root: &Path, gpu: Option<&crate::gpu::Gpu>) -> anyhow::Result<Vec<Entry>> {
    let runs = write_line_runs(&root.join("line"), gpu)?;
    let (a, b) = (&runs[0].1.result, &runs[1].1.result);
    // how close the lower part (links 1–2) of the run without optimisation comes to singular
    let lower = a
        .rows
        .iter()
        .map(|r| r.q[1].sin().abs())
        .fold(f64::INFINITY, f64::min);
    let (_, la) = continued(SimConfig::paper_line(0.0), LINE_RUN_S)?;
    let (_, lb) = continued(SimConfig::paper_line(-20.0), LINE_RUN_S)?;
    let table = max_error_over_lengths(&la, &lb);
    let note = format!(
        "forcesweep paper: paper-line without and with optimisation, continued to {LINE_RUN_S} s; f64, dt = 1 ms"
    );
    crate::render::simfig::ratio_over_lengths_figure(&table, &note)
        .save(&root.join("line/fig13_lengths.png"))?;
    let reversed: Vec<String> = table
        .iter()
        .filter(|r| r.2 > r.1)
        .map(|r| format!("{}", r.0))
        .collect();
    let mut numbers = line_numbers(a, b);
    for (t, w0, w1) in &table {
        numbers.push((
            format!("run of {t} s: max ‖e‖ without / with, ratio"),
            format!("{w0:.5} m / {w1:.5} m, {:.3}", w1 / w0),
        ));
    }
    Ok(vec![
        Entry {
            file: "line/fig13_line.png".into(),
            title: "Fig. 13: following a line, without and with optimisation of s".into(),
            caption: format!(
                "The tip moves from [0, 2.2] to [1, 2.2] from 0.5 s to 2.75 s (trapezoidal profile, 2 m/s², 0.5 m/s; \
                 the paper does not give the line, this is forcesweep's choice) under the same force. In this 4 s \
                 run the largest error is {:.4} m without and {:.4} m with optimisation ({:+.1} %) — but that \
                 depends on where the run is cut (next figure). The paper's story (the lower part of the arm \
                 pushed towards a singular configuration without optimisation, where the force barely reaches the \
                 task) {}: without optimisation |sin q2| stays ≥ {:.2} (links 1–2 {}).",
                a.max_e_norm,
                b.max_e_norm,
                100.0 * (b.max_e_norm / a.max_e_norm - 1.0),
                if lower < 0.1 { "is seen on this line" } else { "is not reproduced on this line" },
                lower,
                if lower < 0.1 { "come close to stretched or folded" } else { "never stretched or folded" }
            ),
            source: "line/ (simulate --scenario paper-line, f64, dt = 1 ms)".into(),
            numbers: numbers.drain(..4).collect(),
        },
        Entry {
            file: "line/fig13_lengths.png".into(),
            title: "Fig. 13: the maximum error with / without optimisation against the run length".into(),
            caption: format!(
                "max ‖e‖ over [0, T] with optimisation over that without, for runs cut at T = 2 … {LINE_RUN_S} s \
                 (the line runs continued to {LINE_RUN_S} s; the tip holds [1, 2.2] after 2.75 s). Optimisation \
                 gives the larger maximum error for T = {} s and the smaller one for the other lengths.",
                if reversed.is_empty() { "none of them".to_string() } else { reversed.join(", ") }
            ),
            source: format!("the paper-line runs continued to {LINE_RUN_S} s in memory (f64, dt = 1 ms)"),
            numbers,
        },
    ])
}
