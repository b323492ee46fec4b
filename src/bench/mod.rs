//! Throughput figures (`forcesweep bench`): the paper sweep ([`sweep`]), the f64 closed loop ([`simulate`]) and
//! GPU and f64 rollouts ([`rollouts`]). Never asserted in tests (the machines are noisy); quoted in the README
//! beside peers measured in the same session. Each figure is a typed result with its JSON form (serde) and its
//! one-line text form.

pub mod rollouts;
pub mod simulate;
pub mod sweep;

use std::time::Instant;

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
