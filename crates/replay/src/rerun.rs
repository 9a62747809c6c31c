//! One side re-run through the simulator's device: each recorded step gets
//! the newest sample its lane accepted since the previous step (received
//! after that step's wake, up to and including this one's), exactly as the
//! loop hands it over ([`crate::lane`] finds it), and the row the device
//! computes is compared field by field, bit for bit, with the recorded one.

use protocol::Role;
use runtime::codec::FromWire;
use serde::Serialize;
use serde::de::DeserializeOwned;
use serde_json::Value;
use teleop::{Device, MasterSide, Scenario, SlaveSide};

use crate::recorded::{Feed, recorded, vehicle_reading, wheel_reading};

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

/// One part's device, stepped row by row as the rows arrive.
pub trait Step {
    /// Runs recorded row `k` (loop step `step`) with `input`, the newest
    /// sample the lane accepted since the previous row; how the computed
    /// row differs from `recorded`, if it does.
    fn step(
        &mut self,
        k: usize,
        step: u64,
        recorded: &Value,
        input: Option<&Value>,
    ) -> Result<Option<Divergence>, ReplayError>;
}

struct DeviceRun<D> {
    dev: D,
    label: String,
    step_s: f64,
    last_step: Option<u64>,
}

impl<D> DeviceRun<D> {
    fn new(dev: D, part: &Part, step_s: f64) -> Self {
        Self {
            dev,
            label: part.label(),
            step_s,
            last_step: None,
        }
    }
}

fn dev_err(e: plant::PlantError) -> ReplayError {
    ReplayError::Device(e.to_string())
}

impl<D> Step for DeviceRun<D>
where
    D: Device,
    D::In: FromWire,
    <D::In as FromWire>::Wire: DeserializeOwned,
    D::Row: Serialize,
{
    fn step(
        &mut self,
        k: usize,
        step: u64,
        recorded: &Value,
        input: Option<&Value>,
    ) -> Result<Option<Divergence>, ReplayError> {
        let input = match input {
            Some(v) => Some(D::In::from_wire(
                &serde_json::from_value(v.clone()).map_err(|e| {
                    ReplayError::Device(format!(
                        "{}: a received sample does not decode: {e}",
                        self.label
                    ))
                })?,
            )),
            None => None,
        };
        // As the loop counts them: the first step one period, then the
        // periods since the previous step (more after missed deadlines).
        let dt_s = match self.last_step {
            Some(l) => step.saturating_sub(l) as f64 * self.step_s,
            None => self.step_s,
        };
        self.last_step = Some(step);
        let t_s = step as f64 * self.step_s;
        let (row, _) = self.dev.step(t_s, dt_s, input.as_ref());
        let replayed = serde_json::to_value(row).unwrap_or(Value::Null);
        let fields = diverging_fields(recorded, &replayed);
        Ok((!fields.is_empty()).then_some(Divergence {
            row: k,
            step,
            t_s,
            fields,
        }))
    }
}

/// A fresh device for `part`, built from the recording's config as the
/// process built it at its start.
pub fn runner(exp: &config::Experiment, part: &Part) -> Result<Box<dyn Step>, ReplayError> {
    let sched = runtime::process::schedule_for(part.role, exp)
        .map_err(|e| ReplayError::Device(e.to_string()))?;
    let step_s = sched.step_ns() as f64 * 1e-9;
    let (hardware, kind) = match part.role {
        Role::Master => (exp.hardware.wheel, "wheel"),
        Role::Slave => (exp.hardware.vehicle, "vehicle"),
        _ => (config::HardwareSource::Model, ""),
    };
    match (part.role, hardware) {
        // Its sensors were another process's samples: the readings its
        // rows hold stand in for them (`crate::recorded`).
        (_, config::HardwareSource::Device) if exp.scenario != config::ScenarioKind::Vehicle => {
            Err(ReplayError::Device(format!(
                "{}: its {kind} was a device process, which only the vehicle scenario has",
                part.label()
            )))
        }
        (_, config::HardwareSource::Device) => device_side(exp, part, step_s),
        (Role::Master, config::HardwareSource::ModelLate) => {
            let wheel = teleop::hardware::one_cycle_late_sim_wheel(exp).map_err(dev_err)?;
            let dev = MasterSide::with_hardware(wheel, exp, part.mode).map_err(dev_err)?;
            Ok(Box::new(DeviceRun::new(dev, part, step_s)))
        }
        _ => teleop::with_scenario!(exp.scenario, S => build::<S>(exp, part, step_s)),
    }
}

/// A side that drove a device process, its hardware fed the readings of
/// the rows being re-run.
struct FromRows<D, R> {
    run: DeviceRun<D>,
    feed: Feed<R>,
    reading: fn(&Value, &str) -> Result<Option<R>, ReplayError>,
}

impl<D, R: Copy> Step for FromRows<D, R>
where
    DeviceRun<D>: Step,
{
    fn step(
        &mut self,
        k: usize,
        step: u64,
        recorded: &Value,
        input: Option<&Value>,
    ) -> Result<Option<Divergence>, ReplayError> {
        self.feed.set((self.reading)(recorded, &self.run.label)?);
        self.run.step(k, step, recorded, input)
    }
}

fn device_side(
    exp: &config::Experiment,
    part: &Part,
    step_s: f64,
) -> Result<Box<dyn Step>, ReplayError> {
    let pc = part.mode;
    match part.role {
        Role::Master => {
            let (hw, feed) = recorded(exp.wheel.motor_torque_limit_nm);
            let dev = MasterSide::with_hardware(hw, exp, pc).map_err(dev_err)?;
            Ok(Box::new(FromRows {
                run: DeviceRun::new(dev, part, step_s),
                feed,
                reading: wheel_reading,
            }))
        }
        Role::Slave => {
            let (hw, feed) = recorded(0.0);
            let dev = SlaveSide::with_hardware(hw, exp, pc).map_err(dev_err)?;
            Ok(Box::new(FromRows {
                run: DeviceRun::new(dev, part, step_s),
                feed,
                reading: vehicle_reading,
            }))
        }
        r => Err(ReplayError::Device(format!("{r} has no device to replay"))),
    }
}

/// The part's device of scenario `S`, the config's.
fn build<S: Scenario>(
    exp: &config::Experiment,
    part: &Part,
    step_s: f64,
) -> Result<Box<dyn Step>, ReplayError> {
    fn boxed<D>(dev: D, part: &Part, step_s: f64) -> Box<dyn Step>
    where
        D: Device + 'static,
        D::In: FromWire,
        <D::In as FromWire>::Wire: DeserializeOwned,
        D::Row: Serialize,
    {
        Box::new(DeviceRun::new(dev, part, step_s))
    }
    let pc = part.mode;
    match part.role {
        Role::Master => Ok(boxed(S::master(exp, pc).map_err(dev_err)?, part, step_s)),
        Role::Slave => Ok(boxed(S::slave(exp, pc).map_err(dev_err)?, part, step_s)),
        r => Err(ReplayError::Device(format!("{r} has no device to replay"))),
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
