//! `telepass run`: starts the shim, slave and master as separate processes,
//! waits for each one's readiness heartbeat, issues the common start, watches
//! the children (restarting a crashed one per `runtime.restart`), forwards
//! SIGINT/SIGTERM, then collects their result files into one [`ModeRun`].

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::Duration;

use config::{Experiment, RestartPolicy};
use iceoryx2::port::update_connections::UpdateConnections;
use protocol::{
    ControlCommand, ControlSample, ProcState, SERVICE_CONTROL, SERVICE_STATUS, ServiceQos,
    StatusSample, make_node, open_publisher, open_subscriber,
};
use ptdpc::PcMode;

use serde::Serialize;

use crate::collect::{self, Fault, ModeRun};
use crate::ports::{Pub, Sub, publish};
use crate::{RuntimeError, period_ns, signals};

/// How the supervisor starts its children.
#[derive(Debug, Clone)]
pub struct SupervisorOpts {
    /// The `telepass` binary (normally `std::env::current_exe()`).
    pub exe: PathBuf,
    /// Passed to every child as `--config`; `None`: the embedded preset.
    pub config: Option<PathBuf>,
    pub namespace: String,
    pub duration_s: f64,
}

/// Lead time of the common start after the last readiness heartbeat.
const START_LEAD_NS: u64 = 20_000_000;
/// How often the supervisor looks at its children.
const POLL: Duration = Duration::from_millis(2);

const ROLES: [&str; 3] = ["shim", "slave", "master"];

struct Proc {
    role: &'static str,
    child: Option<Child>,
    incarnation: u32,
    restarts: u32,
    ready: bool,
}

/// Runs each mode in turn; stops early (keeping what ran) on SIGINT/SIGTERM.
/// `result_dir(mode)` is where that mode's processes write their files.
pub fn run(
    exp: &Experiment,
    opts: &SupervisorOpts,
    modes: &[PcMode],
    result_dir: &dyn Fn(PcMode) -> PathBuf,
) -> Result<Vec<ModeRun>, RuntimeError> {
    for sig in signals::install() {
        eprintln!("run: warning: could not install a {sig} handler");
    }
    let runs = run_modes(exp, opts, modes, result_dir);
    // Every child has exited and the supervisor's node is dropped: remove
    // what the namespace still holds (dead nodes of children killed without
    // a restart, iceoryx2's management segment) so a run leaves nothing in
    // /dev/shm or iceoryx2's root path.
    match protocol::cleanup_namespace(&opts.namespace) {
        Ok(c) if c.remaining_nodes > 0 => eprintln!(
            "run: note: {} other iceoryx2 node(s) still use namespace {:?}; left its shared resources in place",
            c.remaining_nodes, opts.namespace
        ),
        Ok(c) if c.dead_failed > 0 => eprintln!(
            "run: warning: {} dead iceoryx2 node(s) could not be cleaned up",
            c.dead_failed
        ),
        Ok(_) => {}
        Err(e) => eprintln!("run: warning: namespace cleanup failed: {e}"),
    }
    runs
}

fn run_modes(
    exp: &Experiment,
    opts: &SupervisorOpts,
    modes: &[PcMode],
    result_dir: &dyn Fn(PcMode) -> PathBuf,
) -> Result<Vec<ModeRun>, RuntimeError> {
    let node = make_node(
        &opts.namespace,
        &format!("supervisor_{}", std::process::id()),
    )?;
    let status: Sub<StatusSample> =
        open_subscriber(&node, &opts.namespace, SERVICE_STATUS, &ServiceQos::STATUS)?;
    let control: Pub<ControlSample> = open_publisher(
        &node,
        &opts.namespace,
        SERVICE_CONTROL,
        &ServiceQos::CONTROL,
    )?;
    let mut runs = Vec::new();
    let base_id = rt::now_ns();
    for (i, mode) in modes.iter().enumerate() {
        if signals::stop_requested() {
            break;
        }
        let dir = result_dir(*mode);
        std::fs::create_dir_all(&dir).map_err(|e| RuntimeError::io(&dir, e))?;
        let run_id = base_id + i as u64;
        runs.push(run_mode(exp, opts, *mode, run_id, &dir, &status, &control)?);
    }
    Ok(runs)
}

