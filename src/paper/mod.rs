//! `forcesweep paper`: the paper's figures 6–13 from nothing — the sweeps behind them ([`crate::store::sweep`]),
//! the PNGs ([`figures`] for the ones drawn only here, [`crate::render::figures`] for the maps), the closed-loop
//! runs of Figs. 11–13 ([`runs`]) and an `index.html` ([`index`]) with captions and the numbers (minima, argmins,
//! configurations).

use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::gpu::heatmap::HeatmapKernel;
use crate::gpu::Gpu;
use crate::render::colormap::Colormap;
use crate::render::figures::{draw_zoom_inset, map_figure, pair_figure, pinv_dyn_pair, MapPanel};
use crate::render::heatmap::{HeatStyle, Renderer, Scale};
use crate::store::sweep::write_sweep;
use crate::store::sweep_figures::{map_panel, SweepDir};
use crate::sweep::config::GridCounts;
use crate::sweep::{FieldSelection, SweepConfig, SweepJob};
use crate::util::budget::Needs;
use crate::util::{AtomicDir, InputError};

pub mod analysis;
pub mod figures;
pub mod index;
pub mod lemmas;
pub mod runs;

use index::{stat_numbers, Entry};

/// What `forcesweep paper` computes and where it goes.
#[derive(Debug, Clone)]
pub struct PaperOptions {
    pub out: PathBuf,
    /// Cells per axis of the (q1, q2) maps.
    pub grid: usize,
    /// Force points per link for Fig. 10's spread along the body.
    pub body: usize,
    /// Cells per axis of the body sweep (`None`: `grid`, so that Fig. 10's spread is on the maps' grid).
    pub body_grid: Option<usize>,
    /// Replace an existing output directory.
    pub overwrite: bool,
}

/// The paper's case: tip at [0, 2.2], F₀ along x; maps on the elbow-minus branch (that of the paper's q0).
const TARGET: [f64; 2] = [0.0, 2.2];
const BRANCH: &str = "minus";

/// What every figure shares: the maps sweep, the renderer, the footnote, and where the numbers come from.
struct Ctx<'a> {
    root: PathBuf,
    sd: SweepDir,
    renderer: Renderer<'a>,
    note: String,
    /// "sweep/ (512² cells …)": the maps sweep and its grid, for the index's "numbers from".
    maps_src: String,
    /// The same for the body sweep.
    body_src: String,
}

/// The sweep of the paper's case: the points `at` (or `body` per link) on a `grid`² grid (checked against the
/// memory available when resolved).
fn paper_job(
    at: Vec<String>,
    body: Option<usize>,
    grid: usize,
    fields: FieldSelection,
    gpu: Option<&Gpu>,
) -> anyhow::Result<SweepJob> {
    let cfg = SweepConfig {
        arm: Some("paper".into()),
        target: Some(TARGET),
        at,
        body,
        grid: Some(GridCounts::One(grid)),
        force_dir: Some([1.0, 0.0]),
        fields: Some(fields),
        cpu: gpu.is_none(),
        ..SweepConfig::default()
    };
    cfg.resolve()
}

