//! The device link through the one conformance suite
//! (`teleop::hardware::conformance`), with `telepass plant`'s own plant
//! behind it on in-memory ports: each read runs one plant cycle (it takes
//! the newest command, moves the model and publishes its state), then the
//! link reads. So the suite checks the link and the plant together, with
//! the device protocol's one-step I/O delay between them (a torque written
//! now moves the wheel from the next cycle), as a side sees a device.

use super::*;
use crate::control::Start;
use crate::mem::{MemInbox, MemOutbox, channel};
use crate::plant::{Plant, PlantModel, PlantPorts, VehiclePlant, WheelPlant};
use crate::process_loop::{Ctx, StepTick, Work};
use config::Experiment;
use rt::ManualClock;
use teleop::hardware::conformance::{self, VehicleSpec, WheelSpec, vehicle_suite, wheel_suite};
use teleop::hardware::{SimVehicle, SimWheel};

type Link<S, C> = DeviceLink<S, MemInbox<S>, MemOutbox<C>, MemInbox<DeviceStatusSample>>;
type Served<M> = Plant<
    M,
    MemInbox<<M as PlantModel>::Command>,
    MemOutbox<<M as PlantModel>::State>,
    MemOutbox<DeviceStatusSample>,
>;

/// A link and the plant it talks to.
struct Looped<M: PlantModel> {
    link: Link<M::State, M::Command>,
    plant: Served<M>,
    /// Plant cycles so far, and the plant's period.
    k: u64,
    period_ns: u64,
}

impl<M: PlantModel> Looped<M>
where
    M::State: DeviceState,
{
    fn new(model: M, command_timeout_s: f64, dt_s: f64) -> Self {
        let (state_out, state_in) = channel(64);
        let (command_out, command_in) = channel(64);
        let (status_out, status_in) = channel(64);
        let ports = PlantPorts {
            command: command_in,
            state: state_out,
            status: status_out,
        };
        let plant = match Plant::new(model, ports, command_timeout_s) {
            Ok(p) => p,
            Err(e) => panic!("plant: {e}"),
        };
        Self {
            link: DeviceLink::new((state_in, command_out, status_in), 1.0, "t"),
            plant,
            k: 0,
            period_ns: (dt_s * 1e9).round() as u64,
        }
    }

    /// One plant cycle.
    fn cycle(&mut self) {
        self.k += 1;
        let now = self.k * self.period_ns;
        let mut clock = ManualClock::new(now);
        self.plant.on_wake(&mut Ctx {
            clock: &mut clock,
            woke_ns: now,
            start_at_ns: 0,
            step: Some(StepTick {
                index: self.k,
                deadline_ns: now,
                t_s: now as f64 * 1e-9,
                dt_s: self.period_ns as f64 * 1e-9,
                missed: 0,
            }),
        });
    }

    /// Asked for `active` by the link's first command, started, and one
    /// cycle run: the link reads the plant at rest from here on.
    fn activated(mut self, first_command: impl FnOnce(&mut Link<M::State, M::Command>)) -> Self {
        self.plant.before_start(0);
        first_command(&mut self.link);
        self.plant.before_start(1);
        assert_eq!(self.plant.lifecycle(), Lifecycle::Active);
        let start = Start {
            run_id: 1,
            start_at_ns: 0,
            duration_ns: u64::MAX,
        };
        self.plant.on_start(&start, 1);
        self
    }
}

fn hands_off() -> Experiment {
    match Experiment::embedded("paper") {
        Ok(e) => conformance::hands_off(e),
        Err(e) => panic!("{e}"),
    }
}

impl WheelHardware for Looped<WheelPlant> {
    fn read(&mut self, t_s: f64, dt_s: f64) -> Option<WheelReading> {
        self.cycle();
        self.link.read(t_s, dt_s)
    }
    fn write(&mut self, motor_torque_nm: f64, dt_s: f64) -> f64 {
        self.link.write(motor_torque_nm, dt_s)
    }
}

impl VehicleHardware for Looped<VehiclePlant> {
    fn read(&mut self, t_s: f64) -> Option<VehicleReading> {
        self.cycle();
        self.link.read(t_s)
    }
    fn write(&mut self, steering_rad: f64, speed_m_s: f64) {
        self.link.write(steering_rad, speed_m_s);
    }
}

#[test]
fn the_wheel_link_with_the_plant_behind_it_conforms() {
    let exp = hands_off();
    let dt = exp.master_dt_s();
    let peak = exp.wheel.motor_torque_limit_nm;
    let make = || {
        let wheel = SimWheel::new(&exp).unwrap_or_else(|e| panic!("{e}"));
        let mut l = Looped::new(WheelPlant::new(wheel), 0.05, dt);
        l.link = l.link.with_motor_limit(peak);
        l.activated(|link| {
            link.write(0.0, dt);
        })
    };
    let spec = WheelSpec {
        dt_s: dt,
        torque_limit_nm: peak,
    };
    wheel_suite(make, &spec);
}

#[test]
fn the_vehicle_link_with_the_plant_behind_it_conforms() {
    let exp = hands_off();
    let dt = exp.slave_dt_s();
    let make = || {
        let vehicle = SimVehicle::new(&exp).unwrap_or_else(|e| panic!("{e}"));
        let l = Looped::new(VehiclePlant::new(vehicle), 1.0, dt);
        l.activated(|link| link.write(0.0, 0.0))
    };
    let spec = VehicleSpec {
        dt_s: dt,
        limit_rad: exp.steering.limit_rad,
        rate_limit_rad_s: exp.steering.rate_limit_rad_s,
        cruise_m_s: exp.steering.speed_m_s,
    };
    vehicle_suite(make, &spec);
}
