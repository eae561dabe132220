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

/// The source text a module ships: everything before its inline test module, less the
/// declarations of test modules kept in files of their own (`#[cfg(test)] mod tests;`,
/// after which a `mod.rs` still has shipped items).
fn shipped(text: &str) -> String {
    let mut out = String::new();
    let mut lines = text.lines().peekable();
    while let Some(line) = lines.next() {
        if line.trim() == "#[cfg(test)]" {
            match lines.peek() {
                Some(next)
                    if next.trim_start().starts_with("mod ") && next.trim_end().ends_with(';') =>
                {
                    lines.next();
                    continue;
                }
                _ => break,
            }
        }
        out.push_str(line);
        out.push('\n');
    }
    out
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
            for used in crate_paths(&shipped(&text)) {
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
    let used = crate_paths(&shipped(text));
    assert_eq!(
        used,
        ["physics", "render"]
            .iter()
            .map(|s| s.to_string())
            .collect()
    );
}

/// A source file's module path: `src/perception/fit.rs` is `perception::fit`,
/// `src/perception/mod.rs` is `perception`.
fn module_path(src: &Path, file: &Path) -> Vec<String> {
    let rel = file.strip_prefix(src).expect("under src");
    let mut parts: Vec<String> = rel
        .iter()
        .map(|p| p.to_string_lossy().trim_end_matches(".rs").to_string())
        .collect();
    if parts.last().is_some_and(|p| p == "mod" || p == "lib") {
        parts.pop();
    }
    parts
}

/// `use` trees expanded to whole paths: `a::{b::C, d}` gives `a::b::C` and `a::d`.
fn expand_use(tree: &str) -> Vec<String> {
    let tree = tree.trim();
    let Some(open) = tree.find('{') else {
        return vec![tree.split(" as ").next().unwrap_or(tree).trim().to_string()];
    };
    let prefix = &tree[..open];
    let inner = &tree[open + 1..tree.rfind('}').unwrap_or(tree.len())];
    let (mut parts, mut depth, mut last) = (Vec::new(), 0, 0);
    for (i, c) in inner.char_indices() {
        match c {
            '{' => depth += 1,
            '}' => depth -= 1,
            ',' if depth == 0 => {
                parts.push(&inner[last..i]);
                last = i + 1;
            }
            _ => {}
        }
    }
    parts.push(&inner[last..]);
    parts
        .into_iter()
        .filter(|p| !p.trim().is_empty())
        .flat_map(expand_use)
        .map(|p| match p.as_str() {
            "self" => prefix.trim_end_matches("::").to_string(),
            _ => format!("{prefix}{p}"),
        })
        .collect()
}

/// What stands in for the lines of a `pub use` statement not yet ended.
const REEXPORT_OPEN: &str = "\u{0}";

/// Every path of the crate `text` names, absolute (segments after `crate`), for the
/// module at `here`: `use` trees and inline `crate::`, `super::` and `self::` paths;
/// `pub mod` declarations are not imports.
fn named_paths(text: &str, here: &[String]) -> Vec<Vec<String>> {
    let ident = |c: char| c.is_ascii_alphanumeric() || c == '_';
    let mut raw: Vec<String> = Vec::new();
    // rustfmt starts every `use` item on its own line; a statement ends at its `;`.
    let mut offset = 0;
    // A `pub use` is a facade, not a dependency of the module's own code: a path to the
    // name it re-exports resolves to the file the name comes from ([`file_imports`]).
    let mut own = String::new();
    for line in text.split_inclusive('\n') {
        let item = line.trim_start();
        let reexport = ["pub use ", "pub(crate) use ", "pub(super) use "]
            .iter()
            .any(|p| item.starts_with(p));
        if reexport || own.ends_with(REEXPORT_OPEN) {
            own.push_str(if line.contains(';') {
                "\n"
            } else {
                REEXPORT_OPEN
            });
            offset += line.len();
            continue;
        }
        own.push_str(line);
        if let Some(tree) = item.strip_prefix("use ") {
            let start = offset + (line.len() - tree.len());
            let end = text[start..].find(';').map_or(text.len(), |e| start + e);
            // A path that starts with none of the keywords is relative to the module
            // itself (a `mod.rs` naming its own children, or an outside crate, which
            // resolves to the module itself and is dropped).
            raw.extend(expand_use(&text[start..end]).into_iter().map(|p| {
                let first = p.split("::").next().unwrap_or("");
                if ["crate", "super", "self"].contains(&first) {
                    p
                } else {
                    format!("self::{p}")
                }
            }));
        }
        offset += line.len();
    }
    let text = own.as_str();
    for start in ["crate::", "super::", "self::"] {
        for (i, _) in text.match_indices(start) {
            if i > 0 && ident(text[..i].chars().last().unwrap_or(' ')) {
                continue;
            }
            let p: String = text[i..]
                .chars()
                .take_while(|c| ident(*c) || *c == ':')
                .collect();
            raw.push(p);
        }
    }
    // `here` is the module itself (a `mod.rs` too): `super` is its parent.
    let base: Vec<String> = here.to_vec();
    raw.into_iter()
        .filter_map(|p| {
            let segs: Vec<&str> = p.split("::").filter(|s| !s.is_empty()).collect();
            let mut out: Vec<String> = match *segs.first()? {
                "crate" => Vec::new(),
                "self" => base.clone(),
                "super" => {
                    let mut b = base.clone();
                    b.pop();
                    b
                }
                _ => return None,
            };
            let mut it = segs.iter().skip(1).peekable();
            while it.peek() == Some(&&"super") {
                out.pop();
                it.next();
            }
            out.extend(it.map(|s| s.to_string()));
            Some(out)
        })
        .collect()
}

/// `text` without its `//` comments (doc links name paths that are no imports); a `//`
/// inside code, as in `"http://"`, follows no space and stays.
fn without_comments(text: &str) -> String {
    text.lines()
        .map(|l| {
            let cut = l
                .match_indices("//")
                .find(|(i, _)| l[..*i].trim().is_empty() || l[..*i].ends_with(' '))
                .map_or(l.len(), |(i, _)| i);
            &l[..cut]
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// The file-level import graph of `src/`: for each file (by module path), the files
/// it names a path into (a path resolves to the longest module prefix that is a file;
/// a name a `mod.rs` re-exports with `pub use` resolves to the file it comes from).
fn file_imports(src: &Path) -> BTreeMap<Vec<String>, BTreeSet<Vec<String>>> {
    let mut files = Vec::new();
    rust_files(src, &mut files);
    files.retain(|f| !f.ends_with("main.rs"));
    let texts: BTreeMap<Vec<String>, String> = files
        .iter()
        .map(|f| {
            let text = std::fs::read_to_string(f).expect("readable source");
            (module_path(src, f), without_comments(&shipped(&text)))
        })
        .collect();
    let modules: BTreeSet<Vec<String>> = texts.keys().cloned().collect();
    // Re-exports: (module, name) -> the path it stands for.
    let mut reexports: BTreeMap<(Vec<String>, String), Vec<String>> = BTreeMap::new();
    for (m, text) in &texts {
        for line in text
            .lines()
            .filter(|l| l.trim_start().starts_with("pub use "))
        {
            let stmt = line.trim_start().trim_start_matches("pub use ");
            for p in expand_use(stmt.trim_end_matches(';')) {
                let mut full = m.clone();
                let segs: Vec<&str> = p.split("::").collect();
                if segs[0] == "crate" {
                    full.clear();
                }
                full.extend(
                    segs.iter()
                        .filter(|s| **s != "crate" && **s != "self")
                        .map(|s| s.to_string()),
                );
                if let Some(name) = full.last().cloned() {
                    reexports.insert((m.clone(), name), full);
                }
            }
        }
    }
    let resolve = |path: &[String]| -> Option<Vec<String>> {
        let mut path = path.to_vec();
        for _ in 0..4 {
            let n = (0..=path.len())
                .rev()
                .find(|&n| modules.contains(&path[..n]))?;
            let module = path[..n].to_vec();
            match path
                .get(n)
                .and_then(|name| reexports.get(&(module.clone(), name.clone())))
            {
                Some(target) if n < path.len() && target != &path => {
                    let mut next = target.clone();
                    next.extend(path[n + 1..].iter().cloned());
                    path = next;
                }
                _ => return Some(module),
            }
        }
        None
    };
    texts
        .iter()
        .map(|(m, text)| {
            let mut paths = named_paths(text, m);
            // A name the module re-exports and also uses in its own code is an import of
            // the file the name comes from.
            let own = own_code(text);
            paths.extend(
                reexports
                    .iter()
                    .filter(|((at, name), _)| at == m && names_word(&own, name))
                    .map(|(_, target)| target.clone()),
            );
            let targets = paths
                .iter()
                .filter_map(|p| resolve(p))
                .filter(|t| t != m && !t.is_empty())
                .collect();
            (m.clone(), targets)
        })
        .collect()
}

/// `text` without its `use` and `pub use` statements.
fn own_code(text: &str) -> String {
    let mut out = String::new();
    let mut in_use = false;
    for line in text.lines() {
        let item = line.trim_start();
        let starts = ["use ", "pub use ", "pub(crate) use ", "pub(super) use "]
            .iter()
            .any(|p| item.starts_with(p));
        if starts || in_use {
            in_use = !line.contains(';');
            continue;
        }
        out.push_str(line);
        out.push('\n');
    }
    out
}

/// Whether `text` holds `name` as a whole identifier.
fn names_word(text: &str, name: &str) -> bool {
    let ident = |c: char| c.is_ascii_alphanumeric() || c == '_';
    text.match_indices(name).any(|(i, _)| {
        !text[..i].chars().next_back().is_some_and(ident)
            && !text[i + name.len()..].chars().next().is_some_and(ident)
    })
}

/// The import circles of `graph`: its strongly connected parts of two or more files
/// (Tarjan's algorithm), each sorted, as `a::b` strings.
fn circles(graph: &BTreeMap<Vec<String>, BTreeSet<Vec<String>>>) -> Vec<Vec<String>> {
    struct Walk<'g> {
        graph: &'g BTreeMap<Vec<String>, BTreeSet<Vec<String>>>,
        index: BTreeMap<&'g [String], usize>,
        low: BTreeMap<&'g [String], usize>,
        stack: Vec<&'g [String]>,
        out: Vec<Vec<String>>,
    }
    fn visit<'g>(w: &mut Walk<'g>, v: &'g [String]) {
        let i = w.index.len();
        w.index.insert(v, i);
        w.low.insert(v, i);
        w.stack.push(v);
        for u in w.graph.get(v).into_iter().flatten() {
            let Some((u, _)) = w.graph.get_key_value(u) else {
                continue;
            };
            if !w.index.contains_key(u.as_slice()) {
                visit(w, u);
                let l = w.low[u.as_slice()].min(w.low[v]);
                w.low.insert(v, l);
            } else if w.stack.contains(&u.as_slice()) {
                let l = w.index[u.as_slice()].min(w.low[v]);
                w.low.insert(v, l);
            }
        }
        if w.low[v] == w.index[v] {
            let mut part = Vec::new();
            while let Some(x) = w.stack.pop() {
                part.push(x.join("::"));
                if x == v {
                    break;
                }
            }
            if part.len() > 1 {
                part.sort();
                w.out.push(part);
            }
        }
    }
    let mut w = Walk {
        graph,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: Vec::new(),
        out: Vec::new(),
    };
    for v in graph.keys() {
        if !w.index.contains_key(v.as_slice()) {
            visit(&mut w, v);
        }
    }
    w.out.sort();
    w.out
}

#[test]
fn no_file_imports_a_file_that_imports_it_back() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let found = circles(&file_imports(&src));
    assert!(
        found.is_empty(),
        "import circles between files (each file imports, through the others, one that imports it): {found:?}"
    );
}

#[test]
fn the_circle_check_sees_a_circle_added_to_a_tree() {
    let dir = std::env::temp_dir().join(format!("naivphys-circles-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("m")).unwrap();
    let write = |name: &str, text: &str| std::fs::write(dir.join(name), text).unwrap();
    write("lib.rs", "pub mod m;\npub mod top;\n");
    write(
        "m/mod.rs",
        "pub mod a;\npub mod b;\npub mod c;\npub use c::Shared;\n",
    );
    write("m/a.rs", "use super::b::B;\npub struct A;\n");
    write("m/c.rs", "pub struct Shared;\n");
    write("top.rs", "use crate::m::{a::A, Shared};\n");
    // Without a way back there is no circle; through a re-export there is.
    write("m/b.rs", "use super::Shared;\npub struct B;\n");
    assert_eq!(circles(&file_imports(&dir)), Vec::<Vec<String>>::new());
    write(
        "m/c.rs",
        "pub struct Shared;\nfn f() -> crate::m::a::A { crate::m::a::A }\n",
    );
    assert_eq!(
        circles(&file_imports(&dir)),
        vec![vec!["m::a".to_string(), "m::b".into(), "m::c".into()]]
    );
    // An import in test code only is no circle.
    write("m/c.rs", "pub struct Shared;\n");
    write(
        "m/b.rs",
        "use super::{Shared, super::m::c};\npub struct B;\n#[cfg(test)]\nuse super::a::A;\n",
    );
    assert_eq!(circles(&file_imports(&dir)), Vec::<Vec<String>>::new());
    // A `mod.rs` that imports its child by a relative path, while the child imports what
    // the `mod.rs` defines, is a circle (a test module in a file of its own is no end of
    // the shipped code).
    write(
        "m/mod.rs",
        "pub mod a;\npub mod b;\npub mod c;\n#[cfg(test)]\nmod tests;\nuse c::Shared;\npub struct Top(Shared);\n",
    );
    write("m/b.rs", "pub struct B;\n");
    write("m/c.rs", "pub struct Shared;\nfn f(_: super::Top) {}\n");
    assert_eq!(
        circles(&file_imports(&dir)),
        vec![vec!["m".to_string(), "m::c".into()]]
    );
    // So is one that uses, in its own code, a name it re-exports from such a child.
    write(
        "m/mod.rs",
        "pub mod a;\npub mod b;\npub mod c;\npub use c::Shared;\npub struct Top(Shared);\n",
    );
    assert_eq!(
        circles(&file_imports(&dir)),
        vec![vec!["m".to_string(), "m::c".into()]]
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Perception's layers (ARCHITECTURE.md, "Perception in layers"): a file's first name
/// under `perception::` gives its layer.
fn perception_layer(module: &str) -> Option<u32> {
    let file = module.strip_prefix("perception::")?;
    Some(match file.split("::").next()? {
        "error" | "bop" | "bop_frames" | "metrics" | "evaluate" | "dataset" | "reframe" => 1,
        "observation" | "sensor" | "likelihood" | "appearance" | "kernels" | "layout"
        | "gravity" => 2,
        "regions" | "edges" | "evidence" | "support_colours" | "attention" | "preflight" => 3,
        "model" | "explanation" => 4,
        "fit" => 5,
        "targets" | "models" | "synthetic" | "stances" | "declared" => 6,
        _ => 7,
    })
}

#[test]
fn perception_files_import_only_their_layer_and_those_above() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut upward = Vec::new();
    for (from, targets) in file_imports(&src) {
        let from = from.join("::");
        let Some(here) = perception_layer(&from) else {
            continue;
        };
        for to in targets {
            let to = to.join("::");
            if let Some(there) = perception_layer(&to).filter(|&l| l > here) {
                upward.push(format!(
                    "{from} (layer {here}) imports {to} (layer {there})"
                ));
            }
        }
    }
    assert!(upward.is_empty(), "{upward:#?}");
}
