//! The conformance suite (`teleop::hardware::conformance`) on the
//! simulated devices, and the sides' half of the contract: what they
//! write, and their safe state when the hardware gives no reading.
#![allow(clippy::unwrap_used)] // tests may unwrap (workspace rule)

use config::Experiment;
use ptdpc::PcMode;
use teleop::hardware::conformance::{
    MassSpec, VehicleSpec, WheelSpec, mass_suite, vehicle_suite, wheel_suite,
};
use teleop::hardware::{
    SimVehicle, SimWheel, VehicleHardware, VehicleReading, WheelHardware, WheelReading,
};
use teleop::{CommandIn, MasterSide, SlaveSide};

fn hands_off() -> Experiment {
    teleop::hardware::conformance::hands_off(Experiment::embedded("paper").unwrap())
}

#[test]
fn sim_wheel_conforms() {
    let exp = hands_off();
    let spec = WheelSpec {
        dt_s: exp.master_dt_s(),
        torque_limit_nm: exp.wheel.motor_torque_limit_nm,
    };
    wheel_suite(|| SimWheel::new(&exp).unwrap(), &spec);
}

#[test]
fn sim_vehicle_conforms() {
    let exp = Experiment::embedded("paper").unwrap();
    let spec = VehicleSpec {
        dt_s: exp.slave_dt_s(),
        limit_rad: exp.steering.limit_rad,
        rate_limit_rad_s: exp.steering.rate_limit_rad_s,
        cruise_m_s: exp.steering.speed_m_s,
    };
    vehicle_suite(|| SimVehicle::new(&exp).unwrap(), &spec);
}

#[test]
fn sim_mass_conforms() {
    let exp = Experiment::embedded("two_mass_pd").unwrap();
    let p = exp.two_mass_pd;
    let spec = MassSpec {
        dt_s: exp.master_dt_s(),
        force_limit_n: p.force_limit_n,
    };
    mass_suite(|| teleop::hardware::SimMass::new(&p, 0.0, 0.0), &spec);
}

/// The simulated human reports its torque, as a rim sensor would.
#[test]
fn sim_wheel_reports_the_operators_torque() {
    let exp = Experiment::embedded("paper").unwrap();
    let mut w = SimWheel::new(&exp).unwrap();
    let dt = exp.master_dt_s();
    let torques: Vec<f64> = (0..500)
        .map(|k| {
            let r = w.read(k as f64 * dt, dt).unwrap();
            w.write(0.0, dt);
            r.human_torque_nm.unwrap()
        })
        .collect();
    assert!(torques.iter().any(|t| *t != 0.0));
}

/// Records what a side writes (the side's half of the contract), and
/// gives no reading on the reads numbered in `dead` (from 1), as a device
/// that stopped would.
struct Recording<H> {
    inner: H,
    writes: Vec<(f64, f64)>,
    reads: usize,
    dead: std::ops::Range<usize>,
}

impl<H> Recording<H> {
    fn new(inner: H) -> Self {
        Self {
            inner,
            writes: Vec::new(),
            reads: 0,
            dead: 0..0,
        }
    }
}

impl<W: WheelHardware> WheelHardware for Recording<W> {
    fn read(&mut self, t_s: f64, dt_s: f64) -> Option<WheelReading> {
        let r = self.inner.read(t_s, dt_s);
        self.reads += 1;
        r.filter(|_| !self.dead.contains(&self.reads))
    }
    fn write(&mut self, motor_torque_nm: f64, dt_s: f64) -> f64 {
        self.writes.push((motor_torque_nm, dt_s));
        self.inner.write(motor_torque_nm, dt_s)
    }
}

impl<V: VehicleHardware> VehicleHardware for Recording<V> {
    fn read(&mut self, t_s: f64) -> Option<VehicleReading> {
        let r = self.inner.read(t_s);
        self.reads += 1;
        r.filter(|_| !self.dead.contains(&self.reads))
    }
    fn write(&mut self, steering_rad: f64, speed_m_s: f64) {
        self.writes.push((steering_rad, speed_m_s));
        self.inner.write(steering_rad, speed_m_s);
    }
}

