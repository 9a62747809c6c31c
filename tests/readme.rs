//! README and documentation facts that must not drift from the code or the tree.
//!
//! The wire layout is not copied into any of them: `docs/foreign-clients.md`
//! links `crates/protocol/LAYOUT.md`, which `cargo test -p protocol`
//! (`layout::tests::layout_md_matches_offsets`) checks against the generator.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use std::collections::HashSet;
use std::path::{Component, Path, PathBuf};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// The two commands README starts with are the ones CI and users rely on.
#[test]
fn readme_starts_with_the_main_job_and_the_test_command() {
    let readme =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md")).unwrap();
    let block = readme.split("```").nth(1).unwrap();
    assert!(block.contains("cargo run --release -- sim"));
    assert!(block.contains("cargo test --workspace"));
    let ci = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/.ci/run")).unwrap();
    assert!(
        ci.contains("cargo test --workspace"),
        ".ci/run must run the README test command"
    );
}

/// README stays an entry point; the rest lives under `docs/`.
#[test]
fn readme_is_short() {
    let readme = std::fs::read_to_string(Path::new(ROOT).join("README.md")).unwrap();
    let lines = readme.lines().count();
    assert!(
        lines <= 200,
        "README.md has {lines} lines; move detail to docs/"
    );
}

/// Every relative link in README.md, ARCHITECTURE.md and docs/**/*.md names a
/// file inside the repository, and every `#anchor` a heading of its target.
#[test]
fn documentation_links_resolve_inside_the_repository() {
    let root = Path::new(ROOT).canonicalize().unwrap();
    let mut files = vec![root.join("README.md"), root.join("ARCHITECTURE.md")];
    markdown_files_under(&root.join("docs"), &mut files);
    assert!(files.len() > 2, "no .md files under docs/");

    let mut broken = Vec::new();
    let mut checked = 0;
    for file in &files {
        let text = std::fs::read_to_string(file).unwrap();
        let shown = file.strip_prefix(&root).unwrap().display().to_string();
        for (line, target) in links(&text) {
            checked += 1;
            if let Err(why) = check_link(&root, file, &target) {
                broken.push(format!("{shown}:{line}: ({target}): {why}"));
            }
        }
    }
    assert!(
        checked > 20,
        "only {checked} links found: is the parser blind?"
    );
    assert!(
        broken.is_empty(),
        "broken documentation links:\n{}",
        broken.join("\n")
    );
}

fn markdown_files_under(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    for path in entries {
        if path.is_dir() {
            markdown_files_under(&path, out);
        } else if path.extension().is_some_and(|e| e == "md") {
            out.push(path);
        }
    }
}

/// Lines of `text` outside fenced code blocks, numbered from 1, with inline
/// code spans blanked out (their text could look like a link).
fn prose_lines(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    let mut fence: Option<&str> = None;
    for (i, line) in text.lines().enumerate() {
        let t = line.trim_start();
        let marker = if t.starts_with("```") {
            Some("```")
        } else if t.starts_with("~~~") {
            Some("~~~")
        } else {
            None
        };
        match (fence, marker) {
            (None, Some(m)) => fence = Some(m),
            (Some(f), Some(m)) if f == m => fence = None,
            (None, None) => out.push((i + 1, blank_code_spans(line))),
            _ => {}
        }
    }
    out
}

fn blank_code_spans(line: &str) -> String {
    let mut out = String::with_capacity(line.len());
    let mut in_code = false;
    for c in line.chars() {
        if c == '`' {
            in_code = !in_code;
            out.push(c);
        } else if in_code {
            out.push('x');
        } else {
            out.push(c);
        }
    }
    out
}

/// The targets of inline links and images (`[text](target "title")`) and of
/// reference definitions (`[label]: target`), with their line numbers,
/// except those to http(s) and mailto.
fn links(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    for (n, line) in prose_lines(text) {
        let t = line.trim_start();
        if let Some(rest) = t.strip_prefix('[')
            && let Some(close) = rest.find("]:")
        {
            if let Some(target) = rest[close + 2..].split_whitespace().next() {
                out.push((n, target.to_string()));
            }
            continue;
        }
        let mut rest = line.as_str();
        while let Some(at) = rest.find("](") {
            let after = &rest[at + 2..];
            let mut depth = 0usize;
            let mut end = after.len();
            for (i, c) in after.char_indices() {
                match c {
                    '(' => depth += 1,
                    ')' if depth == 0 => {
                        end = i;
                        break;
                    }
                    ')' => depth -= 1,
                    _ => {}
                }
            }
            let inner = after[..end].trim();
            let target = if let Some(angled) = inner.strip_prefix('<') {
                angled.split('>').next().unwrap_or("")
            } else {
                inner.split_whitespace().next().unwrap_or("")
            };
            out.push((n, target.to_string()));
            rest = &after[end.min(after.len())..];
        }
    }
    out.retain(|(_, t)| {
        let l = t.to_ascii_lowercase();
        !(l.starts_with("http://") || l.starts_with("https://") || l.starts_with("mailto:"))
    });
    out
}

