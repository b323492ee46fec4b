//! `forcesweep paper`: the paper's figures 6–13 from nothing — the sweeps behind them, the PNGs, and an
//! `index.html` with captions and the numbers (minima, argmins, configurations).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::Args;
use nalgebra::Vector2;

use super::sweep::{write_sweep, Sweep};
use crate::cpu::dynamics::inertia;
use crate::cpu::inverse::{generalized, Inverse};
use crate::cpu::kinematics::{jacobian, point_jacobian};
use crate::cpu::measures::{psi, psi_f};
use crate::gpu::heatmap::HeatmapKernel;
use crate::gpu::GpuOptions;
use crate::render::canvas::{Canvas, HAlign, VAlign, BLACK, BLUE, GREY, LIGHT_GREY, ORANGE, RED};
use crate::render::colormap::Colormap;
use crate::render::figures::{map_figure, map_panel, pair_figure, MapPanel, SweepDir};
use crate::render::heatmap::{
    draw_colorbar, draw_heatmap, fmt_num, HeatStyle, PlotRect, Renderer, Scale,
};
use crate::render::plots::{
    arm_extent, draw_arm, draw_lines, draw_polar, ArmStyle, Band, PolarCurve, Series, View,
};
use crate::sweep::AtomicDir;

#[derive(Debug, Args)]
pub struct Paper {
    /// Output directory.
    #[arg(long, default_value = "outputs/paper")]
    pub out: PathBuf,
    /// Cells per axis of the (q1, q2) maps.
    #[arg(long, default_value_t = 512)]
    pub grid: usize,
    /// Force points per link for Fig. 10's spread along the body.
    #[arg(long, default_value_t = 8)]
    pub body: usize,
    /// Cells per axis of the body sweep.
    #[arg(long, default_value_t = 128)]
    pub body_grid: usize,
    /// Use the f64 reference path and the CPU heatmap twin.
    #[arg(long)]
    pub cpu: bool,
    /// Fail instead of falling back to the CPU when no GPU adapter is found.
    #[arg(long, conflicts_with = "cpu")]
    pub gpu: bool,
    /// Replace an existing output directory.
    #[arg(long)]
    pub force: bool,
    #[command(flatten)]
    pub gpu_opts: GpuOptions,
}

/// The paper's case: tip at [0, 2.2], F₀ along x; maps on the elbow-minus branch (that of the paper's q0).
const TARGET: &str = "0,2.2";
const BRANCH: &str = "minus";

/// Named numbers shown under a figure in index.html.
type Numbers = Vec<(String, String)>;

struct Entry {
    file: String,
    title: String,
    caption: String,
    numbers: Vec<(String, String)>,
}

fn qfmt(q: &[f64]) -> String {
    format!(
        "[{}]",
        q.iter()
            .map(|v| format!("{v:.4}"))
            .collect::<Vec<_>>()
            .join(", ")
    )
}

fn stat_numbers(sd: &SweepDir, k: usize, m: &str, label: &str) -> Vec<(String, String)> {
    let st = sd.stat(k, BRANCH, m);
    vec![
        (
            format!("{label}: minimum"),
            st["min"].as_f64().map_or("—".into(), |v| format!("{v:.6}")),
        ),
        (
            format!("{label}: argmin (grid index)"),
            st["argmin"].to_string(),
        ),
        (
            format!("{label}: q at the minimum"),
            serde_json::from_value::<Vec<f64>>(st["q_at_min"].clone())
                .map_or("—".into(), |q| qfmt(&q)),
        ),
        (
            format!("{label}: cells ≤ 1.2 × minimum"),
            st["cells_within_1_2_min"].to_string(),
        ),
        (
            format!("{label}: maximum"),
            st["max"].as_f64().map_or("—".into(), |v| format!("{v:.6}")),
        ),
    ]
}

impl Paper {
    fn sweep_args(
        &self,
        dir: &Path,
        at: Vec<String>,
        body: Option<usize>,
        grid: usize,
        fields: &str,
    ) -> Sweep {
        Sweep {
            arm: Some("paper".into()),
            target: Some(TARGET.into()),
            at,
            body,
            grid: Some(grid.to_string()),
            force_dir: Some("1,0".into()),
            fields: Some(fields.into()),
            out: Some(dir.to_path_buf()),
            cpu: self.cpu,
            cmap: "viridis".into(),
            ..Sweep::default()
        }
    }

