//! `telepass`: the thin command line over the telepass crates. Each command
//! parses its arguments, loads and validates the experiment config once, and
//! calls into the library crates.

use clap::{Parser, Subcommand};
use std::process::ExitCode;

mod cmd;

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
    /// Report what this machine offers for real-time work, with fixes.
    RtCheck(cmd::rt_check::RtCheckArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Sim(a) => cmd::sim::run(a),
        Command::Sweep(a) => cmd::sweep::run(a),
        Command::RtCheck(a) => cmd::rt_check::run(a),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}
