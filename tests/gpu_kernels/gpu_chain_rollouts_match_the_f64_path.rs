//! The spatial rollout kernel (shaders/chain_rollout.wgsl, crate::gpu::chain_rollout) against the f64 path
//! (crate::sim with Sim<3, SpatialArm>) on the Panda and on seeded random chains (n = 4…7, one joint in five
//! prismatic): the stages of one controller evaluation (τ of eq. 33 against Controller::torque, ∇S against
//! sensitivity_gradient_arm, q̈ against Arm::forward_dynamics), whole disturbed hold rollouts (max ‖e‖, final ‖e‖
//! and S at the switches and at the saved samples), the joint-limit flag, the divergence codes, and the descent
//! of S under k_g < 0.
//!
//! The f64 twin runs with the kernel's step of φ̇ (HESS_STEP_F32), as the validation of the planar kernel does,
//! so that only f32 arithmetic separates the two. Tolerances: a stage is compared relative to its own scale, at
//! 2e-4 for τ and q̈ (f32's unit roundoff u = 6e-8 times the conditioning of H, κ(H) ≲ 10³ on the Panda, and of
//! J J#, and the chain's parameters rounded to f32; measured worst 1.1e-5 and 2.2e-6) and 2e-3 for ∇S (measured
//! worst 4e-5) (it inherits the accuracy of the top singular
//! vectors of J H⁻¹ J_Fᵀ, u·λ₁/(λ₁ − λ₂), and differentiates κ(H)-conditioned solves; cases whose singular gap
//! λ₂/λ₁ > 0.9 are skipped because there the singular vectors, and ∇s itself, are ill-defined); whole rollouts at
//! the validation's 2e-3 relative + 1e-5 absolute (crate::validate::rollouts::ROLLOUT_REL, ROLLOUT_ABS).
//!
//! Also `validate --spatial-rollouts` (the check itself passes, and an interrupt leaves none of the random chains'
//! URDF files behind).

use crate::common;

use std::sync::OnceLock;

use bytemuck::Zeroable;
use common::chains::{panda, random_chain, random_q, random_qd};
use common::rng;
use forcesweep::cpu::arm::{Arm, ChainForce, Task};
use forcesweep::cpu::control::{Metric, PhiDot, TaskRef, WeightedPoint};
use forcesweep::cpu::inverse::Inverse;
use forcesweep::cpu::measures::sensitivity_gradient_arm;
use forcesweep::gpu::chain_rollout::{
    self, flags, q_of, ChainGroup, ChainRolloutKernel, GpuChainRolloutIn, GpuChainRolloutState,
    Spec, HESS_STEP_F32, MAX_LINKS, NO_LIMIT, NO_TRAJ_SLOT,
};
use forcesweep::gpu::Gpu;
use forcesweep::model::chain::{Chain, ChainPoint, Limits};
use forcesweep::model::SpatialArm;
use forcesweep::sim::{run, Divergence, Sim, SimConfig, SimResult, Switch, Trajectory};
use indicatif::ProgressBar;
use nalgebra::{DVector, SVector};
use rand::Rng;

const ROLLOUT_REL: f64 = forcesweep::validate::rollouts::ROLLOUT_REL;
const ROLLOUT_ABS: f64 = forcesweep::validate::rollouts::ROLLOUT_ABS;

fn gpu() -> &'static Gpu {
    static GPU: OnceLock<Gpu> = OnceLock::new();
    GPU.get_or_init(|| common::gpu().expect("run_modules runs GPU tests only with an adapter"))
}

/// The Panda's hold simulation, with the kernel's φ̇ step.
fn panda_sim(duration: f64) -> Sim<3, SpatialArm> {
    let mut cfg = SimConfig::panda_hold();
    cfg.duration = duration;
    cfg.controller.hess_step = HESS_STEP_F32 as f64;
    Sim::new_spatial(&cfg).unwrap()
}

