//! GPU-vs-f64 validation, shared by `forcesweep validate` and the tests: the sweep kernel on random arms
//! ([`sweep`]), the rollout kernel on a study that exercises its schedules ([`rollouts`]), and the text form of
//! both reports ([`report`]).

pub mod report;
pub mod rollouts;
pub mod sweep;

pub use rollouts::{
    rollouts, RolloutQuantity, RolloutReport, ROLLOUT_ABS, ROLLOUT_QUANTITIES, ROLLOUT_REL,
};
pub use sweep::*;
