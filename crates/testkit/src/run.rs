//! Shared pieces of the integration tests: unique namespaces, scratch
//! folders, short deterministic configs, the real binary, and a heartbeat
//! watcher on the `status` service (the readiness signal).

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::{Node, ipc};
use protocol::{ProcState, Role, SERVICE_STATUS, ServiceQos, StatusSample};

use crate::bin;

/// A namespace no other test (or concurrent test run) uses. The first call
/// in a test process also removes what earlier test processes that died
/// (killed, or aborted mid-test) left of their namespaces.
pub fn ns(name: &str) -> String {
    static SWEPT: std::sync::Once = std::sync::Once::new();
    SWEPT.call_once(sweep_dead_test_namespaces);
    format!("t{}_{name}", std::process::id())
}

/// The test namespaces (`t<pid>_…` here, `tp_test_<pid>_…` in the
/// protocol crate's tests) whose iceoryx2 files are in shared memory while
/// their test process is gone: each is cleaned as a run's end would
/// (`protocol::cleanup_namespace` touches nothing while a node of it lives).
fn sweep_dead_test_namespaces() {
    let mut seen = std::collections::BTreeSet::new();
    let Ok(entries) = std::fs::read_dir(protocol::SHM_DIR) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if let Some((namespace, pid)) = dead_test_namespace(&name)
            && !Path::new(&format!("/proc/{pid}")).exists()
        {
            seen.insert(namespace);
        }
    }
    for namespace in seen {
        let _ = protocol::cleanup_namespace(&namespace);
    }
}

/// `tp_<namespace>_<16 hex>_…` of a test namespace: (namespace, its pid).
fn dead_test_namespace(file: &str) -> Option<(String, u32)> {
    let rest = file.strip_prefix("tp_")?;
    // The namespace ends before the first `_<16 hex digits>_`.
    let bytes = rest.as_bytes();
    let end = (0..bytes.len()).find(|&i| {
        bytes[i] == b'_'
            && bytes.len() > i + 18
            && bytes[i + 1..i + 17].iter().all(u8::is_ascii_hexdigit)
            && bytes[i + 17] == b'_'
    })?;
    let namespace = &rest[..end];
    let digits = namespace
        .strip_prefix("tp_test_")
        .or_else(|| namespace.strip_prefix('t'))?;
    let pid = digits.split('_').next()?.parse().ok()?;
    Some((namespace.to_string(), pid))
}

#[cfg(test)]
mod tests {
    use super::dead_test_namespace;

    #[test]
    fn test_namespaces_and_their_pids_are_read_from_file_names() {
        assert_eq!(
            dead_test_namespace(
                "tp_t3615_norestart_15f412d0793253c9_9204dd183d1c4d8e_node.0_10_0.global_mgmt"
            ),
            Some(("t3615_norestart".into(), 3615))
        );
        assert_eq!(
            dead_test_namespace("tp_tp_test_4890_remnant_bac7c2854a428d8e_1.data"),
            Some(("tp_test_4890_remnant".into(), 4890))
        );
        // A deployment's namespace is nobody's test.
        assert_eq!(
            dead_test_namespace("tp_telepass_0123456789abcdef_x.data"),
            None
        );
        assert_eq!(dead_test_namespace("iox2_x"), None);
    }
}

/// A test's scratch folder, removed when the test ends (kept, and named on
/// stderr, when it fails, for a look at what the processes wrote).
#[derive(Debug)]
pub struct Scratch(Option<tempfile::TempDir>);

impl std::ops::Deref for Scratch {
    type Target = Path;
    fn deref(&self) -> &Path {
        self.0.as_ref().map_or(Path::new(""), |d| d.path())
    }
}

impl Scratch {
    /// The folder (as `tempfile::TempDir::path`).
    pub fn path(&self) -> &Path {
        self
    }
}

impl AsRef<Path> for Scratch {
    fn as_ref(&self) -> &Path {
        self
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if std::thread::panicking()
            && let Some(d) = self.0.take()
        {
            eprintln!("kept {} for inspection", d.keep().display());
        }
    }
}

pub fn scratch(name: &str) -> Scratch {
    let prefix = format!("telepass-test-{}-{name}-", std::process::id());
    Scratch(Some(
        tempfile::Builder::new().prefix(&prefix).tempdir().unwrap(),
    ))
}

