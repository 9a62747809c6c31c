//! What the root package's integration tests (`tests/`) and harness-less
//! benches (`benches/`) share, as a dev-dependency: the real `telepass`
//! binary ([`bin`]), the workspace root ([`root`]), scratch folders, short
//! deterministic configs, child processes stopped on drop, a heartbeat
//! watcher on the `status` service, CSV readers (all at the top level), the
//! benches' machine facts, cyclictest and stress-ng ([`bench`]), and two
//! emulated hosts with their bridges and TLS certificates ([`hosts`]).

// Test code: a failed unwrap is a failed test.
#![allow(clippy::unwrap_used)]

pub mod bench;
pub mod hosts;
mod run;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

pub use rt::now_ns;
pub use run::*;

/// The workspace root (where `Cargo.toml`, `rt-config/` and `target/` are).
pub fn root() -> &'static Path {
    let kit = Path::new(env!("CARGO_MANIFEST_DIR"));
    kit.parent().and_then(Path::parent).unwrap_or(kit)
}

/// `rt-config/NAME.toml`.
pub fn preset(name: &str) -> PathBuf {
    root().join("rt-config").join(format!("{name}.toml"))
}

/// The telepass binary: `TELEPASS_BIN`, else the one cargo built beside the
/// running test or bench (`<target>/<profile>/deps/NAME-HASH` →
/// `<target>/<profile>/telepass`), else `target/release/telepass`.
pub(crate) fn find_binary() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("TELEPASS_BIN") {
        return Some(PathBuf::from(p));
    }
    let mut candidates: Vec<PathBuf> = Vec::new();
    if let Ok(exe) = std::env::current_exe()
        && let Some(profile_dir) = exe.parent().and_then(Path::parent)
    {
        candidates.push(profile_dir.join("telepass"));
    }
    candidates.push(root().join("target/release/telepass"));
    candidates.into_iter().find(|p| p.is_file())
}

/// The telepass binary a test runs (found as `find_binary` says; cargo builds it
/// before the root package's tests). Panics when there is none.
pub fn bin() -> &'static str {
    static BIN: OnceLock<String> = OnceLock::new();
    BIN.get_or_init(|| {
        let p = find_binary().expect("no telepass binary beside the test (or TELEPASS_BIN)");
        p.into_os_string()
            .into_string()
            .expect("telepass binary path is not UTF-8")
    })
}
