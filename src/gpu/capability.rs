//! TEMPORARY until the spatial prelude lands.
use crate::spec::capability::{CapabilityEngine, CapabilitySpec, Volumes};
pub struct CapabilityKernel;
impl CapabilityKernel {
    pub fn new(_g: &super::Gpu, _s: &CapabilitySpec) -> anyhow::Result<CapabilityKernel> {
        anyhow::bail!("not yet")
    }
}
impl CapabilityEngine for CapabilityKernel {
    fn max_chunk(&self) -> usize {
        1
    }
    fn run(&mut self, _: u64, _: usize) -> anyhow::Result<()> {
        Ok(())
    }
    fn volumes(&mut self) -> anyhow::Result<Volumes> {
        anyhow::bail!("no")
    }
}
