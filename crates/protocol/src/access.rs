//! Preflight: can this process use iceoryx2's files at all?
//!
//! iceoryx2 0.10 (without its `dev_permissions` feature, which telepass does
//! not enable) makes everything owner-only: the root path and its `nodes`
//! and `services` folders are created `rwxr-x---`, node and service files
//! `r--------`, shared-memory segments `rw-------` (only the per-namespace
//! management segment is `rw-rw-rw-`). So after a run as root, another user
//! cannot even enter `/tmp/iceoryx2`, and iceoryx2 only reports
//! `NodeCreationFailure::InternalError`, after it has already created the
//! management segment. [`check_access`] finds the folder, segment or file in
//! the way *before* any iceoryx2 call, and says whose it is and what to do.
//!
//! `TELEPASS_IPC_ROOT` ([`ROOT_ENV`]) moves iceoryx2's root path (read by
//! [`crate::ipc_config`]): a user's own root path and own namespace never
//! meet anybody else's files.

use std::ffi::{CStr, CString};
use std::fmt;
use std::os::unix::ffi::OsStrExt;
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};

use iceoryx2::config::Config;
use iceoryx2::prelude::SemanticString;

/// Where POSIX shared memory (iceoryx2's `shm_open`) appears on Linux.
pub const SHM_DIR: &str = "/dev/shm";

/// Environment variable that overrides iceoryx2's root path (default
/// `/tmp/iceoryx2/`); children of `telepass run` inherit it.
pub const ROOT_ENV: &str = "TELEPASS_IPC_ROOT";

/// Longest root path accepted: iceoryx2 panics when one of its paths
/// exceeds 255 bytes, and under the root they reach 159 (`nodes/`, a node id
/// of up to 39 digits, `/`, a 61-byte prefix, a 40-byte service hash,
/// `.service_tag`).
pub const MAX_ROOT_LEN: usize = 96;

/// A user or group: its id and, when the system knows it, its name.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Who {
    /// `"uid"` or `"gid"`.
    pub kind: &'static str,
    pub id: u32,
    pub name: Option<String>,
}

impl fmt::Display for Who {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.name {
            Some(n) => write!(f, "{n} ({} {})", self.kind, self.id),
            None => write!(f, "{} {}", self.kind, self.id),
        }
    }
}

impl Who {
    fn user(id: u32) -> Self {
        Self {
            kind: "uid",
            id,
            name: user_name(id),
        }
    }

    fn group(id: u32) -> Self {
        Self {
            kind: "gid",
            id,
            name: group_name(id),
        }
    }

    /// How to name it in a shell command (`sudo -u NAME`; a bare `#ID`
    /// would start a shell comment).
    fn arg(&self) -> String {
        self.name
            .clone()
            .unwrap_or_else(|| format!("'#{}'", self.id))
    }
}

/// A file mode, shown as `0750 (rwxr-x---)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Mode(pub u32);

impl fmt::Display for Mode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let m = self.0 & 0o7777;
        let bits: String = (0..9)
            .map(|i| {
                let on = m & (0o400 >> i) != 0;
                if on { ['r', 'w', 'x'][i % 3] } else { '-' }
            })
            .collect();
        write!(f, "{m:04o} ({bits})")
    }
}

/// What iceoryx2 must be allowed to do with a path.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Need {
    /// Search a folder on the way.
    Enter,
    /// Create entries in a folder (search and write).
    Create,
    /// List and create entries (read, search and write).
    ListCreate,
    /// Open a file or segment for reading and writing.
    ReadWrite,
    /// Open a file for reading.
    Read,
}

impl Need {
    fn mode(self) -> libc::c_int {
        match self {
            Need::Enter => libc::X_OK,
            Need::Create => libc::W_OK | libc::X_OK,
            Need::ListCreate => libc::R_OK | libc::W_OK | libc::X_OK,
            Need::ReadWrite => libc::R_OK | libc::W_OK,
            Need::Read => libc::R_OK,
        }
    }
}

impl fmt::Display for Need {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Need::Enter => "enter",
            Need::Create => "enter and write",
            Need::ListCreate => "list, enter and write",
            Need::ReadWrite => "read and write",
            Need::Read => "read",
        })
    }
}

/// One numbered line per way out, after the explanation.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Fixes(pub Vec<String>);

impl fmt::Display for Fixes {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("to fix it, one of:")?;
        for (i, fix) in self.0.iter().enumerate() {
            write!(f, "\n  {}. {fix}", i + 1)?;
        }
        Ok(())
    }
}

