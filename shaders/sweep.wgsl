// Redundant-space sweep: ψ (J⁺, J̄), ψ_F (J⁺, J̄) and s for every cell of a grid over q1…q_{n−2}, both branches
// of the last two joints, for several force points in one pass. f32.
//
// Port of crate::cpu::{ik, kinematics, dynamics::inertia, inverse, measures}; the mathematics and the equation
// numbers are documented there. The host prepends the generated constants (N, WG, MAX_LINKS, MAX_AXES: see
// src/gpu/sweep.rs, `specialise`) and shaders/arm.wgsl (kinematics, H, Cholesky, solves, J and X = H⁻¹Jᵀ, the
// Gram and force sums, the f32 singular rule, σ_max, atan2). Keep the structs in sync with src/gpu/sweep.rs
// (GpuAxis, GpuLink, GpuPoint, GpuSweepParams); tests/structure/gpu_layout.rs checks them against naga's layouter.
//
// Output (one f32 array, field-major over the chunk's cells, crate::sweep::Layout): first the measures, field
// (b·points + k)·5 + [ψ⁺, ψ̄, ψ_F⁺, ψ_F̄, s] for branch b (0 = plus, 1 = minus) and point k; then, only when
// `write_aux` is set, the auxiliary fields 10·points + 3b + [valid (1/0), q_{n−1}, q_n]. Cells outside 𝒜 get
// NaN in every field but `valid`. Where J (or J H⁻¹ Jᵀ) is singular in f32, ψ and ψ_F are +inf; s is finite.
//
// `main` evaluates every cell in one pass; by default the host runs the passes of shaders/compact.wgsl instead,
// which call `closure` on every cell and `evaluate` on the cells of 𝒜 alone (same bytes; with `compact_out` the
// measures of the i-th cell of 𝒜 go to column i).

const NF: u32 = N - 2u;      // free joints q1…q_{n−2}

struct Axis {
    lo: f32,
    step: f32,
    hi: f32,
    count: u32,
    // multi-index of the chunk's first cell along this axis
    start: u32,
    // `count` as a divisor for udiv (shaders/udiv.wgsl)
    div_magic: u32,
    div_sh1: u32,
    div_sh2: u32,
}

struct Link {
    length: f32,
    mass: f32,
    com: f32,
    inertia: f32,
}

struct Point {
    link: u32,   // from 0
    dist: f32,
    _pad0: u32,
    _pad1: u32,
}

struct Params {
    chunk_cells: u32,
    n_points: u32,
    payload: f32,
    // bit patterns of NaN and +inf, passed at run time because WGSL has no literals for them
    nan_bits: u32,
    inf_bits: u32,
    write_aux: u32,
    tip_target: vec2<f32>,
    force_dir: vec2<f32>,
    // 1: the measures of the i-th cell of 𝒜 go to column i, not to the cell's own (shaders/compact.wgsl)
    compact_out: u32,
    _pad2: u32,
    axes: array<Axis, MAX_AXES>,
    links: array<Link, MAX_LINKS>,
}

@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read> points: array<Point>;
@group(0) @binding(2) var<storage, read_write> out: array<f32>;

fn nan() -> f32 {
    return bitcast<f32>(P.nan_bits);
}

fn inf() -> f32 {
    return bitcast<f32>(P.inf_bits);
}

fn link(k: u32) -> vec4<f32> {
    let l = P.links[k];
    return vec4<f32>(l.length, l.mass, l.com, l.inertia);
}

fn payload_mass() -> f32 {
    return P.payload;
}

fn grid_value(k: u32, i: u32) -> f32 {
    let a = P.axes[k];
    if (a.count > 1u && i == a.count - 1u) {
        return a.hi;
    }
    return a.lo + f32(i) * a.step;
}

// The free joints of a cell and the two-link closure of the last two (crate::cpu::ik::solve_last_two): whether
// the cell lies in 𝒜 and what the branches need. Leaves the free part's kinematics in the scratch p and e.
struct Closure {
    valid: bool,
    cc: f32,
    s_abs: f32,
    dist: f32,
    rhat: vec2<f32>,
    base: vec2<f32>,
    e_base: vec2<f32>,
}

