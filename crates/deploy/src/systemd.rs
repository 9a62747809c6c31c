//! systemd units for the roles of one host.
//!
//! Per role, `telepass-<role>.service`:
//! - `ExecStart` of the role with the config, namespace, mode and result
//!   folder (`deploy.result_dir/<role>`); the master issues the start
//!   (`--start-now`) once its peers are ready, across the bridge too;
//! - `CPUAffinity` from `[realtime]` (`*_core`), and for the loops
//!   `CPUSchedulingPolicy=fifo` at the role's priority with
//!   `LimitRTPRIO` to match, so the process may raise itself as it does
//!   under `telepass run`; `LimitMEMLOCK=infinity` for `mlockall`;
//! - `RemoveIPC=no`: systemd must not remove the shared memory of a service
//!   user's processes when one of them stops (iceoryx2's segments are shared
//!   by all roles of the namespace);
//! - `Restart=on-failure` and `KillSignal=SIGINT` (the processes stop cleanly
//!   on SIGINT and write their results);
//! - ordering: the sides start `After=` the shim and bridge units of the
//!   same host; the bridge `After=network-online.target`;
//! - stdout and stderr appended to `deploy.log_dir/<role>.log`.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use config::Experiment;
use protocol::Role;

use crate::DeployError;

/// The roles that get a unit, in start order (the supervisor has none:
/// systemd supervises).
pub const UNIT_ROLES: [Role; 4] = [Role::Bridge, Role::Shim, Role::Slave, Role::Master];

/// Position in [`UNIT_ROLES`]: a unit starts after those before it.
fn start_rank(role: Role) -> usize {
    UNIT_ROLES
        .iter()
        .position(|r| *r == role)
        .unwrap_or(UNIT_ROLES.len())
}

pub fn unit_name(role: Role) -> String {
    format!("telepass-{role}.service")
}

/// What the units are written for.
#[derive(Debug, Clone)]
pub struct UnitSpec<'a> {
    pub exp: &'a Experiment,
    /// The config file the units pass to `--config` (absolute).
    pub config_path: &'a Path,
    pub namespace: &'a str,
    /// Passivity mode of the sides.
    pub pc: ptdpc::PcMode,
    pub roles: &'a [Role],
    /// The bridge's endpoints (Zenoh syntax), as given to `telepass bridge`.
    pub listen: &'a [String],
    pub connect: &'a [String],
}

/// One generated unit.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UnitFile {
    pub name: String,
    pub text: String,
}

fn check_arg(what: &'static str, value: &str) -> Result<(), DeployError> {
    // One token on one ExecStart line: no quoting to get wrong.
    if value.is_empty() || value.contains(|c: char| c.is_whitespace() || "\"'\\;$%".contains(c)) {
        return Err(DeployError::Invalid {
            what,
            value: value.to_string(),
            reason: "must be one word without quotes, spaces, ';', '$', '%' or '\\'".into(),
        });
    }
    Ok(())
}

/// The units of `spec.roles`, in start order.
pub fn units(spec: &UnitSpec<'_>) -> Result<Vec<UnitFile>, DeployError> {
    let exp = spec.exp;
    let config = spec.config_path.to_string_lossy().into_owned();
    if !spec.config_path.is_absolute() {
        return Err(DeployError::Invalid {
            what: "--config",
            value: config,
            reason: "the units need an absolute path".into(),
        });
    }
    check_arg("--config", &config)?;
    check_arg("--namespace", spec.namespace)?;
    for e in spec.listen.iter().chain(spec.connect) {
        check_arg("endpoint", e)?;
    }
    let mut roles = spec.roles.to_vec();
    roles.sort_by_key(|r| start_rank(*r));
    roles.dedup();
    let mut out = Vec::new();
    for &role in &roles {
        if !UNIT_ROLES.contains(&role) {
            return Err(DeployError::NoUnit(role.name()));
        }
        if role == Role::Shim && !exp.deploy.shim.has_shim() {
            return Err(DeployError::NoShim(role.name()));
        }
        if role == Role::Bridge && spec.listen.is_empty() && spec.connect.is_empty() {
            return Err(DeployError::BridgeWithoutEndpoint);
        }
        out.push(UnitFile {
            name: unit_name(role),
            text: unit(spec, role, &roles, &config),
        });
    }
    Ok(out)
}

