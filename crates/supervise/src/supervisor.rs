//! `telepass run`: starts the shim, slave and master as separate processes,
//! waits for each one's readiness heartbeat, issues the common start, watches
//! the children (restarting a crashed one per `runtime.restart`), forwards
//! SIGINT/SIGTERM, then collects their result files into one [`ModeRun`].

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::Duration;

use config::{Experiment, RestartPolicy};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::ipc;
use protocol::{
    ControlCommand, ControlSample, ProcState, Role, SERVICE_CONTROL, SERVICE_STATUS, ServiceQos,
    StatusSample, make_node, open_publisher, open_subscriber, publish,
};
use ptdpc::PcMode;
use rt::signals;
use teleop::Scenario;

use crate::SuperviseError;
use crate::collect::{self, Fault, ModeRun};

type Pub<T> = Publisher<ipc::Service, T, ()>;
type Sub<T> = Subscriber<ipc::Service, T, ()>;

/// How the supervisor starts its children.
#[derive(Debug, Clone)]
pub struct SupervisorOpts {
    /// The `telepass` binary (normally `std::env::current_exe()`).
    pub exe: PathBuf,
    /// Passed to every child as `--config`; `None`: the embedded preset.
    pub config: Option<PathBuf>,
    pub namespace: String,
    pub duration_s: f64,
    /// Passed to every child as `--live-interval` (None: the config's
    /// `runtime.hlog_interval_s`).
    pub live_interval_s: Option<f64>,
    /// Every child records into `<result dir>/<role>-<incarnation>.mcap`
    /// ([`crate::recordings`] merges them).
    pub record: bool,
    /// Hardware in the loop: the wheel and the vehicle are `telepass
    /// plant` processes of their own, started first, and the sides drive
    /// them over the device protocol (`--hil`).
    pub hil: bool,
}

/// Lead time of the common start after the last readiness heartbeat.
const START_LEAD_NS: u64 = 20_000_000;
/// How often the supervisor looks at its children while they start.
const POLL: Duration = Duration::from_millis(2);
/// While the run goes the supervisor sleeps on its children's pidfds (a
/// death wakes it at once) and otherwise wakes this often, to drain the
/// heartbeats and watch for signals and overruns: rarely, so it hardly
/// disturbs the real-time cores.
const WATCH_MS: i32 = 20;

struct Proc {
    role: Role,
    child: Option<Child>,
    incarnation: u32,
    restarts: u32,
    ready: bool,
}

/// Runs each mode in turn; stops early (keeping what ran) on SIGINT/SIGTERM.
/// `result_dir(mode)` is where that mode's processes write their files.
/// `S` is the scenario the config describes (the children pick the same
/// from the config they are given); its rows are read back as `S`'s.
pub fn run<S: Scenario>(
    exp: &Experiment,
    opts: &SupervisorOpts,
    modes: &[PcMode],
    result_dir: &dyn Fn(PcMode) -> PathBuf,
) -> Result<Vec<ModeRun<S>>, SuperviseError> {
    if exp.scenario != S::KIND {
        return Err(SuperviseError::Config(format!(
            "the config describes scenario {}, not {}",
            exp.scenario,
            S::KIND
        )));
    }
    for sig in signals::install() {
        eprintln!("run: warning: could not install a {sig} handler");
    }
    let runs = run_modes::<S>(exp, opts, modes, result_dir);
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

fn run_modes<S: Scenario>(
    exp: &Experiment,
    opts: &SupervisorOpts,
    modes: &[PcMode],
    result_dir: &dyn Fn(PcMode) -> PathBuf,
) -> Result<Vec<ModeRun<S>>, SuperviseError> {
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
        std::fs::create_dir_all(&dir).map_err(|e| SuperviseError::io(&dir, e))?;
        let run_id = base_id + i as u64;
        runs.push(run_mode::<S>(
            exp, opts, *mode, run_id, &dir, &status, &control,
        )?);
    }
    Ok(runs)
}

fn run_mode<S: Scenario>(
    exp: &Experiment,
    opts: &SupervisorOpts,
    mode: PcMode,
    run_id: u64,
    dir: &Path,
    status: &Sub<StatusSample>,
    control: &Pub<ControlSample>,
) -> Result<ModeRun<S>, SuperviseError> {
    let wall = std::time::Instant::now();
    let spawner = Spawner {
        opts,
        mode,
        run_id,
        dir,
    };
    // Old heartbeats (a previous mode's children) must not count as ready.
    while let Ok(Some(_)) = status.receive() {}

    let mut procs = spawner.spawn_all()?;
    if let Err(e) = wait_ready(exp, &mut procs, status) {
        kill_all(&mut procs);
        return Err(e);
    }

    let duration_ns = (opts.duration_s * 1e9).round() as u64;
    let start_at_ns = publish_start(control, run_id, duration_ns);
    let end_ns = start_at_ns + duration_ns;
    let mut watch = Watch {
        exp,
        spawner: &spawner,
        start_at_ns,
        end_ns,
        hard_end_ns: end_ns + ((exp.runtime.startup_timeout_s + 5.0) * 1e9) as u64,
        faults: Vec::new(),
        interrupted: false,
        stop_sent_ns: None,
    };
    watch.until_all_exited(&mut procs, status, control);
    let incarnations: Vec<(Role, u32)> = procs.iter().map(|p| (p.role, p.incarnation)).collect();
    collect::collect::<S>(
        exp,
        mode,
        dir,
        &incarnations,
        watch.faults,
        watch.interrupted,
        wall.elapsed().as_secs_f64(),
    )
}

