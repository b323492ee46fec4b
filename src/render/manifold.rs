//! Figures of a spatial arm's manifold sweep, from plain data: the min-projection of a measure onto two free
//! joints (a heatmap: hatched where no sample is in 𝒜, the ≤ 1.2·min contour, × at the minimum), the measure
//! against the one free joint of a one-dimensional manifold (the least value over the seeds per grid value, a
//! line through dots, grey where no sample is in 𝒜, the 1.2·min level, × at the minimum), and the arm at the minimum in two orthographic
//! views (x–z from the side, x–y from above) with the force point, the force arrow and the target.

use nalgebra::Vector2;

use super::canvas::{Canvas, HAlign, VAlign, BLACK, BLUE, GREY, LIGHT_GREY, RED};
use super::colormap::Colormap;
use super::figures::default_style;
use super::heatmap::{
    draw_axes, draw_colorbar, draw_heatmap_marked, fmt_num, Field, PlotRect, Renderer, Scale,
};
use super::plots::{draw_spatial_arm, SpatialPose, View};

/// The content of a min-projection figure.
pub struct Projection {
    pub title: String,
    /// A second line under the title (what the projection takes the least over).
    pub subtitle: String,
    /// Row-major \[count_a\]\[count_b\] (the first free joint along x), NaN where no sample is in 𝒜.
    pub field: Field,
    pub xlabel: String,
    pub ylabel: String,
    /// The minimum's (a, b).
    pub marker: (f64, f64),
    pub colorbar_label: String,
    pub note: String,
}

const PLOT: u32 = 440;

/// The min-projection heatmap; `None` where the field has no finite value.
pub fn projection_figure(p: &Projection, renderer: &Renderer) -> anyhow::Result<Option<Canvas>> {
    let Some(style) = default_style(&p.field, Colormap::Viridis, Scale::Linear) else {
        return Ok(None);
    };
    let mut c = Canvas::new(700, 600);
    c.text(
        &p.title,
        350.0,
        20.0,
        17.0,
        BLACK,
        HAlign::Center,
        VAlign::Middle,
    );
    c.text(
        &p.subtitle,
        350.0,
        44.0,
        12.0,
        GREY,
        HAlign::Center,
        VAlign::Middle,
    );
    let r = PlotRect {
        x: 100.0,
        y: 76.0,
        w: PLOT,
        h: PLOT,
        x_range: p.field.x_extent(),
        y_range: p.field.y_extent(),
    };
    let labels = (p.xlabel.as_str(), p.ylabel.as_str());
    draw_heatmap_marked(
        &mut c,
        &r,
        &p.field,
        &style,
        renderer,
        &[p.marker],
        labels,
        None,
    )?;
    draw_colorbar(
        &mut c,
        570.0,
        76.0,
        20,
        PLOT,
        &style,
        renderer,
        &p.colorbar_label,
    )?;
    c.footnote(&p.note);
    Ok(Some(c))
}

/// The content of a one-dimensional manifold's figure.
pub struct Profile {
    pub title: String,
    pub subtitle: String,
    /// The free joint's grid values.
    pub x: Vec<f64>,
    /// Per grid value, the least value over the seeds (NaN where none is in 𝒜).
    pub least: Vec<f64>,
    /// The points drawn as dots: (free joint value, measure).
    pub samples: Vec<(f64, f64)>,
    pub xlabel: String,
    pub ylabel: String,
    pub marker: (f64, f64),
    pub note: String,
}

