// The skeleton both rollout kernels share (shaders/rollout.wgsl for planar arms, shaders/chain_rollout.wgsl for
// chains), appended after the kernel by its host; src/gpu/rounds.rs is the host loop both share. Written once here:
// the fixed-point scale of q, the finiteness test, the rollout's id, the records of an evaluated step, and the step
// loop with its order of events — evaluate the controller at the step's start (its divergence ends the run at this
// step), record, stop at the last step, advance by one RK4 step under the held torque (its divergence ends the run
// at the next step). Each family supplies, under these names:
//   alias State, alias In          its RolloutState and RolloutIn (q_fix, qd, step, diverged, div_step, max_step,
//                                  max_e, sum_e2, done, e_at, s_at; on, off, kg, kg_on, q0, traj_slot)
//   struct Control                 its controller's output (ok, e_norm, s, and what `advance` needs)
//   struct Here                    the configuration of a step's start, with `q: array<f32, N>`
//   fn begin_rollout(st)           at the first step (before any is evaluated)
//   fn here_at(qf) -> Here         the step's start from the fixed-point q
//   fn check_here(st, here, step)  before the controller (the chain's joint-limit flag)
//   fn control_at(here, qd, step, kg, want_s) -> Control
//   fn advance(here, qf, qd, inp, step, ctl) -> Advance

// fixed-point scale of the stored joint coordinates: 2²⁸ per radian (metre); q is accumulated exactly in it: in
// f32 a step's increment dt·q̇ falls below the rounding of q near rest, and the arm would stall ~1e-5 m from its
// target
const Q_SCALE: f32 = 268435456.0;
const Q_TURN: i32 = 1686629713; // round(2π · 2²⁸)

// The outcome of one RK4 step: the new fixed-point q, q̇, and why the state ends the run (0: it does not; else the
// DIV_* code, in the f64 path's order: not finite, then too fast, then the family's own).
struct Advance {
    qf: array<i32, N>,
    qd: array<f32, N>,
    code: u32,
}

fn finite(v: f32) -> bool {
    let b = bitcast<u32>(v);
    return (b & 0x7f800000u) != 0x7f800000u;
}

// The rollout's id of this invocation, or P.rollouts beyond the dispatch.
fn rollout_id(gid: vec3<u32>, nwg: vec3<u32>) -> u32 {
    let id = P.first + gid.x + gid.y * nwg.x * WG;
    return min(id, P.rollouts);
}

fn to_q(qf: array<i32, N>) -> array<f32, N> {
    var q: array<f32, N>;
    for (var k = 0u; k < N; k++) {
        q[k] = f32(qf[k]) / Q_SCALE;
    }
    return q;
}

// The records of an evaluated step: ‖e‖'s running max and sum of squares, ‖e‖ and s at the switch times and at
// the end, and the saved trajectory's row (t, ‖e‖, s, q).
fn record(st: ptr<function, State>, inp: In, step: u32, q: array<f32, N>, ctl: Control, saved: bool) {
    if (ctl.e_norm > (*st).max_e) {
        (*st).max_e = ctl.e_norm;
        (*st).max_step = step;
    }
    (*st).sum_e2 += ctl.e_norm * ctl.e_norm;
    if (step == inp.on) {
        (*st).e_at.x = ctl.e_norm;
        (*st).s_at.x = ctl.s;
    }
    if (step == inp.kg_on) {
        (*st).e_at.y = ctl.e_norm;
        (*st).s_at.y = ctl.s;
    }
    if (step == inp.off) {
        (*st).e_at.z = ctl.e_norm;
        (*st).s_at.z = ctl.s;
    }
    if (step == P.total_steps) {
        (*st).e_at.w = ctl.e_norm;
        (*st).s_at.w = ctl.s;
    }
    if (saved) {
        let base = (inp.traj_slot * P.traj_len + step / P.traj_every) * (3u + N);
        traj[base] = f32(step) * P.dt;
        traj[base + 1u] = ctl.e_norm;
        traj[base + 2u] = ctl.s;
        for (var k = 0u; k < N; k++) {
            traj[base + 3u + k] = q[k];
        }
    }
}

// Ends the run in `st` with a divergence code at a step.
fn diverge(st: ptr<function, State>, code: u32, step: u32) {
    (*st).diverged = code;
    (*st).div_step = step;
    (*st).done = 1u;
}

@compute @workgroup_size(WG)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let id = rollout_id(gid, nwg);
    if (id >= P.rollouts) {
        return;
    }
    let inp = inputs[id];
    var st = states[id];
    if (st.done != 0u) {
        return;
    }
    var qf: array<i32, N>;
    var qd: array<f32, N>;
    if (st.step == 0u) {
        // the host zeroes the states before the first dispatch
        begin_rollout(&st);
        for (var k = 0u; k < N; k++) {
            qf[k] = i32(round(inp.q0[k] * Q_SCALE));
        }
    } else {
        for (var k = 0u; k < N; k++) {
            qf[k] = st.q_fix[k];
            qd[k] = st.qd[k];
        }
    }
    let end = min(P.step_begin + P.step_count, P.total_steps);
    var step = st.step;
    loop {
        // every step is evaluated once: a dispatch stops before `end` unless `end` is the last step
        if (step > end || (step == end && end != P.total_steps)) {
            break;
        }
        let here = here_at(qf);
        check_here(&st, here, step);
        let kg = select(0.0, inp.kg, step >= inp.kg_on);
        let saved = inp.traj_slot != NO_TRAJ_SLOT && step % P.traj_every == 0u;
        let want_s = saved || step == inp.on || step == inp.kg_on || step == inp.off || step == P.total_steps;
        let ctl = control_at(here, qd, step, kg, want_s);
        if (ctl.ok != 0u) {
            diverge(&st, ctl.ok, step);
            break;
        }
        record(&st, inp, step, here.q, ctl, saved);
        if (step == P.total_steps) {
            st.done = 1u;
            break;
        }
        let adv = advance(here, qf, qd, inp, step, ctl);
        qf = adv.qf;
        qd = adv.qd;
        if (adv.code != 0u) {
            diverge(&st, adv.code, step + 1u);
            break;
        }
        step += 1u;
    }
    st.step = step;
    for (var k = 0u; k < N; k++) {
        st.q_fix[k] = qf[k];
        st.qd[k] = qd[k];
    }
    states[id] = st;
}