/// `sim` moved onto another chain, holding its tip at q0.
fn on_chain(sim: &Sim<3, SpatialArm>, chain: &Chain, q0: Vec<f64>) -> Sim<3, SpatialArm> {
    let mut s = sim.clone();
    let n = chain.n();
    s.model.chain = chain.clone();
    s.arm = Arm {
        chain: chain.clone(),
        task: Task::Position,
    };
    s.controller.kn = DVector::from_element(n, sim.controller.kn[0]);
    s.controller.k = DVector::from_element(n, 1.0);
    let x = s.arm.tip(&q0);
    s.trajectory = Trajectory::Hold(SVector::from_column_slice(x.as_slice()));
    s.qd0 = vec![0.0; n];
    s.q0 = q0;
    s
}

/// A push of 30 N in a random direction at a random point of a random link for `on..off` s, optimising that
/// point with k_g from `kg_t`.
fn disturb(sim: &mut Sim<3, SpatialArm>, r: &mut impl Rng, on: f64, off: f64, kg: f64, kg_t: f64) {
    let n = sim.arm.n();
    let at = ChainPoint {
        body: r.gen_range(1..n),
        offset: [
            r.gen_range(-0.05..0.05),
            r.gen_range(-0.05..0.05),
            r.gen_range(-0.05..0.05),
        ],
    };
    let dir = SVector::<f64, 3>::from_fn(|_, _| r.gen_range(-1.0..1.0)).normalize();
    let step = |t: f64| forcesweep::sim::step_at(t, sim.dt);
    sim.forces = vec![(at, dir * 30.0, step(on), step(off))];
    sim.controller.points = vec![WeightedPoint { at, weight: 1.0 }];
    sim.gains = vec![(step(kg_t), kg)];
    // the samples at the switches follow the new schedules
    let switch = |t: f64, what: &str| Switch {
        t,
        step: step(t),
        what: what.into(),
    };
    sim.switches = vec![
        switch(on, "force 1 on"),
        switch(off, "force 1 off"),
        switch(kg_t, &format!("k_g = {kg}")),
    ];
    sim.switches.sort_by_key(|s| s.step);
}

/// The kernel's input of a simulation (its first force and gain step).
fn input(sim: &Sim<3, SpatialArm>, slot: Option<u32>) -> GpuChainRolloutIn {
    let mut g = GpuChainRolloutIn::zeroed();
    for (k, &v) in sim.q0.iter().enumerate() {
        g.q0[k] = v as f32;
    }
    g.on = u32::MAX;
    g.off = u32::MAX;
    if let Some((at, f, on, off)) = sim.forces.first() {
        g.force = [f.x as f32, f.y as f32, f.z as f32, 0.0];
        g.offset = [
            at.offset[0] as f32,
            at.offset[1] as f32,
            at.offset[2] as f32,
            0.0,
        ];
        g.body = at.body as u32;
        g.on = *on as u32;
        g.off = (*off).min(u32::MAX as usize) as u32;
    }
    g.kg_on = u32::MAX;
    if let Some(&(s, kg)) = sim.gains.first() {
        g.kg = kg as f32;
        g.kg_on = s as u32;
    }
    g.traj_slot = slot.unwrap_or(NO_TRAJ_SLOT);
    g
}

fn spec(sim: &Sim<3, SpatialArm>) -> Spec {
    let optimised = sim.gains.iter().any(|g| g.1 != 0.0);
    Spec::new(
        flags(&sim.controller),
        optimised,
        sim.controller.points.len(),
    )
}

