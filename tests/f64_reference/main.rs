//! The f64 reference: the mathematics of planar arms and chains against central differences, closed forms and
//! Pinocchio, the fixed-size twins, the simulation and the studies' draws.
//!
//! One test binary per layer (libtest-mimic, `harness = false`): each module is one property's file, its tests
//! named `module::test`.

#[path = "../common/mod.rs"]
mod common;

mod fixed_size_rollouts_agree;
mod fixed_size_twins_agree;
mod gradient_metric_descends;
mod integer_division_is_exact;
mod manifold_sweeps;
mod planar_as_chain;
mod polished_minima_beat_independent_searches;
mod reference_math;
mod sim;
mod sim_spatial;
mod spatial_disturbances_follow_their_distributions;
mod spatial_math;
mod urdf_against_pinocchio;

fn main() {
    common::run_modules(&[
        ("reference_math", reference_math::TESTS),
        ("spatial_math", spatial_math::TESTS),
        ("planar_as_chain", planar_as_chain::TESTS),
        ("fixed_size_twins_agree", fixed_size_twins_agree::TESTS),
        (
            "fixed_size_rollouts_agree",
            fixed_size_rollouts_agree::TESTS,
        ),
        (
            "integer_division_is_exact",
            integer_division_is_exact::TESTS,
        ),
        ("gradient_metric_descends", gradient_metric_descends::TESTS),
        ("urdf_against_pinocchio", urdf_against_pinocchio::TESTS),
        ("sim", sim::TESTS),
        ("sim_spatial", sim_spatial::TESTS),
        (
            "spatial_disturbances_follow_their_distributions",
            spatial_disturbances_follow_their_distributions::TESTS,
        ),
        ("manifold_sweeps", manifold_sweeps::TESTS),
        (
            "polished_minima_beat_independent_searches",
            polished_minima_beat_independent_searches::TESTS,
        ),
    ])
}
