//! Atomic output: single files written through a temporary sibling and renamed over the target, and whole
//! output directories ([`AtomicDir`]) built in a hidden sibling `.NAME.partial-PID` and put in place when
//! complete — by an atomic exchange where the target exists ([`replace_dir`], with a fallback that a later run
//! repairs), so that a reader sees the old output or the new one, never none. Unfinished outputs are registered
//! with [`super::interrupt`] (SIGINT/SIGTERM remove them), and those of processes that died are removed by the
//! next run for the same target ([`remove_stale_partials`]). A run holds an advisory lock ([`Lock`], `flock`) on
//! its partial for as long as it lives, so that a partial is removed only when its lock is free — proof that no
//! process holds it, in any PID namespace and, on a filesystem that shares locks (local ones, NFS with lockd or
//! v4), on any host — and its PID is not alive here either. `--out` naming a file is refused ([`check_out_dir`]).

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::Context;

/// An exclusive advisory lock (`flock`) on a file or directory, held while the value lives (and released by the
/// kernel when the process ends, however it ends).
#[derive(Debug)]
pub struct Lock(#[allow(dead_code)] std::fs::File);

impl Lock {
    /// Takes the lock on `path` without waiting: `None` where another open file holds it.
    pub fn try_take(path: &Path) -> std::io::Result<Option<Lock>> {
        let f = std::fs::File::open(path)?;
        Ok(try_flock(&f)?.then_some(Lock(f)))
    }

    /// Takes the lock on an open file without waiting: `None` where another holds it.
    pub fn try_take_file(f: &std::fs::File) -> std::io::Result<Option<Lock>> {
        let f = f.try_clone()?;
        Ok(try_flock(&f)?.then_some(Lock(f)))
    }
}

/// `flock(LOCK_EX | LOCK_NB)`: true where taken, false where another holds it.
#[cfg(unix)]
fn try_flock(f: &std::fs::File) -> std::io::Result<bool> {
    use std::os::unix::io::AsRawFd;
    // SAFETY: a valid open descriptor; flock only reads its arguments.
    if unsafe { libc::flock(f.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } == 0 {
        return Ok(true);
    }
    let e = std::io::Error::last_os_error();
    match e.raw_os_error() {
        Some(libc::EWOULDBLOCK) => Ok(false),
        _ => Err(e),
    }
}

#[cfg(not(unix))]
fn try_flock(_f: &std::fs::File) -> std::io::Result<bool> {
    Ok(true)
}

/// Whether another process holds the lock of `path` (false where it is free or cannot be asked).
pub fn locked_elsewhere(path: &Path) -> bool {
    matches!(Lock::try_take(path), Ok(None))
}

/// Writes `bytes` to `path` atomically: a temporary file in the same folder (`.NAME.partial-PID.XXXXXX`, removed
/// by an interrupt), flushed and synced, then renamed over the target, so a crash leaves either the old file or
/// the whole new one.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    let dir = parent_of(path);
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    // tempfile creates its files 0600; ask for 0666 instead, which the umask then narrows (0644 under umask 022),
    // as for every other file written, so that a colleague or a web server can read the outputs
    let mut builder = tempfile::Builder::new();
    let prefix = format!(".{name}.partial-{}.", std::process::id());
    builder.prefix(&prefix);
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        builder.permissions(std::fs::Permissions::from_mode(0o666));
    }
    let mut tmp = builder
        .tempfile_in(dir)
        .with_context(|| format!("cannot create a temporary file in {}", dir.display()))?;
    let pending = super::interrupt::Pending::new(tmp.path());
    // held while the file is written: another process's cleanup leaves it alone
    let _lock = Lock::try_take_file(tmp.as_file()).ok().flatten();
    tmp.write_all(bytes)
        .and_then(|_| tmp.as_file().sync_all())
        .with_context(|| format!("cannot write {}", path.display()))?;
    super::interrupt::critical(|| {
        drop(pending);
        tmp.persist(path)
    })
    .map_err(|e| {
        anyhow::anyhow!(
            "cannot move the finished file to {}: {}",
            path.display(),
            e.error
        )
    })?;
    Ok(())
}

/// The folder `path` sits in (`.` for a bare name).
fn parent_of(path: &Path) -> &Path {
    path.parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."))
}

