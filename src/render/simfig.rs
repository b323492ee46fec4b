//! Figures of closed-loop runs: ‖e‖(t) and s(t) with the switch times and arm snapshots (the paper's Fig. 11), the
//! joint path over the s map of the redundant space (Fig. 12), and two runs side by side (Fig. 13).

use nalgebra::Vector2;

use super::canvas::{Canvas, HAlign, Rgb, VAlign, BLACK, BLUE, GREY, ORANGE, RED};
use super::figures::default_style;
use super::heatmap::{draw_colorbar, draw_heatmap_marked, fmt_num, Field, PlotRect, Renderer};
use super::plots::{
    arm_extent, draw_arm, draw_lines, draw_spatial_arm, ArmStyle, Series, SpatialPose, View,
};
use crate::cpu::dynamics::lift;
use crate::model::SpatialArm;
use crate::sim::{Sim, SimArm, SimResult};

/// The state of a run nearest to time t (from its logged rows).
fn q_at(res: &SimResult, t: f64) -> Option<Vec<f64>> {
    res.rows
        .iter()
        .min_by(|a, b| (a.t - t).abs().total_cmp(&(b.t - t).abs()))
        .map(|r| r.q.clone())
}

fn switch_times<const D: usize, A: SimArm<D>>(sim: &Sim<D, A>) -> Vec<f64> {
    sim.switches.iter().map(|s| s.t).collect()
}

/// Arm style at time t: the target there and the forces acting then.
fn style_at(sim: &Sim, t: f64, color: Rgb) -> ArmStyle {
    let k = crate::sim::step_at(t, sim.dt);
    let f = sim.forces_at(k.min(sim.steps.saturating_sub(1)));
    ArmStyle {
        color,
        force: f.first().map(|pf| (pf.at, pf.force)),
        target: Some(sim.trajectory.at(t).x),
        ..ArmStyle::default()
    }
}

/// Fig. 11: ‖e‖(t) and s(t) with the switch times, and the arm at the switches and at the end.
pub fn run_figure(sim: &Sim, res: &SimResult, title: &str, note: &str) -> Canvas {
    let mut c = Canvas::titled(1100, 900, title);
    time_plots(&mut c, sim, res, &PLANAR_TIME_AXES);
    snapshots(&mut c, sim, res);
    if let Some(d) = &res.diverged {
        c.text(
            &format!("DIVERGED at t = {} s: {}", fmt_num(d.t), d.reason),
            550.0,
            46.0,
            14.0,
            RED,
            HAlign::Center,
            VAlign::Middle,
        );
    }
    c.footnote(note);
    c
}

/// How the time plots show ‖e‖: its unit (scale and label) and the room above the curves for the switch labels.
struct TimeAxes {
    e_scale: f64,
    e_label: &'static str,
    headroom: f64,
}

/// The planar figures' ‖e‖ in m, with room for the switch labels above the curves.
const PLANAR_TIME_AXES: TimeAxes = TimeAxes {
    e_scale: 1.0,
    e_label: "‖e‖ (m)",
    headroom: 1.25,
};

/// The URDF arms' ‖e‖ in mm (short tick labels), with room for the switch labels above the curves.
const SPATIAL_TIME_AXES: TimeAxes = TimeAxes {
    e_scale: 1e3,
    e_label: "‖e‖ (mm)",
    headroom: 1.3,
};

