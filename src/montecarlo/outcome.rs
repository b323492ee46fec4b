//! What both GPU kernels' batches share: a rollout's [`Outcome`] (the statistics a kernel's final state
//! holds) turned into its row, and the saved trajectories' file names and CSV text.

use std::fmt::Display;

use super::disturbance::Disturbance;
use super::study::{Rollout, Study};
use super::table::Row;
use crate::gpu::chain_rollout::GpuChainRolloutState;
use crate::gpu::rollout::GpuRolloutState;

/// A saved trajectory: (file name, CSV text).
pub type SavedTrajectory = (String, String);

/// What a GPU kernel's final state says of a rollout (both kernels' states carry these).
pub struct Outcome {
    pub diverged: u32,
    pub div_step: u32,
    pub max_e: f32,
    pub max_step: u32,
    pub sum_e2: f32,
    pub e_at: [f32; 4],
    pub s_at: [f32; 4],
}

/// The outcome of either kernel's state (their fields have the same names).
macro_rules! outcome_of {
    ($($state:ty),*) => {$(
        impl From<&$state> for Outcome {
            fn from(st: &$state) -> Outcome {
                Outcome {
                    diverged: st.diverged,
                    div_step: st.div_step,
                    max_e: st.max_e,
                    max_step: st.max_step,
                    sum_e2: st.sum_e2,
                    e_at: st.e_at,
                    s_at: st.s_at,
                }
            }
        }
    )*};
}

outcome_of!(GpuRolloutState, GpuChainRolloutState);

/// A rollout of a GPU batch: its disturbance, (index, strategy, optimised) and its trajectory slot.
pub struct Job<'d> {
    pub d: &'d Disturbance,
    pub rollout: Rollout,
    /// The rollout's trajectory slot, where it saves one.
    pub slot: Option<usize>,
}

/// A GPU batch's inputs, its jobs in input order, its groups and the trajectory slots it uses.
pub type Grouped<'d, I, G> = (Vec<I>, Vec<Job<'d>>, Vec<G>, usize);

/// The inputs of the rollouts of `ds` in the groups the kernels dispatch: per strategy, its rollouts without and
/// then with optimisation, each side a run of consecutive inputs. `input(d, strategy, optimised, slot)` makes
/// one input; `group(strategy, optimised, range)` the group of a strategy's side; a rollout whose disturbance
/// saves its trajectory (and `save`) gets the next slot.
pub fn grouped<'d, I, G>(
    study: &Study,
    ds: &'d [Disturbance],
    save: bool,
    mut input: impl FnMut(&Disturbance, usize, bool, Option<usize>) -> I,
    mut group: impl FnMut(usize, bool, std::ops::Range<usize>) -> anyhow::Result<G>,
) -> anyhow::Result<Grouped<'d, I, G>> {
    let (mut inputs, mut jobs, mut groups, mut slots) = (Vec::new(), Vec::new(), Vec::new(), 0);
    for ii in 0..study.strategies.len() {
        for side in [false, true] {
            let start = inputs.len();
            for d in ds {
                for rollout in study.variants(d.k) {
                    let o = rollout.optimised;
                    if rollout.strategy != ii || o != side {
                        continue;
                    }
                    let save = save && study.cfg.save_trajectories.contains(&d.k);
                    let slot = save.then_some(slots);
                    inputs.push(input(d, ii, o, slot));
                    jobs.push(Job { d, rollout, slot });
                    slots += save as usize;
                }
            }
            groups.push(group(ii, side, start..inputs.len())?);
        }
    }
    Ok((inputs, jobs, groups, slots))
}

/// The row of a GPU rollout from its outcome: `steps` and `dt` of its run, `at_steps` the steps of the force's
/// onset, the k_g step and the force's end, `reason` the kernel's divergence codes as text.
pub fn outcome_row(
    mut r: Row,
    (steps, dt): (usize, f64),
    st: &Outcome,
    at_steps: [u32; 3],
    reason: impl Fn(u32) -> String,
) -> Row {
    let evaluated = if st.diverged != 0 {
        st.div_step as f64
    } else {
        steps as f64 + 1.0
    };
    r.max_e = st.max_e as f64;
    r.t_max_e = st.max_step as f64 * dt;
    r.rms_e = (st.sum_e2 as f64 / evaluated.max(1.0)).sqrt();
    let reached = |step: u32| st.diverged == 0 || step < st.div_step;
    let at_steps = [at_steps[0], at_steps[1], at_steps[2], steps as u32];
    for j in 0..4 {
        if at_steps[j] as usize <= steps && reached(at_steps[j]) && (j < 3 || st.diverged == 0) {
            r.e_at[j] = st.e_at[j] as f64;
            r.s_at[j] = st.s_at[j] as f64;
        }
    }
    r.final_e = r.e_at[3];
    if st.diverged != 0 {
        r.diverged = true;
        r.diverged_t = st.div_step as f64 * dt;
        r.reason = reason(st.diverged);
    }
    r
}

/// The CSV text of the trajectory in `slot` of a kernel's trajectory buffer (up to where it diverged: its
/// divergence code and step in `diverged`; `steps` of the run, one sample of 3 + n floats every `every`).
pub fn slot_trajectory(
    traj: &[f32],
    (slot, traj_len): (usize, usize),
    diverged: (u32, u32),
    (steps, every, n): (usize, usize, usize),
) -> String {
    let w = 3 + n;
    let mut text = trajectory_header(n);
    let last = if diverged.0 != 0 {
        diverged.1 as usize
    } else {
        steps
    };
    for k in 0..=(last / every).min(traj_len - 1) {
        text += &trajectory_line(&traj[(slot * traj_len + k) * w..][..w]);
    }
    text
}

/// The file name of a saved trajectory.
pub fn trajectory_name(k: usize, strategy: &str, optimised: bool) -> String {
    let side = if optimised { "with" } else { "without" };
    format!("d{k:06}_{strategy}_{side}.csv")
}

/// The header of a saved trajectory: t, ‖e‖, s, q1…qn.
pub fn trajectory_header(n: usize) -> String {
    let mut h = String::from("t,e_norm,s");
    for i in 1..=n {
        h += &format!(",q{i}");
    }
    h + "\n"
}

/// One line of a saved trajectory (f32 samples of the GPU are written as f32).
pub fn trajectory_line<T: Display>(v: &[T]) -> String {
    let mut line = v
        .iter()
        .map(|x| format!("{x}"))
        .collect::<Vec<_>>()
        .join(",");
    line.push('\n');
    line
}

/// A saved trajectory with its disturbance.
pub type KeyedTrajectory = (usize, SavedTrajectory);
