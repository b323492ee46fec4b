//! Closed-loop simulation on the f64 reference path: the controller of eq. 33 ([`crate::cpu::control`]) driving the
//! plant of eq. 29 under external forces, integrated by classical RK4 with a fixed step.
//!
//! Conventions (`docs/math.md#control-and-the-plant`):
//! - **zero-order hold**: τ and the external torque Σ J_Fᵀ F₀ are evaluated at the start of each step and held
//!   through the four RK4 stages (a 1/dt Hz digital controller; MuJoCo's semantics for `qfrc_applied`);
//! - **switches** (force on/off, k_g steps) take effect at the first step whose start time t_k = k·dt satisfies
//!   t_k ≥ t_switch (to within 10⁻⁹ dt, so that 0.2 s at dt = 1 ms is step 200);
//! - **samples**: the state at each switch time, before the switch acts (the start of that step), and at the end;
//! - the run **diverges** — and stops, keeping what it has — when J becomes singular (σ_min/σ_max < 10⁻¹⁰), H stops
//!   being positive definite, a state stops being finite, or a joint speed exceeds [`MAX_SPEED`].
//!
//! Modules, one concern each: [`config`] (SimConfig, its parts, the presets, the TOML layout), [`trajectory`]
//! (the held point and the trapezoidal line), [`system`] (the resolved [`Sim`]), [`run`](mod@run) (the ZOH RK4
//! loop, the logged rows and samples, [`Divergence`]), [`fixed`] (the same loop on fixed-size types) and [`csv`](mod@csv) (`trajectory.csv`).

pub mod config;
pub mod csv;
pub mod fixed;
pub mod run;
pub mod system;
pub mod trajectory;

pub use self::csv::csv;
/// Kept at its old path: gains are part of the shared [`crate::cpu::control::ControllerConfig`].
pub use crate::cpu::control::Gain;
pub use config::{
    AnySimConfig, ForceSpec, GainStep, Initial, InverseName, OptimisePoint, SimConfig,
    TrajectorySpec,
};
pub use run::{
    outside_limits, run_general, Diverged, Divergence, LimitExit, Row, Sample, SimResult,
};
pub use system::{step_at, Sim, SimArm, StepForce, Switch};
pub use trajectory::Trajectory;

/// Runs the simulation, logging every `every`-th step (and the last state): on the fixed-size loop of [`fixed`]
/// where it covers the arm and the controller, else on [`run_general`] (the same numbers, bit for bit;
/// `tests/f64_reference/fixed_size_rollouts_agree.rs` holds them together).
pub fn run<const D: usize, A: SimArm<D>>(sim: &Sim<D, A>, every: usize) -> SimResult {
    fixed::run(sim, every).unwrap_or_else(|| run_general(sim, every))
}

/// Joint speed (rad/s) past which a run counts as diverged.
pub const MAX_SPEED: f64 = 1e4;

/// What a run of `steps` steps of an n-link arm logging every `every`-th step needs (the one place that says
/// it): the logged rows are held (t, q, q̇, x, e, s, τ) and written as CSV text, which is built in memory too.
pub fn needs(steps: usize, n: usize, every: usize) -> crate::util::budget::Needs {
    use crate::util::budget::product;
    let rows = (steps / every.max(1)) as u64 + 2;
    let cols = 3 * n as u64 + 10;
    crate::util::budget::Needs {
        memory: product(&[rows, 8 * cols + 96 + 24 * cols]),
        disk: product(&[rows, 24 * cols]).saturating_add(16 << 20),
        open_files: 4,
    }
}