/// The two time plots of Fig. 11, ‖e‖(t) above s(t), with the switch times marked and named.
fn time_plots<const D: usize, A: SimArm<D>>(
    c: &mut Canvas,
    sim: &Sim<D, A>,
    res: &SimResult,
    axes: &TimeAxes,
) {
    let t: Vec<f64> = res.rows.iter().map(|r| r.t).collect();
    let e: Vec<f64> = res.rows.iter().map(|r| r.e_norm * axes.e_scale).collect();
    let s: Vec<f64> = res.rows.iter().map(|r| r.s).collect();
    let tmax = t.last().copied().unwrap_or(1.0).max(sim.dt);
    let vl = switch_times(sim);
    for (k, (y, label, color)) in [(&e, axes.e_label, RED), (&s, "s", BLUE)]
        .into_iter()
        .enumerate()
    {
        let ymax = y.iter().copied().fold(0.0, f64::max) * axes.headroom;
        let r = PlotRect {
            x: 100.0,
            y: 60.0 + 250.0 * k as f32,
            w: 940,
            h: 190,
            x_range: (0.0, tmax),
            y_range: (0.0, if ymax > 0.0 { ymax } else { 1.0 }),
        };
        let xlabel = if k == 1 { "t (s)" } else { "" };
        let series = Series {
            x: &t,
            y,
            color,
            label,
            dots: false,
        };
        draw_lines(c, &r, &[series], None, &vl, (xlabel, label));
        for sw in &sim.switches {
            let (px, _) = r.to_px(sw.t, r.y_range.1);
            c.text(
                &sw.what.replace("k_g", "k_{g}"),
                px + 4.0,
                r.y + 14.0,
                12.0,
                GREY,
                HAlign::Left,
                VAlign::Middle,
            );
        }
    }
}

/// The arm snapshots of Fig. 11: at every switch (before it acts) and at the end, with ‖e‖ and s there.
fn snapshots(c: &mut Canvas, sim: &Sim, res: &SimResult) {
    let mut snaps: Vec<(f64, String)> = res
        .samples
        .iter()
        .map(|s| (s.t, format!("t = {} s ({})", fmt_num(s.t), s.what)))
        .collect();
    snaps.dedup_by(|a, b| (a.0 - b.0).abs() < 1e-12);
    let w = 1100.0 / snaps.len().max(1) as f32;
    for (i, (ts, label)) in snaps.iter().enumerate() {
        let sample = res.samples.iter().find(|s| (s.t - ts).abs() < 1e-12);
        let Some(q) = sample.map(|s| s.q.clone()).or_else(|| q_at(res, *ts)) else {
            continue;
        };
        let style = style_at(sim, *ts + sim.dt, BLUE);
        let v = View::fit(
            w * i as f32 + 10.0,
            580.0,
            w - 20.0,
            260.0,
            &arm_extent(&sim.model, &q, &style),
        );
        draw_arm(c, &v, &sim.model, &q, &style);
        let e_norm = sample.map_or(f64::NAN, |s| s.e_norm);
        let s_val = sample.map_or(f64::NAN, |s| s.s);
        let x = w * i as f32 + w / 2.0;
        c.text(
            label,
            x,
            566.0,
            13.0,
            BLACK,
            HAlign::Center,
            VAlign::Baseline,
        );
        c.text(
            &format!("‖e‖ = {}  s = {}", fmt_num(e_norm), fmt_num(s_val)),
            x,
            858.0,
            13.0,
            BLACK,
            HAlign::Center,
            VAlign::Baseline,
        );
    }
}

/// The snapshots of Fig. 11 for a run (at every switch, before it acts, and at the end), with their labels.
fn snapshot_times(res: &SimResult) -> Vec<(f64, String)> {
    let mut snaps: Vec<(f64, String)> = res
        .samples
        .iter()
        .map(|s| (s.t, format!("t = {} s ({})", fmt_num(s.t), s.what)))
        .collect();
    snaps.dedup_by(|a, b| (a.0 - b.0).abs() < 1e-12);
    snaps
}

/// A URDF arm's pose at q and time t: its joints, the first force acting then, and the target.
fn spatial_pose(sim: &Sim<3, SpatialArm>, q: &[f64], t: f64) -> SpatialPose {
    let fr = sim.arm.frames(q);
    let mut joints = vec![glam::DVec3::ZERO];
    joints.extend(fr.pos.iter().copied());
    joints.push(fr.world(sim.arm.chain.tip_point()));
    let k = crate::sim::step_at(t, sim.dt).min(sim.steps.saturating_sub(1));
    let force = sim.forces_at(k).first().map(|f| {
        let a = fr.world(f.at);
        (a, lift(&f.force))
    });
    SpatialPose {
        joints,
        force,
        target: Some(lift(&sim.trajectory.at(t).x)),
    }
}

/// A snapshot of a URDF arm's run: its pose, label and sample.
type Snapshot<'a> = (SpatialPose, String, Option<&'a crate::sim::Sample>);

