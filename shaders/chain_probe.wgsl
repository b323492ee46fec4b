// The chain rollout kernel's test entry point, appended to shaders/chain_rollout.wgsl only in builds with the
// `test-kernels` feature (the tests enable it): src/gpu/chain_probe.rs is its host.

// The stages of one controller evaluation, for tests/gpu_kernels/gpu_chain_rollouts_match_the_f64_path.rs: at q = q0 (as f32,
// not fixed point), q̇ = states[id].qd, t = 0 and k_g = inputs[id].kg, writes PROBE_FLOATS floats per rollout into
// `traj`: τ (N), ∇S at q (N, unweighted by K), q̈ of the first RK4 stage under τ + J_Fᵀ F₀ (N, the force acting
// where on = 0), then ‖e‖, S, the divergence code and 0.
@compute @workgroup_size(WG)
fn probe(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let id = rollout_id(gid, nwg);
    if (id >= P.rollouts) {
        return;
    }
    let inp = inputs[id];
    var q: array<f32, N>;
    var qd: array<f32, N>;
    for (var k = 0u; k < N; k++) {
        q[k] = inp.q0[k];
        qd[k] = states[id].qd[k];
    }
    let ctl = control(q, qd, reference3(0.0), inp.kg, true);
    let base = id * PROBE_FLOATS;
    var qdd: array<f32, N>;
    if (ctl.ok == 0u) {
        qdd = accel_here(ctl.hg, qd, held_torque(inp, 0u, ctl.tau));
    }
    chain_frames(q);
    _ = chain_inertia();
    let jt = tip_columns();
    let g = gradient_t(jt, forward3(jt.lin));
    for (var k = 0u; k < N; k++) {
        traj[base + k] = ctl.tau[k];
        traj[base + N + k] = g[k];
        traj[base + 2u * N + k] = qdd[k];
    }
    traj[base + 3u * N] = ctl.e_norm;
    traj[base + 3u * N + 1u] = ctl.s;
    traj[base + 3u * N + 2u] = f32(ctl.ok);
    traj[base + 3u * N + 3u] = 0.0;
}