/// Runs simulations of one chain on the kernel, each its own group, saving every trajectory every `every` steps.
fn gpu_runs(
    sims: &[Sim<3, SpatialArm>],
    every: usize,
) -> (Vec<GpuChainRolloutState>, Vec<Vec<f32>>) {
    let kernel = ChainRolloutKernel::new(gpu(), &sims[0].arm.chain).unwrap();
    let steps = sims[0].steps;
    let traj_len = steps / every + 1;
    let inputs: Vec<_> = sims
        .iter()
        .enumerate()
        .map(|(i, s)| input(s, Some(i as u32)))
        .collect();
    let groups: Vec<_> = sims
        .iter()
        .enumerate()
        .map(|(i, s)| ChainGroup {
            spec: spec(s),
            range: i..i + 1,
            params: chain_rollout::params(s, sims.len(), every, traj_len).unwrap(),
        })
        .collect();
    let (states, traj) = kernel
        .run(&inputs, &groups, sims.len(), &ProgressBar::hidden())
        .unwrap();
    let per = traj_len * (3 + sims[0].arm.n());
    (states, traj.chunks(per).map(|c| c.to_vec()).collect())
}

thread_local! {
    /// The worst |GPU − f64| / tolerance of `close` on this thread.
    static WORST: std::cell::Cell<f64> = const { std::cell::Cell::new(0.0) };
}

/// |a − b| against the validation's tolerance of the f64 value b; fails with `what`.
fn close(what: &str, gpu: f64, f64v: f64) {
    let tol = ROLLOUT_REL * f64v.abs() + ROLLOUT_ABS;
    WORST.with(|w| w.set(w.get().max((gpu - f64v).abs() / tol)));
    assert!(
        (gpu - f64v).abs() <= tol,
        "{what}: GPU {gpu:.6e} vs f64 {f64v:.6e} (tolerance {tol:.1e})"
    );
}

/// The f64 path's joint-limit flag by the definition: the first logged step (every = 1) at whose start a joint
/// with limits is outside them, and the smallest such joint.
fn f64_limit_flag(chain: &Chain, res: &SimResult) -> Option<(usize, usize)> {
    let lim = forcesweep::gpu::chain::urdf_limits(chain);
    res.rows.iter().enumerate().find_map(|(k, row)| {
        (0..chain.n())
            .find(|&j| row.q[j] < lim[j][0] || row.q[j] > lim[j][1])
            .map(|j| (k, j))
    })
}

fn kernel_flag(st: &GpuChainRolloutState) -> Option<(usize, usize)> {
    (st.limit_joint != NO_LIMIT).then_some((st.limit_step as usize, st.limit_joint as usize))
}

/// The chains of the tests: the Panda and three seeded random chains with configurations whose J is well
/// conditioned.
fn chains() -> Vec<(String, Chain, Vec<f64>)> {
    let mut out = vec![(
        "panda".to_string(),
        panda(),
        SimConfig::PANDA_READY.to_vec(),
    )];
    let mut r = rng(1307);
    while out.len() < 4 {
        let n = r.gen_range(4..=7);
        let c = random_chain(&mut r, n);
        let q = random_q(&mut r, &c);
        let arm = Arm {
            chain: c.clone(),
            task: Task::Position,
        };
        if forcesweep::cpu::inverse::condition_ratio(&arm.linear_jacobian(&q)) > 0.1 {
            out.push((format!("random n = {n} #{}", out.len()), c, q));
        }
    }
    out
}

