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
//! assert that it is empty after a run).

use std::path::{Path, PathBuf};

use iceoryx2::prelude::{CallbackProgression, Node, NodeState, SemanticString, ipc};

use crate::ipc::{ProtocolError, cleanup_dead_nodes, ipc_config, namespace_prefix};

/// Where POSIX shared memory (iceoryx2's `shm_open`) appears on Linux.
pub const SHM_DIR: &str = "/dev/shm";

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
    /// Nodes still listed after the dead ones were cleaned (alive, or not
    /// inspectable); when non-zero nothing else was touched.
    pub remaining_nodes: usize,
    /// The global management segment was removed.
    pub removed_global_mgmt: bool,
    /// Other files with the namespace's prefix that were removed.
    pub removed_files: Vec<PathBuf>,
}

/// Nodes of `namespace` iceoryx2 still lists (alive, dead, inaccessible).
pub fn listed_nodes(namespace: &str) -> Result<usize, ProtocolError> {
    let config = ipc_config(namespace)?;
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
    let dead = cleanup_dead_nodes(namespace)?;
    let mut out = NamespaceCleanup {
        dead_cleaned: dead.cleaned,
        dead_failed: dead.failed,
        remaining_nodes: listed_nodes(namespace)?,
        ..Default::default()
    };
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
            out.removed_files.push(path);
        }
    }
    Ok(out)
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

    #[test]
    fn a_node_leaves_the_management_segment_and_cleanup_removes_it() {
        let namespace = format!("tp_test_{}_nsclean", std::process::id());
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

    #[test]
    fn leftovers_only_match_the_own_prefix() {
        let a = format!("tp_test_{}_lo_a", std::process::id());
        let b = format!("{a}x");
        let _node = make_node(&b, "other").unwrap();
        assert!(namespace_leftovers(&a).unwrap().is_empty());
        assert!(!namespace_leftovers(&b).unwrap().is_empty());
    }
}
