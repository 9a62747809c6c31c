//! Typed experiment config for `rt-config/*.toml`: one TOML file describes a
//! whole experiment; every key is optional (defaults are the paper's values),
//! unknown keys are rejected, and every value is validated once, here, with
//! errors that name the file, line, column and key on one line.
//!
//! Loading runs in three passes over the text:
//! 1. a span-keeping parse ([`toml::de::DeTable`]) for syntax errors and the
//!    position of every key (`ctx`),
//! 2. a schema walk over the value tree: unknown keys, types, enum names,
//!    integer ranges, finite floats (`schema`),
//! 3. serde into the file structs, then ranges and cross-key rules and the
//!    conversion to the `ptdpc`/`plant`/`link` parameter types (`validate`).
//!
//! Overrides (`key=value`) are applied to the value tree between 1 and 2, so
//! they get exactly the same checks; their errors point at the override.

mod ctx;
mod error;
mod file;
mod scenario;
mod schema;
mod trace;
mod units;
mod validate;

use std::path::{Path, PathBuf};

pub use error::{ConfigError, Location};
pub use file::{
    Bridge, Deploy, Hardware, HardwareSource, Monitor, Output, OverrunPolicy, Realtime,
    RestartPolicy, Runtime, ShimPlacement, Tls,
};
pub use scenario::{ScenarioKind, TwoMassPdParams, WallContactParams};
pub use units::{MasterForceUnit, ObserverUnits, SlaveForceUnit, SlaveVelocityUnit};
pub use validate::namespace_is_valid;

use ctx::Ctx;
use error::{io_reason, one_line};

/// Names accepted by [`embedded_preset`] and [`Experiment::embedded`].
pub const PRESET_NAMES: [&str; 8] = [
    "paper",
    "paper-si",
    "deterministic",
    "soak",
    "rt-box",
    "two_mass_pd",
    "two_mass_pd_stiff",
    "wall_contact",
];

const PAPER: &str = include_str!("../../../rt-config/paper.toml");
const PAPER_SI: &str = include_str!("../../../rt-config/paper-si.toml");
const DETERMINISTIC: &str = include_str!("../../../rt-config/deterministic.toml");
const SOAK: &str = include_str!("../../../rt-config/soak.toml");
const RT_BOX: &str = include_str!("../../../rt-config/rt-box.toml");
const TWO_MASS_PD: &str = include_str!("../../../rt-config/two_mass_pd.toml");
const TWO_MASS_PD_STIFF: &str = include_str!("../../../rt-config/two_mass_pd_stiff.toml");
const WALL_CONTACT: &str = include_str!("../../../rt-config/wall_contact.toml");

/// The text of a preset compiled into the binary. Embedded presets use no
/// trace files (there is no config directory to resolve them against).
pub fn embedded_preset(name: &str) -> Option<&'static str> {
    match name {
        "paper" => Some(PAPER),
        "paper-si" => Some(PAPER_SI),
        "deterministic" => Some(DETERMINISTIC),
        "soak" => Some(SOAK),
        "rt-box" => Some(RT_BOX),
        "two_mass_pd" => Some(TWO_MASS_PD),
        "two_mass_pd_stiff" => Some(TWO_MASS_PD_STIFF),
        "wall_contact" => Some(WALL_CONTACT),
        _ => None,
    }
}

/// A loop period in whole nanoseconds (`1e9 / hz`, rounded): the one
/// rounding the simulator and the real-time loops share, so 1 kHz and 5 Hz
/// meet on every 200th tick. `None` when the rate gives no period ≥ 1 ns.
pub fn period_ns(hz: f64) -> Option<u64> {
    let p = (1e9 / hz).round();
    (p.is_finite() && p >= 1.0 && p < u64::MAX as f64).then_some(p as u64)
}

/// Where an experiment came from; kept so overrides can be re-applied to the
/// original text and errors still point into it.
#[derive(Clone)]
struct Provenance {
    text: String,
    base_dir: PathBuf,
    overrides: Vec<(String, String)>,
    /// The file as resolved (defaults filled, overrides applied).
    file: file::File,
}

/// Leaves out the text and the resolved file: they repeat the public fields.
impl std::fmt::Debug for Provenance {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Provenance")
            .field("base_dir", &self.base_dir)
            .field("overrides", &self.overrides)
            .finish_non_exhaustive()
    }
}

