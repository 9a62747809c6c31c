//! The simulated hardware: the plant models behind the hardware traits.
//!
//! The operator is inside [`SimWheel`]: the simulated hand is on the
//! simulated rim, as a real one is, and its torque is what a rim sensor
//! would report. Each method is the old side code moved verbatim, so every
//! floating-point operation runs in the same order on the same values.

use super::{VehicleHardware, VehicleReading, WheelHardware, WheelReading};
use config::Experiment;
use plant::{LoadCell, Operator, PlantError, Reference, Steering, Wheel};

/// The haptic wheel with the operator model's hand on it.
#[derive(Debug, Clone)]
pub struct SimWheel {
    /// What the simulated human aims at (the side holds its own copy for
    /// the rows: the task, whoever performs it).
    reference: Reference,
    operator: Operator,
    wheel: Wheel,
    /// The hand's torque from the last read, applied over the period.
    f_h_nm: f64,
}

impl SimWheel {
    pub fn new(exp: &Experiment) -> Result<Self, PlantError> {
        Ok(Self {
            reference: Reference::new(exp.reference.clone())?,
            operator: Operator::new(exp.operator)?,
            wheel: Wheel::new(exp.wheel)?,
            f_h_nm: 0.0,
        })
    }

    /// The wheel model (state, parameters).
    pub fn wheel(&self) -> &Wheel {
        &self.wheel
    }

    /// The wheel as it stands, without moving it or the hand: what a
    /// device publishes before its first cycle (no rim torque sensed yet).
    pub fn at_rest(&self) -> WheelReading {
        let s = self.wheel.state();
        WheelReading {
            x_rad: s.x_rad,
            v_rad_s: s.v_rad_s,
            human_torque_nm: None,
        }
    }
}

impl WheelHardware for SimWheel {
    #[inline(always)]
    fn read(&mut self, t_s: f64, dt_s: f64) -> Option<WheelReading> {
        let (x_hd, x_hd_rate) = self.reference.at_and_rate(t_s);
        let state = self.wheel.state();
        self.f_h_nm = self
            .operator
            .step(x_hd, x_hd_rate, state.x_rad, state.v_rad_s, dt_s);
        Some(WheelReading {
            x_rad: state.x_rad,
            v_rad_s: state.v_rad_s,
            human_torque_nm: Some(self.f_h_nm),
        })
    }

    #[inline(always)]
    fn write(&mut self, motor_torque_nm: f64, dt_s: f64) -> f64 {
        self.wheel.step(self.f_h_nm, motor_torque_nm, dt_s).1
    }
}

/// The vehicle: steering servo, forward speed, road and load cell.
#[derive(Debug, Clone)]
pub struct SimVehicle {
    steering: Steering,
    load_cell: LoadCell,
    steering_rad: f64,
    speed_m_s: f64,
    last_t_s: Option<f64>,
}

impl SimVehicle {
    /// Centred, stopped, commanded to the cruise speed (as the side starts).
    pub fn new(exp: &Experiment) -> Result<Self, PlantError> {
        Ok(Self {
            steering: Steering::new(exp.steering)?,
            load_cell: LoadCell::new(exp.road, exp.seed)?,
            steering_rad: 0.0,
            speed_m_s: exp.steering.speed_m_s,
            last_t_s: None,
        })
    }

    /// The steering model (state, parameters).
    pub fn steering(&self) -> &Steering {
        &self.steering
    }
}

impl VehicleHardware for SimVehicle {
    /// The vehicle is continuous: it moves from the previous read to this
    /// one under the setpoints held since (zero-order hold).
    #[inline]
    fn read(&mut self, t_s: f64) -> Option<VehicleReading> {
        let elapsed = self.last_t_s.map_or(0.0, |last| (t_s - last).max(0.0));
        self.last_t_s = Some(t_s);
        let state = self
            .steering
            .advance(self.steering_rad, self.speed_m_s, elapsed);
        Some(VehicleReading {
            x_a_rad: state.x_a_rad,
            v_a_rad_s: state.v_a_rad_s,
            load_cell_lbf: self.load_cell.read(&state),
            speed_m_s: state.speed_m_s,
        })
    }

    #[inline]
    fn write(&mut self, steering_rad: f64, speed_m_s: f64) {
        self.steering_rad = steering_rad;
        self.speed_m_s = speed_m_s;
    }
}
