//! `telepass account`: the per-sequence verdict of processes started by
//! hand, from their result folders (copy the other host's folder over
//! first on two hosts). Exit status 1 when an invariant broke.

use super::common::load_experiment;
use anyhow::Result;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Debug, clap::Args)]
pub struct AccountArgs {
    /// The experiment TOML the processes ran with ([deploy] says which hops cross the bridge).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Print the verdict as JSON.
    #[arg(long)]
    json: bool,
    /// The processes' result folders (--result-dir of each host).
    #[arg(required = true, value_name = "DIR")]
    dirs: Vec<PathBuf>,
}

pub fn run(args: AccountArgs) -> Result<ExitCode> {
    let exp = load_experiment(args.config.as_deref())?;
    let v = supervise::bridged::account_dirs(&exp, &args.dirs)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        print!("{}", supervise::bridged::render(&v));
    }
    Ok(if v.invariants_held {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
