//! What a foreign client needs to find a namespace's services: the
//! iceoryx2 `global.prefix`, every service's full name, its payload's type
//! name (the one iceoryx2 matches), size and alignment. `telepass ns-info`
//! prints it; `telepass bridge` names what it carries from it.

use core::mem::{align_of, size_of};

use iceoryx2::prelude::ZeroCopySend;
use serde::Serialize;

use crate::device::{
    DeviceKind, DeviceStatusSample, VehicleCommandSample, VehicleStateSample, WheelCommandSample,
    WheelStateSample,
};
use crate::frame::TelemetryFrame;
use crate::ipc::{ProtocolError, namespace_prefix};
use crate::samples::{CommandSample, ControlSample, FeedbackSample, StatsSample, StatusSample};
use crate::services::{
    Hop, SERVICE_CONTROL, SERVICE_STATS, SERVICE_STATUS, SERVICE_TELEMETRY, service_name,
};

/// One publish-subscribe service of a namespace.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct ServiceEntry {
    /// `{namespace}/{service}`: what iceoryx2 is given.
    pub name: String,
    /// Publisher → subscriber.
    pub direction: String,
    /// The payload's iceoryx2 type name, e.g. `telepass::CommandSample::v1`.
    pub type_name: String,
    pub size: usize,
    pub align: usize,
}

/// A namespace's prefix and services.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Catalog {
    pub namespace: String,
    /// iceoryx2 `global.prefix` (built-in defaults otherwise).
    pub prefix: String,
    pub services: Vec<ServiceEntry>,
}

fn entry<T: ZeroCopySend>(namespace: &str, service: &str, direction: &str) -> ServiceEntry {
    // SAFETY: `type_name` only reads the name the derive attached to `T`.
    let type_name = unsafe { <T as ZeroCopySend>::type_name() }.to_string();
    ServiceEntry {
        name: service_name(namespace, service),
        direction: direction.to_string(),
        type_name,
        size: size_of::<T>(),
        align: align_of::<T>(),
    }
}

/// Every service telepass opens in `namespace` (both placements: through
/// the shim and without one).
pub fn catalog(namespace: &str) -> Result<Catalog, ProtocolError> {
    let prefix = namespace_prefix(namespace)?;
    let mut services: Vec<ServiceEntry> = Hop::ALL
        .iter()
        .map(|hop| {
            if hop.is_command() {
                entry::<CommandSample>(namespace, hop.service(), hop.direction())
            } else {
                entry::<FeedbackSample>(namespace, hop.service(), hop.direction())
            }
        })
        .collect();
    services.push(entry::<StatusSample>(
        namespace,
        SERVICE_STATUS,
        "every process → supervisor",
    ));
    services.push(entry::<ControlSample>(
        namespace,
        SERVICE_CONTROL,
        "supervisor → every process",
    ));
    services.push(entry::<StatsSample>(
        namespace,
        SERVICE_STATS,
        "every process's writer thread → monitors",
    ));
    services.push(entry::<TelemetryFrame>(
        namespace,
        SERVICE_TELEMETRY,
        "every process's writer thread → live viewers (this host only)",
    ));
    for kind in DeviceKind::ALL {
        let [(st, st_dir, _), (cmd, cmd_dir, _), (status, status_dir, _)] = kind.services();
        services.push(match kind {
            DeviceKind::Wheel => entry::<WheelStateSample>(namespace, st, st_dir),
            DeviceKind::Vehicle => entry::<VehicleStateSample>(namespace, st, st_dir),
        });
        services.push(match kind {
            DeviceKind::Wheel => entry::<WheelCommandSample>(namespace, cmd, cmd_dir),
            DeviceKind::Vehicle => entry::<VehicleCommandSample>(namespace, cmd, cmd_dir),
        });
        services.push(entry::<DeviceStatusSample>(namespace, status, status_dir));
    }
    Ok(Catalog {
        namespace: namespace.to_string(),
        prefix,
        services,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_every_service_with_its_type() {
        let c = catalog("demo").unwrap();
        assert_eq!(c.prefix, namespace_prefix("demo").unwrap());
        assert_eq!(c.services.len(), Hop::ALL.len() + 4 + 6);
        let m2s = &c.services[0];
        assert_eq!(m2s.name, "demo/command/master_to_shim");
        assert_eq!(m2s.type_name, "telepass::CommandSample::v1");
        assert_eq!(m2s.size, 72);
        assert!(
            c.services
                .iter()
                .any(|s| s.name == "demo/control" && s.type_name == "telepass::ControlSample::v2")
        );
        assert!(c.services.iter().any(|s| s.name == "demo/telemetry"
            && s.type_name == "telepass::TelemetryFrame::v1"
            && s.size == 4096));
        assert!(
            c.services
                .iter()
                .any(|s| s.name == "demo/device/wheel/state"
                    && s.type_name == "telepass::WheelStateSample::v1"
                    && s.size == 56)
        );
        assert!(catalog("").is_err());
    }
}
