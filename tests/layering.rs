//! Data flows forward only: every library module uses only the modules listed above it
//! in docs/architecture.md's module table (checked on the `crate::…` paths in its source).

use std::collections::HashMap;
use std::path::Path;

/// The module table's order: `error.rs` → `error`, `math/` → `math`.
fn table_order() -> Vec<String> {
    let doc = std::fs::read_to_string("docs/architecture.md").expect("docs/architecture.md");
    doc.lines()
        .filter_map(|l| l.strip_prefix("| `"))
        .filter_map(|l| l.split('`').next())
        .filter(|m| m.ends_with('/') || m.ends_with(".rs"))
        .map(|m| m.trim_end_matches('/').trim_end_matches(".rs").to_string())
        .collect()
}

fn rust_files(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for e in std::fs::read_dir(dir).expect("src dir") {
        let p = e.expect("entry").path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

#[test]
fn modules_use_only_modules_listed_above_them() {
    let order = table_order();
    let rank: HashMap<&str, usize> = order
        .iter()
        .enumerate()
        .map(|(i, m)| (m.as_str(), i))
        .collect();
    let mut files = Vec::new();
    rust_files(Path::new("src"), &mut files);
    let mut violations = Vec::new();
    let mut checked = 0;
    for f in &files {
        let rel = f.strip_prefix("src").expect("under src");
        let first = rel.components().next().expect("a component");
        let module = first
            .as_os_str()
            .to_string_lossy()
            .trim_end_matches(".rs")
            .to_string();
        // The binary (main.rs, cli/) and the crate root may use everything.
        let Some(&own) = rank.get(module.as_str()) else {
            assert!(
                ["main", "cli", "lib"].contains(&module.as_str()),
                "{} belongs to no module of the table in docs/architecture.md",
                f.display()
            );
            continue;
        };
        checked += 1;
        let text = std::fs::read_to_string(f).expect("source");
        // Code only: a doc comment may name any module.
        let code: String = text
            .lines()
            .filter(|l| !l.trim_start().starts_with("//"))
            .collect::<Vec<_>>()
            .join("\n");
        for (i, _) in code.match_indices("crate::") {
            let rest = &code[i + "crate::".len()..];
            let mut used: String = rest
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            // The crate root's re-exports of `error.rs`.
            if used == "Error" || used == "Result" {
                used = "error".into();
            }
            match rank.get(used.as_str()) {
                Some(&r) if r > own => {
                    violations.push(format!("{} uses crate::{used}", f.display()));
                }
                Some(_) => {}
                // The crate root's other re-exports (`crate::Engine`).
                None => {}
            }
        }
    }
    assert!(checked > 50, "only {checked} files checked");
    violations.sort();
    violations.dedup();
    assert!(
        violations.is_empty(),
        "modules using modules listed below them:\n{}",
        violations.join("\n")
    );
}
