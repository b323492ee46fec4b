// Spatial chain mathematics shared by the spatial compute kernels (shaders/chain_stages.wgsl,
// shaders/manifold.wgsl, shaders/capability.wgsl), f32: the prelude of URDF arms as shaders/arm.wgsl is the
// planar arms'. crate::gpu::chain_kernel_source writes a header of constants generated from the Rust side (N the
// joint count, M the task dimension 3 or 6, WG, MAX_LINKS, CHAIN_HEADER, CHAIN_STRIDE and each kernel's own),
// then this prelude, then the kernel. Every function is a port of an f64 twin in crate::cpu (named in its
// comment), where the mathematics is documented; tests/gpu_kernels/gpu_chain_stages.rs holds each one against its twin on
// the Panda and on random chains.
//
// The chain (crate::gpu::chain::pack) is an array of vec4<f32> the kernel supplies through
// `fn chain_word(i: u32) -> vec4<f32>`:
//   word 0..2   the tip frame in the last body's frame: rows (R_i0, R_i1, R_i2, t_i)
//   word 3      gravity (x, y, z), a world vector; w = +∞ (WGSL has no literal for it)
//   then per joint k, at CHAIN_HEADER + CHAIN_STRIDE·k:
//   +0..+2      the joint's origin in the previous body's frame at q = 0: rows (R_i0, R_i1, R_i2, t_i)
//   +3          the unit axis in the joint frame, w = 1 for a prismatic joint, 0 for a revolute one
//   +4          body k's centre of mass in its frame, w = its mass
//   +5          its inertia tensor about the centre of mass: (I_xx, I_yy, I_zz, the joint's damping B)
//   +6          (I_xy, I_xz, I_yz, 0)
//   +7          the joint's limits (lower, upper, 0, 0), ±3.4e38 where there are none
//
// Functions: chain_frames (forward kinematics), chain_point, chain_tip, chain_tip_rotation (points and the tip
// frame), chain_columns (Jacobian columns of a body point), chain_inertia (H by CRBA, and its Cholesky factor),
// chain_h (an entry of H), chain_motion, chain_point_acceleration and chain_rnea (the velocity recursion, J̇q̇ of a
// point, h + g), chain_solve (H⁻¹ b), chain_accel (forward dynamics), small_chol, small_solve and small_solve3 (M×M Cholesky and
// solves), task_entry (the task Jacobian), sigma_max3 (σ_max of a 3×3 matrix, with eig_extremes3, null_vector and
// compressed_max), chain_measures (ψ⁺, ψ̄, ψ_F⁺,
// ψ̄_F and s of a force point).
//
// As in arm.wgsl, loops run over the full 0..N with masks instead of run-time bounds, and no private array is
// indexed by a run-time value, so that the driver can unroll the loops and keep the arrays in registers. A loop
// that runs backwards counts an i32 down (`for (var kk = i32(N) - 1; kk >= 0; kk--)`, index u32(kk)) rather
// than indexing by N − 1 − kk: Mesa unrolls a loop whatever its size when an array of its trip count is indexed
// by the loop's own counter, but not by a value derived from it, so a large backward loop (CRBA's, RNEA's) stayed
// a loop and every array it touched went to scratch memory — 3.5× on the rollout kernel under lavapipe.

// per-invocation scratch: each body's world rotation, origin, joint axis and kind (chain_frames); H's strict upper
// triangle with its Cholesky factor L in the lower triangle and on the diagonal, H's diagonal apart, and 1/L_jj
// (chain_inertia)
var<private> fr_rot: array<mat3x3<f32>, N>;
var<private> fr_pos: array<vec3<f32>, N>;
var<private> fr_axis: array<vec3<f32>, N>;
var<private> fr_prismatic: array<bool, N>;
var<private> hm: array<f32, N * N>;
var<private> h_diag: array<f32, N>;
var<private> h_inv_d: array<f32, N>;

fn joint_word(k: u32, w: u32) -> vec4<f32> {
    return chain_word(CHAIN_HEADER + CHAIN_STRIDE * k + w);
}

// Whether joint k is prismatic, as chain_frames read it.
fn prismatic(k: u32) -> bool {
    return fr_prismatic[k];
}

// The rigid transform stored as three rows (R_i0, R_i1, R_i2, t_i) from word `w`: its rotation.
fn rows_rotation(w0: vec4<f32>, w1: vec4<f32>, w2: vec4<f32>) -> mat3x3<f32> {
    return transpose(mat3x3<f32>(w0.xyz, w1.xyz, w2.xyz));
}

