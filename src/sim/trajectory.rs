//! The desired end-effector motion as a function of time: a held point, or a straight line with a trapezoidal
//! velocity profile (a triangle when the line is too short to reach vmax), in D = 2 or 3 dimensions.

use anyhow::bail;
use nalgebra::SVector;

use super::config::TrajectorySpec;
use crate::cpu::control::TaskRef;

/// The desired motion, evaluated at any time.
#[derive(Debug, Clone)]
pub enum Trajectory<const D: usize = 2> {
    Hold(SVector<f64, D>),
    Line {
        from: SVector<f64, D>,
        dir: SVector<f64, D>,
        length: f64,
        start: f64,
        accel: f64,
        /// Peak speed and the durations of the acceleration and cruise phases.
        vpeak: f64,
        t_acc: f64,
        t_cruise: f64,
    },
}

impl<const D: usize> Trajectory<D> {
    pub(crate) fn new(spec: &TrajectorySpec<D>) -> anyhow::Result<Trajectory<D>> {
        let v2 = |a: [f64; D], key: &str| -> anyhow::Result<SVector<f64, D>> {
            if !a.iter().all(|v| v.is_finite()) {
                bail!("trajectory.{key} = {a:?}: not finite");
            }
            Ok(SVector::from(a))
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
                    SVector::zeros()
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
    pub fn at(&self, t: f64) -> TaskRef<D> {
        match *self {
            Trajectory::Hold(p) => TaskRef {
                x: p,
                xd: SVector::zeros(),
                xdd: SVector::zeros(),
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