/// Provenance never makes two experiments differ: equality means "describes
/// the same run", whatever text it was written as.
impl PartialEq for Provenance {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

/// One validated experiment. Field names follow the TOML keys; see
/// `rt-config/paper.toml` for what each means.
///
/// [`Experiment::resolved_json`] and [`Experiment::with_overrides`] work from
/// the config as loaded (plus its overrides): change values through
/// `with_overrides`, not by mutating fields, to keep them in step.
#[derive(Debug, Clone, PartialEq)]
pub struct Experiment {
    /// The path as given to [`Experiment::load`], or `embedded:<name>.toml`.
    pub origin: String,
    pub name: String,
    /// Which pair of devices runs (`[scenario] kind`).
    pub scenario: ScenarioKind,
    pub duration_s: f64,
    pub seed: u64,
    /// Modes run by default, in the order listed; never empty, no repeats.
    pub pc_modes: Vec<ptdpc::PcMode>,
    pub master_hz: f64,
    pub slave_hz: f64,
    pub operator: plant::OperatorParams,
    pub reference: plant::ReferenceParams,
    pub wheel: plant::WheelParams,
    pub steering: plant::SteeringParams,
    pub road: plant::RoadParams,
    /// Feedback torque per lbf of load-cell force. Paper: 1/270.
    pub feedback_gain_nm_per_lbf: f64,
    /// Vehicle steering angle per wheel angle. Paper: 2/3.
    pub steering_ratio: f64,
    pub master_pc: ptdpc::MasterPcParams,
    pub slave_pc: ptdpc::SlavePcParams,
    pub units: ObserverUnits,
    /// Master -> slave.
    pub link_forward: link::LinkParams,
    /// Slave -> master.
    pub link_backward: link::LinkParams,
    /// `[two_mass_pd]` (validated whatever the kind; used by `two_mass_pd`).
    pub two_mass_pd: TwoMassPdParams,
    /// `[wall_contact]` (validated whatever the kind; used by `wall_contact`).
    pub wall_contact: WallContactParams,
    pub realtime: Realtime,
    pub runtime: Runtime,
    pub output: Output,
    /// `[monitor]`: the live Foxglove server `run`/`soak` start.
    pub monitor: Monitor,
    /// `[hardware]`: model or device per side, and the plants' loops.
    pub hardware: Hardware,
    pub deploy: Deploy,
    pub bridge: Bridge,
    provenance: Provenance,
}

impl Experiment {
    /// Load a config file; trace files are resolved against its directory.
    pub fn load(path: &Path) -> Result<Experiment, ConfigError> {
        let origin = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|e| ConfigError::Read {
            path: origin.clone(),
            reason: io_reason(&e),
        })?;
        let text = String::from_utf8(bytes).map_err(|e| {
            let valid = e.utf8_error().valid_up_to();
            let prefix = String::from_utf8_lossy(&e.as_bytes()[..valid]).into_owned();
            let line = prefix.matches('\n').count() + 1;
            ConfigError::Syntax {
                at: Location::File {
                    file: origin.clone(),
                    line: Some(error::to_u32(line)),
                    column: None,
                },
                message: format!("not valid UTF-8 (byte {valid})"),
            }
        })?;
        let base_dir = path.parent().unwrap_or(Path::new("")).to_path_buf();
        build(text, &origin, base_dir, Vec::new())
    }

    /// Parse config text. `origin` names it in errors; relative trace files
    /// are resolved against `base_dir`.
    pub fn parse(text: &str, origin: &str, base_dir: &Path) -> Result<Experiment, ConfigError> {
        build(text.to_string(), origin, base_dir.to_path_buf(), Vec::new())
    }

    /// The paper preset compiled into the binary (`rt-config/paper.toml`).
    pub fn embedded_default() -> Result<Experiment, ConfigError> {
        Self::embedded("paper")
    }

    /// A preset compiled into the binary, by [`PRESET_NAMES`] name.
    pub fn embedded(name: &str) -> Result<Experiment, ConfigError> {
        let text =
            embedded_preset(name).ok_or_else(|| ConfigError::UnknownPreset(one_line(name)))?;
        Self::parse(text, &format!("embedded:{name}.toml"), Path::new(""))
    }

    /// The full resolved config: every key with its default filled in,
    /// overrides applied, same names as the TOML. Keys that are absent by
    /// design (`relay_period_s`, `trace_file`, cores) are omitted when unset.
    ///
    ///
    /// `[scenario]`, `[two_mass_pd]` and `[wall_contact]` are left out while
    /// they hold their defaults (the vehicle, unset parameters) and the
    /// scenario does not use them, so the vehicle's resolved config reads
    /// exactly as it did before the scenario library; any other value is
    /// listed, so the JSON always parses back to the same experiment.
    pub fn resolved_json(&self) -> serde_json::Value {
        let f = &self.provenance.file;
        let mut v = serde_json::to_value(f).unwrap_or(serde_json::Value::Null);
        if let serde_json::Value::Object(map) = &mut v {
            if f.scenario == file::ScenarioSection::default() {
                map.remove("scenario");
            }
            if self.scenario != ScenarioKind::TwoMassPd
                && f.two_mass_pd == file::TwoMassPd::default()
            {
                map.remove("two_mass_pd");
            }
            if self.scenario != ScenarioKind::WallContact
                && f.wall_contact == file::WallContact::default()
            {
                map.remove("wall_contact");
            }
        }
        v
    }

