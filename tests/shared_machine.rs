//! A machine shared by root and users (issue 16). After a run as root (as
//! the systemd units run), a user's `telepass run` must say whose iceoryx2
//! folder is in the way and how out, once, and leave nothing behind; with
//! iceoryx2 state of its own the same user's run works and warns about each
//! real-time setting it could not apply.
//!
//! It needs a second uid, so it runs only as root (CI): the user is uid/gid
//! 65534 through `setpriv` (util-linux). Every run gets a private iceoryx2
//! root path (`TELEPASS_IPC_ROOT`) and namespace: nothing else on the
//! machine is touched, and a guard removes all of it even when an
//! assertion fails.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use testkit::*;

use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use protocol::{ROOT_ENV, SHM_DIR, namespace_prefix};

/// `nobody`/`nogroup` on Debian.
const USER: u32 = 65534;

/// Removes the test's iceoryx2 root paths and its namespaces' shared memory
/// on drop (declared after the scratch folder, so it runs first).
struct Cleanup {
    roots: Vec<PathBuf>,
    prefixes: Vec<String>,
}

impl Drop for Cleanup {
    fn drop(&mut self) {
        for r in &self.roots {
            let _ = std::fs::remove_dir_all(r);
        }
        for e in std::fs::read_dir(SHM_DIR).into_iter().flatten().flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if self.prefixes.iter().any(|p| name.starts_with(p)) {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
}

/// `telepass args` as uid/gid 65534 without supplementary groups, with
/// `root` as iceoryx2's root path and an ordinary user's limits (no
/// real-time priority, 8 MiB lockable), whatever the CI's root has.
fn as_user(root: &Path, args: &[&str]) -> Output {
    let (uid, gid) = (format!("--reuid={USER}"), format!("--regid={USER}"));
    Command::new("prlimit")
        .args(["--rtprio=0:0", "--memlock=8388608:8388608", "--"])
        .args(["setpriv", &uid, &gid, "--clear-groups", bin()])
        .args(args)
        .env(ROOT_ENV, root)
        .output()
        .expect("prlimit and setpriv (util-linux) must be installed")
}

/// `telepass run` of one short ptdpc run in `namespace` into `out`.
fn run_args<'a>(config: &'a str, out: &'a str, namespace: &'a str, secs: &'a str) -> Vec<&'a str> {
    vec![
        "run",
        "--config",
        config,
        "--pc",
        "ptdpc",
        "--duration",
        secs,
        "--out",
        out,
        "--namespace",
        namespace,
    ]
}

/// Paths under `dir` (recursively) owned by `uid`.
fn owned_by(uid: u32, dir: &Path) -> Vec<PathBuf> {
    let mut found = Vec::new();
    for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let path = e.path();
        let Ok(m) = std::fs::symlink_metadata(&path) else {
            continue;
        };
        if m.uid() == uid {
            found.push(path.clone());
        }
        if m.is_dir() {
            found.extend(owned_by(uid, &path));
        }
    }
    found
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

#[test]
fn a_user_after_root_is_told_whose_folder_and_runs_with_its_own() {
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } != 0 {
        eprintln!(
            "skipped: shared_machine needs root (it runs telepass as uid {USER} via setpriv)"
        );
        return;
    }
    let dir = tempfile::Builder::new()
        .prefix(&format!("telepass-shared-{}-", std::process::id()))
        .tempdir()
        .unwrap();
    // The user writes its output and its own root path in here.
    std::os::unix::fs::chown(dir.path(), Some(USER), Some(USER)).unwrap();
    let config = det_config(dir.path(), 0.5, &[]);
    let config = config.to_str().unwrap();
    let (ns_root, ns_user) = (ns("shared_root"), ns("shared_user"));
    let root_made = dir.path().join("iox-root");
    let own = dir.path().join("iox-own");
    let _cleanup = Cleanup {
        roots: vec![root_made.clone(), own.clone()],
        prefixes: vec![
            namespace_prefix(&ns_root).unwrap(),
            namespace_prefix(&ns_user).unwrap(),
        ],
    };

    // Root's run leaves its iceoryx2 root path behind, root's only.
    let out_root = dir.path().join("out-root");
    let o = Command::new(bin())
        .args(run_args(
            config,
            out_root.to_str().unwrap(),
            &ns_root,
            "0.3",
        ))
        .env(ROOT_ENV, &root_made)
        .output()
        .unwrap();
    assert!(o.status.success(), "root's run: {}", text(&o.stderr));
    let m = std::fs::metadata(&root_made).unwrap();
    assert_eq!((m.uid(), m.mode() & 0o777), (0, 0o750), "iceoryx2 changed");

    // The user's run fails before it creates anything, and says so once.
    let out_user = dir.path().join("out-user");
    let out = out_user.to_str().unwrap();
    let o = as_user(&root_made, &run_args(config, out, &ns_user, "3"));
    let err = text(&o.stderr);
    assert!(!o.status.success(), "{err}");
    assert_eq!(err.matches("cannot use iceoryx2's").count(), 1, "{err}");
    let named = format!(
        "folder {}: it is owned by root (uid 0)",
        root_made.display()
    );
    assert!(err.contains(&named), "{err}");
    assert!(err.contains("mode 0750 (rwxr-x---)"), "{err}");
    assert!(err.contains(&format!("uid {USER}")), "{err}");
    let remove = format!("sudo rm -rf {}", root_made.display());
    assert!(err.contains(&remove) && err.contains(ROOT_ENV), "{err}");
    assert!(!err.contains("NodeCreationFailure"), "{err}");
    let made: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with("out-user"))
        .collect();
    assert!(made.is_empty(), "output left: {made:?}");
    for place in [Path::new(SHM_DIR), root_made.as_path()] {
        assert_eq!(
            owned_by(USER, place),
            Vec::<PathBuf>::new(),
            "left in {place:?}"
        );
    }

    // With a root path of its own the same user runs, warned about each
    // real-time setting it lacks, and leaves no shared memory.
    let o = as_user(&own, &run_args(config, out, &ns_user, "0.5"));
    let err = text(&o.stderr);
    assert!(o.status.success(), "{err}");
    for role in ["master", "slave", "shim"] {
        for (setting, effect) in [
            ("SCHED_FIFO", "SCHED_OTHER"),
            ("mlockall", "pageable"),
            ("cpu_dma_latency", "wake the loop late"),
        ] {
            let warned = err.lines().any(|l| {
                l.starts_with(&format!("{role}: warning: not applied: {setting}"))
                    && l.contains(effect)
            });
            assert!(warned, "no {setting} warning of the {role}: {err}");
        }
    }
    assert_eq!(owned_by(USER, Path::new(SHM_DIR)), Vec::<PathBuf>::new());
}