/// Refuses `out` when it names something other than a directory (a regular file, a link to one): checked before
/// any work by every subcommand that writes a directory.
pub fn check_out_dir(out: &Path) -> anyhow::Result<()> {
    match std::fs::metadata(out) {
        Ok(m) if !m.is_dir() => Err(crate::util::InputError::new(
            "out",
            out.display(),
            "names a file, not a directory (an output directory is written there)",
        )
        .into()),
        _ => Ok(()),
    }
}

/// The PID in `entry` if it is an unfinished output of `name` (`.NAME.partial-PID`, `.NAME.partial-PID.old`,
/// `.NAME.partial-PID.XXXXXX`).
fn partial_pid(entry: &str, name: &str) -> Option<u32> {
    let rest = entry.strip_prefix(&format!(".{name}.partial-"))?;
    let digits: String = rest.chars().take_while(|c| c.is_ascii_digit()).collect();
    let tail = &rest[digits.len()..];
    if digits.is_empty() || !(tail.is_empty() || tail.starts_with('.')) {
        return None;
    }
    digits.parse().ok()
}

/// Removes the unfinished outputs for `target` that processes no longer alive left beside it (a SIGKILL, a power
/// cut): `.NAME.partial-PID*` whose lock ([`Lock`]) is free and whose PID is gone. A `.NAME.partial-PID.old` — the old tree set aside by the
/// fallback of [`replace_dir`] — is moved back to `NAME` when `NAME` is missing, so that a kill between the
/// fallback's two renames never loses the old output. Returns what it removed or restored.
pub fn remove_stale_partials(target: &Path) -> Vec<PathBuf> {
    let (dir, name) = (parent_of(target), target.file_name());
    let Some(name) = name.map(|n| n.to_string_lossy().into_owned()) else {
        return Vec::new();
    };
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut done = Vec::new();
    let mut names: Vec<String> = entries
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    for entry in names {
        let Some(pid) = partial_pid(&entry, &name) else {
            continue;
        };
        let p = dir.join(&entry);
        // a held lock: a live run, perhaps in another PID namespace or on another host; a free lock and a PID
        // alive here: perhaps an older forcesweep's run (it took no lock) — neither is proven dead
        if pid == std::process::id() || locked_elsewhere(&p) || super::interrupt::process_alive(pid)
        {
            continue;
        }
        if entry.ends_with(".old") && std::fs::symlink_metadata(target).is_err() {
            if std::fs::rename(&p, target).is_ok() {
                done.push(p);
            }
            continue;
        }
        let removed = match std::fs::symlink_metadata(&p) {
            Ok(m) if m.is_dir() => std::fs::remove_dir_all(&p),
            Ok(_) => std::fs::remove_file(&p),
            Err(e) => Err(e),
        };
        if removed.is_ok() {
            done.push(p);
        }
    }
    done
}

/// Exchanges two existing paths atomically (Linux `renameat2(RENAME_EXCHANGE)`); `Ok(false)` where the system or
/// the filesystem cannot.
#[cfg(target_os = "linux")]
fn exchange(a: &Path, b: &Path) -> std::io::Result<bool> {
    use std::os::unix::ffi::OsStrExt;
    let ca = std::ffi::CString::new(a.as_os_str().as_bytes())?;
    let cb = std::ffi::CString::new(b.as_os_str().as_bytes())?;
    // SAFETY: two valid NUL-terminated paths relative to the working directory.
    let rc = unsafe {
        libc::syscall(
            libc::SYS_renameat2,
            libc::AT_FDCWD,
            ca.as_ptr(),
            libc::AT_FDCWD,
            cb.as_ptr(),
            libc::RENAME_EXCHANGE,
        )
    };
    if rc == 0 {
        return Ok(true);
    }
    let e = std::io::Error::last_os_error();
    match e.raw_os_error() {
        Some(libc::EINVAL) | Some(libc::ENOSYS) | Some(libc::EOPNOTSUPP) => Ok(false),
        _ => Err(e),
    }
}

#[cfg(not(target_os = "linux"))]
fn exchange(_: &Path, _: &Path) -> std::io::Result<bool> {
    Ok(false)
}

