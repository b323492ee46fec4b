//! The command-line interface: one module per subcommand, each a clap `Args` struct with `run(self)`.

use clap::{Parser, Subcommand};

pub mod eval;

#[derive(Debug, Parser)]
#[command(
    name = "forcesweep",
    version,
    about = "Force sensitivity of redundant planar manipulators (Žlajpah & Nemec): ψ, ψ_F and s at a \
             configuration, over grids of the redundant space, and in closed-loop simulation"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// The measures at one configuration (f64 reference path).
    Eval(eval::Eval),
}

impl Cli {
    pub fn run(self) -> anyhow::Result<()> {
        match self.command {
            Command::Eval(c) => c.run(),
        }
    }
}
