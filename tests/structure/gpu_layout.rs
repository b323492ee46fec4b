//! The `#[repr(C)]` mirrors in src/gpu/*.rs against the WGSL structs of shaders/*.wgsl, as naga lays them out:
//! every member's offset, every struct's size and alignment, and the strides of the arrays; and the constants
//! that the host writes into the kernels (crate::gpu::kernel_source) as naga reads them.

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
    panic!("struct {name} not found in the module");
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

fn rust_mirrors_match_naga_layout() {
    let module = naga::front::wgsl::parse_str(&forcesweep::gpu::sweep::specialise(4, 1))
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
        members!(GpuAxis: lo, step, hi, count, start, div_magic, div_sh1, div_sh2),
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
            force_dir, compact_out, _pad2, axes, links),
    );
    use forcesweep::gpu::reduce::GpuRedParams;
    check(
        &module,
        &layouter,
        "Red",
        size_of::<GpuRedParams>(),
        align_of::<GpuRedParams>(),
        members!(GpuRedParams: cells, points, blocks, inf_bits, compacted, _pad0, _pad1, _pad2),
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
            n_points, traj_kind, traj_every, traj_len, speed_limit, first, _pad1, _pad2, kp, traj, kn, kk, friction, links, points),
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

fn every_specialisation_validates() {
    for n in 3..=MAX_LINKS {
        let src = forcesweep::gpu::sweep::specialise(n, 1 + n % 3);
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

fn stage_mirrors_match_naga_layout() {
    use forcesweep::gpu::stages::{GpuStageIn, GpuStageOut, GpuStageParams};
    macro_rules! members {
        ($t:ty: $($f:ident),*) => { &[$((stringify!($f), offset_of!($t, $f))),*] };
    }
    let module = naga::front::wgsl::parse_str(&forcesweep::gpu::stages::specialise(4))
        .expect("stages.wgsl parses");
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).expect("layout");
    check(
        &module,
        &layouter,
        "StageParams",
        size_of::<GpuStageParams>(),
        align_of::<GpuStageParams>(),
        members!(GpuStageParams: stage, cases, _pad0, _pad1),
    );
    check(
        &module,
        &layouter,
        "StageIn",
        size_of::<GpuStageIn>(),
        align_of::<GpuStageIn>(),
        members!(GpuStageIn: links, q, qd, v, friction, traj, m, payload, gravity, point_link, point_dist, t,
            traj_kind, _pad0, _pad1),
    );
    check(
        &module,
        &layouter,
        "StageOut",
        size_of::<GpuStageOut>(),
        align_of::<GpuStageOut>(),
        members!(GpuStageOut: small, p, j, x, h, l, vec, hv, ok, _pad0),
    );
    for n in 1..=MAX_LINKS {
        let src = forcesweep::gpu::stages::specialise(n);
        let module =
            naga::front::wgsl::parse_str(&src).unwrap_or_else(|e| panic!("stages n = {n}: {e}"));
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::empty(),
        )
        .validate(&module)
        .unwrap_or_else(|e| panic!("stages n = {n}: {e:?}"));
    }
}

