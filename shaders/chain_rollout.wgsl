// Disturbed closed-loop rollouts of a spatial (URDF) chain with the position task, one per invocation, f32: the
// spatial twin of shaders/rollout.wgsl. The controller of eq. 33 with the null-space gradient of
// S = Σ w_i s(A_F,i) (eqs. 39–40), the plant of eq. 29 with the URDF joint damping, classical RK4 with the torque
// and the external force held over each step (zero-order hold), a hold or line reference, one force with on/off
// steps and a k_g step per rollout, and the joint-limit flag. Each dispatch advances every rollout by
// `step_count` steps from its stored state.
//
// Port of crate::cpu::control::Controller::torque (J⁺ or J̄, K = diag(k) or H⁻¹ with FLAG_INERTIA, φ̇ by central
// differences of K∇S along q̇ or zero, friction compensation), crate::cpu::measures::sensitivity_gradient_arm
// (∇s analytic), crate::cpu::arm::Arm::forward_dynamics and crate::sim::run_general; the mathematics is documented
// there. crate::gpu::chain::chain_kernel_source prepends the constants (N, M = 3, WG, MAX_LINKS, CHAIN_HEADER,
// CHAIN_STRIDE, then crate::gpu::chain_rollout's: MAX_POINTS, the FLAG_*, DIV_* codes, NO_TRAJ_SLOT, NO_LIMIT,
// PROBE_FLOATS and the specialisation SPEC_FLAGS, OPTIMISED, N_POINTS) and the spatial prelude shaders/chain.wgsl
// (kinematics, CRBA + Cholesky, solves, RNEA, forward dynamics, small Cholesky, Jacobi). Differences from the f64
// path, all for f32: φ̇'s central-difference step `hess_h` from the host (crate::gpu::rollout::HESS_STEP_F32);
// the stage configurations of RK4 in plain f32 q + c·dt·v, the accumulated q in fixed point (ChainRolloutState);
// the singularity rule of the spatial kernels (small_chol: a pivot of J Jᵀ, or of J H⁻¹ Jᵀ for J̄, below 1e-12 of
// the largest diagonal entry).
//
// ∇s (sensitivity_gradient_arm): with H = L Lᵀ, T = L⁻¹Jᵀ and F = L⁻¹J_Fᵀ (forward substitutions), A = J H⁻¹ J_Fᵀ
// = Tᵀ F; its top singular pair (u, v) from cyclic Jacobi on AᵀA accumulating the rotations (v the eigenvector of
// the largest eigenvalue, s = ‖A v‖, u = A v / s; the pair's sign does not matter: ∇s is even in it); then
// a = H⁻¹ J_Fᵀ v = L⁻ᵀ F v, b = H⁻¹ Jᵀ u = L⁻ᵀ T u and ∂s/∂q_k = u·(∂J_k a) + v·(∂J_F,k b) − bᵀ ∂H_k a by
// djac_times and dinertia_form (ports of crate::cpu::rigid::derivatives). In f32 v is accurate to about
// u·λ₁/(λ₁ − λ₂) (λ the eigenvalues of AᵀA, u = 2⁻²⁴), which the gradient inherits to first order.
//
// Specialisation as in rollout.wgsl: SPEC_FLAGS holds the FLAG_* bits of every rollout of the dispatch,
// OPTIMISED = 0 compiles the rollouts without optimisation with no gradient code, N_POINTS fixes the loops over
// the optimised points. Loops run over the full 0..N with masks and index no private array by a run-time value;
// backward loops count an i32 down so that the index is the loop's counter (shaders/chain.wgsl's header says why).
// Keep the structs in sync with src/gpu/chain_rollout.rs (tests/structure/gpu_layout.rs checks them against naga).

