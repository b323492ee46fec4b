//! Writing output directories: the layer above the drivers (`sweep`, `sim`, `montecarlo`), the GPU kernels and
//! the pictures (`render`) that puts their results into files (a store may run a sweep to draw a figure).
//!
//! - [`sweep`]: a sweep's directory; [`sweep_engine`] picks the engine a run uses (GPU kernel or f64 reference)
//!   and [`device`] names the device recorded beside every output;
//! - [`sim`]: the output directories of closed-loop runs (`simulate`, and Figs. 11–13 of `paper`);
//! - [`eval`]: the text form of an evaluation.

pub mod eval;
pub mod manifold;
pub mod sim;
pub mod sweep;
pub mod sweep_figures;

use crate::gpu::sweep::SweepKernel;
use crate::gpu::Gpu;
use crate::spec::manifold::{ManifoldEngine, ManifoldSpec};
use crate::spec::{ChunkEngine, SweepSpec};
use crate::sweep::manifold::reference::Twin;
use crate::sweep::reference::Reference;
use crate::util::atomic::AtomicDir;
use anyhow::Context;

/// The engine of a sweep: the WGSL kernel on `gpu`, or the f64 reference without one. `aux` asks the kernel for
/// the valid masks and solved joints (the reference always computes them).
pub fn sweep_engine<'g>(
    gpu: Option<&'g Gpu>,
    spec: &SweepSpec,
    aux: bool,
) -> anyhow::Result<Box<dyn ChunkEngine + 'g>> {
    Ok(match gpu {
        Some(g) => Box::new(SweepKernel::new(g, spec, aux)?),
        None => Box::new(Reference::new(spec)),
    })
}

/// The engine of a capability map: the WGSL kernel on `gpu`, or the f64 twin without one.
pub fn capability_engine<'g>(
    gpu: Option<&'g Gpu>,
    spec: &crate::spec::capability::CapabilitySpec,
) -> anyhow::Result<Box<dyn crate::spec::capability::CapabilityEngine + 'g>> {
    Ok(match gpu {
        Some(g) => Box::new(crate::gpu::capability::CapabilityKernel::new(g, spec)?),
        None => Box::new(crate::capability::twin::Twin::new(spec)),
    })
}

/// The engine of a spatial arm's manifold sweep and the device it runs on, in words: the WGSL kernel on `gpu`,
/// or the f64 twin ([`crate::sweep::manifold::reference::Twin`]) without one.
pub fn manifold_engine<'g>(
    gpu: Option<&'g Gpu>,
    spec: &ManifoldSpec,
) -> anyhow::Result<(Box<dyn ManifoldEngine + 'g>, String)> {
    Ok(match gpu {
        Some(g) => (
            Box::new(crate::gpu::manifold::ManifoldKernel::new(g, spec)?),
            g.describe(),
        ),
        None => (Box::new(Twin::new()), cpu_twin_device()),
    })
}

/// How the f64 twin of a manifold sweep describes itself.
pub fn cpu_twin_device() -> String {
    format!(
        "cpu: f64 twin (nalgebra), rayon on {} threads",
        rayon::current_num_threads()
    )
}

/// How the CPU path describes itself in summaries.
pub fn cpu_device() -> String {
    format!(
        "cpu: f64 reference (nalgebra), rayon on {} threads",
        rayon::current_num_threads()
    )
}

/// The device a run uses, in words, as recorded beside its outputs.
pub fn device(gpu: Option<&Gpu>) -> String {
    gpu.map_or_else(cpu_device, Gpu::describe)
}

/// The PNGs `render` would write into `out` for the sweep directory `dir`: `X.png` for every field `X.npy`
/// (`{branch}_{measure}_p{k}`) and the ψ panel `panel_psi_{branch}_p{k}.png` for every `{branch}_psi_pinv_p{k}`.
fn render_targets(dir: &std::path::Path, out: &std::path::Path) -> Vec<std::path::PathBuf> {
    let mut names = Vec::new();
    for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some(stem) = name.strip_suffix(".npy") else {
            continue;
        };
        let Some((head, k)) = stem.rsplit_once("_p") else {
            continue;
        };
        if k.is_empty() || !k.bytes().all(|b| b.is_ascii_digit()) {
            continue;
        }
        names.push(format!("{stem}.png"));
        if let Some(branch) = head.strip_suffix("_psi_pinv") {
            names.push(format!("panel_psi_{branch}_p{k}.png"));
        }
    }
    names.sort();
    names.into_iter().map(|n| out.join(n)).collect()
}

/// Checks `render`'s output before any drawing: `out` is not a file, and without `overwrite` none of the PNGs it
/// would write is there already. Cleans the temporary files of renders killed there.
pub fn check_render_out(
    dir: &std::path::Path,
    out: &std::path::Path,
    overwrite: bool,
) -> anyhow::Result<()> {
    crate::util::check_out_dir(out)?;
    for t in render_targets(dir, out) {
        crate::util::atomic::remove_stale_partials(&t);
        if !overwrite && t.exists() {
            anyhow::bail!(
                "{}: already exists (add --overwrite to replace the PNGs)",
                t.display()
            );
        }
    }
    Ok(())
}

/// `forcesweep render`: the PNGs of the sweep in `dir` into `out` ([`check_render_out`] first). They are drawn
/// into a hidden staging directory beside `out` (`.OUT.render.partial-PID`, an [`AtomicDir`]: locked, removed by
/// an interrupt and, after a kill, by the next run) and moved into `out` together only once every one is drawn,
/// so an interrupted or disk-full render leaves none of its PNGs in `out` to block its retry.
pub fn render_to_dir(
    dir: &std::path::Path,
    out: &std::path::Path,
    gpu: Option<&Gpu>,
    opts: &crate::store::sweep_figures::RenderOptions,
    overwrite: bool,
) -> anyhow::Result<Vec<std::path::PathBuf>> {
    check_render_out(dir, out, overwrite)?;
    let name = out
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    let parent = out.parent().filter(|p| !p.as_os_str().is_empty());
    let stage_target = parent
        .unwrap_or(std::path::Path::new("."))
        .join(format!("{name}.render"));
    let stage = AtomicDir::create(&stage_target, true)?;
    let drawn = crate::store::sweep_figures::draw_sweep_dir(dir, stage.path(), gpu, opts)?;
    std::fs::create_dir_all(out)?;
    let mut files = Vec::with_capacity(drawn.len());
    crate::util::interrupt::critical(|| -> anyhow::Result<()> {
        for f in &drawn {
            let to = out.join(f.file_name().unwrap_or_default());
            std::fs::rename(f, &to)
                .with_context(|| format!("cannot move {} into {}", f.display(), out.display()))?;
            files.push(to);
        }
        Ok(())
    })?;
    // the staging directory, empty now, goes with `stage`
    drop(stage);
    Ok(files)
}
