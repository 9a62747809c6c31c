//! `telepass replay FILE.mcap` and `telepass plot FILE.mcap --out DIR`.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;

#[derive(Debug, clap::Args)]
pub struct ReplayArgs {
    /// A recording made with `--record` (run, soak, master, slave).
    #[arg(value_name = "FILE.mcap")]
    file: PathBuf,
}

#[derive(Debug, clap::Args)]
pub struct PlotArgs {
    /// A recording made with `--record`.
    #[arg(value_name = "FILE.mcap")]
    file: PathBuf,
    /// Folder for the figures (PNG and SVG).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
}

pub fn replay(args: ReplayArgs) -> Result<ExitCode> {
    // A damaged recording is refused in one line (ReplayError::Damaged).
    let report = replay::replay(&args.file)?.whole(&args.file)?;
    println!("{}", report.verdict());
    Ok(if report.first_divergence().is_some() {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}

pub fn plot(args: PlotArgs) -> Result<ExitCode> {
    let exp = replay::parts::read_config(&args.file)?;
    let files = teleop::with_scenario!(
        exp.scenario,
        S => replay::plot_file::<S>(&args.file, &args.out)?
    );
    println!("wrote {} figures to {}", files.len(), args.out.display());
    Ok(ExitCode::SUCCESS)
}