/// How one mode's children are started.
struct Spawner<'a> {
    opts: &'a SupervisorOpts,
    mode: PcMode,
    run_id: u64,
    dir: &'a Path,
}

impl Spawner<'_> {
    /// Starts `role`'s `incarnation`, its stdout into
    /// `<dir>/<role>-<incarnation>.log`.
    fn spawn(&self, role: Role, incarnation: u32) -> Result<Child, SuperviseError> {
        let (opts, dir) = (self.opts, self.dir);
        let log = dir.join(format!("{}-{incarnation}.log", role.name()));
        let out = std::fs::File::create(&log).map_err(|e| SuperviseError::io(&log, e))?;
        let mut cmd = Command::new(&opts.exe);
        if role.is_plant() {
            cmd.args(["plant", "--role", role.name()]);
        } else {
            cmd.arg(role.name());
        }
        if opts.hil && matches!(role, Role::Master | Role::Slave) {
            cmd.arg("--hil");
        }
        cmd.args(["--pc", self.mode.name()])
            .args(["--namespace", &opts.namespace])
            .args(["--run-id", &self.run_id.to_string()])
            .arg("--result-dir")
            .arg(dir)
            .args(["--incarnation", &incarnation.to_string()])
            .args(["--duration", &format!("{}s", opts.duration_s)])
            .stdin(Stdio::null())
            .stdout(out);
        if let Some(c) = &opts.config {
            cmd.arg("--config").arg(c);
        }
        if let Some(s) = opts.live_interval_s {
            cmd.args(["--live-interval", &format!("{s}s")]);
        }
        // A plant records nothing yet: its samples are in the sides' rows.
        if opts.record && !role.is_plant() {
            cmd.arg("--record")
                .arg(results::result_path(dir, role, incarnation, "mcap"));
        }
        cmd.spawn().map_err(|source| SuperviseError::Spawn {
            role: role.name(),
            source,
        })
    }

    /// The first incarnation of every process, in [`Role::PROCESSES`]
    /// order after the plants (`--hil`: the sides activate them before
    /// they are ready); when one cannot start, those already started are
    /// killed.
    fn spawn_all(&self) -> Result<Vec<Proc>, SuperviseError> {
        let mut procs = Vec::new();
        let plants: &[Role] = if self.opts.hil { &Role::PLANTS } else { &[] };
        for &role in plants.iter().chain(Role::PROCESSES.iter()) {
            let child = match self.spawn(role, 0) {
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
        Ok(procs)
    }
}

/// Publishes the common start, [`START_LEAD_NS`] from now, and returns
/// when it is.
fn publish_start(control: &Pub<ControlSample>, run_id: u64, duration_ns: u64) -> u64 {
    let start_at_ns = rt::now_ns() + START_LEAD_NS;
    publish(
        control,
        ControlSample {
            run_id,
            command: ControlCommand::Start.to_wire(),
            clock_id: protocol::clock::clock_id(),
            start_at_ns,
            duration_ns,
            issued_ns: rt::now_ns(),
        },
    );
    start_at_ns
}

/// One mode's children while the run goes: a failed exit becomes a
/// [`Fault`] (and a restart, per `runtime.restart`), a signal is forwarded
/// as a stop, children still running past their stop are killed.
struct Watch<'a> {
    exp: &'a Experiment,
    spawner: &'a Spawner<'a>,
    start_at_ns: u64,
    end_ns: u64,
    /// Children stop by themselves at the end; past this they are hung.
    hard_end_ns: u64,
    faults: Vec<Fault>,
    interrupted: bool,
    stop_sent_ns: Option<u64>,
}

