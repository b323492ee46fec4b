//! Host side of `shaders/udiv.wgsl`: the constants with which a kernel divides by a run-time divisor d using a
//! multiply-high and two shifts (Granlund & Montgomery, "Division by invariant integers using multiplication",
//! PLDI 1994, fig. 4.1), and [`Divisor::divide`], the CPU twin of the WGSL `udiv`, written step for step like it
//! so that the test of the twin against `/` (tests/f64_reference/integer_division_is_exact.rs) tests the kernel's arithmetic.
//! The sweep kernel unravels every cell's flat index with it: on lavapipe a u32 division is a scalar loop over
//! the SIMD lanes, and it took a third of the membership pass.

/// The WGSL of `mul_hi` and `udiv` (appended to the kernels that use them).
pub const SHADER: &str = include_str!("../../shaders/udiv.wgsl");

/// A divisor d ≥ 1 as the kernel divides by it: ⌊x / d⌋ = (t + ((x − t) ≫ sh1)) ≫ sh2 with t = mulhi(magic, x).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Divisor {
    pub magic: u32,
    pub sh1: u32,
    pub sh2: u32,
}

impl Divisor {
    /// The constants of d (ℓ = ⌈log₂ d⌉, magic = ⌊2³²(2^ℓ − d)/d⌋ + 1, sh1 = min(ℓ, 1), sh2 = max(ℓ − 1, 0)).
    /// `d = 0` is a caller's error (every axis and count the kernels divide by holds at least one value).
    pub fn new(d: u32) -> Divisor {
        assert!(d > 0, "division by zero");
        let l = 32 - (d - 1).leading_zeros();
        let magic = ((1u64 << 32) * ((1u64 << l) - d as u64) / d as u64 + 1) as u32;
        Divisor {
            magic,
            sh1: l.min(1),
            sh2: l.saturating_sub(1),
        }
    }

    /// ⌊x / d⌋, the WGSL `udiv` step for step (its `mul_hi` from 16-bit halves included).
    pub fn divide(&self, x: u32) -> u32 {
        let t = mul_hi(self.magic, x);
        (t + ((x - t) >> self.sh1)) >> self.sh2
    }
}

/// The WGSL `mul_hi`: the high word of a·b from 16-bit halves, in u32 arithmetic that never overflows.
fn mul_hi(a: u32, b: u32) -> u32 {
    let (a0, a1, b0, b1) = (a & 0xffff, a >> 16, b & 0xffff, b >> 16);
    let (p01, p10) = (a0 * b1, a1 * b0);
    let mid = ((a0 * b0) >> 16) + (p01 & 0xffff) + (p10 & 0xffff);
    a1 * b1 + (p01 >> 16) + (p10 >> 16) + (mid >> 16)
}