    pub fn run(self) -> anyhow::Result<()> {
        let t0 = Instant::now();
        let gpu = super::open_gpu(self.cpu, self.gpu, &self.gpu_opts)?;
        let device = gpu
            .as_ref()
            .map_or_else(super::cpu_device, |g| g.describe());
        let out = AtomicDir::create(&self.out, self.force)?;
        let root = out.path().to_path_buf();

        // the sweeps: the maps (A_F at the end of each link) and the spread along the body
        let maps_dir = root.join("sweep");
        std::fs::create_dir(&maps_dir)?;
        let ends = (1..=4).map(|l| format!("{l}:1.0")).collect();
        let r = self
            .sweep_args(&maps_dir, ends, None, self.grid, "all")
            .resolve()?;
        write_sweep(&r, gpu.as_ref(), &maps_dir, true)?;
        let body_dir = root.join("body");
        std::fs::create_dir(&body_dir)?;
        let r = self
            .sweep_args(
                &body_dir,
                Vec::new(),
                Some(self.body),
                self.body_grid,
                "none",
            )
            .resolve()?;
        write_sweep(&r, gpu.as_ref(), &body_dir, true)?;

        let kernel = gpu.as_ref().map(HeatmapKernel::new).transpose()?;
        let renderer = match &kernel {
            Some(k) => Renderer::Gpu(k),
            None => Renderer::Cpu,
        };
        let sd = SweepDir::open(&maps_dir)?;
        let note = format!(
            "forcesweep paper: paper arm, tip at [0, 2.2], F_{{0}} along x, branch {BRANCH}, {}² cells; sweep and heatmaps on {device}",
            self.grid
        );
        let mut entries = Vec::new();
        let p2 = 1; // A_F at the end of link 2: point index 1 of the maps sweep
        let cmap = Colormap::Viridis;

        // Fig. 6 and 8: polar ψ_F against ψ, cases A and B, for J⁺ and J̄
        for (fig, inv, m_f, m_psi, name) in [
            (6, Inverse::Pinv, "psi_f_pinv", "psi_pinv", "J^{+}"),
            (8, Inverse::Dyn, "psi_f_dyn", "psi_dyn", "J\\bar"),
        ] {
            let qa: Vec<f64> =
                serde_json::from_value(sd.stat(p2, BRANCH, m_f)["q_at_min"].clone())?;
            let qb: Vec<f64> =
                serde_json::from_value(sd.stat(p2, BRANCH, m_psi)["q_at_min"].clone())?;
            let file = format!(
                "fig{fig}_polar_{}.png",
                if fig == 6 { "pinv" } else { "dyn" }
            );
            let (canvas, numbers) = polar_figure(&sd, p2, &inv, name, &qa, &qb, &note)?;
            canvas.save(&root.join(&file))?;
            let plain = if fig == 6 { "J⁺" } else { "J̄" };
            entries.push(Entry {
                file,
                title: format!("Fig. {fig}: ψ_F over the force direction against ψ, J# = {plain}"),
                caption: String::from(
                    "Case A (left): the configuration of 𝒜 that minimises ψ_F for F₀ = [1, 0]; case B (right): the one \
                     that minimises ψ. Blue: ψ_F(F̃₀) as F̃₀ turns through 360°; orange: the circle of radius ψ, which \
                     bounds it (Lemma 6) and touches it at the worst direction; red: F₀ = [1, 0]. ψ_F is lower in case A \
                     and ψ is lower in case B, as in the paper (Lemma 7)."
                ),
                numbers,
            });
        }

        // Fig. 7: ψ for J⁺ and J̄
        let a =
            map_panel(&sd, BRANCH, "psi_pinv", p2, cmap, Scale::Linear)?.expect("𝒜 is not empty");
        let b =
            map_panel(&sd, BRANCH, "psi_dyn", p2, cmap, Scale::Linear)?.expect("𝒜 is not empty");
        let title = "Fig. 7: ψ over (q_{1}, q_{2}) for J^{+} (left) and J\\bar (right), A_{F} at the end of link 2";
        let pa = MapPanel {
            title: "J^{+}".into(),
            ..a.clone()
        };
        let pb = MapPanel {
            title: "J\\bar".into(),
            ..b.clone()
        };
        pair_figure(title, &pa, &pb, "ψ", &renderer, &note)?.save(&root.join("fig7_psi.png"))?;
        let mut numbers = stat_numbers(&sd, p2, "psi_pinv", "ψ, J⁺");
        numbers.extend(stat_numbers(&sd, p2, "psi_dyn", "ψ, J̄"));
        entries.push(Entry {
            file: "fig7_psi.png".into(),
            title: "Fig. 7: ψ for J⁺ and J̄".into(),
            caption: "ψ over the redundant space (grey hatch: no solution, outside 𝒜) on one colour scale; × marks the \
                      minimum and the white contour the region ψ ≤ 1.2 ψ_min. ψ is lower with J̄ than with J⁺ almost \
                      everywhere, as the paper reports, and its minimum lies elsewhere."
                .into(),
            numbers,
        });
        // the optima of Fig. 7 drawn with their arms
        for (m, p) in [("psi_pinv", &a), ("psi_dyn", &b)] {
            let file = format!("fig7_{m}_optimum.png");
            map_figure(&sd.model, p, &renderer, &note)?.save(&root.join(&file))?;
            entries.push(Entry {
                file,
                title: format!("Fig. 7, {}: the map with the arm at its optimum", if m == "psi_pinv" { "J⁺" } else { "J̄" }),
                caption: "The same map with its own colour scale, and the arm at the minimum (red ring: the target; red \
                          arrow: F₀ at A_F)."
                    .into(),
                numbers: Vec::new(),
            });
        }

        // Fig. 9: s
        let s = map_panel(&sd, BRANCH, "s", p2, cmap, Scale::Linear)?.expect("𝒜 is not empty");
        let s = MapPanel {
            title: "Fig. 9: s over (q_{1}, q_{2}), A_{F} at the end of link 2, and the arm at its minimum".into(),
            ..s
        };
        map_figure(&sd.model, &s, &renderer, &note)?.save(&root.join("fig9_s.png"))?;
        entries.push(Entry {
            file: "fig9_s.png".into(),
            title: "Fig. 9: the dynamic force sensitivity s".into(),
            caption: "s = ‖J H⁻¹ J_Fᵀ‖ over 𝒜, with its minimum (×), the region s ≤ 1.2 s_min (white) and the arm there. \
                      Its low regions follow those of ψ (Fig. 7): a narrow valley runs diagonally through 𝒜, and s is \
                      largest at the edge of 𝒜, where the upper part of the arm is stretched (singular)."
                .into(),
            numbers: stat_numbers(&sd, p2, "s", "s"),
        });

        // Fig. 10: s as A_F moves along the body
        let (c, numbers) = body_maps(&sd, &renderer, &note)?;
        c.save(&root.join("fig10_maps.png"))?;
        entries.push(Entry {
            file: "fig10_maps.png".into(),
            title: "Fig. 10: s over 𝒜 with A_F at the end of each link".into(),
            caption: "One colour scale for the four force points; × marks each minimum.".into(),
            numbers,
        });
        let body = SweepDir::open(&body_dir)?;
        let (c, numbers, verdict) = body_spread(&body, &note)?;
        c.save(&root.join("fig10_spread.png"))?;
        entries.push(Entry {
            file: "fig10_spread.png".into(),
            title: "Fig. 10: the spread of s over 𝒜 along the body".into(),
            caption: format!(
                "Minimum, mean and maximum of s over 𝒜 for {} force points per link, against the distance of A_F from \
                 the base along the arm (grey lines: the joints). {verdict}",
                self.body
            ),
            numbers,
        });

        // Figs. 11–13: the closed-loop runs (f64 reference path)
        entries.extend(simulations(&root, gpu.as_ref())?);

        let elapsed = t0.elapsed().as_secs_f64();
        write_index(&root, &entries, &device, elapsed, self.grid)?;
        let final_dir = out.commit()?;
        eprintln!(
            "paper: {} figures in {:.1} s on {device} → {}/index.html",
            entries.len(),
            elapsed,
            final_dir.display()
        );
        Ok(())
    }
}