fn chain_stage_mirrors_match_naga_layout() {
    use forcesweep::gpu::chain_stages::{
        specialise, GpuChainStageIn, GpuChainStageOut, GpuChainStageParams,
    };
    macro_rules! members {
        ($t:ty: $($f:ident),*) => { &[$((stringify!($f), offset_of!($t, $f))),*] };
    }
    let module = naga::front::wgsl::parse_str(&specialise(7, 3)).expect("chain_stages.wgsl parses");
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).expect("layout");
    check(
        &module,
        &layouter,
        "ChainStageParams",
        size_of::<GpuChainStageParams>(),
        align_of::<GpuChainStageParams>(),
        members!(GpuChainStageParams: cases, _pad0, _pad1, _pad2),
    );
    check(
        &module,
        &layouter,
        "ChainStageIn",
        size_of::<GpuChainStageIn>(),
        align_of::<GpuChainStageIn>(),
        members!(GpuChainStageIn: q, qd, v, m, offset, dir, body, _pad0, _pad1, _pad2),
    );
    check(
        &module,
        &layouter,
        "ChainStageOut",
        size_of::<GpuChainStageOut>(),
        align_of::<GpuChainStageOut>(),
        members!(GpuChainStageOut: pos, jt_lin, jt_ang, jf_lin, tip_rot, tip, point, measures, small, h, hinv_v,
            rnea_g, rnea_h, tip_acc, qdd),
    );
    // the spatial prelude validates for every chain size and both tasks
    for n in 1..=MAX_LINKS {
        for m in [3, 6] {
            let module = naga::front::wgsl::parse_str(&specialise(n, m))
                .unwrap_or_else(|e| panic!("chain_stages n = {n}, m = {m}: {e}"));
            naga::valid::Validator::new(
                naga::valid::ValidationFlags::all(),
                naga::valid::Capabilities::empty(),
            )
            .validate(&module)
            .unwrap_or_else(|e| panic!("chain_stages n = {n}, m = {m}: {e:?}"));
        }
    }
}

fn manifold_mirrors_match_naga_layout() {
    use forcesweep::gpu::manifold::{
        specialise, GpuManifoldJoint, GpuManifoldParams, GpuManifoldPoint,
    };
    macro_rules! members {
        ($t:ty: $($f:ident),*) => { &[$((stringify!($f), offset_of!($t, $f))),*] };
    }
    let module =
        naga::front::wgsl::parse_str(&specialise(7, 3, 256, true)).expect("manifold.wgsl parses");
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).expect("layout");
    check(
        &module,
        &layouter,
        "ManifoldParams",
        size_of::<GpuManifoldParams>(),
        align_of::<GpuManifoldParams>(),
        members!(GpuManifoldParams: start, count, seeds, points, iterations, reduce, _pad1, _pad2, newton, goal,
            goal_rot, dir),
    );
    check(
        &module,
        &layouter,
        "ManifoldJoint",
        size_of::<GpuManifoldJoint>(),
        align_of::<GpuManifoldJoint>(),
        members!(GpuManifoldJoint: free, count, offset, column),
    );
    check(
        &module,
        &layouter,
        "ManifoldPoint",
        size_of::<GpuManifoldPoint>(),
        align_of::<GpuManifoldPoint>(),
        members!(GpuManifoldPoint: offset, body),
    );
    for n in 1..=MAX_LINKS {
        for m in [3, 6] {
            let (lanes, newton) = if n % 2 == 0 { (256, true) } else { (16, false) };
            let module = naga::front::wgsl::parse_str(&specialise(n, m, lanes, newton))
                .unwrap_or_else(|e| panic!("manifold n = {n}, m = {m}: {e}"));
            naga::valid::Validator::new(
                naga::valid::ValidationFlags::all(),
                naga::valid::Capabilities::empty(),
            )
            .validate(&module)
            .unwrap_or_else(|e| panic!("manifold n = {n}, m = {m}: {e:?}"));
        }
    }
}

/// The value of the module-scope constant `name`, as naga evaluates it.
fn wgsl_u32(module: &naga::Module, name: &str) -> Option<u32> {
    let (_, c) = module
        .constants
        .iter()
        .find(|(_, c)| c.name.as_deref() == Some(name))?;
    match module.global_expressions[c.init] {
        naga::Expression::Literal(naga::Literal::U32(v)) => Some(v),
        ref other => panic!("const {name} is {other:?}, not a u32 literal"),
    }
}