/// τ, ∇S and q̈ of one controller evaluation on the kernel's probe against Controller::torque,
/// sensitivity_gradient_arm and Arm::forward_dynamics, for J⁺ and J̄, both metrics, φ̇ or zero and friction
/// compensation, on the Panda and random chains at random states.
fn first_step_stages_match_the_f64_controller() {
    let base = panda_sim(0.3);
    let mut r = rng(77);
    let (mut worst_tau, mut worst_grad, mut worst_qdd, mut compared) = (0.0f64, 0.0f64, 0.0f64, 0);
    for (name, chain, q0) in chains() {
        let kernel = ChainRolloutKernel::new(gpu(), &chain).unwrap();
        let variants = [
            (Inverse::Dyn, Metric::Inertia, PhiDot::Hessian, false),
            (Inverse::Dyn, Metric::Diagonal, PhiDot::Hessian, true),
            (Inverse::Pinv, Metric::Diagonal, PhiDot::Hessian, false),
            (Inverse::Pinv, Metric::Inertia, PhiDot::Zero, true),
        ];
        for (inverse, metric, phi_dot, fric) in variants {
            let mut sims = Vec::new();
            let mut qds = Vec::new();
            for _ in 0..6 {
                let mut q = q0.clone();
                for v in &mut q {
                    *v += r.gen_range(-0.2..0.2);
                }
                let mut s = on_chain(&base, &chain, q0.clone());
                s.q0 = q.iter().map(|v| *v as f32 as f64).collect();
                s.controller.inverse = inverse.clone();
                s.controller.metric = metric;
                s.controller.phi_dot = phi_dot;
                s.controller.compensate_friction = fric;
                disturb(&mut s, &mut r, 0.0, 0.5, -10.0, 0.0);
                let qd: Vec<f64> = random_qd(&mut r, chain.n())
                    .iter()
                    .map(|v| *v as f32 as f64)
                    .collect();
                sims.push(s);
                qds.push(qd);
            }
            // one specialisation per probe: the points' bodies differ, but the kernel reads them from the params
            for (s, qd) in sims.iter().zip(&qds) {
                let p = chain_rollout::params(s, 1, 1, 0).unwrap();
                let mut v = [0f32; MAX_LINKS];
                for (k, x) in qd.iter().enumerate() {
                    v[k] = *x as f32;
                }
                let out = kernel
                    .probe(spec(s), &p, &[input(s, None)], &[v])
                    .unwrap()
                    .remove(0);
                assert_eq!(out.code, 0, "{name}: the probe diverged");
                let arm = &s.arm;
                let q = &s.q0;
                let rf: TaskRef<3> = s.trajectory.at(0.0);
                let f64out = s.controller.torque(arm, q, qd, &rf, s.gains[0].1).unwrap();
                let tau = DVector::from_iterator(chain.n(), out.tau.iter().map(|v| *v as f64));
                let e_tau = (&tau - &f64out.tau).norm() / f64out.tau.norm().max(1.0);
                worst_tau = worst_tau.max(e_tau);
                assert!(
                    e_tau < 2e-4,
                    "{name} {inverse:?} {metric:?}: τ {tau} vs {}",
                    f64out.tau
                );
                // q̈ of the plant under the kernel's own τ and the force
                let (at, f, _, _) = s.forces[0];
                let forces = [ChainForce {
                    at,
                    force: glam::DVec3::new(f.x, f.y, f.z),
                }];
                let qdd = arm.forward_dynamics(q, qd, &tau, &forces).unwrap();
                let g_qdd = DVector::from_iterator(chain.n(), out.qdd.iter().map(|v| *v as f64));
                let e_qdd = (&g_qdd - &qdd).norm() / qdd.norm().max(1.0);
                worst_qdd = worst_qdd.max(e_qdd);
                assert!(e_qdd < 2e-4, "{name}: q̈ {g_qdd} vs {qdd}");
                // ∇s where the top singular value is well separated
                let p = s.controller.points[0].at;
                let jf = arm.point_jacobian(q, p);
                let chol = arm.inertia(q).cholesky().unwrap();
                let a = arm.linear_jacobian(q) * chol.solve(&jf.transpose());
                let sv = a.clone().svd(false, false).singular_values;
                if (sv[1] / sv[0]).powi(2) > 0.9 {
                    continue;
                }
                let (s_f64, g) = sensitivity_gradient_arm(arm, q, p).unwrap();
                let gg = DVector::from_iterator(chain.n(), out.grad.iter().map(|v| *v as f64));
                let e_g = (&gg - &g).norm() / g.norm().max(1e-3 * s_f64);
                worst_grad = worst_grad.max(e_g);
                assert!(e_g < 2e-3, "{name}: ∇s {gg} vs {g}");
                close(&format!("{name}: S"), out.s as f64, f64out.s);
                compared += 1;
            }
        }
    }
    eprintln!(
        "stages: worst relative error τ {worst_tau:.2e}, q̈ {worst_qdd:.2e}, ∇s {worst_grad:.2e} over {compared} cases"
    );
    assert!(compared > 40, "only {compared} cases compared");
}

