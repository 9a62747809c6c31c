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

/// The full iceoryx2 service name of `hop` (one of the `SERVICE_*` names) in `namespace`.
pub fn service_name(namespace: &str, hop: &str) -> String {
    format!("{namespace}/{hop}")
}

/// One directed leg of the data path: four through the shim, or two
/// straight from side to side when there is no shim (then the real network,
/// or shared memory on one host, is the link).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Hop {
    MasterToShim,
    ShimToSlave,
    SlaveToShim,
    ShimToMaster,
    MasterToSlave,
    SlaveToMaster,
}

impl Hop {
    pub const ALL: [Hop; 6] = [
        Hop::MasterToShim,
        Hop::ShimToSlave,
        Hop::SlaveToShim,
        Hop::ShimToMaster,
        Hop::MasterToSlave,
        Hop::SlaveToMaster,
    ];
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

    /// Short name used in telemetry and logs.
    pub const fn name(self) -> &'static str {
        match self {
            Hop::MasterToShim => "master_to_shim",
            Hop::ShimToSlave => "shim_to_slave",
            Hop::SlaveToShim => "slave_to_shim",
            Hop::ShimToMaster => "shim_to_master",
            Hop::MasterToSlave => "master_to_slave",
            Hop::SlaveToMaster => "slave_to_master",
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

    pub fn from_name(name: &str) -> Option<Hop> {
        Hop::ALL.into_iter().find(|h| h.name() == name)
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

impl core::fmt::Display for Hop {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
    }
}
