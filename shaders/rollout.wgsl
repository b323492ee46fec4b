// Disturbed closed-loop rollouts, one per invocation, f32: the controller of eq. 33 with the null-space gradient
// of S = Σ w_i s(A_F,i) (eqs. 39–40), the plant of eq. 29 with joint friction, classical RK4 with the torque and
// the external force held over each step (zero-order hold), a hold or line reference, one force with on/off
// steps and a k_g step per rollout. Each dispatch advances every rollout by `step_count` steps from its stored
// state, so long runs never block the device.
//
// Port of crate::cpu::control, crate::cpu::dynamics and crate::sim; the mathematics and the conventions are
// documented there. The host prepends shaders/arm.wgsl (H, Cholesky, solves, σ_max, atan2). Differences, all for f32: ∇S and the Hessian of S along q̇ by central differences with the
// steps `grad_h` and `hess_h` given by the host (larger than the f64 path's, to keep rounding out of them);
// joint angles accumulated in fixed point (see RolloutState). Keep the structs in sync with src/gpu/rollout.rs (GpuRolloutParams, GpuRolloutIn,
// GpuRolloutState); tests/gpu_layout.rs checks them against naga's layout.

// The host replaces this line to specialise the kernel for an n-link arm (src/gpu/rollout.rs).
const N: u32 = 4u;
const NP1: u32 = N + 1u;
const MAX_POINTS: u32 = 8u;

// flags of RolloutIn
const FLAG_DYN: u32 = 1u;          // J̄ (else J⁺)
const FLAG_PHI_DOT_ZERO: u32 = 2u; // φ̇ = 0
const FLAG_COMP_FRICTION: u32 = 4u;

// diverged reasons
const DIV_NONFINITE: u32 = 1u;
const DIV_SINGULAR: u32 = 2u;
const DIV_INERTIA: u32 = 3u;
const DIV_SPEED: u32 = 4u;

// fixed-point scale of the stored joint angles: 2²⁸ per radian, wrapped by a turn beyond ±4 rad
const Q_SCALE: f32 = 268435456.0;
const Q_TURN: i32 = 1686629713; // round(2π · 2²⁸)

struct Params {
    rollouts: u32,
    step_begin: u32,
    step_count: u32,
    total_steps: u32,
    dt: f32,
    grad_h: f32,
    hess_h: f32,
    gravity: f32,
    payload: f32,
    n_points: u32,
    traj_kind: u32,      // 0 hold, 1 line
    traj_every: u32,
    traj_len: u32,       // saved samples per selected rollout
    speed_limit: f32,
    _pad0: u32,
    _pad1: u32,
    kp: vec4<f32>,       // kp.xy, kv.xy
    traj: array<vec4<f32>, 3>, // [from.x, from.y, dir.x, dir.y], [length, start, accel, vpeak], [t_acc, t_cruise, 0, 0]
    kn: array<vec4<f32>, 4>,
    kk: array<vec4<f32>, 4>,   // diagonal of K in φ = k_g K ∇S
    friction: array<vec4<f32>, 4>,
    links: array<vec4<f32>, 16>, // length, mass, com, inertia
    points: array<vec4<f32>, 8>, // link (as f32), dist, weight, 0
}

struct RolloutIn {
    q0: array<f32, 16>,
    fx: f32,
    fy: f32,
    link: u32,
    dist: f32,
    on: u32,
    off: u32,
    kg: f32,
    kg_on: u32,
    flags: u32,
    traj_slot: u32,      // 0xffffffff: no saved trajectory
    _pad0: u32,
    _pad1: u32,
}

struct RolloutState {
    // q in fixed point (units of 2⁻²⁸ rad), accumulated exactly: in f32 a step's increment dt·q̇ falls below
    // the rounding of q near rest, and the arm would stall ~1e-5 m from its target
    q_fix: array<i32, 16>,
    qd: array<f32, 16>,
    step: u32,
    diverged: u32,
    div_step: u32,
    max_step: u32,
    max_e: f32,
    sum_e2: f32,
    _pad0: u32,
    done: u32,
    // ‖e‖ and s at: the force's onset, the k_g step, the force's end, the end of the run (before each acts)
    e_at: vec4<f32>,
    s_at: vec4<f32>,
}