fn run_mode(
    exp: &Experiment,
    opts: &SupervisorOpts,
    mode: PcMode,
    run_id: u64,
    dir: &Path,
    status: &Sub<StatusSample>,
    control: &Pub<ControlSample>,
) -> Result<ModeRun, RuntimeError> {
    let wall = std::time::Instant::now();
    let spawn = |role: &'static str, incarnation: u32| -> Result<Child, RuntimeError> {
        let log = dir.join(format!("{role}-{incarnation}.log"));
        let out = std::fs::File::create(&log).map_err(|e| RuntimeError::io(&log, e))?;
        let mut cmd = Command::new(&opts.exe);
        cmd.arg(role)
            .args(["--pc", mode.name()])
            .args(["--namespace", &opts.namespace])
            .args(["--run-id", &run_id.to_string()])
            .arg("--result-dir")
            .arg(dir)
            .args(["--incarnation", &incarnation.to_string()])
            .args(["--duration", &format!("{}s", opts.duration_s)])
            .stdin(Stdio::null())
            .stdout(out);
        if let Some(c) = &opts.config {
            cmd.arg("--config").arg(c);
        }
        cmd.spawn()
            .map_err(|source| RuntimeError::Spawn { role, source })
    };
    // Old heartbeats (a previous mode's children) must not count as ready.
    while let Ok(Some(_)) = status.receive() {}

    let mut procs = Vec::new();
    for role in ROLES {
        let child = match spawn(role, 0) {
            Ok(c) => c,
            Err(e) => {
                kill_all(&mut procs);
                return Err(e);
            }
        };
        procs.push(Proc {
            role,
            child: Some(child),
            incarnation: 0,
            restarts: 0,
            ready: false,
        });
    }
    if let Err(e) = wait_ready(exp, &mut procs, status) {
        kill_all(&mut procs);
        return Err(e);
    }

    let duration_ns = (opts.duration_s * 1e9).round() as u64;
    let start_at_ns = rt::now_ns() + START_LEAD_NS;
    publish(
        control,
        ControlSample {
            run_id,
            command: ControlCommand::Start.to_wire(),
            _pad: 0,
            start_at_ns,
            duration_ns,
        },
    );
    let end_ns = start_at_ns + duration_ns;
    // Children stop by themselves at the end; past this they are hung.
    let hard_end_ns = end_ns + ((exp.runtime.startup_timeout_s + 5.0) * 1e9) as u64;

    let mut faults: Vec<Fault> = Vec::new();
    let mut interrupted = false;
    let mut stop_sent_ns: Option<u64> = None;
    loop {
        // New subscribers (a restarted child) get the start command from the
        // control history only when the publisher updates its connections.
        let _ = control.update_connections();
        while let Ok(Some(_)) = status.receive() {}
        let now = rt::now_ns();
        if signals::stop_requested() && stop_sent_ns.is_none() {
            interrupted = true;
            stop_sent_ns = Some(now);
            forward_stop(&procs, control, run_id);
        }
        let mut alive = 0;
        for p in procs.iter_mut() {
            let Some(child) = p.child.as_mut() else {
                continue;
            };
            match child.try_wait() {
                Ok(None) => alive += 1,
                Ok(Some(st)) => {
                    p.child = None;
                    if st.success() || interrupted {
                        continue;
                    }
                    let at_s = now.saturating_sub(start_at_ns) as f64 * 1e-9;
                    faults.push(Fault {
                        pc: mode.name().into(),
                        process: p.role.into(),
                        incarnation: p.incarnation,
                        at_s,
                        exit: describe_exit(&st),
                        restarted_at_s: None,
                        safe_state_s: 0.0,
                        safe_states: Vec::new(),
                    });
                    let may_restart = exp.runtime.restart == RestartPolicy::OnFailure
                        && p.restarts < exp.runtime.max_restarts
                        && now + 500_000_000 < end_ns;
                    if may_restart {
                        p.restarts += 1;
                        p.incarnation += 1;
                        match spawn(p.role, p.incarnation) {
                            Ok(c) => {
                                p.child = Some(c);
                                alive += 1;
                            }
                            Err(e) => eprintln!("run: could not restart {}: {e}", p.role),
                        }
                    }
                }
                Err(e) => {
                    eprintln!("run: cannot poll {}: {e}", p.role);
                    p.child = None;
                }
            }
        }
        if alive == 0 {
            break;
        }
        let overdue = stop_sent_ns.is_some_and(|t| now > t + 5_000_000_000) || now > hard_end_ns;
        if overdue {
            for p in procs.iter_mut() {
                if let Some(c) = p.child.as_mut() {
                    eprintln!("run: {} did not stop; killing it", p.role);
                    let _ = c.kill();
                    let _ = c.wait();
                    p.child = None;
                }
            }
            break;
        }
        std::thread::sleep(POLL);
    }
    let incarnations: Vec<(&str, u32)> = procs.iter().map(|p| (p.role, p.incarnation)).collect();
    let mut run = collect::collect(
        exp,
        mode,
        dir,
        &incarnations,
        faults,
        interrupted,
        wall.elapsed().as_secs_f64(),
    )?;
    let master_dt = period_ns(exp.master_hz)? as f64 * 1e-9;
    let slave_dt = period_ns(exp.slave_hz)? as f64 * 1e-9;
    annotate_safe_states(&mut run, master_dt, slave_dt);
    Ok(run)
}