/// Runs `job` into `dir` and refuses a sweep with no cell in 𝒜 (nothing to draw), naming `key` and its value.
fn paper_sweep(
    dir: &Path,
    job: &SweepJob,
    (key, value): (&'static str, usize),
    gpu: Option<&Gpu>,
) -> anyhow::Result<()> {
    std::fs::create_dir(dir)?;
    let (result, _, _) = write_sweep(job, gpu, dir, true)?;
    if result.stats.iter().all(|s| s.valid == 0) {
        return Err(InputError::new(
            key,
            value,
            format!("no cell of the {value}² grid lies in the redundant space 𝒜: nothing to draw"),
        )
        .into());
    }
    Ok(())
}

/// The smallest grid of the paper's maps with cells in 𝒜 (on 2 or 3 cells per axis every cell lies outside).
const MIN_GRID: usize = 4;

/// Refuses the paper's sizes before any work: grids coarser than [`MIN_GRID`], no body points, and outputs
/// that would not fit the memory or the disk at `opts.out`.
fn check_sizes(
    opts: &PaperOptions,
    body_grid: usize,
    maps: &SweepJob,
    body: &SweepJob,
) -> anyhow::Result<()> {
    for (key, v) in [("grid", opts.grid), ("body-grid", body_grid)] {
        if v < MIN_GRID {
            return Err(InputError::new(
                key,
                v,
                format!("the paper's maps need at least {MIN_GRID} cells per axis (on fewer no cell lies in 𝒜)"),
            )
            .into());
        }
    }
    // the figures, the index and the closed-loop runs of Figs. 11–13 beside the sweeps: a few tens of MB
    let figures = Needs {
        memory: 256 << 20,
        disk: 64 << 20,
        open_files: 0,
    };
    let needs = maps.size.needs().then(body.size.needs()).then(figures);
    needs.check("grid", opts.grid, "the paper's outputs", Some(&opts.out))?;
    Ok(())
}

/// The paper's two sweeps (the maps, A_F at the end of each link; the spread along the body), resolved and
/// checked against memory and the disk before anything is written.
fn paper_jobs(
    opts: &PaperOptions,
    body_grid: usize,
    gpu: Option<&Gpu>,
) -> anyhow::Result<(SweepJob, SweepJob)> {
    if opts.body == 0 {
        return Err(InputError::new("body", 0, "give at least one point per link").into());
    }
    let ends = (1..=4).map(|l| format!("{l}:1.0")).collect();
    let maps = paper_job(
        ends,
        None,
        opts.grid.max(MIN_GRID),
        FieldSelection::All,
        gpu,
    )?;
    let body = paper_job(
        Vec::new(),
        Some(opts.body),
        body_grid.max(MIN_GRID),
        FieldSelection::None,
        gpu,
    )?;
    check_sizes(opts, body_grid, &maps, &body)?;
    Ok((maps, body))
}

/// Writes the figures and `index.html` into `opts.out` (atomically), on `gpu` or the f64 reference and the CPU
/// renderer.
pub fn run(opts: &PaperOptions, gpu: Option<&Gpu>) -> anyhow::Result<()> {
    let t0 = Instant::now();
    let device = crate::store::device(gpu);
    // the sweeps: the maps (A_F at the end of each link) and the spread along the body
    let body_grid = opts.body_grid.unwrap_or(opts.grid);
    let (maps, body) = paper_jobs(opts, body_grid, gpu)?;
    let out = AtomicDir::create(&opts.out, opts.overwrite)?;
    let root = out.path().to_path_buf();
    let maps_dir = root.join("sweep");
    paper_sweep(&maps_dir, &maps, ("grid", opts.grid), gpu)?;
    let body_dir = root.join("body");
    paper_sweep(&body_dir, &body, ("body-grid", body_grid), gpu)?;

    let kernel = gpu.map(HeatmapKernel::new).transpose()?;
    let ctx = Ctx {
        root: root.clone(),
        sd: SweepDir::open(&maps_dir)?,
        renderer: match &kernel {
            Some(k) => Renderer::Gpu(k),
            None => Renderer::Cpu,
        },
        note: format!(
            "forcesweep paper: paper arm, tip at [0, 2.2], F_{{0}} along x, branch {BRANCH}, {}² cells; sweep and heatmaps on {device}",
            opts.grid
        ),
        maps_src: format!(
            "sweep/ ({0}² cells over (q1, q2) ∈ [−π, π]², A_F at the end of each link, branch {BRANCH}; minima \
             refined in f64 at their cells)",
            opts.grid
        ),
        body_src: format!(
            "body/ ({body_grid}² cells over (q1, q2) ∈ [−π, π]², {} points per link, branch {BRANCH})",
            opts.body
        ),
    };
    let lemma_note =
        "forcesweep paper: the paper arm at one configuration each, f64 reference path (no sweep)";
    let mut entries = lemmas::entries(&ctx.root, &ctx.sd.model, lemma_note)?;
    entries.extend(polar_entries(&ctx)?);
    entries.extend(fig7_entries(&ctx)?);
    entries.push(fig9_entry(&ctx)?);
    entries.extend(fig10_entries(&ctx, &body_dir, opts.body)?);
    // Figs. 11–13: the closed-loop runs (f64 reference path)
    entries.extend(runs::simulations(&root, gpu, &ctx.sd, &ctx.renderer)?);

    let elapsed = t0.elapsed().as_secs_f64();
    index::write_index(&root, &entries, &device, (opts.grid, body_grid))?;
    crate::util::provenance::RunJson::write(&root, &device, elapsed)?;
    let final_dir = out.commit()?;
    eprintln!(
        "paper: {} figures in {:.1} s on {device} → {}/index.html",
        entries.len(),
        elapsed,
        final_dir.display()
    );
    Ok(())
}

/// A-F at the end of link 2: point index 1 of the maps sweep.
const P2: usize = 1;

/// Figs. 6 and 8: polar ψ_F against ψ, cases A and B, for J⁺ and J̄.
fn polar_entries(ctx: &Ctx) -> anyhow::Result<Vec<Entry>> {
    use crate::cpu::inverse::Inverse;
    let mut entries = Vec::new();
    for (fig, inv, m_f, m_psi, name) in [
        (6, Inverse::Pinv, "psi_f_pinv", "psi_pinv", "J^{+}"),
        (8, Inverse::Dyn, "psi_f_dyn", "psi_dyn", "J\\bar"),
    ] {
        let q_of = |m: &str| -> anyhow::Result<Vec<f64>> {
            ctx.sd
                .stat(P2, BRANCH, m)?
                .q_at_min
                .clone()
                .ok_or_else(|| anyhow::anyhow!("summary.json: {m} has no minimum (𝒜 is empty)"))
        };
        let (qa, qb) = (q_of(m_f)?, q_of(m_psi)?);
        let file = format!(
            "fig{fig}_polar_{}.png",
            if fig == 6 { "pinv" } else { "dyn" }
        );
        let (canvas, numbers, cases) =
            figures::polar_figure(&ctx.sd, P2, &inv, name, &qa, &qb, &ctx.note)?;
        canvas.save(&ctx.root.join(&file))?;
        let plain = if fig == 6 { "J⁺" } else { "J̄" };
        entries.push(Entry {
            file,
            title: format!("Fig. {fig}: ψ_F over the force direction against ψ, J# = {plain}"),
            caption: format!(
                "Case A (left): the configuration of 𝒜 that minimises ψ_F for F₀ = [1, 0]; case B (right): the one \
                 that minimises ψ. Blue: ψ_F(F̃₀) as F̃₀ turns through 360°; orange, dashed: the circle of radius ψ, \
                 which bounds it (Lemma 6) and touches it at the worst direction; red: F₀ = [1, 0]. {} In case B \
                 ψ_F ranges from {:.4} to ψ = {:.4} over the directions{}.",
                figures::lemma7_sentence(&cases),
                cases[1].2,
                cases[1].0,
                if cases[1].2 > 0.9 * cases[1].0 {
                    ", so its curve runs close to the circle (drawn dashed to leave it visible)"
                } else {
                    ""
                }
            ),
            source: ctx.maps_src.clone(),
            numbers,
        });
    }
    Ok(entries)
}

/// The map of `measure` at A_F = end of link 2, with its ≤ 1.2·min region painted; the paper's case has a
/// non-empty 𝒜.
fn panel(ctx: &Ctx, measure: &str) -> anyhow::Result<MapPanel> {
    let p = map_panel(
        &ctx.sd,
        BRANCH,
        measure,
        P2,
        Colormap::Viridis,
        Scale::Linear,
    )?
    .ok_or_else(|| anyhow::anyhow!("{measure}: 𝒜 is empty"))?;
    Ok(MapPanel { region: true, ..p })
}

/// The ≤ 1.2·min region of `measure` at A_F = end of link 2: its cells and pieces, in words.
fn region_words(ctx: &Ctx, measure: &str) -> anyhow::Result<String> {
    let f = ctx.sd.field(BRANCH, measure, P2, &[])?;
    let min = ctx.sd.stat(P2, BRANCH, measure)?.min.unwrap_or(f64::NAN);
    let (cells, pieces) = analysis::region_pieces(&f.values, f.ni, f.nj, (1.2 * min) as f32);
    Ok(format!(
        "{cells} cell{} in {pieces} piece{}",
        if cells == 1 { "" } else { "s" },
        if pieces == 1 { "" } else { "s" }
    ))
}

/// Fig. 7's zooms: a panel whose ≤ 1.2·min region is a few cells gets an inset in its top-left corner (outside 𝒜
/// on this map) around its minimum; returns the panels zoomed.
fn fig7_zooms(
    ctx: &Ctx,
    c: &mut crate::render::canvas::Canvas,
    a: &MapPanel,
    b: &MapPanel,
) -> anyhow::Result<Vec<&'static str>> {
    let shared = HeatStyle {
        vmin: a.style.vmin.min(b.style.vmin),
        vmax: a.style.vmax.max(b.style.vmax),
        ..b.style.clone()
    };
    let mut zoomed = Vec::new();
    for (k, p) in [a, b].iter().enumerate() {
        let st = ctx
            .sd
            .stat(P2, BRANCH, if k == 0 { "psi_pinv" } else { "psi_dyn" })?;
        if let (true, Some(level)) = (st.cells_within_1_2_min < 100, p.region_level()) {
            let at = (90.0 + 540.0 * k as f32 + 6.0, 72.0, 130);
            let centre = p.markers[0];
            draw_zoom_inset(c, &ctx.renderer, &p.field, &shared, centre, 0.15, at, level)?;
            zoomed.push(if k == 0 { "J⁺" } else { "J̄" });
        }
    }
    Ok(zoomed)
}

