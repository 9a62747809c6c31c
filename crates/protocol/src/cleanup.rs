//! End-of-run cleanup of a whole namespace.
//!
//! When every node of a namespace is gone, iceoryx2 0.10 still leaves one
//! file behind: the *global management segment*
//! (`/dev/shm/<prefix><hash>_node.0_10_0.global_mgmt`, a persistent node-id
//! counter that no node owns). [`cleanup_namespace`] removes the dead nodes'
//! resources and, only if no node of the namespace is listed any more, that
//! segment through iceoryx2's own removal function, then anything else that
//! still carries the namespace's prefix under the shared-memory folder or
//! iceoryx2's root path. [`namespace_leftovers`] lists those files (tests
//! assert that it is empty after a run). [`TestNamespace`] does both for a
//! test: it cleans its namespace on drop and fails the test if anything is
//! left.

use std::path::{Path, PathBuf};

use iceoryx2::prelude::{CallbackProgression, Node, NodeState, SemanticString, ipc};

use crate::access::SHM_DIR;
use crate::ipc::{ProtocolError, checked_config, cleanup_dead_nodes, ipc_config, namespace_prefix};

/// How deep [`namespace_leftovers`] looks under iceoryx2's root path
/// (`root/nodes/<node id>/<file>` is depth 3).
const ROOT_DEPTH: usize = 3;

/// Result of [`cleanup_namespace`].
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct NamespaceCleanup {
    /// Dead nodes whose stale resources were removed.
    pub dead_cleaned: usize,
    /// Dead nodes whose resources could not be removed.
    pub dead_failed: usize,
    /// Nodes still alive (or not inspectable) after the dead ones were
    /// cleaned; when non-zero nothing else was touched.
    pub remaining_nodes: usize,
    /// The global management segment was removed.
    pub removed_global_mgmt: bool,
    /// Other files with the namespace's prefix that were removed.
    pub removed_files: Vec<PathBuf>,
}

/// Passes over a namespace's nodes before an undefined one counts as a remnant.
const REMNANT_PASSES: usize = 4;

/// A namespace's listed nodes: alive or not ours to inspect (`live`), and
/// dead or undefined (`unsettled`: another pass may clean them).
#[derive(Debug, Clone, Copy, Default)]
struct Census {
    live: usize,
    unsettled: usize,
}

fn census(namespace: &str) -> Result<Census, ProtocolError> {
    let config = checked_config(namespace)?;
    let mut c = Census::default();
    Node::<ipc::Service>::list(&config, |state: NodeState<ipc::Service>| {
        match state {
            NodeState::Alive(_) | NodeState::Inaccessible(_) => c.live += 1,
            NodeState::Dead(_) | NodeState::Undefined(_) => c.unsettled += 1,
        }
        CallbackProgression::Continue
    })?;
    Ok(c)
}

/// Nodes of `namespace` iceoryx2 still lists (alive, dead, inaccessible).
pub fn listed_nodes(namespace: &str) -> Result<usize, ProtocolError> {
    // Checked: a monitor asks this first, and should hear whose files are
    // in its way rather than iceoryx2's bare permission error.
    let config = checked_config(namespace)?;
    let mut n = 0;
    Node::<ipc::Service>::list(&config, |_: NodeState<ipc::Service>| {
        n += 1;
        CallbackProgression::Continue
    })?;
    Ok(n)
}

/// Removes every iceoryx2 resource of `namespace` once no node of it is
/// left. Call it when the whole deployment has stopped (the end of
/// `telepass run`), after dropping the caller's own node.
///
/// A process of the same namespace that starts *while* this runs could
/// create a fresh management segment after the removal; that is harmless (it
/// only restarts iceoryx2's node counter, node ids also hold the pid and a
/// time stamp).
pub fn cleanup_namespace(namespace: &str) -> Result<NamespaceCleanup, ProtocolError> {
    let mut out = NamespaceCleanup::default();
    // Several processes of a run clean the same dead node at its end; one
    // that loses the race leaves a half-removed node (its details gone, its
    // monitor still there), which iceoryx2 lists as undefined and cannot
    // remove. A node that stays undefined across a few passes apart is such
    // a remnant, not one being created: once nothing alive (or not ours to
    // inspect) is left, its files go with the rest of the prefix below.
    for pass in 0..REMNANT_PASSES {
        let dead = cleanup_dead_nodes(namespace)?;
        out.dead_cleaned += dead.cleaned;
        out.dead_failed = dead.failed;
        let census = census(namespace)?;
        out.remaining_nodes = census.live;
        if census.live > 0 || census.unsettled == 0 {
            break;
        }
        if pass + 1 < REMNANT_PASSES {
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
    }
    if out.remaining_nodes > 0 {
        return Ok(out);
    }
    let config = ipc_config(namespace)?;
    // SAFETY: iceoryx2 requires that no process uses the namespace's domain;
    // none of its nodes is listed any more (checked just above).
    out.removed_global_mgmt = matches!(
        unsafe { iceoryx2::testing::remove_global_mgmt_segment::<ipc::Service>(&config) },
        Ok(true)
    );
    // Anything else with our prefix (an iceoryx2 version that leaves more
    // behind) goes too: the prefix belongs to this namespace alone.
    for path in namespace_leftovers(namespace)? {
        let removed = if path.is_dir() {
            std::fs::remove_dir_all(&path)
        } else {
            std::fs::remove_file(&path)
        };
        if removed.is_ok() {
            // A remnant's own folder (`nodes/<id>/`) goes once empty.
            if let Some(dir) = path.parent().filter(|d| is_node_folder(d)) {
                let _ = std::fs::remove_dir(dir);
            }
            out.removed_files.push(path);
        }
    }
    Ok(out)
}

/// `<root>/nodes/<numeric id>`: a node's own folder (never `nodes/` itself).
fn is_node_folder(dir: &Path) -> bool {
    let numeric = dir
        .file_name()
        .and_then(|n| n.to_str())
        .is_some_and(|n| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()));
    numeric && dir.parent().and_then(Path::file_name) == Some(std::ffi::OsStr::new("nodes"))
}

