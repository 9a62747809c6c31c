//! ARCHITECTURE.md says the crates' modules form a DAG: no file imports a
//! file that imports it back, directly or around a circle. This reads every
//! library crate's sources and fails, naming the circle, when one appears.
//!
//! What counts as an import: a path through `crate::` (in `use` lines and in
//! code), outside comments and the `#[cfg(test)] mod tests` block (test code
//! may reach anywhere). A module's own children and its ancestors are not
//! edges (a parent declares its children; `mod.rs` re-exports are natural).

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Module path (`writer::rows`, "" for lib.rs) → file, for one crate.
fn modules(src: &Path) -> BTreeMap<String, PathBuf> {
    let mut out = BTreeMap::new();
    let mut stack = vec![src.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for e in std::fs::read_dir(&dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "rs") {
                let rel = p.strip_prefix(src).unwrap().with_extension("");
                let mut parts: Vec<String> = rel
                    .components()
                    .map(|c| c.as_os_str().to_string_lossy().into_owned())
                    .collect();
                if matches!(
                    parts.last().map(String::as_str),
                    Some("mod" | "lib" | "main")
                ) {
                    parts.pop();
                }
                out.insert(parts.join("::"), p);
            }
        }
    }
    out
}

/// The text that counts: no comments, nothing from the unit-test module on.
fn code(text: &str) -> String {
    let body = text
        .find("#[cfg(test)]\nmod tests")
        .map_or(text, |i| &text[..i]);
    body.lines()
        .map(|l| l.split("//").next().unwrap_or(""))
        .collect::<Vec<_>>()
        .join("\n")
}

/// Every `crate::a::b…` path in `code`, and the names inside `use crate::{…}`.
fn crate_paths(code: &str) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    let mut rest = code;
    while let Some(i) = rest.find("crate::") {
        let after = &rest[i + "crate::".len()..];
        if let Some(group) = after.strip_prefix('{') {
            let end = group.find('}').unwrap_or(group.len());
            for item in group[..end].split(',') {
                let segs: Vec<String> = item
                    .trim()
                    .split("::")
                    .map(|s| s.trim().to_string())
                    .filter(|s| !s.is_empty())
                    .collect();
                out.push(segs);
            }
        } else {
            let len = after
                .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_' || c == ':'))
                .unwrap_or(after.len());
            out.push(
                after[..len]
                    .split("::")
                    .filter(|s| !s.is_empty())
                    .map(str::to_string)
                    .collect(),
            );
        }
        rest = after;
    }
    out
}

/// Edges module → module it imports (longest module prefix of each path).
fn graph(mods: &BTreeMap<String, PathBuf>) -> BTreeMap<String, BTreeSet<String>> {
    let mut g = BTreeMap::new();
    for (m, path) in mods {
        let text = code(&std::fs::read_to_string(path).unwrap());
        let mut to = BTreeSet::new();
        for segs in crate_paths(&text) {
            let target = (1..=segs.len())
                .rev()
                .map(|k| segs[..k].join("::"))
                .find(|c| mods.contains_key(c));
            if let Some(t) = target {
                let related = t == *m
                    || m.starts_with(&format!("{t}::"))
                    || t.starts_with(&format!("{m}::"))
                    || m.is_empty();
                if !related {
                    to.insert(t);
                }
            }
        }
        g.insert(m.clone(), to);
    }
    g
}

/// One circle through `start`, if any (depth-first, in name order).
fn circle_from(g: &BTreeMap<String, BTreeSet<String>>, start: &str) -> Option<Vec<String>> {
    fn walk(
        g: &BTreeMap<String, BTreeSet<String>>,
        start: &str,
        at: &str,
        path: &mut Vec<String>,
        seen: &mut BTreeSet<String>,
    ) -> bool {
        for next in g.get(at).into_iter().flatten() {
            if next == start {
                return true;
            }
            if seen.insert(next.clone()) {
                path.push(next.clone());
                if walk(g, start, next, path, seen) {
                    return true;
                }
                path.pop();
            }
        }
        false
    }
    let mut path = vec![start.to_string()];
    let mut seen = BTreeSet::new();
    walk(g, start, start, &mut path, &mut seen).then_some(path)
}

fn circles(g: &BTreeMap<String, BTreeSet<String>>) -> Vec<Vec<String>> {
    let mut found: Vec<Vec<String>> = Vec::new();
    for m in g.keys() {
        if let Some(c) = circle_from(g, m) {
            let set: BTreeSet<_> = c.iter().collect();
            if !found
                .iter()
                .any(|f| f.iter().collect::<BTreeSet<_>>() == set)
            {
                found.push(c);
            }
        }
    }
    found
}

#[test]
fn no_crate_has_a_file_level_import_circle() {
    let crates = Path::new(env!("CARGO_MANIFEST_DIR")).join("crates");
    let mut report = Vec::new();
    let mut read = 0;
    for e in std::fs::read_dir(&crates).unwrap() {
        let src = e.unwrap().path().join("src");
        if !src.is_dir() {
            continue;
        }
        let mods = modules(&src);
        read += mods.len();
        for c in circles(&graph(&mods)) {
            report.push(format!("{}: {}", src.display(), c.join(" -> ")));
        }
    }
    assert!(read > 50, "read only {read} modules: wrong folder?");
    assert!(report.is_empty(), "import circles:\n{}", report.join("\n"));
}

/// The check itself finds a circle it is shown (so a pass means something).
#[test]
fn the_check_sees_a_circle() {
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path();
    std::fs::write(src.join("lib.rs"), "pub mod a;\npub mod b;\npub mod c;\n").unwrap();
    std::fs::write(src.join("a.rs"), "use crate::b::B;\npub struct A;\n").unwrap();
    std::fs::write(src.join("b.rs"), "pub struct B(crate::c::C);\n").unwrap();
    std::fs::write(
        src.join("c.rs"),
        "use crate::{a::A, x};\n// crate::b in a comment\npub struct C;\n",
    )
    .unwrap();
    let g = graph(&modules(src));
    let found = circles(&g);
    assert_eq!(found.len(), 1, "{found:?}");
    assert_eq!(found[0].len(), 3, "{found:?}");
    // Cut the edge c -> a and there is none.
    std::fs::write(
        src.join("c.rs"),
        "pub struct C;\n#[cfg(test)]\nmod tests {\n    use crate::a::A;\n}\n",
    )
    .unwrap();
    assert!(circles(&graph(&modules(src))).is_empty());
}
