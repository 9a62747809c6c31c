//! The report model: one [`RunSummary`] per run, gathered in a [`Report`]
//! and written as `report.json`. Key names are a user-facing interface.

use std::path::Path;

use ptdpc::PcMode;
use serde::{Deserialize, Deserializer, Serialize};
use serde_json::{Map, Value};

use crate::ReportError;

/// Energy through the communication channel over a run (J).
#[derive(Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq)]
pub struct ChannelEnergy {
    #[serde(deserialize_with = "f64_or_nan")]
    pub master_port_in_j: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub slave_port_out_j: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub master_pc_dissipated_j: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub slave_pc_dissipated_j: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub net_channel_j: f64,
}

/// The metrics of one run (one passivity-control mode).
///
/// The vehicle's figures (the paper's) sit at the top level of the run's
/// object, as they always have; the other scenarios have none of them and
/// report theirs under `"metrics"` (in `extra`).
#[derive(Serialize, Deserialize, Clone, Debug)]
pub struct RunSummary {
    pub pc: PcMode,
    #[serde(flatten, default, skip_serializing_if = "Option::is_none")]
    pub vehicle: Option<VehicleSummary>,
    #[serde(deserialize_with = "f64_or_nan")]
    pub simulated_s: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub wall_s: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub timing: Option<Value>,
    #[serde(flatten)]
    pub extra: Map<String, Value>,
}

/// The vehicle scenario's headline metrics, named as in the paper.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
pub struct VehicleSummary {
    /// Integrated absolute human torque (N m s); paper: 3.45 off, 2.96 on.
    #[serde(deserialize_with = "f64_or_nan")]
    pub human_effort_nms: f64,
    /// Integrated |x_sc - x_d| (rad s); paper: 0.04975 off, 0.0417 on.
    #[serde(deserialize_with = "f64_or_nan")]
    pub iae_command_rad_s: f64,
    /// Integrated |x_sc_without_pc - x_d| (rad s); paper: 0.04655 on.
    #[serde(deserialize_with = "f64_or_nan")]
    pub iae_command_without_pc_rad_s: f64,
    /// Integrated |x_a - x_d| (rad s).
    #[serde(deserialize_with = "f64_or_nan")]
    pub iae_actual_rad_s: f64,
    pub channel_energy_j: ChannelEnergy,
}

/// The whole `report.json`.
#[derive(Serialize, Deserialize, Clone, Debug, Default)]
pub struct Report {
    /// The effective configuration the runs used.
    pub config: Value,
    pub runs: Vec<RunSummary>,
    /// Whatever the driver adds at top level: "realtime", "faults", "timing".
    #[serde(flatten)]
    pub extra: Map<String, Value>,
}

/// JSON has no NaN: `serde_json` writes a non-finite float as `null`, so
/// reading accepts `null` back as NaN (a metric that could not be computed).
fn f64_or_nan<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// Write `report` pretty-printed, with a trailing newline.
pub fn write_report_json(path: impl AsRef<Path>, report: &Report) -> Result<(), ReportError> {
    let path = path.as_ref();
    let mut text = serde_json::to_string_pretty(report).map_err(|source| ReportError::Json {
        path: path.to_path_buf(),
        source,
    })?;
    text.push('\n');
    std::fs::write(path, text).map_err(|e| ReportError::io(path, e))
}

pub fn read_report_json(path: impl AsRef<Path>) -> Result<Report, ReportError> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|e| ReportError::io(path, e))?;
    serde_json::from_str(&text).map_err(|source| ReportError::Json {
        path: path.to_path_buf(),
        source,
    })
}

#[cfg(test)]
pub(crate) fn sample_run(pc: &str, effort: f64, iae: f64) -> RunSummary {
    RunSummary {
        pc: PcMode::from_name(pc).expect("a mode name"),
        vehicle: Some(VehicleSummary {
            human_effort_nms: effort,
            iae_command_rad_s: iae,
            iae_command_without_pc_rad_s: iae * 1.1,
            iae_actual_rad_s: iae * 2.0,
            channel_energy_j: ChannelEnergy {
                master_port_in_j: 1.5,
                slave_port_out_j: 1.25,
                master_pc_dissipated_j: 0.125,
                slave_pc_dissipated_j: 0.0625,
                net_channel_j: 0.0625,
            },
        }),
        simulated_s: 60.0,
        wall_s: 0.5,
        timing: None,
        extra: Map::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::TempDir;

    fn keys(v: &Value) -> Vec<&str> {
        let mut k: Vec<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
        k.sort_unstable();
        k
    }

    #[test]
    fn report_json_has_the_exact_keys() {
        let dir = TempDir::new("json");
        let path = dir.path().join("report.json");
        let mut extra = Map::new();
        extra.insert("realtime".into(), serde_json::json!({"overruns": 0}));
        let report = Report {
            config: serde_json::json!({"seed": 7}),
            runs: vec![sample_run("off", 3.5, 0.05), sample_run("ptdpc", 3.0, 0.04)],
            extra,
        };
        write_report_json(&path, &report).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.contains("\n  \"runs\""), "not pretty: {text}");
        let v: Value = serde_json::from_str(&text).unwrap();
        assert_eq!(keys(&v), ["config", "realtime", "runs"]);
        let runs = v["runs"].as_array().unwrap();
        assert_eq!(runs.len(), 2);
        assert_eq!(runs[1]["pc"], "ptdpc");
        assert_eq!(
            keys(&runs[0]),
            [
                "channel_energy_j",
                "human_effort_nms",
                "iae_actual_rad_s",
                "iae_command_rad_s",
                "iae_command_without_pc_rad_s",
                "pc",
                "simulated_s",
                "wall_s",
            ]
        );
        assert_eq!(
            keys(&runs[0]["channel_energy_j"]),
            [
                "master_pc_dissipated_j",
                "master_port_in_j",
                "net_channel_j",
                "slave_pc_dissipated_j",
                "slave_port_out_j",
            ]
        );
        assert_eq!(runs[0]["human_effort_nms"], 3.5);
    }

    #[test]
    fn timing_and_extra_round_trip_and_nan_reads_back() {
        let dir = TempDir::new("json-rt");
        let path = dir.path().join("report.json");
        let mut run = sample_run("tdpa", 3.1, f64::NAN);
        run.timing = Some(serde_json::json!({"p99_us": 12}));
        run.extra.insert("faults".into(), Value::from(2));
        let report = Report {
            config: Value::Null,
            runs: vec![run],
            extra: Map::new(),
        };
        write_report_json(&path, &report).unwrap();
        let v: Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        assert_eq!(v["runs"][0]["timing"]["p99_us"], 12);
        assert_eq!(v["runs"][0]["faults"], 2);
        assert!(v["runs"][0]["iae_command_rad_s"].is_null());

        let back = read_report_json(&path).unwrap();
        let r = &back.runs[0];
        let v = r.vehicle.unwrap();
        assert!(v.iae_command_rad_s.is_nan());
        assert_eq!(v.human_effort_nms, 3.1);
        assert_eq!(r.extra.get("faults"), Some(&Value::from(2)));
        assert_eq!(
            v.channel_energy_j,
            report.runs[0].vehicle.unwrap().channel_energy_j
        );
        // The vehicle's keys are its own, not swallowed by `extra`.
        assert!(!r.extra.contains_key("human_effort_nms"));
        // `timing` is a named field, not swallowed by `extra`.
        assert!(r.timing.is_some() && !r.extra.contains_key("timing"));
    }
}
