// Arm mathematics shared by the compute kernels, f32. crate::gpu::kernel_source writes a header of constants
// generated from the Rust side (N, the arm's link count, WG, MAX_LINKS and each kernel's own: see the Rust
// constants named in kernel_source's callers), then this prelude, then the kernel (shaders/sweep.wgsl,
// shaders/rollout.wgsl, shaders/stages.wgsl). Every function is a port of an f64 twin in crate::cpu (named in
// its comment), where the mathematics and the equation numbers are documented; tests/gpu_kernels/gpu_stages.rs holds each
// one against its twin on random arms.
//
// Each kernel supplies the link parameters through `fn link(k: u32) -> vec4<f32>` (length, mass, com, inertia)
// and `fn payload_mass() -> f32`. Every loop runs over the full 0..N with masks instead of run-time bounds, and
// no array is indexed by a run-time value, so that the driver can unroll the loops and keep the arrays in
// registers.
//
// Changing any expression here changes the kernels' results in the last bits: the sweep and rollout outputs are
// compared byte for byte with the previous version's when this file is restructured.

const NP1: u32 = N + 1u;     // joint positions p_0…p_n

// per-invocation scratch: joint positions p_0…p_n and link directions e_k = e(θ_k) (filled by kinematics() or
// the kernel), H through its suffix sums, and H's Cholesky factor (filled by inertia())
var<private> p: array<vec2<f32>, NP1>;
var<private> e: array<vec2<f32>, N>;
var<private> hA: array<f32, N>;
var<private> hB: array<vec2<f32>, N>;
var<private> chol: array<f32, N * N>;
var<private> inv_d: array<f32, N>;

// ẑ × v
fn perp(v: vec2<f32>) -> vec2<f32> {
    return vec2<f32>(-v.y, v.x);
}

// ẑ · (a × b)
fn cross2(a: vec2<f32>, b: vec2<f32>) -> f32 {
    return a.x * b.y - a.y * b.x;
}

// the rotation of a by the unit vector b = (cos δ, sin δ) (a product of complex numbers)
fn rot(a: vec2<f32>, b: vec2<f32>) -> vec2<f32> {
    return vec2<f32>(a.x * b.x - a.y * b.y, a.x * b.y + a.y * b.x);
}

// (cos q_k, sin q_k) of every joint. The rollout kernel calls trigonometry once per step and reaches the nearby
// configurations it needs (finite differences, RK4 stages) by rotating these pairs.
fn trig(q: array<f32, N>) -> array<vec2<f32>, N> {
    var cs: array<vec2<f32>, N>;
    for (var k = 0u; k < N; k++) {
        cs[k] = vec2<f32>(cos(q[k]), sin(q[k]));
    }
    return cs;
}

// One joint of the forward kinematics (crate::cpu::kinematics::joint_positions): e(θ_k) = e(θ_{k−1}) rotated by
// q_k, whose (cos, sin) is cs, and p_{k+1} = p_k + l_k e(θ_k). Takes and returns e(θ_{k−1}), e(θ_k) (e(θ_{−1}) =
// x̂); p[0] must be set.
fn kinematics_joint(k: u32, dir: vec2<f32>, cs: vec2<f32>) -> vec2<f32> {
    let d = rot(dir, cs);
    e[k] = d;
    p[k + 1u] = p[k] + link(k).x * d;
    return d;
}

// Forward kinematics of all n joints (crate::cpu::kinematics::joint_positions) into the scratch p and e, from
// the (cos, sin) of the joints (trig()).
fn kinematics(cs: array<vec2<f32>, N>) {
    var dir = vec2<f32>(1.0, 0.0);
    p[0] = vec2<f32>(0.0, 0.0);
    for (var k = 0u; k < N; k++) {
        dir = kinematics_joint(k, dir, cs[k]);
    }
}

// The body point r = p_link + d e_link (crate::cpu::kinematics::point), as Σ_k w_k e_k with w_k = l_k before the
// link and d on it, so that no array is indexed by the run-time `link`. Needs p and e.
fn body_point(link_index: u32, d: f32) -> vec2<f32> {
    var r = vec2<f32>(0.0, 0.0);
    for (var k = 0u; k < N; k++) {
        r += select(select(0.0, d, k == link_index), link(k).x, k < link_index) * e[k];
    }
    return r;
}