impl Watch<'_> {
    /// Watches until every child has exited (or the hung ones are killed).
    fn until_all_exited(
        &mut self,
        procs: &mut [Proc],
        status: &Sub<StatusSample>,
        control: &Pub<ControlSample>,
    ) {
        loop {
            // New subscribers (a restarted child) get the start command from the
            // control history only when the publisher updates its connections.
            let _ = control.update_connections();
            while let Ok(Some(_)) = status.receive() {}
            let now = rt::now_ns();
            if signals::stop_requested() && self.stop_sent_ns.is_none() {
                self.interrupted = true;
                self.stop_sent_ns = Some(now);
                forward_stop(procs, control, self.spawner.run_id);
            }
            if self.poll_children(procs, now) == 0 {
                break;
            }
            let overdue = self.stop_sent_ns.is_some_and(|t| now > t + 5_000_000_000)
                || now > self.hard_end_ns;
            if overdue {
                kill_hung(procs);
                break;
            }
            wait_for_exit(procs, WATCH_MS);
        }
    }

    /// Reaps the children that exited; returns how many still run.
    fn poll_children(&mut self, procs: &mut [Proc], now: u64) -> usize {
        let mut alive = 0;
        for p in procs.iter_mut() {
            let Some(child) = p.child.as_mut() else {
                continue;
            };
            match child.try_wait() {
                Ok(None) => alive += 1,
                Ok(Some(st)) => {
                    p.child = None;
                    if self.on_exit(p, &st, now) {
                        alive += 1;
                    }
                }
                Err(e) => {
                    eprintln!("run: cannot poll {}: {e}", p.role);
                    p.child = None;
                }
            }
        }
        alive
    }

    /// A child's exit: a failure (not while stopping) is a fault, and the
    /// process is restarted when the policy allows; true when it runs again.
    fn on_exit(&mut self, p: &mut Proc, st: &ExitStatus, now: u64) -> bool {
        if st.success() || self.interrupted {
            return false;
        }
        let at_s = now.saturating_sub(self.start_at_ns) as f64 * 1e-9;
        self.faults.push(Fault {
            pc: self.spawner.mode,
            process: p.role,
            incarnation: p.incarnation,
            at_s,
            exit: describe_exit(st),
            restarted_at_s: None,
            safe_state_s: 0.0,
            safe_states: Vec::new(),
            rows_kept: None,
            last_row_t_s: None,
        });
        let may_restart = self.exp.runtime.restart == RestartPolicy::OnFailure
            && p.restarts < self.exp.runtime.max_restarts
            && now + 500_000_000 < self.end_ns;
        if !may_restart {
            return false;
        }
        p.restarts += 1;
        p.incarnation += 1;
        match self.spawner.spawn(p.role, p.incarnation) {
            Ok(c) => {
                p.child = Some(c);
                true
            }
            Err(e) => {
                eprintln!("run: could not restart {}: {e}", p.role);
                false
            }
        }
    }
}

/// Kills the children still running past their stop.
fn kill_hung(procs: &mut [Proc]) {
    for p in procs.iter_mut() {
        if let Some(c) = p.child.as_mut() {
            eprintln!("run: {} did not stop; killing it", p.role);
            let _ = c.kill();
            let _ = c.wait();
            p.child = None;
        }
    }
}

/// Waits for a `Ready` heartbeat from each child's pid.
fn wait_ready(
    exp: &Experiment,
    procs: &mut [Proc],
    status: &Sub<StatusSample>,
) -> Result<(), SuperviseError> {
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
                return Err(SuperviseError::EarlyExit {
                    role: p.role.name(),
                    exit: describe_exit(&st),
                });
            }
        }
        if signals::stop_requested() {
            return Err(SuperviseError::Interrupted);
        }
        let waited_s = (rt::now_ns() - began) as f64 * 1e-9;
        if waited_s > exp.runtime.startup_timeout_s {
            let missing: Vec<&str> = procs
                .iter()
                .filter(|p| !p.ready)
                .map(|p| p.role.name())
                .collect();
            return Err(SuperviseError::Timeout {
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
            clock_id: protocol::clock::clock_id(),
            start_at_ns: 0,
            duration_ns: 0,
            issued_ns: rt::now_ns(),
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

/// Sleeps until one of the children exits or `timeout_ms` passes (or a
/// signal arrives). Uses pidfds (Linux ≥ 5.3); without them, a plain sleep.
fn wait_for_exit(procs: &[Proc], timeout_ms: i32) {
    let mut fds: Vec<libc::pollfd> = Vec::with_capacity(procs.len());
    let mut owned = Vec::with_capacity(procs.len());
    for p in procs {
        let Some(c) = &p.child else { continue };
        let Ok(pid) = libc::pid_t::try_from(c.id()) else {
            continue;
        };
        // SAFETY: pidfd_open takes a pid and flags; it returns a new fd or -1.
        let fd = unsafe { libc::syscall(libc::SYS_pidfd_open, pid, 0) };
        let Ok(fd) = i32::try_from(fd) else { continue };
        if fd < 0 {
            continue;
        }
        // SAFETY: `fd` was just returned by pidfd_open and is owned here.
        owned.push(unsafe { <std::os::fd::OwnedFd as std::os::fd::FromRawFd>::from_raw_fd(fd) });
        fds.push(libc::pollfd {
            fd,
            events: libc::POLLIN,
            revents: 0,
        });
    }
    if fds.is_empty() {
        std::thread::sleep(Duration::from_millis(
            u64::try_from(timeout_ms).unwrap_or(20),
        ));
        return;
    }
    // SAFETY: `fds` is a valid array of `fds.len()` pollfds that outlives the call.
    unsafe { libc::poll(fds.as_mut_ptr(), fds.len() as libc::nfds_t, timeout_ms) };
    drop(owned);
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
