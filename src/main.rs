//! `telepass`: the thin command line over the telepass crates. Each command
//! parses its arguments, loads and validates the experiment config once, and
//! calls into the library crates.

use clap::{Parser, Subcommand};
use std::process::ExitCode;

mod cmd;

/// The pool allocator of the real-time processes: forwards to the system
/// allocator until `telepass master|slave|shim` reserves its pre-faulted pool.
#[global_allocator]
pub(crate) static ALLOC: rtalloc::RtAlloc = rtalloc::RtAlloc::new();

#[derive(Debug, Parser)]
#[command(
    name = "telepass",
    version,
    about = "Bilateral teleoperation with power-based time-domain passivity control"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run the experiment in the deterministic simulator (controllers off, then on).
    Sim(cmd::sim::SimArgs),
    /// Stability and tracking over a grid of delay × reflection gain, or a robustness study.
    Sweep(cmd::sweep::SweepArgs),
    /// Analytic critical delay of a linear scenario (two_mass_pd) beside the simulated one.
    Analyze(cmd::analyze::AnalyzeArgs),
    /// Report what this machine offers for real-time work, with fixes.
    RtCheck(cmd::rt_check::RtCheckArgs),
    /// Run the experiment for real: shim, slave and master processes, supervised.
    Run(cmd::run::RunArgs),
    /// Soak the real-time runtime: hours at full rate, every sample accounted for at every hop.
    Soak(cmd::soak::SoakArgs),
    /// Live dashboard of a running deployment (from its iceoryx2 status and statistics).
    Monitor(cmd::monitor::MonitorArgs),
    /// Re-run a recording through the simulator and compare every row with it.
    Replay(cmd::replay::ReplayArgs),
    /// The paper's figures (Fig. 8-12) from a recording.
    Plot(cmd::replay::PlotArgs),
    /// The master process (vehicle: wheel, operator, master passivity controller, 1 kHz).
    Master(cmd::process::ProcessArgs),
    /// The slave process (vehicle: steering, load cell, slave passivity controller, 5 Hz).
    Slave(cmd::process::ProcessArgs),
    /// The delay/loss link process between master and slave.
    Shim(cmd::process::ProcessArgs),
    /// The simulated wheel or vehicle served as a device process (hardware in the loop).
    Plant(cmd::process::PlantArgs),
    /// Carry a namespace's services to and from another host over Zenoh.
    Bridge(cmd::bridge::BridgeArgs),
    /// Print a namespace's iceoryx2 prefix, services and type names (for foreign clients).
    NsInfo(cmd::ns_info::NsInfoArgs),
    /// Per-sequence accounting of processes started by hand (one host or two).
    Account(cmd::account::AccountArgs),
    /// Print the heartbeats of a namespace's processes as JSON lines.
    Status(cmd::status::StatusArgs),
    /// Write deployment files (systemd units) for an RT box.
    #[command(subcommand)]
    Deploy(cmd::deploy::DeployCommand),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Sim(a) => cmd::sim::run(a),
        Command::Sweep(a) => cmd::sweep::run(a),
        Command::Analyze(a) => cmd::analyze::run(a),
        Command::RtCheck(a) => cmd::rt_check::run(a),
        Command::Run(a) => cmd::run::run(a),
        Command::Soak(a) => cmd::soak::run(a),
        Command::Monitor(a) => cmd::monitor::run(a),
        Command::Replay(a) => cmd::replay::replay(a),
        Command::Plot(a) => cmd::replay::plot(a),
        Command::Master(a) => cmd::process::run(protocol::Role::Master, a),
        Command::Slave(a) => cmd::process::run(protocol::Role::Slave, a),
        Command::Shim(a) => cmd::process::run(protocol::Role::Shim, a),
        Command::Plant(a) => cmd::process::run(a.role.plant_role(), a.process),
        Command::Bridge(a) => cmd::bridge::run(a),
        Command::NsInfo(a) => cmd::ns_info::run(a),
        Command::Deploy(c) => cmd::deploy::run(c),
        Command::Status(a) => cmd::status::run(a),
        Command::Account(a) => cmd::account::run(a),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {}", error_text(&e));
            ExitCode::from(2)
        }
    }
}

/// `e` and its causes as "outer: inner", leaving out a cause the message
/// before it already ends with: our thiserror wrappers print their source
/// *and* return it, so `{e:#}` would repeat it once per level.
fn error_text(e: &anyhow::Error) -> String {
    let mut out = String::new();
    let mut last = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if !last.ends_with(&text) {
            if !out.is_empty() {
                out.push_str(": ");
            }
            out.push_str(&text);
        }
        last = text;
    }
    out
}
