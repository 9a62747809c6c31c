//! `telepass run`: the experiment for real, as three supervised processes.
//! Writes the same report.json, CSVs and plots as `telepass sim`, plus the
//! timing of every loop and hop, what real-time settings were applied, and
//! any process faults.

use super::common::{
    PcChoice, load_experiment, pc_modes, require_supervisable, run_summary, write_plots,
    write_telemetry,
};
use anyhow::{Context, Result};
use config::Experiment;
use ptdpc::PcMode;
use report::{OutputDir, Report, RunSummary, ScenarioPlots};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use supervise::{ModeRun, SupervisorOpts};
use teleop::Scenario;

#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Experiment TOML (default: the embedded paper.toml preset).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Passivity mode, or all of them (default: the preset's list, off then ptdpc).
    #[arg(long, value_name = "MODE")]
    pc: Option<PcChoice>,
    /// Run length per mode: seconds or with a unit, e.g. 40, 40s, 500ms, 10m, 1h (default: the preset's).
    #[arg(long, value_name = "D")]
    duration: Option<String>,
    /// Output folder for report.json, CSVs, plots and the processes' files (default: the preset's output.dir).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// iceoryx2 namespace, so parallel deployments never meet (default: the preset's runtime.namespace).
    #[arg(long, value_name = "NS")]
    namespace: Option<String>,
    /// Record every sample at every hop (as sent and as received), every
    /// process's rows and interval statistics, and the resolved config
    /// into FILE.mcap (Foxglove, PlotJuggler; `telepass replay`, `plot`).
    #[arg(long, value_name = "FILE.mcap")]
    record: Option<PathBuf>,
    /// Hardware in the loop: serve the wheel and the vehicle as `telepass
    /// plant` processes beside shim, slave and master, the sides driving
    /// them over the device protocol (`{ns}/device/...`).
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

/// The report's run summary of one real-time mode (same keys as `sim`, plus `timing`).
fn summary<S: Scenario>(run: &ModeRun<S>) -> RunSummary {
    let mut extra = serde_json::Map::new();
    extra.insert("link".into(), run.link.clone());
    if run.interrupted {
        extra.insert("interrupted".into(), serde_json::Value::Bool(true));
    }
    run_summary::<S>(
        run.mode,
        &run.metrics,
        run.simulated_s,
        run.wall_s,
        Some(run.timing.clone()),
        extra,
    )
}

/// `realtime`: per process, what was asked for, what the kernel gave, and
/// what was not applied (first incarnation of the first mode; the others
/// run with the same settings).
fn realtime_json<S: Scenario>(runs: &[ModeRun<S>]) -> serde_json::Value {
    let mut out = serde_json::Map::new();
    if let Some(run) = runs.first() {
        for p in run.processes.iter().filter(|p| p.incarnation == 0) {
            out.insert(
                p.role.name().to_string(),
                serde_json::to_value(&p.realtime).unwrap_or_default(),
            );
        }
    }
    serde_json::Value::Object(out)
}