// The step loop, the records and the fixed-point scale of q (Q_SCALE, Q_TURN) are shaders/rounds.wgsl's, appended
// by the host; this kernel supplies its hooks below (State … advance).
alias State = ChainRolloutState;
alias In = ChainRolloutIn;
const Q_WRAP: i32 = 1073741824; // 4 rad: a revolute joint without limits wraps by a turn beyond ±4 rad
// |q| a joint that does not wrap (prismatic, or revolute with limits) may reach: past it the rollout stops with
// DIV_RANGE (2²⁸·7.5 + one step's bound 2²⁸ stays below 2³¹)
const Q_RANGE: f32 = 7.5;

struct Params {
    rollouts: u32,       // the end of the dispatch's rollouts
    step_begin: u32,
    step_count: u32,
    total_steps: u32,
    dt: f32,
    hess_h: f32,
    speed_limit: f32,
    n_points: u32,       // = N_POINTS
    traj_kind: u32,      // 0 hold, 1 line
    traj_every: u32,
    traj_len: u32,       // saved samples per selected rollout
    first: u32,          // the dispatch's first rollout
    kp: vec4<f32>,       // xyz
    kv: vec4<f32>,       // xyz
    // [from, 0], [dir, 0], [length, start, accel, vpeak], [t_acc, t_cruise, 0, 0]
    traj: array<vec4<f32>, 4>,
    kn: array<vec4<f32>, MAX_LINKS / 4u>,
    kk: array<vec4<f32>, MAX_LINKS / 4u>, // the diagonal of K in φ = k_g K ∇S
    points: array<vec4<f32>, MAX_POINTS>, // the optimised points: offset in the body's frame (xyz), weight
    point_body: array<vec4<u32>, MAX_POINTS / 4u>,
}

struct ChainRolloutIn {
    q0: array<f32, MAX_LINKS>,
    force: vec4<f32>,    // world vector (xyz), N
    offset: vec4<f32>,   // the force point in its body's frame (xyz)
    body: u32,
    on: u32,
    off: u32,            // u32::MAX: never off
    kg: f32,
    kg_on: u32,
    traj_slot: u32,      // NO_TRAJ_SLOT: no saved trajectory
    _pad0: u32,
    _pad1: u32,
}

struct ChainRolloutState {
    // q in fixed point (units of 2⁻²⁸ rad or m), accumulated exactly (rollout.wgsl says why)
    q_fix: array<i32, MAX_LINKS>,
    qd: array<f32, MAX_LINKS>,
    step: u32,
    diverged: u32,       // 0, or the DIV_* code of the reason
    div_step: u32,
    max_step: u32,
    max_e: f32,
    sum_e2: f32,
    // the first evaluated step at whose start a joint was outside its limits, and the smallest such joint
    // (NO_LIMIT: none)
    limit_joint: u32,
    limit_step: u32,
    done: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
    // ‖e‖ and s at: the force's onset, the k_g step, the force's end, the end of the run (before each acts)
    e_at: vec4<f32>,
    s_at: vec4<f32>,
}

@group(0) @binding(0) var<uniform> P: Params;
// the packed chain (crate::gpu::chain::pack, CHAIN_HEADER + CHAIN_STRIDE·N words) as a uniform binding: under
// lavapipe the unoptimised rollouts ran ~20% faster than with it in a storage binding (every stage reads it)
@group(0) @binding(1) var<uniform> CHAIN: array<vec4<f32>, CHAIN_HEADER + CHAIN_STRIDE * N>;
@group(0) @binding(2) var<storage, read> inputs: array<ChainRolloutIn>;
@group(0) @binding(3) var<storage, read_write> states: array<ChainRolloutState>;
@group(0) @binding(4) var<storage, read_write> traj: array<f32>;

fn chain_word(i: u32) -> vec4<f32> {
    return CHAIN[i];
}

// The task reference x, ẋ, ẍ at time t (crate::sim::Trajectory::at, packed by crate::gpu::chain_rollout::
// trajectory_params).
struct Ref3 {
    x: vec3<f32>,
    xd: vec3<f32>,
    xdd: vec3<f32>,
}