fn unit(spec: &UnitSpec<'_>, role: Role, roles: &[Role], config: &str) -> String {
    let exp = spec.exp;
    let d = &exp.deploy;
    let r = &exp.realtime;
    let bin = d.binary.display();
    let results: PathBuf = d.result_dir.join(role.name());
    let log = d.log_dir.join(format!("{}.log", role.name()));
    let (core, priority) = match role {
        Role::Master => (r.master_core, Some(r.master_priority)),
        Role::Slave => (r.slave_core, Some(r.slave_priority)),
        Role::Shim => (r.shim_core, Some(r.shim_priority)),
        // Not real-time: its own core setting, else the writer's, away from the loops.
        // (`units` refuses the supervisor.)
        Role::Bridge | Role::Supervisor => (exp.bridge.core.or(r.writer_core), None),
        // `units` refuses the plants: on an RT box the device is the lab's
        // own driver, a service of its own.
        Role::Wheel | Role::Vehicle => (None, None),
    };
    let mut t = String::new();
    let _ = writeln!(t, "# Written by `telepass deploy systemd` from {config}.");
    let _ = writeln!(t, "[Unit]");
    let what = match role {
        Role::Master => "1 kHz master (wheel side)",
        Role::Slave => "5 Hz slave (vehicle side)",
        Role::Shim => "delay/loss shim",
        Role::Bridge | Role::Supervisor => "bridge to the other host (Zenoh)",
        Role::Wheel | Role::Vehicle => "simulated device",
    };
    let _ = writeln!(
        t,
        "Description=telepass {what}, namespace {}",
        spec.namespace
    );
    let before: Vec<String> = roles
        .iter()
        .filter(|&&o| start_rank(o) < start_rank(role))
        .map(|o| unit_name(*o))
        .collect();
    if role == Role::Bridge {
        let _ = writeln!(t, "Wants=network-online.target");
        let _ = writeln!(t, "After=network-online.target");
    } else if !before.is_empty() {
        let _ = writeln!(t, "Wants={}", before.join(" "));
        let _ = writeln!(t, "After={}", before.join(" "));
    }
    let _ = writeln!(t);
    let _ = writeln!(t, "[Service]");
    let _ = writeln!(t, "Type=simple");
    let exec = match role {
        Role::Bridge => {
            let mut e = format!(
                "{bin} bridge --namespace {} --config {config}",
                spec.namespace
            );
            for l in spec.listen {
                let _ = write!(e, " --listen {l}");
            }
            for c in spec.connect {
                let _ = write!(e, " --connect {c}");
            }
            e
        }
        _ => format!(
            "{bin} {} --config {config} --namespace {} --pc {} --result-dir {}{}",
            role.name(),
            spec.namespace,
            spec.pc,
            results.display(),
            if role == Role::Master {
                " --start-now"
            } else {
                ""
            }
        ),
    };
    let _ = writeln!(
        t,
        "ExecStartPre=/usr/bin/mkdir -p {} {}",
        results.display(),
        d.log_dir.display()
    );
    let _ = writeln!(t, "ExecStart={exec}");
    if let Some(c) = core {
        let _ = writeln!(t, "CPUAffinity={c}");
    }
    if role == Role::Bridge {
        let _ = writeln!(t, "Nice={}", exp.bridge.nice);
    }
    if let Some(p) = priority {
        let _ = writeln!(t, "CPUSchedulingPolicy=fifo");
        let _ = writeln!(t, "CPUSchedulingPriority={p}");
        let _ = writeln!(t, "LimitRTPRIO={p}");
        let _ = writeln!(t, "LimitMEMLOCK=infinity");
    }
    let _ = writeln!(t, "RemoveIPC=no");
    let _ = writeln!(t, "KillSignal=SIGINT");
    let _ = writeln!(t, "TimeoutStopSec=10");
    let _ = writeln!(t, "Restart=on-failure");
    let _ = writeln!(t, "RestartSec=1");
    let _ = writeln!(t, "StandardOutput=append:{}", log.display());
    let _ = writeln!(t, "StandardError=append:{}", log.display());
    let _ = writeln!(t);
    let _ = writeln!(t, "[Install]");
    let _ = writeln!(t, "WantedBy=multi-user.target");
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    fn exp(extra: &str) -> Experiment {
        Experiment::parse(extra, "x.toml", Path::new(".")).unwrap()
    }

    fn spec<'a>(exp: &'a Experiment, roles: &'a [Role], connect: &'a [String]) -> UnitSpec<'a> {
        UnitSpec {
            exp,
            config_path: Path::new("/etc/telepass/rt-box.toml"),
            namespace: "car",
            pc: ptdpc::PcMode::Ptdpc,
            roles,
            listen: &[],
            connect,
        }
    }

    #[test]
    fn master_unit_pins_and_raises_and_orders_after_the_bridge() {
        let e = exp("[realtime]\nmaster_core = 3\nmaster_priority = 80\n");
        let connect = vec!["tcp/10.0.0.2:7447".to_string()];
        let u = units(&spec(
            &e,
            &[Role::Master, Role::Bridge, Role::Shim],
            &connect,
        ))
        .unwrap();
        let names: Vec<&str> = u.iter().map(|u| u.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "telepass-bridge.service",
                "telepass-shim.service",
                "telepass-master.service"
            ]
        );
        let m = &u[2].text;
        for line in [
            "CPUAffinity=3",
            "CPUSchedulingPolicy=fifo",
            "CPUSchedulingPriority=80",
            "LimitRTPRIO=80",
            "LimitMEMLOCK=infinity",
            "RemoveIPC=no",
            "Restart=on-failure",
            "After=telepass-bridge.service telepass-shim.service",
            "--start-now",
        ] {
            assert!(m.contains(line), "{line} missing in\n{m}");
        }
        assert!(u[0].text.contains("--connect tcp/10.0.0.2:7447"));
        assert!(!u[0].text.contains("CPUSchedulingPolicy"));
    }

    #[test]
    fn bad_roles_and_values_are_refused_in_one_line() {
        let e = exp("[deploy]\nshim = \"none\"\n");
        let err = units(&spec(&e, &[Role::Shim], &[]))
            .unwrap_err()
            .to_string();
        assert!(err.contains("deploy.shim = \"none\""), "{err}");
        let err = units(&spec(&e, &[Role::Bridge], &[]))
            .unwrap_err()
            .to_string();
        assert!(err.contains("--listen or --connect"), "{err}");
        let bad = vec!["tcp/1.2.3.4:1 ; rm".to_string()];
        let err = units(&spec(&e, &[Role::Bridge], &bad))
            .unwrap_err()
            .to_string();
        assert!(err.starts_with("endpoint "), "{err}");
    }
}
