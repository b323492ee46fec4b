//! The structure of the code: functions stay short, imports point one way down the layers, the GPU structs match
//! naga's layout and every kernel has one stem.
//!
//! One test binary per layer (libtest-mimic, `harness = false`): each module is one property's file, its tests
//! named `module::test`.

#[path = "../common/mod.rs"]
mod common;
#[path = "../source/mod.rs"]
mod source;

mod functions_stay_short;
mod gpu_layout;
mod imports_point_one_way;

fn main() {
    common::run_modules(&[
        ("functions_stay_short", functions_stay_short::TESTS),
        ("imports_point_one_way", imports_point_one_way::TESTS),
        ("gpu_layout", gpu_layout::TESTS),
    ])
}