// The rotation by angle θ (cos c, sin s) about the unit axis a (Rodrigues; glam's DAffine3::from_axis_angle on
// the f64 path): c I + s [a]ₓ + (1 − c) a aᵀ.
fn axis_rotation(a: vec3<f32>, c: f32, s: f32) -> mat3x3<f32> {
    let t = 1.0 - c;
    return mat3x3<f32>(
        vec3<f32>(c + t * a.x * a.x, t * a.x * a.y + s * a.z, t * a.x * a.z - s * a.y),
        vec3<f32>(t * a.x * a.y - s * a.z, c + t * a.y * a.y, t * a.y * a.z + s * a.x),
        vec3<f32>(t * a.x * a.z + s * a.y, t * a.y * a.z - s * a.x, c + t * a.z * a.z),
    );
}

// Forward kinematics (crate::cpu::rigid::frames_into): ᵂT_k = ᵂT_{k−1} · origin_k · M_k(q_k), M_k a rotation by
// q_k about axis_k (revolute) or a translation by q_k along it (prismatic); the world axis a_k = ᵂR_{k−1} R_o a.
fn chain_frames(q: array<f32, N>) {
    var r = mat3x3<f32>(vec3<f32>(1.0, 0.0, 0.0), vec3<f32>(0.0, 1.0, 0.0), vec3<f32>(0.0, 0.0, 1.0));
    var o = vec3<f32>(0.0, 0.0, 0.0);
    for (var k = 0u; k < N; k++) {
        let w0 = joint_word(k, 0u);
        let w1 = joint_word(k, 1u);
        let w2 = joint_word(k, 2u);
        let w3 = joint_word(k, 3u);
        let a = w3.xyz;
        let pr = w3.w > 0.5;
        fr_prismatic[k] = pr;
        let rj = r * rows_rotation(w0, w1, w2);
        let wa = rj * a;
        o = o + r * vec3<f32>(w0.w, w1.w, w2.w) + select(0.0, q[k], pr) * wa;
        let angle = select(q[k], 0.0, pr);
        r = rj * axis_rotation(a, cos(angle), sin(angle));
        fr_rot[k] = r;
        fr_pos[k] = o;
        fr_axis[k] = wa;
    }
}

// The world position of the point `offset` on body `body` (crate::cpu::rigid::Frames::world). Needs
// chain_frames.
fn chain_point(body: u32, offset: vec3<f32>) -> vec3<f32> {
    var r = vec3<f32>(0.0, 0.0, 0.0);
    for (var k = 0u; k < N; k++) {
        r = select(r, fr_pos[k] + fr_rot[k] * offset, k == body);
    }
    return r;
}

// The tip frame's origin (crate::cpu::arm::Arm::tip). Needs chain_frames.
fn chain_tip() -> vec3<f32> {
    let t = vec3<f32>(chain_word(0u).w, chain_word(1u).w, chain_word(2u).w);
    return fr_pos[N - 1u] + fr_rot[N - 1u] * t;
}

// The tip frame's world rotation (crate::cpu::arm::Arm::tip_rotation). Needs chain_frames.
fn chain_tip_rotation() -> mat3x3<f32> {
    return fr_rot[N - 1u] * rows_rotation(chain_word(0u), chain_word(1u), chain_word(2u));
}

// Linear and angular Jacobian columns of a body point.
struct Cols {
    lin: array<vec3<f32>, N>,
    ang: array<vec3<f32>, N>,
}

// The columns of the world point r on body `body` (crate::cpu::rigid::columns_into): column j ≤ body is
// [a_j × (r − o_j); a_j] for a revolute joint, [a_j; 0] for a prismatic one; zero beyond `body`. Needs
// chain_frames.
fn chain_columns(body: u32, r: vec3<f32>) -> Cols {
    var c: Cols;
    for (var j = 0u; j < N; j++) {
        let a = fr_axis[j];
        let pr = prismatic(j);
        let on = j <= body;
        c.lin[j] = select(vec3<f32>(0.0), select(cross(a, r - fr_pos[j]), a, pr), on);
        c.ang[j] = select(vec3<f32>(0.0), a, on && !pr);
    }
    return c;
}

