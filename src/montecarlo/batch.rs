//! Execution of batches of disturbances: every rollout of each, on the GPU ([`crate::gpu::rollout`], one
//! kernel run for all strategies, as many batches at once as fill the device, each strategy's rollouts without
//! and with optimisation in groups of their own, dispatched with pipelines specialised for them so that no
//! workgroup mixes two) or on the f64 path ([`crate::sim`], rayon across rollouts), into rows of the table
//! and the saved trajectories. A diverging rollout is flagged (time and reason) and the rest of the batch goes on.

use indicatif::ProgressBar;
use rayon::prelude::*;

use super::chain_batch::chain_batch;
use super::study::{Disturbance, PlanarStudyArm, Rollout, Study, StudyArm};
use super::table::Row;
use crate::cpu::control::{Metric, PhiDot};
use crate::gpu::chain_rollout::ChainRolloutKernel;
use crate::gpu::rollout::{
    params, reason, GpuRolloutIn, GpuRolloutState, Group, RolloutKernel, Spec, FLAG_COMP_FRICTION,
    FLAG_DYN, FLAG_INERTIA, FLAG_PHI_DOT_ZERO,
};
use crate::gpu::Gpu;
use crate::sim::{step_at, InverseName, Sim, SimResult};

pub use super::outcome::SavedTrajectory;
use super::outcome::{
    grouped, outcome_row, slot_trajectory, trajectory_header, trajectory_line, trajectory_name,
    Job, KeyedTrajectory,
};

/// The rows of a run of rollouts, and the trajectories they save keyed by disturbance.
pub type Batch = anyhow::Result<(Vec<Row>, Vec<KeyedTrajectory>)>;

/// What runs a study's rollouts, as a [`crate::spec::ChunkEngine`] runs a sweep's cells: the GPU kernel of the
/// arm's family ([`RolloutKernel`] for planar arms, [`ChainRolloutKernel`] for chains) or the f64 path
/// ([`F64`]). The driver ([`run_batches`], `resume`) takes whichever [`Exec::new`] picks, through this trait.
pub trait RolloutEngine: Sync {
    /// Disturbances one run takes at once, the unit of work on the device (not the unit written to disk,
    /// `batch`): on the GPU as many as fill one dispatch of the device
    /// ([`crate::gpu::rollout::device_rollouts`], every strategy and side of a disturbance in it), on the f64
    /// path one batch.
    fn disturbances_per_run(&self, study: &Study) -> usize;
    /// Every rollout of `ds` (`save`: with the trajectories the study asks for): their rows, and the trajectories
    /// keyed by disturbance.
    fn run(&self, study: &Study, ds: &[Disturbance], bar: &ProgressBar, save: bool) -> Batch;
}

/// Disturbances that fill a kernel's `capacity` rollouts, every rollout of each in it.
fn per_dispatch(capacity: usize, study: &Study) -> usize {
    (capacity / study.variants(0).len().max(1)).max(1)
}

impl RolloutEngine for RolloutKernel<'_> {
    fn disturbances_per_run(&self, study: &Study) -> usize {
        per_dispatch(self.capacity(), study)
    }

    fn run(&self, study: &Study, ds: &[Disturbance], bar: &ProgressBar, save: bool) -> Batch {
        gpu_batch(study, ds, self, bar, save)
    }
}

impl RolloutEngine for ChainRolloutKernel<'_> {
    fn disturbances_per_run(&self, study: &Study) -> usize {
        per_dispatch(self.capacity(), study)
    }

    fn run(&self, study: &Study, ds: &[Disturbance], bar: &ProgressBar, save: bool) -> Batch {
        let StudyArm::Spatial(s) = &study.arm else {
            anyhow::bail!("the spatial rollout kernel runs the studies of spatial arms");
        };
        chain_batch(study, s, ds, self, (bar, save))
    }
}

/// The f64 path: every rollout on [`crate::sim`], rayon across rollouts.
pub struct F64;

impl RolloutEngine for F64 {
    fn disturbances_per_run(&self, study: &Study) -> usize {
        study.cfg.batch
    }

    fn run(&self, study: &Study, ds: &[Disturbance], bar: &ProgressBar, save: bool) -> Batch {
        cpu_batch(study, ds, bar, save)
    }
}

/// The engine of a study's run: the GPU kernel of its arm's family (built once per study), or the f64 path.
pub struct Exec<'g>(Box<dyn RolloutEngine + 'g>);

impl<'g> Exec<'g> {
    /// The GPU kernel for the study's arm family where there is a GPU, else the f64 path.
    pub fn new(study: &Study, gpu: Option<&'g Gpu>) -> anyhow::Result<Exec<'g>> {
        Ok(match gpu {
            Some(g) => Exec(study.arm.family().gpu_engine(g)?),
            None => Exec::f64(),
        })
    }

    /// The f64 path.
    pub fn f64() -> Exec<'static> {
        Exec(Box::new(F64))
    }

    /// [`RolloutEngine::disturbances_per_run`] of the engine.
    pub fn disturbances_per_run(&self, study: &Study) -> usize {
        self.0.disturbances_per_run(study)
    }
}

