//! The documentation cannot drift from the program: every ```sh block of `README.md`, `CONTRIBUTING.md` and
//! `docs/*.md` is read here. Every forcesweep command in it (`forcesweep ARGS` or `cargo run --release -- ARGS`)
//! is parsed by the command line's own parser, and every block is **run**, command by command, in a scratch
//! directory that sees the repository's folders — except a block right after a `<!-- not run: REASON -->` line,
//! whose commands (a long job, an install, a cluster) are parsed only and must be one of the programs listed in
//! [`NOT_RUN_PROGRAMS`]. Nothing in the repository's code, docs or scripts points outside it.

use std::path::{Path, PathBuf};

use clap::Parser;

/// The programs a not-run block may call besides forcesweep (they install things, need a cluster or run the whole
/// suite: CI runs them itself).
const NOT_RUN_PROGRAMS: &[&str] = &[
    "cargo",
    "bash",
    "pip",
    "python",
    "python3",
    "sudo",
    "scripts/slurm-array.sh",
    "parallel",
];

/// The repository's folders a documented command may read (linked into the scratch directory).
const FOLDERS: &[&str] = &["examples", "robots", "docs", "scripts", "python", "peers"];

/// One ```sh block: where it is, whether it is run, and its commands (continuations joined, comments dropped).
#[derive(Debug, PartialEq)]
struct Block {
    file: String,
    line: usize,
    run: bool,
    commands: Vec<String>,
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The documentation files: README.md, CONTRIBUTING.md and docs/*.md, sorted.
fn doc_files() -> Vec<PathBuf> {
    let mut files = vec![root().join("README.md"), root().join("CONTRIBUTING.md")];
    let mut docs: Vec<PathBuf> = std::fs::read_dir(root().join("docs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "md"))
        .collect();
    docs.sort();
    files.extend(docs);
    files
}

/// The ```sh blocks of a Markdown text.
fn blocks(file: &str, text: &str) -> Vec<Block> {
    let lines: Vec<&str> = text.lines().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < lines.len() {
        if lines[i].trim() != "```sh" {
            i += 1;
            continue;
        }
        let before = lines[..i].iter().rev().find(|l| !l.trim().is_empty());
        let run = !before.is_some_and(|l| l.trim().starts_with("<!-- not run:"));
        let start = i + 1;
        let mut j = start;
        while j < lines.len() && lines[j].trim() != "```" {
            j += 1;
        }
        let mut commands = Vec::new();
        let mut pending = String::new();
        for l in &lines[start..j] {
            let l = l.trim();
            if pending.is_empty() && (l.is_empty() || l.starts_with('#')) {
                continue;
            }
            match l.strip_suffix('\\') {
                Some(head) => pending += &format!("{} ", head.trim()),
                None => {
                    commands.push(format!("{pending}{l}"));
                    pending.clear();
                }
            }
        }
        out.push(Block {
            file: file.to_string(),
            line: i + 1,
            run,
            commands,
        });
        i = j + 1;
    }
    out
}

fn all_blocks() -> Vec<Block> {
    doc_files()
        .iter()
        .flat_map(|p| {
            let name = p.strip_prefix(root()).unwrap().display().to_string();
            blocks(&name, &std::fs::read_to_string(p).unwrap())
        })
        .collect()
}

/// The words of a command after its leading `NAME=value` assignments, without a trailing `# comment`.
fn words(command: &str) -> Vec<String> {
    let words = shlex::split(command).unwrap_or_else(|| panic!("cannot split {command:?}"));
    words
        .into_iter()
        .skip_while(|w| {
            w.split_once('=').is_some_and(|(k, _)| {
                !k.is_empty() && k.chars().all(|c| c.is_ascii_uppercase() || c == '_')
            })
        })
        .take_while(|w| !w.starts_with('#'))
        .collect()
}

/// The arguments of a forcesweep command (after `forcesweep`, `cargo run --release --`, or the shard count and
/// directory of `scripts/slurm-array.sh`), or None for another program.
fn forcesweep_args(command: &str) -> Option<Vec<String>> {
    let words = words(command);
    let skip = match words.first().map(String::as_str) {
        Some("forcesweep") => 1,
        Some("cargo") if words.len() >= 4 && words[1..4] == ["run", "--release", "--"] => 4,
        Some("scripts/slurm-array.sh") if words.len() > 3 => 3,
        _ => return None,
    };
    Some(words[skip..].to_vec())
}

/// Every forcesweep command of every block parses; a not-run block's other commands are programs of
/// [`NOT_RUN_PROGRAMS`], and a run block holds forcesweep commands only.
fn every_documented_command_parses() {
    let blocks = all_blocks();
    let mut wrong = Vec::new();
    let mut parsed = 0;
    for b in &blocks {
        for c in &b.commands {
            let program = words(c).first().cloned().unwrap_or_default();
            match forcesweep_args(c) {
                Some(_) if b.run && program != "forcesweep" && program != "cargo" => wrong.push(format!(
                    "{}:{}: {c}: a run block holds forcesweep commands only (mark the block <!-- not run: … -->)",
                    b.file, b.line
                )),
                Some(args) => {
                    let argv = std::iter::once("forcesweep".to_string()).chain(args);
                    if let Err(e) = forcesweep::cli::Cli::try_parse_from(argv) {
                        let first = e.to_string().lines().next().unwrap_or("").to_string();
                        wrong.push(format!("{}:{}: {c}: {first}", b.file, b.line));
                    }
                    parsed += 1;
                }
                None if b.run => wrong.push(format!(
                    "{}:{}: {c}: a run block holds forcesweep commands only (mark the block <!-- not run: … -->)",
                    b.file, b.line
                )),
                None => {
                    if !NOT_RUN_PROGRAMS.contains(&program.as_str()) {
                        wrong.push(format!("{}:{}: {c}: {program} is not a known program", b.file, b.line));
                    }
                }
            }
        }
    }
    assert!(parsed >= 60, "the reader found the commands ({parsed})");
    assert!(
        wrong.is_empty(),
        "documented commands that do not parse:\n{}",
        wrong.join("\n")
    );
}

/// The reader finds the blocks, their marks, continuations and comments.
fn the_reader_reads_blocks_marks_and_continuations() {
    let text = "x\n```sh\n# c\nforcesweep eval --arm paper \\\n  --q 1,2,3,4\n```\n\n<!-- not run: long -->\n\n```sh\ncargo test --release\n```\n```toml\na = 1\n```\n";
    assert_eq!(
        blocks("f.md", text),
        [
            Block {
                file: "f.md".into(),
                line: 2,
                run: true,
                commands: vec!["forcesweep eval --arm paper --q 1,2,3,4".into()],
            },
            Block {
                file: "f.md".into(),
                line: 10,
                run: false,
                commands: vec!["cargo test --release".into()],
            },
        ]
    );
    assert_eq!(
        forcesweep_args("cargo run --release -- info --arm panda   # the chain"),
        Some(vec!["info".into(), "--arm".into(), "panda".into()])
    );
    assert_eq!(forcesweep_args("pip install ./python"), None);
    assert_eq!(
        forcesweep_args("A=1 B_C=x scripts/slurm-array.sh 4 out sweep --grid 8"),
        Some(vec!["sweep".into(), "--grid".into(), "8".into()])
    );
    assert_eq!(
        words("RUSTDOCFLAGS=\"-D warnings\" cargo doc"),
        ["cargo", "doc"]
    );
}

/// The files of the repository that hold code, docs or scripts (tracked by git, or new and not ignored).
fn repository_files() -> Vec<PathBuf> {
    let out = std::process::Command::new("git")
        .args(["ls-files", "--cached", "--others", "--exclude-standard"])
        .current_dir(root())
        .output()
        .expect("git runs");
    assert!(out.status.success(), "git ls-files");
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .filter(|f| {
            [".rs", ".md", ".py", ".pyi", ".wgsl", ".sh", ".toml", ".cff"]
                .iter()
                .any(|x| f.ends_with(x))
                || f.starts_with(".ci/")
        })
        .map(|f| root().join(f))
        .filter(|p| p.exists())
        .collect()
}

/// Nothing in `src/`, the docs, the tests, the Python module, the examples, the peers or the scripts points at a
/// file outside the repository (the folder beside a checkout, which a clone does not have).
fn nothing_in_the_repository_points_outside_it() {
    let files = repository_files();
    assert!(
        files.len() > 100,
        "the reader found the files ({})",
        files.len()
    );
    let needles = [
        ["..", "/shared"].concat(),
        ["shared", "/paper"].concat(),
        ["shared", "/spatial"].concat(),
        ["shared", "/peers"].concat(),
        ["shared", "/robots"].concat(),
        ["source-", "paper.txt"].concat(),
    ];
    let mut wrong = Vec::new();
    for p in &files {
        let text = std::fs::read_to_string(p).unwrap_or_default();
        for (k, line) in text.lines().enumerate() {
            if needles.iter().any(|n| line.contains(n.as_str())) {
                wrong.push(format!("{}:{}: {}", p.display(), k + 1, line.trim()));
            }
        }
    }
    assert!(
        wrong.is_empty(),
        "references outside the repository:\n{}",
        wrong.join("\n")
    );
}

/// Every "Rust X or newer" / "Rust X+" in the docs and the Python crate's rust-version is Cargo.toml's
/// rust-version, the one CI builds with (`.ci/run`).
fn the_docs_state_cargos_minimum_rust_version() {
    let msrv = env!("CARGO_PKG_RUST_VERSION");
    assert!(!msrv.is_empty(), "Cargo.toml states a rust-version");
    let mut stated = Vec::new();
    for p in doc_files() {
        let text = std::fs::read_to_string(&p).unwrap();
        for (i, _) in text.match_indices("Rust 1.") {
            let v: String = text[i + 5..]
                .chars()
                .take_while(|c| c.is_ascii_digit() || *c == '.')
                .collect();
            stated.push((p.display().to_string(), v.trim_end_matches('.').to_string()));
        }
    }
    let python = std::fs::read_to_string(root().join("python/Cargo.toml")).unwrap();
    assert!(
        python.contains(&format!("rust-version = \"{msrv}\"")),
        "python/Cargo.toml's rust-version is not {msrv}"
    );
    assert!(
        stated.iter().any(|(f, _)| f.ends_with("README.md")),
        "the README states the version"
    );
    for (f, v) in &stated {
        assert_eq!(v, msrv, "{f} states Rust {v}, Cargo.toml {msrv}");
    }
}

/// A scratch directory in which the repository's folders are visible, as they are from its root.
fn scratch() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    for f in FOLDERS {
        std::os::unix::fs::symlink(root().join(f), dir.path().join(f)).unwrap();
    }
    dir
}

/// Every command of every run block runs, from a scratch directory, and exits 0 (the GPU path on lavapipe in CI).
fn every_documented_command_runs() {
    let dir = scratch();
    let mut ran = 0;
    for b in all_blocks().iter().filter(|b| b.run) {
        for c in &b.commands {
            let args = forcesweep_args(c).expect("a run block holds forcesweep commands");
            let t = std::time::Instant::now();
            let out = run_in(dir.path(), &args);
            eprintln!(
                "{:>6.1} s  {}:{}: {c}",
                t.elapsed().as_secs_f64(),
                b.file,
                b.line
            );
            assert!(
                out.status.success(),
                "{}:{}: `{c}` exited {:?}:\n{}",
                b.file,
                b.line,
                out.status.code(),
                String::from_utf8_lossy(&out.stderr)
            );
            ran += 1;
        }
    }
    assert!(ran >= 50, "the documented commands ran ({ran})");
}

fn run_in(dir: &Path, args: &[String]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_forcesweep"))
        .args(args)
        .current_dir(dir)
        .env("NODEVICE_SELECT", "1")
        .output()
        .expect("runs the binary")
}

crate::common::tests!(
    cpu: [
        every_documented_command_parses,
        the_reader_reads_blocks_marks_and_continuations,
        nothing_in_the_repository_points_outside_it,
        the_docs_state_cargos_minimum_rust_version,
    ],
    gpu: [
        every_documented_command_runs,
    ],
);
