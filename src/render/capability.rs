//! The slices of a workspace capability map (`forcesweep capability`): one plane of voxels, each coloured by the
//! least value of a measure reachable there (the sweep heatmaps' colour rule, [`crate::colour::heat`], drawn by
//! the CPU twin so that the pictures do not depend on the device), voxels without a sample hatched, axes in
//! metres, a colorbar, a × at the slice's least value, a ring at the base, and a caption.

use super::canvas::{Canvas, HAlign, VAlign, BLACK, GREY, WHITE};
use super::colormap::Colormap;
use super::figures::default_style;
use super::heatmap::{draw_axes, draw_colorbar, render_cpu, Field, PlotRect, Renderer, Scale};

/// One slice to draw: the field (axis 0 to the right, axis 1 up, the voxel centres as its sample coordinates),
/// its axis labels, title, colorbar label, the base's position in the plane (if it lies in the picture) and
/// the caption's lines.
pub struct Slice {
    pub field: Field,
    pub labels: (String, String),
    pub title: String,
    pub colorbar: String,
    pub base: Option<(f64, f64)>,
    pub caption: Vec<String>,
}

/// Longest side of the plot area (px).
const PLOT: f64 = 640.0;

/// The slice as a figure: plot area scaled to keep voxels square, colorbar to its right, caption below.
pub fn draw_slice(s: &Slice) -> anyhow::Result<Canvas> {
    let f = &s.field;
    let (x0, x1) = f.x_extent();
    let (y0, y1) = f.y_extent();
    let scale = PLOT / (x1 - x0).max(y1 - y0);
    let (w, h) = (
        ((x1 - x0) * scale).round().max(1.0) as u32,
        ((y1 - y0) * scale).round().max(1.0) as u32,
    );
    let (left, top) = (96.0f32, 52.0f32);
    let width = left as u32 + w + 150;
    let lines = wrap(&s.caption, width as f32 - 32.0);
    let height = top as u32 + h + 70 + 18 * lines.len() as u32;
    let mut c = Canvas::titled(width, height, &s.title);
    let r = PlotRect {
        x: left,
        y: top,
        w,
        h,
        x_range: (x0, x1),
        y_range: (y0, y1),
    };
    let style = default_style(f, Colormap::Viridis, Scale::Linear).map(|mut st| {
        st.levels.clear();
        st
    });
    let plain = style.clone().unwrap_or(super::heatmap::HeatStyle {
        cmap: Colormap::Viridis,
        vmin: 0.0,
        vmax: 1.0,
        scale: Scale::Linear,
        levels: Vec::new(),
    });
    c.blit(left as u32, top as u32, w, h, &render_cpu(f, &plain, w, h));
    draw_axes(&mut c, &r, &s.labels.0, &s.labels.1, false);
    if let Some(st) = &style {
        let bar_x = left + w as f32 + 20.0;
        draw_colorbar(&mut c, bar_x, top, 22, h, st, &Renderer::Cpu, &s.colorbar)?;
    }
    if let Some((a, b)) = least(f) {
        let (px, py) = r.to_px(a, b);
        c.cross(px, py, 7.0, WHITE, BLACK);
    }
    if let Some((a, b)) = s.base {
        let (px, py) = r.to_px(a, b);
        c.circle(px, py, 6.0, None, Some((3.0, WHITE)));
        c.circle(px, py, 6.0, None, Some((1.5, BLACK)));
    }
    let mut y = top + h as f32 + 62.0;
    for line in &lines {
        c.text(line, 16.0, y, 13.0, GREY, HAlign::Left, VAlign::Baseline);
        y += 18.0;
    }
    Ok(c)
}

/// The caption's lines broken at spaces to fit `width` px at the caption's size.
fn wrap(lines: &[String], width: f32) -> Vec<String> {
    let m = Canvas::new(1, 1);
    let mut out = Vec::new();
    for line in lines {
        let mut cur = String::new();
        for word in line.split(' ') {
            let next = if cur.is_empty() {
                word.to_string()
            } else {
                format!("{cur} {word}")
            };
            if !cur.is_empty() && m.text_width(&next, 13.0) > width {
                out.push(std::mem::replace(&mut cur, word.to_string()));
            } else {
                cur = next;
            }
        }
        out.push(cur);
    }
    out
}

/// The coordinates of the least finite value of a field (ties: the first in C order).
fn least(f: &Field) -> Option<(f64, f64)> {
    let mut best: Option<(f32, usize)> = None;
    for (k, &v) in f.values.iter().enumerate() {
        if v.is_finite() && best.is_none_or(|(b, _)| v < b) {
            best = Some((v, k));
        }
    }
    let (_, k) = best?;
    let (i, j) = (k / f.nj, k % f.nj);
    let at = |(lo, hi): (f64, f64), n: usize, i: usize| {
        if n > 1 {
            lo + (hi - lo) * i as f64 / (n - 1) as f64
        } else {
            lo
        }
    };
    Some((at(f.x, f.ni, i), at(f.y, f.nj, j)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::colour::heat::{MASK_DARK, MASK_LIGHT};

    /// An empty voxel is hatched and a filled one takes the colormap's end colours; the picture keeps voxels
    /// square.
    #[test]
    fn empty_voxels_are_hatched_and_filled_ones_coloured() {
        // 4 × 2 voxels of 0.5 m: the left column empty, the others 1, 2, 3 (row-major over i, j)
        let values = vec![f32::NAN, f32::NAN, 1.0, 1.0, 2.0, 2.0, 3.0, 3.0];
        let s = Slice {
            field: Field {
                values,
                ni: 4,
                nj: 2,
                x: (0.25, 1.75),
                y: (0.25, 0.75),
            },
            labels: ("x (m)".into(), "y (m)".into()),
            title: "t".into(),
            colorbar: "s".into(),
            base: None,
            caption: vec!["one line".into()],
        };
        let c = draw_slice(&s).unwrap();
        // the plot area is 640 × 320 at (96, 52): the first voxel column spans x 96…256
        let mut greys = 0;
        for y in 60..360 {
            for x in 100..250 {
                let p = c.pixel(x, y);
                assert!(p == MASK_LIGHT || p == MASK_DARK, "({x}, {y}) is {p:?}");
                greys += (p == MASK_DARK) as u32;
            }
        }
        assert!(greys > 0, "the hatch has both greys");
        let table = Colormap::Viridis.table();
        assert_eq!(
            c.pixel(300, 200),
            table[0],
            "the least voxel takes the bottom colour"
        );
        assert_eq!(
            c.pixel(650, 200),
            table[255],
            "the top voxel the top colour"
        );
    }
}
