//! The figures only `forcesweep paper` draws: Figs. 6/8 (the arm and the polar plot of ψ_F against ψ at two
//! optima) and Fig. 10 (s with A_F at the end of each link; the spread of s along the body).

use nalgebra::Vector2;

use super::analysis::Spread;
use super::index::{qfmt, Numbers};
use crate::cpu::dynamics::inertia;
use crate::cpu::inverse::{generalized, Inverse};
use crate::cpu::kinematics::{jacobian, point_jacobian};
use crate::cpu::measures::{psi, psi_f};
use crate::render::canvas::{Canvas, HAlign, VAlign, BLACK, BLUE, GREY, LIGHT_GREY, ORANGE, RED};
use crate::render::colormap::Colormap;
use crate::render::heatmap::{
    draw_colorbar, draw_heatmap_marked, fmt_num, HeatStyle, PlotRect, Renderer, Scale,
};
use crate::render::plots::{
    arm_extent, draw_arm, draw_lines, draw_polar, ArmStyle, Band, PolarCurve, Series, View,
};
use crate::store::sweep_figures::{map_panel, SweepDir};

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
) -> anyhow::Result<(Canvas, Numbers, [PolarCase; 2])> {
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
        let lo = case.2.iter().copied().fold(f64::INFINITY, f64::min);
        numbers.push((
            format!("{label}: ψ_F over all directions, min"),
            format!("{lo:.6}"),
        ));
    }
    c.line(500.0, 60.0, 500.0, 860.0, 1.0, LIGHT_GREY);
    c.text(
        "blue: ψ_{F}(θ)   orange, dashed: ψ   red: F_{0}",
        980.0,
        870.0,
        13.0,
        GREY,
        HAlign::Right,
        VAlign::Baseline,
    );
    c.footnote(note);
    let summary = |k: usize| {
        let (p, pf, r) = &cases[k];
        (*p, *pf, r.iter().copied().fold(f64::INFINITY, f64::min))
    };
    Ok((c, numbers, [summary(0), summary(1)]))
}

/// One case of Fig. 6/8 in numbers: ψ, ψ_F(F₀) and the smallest ψ_F over the directions.
pub type PolarCase = (f64, f64, f64);

/// Lemma 7 at the two cases of Fig. 6/8, in words: which case is lower in which measure.
pub fn lemma7_sentence(cases: &[PolarCase; 2]) -> String {
    let (a, b) = (cases[0], cases[1]);
    let cmp = |x: f64, y: f64| if x < y { "lower" } else { "not lower" };
    format!(
        "ψ_F(F₀) is {} in case A ({:.4} against {:.4}) and ψ is {} in case B ({:.4} against {:.4}){}.",
        cmp(a.1, b.1),
        a.1,
        b.1,
        cmp(b.0, a.0),
        b.0,
        a.0,
        if a.1 <= b.1 && b.0 <= a.0 {
            ", as Lemma 7 says and the paper reports"
        } else {
            ", against Lemma 7"
        }
    )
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

/// Fig. 10 (a): s with A_F at the end of each link, each map on its own linear colour scale (its minimum to its
/// 99.5th percentile: the range of s differs tenfold between the links, and one shared scale would flatten
/// links 3 and 4), the region s ≤ 1.2 s_min white and the minimum ringed.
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
    let mut c = Canvas::new(80 + BODY_COL * panels.len() as u32 + 10, 470);
    c.text(
        "Fig. 10: s over (q_{1}, q_{2}) with A_{F} at the end of link 1, 2, 3 and 4 (one colour scale per map)",
        c.width() as f32 / 2.0,
        24.0,
        17.0,
        BLACK,
        HAlign::Center,
        VAlign::Middle,
    );
    let mut numbers = Vec::new();
    for (col, (k, p)) in panels.iter().enumerate() {
        numbers.extend(body_map(&mut c, sd, branch, renderer, col, *k, p)?);
    }
    c.footnote(note);
    Ok((c, numbers))
}

/// Side of one map of Fig. 10 (a), and the width of its column (map, colorbar and labels), in pixels.
const BODY_MAP: u32 = 270;
const BODY_COL: u32 = 400;