/// The snapshots of a URDF arm's run (at every switch, before it acts, and at the end).
fn spatial_snapshots<'a>(sim: &Sim<3, SpatialArm>, res: &'a SimResult) -> Vec<Snapshot<'a>> {
    snapshot_times(res)
        .into_iter()
        .filter_map(|(ts, label)| {
            let sample = res.samples.iter().find(|s| (s.t - ts).abs() < 1e-12);
            let q = sample.map(|s| s.q.clone()).or_else(|| q_at(res, ts))?;
            Some((spatial_pose(sim, &q, ts + sim.dt), label, sample))
        })
        .collect()
}

/// The snapshots in two orthographic views each, one scale per view for every snapshot so that the motion shows.
fn spatial_views(c: &mut Canvas, poses: &[Snapshot]) {
    let w = 1100.0 / poses.len().max(1) as f32;
    let views = [((0, 2), "x–z (side)"), ((0, 1), "x–y (top)")];
    for (v_i, (axes, name)) in views.iter().enumerate() {
        let all: Vec<Vector2<f64>> = poses.iter().flat_map(|p| p.0.extent(*axes)).collect();
        for (i, (pose, _, _)) in poses.iter().enumerate() {
            let x0 = w * i as f32 + 8.0 + (w / 2.0 - 4.0) * v_i as f32;
            let vw = w / 2.0 - 12.0;
            let v = View::fit(x0, 600.0, vw, 240.0, &all);
            draw_spatial_arm(c, &v, pose, *axes, BLUE);
            let (mid, grey) = (x0 + vw / 2.0, GREY);
            c.text(
                name,
                mid,
                596.0,
                11.0,
                grey,
                HAlign::Center,
                VAlign::Baseline,
            );
        }
    }
    for (i, (_, label, sample)) in poses.iter().enumerate() {
        let x = w * i as f32 + w / 2.0;
        c.text(
            label,
            x,
            572.0,
            13.0,
            BLACK,
            HAlign::Center,
            VAlign::Baseline,
        );
        let (e_norm, s_val) = sample.map_or((f64::NAN, f64::NAN), |s| (s.e_norm, s.s));
        let e_mm = e_norm * SPATIAL_TIME_AXES.e_scale;
        let text = format!("‖e‖ = {} mm  s = {}", fmt_num(e_mm), fmt_num(s_val));
        c.text(
            &text,
            x,
            866.0,
            13.0,
            BLACK,
            HAlign::Center,
            VAlign::Baseline,
        );
    }
}

/// Fig. 11 of a URDF arm: ‖e‖(t) and s(t) with the switch times, and the arm at the switches and at the end in
/// two orthographic views (x–z from the side, x–y from above), with the force arrow at A_F and the tip target.
pub fn spatial_run_figure(
    sim: &Sim<3, SpatialArm>,
    res: &SimResult,
    title: &str,
    note: &str,
) -> Canvas {
    let mut c = Canvas::new(1100, 900);
    let mid = HAlign::Center;
    c.text(title, 550.0, 24.0, 17.0, BLACK, mid, VAlign::Middle);
    time_plots(&mut c, sim, res, &SPATIAL_TIME_AXES);
    spatial_views(&mut c, &spatial_snapshots(sim, res));
    if let Some(d) = &res.diverged {
        let text = format!("DIVERGED at t = {} s: {}", fmt_num(d.t), d.reason);
        c.text(&text, 550.0, 46.0, 14.0, RED, mid, VAlign::Middle);
    }
    c.footnote(note);
    c
}

/// Fig. 12: the path (q1(t), q2(t)) over the map of s (4-link arm, hold trajectory), with the switch states marked.
pub fn path_figure(
    res: &SimResult,
    field: &Field,
    renderer: &Renderer,
    note: &str,
) -> anyhow::Result<Canvas> {
    path_figure_marked(res, field, renderer, note, &[])
}

