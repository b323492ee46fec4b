//! Figures of Monte Carlo studies, drawn with the CPU renderer (so a merged study's PNGs equal an unsplit one's)
//! from plain data the study computes (the Monte Carlo module owns the numbers; this module only draws them): the
//! histogram of the improvement ratio and the map of its median over force direction × position along the body.

use super::canvas::{Canvas, HAlign, VAlign, BLACK, BLUE, GREY, LIGHT_GREY, RED};
use super::colormap::Colormap;
use super::heatmap::{
    draw_axes, draw_colorbar, fmt_num, render_cpu, Field, HeatStyle, PlotRect, Renderer, Scale,
};

/// The histogram of log10(ratio) of one inverse, as drawn.
#[derive(Debug, Clone)]
pub struct RatioHistogramFigure {
    /// The range of log10(ratio) and the counts of its equal bins (values outside in the outer bins).
    pub lo: f64,
    pub hi: f64,
    pub counts: Vec<u64>,
    /// How many of the counts in the first and the last bin lie below and above the range.
    pub below: u64,
    pub above: u64,
    /// How many ratios there are, how many are > 1, and their median.
    pub total: usize,
    pub worse: usize,
    pub median: f64,
    /// The inverse as the title writes it (e.g. `J\bar`), and the footnote.
    pub inverse_label: String,
    pub note: String,
}

/// The map of the median log10(ratio) of one inverse, as drawn.
#[derive(Debug, Clone)]
pub struct RatioMapFigure {
    /// ni × nj values, direction-major (NaN: no samples), and the cell-centre extents of both axes.
    pub values: Vec<f32>,
    pub ni: usize,
    pub nj: usize,
    pub x: (f64, f64),
    pub y: (f64, f64),
    /// Distances along the arm of the joints between links (drawn as lines).
    pub joints: Vec<f64>,
    pub inverse_label: String,
    pub x_label: String,
    pub y_label: String,
    /// Draw the ratio-1 contour (not over an axis of categories, such as links, where it would interpolate
    /// between them).
    pub contour: bool,
}

/// What the outer bars of the histogram hold beyond its range ("" where nothing lies outside).
fn outside_note(h: &RatioHistogramFigure) -> String {
    let mut outside = String::new();
    if h.below > 0 {
        outside += &format!(
            "; the first bar holds {} ratios below {}",
            h.below,
            fmt_num(10f64.powf(h.lo))
        );
    }
    if h.above > 0 {
        outside += &format!(
            "; the last bar holds {} above {}",
            h.above,
            fmt_num(10f64.powf(h.hi))
        );
    }
    outside
}

/// The histogram of the improvement ratio.
pub fn ratio_histogram(h: &RatioHistogramFigure) -> Canvas {
    let (lo, hi, nb) = (h.lo, h.hi, h.counts.len());
    let mut c = Canvas::new(900, 520);
    c.text(
        &format!(
            "max ‖e‖ with optimisation / without, {} disturbances, {}",
            h.total, h.inverse_label
        ),
        450.0,
        24.0,
        17.0,
        BLACK,
        HAlign::Center,
        VAlign::Middle,
    );
    let ymax = h.counts.iter().copied().max().unwrap_or(1).max(1) as f64 * 1.1;
    let r = PlotRect {
        x: 90.0,
        y: 60.0,
        w: 760,
        h: 360,
        x_range: (lo, hi),
        y_range: (0.0, ymax),
    };
    for (i, &k) in h.counts.iter().enumerate() {
        let a = lo + (hi - lo) * i as f64 / nb as f64;
        let b = lo + (hi - lo) * (i + 1) as f64 / nb as f64;
        let (x0, y0) = r.to_px(a, k as f64);
        let (x1, y1) = r.to_px(b, 0.0);
        let col = if b <= 0.0 { BLUE } else { RED };
        c.rect(x0 + 1.0, y0, (x1 - x0 - 2.0).max(1.0), y1 - y0, col);
    }
    let (x0, _) = r.to_px(0.0, 0.0);
    c.line(x0, r.y, x0, r.y + r.h as f32, 1.5, BLACK);
    draw_axes(
        &mut c,
        &r,
        "log_{10}(ratio): < 0 optimisation helped (blue), > 0 it hurt (red)",
        "disturbances",
        false,
    );
    let outside = outside_note(h);
    c.text(
        &format!(
            "worse with optimisation: {} of {} ({:.1} %); median ratio {}{outside}",
            h.worse,
            h.total,
            100.0 * h.worse as f64 / h.total.max(1) as f64,
            fmt_num(h.median)
        ),
        450.0,
        480.0,
        14.0,
        BLACK,
        HAlign::Center,
        VAlign::Middle,
    );
    c.text(
        &h.note,
        20.0,
        508.0,
        12.0,
        GREY,
        HAlign::Left,
        VAlign::Baseline,
    );
    c
}

/// The map of the median log10 ratio over force direction (x) and position of A_F along the arm (y).
pub fn ratio_map(m: &RatioMapFigure) -> anyhow::Result<Canvas> {
    let field = Field {
        values: m.values.clone(),
        ni: m.ni,
        nj: m.nj,
        x: m.x,
        y: m.y,
    };
    let lim = field
        .finite_range()
        .map_or(1.0, |(a, b)| a.abs().max(b.abs()).max(1e-3));
    let style = HeatStyle {
        cmap: Colormap::Cividis,
        vmin: -lim,
        vmax: lim,
        scale: Scale::Linear,
        levels: if m.contour { vec![0.0] } else { vec![] },
    };
    let mut c = Canvas::new(760, 600);
    c.text(
        &format!(
            "median log_{{10}}(max ‖e‖ with / without), {}",
            m.inverse_label
        ),
        380.0,
        24.0,
        17.0,
        BLACK,
        HAlign::Center,
        VAlign::Middle,
    );
    let r = PlotRect {
        x: 90.0,
        y: 66.0,
        w: 480,
        h: 440,
        x_range: field.x_extent(),
        y_range: field.y_extent(),
    };
    let img = render_cpu(&field, &style, r.w, r.h);
    c.blit(r.x as u32, r.y as u32, r.w, r.h, &img);
    for &at in &m.joints {
        let (_, py) = r.to_px(0.0, at);
        c.line(r.x, py, r.x + r.w as f32, py, 1.0, LIGHT_GREY);
    }
    draw_axes(&mut c, &r, &m.x_label, &m.y_label, false);
    draw_colorbar(
        &mut c,
        600.0,
        66.0,
        20,
        440,
        &HeatStyle {
            levels: vec![],
            ..style
        },
        &Renderer::Cpu,
        "log_{10} ratio",
    )?;
    c.text(
        if m.contour {
            "white contour: ratio 1; below 0 optimisation helped; grey hatch: no samples"
        } else {
            "a cell: the median over its link's pushes in a 15° band; below 0 optimisation helped; grey hatch: no samples"
        },
        20.0,
        588.0,
        12.0,
        GREY,
        HAlign::Left,
        VAlign::Baseline,
    );
    Ok(c)
}
