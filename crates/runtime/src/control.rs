//! The control plane of a process: heartbeats on `status`, start and stop
//! commands on `control`, and the wait for the start. The loop sees it
//! through [`Control`], so its stop and heartbeat logic runs on a scripted
//! control plane in unit tests.

use std::time::Duration;

use iceoryx2::prelude::{Node, ipc};
use protocol::{
    ControlCommand, ControlSample, ProcState, Role, SERVICE_CONTROL, SERVICE_STATUS, ServiceQos,
    StatusSample, clock, open_publisher, open_subscriber,
};

use crate::bridge_watch::BridgeWatch;
use crate::iox::{Pub, Sub, Wake, publish};
use crate::{ProcessOpts, RuntimeError};
use rt::signals;

/// The start command, as every process of a run sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Start {
    pub run_id: u64,
    pub start_at_ns: u64,
    pub duration_ns: u64,
}

/// What a heartbeat reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Beat {
    pub t_ns: u64,
    pub state: ProcState,
    pub cycles: u64,
    pub missed: u64,
    pub rejected: u64,
}

/// The loop's view of the control plane.
pub trait Control {
    /// Whether a heartbeat is due at `now_ns`.
    fn beat_due(&self, now_ns: u64) -> bool;
    /// Publishes a heartbeat (and schedules the next one).
    fn beat(&mut self, b: &Beat) -> bool;
    /// Drains the control commands; true when a stop for this run arrived.
    fn stop_commanded(&mut self) -> bool;
    /// SIGINT/SIGTERM (or a test's request) arrived.
    fn interrupted(&self) -> bool;
}

/// Heartbeat publisher and control subscriber on iceoryx2.
#[derive(Debug)]
pub struct Ctl {
    status: Pub<StatusSample>,
    /// A bridge's wake for `status`, so heartbeats cross at once.
    status_wake: Wake,
    control: Sub<ControlSample>,
    role: Role,
    pid: u32,
    pub run_id: u64,
    /// `status_flags` bits of every heartbeat (real-time settings in force).
    pub flags: u32,
    period_ns: u64,
    next_ns: u64,
}

impl Ctl {
    pub fn open(
        node: &Node<ipc::Service>,
        namespace: &str,
        role: Role,
        heartbeat_hz: f64,
    ) -> Result<Self, RuntimeError> {
        Ok(Self {
            status: open_publisher(node, namespace, SERVICE_STATUS, &ServiceQos::STATUS)?,
            status_wake: Wake::open(node, namespace, SERVICE_STATUS),
            control: open_subscriber(node, namespace, SERVICE_CONTROL, &ServiceQos::CONTROL)?,
            role,
            pid: std::process::id(),
            run_id: 0,
            flags: 0,
            period_ns: (1e9 / heartbeat_hz.max(0.1)) as u64,
            next_ns: 0,
        })
    }

    fn publish_beat(&mut self, b: &Beat) -> bool {
        self.next_ns = b.t_ns.saturating_add(self.period_ns);
        let sent = rtalloc::booked_as_ipc(|| {
            publish(
                &self.status,
                StatusSample {
                    t_ns: b.t_ns,
                    cycle: b.cycles,
                    pid: self.pid,
                    role: self.role.to_wire(),
                    state: b.state.to_wire(),
                    flags: self.flags,
                    missed_deadlines: b.missed,
                    rejected: b.rejected,
                    run_id: self.run_id,
                },
            )
        });
        if sent {
            self.status_wake.notify();
        }
        sent
    }