@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read> inputs: array<RolloutIn>;
@group(0) @binding(2) var<storage, read_write> states: array<RolloutState>;
@group(0) @binding(3) var<storage, read_write> traj: array<f32>;

fn link(k: u32) -> vec4<f32> {
    return P.links[k];
}

fn payload_mass() -> f32 {
    return P.payload;
}

fn cross2(a: vec2<f32>, b: vec2<f32>) -> f32 {
    return a.x * b.y - a.y * b.x;
}

// (cos q_k, sin q_k) of every joint. The kernel calls trigonometry once per step and reaches the nearby
// configurations it needs (finite differences, RK4 stages) by rotating these pairs.
fn trig(q: array<f32, N>) -> array<vec2<f32>, N> {
    var cs: array<vec2<f32>, N>;
    for (var k = 0u; k < N; k++) {
        cs[k] = vec2<f32>(cos(q[k]), sin(q[k]));
    }
    return cs;
}

// (cos δ, sin δ): a Taylor series for the small angles of finite differences and RK4 stages (error < 1e-9 for
// |δ| ≤ 0.1), trigonometry beyond
fn small_rot(d: f32) -> vec2<f32> {
    if (abs(d) > 0.1) {
        return vec2<f32>(cos(d), sin(d));
    }
    let d2 = d * d;
    return vec2<f32>(1.0 - d2 * (0.5 - d2 * (1.0 / 24.0 - d2 / 720.0)), d * (1.0 - d2 * (1.0 / 6.0 - d2 / 120.0)));
}

fn rot(a: vec2<f32>, b: vec2<f32>) -> vec2<f32> {
    return vec2<f32>(a.x * b.x - a.y * b.y, a.x * b.y + a.y * b.x);
}

// the pairs of q + t·v from those of q
fn shifted(cs: array<vec2<f32>, N>, v: array<f32, N>, t: f32) -> array<vec2<f32>, N> {
    var out: array<vec2<f32>, N>;
    for (var k = 0u; k < N; k++) {
        out[k] = rot(cs[k], small_rot(t * v[k]));
    }
    return out;
}

// joint positions p_0…p_n and link directions (crate::cpu::kinematics), from the (cos, sin) of the joints
fn kinematics(cs: array<vec2<f32>, N>) {
    var dir = vec2<f32>(1.0, 0.0);
    p[0] = vec2<f32>(0.0, 0.0);
    for (var k = 0u; k < N; k++) {
        dir = rot(dir, cs[k]);
        e[k] = dir;
        p[k + 1u] = p[k] + P.links[k].x * dir;
    }
}

// H v (arm.wgsl's h_entry)
fn h_mul(v: array<f32, N>) -> array<f32, N> {
    var out: array<f32, N>;
    for (var i = 0u; i < N; i++) {
        var acc = 0.0;
        for (var j = 0u; j < N; j++) {
            acc += h_entry(i, j) * v[j];
        }
        out[i] = acc;
    }
    return out;
}

// a body point r = p_link + d e_link, without indexing by a run-time value
fn body_point(link: u32, d: f32) -> vec2<f32> {
    var r = vec2<f32>(0.0, 0.0);
    for (var k = 0u; k < N; k++) {
        r += select(select(0.0, d, k == link), P.links[k].x, k < link) * e[k];
    }
    return r;
}