/// A folder, segment or file iceoryx2 needs and this process may not use.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "cannot use iceoryx2's {what} {}: it is owned by {owner}, group {group}, mode {mode}, \
     and this process runs as {user}, which may not {need} it ({why}).\n{fixes}",
    .path.display()
)]
pub struct Denied {
    /// "folder", "shared-memory segment" or "service file".
    pub what: &'static str,
    pub path: PathBuf,
    pub owner: Who,
    pub group: Who,
    pub mode: Mode,
    pub user: Who,
    pub need: Need,
    pub why: String,
    pub fixes: Fixes,
}

/// Why iceoryx2 cannot work here; shown to the user as is.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum AccessError {
    #[error(transparent)]
    Denied(Box<Denied>),
    #[error("iceoryx2 needs a folder at {}, but something else is there; remove or rename it", .path.display())]
    NotAFolder { path: PathBuf },
    #[error(
        "{ROOT_ENV}={value:?}: iceoryx2's root path must be absolute and at most {MAX_ROOT_LEN} \
         bytes long (iceoryx2 builds paths of up to 255 bytes under it)"
    )]
    BadRoot { value: String },
}

/// Checks that this process may do what iceoryx2 does to create a node and
/// open services in `namespace` with `config` (from [`crate::ipc_config`]):
/// create `<root>/nodes/<id>/`, files in `<root>/services/`, and segments
/// with the namespace's prefix in `/dev/shm`, and open the namespace's
/// existing segments and service files. Only another user's entries are
/// judged (our own are at most half-created by a sibling process).
pub fn check_access(namespace: &str, config: &Config) -> Result<(), AccessError> {
    let root = os_path(config.global.root_path().as_bytes());
    let prefix = String::from_utf8_lossy(config.global.prefix.as_bytes()).into_owned();
    // SAFETY: geteuid has no preconditions and cannot fail.
    let uid = unsafe { libc::geteuid() };
    let ctx = Ctx {
        namespace,
        root: &root,
        prefix: &prefix,
        user: Who::user(uid),
    };
    let nodes = os_path(config.global.node_dir().as_bytes());
    let services = os_path(config.global.service_dir().as_bytes());
    ctx.tree(&nodes, "iceoryx2 creates every node's files under it")?;
    ctx.tree(&services, "iceoryx2 creates every service's files under it")?;
    ctx.tree(Path::new(SHM_DIR), "iceoryx2's shared memory lives there")?;
    ctx.entries(Path::new(SHM_DIR), "shared-memory segment", Need::ReadWrite)?;
    ctx.entries(&services, "service file", Need::Read)?;
    Ok(())
}

/// iceoryx2's root path from [`ROOT_ENV`], when set.
pub(crate) fn env_root() -> Result<Option<iceoryx2::prelude::Path>, AccessError> {
    match std::env::var_os(ROOT_ENV) {
        Some(v) if !v.is_empty() => root_path(&v).map(Some),
        _ => Ok(None),
    }
}

/// `value` as iceoryx2's root path: absolute, short enough, with the
/// trailing slash iceoryx2's default has.
fn root_path(value: &std::ffi::OsStr) -> Result<iceoryx2::prelude::Path, AccessError> {
    let mut bytes = value.as_bytes().to_vec();
    if !bytes.ends_with(b"/") {
        bytes.push(b'/');
    }
    let bad = || AccessError::BadRoot {
        value: value.to_string_lossy().into_owned(),
    };
    if !bytes.starts_with(b"/") || bytes.len() > MAX_ROOT_LEN {
        return Err(bad());
    }
    iceoryx2::prelude::Path::new(&bytes).map_err(|_| bad())
}

/// iceoryx2's bytes as a path, without its trailing slash.
fn os_path(bytes: &[u8]) -> PathBuf {
    let trimmed = match bytes {
        [rest @ .., b'/'] if !rest.is_empty() => rest,
        b => b,
    };
    PathBuf::from(std::ffi::OsStr::from_bytes(trimmed))
}

struct Ctx<'a> {
    namespace: &'a str,
    root: &'a Path,
    prefix: &'a str,
    user: Who,
}

