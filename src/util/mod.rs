//! Small helpers shared by every layer: parsing of numeric lists given on the command line, atomic output
//! ([`atomic`]), interrupts ([`interrupt`]), progress on stderr ([`progress`]) and provenance ([`provenance`]).
//! A leaf of the crate.

use anyhow::bail;

pub mod atomic;
pub mod budget;
pub mod interrupt;
pub mod json;
pub mod progress;
pub mod provenance;
pub use atomic::{check_out_dir, write_atomic, AtomicDir, OutputExists};

/// serde for `[f64; D]` of any D (serde itself implements fixed sizes only): a sequence of D numbers, and a
/// message naming D when a file has another count. Use with `#[serde(with = "crate::util::array")]`.
pub mod array {
    use serde::de::Error;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer, const D: usize>(a: &[f64; D], s: S) -> Result<S::Ok, S::Error> {
        a.as_slice().serialize(s)
    }

    pub fn deserialize<'de, De: Deserializer<'de>, const D: usize>(
        d: De,
    ) -> Result<[f64; D], De::Error> {
        let v = Vec::<f64>::deserialize(d)?;
        let got = v.len();
        v.try_into()
            .map_err(|_| De::Error::custom(format!("expected {D} numbers, got {got}")))
    }
}

/// A bad value of a named input, neutral about where it came from: the library names the key (`grid`, `at`,
/// `out`), and the command line shows it as its flag (`--grid`), a config file as its key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{key} {value}: {problem}")]
pub struct InputError {
    /// The key, as in a config file (`force-dir`); the flag is `--` and the key.
    pub key: &'static str,
    /// The value as given.
    pub value: String,
    /// What is wrong with it.
    pub problem: String,
}

impl InputError {
    pub fn new(key: &'static str, value: impl ToString, problem: impl ToString) -> InputError {
        InputError {
            key,
            value: value.to_string(),
            problem: problem.to_string(),
        }
    }

    /// An error met while reading the config-file key `key` (`arm`, `forces[0].at`): an input error shown as
    /// that key's value and problem, anything else behind the key.
    pub fn in_config(e: anyhow::Error, key: &str) -> anyhow::Error {
        match e.downcast_ref::<InputError>() {
            Some(ie) => anyhow::anyhow!("{key}: {}: {}", ie.value, ie.problem),
            None => anyhow::anyhow!("{key}: {e:#}"),
        }
    }

    /// The same message with the key shown as a command-line flag.
    pub fn as_flag(&self) -> String {
        format!("--{} {}: {}", self.key, self.value, self.problem)
    }
}

/// Parses `a,b,…` into finite numbers (`expected` of them, if given), for the key `key`.
pub fn numbers(
    key: &'static str,
    text: &str,
    expected: Option<usize>,
) -> Result<Vec<f64>, InputError> {
    let err = |p: String| InputError::new(key, text, p);
    let mut out = Vec::new();
    for (i, part) in text
        .split(',')
        .enumerate()
        .filter(|_| !text.trim().is_empty())
    {
        let part = part.trim();
        let v: f64 = part
            .parse()
            .map_err(|_| err(format!("entry {} ({part:?}) is not a number", i + 1)))?;
        if !v.is_finite() {
            return Err(err(format!(
                "entry {} ({part}) is not a finite number",
                i + 1
            )));
        }
        out.push(v);
    }
    match expected {
        Some(n) if out.len() != n => Err(err(format!("expected {n} values, got {}", out.len()))),
        _ => Ok(out),
    }
}

/// A TOML file's error on one line, naming the file, the line and the key: `study.toml: line 7, force.onset:
/// …` (toml's own text spans several lines with the source quoted). The key is the dotted path of the line's
/// `key =` under the last `[table]` above it, where the error points at one.
pub fn toml_error(origin: &str, text: &str, e: &toml::de::Error) -> String {
    let mut message = e.message().trim().replace('\n', " ");
    if message.contains("too large to fit") {
        message += " (TOML integers stop at 9223372036854775807: write a larger seed as text, \"18446744073709551615\")";
    }
    let Some(span) = e.span() else {
        return format!("{origin}: {message}");
    };
    let start = span.start.min(text.len());
    let line = text[..start].matches('\n').count() + 1;
    let line_text = text.lines().nth(line - 1).unwrap_or("");
    let table = text[..start].lines().rev().find_map(|l| {
        let l = l.trim();
        (l.starts_with('[') && l.ends_with(']'))
            .then(|| l.trim_matches(|c| c == '[' || c == ']').trim().to_string())
    });
    let key = line_text
        .split_once('=')
        .map(|(k, _)| k.trim().trim_matches('"').to_string())
        .filter(|k| !k.is_empty() && !k.starts_with('['));
    let path = match (table, key) {
        (Some(t), Some(k)) => format!("{t}.{k}"),
        (None, Some(k)) => k,
        (Some(t), None) => t,
        (None, None) => return format!("{origin}: line {line}: {message}"),
    };
    format!("{origin}: line {line}, {path}: {message}")
}

/// Parses `I/N` (shard I of N, 0 ≤ I < N) for the key `shard`.
pub fn parse_shard(text: &str) -> Result<(usize, usize), InputError> {
    let err = |p: &str| InputError::new("shard", text, p);
    let (i, n) = text
        .split_once('/')
        .ok_or_else(|| err("expected I/N, e.g. 0/4"))?;
    let i: usize = i
        .trim()
        .parse()
        .map_err(|_| err("I is not a whole number"))?;
    let n: usize = n
        .trim()
        .parse()
        .map_err(|_| err("N is not a whole number"))?;
    if n == 0 || i >= n {
        return Err(err("need 0 ≤ I < N"));
    }
    Ok((i, n))
}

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