    /// Announces readiness until a start command for this run arrives.
    ///
    /// With `opts.start_now` (no supervisor), it also watches the peers'
    /// heartbeats and, once the other roles are ready (the shim only when
    /// the deployment has one, and `deploy.bridges()` bridges that carry every
    /// hop when it spans two hosts), issues the start
    /// command itself (`start_at` 50 ms ahead); the returned publisher holds
    /// it in the control service's history for peers that join later, so it
    /// must live as long as the run.
    pub fn wait_for_start(
        &mut self,
        node: &Node<ipc::Service>,
        opts: &ProcessOpts,
        deploy: &config::Deploy,
        timeout_s: f64,
        idle: &mut dyn FnMut(u64),
    ) -> Result<(Start, Option<Pub<ControlSample>>), RuntimeError> {
        let default_duration_ns = (opts.duration_s.max(0.0) * 1e9) as u64;
        let peers = if opts.start_now {
            Some(open_subscriber::<StatusSample>(
                node,
                &opts.namespace,
                SERVICE_STATUS,
                &ServiceQos::STATUS,
            )?)
        } else {
            None
        };
        let mut seen = [false; 3];
        // Bridged: both hosts' bridges, settled after every process appeared.
        let mut bridges = BridgeWatch::new(deploy.bridges());
        let mut leader: Option<Pub<ControlSample>> = None;
        let began = rt::now_ns();
        loop {
            if signals::stop_requested() {
                return Err(RuntimeError::Interrupted);
            }
            let now = rt::now_ns();
            idle(now);
            if now >= self.next_ns {
                self.publish_beat(&Beat {
                    t_ns: now,
                    state: ProcState::Ready,
                    cycles: 0,
                    missed: 0,
                    rejected: 0,
                });
                self.next_ns = now + 20_000_000;
            }
            while let Ok(Some(s)) = self.control.receive() {
                let c = *s.payload();
                let ours = opts.run_id.is_none_or(|id| id == c.run_id);
                // A start issued on another host's clock is placed on ours.
                let (start_at_ns, translated) = clock::local_start_ns(&c, now, clock::clock_id());
                let live = start_at_ns.saturating_add(c.duration_ns) > now;
                if c.command == ControlCommand::Start.to_wire() && ours && live {
                    if translated {
                        eprintln!(
                            "{}: start command issued on another host's clock: starting {:.1} ms \
                             from its receipt (late by its transit through the bridge)",
                            self.role,
                            start_at_ns.saturating_sub(now) as f64 * 1e-6
                        );
                    }
                    self.run_id = c.run_id;
                    let start = Start {
                        run_id: c.run_id,
                        start_at_ns,
                        duration_ns: c.duration_ns,
                    };
                    return Ok((start, leader));
                }
            }
            if let Some(sub) = &peers {
                while let Ok(Some(s)) = sub.receive() {
                    let st = *s.payload();
                    let ready = ProcState::from_wire(st.state)
                        .is_some_and(|p| matches!(p, ProcState::Ready | ProcState::Running));
                    if st.role == Role::Bridge.to_wire() {
                        bridges.heard(st.pid, st.state == ProcState::Ready.to_wire(), now);
                    }
                    if let Some(i) = role_index(st.role)
                        && ready
                        && st.role != self.role.to_wire()
                    {
                        seen[i] = true;
                    }
                }
                let own = role_index(self.role.to_wire());
                // Without a shim (`deploy.shim = "none"`) only the other side is awaited.
                let awaited =
                    |i: usize| Some(i) != own && (deploy.shim.has_shim() || i != SHIM_INDEX);
                let others = seen.iter().enumerate().all(|(i, s)| *s || !awaited(i));
                let all = bridges.settled(others, now);
                if all && leader.is_none() {
                    let p = open_publisher::<ControlSample>(
                        node,
                        &opts.namespace,
                        SERVICE_CONTROL,
                        &ServiceQos::CONTROL,
                    )?;
                    let start_at_ns = rt::now_ns() + 50_000_000;
                    publish(
                        &p,
                        ControlSample {
                            run_id: opts.run_id.unwrap_or(start_at_ns),
                            command: ControlCommand::Start.to_wire(),
                            clock_id: clock::clock_id(),
                            start_at_ns,
                            duration_ns: default_duration_ns,
                            issued_ns: rt::now_ns(),
                        },
                    );
                    // The far host's processes place the start 50 ms ahead:
                    // the bridge sends it now, not at its next poll.
                    Wake::open(node, &opts.namespace, SERVICE_CONTROL).notify();
                    leader = Some(p);
                }
            }
            let waited_s = (now - began) as f64 * 1e-9;
            if opts.run_id.is_some() && waited_s > timeout_s {
                return Err(RuntimeError::Timeout {
                    what: "the start command".into(),
                    waited_s,
                });
            }
            // Polling interval of the (not yet real-time) start-up phase.
            std::thread::sleep(Duration::from_millis(1));
        }
    }
}

impl Control for Ctl {
    #[inline]
    fn beat_due(&self, now_ns: u64) -> bool {
        now_ns >= self.next_ns
    }

    fn beat(&mut self, b: &Beat) -> bool {
        self.publish_beat(b)
    }

    fn stop_commanded(&mut self) -> bool {
        let mut stop = false;
        while let Ok(Some(s)) = self.control.receive() {
            let c = *s.payload();
            if c.command == ControlCommand::Stop.to_wire() && c.run_id == self.run_id {
                stop = true;
            }
        }
        stop
    }

    #[inline]
    fn interrupted(&self) -> bool {
        signals::stop_requested()
    }
}

/// The shim's slot in the start handshake's `seen` roles.
const SHIM_INDEX: usize = 2;

fn role_index(role: u32) -> Option<usize> {
    match Role::from_wire(role)? {
        Role::Master => Some(0),
        Role::Slave => Some(1),
        Role::Shim => Some(2),
        Role::Supervisor | Role::Bridge | Role::Wheel | Role::Vehicle => None,
    }
}

/// A scripted control plane for unit tests: records every heartbeat; a
/// stop arrives at a set time.
#[derive(Debug, Default)]
pub struct ScriptedControl {
    pub period_ns: u64,
    next_ns: u64,
    pub beats: Vec<Beat>,
    /// A stop command becomes visible at the first poll at or after this.
    pub stop_at_ns: Option<u64>,
    /// SIGINT at the first check at or after this (by heartbeat time).
    pub interrupt_after_beats: Option<usize>,
}

impl ScriptedControl {
    pub fn new(period_ns: u64) -> Self {
        Self {
            period_ns,
            ..Self::default()
        }
    }
}

impl Control for ScriptedControl {
    fn beat_due(&self, now_ns: u64) -> bool {
        now_ns >= self.next_ns
    }

    fn beat(&mut self, b: &Beat) -> bool {
        self.next_ns = b.t_ns.saturating_add(self.period_ns);
        self.beats.push(*b);
        true
    }

    fn stop_commanded(&mut self) -> bool {
        let now = self.beats.last().map_or(0, |b| b.t_ns);
        self.stop_at_ns.is_some_and(|t| now >= t)
    }

    fn interrupted(&self) -> bool {
        self.interrupt_after_beats
            .is_some_and(|n| self.beats.len() >= n)
    }
}

/// No control plane: the loop body alone (a benchmark on in-memory ports).
/// No heartbeats, no stop command; SIGINT/SIGTERM still stop it.
#[derive(Debug, Default, Clone, Copy)]
pub struct Detached;

impl Control for Detached {
    fn beat_due(&self, _now_ns: u64) -> bool {
        false
    }

    fn beat(&mut self, _b: &Beat) -> bool {
        true
    }

    fn stop_commanded(&mut self) -> bool {
        false
    }

    fn interrupted(&self) -> bool {
        signals::stop_requested()
    }
}
