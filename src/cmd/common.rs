//! Argument pieces shared by the commands.

use anyhow::{Context, Result, bail};
use config::Experiment;
use ptdpc::PcMode;
use std::path::Path;
use std::time::{Duration, Instant};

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

/// `--pc off|ptdpc|tdpa|all`; absent: the preset's `experiment.pc` list.
pub fn pc_modes(arg: Option<&str>, exp: &Experiment) -> Result<Vec<PcMode>> {
    match arg {
        None => Ok(exp.pc_modes.clone()),
        Some("all") => Ok(PcMode::ALL.to_vec()),
        Some(name) => match PcMode::from_name(name) {
            Some(m) => Ok(vec![m]),
            None => bail!("--pc {name:?}: expected off, ptdpc, tdpa or all"),
        },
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