/// One stretch of a side's safe state, from its telemetry's `watchdog`
/// column: the master's feedback watchdog (feedback ramped to zero) or the
/// slave's command watchdog (steering held, vehicle stopped).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SafeState {
    /// "master" or "slave".
    pub side: String,
    /// Run time of the first row with the watchdog set, s.
    pub from_s: f64,
    /// Run time of the first row after it with the watchdog clear; `None`:
    /// still set on the side's last row.
    pub to_s: Option<f64>,
    /// `to_s − from_s`, or up to the end of the last row when it never cleared.
    pub duration_s: f64,
    /// In a fault entry: `from_s` − the fault's `at_s` (how long the
    /// survivor took to enter its safe state after the supervisor saw the
    /// death; the watchdog bound limits it).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub after_fault_s: Option<f64>,
}

/// Every safe-state stretch in `rows` (`(t_s, watchdog)` in time order, one
/// row per `dt_s`).
pub fn safe_state_spans(
    side: &str,
    rows: impl Iterator<Item = (f64, u8)>,
    dt_s: f64,
) -> Vec<SafeState> {
    let mut out = Vec::new();
    let mut open: Option<f64> = None;
    let mut last_t = None;
    for (t, wd) in rows {
        last_t = Some(t);
        match (open, wd != 0) {
            (None, true) => open = Some(t),
            (Some(from_s), false) => {
                out.push(SafeState {
                    side: side.into(),
                    from_s,
                    to_s: Some(t),
                    duration_s: t - from_s,
                    after_fault_s: None,
                });
                open = None;
            }
            _ => {}
        }
    }
    if let (Some(from_s), Some(t1)) = (open, last_t) {
        out.push(SafeState {
            side: side.into(),
            from_s,
            to_s: None,
            duration_s: t1 + dt_s - from_s,
            after_fault_s: None,
        });
    }
    out
}

/// Adds `timing.safe_states` (every stretch per side, faults or not, e.g. a
/// frozen link) and, to each fault, the survivors' first stretch that was
/// still on at or after the fault (same rule as `safe_state_s`).
fn annotate_safe_states(run: &mut ModeRun, master_dt: f64, slave_dt: f64) {
    let master = safe_state_spans(
        "master",
        run.master.iter().map(|r| (r.t_s, r.watchdog)),
        master_dt,
    );
    let slave = safe_state_spans(
        "slave",
        run.slave.iter().map(|r| (r.t_s, r.watchdog)),
        slave_dt,
    );
    for f in run.faults.iter_mut() {
        let survivors: &[(&[SafeState], f64)] = match f.process.as_str() {
            "slave" => &[(&master, master_dt)],
            "master" => &[(&slave, slave_dt)],
            _ => &[(&master, master_dt), (&slave, slave_dt)],
        };
        for (spans, dt) in survivors {
            if let Some(s) = spans.iter().find(|s| s.from_s + dt >= f.at_s) {
                f.safe_states.push(SafeState {
                    after_fault_s: Some(s.from_s - f.at_s),
                    ..s.clone()
                });
            }
        }
    }
    if let serde_json::Value::Object(o) = &mut run.timing {
        o.insert(
            "safe_states".into(),
            serde_json::json!({ "master": master, "slave": slave }),
        );
    }
}