/// Paired hold rollouts (k_g = 0 and k_g < 0) with a 30 N push for 0.2–0.5 s on the Panda and on random chains:
/// max ‖e‖, final ‖e‖, S at the switches and at every saved sample agree with crate::sim::run.
fn disturbed_hold_rollouts_match_the_f64_path() {
    let mut r = rng(2026);
    for (name, chain, q0) in chains() {
        let base = on_chain(&panda_sim(0.8), &chain, q0);
        let mut sims = Vec::new();
        for _ in 0..2 {
            let on = r.gen_range(0.05..0.15);
            let off = on + r.gen_range(0.2..0.5);
            let mut opt = base.clone();
            disturb(&mut opt, &mut r, on, off, -10.0, 0.1);
            let mut plain = opt.clone();
            plain.gains = vec![(opt.gains[0].0, 0.0)];
            sims.push(plain);
            sims.push(opt);
        }
        let every = 50;
        let (states, trajs) = gpu_runs(&sims, every);
        for (i, (s, st)) in sims.iter().zip(&states).enumerate() {
            let res = run(s, every);
            let what = format!("{name} rollout {i}");
            assert!(
                res.diverged.is_none(),
                "{what}: the f64 run diverged: {:?}",
                res.diverged
            );
            assert_eq!(
                st.diverged, 0,
                "{what}: the kernel diverged at {}",
                st.div_step
            );
            assert_eq!(st.step as usize, s.steps, "{what}");
            close(&format!("{what}: max ‖e‖"), st.max_e as f64, res.max_e_norm);
            let end = res.sample("end").unwrap();
            close(&format!("{what}: final ‖e‖"), st.e_at[3] as f64, end.e_norm);
            close(&format!("{what}: final S"), st.s_at[3] as f64, end.s);
            let on = res.sample("force 1 on").unwrap();
            close(
                &format!("{what}: ‖e‖ at the onset"),
                st.e_at[0] as f64,
                on.e_norm,
            );
            close(&format!("{what}: S at the onset"), st.s_at[0] as f64, on.s);
            let off = res.sample("force 1 off").unwrap();
            close(
                &format!("{what}: ‖e‖ at the force's end"),
                st.e_at[2] as f64,
                off.e_norm,
            );
            close(
                &format!("{what}: S at the force's end"),
                st.s_at[2] as f64,
                off.s,
            );
            let n = chain.n();
            for (row, sample) in res.rows.iter().zip(trajs[i].chunks(3 + n)) {
                close(&format!("{what}: t"), sample[0] as f64, row.t);
                close(
                    &format!("{what}: ‖e‖ at t = {:.3}", row.t),
                    sample[1] as f64,
                    row.e_norm,
                );
                close(
                    &format!("{what}: S at t = {:.3}", row.t),
                    sample[2] as f64,
                    row.s,
                );
            }
            let q = q_of(st, n);
            let qf = &res.rows.last().unwrap().q;
            for k in 0..n {
                assert!(
                    (q[k] - qf[k]).abs() < 1e-3,
                    "{what}: final q{k} {} vs {}",
                    q[k],
                    qf[k]
                );
            }
            assert_eq!(
                kernel_flag(st),
                f64_limit_flag(&chain, &res),
                "{what}: the limit flag"
            );
        }
    }
    eprintln!(
        "hold rollouts: worst |GPU − f64| / tolerance {:.3}",
        WORST.with(|w| w.get())
    );
}

