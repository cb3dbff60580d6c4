//! The documentation holds together: every relative link of the README and of `docs/`
//! resolves, `docs/SUMMARY.md` lists every page, and no file of the repository points
//! outside it.

use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn markdown_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            markdown_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "md") {
            out.push(path);
        }
    }
}

/// The targets of `[text](target)` links, in order.
fn links(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = text;
    while let Some(at) = rest.find("](") {
        let after = &rest[at + 2..];
        if let Some(end) = after.find(')') {
            out.push(after[..end].to_owned());
        }
        rest = after;
    }
    out
}

#[test]
fn every_relative_link_resolves_and_every_page_is_listed() {
    let root = root();
    let mut files = vec![root.join("README.md"), root.join("examples/README.md")];
    markdown_files(&root.join("docs"), &mut files);
    let mut checked = 0;
    for file in &files {
        let text = std::fs::read_to_string(file).unwrap();
        for target in links(&text) {
            if target.starts_with("http://")
                || target.starts_with("https://")
                || target.starts_with('#')
            {
                continue;
            }
            let path = target.split('#').next().unwrap();
            let resolved = file.parent().unwrap().join(path);
            assert!(
                resolved.exists(),
                "{}: link to {target} does not resolve",
                file.display()
            );
            checked += 1;
        }
    }
    assert!(checked > 20, "the docs link their pages ({checked} links)");
    let summary = std::fs::read_to_string(root.join("docs/SUMMARY.md")).unwrap();
    let listed = links(&summary);
    for file in files.iter().filter(|f| f.starts_with(root.join("docs"))) {
        let relative = file.strip_prefix(root.join("docs")).unwrap();
        if relative == Path::new("SUMMARY.md") {
            continue;
        }
        let name = relative.to_string_lossy();
        assert!(
            listed.iter().any(|l| l == name.as_ref()),
            "docs/SUMMARY.md does not list {name}"
        );
    }
}

#[test]
fn no_file_of_the_repository_points_outside_it() {
    // Built, so that this file does not name it.
    let needle = format!("{}/shared/", "..");
    let root = root();
    let mut stack = vec![root.clone()];
    let mut seen = 0;
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            let name = path.file_name().unwrap().to_string_lossy().into_owned();
            if path.is_dir() {
                if !matches!(name.as_str(), "target" | ".git" | "runs") {
                    stack.push(path);
                }
                continue;
            }
            let Ok(text) = std::fs::read_to_string(&path) else {
                continue;
            };
            seen += 1;
            assert!(
                !text.contains(&needle),
                "{} refers to {needle}: a user who clones the project does not have it",
                path.display()
            );
        }
    }
    assert!(seen > 100, "the walk read the repository ({seen} files)");
}