/// The test hook `FORCESWEEP_TEST_PAUSE_IN_PUBLISH=SECONDS`: a pause inside the publishing step (before the
/// exchange; between the fallback's two renames), so that a test can interrupt or kill a run exactly there.
fn test_pause() {
    if let Some(s) = std::env::var("FORCESWEEP_TEST_PAUSE_IN_PUBLISH")
        .ok()
        .and_then(|v| v.parse::<f64>().ok())
        .filter(|s| s.is_finite() && *s > 0.0)
    {
        eprintln!("test hook: pausing {s} s inside the publishing step");
        std::thread::sleep(std::time::Duration::from_secs_f64(s));
    }
}

/// Puts the finished directory `new` in place of `target`. With `target` absent, a rename. With `target`
/// present, an atomic exchange, after which `new` holds the old tree (the caller deletes it); where the exchange
/// is not available, the fallback renames `target` to `.NAME.partial-PID.old` and `new` to `target` — a kill
/// between leaves the old tree there, and [`remove_stale_partials`] moves it back. Returns where the old tree is
/// now. Run it inside [`super::interrupt::critical`].
pub fn replace_dir(new: &Path, target: &Path) -> anyhow::Result<Option<PathBuf>> {
    if std::fs::symlink_metadata(target).is_err() {
        std::fs::rename(new, target)
            .with_context(|| format!("cannot move the results to {}", target.display()))?;
        return Ok(None);
    }
    // FORCESWEEP_NO_EXCHANGE (tests) takes the fallback as a system without the exchange would
    let exchange_ok = std::env::var_os("FORCESWEEP_NO_EXCHANGE").is_none();
    if exchange_ok {
        test_pause();
    }
    if exchange_ok
        && exchange(new, target).with_context(|| format!("cannot replace {}", target.display()))?
    {
        return Ok(Some(new.to_path_buf()));
    }
    let name = target
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let old = parent_of(target).join(format!(".{name}.partial-{}.old", std::process::id()));
    std::fs::rename(target, &old)
        .with_context(|| format!("cannot move {} aside", target.display()))?;
    test_pause();
    std::fs::rename(new, target)
        .with_context(|| format!("cannot move the results to {}", target.display()))?;
    Ok(Some(old))
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}: already exists", .0.display())]
pub struct OutputExists(pub PathBuf);

/// An output directory written atomically: everything goes into a hidden sibling `.NAME.partial-PID` (removed by
/// an interrupt, and by the next run for `NAME` once this process is gone), which replaces the target only when
/// complete ([`replace_dir`]). An existing target is replaced only with `overwrite`.
pub struct AtomicDir {
    target: PathBuf,
    tmp: PathBuf,
    overwrite: bool,
    _pending: super::interrupt::Pending,
    /// Held from before the partial has its name until this value is dropped.
    _lock: Lock,
    /// Whether the tree at `tmp` stays when this value is dropped (a replaced tree that could not be deleted).
    keep_tmp: bool,
}

impl AtomicDir {
    pub fn create(target: &Path, overwrite: bool) -> anyhow::Result<AtomicDir> {
        check_out_dir(target)?;
        // first what dead runs left (it may move an old DIR back), then whether DIR may be written
        for p in remove_stale_partials(target) {
            eprintln!(
                "notice: {}: left by a process that no longer runs; cleaned up",
                p.display()
            );
        }
        if target.exists() && !overwrite {
            return Err(OutputExists(target.to_path_buf()).into());
        }
        let parent = parent_of(target);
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
        let pending = super::interrupt::Pending::new(&tmp);
        // a directory this user may not write names the output it was for
        let lock = create_locked_dir(&tmp)
            .map_err(|e| crate::util::InputError::new("out", target.display(), format!("{e:#}")))?;
        Ok(AtomicDir {
            target: target.to_path_buf(),
            tmp,
            overwrite,
            _pending: pending,
            _lock: lock,
            keep_tmp: false,
        })
    }

    /// Where to write the files.
    pub fn path(&self) -> &Path {
        &self.tmp
    }