fn reference3(t: f32) -> Ref3 {
    let origin = P.traj[0].xyz;
    if (P.traj_kind == 0u) {
        return Ref3(origin, vec3<f32>(0.0), vec3<f32>(0.0));
    }
    let dir = P.traj[1].xyz;
    let a1 = P.traj[2];
    let length = a1.x;
    let accel_l = a1.z;
    let vpeak = a1.w;
    let t_acc = P.traj[3].x;
    let t_cruise = P.traj[3].y;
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
    return Ref3(origin + s * dir, v * dir, a * dir);
}

// Lᵀ x = y, the back substitution of chain_solve, with chain_inertia's factor.
fn chain_back(y: array<f32, N>) -> array<f32, N> {
    var x = y;
    for (var kk = i32(N) - 1; kk >= 0; kk--) {
        let i = u32(kk);
        var a = x[i];
        for (var k = 0u; k < N; k++) {
            a -= select(0.0, hm[k * N + i], k > i) * x[k];
        }
        x[i] = a * h_inv_d[i];
    }
    return x;
}

// L⁻¹ Cᵀ for the three rows of linear Jacobian columns C (3 forward substitutions): row i is L⁻¹ (C_i)ᵀ.
fn forward3(c: array<vec3<f32>, N>) -> array<array<f32, N>, 3> {
    var out: array<array<f32, N>, 3>;
    for (var i = 0u; i < 3u; i++) {
        var row: array<f32, N>;
        for (var k = 0u; k < N; k++) {
            row[k] = c[k][i];
        }
        out[i] = chain_forward(row);
    }
    return out;
}

// Tᵀ F as a mat3x3 (columns): entry (i, c) = T_i · F_c = (J H⁻¹ J_Fᵀ)_ic.
fn tf_product(t: array<array<f32, N>, 3>, f: array<array<f32, N>, 3>) -> mat3x3<f32> {
    var a = mat3x3<f32>(vec3<f32>(0.0), vec3<f32>(0.0), vec3<f32>(0.0));
    for (var c = 0u; c < 3u; c++) {
        var col = vec3<f32>(0.0);
        for (var i = 0u; i < 3u; i++) {
            var acc = 0.0;
            for (var k = 0u; k < N; k++) {
                acc += t[i][k] * f[c][k];
            }
            col[i] = acc;
        }
        a[c] = col;
    }
    return a;
}

// The top singular triple of a 3×3 matrix (crate::cpu::measures::top_singular_any on the f64 path): cyclic
// Jacobi on AᵀA with the rotations accumulated, v the eigenvector of the largest eigenvalue, s = ‖A v‖, u = A v/s
// (0 where s = 0).
struct Top {
    s: f32,
    u: vec3<f32>,
    v: vec3<f32>,
}

// One Jacobi rotation zeroing the (p, q) entry of a symmetric 3×3 matrix, r the third index (the rotation J(p, q, θ)
// of Golub & Van Loan 8.4, Algorithm 8.5.2, applied to the five entries of the symmetric matrix it changes,
// J_pp = J_qq = c, J_pq = s, J_qp = −s: returns the new (app, aqq), (arp, arq)), with the accumulated rotations'
// columns p and q:
// V ← V J changes only those, to c v_p − s v_q and s v_p + c v_q. The same rotations as the full products
// Jᵀ M J and V J, with the zeroed entry set to 0 exactly and a sixth of the arithmetic.
struct RotV {
    pq: vec2<f32>,
    r: vec2<f32>,
    vp: vec3<f32>,
    vq: vec3<f32>,
}

fn jacobi_step_v(app: f32, aqq: f32, apq: f32, arp: f32, arq: f32, vp: vec3<f32>, vq: vec3<f32>) -> RotV {
    let cs = jacobi_rotation(app, aqq, apq);
    let t = select(cs.y / cs.x, 0.0, cs.y == 0.0);
    return RotV(
        vec2<f32>(app - t * apq, aqq + t * apq),
        vec2<f32>(cs.x * arp - cs.y * arq, cs.y * arp + cs.x * arq),
        cs.x * vp - cs.y * vq,
        cs.y * vp + cs.x * vq,
    );
}

