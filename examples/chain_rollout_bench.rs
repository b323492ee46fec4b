//! Throughput of the spatial rollout kernel on the Panda (crate::gpu::chain_rollout): R rollouts of the hold task
//! at dt = 1 ms with a 30 N push (random direction, random link and point, 0.1–0.5 s on), paired (k_g = 0 and
//! k_g = −10 from 0.1 s, each side its own pipeline), or all unoptimised, or all optimised. Prints rollout-steps/s
//! of each repetition and their median (pipelines compiled before the timing).
//!
//!     cargo run --release --example chain_rollout_bench -- [ROLLOUTS] [DURATION_S] [paired|plain|optimised] [REPS]

use bytemuck::Zeroable;
use forcesweep::gpu::chain_rollout::{
    flags, params, ChainGroup, ChainRolloutKernel, GpuChainRolloutIn, Spec, NO_TRAJ_SLOT,
};
use forcesweep::sim::{step_at, Sim, SimConfig};
use rand::{Rng, SeedableRng};

fn main() -> anyhow::Result<()> {
    std::env::set_var("NODEVICE_SELECT", "1");
    let args: Vec<String> = std::env::args().collect();
    let rollouts: usize = args.get(1).map_or(Ok(4096), |a| a.parse())?;
    let duration: f64 = args.get(2).map_or(Ok(1.0), |a| a.parse())?;
    let mode = args.get(3).map_or("paired", |a| a.as_str()).to_string();
    let reps: usize = args.get(4).map_or(Ok(3), |a| a.parse())?;
    let gpu = forcesweep::gpu::Gpu::require(&Default::default())?;
    let mut cfg = SimConfig::panda_hold();
    cfg.duration = duration;
    cfg.forces.clear(); // the pushes are per rollout
    let sim = Sim::new_spatial(&cfg)?;
    let n = sim.arm.n();
    let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let inputs: Vec<GpuChainRolloutIn> = (0..rollouts)
        .map(|i| {
            let mut g = GpuChainRolloutIn::zeroed();
            for k in 0..n {
                g.q0[k] = sim.q0[k] as f32;
            }
            let d: [f32; 3] = std::array::from_fn(|_| r.gen_range(-1.0f32..1.0));
            let norm = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            g.force = [
                30.0 * d[0] / norm,
                30.0 * d[1] / norm,
                30.0 * d[2] / norm,
                0.0,
            ];
            g.body = r.gen_range(1..n) as u32;
            g.offset = [r.gen_range(-0.05..0.05), 0.0, r.gen_range(-0.05..0.05), 0.0];
            let on = r.gen_range(0.05..0.15);
            g.on = step_at(on, sim.dt) as u32;
            g.off = step_at(on + r.gen_range(0.1..0.5), sim.dt) as u32;
            let optimised = match mode.as_str() {
                "plain" => false,
                "optimised" => true,
                _ => i % 2 == 1,
            };
            g.kg = if optimised { -10.0 } else { 0.0 };
            g.kg_on = step_at(0.1, sim.dt) as u32;
            g.traj_slot = NO_TRAJ_SLOT;
            g
        })
        .collect();
    // sorted by side, one group per side (as a study groups them)
    let mut inputs = inputs;
    inputs.sort_by_key(|g| g.kg != 0.0);
    let split = inputs
        .iter()
        .position(|g| g.kg != 0.0)
        .unwrap_or(inputs.len());
    let mut sim_opt = sim.clone();
    sim_opt.controller.points = vec![forcesweep::cpu::control::WeightedPoint {
        at: forcesweep::model::ChainPoint {
            body: 3,
            offset: [0.0; 3],
        },
        weight: 1.0,
    }];
    let p = params(&sim_opt, rollouts, 1, 0)?;
    let f = flags(&sim.controller);
    let groups = vec![
        ChainGroup {
            spec: Spec::new(f, false, 1),
            range: 0..split,
            params: p,
        },
        ChainGroup {
            spec: Spec::new(f, true, 1),
            range: split..rollouts,
            params: p,
        },
    ];
    let kernel = ChainRolloutKernel::new(&gpu, &sim.arm.chain)?;
    let bar = indicatif::ProgressBar::hidden();
    // compile the pipelines on a short run
    let mut short = groups.clone();
    for g in &mut short {
        g.params.total_steps = 1;
    }
    kernel.run(&inputs, &short, 0, &bar)?;
    let steps = (sim.steps + 1) as f64 * rollouts as f64;
    let mut rates = Vec::new();
    for _ in 0..reps {
        let t = std::time::Instant::now();
        let (states, _) = kernel.run(&inputs, &groups, 0, &bar)?;
        let s = t.elapsed().as_secs_f64();
        let diverged = states.iter().filter(|s| s.diverged != 0).count();
        println!("{mode}: {rollouts} rollouts × {} steps in {s:.2} s: {:.0} rollout-steps/s ({diverged} diverged)", sim.steps, steps / s);
        rates.push(steps / s);
    }
    rates.sort_by(f64::total_cmp);
    println!(
        "{mode}: median {:.0} rollout-steps/s on {}",
        rates[rates.len() / 2],
        gpu.describe()
    );
    Ok(())
}
