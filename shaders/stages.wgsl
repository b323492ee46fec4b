// Stage tests of the prelude: one invocation per case runs one group of shaders/arm.wgsl's functions (the
// stage, STAGE_* from the host) on the case's arm and inputs and writes what they computed, so that
// tests/gpu_kernels/gpu_stages.rs can hold each function against its f64 twin in crate::cpu and a failure names the function.
//
// The host prepends the generated constants (N, WG, MAX_LINKS, STAGE_*: see src/gpu/stages.rs, `specialise`)
// and shaders/arm.wgsl. Keep the structs in sync with src/gpu/stages.rs (GpuStageParams, GpuStageIn,
// GpuStageOut); tests/structure/gpu_layout.rs checks them against naga's layout. Arrays of 2-vectors are stored as
// (x, y) pairs of f32; matrices row-major with a row stride of MAX_LINKS.

struct StageParams {
    stage: u32,
    cases: u32,
    _pad0: u32,
    _pad1: u32,
}

struct StageIn {
    links: array<vec4<f32>, MAX_LINKS>, // length, mass, com, inertia
    q: array<f32, MAX_LINKS>,
    qd: array<f32, MAX_LINKS>,
    // the right-hand side of the solve (STAGE_INERTIA) or the joint torques (STAGE_DYNAMICS)
    v: array<f32, MAX_LINKS>,
    friction: array<f32, MAX_LINKS>,
    traj: array<vec4<f32>, 3>,
    // STAGE_SINGULAR: the 2×2 matrix [[m.x, m.y], [m.z, m.w]]; STAGE_ANGLES: atan2(m.x, m.y) and acos(m.z)
    m: vec4<f32>,
    payload: f32,
    gravity: f32,
    point_link: u32,
    point_dist: f32,
    t: f32,
    traj_kind: u32,
    _pad0: u32,
    _pad1: u32,
}

struct StageOut {
    // STAGE_KINEMATICS: [r.x, r.y, s, singular_f32 (1/0)], [G00, G01, G11, det G], [M00, M01, M11, det M],
    //   [K00, K01, K10, K11], [A00, A01, A10, A11];
    // STAGE_SINGULAR: [σ_max, σ₁ of top_singular, 0, 0], [u₁, v₁];
    // STAGE_ANGLES: [atan2_acc, acos_acc, 0, 0];
    // STAGE_REFERENCE: [x, ẋ], [ẍ, 0, 0]
    small: array<vec4<f32>, 5>,
    // STAGE_KINEMATICS: p_0…p_n; J (column k at 2k); X = H⁻¹ Jᵀ (row k at 2k)
    p: array<f32, 2 * MAX_LINKS + 2>,
    j: array<f32, 2 * MAX_LINKS>,
    x: array<f32, 2 * MAX_LINKS>,
    // STAGE_INERTIA: H (h_entry) and its Cholesky factor L
    h: array<f32, MAX_LINKS * MAX_LINKS>,
    l: array<f32, MAX_LINKS * MAX_LINKS>,
    // STAGE_INERTIA: H⁻¹ v; STAGE_GRADIENT: ∇s; STAGE_CORIOLIS: h(q, q̇); STAGE_DYNAMICS: q̈
    vec: array<f32, MAX_LINKS>,
    // STAGE_INERTIA: H v
    hv: array<f32, MAX_LINKS>,
    // STAGE_INERTIA, STAGE_DYNAMICS: H positive definite (1/0)
    ok: u32,
    _pad0: u32,
}

@group(0) @binding(0) var<uniform> SP: StageParams;
@group(0) @binding(1) var<storage, read> cases: array<StageIn>;
@group(0) @binding(2) var<storage, read_write> results: array<StageOut>;

// the arm of the case this invocation runs (arm.wgsl reads it through link() and payload_mass())
var<private> arm: array<vec4<f32>, N>;
var<private> arm_payload: f32;

fn link(k: u32) -> vec4<f32> {
    return arm[k];
}

fn payload_mass() -> f32 {
    return arm_payload;
}

fn joints(a: array<f32, MAX_LINKS>) -> array<f32, N> {
    var out: array<f32, N>;
    for (var k = 0u; k < N; k++) {
        out[k] = a[k];
    }
    return out;
}

