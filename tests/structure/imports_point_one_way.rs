//! The modules of `src/` import one way: no circle among the files' modules (a module and its own submodules
//! aside, which Rust nests by design), and the top-level modules form the layers of `docs/architecture.md`, in
//! that order ([`LAYERS`]): a module imports only modules of the layers below its own. Paths are read from the code (`use crate::…`, `crate::…::f()`, `super::…`, brace groups
//! expanded) with comments and strings blanked, so a doc link does not count.

use crate::source;

use std::collections::{BTreeMap, BTreeSet};

/// The top-level modules of `src/`, by layer, the top first (as `docs/architecture.md` lists them): a module may
/// import only the modules of the layers below its own.
const LAYERS: &[&[&str]] = &[
    &["cli"],
    &["paper", "bench"],
    &["validate"],
    &["store"],
    &["sweep", "capability", "montecarlo"],
    &["render"],
    &["gpu"],
    &["sim"],
    &["spec"],
    &["cpu"],
    &["model", "colour"],
    &["util"],
];

/// The modules each module names, by module path.
type Graph = BTreeMap<String, BTreeSet<String>>;

fn ident_at(b: &[char], mut i: usize) -> (String, usize) {
    let mut s = String::new();
    while i < b.len() && (b[i].is_alphanumeric() || b[i] == '_' || b[i] == '*') {
        s.push(b[i]);
        i += 1;
    }
    (s, i)
}

fn skip_ws(b: &[char], mut i: usize) -> usize {
    while i < b.len() && b[i].is_whitespace() {
        i += 1;
    }
    i
}

/// The paths of a use tree starting at `i` (after a `::`), each prefixed with `prefix`.
fn tree(b: &[char], i: usize, prefix: Vec<String>, out: &mut Vec<Vec<String>>) -> usize {
    let i = skip_ws(b, i);
    if b.get(i) == Some(&'{') {
        let mut j = i + 1;
        loop {
            j = skip_ws(b, j);
            match b.get(j) {
                Some('}') => return j + 1,
                Some(',') => j += 1,
                None => return j,
                _ => j = tree(b, j, prefix.clone(), out),
            }
        }
    }
    let (name, mut j) = ident_at(b, i);
    let mut path = prefix;
    if !name.is_empty() && name != "self" && name != "*" {
        path.push(name);
    }
    if b.get(j) == Some(&':') && b.get(j + 1) == Some(&':') {
        j = tree(b, j + 2, path, out);
    } else {
        out.push(path);
    }
    j
}

/// Every module path named in `code` of module `module`, resolved to absolute segments.
fn named_paths(module: &str, code: &str) -> Vec<Vec<String>> {
    let b: Vec<char> = code.chars().collect();
    let here: Vec<String> = module
        .split("::")
        .filter(|s| !s.is_empty())
        .map(String::from)
        .collect();
    let mut out = Vec::new();
    for i in 0..b.len() {
        if i > 0 && (b[i - 1].is_alphanumeric() || b[i - 1] == '_' || b[i - 1] == ':') {
            continue;
        }
        let (word, mut j) = ident_at(&b, i);
        let mut base = match word.as_str() {
            "crate" => Vec::new(),
            "super" => here[..here.len().saturating_sub(1)].to_vec(),
            _ => continue,
        };
        while b.get(j) == Some(&':') && b.get(j + 1) == Some(&':') {
            let (next, k) = ident_at(&b, j + 2);
            if next != "super" {
                break;
            }
            base.pop();
            j = k;
        }
        if b.get(j) == Some(&':') && b.get(j + 1) == Some(&':') {
            tree(&b, j + 2, base, &mut out);
        }
    }
    out
}

/// The longest prefix of `path` that is a module.
fn resolve(path: &[String], modules: &BTreeSet<String>) -> Option<String> {
    (1..=path.len())
        .rev()
        .map(|k| path[..k].join("::"))
        .find(|m| modules.contains(m))
}

fn related(a: &str, b: &str) -> bool {
    a == b || a.starts_with(&format!("{b}::")) || b.starts_with(&format!("{a}::"))
}

/// The module graph of `src/`, and the graph of its top-level modules.
fn graphs() -> (Graph, Graph) {
    let sources = source::sources();
    let modules: BTreeSet<String> = sources.iter().map(|s| s.module.clone()).collect();
    let (mut files, mut top) = (Graph::new(), Graph::new());
    for s in sources.iter().filter(|s| !s.module.is_empty()) {
        for path in named_paths(&s.module, &s.code) {
            let Some(to) = resolve(&path, &modules) else {
                continue;
            };
            if !related(&s.module, &to) {
                files
                    .entry(s.module.clone())
                    .or_default()
                    .insert(to.clone());
            }
            let (a, b) = (first(&s.module), first(&to));
            if a != b {
                top.entry(a.to_string()).or_default().insert(b.to_string());
            }
        }
    }
    (files, top)
}

fn first(m: &str) -> &str {
    m.split("::").next().unwrap()
}

