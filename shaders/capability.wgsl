// Workspace capability maps (forcesweep capability): one invocation per sample of the joint space. The host
// (src/gpu/capability.rs) prepends the generated constants (N, M = 3, WG, MAX_LINKS, CHAIN_HEADER, CHAIN_STRIDE,
// NONE; crate::gpu::chain::chain_kernel_source) and the spatial prelude shaders/chain.wgsl, whose functions do the
// arm mathematics. The stream, the voxel box and what is kept per voxel are documented in
// crate::spec::capability; the f64 twin is crate::capability::twin.
//
// Three entry points run one after another over each chunk of samples:
//   main   sample i's q from the Kronecker stream, its tip and measures (s, ψ⁺, ψ̄ at the force point), its voxel;
//          per voxel atomicAdd of the count and, per measure, atomicMin of the value's bit pattern (non-negative
//          f32 order as their u32 bits); the (voxel, bits) of the sample kept in PAIRS for the next passes;
//   stale  where a voxel's minimum fell in this chunk (it no longer equals TIES, the minimum its argmin belongs
//          to), the argmin is reset and TIES set to the new minimum;
//   claim  every sample whose bits equal its voxel's minimum atomicMins its index into ARGS: ties go to the
//          smallest index, whatever the order of the invocations and the split into chunks.
// Keep CapParams in sync with GpuCapParams in src/gpu/capability.rs (tests/structure/gpu_layout.rs).

struct CapParams {
    // the chunk's first sample index and its number of samples
    start: u32,
    count: u32,
    // nx · ny · nz
    voxels: u32,
    // the force point's body
    body: u32,
    nx: u32,
    ny: u32,
    nz: u32,
    _pad0: u32,
    // the box's corner (xyz) and the voxel edge (w), m
    origin: vec4<f32>,
    // the force point in its body's frame (w unused)
    offset: vec4<f32>,
    // per joint k, component k % 4 of element k / 4: the range [lo, hi] and the stream's multiplier A_k
    lo: array<vec4<f32>, 4>,
    hi: array<vec4<f32>, 4>,
    mult: array<vec4<u32>, 4>,
}

@group(0) @binding(0) var<uniform> P: CapParams;
@group(0) @binding(1) var<storage, read> CHAIN: array<vec4<f32>>;
// per measure m and voxel v, at m · voxels + v: the least bits, the bits of the minimum ARGS belongs to, the argmin
@group(0) @binding(2) var<storage, read_write> MINS: array<atomic<u32>>;
@group(0) @binding(3) var<storage, read_write> TIES: array<atomic<u32>>;
@group(0) @binding(4) var<storage, read_write> ARGS: array<atomic<u32>>;
// per voxel the samples binned there; then the samples outside the box and, per measure, the non-finite values
@group(0) @binding(5) var<storage, read_write> COUNTS: array<atomic<u32>>;
// per sample of the chunk: (voxel or NONE, the bits of s, ψ⁺, ψ̄ or NONE where not finite)
@group(0) @binding(6) var<storage, read_write> PAIRS: array<vec4<u32>>;

fn chain_word(i: u32) -> vec4<f32> {
    return CHAIN[i];
}

// Sample i's joint values: q_k = lo_k + (hi_k − lo_k)·u_k, u_k = (((i + 1)·A_k mod 2³²) >> 8) / 2²⁴ (exact in f32).
fn sample_q(i: u32) -> array<f32, N> {
    var q: array<f32, N>;
    for (var k = 0u; k < N; k++) {
        let x = (i + 1u) * P.mult[k / 4u][k % 4u];
        let u = f32(x >> 8u) * (1.0 / 16777216.0);
        let lo = P.lo[k / 4u][k % 4u];
        q[k] = lo + (P.hi[k / 4u][k % 4u] - lo) * u;
    }
    return q;
}

// The bit pattern a value is ordered by: |v| as u32 for a finite value, NONE otherwise.
fn order_bits(v: f32) -> u32 {
    let b = bitcast<u32>(abs(v));
    return select(NONE, b, b < 0x7f800000u);
}

fn sample_index(gid: vec3<u32>, nwg: vec3<u32>) -> u32 {
    return gid.x + gid.y * nwg.x * WG;
}

@compute @workgroup_size(WG)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let g = sample_index(gid, nwg);
    if (g >= P.count) {
        return;
    }
    chain_frames(sample_q(P.start + g));
    let tip = chain_tip();
    let jt = chain_columns(N - 1u, tip);
    let jf = chain_columns(P.body, chain_point(P.body, P.offset.xyz));
    let pd = chain_inertia();
    let ms = chain_measures(jt, jf, vec3<f32>(1.0, 0.0, 0.0));
    let c = floor((tip - P.origin.xyz) / P.origin.w);
    let shape = vec3<f32>(f32(P.nx), f32(P.ny), f32(P.nz));
    if (!(all(c >= vec3<f32>(0.0)) && all(c < shape))) {
        atomicAdd(&COUNTS[P.voxels], 1u);
        PAIRS[g] = vec4<u32>(NONE, NONE, NONE, NONE);
        return;
    }
    let v = (u32(c.x) * P.ny + u32(c.y)) * P.nz + u32(c.z);
    atomicAdd(&COUNTS[v], 1u);
    // where H is not positive definite in f32 no measure is defined
    var vals = array<f32, 3>(ms.s, ms.psi_pinv, ms.psi_dyn);
    var bits = vec4<u32>(v, NONE, NONE, NONE);
    for (var m = 0u; m < 3u; m++) {
        let b = select(NONE, order_bits(vals[m]), pd);
        if (b == NONE) {
            atomicAdd(&COUNTS[P.voxels + 1u + m], 1u);
        } else {
            atomicMin(&MINS[m * P.voxels + v], b);
        }
        bits[m + 1u] = b;
    }
    PAIRS[g] = bits;
}

@compute @workgroup_size(WG)
fn stale(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let g = sample_index(gid, nwg);
    if (g >= P.count) {
        return;
    }
    let v = PAIRS[g].x;
    if (v == NONE) {
        return;
    }
    for (var m = 0u; m < 3u; m++) {
        let k = m * P.voxels + v;
        let cur = atomicLoad(&MINS[k]);
        // every invocation of the voxel that gets here stores the same two values
        if (atomicLoad(&TIES[k]) != cur) {
            atomicStore(&TIES[k], cur);
            atomicStore(&ARGS[k], NONE);
        }
    }
}

@compute @workgroup_size(WG)
fn claim(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let g = sample_index(gid, nwg);
    if (g >= P.count) {
        return;
    }
    var pr = PAIRS[g];
    if (pr.x == NONE) {
        return;
    }
    for (var m = 0u; m < 3u; m++) {
        let k = m * P.voxels + pr.x;
        let b = pr[m + 1u];
        if (b != NONE && b == atomicLoad(&MINS[k])) {
            atomicMin(&ARGS[k], P.start + g);
        }
    }
}