/// Waits for a `Ready` heartbeat from each child's pid.
fn wait_ready(
    exp: &Experiment,
    procs: &mut [Proc],
    status: &Sub<StatusSample>,
) -> Result<(), RuntimeError> {
    let began = rt::now_ns();
    loop {
        while let Ok(Some(s)) = status.receive() {
            let st = *s.payload();
            if st.state == ProcState::Ready.to_wire() {
                for p in procs.iter_mut() {
                    if p.child.as_ref().is_some_and(|c| c.id() == st.pid) {
                        p.ready = true;
                    }
                }
            }
        }
        if procs.iter().all(|p| p.ready) {
            return Ok(());
        }
        for p in procs.iter_mut() {
            if let Some(c) = p.child.as_mut()
                && let Ok(Some(st)) = c.try_wait()
            {
                return Err(RuntimeError::EarlyExit {
                    role: p.role,
                    exit: describe_exit(&st),
                });
            }
        }
        if signals::stop_requested() {
            return Err(RuntimeError::Interrupted);
        }
        let waited_s = (rt::now_ns() - began) as f64 * 1e-9;
        if waited_s > exp.runtime.startup_timeout_s {
            let missing: Vec<&str> = procs.iter().filter(|p| !p.ready).map(|p| p.role).collect();
            return Err(RuntimeError::Timeout {
                what: format!("readiness of {}", missing.join(", ")),
                waited_s,
            });
        }
        std::thread::sleep(POLL);
    }
}

fn forward_stop(procs: &[Proc], control: &Pub<ControlSample>, run_id: u64) {
    publish(
        control,
        ControlSample {
            run_id,
            command: ControlCommand::Stop.to_wire(),
            _pad: 0,
            start_at_ns: 0,
            duration_ns: 0,
        },
    );
    for p in procs {
        if let Some(c) = &p.child
            && let Ok(pid) = i32::try_from(c.id())
        {
            // SAFETY: kill takes a pid and a signal number only.
            unsafe {
                libc::kill(pid, libc::SIGINT);
            }
        }
    }
}

fn kill_all(procs: &mut [Proc]) {
    for p in procs.iter_mut() {
        if let Some(mut c) = p.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// "exit code 3" or "signal 9 (SIGKILL)".
pub fn describe_exit(st: &ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    if let Some(code) = st.code() {
        return format!("exit code {code}");
    }
    match st.signal() {
        Some(sig) => {
            let name = match sig {
                libc::SIGKILL => "SIGKILL",
                libc::SIGSEGV => "SIGSEGV",
                libc::SIGABRT => "SIGABRT",
                libc::SIGTERM => "SIGTERM",
                libc::SIGINT => "SIGINT",
                libc::SIGBUS => "SIGBUS",
                _ => "",
            };
            if name.is_empty() {
                format!("signal {sig}")
            } else {
                format!("signal {sig} ({name})")
            }
        }
        None => "unknown".into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spans_from_the_watchdog_column() {
        let rows = [(0.0, 0), (0.2, 1), (0.4, 1), (0.6, 0), (0.8, 1), (1.0, 1)];
        let s = safe_state_spans("slave", rows.into_iter(), 0.2);
        assert_eq!(s.len(), 2);
        assert_eq!((s[0].from_s, s[0].to_s), (0.2, Some(0.6)));
        assert!((s[0].duration_s - 0.4).abs() < 1e-12);
        // Still set on the last row: held to the end of that row.
        assert_eq!((s[1].from_s, s[1].to_s), (0.8, None));
        assert!((s[1].duration_s - 0.4).abs() < 1e-12);
        assert!(safe_state_spans("m", [(0.0, 0)].into_iter(), 1e-3).is_empty());
    }
}