/// Files and folders named with `namespace`'s iceoryx2 prefix in
/// [`SHM_DIR`] and under iceoryx2's root path (default `/tmp/iceoryx2/`).
pub fn namespace_leftovers(namespace: &str) -> Result<Vec<PathBuf>, ProtocolError> {
    let prefix = namespace_prefix(namespace)?;
    let config = ipc_config(namespace)?;
    let root =
        PathBuf::from(String::from_utf8_lossy(config.global.root_path().as_bytes()).into_owned());
    let mut found = Vec::new();
    find_prefixed(Path::new(SHM_DIR), &prefix, 1, &mut found);
    find_prefixed(&root, &prefix, ROOT_DEPTH, &mut found);
    found.sort();
    found.dedup();
    Ok(found)
}

/// A namespace owned by one test: dropping it runs [`cleanup_namespace`]
/// and then panics if anything of the namespace is still listed or on disk,
/// so a test that leaks iceoryx2 resources fails, and a test that fails (its
/// panic unwinds through the guard) still cleans up; during such an unwind
/// the guard only reports what it could not remove.
///
/// Create it *before* the namespace's nodes and ports: locals drop in
/// reverse order of declaration, so they are gone when the guard cleans.
/// It dereferences to the namespace name (`&ns` passes as `&str`).
///
/// ```no_run
/// let ns = protocol::TestNamespace::new(format!("tp_test_{}_doc", std::process::id()));
/// let node = protocol::make_node(&ns, "doc").unwrap();
/// // ... the test ...
/// # drop(node);
/// // `node`, then `ns`, drop here: nothing of the namespace is left.
/// ```
#[derive(Debug)]
pub struct TestNamespace {
    name: String,
}

impl TestNamespace {
    /// Guards `name`, which no other test or process may use (tests put
    /// their pid and name in it).
    pub fn new(name: impl Into<String>) -> Self {
        Self { name: name.into() }
    }

    pub fn as_str(&self) -> &str {
        &self.name
    }

    /// Cleans the namespace now; `Err` describes what is still left (a node
    /// that is still alive, a file that could not be removed).
    pub fn clean(&self) -> Result<NamespaceCleanup, String> {
        let done = cleanup_namespace(&self.name).map_err(|e| e.to_string())?;
        let left = namespace_leftovers(&self.name).map_err(|e| e.to_string())?;
        if done.remaining_nodes > 0 || done.dead_failed > 0 || !left.is_empty() {
            return Err(format!(
                "namespace {:?} is not clean: {done:?}, files left {left:?}",
                self.name
            ));
        }
        Ok(done)
    }
}

impl std::ops::Deref for TestNamespace {
    type Target = str;

    fn deref(&self) -> &str {
        &self.name
    }
}

impl AsRef<str> for TestNamespace {
    fn as_ref(&self) -> &str {
        &self.name
    }
}

impl std::fmt::Display for TestNamespace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.name)
    }
}

impl Drop for TestNamespace {
    fn drop(&mut self) {
        if let Err(e) = self.clean() {
            if std::thread::panicking() {
                eprintln!("TestNamespace: {e}");
            } else {
                panic!("{e}");
            }
        }
    }
}