/// [`path_figure`] with more points marked at (q1, q2), labelled (the first a white diamond, the others white
/// rings); with marks the region
/// s ≤ 1.2 s_min is painted white (as in the paper's maps). Labels are placed clear of each other and of the path.
pub fn path_figure_marked(
    res: &SimResult,
    field: &Field,
    renderer: &Renderer,
    note: &str,
    marks: &[(f64, f64, String)],
) -> anyhow::Result<Canvas> {
    let mut c = Canvas::new(if marks.is_empty() { 700 } else { 1080 }, 600);
    c.text(
        "s over the redundant space and the path (q_{1}(t), q_{2}(t))",
        if marks.is_empty() { 350.0 } else { 540.0 },
        24.0,
        17.0,
        BLACK,
        HAlign::Center,
        VAlign::Middle,
    );
    let Some(style) = default_style(
        field,
        super::colormap::Colormap::Viridis,
        super::heatmap::Scale::Linear,
    ) else {
        anyhow::bail!("the s map has no cell in the redundant space");
    };
    let r = PlotRect {
        x: 90.0,
        y: 66.0,
        w: 440,
        h: 440,
        x_range: field.x_extent(),
        y_range: field.y_extent(),
    };
    let region = style.levels.first().copied().filter(|_| !marks.is_empty());
    let labels = ("q_{1} (rad)", "q_{2} (rad)");
    draw_heatmap_marked(&mut c, &r, field, &style, renderer, &[], labels, region)?;
    draw_colorbar(&mut c, 556.0, 66.0, 20, 440, &style, renderer, "s")?;
    // with marks their labels go into the zoom, where there is room
    path_marks(&mut c, &r, res, marks, marks.is_empty());
    if let Some((a, b, _)) = marks.first() {
        // a zoom around the first mark, on the same colour scale, where the labels have room
        let wrap = crate::cpu::ik::wrap_angle;
        let zoom = super::figures::zoom_field(field, (wrap(*a), wrap(*b)), 0.55);
        let z = PlotRect {
            x: 680.0,
            y: 66.0,
            w: 380,
            h: 380,
            x_range: zoom.x_extent(),
            y_range: zoom.y_extent(),
        };
        draw_heatmap_marked(&mut c, &z, &zoom, &style, renderer, &[], labels, region)?;
        c.text(
            "zoom",
            z.x + 190.0,
            56.0,
            14.0,
            BLACK,
            HAlign::Center,
            VAlign::Baseline,
        );
        path_marks(&mut c, &z, res, marks, true);
    }
    c.footnote(note);
    Ok(c)
}

/// The path, the marks (the first a white diamond, the others white rings) and the samples of a run on the plot
/// `r`, with their labels placed clear of each other and of the path (only what lies inside `r` is drawn; the
/// marks' labels only with `label_marks`).
fn path_marks(
    c: &mut Canvas,
    r: &PlotRect,
    res: &SimResult,
    marks: &[(f64, f64, String)],
    label_marks: bool,
) {
    let pts = draw_path(c, r, res);
    let mut labels = Labels::new(r, pts);
    let wrap = |a: f64| crate::cpu::ik::wrap_angle(a);
    let inside = |x: f64, y: f64| {
        (r.x_range.0..=r.x_range.1).contains(&x) && (r.y_range.0..=r.y_range.1).contains(&y)
    };
    let mut anchors = Vec::new();
    for (k, (a, b, text)) in marks.iter().enumerate() {
        if !inside(wrap(*a), wrap(*b)) {
            continue;
        }
        let (x, y) = r.to_px(wrap(*a), wrap(*b));
        if k == 0 {
            let d = 7.0;
            let outer = [
                (x, y - d - 2.0),
                (x + d + 2.0, y),
                (x, y + d + 2.0),
                (x - d - 2.0, y),
            ];
            c.polygon(&outer, BLACK);
            c.polygon(
                &[(x, y - d), (x + d, y), (x, y + d), (x - d, y)],
                [255, 255, 255],
            );
        } else {
            c.circle(x, y, 8.0, None, Some((4.0, BLACK)));
            c.circle(x, y, 8.0, None, Some((2.0, [255, 255, 255])));
        }
        anchors.push((
            x,
            y,
            if label_marks {
                text.clone()
            } else {
                String::new()
            },
        ));
    }
    for (i, s) in res.samples.iter().enumerate() {
        if !inside(wrap(s.q[0]), wrap(s.q[1])) {
            continue;
        }
        let (x, y) = r.to_px(wrap(s.q[0]), wrap(s.q[1]));
        let col = [RED, ORANGE, BLUE][i % 3];
        c.circle(x, y, 6.0, Some(col), Some((1.5, BLACK)));
        anchors.push((x, y, format!("t = {} s", fmt_num(s.t))));
    }
    for (x, y, _) in &anchors {
        labels.occupy(*x - 8.0, *y - 8.0, 16.0, 16.0);
    }
    for (x, y, text) in anchors.iter().filter(|a| !a.2.is_empty()) {
        labels.place(c, text, *x, *y);
    }
}