/// Fig. 7: ψ for J⁺ and J̄, side by side, and each with the arm at its optimum.
fn fig7_entries(ctx: &Ctx) -> anyhow::Result<Vec<Entry>> {
    let (a, b) = (panel(ctx, "psi_pinv")?, panel(ctx, "psi_dyn")?);
    let title = "Fig. 7: ψ over (q_{1}, q_{2}) for J^{+} (left) and J\\bar (right), A_{F} at the end of link 2";
    let (pa, pb) = pinv_dyn_pair(&a, &b);
    let mut c = pair_figure(title, &pa, &pb, "ψ", &ctx.renderer, &ctx.note)?;
    let zoomed = fig7_zooms(ctx, &mut c, &a, &b)?;
    c.save(&ctx.root.join("fig7_psi.png"))?;
    let mut numbers = stat_numbers(&ctx.sd, P2, BRANCH, "psi_pinv", "ψ, J⁺")?;
    numbers.extend(stat_numbers(&ctx.sd, P2, BRANCH, "psi_dyn", "ψ, J̄")?);
    let below = analysis::fraction_below(&b.field.values, &a.field.values);
    let (mp, md) = (
        ctx.sd.stat(P2, BRANCH, "psi_pinv")?.min.unwrap_or(f64::NAN),
        ctx.sd.stat(P2, BRANCH, "psi_dyn")?.min.unwrap_or(f64::NAN),
    );
    let mut entries = vec![Entry {
        file: "fig7_psi.png".into(),
        title: "Fig. 7: ψ for J⁺ and J̄".into(),
        caption: format!(
            "ψ over the redundant space (grey hatch: no solution, outside 𝒜) on one colour scale; the ring marks \
             the minimum and white the region ψ ≤ 1.2 ψ_min (J⁺: {}; J̄: {}){}. ψ is lower with J̄ than with J⁺ \
             in {:.1} % of the cells of 𝒜, and its minimum is {:.4} against {:.4}.",
            region_words(ctx, "psi_pinv")?,
            region_words(ctx, "psi_dyn")?,
            if zoomed.is_empty() {
                String::new()
            } else {
                format!(
                    "; the inset at the top left of the {} panel zooms to ±0.15 rad around its minimum, where \
                     that region is a few cells",
                    zoomed.join(" and ")
                )
            },
            100.0 * below,
            md,
            mp
        ),
        source: ctx.maps_src.clone(),
        numbers,
    }];
    // the optima of Fig. 7 drawn with their arms
    for (m, p) in [("psi_pinv", &a), ("psi_dyn", &b)] {
        let file = format!("fig7_{m}_optimum.png");
        map_figure(&ctx.sd.model, p, &ctx.renderer, &ctx.note)?.save(&ctx.root.join(&file))?;
        entries.push(Entry {
            file,
            title: format!(
                "Fig. 7, {}: the map with the arm at its optimum",
                if m == "psi_pinv" { "J⁺" } else { "J̄" }
            ),
            caption: "The same map with its own colour scale, and the arm at the minimum (red ring: the target; red \
                      arrow: F₀ at A_F)."
                .into(),
            source: ctx.maps_src.clone(),
            numbers: Vec::new(),
        });
    }
    Ok(entries)
}