fn check_link(root: &Path, from: &Path, target: &str) -> Result<(), String> {
    if target.is_empty() {
        return Err("empty link".into());
    }
    if target.contains("://") {
        return Err("a URL scheme other than http(s)".into());
    }
    let (path, anchor) = match target.split_once('#') {
        Some((p, a)) => (p, Some(a)),
        None => (target, None),
    };
    let path = path.replace("%20", " ");
    let resolved = if path.is_empty() {
        from.to_path_buf()
    } else {
        let base = if let Some(abs) = path.strip_prefix('/') {
            // GitHub resolves a leading '/' against the repository root.
            root.join(abs)
        } else {
            from.parent().unwrap().join(&path)
        };
        normalise(&base).ok_or("escapes the filesystem root")?
    };
    if !resolved.starts_with(root) {
        return Err("points outside the repository".into());
    }
    if !resolved.exists() {
        return Err(format!(
            "no such file: {}",
            resolved.strip_prefix(root).unwrap().display()
        ));
    }
    // A symlink inside the tree must not lead out of it either.
    if !resolved.canonicalize().unwrap().starts_with(root) {
        return Err("resolves (through a symlink) outside the repository".into());
    }
    if let Some(anchor) = anchor
        && resolved.extension().is_some_and(|e| e == "md")
    {
        let text = std::fs::read_to_string(&resolved).unwrap();
        if !anchors(&text).contains(anchor) {
            return Err(format!("no heading with anchor #{anchor}"));
        }
    }
    Ok(())
}

/// `path` with `.` and `..` resolved lexically; `None` if `..` climbs above `/`.
fn normalise(path: &Path) -> Option<PathBuf> {
    let mut out = PathBuf::new();
    for c in path.components() {
        match c {
            Component::ParentDir => {
                if !out.pop() {
                    return None;
                }
            }
            Component::CurDir => {}
            other => out.push(other),
        }
    }
    Some(out)
}

/// The anchors GitHub gives a document's headings (lowercased, punctuation
/// other than '-' and '_' dropped, spaces to '-', "-1", "-2"… for repeats),
/// plus explicit `<a name="…">` / `id="…"` anchors.
fn anchors(text: &str) -> HashSet<String> {
    let mut seen = HashSet::new();
    for (_, line) in prose_lines(text) {
        for key in ["name=\"", "id=\""] {
            let mut rest = line.as_str();
            while let Some(at) = rest.find(key) {
                let after = &rest[at + key.len()..];
                if let Some(end) = after.find('"') {
                    seen.insert(after[..end].to_string());
                }
                rest = after;
            }
        }
    }
    // Headings from the raw lines: code spans' text is part of the slug.
    let mut fence = false;
    for line in text.lines() {
        if line.trim_start().starts_with("```") || line.trim_start().starts_with("~~~") {
            fence = !fence;
            continue;
        }
        if fence {
            continue;
        }
        let hashes = line.chars().take_while(|&c| c == '#').count();
        if !(1..=6).contains(&hashes) || !line[hashes..].starts_with(' ') {
            continue;
        }
        let base = slug(line[hashes..].trim().trim_end_matches('#').trim());
        let mut candidate = base.clone();
        let mut n = 0;
        while seen.contains(&candidate) {
            n += 1;
            candidate = format!("{base}-{n}");
        }
        seen.insert(candidate);
    }
    seen
}

fn slug(heading: &str) -> String {
    heading
        .to_lowercase()
        .chars()
        .filter_map(|c| match c {
            ' ' => Some('-'),
            '-' | '_' => Some(c),
            c if c.is_alphanumeric() => Some(c),
            _ => None,
        })
        .collect()
}

#[test]
fn slugs_follow_github() {
    assert_eq!(slug("Two hosts: the bridge"), "two-hosts-the-bridge");
    assert_eq!(
        slug("`telepass sim` outputs (`--out DIR`, default `out/`)"),
        "telepass-sim-outputs---out-dir-default-out"
    );
    assert_eq!(
        slug("two_mass_pd: off, PTDPC and TDPA over delay × gain"),
        "two_mass_pd-off-ptdpc-and-tdpa-over-delay--gain"
    );
    let a = anchors("# A\n\n```\n# not a heading\n```\n\n## A\n");
    assert!(a.contains("a") && a.contains("a-1") && !a.contains("not-a-heading"));
}

#[test]
fn link_checker_rejects_what_it_should() {
    let root = Path::new(ROOT).canonicalize().unwrap();
    let readme = root.join("README.md");
    assert!(check_link(&root, &readme, "docs/deploying.md#on-an-rt-box").is_ok());
    assert!(check_link(&root, &readme, "docs/no-such-page.md").is_err());
    assert!(check_link(&root, &readme, "docs/deploying.md#no-such-heading").is_err());
    assert!(check_link(&root, &readme, "../shared/README.md").is_err());
    assert!(check_link(&root, &readme, "#no-such-heading").is_err());
    let found = links(
        "[a](x.md) `[b](y.md)` ![c](img/c.png \"t\") [d](https://e.org)\n```\n[f](g.md)\n```\n[r]: ref.md\n",
    );
    let targets: Vec<_> = found.iter().map(|(_, t)| t.as_str()).collect();
    assert_eq!(targets, ["x.md", "img/c.png", "ref.md"]);
}