// Σ w_i s(A_F,i) after kinematics() and inertia(), given X = H⁻¹ Jᵀ
fn objective_x(x0: array<f32, N>, x1: array<f32, N>) -> f32 {
    var acc = 0.0;
    for (var pi = 0u; pi < P.n_points; pi++) {
        let pt = P.points[pi];
        let link = u32(pt.x);
        let r = body_point(link, pt.y);
        var k00 = 0.0;
        var k01 = 0.0;
        var k10 = 0.0;
        var k11 = 0.0;
        for (var k = 0u; k < N; k++) {
            let col = select(0.0, 1.0, k <= link) * perp(r - p[k]);
            k00 += col.x * x0[k];
            k01 += col.x * x1[k];
            k10 += col.y * x0[k];
            k11 += col.y * x1[k];
        }
        acc += pt.z * sigma_max(k00, k01, k10, k11);
    }
    return acc;
}

struct JacX {
    j0: array<f32, N>,
    j1: array<f32, N>,
    x0: array<f32, N>,
    x1: array<f32, N>,
}

// J (rows) and X = H⁻¹ Jᵀ, after kinematics() and inertia()
fn jac_x() -> JacX {
    var out: JacX;
    for (var k = 0u; k < N; k++) {
        let col = perp(p[N] - p[k]);
        out.j0[k] = col.x;
        out.j1[k] = col.y;
    }
    out.x0 = solve(out.j0);
    out.x1 = solve(out.j1);
    return out;
}

fn objective(cs: array<vec2<f32>, N>) -> f32 {
    kinematics(cs);
    _ = inertia();
    let jx = jac_x();
    return objective_x(jx.x0, jx.x1);
}

// J_r w for a point r on link `lk`: Σ_{c ≤ lk} w_c ẑ × (r − p_c)
fn jw(r: vec2<f32>, lk: u32, w: array<f32, N>) -> vec2<f32> {
    var acc = vec2<f32>(0.0);
    for (var c = 0u; c < N; c++) {
        acc += select(0.0, w[c], c <= lk) * perp(r - p[c]);
    }
    return acc;
}

// (∂J_r/∂q_k) w = −Σ_{c ≤ lk} w_c (r − p_max(c,k)) for k ≤ lk, else 0
fn djw(r: vec2<f32>, lk: u32, w: array<f32, N>, k: u32) -> vec2<f32> {
    var acc = vec2<f32>(0.0);
    for (var c = 0u; c < N; c++) {
        acc -= select(0.0, w[c], c <= lk) * (r - p[max(c, k)]);
    }
    return select(vec2<f32>(0.0), acc, k <= lk);
}

struct Triplet {
    u: vec2<f32>,
    v: vec2<f32>,
}

// the largest singular vectors of [[a, b], [c, d]] (crate::cpu::measures::top_singular)
fn top_singular(a: f32, b: f32, c: f32, d: f32) -> Triplet {
    let pp = a * a + c * c;
    let qq = a * b + c * d;
    let rr = b * b + d * d;
    let lam = 0.5 * (pp + rr) + sqrt(0.25 * (pp - rr) * (pp - rr) + qq * qq);
    var v = select(vec2<f32>(qq, lam - pp), vec2<f32>(lam - rr, qq), pp >= rr);
    let nv = length(v);
    v = select(vec2<f32>(1.0, 0.0), v / nv, nv > 0.0);
    let dv = vec2<f32>(a * v.x + b * v.y, c * v.x + d * v.y);
    let s = length(dv);
    return Triplet(select(vec2<f32>(1.0, 0.0), dv / s, s > 0.0), v);
}

