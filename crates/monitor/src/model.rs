//! What the monitor knows about a deployment: per process its newest
//! heartbeat and interval statistics and a short history of them, restarts
//! (a new pid for a role) and safe-state stretches as they happen. Pure:
//! samples in, a view out, so it is tested without iceoryx2.

use std::collections::VecDeque;

use protocol::{Hop, ProcState, Role, StatsSample, StatusSample, status_flags, unpack_name};
use serde_json::{Value, json};

/// Stats intervals kept per process (at 4 Hz: the last 30 s).
pub const HISTORY: usize = 120;
/// A process whose newest heartbeat is older than this is shown as silent.
pub const SILENT_NS: u64 = 1_000_000_000;

/// One process as seen on the wire.
#[derive(Debug, Clone, Default)]
pub struct Proc {
    pub status: Option<StatusSample>,
    /// When (monitor's CLOCK_MONOTONIC) the newest heartbeat arrived.
    pub heard_ns: u64,
    pub stats: Option<StatsSample>,
    pub history: VecDeque<StatsSample>,
    pub restarts: u32,
    /// When (monitor's clock) the current safe-state stretch began.
    pub safe_since_ns: Option<u64>,
    /// Reported silent (no heartbeat for [`SILENT_NS`]) and not heard since.
    pub silent: bool,
}

/// The loop rate is measured over up to this much history, so a 5 Hz loop
/// (one or two cycles per 250 ms interval) still reads 5.0.
pub const RATE_WINDOW_NS: u64 = 2_000_000_000;

impl Proc {
    /// Loop cycles per second over the last [`RATE_WINDOW_NS`] of this
    /// incarnation (the newest interval's rate until a second is covered).
    pub fn rate_hz(&self) -> Option<f64> {
        let newest = self.stats.as_ref()?;
        let oldest = self
            .history
            .iter()
            .filter(|s| s.pid == newest.pid && newest.t_ns.saturating_sub(s.t_ns) <= RATE_WINDOW_NS)
            .min_by_key(|s| s.t_ns);
        match oldest {
            Some(o) if newest.t_ns.saturating_sub(o.t_ns) >= RATE_WINDOW_NS / 2 => {
                let dt = (newest.t_ns - o.t_ns) as f64 / 1e9;
                Some(newest.cycles.saturating_sub(o.cycles) as f64 / dt)
            }
            _ => Some(newest.rate_hz),
        }
    }

    /// "running", "safe_state", …, or "silent" when its heartbeats stopped.
    pub fn state(&self, now_ns: u64) -> String {
        match &self.status {
            None => "waiting".into(),
            Some(_) if now_ns.saturating_sub(self.heard_ns) > SILENT_NS => "silent".into(),
            Some(s) => match ProcState::from_wire(s.state) {
                Some(st) => st.name().into(),
                None => format!("state {}", s.state),
            },
        }
    }
}

/// An event worth a line: a restart, a safe state entered or left.
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    pub t_s: f64,
    pub text: String,
}

/// The deployment.
#[derive(Debug, Clone, Default)]
pub struct Deployment {
    pub namespace: String,
    pub master: Proc,
    pub slave: Proc,
    pub shim: Proc,
    /// `telepass plant` (`--hil`): shown once heard.
    pub wheel: Proc,
    pub vehicle: Proc,
    pub events: VecDeque<Event>,
}

impl Deployment {
    pub fn new(namespace: &str) -> Self {
        Self {
            namespace: namespace.to_string(),
            ..Self::default()
        }
    }

    pub fn proc(&self, role: Role) -> Option<&Proc> {
        match role {
            Role::Master => Some(&self.master),
            Role::Slave => Some(&self.slave),
            Role::Shim => Some(&self.shim),
            Role::Wheel => Some(&self.wheel),
            Role::Vehicle => Some(&self.vehicle),
            // Neither has stats of its own; a bridge's heartbeats are not shown.
            Role::Supervisor | Role::Bridge => None,
        }
    }

