//! The dependency rules of ARCHITECTURE.md, read from the sources: a module that imports
//! one above it (or the command line parser) fails here.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// Each module and the modules it may import (ARCHITECTURE.md, "Dependency rules").
const RULES: &[(&str, &[&str])] = &[
    ("random", &[]),
    ("io", &[]),
    ("budget", &[]),
    ("ontology", &["io"]),
    ("narrative", &["ontology"]),
    ("context", &["ontology", "narrative"]),
    ("scene", &["io"]),
    (
        "imagination",
        &["context", "scene", "ontology", "narrative"],
    ),
    (
        "physics",
        &["imagination", "context", "scene", "ontology", "narrative"],
    ),
    ("render", &["scene", "io"]),
    (
        "perception",
        &[
            "render",
            "physics",
            "imagination",
            "context",
            "narrative",
            "ontology",
            "scene",
            "io",
            "budget",
        ],
    ),
    (
        "emulator",
        &[
            "perception",
            "render",
            "physics",
            "imagination",
            "context",
            "narrative",
            "ontology",
            "scene",
            "io",
            "budget",
        ],
    ),
];

/// Modules every module may import: the shared bottom layer.
const EVERYWHERE: &[&str] = &["random"];

/// The source text a module ships: everything before its first `#[cfg(test)]`.
fn shipped(text: &str) -> &str {
    text.split("#[cfg(test)]").next().unwrap_or("")
}

/// The crate's top-level modules named by `crate::<name>` paths in `text`.
fn crate_paths(text: &str) -> BTreeSet<String> {
    text.match_indices("crate::")
        .map(|(i, m)| {
            text[i + m.len()..]
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                .collect::<String>()
        })
        .filter(|name| !name.is_empty())
        .collect()
}

fn rust_files(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for entry in std::fs::read_dir(dir).expect("readable source folder") {
        let path = entry.expect("entry").path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// Every import of a module not allowed by the rules: (file, module imported).
fn violations(src: &Path) -> Vec<(String, String)> {
    let rules: BTreeMap<&str, &[&str]> = RULES.iter().copied().collect();
    let mut found = Vec::new();
    for (module, allowed) in &rules {
        let dir = src.join(module);
        let mut files = Vec::new();
        if dir.is_dir() {
            rust_files(&dir, &mut files);
        } else {
            files.push(src.join(format!("{module}.rs")));
        }
        for file in files {
            let text = std::fs::read_to_string(&file).expect("readable source");
            for used in crate_paths(shipped(&text)) {
                let ok = allowed.contains(&used.as_str()) || EVERYWHERE.contains(&used.as_str());
                if used != *module && !ok {
                    found.push((file.display().to_string(), used));
                }
            }
            if shipped(&text).contains("clap::") {
                found.push((file.display().to_string(), "clap".into()));
            }
        }
    }
    found
}

#[test]
fn modules_import_only_the_layers_below_them() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut listed: Vec<String> = std::fs::read_dir(&src)
        .expect("src")
        .filter_map(|e| {
            let p = e.ok()?.path();
            let name = p.file_stem()?.to_str()?.to_string();
            (p.is_dir() || !["lib", "main"].contains(&name.as_str())).then_some(name)
        })
        .collect();
    listed.sort();
    let mut ruled: Vec<String> = RULES.iter().map(|r| r.0.to_string()).collect();
    ruled.sort();
    assert_eq!(listed, ruled, "every module of src/ has a rule");
    let found = violations(&src);
    assert!(found.is_empty(), "imports against the rules: {found:?}");
}

#[test]
fn the_rule_check_sees_an_upward_import() {
    let text = "use crate::physics::particles;\nfn f() { crate::render::x(); }\n#[cfg(test)]\nmod t { use crate::perception; }";
    let used = crate_paths(shipped(text));
    assert_eq!(
        used,
        ["physics", "render"]
            .iter()
            .map(|s| s.to_string())
            .collect()
    );
}