// ∇S analytic (crate::cpu::measures::sensitivity_gradient, where the formulas are derived)
fn gradient(cs: array<vec2<f32>, N>) -> array<f32, N> {
    kinematics(cs);
    _ = inertia();
    let jx = jac_x();
    let x = p[N];
    var g: array<f32, N>;
    for (var pi = 0u; pi < P.n_points; pi++) {
        let pt = P.points[pi];
        let lk = u32(pt.x);
        let r = body_point(lk, pt.y);
        var f0: array<f32, N>;
        var f1: array<f32, N>;
        for (var k = 0u; k < N; k++) {
            let col = select(0.0, 1.0, k <= lk) * perp(r - p[k]);
            f0[k] = col.x;
            f1[k] = col.y;
        }
        let xf0 = solve(f0);
        let xf1 = solve(f1);
        var d00 = 0.0;
        var d01 = 0.0;
        var d10 = 0.0;
        var d11 = 0.0;
        for (var k = 0u; k < N; k++) {
            d00 += jx.j0[k] * xf0[k];
            d01 += jx.j0[k] * xf1[k];
            d10 += jx.j1[k] * xf0[k];
            d11 += jx.j1[k] * xf1[k];
        }
        let sv = top_singular(d00, d01, d10, d11);
        var a: array<f32, N>;
        var b: array<f32, N>;
        for (var k = 0u; k < N; k++) {
            a[k] = xf0[k] * sv.v.x + xf1[k] * sv.v.y;
            b[k] = jx.x0[k] * sv.u.x + jx.x1[k] * sv.u.y;
        }
        // the bodies of H: the COM of each link, then the payload at the tip
        var ja: array<vec2<f32>, NP1>;
        var jb: array<vec2<f32>, NP1>;
        var cm: array<vec2<f32>, NP1>;
        for (var m = 0u; m < N; m++) {
            cm[m] = p[m] + P.links[m].z * e[m];
            ja[m] = jw(cm[m], m, a);
            jb[m] = jw(cm[m], m, b);
        }
        cm[N] = x;
        ja[N] = jw(x, N - 1u, a);
        jb[N] = jw(x, N - 1u, b);
        for (var k = 0u; k < N; k++) {
            var dk = dot(sv.u, djw(x, N - 1u, a, k)) + dot(sv.v, djw(r, lk, b, k));
            for (var m = 0u; m < NP1; m++) {
                let lm = min(m, N - 1u);
                let mass = select(P.links[lm].y, P.payload, m == N);
                dk -= mass * (dot(djw(cm[m], lm, b, k), ja[m]) + dot(jb[m], djw(cm[m], lm, a, k)));
            }
            g[k] += pt.z * dk;
        }
    }
    return g;
}

// h(q, q̇) after kinematics(): Σ_k m_k (c_k − p_j) × a_k + m_L (x − p_j) × a_tip, a = J̇ q̇ of each body
fn coriolis(qd: array<f32, N>) -> array<f32, N> {
    var th: array<f32, N>;
    var acc_t = 0.0;
    for (var k = 0u; k < N; k++) {
        acc_t += qd[k];
        th[k] = acc_t;
    }
    var out: array<f32, N>;
    // a_k: acceleration of the COM of link k at q̈ = 0; prefix sums of the links before it
    var prefix = vec2<f32>(0.0, 0.0);
    for (var k = 0u; k < N; k++) {
        let lk = P.links[k];
        let w2 = th[k] * th[k];
        let a_com = prefix - lk.z * w2 * e[k];
        let c = p[k] + lk.z * e[k];
        for (var j = 0u; j < N; j++) {
            out[j] += select(0.0, lk.y * cross2(c - p[j], a_com), j <= k);
        }
        prefix = prefix - lk.x * w2 * e[k];
    }
    for (var j = 0u; j < N; j++) {
        out[j] += P.payload * cross2(p[N] - p[j], prefix);
    }
    return out;
}

struct Accel {
    qdd: array<f32, N>,
    ok: bool,
}

// forward dynamics q̈ = H⁻¹ (T − h − g − B q̇) (crate::cpu::dynamics::forward_dynamics)
fn accel(cs: array<vec2<f32>, N>, qd: array<f32, N>, t: array<f32, N>) -> Accel {
    kinematics(cs);
    let ok = inertia();
    let hc = coriolis(qd);
    var rhs: array<f32, N>;
    for (var k = 0u; k < N; k++) {
        let b = P.friction[k / 4u][k % 4u];
        rhs[k] = t[k] - hc[k] - P.gravity * hB[k].x - b * qd[k];
    }
    return Accel(solve(rhs), ok);
}

