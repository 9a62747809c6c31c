//! `telepass soak`: the three real-time processes at full rate through the
//! lossy, jittered link for a long time, every sample accounted for by
//! sequence number at every hop. Progress on the terminal and a partial
//! `soak.json` every interval; the final `soak.json` holds the verdict and
//! the exit status is non-zero when any invariant broke.

use super::common::load_experiment;
use anyhow::{Context, Result};
use protocol::{Direction, Hop, Role};
use std::path::PathBuf;
use std::process::ExitCode;
use supervise::accounting::HopAccount;
use supervise::soak::{PerRole, RSS_TOLERANCE_KIB, SoakOpts, SoakSummary};

#[derive(Debug, clap::Args)]
pub struct SoakArgs {
    /// Experiment TOML, given to every process (e.g. rt-config/soak.toml).
    #[arg(long, value_name = "FILE")]
    config: PathBuf,
    /// Soak length: seconds or with a unit, e.g. 45s, 10m, 1h (default: the preset's).
    #[arg(long, value_name = "D")]
    duration: Option<String>,
    /// Output folder: soak.json and processes/ (default: <output.dir>/soak).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Progress and partial soak.json every this long; the processes write
    /// their snapshots and .hlog intervals at the same period.
    #[arg(long, value_name = "D", default_value = "10s")]
    interval: String,
    /// iceoryx2 namespace (default: the preset's runtime.namespace).
    #[arg(long, value_name = "NS")]
    namespace: Option<String>,
    /// Passivity mode (default: ptdpc if the preset lists it, else its first).
    #[arg(long, value_name = "MODE")]
    pc: Option<ptdpc::PcMode>,
    /// Allowed growth of each process's resident set over the steady state.
    #[arg(long, value_name = "KIB", default_value_t = RSS_TOLERANCE_KIB)]
    rss_tolerance_kib: u64,
    /// Record every sample at every hop, the rows and the interval
    /// statistics into FILE.mcap (merged from the processes' recordings).
    #[arg(long, value_name = "FILE.mcap")]
    record: Option<PathBuf>,
    /// Hardware in the loop, as `telepass run --hil`.
    #[arg(long)]
    hil: bool,
    /// Serve the run live to Foxglove or Lichtblick beside it (the
    /// recording's topics over the Foxglove WebSocket protocol) on ADDR
    /// (HOST:PORT or PORT; default 127.0.0.1:8765). A build with
    /// `--features foxglove`. Without the flag, the config's `[monitor]
    /// foxglove`, if set.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = "127.0.0.1:8765")]
    foxglove: Option<String>,
}

