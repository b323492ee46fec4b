//! Planar arms: the `paper` preset (the paper's four links, Appendix A), `paper:N` (N such links) and TOML arm
//! files (the format in `docs/reference.md`). The planar loader is asked last and takes every value no other
//! loader claims, so that a missing file is reported as a planar arm's.

use std::path::Path;

use super::{Loader, Read};
use crate::model::Model;
use crate::util::InputError;

/// The planar format.
pub const LOADER: Loader = Loader {
    format: "TOML",
    presets: &["paper"],
    claims: |_| true,
    copy_name: "arm.toml",
    copy: |spec| Ok(read(spec)?.to_toml().into_bytes()),
    read: Read::Planar(read),
};

/// Resolves a planar arm argument: `paper`, `paper:N`, or a path to a TOML file. Errors name the key `arm`.
fn read(spec: &str) -> anyhow::Result<Model> {
    let err = |problem: String| InputError::new("arm", spec, problem);
    if spec == "paper" {
        return Ok(Model::paper());
    }
    if let Some(n) = spec.strip_prefix("paper:") {
        let n: usize = n.parse().map_err(|_| {
            err(format!(
                "N in paper:N must be a whole number ≥ 2, got {n:?}"
            ))
        })?;
        return Model::paper_n(n).map_err(|e| err(e.to_string()).into());
    }
    let path = Path::new(spec);
    if !path.exists() {
        return Err(err(
            "no such preset or file (presets: paper, paper:N; URDF arms: panda or a .urdf file; or a path to a \
             .toml arm file)"
                .into(),
        )
        .into());
    }
    Model::from_toml_file(path)
}
