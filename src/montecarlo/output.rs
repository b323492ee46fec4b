//! The output directory of a study: `rollouts.csv`, `rollouts.npy`, `summary.json`, `config.toml`,
//! `trajectories/` and the figures (drawn by [`crate::render::mcfig`] from numbers computed here), `run.json`
//! (timing and device, kept apart from the results, which stay a pure function of the study), and the report of
//! `forcesweep montecarlo` on stderr.

use std::path::Path;
use std::time::Instant;

use serde::Serialize;

use super::batch::SavedTrajectory;
use super::resume::run_study;
use super::study::Study;
use super::summary::{
    finished_ratios, ratio_map, summary, upper_median, RatioHistogram, StudySummary, MAP_BINS,
};
use super::table::{rows_csv, rows_npy, Row};
use crate::gpu::Gpu;
use crate::render::mcfig::{ratio_histogram, RatioHistogramFigure, RatioMapFigure};
use crate::util::write_atomic;

/// Writes a study's outputs into `dir` (rows sorted by index): rollouts.csv, rollouts.npy, summary.json,
/// config.toml, trajectories/ and the PNGs.
pub fn write_outputs(
    dir: &Path,
    study: &Study,
    rows: &[Row],
    saved: &[SavedTrajectory],
    shard: Option<(usize, usize)>,
) -> anyhow::Result<()> {
    let n = study.model.n();
    write_atomic(&dir.join("rollouts.csv"), rows_csv(rows, n).as_bytes())?;
    write_atomic(&dir.join("rollouts.npy"), &rows_npy(rows)?)?;
    write_atomic(
        &dir.join("summary.json"),
        summary(&study.cfg, rows, shard).to_json()?.as_bytes(),
    )?;
    write_atomic(
        &dir.join("config.toml"),
        toml::to_string(&study.cfg)?.as_bytes(),
    )?;
    if !saved.is_empty() {
        let t = dir.join("trajectories");
        std::fs::create_dir_all(&t)?;
        for (name, text) in saved {
            write_atomic(&t.join(name), text.as_bytes())?;
        }
    }
    figures(dir, study, rows)
}

/// The inverse as the figures' titles write it.
fn inverse_label(name: &str) -> &'static str {
    if name == "dyn" {
        "J\\bar"
    } else {
        "J^{+}"
    }
}

/// Writes `hist_ratio_{inverse}.png` and `map_ratio_{inverse}.png` for every inverse of the study.
pub fn figures(dir: &Path, study: &Study, rows: &[Row]) -> anyhow::Result<()> {
    let cfg = &study.cfg;
    let model = &study.model;
    for inv in &cfg.inverses {
        let name = inv.as_str();
        let ratios = finished_ratios(rows, name);
        let values: Vec<f64> = ratios.iter().map(|x| x.0).collect();
        let hist = RatioHistogram::of(&values);
        let figure = RatioHistogramFigure {
            lo: hist.lo,
            hi: hist.hi,
            counts: hist.clamped_counts(),
            total: values.len(),
            worse: values.iter().filter(|x| **x > 1.0).count(),
            median: upper_median(values),
            inverse_label: inverse_label(name).into(),
            note: format!(
                "study: {} s, k_g = {} from {} s",
                cfg.duration, cfg.kg, cfg.kg_on
            ),
        };
        ratio_histogram(&figure).save(&dir.join(format!("hist_ratio_{name}.png")))?;
        let (ni, nj) = MAP_BINS;
        let reach = model.reach();
        let joints = model.links[..model.n() - 1]
            .iter()
            .scan(0.0, |acc, l| {
                *acc += l.length;
                Some(*acc)
            })
            .collect();
        let map = RatioMapFigure {
            values: ratio_map(&ratios, model),
            ni,
            nj,
            x: (180.0 / ni as f64, 360.0 - 180.0 / ni as f64),
            y: (reach / (2 * nj) as f64, reach - reach / (2 * nj) as f64),
            joints,
            inverse_label: inverse_label(name).into(),
        };
        crate::render::mcfig::ratio_map(&map)?.save(&dir.join(format!("map_ratio_{name}.png")))?;
    }
    Ok(())
}

/// `run.json`: how a study's outputs were made (beside them; the compare of two runs masks it).
#[derive(Debug, Clone, Serialize)]
pub struct RunRecord {
    pub device: String,
    pub elapsed_s: f64,
    pub rollout_steps: f64,
    pub steps_per_s: f64,
    pub command: Vec<String>,
    pub resumed: bool,
}

/// One line per inverse of a study's summary (stderr of `forcesweep montecarlo`).
pub fn report(s: &StudySummary) {
    for (inv, v) in &s.by_inverse {
        let p50 =
            |q: &std::collections::BTreeMap<String, f64>| q.get("p50").copied().unwrap_or(f64::NAN);
        eprintln!(
            "{inv}: {} pairs; median max ‖e‖ without {:.4} m, with {:.4} m; optimisation worse in {:.1} % ; diverged {} / {}",
            v.pairs,
            p50(&v.without.max_e),
            p50(&v.with.max_e),
            100.0 * v.fraction_worse.unwrap_or(f64::NAN),
            v.without.diverged,
            v.with.diverged,
        );
    }
}

/// `forcesweep montecarlo`: runs a study into `out` (see [`run_study`]), writes `run.json` beside its results
/// and reports the summary; `device` names where it ran.
pub fn run_and_report(
    study: &Study,
    out: &Path,
    gpu: Option<&Gpu>,
    device: &str,
    shard: Option<(usize, usize)>,
    resume: bool,
    force: bool,
) -> anyhow::Result<()> {
    let t0 = Instant::now();
    let rows = run_study(study, out, gpu, shard, resume, force, true)?;
    let elapsed = t0.elapsed().as_secs_f64();
    let steps: f64 = rows.len() as f64 * (study.templates[0].steps as f64 + 1.0);
    let run = RunRecord {
        device: device.to_string(),
        elapsed_s: elapsed,
        rollout_steps: steps,
        steps_per_s: steps / elapsed.max(1e-9),
        command: std::env::args().collect(),
        resumed: resume,
    };
    write_atomic(
        &out.join("run.json"),
        serde_json::to_string_pretty(&serde_json::to_value(&run)?)?.as_bytes(),
    )?;
    report(&StudySummary::read(out)?);
    eprintln!(
        "montecarlo: {} rollouts in {elapsed:.1} s on {device} → {}",
        rows.len(),
        out.display()
    );
    Ok(())
}
