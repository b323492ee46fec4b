//! GPU-vs-f64 validation, shared by `forcesweep validate` and the tests: the sweep kernel on random arms
//! ([`sweep`]), the rollout kernel on a study that exercises its schedules ([`mod@rollouts`]), and the text form of
//! both reports ([`report`]).

pub mod report;
pub mod rollouts;
pub mod spatial;
pub mod sweep;

pub use rollouts::{
    rollouts, RolloutQuantity, RolloutReport, ROLLOUT_ABS, ROLLOUT_QUANTITIES, ROLLOUT_REL,
};
pub use sweep::*;

use crate::util::budget::{product, Needs};
use crate::util::InputError;

/// Most configurations per case of the spatial check: the kernel holds a case's grid in one run (below 2³²
/// samples), and the f64 twin evaluates every configuration (about 10⁵ per second here).
pub const MAX_SPATIAL_CONFIGS: usize = 1 << 22;

/// Refuses `--spatial-configs` above [`MAX_SPATIAL_CONFIGS`].
fn check_spatial(configs: usize) -> Result<(), InputError> {
    if configs > MAX_SPATIAL_CONFIGS {
        return Err(InputError::new(
            "spatial-configs",
            configs,
            format!(
                "the spatial check takes at most {MAX_SPATIAL_CONFIGS} configurations per case"
            ),
        ));
    }
    Ok(())
}

/// Refuses, before the adapter is opened, a validation that would compare nothing (`--cells 0`, or no arm and
/// no rollout) or hold more than the memory available: each arm's sweep is held whole on both paths
/// (fields × cells × 4 B, twice), the rollouts' rows three times (GPU, f64, f64 with the GPU's step).
pub fn check_sizes(
    seed: u64,
    arms: usize,
    cells: usize,
    (rollouts, spatial_configs, spatial_rollouts, spatial_chains): (usize, usize, usize, usize),
) -> Result<(), InputError> {
    if cells == 0 {
        return Err(InputError::new(
            "cells",
            0,
            "give at least one cell per arm (nothing would be compared)",
        ));
    }
    check_spatial(spatial_configs)?;
    if arms == 0 && rollouts == 0 && spatial_configs == 0 && spatial_rollouts == 0 {
        return Err(InputError::new(
            "arms",
            "0 --rollouts 0 --spatial-configs 0 --spatial-rollouts 0",
            "no arm, no rollout and no spatial configuration or rollout: nothing would be compared",
        ));
    }
    // the arms' sizes cycle through n = 3…8 after the paper's case: the largest is among the first seven
    let sweep = (0..arms.min(7))
        .map(|k| {
            let spec = random_spec(seed, k, cells);
            let total = product(
                &spec
                    .grid
                    .axes
                    .iter()
                    .map(|a| a.count as u64)
                    .collect::<Vec<_>>(),
            );
            product(&[8, spec.layout().fields() as u64, total])
        })
        .max()
        .unwrap_or(0);
    Needs {
        memory: sweep,
        ..Needs::default()
    }
    .check("cells", cells, "the validation", None)?;
    // per disturbance: 2 inverses × 2 runs, each row and its state on three paths (a few kB in all)
    Needs {
        memory: product(&[rollouts as u64, 3 * 4 * 1024]),
        ..Needs::default()
    }
    .check("rollouts", rollouts, "the validation", None)?;
    // the spatial check: per disturbance and arm (the Panda and every chain) 3 strategies × 2 runs, each row on
    // three paths, a few kB each, held for every arm at once
    Needs {
        memory: product(&[
            spatial_rollouts as u64,
            1 + spatial_chains as u64,
            3 * 6 * 1024,
        ]),
        ..Needs::default()
    }
    .check("spatial-rollouts", spatial_rollouts, "the validation", None)
}
