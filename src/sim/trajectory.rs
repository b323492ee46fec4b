//! The desired end-effector motion as a function of time: a held point, or a straight line with a trapezoidal
//! velocity profile (a triangle when the line is too short to reach vmax).

use anyhow::bail;
use nalgebra::Vector2;

use super::config::TrajectorySpec;
use crate::cpu::control::TaskRef;

/// The desired motion, evaluated at any time.
#[derive(Debug, Clone)]
pub enum Trajectory {
    Hold(Vector2<f64>),
    Line {
        from: Vector2<f64>,
        dir: Vector2<f64>,
        length: f64,
        start: f64,
        accel: f64,
        /// Peak speed and the durations of the acceleration and cruise phases.
        vpeak: f64,
        t_acc: f64,
        t_cruise: f64,
    },
}

impl Trajectory {
    pub(crate) fn new(spec: &TrajectorySpec) -> anyhow::Result<Trajectory> {
        let v2 = |a: [f64; 2], key: &str| -> anyhow::Result<Vector2<f64>> {
            if !a.iter().all(|v| v.is_finite()) {
                bail!("trajectory.{key} = {a:?}: not finite");
            }
            Ok(Vector2::new(a[0], a[1]))
        };
        Ok(match spec {
            TrajectorySpec::Hold { point } => Trajectory::Hold(v2(*point, "point")?),
            TrajectorySpec::Line {
                from,
                to,
                start,
                accel,
                vmax,
            } => {
                let (a, b) = (v2(*from, "from")?, v2(*to, "to")?);
                for (key, v) in [("start", *start), ("accel", *accel), ("vmax", *vmax)] {
                    if !v.is_finite() || (key != "start" && v <= 0.0) || v < 0.0 {
                        bail!(
                            "trajectory.{key} = {v}: must be finite and {}",
                            if key == "start" { "≥ 0" } else { "> 0" }
                        );
                    }
                }
                let length = (b - a).norm();
                let dir = if length > 0.0 {
                    (b - a) / length
                } else {
                    Vector2::zeros()
                };
                // trapezoid, or a triangle when the line is too short to reach vmax
                let (vpeak, t_acc, t_cruise) = if length >= vmax * vmax / accel {
                    (*vmax, vmax / accel, (length - vmax * vmax / accel) / vmax)
                } else {
                    let t = (length / accel).sqrt();
                    (accel * t, t, 0.0)
                };
                Trajectory::Line {
                    from: a,
                    dir,
                    length,
                    start: *start,
                    accel: *accel,
                    vpeak,
                    t_acc,
                    t_cruise,
                }
            }
        })
    }

    /// x_d, ẋ_d, ẍ_d at time t.
    pub fn at(&self, t: f64) -> TaskRef {
        match *self {
            Trajectory::Hold(p) => TaskRef {
                x: p,
                xd: Vector2::zeros(),
                xdd: Vector2::zeros(),
            },
            Trajectory::Line {
                from,
                dir,
                length,
                start,
                accel,
                vpeak,
                t_acc,
                t_cruise,
            } => {
                let tau = t - start;
                let total = 2.0 * t_acc + t_cruise;
                let (s, v, a) = if tau <= 0.0 {
                    (0.0, 0.0, 0.0)
                } else if tau < t_acc {
                    (0.5 * accel * tau * tau, accel * tau, accel)
                } else if tau < t_acc + t_cruise {
                    (
                        0.5 * accel * t_acc * t_acc + vpeak * (tau - t_acc),
                        vpeak,
                        0.0,
                    )
                } else if tau < total {
                    let r = total - tau;
                    (length - 0.5 * accel * r * r, accel * r, -accel)
                } else {
                    (length, 0.0, 0.0)
                };
                TaskRef {
                    x: from + s * dir,
                    xd: v * dir,
                    xdd: a * dir,
                }
            }
        }
    }

    /// When the motion ends (0 for a hold).
    pub fn end(&self) -> f64 {
        match *self {
            Trajectory::Hold(_) => 0.0,
            Trajectory::Line {
                start,
                t_acc,
                t_cruise,
                ..
            } => start + 2.0 * t_acc + t_cruise,
        }
    }
}
