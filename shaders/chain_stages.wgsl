// Stage tests of the spatial prelude: one invocation per case runs every function of shaders/chain.wgsl on the
// case's configuration and writes what they computed, so that tests/gpu_kernels/gpu_chain_stages.rs can hold each function
// against its f64 twin in crate::cpu and a failure names the function ("H is off") rather than a measure.
//
// The host prepends the generated constants (N, M, WG, MAX_LINKS, CHAIN_HEADER, CHAIN_STRIDE: see
// src/gpu/chain.rs) and shaders/chain.wgsl. Keep the structs in sync with src/gpu/chain_stages.rs
// (GpuChainStageParams, GpuChainStageIn, GpuChainStageOut); tests/structure/gpu_layout.rs checks them against naga's layout.

struct ChainStageParams {
    cases: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

struct ChainStageIn {
    q: array<f32, MAX_LINKS>,
    qd: array<f32, MAX_LINKS>,
    // the right-hand side of chain_solve, and the torques of chain_accel
    v: array<f32, MAX_LINKS>,
    // a 3×3 matrix (rows) for sigma_max3
    m: array<vec4<f32>, 3>,
    // the force point: its offset in body `body`'s frame, and the unit force direction
    offset: vec4<f32>,
    dir: vec4<f32>,
    body: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

struct ChainStageOut {
    // chain_frames: each body's origin; chain_columns of the tip (linear, angular) and of the force point (linear)
    pos: array<vec4<f32>, MAX_LINKS>,
    jt_lin: array<vec4<f32>, MAX_LINKS>,
    jt_ang: array<vec4<f32>, MAX_LINKS>,
    jf_lin: array<vec4<f32>, MAX_LINKS>,
    // chain_tip_rotation (rows), chain_tip, chain_point
    tip_rot: array<vec4<f32>, 3>,
    tip: vec4<f32>,
    point: vec4<f32>,
    // chain_measures: ψ⁺, ψ̄, ψ_F⁺, ψ̄_F
    measures: vec4<f32>,
    // [s, sigma_max3(m), chain_inertia ok (1/0), chain_measures singular (1/0)]
    small: vec4<f32>,
    // chain_h, row-major with a row stride of MAX_LINKS; chain_solve(v)
    h: array<f32, MAX_LINKS * MAX_LINKS>,
    hinv_v: array<f32, MAX_LINKS>,
    // chain_rnea with and without gravity (h + g, h), and chain_point_acceleration of the tip without gravity
    // (J̇q̇ of the tip)
    rnea_g: array<f32, MAX_LINKS>,
    rnea_h: array<f32, MAX_LINKS>,
    tip_acc: vec4<f32>,
    // chain_accel with the torques v
    qdd: array<f32, MAX_LINKS>,
}

@group(0) @binding(0) var<uniform> SP: ChainStageParams;
@group(0) @binding(1) var<storage, read> CHAIN: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> SIN: array<ChainStageIn>;
@group(0) @binding(3) var<storage, read_write> SOUT: array<ChainStageOut>;

fn chain_word(i: u32) -> vec4<f32> {
    return CHAIN[i];
}

@compute @workgroup_size(WG)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let ci = gid.x + gid.y * nwg.x * WG;
    if (ci >= SP.cases) {
        return;
    }
    let c = SIN[ci];
    var q: array<f32, N>;
    var v: array<f32, N>;
    var qd: array<f32, N>;
    for (var k = 0u; k < N; k++) {
        q[k] = c.q[k];
        v[k] = c.v[k];
        qd[k] = c.qd[k];
    }
    chain_frames(q);
    let tip = chain_tip();
    let point = chain_point(c.body, c.offset.xyz);
    let jt = chain_columns(N - 1u, tip);
    let jf = chain_columns(c.body, point);
    let ok = chain_inertia();
    let ms = chain_measures(jt, jf, c.dir.xyz);
    let x = chain_solve(v);
    let rt = transpose(chain_tip_rotation());
    let qdd = chain_accel(qd, v);
    let hg = chain_rnea(qd, true);
    let h = chain_rnea(qd, false);
    // chain_rnea(qd, false) ran chain_motion without gravity: J̇q̇ of the tip
    SOUT[ci].tip_acc = vec4<f32>(chain_point_acceleration(N - 1u, tip), 0.0);
    for (var k = 0u; k < N; k++) {
        SOUT[ci].pos[k] = vec4<f32>(fr_pos[k], 0.0);
        SOUT[ci].jt_lin[k] = vec4<f32>(jt.lin[k], 0.0);
        SOUT[ci].jt_ang[k] = vec4<f32>(jt.ang[k], 0.0);
        SOUT[ci].jf_lin[k] = vec4<f32>(jf.lin[k], 0.0);
        SOUT[ci].hinv_v[k] = x[k];
        SOUT[ci].rnea_g[k] = hg[k];
        SOUT[ci].rnea_h[k] = h[k];
        SOUT[ci].qdd[k] = qdd[k];
        for (var j = 0u; j < N; j++) {
            SOUT[ci].h[k * MAX_LINKS + j] = chain_h(k, j);
        }
    }
    for (var r = 0u; r < 3u; r++) {
        SOUT[ci].tip_rot[r] = vec4<f32>(rt[r], 0.0);
    }
    SOUT[ci].tip = vec4<f32>(tip, 0.0);
    SOUT[ci].point = vec4<f32>(point, 0.0);
    SOUT[ci].measures = vec4<f32>(ms.psi_pinv, ms.psi_dyn, ms.psi_f_pinv, ms.psi_f_dyn);
    let m3 = transpose(mat3x3<f32>(c.m[0].xyz, c.m[1].xyz, c.m[2].xyz));
    SOUT[ci].small = vec4<f32>(ms.s, sigma_max3(m3), select(0.0, 1.0, ok), select(0.0, 1.0, ms.singular));
}
