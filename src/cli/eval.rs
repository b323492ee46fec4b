//! `forcesweep eval`: every measure at one configuration, from the f64 reference path.

use anyhow::{bail, Context};
use clap::Args;
use nalgebra::{DMatrix, Vector2};

use crate::cpu::ik::{solve_last_two, Branch};
use crate::cpu::measures::{evaluate, Evaluation};
use crate::cpu::BodyPoint;
use crate::model::Model;
use crate::util::{parse_list, parse_vec2};

#[derive(Debug, Args)]
pub struct Eval {
    /// Arm: `paper` (Appendix A, 4 links), `paper:N` (N paper links), or a TOML file.
    #[arg(long, default_value = "paper")]
    pub arm: String,
    /// Joint angles q1,…,qn (rad, relative).
    #[arg(long, allow_hyphen_values = true, conflicts_with_all = ["target", "q_free"])]
    pub q: Option<String>,
    /// Instead of --q: hold the tip at X,Y and solve the last two joints.
    #[arg(long, allow_hyphen_values = true, requires = "q_free")]
    pub target: Option<String>,
    /// With --target: the free joints q1,…,q_{n−2} (rad); empty for a 2-link arm.
    #[arg(long = "q-free", allow_hyphen_values = true, requires = "target")]
    pub q_free: Option<String>,
    /// With --target: which closure of the last two joints (q_n ≥ 0 is `plus`).
    #[arg(long, default_value = "minus", value_parser = ["plus", "minus"])]
    pub branch: String,
    /// Force point A_F as LINK:DIST (link from 1, metres from that link's joint), e.g. 2:1.0.
    #[arg(long)]
    pub at: String,
    /// External force F₀ = FX,FY (N); adds ψ_F, F_eq, τ_eq and the lemma checks.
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
        if self.json {
            println!("{}", serde_json::to_string_pretty(&ev)?);
        } else {
            print!("{}", crate::store::eval::table(&ev));
        }
        Ok(())
    }

    /// Resolves the arguments and evaluates (separate from printing for the tests).
    pub fn evaluate(&self) -> anyhow::Result<Evaluation> {
        let model = Model::from_spec(&self.arm)?;
        let n = model.n();
        let q = match (&self.q, &self.target) {
            (Some(q), _) => parse_list("--q", q, Some(n), "joint angles (one per joint)")?,
            (None, Some(t)) => {
                let target = parse_vec2("--target", t, "coordinates X,Y")?;
                let free = self.q_free.as_deref().unwrap_or("");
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
                solve_last_two(&model, &q_free, target, branch).map_err(|u| {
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
                })?
            }
            (None, None) => {
                bail!("give the configuration: --q Q1,…,Qn, or --target X,Y with --q-free")
            }
        };
        let at = BodyPoint::parse(&self.at, &model)?;
        let force = self.force.as_deref().map(parse_force).transpose()?;
        let w = self
            .weights
            .as_deref()
            .map(|text| parse_weights(text, n))
            .transpose()?;
        let label = match (&self.q, &self.target) {
            (Some(q), _) => format!("--q {q}"),
            _ => format!(
                "--target {} --q-free {}",
                self.target.as_deref().unwrap_or(""),
                self.q_free.as_deref().unwrap_or("")
            ),
        };
        evaluate(&model, &q, at, force, w.as_ref()).with_context(|| format!("{label} (q = {q:?})"))
    }
}

/// `--force FX,FY`: finite and non-zero.
pub fn parse_force(text: &str) -> anyhow::Result<Vector2<f64>> {
    let v = parse_vec2("--force", text, "components FX,FY")?;
    if v.norm() == 0.0 {
        bail!("--force {text}: the force must be non-zero (ψ_F needs its direction)");
    }
    Ok(v)
}

/// `--weights W1,…,Wn`: n entries > 0, as the diagonal of W.
pub fn parse_weights(text: &str, n: usize) -> anyhow::Result<DMatrix<f64>> {
    let d = parse_list("--weights", text, Some(n), "weights (one per joint)")?;
    if let Some((i, v)) = d.iter().enumerate().find(|(_, v)| **v <= 0.0) {
        bail!(
            "--weights {text}: entry {} ({v}) must be > 0 (W must be positive definite)",
            i + 1
        );
    }
    Ok(DMatrix::from_diagonal(&nalgebra::DVector::from_vec(d)))
}
