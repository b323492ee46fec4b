//! `forcesweep eval`: every measure at one configuration, from the f64 reference path, for planar arms and for
//! URDF arms (`--arm panda`, `--arm FILE.urdf --tip LINK`).

use anyhow::{bail, Context};
use clap::Args;
use nalgebra::{DMatrix, DVector};

use crate::cpu::arm::{parse_link_point, Arm, Task};
use crate::cpu::ik::{damped_least_squares, solve_last_two, Branch};
use crate::cpu::measures::{evaluate, evaluate_arm, Evaluation};
use crate::cpu::BodyPoint;
use crate::model::is_spatial;
use crate::model::Model;
use crate::util::{parse_list, parse_vec2, InputError};

#[derive(Debug, Args)]
pub struct Eval {
    /// Arm: `paper` (Appendix A, 4 links), `paper:N` (N paper links), a TOML file, or a URDF arm: `panda` or a
    /// `.urdf` file.
    #[arg(long, default_value = "paper")]
    pub arm: String,
    /// URDF arms: the tip link (default: the preset's, or the file's only leaf link).
    #[arg(long)]
    pub tip: Option<String>,
    /// URDF arms: the task, `position` (the tip link origin, m = 3) or `pose` (m = 6).
    #[arg(long, value_parser = ["position", "pose"])]
    pub task: Option<String>,
    /// Joint values q1,…,qn (rad, relative; m for prismatic joints). For a URDF arm with --target, the start.
    #[arg(long, allow_hyphen_values = true)]
    pub q: Option<String>,
    /// Instead of --q: hold the tip at X,Y and solve the last two joints (planar arms, with --q-free); URDF arms:
    /// move the tip to X,Y,Z by damped least squares from --q.
    #[arg(long, allow_hyphen_values = true)]
    pub target: Option<String>,
    /// With --target (planar arms): the free joints q1,…,q_{n−2} (rad); empty for a 2-link arm.
    #[arg(long = "q-free", allow_hyphen_values = true)]
    pub q_free: Option<String>,
    /// With --target (planar arms): which closure of the last two joints (q_n ≥ 0 is `plus`).
    #[arg(long, default_value = "minus", value_parser = ["plus", "minus"])]
    pub branch: String,
    /// Force point A_F: LINK:DIST (planar: link from 1, metres from that link's joint), or LINK:X,Y,Z (URDF: the
    /// point in that link's frame, m).
    #[arg(long, allow_hyphen_values = true)]
    pub at: String,
    /// External force F₀ = FX,FY (planar) or FX,FY,FZ (URDF) in N; adds ψ_F, F_eq, τ_eq and the lemma checks.
    #[arg(long, allow_hyphen_values = true)]
    pub force: Option<String>,
    /// Diagonal of W (w1,…,wn > 0) to add the weighted inverse J_W⁺ (eq. 27) as `weighted`.
    #[arg(long)]
    pub weights: Option<String>,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

impl Eval {
    pub fn run(self) -> anyhow::Result<()> {
        let ev = self.evaluate()?;
        self.check_finite(&ev)?;
        if self.json {
            println!("{}", serde_json::to_string_pretty(&ev)?);
        } else {
            print!("{}", crate::store::eval::table(&ev));
        }
        Ok(())
    }

    /// Refuses an evaluation with a number that is not finite (serde_json would print it as `null`; only
    /// `reduced_inertia` may be null, where H_R is undefined), naming the flag whose value made it overflow.
    fn check_finite(&self, ev: &Evaluation) -> anyhow::Result<()> {
        let Some(path) =
            crate::util::json::first_null(&serde_json::to_value(ev)?, &["reduced_inertia"])
        else {
            return Ok(());
        };
        let (key, value, why) = match (&self.weights, &self.force) {
            (Some(w), _) if path.contains("weighted") => (
                "weights",
                w,
                "the weights span more orders of magnitude than f64 can carry through J_W⁺",
            ),
            (_, Some(f))
                if ["force", "psi_f", "f_eq", "tau_eq"]
                    .iter()
                    .any(|k| path.starts_with(k)) =>
            {
                ("force", f, "the force is too large for f64")
            }
            _ => (
                "q",
                self.q.as_ref().unwrap_or(&self.at),
                "the configuration is too close to a singular one",
            ),
        };
        Err(InputError::new(key, value, format!("{path} is not a finite number ({why})")).into())
    }

    /// Resolves the arguments and evaluates (separate from printing for the tests).
    pub fn evaluate(&self) -> anyhow::Result<Evaluation> {
        if is_spatial(&self.arm) {
            return self.evaluate_urdf();
        }
        for (flag, given) in [
            ("--tip", self.tip.is_some()),
            ("--task", self.task.is_some()),
        ] {
            if given {
                bail!("{flag}: only for URDF arms (planar arms have the plane task and their tip at the last link's end)");
            }
        }
        let model = crate::model::load_planar(&self.arm)?;
        let q = self.planar_q(&model)?;
        let at = BodyPoint::parse(&self.at, &model)?;
        let force = match &self.force {
            Some(f) => Some(nonzero_force(
                f,
                parse_vec2("--force", f, "components FX,FY")?.as_slice(),
            )?),
            None => None,
        };
        let force = force.map(|v| nalgebra::Vector2::new(v[0], v[1]));
        let w = self.weights(model.n())?;
        evaluate(&model, &q, at, force, w.as_ref())
            .with_context(|| format!("{} (q = {q:?})", self.label()))
    }

    fn label(&self) -> String {
        match (&self.q, &self.target) {
            (Some(q), None) => format!("--q {q}"),
            (Some(q), Some(t)) => format!("--target {t} from --q {q}"),
            _ => format!(
                "--target {} --q-free {}",
                self.target.as_deref().unwrap_or(""),
                self.q_free.as_deref().unwrap_or("")
            ),
        }
    }

