//! `telepass bridge`: carries a namespace's services to and from another
//! host (see `crates/bridge`). One per host; give one side `--listen` and
//! the other `--connect`, or both each.

use super::common::load_experiment;
use anyhow::{Result, bail};
use bridge::{BridgeSpec, Endpoint, TlsFiles};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Debug, clap::Args)]
pub struct BridgeArgs {
    /// iceoryx2 namespace whose services cross (the processes' --namespace).
    #[arg(long, value_name = "NS")]
    namespace: String,
    /// Accept peers on this Zenoh endpoint, e.g. tcp/10.0.0.1:7447 (repeatable).
    #[arg(long, value_name = "ENDPOINT")]
    listen: Vec<String>,
    /// Connect to a peer's endpoint, e.g. tcp/10.0.0.1:7447; retried until it answers (repeatable).
    #[arg(long, value_name = "ENDPOINT")]
    connect: Vec<String>,
    /// Experiment TOML: [bridge] names the TLS files and the poll period, [deploy] the
    /// placement, hence the hops that must cross (default: the embedded paper.toml preset).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// A Zenoh configuration file (JSON5) to start from; endpoints, peer mode and
    /// scouting (off) are then set by the bridge.
    #[arg(long, value_name = "FILE")]
    zenoh_config: Option<PathBuf>,
}

/// The hops that cross between the hosts for a placement.
fn crossing(shim: config::ShimPlacement) -> Vec<protocol::Hop> {
    use config::ShimPlacement::*;
    use protocol::Hop::*;
    match shim {
        WithMaster => vec![ShimToSlave, SlaveToShim],
        WithSlave => vec![MasterToShim, ShimToMaster],
        None => vec![MasterToSlave, SlaveToMaster],
    }
}

pub fn run(args: BridgeArgs) -> Result<ExitCode> {
    let exp = load_experiment(args.config.as_deref())?;
    let parse = |flag: &'static str, v: &[String]| -> Result<Vec<Endpoint>> {
        Ok(v.iter()
            .map(|t| Endpoint::parse(flag, t))
            .collect::<Result<Vec<_>, _>>()?)
    };
    super::common::check_namespace(&args.namespace)?;
    if let Some(p) = &args.zenoh_config
        && !p.is_file()
    {
        bail!("--zenoh-config {}: no such file", p.display());
    }
    let required = bridge::required_services(&args.namespace, &crossing(exp.deploy.shim));
    let spec = BridgeSpec {
        namespace: args.namespace,
        listen: parse("--listen", &args.listen)?,
        connect: parse("--connect", &args.connect)?,
        zenoh_config: args.zenoh_config,
        tls: exp.bridge.tls.as_ref().map(|t| TlsFiles {
            root_ca: t.root_ca.clone(),
            cert: t.cert.clone(),
            key: t.key.clone(),
        }),
        poll_us: exp.bridge.poll_us,
        status_interval_s: exp.bridge.status_interval_s,
        required,
        core: exp.bridge.core,
        nice: exp.bridge.nice,
    };
    bridge::run(&spec)?;
    Ok(ExitCode::SUCCESS)
}