struct Ref {
    x: vec2<f32>,
    xd: vec2<f32>,
    xdd: vec2<f32>,
}

// crate::sim::Trajectory::at
fn reference(t: f32) -> Ref {
    let a0 = P.traj[0];
    let a1 = P.traj[1];
    let a2 = P.traj[2];
    let origin = a0.xy;
    if (P.traj_kind == 0u) {
        return Ref(origin, vec2<f32>(0.0), vec2<f32>(0.0));
    }
    let dir = a0.zw;
    let length = a1.x;
    let accel_l = a1.z;
    let vpeak = a1.w;
    let t_acc = a2.x;
    let t_cruise = a2.y;
    let tau = t - a1.y;
    let total = 2.0 * t_acc + t_cruise;
    var s = 0.0;
    var v = 0.0;
    var a = 0.0;
    if (tau <= 0.0) {
    } else if (tau < t_acc) {
        s = 0.5 * accel_l * tau * tau;
        v = accel_l * tau;
        a = accel_l;
    } else if (tau < t_acc + t_cruise) {
        s = 0.5 * accel_l * t_acc * t_acc + vpeak * (tau - t_acc);
        v = vpeak;
    } else if (tau < total) {
        let r = total - tau;
        s = length - 0.5 * accel_l * r * r;
        v = accel_l * r;
        a = -accel_l;
    } else {
        s = length;
    }
    return Ref(origin + s * dir, v * dir, a * dir);
}

struct Control {
    tau: array<f32, N>,
    e_norm: f32,
    s: f32,
    ok: u32, // 0 fine, else a divergence reason
}