fn closure(cell: u32) -> Closure {
    // free joints: the chunk's start multi-index plus this cell's offset, in mixed radix (C order), divided by
    // udiv (shaders/udiv.wgsl: lavapipe runs a u32 division lane by lane)
    var qf: array<f32, N>;
    var rest = cell;
    var carry = 0u;
    for (var kk = 0u; kk < NF; kk++) {
        let k = NF - 1u - kk;
        let a = P.axes[k];
        let q = udiv(rest, a.div_magic, a.div_sh1, a.div_sh2);
        // start < count and the remainder < count, carry ≤ 1: sum < 2·count, so the next carry is sum ≥ count
        let sum = a.start + (rest - q * a.count) + carry;
        rest = q;
        carry = select(0u, 1u, sum >= a.count);
        qf[k] = grid_value(k, sum - carry * a.count);
    }

    // forward kinematics of the free part (arm.wgsl), into the scratch p and e: e(θ_k) by composing the
    // rotations of the joints (trig only on arguments in [−π, π])
    p[0] = vec2<f32>(0.0, 0.0);
    var dir = vec2<f32>(1.0, 0.0);
    for (var k = 0u; k < NF; k++) {
        dir = kinematics_joint(k, dir, vec2<f32>(cos(qf[k]), sin(qf[k])));
    }
    // direction of link n−2 (the x axis for a 2-link arm)
    var e_base = vec2<f32>(1.0, 0.0);
    if (NF > 0u) {
        e_base = e[NF - 1u];
    }

    // two-link closure (crate::cpu::ik::solve_last_two)
    let base = p[NF];
    let r = P.tip_target - base;
    let d2 = dot(r, r);
    let la = P.links[N - 2u].length;
    let lb = P.links[N - 1u].length;
    let c = (d2 - la * la - lb * lb) / (2.0 * la * lb);
    let valid = abs(c) <= 1.0;
    let cc = clamp(c, -1.0, 1.0);
    let s_abs = sqrt(max(0.0, 1.0 - cc * cc));
    let dist = sqrt(d2);
    var rhat = vec2<f32>(1.0, 0.0);
    if (dist > 0.0) {
        rhat = r / dist;
    }
    return Closure(valid, cc, s_abs, dist, rhat, base, e_base);
}

// What a cell outside 𝒜 gets in the fields of branch br: NaN, and valid = 0 with NaN joints.
fn write_outside(cell: u32, br: u32) {
    let cells = P.chunk_cells;
    for (var f = 0u; f < N_MEASURES * P.n_points; f++) {
        out[(br * N_MEASURES * P.n_points + f) * cells + cell] = nan();
    }
    if (P.write_aux != 0u) {
        let fa = 2u * N_MEASURES * P.n_points + 3u * br;
        out[fa * cells + cell] = 0.0;
        out[(fa + 1u) * cells + cell] = nan();
        out[(fa + 2u) * cells + cell] = nan();
    }
}

// The five measures of force point `pt` at the configuration in the scratch state, into fields fb…fb+4 of
// column `cell`: ψ⁺, ψ̄, ψ_F⁺, ψ_F̄ (∞ where J or H is singular) and s.
fn write_point(cell: u32, fb: u32, pt: Point, jx: JacX, gr: Gram, singular: bool) {
    let cells = P.chunk_cells;
    // K = J_F X (so J H⁻¹ J_Fᵀ = Kᵀ) and A = J J_Fᵀ for r_A = p_link + d e_link (arm.wgsl)
    let fs = force_sums(body_point(pt.link, pt.dist), pt.link, jx);
    // static maps: J⁺ᵀ J_Fᵀ = G⁻¹ A, J̄ᵀ J_Fᵀ = M⁻¹ Kᵀ (eqs. 10, 26, 28)
    let ig = 1.0 / gr.g_det;
    let sp00 = (gr.g11 * fs.a00 - gr.g01 * fs.a10) * ig;
    let sp01 = (gr.g11 * fs.a01 - gr.g01 * fs.a11) * ig;
    let sp10 = (gr.g00 * fs.a10 - gr.g01 * fs.a00) * ig;
    let sp11 = (gr.g00 * fs.a11 - gr.g01 * fs.a01) * ig;
    let im = 1.0 / gr.m_det;
    let sd00 = (gr.m11 * fs.k00 - gr.m01 * fs.k01) * im;
    let sd01 = (gr.m11 * fs.k10 - gr.m01 * fs.k11) * im;
    let sd10 = (gr.m00 * fs.k01 - gr.m01 * fs.k00) * im;
    let sd11 = (gr.m00 * fs.k11 - gr.m01 * fs.k10) * im;
    let fd = P.force_dir;
    var psi_p = sigma_max(sp00, sp01, sp10, sp11);
    var psi_d = sigma_max(sd00, sd01, sd10, sd11);
    var pf_p = length(vec2<f32>(sp00 * fd.x + sp01 * fd.y, sp10 * fd.x + sp11 * fd.y));
    var pf_d = length(vec2<f32>(sd00 * fd.x + sd01 * fd.y, sd10 * fd.x + sd11 * fd.y));
    if (singular) {
        psi_p = inf();
        psi_d = inf();
        pf_p = inf();
        pf_d = inf();
    }
    let s = sigma_max(fs.k00, fs.k01, fs.k10, fs.k11);
    out[fb * cells + cell] = psi_p;
    out[(fb + 1u) * cells + cell] = psi_d;
    out[(fb + 2u) * cells + cell] = pf_p;
    out[(fb + 3u) * cells + cell] = pf_d;
    out[(fb + 4u) * cells + cell] = s;
}