/// Parses `X,Y,Z`.
pub fn parse_vec3(arg: &str, text: &str, what: &str) -> anyhow::Result<nalgebra::Vector3<f64>> {
    let v = parse_list(arg, text, Some(3), what)?;
    Ok(nalgebra::Vector3::new(v[0], v[1], v[2]))
}

/// Parses `X,Y`.
pub fn parse_vec2(arg: &str, text: &str, what: &str) -> anyhow::Result<nalgebra::Vector2<f64>> {
    let v = parse_list(arg, text, Some(2), what)?;
    Ok(nalgebra::Vector2::new(v[0], v[1]))
}

/// Reads the config file `path` as a `T`: a file that cannot be read is `--config FILE: cannot read`, a TOML error
/// names the file, the line and the key ([`toml_error`]). Returns it with the directory the file's paths are
/// relative to.
pub fn read_config_file<T: serde::de::DeserializeOwned>(
    path: &std::path::Path,
) -> anyhow::Result<(T, std::path::PathBuf)> {
    use anyhow::Context;
    let origin = path.display().to_string();
    let text = read_text_file(path, MAX_INPUT_FILE_BYTES)
        .with_context(|| format!("--config {origin}: cannot read"))?;
    let cfg = toml::from_str(&text).map_err(|e| anyhow::anyhow!(toml_error(&origin, &text, &e)))?;
    Ok((
        cfg,
        path.parent()
            .unwrap_or(std::path::Path::new(""))
            .to_path_buf(),
    ))
}

/// The largest input file (an arm or a config) forcesweep reads: 16 MiB, a hundred times the largest robot
/// description in common use. A longer file — or a device such as `/dev/zero` that never ends — is refused after
/// that many bytes, never read until memory runs out.
pub const MAX_INPUT_FILE_BYTES: u64 = 16 << 20;

/// Reads a text file of at most `max` bytes: the error says it is longer, not UTF-8, or cannot be opened, and names
/// no key (callers add the argument).
pub fn read_text_file(path: &std::path::Path, max: u64) -> std::io::Result<String> {
    use std::io::Read;
    let mut bytes = Vec::new();
    std::fs::File::open(path)?
        .take(max + 1)
        .read_to_end(&mut bytes)?;
    if bytes.len() as u64 > max {
        return Err(std::io::Error::other(format!(
            "longer than the {} MiB an input file may be",
            max >> 20
        )));
    }
    String::from_utf8(bytes).map_err(|e| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("not UTF-8 text: {e}"),
        )
    })
}

/// A number as a message shows it: as Rust writes it (`0.25`, `-30`), or in exponent form (`1e300`) where that
/// would run to more than 16 digits.
pub fn fmt_value(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-6..1e16).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        v.to_string()
    }
}

/// The largest joint value forcesweep takes (rad, or m for a prismatic joint): beyond it an angle is not resolved
/// to 10⁻¹² rad in f64 (at 10⁴ rad the spacing of f64 is 2·10⁻¹²), so sin and cos of it are noise; a value that
/// large is a typo, and is refused rather than evaluated.
pub const MAX_JOINT_VALUE: f64 = 1e4;

/// Refuses joint values `q` (given as `text` under `key`) beyond [`MAX_JOINT_VALUE`] in magnitude.
pub fn check_joint_values(key: &'static str, text: &str, q: &[f64]) -> Result<(), InputError> {
    match q.iter().position(|v| v.is_nan() || v.abs() > MAX_JOINT_VALUE) {
        Some(i) => Err(InputError::new(
            key,
            text,
            format!(
                "joint {} is {}: joint values must lie within ±{MAX_JOINT_VALUE} (rad, or m for a prismatic \
                 joint)",
                i + 1,
                fmt_value(q[i])
            ),
        )),
        None => Ok(()),
    }
}

/// A path given in a config file read from `dir`: a relative one is taken from `dir`.
pub fn path_beside(dir: &std::path::Path, p: std::path::PathBuf) -> std::path::PathBuf {
    match p.is_relative() && !dir.as_os_str().is_empty() {
        true => dir.join(p),
        false => p,
    }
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
    fn toml_errors_name_file_line_and_key_on_one_line() {
        let text = "dt = 0.001\n[force]\nonset = \"soon\"\n";
        let e = toml::from_str::<toml::Table>("x = = 1").unwrap_err();
        assert!(!toml_error("a.toml", "x = = 1", &e).contains('\n'));
        #[derive(serde::Deserialize, Debug)]
        #[allow(dead_code)]
        struct F {
            onset: f64,
        }
        #[derive(serde::Deserialize, Debug)]
        #[allow(dead_code)]
        struct C {
            dt: f64,
            force: F,
        }
        let e = toml::from_str::<C>(text).unwrap_err();
        let m = toml_error("study.toml", text, &e);
        assert!(m.starts_with("study.toml: line 3, force.onset: "), "{m}");
        assert!(!m.contains('\n'), "{m}");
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

    #[cfg(unix)]
    #[test]
    fn atomic_writes_follow_the_umask_like_plain_files() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        // a file created the ordinary way gets 0666 narrowed by this process's umask
        let plain = dir.path().join("plain");
        std::fs::write(&plain, b"x").unwrap();
        let want = std::fs::metadata(&plain).unwrap().permissions().mode() & 0o777;
        let p = dir.path().join("atomic.json");
        write_atomic(&p, b"{}").unwrap();
        let got = std::fs::metadata(&p).unwrap().permissions().mode() & 0o777;
        assert_eq!(
            got, want,
            "write_atomic gives {got:o}, a plain file {want:o}"
        );
        assert!(
            got & 0o044 != 0 || want & 0o044 == 0,
            "readable by others where the umask allows"
        );
    }
}