    /// The resolved config as TOML (what a recording attaches): parsed
    /// back it gives the same experiment.
    pub fn resolved_toml(&self) -> String {
        toml::to_string(&self.provenance.file).unwrap_or_default()
    }

    /// A copy with dotted-key overrides applied (`"link.forward.delay_s"`,
    /// `"0.2"`), after any this experiment already carries. Each value is read
    /// as a TOML value, or as a string if it is not one (`delay=constant`);
    /// `none` removes an optional key (cores, `relay_period_s`, `trace_file`).
    /// A `trace_file` override is resolved against the original config's
    /// directory.
    /// The result is validated like a file; errors name the override.
    pub fn with_overrides(
        &self,
        overrides: &[(String, String)],
    ) -> Result<Experiment, ConfigError> {
        let mut all = self.provenance.overrides.clone();
        for (key, value) in overrides {
            let key = key.trim();
            schema::lookup(key, value)?;
            all.push((key.to_string(), value.clone()));
        }
        build(
            self.provenance.text.clone(),
            &self.origin,
            self.provenance.base_dir.clone(),
            all,
        )
    }

    /// Overrides applied on top of the file, in order.
    pub fn overrides(&self) -> &[(String, String)] {
        &self.provenance.overrides
    }

    pub fn master_dt_s(&self) -> f64 {
        1.0 / self.master_hz
    }

    pub fn slave_dt_s(&self) -> f64 {
        1.0 / self.slave_hz
    }
}

fn build(
    text: String,
    origin: &str,
    base_dir: PathBuf,
    overrides: Vec<(String, String)>,
) -> Result<Experiment, ConfigError> {
    let ctx = Ctx::new(origin, &text, &overrides)?;
    // The span-keeping parse accepts some values the value parser rejects
    // (integer overflow, float overflow); report those at their key.
    let mut table: toml::Table = text.parse().map_err(|e: toml::de::Error| {
        let span = e.span().unwrap_or(0..0);
        let at = ctx.at_offset(span.start);
        match ctx.key_at(&span) {
            Some(key) => ConfigError::Invalid {
                at,
                key: key.to_string(),
                reason: one_line(e.message()),
            },
            None => ConfigError::Syntax {
                at,
                message: one_line(e.message()),
            },
        }
    })?;
    for (key, value) in &overrides {
        apply_override(&mut table, key, value)?;
    }
    schema::check(&mut table, &ctx)?;
    let file: file::File = toml::Value::Table(table)
        .try_into()
        .map_err(|e: toml::de::Error| ConfigError::Invalid {
            at: ctx.locate(&[]),
            key: "config".into(),
            reason: one_line(e.message()),
        })?;
    let provenance = Provenance {
        text: String::new(),
        base_dir: base_dir.clone(),
        overrides: Vec::new(),
        file: file::File::default(),
    };
    let mut exp = validate::experiment(file, &ctx, &base_dir, provenance)?;
    drop(ctx);
    exp.provenance.text = text;
    exp.provenance.overrides = overrides;
    Ok(exp)
}

/// Read an override value as TOML (`0.2`, `true`, `["off"]`, `"x"`), or as a
/// bare string when it is not valid TOML (`constant`).
fn override_value(value: &str) -> toml::Value {
    match format!("v = {value}").parse::<toml::Table>() {
        Ok(mut t) if t.len() == 1 => t
            .remove("v")
            .unwrap_or_else(|| toml::Value::String(value.to_string())),
        _ => toml::Value::String(value.to_string()),
    }
}

fn apply_override(table: &mut toml::Table, key: &str, value: &str) -> Result<(), ConfigError> {
    let node = schema::lookup(key, value)?;
    let segments: Vec<&str> = key.split('.').collect();
    let Some((last, parents)) = segments.split_last() else {
        return Ok(());
    };
    let mut t = table;
    for (i, seg) in parents.iter().enumerate() {
        let entry = t
            .entry(seg.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        t = match entry {
            toml::Value::Table(sub) => sub,
            _ => {
                return Err(ConfigError::Invalid {
                    at: error::override_at(key, value),
                    key: parents[..=i].join("."),
                    reason: "is not a table in the file".into(),
                });
            }
        };
    }
    if matches!(node, schema::Node::Optional(_)) && value.trim() == "none" {
        t.remove(*last);
    } else {
        t.insert(last.to_string(), override_value(value));
    }
    Ok(())
}

#[cfg(test)]
mod tests;
