//! Argument pieces shared by the commands.

use anyhow::{Context, Result, bail};
use config::Experiment;
use ptdpc::PcMode;
use report::ScenarioPlots;
use std::path::Path;
use std::time::{Duration, Instant};
use teleop::Scenario;

/// Loads `--config FILE`, or the embedded default preset (paper.toml).
pub fn load_experiment(path: Option<&Path>) -> Result<Experiment> {
    match path {
        // The config error already names the file, line and key.
        Some(p) => Experiment::load(p).map_err(anyhow::Error::msg),
        None => Experiment::embedded_default()
            .map_err(anyhow::Error::msg)
            .context("embedded default preset"),
    }
}

/// `telepass run` and `soak` supervise master, shim and slave on one host;
/// a deployment without a shim, or over two hosts, is started by hand.
pub fn require_supervisable(exp: &Experiment, command: &str) -> Result<()> {
    let d = &exp.deploy;
    if !d.shim.has_shim() || d.bridged {
        bail!(
            "{}: deploy.shim = {:?}, deploy.bridged = {}: telepass {command} supervises master, \
             shim and slave on one host; start this deployment's processes by hand (docs/deploying.md, \"Two hosts\")",
            exp.origin,
            d.shim.name(),
            d.bridged
        );
    }
    Ok(())
}

/// `--pc off|ptdpc|tdpa|all` of the commands that run several modes: one
/// mode (`PcMode`'s names), or `all` of them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PcChoice {
    One(PcMode),
    All,
}

impl PcChoice {
    /// Each mode, then `all`.
    const VARIANTS: [PcChoice; PcMode::ALL.len() + 1] = {
        let mut v = [PcChoice::All; PcMode::ALL.len() + 1];
        let mut i = 0;
        while i < PcMode::ALL.len() {
            v[i] = PcChoice::One(PcMode::ALL[i]);
            i += 1;
        }
        v
    };
}

impl clap::ValueEnum for PcChoice {
    fn value_variants<'a>() -> &'a [Self] {
        &Self::VARIANTS
    }

    fn to_possible_value(&self) -> Option<clap::builder::PossibleValue> {
        Some(clap::builder::PossibleValue::new(match self {
            PcChoice::One(m) => m.name(),
            PcChoice::All => "all",
        }))
    }
}

/// The modes of `--pc`; absent: the preset's `experiment.pc` list.
pub fn pc_modes(arg: Option<PcChoice>, exp: &Experiment) -> Vec<PcMode> {
    match arg {
        None => exp.pc_modes.clone(),
        Some(PcChoice::All) => PcMode::ALL.to_vec(),
        Some(PcChoice::One(m)) => vec![m],
    }
}

/// A progress bar that only appears once a job has taken more than a second,
/// so quick runs print nothing but their results.
pub struct LazyProgress {
    started: Instant,
    label: String,
    bar: Option<indicatif::ProgressBar>,
}

impl LazyProgress {
    pub fn new(label: impl Into<String>) -> Self {
        Self {
            started: Instant::now(),
            label: label.into(),
            bar: None,
        }
    }

