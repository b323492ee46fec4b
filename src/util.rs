//! Small helpers shared by the subcommands: parsing of numeric lists given on the command line, and atomic
//! file output.

use std::io::Write;
use std::path::Path;

use anyhow::{bail, Context};

/// Parses `a,b,c` into finite f64 values. `arg` names the flag in errors (e.g. `--q`); `expected` checks the
/// count and `what` says what the values are ("joint angles").
pub fn parse_list(
    arg: &str,
    text: &str,
    expected: Option<usize>,
    what: &str,
) -> anyhow::Result<Vec<f64>> {
    let text = text.trim();
    let mut out = Vec::new();
    if !text.is_empty() {
        for (i, part) in text.split(',').enumerate() {
            let part = part.trim();
            let v: f64 = part.parse().map_err(|_| {
                anyhow::anyhow!("{arg} {text}: entry {} ({part:?}) is not a number", i + 1)
            })?;
            if !v.is_finite() {
                bail!(
                    "{arg} {text}: entry {} ({part}) is not a finite number",
                    i + 1
                );
            }
            out.push(v);
        }
    }
    if let Some(n) = expected {
        if out.len() != n {
            bail!("{arg} {text}: expected {n} {what}, got {}", out.len());
        }
    }
    Ok(out)
}

/// Parses `X,Y`.
pub fn parse_vec2(arg: &str, text: &str, what: &str) -> anyhow::Result<nalgebra::Vector2<f64>> {
    let v = parse_list(arg, text, Some(2), what)?;
    Ok(nalgebra::Vector2::new(v[0], v[1]))
}

/// Writes `bytes` to `path` atomically: a temporary file in the same folder, flushed and synced, then renamed
/// over the target, so a crash leaves either the old file or the whole new one.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let mut tmp = tempfile::NamedTempFile::new_in(dir)
        .with_context(|| format!("cannot create a temporary file in {}", dir.display()))?;
    tmp.write_all(bytes)
        .and_then(|_| tmp.as_file().sync_all())
        .with_context(|| format!("cannot write {}", path.display()))?;
    tmp.persist(path).map_err(|e| {
        anyhow::anyhow!(
            "cannot move the finished file to {}: {}",
            path.display(),
            e.error
        )
    })?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_are_checked() {
        assert_eq!(
            parse_list("--q", "1, -2.5,3", Some(3), "angles").unwrap(),
            vec![1.0, -2.5, 3.0]
        );
        let e = parse_list("--q", "1,2", Some(3), "joint angles")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("--q") && e.contains("expected 3 joint angles, got 2"),
            "{e}"
        );
        let e = parse_list("--q", "1,nan,3", None, "")
            .unwrap_err()
            .to_string();
        assert!(e.contains("entry 2") && e.contains("finite"), "{e}");
        let e = parse_list("--q", "1,x", None, "").unwrap_err().to_string();
        assert!(e.contains("\"x\""), "{e}");
        assert!(parse_list("--q", "1,inf", None, "").is_err());
    }

    #[test]
    fn atomic_write_replaces_whole_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.txt");
        write_atomic(&p, b"first").unwrap();
        write_atomic(&p, b"second").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"second");
        assert_eq!(
            std::fs::read_dir(dir.path()).unwrap().count(),
            1,
            "no temporary file left behind"
        );
    }
}
