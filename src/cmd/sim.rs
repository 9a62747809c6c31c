//! `telepass sim`: the experiment in the lockstep simulator.

use super::common::{
    LazyProgress, PcChoice, load_experiment, pc_modes, run_summary, write_plots, write_telemetry,
};
use anyhow::{Context, Result};
use config::Experiment;
use ptdpc::PcMode;
use report::{OutputDir, Report, RunSummary, ScenarioPlots};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Debug, clap::Args)]
pub struct SimArgs {
    /// Experiment TOML (default: the embedded paper.toml preset).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Passivity mode, or all of them (default: the preset's list, off then ptdpc).
    #[arg(long, value_name = "MODE")]
    pc: Option<PcChoice>,
    /// Output folder for report.json, CSVs and plots (default: the preset's output.dir).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Override the preset's seed.
    #[arg(long, value_name = "N")]
    seed: Option<u64>,
}

/// The report's run summary of one simulated run.
pub fn summary<S: teleop::Scenario>(run: &sim::SimRun<S>) -> RunSummary {
    let mut extra = serde_json::Map::new();
    extra.insert(
        "link".into(),
        serde_json::json!({
            "forward": link_stats_json(&run.forward, run.rejected_forward),
            "backward": link_stats_json(&run.backward, run.rejected_backward),
        }),
    );
    run_summary::<S>(
        run.mode,
        &run.metrics,
        run.simulated_s,
        run.wall_s,
        None,
        extra,
    )
}

fn link_stats_json(s: &link::LinkStats, rejected: u64) -> serde_json::Value {
    serde_json::json!({
        "sent": s.sent(),
        "delivered": s.delivered,
        "lost_by_model": s.lost_by_model,
        "dropped_late": s.dropped_late,
        "superseded": s.superseded,
        "overflow": s.overflow,
        "in_flight": s.in_flight,
        "rejected": rejected,
    })
}

pub fn run(args: SimArgs) -> Result<ExitCode> {
    let mut exp = load_experiment(args.config.as_deref())?;
    if let Some(seed) = args.seed {
        exp.seed = seed;
    }
    let modes = pc_modes(args.pc, &exp);
    let out_dir = args.out.unwrap_or_else(|| exp.output.dir.clone());
    let out = OutputDir::create(&out_dir)
        .with_context(|| format!("creating output folder {}", out_dir.display()))?;
    teleop::with_scenario!(exp.scenario, S => simulate_all::<S>(&exp, &modes, &out))?;
    let final_dir = out.finish()?;
    println!("wrote {}", final_dir.display());
    Ok(ExitCode::SUCCESS)
}

/// The runs of scenario `S`, the config's.
fn simulate_all<S: ScenarioPlots>(
    exp: &Experiment,
    modes: &[PcMode],
    out: &OutputDir,
) -> Result<()> {
    let mut runs = Vec::new();
    let mut summaries = Vec::new();
    for &mode in modes {
        let mut bar = LazyProgress::new(mode.name());
        let run = sim::engine::simulate_with_progress::<S>(exp, mode, true, &mut |f| bar.set(f))
            .with_context(|| format!("simulating with pc = {}", mode.name()))?;
        bar.finish();
        write_telemetry::<S>(out, exp, mode, &run.master, &run.slave)?;
        summaries.push(summary(&run));
        runs.push(run);
    }
    let series: Vec<_> = runs
        .iter()
        .map(|r| (r.mode, r.master.as_slice(), r.slave.as_slice()))
        .collect();
    write_plots::<S>(out, exp, &series)?;
    let metrics: Vec<S::Metrics> = runs.iter().map(|r| r.metrics).collect();
    let report = Report {
        config: exp.resolved_json(),
        runs: summaries,
        extra: serde_json::Map::new(),
    };
    report::write_report_json(out.path("report.json"), &report)?;
    println!("{}", S::metrics_table(&report.runs, &metrics));
    Ok(())
}
