//! Deployment files for a real-time box, written from the experiment
//! config: [`systemd`] units, one per role (master, slave, shim, bridge),
//! that give each process what `telepass rt-check` asks of the box (a
//! pinned CPU, SCHED_FIFO at the config's priority, locked memory) and
//! order them so the shim and the bridge are up before the sides.

pub mod systemd;

pub use systemd::{UNIT_ROLES, UnitFile, UnitSpec, unit_name, units};

/// Errors of unit generation: each names the offending value.
#[derive(Debug, thiserror::Error)]
pub enum DeployError {
    #[error("--role {0}: the config has deploy.shim = \"none\": this deployment has no shim")]
    NoShim(&'static str),
    #[error("--role {0}: not a unit of its own (systemd supervises the roles)")]
    NoUnit(&'static str),
    #[error("--role bridge: give the bridge at least one --listen or --connect endpoint")]
    BridgeWithoutEndpoint,
    #[error("{what} {value:?}: {reason}")]
    Invalid {
        what: &'static str,
        value: String,
        reason: String,
    },
}