/// A pushed Panda whose most-moving joint j (on the f64 run with the URDF limits) may move only half its excursion
/// about its start provably leaves that limit: the kernel flags it at the step and joint the definition gives on
/// the f64 run, and runs on; with the URDF limits the same rollout stays inside and is flagged by neither.
fn the_joint_limit_flag_matches_the_definition() {
    let mut r = rng(5);
    let mut sim = panda_sim(0.5);
    disturb(&mut sim, &mut r, 0.05, 0.3, 0.0, 0.0);
    let free = run(&sim, 1);
    let n = sim.arm.n();
    let excursion = |j: usize| {
        free.rows
            .iter()
            .map(|row| (row.q[j] - sim.q0[j]).abs())
            .fold(0.0, f64::max)
    };
    let j = (0..n)
        .max_by(|a, b| excursion(*a).total_cmp(&excursion(*b)))
        .unwrap();
    let half = 0.5 * excursion(j);
    assert!(half > 1e-4, "the push moves joint {j} by only {half} rad");
    let mut narrow = sim.clone();
    narrow.arm.chain.joints[j].limits = Some(Limits {
        lower: sim.q0[j] - half,
        upper: sim.q0[j] + half,
        velocity: 1.0,
        effort: 1.0,
    });
    narrow.model.chain = narrow.arm.chain.clone();
    for (label, s) in [("narrow", &narrow), ("urdf", &sim)] {
        let (states, _) = gpu_runs(std::slice::from_ref(s), 50);
        let res = run(s, 1);
        let want = f64_limit_flag(&s.arm.chain, &res);
        let got = kernel_flag(&states[0]);
        match label {
            "narrow" => assert!(want.is_some_and(|(_, k)| k == j), "{label}: {want:?}"),
            _ => assert_eq!(want, None, "{label}"),
        }
        eprintln!("{label}: joint {j}, ±{half:.2e} rad: kernel {got:?}, f64 {want:?}");
        assert_eq!(
            got, want,
            "{label}: kernel (step, joint) vs the definition on the f64 run"
        );
        assert_eq!(
            states[0].step as usize, s.steps,
            "{label}: a flagged rollout runs on"
        );
        assert_eq!(states[0].diverged, 0);
    }
}

/// A rollout whose step is far too long for its gains (dt = 60 ms with K_p = 1000) diverges on both paths with
/// the same reason, within two steps of each other.
fn diverging_rollouts_report_the_f64_reason() {
    let mut cfg = SimConfig::panda_hold();
    cfg.dt = 0.06;
    cfg.duration = 4.0;
    cfg.controller.hess_step = HESS_STEP_F32 as f64;
    let mut sim = Sim::new_spatial(&cfg).unwrap();
    sim.gains.clear();
    let res = run(&sim, 1);
    let d = res.diverged.as_ref().expect("the f64 run diverges");
    let (states, _) = gpu_runs(std::slice::from_ref(&sim), 1);
    let st = &states[0];
    let last = res.rows.last().unwrap();
    eprintln!(
        "f64: {:?} at {} (last logged speeds {:?}); kernel: code {} at {}",
        d.cause, d.step, last.qd, st.diverged, st.div_step
    );
    let got = chain_rollout::reason(st.diverged).expect("the kernel diverges");
    let kind = |d: &Divergence| std::mem::discriminant(d);
    assert_eq!(
        kind(&got),
        kind(&d.cause),
        "kernel {got:?} vs f64 {:?}",
        d.cause
    );
    assert!(
        (st.div_step as i64 - d.step as i64).abs() <= 2,
        "kernel step {} vs f64 {}",
        st.div_step,
        d.step
    );
}

