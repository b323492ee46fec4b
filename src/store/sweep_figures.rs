//! A sweep's output directory opened for drawing ([`SweepDir`]: its typed `summary.json`, `run.json`, arm and
//! fields), its maps as [`MapPanel`]s, and `forcesweep render` / `sweep --png` ([`draw_sweep_dir`]). The pictures
//! themselves are `crate::render::figures`'.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use nalgebra::Vector2;

use crate::cpu::BodyPoint;
use crate::gpu::heatmap::HeatmapKernel;
use crate::gpu::Gpu;
use crate::model::Model;
use crate::render::colormap::Colormap;
use crate::render::figures::{
    default_style, map_figure, measure_label, pair_figure, pinv_dyn_pair, MapPanel,
};
use crate::render::heatmap::{fmt_num, Field, Renderer, Scale, MAX_LEVELS};
use crate::render::plots::ArmStyle;
use crate::sweep::{StatJson, SweepRun, SweepSummary, MEASURES};
use crate::util::InputError;

/// A sweep's output directory, opened for drawing: its typed `summary.json` and its arm.
pub struct SweepDir {
    pub dir: PathBuf,
    pub summary: SweepSummary,
    /// `run.json`, where the sweep ran (absent in directories of older versions).
    pub run: Option<SweepRun>,
    pub model: Model,
    pub shape: Vec<usize>,
    pub axes: Vec<(f64, f64)>,
    pub target: Vector2<f64>,
    pub force_dir: Vector2<f64>,
}

impl SweepDir {
    pub fn open(dir: &Path) -> anyhow::Result<SweepDir> {
        let summary = SweepSummary::read(dir)?;
        let run = SweepRun::read(dir).ok();
        let model = crate::model::load_planar(&dir.join("arm.toml").display().to_string())?;
        let input = &summary.input;
        let axes = input.grid.axes.iter().map(|a| (a.lo, a.hi)).collect();
        Ok(SweepDir {
            dir: dir.to_path_buf(),
            shape: input.shape.clone(),
            target: Vector2::from(input.target),
            force_dir: Vector2::from(input.force_dir),
            axes,
            summary,
            run,
            model,
        })
    }

    /// The statistics of (point, branch, measure) in summary.json.
    pub fn stat(&self, point: usize, branch: &str, measure: &str) -> anyhow::Result<&StatJson> {
        self.summary
            .results
            .get(point)
            .with_context(|| format!("summary.json: no force point {point}"))?
            .stat(branch, measure)
    }

    /// The force point k.
    pub fn point(&self, k: usize) -> anyhow::Result<BodyPoint> {
        Ok(self
            .summary
            .results
            .get(k)
            .with_context(|| format!("summary.json: no force point {k}"))?
            .point())
    }

    pub fn points(&self) -> usize {
        self.summary.results.len()
    }

    /// A 2-D field over (q1, q2): the whole grid for a 4-link arm, else the slice through `at` (a grid
    /// multi-index) along q3…q_{n−2}.
    pub fn field(
        &self,
        branch: &str,
        measure: &str,
        point: usize,
        at: &[usize],
    ) -> anyhow::Result<Field> {
        let path = self.dir.join(format!("{branch}_{measure}_p{point}.npy"));
        let file = std::fs::File::open(&path)
            .with_context(|| format!("cannot open {}", path.display()))?;
        let npy = npyz::NpyFile::new(std::io::BufReader::new(file))
            .with_context(|| format!("{}: not an .npy file", path.display()))?;
        let shape: Vec<usize> = npy.shape().iter().map(|&s| s as usize).collect();
        if shape.len() < 2 {
            bail!(
                "{}: a heatmap needs at least two free joints",
                path.display()
            );
        }
        let data: Vec<f32> = npy
            .into_vec()
            .with_context(|| format!("reading {}", path.display()))?;
        let (ni, nj) = (shape[0], shape[1]);
        let rest: usize = shape[2..].iter().product();
        let mut offset = 0;
        for (k, &s) in shape.iter().enumerate().skip(2) {
            offset = offset * s + at.get(k).copied().unwrap_or(0);
        }
        let values = (0..ni * nj).map(|c| data[c * rest + offset]).collect();
        Ok(Field {
            values,
            ni,
            nj,
            x: self.axes[0],
            y: self.axes[1],
        })
    }
}