/// Runs the rollouts of disturbances `ks`: their rows sorted by index, and the trajectories they save.
pub fn run_batch(
    study: &Study,
    ks: &[usize],
    exec: &Exec,
    bar: &ProgressBar,
) -> anyhow::Result<(Vec<Row>, Vec<SavedTrajectory>)> {
    let mut out = run_batches(study, &[ks.to_vec()], exec, bar)?;
    Ok(out.pop().unwrap_or_default())
}

/// Runs several batches of disturbances in one run of `exec` (on the GPU, one kernel run: the device is
/// filled by all of them) and returns each batch's rows and trajectories, as [`run_batch`] gives them for that
/// batch alone (a rollout does not depend on what runs beside it).
pub fn run_batches(
    study: &Study,
    batches: &[Vec<usize>],
    exec: &Exec,
    bar: &ProgressBar,
) -> anyhow::Result<Vec<(Vec<Row>, Vec<SavedTrajectory>)>> {
    let ds: Vec<Disturbance> = batches
        .iter()
        .flatten()
        .map(|&k| study.disturbance(k))
        .collect::<anyhow::Result<_>>()?;
    let (rows, saved) = exec_batch(study, &ds, exec, (bar, true))?;
    let which: std::collections::HashMap<usize, usize> = batches
        .iter()
        .enumerate()
        .flat_map(|(i, ks)| ks.iter().map(move |&k| (k, i)))
        .collect();
    let mut out: Vec<(Vec<Row>, Vec<SavedTrajectory>)> =
        (0..batches.len()).map(|_| Default::default()).collect();
    for r in rows {
        out[which[&r.disturbance]].0.push(r);
    }
    for (k, t) in saved {
        out[which[&k]].1.push(t);
    }
    for (rows, _) in &mut out {
        rows.sort_by_key(|r| r.index);
    }
    Ok(out)
}

/// Runs the no-force baseline ([`Study::baseline`]): its rows (disturbance 0's indices), sorted by index; it
/// saves no trajectories.
pub fn run_baseline(study: &Study, exec: &Exec) -> anyhow::Result<Vec<Row>> {
    let ds = [study.baseline()?];
    let bar = ProgressBar::hidden();
    let (mut rows, _) = exec_batch(study, &ds, exec, (&bar, false))?;
    rows.sort_by_key(|r| r.index);
    Ok(rows)
}

/// Every rollout of `ds` on `exec` (`save`: with the trajectories the study asks for).
fn exec_batch(
    study: &Study,
    ds: &[Disturbance],
    exec: &Exec,
    (bar, save): (&ProgressBar, bool),
) -> anyhow::Result<(Vec<Row>, Vec<KeyedTrajectory>)> {
    exec.0.run(study, ds, bar, save)
}

/// Every rollout of `ds` in one kernel run: one group per strategy and side (the rollouts without optimisation,
/// then those with it), each dispatched with its own specialised pipeline, all of them advancing together.
fn gpu_batch(
    study: &Study,
    ds: &[Disturbance],
    kernel: &RolloutKernel,
    bar: &ProgressBar,
    save: bool,
) -> anyhow::Result<(Vec<Row>, Vec<KeyedTrajectory>)> {
    let StudyArm::Planar(PlanarStudyArm { templates, .. }) = &study.arm else {
        anyhow::bail!("the planar rollout kernel runs planar studies");
    };
    let every = study.cfg.trajectory_every;
    let traj_len = templates
        .iter()
        .map(|t| t.steps / every + 1)
        .max()
        .unwrap_or(1);
    let (inputs, jobs, groups, slots) = grouped(
        study,
        ds,
        save,
        |d, ii, o, slot| gpu_input(study, d, templates[ii].dt, o, gpu_flags(study, ii), slot),
        |ii, side, range| {
            let tmpl = &templates[ii];
            Ok(Group {
                spec: Spec::new(gpu_flags(study, ii), side, tmpl.controller.points.len()),
                range,
                params: params(tmpl, 0, every, traj_len)?,
            })
        },
    )?;
    let (states, traj) = kernel.run(&inputs, &groups, slots, bar)?;
    let mut rows = Vec::new();
    let mut saved = Vec::new();
    for (Job { d, rollout, slot }, (st, inp)) in jobs.into_iter().zip(states.iter().zip(&inputs)) {
        let tmpl = &templates[rollout.strategy];
        let r = gpu_row(study, tmpl, (d, rollout), st, inp);
        if let Some(slot) = slot {
            let text = slot_trajectory(
                &traj,
                (slot, traj_len),
                (st.diverged, st.div_step),
                (tmpl.steps, every, study.n()),
            );
            saved.push((
                d.k,
                (trajectory_name(d.k, &r.strategy, rollout.optimised), text),
            ));
        }
        rows.push(r);
    }
    Ok((rows, saved))
}