    /// A planar arm's configuration: --q, or --target with --q-free.
    fn planar_q(&self, model: &Model) -> anyhow::Result<Vec<f64>> {
        let n = model.n();
        match (&self.q, &self.target, &self.q_free) {
            (Some(q), None, None) => {
                let v = parse_list("--q", q, Some(n), "joint angles (one per joint)")?;
                crate::util::check_joint_values("q", q, &v)?;
                Ok(v)
            }
            (None, Some(t), Some(free)) => {
                let target = parse_vec2("--target", t, "coordinates X,Y")?;
                if n < 2 {
                    bail!("--target needs an arm with at least 2 links");
                }
                let q_free = parse_list(
                    "--q-free",
                    free,
                    Some(n - 2),
                    "free joint angles q1…q_{n−2}",
                )?;
                let branch = Branch::parse(&self.branch).expect("clap checks the branch");
                solve_last_two(model, &q_free, target, branch).map_err(|u| {
                    anyhow::anyhow!(
                        "--target {t}: unreachable with --q-free {free}: joint {} sits at ({:.6}, {:.6}), {:.6} m \
                         from the target, but the last two links reach only [{:.6}, {:.6}] m",
                        n - 1,
                        u.joint.x,
                        u.joint.y,
                        u.distance,
                        u.min,
                        u.max
                    )
                })
            }
            (None, Some(_), None) => {
                bail!("--target: give the free joints with --q-free (planar arms)")
            }
            (None, None, Some(_)) => bail!("--q-free: only with --target"),
            (Some(_), _, _) => {
                bail!("--q: give either --q, or --target with --q-free (planar arms)")
            }
            (None, None, None) => {
                bail!("give the configuration: --q Q1,…,Qn, or --target X,Y with --q-free")
            }
        }
    }

    fn weights(&self, n: usize) -> anyhow::Result<Option<DMatrix<f64>>> {
        let Some(text) = &self.weights else {
            return Ok(None);
        };
        parse_weights(text, n).map(Some)
    }

    /// A URDF arm: the chain to --tip, --q (moved to --target by damped least squares), the point LINK:X,Y,Z.
    fn evaluate_urdf(&self) -> anyhow::Result<Evaluation> {
        let urdf = crate::model::load_spatial(&self.arm, self.tip.as_deref())?;
        let task = match self.task.as_deref() {
            Some("pose") => Task::Pose,
            _ => Task::Position,
        };
        let arm = Arm {
            chain: urdf.chain,
            task,
        };
        let n = arm.n();
        if self.q_free.is_some() {
            bail!("--q-free: planar arms only (a URDF arm's --target starts from --q)");
        }
        let Some(qtext) = &self.q else {
            bail!(
                "--q: give the {n} joint values of {} (with --target, the start of the solve)",
                self.arm
            );
        };
        let mut q = parse_list("--q", qtext, Some(n), "joint values (one per moving joint)")?;
        crate::util::check_joint_values("q", qtext, &q)?;
        if let Some(t) = &self.target {
            let target =
                DVector::from_vec(parse_list("--target", t, Some(3), "coordinates X,Y,Z")?);
            q = damped_least_squares(&arm, &q, &target).map_err(|f| {
                anyhow::anyhow!(
                    "--target {t}: damped least squares from --q {qtext} did not converge ({:.3e} m from the target \
                     after {} iterations; the target may be out of reach)",
                    f.residual,
                    f.iterations
                )
            })?;
        }
        let at = parse_link_point("at", &self.at, &arm.chain)?;
        let force = match &self.force {
            Some(f) => Some(nonzero_force(
                f,
                &parse_list("--force", f, Some(3), "components FX,FY,FZ")?,
            )?),
            None => None,
        };
        let w = self.weights(n)?;
        evaluate_arm(&arm, &q, at, force, w.as_ref())
            .with_context(|| format!("{} (q = {q:?})", self.label()))
    }
}

/// A non-zero force (ψ_F needs its direction).
fn nonzero_force(text: &str, v: &[f64]) -> anyhow::Result<DVector<f64>> {
    let v = DVector::from_column_slice(v);
    if !v.norm().is_finite() {
        return Err(InputError::new(
            "force",
            text,
            "|F₀| overflows f64 (each component at most about 1e154 N)",
        )
        .into());
    }
    if v.norm() == 0.0 {
        return Err(InputError::new(
            "force",
            text,
            "the force must be non-zero (ψ_F needs its direction)",
        )
        .into());
    }
    Ok(v)
}

/// `--force FX,FY` of a planar arm: finite and non-zero (the Python module parses it the same way).
pub fn parse_force(text: &str) -> anyhow::Result<nalgebra::Vector2<f64>> {
    let v = nonzero_force(
        text,
        parse_vec2("--force", text, "components FX,FY")?.as_slice(),
    )?;
    Ok(nalgebra::Vector2::new(v[0], v[1]))
}

/// `--weights W1,…,Wn`: n entries > 0, as the diagonal of W (the Python module parses it the same way).
pub fn parse_weights(text: &str, n: usize) -> anyhow::Result<DMatrix<f64>> {
    let d = parse_list("--weights", text, Some(n), "weights (one per joint)")?;
    if let Some((i, v)) = d.iter().enumerate().find(|(_, v)| **v <= 0.0) {
        bail!(
            "--weights {text}: entry {} ({v}) must be > 0 (W must be positive definite)",
            i + 1
        );
    }
    Ok(DMatrix::from_diagonal(&DVector::from_vec(d)))
}