// Column k of the point Jacobian J_F of a point r on link lk (eq. 8, crate::cpu::kinematics::point_jacobian):
// ẑ × (r − p_k) for k ≤ lk, else 0. Needs p.
fn jf_col(r: vec2<f32>, lk: u32, k: u32) -> vec2<f32> {
    return select(0.0, 1.0, k <= lk) * perp(r - p[k]);
}

// Largest singular value of [[a, b], [c, d]] (crate::cpu::inverse::singular_values2): σ_max² is the larger
// eigenvalue of AᵀA, ½‖A‖_F² + √(d1² + off²), written without cancellation.
fn sigma_max(a: f32, b: f32, c: f32, d: f32) -> f32 {
    let half = 0.5 * (a * a + b * b + c * c + d * d);
    let d1 = 0.5 * (a * a + b * b - c * c - d * d);
    let off = a * c + b * d;
    return sqrt(half + sqrt(d1 * d1 + off * off));
}

struct Triplet {
    u: vec2<f32>,
    v: vec2<f32>,
    s: f32,
}

// The largest singular triplet (σ₁, u₁, v₁) of D = [[a, b], [c, d]], D v₁ = σ₁ u₁
// (crate::cpu::measures::top_singular): v₁ from the symmetric eigenproblem of DᵀD = [[pp, qq], [qq, rr]], from
// whichever of its two eigenvector formulas does not cancel; x̂ where a vector vanishes.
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
    return Triplet(select(vec2<f32>(1.0, 0.0), dv / s, s > 0.0), v, s);
}

// atan2 with ~2e-7 relative error (the f64 twin is f64::atan2; Cephes atanf: octant reduction to |t| ≤ tan(π/8),
// then a minimax polynomial). The built-in atan2/acos of some drivers (lavapipe among them) are accurate to only
// ~1e-4 rad.
fn atan2_acc(y: f32, x: f32) -> f32 {
    let ax = abs(x);
    let ay = abs(y);
    let swap = ay > ax;
    let num = select(ay, ax, swap);
    let den = select(ax, ay, swap);
    var t = 0.0;
    if (den > 0.0) {
        t = num / den; // in [0, 1]
    }
    var base = 0.0;
    var u = t;
    if (t > 0.41421356) {
        base = 0.78539816;
        u = (t - 1.0) / (t + 1.0);
    }
    let z = u * u;
    var a = base + ((((8.05374449538e-2 * z - 1.38776856032e-1) * z + 1.99777106478e-1) * z
        - 3.33329491539e-1) * z * u + u);
    if (swap) {
        a = 1.5707963 - a;
    }
    if (x < 0.0) {
        a = 3.1415927 - a;
    }
    return select(a, -a, y < 0.0);
}

// acos(c) for c in [−1, 1] as atan2(√(1 − c²), c) (the f64 twin is f64::acos, used by
// crate::cpu::ik::solve_last_two), with atan2_acc's accuracy.
fn acos_acc(c: f32) -> f32 {
    return atan2_acc(sqrt(max(0.0, 1.0 - c * c)), c);
}

// H (crate::cpu::dynamics::inertia) through suffix sums over the bodies beyond joint j:
//   A_j = Σ_{k≥j} (m_k ‖c_k − p_j‖² + I_k) + m_L ‖x − p_j‖²,  B_j = Σ_{k≥j} m_k (c_k − p_j) + m_L (x − p_j),
//   H_ij = A_j + (p_j − p_i)·B_j  (i ≤ j),
// built from joint n down with relative vectors only: A_j = A_{j+1} + 2 l_j e_j·B_{j+1} + l_j² M_{j+1}
// + m_j l_c,j² + I_j and B_j = B_{j+1} + (M_{j+1} l_j + m_j l_c,j) e_j, M_{j+1} = mass beyond joint j.
// Then the Cholesky factor H = L Lᵀ (nalgebra's Cholesky on the f64 path). False if H is not positive
// definite. Needs p and e. (B_j.x is also the gravity torque g_j / g₀: crate::cpu::dynamics::gravity.)
fn inertia() -> bool {
    var a_next = 0.0;
    var b_next = vec2<f32>(0.0, 0.0);
    var m_next = payload_mass();
    for (var kk = 0u; kk < N; kk++) {
        let j = N - 1u - kk;
        let lk = link(j);
        a_next = a_next + 2.0 * lk.x * dot(e[j], b_next) + lk.x * lk.x * m_next + lk.y * lk.z * lk.z + lk.w;
        b_next = b_next + (m_next * lk.x + lk.y * lk.z) * e[j];
        m_next = m_next + lk.y;
        hA[j] = a_next;
        hB[j] = b_next;
    }
    var ok = true;
    for (var j = 0u; j < N; j++) {
        for (var i = 0u; i < N; i++) {
            // H_ij with i ≥ j is H_ji = A_i + (p_i − p_j)·B_i
            var acc = hA[i] + dot(p[i] - p[j], hB[i]);
            for (var k = 0u; k < N; k++) {
                acc -= select(0.0, chol[i * N + k] * chol[j * N + k], k < j);
            }
            if (i == j) {
                ok = ok && acc > 0.0;
                let d = sqrt(max(acc, 1e-30));
                chol[j * N + j] = d;
                inv_d[j] = 1.0 / d;
            } else {
                chol[i * N + j] = select(0.0, acc * inv_d[j], i > j);
            }
        }
    }
    return ok;
}

