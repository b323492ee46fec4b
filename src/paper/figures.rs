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

/// ψ, ψ_F(F₀) and ψ_F over 360 directions θ at configuration `q`.
fn polar_case(
    sd: &SweepDir,
    at: crate::cpu::BodyPoint,
    inv: &Inverse,
    q: &[f64],
    theta: &[f64],
) -> anyhow::Result<(f64, f64, Vec<f64>)> {
    let model = &sd.model;
    let j = jacobian(model, q);
    let h = inertia(model, q);
    let jf = point_jacobian(model, q, at);
    let js = generalized(inv, &j, &h)?;
    let r: Vec<f64> = theta
        .iter()
        .map(|t| psi_f(&js, &jf, Vector2::new(t.cos(), t.sin())))
        .collect();
    Ok((psi(&js, &jf), psi_f(&js, &jf, sd.force_dir), r))
}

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
    let at = sd.point(k)?;
    let theta: Vec<f64> = (0..360).map(|d| (d as f64).to_radians()).collect();
    let cases = [qa, qb]
        .iter()
        .map(|q| polar_case(sd, at, inv, q, &theta))
        .collect::<anyhow::Result<Vec<_>>>()?;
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
    for (col, (q, case)) in [qa, qb].iter().zip(&cases).enumerate() {
        polar_column(&mut c, sd, at, col, q, case, &theta, rmax);
        let (p, pf, _) = case;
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

/// One case of Fig. 6/8 in column `col`: its title, the arm at `q`, and the polar plot of ψ_F against ψ.
#[allow(clippy::too_many_arguments)]
fn polar_column(
    c: &mut Canvas,
    sd: &SweepDir,
    at: crate::cpu::BodyPoint,
    col: usize,
    q: &[f64],
    (p, pf, r): &(f64, f64, Vec<f64>),
    theta: &[f64],
    rmax: f64,
) {
    let (model, f0) = (&sd.model, sd.force_dir);
    let x0 = 500.0 * col as f32;
    let case = if col == 0 {
        "A: minimum of ψ_{F} for F_{0} = [1, 0]"
    } else {
        "B: minimum of ψ"
    };
    let centre = |c: &mut Canvas, text: &str, y: f32, size: f32, colour| {
        c.text(
            text,
            x0 + 250.0,
            y,
            size,
            colour,
            HAlign::Center,
            VAlign::Middle,
        )
    };
    centre(c, &format!("case {case}"), 62.0, 16.0, BLACK);
    let style = ArmStyle {
        force: Some((at, f0)),
        target: Some(sd.target),
        ..ArmStyle::default()
    };
    let v = View::fit(x0 + 40.0, 80.0, 420.0, 330.0, &arm_extent(model, q, &style));
    draw_arm(c, &v, model, q, &style);
    centre(c, &format!("q = {}", qfmt(q)), 425.0, 13.0, GREY);
    let curve = PolarCurve {
        theta,
        r,
        color: BLUE,
        width: 2.5,
    };
    draw_polar(
        c,
        x0 + 250.0,
        640.0,
        175.0,
        rmax,
        &[curve],
        &[(*p, ORANGE)],
        &[(f0.y.atan2(f0.x), RED)],
    );
    centre(
        c,
        &format!("ψ = {}   ψ_{{F}}(F_{{0}}) = {}", fmt_num(*p), fmt_num(*pf)),
        845.0,
        16.0,
        BLACK,
    );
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
        numbers.push(body_map(&mut c, sd, branch, renderer, col, *k, p, &st)?);
        style = Some(st);
    }
    if let Some(st) = style {
        let x = 80.0 + 330.0 * panels.len() as f32 - 30.0;
        let st = HeatStyle {
            levels: Vec::new(),
            ..st
        };
        draw_colorbar(&mut c, x, 70.0, 18, BODY_MAP, &st, renderer, "s")?;
    }
    c.footnote(note);
    Ok((c, numbers))
}

/// Side of one map of Fig. 10 (a), in pixels.
const BODY_MAP: u32 = 270;

