//! Pixel checks of the pictures: they fail when the picture is wrong. The CPU twin of the heatmap shader is
//! checked everywhere; the GPU kernel is held against the twin.

use crate::common;

use forcesweep::model::Model;
use forcesweep::render::canvas::{Canvas, WHITE};
use forcesweep::render::colormap::Colormap;
use forcesweep::render::figures::{map_figure, MapPanel};
use forcesweep::render::heatmap::{
    bilinear, colorbar_ticks, draw_colorbar, draw_heatmap_marked, pixel, render_cpu, Field,
    HeatStyle, PlotRect, Renderer, Scale, CONTOUR, MASK_DARK, MASK_LIGHT,
};

const PI: f64 = std::f64::consts::PI;

/// A bowl with its minimum at cell (i0, j0) and NaN in a disc (the "outside 𝒜" region).
fn bowl(ni: usize, nj: usize, i0: usize, j0: usize) -> Field {
    let mut values = Vec::with_capacity(ni * nj);
    for i in 0..ni {
        for j in 0..nj {
            let (di, dj) = (i as f32 - i0 as f32, j as f32 - j0 as f32);
            let hole = ((i as f32 - 0.75 * ni as f32).powi(2)
                + (j as f32 - 0.25 * nj as f32).powi(2))
            .sqrt()
                < 0.15 * ni as f32;
            values.push(if hole {
                f32::NAN
            } else {
                1.0 + 0.01 * (di * di + 2.0 * dj * dj)
            });
        }
    }
    Field {
        values,
        ni,
        nj,
        x: (-PI, PI),
        y: (-PI, PI),
    }
}

fn style(f: &Field) -> HeatStyle {
    let (lo, hi) = f.finite_range().unwrap();
    HeatStyle {
        cmap: Colormap::Viridis,
        vmin: lo,
        vmax: hi,
        scale: Scale::Linear,
        levels: vec![1.2 * lo],
    }
}

fn cell_of(f: &Field, w: u32, h: u32, px: u32, py: u32) -> (usize, usize) {
    let u = (px as f32 + 0.5) / w as f32;
    let v = 1.0 - (py as f32 + 0.5) / h as f32;
    (
        ((u * f.ni as f32) as usize).min(f.ni - 1),
        ((v * f.nj as f32) as usize).min(f.nj - 1),
    )
}

fn mask_colours_are_outside_every_colormap_and_cover_exactly_the_nan_cells() {
    for cm in [Colormap::Viridis, Colormap::Magma, Colormap::Cividis] {
        for c in cm.table() {
            assert!(
                *c != MASK_LIGHT && *c != MASK_DARK && *c != CONTOUR,
                "{cm:?} contains a reserved colour {c:?}"
            );
        }
    }
    let f = bowl(40, 30, 12, 20);
    let st = HeatStyle {
        levels: Vec::new(),
        ..style(&f)
    };
    let (w, h) = (200, 150);
    let img = render_cpu(&f, &st, w, h);
    let mut masked = 0;
    for py in 0..h {
        for px in 0..w {
            let k = ((py * w + px) * 4) as usize;
            let c = [img[k], img[k + 1], img[k + 2]];
            let (i, j) = cell_of(&f, w, h, px, py);
            let is_mask = c == MASK_LIGHT || c == MASK_DARK;
            assert_eq!(
                is_mask,
                f.at(i, j).is_nan(),
                "pixel ({px}, {py}) of cell ({i}, {j}) has {c:?}"
            );
            masked += is_mask as usize;
        }
    }
    assert!(masked > 1000, "the hole is drawn ({masked} pixels)");
}

fn colorbar_runs_monotonically_through_the_colormap() {
    for scale in [Scale::Linear, Scale::Log] {
        let st = HeatStyle {
            cmap: Colormap::Viridis,
            vmin: 0.01,
            vmax: 10.0,
            scale,
            levels: vec![],
        };
        let mut c = Canvas::new(120, 320);
        draw_colorbar(&mut c, 20.0, 20.0, 20, 256, &st, &Renderer::Cpu, "s").unwrap();
        let table = Colormap::Viridis.table();
        let mut last = 0usize;
        let mut seen = Vec::new();
        for y in (22..274).rev() {
            let px = c.pixel(30, y);
            let idx = table
                .iter()
                .position(|t| *t == px)
                .unwrap_or_else(|| panic!("colorbar pixel {px:?} at y={y} is not in the colormap"));
            assert!(
                idx >= last,
                "{scale:?}: colour index falls from {last} to {idx} at y = {y}"
            );
            last = idx;
            seen.push(idx);
        }
        assert!(
            seen[0] <= 2 && *seen.last().unwrap() >= 253,
            "{scale:?}: spans the map ({} … {})",
            seen[0],
            last
        );
    }
}