/// Sets `key = value` in `[section]` of a TOML text (the key must exist).
pub fn set(text: &str, section: &str, key: &str, value: &str) -> String {
    let mut out = Vec::new();
    let mut in_section = false;
    let mut done = false;
    for line in text.lines() {
        let t = line.trim_start();
        if t.starts_with('[') {
            in_section = t.starts_with(&format!("[{section}]"));
        }
        let is_key = t.starts_with(&format!("{key} ")) || t.starts_with(&format!("{key}="));
        if in_section && is_key && !done {
            out.push(format!("{key} = {value}"));
            done = true;
        } else {
            out.push(line.to_string());
        }
    }
    assert!(done, "no {key} in [{section}]");
    out.join("\n") + "\n"
}

/// rt-config/deterministic.toml with `duration_s` and the given overrides,
/// written into `dir`.
pub fn det_config(dir: &Path, duration_s: f64, overrides: &[(&str, &str, &str)]) -> PathBuf {
    let mut text = std::fs::read_to_string(crate::preset("deterministic")).unwrap();
    text = set(&text, "experiment", "duration_s", &duration_s.to_string());
    for (section, key, value) in overrides {
        text = set(&text, section, key, value);
    }
    let path = dir.join("experiment.toml");
    std::fs::write(&path, text).unwrap();
    path
}

pub fn telepass(args: &[&str]) -> Output {
    Command::new(bin())
        .args(args)
        .output()
        .expect("run telepass")
}

pub fn spawn(args: &[&str]) -> Child {
    Command::new(bin())
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("spawn telepass")
}

/// A child process that is stopped (and reaped) if the test ends early, so
/// a failed test leaves no deployment running: SIGTERM first, so a
/// supervisor stops its processes and cleans the namespace, SIGKILL if it
/// has not exited 15 s later.
#[derive(Debug)]
pub struct KillOnDrop(pub Option<Child>);

impl KillOnDrop {
    /// Waits for the child to exit on its own and returns its output.
    pub fn wait(mut self) -> Output {
        wait_output(self.0.take().unwrap())
    }
}