// STAGE_KINEMATICS: the joint positions, J, X = H⁻¹ Jᵀ, the force sums of the case's point, s, the Gram entries and
// the f32 singular rule.
fn stage_kinematics(id: u32, c: StageIn, cs: array<vec2<f32>, N>) {
    kinematics(cs);
    let h_ok = inertia();
    let jx = jac_x();
    let gr = gram(jx);
    let r = body_point(c.point_link, c.point_dist);
    let fs = force_sums(r, c.point_link, jx);
    for (var k = 0u; k < NP1; k++) {
        results[id].p[2u * k] = p[k].x;
        results[id].p[2u * k + 1u] = p[k].y;
    }
    for (var k = 0u; k < N; k++) {
        results[id].j[2u * k] = jx.j0[k];
        results[id].j[2u * k + 1u] = jx.j1[k];
        results[id].x[2u * k] = jx.x0[k];
        results[id].x[2u * k + 1u] = jx.x1[k];
    }
    let s = sigma_max(fs.k00, fs.k01, fs.k10, fs.k11);
    results[id].small[0] = vec4<f32>(r, s, select(0.0, 1.0, singular_f32(gr)));
    results[id].small[1] = vec4<f32>(gr.g00, gr.g01, gr.g11, gr.g_det);
    results[id].small[2] = vec4<f32>(gr.m00, gr.m01, gr.m11, gr.m_det);
    results[id].small[3] = vec4<f32>(fs.k00, fs.k01, fs.k10, fs.k11);
    results[id].small[4] = vec4<f32>(fs.a00, fs.a01, fs.a10, fs.a11);
    results[id].ok = select(0u, 1u, h_ok);
}

// STAGE_INERTIA: H, its Cholesky factor, H⁻¹ v and H v.
fn stage_inertia(id: u32, c: StageIn, cs: array<vec2<f32>, N>) {
    kinematics(cs);
    results[id].ok = select(0u, 1u, inertia());
    for (var i = 0u; i < N; i++) {
        for (var j = 0u; j < N; j++) {
            results[id].h[i * MAX_LINKS + j] = h_entry(i, j);
            results[id].l[i * MAX_LINKS + j] = chol[i * N + j];
        }
    }
    let x = solve(joints(c.v));
    let hv = h_mul(joints(c.v));
    for (var k = 0u; k < N; k++) {
        results[id].vec[k] = x[k];
        results[id].hv[k] = hv[k];
    }
}

@compute @workgroup_size(WG)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let id = gid.x + gid.y * nwg.x * WG;
    if (id >= SP.cases) {
        return;
    }
    let c = cases[id];
    for (var k = 0u; k < N; k++) {
        arm[k] = c.links[k];
    }
    arm_payload = c.payload;
    // the results go straight to the output buffer, which the host fills with NaN first (poisoned): each stage
    // writes every output its test reads
    let cs = trig(joints(c.q));
    switch SP.stage {
        case STAGE_KINEMATICS: {
            stage_kinematics(id, c, cs);
        }
        case STAGE_INERTIA: {
            stage_inertia(id, c, cs);
        }
        case STAGE_SINGULAR: {
            let m = c.m;
            let t = top_singular(m.x, m.y, m.z, m.w);
            results[id].small[0] = vec4<f32>(sigma_max(m.x, m.y, m.z, m.w), t.s, 0.0, 0.0);
            results[id].small[1] = vec4<f32>(t.u, t.v);
        }
        case STAGE_ANGLES: {
            results[id].small[0] = vec4<f32>(atan2_acc(c.m.x, c.m.y), acos_acc(c.m.z), 0.0, 0.0);
        }
        case STAGE_GRADIENT: {
            kinematics(cs);
            results[id].ok = select(0u, 1u, inertia());
            let g = grad_s(jac_x(), c.point_link, c.point_dist);
            for (var k = 0u; k < N; k++) {
                results[id].vec[k] = g[k];
            }
        }
        case STAGE_CORIOLIS: {
            kinematics(cs);
            let h = coriolis(joints(c.qd));
            for (var k = 0u; k < N; k++) {
                results[id].vec[k] = h[k];
            }
        }
        case STAGE_DYNAMICS: {
            let a = accel(cs, joints(c.qd), joints(c.v), c.gravity, joints(c.friction));
            results[id].ok = select(0u, 1u, a.ok);
            for (var k = 0u; k < N; k++) {
                results[id].vec[k] = a.qdd[k];
            }
        }
        case STAGE_REFERENCE: {
            let r = reference(c.traj_kind, c.traj, c.t);
            results[id].small[0] = vec4<f32>(r.x, r.xd);
            results[id].small[1] = vec4<f32>(r.xdd, 0.0, 0.0);
        }
        default: {}
    }
}
