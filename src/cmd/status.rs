//! `telepass status`: the heartbeats a namespace's processes publish on
//! `status`, as this host sees them (through a bridge, those of the other
//! host's processes too). One JSON object per line, so a script (or a
//! test) can wait for a role's readiness without sleeping.

use anyhow::Result;
use protocol::{ProcState, Role, SERVICE_STATUS, ServiceQos, StatusSample};
use rt::signals;
use std::collections::BTreeMap;
use std::process::ExitCode;
use std::time::{Duration, Instant};

#[derive(Debug, clap::Args)]
pub struct StatusArgs {
    /// The deployment's namespace.
    #[arg(long, value_name = "NS")]
    namespace: String,
    /// Print every heartbeat until SIGINT/SIGTERM (default: listen for
    /// --for, then print the newest heartbeat of each process seen).
    #[arg(long)]
    follow: bool,
    /// How long to listen without --follow, e.g. 1s, 500ms.
    #[arg(long = "for", value_name = "D", default_value = "1s")]
    listen_for: String,
}

fn line(s: &StatusSample) -> serde_json::Value {
    serde_json::json!({
        "role": Role::from_wire(s.role).map_or("unknown", |r| r.name()),
        "pid": s.pid,
        "state": ProcState::from_wire(s.state)
            .and_then(|p| serde_json::to_value(p).ok())
            .unwrap_or_else(|| "unknown".into()),
        "cycle": s.cycle,
        "missed_deadlines": s.missed_deadlines,
        "rejected": s.rejected,
        "run_id": s.run_id,
        "flags": s.flags,
        "t_ns": s.t_ns,
    })
}

pub fn run(args: StatusArgs) -> Result<ExitCode> {
    for sig in signals::install() {
        eprintln!("status: warning: could not install a {sig} handler");
    }
    let window_s = supervise::parse_duration_s(&args.listen_for)?;
    let ns = args.namespace.as_str();
    let node = protocol::make_node(ns, &format!("status_{}", std::process::id()))?;
    let sub =
        protocol::open_subscriber::<StatusSample>(&node, ns, SERVICE_STATUS, &ServiceQos::STATUS)?;
    if args.follow {
        println!("{}", serde_json::json!({ "listening": ns }));
    }
    let began = Instant::now();
    let mut newest: BTreeMap<(u32, u32), StatusSample> = BTreeMap::new();
    while !signals::stop_requested() && (args.follow || began.elapsed().as_secs_f64() < window_s) {
        while let Ok(Some(s)) = sub.receive() {
            let st = *s.payload();
            if args.follow {
                println!("{}", line(&st));
            } else {
                newest.insert((st.role, st.pid), st);
            }
        }
        // Heartbeats come at runtime.heartbeat_hz (10 Hz): 5 ms is prompt enough.
        std::thread::sleep(Duration::from_millis(5));
    }
    for st in newest.values() {
        println!("{}", line(st));
    }
    drop(sub);
    drop(node);
    let _ = protocol::cleanup_namespace(ns);
    Ok(ExitCode::SUCCESS)
}
