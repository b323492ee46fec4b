//! Heatmaps of sweep fields: the framing around the colour rule of [`crate::colour::heat`] — who draws the plot
//! area (the GPU kernel or the CPU twin), axes with ticks in radians, labels, title, colorbar and × markers at
//! the minima.

use super::canvas::{Canvas, HAlign, VAlign, BLACK, GREY, WHITE};
pub use crate::colour::heat::{
    bilinear, pixel, render_cpu, Field, HeatStyle, Scale, CONTOUR, MASK_DARK, MASK_LIGHT,
    MAX_LEVELS,
};
pub use crate::colour::Rgb;

/// Who draws the plot area: the GPU kernel or the CPU twin.
pub enum Renderer<'g> {
    Gpu(&'g crate::gpu::heatmap::HeatmapKernel<'g>),
    Cpu,
}

impl Renderer<'_> {
    pub fn render(&self, f: &Field, st: &HeatStyle, w: u32, h: u32) -> anyhow::Result<Vec<u8>> {
        match self {
            Renderer::Gpu(k) => k.render(f, st, w, h),
            Renderer::Cpu => Ok(render_cpu(f, st, w, h)),
        }
    }

    pub fn name(&self) -> &'static str {
        match self {
            Renderer::Gpu(_) => "gpu",
            Renderer::Cpu => "cpu",
        }
    }
}

/// Tick positions and labels over [lo, hi] in radians: multiples of π/2 (or π/4, or plain numbers for narrow
/// ranges).
pub fn radian_ticks(lo: f64, hi: f64) -> Vec<(f64, String)> {
    use std::f64::consts::PI;
    let span = hi - lo;
    let (step, denom) = if span >= 2.5 * PI {
        (PI / 2.0, 2)
    } else if span >= PI {
        (PI / 4.0, 4)
    } else {
        return nice_ticks(lo, hi, 5)
            .into_iter()
            .map(|v| (v, fmt_num(v)))
            .collect();
    };
    let k0 = (lo / step).ceil() as i64;
    let k1 = (hi / step).floor() as i64;
    (k0..=k1)
        .map(|k| {
            let v = k as f64 * step;
            (v, pi_label(k, denom))
        })
        .collect()
}

fn pi_label(k: i64, denom: i64) -> String {
    if k == 0 {
        return "0".into();
    }
    let g = gcd(k.unsigned_abs(), denom as u64) as i64;
    let (num, den) = (k / g, denom / g);
    let sign = if num < 0 { "−" } else { "" };
    let n = num.abs();
    let head = if n == 1 {
        "π".to_string()
    } else {
        format!("{n}π")
    };
    if den == 1 {
        format!("{sign}{head}")
    } else {
        format!("{sign}{head}/{den}")
    }
}

fn gcd(a: u64, b: u64) -> u64 {
    if b == 0 {
        a
    } else {
        gcd(b, a % b)
    }
}

/// About `count` round tick values in [lo, hi].
pub fn nice_ticks(lo: f64, hi: f64, count: usize) -> Vec<f64> {
    if hi.is_nan() || hi <= lo {
        return vec![lo];
    }
    let raw = (hi - lo) / count.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    let k0 = (lo / step).ceil() as i64;
    let k1 = (hi / step).floor() as i64;
    (k0..=k1).map(|k| k as f64 * step).collect()
}

/// A compact number label (uses "−" for minus).
pub fn fmt_num(v: f64) -> String {
    let a = v.abs();
    let s = if a == 0.0 {
        "0".to_string()
    } else if !(1e-3..1e4).contains(&a) {
        format!("{v:.1e}")
    } else {
        let digits = (3 - a.log10().floor() as i32).clamp(0, 4) as usize;
        let t = format!("{v:.digits$}");
        if t.contains('.') {
            t.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            t
        }
    };
    s.replace('-', "−")
}

/// Where a plot sits on the canvas, and the data range it shows.
#[derive(Debug, Clone, Copy)]
pub struct PlotRect {
    pub x: f32,
    pub y: f32,
    pub w: u32,
    pub h: u32,
    pub x_range: (f64, f64),
    pub y_range: (f64, f64),
}

impl PlotRect {
    /// Canvas position of data point (a, b).
    pub fn to_px(&self, a: f64, b: f64) -> (f32, f32) {
        let u = (a - self.x_range.0) / (self.x_range.1 - self.x_range.0);
        let v = (b - self.y_range.0) / (self.y_range.1 - self.y_range.0);
        (
            self.x + (u * self.w as f64) as f32,
            self.y + ((1.0 - v) * self.h as f64) as f32,
        )
    }
}