    /// The processes shown: the three loops, and the plants once heard.
    pub fn shown(&self) -> impl Iterator<Item = Role> + '_ {
        Role::PROCESSES.into_iter().rev().chain(
            Role::PLANTS
                .into_iter()
                .filter(|r| self.proc(*r).is_some_and(|p| p.status.is_some())),
        )
    }

    fn proc_mut(&mut self, role: Role) -> Option<&mut Proc> {
        match role {
            Role::Master => Some(&mut self.master),
            Role::Slave => Some(&mut self.slave),
            Role::Shim => Some(&mut self.shim),
            Role::Wheel => Some(&mut self.wheel),
            Role::Vehicle => Some(&mut self.vehicle),
            Role::Supervisor | Role::Bridge => None,
        }
    }

    /// Run time of the deployment: the newest `run_t_s` any process reported.
    pub fn run_t_s(&self) -> Option<f64> {
        [&self.master, &self.slave, &self.shim]
            .iter()
            .filter_map(|p| p.stats.as_ref().map(|s| s.run_t_s))
            .reduce(f64::max)
    }

    fn event(&mut self, text: String) {
        let t_s = self.run_t_s().unwrap_or(0.0);
        self.events.push_back(Event { t_s, text });
        while self.events.len() > 32 {
            self.events.pop_front();
        }
    }

    /// A heartbeat arrived at `now_ns`.
    pub fn on_status(&mut self, s: &StatusSample, now_ns: u64) {
        let Some(role) = Role::from_wire(s.role) else {
            return;
        };
        let mut events = Vec::new();
        if let Some(p) = self.proc_mut(role) {
            if let Some(old) = &p.status
                && old.pid != s.pid
            {
                p.restarts += 1;
                events.push(format!("{role} restarted (pid {} → {})", old.pid, s.pid));
            }
            let safe = ProcState::from_wire(s.state) == Some(ProcState::SafeState);
            let was = p
                .status
                .is_some_and(|o| ProcState::from_wire(o.state) == Some(ProcState::SafeState));
            let fired = |f: u32| f & status_flags::WATCHDOG_FIRED != 0;
            if fired(s.flags) && !p.status.is_some_and(|o| fired(o.flags)) {
                events.push(format!("{role} watchdog fired"));
            }
            if safe && !was {
                p.safe_since_ns = Some(now_ns);
                events.push(format!("{role} entered its safe state"));
            } else if was && !safe {
                let held = p
                    .safe_since_ns
                    .take()
                    .map_or(0, |t| now_ns.saturating_sub(t));
                events.push(format!(
                    "{role} left its safe state after {:.2} s",
                    held as f64 / 1e9
                ));
            }
            p.status = Some(*s);
            p.heard_ns = now_ns;
            p.silent = false;
        }
        for e in events {
            self.event(e);
        }
    }

    /// Marks processes whose heartbeats stopped (once each, until heard again).
    pub fn tick(&mut self, now_ns: u64) {
        let mut events = Vec::new();
        for role in Role::PROCESSES.into_iter().chain(Role::PLANTS) {
            if let Some(p) = self.proc_mut(role)
                && p.status.is_some()
                && !p.silent
                && now_ns.saturating_sub(p.heard_ns) > SILENT_NS
            {
                p.silent = true;
                events.push(format!("{role} went silent"));
            }
        }
        for e in events {
            self.event(e);
        }
    }

    /// Interval statistics arrived.
    pub fn on_stats(&mut self, s: &StatsSample) {
        let Some(role) = Role::from_wire(s.role) else {
            return;
        };
        if let Some(p) = self.proc_mut(role) {
            p.stats = Some(*s);
            p.history.push_back(*s);
            while p.history.len() > HISTORY {
                p.history.pop_front();
            }
        }
    }

    /// The newest stats of whichever process sends on `hop` and receives it.
    fn hop_ends(&self, hop: Hop) -> (Option<&StatsSample>, Option<&StatsSample>) {
        let (from, to) = match hop {
            Hop::MasterToShim => (&self.master, &self.shim),
            Hop::ShimToSlave => (&self.shim, &self.slave),
            Hop::SlaveToShim => (&self.slave, &self.shim),
            Hop::ShimToMaster => (&self.shim, &self.master),
            Hop::MasterToSlave => (&self.master, &self.slave),
            Hop::SlaveToMaster => (&self.slave, &self.master),
        };
        (from.stats.as_ref(), to.stats.as_ref())
    }

    /// Per hop: sent, received, rejected, lost by the link model (link hops),
    /// held in flight, and the receiver's IPC latency p50/p99 (µs).
    pub fn hop(&self, hop: Hop) -> HopView {
        let (from, to) = self.hop_ends(hop);
        let sent = from.and_then(|s| s.sent(hop));
        let rx = to.and_then(|s| s.received(hop));
        // Through the link the shim's model decides: its losses and what it holds.
        let link = self.shim.stats.as_ref().and_then(|s| match hop {
            Hop::ShimToSlave => Some((s.fwd_lost, s.fwd_in_flight)),
            Hop::ShimToMaster => Some((s.bwd_lost, s.bwd_in_flight)),
            _ => None,
        });
        // Delay, send → use: a side measures its input end to end (link
        // included); the shim's inputs are plain IPC.
        let delay = match hop {
            Hop::ShimToSlave | Hop::ShimToMaster => to.map(|s| (s.e2e_p50_us, s.e2e_p99_us)),
            _ => rx.map(|r| (r.latency_p50_us, r.latency_p99_us)),
        };
        HopView {
            hop,
            delay_p50_us: delay.map(|d| d.0),
            delay_p99_us: delay.map(|d| d.1),
            sent,
            received: rx.map(|r| r.received),
            rejected: rx.map(|r| r.rejected),
            latency_p50_us: rx.map(|r| r.latency_p50_us),
            latency_p99_us: rx.map(|r| r.latency_p99_us),
            lost_by_link: link.map(|l| l.0),
            in_flight: link.map(|l| l.1),
        }
    }

    /// The monitor's view as JSON (`--once --json`).
    pub fn to_json(&self, now_ns: u64) -> Value {
        let procs: serde_json::Map<String, Value> = self
            .shown()
            .filter_map(|r| Some((r.name().to_string(), proc_json(self.proc(r)?, now_ns))))
            .collect();
        let hops: serde_json::Map<String, Value> = Hop::ALL
            .iter()
            .map(|h| {
                let v = self.hop(*h);
                (
                    h.name().to_string(),
                    json!({
                        "sent": v.sent, "received": v.received, "rejected": v.rejected,
                        "lost_by_link": v.lost_by_link, "in_flight": v.in_flight,
                        "latency_us": {"p50": num(v.latency_p50_us), "p99": num(v.latency_p99_us)},
                        "delay_us": {"p50": num(v.delay_p50_us), "p99": num(v.delay_p99_us)},
                    }),
                )
            })
            .collect();
        json!({
            "namespace": self.namespace,
            "run_t_s": self.run_t_s(),
            "processes": procs,
            "hops": hops,
            "round_trip_p50_us": self.master.stats.as_ref().map(|s| num(Some(s.round_trip_p50_us))),
            "events": self.events.iter().map(|e| json!({"t_s": e.t_s, "event": e.text})).collect::<Vec<_>>(),
        })
    }
}

