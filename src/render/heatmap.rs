//! Heatmaps of sweep fields: the per-pixel colour rule (the CPU twin of `shaders/heatmap.wgsl`, which the GPU
//! path runs as a fragment shader), and the framing around it — axes with ticks in radians, labels, title,
//! colorbar and × markers at the minima.
//!
//! **Pixel rule.** A plot of W×H pixels shows a field of ni×nj cells (axis 0, q1, to the right; axis 1, q2, up).
//! Pixel (px, py) has u = (px + ½)/W and v = 1 − (py + ½)/H and shows cell (⌊u·ni⌋, ⌊v·nj⌋):
//! - NaN (outside 𝒜): a hatch of two greys, [`MASK_LIGHT`] and [`MASK_DARK`] (every 6th diagonal), which are in no
//!   colormap;
//! - otherwise the colormap at t = (v − vmin)/(vmax − vmin) (or the same in ln v for the log scale), table index
//!   round(255·t) clamped; +∞ shows as the top colour;
//! - contour: the field interpolated bilinearly between cell centres, g(px, py), is compared with every level L;
//!   a pixel whose g − L changes sign towards its right or lower neighbour is drawn in [`CONTOUR`].

use super::canvas::{Canvas, HAlign, Rgb, VAlign, BLACK, GREY, WHITE};
use super::colormap::Colormap;

pub const MASK_LIGHT: Rgb = [214, 214, 214];
pub const MASK_DARK: Rgb = [158, 158, 158];
pub const CONTOUR: Rgb = [255, 255, 255];
/// Most contour levels a heatmap draws.
pub const MAX_LEVELS: usize = 8;

/// A 2-D field, C order (`values[i * nj + j]`, i along q1), with the coordinates of its first and last samples.
#[derive(Debug, Clone)]
pub struct Field {
    pub values: Vec<f32>,
    pub ni: usize,
    pub nj: usize,
    /// q1 of the first and last sample (numpy linspace endpoints).
    pub x: (f64, f64),
    /// q2 of the first and last sample.
    pub y: (f64, f64),
}

impl Field {
    pub fn at(&self, i: usize, j: usize) -> f32 {
        self.values[i * self.nj + j]
    }

    /// The plotted extent along q1: the samples are cell centres, so it reaches half a step beyond them.
    pub fn x_extent(&self) -> (f64, f64) {
        extent(self.x, self.ni)
    }

    pub fn y_extent(&self) -> (f64, f64) {
        extent(self.y, self.nj)
    }

    /// Nearest-sample reduction to at most `max` cells per axis (keeps huge sweeps renderable).
    pub fn thinned(&self, max: usize) -> Field {
        if self.ni <= max && self.nj <= max {
            return self.clone();
        }
        let (ni, nj) = (self.ni.min(max), self.nj.min(max));
        let pick = |k: usize, n: usize, m: usize| ((k as f64 + 0.5) * n as f64 / m as f64) as usize;
        let mut values = Vec::with_capacity(ni * nj);
        for i in 0..ni {
            for j in 0..nj {
                values.push(self.at(pick(i, self.ni, ni), pick(j, self.nj, nj)));
            }
        }
        let (x0, x1) = self.x_extent();
        let (y0, y1) = self.y_extent();
        let (sx, sy) = ((x1 - x0) / ni as f64, (y1 - y0) / nj as f64);
        Field {
            values,
            ni,
            nj,
            x: (x0 + sx / 2.0, x1 - sx / 2.0),
            y: (y0 + sy / 2.0, y1 - sy / 2.0),
        }
    }

    /// Smallest and largest finite values.
    pub fn finite_range(&self) -> Option<(f32, f32)> {
        let mut it = self.values.iter().copied().filter(|v| v.is_finite());
        let first = it.next()?;
        Some(it.fold((first, first), |(a, b), v| (a.min(v), b.max(v))))
    }
}

fn extent((lo, hi): (f64, f64), n: usize) -> (f64, f64) {
    let step = if n > 1 {
        (hi - lo) / (n - 1) as f64
    } else {
        1.0
    };
    (lo - step / 2.0, hi + step / 2.0)
}

/// Linear or logarithmic colour scale.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Scale {
    Linear,
    Log,
}

/// How values become colours.
#[derive(Debug, Clone, PartialEq)]
pub struct HeatStyle {
    pub cmap: Colormap,
    pub vmin: f32,
    pub vmax: f32,
    pub scale: Scale,
    /// Contour levels (at most [`MAX_LEVELS`]).
    pub levels: Vec<f32>,
}

