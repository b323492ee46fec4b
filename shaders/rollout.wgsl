// Disturbed closed-loop rollouts, one per invocation, f32: the controller of eq. 33 with the null-space gradient
// of S = Σ w_i s(A_F,i) (eqs. 39–40), the plant of eq. 29 with joint friction, classical RK4 with the torque and
// the external force held over each step (zero-order hold), a hold or line reference, one force with on/off
// steps and a k_g step per rollout. Each dispatch advances every rollout by `step_count` steps from its stored
// state, so long runs never block the device.
//
// Port of crate::cpu::control (both gradient metrics: K = diag(k), or H⁻¹ with FLAG_INERTIA), crate::cpu::dynamics
// and crate::sim; the mathematics and the conventions are documented there. The host prepends the generated
// constants (N, WG, MAX_LINKS, MAX_POINTS, the FLAG_* codes of RolloutIn.flags and the DIV_* codes of
// RolloutState.diverged, NO_TRAJ_SLOT, and the specialisation SPEC_FLAGS, OPTIMISED and N_POINTS: see
// src/gpu/rollout.rs, `specialise`) and shaders/arm.wgsl (kinematics, H, Cholesky, solves, J and X = H⁻¹Jᵀ, the
// Gram and force sums, the f32 singular rule, ∇s, h, forward dynamics, the reference). Differences from the f64
// path, all for f32: the Hessian of S along q̇ by central differences with the step `hess_h` given by the host
// (larger than the f64 path's, to keep rounding out of it); joint angles accumulated in fixed point (see
// RolloutState).
//
// The kernel is compiled per strategy and side: SPEC_FLAGS holds the FLAG_* bits of every rollout of the dispatch
// (the host groups them so; RolloutIn.flags is not read), and OPTIMISED = 0 compiles the rollouts without
// optimisation (k_g = 0) with no gradient code at all, so that no invocation runs masked work for another's
// inverse, metric or k_g; N_POINTS, the number of optimised points, makes the loops over them fixed (a run-time
// bound there kept the driver from unrolling the gradient: 1.3–1.5× on lavapipe). Per step it evaluates the plant
// and H's Cholesky factor once at q for the controller, the held force and the first RK4 stage (and h(q, q̇) for
// both), the two gradients of φ̇ at q ± h q̇, and s only at the steps that record it. Keep the structs in sync with
// src/gpu/rollout.rs (GpuRolloutParams, GpuRolloutIn, GpuRolloutState); tests/structure/gpu_layout.rs checks them against
// naga's layout.

// The step loop, the records and the fixed-point scale of q (2²⁸ per radian, wrapped by a turn beyond ±4 rad) are
// shaders/rounds.wgsl's, appended by the host; this kernel supplies its hooks below (State … advance).
alias State = RolloutState;
alias In = RolloutIn;

struct Params {
    rollouts: u32,       // the end of the dispatch's rollouts
    step_begin: u32,
    step_count: u32,
    total_steps: u32,
    dt: f32,
    hess_h: f32,
    gravity: f32,
    payload: f32,
    n_points: u32,       // = N_POINTS, the constant the kernel is compiled for
    traj_kind: u32,      // 0 hold, 1 line
    traj_every: u32,
    traj_len: u32,       // saved samples per selected rollout
    speed_limit: f32,
    first: u32,          // the dispatch's first rollout: invocation i runs rollout first + i (< rollouts)
    _pad1: u32,
    _pad2: u32,
    kp: vec4<f32>,       // kp.xy, kv.xy
    traj: array<vec4<f32>, 3>, // [from.x, from.y, dir.x, dir.y], [length, start, accel, vpeak], [t_acc, t_cruise, 0, 0]
    // per joint, packed four to a vec4 (uniform arrays have 16-byte strides)
    kn: array<vec4<f32>, MAX_LINKS / 4u>,
    kk: array<vec4<f32>, MAX_LINKS / 4u>,   // diagonal of K in φ = k_g K ∇S
    friction: array<vec4<f32>, MAX_LINKS / 4u>,
    links: array<vec4<f32>, MAX_LINKS>, // length, mass, com, inertia
    points: array<vec4<f32>, MAX_POINTS>, // link (as f32), dist, weight, 0
}

struct RolloutIn {
    q0: array<f32, MAX_LINKS>,
    fx: f32,
    fy: f32,
    link: u32,
    dist: f32,
    on: u32,
    off: u32,
    kg: f32,
    kg_on: u32,
    flags: u32,
    traj_slot: u32,      // NO_TRAJ_SLOT: no saved trajectory
    _pad0: u32,
    _pad1: u32,
}

