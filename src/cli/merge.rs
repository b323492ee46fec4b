//! `forcesweep merge`: the flags that join shards — of a sweep (`sweep --shard I/N`, recognised by their
//! `shard.json`) or of a Monte Carlo study (`montecarlo --shard I/N`) — into the outputs of one unsplit run.

use std::path::PathBuf;

use clap::Args;

use crate::sweep::shard::SweepShard;

#[derive(Debug, Args)]
pub struct Merge {
    /// Shard directories written by `sweep --shard I/N` or `montecarlo --shard I/N`, all of one run.
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// Output directory of the merged run.
    #[arg(long)]
    pub out: PathBuf,
    /// Replace an existing output directory.
    #[arg(long)]
    pub force: bool,
}

impl Merge {
    pub fn run(self) -> anyhow::Result<()> {
        let kind = if SweepShard::is_shard(&self.dirs[0]) {
            crate::store::sweep::merge_to_dir(&self.dirs, &self.out, self.force)?;
            "sweep"
        } else {
            crate::montecarlo::merge(&self.dirs, &self.out, self.force)?;
            "study"
        };
        eprintln!(
            "merge: {} {kind} shards → {}",
            self.dirs.len(),
            self.out.display()
        );
        Ok(())
    }
}
