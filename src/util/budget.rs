//! What a run will need, checked before it starts: the memory it will hold against the memory available
//! (the least of `MemAvailable` of /proc/meminfo, the process's `ulimit -v` and `ulimit -d`, and its cgroup's
//! memory limit: [`memory_available`]), the bytes it will write against the free space of its output's filesystem
//! (statvfs), the files it will hold open against the process's limit, and the steps of a closed loop against a
//! fixed ceiling. Each driver computes its run's [`Needs`] in one function, so that the numbers in a refusal and
//! the numbers checked are the same; [`Needs::check`] refuses with one line naming the input that set the size,
//! what the run would need and what there is.
//!
//! The estimates are upper bounds of the run's own buffers (results, writers, statistics), not of the process:
//! they exist to refuse the impossible (a grid of 10¹⁸ cells, 10¹² rollouts) in well under a second, not to
//! predict a peak to the megabyte.

use std::path::Path;

use super::InputError;

/// Most integration steps one closed-loop run may take (duration / dt): 10⁹ steps are about six hours of the
/// f64 loop here; a run longer than that is a typo (`dt = 1e-300`, `duration = 1e12`) more often than a plan.
pub const MAX_STEPS: f64 = 1e9;

/// Most links of an arm (`paper:N`, a TOML arm file): the f64 paths hold n×n matrices and take O(n³) steps per
/// evaluation, so 1024 links are about 50 MB and a second per evaluation.
pub const MAX_ARM_LINKS: usize = 1024;

/// What a run will hold and write, in bytes, and how many files it keeps open at once.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Needs {
    pub memory: u64,
    pub disk: u64,
    pub open_files: u64,
}

impl Needs {
    /// The needs of two runs one after the other in the same output (memory: the larger; disk: both).
    pub fn then(self, other: Needs) -> Needs {
        Needs {
            memory: self.memory.max(other.memory),
            disk: self.disk.saturating_add(other.disk),
            open_files: self.open_files.max(other.open_files),
        }
    }

    /// Refuses the run when it would need more memory than is available, more disk space than `out`'s
    /// filesystem has free (with `out`) or more open files than the process may hold. The error names `key`
    /// with `value` (the input that set the size) and says what `what` (`the sweep`) would need and what there is.
    pub fn check(
        &self,
        key: &'static str,
        value: impl ToString,
        what: &str,
        out: Option<&Path>,
    ) -> Result<(), InputError> {
        let err = |p: String| InputError::new(key, value.to_string(), p);
        if let Some((avail, bound)) = memory_available() {
            if self.memory > avail {
                return Err(err(format!(
                    "{what} would hold {} in memory, {} is available ({bound})",
                    bytes(self.memory),
                    bytes(avail)
                )));
            }
        }
        if let Some(out) = out {
            if let Some((free, fs)) = disk_free(out) {
                if self.disk > free {
                    return Err(err(format!(
                        "{what} would write {} into {}, {} is free there ({})",
                        bytes(self.disk),
                        out.display(),
                        bytes(free),
                        fs.display()
                    )));
                }
            }
        }
        if let Some(limit) = open_file_limit() {
            // leave room for the binary's own descriptors (stdio, the GPU driver, temporary files)
            let room = limit.saturating_sub(64);
            if self.open_files > room {
                return Err(err(format!(
                    "{what} would keep {} files open at once, the process may open {limit} (ulimit -n)",
                    self.open_files
                )));
            }
        }
        Ok(())
    }
}

/// `a · b · …` in u64, saturating (a size that overflows is refused as "more than there is").
pub fn product(factors: &[u64]) -> u64 {
    factors.iter().fold(1u64, |acc, &f| acc.saturating_mul(f))
}

/// The memory a new allocation may still take, and what bounds it: the least of the memory available without
/// swapping (`MemAvailable`), the process's address-space and data limits (`RLIMIT_AS`, `RLIMIT_DATA`: `ulimit
/// -v`, `ulimit -d`) less what it already maps, and its cgroup's limit (v2 `memory.max`, v1
/// `memory.limit_in_bytes`) less the cgroup's usage. `None` where none is known (not Linux): then nothing is
/// refused for memory.
pub fn memory_available() -> Option<(u64, &'static str)> {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let candidates = [
        (
            std::fs::read_to_string("/proc/meminfo")
                .ok()
                .and_then(|t| kib_field(&t, "MemAvailable:")),
            "MemAvailable of /proc/meminfo",
        ),
        (cgroup_room(), "the memory limit of the process's cgroup"),
    ];
    candidates
        .into_iter()
        .chain(process_limits(&status))
        .filter_map(|(v, why)| v.map(|v| (v, why)))
        .min_by_key(|&(v, _)| v)
}