pub fn run(args: SoakArgs) -> Result<ExitCode> {
    let exp = load_experiment(Some(&args.config))?;
    super::common::require_supervisable(&exp, "soak")?;
    let duration_s = match args.duration.as_deref() {
        Some(d) => supervise::parse_duration_s(d)?,
        None => exp.duration_s,
    };
    let interval_s = supervise::parse_duration_s(&args.interval)?;
    let pc = match args.pc {
        // PTDPC if the preset runs it (a stable loop over the long delays),
        // else the preset's first mode.
        None => *exp
            .pc_modes
            .iter()
            .find(|m| **m == ptdpc::PcMode::Ptdpc)
            .or(exp.pc_modes.first())
            .context("the preset lists no pc mode")?,
        Some(m) => m,
    };
    let out = args.out.unwrap_or_else(|| exp.output.dir.join("soak"));
    let opts = SoakOpts {
        exe: std::env::current_exe().context("locating the telepass binary")?,
        config: std::fs::canonicalize(&args.config)
            .with_context(|| format!("resolving {}", args.config.display()))?,
        namespace: args
            .namespace
            .unwrap_or_else(|| exp.runtime.namespace.clone()),
        duration_s,
        interval_s,
        out: out.clone(),
        pc,
        rss_tolerance_kib: args.rss_tolerance_kib,
        record: args.record.clone(),
        hil: args.hil,
    };
    // Before anything is created or spawned (see `telepass run`).
    protocol::preflight(&opts.namespace)?;
    println!(
        "soak: {} for {duration_s} s, pc = {}, namespace {}, results in {}",
        opts.config.display(),
        pc.name(),
        opts.namespace,
        out.display()
    );
    let viewer = super::common::viewer_beside(args.foxglove.as_deref(), &exp, &opts.namespace)?;
    let outcome = supervise::soak::run(&exp, &opts, &|v| {
        println!("{}", supervise::soak::progress_line(v));
    });
    super::common::stop_viewer(viewer);
    let outcome = outcome.context("running the soak")?;
    print_summary(&outcome);
    println!("wrote {}", out.join("soak.json").display());
    if let Some(r) = &args.record {
        println!("recorded {}", r.display());
    }
    Ok(if outcome.interrupted {
        ExitCode::from(130)
    } else if outcome.invariants_held {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

fn print_summary(s: &SoakSummary) {
    println!(
        "{:<16} {:>9} {:>9} {:>8} {:>7} {:>9} {:>11} {:>5} {:>9}",
        "hop",
        "sent",
        "delivered",
        "model",
        "policy",
        "in flight",
        "unexplained",
        "dups",
        "reordered"
    );
    let mut rows: Vec<(String, &HopAccount)> = Vec::new();
    for hop in Hop::THROUGH_SHIM {
        if let Some(h) = s.hops.get(&hop) {
            rows.push((hop.to_string(), &h.account));
        }
    }
    for (d, h) in [
        (Direction::Forward, &s.end_to_end.forward),
        (Direction::Backward, &s.end_to_end.backward),
    ] {
        rows.push((format!("e2e {d}"), &h.account));
    }
    for (name, a) in rows {
        println!(
            "{:<16} {:>9} {:>9} {:>8} {:>7} {:>9} {:>11} {:>5} {:>9}{}",
            name,
            a.sent,
            a.delivered,
            a.dropped_by_model,
            a.dropped_by_policy,
            a.in_flight_at_stop,
            a.unexplained_loss,
            a.duplicates,
            a.reordered,
            if a.reorder_allowed { " (allowed)" } else { "" }
        );
    }
    // As JSON prints them: a figure or `null`.
    let or_null = |v: Option<u64>| v.map_or("null".to_string(), |v| v.to_string());
    for role in [Role::Master, Role::Slave, Role::Shim] {
        let at = |p: &PerRole<Option<u64>>| p.get(role).copied().flatten();
        println!(
            "{role:<7} cycles {:>9}  missed {:>5}  RSS {} -> {} KiB  steady minor faults {}  steady allocs {}",
            at(&s.cycles).unwrap_or(0),
            at(&s.missed_deadlines.per).unwrap_or(0),
            or_null(at(&s.rss_kib_start.per)),
            or_null(at(&s.rss_kib_end.per)),
            or_null(at(&s.minor_faults_steady_state.per)),
            or_null(at(&s.steady_state_allocs)),
        );
    }
    // The timing section is the run report's own (JSON).
    let t = &s.timing;
    for (name, p) in [
        ("master wake-up latency", &t["master"]["wakeup_latency_us"]),
        ("master exec time", &t["master"]["exec_time_us"]),
        ("slave wake-up latency", &t["slave"]["wakeup_latency_us"]),
        ("shim wake-up latency", &t["shim"]["wakeup_latency_us"]),
        ("shim release lateness", &t["shim"]["release_lateness_us"]),
    ] {
        println!(
            "{name:<24} p50 {:>8.1} µs  p99 {:>8.1} µs  p99.9 {:>8.1} µs  max {:>9.1} µs",
            p["p50"].as_f64().unwrap_or(0.0),
            p["p99"].as_f64().unwrap_or(0.0),
            p["p999"].as_f64().unwrap_or(0.0),
            p["max"].as_f64().unwrap_or(0.0),
        );
    }
    for x in &s.violations {
        println!("violation: {x}");
    }
    println!(
        "invariants held: {}",
        if s.invariants_held { "yes" } else { "NO" }
    );
}