/// The path (q1(t), q2(t)) wrapped into the plotted range, drawn white on black and broken where it jumps across
/// the wrap; returns its pixels.
fn draw_path(c: &mut Canvas, r: &PlotRect, res: &SimResult) -> Vec<(f32, f32)> {
    let wrap = |a: f64| crate::cpu::ik::wrap_angle(a);
    let (x0, x1, y0, y1) = (r.x, r.x + r.w as f32, r.y, r.y + r.h as f32);
    let pts: Vec<(f32, f32)> = res
        .rows
        .iter()
        .map(|row| r.to_px(wrap(row.q[0]), wrap(row.q[1])))
        .collect();
    let out = |p: &(f32, f32)| p.0 < x0 || p.0 > x1 || p.1 < y0 || p.1 > y1;
    let mut seg = Vec::new();
    for (i, p) in pts.iter().enumerate() {
        if out(p) {
            c.polyline(&seg, 4.0, BLACK, false);
            c.polyline(&seg, 2.0, [255, 255, 255], false);
            seg.clear();
            continue;
        }
        if i > 0 && ((p.0 - pts[i - 1].0).abs() > 100.0 || (p.1 - pts[i - 1].1).abs() > 100.0) {
            c.polyline(&seg, 4.0, BLACK, false);
            c.polyline(&seg, 2.0, [255, 255, 255], false);
            seg.clear();
        }
        seg.push(*p);
    }
    c.polyline(&seg, 4.0, BLACK, false);
    c.polyline(&seg, 2.0, [255, 255, 255], false);
    pts.into_iter().filter(|p| !out(p)).collect()
}

/// Text labels placed beside their anchors without overlapping each other, the marks or a curve, inside a plot:
/// the first free spot among eight directions at two distances, on a white box.
struct Labels {
    bounds: (f32, f32, f32, f32),
    taken: Vec<(f32, f32, f32, f32)>,
    avoid: Vec<(f32, f32)>,
}

impl Labels {
    fn new(r: &PlotRect, avoid: Vec<(f32, f32)>) -> Labels {
        Labels {
            bounds: (r.x, r.y, r.x + r.w as f32, r.y + r.h as f32),
            taken: Vec::new(),
            avoid,
        }
    }

    fn occupy(&mut self, x: f32, y: f32, w: f32, h: f32) {
        self.taken.push((x, y, x + w, y + h));
    }

    fn free(&self, b: (f32, f32, f32, f32)) -> bool {
        let (x0, y0, x1, y1) = self.bounds;
        let inside = b.0 >= x0 && b.1 >= y0 && b.2 <= x1 && b.3 <= y1;
        let clear = self
            .taken
            .iter()
            .all(|t| b.2 <= t.0 || b.0 >= t.2 || b.3 <= t.1 || b.1 >= t.3);
        let off_curve = self
            .avoid
            .iter()
            .all(|p| p.0 < b.0 - 2.0 || p.0 > b.2 + 2.0 || p.1 < b.1 - 2.0 || p.1 > b.3 + 2.0);
        inside && clear && off_curve
    }

