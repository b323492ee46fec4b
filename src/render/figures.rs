//! Figures of maps: a heatmap with its colorbar, contour ψ ≤ 1.2 ψ_min, × at the minimum and the arm at the
//! optimum; and the side-by-side J⁺ | J̄ panel of the paper's Fig. 7, from plain data ([`MapPanel`]).
//! `crate::store::sweep_figures` opens a sweep's directory and draws its maps with these.

use super::canvas::{Canvas, HAlign, VAlign, BLACK};
use super::colormap::Colormap;
use super::heatmap::{
    draw_colorbar, draw_heatmap_marked, fmt_num, paint_region, Field, HeatStyle, PlotRect,
    Renderer, Scale,
};
use super::plots::{arm_extent, draw_arm, ArmStyle, View};
use crate::model::Model;

/// How a measure is named on a figure.
pub fn measure_label(m: &str) -> &'static str {
    match m {
        "psi_pinv" => "ψ, J^{+}",
        "psi_dyn" => "ψ, J\\bar",
        "psi_f_pinv" => "ψ_{F}, J^{+}",
        "psi_f_dyn" => "ψ_{F}, J\\bar",
        "s" => "s",
        _ => "value",
    }
}

/// The value below which `frac` of the finite values lie.
pub fn percentile(values: &[f32], frac: f64) -> Option<f32> {
    let mut v: Vec<f32> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f32::total_cmp);
    Some(v[((v.len() - 1) as f64 * frac).round() as usize])
}

/// The default style of a measure's map: from its minimum to its 99.5th percentile (higher values saturate),
/// with the contour at 1.2 × the minimum.
pub fn default_style(f: &Field, cmap: Colormap, scale: Scale) -> Option<HeatStyle> {
    let (lo, _) = f.finite_range()?;
    let mut hi = percentile(&f.values, 0.995)?;
    if hi.is_nan() || hi <= lo {
        hi = lo + lo.abs().max(1e-6) * 1e-3;
    }
    let lo = if scale == Scale::Log && lo <= 0.0 {
        hi * 1e-4
    } else {
        lo
    };
    Some(HeatStyle {
        cmap,
        vmin: lo,
        vmax: hi,
        scale,
        levels: vec![1.2 * f.finite_range()?.0],
    })
}

/// One map with its arm: the content of a heatmap figure.
#[derive(Clone)]
pub struct MapPanel {
    pub title: String,
    pub field: Field,
    pub style: HeatStyle,
    pub markers: Vec<(f64, f64)>,
    pub colorbar_label: String,
    /// The arm at the optimum, with its caption.
    pub arm: Option<(Vec<f64>, ArmStyle, String)>,
    /// Paint the region up to the first contour level white and mark the minima with rings (the paper's
    /// figures, where that region can be a few cells), instead of × markers over the contour alone.
    pub region: bool,
}

/// Two panels of ψ, for J⁺ and for J̄, titled so for a side-by-side figure.
pub fn pinv_dyn_pair(pinv: &MapPanel, dyn_: &MapPanel) -> (MapPanel, MapPanel) {
    let titled = |p: &MapPanel, title: &str| MapPanel {
        title: title.into(),
        ..p.clone()
    };
    (titled(pinv, "J^{+}"), titled(dyn_, "J\\bar"))
}

impl MapPanel {
    /// The level below which [`draw_heatmap_marked`] paints the region, if this panel shows it.
    pub fn region_level(&self) -> Option<f32> {
        self.style.levels.first().copied().filter(|_| self.region)
    }
}

const PLOT: u32 = 440;

/// A figure of one map: heatmap, colorbar and (if given) the arm at the optimum beside it.
pub fn map_figure(
    model: &Model,
    p: &MapPanel,
    renderer: &Renderer,
    note: &str,
) -> anyhow::Result<Canvas> {
    let w = if p.arm.is_some() { 1000 } else { 660 };
    let mut c = Canvas::new(w, 600);
    c.text(
        &p.title,
        w as f32 / 2.0,
        24.0,
        17.0,
        BLACK,
        HAlign::Center,
        VAlign::Middle,
    );
    let r = plot_rect(&p.field, 90.0, 66.0);
    draw_heatmap_marked(
        &mut c,
        &r,
        &p.field,
        &p.style,
        renderer,
        &p.markers,
        ("q_{1} (rad)", "q_{2} (rad)"),
        p.region_level(),
    )?;
    draw_colorbar(
        &mut c,
        556.0,
        66.0,
        20,
        PLOT,
        &p.style,
        renderer,
        &p.colorbar_label,
    )?;
    if let Some((q, style, caption)) = &p.arm {
        let pts = arm_extent(model, q, style);
        let v = View::fit(660.0, 66.0, 320.0, PLOT as f32, &pts);
        draw_arm(&mut c, &v, model, q, style);
        c.text(
            caption,
            820.0,
            66.0 + PLOT as f32 + 22.0,
            14.0,
            BLACK,
            HAlign::Center,
            VAlign::Middle,
        );
    }
    c.footnote(note);
    Ok(c)
}