fn top_singular(a: mat3x3<f32>) -> Top {
    let m = transpose(a) * a;
    // the diagonal (a00, a11, a22) and the off-diagonal (a01, a02, a12), as Sym3
    var d = vec3<f32>(m[0][0], m[1][1], m[2][2]);
    var o = vec3<f32>(m[1][0], m[2][0], m[2][1]);
    var v0 = vec3<f32>(1.0, 0.0, 0.0);
    var v1 = vec3<f32>(0.0, 1.0, 0.0);
    var v2 = vec3<f32>(0.0, 0.0, 1.0);
    for (var sweep = 0u; sweep < JACOBI_SWEEPS; sweep++) {
        // (p, q) = (0, 1), r = 2
        var st = jacobi_step_v(d.x, d.y, o.x, o.y, o.z, v0, v1);
        d = vec3<f32>(st.pq.x, st.pq.y, d.z);
        o = vec3<f32>(0.0, st.r.x, st.r.y);
        v0 = st.vp;
        v1 = st.vq;
        // (p, q) = (0, 2), r = 1
        st = jacobi_step_v(d.x, d.z, o.y, o.x, o.z, v0, v2);
        d = vec3<f32>(st.pq.x, d.y, st.pq.y);
        o = vec3<f32>(st.r.x, 0.0, st.r.y);
        v0 = st.vp;
        v2 = st.vq;
        // (p, q) = (1, 2), r = 0
        st = jacobi_step_v(d.y, d.z, o.z, o.x, o.y, v1, v2);
        d = vec3<f32>(d.x, st.pq.x, st.pq.y);
        o = vec3<f32>(st.r.x, st.r.y, 0.0);
        v1 = st.vp;
        v2 = st.vq;
    }
    var v = v0;
    var lam = d.x;
    v = select(v, v1, d.y > lam);
    lam = max(lam, d.y);
    v = select(v, v2, d.z > lam);
    let av = a * v;
    let s = length(av);
    return Top(s, select(vec3<f32>(0.0), av / s, s > 0.0), v);
}

// (∂J_v/∂q_k) w and (∂J_ω/∂q_k) w for every k from a point's columns c (crate::cpu::rigid::derivatives::
// djac_times_into). Needs chain_frames.
struct DJac {
    l: array<vec3<f32>, N>,
    a: array<vec3<f32>, N>,
}

fn djac_times(c: Cols, w: array<f32, N>) -> DJac {
    var out: DJac;
    var after_lin = vec3<f32>(0.0);
    var after_ang = vec3<f32>(0.0);
    for (var kk = i32(N) - 1; kk >= 0; kk--) {
        let k = u32(kk);
        let rev = !prismatic(k);
        out.l[k] = select(vec3<f32>(0.0), cross(fr_axis[k], after_lin), rev);
        out.a[k] = select(vec3<f32>(0.0), cross(fr_axis[k], after_ang), rev);
        after_lin += c.lin[k] * w[k];
        after_ang += c.ang[k] * w[k];
    }
    var before = vec3<f32>(0.0);
    for (var k = 0u; k < N; k++) {
        before += c.ang[k] * w[k];
        out.l[k] += cross(before, c.lin[k]);
    }
    return out;
}

// Σ_k c_k w_k.
fn jac_times(c: array<vec3<f32>, N>, w: array<f32, N>) -> vec3<f32> {
    var acc = vec3<f32>(0.0);
    for (var k = 0u; k < N; k++) {
        acc += c[k] * w[k];
    }
    return acc;
}

