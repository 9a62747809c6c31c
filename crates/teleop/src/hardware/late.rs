//! A wheel read one device cycle late: what a side sees of a wheel served
//! over the device protocol by a device on the master's grid, behind its
//! phase (`telepass plant --role wheel`). The plant's cycle k senses the
//! wheel moved under the torque it applied since its previous cycle and
//! publishes that state; the master's step k+1 reads it; the torque the
//! master writes at step k+1 the plant applies from its cycle k+1. So the
//! master reads, at each step, the reading the wheel gave at the previous
//! one, and its torque acts as in process. Before its first cycle the
//! plant publishes the wheel at rest (no rim torque in it).
//!
//! `[hardware] wheel = "model_late"`: the in-process twin of a run whose
//! wheel is `telepass plant`. While the plant's every cycle lands between
//! two master steps, the two runs' master rows are the same bit for bit
//! (`tests/hil.rs`).

use super::{SimWheel, WheelHardware, WheelReading};

/// `W`, read one cycle late.
#[derive(Debug)]
pub struct OneCycleLate<W> {
    inner: W,
    /// What the next read returns: the previous read's reading.
    pending: Option<WheelReading>,
}

impl<W> OneCycleLate<W> {
    /// `at_rest`: what the device publishes before its first cycle.
    pub fn new(inner: W, at_rest: WheelReading) -> Self {
        Self {
            inner,
            pending: Some(at_rest),
        }
    }

    pub fn inner(&self) -> &W {
        &self.inner
    }
}

/// The simulated wheel (the operator's hand on it) read one cycle late,
/// at rest before its first reading as `telepass plant` publishes it.
pub fn one_cycle_late_sim_wheel(
    exp: &config::Experiment,
) -> Result<OneCycleLate<SimWheel>, plant::PlantError> {
    let wheel = SimWheel::new(exp)?;
    let at_rest = wheel.at_rest();
    Ok(OneCycleLate::new(wheel, at_rest))
}

impl<W: WheelHardware> WheelHardware for OneCycleLate<W> {
    #[inline]
    fn read(&mut self, t_s: f64, dt_s: f64) -> Option<WheelReading> {
        let now = self.inner.read(t_s, dt_s);
        core::mem::replace(&mut self.pending, now)
    }

    #[inline]
    fn write(&mut self, motor_torque_nm: f64, dt_s: f64) -> f64 {
        self.inner.write(motor_torque_nm, dt_s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Reads its call count; keeps the last torque.
    #[derive(Default)]
    struct Counting {
        reads: u32,
        torque: f64,
    }

    impl WheelHardware for Counting {
        fn read(&mut self, _t_s: f64, _dt_s: f64) -> Option<WheelReading> {
            self.reads += 1;
            Some(WheelReading {
                x_rad: f64::from(self.reads),
                v_rad_s: self.torque,
                human_torque_nm: Some(1.0),
            })
        }
        fn write(&mut self, motor_torque_nm: f64, _dt_s: f64) -> f64 {
            self.torque = motor_torque_nm;
            motor_torque_nm
        }
    }

    #[test]
    fn each_read_gives_the_previous_reading_and_writes_go_through() {
        let rest = WheelReading::default();
        let mut w = OneCycleLate::new(Counting::default(), rest);
        assert_eq!(w.read(0.0, 1e-3), Some(rest), "the device at rest first");
        assert_eq!(w.write(2.0, 1e-3), 2.0);
        assert_eq!(w.read(1e-3, 1e-3).map(|r| r.x_rad), Some(1.0));
        // The torque written before the second read moved the second
        // reading, which comes at the third.
        let third = w.read(2e-3, 1e-3).unwrap_or_default();
        assert_eq!((third.x_rad, third.v_rad_s), (2.0, 2.0));
        assert_eq!(w.inner().reads, 3);
    }
}
