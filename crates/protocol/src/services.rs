//! Service names. Every name is used as `{namespace}/{service}` so parallel
//! runs (and tests) never share a service.

pub const SERVICE_MASTER_TO_SHIM: &str = "command/master_to_shim";
pub const SERVICE_SHIM_TO_SLAVE: &str = "command/shim_to_slave";
pub const SERVICE_SLAVE_TO_SHIM: &str = "feedback/slave_to_shim";
pub const SERVICE_SHIM_TO_MASTER: &str = "feedback/shim_to_master";
/// Without a shim (`deploy.shim = "none"`) the sides meet on these two.
pub const SERVICE_MASTER_TO_SLAVE: &str = "command/master_to_slave";
pub const SERVICE_SLAVE_TO_MASTER: &str = "feedback/slave_to_master";
pub const SERVICE_STATUS: &str = "status";
pub const SERVICE_CONTROL: &str = "control";
pub const SERVICE_STATS: &str = "stats";
/// Rows, tapped samples, statistics and config as JSON frames, from every
/// process's writer thread to live viewers (`telepass monitor --foxglove`).
pub const SERVICE_TELEMETRY: &str = "telemetry";

/// Services that stay on their host: a bridge does not carry them (the
/// telemetry is a viewer's on the processes' own host, megabytes a second).
pub fn stays_on_host(full_name: &str) -> bool {
    full_name
        .rsplit_once('/')
        .is_some_and(|(_, service)| service == SERVICE_TELEMETRY)
}

/// The full iceoryx2 service name of `hop` (one of the `SERVICE_*` names) in `namespace`.
pub fn service_name(namespace: &str, hop: &str) -> String {
    format!("{namespace}/{hop}")
}

/// The event service a bridge listens on for `service` (a full name from
/// [`service_name`]). A bridge creates one for each service that crosses
/// hosts; a publisher that finds it notifies it after each sample, so the
/// bridge wakes at once instead of polling. Not under `{namespace}/`: no
/// bridge carries it.
pub fn bridge_wake_service(service: &str) -> String {
    format!("bridge_wake/{service}")
}

/// The `seq` of a hop's sample from its payload's bytes (each hop's sample
/// begins with it), for a process that carries hops as bytes (a bridge).
pub fn hop_seq(payload: &[u8]) -> Option<u64> {
    const _: () = assert!(
        core::mem::offset_of!(crate::CommandSample, seq) == 0
            && core::mem::offset_of!(crate::FeedbackSample, seq) == 0
    );
    let bytes: [u8; 8] = payload.get(..8)?.try_into().ok()?;
    Some(u64::from_ne_bytes(bytes))
}

/// One directed leg of the data path: four through the shim, or two
/// straight from side to side when there is no shim (then the real network,
/// or shared memory on one host, is the link).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Hop {
    MasterToShim,
    ShimToSlave,
    SlaveToShim,
    ShimToMaster,
    MasterToSlave,
    SlaveToMaster,
}

// Short names in telemetry, logs, counters and JSON.
names::names!(Hop {
    MasterToShim => "master_to_shim",
    ShimToSlave => "shim_to_slave",
    SlaveToShim => "slave_to_shim",
    ShimToMaster => "shim_to_master",
    MasterToSlave => "master_to_slave",
    SlaveToMaster => "slave_to_master",
}, serde);

impl Hop {
    /// The hops of a deployment with a shim.
    pub const THROUGH_SHIM: [Hop; 4] = [
        Hop::MasterToShim,
        Hop::ShimToSlave,
        Hop::SlaveToShim,
        Hop::ShimToMaster,
    ];
    /// The hops of a deployment without one.
    pub const DIRECT: [Hop; 2] = [Hop::MasterToSlave, Hop::SlaveToMaster];

    /// (master's input, master's output, slave's input, slave's output).
    pub const fn of_sides(shim: bool) -> [Hop; 4] {
        if shim {
            [
                Hop::ShimToMaster,
                Hop::MasterToShim,
                Hop::ShimToSlave,
                Hop::SlaveToShim,
            ]
        } else {
            [
                Hop::SlaveToMaster,
                Hop::MasterToSlave,
                Hop::MasterToSlave,
                Hop::SlaveToMaster,
            ]
        }
    }