/// Fig. 9: s, and how closely it follows ψ for each inverse (Spearman's rank correlation over 𝒜).
fn fig9_entry(ctx: &Ctx) -> anyhow::Result<Entry> {
    let s = MapPanel {
        title:
            "Fig. 9: s over (q_{1}, q_{2}), A_{F} at the end of link 2, and the arm at its minimum"
                .into(),
        ..panel(ctx, "s")?
    };
    map_figure(&ctx.sd.model, &s, &ctx.renderer, &ctx.note)?.save(&ctx.root.join("fig9_s.png"))?;
    let field = |m| ctx.sd.field(BRANCH, m, P2, &[]);
    let (rd, cells) = analysis::rank_correlation(&s.field.values, &field("psi_dyn")?.values);
    let (rp, _) = analysis::rank_correlation(&s.field.values, &field("psi_pinv")?.values);
    let (hi, lo, rhi, rlo) = if rd >= rp {
        ("J̄", "J⁺", rd, rp)
    } else {
        ("J⁺", "J̄", rp, rd)
    };
    let mut numbers = stat_numbers(&ctx.sd, P2, BRANCH, "s", "s")?;
    numbers.push(("rank correlation of s with ψ, J̄".into(), format!("{rd:.4}")));
    numbers.push((
        "rank correlation of s with ψ, J⁺".into(),
        format!("{rp:.4}"),
    ));
    numbers.push(("cells of 𝒜 compared".into(), cells.to_string()));
    Ok(Entry {
        file: "fig9_s.png".into(),
        title: "Fig. 9: the dynamic force sensitivity s".into(),
        caption: format!(
            "s = ‖J H⁻¹ J_Fᵀ‖ over 𝒜, with its minimum (ring) and the arm there. White: the region s ≤ 1.2 s_min, \
             {} — the white specks are those pieces: narrow creases where s dips close to its minimum. The paper says the \
             distributions of ψ and s are similar; over the {cells} cells of 𝒜 the rank correlation (Spearman) of s \
             with ψ is {rhi:.2} for {hi} and {rlo:.2} for {lo}: s resembles ψ for {hi}, not for {lo}.",
            region_words(ctx, "s")?
        ),
        source: ctx.maps_src.clone(),
        numbers,
    })
}

