//! The output directory of a study: `rollouts.csv`, `rollouts.npy`, `baseline.csv` (the no-force baseline's
//! rollouts, in the columns of `rollouts.csv`), `summary.json`, `config.toml`,
//! `trajectories/` and the figures (drawn by [`crate::render::mcfig`] from numbers computed here), `run.json`
//! (timing and device, kept apart from the results, which stay a pure function of the study), and the report of
//! `forcesweep montecarlo` on stderr.

use std::path::Path;

use super::batch::SavedTrajectory;
use super::study::Study;
use super::summary::{
    finished_ratios, ratio_map, spatial_ratio_map, summary, upper_median, RatioHistogram, MAP_BINS,
    SPATIAL_ELEVATION_BINS,
};
use super::table::{rows_csv, rows_npy, Row};
use crate::render::mcfig::{ratio_histogram, RatioHistogramFigure, RatioMapFigure};
use crate::util::write_atomic;

/// Writes a study's outputs into `dir` (rows sorted by index): rollouts.csv, rollouts.npy, baseline.csv,
/// summary.json, config.toml, trajectories/ and the PNGs. `devices`: where the rows were computed; more than one
/// kind (allowed by `--allow-mixed-devices`) is said in `summary.json`'s `mixed_devices`.
pub fn write_outputs(
    dir: &Path,
    study: &Study,
    rows: &[Row],
    baseline: &[Row],
    saved: &[SavedTrajectory],
    shard: Option<(usize, usize)>,
    devices: &[String],
) -> anyhow::Result<()> {
    let n = study.table();
    // a file arm is copied beside the config, which names the copy: the directory repeats its run from anywhere
    let recorded = study.cfg.recorded();
    if recorded.arm != study.cfg.arm {
        let bytes = match study.planar() {
            Some(model) => model.to_toml().into_bytes(),
            None => std::fs::read(&study.cfg.arm)
                .map_err(|e| anyhow::anyhow!("arm {}: cannot read: {e}", study.cfg.arm))?,
        };
        write_atomic(&dir.join(&recorded.arm), &bytes)?;
    }
    write_atomic(&dir.join("rollouts.csv"), rows_csv(rows, n).as_bytes())?;
    write_atomic(&dir.join("rollouts.npy"), &rows_npy(rows, n)?)?;
    write_atomic(&dir.join("baseline.csv"), rows_csv(baseline, n).as_bytes())?;
    let mut s = summary(&recorded, rows, baseline, shard);
    let mixed = crate::util::provenance::device_kinds(devices).len() > 1;
    s.mixed_devices = mixed.then(|| devices.to_vec());
    write_atomic(&dir.join("summary.json"), s.to_json()?.as_bytes())?;
    write_atomic(
        &dir.join("config.toml"),
        toml::to_string(&recorded)?.as_bytes(),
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

/// Writes `hist_ratio_{strategy}.png` and `map_ratio_{strategy}.png` for every strategy of the study.
pub fn figures(dir: &Path, study: &Study, rows: &[Row]) -> anyhow::Result<()> {
    let cfg = &study.cfg;
    for st in &study.strategies {
        let name = st.name.as_str();
        let ratios = finished_ratios(rows, name);
        let values: Vec<f64> = ratios.iter().map(|x| x.0).collect();
        let hist = RatioHistogram::of(&values);
        let figure = RatioHistogramFigure {
            lo: hist.lo,
            hi: hist.hi,
            counts: hist.clamped_counts(),
            below: hist.below,
            above: hist.above,
            total: values.len(),
            worse: values.iter().filter(|x| **x > 1.0).count(),
            median: upper_median(values),
            inverse_label: st.label(),
            note: format!(
                "study: {} s, k_g = {} from {} s",
                cfg.duration, cfg.kg, cfg.kg_on
            ),
        };
        ratio_histogram(&figure).save(&dir.join(format!("hist_ratio_{name}.png")))?;
        let map = map_figure(study, &ratios, st.label());
        crate::render::mcfig::ratio_map(&map)?.save(&dir.join(format!("map_ratio_{name}.png")))?;
    }
    Ok(())
}

/// The map of the median ratio: over force direction × position along the arm (planar), or over the force's
/// elevation × its link (spatial: the direction of a push in space has no one angle; its elevation says whether
/// it pushes with gravity or against it).
fn map_figure(study: &Study, ratios: &[(f64, &Row)], inverse_label: String) -> RatioMapFigure {
    match study.planar() {
        Some(model) => {
            let (ni, nj) = MAP_BINS;
            let reach = model.reach();
            let joints = model.links[..model.n() - 1]
                .iter()
                .scan(0.0, |acc, l| {
                    *acc += l.length;
                    Some(*acc)
                })
                .collect();
            RatioMapFigure {
                values: ratio_map(ratios, model),
                ni,
                nj,
                x: (180.0 / ni as f64, 360.0 - 180.0 / ni as f64),
                y: (reach / (2 * nj) as f64, reach - reach / (2 * nj) as f64),
                joints,
                inverse_label,
                x_label: "direction of F_{0} (degrees from +x)".into(),
                y_label: "A_{F}: distance from the base along the arm (m)".into(),
                contour: true,
            }
        }
        None => {
            let n = study.n();
            let ni = SPATIAL_ELEVATION_BINS;
            let half = 90.0 / ni as f64;
            RatioMapFigure {
                values: spatial_ratio_map(ratios, n),
                ni,
                nj: n,
                x: (-90.0 + half, 90.0 - half),
                y: (1.0, n as f64),
                joints: (1..n).map(|k| k as f64 + 0.5).collect(),
                inverse_label,
                x_label: "elevation of F_{0} above the horizontal (degrees)".into(),
                y_label: "link of A_{F} (1 = the base's)".into(),
                contour: false,
            }
        }
    }
}