/// The kernel flags of strategy `ii`.
fn gpu_flags(study: &Study, ii: usize) -> u32 {
    let st = &study.strategies[ii];
    let mut flags = 0;
    if st.inverse == InverseName::Dyn {
        flags |= FLAG_DYN;
    }
    if study.cfg.controller.phi_dot == PhiDot::Zero {
        flags |= FLAG_PHI_DOT_ZERO;
    }
    if st.compensate_friction {
        flags |= FLAG_COMP_FRICTION;
    }
    if st.metric == Metric::Inertia {
        flags |= FLAG_INERTIA;
    }
    flags
}

/// The kernel input of one rollout.
fn gpu_input(
    study: &Study,
    d: &Disturbance,
    dt: f64,
    o: bool,
    flags: u32,
    slot: Option<usize>,
) -> GpuRolloutIn {
    let mut q0 = [0f32; crate::gpu::MAX_LINKS];
    for (a, b) in q0.iter_mut().zip(&d.q0) {
        *a = *b as f32;
    }
    GpuRolloutIn {
        q0,
        fx: d.force[0] as f32,
        fy: d.force[1] as f32,
        link: d.at.link() as u32,
        dist: d.at.dist() as f32,
        on: step_at(d.onset, dt) as u32,
        off: d.off.map_or(u32::MAX, |o| step_at(o, dt) as u32),
        kg: if o { study.cfg.kg as f32 } else { 0.0 },
        kg_on: step_at(study.cfg.kg_on, dt) as u32,
        flags,
        traj_slot: slot.map_or(crate::gpu::rollout::NO_TRAJ_SLOT, |s| s as u32),
        _pad0: 0,
        _pad1: 0,
    }
}

/// The row of a GPU rollout from its final state.
fn gpu_row(
    study: &Study,
    tmpl: &Sim,
    (d, rollout): (&Disturbance, Rollout),
    st: &GpuRolloutState,
    inp: &GpuRolloutIn,
) -> Row {
    outcome_row(
        Row::base(study, d, rollout),
        (tmpl.steps, tmpl.dt),
        &st.into(),
        [inp.on, inp.kg_on, inp.off],
        |c| reason(c).map(|d| d.to_string()).unwrap_or_default(),
    )
}

fn cpu_batch(
    study: &Study,
    ds: &[Disturbance],
    bar: &ProgressBar,
    save: bool,
) -> anyhow::Result<(Vec<Row>, Vec<KeyedTrajectory>)> {
    let jobs: Vec<(&Disturbance, Rollout)> = ds
        .iter()
        .flat_map(|d| study.variants(d.k).into_iter().map(move |r| (d, r)))
        .collect();
    let out: Vec<(Row, Option<SavedTrajectory>)> = jobs
        .par_iter()
        .map(|&job| cpu_rollout(study, job, bar, save))
        .collect::<anyhow::Result<_>>()?;
    let mut rows = Vec::new();
    let mut saved = Vec::new();
    for (r, s) in out {
        saved.extend(s.map(|t| (r.disturbance, t)));
        rows.push(r);
    }
    Ok((rows, saved))
}

/// One rollout on the f64 path: its row and, if its disturbance saves them, its trajectory.
fn cpu_rollout(
    study: &Study,
    (d, rollout): (&Disturbance, Rollout),
    bar: &ProgressBar,
    save: bool,
) -> anyhow::Result<(Row, Option<SavedTrajectory>)> {
    let o = rollout.optimised;
    let every = study.cfg.trajectory_every;
    let res = study.arm.family().rollout_f64(study, d, rollout, every)?;
    bar.inc(res.steps as u64);
    let r = cpu_row(study, (d, rollout), &res);
    let saved = (save && study.cfg.save_trajectories.contains(&d.k)).then(|| {
        let mut text = trajectory_header(study.n());
        for row in &res.rows {
            let mut v = vec![row.t, row.e_norm, row.s];
            v.extend(&row.q);
            text += &trajectory_line(&v);
        }
        (trajectory_name(d.k, &r.strategy, o), text)
    });
    Ok((r, saved))
}

/// The row of an f64 rollout from its result (the samples at the switches give ‖e‖ and s there).
fn cpu_row(study: &Study, (d, rollout): (&Disturbance, Rollout), res: &SimResult) -> Row {
    let mut r = Row::base(study, d, rollout);
    r.max_e = res.max_e_norm;
    r.t_max_e = res.t_max_e_norm;
    r.rms_e = res.rms_e_norm;
    let by = |prefix: &str| res.samples.iter().find(|s| s.what.starts_with(prefix));
    for (j, key) in ["force 1 on", "k_g =", "force 1 off", "end"]
        .iter()
        .enumerate()
    {
        if let Some(s) = by(key) {
            r.e_at[j] = s.e_norm;
            r.s_at[j] = s.s;
        }
    }
    r.final_e = r.e_at[3];
    if let Some(dv) = &res.diverged {
        r.diverged = true;
        r.diverged_t = dv.t;
        r.reason = dv.reason.clone();
    }
    if let Some(l) = res.limit {
        r.limit_joint = l.joint + 1;
        r.limit_t = l.t;
    }
    r
}
