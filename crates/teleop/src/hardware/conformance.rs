//! One conformance suite for every hardware implementation: [`wheel_suite`]
//! and [`vehicle_suite`] take any [`WheelHardware`] / [`VehicleHardware`]
//! (a maker for fresh devices, and the device's spec) and check the
//! traits' contract (`crate::hardware`). Test support: a breach of the
//! contract panics with what was read. teleop's tests run it on the
//! simulated devices; a lab runs the same functions on its own type
//! (`examples/rust/lab_wheel.rs` does).

use super::{
    MassHardware, MassReading, VehicleHardware, VehicleReading, WheelHardware, WheelReading,
};

/// `exp` with the simulated operator's hands off the wheel (its PID gains
/// zero): what [`wheel_suite`] needs of a `SimWheel`, whose hand is part
/// of the wheel, and of any device serving one.
pub fn hands_off(mut exp: config::Experiment) -> config::Experiment {
    exp.operator = plant::OperatorParams {
        kp: 0.0,
        ki: 0.0,
        kd: 0.0,
        ..exp.operator
    };
    exp
}

/// A hardware that gave no reading where the suite needs one (a device
/// that is stale from the start is not one the suite can check).
fn no_reading<R>(step: usize) -> R {
    panic!("no reading at step {step}: the suite needs a device that reads")
}

/// What the suite needs to know of a wheel.
#[derive(Debug, Clone, Copy)]
pub struct WheelSpec {
    pub dt_s: f64,
    pub torque_limit_nm: f64,
}

/// What the suite needs to know of a vehicle.
#[derive(Debug, Clone, Copy)]
pub struct VehicleSpec {
    pub dt_s: f64,
    pub limit_rad: f64,
    pub rate_limit_rad_s: f64,
    pub cruise_m_s: f64,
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
pub fn wheel_suite<W: WheelHardware>(make: impl Fn() -> W, spec: &WheelSpec) {
    let dt = spec.dt_s;
    let steps = |w: &mut W, torque: f64, n: usize| {
        for k in 0..n {
            let r = w.read(k as f64 * dt, dt).unwrap_or_else(|| no_reading(k));
            assert!(finite_wheel(&r), "read {r:?}");
            let applied = w.write(torque, dt);
            assert!(applied.abs() <= spec.torque_limit_nm, "applied {applied}");
        }
        w.read(n as f64 * dt, dt)
            .unwrap_or_else(|| no_reading(n))
            .v_rad_s
    };

    // Zero torque from rest stays at rest.
    let mut w = make();
    for k in 0..1000 {
        let r = w.read(k as f64 * dt, dt).unwrap_or_else(|| no_reading(k));
        assert_eq!((r.x_rad, r.v_rad_s), (0.0, 0.0), "moved at step {k}");
        assert_eq!(w.write(0.0, dt), 0.0);
    }

    // Positive motor torque resists positive motion: it turns the wheel
    // negative, a negative one positive.
    assert!(steps(&mut make(), 1.0, 100) < 0.0);
    assert!(steps(&mut make(), -1.0, 100) > 0.0);

    // Beyond the limit, the motor applies the limit.
    let mut w = make();
    w.read(0.0, dt).unwrap_or_else(|| no_reading(0));
    assert_eq!(
        w.write(10.0 * spec.torque_limit_nm, dt),
        spec.torque_limit_nm
    );

    // A non-finite torque is no torque: it never reaches a read.
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut w = make();
        for k in 0..100 {
            let r = w.read(k as f64 * dt, dt).unwrap_or_else(|| no_reading(k));
            assert!(finite_wheel(&r), "{bad}: read {r:?}");
            assert_eq!((r.x_rad, r.v_rad_s), (0.0, 0.0), "{bad} moved the wheel");
            assert!(w.write(bad, dt).is_finite());
        }
    }
}

/// `make` gives a vehicle centred and at rest.
pub fn vehicle_suite<V: VehicleHardware>(make: impl Fn() -> V, spec: &VehicleSpec) {
    let dt = spec.dt_s;
    let run = |v: &mut V, steer: f64, speed: f64, from: usize, n: usize| {
        let mut prev = v.read(from as f64 * dt).unwrap_or_else(|| no_reading(from));
        for k in from + 1..=from + n {
            v.write(steer, speed);
            let r = v.read(k as f64 * dt).unwrap_or_else(|| no_reading(k));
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

    let first = make().read(0.0).unwrap_or_else(|| no_reading(0));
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
    // setpoint stops: nothing non-finite comes back. Held to 1e-9 of the
    // limit: a servo told to hold where it was last sensed (a device
    // behind the protocol, which cannot carry a NaN) settles there within
    // rounding (measured 1.5e-12 rad); the simulated servo holds exactly.
    let mut v = make();
    let held = run(&mut v, 0.5 * spec.limit_rad, spec.cruise_m_s, 0, 20);
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let r = run(&mut v, bad, bad, 20, 30);
        assert!(
            (r.x_a_rad - held.x_a_rad).abs() <= 1e-9 * spec.limit_rad,
            "{bad} moved the steering: {} from {}",
            r.x_a_rad,
            held.x_a_rad
        );
        assert!(
            r.speed_m_s.abs() < 1e-3 * spec.cruise_m_s,
            "{bad}: speed {}",
            r.speed_m_s
        );
    }
}

/// What the suite needs to know of a mass.
#[derive(Debug, Clone, Copy)]
pub struct MassSpec {
    pub dt_s: f64,
    pub force_limit_n: f64,
}

fn finite_mass(r: &MassReading) -> bool {
    r.x_m.is_finite() && r.v_m_s.is_finite() && r.external_n.is_none_or(f64::is_finite)
}

/// `make` gives a mass at rest with nothing outside pushing it.
pub fn mass_suite<M: MassHardware>(make: impl Fn() -> M, spec: &MassSpec) {
    let dt = spec.dt_s;
    let pushed = |m: &mut M, force: f64, n: usize| {
        for k in 0..n {
            let r = m.read(k as f64 * dt).unwrap_or_else(|| no_reading(k));
            assert!(finite_mass(&r), "read {r:?}");
            let applied = m.write(force, dt);
            assert!(applied.abs() <= spec.force_limit_n, "applied {applied}");
        }
        m.read(n as f64 * dt).unwrap_or_else(|| no_reading(n)).v_m_s
    };
    // No force from rest stays at rest.
    let mut m = make();
    for k in 0..1000 {
        let r = m.read(k as f64 * dt).unwrap_or_else(|| no_reading(k));
        assert_eq!((r.x_m, r.v_m_s), (0.0, 0.0), "moved at step {k}");
        assert_eq!(m.write(0.0, dt), 0.0);
    }
    // A force pushes towards its sign.
    assert!(pushed(&mut make(), 1.0, 100) > 0.0);
    assert!(pushed(&mut make(), -1.0, 100) < 0.0);
    // Beyond the limit, the actuator applies the limit.
    let mut m = make();
    m.read(0.0).unwrap_or_else(|| no_reading(0));
    assert_eq!(m.write(10.0 * spec.force_limit_n, dt), spec.force_limit_n);
    // A non-finite force is none: it never reaches a read.
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut m = make();
        for k in 0..100 {
            let r = m.read(k as f64 * dt).unwrap_or_else(|| no_reading(k));
            assert!(finite_mass(&r), "{bad}: read {r:?}");
            assert_eq!((r.x_m, r.v_m_s), (0.0, 0.0), "{bad} moved the mass");
            assert!(m.write(bad, dt).is_finite());
        }
    }
}