// H_ij from the suffix sums of inertia()
fn h_entry(i: u32, j: u32) -> f32 {
    let a = max(i, j);
    let b = min(i, j);
    return hA[a] + dot(p[a] - p[b], hB[a]);
}

// H v from the suffix sums of inertia()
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

// H⁻¹ b from the Cholesky factor of inertia(): forward, then back substitution (nalgebra's Cholesky::solve)
fn solve(b: array<f32, N>) -> array<f32, N> {
    var x: array<f32, N>;
    for (var i = 0u; i < N; i++) {
        var a = b[i];
        for (var k = 0u; k < N; k++) {
            a -= select(0.0, chol[i * N + k], k < i) * x[k];
        }
        x[i] = a * inv_d[i];
    }
    for (var kk = 0u; kk < N; kk++) {
        let i = N - 1u - kk;
        var a = x[i];
        for (var k = 0u; k < N; k++) {
            a -= select(0.0, chol[k * N + i], k > i) * x[k];
        }
        x[i] = a * inv_d[i];
    }
    return x;
}

struct JacX {
    j0: array<f32, N>,
    j1: array<f32, N>,
    x0: array<f32, N>,
    x1: array<f32, N>,
}

// The tip Jacobian J (rows j0, j1; crate::cpu::kinematics::jacobian: column k = ẑ × (x − p_k)) and
// X = H⁻¹ Jᵀ (columns x0, x1; two solves). Needs p and inertia().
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

struct Gram {
    // G = J Jᵀ
    g00: f32,
    g01: f32,
    g11: f32,
    // M = J H⁻¹ Jᵀ = J X (symmetric)
    m00: f32,
    m01: f32,
    m11: f32,
    g_det: f32,
    m_det: f32,
}

// The Gram matrices G = J Jᵀ (J⁺ = Jᵀ G⁻¹, eq. 10) and M = J H⁻¹ Jᵀ (J̄ = X M⁻¹, eq. 26) and their determinants,
// from jac_x() (crate::cpu::inverse::generalized forms both on the f64 path).
fn gram(jx: JacX) -> Gram {
    var g: Gram;
    for (var k = 0u; k < N; k++) {
        g.g00 += jx.j0[k] * jx.j0[k];
        g.g01 += jx.j0[k] * jx.j1[k];
        g.g11 += jx.j1[k] * jx.j1[k];
        g.m00 += jx.j0[k] * jx.x0[k];
        g.m01 += jx.j0[k] * jx.x1[k];
        g.m11 += jx.j1[k] * jx.x1[k];
    }
    g.g_det = g.g00 * g.g11 - g.g01 * g.g01;
    g.m_det = g.m00 * g.m11 - g.m01 * g.m01;
    return g;
}

// The f32 singularity rule of the kernels: J is singular where (σ_min/σ_max)² < 1e-12, i.e. det(G) ≤ 1e-12 tr(G)²,
// or where M is not positive definite. crate::cpu::SINGULAR_RATIO = 1e-10 on σ_min/σ_max, i.e.
// det(G) / tr(G)² ≳ 1e-20: f32 cannot resolve that, so the f32 rule is coarser.
fn singular_f32(g: Gram) -> bool {
    return !(g.g_det > 1e-12 * (g.g00 + g.g11) * (g.g00 + g.g11)) || !(g.m_det > 0.0);
}