/// Map `col` of Fig. 10 (a) (force point `k`) with its title and colorbar; returns its numbers.
fn body_map(
    c: &mut Canvas,
    sd: &SweepDir,
    branch: &str,
    renderer: &Renderer,
    col: usize,
    k: usize,
    p: &crate::render::figures::MapPanel,
) -> anyhow::Result<Numbers> {
    let r = PlotRect {
        x: 80.0 + (BODY_COL * col as u32) as f32,
        y: 70.0,
        w: BODY_MAP,
        h: BODY_MAP,
        x_range: p.field.x_extent(),
        y_range: p.field.y_extent(),
    };
    draw_heatmap_marked(
        c,
        &r,
        &p.field,
        &p.style,
        renderer,
        &p.markers,
        ("q_{1}", "q_{2}"),
        // a region over most of 𝒜 is left unpainted (level −∞ paints nothing but keeps the ring markers)
        Some(if region_fills(sd, branch, k) {
            f32::NEG_INFINITY
        } else {
            p.style.levels.first().copied().unwrap_or(f32::NEG_INFINITY)
        }),
    )?;
    let bar = HeatStyle {
        levels: Vec::new(),
        ..p.style.clone()
    };
    draw_colorbar(
        c,
        r.x + BODY_MAP as f32 + 14.0,
        70.0,
        14,
        BODY_MAP,
        &bar,
        renderer,
        "s",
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
    let link = at.link + 1;
    Ok(vec![
        (
            format!("end of link {link}: min / mean / max of s"),
            format!(
                "{:.5} / {:.5} / {:.5}",
                st_k.min.unwrap_or(f64::NAN),
                st_k.mean.unwrap_or(f64::NAN),
                st_k.max.unwrap_or(f64::NAN)
            ),
        ),
        (
            format!("end of link {link}: cells with s ≤ 1.2 s_min (white)"),
            st_k.cells_within_1_2_min.to_string(),
        ),
    ])
}

/// Whether the region s ≤ 1.2 s_min of force point `k` covers more than half of 𝒜 (then painting it would hide
/// the map; Fig. 10 leaves it unpainted and says so).
pub fn region_fills(sd: &SweepDir, branch: &str, k: usize) -> bool {
    sd.stat(k, branch, "s")
        .map(|st| 2 * st.cells_within_1_2_min > st.valid_cells)
        .unwrap_or(false)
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
    let mut c = Canvas::titled(
        900,
        560,
        "Fig. 10: the spread of s over the redundant space as A_{F} moves along the body",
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
    let range = d.range();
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
            series(&range, ORANGE, "range max − min"),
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
    let numbers = spread_numbers(&d);
    let first = model.links[0].length;
    Ok((c, numbers, super::analysis::spread_verdict(&d, first)))
}

/// The numbers of Fig. 10 (b) per force point.
fn spread_numbers(d: &Spread) -> Numbers {
    d.xs.iter()
        .zip(d.lo.iter().zip(d.mean.iter().zip(&d.hi)))
        .map(|(x, (a, (m, b)))| {
            (
                format!("A_F at {x:.3} m"),
                format!("min {a:.5}, mean {m:.5}, max {b:.5}, range {:.5}", b - a),
            )
        })
        .collect()
}

/// The optima of the body sweep's points, per link (q at the minimum of s, f64), and whether each link's points
/// share one: the figure of q1*, q2* along the body and the index entry with the verdict per link.
pub fn link_optima_entry(
    body: &SweepDir,
    branch: &str,
    note: &str,
    root: &std::path::Path,
    source: &str,
) -> anyhow::Result<super::index::Entry> {
    let model = &body.model;
    let mut optima = Vec::new();
    for k in 0..body.points() {
        let at = body.point(k)?;
        let Some(q) = body.stat(k, branch, "s")?.q_at_min.clone() else {
            continue;
        };
        let s_min = super::analysis::s_at(model, &q, at)?;
        optima.push(super::analysis::PointOptimum { at, q, s_min });
    }
    let pos = |at: crate::cpu::BodyPoint| -> f64 {
        model.links[..at.link].iter().map(|l| l.length).sum::<f64>() + at.dist
    };
    let xs: Vec<f64> = optima.iter().map(|p| pos(p.at)).collect();
    let q1: Vec<f64> = optima.iter().map(|p| p.q[0]).collect();
    let q2: Vec<f64> = optima.iter().map(|p| p.q[1]).collect();
    let mut c = Canvas::titled(
        900,
        520,
        "The optimum of s for each force point along the body: q_{1}* and q_{2}*",
    );
    let r = PlotRect {
        x: 90.0,
        y: 60.0,
        w: 760,
        h: 370,
        x_range: (0.0, model.reach()),
        y_range: (-std::f64::consts::PI, std::f64::consts::PI),
    };
    let joints: Vec<f64> = (1..model.n())
        .map(|l| model.links[..l].iter().map(|k| k.length).sum())
        .collect();
    let series = |y, color, label| Series {
        x: &xs,
        y,
        color,
        label,
        dots: true,
    };
    draw_lines(
        &mut c,
        &r,
        &[series(&q1, BLUE, "q_{1}*"), series(&q2, RED, "q_{2}*")],
        None,
        &joints,
        (
            "distance of A_{F} from the base along the arm (m)",
            "joint angle at the minimum of s (rad)",
        ),
    );
    c.footnote(note);
    c.save(&root.join("fig10_optima.png"))?;
    let shares = super::analysis::link_shares(model, optima)?;
    Ok(optima_entry(&shares, pos, source))
}

/// Optima of one link closer than this in (q1, q2) (rad) count as similar.
const CLOSE_RAD: f64 = 0.5;

/// The index entry of [`link_optima_entry`]: the verdict per link and its numbers.
fn optima_entry(
    shares: &[super::analysis::LinkShare],
    pos: impl Fn(crate::cpu::BodyPoint) -> f64,
    source: &str,
) -> super::index::Entry {
    let mut numbers = Vec::new();
    let (mut yes, mut no, mut cheap, mut costly) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for l in shares {
        let (j, k) = l.worst_pair;
        numbers.push((
            format!("link {}: largest s_j(q*_k) / s_j(q*_j)", l.link),
            format!(
                "{:.3} (A_F at {:.3} m held at the optimum of {:.3} m)",
                l.worst_ratio,
                pos(l.points[j].at),
                pos(l.points[k].at)
            ),
        ));
        numbers.push((
            format!(
                "link {}: largest distance between two optima in (q1, q2)",
                l.link
            ),
            format!("{:.3} rad", l.q_spread),
        ));
        for p in &l.points {
            numbers.push((format!("A_F at {:.3} m: q*", pos(p.at)), qfmt(&p.q)));
        }
        if l.q_spread <= CLOSE_RAD {
            yes.push(format!("{} (within {:.2} rad)", l.link, l.q_spread));
        } else {
            no.push(format!("{} ({:.2} rad apart)", l.link, l.q_spread));
        }
        if l.worst_ratio <= 1.2 {
            cheap.push(l.link.to_string());
        } else {
            costly.push(format!("{} (up to {:.1}×)", l.link, l.worst_ratio));
        }
    }
    let list = |v: &[String]| {
        if v.is_empty() {
            "none".to_string()
        } else {
            v.join(", ")
        }
    };
    super::index::Entry {
        file: "fig10_optima.png".into(),
        title: "Do the points of one link share an optimal configuration?".into(),
        caption: format!(
            "The paper (section 5) says the optimal configuration is similar for points on the same link, so one \
             point per link may do. Plotted: q1 and q2 of the minimum of s over 𝒜 for each force point. Links whose \
             optima lie within {CLOSE_RAD} rad of each other in (q1, q2): {}; links whose optima do not: {}. \
             Whether one point's optimum serves the others: held at the optimum of another point of its link, \
             every point stays within 1.2× its own minimum (the paper's contour level) on link(s) {}; not on \
             link(s) {}: a nearby optimum is not enough where the minima of s are narrow.",
            list(&yes),
            list(&no),
            list(&cheap),
            list(&costly)
        ),
        source: source.into(),
        numbers,
    }
}
