//! The colour rule of a heatmap: a field, its colour scale and the colour of every pixel — the CPU twin of
//! `shaders/heatmap.wgsl` (which the GPU path runs as a fragment shader). A leaf: both the GPU kernel
//! ([`crate::gpu::heatmap`]) and the framing around a plot ([`crate::render::heatmap`]) depend on it.
//!
//! **Pixel rule.** A plot of W×H pixels shows a field of ni×nj cells (axis 0, q1, to the right; axis 1, q2, up).
//! Pixel (px, py) has u = (px + ½)/W and v = 1 − (py + ½)/H and shows cell (⌊u·ni⌋, ⌊v·nj⌋):
//! - NaN (outside 𝒜): a hatch of two greys, [`MASK_LIGHT`] and [`MASK_DARK`] (every 6th diagonal), which are in no
//!   colormap;
//! - otherwise the colormap at t = (v − vmin)/(vmax − vmin) (or the same in ln v for the log scale), table index
//!   round(255·t) clamped; +∞ shows as the top colour;
//! - contour: the field interpolated bilinearly between cell centres, g(px, py), is compared with every level L;
//!   a pixel whose g − L changes sign towards its right or lower neighbour is drawn in [`CONTOUR`].

use super::colormap::Colormap;
use super::Rgb;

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
