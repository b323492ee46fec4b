//! Figures of Monte Carlo studies (drawn with the CPU renderer, so a merged study's PNGs equal an unsplit one's):
//! the histogram of the improvement ratio and the map of its median over force direction × position along the
//! body.

use std::path::Path;

use super::canvas::{Canvas, HAlign, VAlign, BLACK, BLUE, GREY, LIGHT_GREY, RED};
use super::colormap::Colormap;
use super::heatmap::{
    draw_axes, draw_colorbar, fmt_num, render_cpu, Field, HeatStyle, PlotRect, Renderer, Scale,
};
use crate::montecarlo::{pairs, Row, Study, RATIO_BINS};

/// Writes `hist_ratio_{inverse}.png` and `map_ratio_{inverse}.png` for every inverse of the study.
pub fn figures(dir: &Path, study: &Study, rows: &[Row]) -> anyhow::Result<()> {
    for inv in &study.cfg.inverses {
        let name = match inv {
            crate::sim::InverseName::Pinv => "pinv",
            _ => "dyn",
        };
        let ps: Vec<_> = pairs(rows, name)
            .into_iter()
            .filter(|(a, b)| !a.diverged && !b.diverged)
            .collect();
        let ratio: Vec<(f64, &Row)> = ps.iter().map(|(a, b)| (b.max_e / a.max_e, *a)).collect();
        histogram(&ratio, name, study).save(&dir.join(format!("hist_ratio_{name}.png")))?;
        ratio_map(&ratio, name, study)?.save(&dir.join(format!("map_ratio_{name}.png")))?;
    }
    Ok(())
}

fn histogram(ratio: &[(f64, &Row)], name: &str, study: &Study) -> Canvas {
    let (lo, hi, nb) = RATIO_BINS;
    let mut counts = vec![0usize; nb];
    for (r, _) in ratio {
        let x = r.log10().clamp(lo, hi - 1e-12);
        counts[((x - lo) / (hi - lo) * nb as f64) as usize] += 1;
    }
    let mut c = Canvas::new(900, 520);
    c.text(
        &format!(
            "max ‖e‖ with optimisation / without, {} disturbances, {}",
            ratio.len(),
            if name == "dyn" { "J\\bar" } else { "J^{+}" }
        ),
        450.0,
        24.0,
        17.0,
        BLACK,
        HAlign::Center,
        VAlign::Middle,
    );
    let ymax = counts.iter().copied().max().unwrap_or(1).max(1) as f64 * 1.1;
    let r = PlotRect {
        x: 90.0,
        y: 60.0,
        w: 760,
        h: 360,
        x_range: (lo, hi),
        y_range: (0.0, ymax),
    };
    for (i, &k) in counts.iter().enumerate() {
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
    let worse = ratio.iter().filter(|(x, _)| *x > 1.0).count();
    c.text(
        &format!(
            "worse with optimisation: {} of {} ({:.1} %); median ratio {}",
            worse,
            ratio.len(),
            100.0 * worse as f64 / ratio.len().max(1) as f64,
            fmt_num(median(ratio.iter().map(|x| x.0).collect()))
        ),
        450.0,
        480.0,
        14.0,
        BLACK,
        HAlign::Center,
        VAlign::Middle,
    );
    c.text(
        &format!(
            "study: {} s, k_g = {} from {} s",
            study.cfg.duration, study.cfg.kg, study.cfg.kg_on
        ),
        20.0,
        508.0,
        12.0,
        GREY,
        HAlign::Left,
        VAlign::Baseline,
    );
    c
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Median log10 ratio in bins of force direction (x, 24 × 15°) and position of A_F along the arm (y, 16 bins).
fn ratio_map(ratio: &[(f64, &Row)], name: &str, study: &Study) -> anyhow::Result<Canvas> {
    let (ni, nj) = (24usize, 16usize);
    let reach = study.model.reach();
    let mut bins: Vec<Vec<f64>> = vec![Vec::new(); ni * nj];
    for (r, row) in ratio {
        let i = ((row.direction_deg.rem_euclid(360.0) / 360.0 * ni as f64) as usize).min(ni - 1);
        let j = ((row.arc(&study.model) / reach * nj as f64) as usize).min(nj - 1);
        bins[i * nj + j].push(r.log10());
    }
    let values: Vec<f32> = bins
        .into_iter()
        .map(|b| {
            if b.is_empty() {
                f32::NAN
            } else {
                median(b) as f32
            }
        })
        .collect();
    let field = Field {
        values,
        ni,
        nj,
        x: (7.5, 352.5),
        y: (reach / 32.0, reach - reach / 32.0),
    };
    let lim = field
        .finite_range()
        .map_or(1.0, |(a, b)| a.abs().max(b.abs()).max(1e-3));
    let style = HeatStyle {
        cmap: Colormap::Cividis,
        vmin: -lim,
        vmax: lim,
        scale: Scale::Linear,
        levels: vec![0.0],
    };
    let mut c = Canvas::new(760, 600);
    c.text(
        &format!(
            "median log_{{10}}(max ‖e‖ with / without), {}",
            if name == "dyn" { "J\\bar" } else { "J^{+}" }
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
    let mut acc = 0.0;
    for l in &study.model.links[..study.model.n() - 1] {
        acc += l.length;
        let (_, py) = r.to_px(0.0, acc);
        c.line(r.x, py, r.x + r.w as f32, py, 1.0, LIGHT_GREY);
    }
    draw_axes(
        &mut c,
        &r,
        "direction of F_{0} (degrees from +x)",
        "A_{F}: distance from the base along the arm (m)",
        false,
    );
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
        "white contour: ratio 1; below 0 optimisation helped; grey hatch: no samples",
        20.0,
        588.0,
        12.0,
        GREY,
        HAlign::Left,
        VAlign::Baseline,
    );
    Ok(c)
}