/// Figs. 11–13: `paper-hold` into `hold/` and `paper-line` into `line/`.
fn simulations(root: &Path, gpu: Option<&crate::gpu::Gpu>) -> anyhow::Result<Vec<Entry>> {
    use super::simulate::{write_pair, write_run};
    use crate::sim::SimConfig;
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

/// Fig. 6/8: the arm and the polar plot of ψ_F at the optima of ψ_F (case A) and of ψ (case B).
fn polar_figure(
    sd: &SweepDir,
    k: usize,
    inv: &Inverse,
    name: &str,
    qa: &[f64],
    qb: &[f64],
    note: &str,
) -> anyhow::Result<(Canvas, Numbers)> {
    let model = &sd.model;
    let at = sd.point(k)?;
    let f0 = sd.force_dir;
    let theta: Vec<f64> = (0..360).map(|d| (d as f64).to_radians()).collect();
    let mut cases = Vec::new();
    for q in [qa, qb] {
        let j = jacobian(model, q);
        let h = inertia(model, q);
        let jf = point_jacobian(model, q, at);
        let js = generalized(inv, &j, &h)?;
        let r: Vec<f64> = theta
            .iter()
            .map(|t| psi_f(&js, &jf, Vector2::new(t.cos(), t.sin())))
            .collect();
        cases.push((psi(&js, &jf), psi_f(&js, &jf, f0), r));
    }
    let rmax = cases.iter().map(|c| c.0).fold(0.0, f64::max) * 1.08;
    let mut c = Canvas::new(1000, 900);
    c.text(
        &format!("ψ_{{F}} over the force direction against ψ, J# = {name}, A_{{F}} at the end of link {}", at.link + 1),
        500.0,
        26.0,
        17.0,
        BLACK,
        HAlign::Center,
        VAlign::Middle,
    );
    let mut numbers = Vec::new();
    for (col, (q, (p, pf, r))) in [qa, qb].iter().zip(&cases).enumerate() {
        let x0 = 500.0 * col as f32;
        let case = if col == 0 {
            "A: minimum of ψ_{F} for F_{0} = [1, 0]"
        } else {
            "B: minimum of ψ"
        };
        c.text(
            &format!("case {case}"),
            x0 + 250.0,
            62.0,
            16.0,
            BLACK,
            HAlign::Center,
            VAlign::Middle,
        );
        let style = ArmStyle {
            force: Some((at, f0)),
            target: Some(sd.target),
            ..ArmStyle::default()
        };
        let v = View::fit(x0 + 40.0, 80.0, 420.0, 330.0, &arm_extent(model, q, &style));
        draw_arm(&mut c, &v, model, q, &style);
        c.text(
            &format!("q = {}", qfmt(q)),
            x0 + 250.0,
            425.0,
            13.0,
            GREY,
            HAlign::Center,
            VAlign::Middle,
        );
        let curve = PolarCurve {
            theta: &theta,
            r,
            color: BLUE,
            width: 2.5,
        };
        draw_polar(
            &mut c,
            x0 + 250.0,
            640.0,
            175.0,
            rmax,
            &[curve],
            &[(*p, ORANGE)],
            &[(f0.y.atan2(f0.x), RED)],
        );
        c.text(
            &format!("ψ = {}   ψ_{{F}}(F_{{0}}) = {}", fmt_num(*p), fmt_num(*pf)),
            x0 + 250.0,
            845.0,
            16.0,
            BLACK,
            HAlign::Center,
            VAlign::Middle,
        );
        let label = if col == 0 { "case A" } else { "case B" };
        numbers.push((format!("{label}: q"), qfmt(q)));
        numbers.push((format!("{label}: ψ"), format!("{p:.6}")));
        numbers.push((format!("{label}: ψ_F for F₀ = [1, 0]"), format!("{pf:.6}")));
    }
    c.line(500.0, 60.0, 500.0, 860.0, 1.0, LIGHT_GREY);
    c.text(
        "blue: ψ_{F}(θ)   orange: ψ   red: F_{0}",
        980.0,
        870.0,
        13.0,
        GREY,
        HAlign::Right,
        VAlign::Baseline,
    );
    c.footnote(note);
    Ok((c, numbers))
}

/// Fig. 10 (a): s with A_F at the end of each link, on one colour scale.
fn body_maps(sd: &SweepDir, renderer: &Renderer, note: &str) -> anyhow::Result<(Canvas, Numbers)> {
    let mut panels = Vec::new();
    for k in 0..sd.points() {
        if let Some(p) = map_panel(sd, BRANCH, "s", k, Colormap::Viridis, Scale::Linear)? {
            panels.push((k, p));
        }
    }
    let (lo, hi) = panels
        .iter()
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), (_, p)| {
            (a.min(p.style.vmin), b.max(p.style.vmax))
        });
    let size = 270u32;
    let mut c = Canvas::new(90 + 330 * panels.len() as u32 + 60, 470);
    c.text(
        "Fig. 10: s over (q_{1}, q_{2}) with A_{F} at the end of link 1, 2, 3 and 4",
        c.width() as f32 / 2.0,
        24.0,
        17.0,
        BLACK,
        HAlign::Center,
        VAlign::Middle,
    );
    let mut numbers = Vec::new();
    let mut style = None;
    for (col, (k, p)) in panels.iter().enumerate() {
        let st = HeatStyle {
            vmin: lo,
            vmax: hi,
            ..p.style.clone()
        };
        let r = PlotRect {
            x: 80.0 + 330.0 * col as f32,
            y: 70.0,
            w: size,
            h: size,
            x_range: p.field.x_extent(),
            y_range: p.field.y_extent(),
        };
        draw_heatmap(
            &mut c,
            &r,
            &p.field,
            &st,
            renderer,
            &p.markers,
            ("q_{1}", "q_{2}"),
        )?;
        let at = sd.point(*k)?;
        c.text(
            &format!("end of link {}", at.link + 1),
            r.x + size as f32 / 2.0,
            60.0,
            15.0,
            BLACK,
            HAlign::Center,
            VAlign::Baseline,
        );
        let st_k = sd.stat(*k, BRANCH, "s");
        numbers.push((
            format!("end of link {}: min / mean / max of s", at.link + 1),
            format!(
                "{:.5} / {:.5} / {:.5}",
                st_k["min"].as_f64().unwrap_or(f64::NAN),
                st_k["mean"].as_f64().unwrap_or(f64::NAN),
                st_k["max"].as_f64().unwrap_or(f64::NAN)
            ),
        ));
        style = Some(st);
    }
    if let Some(st) = style {
        let x = 80.0 + 330.0 * panels.len() as f32 - 30.0;
        draw_colorbar(
            &mut c,
            x,
            70.0,
            18,
            size,
            &HeatStyle {
                levels: Vec::new(),
                ..st
            },
            renderer,
            "s",
        )?;
    }
    c.footnote(note);
    Ok((c, numbers))
}

