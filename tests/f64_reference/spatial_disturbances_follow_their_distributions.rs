//! The disturbances of a URDF arm's study (`crate::montecarlo::spatial`): initial configurations on the
//! self-motion manifold of the held point within the joint limits, force points on their link's segment at the
//! drawn radius, forces of the drawn magnitude with directions uniform on the sphere (or inside the cone), every
//! link drawn, and each disturbance a function of (seed, k) alone.

use forcesweep::cpu::arm::{Arm, Task};
use forcesweep::montecarlo::{Cone, Disturbance, ForcePoint, Study, StudyArm, StudyConfig};
use glam::DVec3;

fn panda(rollouts: usize, edit: impl FnOnce(&mut StudyConfig)) -> Study {
    let mut cfg = StudyConfig::default_for("panda");
    cfg.rollouts = rollouts;
    cfg.force.radius = Some(forcesweep::montecarlo::Dist::Uniform {
        uniform: [0.0, 0.06],
    });
    edit(&mut cfg);
    Study::new(cfg).expect("the Panda's study resolves")
}

fn draws(study: &Study) -> Vec<Disturbance> {
    (0..study.cfg.rollouts)
        .map(|k| study.disturbance(k).expect("a draw"))
        .collect()
}

fn initial_configurations_hold_the_point_within_the_limits() {
    let study = panda(200, |_| {});
    let StudyArm::Spatial(s) = &study.arm else {
        panic!("a spatial study")
    };
    let arm = Arm {
        chain: s.arm.chain.clone(),
        task: Task::Position,
    };
    let x0 = s.templates[0].trajectory.at(0.0).x;
    let mut spread = 0.0f64;
    for d in draws(&study) {
        let e = (arm.tip(&d.q0) - nalgebra::DVector::from_column_slice(x0.as_slice())).norm();
        assert!(
            e < 1e-9,
            "disturbance {}: tip {e:e} m from the held point",
            d.k
        );
        for (j, (q, l)) in d.q0.iter().zip(&s.templates[0].limits).enumerate() {
            let [lo, hi] = l.expect("every Panda joint has limits");
            assert!(
                *q >= lo && *q <= hi,
                "disturbance {}: q{} = {q}",
                d.k,
                j + 1
            );
        }
        spread = spread.max((d.q0[0] - s.centre[0]).abs());
    }
    // the draws spread over the manifold, not one configuration
    assert!(spread > 0.2, "q1 varies by {spread} at most");
}

fn forces_act_on_their_segment_with_the_drawn_magnitude_and_uniform_directions() {
    let study = panda(2000, |_| {});
    let StudyArm::Spatial(s) = &study.arm else {
        panic!("a spatial study")
    };
    let ds = draws(&study);
    let mut links = vec![0usize; s.centre.len()];
    let (mut mean, mut up) = (DVec3::ZERO, 0usize);
    for d in &ds {
        let ForcePoint::Spatial {
            point,
            dist,
            radius,
        } = d.at
        else {
            panic!("a spatial point")
        };
        links[point.body] += 1;
        let seg = s.segments[point.body];
        let p = DVec3::from_array(point.offset);
        let along = if seg.length() > 1e-9 {
            seg.to / seg.length()
        } else {
            seg.axis.normalize()
        };
        let t = p.dot(along);
        assert!(
            (t - dist).abs() < 1e-12 && t >= -1e-12 && t <= seg.length() + 1e-12,
            "{d:?}"
        );
        assert!(((p - along * t).length() - radius).abs() < 1e-12, "{d:?}");
        assert!((0.0..=0.06).contains(&radius));
        let f = DVec3::from_array(d.force);
        assert!(
            (f.length() - d.magnitude).abs() < 1e-12 * d.magnitude,
            "{d:?}"
        );
        let u = f / d.magnitude;
        mean += u;
        up += (u.z > 0.0) as usize;
        let az = u.y.atan2(u.x).to_degrees();
        assert!(
            (az - d.direction_deg).abs() < 1e-9
                && (u.z.asin().to_degrees() - d.elevation_deg).abs() < 1e-9
        );
    }
    assert!(
        links.iter().all(|&c| c > 200),
        "every link drawn about equally: {links:?}"
    );
    // uniform on the sphere: each component of the mean of N unit vectors has sd 1/√(3N) ≈ 0.013
    mean /= ds.len() as f64;
    assert!(mean.abs().max_element() < 0.05, "mean direction {mean:?}");
    let frac = up as f64 / ds.len() as f64;
    assert!((frac - 0.5).abs() < 0.05, "{frac} of the pushes point up");
}

fn a_cone_keeps_the_directions_inside_it() {
    let study = panda(500, |c| {
        c.force.cone = Some(Cone {
            axis: [0.0, 0.0, -2.0],
            half_angle: 30.0,
        })
    });
    let mut widest = 0.0f64;
    for d in draws(&study) {
        let u = DVec3::from_array(d.force) / d.magnitude;
        let angle = u.dot(-DVec3::Z).clamp(-1.0, 1.0).acos().to_degrees();
        assert!(angle <= 30.0 + 1e-9, "{angle}°");
        widest = widest.max(angle);
    }
    assert!(widest > 28.0, "the cap is filled to its rim: {widest}°");
}

fn a_disturbance_depends_on_the_seed_and_its_index_only() {
    let a = panda(50, |_| {});
    let b = panda(7, |c| c.batch = 3);
    for k in 0..7 {
        assert_eq!(
            a.disturbance(k).unwrap(),
            b.disturbance(k).unwrap(),
            "k = {k}"
        );
    }
    let c = panda(7, |c| c.seed = 2);
    assert_ne!(a.disturbance(3).unwrap(), c.disturbance(3).unwrap());
}

crate::common::tests!(
    cpu: [
        initial_configurations_hold_the_point_within_the_limits,
        forces_act_on_their_segment_with_the_drawn_magnitude_and_uniform_directions,
        a_cone_keeps_the_directions_inside_it,
        a_disturbance_depends_on_the_seed_and_its_index_only,
    ],
    gpu: [
    ],
);