/// A circle of `g` if it has one, as the list of its modules.
fn find_cycle(g: &Graph) -> Option<Vec<String>> {
    fn visit(
        n: &str,
        g: &Graph,
        state: &mut BTreeMap<String, u8>,
        stack: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        state.insert(n.to_string(), 1);
        stack.push(n.to_string());
        for m in g.get(n).into_iter().flatten() {
            match state.get(m.as_str()).copied().unwrap_or(0) {
                1 => {
                    let at = stack.iter().position(|s| s == m).unwrap();
                    let mut c = stack[at..].to_vec();
                    c.push(m.clone());
                    return Some(c);
                }
                0 => {
                    if let Some(c) = visit(m, g, state, stack) {
                        return Some(c);
                    }
                }
                _ => {}
            }
        }
        stack.pop();
        state.insert(n.to_string(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for n in g.keys() {
        if state.get(n.as_str()).copied().unwrap_or(0) == 0 {
            if let Some(c) = visit(n, g, &mut state, &mut Vec::new()) {
                return Some(c);
            }
        }
    }
    None
}

fn no_module_imports_a_module_that_imports_it_back() {
    let (files, _) = graphs();
    assert!(files.len() > 20, "the reader found the modules: {files:?}");
    if let Some(c) = find_cycle(&files) {
        panic!("import circle between modules: {}", c.join(" → "));
    }
}

fn the_top_level_modules_form_layers() {
    let (_, top) = graphs();
    if let Some(c) = find_cycle(&top) {
        panic!("import circle between top-level modules: {}", c.join(" → "));
    }
    // the leaves stay leaves
    for leaf in ["util", "model", "colour"] {
        let deps: Vec<_> = top
            .get(leaf)
            .into_iter()
            .flatten()
            .filter(|d| *d != "util")
            .collect();
        assert!(
            deps.is_empty(),
            "{leaf} should import nothing of the crate but util, imports {deps:?}"
        );
    }
    // the drivers never name the command line, and the sweep and capability drivers never name the GPU
    for (m, deps) in &top {
        if m != "cli" {
            assert!(!deps.contains("cli"), "{m} imports cli");
        }
    }
    for driver in ["sweep", "capability"] {
        assert!(
            !top[driver].contains("gpu"),
            "the {driver} driver imports gpu: {:?}",
            top[driver]
        );
    }
}

/// The layer of a top-level module (0 at the top).
fn layer(m: &str) -> Option<usize> {
    LAYERS.iter().position(|l| l.contains(&m))
}

fn the_top_level_modules_keep_their_layers_order() {
    let (_, top) = graphs();
    let mut wrong = Vec::new();
    for (m, deps) in &top {
        let Some(lm) = layer(m) else {
            wrong.push(format!("{m} is in no layer of LAYERS"));
            continue;
        };
        for d in deps {
            match layer(d) {
                Some(ld) if ld > lm => {}
                Some(_) => wrong.push(format!(
                    "{m} (layer {lm}) imports {d}, which is not below it"
                )),
                None => wrong.push(format!("{d} is in no layer of LAYERS")),
            }
        }
    }
    assert!(top.len() >= 10, "the reader found the layers: {top:?}");
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

fn the_layer_check_refuses_an_upward_import() {
    assert!(layer("montecarlo").unwrap() < layer("render").unwrap());
    assert!(layer("render").unwrap() > layer("store").unwrap());
    assert_eq!(layer("nothing"), None);
}

/// Outside `src/model/`, arms are read through the seam (`model::load`, `load_planar`, `load_spatial`) and never
/// through a format's own reader or its parser crate.
fn arms_are_read_through_the_seam() {
    let mut wrong = Vec::new();
    for s in source::sources() {
        if first(&s.module) == "model" {
            continue;
        }
        for word in [
            "urdf_rs",
            "load::urdf",
            "load::planar",
            "from_toml_file",
            "from_toml_str",
        ] {
            if s.code.contains(word) {
                wrong.push(format!("{}: {word}", s.path.display()));
            }
        }
    }
    assert!(
        wrong.is_empty(),
        "arms read outside the seam:\n{}",
        wrong.join("\n")
    );
}

fn the_reader_expands_paths_and_the_check_finds_a_planted_circle() {
    let code = "use crate::{cpu::ik::{Grid, Axis}, model};\nuse super::super::x::Y;\nfn f() { crate::gpu::sweep::run(); }";
    let paths = named_paths("a::b::c", code);
    let joined: Vec<String> = paths.iter().map(|p| p.join("::")).collect();
    assert_eq!(
        joined,
        [
            "cpu::ik::Grid",
            "cpu::ik::Axis",
            "model",
            "a::x::Y",
            "gpu::sweep::run"
        ]
    );
    let mut g = Graph::new();
    g.entry("a".into()).or_default().insert("b".into());
    g.entry("b".into()).or_default().insert("c".into());
    assert!(find_cycle(&g).is_none());
    g.entry("c".into()).or_default().insert("a".into());
    assert_eq!(find_cycle(&g).unwrap(), ["a", "b", "c", "a"]);
    // a doc comment naming a module is not an import
    let blanked =
        source::blank_comments_and_strings("/// see [`crate::gpu`]\nlet s = \"crate::cli\";");
    assert!(named_paths("x", &blanked).is_empty());
}

crate::common::tests!(
    cpu: [
        no_module_imports_a_module_that_imports_it_back,
        the_top_level_modules_form_layers,
        the_top_level_modules_keep_their_layers_order,
        the_layer_check_refuses_an_upward_import,
        arms_are_read_through_the_seam,
        the_reader_expands_paths_and_the_check_finds_a_planted_circle,
    ],
    gpu: [
    ],
);