pub fn run(args: RunArgs) -> Result<ExitCode> {
    let mut exp = load_experiment(args.config.as_deref())?;
    require_supervisable(&exp, "run")?;
    if let Some(d) = args.duration.as_deref() {
        let s = supervise::parse_duration_s(d)?;
        exp = exp
            .with_overrides(&[("experiment.duration_s".into(), format!("{s}"))])
            .map_err(anyhow::Error::msg)?;
    }
    let modes = pc_modes(args.pc, &exp);
    let namespace = args
        .namespace
        .unwrap_or_else(|| exp.runtime.namespace.clone());
    // Before the output folder and the children: a start that cannot use
    // iceoryx2's files says why once and leaves nothing behind.
    protocol::preflight(&namespace)?;
    let out_dir = args.out.unwrap_or_else(|| exp.output.dir.clone());
    let out = OutputDir::create(&out_dir)
        .with_context(|| format!("creating output folder {}", out_dir.display()))?;
    let config = match &args.config {
        Some(p) => {
            Some(std::fs::canonicalize(p).with_context(|| format!("resolving {}", p.display()))?)
        }
        None => None,
    };
    let opts = SupervisorOpts {
        exe: std::env::current_exe().context("locating the telepass binary")?,
        config,
        namespace,
        duration_s: exp.duration_s,
        live_interval_s: None,
        record: args.record.is_some(),
        hil: args.hil,
    };
    let record = args.record.as_deref();
    let viewer = super::common::viewer_beside(args.foxglove.as_deref(), &exp, &opts.namespace)?;
    let interrupted = teleop::with_scenario!(
        exp.scenario,
        S => run_all::<S>(&exp, &opts, &modes, &out, record)
    );
    super::common::stop_viewer(viewer);
    let interrupted = interrupted?;
    let interrupted = interrupted || rt::signals::stop_requested();
    let final_dir = out.finish()?;
    println!("wrote {}", final_dir.display());
    Ok(if interrupted {
        ExitCode::from(130)
    } else {
        ExitCode::SUCCESS
    })
}

/// The supervised runs of scenario `S`, the config's; whether one was
/// interrupted.
fn run_all<S: ScenarioPlots>(
    exp: &Experiment,
    opts: &SupervisorOpts,
    modes: &[PcMode],
    out: &OutputDir,
    record: Option<&Path>,
) -> Result<bool> {
    let runs = supervise::supervisor::run::<S>(exp, opts, modes, &|m| {
        out.path(m.name()).join("processes")
    })
    .context("running the real-time processes")?;

    let mut summaries = Vec::new();
    let mut faults = Vec::new();
    for run in &runs {
        write_telemetry::<S>(out, exp, run.mode, &run.master, &run.slave)?;
        summaries.push(summary(run));
        faults.extend(run.faults.iter().cloned());
    }
    let series: Vec<_> = runs
        .iter()
        .map(|r| (r.mode, r.master.as_slice(), r.slave.as_slice()))
        .collect();
    write_plots::<S>(out, exp, &series)?;
    let mut extra = serde_json::Map::new();
    extra.insert("realtime".into(), realtime_json(&runs));
    extra.insert("faults".into(), serde_json::to_value(&faults)?);
    let report = Report {
        config: exp.resolved_json(),
        runs: summaries,
        extra,
    };
    report::write_report_json(out.path("report.json"), &report)?;
    let metrics: Vec<S::Metrics> = runs.iter().map(|r| r.metrics).collect();
    println!("{}", S::metrics_table(&report.runs, &metrics));
    for run in &runs {
        println!("timing, pc = {}:", run.mode.name());
        let rows: Vec<(&str, &rt::Percentiles)> =
            run.tables.iter().map(|(n, p)| (n.as_str(), p)).collect();
        println!("{}", rt::render_table(&rows));
    }
    for f in &faults {
        println!(
            "fault: {} ({}) at {:.3} s: {}; restarted at {}; safe state {:.3} s",
            f.process,
            f.pc,
            f.at_s,
            f.exit,
            f.restarted_at_s
                .map_or_else(|| "never".to_string(), |t| format!("{t:.3} s")),
            f.safe_state_s
        );
    }
    if let Some(file) = record {
        let dirs: Vec<PathBuf> = runs
            .iter()
            .map(|r| out.path(r.mode.name()).join("processes"))
            .collect();
        let rep = supervise::recordings::merge_run_recordings(&dirs, file)
            .with_context(|| format!("writing the recording {}", file.display()))?;
        for i in rep.inputs.iter().filter(|i| i.damage.is_some()) {
            println!(
                "recording: {} kept {} messages; {}",
                i.path.display(),
                i.messages,
                i.damage.as_deref().unwrap_or_default()
            );
        }
        println!("recorded {} ({} messages)", file.display(), rep.messages);
    }
    Ok(runs.iter().any(|r| r.interrupted))
}
