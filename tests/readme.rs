//! README facts that must not drift from the code.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

/// The wire layout in README is the one the protocol crate generates from
/// its `offset_of!`-checked field tables (headings demoted by two levels).
#[test]
fn readme_wire_layout_matches_the_code() {
    let readme =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md")).unwrap();
    let begin = readme
        .find("<!-- layout:begin")
        .expect("layout:begin marker");
    let body_start = begin + readme[begin..].find("-->\n").unwrap() + 4;
    let end = readme
        .find("<!-- layout:end -->")
        .expect("layout:end marker");
    let in_readme = readme[body_start..end].trim();

    let generated = protocol::layout_markdown();
    let body = generated.splitn(3, '\n').nth(2).unwrap();
    let expected: Vec<String> = body
        .lines()
        .map(|l| {
            if l.starts_with('#') {
                format!("##{l}")
            } else {
                l.to_string()
            }
        })
        .collect();
    assert_eq!(
        in_readme,
        expected.join("\n").trim(),
        "README wire layout is stale"
    );
}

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