struct ForceSums {
    // K = J_F X, so that J H⁻¹ J_Fᵀ = Kᵀ
    k00: f32,
    k01: f32,
    k10: f32,
    k11: f32,
    // A = J J_Fᵀ
    a00: f32,
    a01: f32,
    a10: f32,
    a11: f32,
}

// The 2×2 products of the point Jacobian J_F of a point r on link lk (eq. 8) with J and X = H⁻¹ Jᵀ, over the
// columns k ≤ lk: the static maps J⁺ᵀ J_Fᵀ = G⁻¹ A and J̄ᵀ J_Fᵀ = M⁻¹ Kᵀ (eqs. 10, 26, 28;
// crate::cpu::measures::static_map) and s = σ_max(K) (eq. 31; crate::cpu::measures::sensitivity) follow from
// them. Needs p and jac_x().
fn force_sums(r: vec2<f32>, lk: u32, jx: JacX) -> ForceSums {
    var s: ForceSums;
    for (var k = 0u; k < N; k++) {
        let col = jf_col(r, lk, k);
        s.k00 += col.x * jx.x0[k];
        s.k01 += col.x * jx.x1[k];
        s.k10 += col.y * jx.x0[k];
        s.k11 += col.y * jx.x1[k];
        s.a00 += jx.j0[k] * col.x;
        s.a01 += jx.j0[k] * col.y;
        s.a10 += jx.j1[k] * col.x;
        s.a11 += jx.j1[k] * col.y;
    }
    return s;
}

// The prefix sums of a joint-space vector w along the chain that ∇s reads (grad_s): S_k = Σ_{c≤k} w_c and
// U_k = Σ_{c≤k} w_c (p_k − p_c), by U_k = U_{k−1} + S_{k−1} l_{k−1} e_{k−1} (relative vectors only). With them,
// for a point r on link lk, J_r w = ẑ × W with W = S_lk (r − p_lk) + U_lk, and (∂J_r/∂q_k) w = U_k − W for
// k ≤ lk (0 beyond). Needs e.
struct Prefix {
    s: array<f32, N>,
    u: array<vec2<f32>, N>,
}

fn prefix_sums(w: array<f32, N>) -> Prefix {
    var out: Prefix;
    var s = 0.0;
    var u = vec2<f32>(0.0);
    for (var k = 0u; k < N; k++) {
        if (k > 0u) {
            u += s * link(k - 1u).x * e[k - 1u];
        }
        s += w[k];
        out.s[k] = s;
        out.u[k] = u;
    }
    return out;
}