// τ of eq. 33 (crate::cpu::control::Controller::torque)
fn control(cs: array<vec2<f32>, N>, qd: array<f32, N>, r: Ref, kg: f32, flags: u32) -> Control {
    var out: Control;
    // φ and φ̇ first: they overwrite the scratch state
    var phi: array<f32, N>;
    var phid: array<f32, N>;
    if (kg != 0.0 && P.n_points > 0u) {
        let g = gradient(cs);
        if ((flags & FLAG_PHI_DOT_ZERO) == 0u) {
            let gu = gradient(shifted(cs, qd, P.hess_h));
            let gd = gradient(shifted(cs, qd, -P.hess_h));
            for (var k = 0u; k < N; k++) {
                phid[k] = kg * P.kk[k / 4u][k % 4u] * (gu[k] - gd[k]) / (2.0 * P.hess_h);
            }
        }
        for (var k = 0u; k < N; k++) {
            phi[k] = kg * P.kk[k / 4u][k % 4u] * g[k];
        }
    }
    kinematics(cs);
    if (!inertia()) {
        out.ok = DIV_INERTIA;
        return out;
    }
    let jx = jac_x();
    let x = p[N];
    // J q̇, J̇ q̇ (tip), G = J Jᵀ, M = J H⁻¹ Jᵀ
    var xdot = vec2<f32>(0.0);
    var acc_t = 0.0;
    var jdqd = vec2<f32>(0.0);
    var g00 = 0.0;
    var g01 = 0.0;
    var g11 = 0.0;
    var m00 = 0.0;
    var m01 = 0.0;
    var m11 = 0.0;
    for (var k = 0u; k < N; k++) {
        xdot += vec2<f32>(jx.j0[k], jx.j1[k]) * qd[k];
        acc_t += qd[k];
        jdqd -= P.links[k].x * acc_t * acc_t * e[k];
        g00 += jx.j0[k] * jx.j0[k];
        g01 += jx.j0[k] * jx.j1[k];
        g11 += jx.j1[k] * jx.j1[k];
        m00 += jx.j0[k] * jx.x0[k];
        m01 += jx.j0[k] * jx.x1[k];
        m11 += jx.j1[k] * jx.x1[k];
    }
    let g_det = g00 * g11 - g01 * g01;
    let m_det = m00 * m11 - m01 * m01;
    // crate::cpu::SINGULAR_RATIO = 1e-10 on σmin/σmax, i.e. det(G) / tr(G)² ≳ 1e-20: f32 cannot resolve that, so
    // the kernel's rule is the f32 one of the sweep kernel (det(G) ≤ 1e-12 tr(G)²)
    if (!(g_det > 1e-12 * (g00 + g11) * (g00 + g11)) || !(m_det > 0.0)) {
        out.ok = DIV_SINGULAR;
        return out;
    }
    let err = r.x - x;
    let ed = r.xd - xdot;
    let a = r.xdd + P.kp.zw * ed + P.kp.xy * err - jdqd;
    // b = φ̇ + K_n (φ − q̇); w = b + J# (a − J b)
    var b: array<f32, N>;
    var jb = vec2<f32>(0.0);
    for (var k = 0u; k < N; k++) {
        b[k] = phid[k] + P.kn[k / 4u][k % 4u] * (phi[k] - qd[k]);
        jb += vec2<f32>(jx.j0[k], jx.j1[k]) * b[k];
    }
    let c = a - jb;
    var w = b;
    if ((flags & FLAG_DYN) != 0u) {
        // J̄ c = X M⁻¹ c
        let mi = vec2<f32>(m11 * c.x - m01 * c.y, m00 * c.y - m01 * c.x) / m_det;
        for (var k = 0u; k < N; k++) {
            w[k] += jx.x0[k] * mi.x + jx.x1[k] * mi.y;
        }
    } else {
        // J⁺ c = Jᵀ G⁻¹ c
        let gi = vec2<f32>(g11 * c.x - g01 * c.y, g00 * c.y - g01 * c.x) / g_det;
        for (var k = 0u; k < N; k++) {
            w[k] += jx.j0[k] * gi.x + jx.j1[k] * gi.y;
        }
    }
    let hw = h_mul(w);
    let hc = coriolis(qd);
    for (var k = 0u; k < N; k++) {
        var tk = hw[k] + hc[k] + P.gravity * hB[k].x;
        if ((flags & FLAG_COMP_FRICTION) != 0u) {
            tk += P.friction[k / 4u][k % 4u] * qd[k];
        }
        out.tau[k] = tk;
    }
    out.e_norm = length(err);
    out.s = objective_x(jx.x0, jx.x1);
    return out;
}