/// Fig. 10 (b): the minimum, mean and maximum of s over 𝒜 against the position of A_F along the body.
fn body_spread(sd: &SweepDir, note: &str) -> anyhow::Result<(Canvas, Numbers, String)> {
    let model = &sd.model;
    let mut xs = Vec::new();
    let (mut lo, mut mean, mut hi) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..sd.points() {
        let p = sd.point(k)?;
        let st = sd.stat(k, BRANCH, "s");
        let (Some(a), Some(m), Some(b)) =
            (st["min"].as_f64(), st["mean"].as_f64(), st["max"].as_f64())
        else {
            continue;
        };
        let before: f64 = model.links[..p.link].iter().map(|l| l.length).sum();
        xs.push(before + p.dist);
        lo.push(a);
        mean.push(m);
        hi.push(b);
    }
    let ymax = hi.iter().copied().fold(0.0, f64::max) * 1.05;
    let mut c = Canvas::new(900, 560);
    c.text(
        "Fig. 10: the spread of s over the redundant space as A_{F} moves along the body",
        450.0,
        24.0,
        17.0,
        BLACK,
        HAlign::Center,
        VAlign::Middle,
    );
    let r = PlotRect {
        x: 90.0,
        y: 60.0,
        w: 760,
        h: 400,
        x_range: (0.0, model.reach()),
        y_range: (0.0, ymax),
    };
    let mut joints = Vec::new();
    let mut acc = 0.0;
    for l in &model.links[..model.n() - 1] {
        acc += l.length;
        joints.push(acc);
    }
    draw_lines(
        &mut c,
        &r,
        &[
            Series {
                x: &xs,
                y: &hi,
                color: RED,
                label: "max",
                dots: true,
            },
            Series {
                x: &xs,
                y: &mean,
                color: GREY,
                label: "mean",
                dots: true,
            },
            Series {
                x: &xs,
                y: &lo,
                color: BLUE,
                label: "min",
                dots: true,
            },
        ],
        Some(Band {
            x: &xs,
            lo: &lo,
            hi: &hi,
            color: [225, 232, 245],
        }),
        &joints,
        (
            "distance of A_{F} from the base along the arm (m)",
            "s over the redundant space",
        ),
    );
    c.footnote(note);
    let spread: Vec<f64> = hi.iter().zip(&lo).map(|(b, a)| b - a).collect();
    let (imax, smax) =
        spread.iter().enumerate().fold(
            (0, f64::NEG_INFINITY),
            |(i, m), (k, &v)| if v > m { (k, v) } else { (i, m) },
        );
    let numbers: Vec<(String, String)> = xs
        .iter()
        .zip(lo.iter().zip(mean.iter().zip(&hi)))
        .map(|(x, (a, (m, b)))| {
            (
                format!("A_F at {x:.3} m"),
                format!("min {a:.5}, mean {m:.5}, max {b:.5}, spread {:.5}", b - a),
            )
        })
        .collect();
    let verdict = format!(
        "The spread (max − min) is largest, {smax:.4}, for A_F at {:.3} m of the arm's {:.1} m.",
        xs.get(imax).copied().unwrap_or(f64::NAN),
        model.reach()
    );
    Ok((c, numbers, verdict))
}

fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

fn write_index(
    root: &Path,
    entries: &[Entry],
    device: &str,
    elapsed: f64,
    grid: usize,
) -> anyhow::Result<()> {
    let mut h = String::new();
    h += "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>forcesweep: the paper's figures</title>\n";
    h += "<style>body{font-family:sans-serif;max-width:1250px;margin:2em auto;color:#222}figure{margin:2em 0}\
          img{max-width:100%;border:1px solid #ddd}table{border-collapse:collapse;margin-top:.5em}\
          td{border:1px solid #ddd;padding:2px 8px;font-size:90%}figcaption{margin:.5em 0}</style></head><body>\n";
    h += "<h1>Influence of external forces on redundant manipulators: figures 6–13</h1>\n";
    let _ = writeln!(
        h,
        "<p>Regenerated by <code>forcesweep paper</code> (forcesweep {}) on <b>{}</b> in {:.1} s (the simulations of \
         Figs. 11–13 run on the f64 reference path). Paper arm (Appendix A), \
         tip held at [0, 2.2], F₀ along x, maps over (q1, q2) ∈ [−π, π]² with {grid}² cells on the elbow-minus branch \
         (that of the paper's q0). The sweeps behind the figures, with their summaries and .npy fields, are in \
         <code>sweep/</code> and <code>body/</code>, the runs (trajectory.csv, summary.json, config.toml) in <code>hold/</code> and <code>line/</code>.</p>",
        env!("CARGO_PKG_VERSION"),
        html_escape(device),
        elapsed
    );
    for e in entries {
        let _ = writeln!(
            h,
            "<figure><h2>{}</h2><img src=\"{}\" alt=\"{}\"><figcaption>{}</figcaption>",
            html_escape(&e.title),
            e.file,
            html_escape(&e.title),
            html_escape(&e.caption)
        );
        if !e.numbers.is_empty() {
            h += "<table>\n";
            for (k, v) in &e.numbers {
                let _ = writeln!(
                    h,
                    "<tr><td>{}</td><td>{}</td></tr>",
                    html_escape(k),
                    html_escape(v)
                );
            }
            h += "</table>\n";
        }
        h += "</figure>\n";
    }
    h += "</body></html>\n";
    crate::util::write_atomic(&root.join("index.html"), h.as_bytes())
}