fn contours_lie_where_the_field_crosses_the_level() {
    // f = i: the level 10.5 lies halfway between the centres of cells 10 and 11, at u = 11/ni
    let (ni, nj) = (32, 8);
    let f = Field {
        values: (0..ni * nj).map(|c| (c / nj) as f32).collect(),
        ni,
        nj,
        x: (0.0, 1.0),
        y: (0.0, 1.0),
    };
    let st = HeatStyle {
        cmap: Colormap::Viridis,
        vmin: 0.0,
        vmax: 31.0,
        scale: Scale::Linear,
        levels: vec![10.5],
    };
    let (w, h) = (320, 40);
    let expect_x = 11.0 / ni as f32 * w as f32;
    for py in 0..h {
        let mut row = Vec::new();
        for px in 0..w {
            if pixel(&f, &st, w, h, px, py) == CONTOUR {
                row.push(px);
                assert!(
                    (px as f32 + 0.5 - expect_x).abs() <= 1.0,
                    "contour pixel at x = {px}, expected {expect_x}"
                );
                let u = (px as f32 + 0.5) / w as f32;
                let g = bilinear(&f, u, 0.5);
                assert!((g - 10.5).abs() < 0.2, "field {g} at a contour pixel");
            }
        }
        assert_eq!(row.len(), 1, "row {py}: one crossing, got {row:?}");
    }
}

fn the_marker_sits_on_the_argmin_cell() {
    let f = bowl(60, 60, 17, 41);
    let (i0, j0) = (17usize, 41usize);
    let q = |k: usize, n: usize| -PI + k as f64 * 2.0 * PI / (n - 1) as f64;
    let marker = (q(i0, 60), q(j0, 60));
    let panel = MapPanel {
        title: "bowl".into(),
        style: style(&f),
        field: f.clone(),
        markers: vec![marker],
        colorbar_label: "v".into(),
        arm: None,
        region: false,
    };
    let c = map_figure(&Model::paper(), &panel, &Renderer::Cpu, "test").unwrap();
    // the plot sits at (90, 66) with 440 px a side (figures::map_figure)
    let r = PlotRect {
        x: 90.0,
        y: 66.0,
        w: 440,
        h: 440,
        x_range: f.x_extent(),
        y_range: f.y_extent(),
    };
    let (mx, my) = r.to_px(marker.0, marker.1);
    let (px, py) = ((mx - r.x) as u32, (my - r.y) as u32);
    assert_eq!(
        cell_of(&f, 440, 440, px, py),
        (i0, j0),
        "marker pixel maps to the argmin cell"
    );
    assert_eq!(c.pixel(mx as u32, my as u32), WHITE, "the × is drawn there");
    // away from the marker, the same pixel shows the colormap
    assert_ne!(c.pixel(mx as u32 + 30, my as u32), WHITE);
}

fn mean_abs_diff(a: &[u8], b: &[u8]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (*x as f64 - *y as f64).abs())
        .sum::<f64>()
        / a.len() as f64
}

fn reference_image_matches() {
    let f = bowl(48, 48, 30, 14);
    let panel = MapPanel {
        title: "reference: ψ_{F}, J\\bar, q_{1}, −π…π".into(),
        style: style(&f),
        field: f,
        markers: vec![(0.8, -1.3)],
        colorbar_label: "ψ".into(),
        region: false,
        arm: Some((
            vec![2.2, -1.2, 1.77, -2.58],
            Default::default(),
            "arm at q0".into(),
        )),
    };
    let c = map_figure(&Model::paper(), &panel, &Renderer::Cpu, "reference image").unwrap();
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let reference = root.join("tests/reference/map_figure.png");
    if std::env::var("FORCESWEEP_BLESS").as_deref() == Ok("1") {
        c.save(&reference).unwrap();
        return;
    }
    let got = c.pm.data().to_vec();
    let want = image::open(&reference)
        .unwrap_or_else(|e| {
            panic!(
                "{}: {e} (regenerate with FORCESWEEP_BLESS=1)",
                reference.display()
            )
        })
        .to_rgba8();
    assert_eq!((want.width(), want.height()), (c.width(), c.height()));
    let d = mean_abs_diff(&got, want.as_raw());
    if d > 0.5 {
        let dir = root.join("tests/failures");
        std::fs::create_dir_all(&dir).unwrap();
        c.save(&dir.join("map_figure.actual.png")).unwrap();
        std::fs::copy(&reference, dir.join("map_figure.expected.png")).unwrap();
        panic!("mean difference {d:.3} > 0.5 per channel; the pair is in tests/failures/");
    }
}