/// Axes: frame, ticks and tick labels (radians for joint angles, or plain numbers).
pub fn draw_axes(c: &mut Canvas, r: &PlotRect, xlabel: &str, ylabel: &str, radians: bool) {
    let (x1, y1) = (r.x + r.w as f32, r.y + r.h as f32);
    c.polyline(
        &[(r.x, r.y), (x1, r.y), (x1, y1), (r.x, y1)],
        1.2,
        BLACK,
        true,
    );
    let ticks = |lo: f64, hi: f64| -> Vec<(f64, String)> {
        if radians {
            radian_ticks(lo, hi)
        } else {
            nice_ticks(lo, hi, 5)
                .into_iter()
                .map(|v| (v, fmt_num(v)))
                .collect()
        }
    };
    for (v, label) in ticks(r.x_range.0, r.x_range.1) {
        let (px, _) = r.to_px(v, r.y_range.0);
        c.line(px, y1, px, y1 + 5.0, 1.2, BLACK);
        c.text(
            &label,
            px,
            y1 + 9.0,
            14.0,
            BLACK,
            HAlign::Center,
            VAlign::Top,
        );
    }
    for (v, label) in ticks(r.y_range.0, r.y_range.1) {
        let (_, py) = r.to_px(r.x_range.0, v);
        c.line(r.x - 5.0, py, r.x, py, 1.2, BLACK);
        c.text(
            &label,
            r.x - 8.0,
            py,
            14.0,
            BLACK,
            HAlign::Right,
            VAlign::Middle,
        );
    }
    c.text(
        xlabel,
        r.x + r.w as f32 / 2.0,
        y1 + 32.0,
        16.0,
        BLACK,
        HAlign::Center,
        VAlign::Top,
    );
    c.text_vertical(ylabel, r.x - 52.0, r.y + r.h as f32 / 2.0, 16.0, BLACK);
}

/// A heatmap panel: the field rendered into `r`, axes in radians, and × markers at data points.
pub fn draw_heatmap(
    c: &mut Canvas,
    r: &PlotRect,
    f: &Field,
    st: &HeatStyle,
    renderer: &Renderer,
    markers: &[(f64, f64)],
    labels: (&str, &str),
) -> anyhow::Result<()> {
    let img = renderer.render(f, st, r.w, r.h)?;
    c.blit(r.x as u32, r.y as u32, r.w, r.h, &img);
    draw_axes(c, r, labels.0, labels.1, true);
    for &(a, b) in markers {
        let (px, py) = r.to_px(a, b);
        c.cross(px, py, 7.0, WHITE, BLACK);
    }
    Ok(())
}

/// A vertical colorbar in (x, y, w, h), drawn with the same renderer and colour rule as the heatmaps.
pub fn draw_colorbar(
    c: &mut Canvas,
    x: f32,
    y: f32,
    w: u32,
    h: u32,
    st: &HeatStyle,
    renderer: &Renderer,
    label: &str,
) -> anyhow::Result<()> {
    let bar = colorbar_field(st);
    let plain = HeatStyle {
        levels: Vec::new(),
        ..st.clone()
    };
    let img = renderer.render(&bar, &plain, w, h)?;
    c.blit(x as u32, y as u32, w, h, &img);
    c.polyline(
        &[
            (x, y),
            (x + w as f32, y),
            (x + w as f32, y + h as f32),
            (x, y + h as f32),
        ],
        1.0,
        BLACK,
        true,
    );
    for v in colorbar_ticks(st) {
        let t = st.normalize(v as f32) as f64;
        if !(0.0..=1.0).contains(&t) {
            continue;
        }
        let py = y + ((1.0 - t) * h as f64) as f32;
        c.line(x + w as f32, py, x + w as f32 + 5.0, py, 1.0, BLACK);
        c.text(
            &fmt_num(v),
            x + w as f32 + 8.0,
            py,
            13.0,
            BLACK,
            HAlign::Left,
            VAlign::Middle,
        );
    }
    c.text(
        label,
        x + w as f32 / 2.0,
        y - 10.0,
        14.0,
        GREY,
        HAlign::Center,
        VAlign::Baseline,
    );
    Ok(())
}

/// The colorbar's values: 256 samples from vmin to vmax on the style's scale, as a 1×256 field.
fn colorbar_field(st: &HeatStyle) -> Field {
    let n = 256;
    let values: Vec<f32> = (0..n)
        .map(|k| {
            let t = (k as f64 + 0.5) / n as f64;
            let v = match st.scale {
                Scale::Linear => st.vmin as f64 + t * (st.vmax as f64 - st.vmin as f64),
                Scale::Log => ((st.vmin as f64).ln()
                    + t * ((st.vmax as f64).ln() - (st.vmin as f64).ln()))
                .exp(),
            };
            v as f32
        })
        .collect();
    Field {
        values,
        ni: 1,
        nj: n,
        x: (0.0, 1.0),
        y: (0.0, 1.0),
    }
}

/// The colorbar's tick values: nice numbers on a linear scale, powers of ten on a log scale.
fn colorbar_ticks(st: &HeatStyle) -> Vec<f64> {
    match st.scale {
        Scale::Linear => nice_ticks(st.vmin as f64, st.vmax as f64, 6),
        Scale::Log => {
            let (a, b) = (
                (st.vmin as f64).log10().ceil() as i32,
                (st.vmax as f64).log10().floor() as i32,
            );
            (a..=b).map(|e| 10f64.powi(e)).collect()
        }
    }
}