// bᵀ (∂H/∂q_k) a for every k (crate::cpu::rigid::derivatives::dinertia_form_into): H = Σ_bodies m J_cᵀ J_c +
// J_ωᵀ I_w J_ω by the product rule. Needs chain_frames.
fn dinertia_form(a: array<f32, N>, b: array<f32, N>) -> array<f32, N> {
    var out: array<f32, N>;
    for (var body = 0u; body < N; body++) {
        let wb = world_body(body);
        let cols = chain_columns(body, wb.c);
        let ja = jac_times(cols.lin, a);
        let jb = jac_times(cols.lin, b);
        let wa = jac_times(cols.ang, a);
        let wbv = jac_times(cols.ang, b);
        let da = djac_times(cols, a);
        let db = djac_times(cols, b);
        let iwa = wb.i * wa;
        let iwb = wb.i * wbv;
        for (var k = 0u; k < N; k++) {
            var t = wb.m * (dot(db.l[k], ja) + dot(jb, da.l[k]));
            t += dot(db.a[k], iwa) + dot(iwb, da.a[k]);
            let ak = fr_axis[k];
            let turn = dot(wbv, cross(ak, iwa)) - dot(iwb, cross(ak, wa));
            t += select(0.0, turn, k <= body && !prismatic(k));
            out[k] += t;
        }
    }
    return out;
}

fn point_body(i: u32) -> u32 {
    return P.point_body[i / 4u][i % 4u];
}

// S = Σ w_i s(A_F,i) (eq. 40) with T = L⁻¹Jᵀ of the tip. Needs chain_frames and chain_inertia.
fn objective_t(t: array<array<f32, N>, 3>) -> f32 {
    var acc = 0.0;
    for (var pi = 0u; pi < N_POINTS; pi++) {
        let pt = P.points[pi];
        let body = point_body(pi);
        let jf = chain_columns(body, chain_point(body, pt.xyz));
        acc += pt.w * sigma_max3(tf_product(t, forward3(jf.lin)));
    }
    return acc;
}

// ∇S = Σ w_i ∇s(A_F,i) (crate::cpu::measures::sensitivity_gradient_arm, the header says how) with the tip's
// columns jt and T = L⁻¹Jᵀ. Needs chain_frames and chain_inertia.
fn gradient_t(jt: Cols, t: array<array<f32, N>, 3>) -> array<f32, N> {
    var g: array<f32, N>;
    for (var pi = 0u; pi < N_POINTS; pi++) {
        let pt = P.points[pi];
        let body = point_body(pi);
        let jf = chain_columns(body, chain_point(body, pt.xyz));
        let f = forward3(jf.lin);
        let top = top_singular(tf_product(t, f));
        var fv: array<f32, N>;
        var tu: array<f32, N>;
        for (var k = 0u; k < N; k++) {
            fv[k] = f[0][k] * top.v.x + f[1][k] * top.v.y + f[2][k] * top.v.z;
            tu[k] = t[0][k] * top.u.x + t[1][k] * top.u.y + t[2][k] * top.u.z;
        }
        let a = chain_back(fv);
        let b = chain_back(tu);
        let dta = djac_times(jt, a);
        let dfb = djac_times(jf, b);
        let dh = dinertia_form(a, b);
        for (var k = 0u; k < N; k++) {
            g[k] += pt.w * (dot(top.u, dta.l[k]) + dot(top.v, dfb.l[k]) - dh[k]);
        }
    }
    return g;
}

// The tip's columns (crate::model::chain::Chain::tip_point). Needs chain_frames.
fn tip_columns() -> Cols {
    return chain_columns(N - 1u, chain_tip());
}

// K ∇S without k_g or the diagonal of K (Controller::metric_gradient): ∇S, or with FLAG_INERTIA H⁻¹∇S with the
// same configuration's factor. Needs chain_frames and chain_inertia.
fn metric_gradient_here(jt: Cols, t: array<array<f32, N>, 3>) -> array<f32, N> {
    let g = gradient_t(jt, t);
    if ((SPEC_FLAGS & FLAG_INERTIA) != 0u) {
        return chain_solve(g);
    }
    return g;
}

// K ∇S at q (overwrites the scratch state).
fn metric_gradient(q: array<f32, N>) -> array<f32, N> {
    chain_frames(q);
    _ = chain_inertia();
    let jt = tip_columns();
    return metric_gradient_here(jt, forward3(jt.lin));
}

fn damping(k: u32) -> f32 {
    return joint_word(k, 5u).w;
}

struct Control {
    tau: array<f32, N>,
    // h(q, q̇) + g(q), which the first RK4 stage reuses
    hg: array<f32, N>,
    e_norm: f32,
    s: f32,
    ok: u32, // 0 fine, else a divergence reason (DIV_*)
}

