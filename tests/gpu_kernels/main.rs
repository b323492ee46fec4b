//! Every GPU kernel against its f64 original, stage by stage and end to end (on lavapipe where there is no GPU),
//! the device reductions against the host's, and the Monte Carlo studies.
//!
//! One test binary per layer (libtest-mimic, `harness = false`): each module is one property's file, its tests
//! named `module::test`.

#[path = "../common/mod.rs"]
mod common;

mod capability_maps;
mod compacted_sweeps_match;
mod device_reductions_match_the_host;
mod gpu_chain_rollouts_match_the_f64_path;
mod gpu_chain_stages;
mod gpu_manifold_samples_hold_the_target;
mod gpu_stages;
mod gpu_sweep;
mod manifold_reductions_match_the_host;
mod montecarlo;
mod render;
mod sharded_sweeps_merge_exactly;

fn main() {
    common::run_modules(&[
        ("gpu_stages", gpu_stages::TESTS),
        ("gpu_chain_stages", gpu_chain_stages::TESTS),
        (
            "gpu_chain_rollouts_match_the_f64_path",
            gpu_chain_rollouts_match_the_f64_path::TESTS,
        ),
        (
            "gpu_manifold_samples_hold_the_target",
            gpu_manifold_samples_hold_the_target::TESTS,
        ),
        ("gpu_sweep", gpu_sweep::TESTS),
        (
            "device_reductions_match_the_host",
            device_reductions_match_the_host::TESTS,
        ),
        (
            "manifold_reductions_match_the_host",
            manifold_reductions_match_the_host::TESTS,
        ),
        ("compacted_sweeps_match", compacted_sweeps_match::TESTS),
        ("capability_maps", capability_maps::TESTS),
        ("render", render::TESTS),
        ("montecarlo", montecarlo::TESTS),
        (
            "sharded_sweeps_merge_exactly",
            sharded_sweeps_merge_exactly::TESTS,
        ),
    ])
}
