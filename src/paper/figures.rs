//! The figures only `forcesweep paper` draws: Figs. 6/8 (the arm and the polar plot of ψ_F against ψ at two
//! optima) and Fig. 10 (s with A_F at the end of each link; the spread of s along the body).

use nalgebra::Vector2;

use super::index::{qfmt, Numbers};
use crate::cpu::dynamics::inertia;
use crate::cpu::inverse::{generalized, Inverse};
use crate::cpu::kinematics::{jacobian, point_jacobian};
use crate::cpu::measures::{psi, psi_f};
use crate::render::canvas::{Canvas, HAlign, VAlign, BLACK, BLUE, GREY, LIGHT_GREY, ORANGE, RED};
use crate::render::colormap::Colormap;
use crate::render::figures::{map_panel, SweepDir};
use crate::render::heatmap::{
    draw_colorbar, draw_heatmap, fmt_num, HeatStyle, PlotRect, Renderer, Scale,
};
use crate::render::plots::{
    arm_extent, draw_arm, draw_lines, draw_polar, ArmStyle, Band, PolarCurve, Series, View,
};

/// Fig. 6/8: the arm and the polar plot of ψ_F at the optima of ψ_F (case A) and of ψ (case B).
pub fn polar_figure(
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
pub fn body_maps(
    sd: &SweepDir,
    branch: &str,
    renderer: &Renderer,
    note: &str,
) -> anyhow::Result<(Canvas, Numbers)> {
    let mut panels = Vec::new();
    for k in 0..sd.points() {
        if let Some(p) = map_panel(sd, branch, "s", k, Colormap::Viridis, Scale::Linear)? {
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
        let st_k = sd.stat(*k, branch, "s")?;
        numbers.push((
            format!("end of link {}: min / mean / max of s", at.link + 1),
            format!(
                "{:.5} / {:.5} / {:.5}",
                st_k.min.unwrap_or(f64::NAN),
                st_k.mean.unwrap_or(f64::NAN),
                st_k.max.unwrap_or(f64::NAN)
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
pub fn body_spread(
    sd: &SweepDir,
    branch: &str,
    note: &str,
) -> anyhow::Result<(Canvas, Numbers, String)> {
    let model = &sd.model;
    let mut xs = Vec::new();
    let (mut lo, mut mean, mut hi) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..sd.points() {
        let p = sd.point(k)?;
        let st = sd.stat(k, branch, "s")?;
        let (Some(a), Some(m), Some(b)) = (st.min, st.mean, st.max) else {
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