// per-invocation scratch of chain_motion: each body's angular velocity, angular acceleration and the classical
// acceleration of its origin
var<private> mo_w: array<vec3<f32>, N>;
var<private> mo_al: array<vec3<f32>, N>;
var<private> mo_acc: array<vec3<f32>, N>;

// The forward recursion with q̈ = 0 (crate::cpu::rigid::motion_into): ω_k = ω_{k−1} + a_k q̇_k (revolute),
// α_k = α_{k−1} + ω_{k−1} × a_k q̇_k, and the origin's acceleration a_k = a_{k−1} + α_{k−1} × d + ω_{k−1} × (ω_{k−1} × d),
// d = o_k − o_{k−1}, plus 2 ω_{k−1} × a_k q̇_k for a prismatic joint; the base accelerates with `base` (−gravity
// puts gravity into every body). Needs chain_frames.
fn chain_motion(qd: array<f32, N>, base: vec3<f32>) {
    var w = vec3<f32>(0.0);
    var al = vec3<f32>(0.0);
    var ac = base;
    var o = vec3<f32>(0.0);
    for (var k = 0u; k < N; k++) {
        let aq = fr_axis[k] * qd[k];
        let d = fr_pos[k] - o;
        ac += cross(al, d) + cross(w, cross(w, d));
        let pr = prismatic(k);
        ac += select(vec3<f32>(0.0), 2.0 * cross(w, aq), pr);
        al += select(cross(w, aq), vec3<f32>(0.0), pr);
        w += select(aq, vec3<f32>(0.0), pr);
        o = fr_pos[k];
        mo_w[k] = w;
        mo_al[k] = al;
        mo_acc[k] = ac;
    }
}

// The classical acceleration of the world point r on body `body` at q̈ = 0 (crate::cpu::rigid::point_acceleration_of):
// J̇q̇ of that point when chain_motion ran without gravity. Needs chain_motion.
fn chain_point_acceleration(body: u32, r: vec3<f32>) -> vec3<f32> {
    var out = vec3<f32>(0.0);
    for (var k = 0u; k < N; k++) {
        let d = r - fr_pos[k];
        let w = mo_w[k];
        out = select(out, mo_acc[k] + cross(mo_al[k], d) + cross(w, cross(w, d)), k == body);
    }
    return out;
}

// Inverse dynamics with q̈ = 0 by RNEA (crate::cpu::rigid::dynamics::rnea_into): h(q, q̇) + g(q) with gravity,
// h alone without. Each body's Newton–Euler wrench f = m a_c, n = I α + ω × I ω about its centre of mass, summed
// backwards about each joint's origin and projected on its axis (revolute: the moment, prismatic: the force).
// Needs chain_frames.
fn chain_rnea(qd: array<f32, N>, with_gravity: bool) -> array<f32, N> {
    chain_motion(qd, select(vec3<f32>(0.0), -chain_word(3u).xyz, with_gravity));
    var tau: array<f32, N>;
    var force = vec3<f32>(0.0);
    var moment = vec3<f32>(0.0);
    for (var kk = i32(N) - 1; kk >= 0; kk--) {
        let k = u32(kk);
        let b = world_body(k);
        let c = b.c - fr_pos[k];
        let w = mo_w[k];
        let f = (mo_acc[k] + cross(mo_al[k], c) + cross(w, cross(w, c))) * b.m;
        let nc = b.i * mo_al[k] + cross(w, b.i * w);
        // the child's wrench moves from its origin to ours
        let lever = select(vec3<f32>(0.0), fr_pos[min(k + 1u, N - 1u)] - fr_pos[k], k + 1u < N);
        moment = nc + cross(c, f) + moment + cross(lever, force);
        force += f;
        tau[k] = select(dot(fr_axis[k], moment), dot(fr_axis[k], force), prismatic(k));
    }
    return tau;
}

// The inertia tensor of a point mass m at d from the reference point: m (|d|² E − d dᵀ)
// (crate::model::chain::point_tensor).
fn point_tensor(m: f32, d: vec3<f32>) -> mat3x3<f32> {
    let dd = dot(d, d);
    return m * mat3x3<f32>(
        vec3<f32>(dd - d.x * d.x, -d.y * d.x, -d.z * d.x),
        vec3<f32>(-d.x * d.y, dd - d.y * d.y, -d.z * d.y),
        vec3<f32>(-d.x * d.z, -d.y * d.z, dd - d.z * d.z),
    );
}