/// The slave writes a steering setpoint within the limit whatever the
/// master commands, and stops the vehicle while the commands are stale.
#[test]
fn slave_writes_validated_setpoints() {
    let exp = Experiment::embedded("paper").unwrap();
    let hw = Recording::new(SimVehicle::new(&exp).unwrap());
    let mut side = SlaveSide::with_hardware(hw, &exp, PcMode::Ptdpc).unwrap();
    let dt = exp.slave_dt_s();
    let far = CommandIn {
        x_m_rad: 100.0,
        v_m_rad_s: 1.0,
        ..CommandIn::default()
    };
    for k in 0..100 {
        side.step(k as f64 * dt, dt, (k < 50).then_some(&far));
    }
    let writes = &side.hardware().writes;
    assert_eq!(writes.len(), 100);
    let limit = exp.steering.limit_rad;
    assert!(
        writes
            .iter()
            .all(|(s, v)| s.abs() <= limit && v.is_finite())
    );
    assert_eq!(writes[49], (limit, exp.steering.speed_m_s));
    assert_eq!(writes[99], (limit, 0.0), "stale: hold the steering, stop");
}

/// The master writes finite torques, one per step, for the step's period.
#[test]
fn master_writes_one_finite_torque_per_step() {
    let exp = Experiment::embedded("paper").unwrap();
    let hw = Recording::new(SimWheel::new(&exp).unwrap());
    let mut side = MasterSide::with_hardware(hw, &exp, PcMode::Ptdpc).unwrap();
    let dt = exp.master_dt_s();
    let fb = teleop::FeedbackIn {
        f_s_lbf: 200.0,
        ..teleop::FeedbackIn::default()
    };
    for k in 0..1000 {
        side.step(k as f64 * dt, dt, Some(&fb));
    }
    let writes = &side.hardware().writes;
    assert_eq!(writes.len(), 1000);
    assert!(writes.iter().all(|(t, d)| t.is_finite() && *d == dt));
    assert!(writes.iter().any(|(t, _)| *t != 0.0));
}

/// A wheel that gives no reading: no torque for as long, the row says so
/// (bit 1), the command holds the last angle at rest and flags the safe
/// state; the first reading after ends it.
#[test]
fn master_without_a_wheel_reading_applies_no_torque_and_holds() {
    let exp = Experiment::embedded("paper").unwrap();
    let mut hw = Recording::new(SimWheel::new(&exp).unwrap());
    hw.dead = 501..701;
    let mut side = MasterSide::with_hardware(hw, &exp, PcMode::Ptdpc).unwrap();
    let dt = exp.master_dt_s();
    let fb = teleop::FeedbackIn {
        f_s_lbf: 200.0,
        ..teleop::FeedbackIn::default()
    };
    let steps: Vec<_> = (0..1000)
        .map(|k| side.step(k as f64 * dt, dt, Some(&fb)))
        .collect();
    let (last_live, _) = steps[499];
    for (k, (row, out)) in steps.iter().enumerate().take(700).skip(500) {
        assert_eq!(row.watchdog, teleop::hardware::DEVICE_STALE, "step {k}");
        assert_eq!(side.hardware().writes[k].0, 0.0, "torque at step {k}");
        assert_eq!((out.x_m_rad, out.v_m_rad_s), (last_live.x_m_rad, 0.0));
        assert!(out.watchdog, "the command flags the safe state");
    }
    let (after, out) = steps[700];
    assert_eq!(after.watchdog, 0);
    assert!(!out.watchdog);
    assert!(side.hardware().writes[700].0 != 0.0, "feedback again");
}

/// A vehicle that gives no reading: hold the steering, stop, report no
/// force and flag the safe state.
#[test]
fn slave_without_a_vehicle_reading_holds_and_stops() {
    let exp = Experiment::embedded("paper").unwrap();
    let mut hw = Recording::new(SimVehicle::new(&exp).unwrap());
    hw.dead = 21..31;
    let mut side = SlaveSide::with_hardware(hw, &exp, PcMode::Ptdpc).unwrap();
    let dt = exp.slave_dt_s();
    let cmd = |k: usize| CommandIn {
        x_m_rad: 0.01 * k as f64,
        v_m_rad_s: 0.01,
        ..CommandIn::default()
    };
    let steps: Vec<_> = (0..40)
        .map(|k| side.step(k as f64 * dt, dt, Some(&cmd(k))))
        .collect();
    let writes = &side.hardware().writes;
    let held = writes[19].0;
    for (k, (row, out)) in steps.iter().enumerate().take(30).skip(20) {
        assert_eq!(row.watchdog, teleop::hardware::DEVICE_STALE, "step {k}");
        assert_eq!(writes[k], (held, 0.0), "step {k}: hold, stop");
        assert_eq!(out.f_s_lbf, 0.0);
        assert!(out.watchdog);
    }
    assert_eq!(steps[30].0.watchdog, 0);
    assert_eq!(writes[30].1, exp.steering.speed_m_s);
}