    /// Moves the finished directory into place (an interrupt lands before or after, never between), then deletes
    /// the tree it replaced.
    pub fn commit(mut self) -> anyhow::Result<PathBuf> {
        type Old = Option<(PathBuf, super::interrupt::Pending)>;
        let old = super::interrupt::critical(|| -> anyhow::Result<Old> {
            if std::fs::symlink_metadata(&self.target).is_ok() && !self.overwrite {
                return Err(OutputExists(self.target.clone()).into());
            }
            check_out_dir(&self.target)?;
            // the replaced tree is removed by an interrupt from here on, like the partial
            Ok(replace_dir(&self.tmp, &self.target)?.map(|o| {
                let p = super::interrupt::Pending::new(&o);
                (o, p)
            }))
        })?;
        if let Some((o, _pending)) = old {
            // the new tree is in place: a replaced tree that cannot be deleted is a warning, not a failure; it
            // keeps its partial name, so the next run for the target removes it (or says again that it cannot)
            // FORCESWEEP_UNDELETABLE_REPLACED (tests): as if the replaced tree could not be deleted (root deletes
            // anything, so a test cannot make one)
            let removed = match std::env::var_os("FORCESWEEP_UNDELETABLE_REPLACED") {
                Some(_) => Err(std::io::Error::from(std::io::ErrorKind::PermissionDenied)),
                None => std::fs::remove_dir_all(&o),
            };
            if let Err(e) = removed {
                eprintln!(
                    "warning: {} is in place, but the tree it replaced could not be deleted ({e}); it is left \
                     as {} for the next run to remove",
                    self.target.display(),
                    o.display()
                );
                self.keep_tmp = true;
            }
        }
        Ok(self.target.clone())
    }
}

/// Creates the directory `path` already locked: made under a temporary name (`path` + `.creating`), locked, then
/// renamed (the lock follows the directory), so that no other process ever sees `path` itself unlocked.
fn create_locked_dir(path: &Path) -> anyhow::Result<Lock> {
    let mut creating = path.as_os_str().to_owned();
    creating.push(".creating");
    let creating = PathBuf::from(creating);
    if creating.exists() {
        std::fs::remove_dir_all(&creating)?;
    }
    let pending = super::interrupt::Pending::new(&creating);
    std::fs::create_dir(&creating).with_context(|| {
        format!(
            "cannot create {} (where the output is built)",
            path.display()
        )
    })?;
    let lock = Lock::try_take(&creating)
        .with_context(|| format!("cannot lock {}", creating.display()))?
        .ok_or_else(|| anyhow::anyhow!("{}: locked by another process", creating.display()))?;
    std::fs::rename(&creating, path)
        .with_context(|| format!("cannot create {}", path.display()))?;
    drop(pending);
    Ok(lock)
}

impl Drop for AtomicDir {
    fn drop(&mut self) {
        // an unfinished run leaves nothing behind (after an exchange, this is the replaced tree)
        if !self.keep_tmp && self.tmp.exists() {
            let _ = std::fs::remove_dir_all(&self.tmp);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn partial_names_carry_the_pid_of_their_own_target_only() {
        assert_eq!(partial_pid(".s.partial-123", "s"), Some(123));
        assert_eq!(partial_pid(".s.partial-123.old", "s"), Some(123));
        assert_eq!(partial_pid(".s.partial-123.AbC9x", "s"), Some(123));
        assert_eq!(partial_pid(".s.partial-12x", "s"), None);
        assert_eq!(partial_pid(".s.partial-", "s"), None);
        assert_eq!(partial_pid(".s2.partial-5", "s"), None);
        assert_eq!(partial_pid("s.partial", "s"), None);
    }

    #[test]
    fn stale_partials_of_dead_processes_go_and_an_old_tree_comes_back() {
        let dir = tempfile::tempdir().unwrap();
        // a process that has ended: its PID is free (and not reused within this test)
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let dead = child.id();
        child.wait().unwrap();
        let target = dir.path().join("out");
        let (new, old) = (
            dir.path().join(format!(".out.partial-{dead}")),
            dir.path().join(format!(".out.partial-{dead}.old")),
        );
        std::fs::create_dir_all(new.join("x")).unwrap();
        std::fs::create_dir(&old).unwrap();
        std::fs::write(old.join("OLD"), b"old").unwrap();
        let mine = dir
            .path()
            .join(format!(".out.partial-{}", std::process::id()));
        std::fs::create_dir(&mine).unwrap();
        let done = remove_stale_partials(&target);
        assert_eq!(done.len(), 2, "{done:?}");
        assert!(!new.exists() && !old.exists() && mine.exists());
        assert_eq!(std::fs::read(target.join("OLD")).unwrap(), b"old");
    }
}
