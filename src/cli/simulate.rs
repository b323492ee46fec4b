//! `forcesweep simulate`: the flags of closed-loop runs of the eq. 33 controller on the f64 reference path
//! (`crate::sim`), for planar and URDF arms, with the paper's two scenarios and the Panda's hold as presets; the
//! output directory is `crate::store::sim`'s.

use std::path::PathBuf;

use anyhow::{bail, Context};
use clap::Args;

use crate::sim::{AnySimConfig, InverseName, Sim, SimConfig};
use crate::store::sim::write_runs;
use crate::util::budget::Needs;

#[derive(Debug, Args)]
pub struct Simulate {
    /// A simulation config (TOML; keys in docs/reference.md).
    #[arg(long, conflicts_with = "scenario")]
    pub config: Option<PathBuf>,
    /// A preset: paper-hold (Figs. 11–12), paper-line (Fig. 13: with and without optimisation) or panda-hold
    /// (the Panda at its ready pose holding its tip under 50 N on panda_link4).
    #[arg(long, value_parser = ["paper-hold", "paper-line", "panda-hold"])]
    pub scenario: Option<String>,
    /// Generalized inverse of the controller (overrides the config).
    #[arg(long, value_parser = ["pinv", "dyn", "weighted"])]
    pub inverse: Option<String>,
    /// Log every K-th step (and the last), K ≥ 1.
    #[arg(long, default_value_t = 1, value_parser = parse_every)]
    pub every: usize,
    /// Output directory [default: outputs/simulate].
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[command(flatten)]
    pub overwrite: super::OverwriteArgs,
    /// Skip the PNGs.
    #[arg(long)]
    pub no_png: bool,
    /// `--cpu`: the f64 reference path (and the CPU renderer); `--gpu`: fail without a GPU adapter.
    #[command(flatten)]
    pub device: super::DeviceArgs,
}

/// `--every K`: a whole number ≥ 1.
fn parse_every(text: &str) -> Result<usize, String> {
    match text.trim().parse::<usize>() {
        Ok(k) if k >= 1 => Ok(k),
        _ => Err("log every K-th step: K is a whole number ≥ 1".into()),
    }
}

impl Simulate {
    fn configs(&self) -> anyhow::Result<Vec<(String, AnySimConfig)>> {
        let planar = |c: SimConfig| AnySimConfig::Planar(c);
        let mut runs = match (&self.config, self.scenario.as_deref()) {
            (Some(path), None) => {
                let text = crate::util::read_text_file(path, crate::util::MAX_INPUT_FILE_BYTES)
                    .with_context(|| format!("--config {}: cannot read", path.display()))?;
                // paths inside the config are the config's: relative to its directory
                let dir = path.parent().unwrap_or(std::path::Path::new(""));
                vec![(
                    String::new(),
                    AnySimConfig::from_toml(&text, &path.display().to_string())?.beside(dir),
                )]
            }
            (None, Some("paper-hold")) => vec![(String::new(), planar(SimConfig::paper_hold()))],
            (None, Some("paper-line")) => vec![
                ("without".to_string(), planar(SimConfig::paper_line(0.0))),
                ("with".to_string(), planar(SimConfig::paper_line(-20.0))),
            ],
            (None, Some("panda-hold")) => vec![(
                String::new(),
                AnySimConfig::Spatial(SimConfig::panda_hold()),
            )],
            _ => bail!("give --config FILE.toml or --scenario paper-hold|paper-line|panda-hold"),
        };
        if let Some(inv) = &self.inverse {
            for (_, c) in runs.iter_mut() {
                c.set_inverse(match inv.as_str() {
                    "pinv" => InverseName::Pinv,
                    "weighted" => InverseName::Weighted,
                    _ => InverseName::Dyn,
                });
            }
        }
        Ok(runs)
    }

    pub fn run(self) -> anyhow::Result<()> {
        let runs = self.configs()?;
        // validate every config before writing anything, and what the runs will hold and write
        let mut needs = crate::util::budget::Needs::default();
        for (_, c) in &runs {
            let (steps, n) = match c {
                AnySimConfig::Planar(c) => Sim::new(c).map(|s| (s.steps, s.arm.n()))?,
                AnySimConfig::Spatial(c) => Sim::new_spatial(c).map(|s| (s.steps, s.arm.n()))?,
            };
            let run = crate::sim::needs(steps, n, self.every);
            needs = Needs {
                memory: needs.memory.max(run.memory),
                disk: needs.disk.saturating_add(run.disk),
                open_files: 4,
            };
        }
        let out_dir = self
            .out
            .clone()
            .unwrap_or_else(|| PathBuf::from("outputs/simulate"));
        needs.check("every", self.every, "the run", Some(&out_dir))?;
        let gpu = if self.no_png {
            None
        } else {
            self.device.open()?
        };
        let out = self
            .out
            .clone()
            .unwrap_or_else(|| PathBuf::from("outputs/simulate"));
        let final_dir = write_runs(
            &out,
            self.overwrite.get(),
            &runs,
            self.every,
            gpu.as_ref(),
            !self.no_png,
        )?;
        eprintln!("simulate → {}", final_dir.display());
        Ok(())
    }
}