impl Drop for KillOnDrop {
    fn drop(&mut self) {
        if let Some(mut c) = self.0.take() {
            // SAFETY: kill takes a pid and a signal number only.
            unsafe { libc::kill(c.id() as i32, libc::SIGTERM) };
            let began = Instant::now();
            while matches!(c.try_wait(), Ok(None)) && began.elapsed() < Duration::from_secs(15) {
                std::thread::sleep(Duration::from_millis(20));
            }
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

pub fn wait_output(child: Child) -> Output {
    child.wait_with_output().expect("wait for telepass")
}

pub fn report(out: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap()
}

/// Watches the heartbeats of a namespace. Dropping it removes the
/// namespace's remaining iceoryx2 resources: the watcher's own node outlives
/// `telepass run`, so the supervisor's end-of-run cleanup leaves the
/// namespace alone while the watcher exists.
pub struct Watcher {
    namespace: String,
    node: Option<Node<ipc::Service>>,
    sub: Option<Subscriber<ipc::Service, StatusSample, ()>>,
}

impl std::fmt::Debug for Watcher {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Watcher")
            .field("namespace", &self.namespace)
            .finish_non_exhaustive()
    }
}

impl Drop for Watcher {
    fn drop(&mut self) {
        self.sub.take();
        self.node.take();
        let _ = protocol::cleanup_namespace(&self.namespace);
    }
}

impl Watcher {
    pub fn new(namespace: &str) -> Self {
        let node = protocol::make_node(namespace, "test_watcher").unwrap();
        let sub = protocol::open_subscriber(&node, namespace, SERVICE_STATUS, &ServiceQos::STATUS)
            .unwrap();
        Self {
            namespace: namespace.to_string(),
            node: Some(node),
            sub: Some(sub),
        }
    }

    /// Blocks until a heartbeat of `role` satisfies `pred` (or panics after
    /// `timeout`), returning it. Polls the subscriber every millisecond.
    pub fn wait_for(
        &self,
        role: Role,
        timeout: Duration,
        pred: impl Fn(&StatusSample) -> bool,
    ) -> StatusSample {
        let began = Instant::now();
        loop {
            while let Some(s) = self.sub.as_ref().unwrap().receive().unwrap() {
                let st = *s.payload();
                if st.role == role.to_wire() && pred(&st) {
                    return st;
                }
            }
            assert!(
                began.elapsed() < timeout,
                "no matching {role:?} heartbeat within {timeout:?}"
            );
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// Waits until `role` is running its loop with at least `cycles` done.
    pub fn running(&self, role: Role, cycles: u64) -> StatusSample {
        self.wait_for(role, Duration::from_secs(30), |st| {
            let state = ProcState::from_wire(st.state);
            matches!(state, Some(ProcState::Running | ProcState::SafeState)) && st.cycle >= cycles
        })
    }
}

/// The column names of a CSV (its first line).
pub fn csv_header(path: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    text.lines()
        .next()
        .unwrap_or_else(|| panic!("{}: empty, not even a header", path.display()))
        .split(',')
        .map(str::to_string)
        .collect()
}

/// A CSV's header and its numeric rows (a half-written last line dropped).
pub fn csv_rows(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let mut text =
        std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    // A process killed mid-write can leave half a line: not a row.
    if !text.ends_with('\n') {
        let keep = text.rfind('\n').map_or(0, |i| i + 1);
        text.truncate(keep);
    }
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .unwrap_or_else(|| panic!("{}: empty, not even a header", path.display()))
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(|v| v.parse::<f64>().unwrap()).collect())
        .collect();
    (header, rows)
}

pub fn col(header: &[String], name: &str) -> usize {
    header.iter().position(|h| h == name).unwrap()
}

/// The run's common start time: waits for the start command on `control`
/// (delivered from the supervisor's history to a late subscriber too).
pub fn start_at_ns(node: &Node<ipc::Service>, namespace: &str) -> u64 {
    use protocol::{ControlCommand, ControlSample, SERVICE_CONTROL};
    let sub = protocol::open_subscriber::<ControlSample>(
        node,
        namespace,
        SERVICE_CONTROL,
        &ServiceQos::CONTROL,
    )
    .unwrap();
    let began = Instant::now();
    loop {
        while let Some(s) = sub.receive().unwrap() {
            if s.payload().command == ControlCommand::Start.to_wire() {
                return s.payload().start_at_ns;
            }
        }
        assert!(
            began.elapsed() < Duration::from_secs(30),
            "no start command"
        );
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// Sleeps until the absolute CLOCK_MONOTONIC time `t_ns` (a point on the
/// run's timeline, e.g. to place a fault just before a slave step).
pub fn sleep_until_mono(t_ns: u64) {
    rt::sleep_until_ns(t_ns).expect("clock_nanosleep");
}

impl Watcher {
    pub fn node(&self) -> &Node<ipc::Service> {
        self.node.as_ref().unwrap()
    }
}

/// Sends `sig` to `pid` (panics when the process does not exist).
pub fn signal(pid: u32, sig: libc::c_int) {
    // SAFETY: kill takes a pid and a signal number only.
    assert_eq!(
        unsafe { libc::kill(pid as i32, sig) },
        0,
        "kill({pid}, {sig})"
    );
}

/// `telepass run` of one mode in `namespace`, writing into `out`.
pub fn spawn_run(config: &Path, out: &Path, namespace: &str, pc: &str) -> Child {
    spawn_run_with(config, out, namespace, pc, &[])
}

/// As [`spawn_run`], with more arguments (e.g. `--record FILE`).
pub fn spawn_run_with(
    config: &Path,
    out: &Path,
    namespace: &str,
    pc: &str,
    extra: &[&str],
) -> Child {
    let mut args = vec![
        "run",
        "--config",
        config.to_str().unwrap(),
        "--pc",
        pc,
        "--out",
        out.to_str().unwrap(),
        "--namespace",
        namespace,
    ];
    args.extend_from_slice(extra);
    spawn(&args)
}

/// [`spawn_run_with`] to its end.
pub fn run_with(config: &Path, out: &Path, namespace: &str, pc: &str, extra: &[&str]) -> Output {
    wait_output(spawn_run_with(config, out, namespace, pc, extra))
}

/// Safe-state stretches `(from_s, to_s)` of a CSV's `watchdog` column
/// (`to_s` = None: still set on the last row).
pub fn watchdog_spans(path: &Path) -> Vec<(f64, Option<f64>)> {
    let (h, rows) = csv_rows(path);
    let (t, wd) = (col(&h, "t_s"), col(&h, "watchdog"));
    let mut out = Vec::new();
    let mut open = None;
    for r in &rows {
        match (open, r[wd] != 0.0) {
            (None, true) => open = Some(r[t]),
            (Some(from), false) => {
                out.push((from, Some(r[t])));
                open = None;
            }
            _ => {}
        }
    }
    if let Some(from) = open {
        out.push((from, None));
    }
    out
}

/// The namespace's iceoryx2 files still present (shared memory and files
/// under iceoryx2's root path).
pub fn leftovers(namespace: &str) -> Vec<PathBuf> {
    protocol::namespace_leftovers(namespace).unwrap()
}
