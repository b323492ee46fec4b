//! The polished minima of a spatial sweep (`min` in `summary.json`, `src/cpu/polish.rs`) are the least values of
//! the measure on the self-motion manifold within the joint limits: no higher than the best of 100 independent
//! local searches (Nelder–Mead over all joints, each point projected onto the manifold, written here and sharing
//! nothing with the polish but the f64 measures), `eval`'s number at the configuration reported, on the task to
//! 10⁻¹⁰ and within the limits, with a small stationarity residual.

use forcesweep::cpu::manifold::{measures, project, residual, within_limits, REFINE_TOL};
use forcesweep::cpu::measures::evaluate_arm;
use forcesweep::spec::manifold::ManifoldSpec;
use forcesweep::sweep::manifold::config::ManifoldConfig;
use forcesweep::sweep::manifold::reference::Twin;
use forcesweep::sweep::manifold::summary::ManifoldSummary;
use rand::{Rng, SeedableRng};

/// s at the projection of `q` onto the manifold, +∞ where it does not project within the limits.
fn s_projected(spec: &ManifoldSpec, q: &[f64]) -> f64 {
    let Some(p) = project(&spec.arm, &spec.twin_target(), q) else {
        return f64::INFINITY;
    };
    if !within_limits(&spec.limits, &p) {
        return f64::INFINITY;
    }
    let dir = glam::DVec3::from_array(spec.force_dir);
    measures(&spec.arm, &p, &spec.points, dir).map_or(f64::INFINITY, |v| v[0][4])
}

/// Nelder–Mead (reflection 1, expansion 2, contraction ½, shrink ½) from `x0` with steps `step`, `evals`
/// evaluations of `f`: the least value seen.
fn nelder_mead(f: &dyn Fn(&[f64]) -> f64, x0: &[f64], step: f64, evals: usize) -> f64 {
    let n = x0.len();
    let mut simplex: Vec<(f64, Vec<f64>)> = (0..=n)
        .map(|i| {
            let mut x = x0.to_vec();
            if i > 0 {
                x[i - 1] += step;
            }
            (f(&x), x)
        })
        .collect();
    let mut used = n + 1;
    while used < evals {
        simplex.sort_by(|a, b| a.0.total_cmp(&b.0));
        let centroid: Vec<f64> = (0..n)
            .map(|k| simplex[..n].iter().map(|p| p.1[k]).sum::<f64>() / n as f64)
            .collect();
        let at = |t: f64| -> Vec<f64> {
            (0..n)
                .map(|k| centroid[k] + t * (simplex[n].1[k] - centroid[k]))
                .collect()
        };
        let xr = at(-1.0);
        let fr = f(&xr);
        used += 1;
        if fr < simplex[0].0 {
            let xe = at(-2.0);
            let fe = f(&xe);
            used += 1;
            simplex[n] = if fe < fr { (fe, xe) } else { (fr, xr) };
        } else if fr < simplex[n - 1].0 {
            simplex[n] = (fr, xr);
        } else {
            let xc = at(0.5);
            let fc = f(&xc);
            used += 1;
            if fc < simplex[n].0 {
                simplex[n] = (fc, xc);
            } else {
                let best = simplex[0].1.clone();
                for p in simplex.iter_mut().skip(1) {
                    p.1 = (0..n).map(|k| 0.5 * (best[k] + p.1[k])).collect();
                    p.0 = f(&p.1);
                    used += 1;
                }
            }
        }
    }
    simplex.iter().map(|p| p.0).fold(f64::INFINITY, f64::min)
}

/// The best of `runs` Nelder–Mead searches from random configurations within the limits.
fn independent_search(spec: &ManifoldSpec, runs: usize, seed: u64) -> f64 {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let f = |q: &[f64]| s_projected(spec, q);
    let mut best = f64::INFINITY;
    let mut started = 0;
    while started < runs {
        let q0: Vec<f64> = spec
            .limits
            .iter()
            .map(|l| rng.gen_range(l[0]..=l[1]))
            .collect();
        if !f(&q0).is_finite() {
            continue;
        }
        started += 1;
        best = best.min(nelder_mead(&f, &q0, 0.2, 1500));
    }
    best
}

/// The Panda holding `target` with a force at `at`, the default coverage (16⁴ cells, 8 seeds) on the f64 twin.
fn panda_sweep(target: [f64; 3], at: &str) -> (ManifoldSpec, ManifoldSummary) {
    let cfg = ManifoldConfig {
        arm: Some("panda".into()),
        target: Some(target),
        at: vec![at.into()],
        cpu: true,
        ..ManifoldConfig::default()
    };
    let job = cfg.resolve().unwrap();
    let result =
        forcesweep::sweep::manifold::run(&job.spec, &mut Twin::with_chunk(1 << 14), &mut [], false)
            .unwrap();
    let summary = ManifoldSummary::new(&job, &result, Vec::new());
    (job.spec, summary)
}

/// The two Panda cases of issue 27, where the grid's least s was 1.82× and 1.29× the manifold's: the polished s
/// reaches the independently found minima (0.004874 and 0.008344, found by many-start SLSQP with Pinocchio) to
/// 0.1 % or lower, is no higher than 100 independent searches, is `eval`'s s at its configuration, holds the
/// task and the limits, and is certified stationary.
fn the_polished_panda_minima_are_no_higher_than_independent_searches() {
    for (target, at, known) in [
        ([0.4, 0.1, 0.5], "panda_link4:0,0,0", 0.004874),
        ([0.3, 0.3, 0.6], "panda_link3:0.03,0.06,-0.1", 0.008344),
    ] {
        let (spec, summary) = panda_sweep(target, at);
        let st = &summary.results[0].measures["s"];
        let polish = st.polish.as_ref().expect("a polished minimum");
        let search = independent_search(&spec, 100, 27);
        eprintln!(
            "{at}: grid {:.6} (f64 {:.6}), polished {:.7} from {} starts ({} iterations, r = {:.2e}, \
             cluster {}, gap {:.1e}, limits {:?}), 100 Nelder–Mead searches {search:.7}, known {known}",
            st.grid_min,
            st.grid_min_f64,
            st.min,
            polish.starts,
            polish.iterations,
            polish.stationarity,
            polish.cluster,
            polish.gap,
            polish.active_limits
        );
        assert!(
            st.min <= known * 1.001,
            "{at}: polished {} above {known}",
            st.min
        );
        assert!(
            st.min <= search * (1.0 + 1e-6),
            "{at}: polished {} above the searches' {search}",
            st.min
        );
        let q = &st.q_at_min;
        assert!(residual(&spec.arm, &spec.twin_target(), q).norm <= REFINE_TOL);
        assert!(within_limits(&spec.limits, q));
        let ev = evaluate_arm(&spec.arm, q, spec.points[0], None, None).unwrap();
        assert!(
            (ev.s - st.min).abs() <= 1e-12 * st.min,
            "{at}: eval {} vs {}",
            ev.s,
            st.min
        );
        assert!(
            polish.stationarity <= 1e-5 * st.min,
            "{at}: stationarity residual {} (s {})",
            polish.stationarity,
            st.min
        );
        assert!(polish.task_error <= REFINE_TOL);
    }
}

crate::common::tests!(cpu: [the_polished_panda_minima_are_no_higher_than_independent_searches], gpu: []);