/// A hop as the table shows it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HopView {
    pub hop: Hop,
    pub sent: Option<u64>,
    pub received: Option<u64>,
    pub rejected: Option<u64>,
    pub latency_p50_us: Option<f64>,
    pub latency_p99_us: Option<f64>,
    /// Sender's send → receiver's use (µs).
    pub delay_p50_us: Option<f64>,
    pub delay_p99_us: Option<f64>,
    pub lost_by_link: Option<u64>,
    pub in_flight: Option<u64>,
}

/// NaN (no data in the interval) as JSON null.
fn num(v: Option<f64>) -> Value {
    v.filter(|x| x.is_finite()).map_or(Value::Null, Value::from)
}

/// The probes of a stats sample: (name, last, min, max).
pub fn probes(s: &StatsSample) -> [(String, f64, f64, f64); 4] {
    [
        (
            unpack_name(s.probe0_name),
            s.probe0_last,
            s.probe0_min,
            s.probe0_max,
        ),
        (
            unpack_name(s.probe1_name),
            s.probe1_last,
            s.probe1_min,
            s.probe1_max,
        ),
        (
            unpack_name(s.probe2_name),
            s.probe2_last,
            s.probe2_min,
            s.probe2_max,
        ),
        (
            unpack_name(s.probe3_name),
            s.probe3_last,
            s.probe3_min,
            s.probe3_max,
        ),
    ]
}

