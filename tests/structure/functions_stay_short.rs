//! No function in `src/` or `shaders/` is longer than 80 lines (from `fn` to its closing brace), in Rust or WGSL:
//! long functions are split into named steps. Data tables are constants, not functions, and do not count. The
//! reader finds a body whatever the signature holds (array types with `;`, generics, where clauses).

use crate::source;

/// The longest a function may be, in lines.
const MAX_LINES: usize = 80;

/// (name, first line, lines) of every function with a body in `code`.
fn functions(code: &str) -> Vec<(String, usize, usize)> {
    let b: Vec<char> = code.chars().collect();
    let line_of = |i: usize| b[..i].iter().filter(|&&c| c == '\n').count() + 1;
    let mut out = Vec::new();
    let mut i = 0;
    while i + 3 < b.len() {
        let word_start = i == 0 || !(b[i - 1].is_alphanumeric() || b[i - 1] == '_');
        if !(word_start && b[i] == 'f' && b[i + 1] == 'n' && b[i + 2].is_whitespace()) {
            i += 1;
            continue;
        }
        let mut j = i + 3;
        while b[j].is_whitespace() {
            j += 1;
        }
        let name: String = b[j..]
            .iter()
            .take_while(|c| c.is_alphanumeric() || **c == '_')
            .collect();
        // the body: the first `{` outside brackets and parentheses, unless a `;` outside them comes first (a
        // declaration without a body); `[(&A, &B); 2]` in a signature is inside brackets
        let (mut k, mut nest) = (j, 0i32);
        while k < b.len() && !(nest == 0 && (b[k] == '{' || b[k] == ';')) {
            match b[k] {
                '(' | '[' => nest += 1,
                ')' | ']' => nest -= 1,
                _ => {}
            }
            k += 1;
        }
        if k >= b.len() || b[k] == ';' || name.is_empty() {
            i = k.max(i + 1);
            continue;
        }
        let (mut depth, mut end) = (0usize, k);
        for (e, &c) in b.iter().enumerate().skip(k) {
            if c == '{' {
                depth += 1;
            } else if c == '}' {
                depth -= 1;
                if depth == 0 {
                    end = e;
                    break;
                }
            }
        }
        let (first, last) = (line_of(i), line_of(end));
        out.push((name, first, last - first + 1));
        i += 3; // nested functions are measured too
    }
    out
}

fn every_function_in_src_and_shaders_fits_in_80_lines() {
    let mut long = Vec::new();
    let mut count = 0;
    for s in source::sources().into_iter().chain(source::shaders()) {
        for (name, line, lines) in functions(&s.code) {
            count += 1;
            if lines > MAX_LINES {
                long.push(format!(
                    "{}:{line} fn {name}: {lines} lines",
                    s.path.display()
                ));
            }
        }
    }
    assert!(count > 600, "the reader found the functions ({count})");
    assert!(
        long.is_empty(),
        "functions over {MAX_LINES} lines:\n{}",
        long.join("\n")
    );
}

fn the_reader_measures_a_function() {
    let code = "fn a() {\n    let x = { 1 };\n}\nfn decl();\nimpl T { fn b(&self) -> u8 { 2 } }\n";
    assert_eq!(
        functions(code),
        [("a".to_string(), 1, 3), ("b".to_string(), 5, 1)]
    );
}

fn the_reader_measures_a_function_whose_signature_holds_a_semicolon() {
    let code = "fn f(runs: [(&A, &B); 2]) -> [u8; 4] {\n    x;\n    y;\n}\nfn g() -> [u8; 2];\n";
    assert_eq!(functions(code), [("f".to_string(), 1, 4)]);
}

fn the_reader_measures_a_wgsl_function() {
    let code = source::blank_comments_and_strings(
        "// fn not_one() {}\nfn cholesky(a: ptr<function, array<f32, 64>>, n: u32) -> bool {\n    if n == 0u { return false; }\n    return true;\n}\n",
    );
    assert_eq!(functions(&code), [("cholesky".to_string(), 2, 4)]);
}

crate::common::tests!(
    cpu: [
        every_function_in_src_and_shaders_fits_in_80_lines,
        the_reader_measures_a_function,
        the_reader_measures_a_function_whose_signature_holds_a_semicolon,
        the_reader_measures_a_wgsl_function,
    ],
    gpu: [
    ],
);
