// Division of a u32 by a run-time divisor d without a divide instruction: q = ⌊x / d⌋ by a multiply-high and two
// shifts (Granlund & Montgomery, "Division by invariant integers using multiplication", PLDI 1994, fig. 4.1),
// exact for every x < 2³² and every d ≥ 1. The host computes the divisor's (magic, sh1, sh2) once
// (src/gpu/udiv.rs, `Divisor`, whose `divide` is this function's CPU twin, tested against `/`). Appended to the
// kernels that unravel a flat index into a grid (shaders/sweep.wgsl): a u32 division is a scalar loop over the
// lanes on a CPU adapter (lavapipe), and a long instruction sequence on GPUs.

// the high 32 bits of the 64-bit product a·b, from 16-bit halves (WGSL has no widening multiply)
fn mul_hi(a: u32, b: u32) -> u32 {
    let a0 = a & 0xffffu;
    let a1 = a >> 16u;
    let b0 = b & 0xffffu;
    let b1 = b >> 16u;
    let p01 = a0 * b1;
    let p10 = a1 * b0;
    let mid = ((a0 * b0) >> 16u) + (p01 & 0xffffu) + (p10 & 0xffffu);
    return a1 * b1 + (p01 >> 16u) + (p10 >> 16u) + (mid >> 16u);
}

// ⌊x / d⌋ for the divisor d whose constants are (magic, sh1, sh2)
fn udiv(x: u32, magic: u32, sh1: u32, sh2: u32) -> u32 {
    let t = mul_hi(magic, x);
    return (t + ((x - t) >> sh1)) >> sh2;
}