impl Ctx<'_> {
    /// Every existing folder from `/` to `target` must be enterable, the
    /// target listable and writable; where the chain ends, iceoryx2 creates
    /// the rest, so the last existing folder must be writable.
    fn tree(&self, target: &Path, why: &str) -> Result<(), AccessError> {
        let mut walked = PathBuf::new();
        let mut parent: Option<(PathBuf, std::fs::Metadata)> = None;
        for part in target.components() {
            walked.push(part);
            match std::fs::metadata(&walked) {
                Ok(m) if !m.is_dir() => return Err(AccessError::NotAFolder { path: walked }),
                Ok(m) => {
                    let need = if walked == target {
                        Need::ListCreate
                    } else {
                        Need::Enter
                    };
                    self.require(&walked, &m, need, "folder", why)?;
                    parent = Some((walked.clone(), m));
                }
                Err(_) => {
                    if let Some((p, m)) = &parent {
                        self.require(p, m, Need::Create, "folder", why)?;
                    }
                    return Ok(());
                }
            }
        }
        Ok(())
    }

    /// Entries of `dir` named with the namespace's prefix that belong to
    /// someone else must allow `need`.
    fn entries(&self, dir: &Path, what: &'static str, need: Need) -> Result<(), AccessError> {
        let Ok(list) = std::fs::read_dir(dir) else {
            return Ok(());
        };
        for e in list.flatten() {
            if !e.file_name().as_bytes().starts_with(self.prefix.as_bytes()) {
                continue;
            }
            let path = e.path();
            if let Ok(m) = std::fs::metadata(&path)
                && m.uid() != self.user.id
            {
                let why = format!(
                    "it is namespace {:?}'s, and iceoryx2 lets only its owner open it",
                    self.namespace
                );
                self.require(&path, &m, need, what, &why)?;
            }
        }
        Ok(())
    }

    fn require(
        &self,
        path: &Path,
        m: &std::fs::Metadata,
        need: Need,
        what: &'static str,
        why: &str,
    ) -> Result<(), AccessError> {
        if may(path, need.mode()) {
            return Ok(());
        }
        let owner = Who::user(m.uid());
        let fixes = if what == "folder" {
            self.folder_fixes(path, &owner)
        } else {
            self.entry_fixes(&owner)
        };
        Err(AccessError::Denied(Box::new(Denied {
            what,
            path: path.to_path_buf(),
            group: Who::group(m.gid()),
            owner,
            mode: Mode(m.mode()),
            user: self.user.clone(),
            need,
            why: why.to_string(),
            fixes: Fixes(fixes),
        })))
    }

    fn folder_fixes(&self, path: &Path, owner: &Who) -> Vec<String> {
        let mut out = vec![run_as(owner)];
        if path.starts_with(self.root) {
            out.push(format!(
                "when no iceoryx2 process runs on this machine (no deployment, no monitor), \
                 remove it as its owner: `{}rm -rf {}`",
                sudo(owner),
                self.root.display()
            ));
        }
        out.push(self.own_root());
        out
    }

    fn entry_fixes(&self, owner: &Who) -> Vec<String> {
        let p = self.prefix;
        let fix = format!(
            "if no process of namespace {:?} runs any more, remove what it left, as its owner: \
             `{}rm -f {SHM_DIR}/{p}* {}/services/{p}*`",
            self.namespace,
            sudo(owner),
            self.root.display(),
        );
        vec![run_as(owner), self.own_root(), fix]
    }

    /// A root path and a namespace of this user's own.
    fn own_root(&self) -> String {
        let me = self
            .user
            .name
            .clone()
            .unwrap_or_else(|| self.user.id.to_string());
        let dir = match std::env::var_os("XDG_RUNTIME_DIR") {
            Some(d) if !d.is_empty() => PathBuf::from(d).join("iceoryx2"),
            _ => PathBuf::from(format!("/tmp/iceoryx2-{me}")),
        };
        format!(
            "use a root path and a namespace of your own (both, so no name meets another \
             user's): `{ROOT_ENV}={} telepass … --namespace {}-{me}` (every telepass \
             command that should meet this one needs the same two)",
            dir.display(),
            self.namespace
        )
    }
}

fn run_as(owner: &Who) -> String {
    format!(
        "run as {}, whose files these are (e.g. the user the deployment runs as): \
         `{}telepass …`",
        owner,
        sudo(owner)
    )
}

fn sudo(owner: &Who) -> String {
    if owner.id == 0 {
        "sudo ".into()
    } else {
        format!("sudo -u {} ", owner.arg())
    }
}

/// `faccessat(AT_EACCESS)`: the kernel's answer for the effective ids,
/// supplementary groups, ACLs and capabilities (root passes).
fn may(path: &Path, mode: libc::c_int) -> bool {
    let Ok(c) = CString::new(path.as_os_str().as_bytes()) else {
        return false;
    };
    // SAFETY: `c` is a valid NUL-terminated path for the duration of the call.
    unsafe { libc::faccessat(libc::AT_FDCWD, c.as_ptr(), mode, libc::AT_EACCESS) == 0 }
}

