//! One side re-run through the simulator's device: each recorded step gets
//! the newest sample its lane accepted since the previous step (received
//! after that step's wake, up to and including this one's), exactly as the
//! loop hands it over, and the row the device computes is compared field by
//! field, bit for bit, with the recorded one.

use protocol::Role;
use runtime::codec::FromWire;
use serde::Serialize;
use serde::de::DeserializeOwned;
use serde_json::Value;
use teleop::{Device, Scenario, ScenarioFn};

use crate::ReplayError;
use crate::parts::Part;

/// Columns a recording adds to each row (not the device's).
const STAMPS: [&str; 2] = ["wake_ns", "step"];

/// Where a replay first disagreed with the recording.
#[derive(Debug, Clone, PartialEq)]
pub struct Divergence {
    /// Row number within the part (0-based, recording order).
    pub row: usize,
    pub step: u64,
    pub t_s: f64,
    /// Every differing field: (name, recorded, replayed).
    pub fields: Vec<(String, Value, Value)>,
}

/// What one part's replay found.
#[derive(Debug, Clone)]
pub struct PartResult {
    pub part: Part,
    pub rows: usize,
    pub divergence: Option<Divergence>,
}

/// Same value, bit for bit: floats by their bits (so -0.0 ≠ 0.0 and a NaN,
/// recorded as null, equals only a NaN), integers exactly.
pub fn same(a: &Value, b: &Value) -> bool {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) if x.is_f64() || y.is_f64() => {
            match (x.as_f64(), y.as_f64()) {
                (Some(p), Some(q)) => p.to_bits() == q.to_bits(),
                _ => false,
            }
        }
        _ => a == b,
    }
}

fn diverging_fields(recorded: &Value, replayed: &Value) -> Vec<(String, Value, Value)> {
    let Some(rep) = replayed.as_object() else {
        return vec![("row".into(), recorded.clone(), replayed.clone())];
    };
    rep.iter()
        .filter(|(k, _)| !STAMPS.contains(&k.as_str()))
        .filter_map(|(k, v)| {
            let r = recorded.get(k).cloned().unwrap_or(Value::Null);
            (!same(&r, v)).then(|| (k.clone(), r, v.clone()))
        })
        .collect()
}

fn rerun<D>(mut dev: D, part: &Part, step_s: f64) -> Result<PartResult, ReplayError>
where
    D: Device,
    D::In: FromWire,
    <D::In as FromWire>::Wire: DeserializeOwned,
    D::Row: Serialize,
{
    let mut next_rx = 0;
    let mut last_step: Option<u64> = None;
    for (k, recorded) in part.rows.iter().enumerate() {
        let (Some(step), Some(wake)) = (recorded["step"].as_u64(), recorded["wake_ns"].as_u64())
        else {
            return Err(ReplayError::Device(format!(
                "{}: row {k} has no step or wake_ns",
                part.label()
            )));
        };
        // The newest sample accepted since the previous step.
        let mut newest = None;
        while let Some(r) = part.received.get(next_rx).filter(|r| r.rx_ns <= wake) {
            if r.accepted {
                newest = Some(&r.sample);
            }
            next_rx += 1;
        }
        let input = match newest {
            Some(v) => Some(D::In::from_wire(
                &serde_json::from_value(v.clone()).map_err(|e| {
                    ReplayError::Device(format!(
                        "{}: a received sample does not decode: {e}",
                        part.label()
                    ))
                })?,
            )),
            None => None,
        };
        // As the loop counts them: the first step one period, then the
        // periods since the previous step (more after missed deadlines).
        let dt_s = match last_step {
            Some(l) => step.saturating_sub(l) as f64 * step_s,
            None => step_s,
        };
        last_step = Some(step);
        let (row, _) = dev.step(step as f64 * step_s, dt_s, input.as_ref());
        let replayed = serde_json::to_value(row).unwrap_or(Value::Null);
        let fields = diverging_fields(recorded, &replayed);
        if !fields.is_empty() {
            return Ok(PartResult {
                part: part.clone(),
                rows: k,
                divergence: Some(Divergence {
                    row: k,
                    step,
                    t_s: step as f64 * step_s,
                    fields,
                }),
            });
        }
    }
    Ok(PartResult {
        part: part.clone(),
        rows: part.rows.len(),
        divergence: None,
    })
}

/// Replays one part with a fresh device built from the recording's config,
/// as the process built it at its start.
pub fn replay_part(exp: &config::Experiment, part: &Part) -> Result<PartResult, ReplayError> {
    let pc = ptdpc::PcMode::from_name(&part.mode)
        .ok_or_else(|| ReplayError::Device(format!("unknown passivity mode {:?}", part.mode)))?;
    let sched = runtime::process::schedule_for(part.role, exp)
        .map_err(|e| ReplayError::Device(e.to_string()))?;
    let step_s = sched.step_ns() as f64 * 1e-9;
    teleop::dispatch(
        exp.scenario,
        Rerun {
            exp,
            pc,
            part,
            step_s,
        },
    )
}

/// The part re-run with the devices of the scenario the config names.
struct Rerun<'a> {
    exp: &'a config::Experiment,
    pc: ptdpc::PcMode,
    part: &'a Part,
    step_s: f64,
}

impl ScenarioFn for Rerun<'_> {
    type Output = Result<PartResult, ReplayError>;
    fn call<S: Scenario>(self) -> Self::Output {
        let dev_err = |e: plant::PlantError| ReplayError::Device(e.to_string());
        let Rerun {
            exp,
            pc,
            part,
            step_s,
        } = self;
        match part.role {
            Role::Master => rerun(S::master(exp, pc).map_err(dev_err)?, part, step_s),
            Role::Slave => rerun(S::slave(exp, pc).map_err(dev_err)?, part, step_s),
            r => Err(ReplayError::Device(format!("{r} has no device to replay"))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn equality_is_bit_for_bit() {
        assert!(same(&json!(0.1), &json!(0.1)));
        assert!(!same(&json!(0.1), &json!(0.1 + 1e-17 + 1e-16)));
        assert!(!same(&json!(-0.0), &json!(0.0)));
        assert!(same(&json!(1), &json!(1)));
        assert!(same(&Value::Null, &Value::Null));
        let f = diverging_fields(
            &json!({"a": 1.0, "b": 2.0, "step": 3, "wake_ns": 4}),
            &json!({"a": 1.0, "b": 2.5, "step": 9, "wake_ns": 9}),
        );
        assert_eq!(f, vec![("b".to_string(), json!(2.0), json!(2.5))]);
    }
}