/// The f32 gradient descent lowers S on the Panda: an optimised hold (k_g = −20 from t = 0, no force) ends with S
/// below its start and below its unoptimised twin's, as on the f64 path.
fn the_gradient_descent_lowers_s_on_the_panda() {
    let mut sim = panda_sim(1.0);
    sim.forces.clear();
    sim.controller.points = vec![WeightedPoint {
        at: ChainPoint {
            body: 3,
            offset: [0.0, 0.0, 0.0],
        },
        weight: 1.0,
    }];
    sim.gains = vec![(0, -20.0)];
    let mut plain = sim.clone();
    plain.gains = vec![(0, 0.0)];
    let (states, _) = gpu_runs(&[sim.clone(), plain.clone()], 100);
    let (opt, twin) = (&states[0], &states[1]);
    let (start, end, twin_end) = (opt.s_at[1], opt.s_at[3], twin.s_at[3]);
    eprintln!("S: start {start:.5}, optimised end {end:.5}, unoptimised end {twin_end:.5}");
    assert!(end < 0.99 * start, "S {start} → {end}");
    assert!(
        end < 0.99 * twin_end,
        "S {end} vs the unoptimised {twin_end}"
    );
    let f = run(&sim, 100);
    let fe = f.sample("end").unwrap().s;
    assert!(fe < start as f64, "the f64 path descends too: {fe}");
    close("optimised final S", end as f64, fe);
}

/// `forcesweep validate`'s spatial rollout check (studies of the Panda and of a random chain written as URDF,
/// through the Monte Carlo machinery: its draws, batches and rows) passes: the statistics within the tolerance
/// on at least half the rollouts, no diverged or joint-limit flag that differs.
fn the_spatial_rollout_validation_passes() {
    let rep = forcesweep::validate::rollouts::spatial_rollouts(gpu(), 3, 6, 1).unwrap();
    let text = forcesweep::validate::report::rollouts_text(&rep);
    assert!(rep.pass, "{text}");
    assert_eq!(rep.rollouts, 2 * 6 * 3 * 2, "{text}");
    assert!(
        rep.compared * 2 >= rep.rollouts
            && rep.limit_mismatches == 0
            && rep.diverged_mismatches == 0
    );
}

/// Whether `dir` holds a `.urdf` file at any depth.
fn holds_urdf(dir: &std::path::Path) -> bool {
    std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .any(|e| {
            let p = e.path();
            p.extension().is_some_and(|x| x == "urdf") || (p.is_dir() && holds_urdf(&p))
        })
}

/// SIGINT during `validate --spatial-rollouts` removes the random chains' URDF files with the rest of the run's
/// unfinished outputs and exits 130: the run's TMPDIR is empty afterwards.
fn an_interrupted_spatial_validation_leaves_no_chain_files() {
    use std::time::{Duration, Instant};
    let root = tempfile::tempdir().unwrap();
    let tmp = root.path().join("tmp");
    std::fs::create_dir(&tmp).unwrap();
    let args = [
        "validate",
        "--arms",
        "0",
        "--rollouts",
        "0",
        "--spatial-configs",
        "0",
        "--spatial-rollouts",
        "64",
        "--spatial-chains",
        "3",
    ];
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_forcesweep"))
        .args(args)
        .env("TMPDIR", &tmp)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while !holds_urdf(&tmp) {
        assert!(
            child.try_wait().unwrap().is_none() && t0.elapsed() < Duration::from_secs(60),
            "no chain written to {} while validate ran",
            tmp.display()
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    std::thread::sleep(Duration::from_millis(300));
    assert!(
        child.try_wait().unwrap().is_none(),
        "validate ended before the signal"
    );
    // SAFETY: sending a signal to our own child process.
    unsafe {
        libc::kill(child.id() as libc::pid_t, libc::SIGINT);
    }
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130), "{status:?}");
    let left: Vec<_> = std::fs::read_dir(&tmp)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .collect();
    assert!(
        left.is_empty(),
        "left in TMPDIR after the interrupt: {left:?}"
    );
}

crate::common::tests!(
    cpu: [
    ],
    gpu: [
        an_interrupted_spatial_validation_leaves_no_chain_files,
        the_spatial_rollout_validation_passes,
        first_step_stages_match_the_f64_controller,
        disturbed_hold_rollouts_match_the_f64_path,
        the_joint_limit_flag_matches_the_definition,
        diverging_rollouts_report_the_f64_reason,
        the_gradient_descent_lowers_s_on_the_panda,
    ],
);
