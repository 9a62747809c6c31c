//! `telepass monitor`: the live dashboard over a deployment's iceoryx2
//! services, or one snapshot of it (`--once`, as text or `--json`).

use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Context, Result, bail};
use clap::Args;

#[derive(Debug, Args)]
pub struct MonitorArgs {
    /// Namespace of the deployment (`run`/`soak` print theirs; default `telepass`).
    #[arg(long, default_value = "telepass")]
    namespace: String,
    /// Refresh (and statistics window) period: 250ms, 1s, … (at least 50ms).
    #[arg(long, default_value = "250ms")]
    interval: String,
    /// Print one snapshot and exit (the 80×24 screen as text, or `--json`).
    #[arg(long)]
    once: bool,
    /// With `--once`: the snapshot as JSON, for scripts.
    #[arg(long, requires = "once")]
    json: bool,
    /// Serve the run to Foxglove or Lichtblick instead of drawing it: the
    /// recording's topics over the Foxglove WebSocket protocol on ADDR
    /// (HOST:PORT or PORT; default 127.0.0.1:8765, loopback only). A build
    /// with `--features foxglove`.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = "127.0.0.1:8765", conflicts_with = "once")]
    foxglove: Option<String>,
    /// With `--once`: how long to wait for the namespace to appear.
    #[arg(long, default_value = "5s", requires = "once")]
    wait: String,
}

fn duration(flag: &str, text: &str) -> Result<Duration> {
    let s = supervise::parse_duration_s(text).with_context(|| format!("--{flag}"))?;
    Ok(Duration::from_secs_f64(s))
}

pub fn run(args: MonitorArgs) -> Result<ExitCode> {
    if let Some(addr) = &args.foxglove {
        super::common::check_namespace(&args.namespace)?;
        let spec = viewer::ViewerSpec {
            namespace: args.namespace.clone(),
            addr: viewer::parse_addr(addr)?,
        };
        rt::signals::install();
        viewer::run(&spec)?;
        return Ok(ExitCode::SUCCESS);
    }
    let interval = duration("interval", &args.interval)?;
    if interval < monitor::MIN_INTERVAL {
        bail!("--interval {}: must be at least 50ms", args.interval);
    }
    if !args.once {
        monitor::run(&args.namespace, interval)?;
        return Ok(ExitCode::SUCCESS);
    }
    let wait = duration("wait", &args.wait)?;
    let (d, now) = monitor::snapshot(&args.namespace, interval, wait)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&d.to_json(now))?);
    } else {
        let view = monitor::View {
            attached: true,
            paused: false,
            interval_ms: interval.as_millis() as u64,
        };
        print!("{}", monitor::screen_text(&d, now, &view, 80, 24));
    }
    Ok(ExitCode::SUCCESS)
}