/// Every constant the host shares with a kernel is written into the WGSL from Rust (kernel_source), never in a
/// .wgsl file: naga sees the Rust values, every compute entry point's workgroup is gpu::WORKGROUP, and a
/// `.wgsl` file that declared one of these names itself, or wrote the workgroup size as a number, fails here.
fn shared_constants_come_from_rust() {
    use forcesweep::gpu::{self, rollout, stages, sweep};
    let kernels: [(&str, &str, String, Vec<gpu::WgslConst>); 3] = [
        (
            "sweep",
            sweep::SHADER,
            sweep::specialise(5, 2),
            sweep::wgsl_constants(2),
        ),
        (
            "rollout",
            rollout::SHADER,
            rollout::specialise(5),
            rollout::WGSL_CONSTANTS.to_vec(),
        ),
        (
            "stages",
            stages::SHADER,
            stages::specialise(5),
            stages::wgsl_constants(),
        ),
    ];
    for (name, file, src, own) in &kernels {
        let module = naga::front::wgsl::parse_str(src).unwrap_or_else(|e| panic!("{name}: {e}"));
        // the planar sweep has a workgroup size of its own (gpu::SWEEP_WORKGROUP)
        let wg = if *name == "sweep" {
            gpu::SWEEP_WORKGROUP
        } else {
            gpu::WORKGROUP
        };
        let measures = forcesweep::spec::MEASURES.len() as u32;
        let shared = [
            ("N", 5),
            ("WG", wg),
            ("MAX_LINKS", gpu::MAX_LINKS as u32),
            ("N_MEASURES", measures),
        ];
        for (c, v) in shared.iter().chain(own) {
            assert_eq!(wgsl_u32(&module, c), Some(*v), "{name}: const {c}");
            for text in [
                *file,
                gpu::ARM_PRELUDE,
                gpu::reduce::SHADER,
                gpu::compact::SHADER,
                gpu::udiv::SHADER,
                gpu::rounds::SHADER,
            ] {
                assert!(
                    !text.contains(&format!("const {c}:"))
                        && !text.contains(&format!("const {c} ")),
                    "{name}: const {c} is declared in WGSL; it comes from Rust (kernel_source)"
                );
            }
        }
        let mut computes = 0;
        for ep in &module.entry_points {
            if ep.stage == naga::ShaderStage::Compute {
                computes += 1;
                assert_eq!(
                    ep.workgroup_size,
                    [wg, 1, 1],
                    "{name}: @workgroup_size of {}",
                    ep.name
                );
            }
        }
        assert!(computes > 0, "{name}: no compute entry point");
        for text in [*file, gpu::reduce::SHADER, gpu::compact::SHADER] {
            for (at, _) in text.match_indices("@workgroup_size(") {
                assert!(
                    text[at..].starts_with("@workgroup_size(WG)"),
                    "{name}: a workgroup size other than WG"
                );
            }
        }
    }
    // the divergence codes the rollout kernel writes are the ones the host describes
    let codes = [
        rollout::DIV_NONFINITE,
        rollout::DIV_SINGULAR,
        rollout::DIV_INERTIA,
        rollout::DIV_SPEED,
    ];
    for (i, &c) in codes.iter().enumerate() {
        assert!(c != 0, "0 means that the rollout did not diverge");
        assert!(!codes[..i].contains(&c), "divergence code {c} twice");
        assert!(
            rollout::reason(c).is_some(),
            "divergence code {c} has no description in rollout::reason"
        );
    }
    assert!(rollout::reason(0).is_none());
    // the heatmap (a render pipeline, not built by kernel_source): its contour levels are MAX_LEVELS floats
    let module = naga::front::wgsl::parse_str(forcesweep::gpu::heatmap::SHADER).unwrap();
    let levels = module
        .types
        .iter()
        .find_map(|(_, t)| match &t.inner {
            naga::TypeInner::Struct { members, .. } if t.name.as_deref() == Some("HeatParams") => {
                members.iter().find(|m| m.name.as_deref() == Some("levels"))
            }
            _ => None,
        })
        .expect("HeatParams.levels");
    match module.types[levels.ty].inner {
        naga::TypeInner::Array {
            size: naga::ArraySize::Constant(len),
            base,
            ..
        } => {
            assert!(matches!(
                module.types[base].inner,
                naga::TypeInner::Vector {
                    size: naga::VectorSize::Quad,
                    ..
                }
            ));
            assert_eq!(
                4 * len.get() as usize,
                forcesweep::render::heatmap::MAX_LEVELS,
                "HeatParams.levels holds MAX_LEVELS floats"
            );
        }
        ref other => panic!("HeatParams.levels is {other:?}"),
    }
}

