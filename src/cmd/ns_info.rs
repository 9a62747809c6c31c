//! `telepass ns-info`: how a foreign client finds a namespace's services.

use anyhow::Result;
use std::process::ExitCode;

#[derive(Debug, clap::Args)]
pub struct NsInfoArgs {
    /// The deployment's namespace (the processes' --namespace).
    #[arg(long, value_name = "NS")]
    namespace: String,
    /// Print as JSON.
    #[arg(long)]
    json: bool,
}

pub fn run(args: NsInfoArgs) -> Result<ExitCode> {
    super::common::check_namespace(&args.namespace)?;
    let c = protocol::catalog::catalog(&args.namespace)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&c)?);
        return Ok(ExitCode::SUCCESS);
    }
    println!("namespace       {}", c.namespace);
    println!(
        "iceoryx2 config  built-in defaults with global.prefix = \"{}\"",
        c.prefix
    );
    println!();
    println!(
        "{:<40} {:<30} {:>5} {:>5}  direction",
        "service", "type name", "size", "align"
    );
    for s in &c.services {
        println!(
            "{:<40} {:<30} {:>5} {:>5}  {}",
            s.name, s.type_name, s.size, s.align, s.direction
        );
    }
    Ok(ExitCode::SUCCESS)
}