fn finite(v: f32) -> bool {
    let b = bitcast<u32>(v);
    return (b & 0x7f800000u) != 0x7f800000u;
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let id = gid.x + gid.y * nwg.x * 64u;
    if (id >= P.rollouts) {
        return;
    }
    let inp = inputs[id];
    var st = states[id];
    if (st.done != 0u) {
        return;
    }
    var q: array<f32, N>;
    var qd: array<f32, N>;
    var qf: array<i32, N>;
    for (var k = 0u; k < N; k++) {
        // the host zeroes the states before the first dispatch
        if (st.step == 0u) {
            qf[k] = i32(round(inp.q0[k] * Q_SCALE));
            qd[k] = 0.0;
        } else {
            qf[k] = st.q_fix[k];
            qd[k] = st.qd[k];
        }
        q[k] = f32(qf[k]) / Q_SCALE;
    }
    let end = min(P.step_begin + P.step_count, P.total_steps);
    let dt = P.dt;
    var step = st.step;
    loop {
        // every step is evaluated once: a dispatch stops before `end` unless `end` is the last step
        if (step > end || (step == end && end != P.total_steps)) {
            break;
        }
        let t = f32(step) * dt;
        let kg = select(0.0, inp.kg, step >= inp.kg_on);
        let cs = trig(q);
        let ctl = control(cs, qd, reference(t), kg, inp.flags);
        if (ctl.ok != 0u) {
            st.diverged = ctl.ok;
            st.div_step = step;
            st.done = 1u;
            break;
        }
        if (ctl.e_norm > st.max_e) {
            st.max_e = ctl.e_norm;
            st.max_step = step;
        }
        st.sum_e2 += ctl.e_norm * ctl.e_norm;
        if (step == inp.on) {
            st.e_at.x = ctl.e_norm;
            st.s_at.x = ctl.s;
        }
        if (step == inp.kg_on) {
            st.e_at.y = ctl.e_norm;
            st.s_at.y = ctl.s;
        }
        if (step == inp.off) {
            st.e_at.z = ctl.e_norm;
            st.s_at.z = ctl.s;
        }
        if (inp.traj_slot != 0xffffffffu && step % P.traj_every == 0u) {
            let base = (inp.traj_slot * P.traj_len + step / P.traj_every) * (3u + N);
            traj[base] = t;
            traj[base + 1u] = ctl.e_norm;
            traj[base + 2u] = ctl.s;
            for (var k = 0u; k < N; k++) {
                traj[base + 3u + k] = q[k];
            }
        }
        if (step == P.total_steps) {
            st.e_at.w = ctl.e_norm;
            st.s_at.w = ctl.s;
            st.done = 1u;
            break;
        }
        // zero-order hold: τ + J_Fᵀ F₀ from the start of the step (kinematics() still holds q's state)
        var held = ctl.tau;
        if (step >= inp.on && step < inp.off) {
            kinematics(cs);
            let r = body_point(inp.link, inp.dist);
            let f = vec2<f32>(inp.fx, inp.fy);
            for (var k = 0u; k < N; k++) {
                held[k] += select(0.0, dot(perp(r - p[k]), f), k <= inp.link);
            }
        }
        // RK4; the stage configurations q + c·dt·v are reached by rotating the (cos, sin) pairs of q
        let a1 = accel(cs, qd, held);
        var v2: array<f32, N>;
        for (var k = 0u; k < N; k++) {
            v2[k] = qd[k] + 0.5 * dt * a1.qdd[k];
        }
        let a2 = accel(shifted(cs, qd, 0.5 * dt), v2, held);
        var v3: array<f32, N>;
        for (var k = 0u; k < N; k++) {
            v3[k] = qd[k] + 0.5 * dt * a2.qdd[k];
        }
        let a3 = accel(shifted(cs, v2, 0.5 * dt), v3, held);
        var v4: array<f32, N>;
        for (var k = 0u; k < N; k++) {
            v4[k] = qd[k] + dt * a3.qdd[k];
        }
        let a4 = accel(shifted(cs, v3, dt), v4, held);
        var bad = !(a1.ok && a2.ok && a3.ok && a4.ok);
        var fast = false;
        for (var k = 0u; k < N; k++) {
            let dq = dt / 6.0 * (qd[k] + 2.0 * v2[k] + 2.0 * v3[k] + v4[k]);
            bad = bad || !finite(dq) || abs(dq) > 1.0;
            if (!bad) {
                qf[k] += i32(round(dq * Q_SCALE));
                if (qf[k] > 1073741824) {
                    qf[k] -= Q_TURN;
                }
                if (qf[k] < -1073741824) {
                    qf[k] += Q_TURN;
                }
            }
            q[k] = f32(qf[k]) / Q_SCALE;
            qd[k] = qd[k] + dt / 6.0 * (a1.qdd[k] + 2.0 * a2.qdd[k] + 2.0 * a3.qdd[k] + a4.qdd[k]);
            bad = bad || !finite(q[k]) || !finite(qd[k]);
            fast = fast || abs(qd[k]) > P.speed_limit;
        }
        if (bad || fast) {
            st.diverged = select(DIV_SPEED, DIV_NONFINITE, bad);
            st.div_step = step + 1u;
            st.done = 1u;
            break;
        }
        step += 1u;
    }
    st.step = step;
    for (var k = 0u; k < N; k++) {
        st.q_fix[k] = qf[k];
        st.qd[k] = qd[k];
    }
    states[id] = st;
}
