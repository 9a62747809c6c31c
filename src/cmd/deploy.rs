//! `telepass deploy systemd`: unit files for the roles of one host.

use super::common::load_experiment;
use anyhow::{Context, Result, bail};
use deploy::{UNIT_ROLES, UnitSpec};
use protocol::Role;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Debug, clap::Subcommand)]
pub enum DeployCommand {
    /// Write telepass-<role>.service units (pinned, SCHED_FIFO, locked memory, ordered).
    Systemd(SystemdArgs),
}

#[derive(Debug, clap::Args)]
pub struct SystemdArgs {
    /// Experiment TOML the units run with ([realtime] cores and priorities, [deploy] paths).
    #[arg(long, value_name = "FILE")]
    config: PathBuf,
    /// Role(s) on this host: master, slave, shim, bridge (repeat or comma-separate).
    #[arg(long, value_name = "ROLE", value_delimiter = ',', required = true)]
    role: Vec<String>,
    /// Folder for the unit files (default: the current folder).
    #[arg(long, value_name = "DIR", default_value = ".")]
    out: PathBuf,
    /// Namespace (default: the config's runtime.namespace).
    #[arg(long, value_name = "NS")]
    namespace: Option<String>,
    /// Passivity mode of the sides (default: the config's first).
    #[arg(long, value_name = "MODE")]
    pc: Option<ptdpc::PcMode>,
    /// The bridge's listen endpoint(s), Zenoh syntax.
    #[arg(long, value_name = "ENDPOINT")]
    listen: Vec<String>,
    /// The bridge's connect endpoint(s), Zenoh syntax.
    #[arg(long, value_name = "ENDPOINT")]
    connect: Vec<String>,
}

pub fn run(cmd: DeployCommand) -> Result<ExitCode> {
    let DeployCommand::Systemd(args) = cmd;
    let exp = load_experiment(Some(&args.config))?;
    let config_path = std::fs::canonicalize(&args.config)
        .with_context(|| format!("--config {}", args.config.display()))?;
    let roles = args
        .role
        .iter()
        .map(
            |r| match Role::from_name(r).filter(|r| UNIT_ROLES.contains(r)) {
                Some(role) => Ok(role),
                None => bail!("--role {r:?}: expected master, slave, shim or bridge"),
            },
        )
        .collect::<Result<Vec<_>>>()?;
    for (flag, list) in [("--listen", &args.listen), ("--connect", &args.connect)] {
        for e in list {
            bridge::Endpoint::parse(flag, e)?;
        }
    }
    let pc = args
        .pc
        .or(exp.pc_modes.first().copied())
        .unwrap_or(ptdpc::PcMode::Ptdpc);
    let namespace = args
        .namespace
        .unwrap_or_else(|| exp.runtime.namespace.clone());
    let files = deploy::units(&UnitSpec {
        exp: &exp,
        config_path: &config_path,
        namespace: &namespace,
        pc,
        roles: &roles,
        listen: &args.listen,
        connect: &args.connect,
    })?;
    std::fs::create_dir_all(&args.out).with_context(|| format!("--out {}", args.out.display()))?;
    for f in &files {
        let path = args.out.join(&f.name);
        std::fs::write(&path, &f.text).with_context(|| format!("writing {}", path.display()))?;
        println!("wrote {}", path.display());
    }
    if !bridge::CARRIES && roles.contains(&Role::Bridge) {
        eprintln!(
            "note: this telepass was built without the bridge; the bridge unit needs a binary \
             built with `cargo build --profile dist --features bridge`"
        );
    }
    Ok(ExitCode::SUCCESS)
}