    fn place(&mut self, c: &mut Canvas, text: &str, x: f32, y: f32) {
        let (w, h) = (c.text_width(text, 13.0) + 6.0, 17.0);
        let mut spots = Vec::new();
        for d in [12.0, 30.0] {
            for (dx, dy) in [
                (1.0, -1.0),
                (1.0, 1.0),
                (-1.0, -1.0),
                (-1.0, 1.0),
                (1.0, 0.0),
                (-1.0, 0.0),
                (0.0, -1.0),
                (0.0, 1.0),
            ] {
                let bx = if dx > 0.0 {
                    x + d
                } else if dx < 0.0 {
                    x - d - w
                } else {
                    x - w / 2.0
                };
                let by = if dy > 0.0 {
                    y + d
                } else if dy < 0.0 {
                    y - d - h
                } else {
                    y - h / 2.0
                };
                spots.push((bx, by, bx + w, by + h));
            }
        }
        let b = spots
            .iter()
            .copied()
            .find(|b| self.free(*b))
            .unwrap_or(spots[0]);
        self.taken.push(b);
        // a leader from the anchor to the nearest point of the box
        let (lx, ly) = (x.clamp(b.0, b.2), y.clamp(b.1, b.3));
        c.line(x, y, lx, ly, 1.0, BLACK);
        c.rect(b.0, b.1, w, h, [255, 255, 255]);
        c.text(
            text,
            b.0 + 3.0,
            b.1 + h / 2.0,
            13.0,
            BLACK,
            HAlign::Left,
            VAlign::Middle,
        );
    }
}

/// The max-error ratio (with / without optimisation) against the run length, from rows (length, without, with).
pub fn ratio_over_lengths_figure(rows: &[(f64, f64, f64)], note: &str) -> Canvas {
    let mut c = Canvas::titled(
        900,
        520,
        "Fig. 13: max ‖e‖ with / without optimisation, for runs cut at T",
    );
    let t: Vec<f64> = rows.iter().map(|r| r.0).collect();
    let ratio: Vec<f64> = rows.iter().map(|r| r.2 / r.1).collect();
    let one = vec![1.0; t.len()];
    let (lo, hi) = ratio
        .iter()
        .fold((1.0f64, 1.0f64), |(a, b), &v| (a.min(v), b.max(v)));
    let pad = 0.1 * (hi - lo).max(0.05);
    let r = PlotRect {
        x: 100.0,
        y: 60.0,
        w: 750,
        h: 380,
        x_range: (
            t.first().copied().unwrap_or(0.0),
            t.last().copied().unwrap_or(1.0),
        ),
        y_range: (lo - pad, hi + pad),
    };
    let series = [
        Series {
            x: &t,
            y: &ratio,
            color: BLUE,
            label: "ratio with / without",
            dots: true,
        },
        Series {
            x: &t,
            y: &one,
            color: GREY,
            label: "1: no difference",
            dots: false,
        },
    ];
    draw_lines(
        &mut c,
        &r,
        &series,
        None,
        &[],
        ("run length T (s)", "max ‖e‖ with / without"),
    );
    c.footnote(note);
    c
}

/// Fig. 13: two runs (without and with optimisation): ‖e‖(t) of both, and each arm's motion as snapshots.
pub fn pair_runs_figure(runs: [(&Sim, &SimResult, &str); 2], title: &str, note: &str) -> Canvas {
    let mut c = Canvas::titled(1100, 900, title);
    let colors = [RED, BLUE];
    let tmax = pair_error_plot(&mut c, &runs, colors);
    for (i, (sim, res, label)) in runs.iter().enumerate() {
        pair_run_panel(&mut c, (sim, res, label), 550.0 * i as f32, colors[i], tmax);
    }
    c.footnote(note);
    c
}

