//! Atomic output: single files written through a temporary sibling and renamed over the target, and whole
//! output directories ([`AtomicDir`]) built in a hidden sibling and renamed into place when complete.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::Context;

/// Writes `bytes` to `path` atomically: a temporary file in the same folder, flushed and synced, then renamed
/// over the target, so a crash leaves either the old file or the whole new one.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    // tempfile creates its files 0600; ask for 0666 instead, which the umask then narrows (0644 under umask 022),
    // as for every other file written, so that a colleague or a web server can read the outputs
    let mut builder = tempfile::Builder::new();
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        builder.permissions(std::fs::Permissions::from_mode(0o666));
    }
    let mut tmp = builder
        .tempfile_in(dir)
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

/// The output directory exists already and replacing it was not asked for.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}: already exists", .0.display())]
pub struct OutputExists(pub PathBuf);

/// An output directory written atomically: everything goes into a temporary sibling, renamed over the target
/// only when complete. An existing target is replaced only with `force`.
pub struct AtomicDir {
    target: PathBuf,
    tmp: PathBuf,
    force: bool,
}

impl AtomicDir {
    pub fn create(target: &Path, force: bool) -> anyhow::Result<AtomicDir> {
        if target.exists() && !force {
            return Err(OutputExists(target.to_path_buf()).into());
        }
        let parent = target
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        std::fs::create_dir_all(parent)
            .with_context(|| format!("cannot create {}", parent.display()))?;
        let name = target
            .file_name()
            .ok_or_else(|| anyhow::anyhow!("{}: not a directory name", target.display()))?
            .to_string_lossy()
            .into_owned();
        let tmp = parent.join(format!(".{name}.partial-{}", std::process::id()));
        if tmp.exists() {
            std::fs::remove_dir_all(&tmp)?;
        }
        std::fs::create_dir(&tmp).with_context(|| format!("cannot create {}", tmp.display()))?;
        Ok(AtomicDir {
            target: target.to_path_buf(),
            tmp,
            force,
        })
    }

    /// Where to write the files.
    pub fn path(&self) -> &Path {
        &self.tmp
    }

    /// Moves the finished directory into place.
    pub fn commit(self) -> anyhow::Result<PathBuf> {
        if self.target.exists() {
            if !self.force {
                return Err(OutputExists(self.target.clone()).into());
            }
            let old = PathBuf::from(format!("{}.old", self.tmp.display()));
            std::fs::rename(&self.target, &old)?;
            std::fs::rename(&self.tmp, &self.target)?;
            std::fs::remove_dir_all(&old)?;
        } else {
            std::fs::rename(&self.tmp, &self.target)
                .with_context(|| format!("cannot move the results to {}", self.target.display()))?;
        }
        Ok(self.target.clone())
    }
}

impl Drop for AtomicDir {
    fn drop(&mut self) {
        // an unfinished run leaves nothing behind
        if self.tmp.exists() {
            let _ = std::fs::remove_dir_all(&self.tmp);
        }
    }
}
