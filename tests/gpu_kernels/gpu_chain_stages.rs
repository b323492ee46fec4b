//! Stage tests of the spatial prelude (shaders/chain.wgsl), run by the chain stage kernel
//! (shaders/chain_stages.wgsl, crate::gpu::chain_stages) on the Panda and on seeded random chains (n = 3…9,
//! one joint in five prismatic), for the position (m = 3) and the pose task (m = 6), against the f64 twins in
//! src/cpu/: forward kinematics, the tip frame, Jacobian columns, H by CRBA, the Cholesky solve, σ_max of 3×3
//! matrices, the five measures, and h + g by RNEA and J̇q̇ of the tip (the pieces of the spatial rollouts).
//!
//! The twins run on the kernel's own inputs: the chain rounded to f32 as `pack` stores it, and f32-rounded
//! configurations, so that only the kernel's arithmetic is measured. Every tolerance is a first-order bound in
//! units of the f32 unit roundoff u = 2⁻²⁴ times the quantity's condition: the chain's length scale for the
//! kinematics, ‖H‖ for H, κ(H) for solves, κ(H)·κ(J)² for the measures that invert a Gram matrix. Each test
//! prints its worst error-to-tolerance ratio and fails above 1.

use crate::common;

use std::sync::OnceLock;

use bytemuck::Zeroable;
use common::chains::{panda, random_chain, random_point, random_q, random_qd};
use common::rng;
use forcesweep::cpu::arm::{Arm, Task};
use forcesweep::cpu::inverse::{condition_ratio, generalized, sigma_max, Inverse};
use forcesweep::cpu::measures::static_map;
use forcesweep::gpu::chain::urdf_limits;
use forcesweep::gpu::chain_stages::{ChainStageKernel, GpuChainStageIn, GpuChainStageOut};
use forcesweep::gpu::Gpu;
use forcesweep::model::chain::{Chain, ChainPoint};
use glam::{DAffine3, DMat3, DVec3};
use nalgebra::{DMatrix, DVector};
use rand::Rng;

/// The unit roundoff of f32.
const U: f64 = f32::EPSILON as f64 / 2.0;

fn gpu() -> &'static Gpu {
    static GPU: OnceLock<Gpu> = OnceLock::new();
    GPU.get_or_init(|| common::gpu().expect("run_modules runs GPU tests only with an adapter"))
}

fn r32(v: f64) -> f64 {
    v as f32 as f64
}

fn r3(v: DVec3) -> DVec3 {
    DVec3::new(r32(v.x), r32(v.y), r32(v.z))
}

fn rm(m: DMat3) -> DMat3 {
    DMat3::from_cols(r3(m.x_axis), r3(m.y_axis), r3(m.z_axis))
}

fn ra(t: DAffine3) -> DAffine3 {
    DAffine3::from_mat3_translation(rm(t.matrix3), r3(t.translation))
}

/// The chain as the kernel stores it: every number rounded to f32.
fn rounded(c: &Chain) -> Chain {
    let mut c = c.clone();
    for j in &mut c.joints {
        j.origin = ra(j.origin);
        j.axis = r3(j.axis);
    }
    for b in &mut c.bodies {
        b.mass = r32(b.mass);
        b.com = r3(b.com);
        b.inertia = rm(b.inertia);
    }
    c.tip_placement = ra(c.tip_placement);
    c.gravity = r3(c.gravity);
    c
}

/// One case: the configuration, force point and direction as the kernel sees them.
struct Case {
    q: Vec<f64>,
    qd: Vec<f64>,
    at: ChainPoint,
    dir: DVec3,
    v: Vec<f64>,
    m: DMat3,
}

fn input(c: &Case) -> GpuChainStageIn {
    let mut g = GpuChainStageIn::zeroed();
    for (k, &v) in c.q.iter().enumerate() {
        g.q[k] = v as f32;
        g.qd[k] = c.qd[k] as f32;
        g.v[k] = c.v[k] as f32;
    }
    for r in 0..3 {
        let row = c.m.row(r);
        g.m[r] = [row.x as f32, row.y as f32, row.z as f32, 0.0];
    }
    g.offset = [
        c.at.offset[0] as f32,
        c.at.offset[1] as f32,
        c.at.offset[2] as f32,
        0.0,
    ];
    g.dir = [c.dir.x as f32, c.dir.y as f32, c.dir.z as f32, 0.0];
    g.body = c.at.body as u32;
    g
}