// The singularity rule and J# c: J⁺ c = Jᵀ (J Jᵀ)⁻¹ c, or J̄ c = H⁻¹ Jᵀ (J H⁻¹ Jᵀ)⁻¹ c with FLAG_DYN; ok false
// where small_chol refuses J Jᵀ (or J H⁻¹ Jᵀ for J̄). Needs chain_inertia.
struct Inv {
    w: array<f32, N>,
    ok: bool,
}

fn inverse_times(jt: Cols, t: array<array<f32, N>, 3>, c: vec3<f32>) -> Inv {
    var out: Inv;
    var g: array<f32, M * M>;
    var li: array<f32, M * M>;
    for (var i = 0u; i < 3u; i++) {
        for (var j = 0u; j < 3u; j++) {
            var sg = 0.0;
            var sl = 0.0;
            for (var k = 0u; k < N; k++) {
                sg += jt.lin[k][i] * jt.lin[k][j];
                sl += t[i][k] * t[j][k];
            }
            g[i * 3u + j] = sg;
            li[i * 3u + j] = sl;
        }
    }
    let cg = small_chol(g);
    out.ok = cg.ok;
    let cv = array<f32, M>(c.x, c.y, c.z);
    if ((SPEC_FLAGS & FLAG_DYN) != 0u) {
        let cl = small_chol(li);
        out.ok = out.ok && cl.ok;
        let y = small_solve(cl, cv);
        var jy: array<f32, N>;
        for (var k = 0u; k < N; k++) {
            jy[k] = dot(jt.lin[k], vec3<f32>(y[0], y[1], y[2]));
        }
        out.w = chain_solve(jy);
    } else {
        let y = small_solve(cg, cv);
        for (var k = 0u; k < N; k++) {
            out.w[k] = dot(jt.lin[k], vec3<f32>(y[0], y[1], y[2]));
        }
    }
    return out;
}

// τ of eq. 33 (Controller::torque), and S where `want_s`. Leaves the scratch state (frames, H and its factor) of
// q for the held force and the first RK4 stage.
fn control(q: array<f32, N>, qd: array<f32, N>, r: Ref3, kg: f32, want_s: bool) -> Control {
    var out: Control;
    let grad = OPTIMISED != 0u && kg != 0.0 && N_POINTS > 0u;
    var kk: array<f32, N>;
    for (var k = 0u; k < N; k++) {
        kk[k] = select(P.kk[k / 4u][k % 4u], 1.0, (SPEC_FLAGS & FLAG_INERTIA) != 0u);
    }
    // φ̇ = k_g K (∇S(q + h q̇) − ∇S(q − h q̇)) / 2h first: it overwrites the scratch state
    var phid: array<f32, N>;
    if (grad && (SPEC_FLAGS & FLAG_PHI_DOT_ZERO) == 0u) {
        var up: array<f32, N>;
        var down: array<f32, N>;
        for (var k = 0u; k < N; k++) {
            up[k] = q[k] + P.hess_h * qd[k];
            down[k] = q[k] - P.hess_h * qd[k];
        }
        let gu = metric_gradient(up);
        let gd = metric_gradient(down);
        for (var k = 0u; k < N; k++) {
            phid[k] = kg * kk[k] * (gu[k] - gd[k]) / (2.0 * P.hess_h);
        }
    }
    chain_frames(q);
    if (!chain_inertia()) {
        out.ok = DIV_INERTIA;
        return out;
    }
    let x = chain_tip();
    let jt = chain_columns(N - 1u, x);
    let t = forward3(jt.lin);
    var phi: array<f32, N>;
    if (grad) {
        let g = metric_gradient_here(jt, t);
        for (var k = 0u; k < N; k++) {
            phi[k] = kg * kk[k] * g[k];
        }
    }
    chain_motion(qd, vec3<f32>(0.0));
    let jdqd = chain_point_acceleration(N - 1u, x);
    let xdot = jac_times(jt.lin, qd);
    let err = r.x - x;
    let ed = r.xd - xdot;
    let a = r.xdd + P.kv.xyz * ed + P.kp.xyz * err - jdqd;
    // b = φ̇ + K_n (φ − q̇); w = b + J# (a − J b)
    var b: array<f32, N>;
    for (var k = 0u; k < N; k++) {
        b[k] = phid[k] + P.kn[k / 4u][k % 4u] * (phi[k] - qd[k]);
    }
    let inv = inverse_times(jt, t, a - jac_times(jt.lin, b));
    if (!inv.ok) {
        out.ok = DIV_SINGULAR;
        return out;
    }
    var w: array<f32, N>;
    for (var k = 0u; k < N; k++) {
        w[k] = b[k] + inv.w[k];
    }
    out.hg = chain_rnea(qd, true);
    for (var i = 0u; i < N; i++) {
        var hw = 0.0;
        for (var j = 0u; j < N; j++) {
            hw += chain_h(i, j) * w[j];
        }
        var tk = hw + out.hg[i];
        if ((SPEC_FLAGS & FLAG_COMP_FRICTION) != 0u) {
            tk += damping(i) * qd[i];
        }
        out.tau[i] = tk;
    }
    out.e_norm = length(err);
    if (want_s) {
        out.s = objective_t(t);
    }
    return out;
}

