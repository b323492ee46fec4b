//! The command line end to end: every subcommand's outputs, bad input refused in one line, outputs atomic and
//! interruptible, and every documented command.
//!
//! One test binary per layer (libtest-mimic, `harness = false`): each module is one property's file, its tests
//! named `module::test`.

#[path = "../common/mod.rs"]
mod common;

mod bad_inputs_are_refused;
mod cli_eval;
mod cli_paper;
mod cli_sweep;
mod cli_urdf;
mod documented_commands_run;
mod interrupts_leave_dir_old_or_new;
mod outputs_are_never_clobbered_or_mixed;
mod outputs_follow_the_umask;
mod streams_behave_off_a_terminal;

fn main() {
    common::run_modules(&[
        ("cli_eval", cli_eval::TESTS),
        ("cli_paper", cli_paper::TESTS),
        ("cli_sweep", cli_sweep::TESTS),
        ("cli_urdf", cli_urdf::TESTS),
        ("bad_inputs_are_refused", bad_inputs_are_refused::TESTS),
        (
            "interrupts_leave_dir_old_or_new",
            interrupts_leave_dir_old_or_new::TESTS,
        ),
        (
            "outputs_are_never_clobbered_or_mixed",
            outputs_are_never_clobbered_or_mixed::TESTS,
        ),
        ("outputs_follow_the_umask", outputs_follow_the_umask::TESTS),
        (
            "streams_behave_off_a_terminal",
            streams_behave_off_a_terminal::TESTS,
        ),
        ("documented_commands_run", documented_commands_run::TESTS),
    ])
}
