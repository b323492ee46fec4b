//! The top of a study's run (`forcesweep montecarlo`): run it into its directory ([`run_study`]), record where
//! and how long it ran in `run.json` ([`RunRecord`]), and report the summary on stderr.

use std::path::Path;

use super::resume::run_study;
pub use super::resume::RunMode;
pub use super::run::RunRecord;
use super::study::Study;
use super::summary::StudySummary;
use crate::gpu::Gpu;
use crate::util::budget::Needs;

/// One line per strategy of a study's summary (stderr of `forcesweep montecarlo`).
pub fn report(s: &StudySummary) {
    for (inv, v) in &s.by_inverse {
        let p50 =
            |q: &std::collections::BTreeMap<String, f64>| q.get("p50").copied().unwrap_or(f64::NAN);
        eprintln!(
            "{inv}: {} pairs; median max ‖e‖ without {:.4} m, with {:.4} m; optimisation worse in {:.1} %, lowered s in {:.1} %; no-force baseline max ‖e‖ with {:.4} m; diverged {} / {}",
            v.pairs,
            p50(&v.without.max_e),
            p50(&v.with.max_e),
            100.0 * v.fraction_worse.unwrap_or(f64::NAN),
            100.0 * v.s_lowered_fraction.unwrap_or(f64::NAN),
            v.baseline
                .with
                .as_ref()
                .and_then(|b| b.max_e)
                .unwrap_or(f64::NAN),
            v.without.diverged,
            v.with.diverged,
        );
    }
}

/// `forcesweep montecarlo`: runs a study into `out` (see [`run_study`]: its `run.json` is written with it) and
/// reports the summary; `device` names where it runs.
pub fn run_and_report(
    study: &Study,
    out: &Path,
    gpu: Option<&Gpu>,
    device: &str,
    shard: Option<(usize, usize)>,
    mode: RunMode,
) -> anyhow::Result<()> {
    crate::gpu::check_gpu_arm(gpu, study.n(), &study.cfg.arm)?;
    // the files: before any batch runs, against the free space where they go
    let needs = study.cfg.needs(study.n(), study.cfg.steps()?);
    Needs { memory: 0, ..needs }.check("rollouts", study.cfg.rollouts, "the study", Some(out))?;
    let run = run_study(study, out, gpu, device, shard, mode)?;
    let s = StudySummary::read(out)?;
    report(&s);
    if run.mixed_devices {
        eprintln!(
            "notice: the study's rows come from {} devices (--allow-mixed-devices): {}",
            run.devices.len(),
            run.devices.join("; ")
        );
    }
    eprintln!(
        "montecarlo: {} rollouts in {:.1} s on {device} → {}",
        s.rollouts,
        run.elapsed_s,
        out.display()
    );
    Ok(())
}