// τ + J_Fᵀ F₀ of the rollout's force where it acts during `step` (chain_frames of q in the scratch state).
fn held_torque(inp: ChainRolloutIn, step: u32, tau: array<f32, N>) -> array<f32, N> {
    var held = tau;
    if (step >= inp.on && step < inp.off) {
        let c = chain_columns(inp.body, chain_point(inp.body, inp.offset.xyz));
        for (var k = 0u; k < N; k++) {
            held[k] += dot(c.lin[k], inp.force.xyz);
        }
    }
    return held;
}

// q̈ of the first RK4 stage from control()'s scratch state and h + g (chain_accel without its RNEA).
fn accel_here(hg: array<f32, N>, qd: array<f32, N>, held: array<f32, N>) -> array<f32, N> {
    var rhs: array<f32, N>;
    for (var k = 0u; k < N; k++) {
        rhs[k] = held[k] - hg[k] - damping(k) * qd[k];
    }
    return chain_solve(rhs);
}

struct Stage {
    qdd: array<f32, N>,
    ok: bool,
}

// q̈ at q + c·v under the held torques.
fn accel_at(q: array<f32, N>, v: array<f32, N>, c: f32, qd: array<f32, N>, held: array<f32, N>) -> Stage {
    var qs: array<f32, N>;
    for (var k = 0u; k < N; k++) {
        qs[k] = q[k] + c * v[k];
    }
    chain_frames(qs);
    let ok = chain_inertia();
    return Stage(chain_accel(qd, held), ok);
}

// The smallest joint outside its limits at q (word +7 of the packed chain), or NO_LIMIT.
fn limit_hit(q: array<f32, N>) -> u32 {
    var hit = NO_LIMIT;
    for (var kk = i32(N) - 1; kk >= 0; kk--) {
        let k = u32(kk);
        let lim = joint_word(k, 7u);
        hit = select(hit, k, q[k] < lim.x || q[k] > lim.y);
    }
    return hit;
}

// Whether joint k wraps by a turn (revolute without limits) rather than stopping at ±Q_RANGE.
fn wraps(k: u32) -> bool {
    let lim = joint_word(k, 7u);
    return joint_word(k, 3u).w < 0.5 && lim.x <= -3.0e38 && lim.y >= 3.0e38;
}

