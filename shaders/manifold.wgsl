// The sweep of a spatial arm's self-motion manifold (crate::spec::manifold, whose header documents the coverage
// and Newton's method; the f64 twin is crate::cpu::manifold): one invocation per sample (cell, seed) builds the
// start configuration (the free joints' grid values of the cell, the solved joints' seed values), takes the
// fixed number of damped least-squares Newton steps on the solved joints, decides whether the sample lies in 𝒜
// (the task residual within the tolerances, the joints within their limits, H positive definite, the Gram
// matrices regular) and evaluates the five measures at every force point. With P.reduce = 1 an invocation takes
// LANE_SAMPLES consecutive samples and writes no per-sample output but the reductions of their measures
// (whatever the status): the benchmark's mode (crate::gpu::manifold::ManifoldKernel::run_reduced), where the
// host reads RED_WORDS words per statistic and LANE_SAMPLES samples instead of N + 1 + 5·points words per sample.
//
// The host prepends the generated constants (N, M, WG, MAX_LINKS, CHAIN_HEADER, CHAIN_STRIDE, STATUS_*, RED_WORDS,
// LANE_SAMPLES, NEWTON: see
// src/gpu/manifold.rs) and shaders/chain.wgsl. Keep the structs in sync with src/gpu/manifold.rs
// (GpuManifoldParams, GpuManifoldJoint, GpuManifoldPoint); tests/structure/gpu_layout.rs checks them against naga.

struct ManifoldParams {
    // samples start .. start + count of this dispatch
    start: u32,
    count: u32,
    seeds: u32,
    points: u32,
    iterations: u32,
    // 0: every sample's status, configuration and measures into STATUS, QOUT and VALUES; 1: only the reductions
    // of the measures, per invocation of LANE_SAMPLES samples, into VALUES (main_reduced)
    reduce: u32,
    _pad1: u32,
    _pad2: u32,
    // λ², tol_pos, tol_rot, 0 (unused)
    newton: vec4<f32>,
    // x_d (w unused) and the rows of R_d (pose task)
    goal: vec4<f32>,
    goal_rot: array<vec4<f32>, 3>,
    // the unit force direction F̃₀ (w unused)
    dir: vec4<f32>,
}

// Per joint: free (1) or solved (0); for a free joint its axis' count and the offset of its values in AXES; for
// a solved joint the length of a seed's row of SEEDS (the solved joints' count) and its column there.
struct ManifoldJoint {
    free: u32,
    count: u32,
    offset: u32,
    column: u32,
}

struct ManifoldPoint {
    offset: vec3<f32>,
    body: u32,
}

@group(0) @binding(0) var<uniform> P: ManifoldParams;
@group(0) @binding(1) var<storage, read> CHAIN: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> JOINTS: array<ManifoldJoint>;
@group(0) @binding(3) var<storage, read> AXES: array<f32>;
@group(0) @binding(4) var<storage, read> SEEDS: array<f32>;
@group(0) @binding(5) var<storage, read> POINTS: array<ManifoldPoint>;
// per sample: its status; its configuration (N values); per point the five measures. With P.reduce = 1, VALUES
// holds per invocation and statistic one record of RED_WORDS words instead (main_reduced).
@group(0) @binding(6) var<storage, read_write> STATUS: array<u32>;
@group(0) @binding(7) var<storage, read_write> QOUT: array<f32>;
@group(0) @binding(8) var<storage, read_write> VALUES: array<f32>;

fn chain_word(i: u32) -> vec4<f32> {
    return CHAIN[i];
}

// The start configuration of sample `i` (crate::spec::manifold::ManifoldSpec::start): the free joints unravel
// the cell in C order (the last free joint fastest), the solved ones take the seed's values.
fn start(i: u32) -> array<f32, N> {
    var q: array<f32, N>;
    var cell = i / P.seeds;
    let seed = i % P.seeds;
    for (var kk = 0u; kk < N; kk++) {
        let k = N - 1u - kk;
        let jt = JOINTS[k];
        if (jt.free == 1u) {
            q[k] = AXES[jt.offset + cell % jt.count];
            cell = cell / jt.count;
        } else {
            q[k] = SEEDS[seed * jt.count + jt.column];
        }
    }
    return q;
}