/// The map of (branch, measure, point) of a sweep directory, with the minimum and the arm there.
pub fn map_panel(
    sd: &SweepDir,
    branch: &str,
    measure: &str,
    k: usize,
    cmap: Colormap,
    scale: Scale,
) -> anyhow::Result<Option<MapPanel>> {
    map_panel_contours(sd, branch, measure, k, cmap, scale, &[1.2])
}

/// [`map_panel`] with contours at the given multiples of the map's minimum.
pub fn map_panel_contours(
    sd: &SweepDir,
    branch: &str,
    measure: &str,
    k: usize,
    cmap: Colormap,
    scale: Scale,
    contours: &[f64],
) -> anyhow::Result<Option<MapPanel>> {
    let st = sd.stat(k, branch, measure)?;
    let argmin = st.argmin.clone().unwrap_or_default();
    if argmin.is_empty() {
        return Ok(None);
    }
    let field = sd.field(branch, measure, k, &argmin)?;
    let Some(mut style) = default_style(&field, cmap, scale) else {
        return Ok(None);
    };
    if let Some((lo, _)) = field.finite_range() {
        style.levels = contours.iter().map(|c| (*c * lo as f64) as f32).collect();
    }
    let q = st.q_at_min.clone().unwrap_or_default();
    let min = st.min.unwrap_or(f64::NAN);
    let point = sd.point(k)?;
    let marker = (
        q.first().copied().unwrap_or(0.0),
        q.get(1).copied().unwrap_or(0.0),
    );
    let label = measure_label(measure);
    let slice = if sd.shape.len() > 2 {
        format!(
            " (slice through the minimum along q3…q{})",
            sd.model.n() - 2
        )
    } else {
        String::new()
    };
    Ok(Some(MapPanel {
        title: format!(
            "{label}, A_{{F}} on link {} at {} m, branch {branch}{slice}",
            point.link + 1,
            fmt_num(point.dist)
        ),
        colorbar_label: label.to_string(),
        arm: Some((
            q.clone(),
            ArmStyle {
                force: Some((point, sd.force_dir)),
                target: Some(sd.target),
                ..ArmStyle::default()
            },
            format!(
                "min {} at q = [{}]",
                fmt_num(min),
                q.iter()
                    .map(|v| format!("{v:.2}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        )),
        field,
        style,
        markers: vec![marker],
        region: false,
    }))
}

/// Renders every field of a sweep directory: one PNG per measure, branch and point (`{branch}_{measure}_p{k}.png`),
/// and the J⁺ | J̄ panel of ψ (`panel_psi_{branch}_p{k}.png`). Returns the files written.
pub fn render_dir(
    sd: &SweepDir,
    out: &Path,
    renderer: &Renderer,
    cmap: Colormap,
    scale: Scale,
    contours: &[f64],
) -> anyhow::Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    let device = sd.run.as_ref().map_or("?", |r| r.device.as_str());
    let factors: Vec<String> = contours.iter().map(|c| fmt_num(*c)).collect();
    let note = format!(
        "sweep on {device}; drawn on the {} path; hatch: outside the redundant space; contours: {} × min",
        renderer.name(),
        factors.join(", ")
    );
    for k in 0..sd.points() {
        for branch in ["plus", "minus"] {
            let mut panels = std::collections::HashMap::new();
            for m in MEASURES {
                if !sd.dir.join(format!("{branch}_{m}_p{k}.npy")).exists() {
                    continue;
                }
                let Some(p) = map_panel_contours(sd, branch, m, k, cmap, scale, contours)? else {
                    continue;
                };
                let path = out.join(format!("{branch}_{m}_p{k}.png"));
                map_figure(&sd.model, &p, renderer, &note)?.save(&path)?;
                files.push(path);
                fail_for_tests(files.len())?;
                panels.insert(m, p);
            }
            if let (Some(a), Some(b)) = (panels.get("psi_pinv"), panels.get("psi_dyn")) {
                let path = out.join(format!("panel_psi_{branch}_p{k}.png"));
                let point = sd.point(k)?;
                let title = format!(
                    "ψ for J^{{+}} (left) and J\\bar (right), A_{{F}} on link {} at {} m, branch {branch}",
                    point.link + 1,
                    fmt_num(point.dist)
                );
                let (pa, pb) = pinv_dyn_pair(a, b);
                pair_figure(&title, &pa, &pb, "ψ", renderer, &note)?.save(&path)?;
                files.push(path);
            }
        }
    }
    Ok(files)
}

/// FORCESWEEP_FAIL_AFTER_PNGS=N (tests): fail as a full disk would once N PNGs are written, so that the tests can
/// see what an interrupted render leaves.
fn fail_for_tests(written: usize) -> anyhow::Result<()> {
    match std::env::var("FORCESWEEP_FAIL_AFTER_PNGS")
        .ok()
        .and_then(|v| v.parse::<usize>().ok())
    {
        Some(n) if written >= n => {
            bail!("stopped after {written} PNGs (FORCESWEEP_FAIL_AFTER_PNGS)")
        }
        _ => Ok(()),
    }
}

/// How `forcesweep render` and `sweep --png` draw a sweep directory.
#[derive(Debug, Clone)]
pub struct RenderOptions {
    pub cmap: Colormap,
    pub scale: Scale,
    /// Contour levels as multiples of each map's minimum (at most [`MAX_LEVELS`]).
    pub contours: Vec<f64>,
}

impl RenderOptions {
    /// Parses the flags' values; errors are neutral and name the key.
    pub fn parse(cmap: &str, log: bool, contours: &str) -> Result<RenderOptions, InputError> {
        let cmap = Colormap::parse(cmap)
            .ok_or_else(|| InputError::new("cmap", cmap, "expected viridis, magma or cividis"))?;
        let levels = crate::util::numbers("contours", contours, None)?;
        if levels.len() > MAX_LEVELS {
            return Err(InputError::new(
                "contours",
                contours,
                format!("at most {MAX_LEVELS} levels"),
            ));
        }
        Ok(RenderOptions {
            cmap,
            scale: if log { Scale::Log } else { Scale::Linear },
            contours: levels,
        })
    }
}

/// Draws every field of the sweep directory `dir` into `out` (see [`render_dir`]), on `gpu` or with the CPU
/// twin. Returns the files written.
pub fn draw_sweep_dir(
    dir: &Path,
    out: &Path,
    gpu: Option<&Gpu>,
    opts: &RenderOptions,
) -> anyhow::Result<Vec<PathBuf>> {
    let sd = SweepDir::open(dir)?;
    if sd.shape.len() < 2 {
        bail!(
            "{}: a heatmap needs at least two free joints (an arm of 4 or more links)",
            dir.display()
        );
    }
    let valid: u64 = sd
        .summary
        .results
        .iter()
        .flat_map(|p| p.plus.values().chain(p.minus.values()))
        .map(|s| s.valid_cells)
        .sum();
    if valid == 0 {
        bail!(
            "{}: no cell of the sweep lies in the redundant space 𝒜 (valid_cells = 0 in summary.json): nothing to draw",
            dir.display()
        );
    }
    std::fs::create_dir_all(out)?;
    let kernel = gpu.map(HeatmapKernel::new).transpose()?;
    let renderer = match &kernel {
        Some(k) => Renderer::Gpu(k),
        None => Renderer::Cpu,
    };
    let files = render_dir(&sd, out, &renderer, opts.cmap, opts.scale, &opts.contours)?;
    if files.is_empty() {
        bail!(
            "{}: no field files to draw (was the sweep run with --fields none?)",
            dir.display()
        );
    }
    Ok(files)
}