/// Entries of `dir` (recursing `depth` levels) whose name starts with
/// `prefix`. Unreadable folders are skipped: they cannot hold our files.
fn find_prefixed(dir: &Path, prefix: &str, depth: usize, found: &mut Vec<PathBuf>) {
    if depth == 0 {
        return;
    }
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let path = e.path();
        if e.file_name().to_string_lossy().starts_with(prefix) {
            found.push(path);
        } else if e.file_type().is_ok_and(|t| t.is_dir()) {
            find_prefixed(&path, prefix, depth - 1, found);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ipc::make_node;

    fn ns(test: &str) -> TestNamespace {
        TestNamespace::new(format!("tp_test_{}_{test}", std::process::id()))
    }

    #[test]
    fn a_node_leaves_the_management_segment_and_cleanup_removes_it() {
        let namespace = ns("nsclean");
        {
            let _node = make_node(&namespace, "short_lived").unwrap();
            assert_eq!(listed_nodes(&namespace).unwrap(), 1);
            // While a node lives, nothing is removed.
            let busy = cleanup_namespace(&namespace).unwrap();
            assert_eq!(busy.remaining_nodes, 1);
            assert!(!busy.removed_global_mgmt);
            assert!(!namespace_leftovers(&namespace).unwrap().is_empty());
        }
        assert_eq!(listed_nodes(&namespace).unwrap(), 0);
        let left = namespace_leftovers(&namespace).unwrap();
        assert!(
            left.iter()
                .any(|p| p.to_string_lossy().ends_with(".global_mgmt")),
            "iceoryx2 no longer leaves its management segment: {left:?}"
        );
        let done = cleanup_namespace(&namespace).unwrap();
        assert_eq!(done.remaining_nodes, 0);
        assert!(done.removed_global_mgmt, "{done:?}");
        assert_eq!(
            namespace_leftovers(&namespace).unwrap(),
            Vec::<PathBuf>::new()
        );
    }

    /// What a run left when two processes cleaned the same dead node at its
    /// end (seen in CI): the node's monitor files and a port tag in its
    /// folder, its details gone. iceoryx2 cannot remove it; the namespace
    /// cleanup does, folder and all, once it stays so across its passes.
    #[test]
    fn a_half_removed_dead_node_goes_with_the_namespace() {
        let namespace = ns("remnant");
        drop(make_node(&namespace, "gone").unwrap());
        let prefix = namespace_prefix(&namespace).unwrap();
        let config = ipc_config(&namespace).unwrap();
        let root = PathBuf::from(
            String::from_utf8_lossy(config.global.root_path().as_bytes()).into_owned(),
        );
        let id = format!("9{:011}{}", std::process::id(), 17);
        let nodes = root.join("nodes");
        let folder = nodes.join(&id);
        std::fs::create_dir_all(&folder).unwrap();
        for (name, bytes) in [
            (format!("{prefix}{id}.node_monitor"), 0),
            (format!("{prefix}{id}.node_monitor_context"), 16),
            (format!("{prefix}{id}.node_monitor_owner_lock"), 0),
        ] {
            std::fs::write(nodes.join(name), vec![0u8; bytes]).unwrap();
        }
        std::fs::write(folder.join(format!("{prefix}123.port_tag")), b"").unwrap();
        assert!(namespace_leftovers(&namespace).unwrap().len() >= 4);
        let done = cleanup_namespace(&namespace).unwrap();
        assert_eq!(done.remaining_nodes, 0, "{done:?}");
        assert_eq!(
            namespace_leftovers(&namespace).unwrap(),
            Vec::<PathBuf>::new()
        );
        assert!(!folder.exists(), "the remnant's folder is left");
    }

    #[test]
    fn leftovers_only_match_the_own_prefix() {
        let a = ns("lo_a");
        let b = TestNamespace::new(format!("{a}x"));
        let _node = make_node(&b, "other").unwrap();
        assert!(namespace_leftovers(&a).unwrap().is_empty());
        assert!(!namespace_leftovers(&b).unwrap().is_empty());
    }

    #[test]
    fn the_guard_cleans_on_drop_and_fails_on_a_live_node() {
        let name = format!("tp_test_{}_guard", std::process::id());
        {
            let guard = TestNamespace::new(name.clone());
            let _node = make_node(&guard, "guarded").unwrap();
            // The node is alive: cleaning now must report it.
            let err = guard.clean().unwrap_err();
            assert!(err.contains("remaining_nodes: 1"), "{err}");
        } // `_node` drops first, then the guard cleans.
        assert_eq!(listed_nodes(&name).unwrap(), 0);
        assert_eq!(namespace_leftovers(&name).unwrap(), Vec::<PathBuf>::new());

        // A guard dropped while its node lives panics (the leaking test fails).
        let leaked = std::panic::catch_unwind(|| {
            let node = make_node(&name, "outlives").unwrap();
            let guard = TestNamespace::new(name.clone());
            drop(guard);
            drop(node);
        });
        assert!(leaked.is_err(), "a guard must not pass over a live node");
        // The node is gone now; a second guard cleans what it left.
        TestNamespace::new(name.clone()).clean().unwrap();
        assert_eq!(namespace_leftovers(&name).unwrap(), Vec::<PathBuf>::new());
    }
}