fn log_colorbars_get_at_least_three_ticks_inside_their_range() {
    for (lo, hi) in [
        (0.753f32, 0.776f32),
        (0.0143, 0.3216),
        (0.02, 0.3),
        (1e-3, 10.0),
        (0.5, 4.0),
    ] {
        let st = HeatStyle {
            cmap: Colormap::Viridis,
            vmin: lo,
            vmax: hi,
            scale: Scale::Log,
            levels: Vec::new(),
        };
        let t = colorbar_ticks(&st);
        assert!(t.len() >= 3, "[{lo}, {hi}]: ticks {t:?}");
        assert!(
            t.windows(2).all(|w| w[0] < w[1]),
            "[{lo}, {hi}]: {t:?} not increasing"
        );
        for v in &t {
            let x = st.normalize(*v as f32);
            assert!(
                (-1e-4..=1.0001).contains(&x),
                "[{lo}, {hi}]: tick {v} outside the bar ({x})"
            );
        }
    }
}

fn the_painted_region_shows_every_cell_below_the_level_inside_the_ring() {
    // a bowl whose region ≤ 1.05 × min is a handful of cells around the minimum (as Fig. 7's J̄ panel)
    let f = bowl(300, 300, 140, 170);
    let level = 1.05f32;
    let inside: Vec<(usize, usize)> = (0..f.ni)
        .flat_map(|i| (0..f.nj).map(move |j| (i, j)))
        .filter(|&(i, j)| f.at(i, j) <= level)
        .collect();
    assert!(
        inside.len() >= 3 && inside.len() <= 20,
        "{} cells",
        inside.len()
    );
    let st = HeatStyle {
        levels: vec![level],
        ..style(&f)
    };
    let r = PlotRect {
        x: 60.0,
        y: 40.0,
        w: 220,
        h: 220,
        x_range: f.x_extent(),
        y_range: f.y_extent(),
    };
    let mut c = Canvas::new(320, 300);
    let step = 2.0 * PI / 299.0;
    let marker = (-PI + 140.0 * step, -PI + 170.0 * step);
    draw_heatmap_marked(
        &mut c,
        &r,
        &f,
        &st,
        &Renderer::Cpu,
        &[marker],
        ("a", "b"),
        Some(level),
    )
    .unwrap();
    let (mx, my) = r.to_px(marker.0, marker.1);
    // every region cell's centre pixel is white, and lies inside the ring (radius 9, 4 px wide), uncovered
    for (i, j) in inside {
        let px = ((i as f32 + 0.5) / f.ni as f32 * r.w as f32).floor();
        let py = ((1.0 - (j as f32 + 0.5) / f.nj as f32) * r.h as f32).floor();
        let (x, y) = (r.x + px, r.y + py);
        assert!(
            ((x - mx).powi(2) + (y - my).powi(2)).sqrt() < 6.5,
            "cell ({i}, {j}) outside the ring"
        );
        assert_eq!(
            c.pixel(x as u32, y as u32),
            WHITE,
            "cell ({i}, {j}) at ({x}, {y})"
        );
    }
    // the ring itself is drawn: a pixel on its radius is white or black, not a colormap colour
    let ring = c.pixel((mx + 9.0) as u32, my as u32);
    assert!(
        ring == WHITE || ring == [0, 0, 0] || ring[0] == ring[1] && ring[1] == ring[2],
        "{ring:?}"
    );
}

fn gpu_heatmap_matches_the_cpu_twin() {
    let Some(gpu) = common::gpu() else { return };
    let k = forcesweep::gpu::heatmap::HeatmapKernel::new(&gpu).unwrap();
    for scale in [Scale::Linear, Scale::Log] {
        let f = bowl(70, 50, 20, 33);
        let st = HeatStyle { scale, ..style(&f) };
        let (w, h) = (333, 257);
        let a = k.render(&f, &st, w, h).unwrap();
        let b = render_cpu(&f, &st, w, h);
        let differing = a.chunks(4).zip(b.chunks(4)).filter(|(x, y)| x != y).count();
        assert!(
            differing * 1000 <= (w * h) as usize,
            "{scale:?}: {differing} of {} pixels differ between GPU and CPU",
            w * h
        );
    }
}

crate::common::tests!(
    cpu: [
        mask_colours_are_outside_every_colormap_and_cover_exactly_the_nan_cells,
        colorbar_runs_monotonically_through_the_colormap,
        contours_lie_where_the_field_crosses_the_level,
        the_marker_sits_on_the_argmin_cell,
        reference_image_matches,
        log_colorbars_get_at_least_three_ticks_inside_their_range,
        the_painted_region_shows_every_cell_below_the_level_inside_the_ring,
    ],
    gpu: [
        gpu_heatmap_matches_the_cpu_twin,
    ],
);
