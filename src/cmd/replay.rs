//! `telepass replay FILE.mcap` and `telepass plot FILE.mcap --out DIR`.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Result, bail};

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

/// The recording, refused with one line if it is damaged.
fn read(file: &std::path::Path) -> Result<record::recording::Recording> {
    let rec = record::recording::read(file)?;
    if let Some(d) = &rec.damage {
        bail!(
            "{}: damaged recording: {d}; {} messages on {} channels could be read \
             (`mcap recover` rebuilds a file cut short)",
            file.display(),
            rec.messages.len(),
            rec.channels.len()
        );
    }
    Ok(rec)
}

pub fn replay(args: ReplayArgs) -> Result<ExitCode> {
    let rec = read(&args.file)?;
    let report = replay::replay_recording(&rec)?;
    println!("{}", report.verdict());
    Ok(if report.first_divergence().is_some() {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}

pub fn plot(args: PlotArgs) -> Result<ExitCode> {
    let rec = read(&args.file)?;
    let parts = replay::parts::parts(&rec)?;
    let exp = replay::parts::config(&rec)?;
    let files = super::common::per_scenario(
        exp.scenario,
        Figures {
            file: &args.file,
            parts: &parts,
            out: &args.out,
        },
    )?;
    println!("wrote {} figures to {}", files.len(), args.out.display());
    Ok(ExitCode::SUCCESS)
}

/// The figures of whichever scenario the recording's config names.
struct Figures<'a> {
    file: &'a std::path::Path,
    parts: &'a [replay::parts::Part],
    out: &'a std::path::Path,
}

impl super::common::PerScenario for Figures<'_> {
    type Output = Result<Vec<PathBuf>>;
    fn call<S: report::ScenarioPlots>(self) -> Self::Output {
        Ok(replay::plot::plot::<S>(self.file, self.parts, self.out)?)
    }
}