    /// Service name without namespace (one of the `SERVICE_*` constants).
    pub const fn service(self) -> &'static str {
        match self {
            Hop::MasterToShim => SERVICE_MASTER_TO_SHIM,
            Hop::ShimToSlave => SERVICE_SHIM_TO_SLAVE,
            Hop::SlaveToShim => SERVICE_SLAVE_TO_SHIM,
            Hop::ShimToMaster => SERVICE_SHIM_TO_MASTER,
            Hop::MasterToSlave => SERVICE_MASTER_TO_SLAVE,
            Hop::SlaveToMaster => SERVICE_SLAVE_TO_MASTER,
        }
    }

    /// True for the hops carrying `CommandSample`, false for `FeedbackSample`.
    pub const fn is_command(self) -> bool {
        matches!(
            self,
            Hop::MasterToShim | Hop::ShimToSlave | Hop::MasterToSlave
        )
    }

    /// Human-readable "publisher → subscriber".
    pub const fn direction(self) -> &'static str {
        match self {
            Hop::MasterToShim => "master → shim",
            Hop::ShimToSlave => "shim → slave",
            Hop::SlaveToShim => "slave → shim",
            Hop::ShimToMaster => "shim → master",
            Hop::MasterToSlave => "master → slave (no shim)",
            Hop::SlaveToMaster => "slave → master (no shim)",
        }
    }

    /// The hop's id in `StatsSample` (1..=6; 0 means none).
    pub const fn to_wire(self) -> u32 {
        match self {
            Hop::MasterToShim => 1,
            Hop::ShimToSlave => 2,
            Hop::SlaveToShim => 3,
            Hop::ShimToMaster => 4,
            Hop::MasterToSlave => 5,
            Hop::SlaveToMaster => 6,
        }
    }

    pub fn from_wire(v: u32) -> Option<Hop> {
        Hop::ALL.into_iter().find(|h| h.to_wire() == v)
    }
}

/// A direction of the shim's link.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Direction {
    /// Master → slave (commands).
    Forward,
    /// Slave → master (feedback).
    Backward,
}

names::names!(Direction { Forward => "forward", Backward => "backward" }, serde);

impl Direction {
    /// The hop into the shim and the hop out of it.
    pub const fn hops(self) -> (Hop, Hop) {
        match self {
            Direction::Forward => (Hop::MasterToShim, Hop::ShimToSlave),
            Direction::Backward => (Hop::SlaveToShim, Hop::ShimToMaster),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_hops_seq_reads_from_its_bytes() {
        let c = crate::CommandSample {
            seq: 4242,
            x_m_rad: 0.5,
            ..Default::default()
        };
        let f = crate::FeedbackSample {
            seq: 77,
            ..Default::default()
        };
        // SAFETY: both are repr(C) with no padding (wire_struct asserts it).
        let bytes = |p: *const u8, n| unsafe { core::slice::from_raw_parts(p, n) };
        let cb = bytes((&raw const c).cast(), size_of_val(&c));
        let fb = bytes((&raw const f).cast(), size_of_val(&f));
        assert_eq!((hop_seq(cb), hop_seq(fb)), (Some(4242), Some(77)));
        assert_eq!(hop_seq(&cb[..7]), None);
    }

    #[test]
    fn names_and_services_agree() {
        for hop in Hop::ALL {
            assert!(hop.service().ends_with(hop.name()));
            assert_eq!(Hop::from_name(hop.name()), Some(hop));
            let prefix = if hop.is_command() {
                "command/"
            } else {
                "feedback/"
            };
            assert!(hop.service().starts_with(prefix));
        }
        assert_eq!(Hop::from_name("nope"), None);
    }

    #[test]
    fn namespaced_name() {
        assert_eq!(
            service_name("run42", Hop::ShimToSlave.service()),
            "run42/command/shim_to_slave"
        );
        assert_eq!(service_name("t", SERVICE_STATUS), "t/status");
        assert!(stays_on_host(&service_name("t", SERVICE_TELEMETRY)));
        assert!(!stays_on_host(&service_name("t", SERVICE_STATS)));
        assert!(!stays_on_host(&service_name(
            "t",
            Hop::MasterToShim.service()
        )));
        // Outside the namespace's names, which are all a bridge carries.
        let wake = bridge_wake_service(&service_name("t", SERVICE_STATUS));
        assert!(!wake.starts_with("t/"), "{wake}");
    }
}