/// A `Name:   123 kB` field of a /proc file, in bytes.
fn kib_field(text: &str, name: &str) -> Option<u64> {
    text.lines()
        .find_map(|l| l.strip_prefix(name))
        .and_then(|rest| rest.trim().strip_suffix("kB"))
        .and_then(|kb| kb.trim().parse::<u64>().ok())
        .map(|kb| kb.saturating_mul(1024))
}

/// What the process's address-space and data limits leave beyond what it maps (`status`: /proc/self/status).
#[cfg(unix)]
fn process_limits(status: &str) -> [(Option<u64>, &'static str); 2] {
    [
        (
            rlimit_room(libc::RLIMIT_AS, kib_field(status, "VmSize:")),
            "the process's address-space limit, ulimit -v",
        ),
        (
            rlimit_room(libc::RLIMIT_DATA, kib_field(status, "VmData:")),
            "the process's data limit, ulimit -d",
        ),
    ]
}

#[cfg(not(unix))]
fn process_limits(_status: &str) -> [(Option<u64>, &'static str); 2] {
    [(None, ""), (None, "")]
}

#[cfg(all(target_os = "linux", target_env = "gnu"))]
type Resource = libc::__rlimit_resource_t;
#[cfg(all(unix, not(all(target_os = "linux", target_env = "gnu"))))]
type Resource = libc::c_int;

/// What a soft resource limit leaves beyond `used` (None where unlimited or unknown).
#[cfg(unix)]
fn rlimit_room(resource: Resource, used: Option<u64>) -> Option<u64> {
    let mut lim = std::mem::MaybeUninit::<libc::rlimit>::zeroed();
    // SAFETY: `lim` points to writable memory of the struct's size.
    if unsafe { libc::getrlimit(resource, lim.as_mut_ptr()) } != 0 {
        return None;
    }
    // SAFETY: getrlimit returned 0, so it filled the struct.
    let lim = unsafe { lim.assume_init() };
    if lim.rlim_cur == libc::RLIM_INFINITY {
        return None;
    }
    #[allow(clippy::unnecessary_cast)] // rlim_t's width differs between platforms
    Some((lim.rlim_cur as u64).saturating_sub(used.unwrap_or(0)))
}

/// What the process's cgroup leaves: v2 `memory.max − memory.current`, or v1 `memory.limit_in_bytes −
/// memory.usage_in_bytes` (None where unlimited or not mounted).
fn cgroup_room() -> Option<u64> {
    let groups = std::fs::read_to_string("/proc/self/cgroup").ok()?;
    let read = |p: String| -> Option<u64> { std::fs::read_to_string(p).ok()?.trim().parse().ok() };
    for line in groups.lines() {
        let mut parts = line.splitn(3, ':');
        let (_, controllers, path) = (parts.next()?, parts.next()?, parts.next()?);
        let (limit, usage) = if controllers.is_empty() {
            let dir = format!("/sys/fs/cgroup{path}");
            (
                read(format!("{dir}/memory.max")),
                read(format!("{dir}/memory.current")),
            )
        } else if controllers.split(',').any(|c| c == "memory") {
            let dir = format!("/sys/fs/cgroup/memory{path}");
            (
                read(format!("{dir}/memory.limit_in_bytes")),
                read(format!("{dir}/memory.usage_in_bytes")),
            )
        } else {
            continue;
        };
        // v2 writes "max" (not a number) and v1 a page-rounded 2⁶³ where there is no limit
        if let Some(limit) = limit.filter(|&l| l < 1 << 62) {
            return Some(limit.saturating_sub(usage.unwrap_or(0)));
        }
    }
    None
}

/// The bytes free to an unprivileged writer on the filesystem that will hold `path` (the nearest existing
/// ancestor's), and that ancestor; `None` where it cannot be asked.
pub fn disk_free(path: &Path) -> Option<(u64, std::path::PathBuf)> {
    let abs = if path.is_absolute() {
        path.to_path_buf()
    } else {
        std::env::current_dir().ok()?.join(path)
    };
    let existing = abs.ancestors().find(|p| p.exists())?.to_path_buf();
    statvfs_free(&existing).map(|free| (free, existing))
}

#[cfg(unix)]
fn statvfs_free(path: &Path) -> Option<u64> {
    use std::os::unix::ffi::OsStrExt;
    let c = std::ffi::CString::new(path.as_os_str().as_bytes()).ok()?;
    let mut st = std::mem::MaybeUninit::<libc::statvfs>::zeroed();
    // SAFETY: `c` is a NUL-terminated path and `st` points to writable memory of the struct's size.
    let rc = unsafe { libc::statvfs(c.as_ptr(), st.as_mut_ptr()) };
    if rc != 0 {
        return None;
    }
    // SAFETY: statvfs returned 0, so it filled the struct.
    let st = unsafe { st.assume_init() };
    #[allow(clippy::unnecessary_cast)] // the field types differ between platforms
    Some((st.f_bavail as u64).saturating_mul(st.f_frsize as u64))
}

#[cfg(not(unix))]
fn statvfs_free(_path: &Path) -> Option<u64> {
    None
}

/// The soft limit on open files of this process (`ulimit -n`).
#[cfg(unix)]
fn open_file_limit() -> Option<u64> {
    let mut lim = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: `lim` is a valid rlimit to write into.
    let rc = unsafe { libc::getrlimit(libc::RLIMIT_NOFILE, &mut lim) };
    #[allow(clippy::unnecessary_cast)]
    (rc == 0 && lim.rlim_cur != libc::RLIM_INFINITY).then_some(lim.rlim_cur as u64)
}

#[cfg(not(unix))]
fn open_file_limit() -> Option<u64> {
    None
}

/// A byte count for people: `812 B`, `3.2 MB`, `560.0 GB` (SI units, as `df -H` prints them).
pub fn bytes(b: u64) -> String {
    const UNITS: [&str; 7] = ["B", "kB", "MB", "GB", "TB", "PB", "EB"];
    if b == u64::MAX {
        return "more than 18 EB".into();
    }
    let mut v = b as f64;
    let mut u = 0;
    while v >= 1000.0 && u + 1 < UNITS.len() {
        v /= 1000.0;
        u += 1;
    }
    if u == 0 {
        format!("{b} B")
    } else {
        format!("{v:.1} {}", UNITS[u])
    }
}

/// A number as a message shows it: `0.001`, `1e-300`, `1e12` (plain up to 12 characters, else the shorter of
/// the plain and the exponent forms, so that `1e-300` is not printed with 300 zeros).
pub fn number(v: f64) -> String {
    let plain = v.to_string();
    if plain.len() <= 12 {
        return plain;
    }
    let exp = format!("{v:e}");
    if exp.len() < plain.len() {
        exp
    } else {
        plain
    }
}

/// The steps of a closed loop of `duration` seconds at `dt` (both finite and positive, checked by the caller),
/// refused past [`MAX_STEPS`] under `key` with `value` (the input that made it long: `dt = 1e-300`).
pub fn steps(
    key: &'static str,
    value: impl ToString,
    duration: f64,
    dt: f64,
) -> Result<u64, InputError> {
    let s = (duration / dt).ceil();
    if s.is_nan() || s > MAX_STEPS {
        return Err(InputError::new(
            key,
            value.to_string(),
            format!(
                "duration / dt = {} steps, more than the {MAX_STEPS:e} one run may take (a longer dt or a shorter duration)",
                number(s)
            ),
        ));
    }
    Ok(s as u64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn byte_counts_read_as_people_write_them() {
        assert_eq!(bytes(812), "812 B");
        assert_eq!(bytes(3_200_000), "3.2 MB");
        assert_eq!(bytes(560_000_000_000), "560.0 GB");
        assert_eq!(bytes(u64::MAX), "more than 18 EB");
    }

    #[test]
    fn numbers_in_messages_stay_short() {
        assert_eq!(number(1e-300), "1e-300");
        assert_eq!(number(1e12), "1e12");
        assert_eq!(number(0.001), "0.001");
        assert_eq!(number(2.5), "2.5");
    }

    #[test]
    fn sizes_saturate_instead_of_wrapping() {
        assert_eq!(product(&[1 << 40, 1 << 40]), u64::MAX);
        assert_eq!(product(&[3, 4, 5]), 60);
    }

    #[test]
    fn the_impossible_is_refused_and_the_possible_is_not() {
        let dir = tempfile::tempdir().unwrap();
        let small = Needs {
            memory: 1 << 20,
            disk: 1 << 20,
            open_files: 4,
        };
        small
            .check("grid", 8, "the sweep", Some(&dir.path().join("new/deeper")))
            .unwrap();
        let disk = Needs {
            disk: u64::MAX,
            ..small
        };
        let e = disk
            .check("grid", 100000, "the sweep", Some(dir.path()))
            .unwrap_err();
        assert_eq!(e.key, "grid");
        assert!(e.problem.contains("would write more than 18 EB"), "{e}");
        assert!(e.problem.contains("free there"), "{e}");
        if memory_available().is_some() {
            let mem = Needs {
                memory: u64::MAX,
                ..small
            };
            let e = mem.check("body", 7, "the sweep", None).unwrap_err();
            assert!(
                e.problem.contains("in memory") && e.problem.contains("available"),
                "{e}"
            );
        }
    }

    #[test]
    fn steps_past_the_ceiling_are_refused() {
        assert_eq!(steps("dt", 1e-3, 5.0, 1e-3).unwrap(), 5000);
        assert!(steps("dt", 1e-300, 1.0, 1e-300).is_err());
        assert!(steps("duration", 1e12, 1e12, 1e-3).is_err());
    }
}
