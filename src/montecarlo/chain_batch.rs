//! A batch of a URDF arm's study on the GPU ([`crate::gpu::chain_rollout`]): every rollout of the disturbances in
//! one kernel run, each strategy's rollouts without and with optimisation in groups of their own with pipelines
//! specialised for them (as the planar batch, [`super::batch`]), into rows — the joint-limit flag included —
//! and the saved trajectories.

use indicatif::ProgressBar;

use super::disturbance::{Disturbance, ForcePoint, SpatialStudyArm};
use super::outcome::{
    grouped, outcome_row, slot_trajectory, trajectory_name, Job, KeyedTrajectory,
};
use super::study::{Rollout, Study};
use super::table::Row;
use crate::gpu::chain_rollout::{
    flags, params, reason, ChainGroup, ChainRolloutKernel, GpuChainRolloutIn, GpuChainRolloutState,
    Spec, NO_LIMIT, NO_TRAJ_SLOT,
};
use crate::sim::step_at;

/// Every rollout of `ds` in one kernel run (`save`: write the trajectories the study asks for).
pub fn chain_batch(
    study: &Study,
    s: &SpatialStudyArm,
    ds: &[Disturbance],
    kernel: &ChainRolloutKernel,
    (bar, save): (&ProgressBar, bool),
) -> anyhow::Result<(Vec<Row>, Vec<KeyedTrajectory>)> {
    let every = study.cfg.trajectory_every;
    let traj_len = study.steps() / every + 1;
    let (inputs, jobs, groups, slots) = grouped(
        study,
        ds,
        save,
        |d, _, o, slot| chain_input(study, d, o, slot),
        |ii, side, range| {
            let tmpl = &s.templates[ii];
            Ok(ChainGroup {
                spec: Spec::new(flags(&tmpl.controller), side, tmpl.controller.points.len()),
                range,
                params: params(tmpl, 0, every, traj_len)?,
            })
        },
    )?;
    let (states, traj) = kernel.run(&inputs, &groups, slots, bar)?;
    let mut rows = Vec::with_capacity(jobs.len());
    let mut saved = Vec::new();
    for (Job { d, rollout, slot }, (st, inp)) in jobs.into_iter().zip(states.iter().zip(&inputs)) {
        let r = chain_row(study, (d, rollout), st, inp);
        if let Some(slot) = slot {
            let text = slot_trajectory(
                &traj,
                (slot, traj_len),
                (st.diverged, st.div_step),
                (study.steps(), every, study.n()),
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

/// The kernel input of one rollout (its switches in steps, as the f64 path's `step_at` puts them).
fn chain_input(study: &Study, d: &Disturbance, o: bool, slot: Option<usize>) -> GpuChainRolloutIn {
    let ForcePoint::Spatial { point, .. } = d.at else {
        unreachable!("a spatial study's disturbances act at chain points");
    };
    let dt = study.dt();
    let mut q0 = [0f32; crate::gpu::MAX_LINKS];
    for (a, b) in q0.iter_mut().zip(&d.q0) {
        *a = *b as f32;
    }
    let f = d.force.map(|v| v as f32);
    let p = point.offset.map(|v| v as f32);
    GpuChainRolloutIn {
        q0,
        force: [f[0], f[1], f[2], 0.0],
        offset: [p[0], p[1], p[2], 0.0],
        body: point.body as u32,
        on: step_at(d.onset, dt) as u32,
        off: d.off.map_or(u32::MAX, |o| step_at(o, dt) as u32),
        kg: if o { study.cfg.kg as f32 } else { 0.0 },
        kg_on: step_at(study.cfg.kg_on, dt) as u32,
        traj_slot: slot.map_or(NO_TRAJ_SLOT, |s| s as u32),
        _pad0: 0,
        _pad1: 0,
    }
}

/// The row of a rollout from its final state, with where it first left its joint limits.
fn chain_row(
    study: &Study,
    (d, rollout): (&Disturbance, Rollout),
    st: &GpuChainRolloutState,
    inp: &GpuChainRolloutIn,
) -> Row {
    let dt = study.dt();
    let mut r = outcome_row(
        Row::base(study, d, rollout),
        (study.steps(), dt),
        &st.into(),
        [inp.on, inp.kg_on, inp.off],
        |c| reason(c).map(|d| d.to_string()).unwrap_or_default(),
    );
    if st.limit_joint != NO_LIMIT {
        r.limit_joint = st.limit_joint as usize + 1;
        r.limit_t = st.limit_step as f64 * dt;
    }
    r
}
