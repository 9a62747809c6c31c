//! One suite for every hardware implementation: `wheel_suite` and
//! `vehicle_suite` take any `WheelHardware` / `VehicleHardware` (a maker
//! for fresh devices and the device's spec) and check the traits'
//! contract (`teleop::hardware`). Run here on the simulated devices; a
//! driver runs the same functions on its own type.
#![allow(clippy::unwrap_used)] // tests may unwrap (workspace rule)

use config::Experiment;
use plant::OperatorParams;
use ptdpc::PcMode;
use teleop::hardware::{
    SimVehicle, SimWheel, VehicleHardware, VehicleReading, WheelHardware, WheelReading,
};
use teleop::{CommandIn, MasterSide, SlaveSide};

/// What the suite needs to know of a wheel.
struct WheelSpec {
    dt_s: f64,
    torque_limit_nm: f64,
}

/// What the suite needs to know of a vehicle.
struct VehicleSpec {
    dt_s: f64,
    limit_rad: f64,
    rate_limit_rad_s: f64,
    cruise_m_s: f64,
}

fn finite_wheel(r: &WheelReading) -> bool {
    r.x_rad.is_finite() && r.v_rad_s.is_finite() && r.human_torque_nm.is_none_or(f64::is_finite)
}

fn finite_vehicle(r: &VehicleReading) -> bool {
    [r.x_a_rad, r.v_a_rad_s, r.load_cell_lbf, r.speed_m_s]
        .iter()
        .all(|v| v.is_finite())
}

/// `make` gives a wheel at rest that nobody holds (no human torque).
fn wheel_suite<W: WheelHardware>(make: impl Fn() -> W, spec: &WheelSpec) {
    let dt = spec.dt_s;
    let steps = |w: &mut W, torque: f64, n: usize| {
        for k in 0..n {
            let r = w.read(k as f64 * dt, dt).unwrap();
            assert!(finite_wheel(&r), "read {r:?}");
            let applied = w.write(torque, dt);
            assert!(applied.abs() <= spec.torque_limit_nm, "applied {applied}");
        }
        w.read(n as f64 * dt, dt).unwrap().v_rad_s
    };

    // Zero torque from rest stays at rest.
    let mut w = make();
    for k in 0..1000 {
        let r = w.read(k as f64 * dt, dt).unwrap();
        assert_eq!((r.x_rad, r.v_rad_s), (0.0, 0.0), "moved at step {k}");
        assert_eq!(w.write(0.0, dt), 0.0);
    }

    // Positive motor torque resists positive motion: it turns the wheel
    // negative, a negative one positive.
    assert!(steps(&mut make(), 1.0, 100) < 0.0);
    assert!(steps(&mut make(), -1.0, 100) > 0.0);

    // Beyond the limit, the motor applies the limit.
    let mut w = make();
    w.read(0.0, dt).unwrap();
    assert_eq!(
        w.write(10.0 * spec.torque_limit_nm, dt),
        spec.torque_limit_nm
    );

    // A non-finite torque is no torque: it never reaches a read.
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut w = make();
        for k in 0..100 {
            let r = w.read(k as f64 * dt, dt).unwrap();
            assert!(finite_wheel(&r), "{bad}: read {r:?}");
            assert_eq!((r.x_rad, r.v_rad_s), (0.0, 0.0), "{bad} moved the wheel");
            assert!(w.write(bad, dt).is_finite());
        }
    }
}

/// `make` gives a vehicle centred and at rest.
fn vehicle_suite<V: VehicleHardware>(make: impl Fn() -> V, spec: &VehicleSpec) {
    let dt = spec.dt_s;
    let run = |v: &mut V, steer: f64, speed: f64, from: usize, n: usize| {
        let mut prev = v.read(from as f64 * dt).unwrap();
        for k in from + 1..=from + n {
            v.write(steer, speed);
            let r = v.read(k as f64 * dt).unwrap();
            assert!(finite_vehicle(&r), "read {r:?}");
            assert!(r.x_a_rad.abs() <= spec.limit_rad, "angle {}", r.x_a_rad);
            let tol = spec.rate_limit_rad_s * 1e-9;
            assert!(
                r.v_a_rad_s.abs() <= spec.rate_limit_rad_s + tol,
                "rate {}",
                r.v_a_rad_s
            );
            let moved = (r.x_a_rad - prev.x_a_rad) / dt;
            assert!(
                moved.abs() <= spec.rate_limit_rad_s + tol,
                "moved at {moved} rad/s"
            );
            prev = r;
        }
        prev
    };

    let first = make().read(0.0).unwrap();
    assert!(finite_vehicle(&first), "read {first:?}");

    // A setpoint beyond the mechanical limit ends at the limit, at the
    // servo's rate at most, and the speed setpoint is tracked.
    let mut v = make();
    let r = run(&mut v, 10.0 * spec.limit_rad, spec.cruise_m_s, 0, 50);
    assert!(
        spec.limit_rad - r.x_a_rad < 1e-3 * spec.limit_rad,
        "angle {}",
        r.x_a_rad
    );
    assert!(
        (r.speed_m_s - spec.cruise_m_s).abs() < 1e-3 * spec.cruise_m_s,
        "speed {}",
        r.speed_m_s
    );
    let r = run(&mut v, -10.0 * spec.limit_rad, 0.0, 50, 50);
    assert!(
        spec.limit_rad + r.x_a_rad < 1e-3 * spec.limit_rad,
        "angle {}",
        r.x_a_rad
    );
    assert!(
        r.speed_m_s.abs() < 1e-3 * spec.cruise_m_s,
        "speed {}",
        r.speed_m_s
    );

    // A non-finite steering setpoint holds the angle, a non-finite speed
    // setpoint stops: nothing non-finite comes back.
    let mut v = make();
    let held = run(&mut v, 0.5 * spec.limit_rad, spec.cruise_m_s, 0, 20);
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let r = run(&mut v, bad, bad, 20, 30);
        assert_eq!(r.x_a_rad, held.x_a_rad, "{bad} moved the steering");
        assert!(
            r.speed_m_s.abs() < 1e-3 * spec.cruise_m_s,
            "{bad}: speed {}",
            r.speed_m_s
        );
    }
}

fn hands_off() -> Experiment {
    let mut exp = Experiment::embedded("paper").unwrap();
    exp.operator = OperatorParams {
        kp: 0.0,
        ki: 0.0,
        kd: 0.0,
        ..exp.operator
    };
    exp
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