// The task error e(q) (crate::cpu::manifold): x_d − x(q), and for the pose task ½ vee(R_d Rᵀ − R R_dᵀ). Needs
// chain_frames.
fn task_error() -> array<f32, M> {
    var e: array<f32, M>;
    let d = P.goal.xyz - chain_tip();
    e[0] = d.x;
    e[1] = d.y;
    e[2] = d.z;
    if (M == 6u) {
        let rd = transpose(mat3x3<f32>(P.goal_rot[0].xyz, P.goal_rot[1].xyz, P.goal_rot[2].xyz));
        let er = rd * transpose(chain_tip_rotation());
        // vee of the skew part; er[c][r] is row r, column c
        let w = 0.5 * vec3<f32>(er[1][2] - er[2][1], er[2][0] - er[0][2], er[0][1] - er[1][0]);
        for (var i = 3u; i < M; i++) {
            e[i] = w[i - 3u];
        }
    }
    return e;
}

// One damped least-squares step on the solved joints: q_S += J_Sᵀ (J_S J_Sᵀ + λ² I)⁻¹ e. Needs chain_frames.
fn newton_step(q: array<f32, N>) -> array<f32, N> {
    let e = task_error();
    let jt = chain_columns(N - 1u, chain_tip());
    var a: array<f32, M * M>;
    for (var r = 0u; r < M; r++) {
        for (var c = 0u; c < M; c++) {
            var acc = select(0.0, P.newton.x, r == c);
            for (var k = 0u; k < N; k++) {
                acc += select(0.0, task_entry(jt, r, k) * task_entry(jt, c, k), JOINTS[k].free == 0u);
            }
            a[r * M + c] = acc;
        }
    }
    let y = small_solve(small_chol(a), e);
    var out = q;
    for (var k = 0u; k < N; k++) {
        var dq = 0.0;
        for (var r = 0u; r < M; r++) {
            dq += task_entry(jt, r, k) * y[r];
        }
        out[k] += select(dq, 0.0, JOINTS[k].free == 1u);
    }
    return out;
}

// Whether the configuration reached the target: ‖x_d − x‖ ≤ tol_pos and, for the pose task, sin θ ≤ tol_rot with
// θ < π/2 (θ the angle of R_d Rᵀ). Needs chain_frames.
fn converged() -> bool {
    let e = task_error();
    var ok = length(vec3<f32>(e[0], e[1], e[2])) <= P.newton.y;
    if (M == 6u) {
        let rd = transpose(mat3x3<f32>(P.goal_rot[0].xyz, P.goal_rot[1].xyz, P.goal_rot[2].xyz));
        let er = rd * transpose(chain_tip_rotation());
        let w = vec3<f32>(e[3 % M], e[4 % M], e[5 % M]);
        ok = ok && length(w) <= P.newton.z && er[0][0] + er[1][1] + er[2][2] > 1.0;
    }
    return ok;
}

fn within_limits(q: array<f32, N>) -> bool {
    var ok = true;
    for (var k = 0u; k < N; k++) {
        let lim = joint_word(k, 7u);
        ok = ok && q[k] >= lim.x && q[k] <= lim.y;
    }
    return ok;
}

// A sample after Newton's method, with chain_frames and chain_inertia run at its configuration: the
// configuration, its status before the force points' Gram matrices are looked at, whether H is positive
// definite, and the task Jacobian's columns.
struct Sample {
    q: array<f32, N>,
    status: u32,
    ok: bool,
    jt: Cols,
}

fn prepare(i: u32) -> Sample {
    var q = start(i);
    // NEWTON = 0 (a spec with no Newton step: given configurations) compiles the loop out; left in, even with no
    // iteration, it cost 20 % of the benchmark's time under lavapipe (the frames' arrays, written in a run-time
    // loop, presumably no longer kept in registers)
    if (NEWTON == 1u) {
        for (var it = 0u; it < P.iterations; it++) {
            chain_frames(q);
            q = newton_step(q);
        }
    }
    chain_frames(q);
    var status = STATUS_VALID;
    if (!converged()) {
        status = STATUS_NOT_CONVERGED;
    } else if (!within_limits(q)) {
        status = STATUS_OUTSIDE_LIMITS;
    }
    let ok = chain_inertia();
    return Sample(q, status, ok, chain_columns(N - 1u, chain_tip()));
}