fn capability_mirrors_match_naga_layout() {
    use forcesweep::gpu::capability::{specialise, GpuCapParams};
    macro_rules! members {
        ($t:ty: $($f:ident),*) => { &[$((stringify!($f), offset_of!($t, $f))),*] };
    }
    let module = naga::front::wgsl::parse_str(&specialise(7)).expect("capability.wgsl parses");
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).expect("layout");
    check(
        &module,
        &layouter,
        "CapParams",
        size_of::<GpuCapParams>(),
        align_of::<GpuCapParams>(),
        members!(GpuCapParams: start, count, voxels, body, nx, ny, nz, _pad0, origin, offset, lo, hi, mult),
    );
    // uniform-buffer rules: the per-joint arrays on 16-byte strides
    assert_eq!(offset_of!(GpuCapParams, lo) % 16, 0);
    // the kernel validates for every chain size, with the constant NONE the host writes
    for n in 1..=MAX_LINKS {
        let src = specialise(n);
        let module = naga::front::wgsl::parse_str(&src)
            .unwrap_or_else(|e| panic!("capability n = {n}: {e}"));
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::empty(),
        )
        .validate(&module)
        .unwrap_or_else(|e| panic!("capability n = {n}: {e:?}"));
        assert_eq!(wgsl_u32(&module, "NONE"), Some(u32::MAX));
        assert_eq!(wgsl_u32(&module, "N"), Some(n as u32));
    }
    assert!(!forcesweep::gpu::capability::SHADER.contains("const NONE"));
}

fn chain_rollout_mirrors_match_naga_layout() {
    use forcesweep::gpu::chain_rollout::{
        self, GpuChainRolloutIn, GpuChainRolloutParams, GpuChainRolloutState, Spec,
    };
    macro_rules! members {
        ($t:ty: $($f:ident),*) => { &[$((stringify!($f), offset_of!($t, $f))),*] };
    }
    let module = naga::front::wgsl::parse_str(&chain_rollout::specialise(7))
        .expect("chain_rollout.wgsl parses");
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).expect("layout");
    check(
        &module,
        &layouter,
        "Params",
        size_of::<GpuChainRolloutParams>(),
        align_of::<GpuChainRolloutParams>(),
        members!(GpuChainRolloutParams: rollouts, step_begin, step_count, total_steps, dt, hess_h, speed_limit,
            n_points, traj_kind, traj_every, traj_len, first, kp, kv, traj, kn, kk, points, point_body),
    );
    check(
        &module,
        &layouter,
        "ChainRolloutIn",
        size_of::<GpuChainRolloutIn>(),
        align_of::<GpuChainRolloutIn>(),
        members!(GpuChainRolloutIn: q0, force, offset, body, on, off, kg, kg_on, traj_slot, _pad0, _pad1),
    );
    check(
        &module,
        &layouter,
        "ChainRolloutState",
        size_of::<GpuChainRolloutState>(),
        align_of::<GpuChainRolloutState>(),
        members!(GpuChainRolloutState: q_fix, qd, step, diverged, div_step, max_step, max_e, sum_e2,
            limit_joint, limit_step, done, _pad0, _pad1, _pad2, e_at, s_at),
    );
    // the constants come from Rust, and every chain size and specialisation validates
    for (c, v) in chain_rollout::WGSL_CONSTANTS {
        assert_eq!(wgsl_u32(&module, c), Some(v), "chain_rollout: const {c}");
        assert!(
            !chain_rollout::SHADER.contains(&format!("const {c}:")),
            "chain_rollout: const {c} is declared in WGSL"
        );
    }
    let specs = [
        Spec::new(
            chain_rollout::FLAG_DYN | chain_rollout::FLAG_INERTIA,
            true,
            1,
        ),
        Spec::new(0, true, 2),
        Spec::new(
            chain_rollout::FLAG_PHI_DOT_ZERO | chain_rollout::FLAG_COMP_FRICTION,
            true,
            1,
        ),
        Spec::new(chain_rollout::FLAG_DYN, false, 1),
    ];
    for n in 3..=MAX_LINKS {
        for spec in specs {
            let src = chain_rollout::specialise_for(n, spec);
            let module = naga::front::wgsl::parse_str(&src)
                .unwrap_or_else(|e| panic!("chain_rollout n = {n}: {e}"));
            naga::valid::Validator::new(
                naga::valid::ValidationFlags::all(),
                naga::valid::Capabilities::empty(),
            )
            .validate(&module)
            .unwrap_or_else(|e| panic!("chain_rollout n = {n}, {spec:?}: {e:?}"));
        }
    }
    for c in [
        chain_rollout::DIV_NONFINITE,
        chain_rollout::DIV_SINGULAR,
        chain_rollout::DIV_INERTIA,
        chain_rollout::DIV_SPEED,
        chain_rollout::DIV_RANGE,
    ] {
        assert!(chain_rollout::reason(c).is_some(), "code {c}");
    }
    assert!(chain_rollout::reason(0).is_none());
}