struct RolloutState {
    // q in fixed point (units of 2⁻²⁸ rad), accumulated exactly: in f32 a step's increment dt·q̇ falls below
    // the rounding of q near rest, and the arm would stall ~1e-5 m from its target
    q_fix: array<i32, MAX_LINKS>,
    qd: array<f32, MAX_LINKS>,
    step: u32,
    diverged: u32,       // 0, or the DIV_* code of the reason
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

// (cos δ, sin δ) for the small angles of finite differences and RK4 stages, branch-free and accurate at any δ
// (so that no lane runs cos and sin masked for a fast neighbour): δ reduced to [−π, π] (two Cody–Waite parts of
// 2π), the Taylor series of a quarter of it (terms to x¹⁰, error < 2e-9 for |x| ≤ π/4), then two doublings.
fn small_rot(d: f32) -> vec2<f32> {
    let turns = round(d * 0.15915494);
    let x = 0.25 * ((d - turns * 6.28125) - turns * 1.9353072e-3);
    let x2 = x * x;
    let c = 1.0 - x2 * (0.5 - x2 * (1.0 / 24.0 - x2 * (1.0 / 720.0 - x2 * (1.0 / 40320.0 - x2 / 3628800.0))));
    let sn = x * (1.0 - x2 * (1.0 / 6.0 - x2 * (1.0 / 120.0 - x2 * (1.0 / 5040.0 - x2 / 362880.0))));
    let h = vec2<f32>(c * c - sn * sn, 2.0 * c * sn);
    return vec2<f32>(h.x * h.x - h.y * h.y, 2.0 * h.x * h.y);
}

// the pairs of q + t·v from those of q
fn shifted(cs: array<vec2<f32>, N>, v: array<f32, N>, t: f32) -> array<vec2<f32>, N> {
    var out: array<vec2<f32>, N>;
    for (var k = 0u; k < N; k++) {
        out[k] = rot(cs[k], small_rot(t * v[k]));
    }
    return out;
}

// S = Σ w_i s(A_F,i) (eq. 40) after kinematics(), inertia() and jac_x()
fn objective_x(jx: JacX) -> f32 {
    var acc = 0.0;
    for (var pi = 0u; pi < N_POINTS; pi++) {
        let pt = P.points[pi];
        let lk = u32(pt.x);
        let fs = force_sums(body_point(lk, pt.y), lk, jx);
        acc += pt.z * sigma_max(fs.k00, fs.k01, fs.k10, fs.k11);
    }
    return acc;
}

// ∇S = Σ w_i ∇s(A_F,i) (arm.wgsl's grad_s) from the scratch state of kinematics(), inertia() and jac_x()
fn gradient_here(jx: JacX) -> array<f32, N> {
    var g: array<f32, N>;
    for (var pi = 0u; pi < N_POINTS; pi++) {
        let pt = P.points[pi];
        let d = grad_s(jx, u32(pt.x), pt.y);
        for (var k = 0u; k < N; k++) {
            g[k] += pt.z * d[k];
        }
    }
    return g;
}

// K ∇S without k_g (crate::cpu::control::Controller::metric_gradient) from the scratch state: ∇S, or with
// FLAG_INERTIA H⁻¹∇S through the Cholesky factor of the same configuration (the diagonal of K is applied by the
// caller)
fn metric_gradient_here(jx: JacX) -> array<f32, N> {
    let g = gradient_here(jx);
    if ((SPEC_FLAGS & FLAG_INERTIA) != 0u) {
        return solve(g);
    }
    return g;
}

// K ∇S at the configuration whose joints have the (cos, sin) cs (overwrites the scratch state)
fn metric_gradient(cs: array<vec2<f32>, N>) -> array<f32, N> {
    kinematics(cs);
    _ = inertia();
    return metric_gradient_here(jac_x());
}

// the viscous friction coefficients b_k of the joints
fn friction() -> array<f32, N> {
    var b: array<f32, N>;
    for (var k = 0u; k < N; k++) {
        b[k] = P.friction[k / 4u][k % 4u];
    }
    return b;
}

struct Control {
    tau: array<f32, N>,
    // h(q, q̇), which the first RK4 stage reuses
    hc: array<f32, N>,
    e_norm: f32,
    s: f32,
    ok: u32, // 0 fine, else a divergence reason (DIV_*)
}

// The diagonal of K = diag(kk), or ones for K = H⁻¹ (FLAG_INERTIA: kk is not applied).
fn metric_diagonal() -> array<f32, N> {
    var kk: array<f32, N>;
    for (var k = 0u; k < N; k++) {
        kk[k] = select(P.kk[k / 4u][k % 4u], 1.0, (SPEC_FLAGS & FLAG_INERTIA) != 0u);
    }
    return kk;
}

// φ̇ = k_g K (∇S(q + h q̇) − ∇S(q − h q̇)) / 2h where the gradient is on and φ̇ is not dropped (else 0); it
// overwrites the scratch state.
fn phi_dot(cs: array<vec2<f32>, N>, qd: array<f32, N>, kg: f32, kk: array<f32, N>, grad: bool) -> array<f32, N> {
    var phid: array<f32, N>;
    if (grad && (SPEC_FLAGS & FLAG_PHI_DOT_ZERO) == 0u) {
        let gu = metric_gradient(shifted(cs, qd, P.hess_h));
        let gd = metric_gradient(shifted(cs, qd, -P.hess_h));
        for (var k = 0u; k < N; k++) {
            phid[k] = kg * kk[k] * (gu[k] - gd[k]) / (2.0 * P.hess_h);
        }
    }
    return phid;
}

// w = b + J# c: J̄ c = X M⁻¹ c (FLAG_DYN), else J⁺ c = Jᵀ G⁻¹ c.
fn plus_inverse_times(b: array<f32, N>, c: vec2<f32>, jx: JacX, gr: Gram) -> array<f32, N> {
    var w = b;
    if ((SPEC_FLAGS & FLAG_DYN) != 0u) {
        let mi = vec2<f32>(gr.m11 * c.x - gr.m01 * c.y, gr.m00 * c.y - gr.m01 * c.x) / gr.m_det;
        for (var k = 0u; k < N; k++) {
            w[k] += jx.x0[k] * mi.x + jx.x1[k] * mi.y;
        }
    } else {
        let gi = vec2<f32>(gr.g11 * c.x - gr.g01 * c.y, gr.g00 * c.y - gr.g01 * c.x) / gr.g_det;
        for (var k = 0u; k < N; k++) {
            w[k] += jx.j0[k] * gi.x + jx.j1[k] * gi.y;
        }
    }
    return w;
}

// τ = H w + h + g (+ B q̇ with FLAG_COMP_FRICTION), from H w and h.
fn torque(hw: array<f32, N>, hc: array<f32, N>, qd: array<f32, N>) -> array<f32, N> {
    var tau: array<f32, N>;
    for (var k = 0u; k < N; k++) {
        var tk = hw[k] + hc[k] + P.gravity * hB[k].x;
        if ((SPEC_FLAGS & FLAG_COMP_FRICTION) != 0u) {
            tk += P.friction[k / 4u][k % 4u] * qd[k];
        }
        tau[k] = tk;
    }
    return tau;
}

// τ of eq. 33 (crate::cpu::control::Controller::torque), and s where `want_s`. Leaves the scratch state (p, e, H
// and its Cholesky factor) of q for the held force and the first RK4 stage.
fn control(cs: array<vec2<f32>, N>, qd: array<f32, N>, r: Ref, kg: f32, want_s: bool) -> Control {
    var out: Control;
    let grad = OPTIMISED != 0u && kg != 0.0 && N_POINTS > 0u;
    let kk = metric_diagonal();
    // φ̇ first: it overwrites the scratch state
    let phid = phi_dot(cs, qd, kg, kk, grad);
    kinematics(cs);
    if (!inertia()) {
        out.ok = DIV_INERTIA;
        return out;
    }
    let jx = jac_x();
    // φ = k_g K ∇S at q, from the controller's own kinematics, H and factor
    var phi: array<f32, N>;
    if (grad) {
        let g = metric_gradient_here(jx);
        for (var k = 0u; k < N; k++) {
            phi[k] = kg * kk[k] * g[k];
        }
    }
    let x = p[N];
    // J q̇, J̇ q̇ (tip)
    var xdot = vec2<f32>(0.0);
    var acc_t = 0.0;
    var jdqd = vec2<f32>(0.0);
    for (var k = 0u; k < N; k++) {
        xdot += vec2<f32>(jx.j0[k], jx.j1[k]) * qd[k];
        acc_t += qd[k];
        jdqd -= P.links[k].x * acc_t * acc_t * e[k];
    }
    // G = J Jᵀ, M = J H⁻¹ Jᵀ and the f32 singular rule (arm.wgsl; coarser than crate::cpu::SINGULAR_RATIO)
    let gr = gram(jx);
    if (singular_f32(gr)) {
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
    let w = plus_inverse_times(b, a - jb, jx, gr);
    out.hc = coriolis(qd);
    out.tau = torque(h_mul(w), out.hc, qd);
    out.e_norm = length(err);
    if (want_s) {
        out.s = objective_x(jx);
    }
    return out;
}

// q̈ of the first RK4 stage at the configuration that control() left in the scratch state (arm.wgsl's accel
// without its kinematics, inertia() and h: the same numbers)
fn accel_here(hc: array<f32, N>, qd: array<f32, N>, t: array<f32, N>, friction: array<f32, N>) -> array<f32, N> {
    var rhs: array<f32, N>;
    for (var k = 0u; k < N; k++) {
        rhs[k] = t[k] - hc[k] - P.gravity * hB[k].x - friction[k] * qd[k];
    }
    return solve(rhs);
}

// zero-order hold: τ + J_Fᵀ F₀ from the start of the step (the scratch state is still q's)
fn held_torque(inp: RolloutIn, step: u32, tau: array<f32, N>) -> array<f32, N> {
    var held = tau;
    if (step >= inp.on && step < inp.off) {
        let r = body_point(inp.link, inp.dist);
        let f = vec2<f32>(inp.fx, inp.fy);
        for (var k = 0u; k < N; k++) {
            held[k] += select(0.0, dot(perp(r - p[k]), f), k <= inp.link);
        }
    }
    return held;
}

// One RK4 step from (q, q̇) under the held torque; the stage configurations q + c·dt·v are reached by rotating the
// (cos, sin) pairs of q. q advances in fixed point (a turn is added or taken where it passes ±4 rad); the code is
// DIV_NONFINITE for a non-finite value or a step of more than 1 rad, else DIV_SPEED for a joint speed past the
// limit.
fn rk4(cs: array<vec2<f32>, N>, qf0: array<i32, N>, qd0: array<f32, N>, held: array<f32, N>, hc: array<f32, N>, fric: array<f32, N>) -> Advance {
    let dt = P.dt;
    var out: Advance;
    out.qf = qf0;
    out.qd = qd0;
    let qd = qd0;
    let a1 = accel_here(hc, qd, held, fric);
    var v2: array<f32, N>;
    for (var k = 0u; k < N; k++) {
        v2[k] = qd[k] + 0.5 * dt * a1[k];
    }
    let a2 = accel(shifted(cs, qd, 0.5 * dt), v2, held, P.gravity, fric);
    var v3: array<f32, N>;
    for (var k = 0u; k < N; k++) {
        v3[k] = qd[k] + 0.5 * dt * a2.qdd[k];
    }
    let a3 = accel(shifted(cs, v2, 0.5 * dt), v3, held, P.gravity, fric);
    var v4: array<f32, N>;
    for (var k = 0u; k < N; k++) {
        v4[k] = qd[k] + dt * a3.qdd[k];
    }
    let a4 = accel(shifted(cs, v3, dt), v4, held, P.gravity, fric);
    var bad = !(a2.ok && a3.ok && a4.ok);
    var fast = false;
    for (var k = 0u; k < N; k++) {
        let dq = dt / 6.0 * (qd[k] + 2.0 * v2[k] + 2.0 * v3[k] + v4[k]);
        bad = bad || !finite(dq) || abs(dq) > 1.0;
        if (!bad) {
            out.qf[k] += i32(round(dq * Q_SCALE));
            if (out.qf[k] > 1073741824) {
                out.qf[k] -= Q_TURN;
            }
            if (out.qf[k] < -1073741824) {
                out.qf[k] += Q_TURN;
            }
        }
        let qk = f32(out.qf[k]) / Q_SCALE;
        out.qd[k] = qd[k] + dt / 6.0 * (a1[k] + 2.0 * a2.qdd[k] + 2.0 * a3.qdd[k] + a4.qdd[k]);
        bad = bad || !finite(qk) || !finite(out.qd[k]);
        fast = fast || abs(out.qd[k]) > P.speed_limit;
    }
    out.code = select(select(0u, DIV_SPEED, fast), DIV_NONFINITE, bad);
    return out;
}

// The hooks of shaders/rounds.wgsl's step loop.
struct Here {
    q: array<f32, N>,
    cs: array<vec2<f32>, N>,
}

fn begin_rollout(st: ptr<function, State>) {}

fn here_at(qf: array<i32, N>) -> Here {
    var h: Here;
    h.q = to_q(qf);
    h.cs = trig(h.q);
    return h;
}

fn check_here(st: ptr<function, State>, here: Here, step: u32) {}

fn control_at(here: Here, qd: array<f32, N>, step: u32, kg: f32, want_s: bool) -> Control {
    return control(here.cs, qd, reference(P.traj_kind, P.traj, f32(step) * P.dt), kg, want_s);
}

fn advance(here: Here, qf: array<i32, N>, qd: array<f32, N>, inp: In, step: u32, ctl: Control) -> Advance {
    return rk4(here.cs, qf, qd, held_torque(inp, step, ctl.tau), ctl.hc, friction());
}