/// The top of Fig. 13: ‖e‖(t) of both runs, with the switch times and the motion's start and end marked and
/// named. Returns the plot's last time.
fn pair_error_plot(c: &mut Canvas, runs: &[(&Sim, &SimResult, &str); 2], colors: [Rgb; 2]) -> f64 {
    let series: Vec<(Vec<f64>, Vec<f64>)> = runs
        .iter()
        .map(|(_, r, _)| {
            (
                r.rows.iter().map(|x| x.t).collect(),
                r.rows.iter().map(|x| x.e_norm).collect(),
            )
        })
        .collect();
    let tmax = series
        .iter()
        .filter_map(|s| s.0.last().copied())
        .fold(0.0, f64::max);
    let ymax = series
        .iter()
        .flat_map(|s| s.1.iter().copied())
        .fold(0.0, f64::max)
        * 1.1;
    let r = PlotRect {
        x: 100.0,
        y: 60.0,
        w: 940,
        h: 260,
        x_range: (0.0, tmax.max(1e-3)),
        y_range: (0.0, ymax.max(1e-9)),
    };
    let s: Vec<Series> = series
        .iter()
        .zip(runs)
        .zip(colors)
        .map(|(((t, e), (_, _, label)), color)| Series {
            x: t,
            y: e,
            color,
            label,
            dots: false,
        })
        .collect();
    let sim0 = runs[0].0;
    let (t0, t1) = match sim0.trajectory {
        crate::sim::Trajectory::Line { start, .. } => (Some(start), Some(sim0.trajectory.end())),
        crate::sim::Trajectory::Hold(_) => (None, None),
    };
    let mut vl = switch_times(sim0);
    vl.extend(t0.into_iter().chain(t1));
    draw_lines(c, &r, &s, None, &vl, ("t (s)", "‖e‖ (m)"));
    let mut named: Vec<(f64, String)> = sim0
        .switches
        .iter()
        .map(|sw| (sw.t, sw.what.replace("k_g", "k_{g}")))
        .collect();
    named.extend(t0.map(|t| (t, "motion starts".to_string())));
    named.extend(t1.map(|t| (t, "motion ends".to_string())));
    for (k, (t, what)) in named.iter().enumerate() {
        let (px, _) = r.to_px(*t, r.y_range.1);
        c.text(
            what,
            px + 4.0,
            r.y + 12.0 + 16.0 * (k % 2) as f32,
            12.0,
            GREY,
            HAlign::Left,
            VAlign::Middle,
        );
    }
    tmax
}

/// One run's half of Fig. 13's bottom, from `x0`: its max ‖e‖, nine snapshots of the arm over [0, tmax] (the last
/// in `color`), the tip's path and, for a line, its ends.
fn pair_run_panel(
    c: &mut Canvas,
    (sim, res, label): (&Sim, &SimResult, &str),
    x0: f32,
    color: Rgb,
    tmax: f64,
) {
    c.text(
        &format!(
            "{label}: max ‖e‖ = {} at t = {} s",
            fmt_num(res.max_e_norm),
            fmt_num(res.t_max_e_norm)
        ),
        x0 + 275.0,
        392.0,
        14.0,
        color,
        HAlign::Center,
        VAlign::Baseline,
    );
    let times: Vec<f64> = (0..=8).map(|k| k as f64 * tmax / 8.0).collect();
    let qs: Vec<Vec<f64>> = times.iter().filter_map(|&t| q_at(res, t)).collect();
    let mut pts: Vec<Vector2<f64>> = Vec::new();
    for q in &qs {
        pts.extend(arm_extent(&sim.model, q, &style_at(sim, tmax, BLUE)));
    }
    if pts.is_empty() {
        return;
    }
    let v = View::fit(x0 + 20.0, 410.0, 510.0, 440.0, &pts);
    for (k, q) in qs.iter().enumerate() {
        let last = k + 1 == qs.len();
        let shade = 200 - (150 * k / qs.len().max(1)) as u8;
        let mut st = style_at(
            sim,
            times[k.min(times.len() - 1)],
            if last { color } else { [shade, shade, shade] },
        );
        st.width = if last { 4.0 } else { 2.0 };
        if !last {
            st.force = None;
            st.target = None;
        }
        draw_arm(c, &v, &sim.model, q, &st);
    }
    let path: Vec<(f32, f32)> = res
        .rows
        .iter()
        .map(|row| v.px(Vector2::new(row.x[0], row.x[1])))
        .collect();
    c.polyline(&path, 1.5, ORANGE, false);
    if let crate::sim::Trajectory::Line { .. } = sim.trajectory {
        let ends = [(0.0, "start"), (sim.trajectory.end(), "end")];
        for (t, what) in ends {
            let p = sim.trajectory.at(t).x;
            let (px, py) = v.px(Vector2::new(p[0], p[1]));
            c.circle(px, py, 4.0, Some(ORANGE), Some((1.0, BLACK)));
            c.text(
                what,
                px,
                py - 14.0,
                12.0,
                ORANGE,
                HAlign::Center,
                VAlign::Baseline,
            );
        }
    }
}
