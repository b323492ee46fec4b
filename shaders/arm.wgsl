// Arm mathematics shared by the compute kernels; the host prepends it to shaders/sweep.wgsl and
// shaders/rollout.wgsl (crate::gpu::kernel_source). Port of crate::cpu::{dynamics::inertia, inverse}; the
// mathematics is documented there. Each kernel declares N and NP1 = N + 1, and the link parameters through
// `fn link(k: u32) -> vec4<f32>` (length, mass, com, inertia) and `fn payload_mass() -> f32`.

// per-invocation scratch: joint positions p_0…p_n and link directions (filled by the kernel), H through its
// suffix sums, and H's Cholesky factor (filled by inertia())
var<private> p: array<vec2<f32>, NP1>;
var<private> e: array<vec2<f32>, N>;
var<private> hA: array<f32, N>;
var<private> hB: array<vec2<f32>, N>;
var<private> chol: array<f32, N * N>;
var<private> inv_d: array<f32, N>;

fn perp(v: vec2<f32>) -> vec2<f32> {
    return vec2<f32>(-v.y, v.x);
}

// Largest singular value of [[a, b], [c, d]] (crate::cpu::inverse::singular_values2).
fn sigma_max(a: f32, b: f32, c: f32, d: f32) -> f32 {
    let half = 0.5 * (a * a + b * b + c * c + d * d);
    let d1 = 0.5 * (a * a + b * b - c * c - d * d);
    let off = a * c + b * d;
    return sqrt(half + sqrt(d1 * d1 + off * off));
}

// atan2 with ~2e-7 relative error (Cephes atanf: octant reduction to |t| ≤ tan(π/8), then a minimax
// polynomial). The built-in atan2/acos of some drivers (lavapipe among them) are accurate to only ~1e-4 rad.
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

// H (crate::cpu::dynamics::inertia) through suffix sums over the bodies beyond joint j:
//   A_j = Σ_{k≥j} (m_k ‖c_k − p_j‖² + I_k) + m_L ‖x − p_j‖²,  B_j = Σ_{k≥j} m_k (c_k − p_j) + m_L (x − p_j),
//   H_ij = A_j + (p_j − p_i)·B_j  (i ≤ j),
// built from joint n down with relative vectors only: A_j = A_{j+1} + 2 l_j e_j·B_{j+1} + l_j² M_{j+1}
// + m_j l_c,j² + I_j and B_j = B_{j+1} + (M_{j+1} l_j + m_j l_c,j) e_j, M_{j+1} = mass beyond joint j.
// Then the Cholesky factor H = L Lᵀ. Every loop runs over the full 0..N with masks instead of triangular
// bounds, so that the driver can unroll it and keep the arrays in registers. False if H is not positive
// definite. Needs p and e.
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

// H⁻¹ b from the Cholesky factor of inertia()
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
