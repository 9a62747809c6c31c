//! `telepass sim`: the experiment in the lockstep simulator.

use super::common::{LazyProgress, load_experiment, pc_modes};
use anyhow::{Context, Result};
use report::{ChannelEnergy, OutputDir, Report, RunSummary};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Debug, clap::Args)]
pub struct SimArgs {
    /// Experiment TOML (default: the embedded paper.toml preset).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Passivity mode(s): off, ptdpc, tdpa, or all (default: the preset's list, off then ptdpc).
    #[arg(long, value_name = "MODE")]
    pc: Option<String>,
    /// Output folder for report.json, CSVs and plots (default: the preset's output.dir).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Override the preset's seed.
    #[arg(long, value_name = "N")]
    seed: Option<u64>,
}

/// Converts the step code's metrics into the report's run summary.
pub fn summary(run: &sim::SimRun) -> RunSummary {
    let m = &run.metrics;
    let e = &m.channel_energy_j;
    let mut extra = serde_json::Map::new();
    extra.insert(
        "metrics".into(),
        serde_json::to_value(m).unwrap_or_default(),
    );
    extra.insert(
        "link".into(),
        serde_json::json!({
            "forward": link_stats_json(&run.forward, run.rejected_forward),
            "backward": link_stats_json(&run.backward, run.rejected_backward),
        }),
    );
    RunSummary {
        pc: run.mode.name().to_string(),
        human_effort_nms: m.human_effort_nms,
        iae_command_rad_s: m.iae_command_rad_s,
        iae_command_without_pc_rad_s: m.iae_command_without_pc_rad_s,
        iae_actual_rad_s: m.iae_actual_rad_s,
        channel_energy_j: ChannelEnergy {
            master_port_in_j: e.master_port_in_j,
            slave_port_out_j: e.slave_port_out_j,
            master_pc_dissipated_j: e.master_pc_dissipated_j,
            slave_pc_dissipated_j: e.slave_pc_dissipated_j,
            net_channel_j: e.net_channel_j,
        },
        simulated_s: run.simulated_s,
        wall_s: run.wall_s,
        timing: None,
        extra,
    }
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
    let modes = pc_modes(args.pc.as_deref(), &exp)?;
    let out_dir = args.out.unwrap_or_else(|| exp.output.dir.clone());
    let out = OutputDir::create(&out_dir)
        .with_context(|| format!("creating output folder {}", out_dir.display()))?;

    let mut runs = Vec::new();
    let mut summaries = Vec::new();
    for mode in modes {
        let mut bar = LazyProgress::new(mode.name());
        let run = sim::engine::simulate_with_progress(&exp, mode, true, &mut |f| bar.set(f))
            .with_context(|| format!("simulating with pc = {}", mode.name()))?;
        bar.finish();
        let dir = out.path(mode.name());
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        if exp.output.telemetry {
            report::write_master_csv(dir.join("master.csv"), &run.master)?;
            report::write_slave_csv(dir.join("slave.csv"), &run.slave)?;
        }
        summaries.push(summary(&run));
        runs.push(run);
    }
    if exp.output.plots {
        let plots = out.path("plots");
        std::fs::create_dir_all(&plots)?;
        for run in &runs {
            report::plot_run(&plots, run.mode.name(), &run.master, &run.slave)?;
        }
        let series: Vec<(&str, &[teleop::SlaveRow])> = runs
            .iter()
            .map(|r| (r.mode.name(), r.slave.as_slice()))
            .collect();
        report::plot_comparison(&plots, &series)?;
    }
    let report = Report {
        config: exp.resolved_json(),
        runs: summaries,
        extra: serde_json::Map::new(),
    };
    report::write_report_json(out.path("report.json"), &report)?;
    println!("{}", report::render_metrics_table(&report.runs));
    let final_dir = out.finish()?;
    println!("wrote {}", final_dir.display());
    Ok(ExitCode::SUCCESS)
}