/// Random cases on `chain` (configurations within its limits), f32-rounded.
fn cases(chain: &Chain, seed: u64, count: usize) -> Vec<Case> {
    let mut r = rng(seed);
    (0..count)
        .map(|_| {
            let mut at = random_point(&mut r, chain);
            at.offset = at.offset.map(r32);
            let dir =
                r3(DVec3::new(r.gen_range(-1.0..1.0), r.gen_range(-1.0..1.0), 0.5).normalize());
            let m = DMat3::from_cols_array(&std::array::from_fn(|_| r32(r.gen_range(-2.0..2.0))));
            Case {
                q: random_q(&mut r, chain).into_iter().map(r32).collect(),
                qd: random_qd(&mut r, chain.n()).into_iter().map(r32).collect(),
                at,
                dir,
                v: (0..chain.n())
                    .map(|_| r32(r.gen_range(-1.0..1.0)))
                    .collect(),
                m,
            }
        })
        .collect()
}

/// The worst error-to-tolerance ratio of each quantity, by name.
#[derive(Default)]
struct Worst(Vec<(&'static str, f64)>);

impl Worst {
    fn check(&mut self, what: &'static str, err: f64, tol: f64) {
        let ratio = if err.is_nan() {
            f64::INFINITY
        } else {
            err / tol
        };
        match self.0.iter_mut().find(|(w, _)| *w == what) {
            Some((_, r)) => *r = r.max(ratio),
            None => self.0.push((what, ratio)),
        }
    }

    fn assert(&self, label: &str) {
        for (what, r) in &self.0 {
            eprintln!("{label}: {what}: worst error / tolerance {r:.3}");
        }
        let bad: Vec<_> = self
            .0
            .iter()
            .filter(|(_, r)| r.is_nan() || *r > 1.0)
            .collect();
        assert!(bad.is_empty(), "{label}: off: {bad:?}");
    }
}

fn v3(a: [f32; 4]) -> DVec3 {
    DVec3::new(a[0] as f64, a[1] as f64, a[2] as f64)
}

/// The kinematic quantities against rigid::frames and the arm's points and columns.
fn check_kinematics(w: &mut Worst, arm: &Arm, c: &Case, o: &GpuChainStageOut) {
    let n = arm.n();
    let scale = (1.0 + arm.reach()) * 16.0 * n as f64 * U;
    let fr = arm.frames(&c.q);
    for k in 0..n {
        w.check(
            "chain_frames origin",
            (v3(o.pos[k]) - fr.pos[k]).length(),
            scale,
        );
    }
    let tip = arm.chain.tip_point();
    w.check("chain_tip", (v3(o.tip) - fr.world(tip)).length(), scale);
    w.check(
        "chain_point",
        (v3(o.point) - fr.world(c.at)).length(),
        scale,
    );
    let rt = arm.tip_rotation(&c.q);
    for r in 0..3 {
        let err = (v3(o.tip_rot[r]) - rt.row(r)).length();
        w.check("chain_tip_rotation", err, 16.0 * n as f64 * U);
    }
    let (tl, ta) = arm.columns(&fr, tip);
    let (fl, _) = arm.columns(&fr, c.at);
    for k in 0..n {
        w.check(
            "chain_columns (tip, linear)",
            (v3(o.jt_lin[k]) - tl[k]).length(),
            2.0 * scale,
        );
        w.check(
            "chain_columns (tip, angular)",
            (v3(o.jt_ang[k]) - ta[k]).length(),
            16.0 * n as f64 * U,
        );
        w.check(
            "chain_columns (force point)",
            (v3(o.jf_lin[k]) - fl[k]).length(),
            2.0 * scale,
        );
    }
}

/// H, the solve and σ_max of 3×3 matrices; returns H and κ(H).
fn check_inertia(w: &mut Worst, arm: &Arm, c: &Case, o: &GpuChainStageOut) -> (DMatrix<f64>, f64) {
    let n = arm.n();
    let h = arm.inertia(&c.q);
    let hmax = h.amax();
    for i in 0..n {
        for j in 0..n {
            let err = (o.h[i * forcesweep::gpu::MAX_LINKS + j] as f64 - h[(i, j)]).abs();
            w.check("chain_inertia H", err, 64.0 * n as f64 * U * hmax);
        }
    }
    let sv = h.clone().singular_values();
    let kappa_h = sv.max() / sv.min();
    w.check(
        "chain_inertia positive definite",
        if o.small[2] == 1.0 { 0.0 } else { 2.0 },
        1.0,
    );
    let x = h
        .clone()
        .cholesky()
        .expect("H positive definite")
        .solve(&DVector::from_column_slice(&c.v));
    for k in 0..n {
        let err = (o.hinv_v[k] as f64 - x[k]).abs();
        w.check("chain_solve", err, 8.0 * n as f64 * U * kappa_h * x.amax());
    }
    let m = DMatrix::from_fn(3, 3, |i, j| c.m.row(i)[j]);
    let s = sigma_max(&m);
    w.check("sigma_max3", (o.small[1] as f64 - s).abs(), 32.0 * U * s);
    (h, kappa_h)
}

/// h + g and h by RNEA and J̇q̇ of the tip against the f64 recursion: errors bounded by u times the torques' and
/// accelerations' own scale (the masses' weight and centripetal forces over the chain's lever arms).
fn check_dynamics(w: &mut Worst, arm: &Arm, c: &Case, o: &GpuChainStageOut) {
    let n = arm.n();
    let reach = 1.0 + arm.reach();
    let v2 = c.qd.iter().map(|v| v * v).sum::<f64>();
    let mass = arm.chain.moving_mass();
    let h = arm.coriolis(&c.q, &c.qd);
    let g = arm.gravity(&c.q);
    // the scale of h: centripetal and Coriolis forces m |q̇|² l over lever arms l; of g: weights m g l
    let h_scale = mass * v2 * reach * reach;
    let g_scale = mass * 9.81 * reach;
    for k in 0..n {
        let tol = 16.0 * n as f64 * U;
        let err = (o.rnea_g[k] as f64 - (h[k] + g[k])).abs();
        w.check("chain_rnea h + g", err, tol * (h_scale + g_scale));
        w.check(
            "chain_rnea h",
            (o.rnea_h[k] as f64 - h[k]).abs(),
            tol * h_scale,
        );
    }
    // forward dynamics under the torques v (scaled to the weights): κ(H) times the right-hand side's error
    let tau = DVector::from_iterator(n, c.v.iter().copied());
    let qdd = arm
        .forward_dynamics(&c.q, &c.qd, &tau, &[])
        .expect("H positive definite");
    let sv = arm.inertia(&c.q).singular_values();
    let rhs_err = 16.0 * n as f64 * U * (h_scale + g_scale + tau.amax());
    for k in 0..n {
        let err = (o.qdd[k] as f64 - qdd[k]).abs();
        w.check(
            "chain_accel",
            err,
            4.0 * (rhs_err / sv.min() + qdd.amax() * 8.0 * n as f64 * U * sv.max() / sv.min()),
        );
    }
    let acc = arm.point_jdot_qdot(&c.q, &c.qd, arm.chain.tip_point());
    for r in 0..3 {
        let err = (o.tip_acc[r] as f64 - acc[r]).abs();
        w.check(
            "chain_point_acceleration (J̇q̇ of the tip)",
            err,
            16.0 * n as f64 * U * v2 * reach,
        );
    }
}

/// The rows 0…2 of an m×3 map.
fn top(m: &DMatrix<f64>) -> DMatrix<f64> {
    m.rows(0, 3).into_owned()
}

/// The five measures against their definitions on the translational blocks.
fn check_measures(
    w: &mut Worst,
    arm: &Arm,
    c: &Case,
    o: &GpuChainStageOut,
    h: &DMatrix<f64>,
    kh: f64,
) {
    let n = arm.n() as f64;
    let j = arm.jacobian(&c.q);
    let jf = arm.point_jacobian(&c.q, c.at);
    let dir = DVector::from_column_slice(&c.dir.to_array());
    let s = sigma_max(&top(
        &(&j * h.clone().cholesky().unwrap().solve(&jf.transpose()))
    ));
    w.check(
        "chain_measures s",
        (o.small[0] as f64 - s).abs(),
        16.0 * n * U * kh * s,
    );
    let kj = 1.0 / condition_ratio(&j);
    if kj > 1e3 {
        return; // ψ is ill-conditioned in f32 there; the sweep's validation bounds it per cell
    }
    // the errors of the solves with H and with the Gram matrix (condition κ(J)²) add
    let tol = 16.0 * n * U * (kh + kj * kj);
    for (k, inv) in [Inverse::Pinv, Inverse::Dyn].iter().enumerate() {
        let map = top(&static_map(&generalized(inv, &j, h).unwrap(), &jf));
        let psi = sigma_max(&map);
        let psi_f = (&map * &dir).norm();
        w.check(
            "chain_measures ψ",
            (o.measures[k] as f64 - psi).abs(),
            tol * psi,
        );
        w.check(
            "chain_measures ψ_F",
            (o.measures[2 + k] as f64 - psi_f).abs(),
            tol * psi,
        );
    }
    w.check("chain_measures not singular", o.small[3] as f64, 0.5);
}

fn run_chain(label: &str, chain: &Chain, task: Task, seed: u64, count: usize) {
    let chain = rounded(chain);
    let limits = urdf_limits(&chain);
    let kernel = ChainStageKernel::new(gpu(), &chain, task.m(), &limits)
        .expect("compiling the chain stages");
    let arm = Arm {
        chain: chain.clone(),
        task,
    };
    let cs = cases(&chain, seed, count);
    let out = kernel
        .run(&cs.iter().map(input).collect::<Vec<_>>())
        .expect("running the chain stages");
    let mut w = Worst::default();
    for (c, o) in cs.iter().zip(&out) {
        check_kinematics(&mut w, &arm, c, o);
        check_dynamics(&mut w, &arm, c, o);
        let (h, kh) = check_inertia(&mut w, &arm, c, o);
        check_measures(&mut w, &arm, c, o, &h, kh);
    }
    w.assert(label);
}

/// A random rotation (QR of a Gaussian matrix, signs fixed so that it is a rotation).
fn random_rotation(r: &mut impl Rng) -> DMat3 {
    let g = DMatrix::from_fn(3, 3, |_, _| {
        let (u, v): (f64, f64) = (r.gen_range(1e-12..1.0), r.gen_range(0.0..1.0));
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    });
    let q = g.qr().q();
    let d = if q.determinant() < 0.0 { -1.0 } else { 1.0 };
    DMat3::from_cols_array(&std::array::from_fn(|i| {
        q[(i % 3, i / 3)] * if i >= 6 { d } else { 1.0 }
    }))
}

/// σ_max3 on the spectra where a closed form is weakest, against nalgebra's SVD of the same f32 matrix, within the
/// stage tests' 32 u: U diag(σ) Vᵀ with a double largest value (the typical case at a minimum of s), a nearly
/// double one (relative gaps 10⁻⁹ … 10⁻¹), a triple one and nearly so, rank one and two, at scales 10⁻³⁵ … 10³⁵;
/// signed permutations with one entry perturbed by ±10⁻¹⁴ … 10⁻²⁵; and the zero matrix (exactly 0).
fn sigma_max3_holds_on_degenerate_spectra() {
    let chain = rounded(&panda());
    let kernel = ChainStageKernel::new(gpu(), &chain, 3, &urdf_limits(&chain))
        .expect("compiling the chain stages");
    let mut r = rng(11);
    let mut spectra: Vec<[f64; 3]> =
        vec![[0.0; 3], [1.0, 1.0, 1.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0]];
    for gap in [0.0, 1e-9, 1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1] {
        for third in [0.0, 1e-6, 1e-3, 0.3, 0.9] {
            spectra.push([1.0, 1.0 - gap, third * (1.0 - gap)]);
        }
        spectra.push([1.0, 1.0 - gap, 1.0 - 2.0 * gap]);
    }
    let mut cases = Vec::new();
    for s in &spectra {
        for scale in [1e-35, 1e-15, 1e-5, 1.0, 1e5, 1e15, 1e35] {
            for _ in 0..8 {
                let d = DMat3::from_diagonal(DVec3::from_array(*s) * scale);
                let m = rm(random_rotation(&mut r) * d * random_rotation(&mut r).transpose());
                cases.push(m);
            }
        }
    }
    // signed permutations with one entry perturbed: B = AᵀA has equal diagonal entries and tiny off-diagonal ones,
    // where the cubic's denominator 2p²p underflows and r = 0/0 without eig_extremes3's guard (lavapipe's clamp
    // turns that NaN into a number and passed without the guard too; SPIR-V leaves it undefined)
    for k in 0..96 {
        let perm = [
            [0, 1, 2],
            [0, 2, 1],
            [1, 0, 2],
            [1, 2, 0],
            [2, 0, 1],
            [2, 1, 0],
        ][k % 6];
        let mut cols = [DVec3::ZERO; 3];
        for (c, &row) in perm.iter().enumerate() {
            cols[c][row] = if (k / 6 + c) % 2 == 0 { 1.0 } else { -1.0 };
        }
        let tiny = 10f64.powi(-14 - (k as i32 % 12));
        cols[(k / 3) % 3][(perm[(k / 3) % 3] + 1 + k % 2) % 3] =
            if k % 4 < 2 { tiny } else { -tiny };
        cases.push(rm(DMat3::from_cols(cols[0], cols[1], cols[2])));
    }
    let template = &self::cases(&chain, 12, 1)[0];
    let inputs: Vec<GpuChainStageIn> = cases
        .iter()
        .map(|&m| {
            let mut g = input(template);
            for row in 0..3 {
                let v = m.row(row);
                g.m[row] = [v.x as f32, v.y as f32, v.z as f32, 0.0];
            }
            g
        })
        .collect();
    let out = kernel.run(&inputs).expect("running the chain stages");
    let mut w = Worst::default();
    for (m, o) in cases.iter().zip(&out) {
        let s = sigma_max(&DMatrix::from_fn(3, 3, |i, j| m.row(i)[j]));
        let got = o.small[1] as f64;
        if s == 0.0 {
            w.check(
                "sigma_max3 of the zero matrix",
                got.abs(),
                f64::MIN_POSITIVE,
            );
        } else {
            w.check(
                "sigma_max3, degenerate spectra",
                (got - s).abs(),
                32.0 * U * s,
            );
        }
    }
    w.assert("sigma_max3");
}

fn panda_position_stages() {
    run_chain("panda, position", &panda(), Task::Position, 1, 200);
}

fn panda_pose_stages() {
    run_chain("panda, pose", &panda(), Task::Pose, 2, 200);
}

fn random_chain_stages() {
    let mut r = rng(3);
    for n in 3..=9 {
        for rep in 0..3 {
            let chain = random_chain(&mut r, n);
            let task = if n >= 6 && rep == 2 {
                Task::Pose
            } else {
                Task::Position
            };
            run_chain(
                &format!("random n = {n} #{rep} ({})", task.name()),
                &chain,
                task,
                10 * n as u64 + rep,
                40,
            );
        }
    }
}

/// The whole spatial validation (`forcesweep validate`'s spatial check): the measures of the Panda's two tasks
/// and six random chains (one with the pose task) within the condition-aware tolerances, and the Panda's
/// manifold sweep holding its target; and not vacuously.
fn spatial_validation_passes() {
    let rep = forcesweep::validate::spatial::run(gpu(), 7, 6, 1024)
        .expect("running the spatial validation");
    for q in &rep.quantities {
        eprintln!(
            "{}: relative {:.2e}, error/tolerance {:.3}, {} compared",
            q.quantity, q.max_error, q.max_ratio, q.compared
        );
    }
    assert!(
        rep.cases.iter().filter(|c| c.contains("pose")).count() >= 2,
        "{:?}",
        rep.cases
    );
    assert!(
        rep.compared > 3000,
        "only {} configurations compared",
        rep.compared
    );
    assert!(rep.manifold.in_manifold > 100, "{:?}", rep.manifold);
    assert!(
        rep.pass,
        "{}",
        forcesweep::validate::report::spatial_text(&rep)
    );
}

crate::common::tests!(
    cpu: [
    ],
    gpu: [
        sigma_max3_holds_on_degenerate_spectra,
        panda_position_stages,
        panda_pose_stages,
        random_chain_stages,
        spatial_validation_passes,
    ],
);