// ∇s, the gradient over q of s(q, A_F) = σ₁(D), D = J H⁻¹ J_Fᵀ, for the body point (lk, dist), analytic
// (crate::cpu::measures::sensitivity_gradient, where the formulas are derived): with a = H⁻¹ J_Fᵀ v₁ and
// b = H⁻¹ Jᵀ u₁, ∂s/∂q_k = u₁ᵀ (∂J/∂q_k) a + v₁ᵀ (∂J_F/∂q_k) b − bᵀ (∂H/∂q_k) a. In O(n) through the prefix
// sums of a and b (prefix_sums): bᵀ (∂H/∂q_k) a = Σ_m m_m [((∂J_m/∂q_k) b)·(J_m a) + (J_m b)·((∂J_m/∂q_k) a)]
// over the bodies m beyond joint k (each link's COM, the payload at the tip), where the W-parts of ∂J_m/∂q_k
// cancel (W_b·(ẑ × W_a) + (ẑ × W_b)·W_a = 0), leaving U_k(b)·Σ_m m_m J_m a + U_k(a)·Σ_m m_m J_m b, two suffix
// sums. Needs p, e, inertia() and jac_x().
fn grad_s(jx: JacX, lk: u32, dist: f32) -> array<f32, N> {
    let r = body_point(lk, dist);
    var f0: array<f32, N>;
    var f1: array<f32, N>;
    for (var k = 0u; k < N; k++) {
        let col = jf_col(r, lk, k);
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
    let pa = prefix_sums(a);
    let pb = prefix_sums(b);
    // W of the tip for a (J a = ẑ × wa) and of the force point for b
    let last = link(N - 1u).x * e[N - 1u];
    let wa = pa.s[N - 1u] * last + pa.u[N - 1u];
    var wr = vec2<f32>(0.0);
    for (var k = 0u; k < N; k++) {
        wr += select(vec2<f32>(0.0), pb.s[k] * dist * e[k] + pb.u[k], k == lk);
    }
    // suffix sums over the bodies beyond joint k of m_m J_m a and m_m J_m b (J_m w = ẑ × W_m(w)), the payload
    // at the tip first
    var ma = payload_mass() * perp(wa);
    var mb = payload_mass() * perp(pb.s[N - 1u] * last + pb.u[N - 1u]);
    var g: array<f32, N>;
    for (var kk = 0u; kk < N; kk++) {
        let k = N - 1u - kk;
        let lkk = link(k);
        let com = lkk.z * e[k];
        ma += lkk.y * perp(pa.s[k] * com + pa.u[k]);
        mb += lkk.y * perp(pb.s[k] * com + pb.u[k]);
        var dk = dot(sv.u, pa.u[k] - wa) - dot(pb.u[k], ma) - dot(pa.u[k], mb);
        dk += select(0.0, dot(sv.v, pb.u[k] - wr), k <= lk);
        g[k] = dk;
    }
    return g;
}

// h(q, q̇), the Coriolis and centrifugal torques (crate::cpu::dynamics::coriolis):
// h_j = Σ_{k≥j} m_k (c_k − p_j) × a_k + m_L (x − p_j) × a_tip, a = J̇ q̇ of each body, in O(n) from the tip down:
// with F_j = Σ_{k≥j} m_k a_k (the payload's included), h_j = h_{j+1} + (p_{j+1} − p_j) × F_{j+1}
// + m_j (c_j − p_j) × a_j (relative vectors only). Needs p and e.
fn coriolis(qd: array<f32, N>) -> array<f32, N> {
    // a_k: acceleration of the COM of link k at q̈ = 0, from the prefix of the links before it
    var a_com: array<vec2<f32>, N>;
    var acc_t = 0.0;
    var prefix = vec2<f32>(0.0, 0.0);
    for (var k = 0u; k < N; k++) {
        let lk = link(k);
        acc_t += qd[k];
        let w2 = acc_t * acc_t;
        a_com[k] = prefix - lk.z * w2 * e[k];
        prefix = prefix - lk.x * w2 * e[k];
    }
    var out: array<f32, N>;
    var f = payload_mass() * prefix;
    var h = 0.0;
    for (var kk = 0u; kk < N; kk++) {
        let j = N - 1u - kk;
        let lj = link(j);
        h += cross2(lj.x * e[j], f) + lj.y * cross2(lj.z * e[j], a_com[j]);
        f += lj.y * a_com[j];
        out[j] = h;
    }
    return out;
}

struct Accel {
    qdd: array<f32, N>,
    ok: bool,
}

// Forward dynamics q̈ = H⁻¹ (T − h − g − B q̇) at the configuration whose joints have the (cos, sin) cs
// (crate::cpu::dynamics::forward_dynamics, with the external torques already in T): g from inertia()'s B_j,
// friction b_k q̇_k. ok is false where H is not positive definite. Leaves p, e and H of that configuration.
fn accel(cs: array<vec2<f32>, N>, qd: array<f32, N>, t: array<f32, N>, gravity: f32,
    friction: array<f32, N>) -> Accel {
    kinematics(cs);
    let ok = inertia();
    let hc = coriolis(qd);
    var rhs: array<f32, N>;
    for (var k = 0u; k < N; k++) {
        rhs[k] = t[k] - hc[k] - gravity * hB[k].x - friction[k] * qd[k];
    }
    return Accel(solve(rhs), ok);
}

struct Ref {
    x: vec2<f32>,
    xd: vec2<f32>,
    xdd: vec2<f32>,
}

// The task reference x, ẋ, ẍ at time t (crate::sim::Trajectory::at): kind 0 holds traj[0].xy; kind 1 is a line
// from traj[0].xy along the unit vector traj[0].zw with a trapezoidal speed profile, traj[1] = [length, start,
// accel, vpeak], traj[2] = [t_acc, t_cruise, 0, 0] (packed by crate::gpu::rollout::trajectory_params).
fn reference(kind: u32, traj: array<vec4<f32>, 3>, t: f32) -> Ref {
    let a0 = traj[0];
    let a1 = traj[1];
    let a2 = traj[2];
    let origin = a0.xy;
    if (kind == 0u) {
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