/// Map `col` of Fig. 10 (a) (force point `k`, style `st`) with its title; returns its numbers.
#[allow(clippy::too_many_arguments)]
fn body_map(
    c: &mut Canvas,
    sd: &SweepDir,
    branch: &str,
    renderer: &Renderer,
    col: usize,
    k: usize,
    p: &crate::render::figures::MapPanel,
    st: &HeatStyle,
) -> anyhow::Result<(String, String)> {
    let r = PlotRect {
        x: 80.0 + 330.0 * col as f32,
        y: 70.0,
        w: BODY_MAP,
        h: BODY_MAP,
        x_range: p.field.x_extent(),
        y_range: p.field.y_extent(),
    };
    draw_heatmap(
        c,
        &r,
        &p.field,
        st,
        renderer,
        &p.markers,
        ("q_{1}", "q_{2}"),
    )?;
    let at = sd.point(k)?;
    c.text(
        &format!("end of link {}", at.link + 1),
        r.x + BODY_MAP as f32 / 2.0,
        60.0,
        15.0,
        BLACK,
        HAlign::Center,
        VAlign::Baseline,
    );
    let st_k = sd.stat(k, branch, "s")?;
    Ok((
        format!("end of link {}: min / mean / max of s", at.link + 1),
        format!(
            "{:.5} / {:.5} / {:.5}",
            st_k.min.unwrap_or(f64::NAN),
            st_k.mean.unwrap_or(f64::NAN),
            st_k.max.unwrap_or(f64::NAN)
        ),
    ))
}

/// The spread of s over 𝒜 per force point: its position along the arm, min, mean and max.
struct Spread {
    xs: Vec<f64>,
    lo: Vec<f64>,
    mean: Vec<f64>,
    hi: Vec<f64>,
}

fn spread(sd: &SweepDir, branch: &str) -> anyhow::Result<Spread> {
    let model = &sd.model;
    let mut d = Spread {
        xs: Vec::new(),
        lo: Vec::new(),
        mean: Vec::new(),
        hi: Vec::new(),
    };
    for k in 0..sd.points() {
        let p = sd.point(k)?;
        let st = sd.stat(k, branch, "s")?;
        let (Some(a), Some(m), Some(b)) = (st.min, st.mean, st.max) else {
            continue;
        };
        let before: f64 = model.links[..p.link].iter().map(|l| l.length).sum();
        d.xs.push(before + p.dist);
        d.lo.push(a);
        d.mean.push(m);
        d.hi.push(b);
    }
    Ok(d)
}

/// Fig. 10 (b): the minimum, mean and maximum of s over 𝒜 against the position of A_F along the body.
pub fn body_spread(
    sd: &SweepDir,
    branch: &str,
    note: &str,
) -> anyhow::Result<(Canvas, Numbers, String)> {
    let model = &sd.model;
    let d = spread(sd, branch)?;
    let (xs, lo, mean, hi) = (&d.xs, &d.lo, &d.mean, &d.hi);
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
    let series = |y, color, label| Series {
        x: xs,
        y,
        color,
        label,
        dots: true,
    };
    draw_lines(
        &mut c,
        &r,
        &[
            series(hi, RED, "max"),
            series(mean, GREY, "mean"),
            series(lo, BLUE, "min"),
        ],
        Some(Band {
            x: xs,
            lo,
            hi,
            color: [225, 232, 245],
        }),
        &joints,
        (
            "distance of A_{F} from the base along the arm (m)",
            "s over the redundant space",
        ),
    );
    c.footnote(note);
    let (numbers, verdict) = spread_numbers(&d, model.reach());
    Ok((c, numbers, verdict))
}

/// The numbers of Fig. 10 (b) per force point, and the sentence on the largest spread.
fn spread_numbers(d: &Spread, reach: f64) -> (Numbers, String) {
    let spread: Vec<f64> = d.hi.iter().zip(&d.lo).map(|(b, a)| b - a).collect();
    let (imax, smax) =
        spread.iter().enumerate().fold(
            (0, f64::NEG_INFINITY),
            |(i, m), (k, &v)| if v > m { (k, v) } else { (i, m) },
        );
    let numbers =
        d.xs.iter()
            .zip(d.lo.iter().zip(d.mean.iter().zip(&d.hi)))
            .map(|(x, (a, (m, b)))| {
                (
                    format!("A_F at {x:.3} m"),
                    format!("min {a:.5}, mean {m:.5}, max {b:.5}, spread {:.5}", b - a),
                )
            })
            .collect();
    let verdict = format!(
        "The spread (max − min) is largest, {smax:.4}, for A_F at {:.3} m of the arm's {:.1} m.",
        d.xs.get(imax).copied().unwrap_or(f64::NAN),
        reach
    );
    (numbers, verdict)
}
