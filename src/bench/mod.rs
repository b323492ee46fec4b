//! Throughput figures (`forcesweep bench`): the paper sweep ([`sweep`]), the f64 closed loop ([`simulate`]) and
//! GPU and f64 rollouts ([`rollouts`]). Never asserted in tests (the machines are noisy); quoted in `docs/benchmarks.md`
//! beside peers measured in the same session. Each figure is a typed result with its JSON form (serde) and its
//! one-line text form.

pub mod rollouts;
pub mod simulate;
pub mod spatial;
pub mod sweep;

use std::time::Instant;

use crate::util::budget;
use crate::util::InputError;

/// Most cells per axis of a benchmark's grid: 65536² = 2³² cells, a few minutes per run on lavapipe.
pub const MAX_BENCH_GRID: usize = 1 << 16;

/// Refuses a benchmark's sizes before it starts: grids of fewer than 2 or more than [`MAX_BENCH_GRID`] cells
/// per axis, no repetition, no rollout, and simulated seconds that are not a finite positive number or would
/// take more than [`budget::MAX_STEPS`] steps of 1 ms.
pub fn check_sizes(
    grids: &[(&'static str, usize)],
    counts: &[(&'static str, usize)],
    seconds: Option<f64>,
) -> Result<(), InputError> {
    for &(key, g) in grids {
        if !(2..=MAX_BENCH_GRID).contains(&g) {
            return Err(InputError::new(
                key,
                g,
                format!("a benchmark's grid has 2 to {MAX_BENCH_GRID} cells per axis"),
            ));
        }
    }
    for &(key, c) in counts {
        if c == 0 {
            return Err(InputError::new(
                key,
                0,
                "must be at least 1 (nothing would be timed)",
            ));
        }
    }
    if let Some(s) = seconds {
        if !(s.is_finite() && s > 0.0) {
            return Err(InputError::new("seconds", s, "must be a finite number > 0"));
        }
        budget::steps("seconds", budget::number(s), s, 1e-3)?;
    }
    Ok(())
}

/// The median of sorted values.
fn median(sorted: &[f64]) -> f64 {
    sorted[sorted.len() / 2]
}

/// Runs `f` `repeat` times (at least once); returns the sorted wall times and the last result.
fn timed<T>(
    repeat: usize,
    mut f: impl FnMut() -> anyhow::Result<T>,
) -> anyhow::Result<(Vec<f64>, T)> {
    let mut times = Vec::new();
    let mut last = None;
    for _ in 0..repeat.max(1) {
        let t = Instant::now();
        last = Some(f()?);
        times.push(t.elapsed().as_secs_f64());
    }
    times.sort_by(f64::total_cmp);
    Ok((times, last.expect("at least one repetition")))
}
