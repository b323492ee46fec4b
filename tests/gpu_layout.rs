//! The `#[repr(C)]` mirrors in src/gpu/sweep.rs against the WGSL structs of shaders/sweep.wgsl, as naga lays
//! them out: every member's offset, every struct's size and alignment, and the strides of the arrays.

use std::mem::{align_of, offset_of, size_of};

use forcesweep::gpu::sweep::{GpuAxis, GpuLink, GpuPoint, GpuSweepParams, MAX_AXES, MAX_LINKS};

fn wgsl_struct(
    module: &naga::Module,
    layouter: &naga::proc::Layouter,
    name: &str,
) -> (Vec<(String, u32)>, u32, u32) {
    for (h, ty) in module.types.iter() {
        if ty.name.as_deref() == Some(name) {
            if let naga::TypeInner::Struct { members, span } = &ty.inner {
                let m = members
                    .iter()
                    .map(|m| (m.name.clone().unwrap(), m.offset))
                    .collect();
                return (m, *span, layouter[h].alignment.round_up(1));
            }
        }
    }
    panic!("struct {name} not found in shaders/sweep.wgsl");
}

fn check(
    module: &naga::Module,
    layouter: &naga::proc::Layouter,
    name: &str,
    size: usize,
    align: usize,
    rust: &[(&str, usize)],
) {
    let (members, span, alignment) = wgsl_struct(module, layouter, name);
    assert_eq!(
        span as usize, size,
        "{name}: WGSL size {span} vs Rust {size}"
    );
    assert!(
        align <= alignment as usize,
        "{name}: Rust alignment {align} exceeds WGSL {alignment}"
    );
    assert_eq!(
        size % alignment as usize,
        0,
        "{name}: size not a multiple of the WGSL alignment"
    );
    assert_eq!(
        members.len(),
        rust.len(),
        "{name}: member count WGSL {members:?} vs Rust {rust:?}"
    );
    for ((wname, woff), (rname, roff)) in members.iter().zip(rust) {
        assert_eq!(wname, rname, "{name}: member order");
        assert_eq!(
            *woff as usize, *roff,
            "{name}.{wname}: WGSL offset {woff} vs Rust {roff}"
        );
    }
}

#[test]
fn rust_mirrors_match_naga_layout() {
    let module = naga::front::wgsl::parse_str(&forcesweep::gpu::sweep::specialise(4))
        .expect("shaders/sweep.wgsl parses");
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).expect("layout");
    macro_rules! members {
        ($t:ty: $($f:ident),*) => { &[$((stringify!($f), offset_of!($t, $f))),*] };
    }
    check(
        &module,
        &layouter,
        "Axis",
        size_of::<GpuAxis>(),
        align_of::<GpuAxis>(),
        members!(GpuAxis: lo, step, hi, count, start, _pad0, _pad1, _pad2),
    );
    check(
        &module,
        &layouter,
        "Link",
        size_of::<GpuLink>(),
        align_of::<GpuLink>(),
        members!(GpuLink: length, mass, com, inertia),
    );
    check(
        &module,
        &layouter,
        "Point",
        size_of::<GpuPoint>(),
        align_of::<GpuPoint>(),
        members!(GpuPoint: link, dist, _pad0, _pad1),
    );
    check(
        &module,
        &layouter,
        "Params",
        size_of::<GpuSweepParams>(),
        align_of::<GpuSweepParams>(),
        members!(GpuSweepParams: chunk_cells, n_points, payload, nan_bits, inf_bits, write_aux, tip_target,
            force_dir, _pad1, _pad2, axes, links),
    );
    // uniform-buffer rules: array elements on 16-byte strides
    assert_eq!(size_of::<GpuAxis>() % 16, 0);
    assert_eq!(size_of::<GpuLink>() % 16, 0);
    assert_eq!(offset_of!(GpuSweepParams, axes) % 16, 0);
    assert_eq!(
        offset_of!(GpuSweepParams, links) - offset_of!(GpuSweepParams, axes),
        MAX_AXES * size_of::<GpuAxis>()
    );
    assert_eq!(
        size_of::<GpuSweepParams>() - offset_of!(GpuSweepParams, links),
        MAX_LINKS * size_of::<GpuLink>()
    );
}

#[test]
fn rollout_and_heatmap_mirrors_match_naga_layout() {
    use forcesweep::gpu::heatmap::GpuHeatParams;
    use forcesweep::gpu::rollout::{GpuRolloutIn, GpuRolloutParams, GpuRolloutState};
    macro_rules! members {
        ($t:ty: $($f:ident),*) => { &[$((stringify!($f), offset_of!($t, $f))),*] };
    }
    let module = naga::front::wgsl::parse_str(&forcesweep::gpu::rollout::specialise(4))
        .expect("rollout.wgsl parses");
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).expect("layout");
    check(
        &module,
        &layouter,
        "Params",
        size_of::<GpuRolloutParams>(),
        align_of::<GpuRolloutParams>(),
        members!(GpuRolloutParams: rollouts, step_begin, step_count, total_steps, dt, hess_h, gravity, payload,
            n_points, traj_kind, traj_every, traj_len, speed_limit, _pad0, _pad1, _pad2, kp, traj, kn, kk, friction, links, points),
    );
    check(
        &module,
        &layouter,
        "RolloutIn",
        size_of::<GpuRolloutIn>(),
        align_of::<GpuRolloutIn>(),
        members!(GpuRolloutIn: q0, fx, fy, link, dist, on, off, kg, kg_on, flags, traj_slot, _pad0, _pad1),
    );
    check(
        &module,
        &layouter,
        "RolloutState",
        size_of::<GpuRolloutState>(),
        align_of::<GpuRolloutState>(),
        members!(GpuRolloutState: q_fix, qd, step, diverged, div_step, max_step, max_e, sum_e2, _pad0, done, e_at, s_at),
    );
    let module = naga::front::wgsl::parse_str(forcesweep::gpu::heatmap::SHADER)
        .expect("heatmap.wgsl parses");
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).expect("layout");
    check(
        &module,
        &layouter,
        "HeatParams",
        size_of::<GpuHeatParams>(),
        align_of::<GpuHeatParams>(),
        members!(GpuHeatParams: ni, nj, width, height, vmin, vmax, log_scale, n_levels, levels, mask_light, mask_dark,
            contour, top),
    );
    for n in 3..=16 {
        let src = forcesweep::gpu::rollout::specialise(n);
        let module =
            naga::front::wgsl::parse_str(&src).unwrap_or_else(|e| panic!("rollout n = {n}: {e}"));
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::empty(),
        )
        .validate(&module)
        .unwrap_or_else(|e| panic!("rollout n = {n}: {e:?}"));
    }
}

#[test]
fn every_specialisation_validates() {
    for n in 3..=MAX_LINKS {
        let src = forcesweep::gpu::sweep::specialise(n);
        assert!(src.contains(&format!("const N: u32 = {n}u;")));
        let module = naga::front::wgsl::parse_str(&src).unwrap_or_else(|e| panic!("n = {n}: {e}"));
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::empty(),
        )
        .validate(&module)
        .unwrap_or_else(|e| panic!("n = {n}: {e:?}"));
    }
}