    /// Reports progress as a fraction in [0, 1].
    pub fn set(&mut self, fraction: f64) {
        if self.bar.is_none() && self.started.elapsed() > Duration::from_secs(1) {
            let bar = indicatif::ProgressBar::new(1000);
            bar.set_style(
                indicatif::ProgressStyle::with_template(
                    "{msg:>12} [{bar:40}] {percent:>3}% eta {eta}",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            bar.set_message(self.label.clone());
            self.bar = Some(bar);
        }
        if let Some(bar) = &self.bar {
            bar.set_position((fraction.clamp(0.0, 1.0) * 1000.0) as u64);
        }
    }

    pub fn finish(&mut self) {
        if let Some(bar) = self.bar.take() {
            bar.finish_and_clear();
        }
    }
}

/// One run's summary for report.json, the same for `sim` and `run`: the
/// scenario's metrics from the shared accumulator (the vehicle's also as
/// the paper's named figures at the top level), plus whatever the driver
/// adds (`timing` for real time, `link` accounting, ...).
pub fn run_summary<S: Scenario>(
    mode: PcMode,
    m: &S::Metrics,
    simulated_s: f64,
    wall_s: f64,
    timing: Option<serde_json::Value>,
    mut extra: serde_json::Map<String, serde_json::Value>,
) -> report::RunSummary {
    extra.insert(
        "metrics".into(),
        serde_json::to_value(m).unwrap_or_default(),
    );
    // Only the vehicle's metrics are the paper's figures.
    let vehicle = (m as &dyn std::any::Any)
        .downcast_ref::<teleop::Metrics>()
        .map(|m| {
            let e = &m.channel_energy_j;
            report::VehicleSummary {
                human_effort_nms: m.human_effort_nms,
                iae_command_rad_s: m.iae_command_rad_s,
                iae_command_without_pc_rad_s: m.iae_command_without_pc_rad_s,
                iae_actual_rad_s: m.iae_actual_rad_s,
                channel_energy_j: report::ChannelEnergy {
                    master_port_in_j: e.master_port_in_j,
                    slave_port_out_j: e.slave_port_out_j,
                    master_pc_dissipated_j: e.master_pc_dissipated_j,
                    slave_pc_dissipated_j: e.slave_pc_dissipated_j,
                    net_channel_j: e.net_channel_j,
                },
            }
        });
    report::RunSummary {
        pc: mode,
        vehicle,
        simulated_s,
        wall_s,
        timing,
        extra,
    }
}

/// The telemetry of one run, `<out>/<pc>/{master,slave}.csv`, when the
/// config asks for it.
pub fn write_telemetry<S: Scenario>(
    out: &report::OutputDir,
    exp: &Experiment,
    mode: PcMode,
    master: &[S::MasterRow],
    slave: &[S::SlaveRow],
) -> Result<()> {
    let dir = out.path(mode.name());
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    if exp.output.telemetry {
        results::csv::write_rows(&dir.join("master.csv"), master)?;
        results::csv::write_rows(&dir.join("slave.csv"), slave)?;
    }
    Ok(())
}

/// One run's mode and rows.
pub type ModeRows<'a, S> = (
    PcMode,
    &'a [<S as Scenario>::MasterRow],
    &'a [<S as Scenario>::SlaveRow],
);

/// Each run's figures and the comparison of all runs, `<out>/plots/`, when
/// the config asks for them (the vehicle's: the paper's figures).
pub fn write_plots<S: ScenarioPlots>(
    out: &report::OutputDir,
    exp: &Experiment,
    runs: &[ModeRows<'_, S>],
) -> Result<()> {
    if !exp.output.plots || runs.is_empty() {
        return Ok(());
    }
    let plots = out.path("plots");
    std::fs::create_dir_all(&plots).with_context(|| format!("creating {}", plots.display()))?;
    for (mode, master, slave) in runs {
        S::plot_run(&plots, mode.name(), master, slave)?;
    }
    let series: Vec<report::RunRows<'_, S::MasterRow, S::SlaveRow>> =
        runs.iter().map(|(m, a, b)| (m.name(), *a, *b)).collect();
    S::plot_comparison(&plots, &series)?;
    Ok(())
}

/// A namespace a bridge or a foreign client can name: 1..=32 of [A-Za-z0-9_-].
pub fn check_namespace(ns: &str) -> Result<()> {
    if !config::namespace_is_valid(ns) {
        bail!("--namespace {ns:?}: must be 1..=32 characters of [A-Za-z0-9_-]");
    }
    Ok(())
}

/// `--foxglove [ADDR]` of `run` and `soak`, else the config's `[monitor]
/// foxglove`: the live Foxglove server beside the run, in this process (a
/// thread reading iceoryx2, never a loop's).
pub fn viewer_beside(
    flag: Option<&str>,
    exp: &Experiment,
    namespace: &str,
) -> Result<Option<viewer::Server>> {
    let Some(a) = flag.or(exp.monitor.foxglove.as_deref()) else {
        return Ok(None);
    };
    let spec = viewer::ViewerSpec {
        namespace: namespace.to_string(),
        addr: viewer::parse_addr(a)?,
    };
    Ok(Some(viewer::Server::start(&spec)?))
}

/// Stops what [`viewer_beside`] started (after the run's own cleanup: the
/// viewer's node leaves last and removes the namespace's leftovers).
pub fn stop_viewer(server: Option<viewer::Server>) {
    if let Some(s) = server
        && let Err(e) = s.stop()
    {
        eprintln!("warning: {e}");
    }
}
