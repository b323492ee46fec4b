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
    #[command(flatten)]
    pub overwrite: super::OverwriteArgs,
    /// Merge shards computed on different devices (f32 GPU results and f64 ones differ); run.json and
    /// summary.json then say so.
    #[arg(long)]
    pub allow_mixed_devices: bool,
}

impl Merge {
    pub fn run(self) -> anyhow::Result<()> {
        crate::util::check_out_dir(&self.out)?;
        let (overwrite, mixed) = (self.overwrite.get(), self.allow_mixed_devices);
        let kind = if SweepShard::is_shard(&self.dirs[0]) {
            crate::store::sweep::merge_to_dir(&self.dirs, &self.out, overwrite, mixed)?;
            "sweep"
        } else if !crate::montecarlo::is_study_dir(&self.dirs[0]) {
            anyhow::bail!(
                "merge {}: not a shard: merge takes the directories written by `sweep --shard I/N` (with \
                 shard.json) or `montecarlo --shard I/N` (with a study's config.toml), and this one has neither",
                self.dirs[0].display()
            );
        } else {
            crate::montecarlo::merge(&self.dirs, &self.out, overwrite, mixed)?;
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