fn plot_rect(f: &Field, x: f32, y: f32) -> PlotRect {
    PlotRect {
        x,
        y,
        w: PLOT,
        h: PLOT,
        x_range: f.x_extent(),
        y_range: f.y_extent(),
    }
}

/// Two maps side by side on one colour scale (the paper's Fig. 7: ψ for J⁺ and for J̄).
pub fn pair_figure(
    title: &str,
    a: &MapPanel,
    b: &MapPanel,
    colorbar_label: &str,
    renderer: &Renderer,
    note: &str,
) -> anyhow::Result<Canvas> {
    let mut c = Canvas::titled(1200, 600, title);
    let style = HeatStyle {
        vmin: a.style.vmin.min(b.style.vmin),
        vmax: a.style.vmax.max(b.style.vmax),
        ..a.style.clone()
    };
    for (k, p) in [a, b].iter().enumerate() {
        let x = 90.0 + 540.0 * k as f32;
        let r = plot_rect(&p.field, x, 66.0);
        let st = HeatStyle {
            levels: p.style.levels.clone(),
            ..style.clone()
        };
        draw_heatmap_marked(
            &mut c,
            &r,
            &p.field,
            &st,
            renderer,
            &p.markers,
            ("q_{1} (rad)", "q_{2} (rad)"),
            p.region_level(),
        )?;
        c.text(
            &p.title,
            x + PLOT as f32 / 2.0,
            56.0,
            15.0,
            BLACK,
            HAlign::Center,
            VAlign::Baseline,
        );
    }
    draw_colorbar(
        &mut c,
        1100.0,
        66.0,
        20,
        PLOT,
        &style,
        renderer,
        colorbar_label,
    )?;
    c.footnote(note);
    Ok(c)
}

/// The cells of `f` within `half` (rad) of `centre` along both axes, as a field of their own.
pub fn zoom_field(f: &Field, centre: (f64, f64), half: f64) -> Field {
    let range = |c: f64, (lo, hi): (f64, f64), n: usize| -> (usize, usize) {
        let step = (hi - lo) / (n - 1) as f64;
        let i0 = ((c - half - lo) / step).floor().clamp(0.0, (n - 2) as f64) as usize;
        let i1 = ((c + half - lo) / step)
            .ceil()
            .clamp((i0 + 1) as f64, (n - 1) as f64) as usize;
        (i0, i1)
    };
    let (i0, i1) = range(centre.0, f.x, f.ni);
    let (j0, j1) = range(centre.1, f.y, f.nj);
    let values = (i0..=i1)
        .flat_map(|i| (j0..=j1).map(move |j| (i, j)))
        .map(|(i, j)| f.at(i, j))
        .collect();
    let at = |k: usize, (lo, hi): (f64, f64), n: usize| lo + (hi - lo) * k as f64 / (n - 1) as f64;
    Field {
        values,
        ni: i1 - i0 + 1,
        nj: j1 - j0 + 1,
        x: (at(i0, f.x, f.ni), at(i1, f.x, f.ni)),
        y: (at(j0, f.y, f.nj), at(j1, f.y, f.nj)),
    }
}

/// A framed zoom of `f` around `centre` (± `half` rad) drawn into the square (x, y, side) without axes, on the
/// style `st`, with the region ≤ `level` painted white and a ring at the centre, and its caption above it.
#[allow(clippy::too_many_arguments)]
pub fn draw_zoom_inset(
    c: &mut Canvas,
    renderer: &Renderer,
    f: &Field,
    st: &HeatStyle,
    centre: (f64, f64),
    half: f64,
    (x, y, side): (f32, f32, u32),
    level: f32,
) -> anyhow::Result<()> {
    let zoom = zoom_field(f, centre, half);
    let plain = HeatStyle {
        levels: Vec::new(),
        ..st.clone()
    };
    let img = renderer.render(&zoom, &plain, side, side)?;
    c.blit(x as u32, y as u32, side, side, &img);
    let r = PlotRect {
        x,
        y,
        w: side,
        h: side,
        x_range: zoom.x_extent(),
        y_range: zoom.y_extent(),
    };
    paint_region(c, &r, &zoom, level);
    let s = side as f32;
    c.polyline(
        &[(x, y), (x + s, y), (x + s, y + s), (x, y + s)],
        1.5,
        BLACK,
        true,
    );
    let (px, py) = r.to_px(centre.0, centre.1);
    c.circle(px, py, 14.0, None, Some((4.0, BLACK)));
    c.circle(px, py, 14.0, None, Some((2.0, [255, 255, 255])));
    c.rect(x, y + s + 2.0, s, 16.0, [255, 255, 255]);
    c.text(
        &format!("zoom: ±{} rad", fmt_num(half)),
        x + s / 2.0,
        y + s + 10.0,
        12.0,
        BLACK,
        HAlign::Center,
        VAlign::Middle,
    );
    Ok(())
}
