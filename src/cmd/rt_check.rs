//! `telepass rt-check`: what this box offers for real time.

use anyhow::Result;
use std::process::ExitCode;

#[derive(Debug, clap::Args)]
pub struct RtCheckArgs {
    /// Print the findings as JSON instead of a table.
    #[arg(long)]
    json: bool,
}

pub fn run(args: RtCheckArgs) -> Result<ExitCode> {
    let report = rt::check::rt_check();
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", report.render());
    }
    Ok(ExitCode::SUCCESS)
}