impl HeatStyle {
    /// Position of `v` on the scale, in [0, 1] for values inside [vmin, vmax].
    pub fn normalize(&self, v: f32) -> f32 {
        match self.scale {
            Scale::Linear => (v - self.vmin) / (self.vmax - self.vmin),
            Scale::Log => {
                if v <= 0.0 {
                    0.0
                } else {
                    (v.ln() - self.vmin.ln()) / (self.vmax.ln() - self.vmin.ln())
                }
            }
        }
    }

    /// The colour of a finite or infinite value (NaN is the mask's business).
    pub fn color(&self, v: f32) -> Rgb {
        if v == f32::INFINITY {
            return self.cmap.table()[255];
        }
        self.cmap.color(self.normalize(v))
    }
}

/// Bilinear interpolation between cell centres at plot coordinates (u, v) ∈ [0, 1]²; NaN if any of the four
/// cells is NaN.
pub fn bilinear(f: &Field, u: f32, v: f32) -> f32 {
    let coord = |t: f32, n: usize| -> (usize, usize, f32) {
        if n == 1 {
            return (0, 0, 0.0);
        }
        let x = (t * n as f32 - 0.5).clamp(0.0, (n - 1) as f32);
        let i0 = (x.floor() as usize).min(n - 2);
        (i0, i0 + 1, x - i0 as f32)
    };
    let (i0, i1, a) = coord(u, f.ni);
    let (j0, j1, b) = coord(v, f.nj);
    let (v00, v10, v01, v11) = (f.at(i0, j0), f.at(i1, j0), f.at(i0, j1), f.at(i1, j1));
    (v00 * (1.0 - a) + v10 * a) * (1.0 - b) + (v01 * (1.0 - a) + v11 * a) * b
}

/// The colour of pixel (px, py) of a W×H plot (the rule in the module docs; `heatmap.wgsl` is its GPU twin).
pub fn pixel(f: &Field, st: &HeatStyle, w: u32, h: u32, px: u32, py: u32) -> Rgb {
    let uv = |px: u32, py: u32| {
        (
            (px as f32 + 0.5) / w as f32,
            1.0 - (py as f32 + 0.5) / h as f32,
        )
    };
    let (u, v) = uv(px, py);
    let i = ((u * f.ni as f32) as usize).min(f.ni - 1);
    let j = ((v * f.nj as f32) as usize).min(f.nj - 1);
    let val = f.at(i, j);
    if val.is_nan() {
        return if (px + py).is_multiple_of(6) {
            MASK_DARK
        } else {
            MASK_LIGHT
        };
    }
    if !st.levels.is_empty() {
        let g = bilinear(f, u, v);
        let mut nb = Vec::with_capacity(2);
        if px + 1 < w {
            let (u1, v1) = uv(px + 1, py);
            nb.push(bilinear(f, u1, v1));
        }
        if py + 1 < h {
            let (u1, v1) = uv(px, py + 1);
            nb.push(bilinear(f, u1, v1));
        }
        for &l in st.levels.iter().take(MAX_LEVELS) {
            if nb
                .iter()
                .any(|&n| !g.is_nan() && !n.is_nan() && ((g - l) > 0.0) != ((n - l) > 0.0))
            {
                return CONTOUR;
            }
        }
    }
    st.color(val)
}

/// The whole plot as RGBA8, row-major from the top (the CPU twin of the GPU heatmap kernel).
pub fn render_cpu(f: &Field, st: &HeatStyle, w: u32, h: u32) -> Vec<u8> {
    let mut out = Vec::with_capacity((w * h * 4) as usize);
    for py in 0..h {
        for px in 0..w {
            let c = pixel(f, st, w, h, px, py);
            out.extend_from_slice(&[c[0], c[1], c[2], 255]);
        }
    }
    out
}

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
    let bar = Field {
        values,
        ni: 1,
        nj: n,
        x: (0.0, 1.0),
        y: (0.0, 1.0),
    };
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
    let ticks: Vec<f64> = match st.scale {
        Scale::Linear => nice_ticks(st.vmin as f64, st.vmax as f64, 6),
        Scale::Log => {
            let (a, b) = (
                (st.vmin as f64).log10().ceil() as i32,
                (st.vmax as f64).log10().floor() as i32,
            );
            (a..=b).map(|e| 10f64.powi(e)).collect()
        }
    };
    for v in ticks {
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