/// The runs of consecutive finite values of `y`, as index ranges.
fn finite_runs(y: &[f64]) -> Vec<std::ops::Range<usize>> {
    let mut runs = Vec::new();
    let mut start = None;
    for (i, v) in y.iter().enumerate() {
        match (v.is_finite(), start) {
            (true, None) => start = Some(i),
            (false, Some(s)) => {
                runs.push(s..i);
                start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = start {
        runs.push(s..y.len());
    }
    runs
}

/// Grey bands where no seed of a grid value is in 𝒜.
fn grey_bands(c: &mut Canvas, r: &PlotRect, p: &Profile) {
    let (x0, x1) = (p.x[0], *p.x.last().unwrap());
    let half = if p.x.len() > 1 {
        (x1 - x0) / (p.x.len() - 1) as f64 / 2.0
    } else {
        0.5
    };
    for (i, v) in p.least.iter().enumerate() {
        if !v.is_finite() {
            let (a, _) = r.to_px(p.x[i] - half, r.y_range.1);
            let (b, _) = r.to_px(p.x[i] + half, r.y_range.1);
            c.rect(a, r.y, (b - a).max(1.0), r.h as f32, LIGHT_GREY);
        }
    }
}

/// The measure against the free joint; `None` where no sample is in 𝒜.
pub fn profile_figure(p: &Profile) -> Option<Canvas> {
    let (lo, hi) = p
        .samples
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), s| {
            (a.min(s.1), b.max(s.1))
        });
    if !lo.is_finite() || p.x.is_empty() {
        return None;
    }
    let pad = ((hi - lo) * 0.06).max(lo.abs() * 1e-3).max(1e-9);
    let (x0, x1) = (p.x[0], *p.x.last().unwrap());
    let r = PlotRect {
        x: 100.0,
        y: 66.0,
        w: 760,
        h: 420,
        x_range: (x0, if x1 > x0 { x1 } else { x0 + 1.0 }),
        y_range: (lo - pad, hi + pad),
    };
    let mut c = Canvas::new(920, 600);
    c.text(
        &p.title,
        460.0,
        20.0,
        17.0,
        BLACK,
        HAlign::Center,
        VAlign::Middle,
    );
    c.text(
        &p.subtitle,
        460.0,
        44.0,
        12.0,
        GREY,
        HAlign::Center,
        VAlign::Middle,
    );
    grey_bands(&mut c, &r, p);
    for &(a, b) in &p.samples {
        let (px, py) = r.to_px(a, b);
        c.circle(px, py, 1.6, Some(GREY), None);
    }
    for run in finite_runs(&p.least) {
        let pts: Vec<(f32, f32)> = run.map(|i| r.to_px(p.x[i], p.least[i])).collect();
        c.polyline(&pts, 2.0, BLUE, false);
    }
    let level = 1.2 * p.marker.1;
    if level < r.y_range.1 {
        let (_, py) = r.to_px(x0, level);
        c.line(r.x, py, r.x + r.w as f32, py, 1.2, RED);
        let label = format!("1.2·min = {}", fmt_num(level));
        c.text(
            &label,
            r.x + r.w as f32 - 6.0,
            py - 4.0,
            13.0,
            RED,
            HAlign::Right,
            VAlign::Baseline,
        );
    }
    let (mx, my) = r.to_px(p.marker.0, p.marker.1);
    c.cross(mx, my, 7.0, [255, 255, 255], BLACK);
    draw_axes(&mut c, &r, &p.xlabel, &p.ylabel, false);
    c.footnote(&p.note);
    Some(c)
}

/// The arm at the minimum in two orthographic views, x–z (side) and x–y (top), on one scale each.
pub fn arm_figure(title: &str, pose: &SpatialPose, caption: &str, note: &str) -> Canvas {
    let mut c = Canvas::new(1000, 560);
    c.text(
        title,
        500.0,
        24.0,
        17.0,
        BLACK,
        HAlign::Center,
        VAlign::Middle,
    );
    let views = [((0, 2), "x–z (side)"), ((0, 1), "x–y (top)")];
    for (i, (axes, name)) in views.iter().enumerate() {
        let x0 = 20.0 + 490.0 * i as f32;
        let pts: Vec<Vector2<f64>> = pose.extent(*axes);
        let v = View::fit(x0, 70.0, 470.0, 400.0, &pts);
        draw_spatial_arm(&mut c, &v, pose, *axes, BLUE);
        c.text(
            name,
            x0 + 235.0,
            62.0,
            13.0,
            GREY,
            HAlign::Center,
            VAlign::Baseline,
        );
    }
    c.text(
        caption,
        500.0,
        500.0,
        14.0,
        BLACK,
        HAlign::Center,
        VAlign::Middle,
    );
    c.footnote(note);
    c
}
