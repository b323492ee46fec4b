//! The kernels' division by a run-time divisor (src/gpu/udiv.rs, the CPU twin of shaders/udiv.wgsl) equals
//! Rust's `/` exactly: every divisor up to 2¹², every power of two and its neighbours, and the largest u32s, on
//! the dividends where an off-by-one would show (0, multiples of d and their neighbours, the top of the range)
//! and on a million random pairs. The kernels' unravelled cells rest on it; the GPU sweep tests (cells against
//! the f64 path, several chunk sizes) hold the WGSL side.

use forcesweep::gpu::udiv::Divisor;
use rand::{Rng, SeedableRng};

fn check(d: u32, x: u32) {
    assert_eq!(Divisor::new(d).divide(x), x / d, "{x} / {d}");
}

fn edges(d: u32) -> Vec<u32> {
    let mut xs = vec![0, 1, d - 1, d, u32::MAX, u32::MAX - 1, u32::MAX - d + 1];
    for k in [1u32, 2, 3, 1000, u32::MAX / d] {
        if let Some(m) = d.checked_mul(k) {
            xs.extend([m - 1, m, m.saturating_add(1)]);
        }
    }
    xs
}

fn small_divisors_powers_of_two_and_the_largest_divide_exactly() {
    let mut ds: Vec<u32> = (1..=4096).collect();
    for b in 0..32 {
        let p = 1u32 << b;
        ds.extend([p.saturating_sub(1).max(1), p, p.saturating_add(1)]);
    }
    ds.extend([
        u32::MAX,
        u32::MAX - 1,
        1 << 31 | 1,
        2048 * 2048,
        3 * 5 * 7 * 11 * 13 * 17,
    ]);
    for d in ds {
        for x in edges(d) {
            check(d, x);
        }
    }
}

fn random_pairs_divide_exactly() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    for _ in 0..1_000_000 {
        let d: u32 = match rng.gen_range(0..3) {
            0 => rng.gen_range(1..=1 << 16),
            1 => rng.gen_range(1..=u32::MAX),
            _ => rng.gen_range(1..=1 << 24),
        };
        check(d, rng.gen());
    }
}

crate::common::tests!(
    cpu: [
        small_divisors_powers_of_two_and_the_largest_divide_exactly,
        random_pairs_divide_exactly,
    ],
    gpu: [
    ],
);