fn proc_json(p: &Proc, now_ns: u64) -> Value {
    let st = p.status.as_ref();
    let s = p.stats.as_ref();
    let probes: serde_json::Map<String, Value> = s
        .map(|s| {
            probes(s)
                .into_iter()
                .filter(|(n, ..)| !n.is_empty())
                .map(|(n, last, min, max)| (n, json!({"last": num(Some(last)), "min": num(Some(min)), "max": num(Some(max))})))
                .collect()
        })
        .unwrap_or_default();
    json!({
        "state": p.state(now_ns),
        "pid": st.map(|s| s.pid),
        "incarnation": s.map(|s| s.incarnation),
        "cycles": st.map(|s| s.cycle),
        "rate_hz": p.rate_hz().map(|r| num(Some(r))),
        "wakeup_us": s.map(|s| json!({"p50": num(Some(s.wake_p50_us)), "p99": num(Some(s.wake_p99_us)), "max": num(Some(s.wake_max_us))})),
        "exec_p99_us": s.map(|s| num(Some(s.exec_p99_us))),
        "missed_deadlines": st.map(|s| s.missed_deadlines),
        "rejected": st.map(|s| s.rejected),
        "watchdog_fired": st.map(|s| s.flags & status_flags::WATCHDOG_FIRED != 0),
        "restarts": p.restarts,
        "rows_written": s.map(|s| s.rows_written),
        "rss_kib": s.map(|s| s.rss_kib),
        "probes": probes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::pack_name;

    fn status(role: Role, pid: u32, state: ProcState) -> StatusSample {
        StatusSample {
            pid,
            role: role.to_wire(),
            state: state.to_wire(),
            cycle: 100,
            ..Default::default()
        }
    }

    /// A `--hil` deployment's plants appear once they heartbeat, with
    /// their restarts and safe states like any process's.
    #[test]
    fn plants_are_shown_once_heard() {
        let mut d = Deployment::new("ns");
        assert_eq!(d.shown().count(), 3);
        assert!(d.to_json(1)["processes"].get("wheel").is_none());
        d.on_status(&status(Role::Wheel, 20, ProcState::Running), 1);
        assert_eq!(
            d.shown().collect::<Vec<_>>(),
            [Role::Master, Role::Slave, Role::Shim, Role::Wheel]
        );
        d.on_status(&status(Role::Wheel, 21, ProcState::SafeState), 2);
        assert_eq!(d.wheel.restarts, 1);
        assert_eq!(d.to_json(3)["processes"]["wheel"]["state"], "safe_state");
        let ev: Vec<&str> = d.events.iter().map(|e| e.text.as_str()).collect();
        assert!(ev.contains(&"wheel entered its safe state"), "{ev:?}");
    }

    #[test]
    fn restarts_safe_states_and_silence() {
        let mut d = Deployment::new("ns");
        d.on_status(&status(Role::Slave, 10, ProcState::Running), 1);
        assert_eq!(d.slave.state(2), "running");
        assert_eq!(d.slave.state(1 + SILENT_NS + 1), "silent");
        d.tick(1 + SILENT_NS + 1);
        d.tick(1 + SILENT_NS + 2);
        d.on_status(&status(Role::Slave, 11, ProcState::Running), 5);
        assert_eq!(d.slave.restarts, 1);
        d.on_status(&status(Role::Master, 7, ProcState::SafeState), 6);
        d.on_status(
            &status(Role::Master, 7, ProcState::Running),
            6 + 1_500_000_000,
        );
        let ev: Vec<&str> = d.events.iter().map(|e| e.text.as_str()).collect();
        assert_eq!(
            ev,
            [
                "slave went silent",
                "slave restarted (pid 10 → 11)",
                "master entered its safe state",
                "master left its safe state after 1.50 s"
            ]
        );
        assert_eq!(d.to_json(9)["processes"]["slave"]["restarts"], 1);
    }

    #[test]
    fn a_slow_loop_rate_is_measured_over_seconds() {
        let mut d = Deployment::new("ns");
        // 5 Hz seen through 250 ms intervals: 1 or 2 cycles each.
        let mut cycles = 0;
        for k in 0..9u64 {
            cycles += if k % 4 == 0 { 2 } else { 1 };
            d.on_stats(&StatsSample {
                role: Role::Slave.to_wire(),
                pid: 9,
                t_ns: k * 250_000_000,
                cycles,
                rate_hz: if k % 4 == 0 { 8.0 } else { 4.0 },
                ..Default::default()
            });
        }
        let r = d.slave.rate_hz().unwrap();
        assert!((r - 5.0).abs() < 1e-9, "{r}");
    }

    #[test]
    fn hops_join_the_sender_and_the_receiver() {
        let mut d = Deployment::new("ns");
        d.on_stats(&StatsSample {
            role: Role::Master.to_wire(),
            tx0_hop: Hop::MasterToShim.to_wire(),
            tx0_sent: 1000,
            rx0_hop: Hop::ShimToMaster.to_wire(),
            rx0_received: 4,
            probe0_name: pack_name("po_m"),
            probe0_last: 0.5,
            ..Default::default()
        });
        d.on_stats(&StatsSample {
            role: Role::Shim.to_wire(),
            rx0_hop: Hop::MasterToShim.to_wire(),
            rx0_received: 998,
            rx0_latency_p50_us: 480.0,
            tx0_hop: Hop::ShimToSlave.to_wire(),
            tx0_sent: 900,
            fwd_lost: 50,
            fwd_in_flight: 48,
            ..Default::default()
        });
        let m2s = d.hop(Hop::MasterToShim);
        assert_eq!(
            (m2s.sent, m2s.received, m2s.latency_p50_us),
            (Some(1000), Some(998), Some(480.0))
        );
        let s2s = d.hop(Hop::ShimToSlave);
        assert_eq!(
            (s2s.sent, s2s.received, s2s.lost_by_link),
            (Some(900), None, Some(50))
        );
        let j = d.to_json(0);
        assert_eq!(j["processes"]["master"]["probes"]["po_m"]["last"], 0.5);
        assert_eq!(j["hops"]["shim_to_slave"]["in_flight"], 48);
    }
}
