//! One concern per file and per function: no source file (tests aside) over 600 lines,
//! no function over 120. A file's unit tests live beside it (`<module>/tests.rs`), so a
//! module's own code is what is counted.

use std::path::{Path, PathBuf};

const MAX_FILE_LINES: usize = 600;
const MAX_FN_LINES: usize = 120;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The Rust sources of the workspace that are not tests: not under a `tests/` directory,
/// not a `tests.rs` or `*_tests.rs` module, not in `target/`.
fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        if path.is_dir() {
            if !matches!(name.as_str(), "target" | "tests" | ".git") && !name.starts_with('.') {
                sources(&path, out);
            }
        } else if name.ends_with(".rs") && name != "tests.rs" && !name.ends_with("_tests.rs") {
            out.push(path);
        }
    }
}

/// The text before an inline `#[cfg(test)]` module, if a file has one.
fn code_of(text: &str) -> &str {
    text.find("\n#[cfg(test)]\nmod ")
        .map_or(text, |at| &text[..at])
}

/// A line with its string and char literals and its line comment blanked, so that braces
/// inside them are not counted.
fn braces_of(line: &str) -> (usize, usize) {
    let mut open = 0;
    let mut close = 0;
    let mut chars = line.chars().peekable();
    let mut in_string = false;
    while let Some(c) = chars.next() {
        match c {
            '\\' if in_string => {
                chars.next();
            }
            '"' => in_string = !in_string,
            '/' if !in_string && chars.peek() == Some(&'/') => break,
            '\'' if !in_string => {
                // A char literal ('{', '\''), or a lifetime: skip a literal's body.
                let rest: String = chars.clone().take(3).collect();
                if rest.starts_with("\\") {
                    chars.nth(2);
                } else if rest.chars().nth(1) == Some('\'') {
                    chars.nth(1);
                }
            }
            '{' if !in_string => open += 1,
            '}' if !in_string => close += 1,
            _ => {}
        }
    }
    (open, close)
}

/// The functions of `code` longer than `max` lines: (name, first line, lines).
fn long_functions(code: &str, max: usize) -> Vec<(String, usize, usize)> {
    let lines: Vec<&str> = code.lines().collect();
    let mut out = Vec::new();
    let mut k = 0;
    while k < lines.len() {
        let trimmed = lines[k].trim_start();
        let head = [
            "pub(crate) fn ",
            "pub(super) fn ",
            "pub fn ",
            "fn ",
            "const fn ",
        ]
        .iter()
        .find_map(|p| trimmed.strip_prefix(p));
        let Some(head) = head.filter(|_| !trimmed.trim_end().ends_with(';')) else {
            k += 1;
            continue;
        };
        let name: String = head
            .chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect();
        let (mut depth, mut started, mut end) = (0i64, false, k);
        for (j, line) in lines.iter().enumerate().skip(k) {
            let (open, close) = braces_of(line);
            depth += open as i64 - close as i64;
            started |= open > 0;
            end = j;
            if started && depth <= 0 {
                break;
            }
        }
        let length = end - k + 1;
        if length > max {
            out.push((name, k + 1, length));
        }
        k = end + 1;
    }
    out
}

#[test]
fn the_counter_finds_a_long_function_and_ignores_braces_in_strings() {
    let body = "    let x = \"{{{\";\n    let c = '{';\n".repeat(70);
    let code = format!("fn long() {{\n{body}}}\n\nfn short() {{\n    // {{\n}}\n");
    assert_eq!(
        long_functions(&code, 120),
        vec![("long".to_owned(), 1, 142)]
    );
    assert!(long_functions(&code, 150).is_empty());
}

#[test]
fn no_source_file_over_600_lines_and_no_function_over_120() {
    let root = root();
    let mut files = Vec::new();
    for dir in ["crates", "examples", "python/src", "tests/src"] {
        sources(&root.join(dir), &mut files);
    }
    assert!(files.len() > 50, "{} sources found", files.len());
    let mut problems = Vec::new();
    for path in &files {
        let text = std::fs::read_to_string(path).unwrap();
        let code = code_of(&text);
        let shown = path.strip_prefix(&root).unwrap_or(path).display();
        let lines = code.lines().count();
        if lines > MAX_FILE_LINES {
            problems.push(format!("{shown}: {lines} lines (at most {MAX_FILE_LINES})"));
        }
        for (name, line, length) in long_functions(code, MAX_FN_LINES) {
            problems.push(format!(
                "{shown}:{line}: fn {name} has {length} lines (at most {MAX_FN_LINES})"
            ));
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}