// A composite rigid body in world coordinates: mass, centre of mass, inertia tensor about it.
struct Body {
    m: f32,
    c: vec3<f32>,
    i: mat3x3<f32>,
}

// Body k's inertia in the world (crate::cpu::rigid::dynamics::world_inertia_of): c = o + R c_b, I = R I_b Rᵀ.
fn world_body(k: u32) -> Body {
    let w4 = joint_word(k, 4u);
    let w5 = joint_word(k, 5u);
    let w6 = joint_word(k, 6u);
    let ib = mat3x3<f32>(
        vec3<f32>(w5.x, w6.x, w6.y),
        vec3<f32>(w6.x, w5.y, w6.z),
        vec3<f32>(w6.y, w6.z, w5.z),
    );
    let r = fr_rot[k];
    return Body(w4.w, fr_pos[k] + r * w4.xyz, r * ib * transpose(r));
}

// Two bodies as one (crate::model::chain::RigidInertia::combined): the masses add, the centre of mass is their
// weighted mean, the tensors move to it by the parallel-axis theorem; a massless pair keeps the first's centre.
// The parallel-axis terms of m_a at c_a − c and of m_b at c_b − c sum to that of the reduced mass m_a m_b / m at
// d = c_a − c_b (c_a − c = m_b d / m, c_b − c = −m_a d / m), which is what is computed.
fn combined(a: Body, b: Body) -> Body {
    let m = a.m + b.m;
    let c = select(a.c, (a.c * a.m + b.c * b.m) / m, m > 0.0);
    let mu = select(0.0, a.m * b.m / m, m > 0.0);
    return Body(m, c, a.i + b.i + point_tensor(mu, a.c - b.c));
}

// H(q) by CRBA (crate::cpu::rigid::dynamics::crba_with): the composite C_j of bodies j…n−1 moving with joint j at
// unit speed has momentum p = m a_j × (c − o_j) and angular momentum I_C a_j about its centre (revolute; p = m a_j,
// no angular momentum for a prismatic joint), and H_ij (i ≤ j) = a_i · (L + (c − o_i) × p) (revolute i) or
// a_i · p (prismatic i). With n_j = L + c × p, the angular momentum about the world origin, the revolute entry is
// a_i · n_j + (o_i × a_i) · p (a_i · (o_i × p) = −(o_i × a_i) · p): two dot products per entry with per-joint
// vectors (ã_i, b̃_i) = (a_i, o_i × a_i), or (0, a_i) for a prismatic i. Then the Cholesky factor H = L Lᵀ
// (nalgebra's on the f64 path) in place. False if H is not positive definite. Needs chain_frames.
fn chain_inertia() -> bool {
    var pair_n: array<vec3<f32>, N>;
    var pair_p: array<vec3<f32>, N>;
    for (var i = 0u; i < N; i++) {
        let a = fr_axis[i];
        let pr = prismatic(i);
        pair_n[i] = select(a, vec3<f32>(0.0), pr);
        pair_p[i] = select(cross(fr_pos[i], a), a, pr);
    }
    var comp = Body(0.0, vec3<f32>(0.0), mat3x3<f32>(vec3<f32>(0.0), vec3<f32>(0.0), vec3<f32>(0.0)));
    for (var kk = i32(N) - 1; kk >= 0; kk--) {
        let j = u32(kk);
        comp = combined(world_body(j), comp);
        let a = fr_axis[j];
        let pj = prismatic(j);
        let p = select(cross(a, comp.c - fr_pos[j]) * comp.m, a * comp.m, pj);
        let n = select(comp.i * a, vec3<f32>(0.0), pj) + cross(comp.c, p);
        for (var i = 0u; i < N; i++) {
            let v = dot(pair_n[i], n) + dot(pair_p[i], p);
            hm[i * N + j] = select(hm[i * N + j], v, i < j);
            h_diag[j] = select(h_diag[j], v, i == j);
        }
    }
    var ok = true;
    for (var j = 0u; j < N; j++) {
        for (var i = 0u; i < N; i++) {
            // H_ij with i ≥ j, from the upper triangle or the diagonal
            var acc = select(hm[j * N + i], h_diag[j], i == j);
            for (var k = 0u; k < N; k++) {
                acc -= select(0.0, hm[i * N + k] * hm[j * N + k], k < j);
            }
            if (i == j) {
                ok = ok && acc > 0.0;
                let d = sqrt(max(acc, 1e-30));
                hm[j * N + j] = d;
                h_inv_d[j] = 1.0 / d;
            } else if (i > j) {
                hm[i * N + j] = acc * h_inv_d[j];
            }
        }
    }
    return ok;
}