// The fixed-point coordinate qf (q as f32) advanced by dq: exactly, by the rounded increment, where |dq| ≤ 1 rad
// (m), the only case of a run that is not diverging; else from q + dq in f32 (a wrapping joint reduced to
// [−π, π] first; a joint that does not wrap has passed ±Q_RANGE if it does not fit, which the caller reports).
// A non-finite dq leaves qf as it was (the caller reports it).
fn advanced(qf: i32, q: f32, dq: f32, wrap: bool) -> i32 {
    if (!finite(dq)) {
        return qf;
    }
    if (abs(dq) <= 1.0) {
        var v = qf + i32(round(dq * Q_SCALE));
        v = select(v, v - Q_TURN, wrap && v > Q_WRAP);
        v = select(v, v + Q_TURN, wrap && v < -Q_WRAP);
        return v;
    }
    var x = q + dq;
    x = select(x, x - 6.2831855 * round(x * 0.15915494), wrap);
    return select(qf, i32(round(x * Q_SCALE)), abs(x) <= Q_RANGE);
}

// One RK4 step from (q, q̇) under `held`; control() left q's scratch state and h + g.
fn rk4(qf0: array<i32, N>, q: array<f32, N>, qd: array<f32, N>, held: array<f32, N>, hg: array<f32, N>) -> Advance {
    let dt = P.dt;
    let a1 = accel_here(hg, qd, held);
    var v2: array<f32, N>;
    for (var k = 0u; k < N; k++) {
        v2[k] = qd[k] + 0.5 * dt * a1[k];
    }
    let a2 = accel_at(q, qd, 0.5 * dt, v2, held);
    var v3: array<f32, N>;
    for (var k = 0u; k < N; k++) {
        v3[k] = qd[k] + 0.5 * dt * a2.qdd[k];
    }
    let a3 = accel_at(q, v2, 0.5 * dt, v3, held);
    var v4: array<f32, N>;
    for (var k = 0u; k < N; k++) {
        v4[k] = qd[k] + dt * a3.qdd[k];
    }
    let a4 = accel_at(q, v3, dt, v4, held);
    var out: Advance;
    out.qf = qf0;
    // the f64 path's order (crate::sim::run::check_state): not finite, then too fast; then what only the fixed
    // point refuses, a joint that does not wrap leaving ±Q_RANGE
    var bad = !(a2.ok && a3.ok && a4.ok);
    var fast = false;
    var range = false;
    for (var k = 0u; k < N; k++) {
        let dq = dt / 6.0 * (qd[k] + 2.0 * v2[k] + 2.0 * v3[k] + v4[k]);
        bad = bad || !finite(dq);
        let wrap = wraps(k);
        range = range || (!wrap && abs(q[k] + dq) > Q_RANGE);
        out.qf[k] = advanced(out.qf[k], q[k], dq, wrap);
        out.qd[k] = qd[k] + dt / 6.0 * (a1[k] + 2.0 * a2.qdd[k] + 2.0 * a3.qdd[k] + a4.qdd[k]);
        bad = bad || !finite(out.qd[k]);
        fast = fast || abs(out.qd[k]) > P.speed_limit;
    }
    out.code = select(select(select(0u, DIV_RANGE, range), DIV_SPEED, fast), DIV_NONFINITE, bad);
    return out;
}

// The hooks of shaders/rounds.wgsl's step loop.
struct Here {
    q: array<f32, N>,
}

fn begin_rollout(st: ptr<function, State>) {
    (*st).limit_joint = NO_LIMIT;
}

fn here_at(qf: array<i32, N>) -> Here {
    var h: Here;
    h.q = to_q(qf);
    return h;
}

// The joint-limit flag: the first evaluated step at whose start a joint is outside its limits, and that joint.
fn check_here(st: ptr<function, State>, here: Here, step: u32) {
    if ((*st).limit_joint == NO_LIMIT) {
        let hit = limit_hit(here.q);
        if (hit != NO_LIMIT) {
            (*st).limit_joint = hit;
            (*st).limit_step = step;
        }
    }
}

fn control_at(here: Here, qd: array<f32, N>, step: u32, kg: f32, want_s: bool) -> Control {
    return control(here.q, qd, reference3(f32(step) * P.dt), kg, want_s);
}

fn advance(here: Here, qf: array<i32, N>, qd: array<f32, N>, inp: In, step: u32, ctl: Control) -> Advance {
    return rk4(qf, here.q, qd, held_torque(inp, step, ctl.tau), ctl.hg);
}