// Every field of one cell, both branches (the outside values where the closure fails), into column `cell` of
// each field.
fn evaluate(cell: u32, cl: Closure) {
    let cells = P.chunk_cells;
    let n_meas = 2u * N_MEASURES * P.n_points;
    let valid = cl.valid;
    let cc = cl.cc;
    let s_abs = cl.s_abs;
    let dist = cl.dist;
    let rhat = cl.rhat;
    let base = cl.base;
    let e_base = cl.e_base;
    let la = P.links[N - 2u].length;
    let lb = P.links[N - 1u].length;

    for (var br = 0u; br < 2u; br++) {
        let fa = n_meas + 3u * br;
        if (!valid) {
            write_outside(cell, br);
            continue;
        }
        let sgn = select(-1.0, 1.0, br == 0u);
        let sin_qn = sgn * s_abs;
        let cos_qn = cc;
        // β = atan2(b sin q_n, a + b cos q_n); that vector has length ‖r‖
        var cb = 1.0;
        var sb = 0.0;
        if (dist > 0.0) {
            cb = (la + lb * cos_qn) / dist;
            sb = (lb * sin_qn) / dist;
        }
        let e1 = vec2<f32>(rhat.x * cb + rhat.y * sb, rhat.y * cb - rhat.x * sb);      // e(θ_{n−1})
        let e2 = rot(e1, vec2<f32>(cos_qn, sin_qn));                                      // e(θ_n)
        e[N - 2u] = e1;
        e[N - 1u] = e2;
        p[N - 1u] = base + la * e1;
        p[N] = p[N - 1u] + lb * e2;

        // H and its Cholesky factor, J, X = H⁻¹ Jᵀ, G = J Jᵀ, M = J H⁻¹ Jᵀ and the f32 singular rule (arm.wgsl)
        let h_ok = inertia();
        let jx = jac_x();
        let gr = gram(jx);
        let singular = singular_f32(gr) || !h_ok;

        if (P.write_aux != 0u) {
            out[fa * cells + cell] = 1.0;
            out[(fa + 1u) * cells + cell] = atan2_acc(e_base.x * e1.y - e_base.y * e1.x, dot(e_base, e1));
            out[(fa + 2u) * cells + cell] = sgn * acos_acc(cc);
        }

        // POINTS = P.n_points, a constant of the kernel (src/gpu/sweep.rs): the loop unrolls
        for (var pi = 0u; pi < POINTS; pi++) {
            write_point(cell, (br * P.n_points + pi) * N_MEASURES, points[pi], jx, gr, singular);
        }
    }
}

// One invocation per cell of the chunk (the path without compaction: every cell evaluated, inside 𝒜 or not).
@compute @workgroup_size(WG)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let cell = gid.x + gid.y * nwg.x * WG;
    if (cell >= P.chunk_cells) {
        return;
    }
    evaluate(cell, closure(cell));
}