// H_ij from chain_inertia's storage.
fn chain_h(i: u32, j: u32) -> f32 {
    return select(hm[min(i, j) * N + max(i, j)], h_diag[i], i == j);
}

// L⁻¹ b from the Cholesky factor H = L Lᵀ of chain_inertia (forward substitution).
fn chain_forward(b: array<f32, N>) -> array<f32, N> {
    var x: array<f32, N>;
    for (var i = 0u; i < N; i++) {
        var a = b[i];
        for (var k = 0u; k < N; k++) {
            a -= select(0.0, hm[i * N + k], k < i) * x[k];
        }
        x[i] = a * h_inv_d[i];
    }
    return x;
}

// H⁻¹ b from the Cholesky factor of chain_inertia: forward, then back substitution (nalgebra's Cholesky::solve).
fn chain_solve(b: array<f32, N>) -> array<f32, N> {
    var x = chain_forward(b);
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

// Forward dynamics (crate::cpu::arm::Arm::forward_dynamics, eq. 29 solved for q̈): q̈ = H⁻¹ (τ − h − g − B q̇),
// with B the joints' viscous damping; τ holds every applied torque (the controller's and Σ J_Fᵀ F₀). Needs
// chain_frames and chain_inertia (whose factor it solves with).
fn chain_accel(qd: array<f32, N>, tau: array<f32, N>) -> array<f32, N> {
    let hg = chain_rnea(qd, true);
    var rhs: array<f32, N>;
    for (var k = 0u; k < N; k++) {
        rhs[k] = tau[k] - hg[k] - joint_word(k, 5u).w * qd[k];
    }
    return chain_solve(rhs);
}

// Sweeps of the cyclic Jacobi method (shaders/chain_rollout.wgsl's eigenvectors of the 3×3 B Bᵀ): it converges
// quadratically, and four sweeps take a 3×3 symmetric matrix to diagonal in f32.
const JACOBI_SWEEPS: u32 = 5u;

// The rotation of cyclic Jacobi that zeroes the (p, q) entry of a symmetric matrix with entries app, aqq, apq:
// (cos, sin), the identity where apq = 0 (Golub & Van Loan, Algorithm 8.5.1, the smaller rotation).
fn jacobi_rotation(app: f32, aqq: f32, apq: f32) -> vec2<f32> {
    let tau = (aqq - app) / (2.0 * apq);
    let t = sign(tau) / (abs(tau) + sqrt(1.0 + tau * tau));
    let tt = select(select(t, 1.0, tau == 0.0), 0.0, apq == 0.0);
    let c = 1.0 / sqrt(1.0 + tt * tt);
    return vec2<f32>(c, tt * c);
}

// A symmetric 3×3 matrix by its six entries.
struct Sym3 {
    d: vec3<f32>, // a00, a11, a22
    o: vec3<f32>, // a01, a02, a12
}

// A vector of the null space of B − λ I for the symmetric 3×3 B = Sym3(d, o) and a simple eigenvalue λ of it:
// the largest of the cross products of the rows of B − λ I (each is orthogonal to the two rows, so to the range
// of B − λ I; Kopp 2008, "Efficient numerical diagonalization of hermitian 3×3 matrices", sec. 3.1).
fn null_vector(b: Sym3, lam: f32) -> vec3<f32> {
    let r0 = vec3<f32>(b.d.x - lam, b.o.x, b.o.y);
    let r1 = vec3<f32>(b.o.x, b.d.y - lam, b.o.z);
    let r2 = vec3<f32>(b.o.y, b.o.z, b.d.z - lam);
    let c01 = cross(r0, r1);
    let c02 = cross(r0, r2);
    let c12 = cross(r1, r2);
    let n01 = dot(c01, c01);
    let n02 = dot(c02, c02);
    let v = select(c02, c01, n01 >= n02);
    return select(v, c12, dot(c12, c12) > max(n01, n02));
}

// The largest and the smallest eigenvalue of the symmetric 3×3 B by the trigonometric solution of its
// characteristic cubic (Smith 1961, "Eigenvalues of a symmetric 3×3 matrix", CACM 4(4)): λ = q + 2p cos(φ + 2πk/3),
// φ = acos(det((B − q I)/p)/2)/3, q = tr B/3, p² = ‖B − q I‖²_F/6. Accurate to about u·‖B‖ where the eigenvalues are
// well apart, to √u·‖B‖ only where two meet (acos is steep at ±1): sigma_max3 refines it.
fn eig_extremes3(b: Sym3) -> vec2<f32> {
    let q = (b.d.x + b.d.y + b.d.z) * (1.0 / 3.0);
    let dq = b.d - vec3<f32>(q);
    let o = b.o;
    let p2 = (dot(dq, dq) + 2.0 * dot(o, o)) * (1.0 / 6.0);
    let p = sqrt(p2);
    let det = dq.x * (dq.y * dq.z - o.z * o.z) - o.x * (o.x * dq.z - o.z * o.y) + o.y * (o.x * o.z - dq.y * o.y);
    // p² < 10⁻²⁰ (B's trace is at least 1 after sigma_max3's scaling): the eigenvalues agree to 10⁻¹⁰ and any φ
    // will do, while 2p²p could underflow to 0 and make r NaN (what clamp then returns is up to the driver)
    let r = clamp(select(det / (2.0 * p2 * p), 0.0, p2 < 1e-20), -1.0, 1.0);
    let phi = acos(r) * (1.0 / 3.0);
    return vec2<f32>(q + 2.0 * p * cos(phi), q + 2.0 * p * cos(phi + 2.0943951));
}

// The largest eigenvalue of the compression of AᵀA onto the plane orthogonal to the unit vector w, i.e. the
// squared σ_max of A restricted to that plane (the 2×2 Gram matrix of A u₁, A u₂ for an orthogonal basis u₁, u₂ of
// the plane, its largest eigenvalue in closed form); 0 where the basis is degenerate.
fn compressed_max(a: mat3x3<f32>, w: vec3<f32>) -> f32 {
    let aw = abs(w);
    let e = select(select(vec3<f32>(0.0, 0.0, 1.0), vec3<f32>(0.0, 1.0, 0.0), aw.y <= aw.z),
        vec3<f32>(1.0, 0.0, 0.0), aw.x <= aw.y && aw.x <= aw.z);
    let u1 = cross(w, e);
    let u2 = cross(w, u1);
    let n1 = dot(u1, u1);
    let n2 = dot(u2, u2);
    let ok = n1 > 1e-30 && n2 > 1e-30;
    let au1 = a * u1;
    let au2 = a * u2;
    let g11 = dot(au1, au1) / select(1.0, n1, ok);
    let g22 = dot(au2, au2) / select(1.0, n2, ok);
    let g12 = dot(au1, au2) * inverseSqrt(select(1.0, n1 * n2, ok));
    let h = 0.5 * (g11 - g22);
    return select(0.0, 0.5 * (g11 + g22) + sqrt(h * h + g12 * g12), ok);
}

// σ_max of a 3×3 matrix (crate::cpu::measures::sigma_max on the f64 path, nalgebra's SVD): √λ_max(AᵀA), in closed
// form and refined. A is scaled by its largest entry, so that B = AᵀA has entries at most 3 and a trace at least 1
// (a matrix whose entries are all subnormal gives 0, within 10⁻³⁸ of its σ_max), λ₁ and λ₃ of B
// come from eig_extremes3, and λ_max is the larger of two Rayleigh–Ritz values, each a lower bound of λ_max
// (Courant–Fischer; Cauchy's interlacing for the compression) and exact to second order in the error of the
// vector it uses: ‖A v‖²/‖v‖² for v the null vector of B − λ₁ I, accurate where λ₁ stands apart from λ₂; and
// the compression of B orthogonal to the null vector of B − λ₃ I, accurate where λ₁ and λ₂ meet — the case of a
// minimum of s, where the largest singular value is typically double. Where both vectors vanish (all three
// eigenvalues equal) λ₁ of the cubic is exact. tests/gpu_kernels/gpu_chain_stages.rs holds it within 32 u of the SVD on
// random matrices, on spectra with a double, a triple, a zero and a nearly double largest value at scales
// 10⁻³⁵ … 10³⁵, and on signed permutations with one entry perturbed by 10⁻¹⁴ … 10⁻²⁵ (equal diagonals of B, the
// case of the p² guard). In the benchmark's kernel under lavapipe the three σ_max cost about 7 % of the time (a
// stand-in returning a constant ran that much faster), where five sweeps of cyclic Jacobi took about a third.
fn sigma_max3(a_in: mat3x3<f32>) -> f32 {
    let c = max(max(abs(a_in[0]), abs(a_in[1])), abs(a_in[2]));
    let mx = max(c.x, max(c.y, c.z));
    let a = a_in * select(1.0 / mx, 0.0, mx < 1.17549435e-38);
    let m = transpose(a) * a;
    let b = Sym3(vec3<f32>(m[0][0], m[1][1], m[2][2]), vec3<f32>(m[1][0], m[2][0], m[2][1]));
    let l = eig_extremes3(b);
    let v = null_vector(b, l.x);
    let vv = dot(v, v);
    let av = a * v;
    let ray = select(0.0, dot(av, av) / vv, vv > 1e-30);
    let w = null_vector(b, l.y);
    let ww = dot(w, w);
    let comp = select(0.0, compressed_max(a, w * inverseSqrt(select(1.0, ww, ww > 1e-30))), ww > 1e-30);
    let best = max(ray, comp);
    return mx * sqrt(max(select(best, l.x, best <= 0.0), 0.0));
}

// An M×M symmetric positive definite matrix's Cholesky factor, row-major, with 1/L_jj; ok = positive definite
// with every pivot L_jj² > 1e-12 · max_i A_ii (the f32 singularity rule of the spatial kernels).
struct SmallChol {
    l: array<f32, M * M>,
    inv_d: array<f32, M>,
    ok: bool,
}

fn small_chol(a: array<f32, M * M>) -> SmallChol {
    var c: SmallChol;
    var scale = 0.0;
    for (var i = 0u; i < M; i++) {
        scale = max(scale, a[i * M + i]);
    }
    c.ok = true;
    for (var j = 0u; j < M; j++) {
        for (var i = 0u; i < M; i++) {
            var acc = a[i * M + j];
            for (var k = 0u; k < M; k++) {
                acc -= select(0.0, c.l[i * M + k] * c.l[j * M + k], k < j);
            }
            if (i == j) {
                c.ok = c.ok && acc > 1e-12 * scale;
                let d = sqrt(max(acc, 1e-30));
                c.l[j * M + j] = d;
                c.inv_d[j] = 1.0 / d;
            } else if (i > j) {
                c.l[i * M + j] = acc * c.inv_d[j];
            }
        }
    }
    return c;
}

// A⁻¹ B for B of M rows and 3 columns (row-major), from small_chol's factor.
fn small_solve3(c: SmallChol, b: array<f32, M * 3>) -> array<f32, M * 3> {
    var x = b;
    for (var col = 0u; col < 3u; col++) {
        for (var i = 0u; i < M; i++) {
            var s = x[i * 3u + col];
            for (var k = 0u; k < M; k++) {
                s -= select(0.0, c.l[i * M + k], k < i) * x[k * 3u + col];
            }
            x[i * 3u + col] = s * c.inv_d[i];
        }
        for (var ii = i32(M) - 1; ii >= 0; ii--) {
            let i = u32(ii);
            var s = x[i * 3u + col];
            for (var k = 0u; k < M; k++) {
                s -= select(0.0, c.l[k * M + i], k > i) * x[k * 3u + col];
            }
            x[i * 3u + col] = s * c.inv_d[i];
        }
    }
    return x;
}

// A⁻¹ b for a vector b of M entries, from small_chol's factor.
fn small_solve(c: SmallChol, b: array<f32, M>) -> array<f32, M> {
    var x = b;
    for (var i = 0u; i < M; i++) {
        var s = x[i];
        for (var k = 0u; k < M; k++) {
            s -= select(0.0, c.l[i * M + k], k < i) * x[k];
        }
        x[i] = s * c.inv_d[i];
    }
    for (var ii = i32(M) - 1; ii >= 0; ii--) {
        let i = u32(ii);
        var s = x[i];
        for (var k = 0u; k < M; k++) {
            s -= select(0.0, c.l[k * M + i], k > i) * x[k];
        }
        x[i] = s * c.inv_d[i];
    }
    return x;
}

// Row i < M, column k of the task Jacobian (crate::cpu::arm::Arm::jacobian): the tip's linear rows, then for the
// pose task (M = 6) its angular rows.
fn task_entry(jt: Cols, i: u32, k: u32) -> f32 {
    return select(jt.lin[k], jt.ang[k], i >= 3u)[i % 3u];
}

// The translational 3×3 block (rows 0…2) of an M×3 row-major matrix, as a mat3x3 (columns).
fn top_block(x: array<f32, M * 3>) -> mat3x3<f32> {
    return transpose(mat3x3<f32>(
        vec3<f32>(x[0], x[1], x[2]),
        vec3<f32>(x[3], x[4], x[5]),
        vec3<f32>(x[6], x[7], x[8]),
    ));
}

struct ChainMeasures {
    // crate::spec::MEASURES: ψ⁺, ψ̄, ψ_F⁺, ψ̄_F, s
    psi_pinv: f32,
    psi_dyn: f32,
    psi_f_pinv: f32,
    psi_f_dyn: f32,
    s: f32,
    // J J_ᵀ or J H⁻¹ Jᵀ failed small_chol's rule (ψ and ψ_F are then +∞, s stays finite)
    singular: bool,
}

// The five measures of a force point with Jacobian columns jf (crate::cpu::measures::sweep_measures_arm, and for
// the pose task the translational blocks of crate::cpu::measures::evaluate_arm): with H = L Lᵀ, T = L⁻¹ Jᵀ and
// F = L⁻¹ J_Fᵀ (forward substitutions only), G = J Jᵀ and Λ⁻¹ = J H⁻¹ Jᵀ = Tᵀ T, J⁺ᵀ J_Fᵀ = G⁻¹ J J_Fᵀ (eqs. 10,
// 18), J̄ᵀ J_Fᵀ = Λ J H⁻¹ J_Fᵀ = Λ Tᵀ F (eq. 26) and s = σ_max(Tᵀ F) (eq. 31); ψ_F = ‖(J#ᵀ J_Fᵀ) F̃₀‖ (eq. 16) for
// the unit direction `dir`. Each on its translational block. Needs chain_frames and chain_inertia.
fn chain_measures(jt: Cols, jf: Cols, dir: vec3<f32>) -> ChainMeasures {
    var f: array<array<f32, N>, 3>;
    for (var r = 0u; r < 3u; r++) {
        var row: array<f32, N>;
        for (var k = 0u; k < N; k++) {
            row[k] = jf.lin[k][r];
        }
        f[r] = chain_forward(row);
    }
    var t: array<array<f32, N>, M>;
    for (var i = 0u; i < M; i++) {
        var row: array<f32, N>;
        for (var k = 0u; k < N; k++) {
            row[k] = task_entry(jt, i, k);
        }
        t[i] = chain_forward(row);
    }
    var g: array<f32, M * M>;
    var lam_inv: array<f32, M * M>;
    var jjf: array<f32, M * 3>;
    var jy: array<f32, M * 3>;
    for (var i = 0u; i < M; i++) {
        for (var c = 0u; c < M; c++) {
            var sg = 0.0;
            var sl = 0.0;
            for (var k = 0u; k < N; k++) {
                sg += task_entry(jt, i, k) * task_entry(jt, c, k);
                sl += t[i][k] * t[c][k];
            }
            g[i * M + c] = sg;
            lam_inv[i * M + c] = sl;
        }
        for (var c = 0u; c < 3u; c++) {
            var sf = 0.0;
            var sy = 0.0;
            for (var k = 0u; k < N; k++) {
                sf += task_entry(jt, i, k) * jf.lin[k][c];
                sy += t[i][k] * f[c][k];
            }
            jjf[i * 3u + c] = sf;
            jy[i * 3u + c] = sy;
        }
    }
    let cg = small_chol(g);
    let cl = small_chol(lam_inv);
    let a_pinv = top_block(small_solve3(cg, jjf));
    let a_dyn = top_block(small_solve3(cl, jy));
    var out: ChainMeasures;
    out.singular = !(cg.ok && cl.ok);
    let inf = chain_word(3u).w;
    out.psi_pinv = select(sigma_max3(a_pinv), inf, out.singular);
    out.psi_dyn = select(sigma_max3(a_dyn), inf, out.singular);
    out.psi_f_pinv = select(length(a_pinv * dir), inf, out.singular);
    out.psi_f_dyn = select(length(a_dyn * dir), inf, out.singular);
    out.s = sigma_max3(top_block(jy));
    return out;
}