/// One stem per kernel: every `shaders/X.wgsl` has its host `src/gpu/X.rs` and every host a shader, but for the
/// planar prelude `arm.wgsl` (hosted by `mod.rs`, which prepends it to every planar kernel).
fn every_kernel_has_one_stem_on_both_sides() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let stems = |dir: &str, ext: &str| -> std::collections::BTreeSet<String> {
        std::fs::read_dir(root.join(dir))
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|x| x == ext))
            .map(|p| p.file_stem().unwrap().to_string_lossy().into_owned())
            .collect()
    };
    let shaders = stems("shaders", "wgsl");
    let hosts = stems("src/gpu", "rs");
    assert!(shaders.len() >= 12, "the shaders: {shaders:?}");
    let unhosted: Vec<_> = shaders
        .iter()
        .filter(|s| *s != "arm" && !hosts.contains(*s))
        .collect();
    let unshaded: Vec<_> = hosts
        .iter()
        .filter(|h| *h != "mod" && !shaders.contains(*h))
        .collect();
    assert!(
        unhosted.is_empty(),
        "shaders without a host in src/gpu/: {unhosted:?}"
    );
    assert!(
        unshaded.is_empty(),
        "hosts in src/gpu/ without a shader: {unshaded:?}"
    );
}

/// The test-only kernels are left out of a build without the `test-kernels` feature: the production chain rollout
/// kernel has no `probe` entry point, and the test build (which has the feature) has it.
fn the_probe_entry_point_is_a_test_kernel() {
    let production = forcesweep::gpu::chain_rollout::SHADER;
    assert!(
        !production.contains("fn probe("),
        "chain_rollout.wgsl itself holds no probe"
    );
    let module =
        naga::front::wgsl::parse_str(&forcesweep::gpu::chain_rollout::specialise(7)).unwrap();
    assert!(
        module.entry_points.iter().any(|e| e.name == "probe"),
        "the test build's chain rollout kernel has the probe"
    );
}

crate::common::tests!(
    cpu: [
        rust_mirrors_match_naga_layout,
        rollout_and_heatmap_mirrors_match_naga_layout,
        every_specialisation_validates,
        stage_mirrors_match_naga_layout,
        chain_stage_mirrors_match_naga_layout,
        manifold_mirrors_match_naga_layout,
        shared_constants_come_from_rust,
        capability_mirrors_match_naga_layout,
        chain_rollout_mirrors_match_naga_layout,
        every_kernel_has_one_stem_on_both_sides,
        the_probe_entry_point_is_a_test_kernel,
    ],
    gpu: [
    ],
);