// The five measures of force point p at the prepared sample (crate::spec::MEASURES' order), and whether a Gram
// matrix was singular there.
struct PointValues {
    v: array<f32, 5>,
    singular: bool,
}

fn point_values(s: Sample, p: u32) -> PointValues {
    let pt = POINTS[p];
    let jf = chain_columns(pt.body, chain_point(pt.body, pt.offset));
    let ms = chain_measures(s.jt, jf, P.dir.xyz);
    return PointValues(array<f32, 5>(ms.psi_pinv, ms.psi_dyn, ms.psi_f_pinv, ms.psi_f_dyn, ms.s), ms.singular);
}

@compute @workgroup_size(WG)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let local = gid.x + gid.y * nwg.x * WG;
    if (P.reduce == 1u) {
        main_reduced(local);
        return;
    }
    if (local >= P.count) {
        return;
    }
    let s = prepare(P.start + local);
    var status = s.status;
    for (var p = 0u; p < P.points; p++) {
        let pv = point_values(s, p);
        if (status == STATUS_VALID && (!s.ok || pv.singular)) {
            status = STATUS_SINGULAR;
        }
        let base = (local * P.points + p) * N_MEASURES;
        for (var m = 0u; m < N_MEASURES; m++) {
            VALUES[base + m] = pv.v[m];
        }
    }
    STATUS[local] = status;
    for (var k = 0u; k < N; k++) {
        QOUT[local * N + k] = s.q[k];
    }
}

// The reduced mode (crate::gpu::manifold::ManifoldKernel::run_reduced): invocation `lane` takes the samples
// lane · LANE_SAMPLES + 0 … LANE_SAMPLES − 1 of the chunk, in order, and writes per statistic (point p, measure
// m) one record of RED_WORDS words at ((lane · points + p) · 5 + m) · RED_WORDS of VALUES, its own (no barrier, no
// atomic): the least finite value, the offset of its first occurrence among its samples (−1: none), the
// greatest, the count of finite values and their sum (f32, in sample order). The records are kept in registers
// (a read-modify-write of storage per sample halved the rate under lavapipe), so the force points are taken one
// after another and each sample is prepared again for each point: the mode is made for one point (the
// benchmark's); with P points it costs P times the preparation.
fn main_reduced(lane: u32) {
    let first = lane * LANE_SAMPLES;
    if (first >= P.count) {
        return;
    }
    for (var p = 0u; p < P.points; p++) {
        var mn: array<f32, 5>;
        var arg: array<f32, 5>;
        var mx: array<f32, 5>;
        var cnt: array<f32, 5>;
        var sum: array<f32, 5>;
        for (var m = 0u; m < N_MEASURES; m++) {
            arg[m] = -1.0;
        }
        for (var k = 0u; k < LANE_SAMPLES; k++) {
            if (first + k >= P.count) {
                break;
            }
            let pv = point_values(prepare(P.start + first + k), p);
            for (var m = 0u; m < N_MEASURES; m++) {
                let x = pv.v[m];
                let has = abs(x) <= 3.4028235e38;
                let lower = has && (cnt[m] == 0.0 || x < mn[m]);
                mn[m] = select(mn[m], x, lower);
                arg[m] = select(arg[m], f32(k), lower);
                mx[m] = select(mx[m], x, has && (cnt[m] == 0.0 || x > mx[m]));
                cnt[m] += select(0.0, 1.0, has);
                sum[m] += select(0.0, x, has);
            }
        }
        for (var m = 0u; m < N_MEASURES; m++) {
            let base = ((lane * P.points + p) * N_MEASURES + m) * RED_WORDS;
            VALUES[base] = mn[m];
            VALUES[base + 1u] = arg[m];
            VALUES[base + 2u] = mx[m];
            VALUES[base + 3u] = cnt[m];
            VALUES[base + 4u] = sum[m];
        }
    }
}