/// Largest buffer tried for a passwd/group entry (a big group's member list
/// can be long); ERANGE doubles from 1 KiB up to this.
const MAX_ENTRY_BUF: usize = 1 << 20;

fn user_name(uid: u32) -> Option<String> {
    let mut len = 1024;
    while len <= MAX_ENTRY_BUF {
        let mut buf = vec![0 as libc::c_char; len];
        // SAFETY: zeroed passwd is a valid out-parameter.
        let mut pwd: libc::passwd = unsafe { std::mem::zeroed() };
        let mut out: *mut libc::passwd = std::ptr::null_mut();
        // SAFETY: every pointer is valid and `len` is `buf`'s length.
        let rc = unsafe { libc::getpwuid_r(uid, &mut pwd, buf.as_mut_ptr(), len, &mut out) };
        if rc == libc::ERANGE {
            len *= 2;
            continue;
        }
        if rc != 0 || out.is_null() || pwd.pw_name.is_null() {
            return None;
        }
        // SAFETY: on success pw_name is a NUL-terminated string inside `buf`.
        return Some(
            unsafe { CStr::from_ptr(pwd.pw_name) }
                .to_string_lossy()
                .into_owned(),
        );
    }
    None
}

fn group_name(gid: u32) -> Option<String> {
    let mut len = 1024;
    while len <= MAX_ENTRY_BUF {
        let mut buf = vec![0 as libc::c_char; len];
        // SAFETY: zeroed group is a valid out-parameter.
        let mut grp: libc::group = unsafe { std::mem::zeroed() };
        let mut out: *mut libc::group = std::ptr::null_mut();
        // SAFETY: every pointer is valid and `len` is `buf`'s length.
        let rc = unsafe { libc::getgrgid_r(gid, &mut grp, buf.as_mut_ptr(), len, &mut out) };
        if rc == libc::ERANGE {
            len *= 2;
            continue;
        }
        if rc != 0 || out.is_null() || grp.gr_name.is_null() {
            return None;
        }
        // SAFETY: on success gr_name is a NUL-terminated string inside `buf`.
        return Some(
            unsafe { CStr::from_ptr(grp.gr_name) }
                .to_string_lossy()
                .into_owned(),
        );
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A config whose root path is a fresh folder of this test.
    fn config_at(root: &Path) -> Config {
        let mut c =
            crate::ipc::ipc_config(&format!("tp_test_{}_access", std::process::id())).unwrap();
        let bytes = format!("{}/", root.display());
        c.global
            .set_root_path(&iceoryx2::prelude::Path::new(bytes.as_bytes()).unwrap());
        c
    }

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("tp-access-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn modes_read_like_ls() {
        assert_eq!(Mode(0o40750).to_string(), "0750 (rwxr-x---)");
        assert_eq!(Mode(0o100400).to_string(), "0400 (r--------)");
        assert_eq!(os_path(b"/tmp/iceoryx2/"), PathBuf::from("/tmp/iceoryx2"));
        assert_eq!(os_path(b"/"), PathBuf::from("/"));
    }

    #[test]
    fn root_paths_must_be_absolute_and_short() {
        let ok = root_path(std::ffi::OsStr::new("/run/user/1000/iceoryx2")).unwrap();
        assert_eq!(ok.as_bytes(), b"/run/user/1000/iceoryx2/");
        for bad in ["relative/iox", &format!("/{}", "x".repeat(MAX_ROOT_LEN))] {
            let err = root_path(std::ffi::OsStr::new(bad)).unwrap_err();
            assert!(matches!(err, AccessError::BadRoot { .. }), "{bad}: {err}");
        }
    }

    #[test]
    fn a_missing_root_under_a_writable_folder_passes() {
        let d = scratch("missing");
        std::fs::create_dir_all(&d).unwrap();
        let c = config_at(&d.join("not/yet"));
        assert_eq!(check_access("q", &c), Ok(()));
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_file_in_place_of_a_folder_is_named() {
        let d = scratch("file");
        std::fs::create_dir_all(&d).unwrap();
        std::fs::write(d.join("nodes"), b"").unwrap();
        let err = check_access("q", &config_at(&d));
        assert_eq!(
            err,
            Err(AccessError::NotAFolder {
                path: d.join("nodes")
            })
        );
        let _ = std::fs::remove_dir_all(&d);
    }
}