/// Fig. 10: s as A_F moves along the body — the maps at the end of each link, the spread over 𝒜, and the
/// optima of the points of each link.
fn fig10_entries(ctx: &Ctx, body_dir: &Path, per_link: usize) -> anyhow::Result<Vec<Entry>> {
    let (c, numbers) = figures::body_maps(&ctx.sd, BRANCH, &ctx.renderer, &ctx.note)?;
    c.save(&ctx.root.join("fig10_maps.png"))?;
    let (mut painted, mut whole, mut ranges) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..ctx.sd.points() {
        let st = ctx.sd.stat(k, BRANCH, "s")?;
        if let (Some(lo), Some(hi)) = (st.min, st.max) {
            ranges.push(format!(
                "link {}: {lo:.4}–{hi:.4}",
                ctx.sd.point(k)?.link + 1
            ));
        }
        let words = format!(
            "link {}: {} cells",
            ctx.sd.point(k)?.link + 1,
            st.cells_within_1_2_min
        );
        if figures::region_fills(&ctx.sd, BRANCH, k) {
            whole.push(format!("{words} of {}", st.valid_cells));
        } else {
            painted.push(words);
        }
    }
    let whole = if whole.is_empty() {
        "no map has it over more than half of 𝒜".to_string()
    } else {
        format!(
            "left unpainted where s stays within 1.2 s_min over most of 𝒜 ({})",
            whole.join(", ")
        )
    };
    let mut entries = vec![Entry {
        file: "fig10_maps.png".into(),
        title: "Fig. 10: s over 𝒜 with A_F at the end of each link".into(),
        caption: format!("Each map on its own linear colour scale, from its minimum to its 99.5th percentile (higher values \
                  saturate), since s spans different bands on the four links ({}) and one shared scale would \
                  leave the maps with the narrower bands nearly one colour. The ring marks each minimum; white is the region s ≤ 1.2 s_min where it \
                  covers less than half of 𝒜 ({}), the white specks being its thin slivers; {}.",
            ranges.join(", "),
            painted.join(", "),
            whole
        ),
        source: ctx.maps_src.clone(),
        numbers,
    }];
    let body = SweepDir::open(body_dir)?;
    let note = ctx.note.replace(
        &format!("{}² cells", ctx.sd.shape[0]),
        &format!("{}² cells", body.shape[0]),
    );
    let (c, numbers, verdict) = figures::body_spread(&body, BRANCH, &note)?;
    c.save(&ctx.root.join("fig10_spread.png"))?;
    entries.push(Entry {
        file: "fig10_spread.png".into(),
        title: "Fig. 10: the spread of s over 𝒜 along the body".into(),
        caption: format!(
            "Minimum, mean and maximum of s over 𝒜 (orange: the range max − min) for {per_link} force points per \
             link, against the distance of A_F from the base along the arm (grey lines: the joints). {verdict}"
        ),
        source: ctx.body_src.clone(),
        numbers,
    });
    entries.push(figures::link_optima_entry(
        &body,
        BRANCH,
        &note,
        &ctx.root,
        &ctx.body_src,
    )?);
    Ok(entries)
}
