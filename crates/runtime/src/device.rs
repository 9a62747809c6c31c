//! A side's hardware as a device process (`[hardware] wheel|vehicle =
//! "device"`): the hardware traits of `teleop` over the device protocol
//! (`protocol::device`). Each read drains the state service, validates
//! every sample and keeps the newest; it gives nothing when no valid state
//! arrived within `runtime.device_timeout_s` of run time or the device is
//! not active, which puts the side in its safe state. Each write publishes
//! one command. Neither waits for the device.
//!
//! Before the start ([`HardwareIo::activate`]) the side asks the device
//! for `active` (a `seq` 0 request) and waits for its heartbeat; at the
//! stop it asks for `inactive`. Every command in the loop asks for
//! `active` too, so a driver that restarted (inactive, a new pid) comes
//! back on the next command.

use std::time::{Duration, Instant};

use protocol::device::command_flags;
use protocol::{
    DeviceKind, DeviceLimits, DeviceStatusSample, DeviceValidator, Lifecycle, ServiceQos,
    VehicleCommandSample, VehicleStateSample, WheelCommandSample, WheelStateSample, service_name,
};
use results::result::DeviceRecord;
use rt::signals;
use teleop::hardware::{
    MassHardware, VehicleHardware, VehicleReading, WheelHardware, WheelReading,
};
use teleop::two_mass::{TwoMassMaster, TwoMassSlave};
use teleop::wall::{WallMaster, WallSlave};
use teleop::{MasterSide, SlaveSide};

use crate::RuntimeError;
use crate::iox::{IoxInbox, IoxNode, IoxOutbox, inbox_of, outbox_of};
use crate::port::{Inbox, Outbox};

/// What the runtime needs of a side's hardware beyond its step: ports to
/// connect, rejections to count, a lifecycle around the run, an account
/// for the result. Models and a lab's in-process hardware need none of it
/// (`impl HardwareIo for LabWheel {}`: the defaults); a device process's
/// link has it all. The sides forward to their hardware.
pub trait HardwareIo {
    fn connect_hardware(&mut self) {}
    /// Device samples rejected so far.
    fn hardware_rejected(&self) -> u64 {
        0
    }
    /// Before the start: brings the device to `active` within `timeout`.
    fn activate(&mut self, timeout: Duration) -> Result<(), RuntimeError> {
        let _ = timeout;
        Ok(())
    }
    /// At the stop: asks the device for `inactive`.
    fn deactivate(&mut self) {}
    fn hardware_record(&self) -> Option<DeviceRecord> {
        None
    }
}

impl HardwareIo for teleop::hardware::SimWheel {}
impl<W> HardwareIo for teleop::hardware::OneCycleLate<W> {}
impl HardwareIo for teleop::hardware::SimVehicle {}
impl HardwareIo for teleop::hardware::SimMass {}

/// A side forwards to its hardware.
macro_rules! side_forwards {
    ($side:ident, $hw:ident) => {
        impl<H: $hw + HardwareIo> HardwareIo for $side<H> {
            fn connect_hardware(&mut self) {
                self.hardware_mut().connect_hardware();
            }
            fn hardware_rejected(&self) -> u64 {
                self.hardware().hardware_rejected()
            }
            fn activate(&mut self, timeout: Duration) -> Result<(), RuntimeError> {
                self.hardware_mut().activate(timeout)
            }
            fn deactivate(&mut self) {
                self.hardware_mut().deactivate();
            }
            fn hardware_record(&self) -> Option<DeviceRecord> {
                self.hardware().hardware_record()
            }
        }
    };
}

side_forwards!(MasterSide, WheelHardware);
side_forwards!(SlaveSide, VehicleHardware);
side_forwards!(TwoMassMaster, MassHardware);
side_forwards!(TwoMassSlave, MassHardware);
side_forwards!(WallMaster, MassHardware);
side_forwards!(WallSlave, MassHardware);

/// A device's state sample: what the link needs of it.
pub trait DeviceState: Copy + core::fmt::Debug {
    const KIND: DeviceKind;
    fn seq(&self) -> u64;
    fn stamp_ns(&self) -> u64;
    fn check(&self, v: &mut DeviceValidator, l: &DeviceLimits) -> Result<(), protocol::Reject>;
}

impl DeviceState for WheelStateSample {
    const KIND: DeviceKind = DeviceKind::Wheel;
    fn seq(&self) -> u64 {
        self.seq
    }
    fn stamp_ns(&self) -> u64 {
        self.stamp_ns
    }
    fn check(&self, v: &mut DeviceValidator, l: &DeviceLimits) -> Result<(), protocol::Reject> {
        v.check_wheel_state(self, l)
    }
}

impl DeviceState for VehicleStateSample {
    const KIND: DeviceKind = DeviceKind::Vehicle;
    fn seq(&self) -> u64 {
        self.seq
    }
    fn stamp_ns(&self) -> u64 {
        self.stamp_ns
    }
    fn check(&self, v: &mut DeviceValidator, l: &DeviceLimits) -> Result<(), protocol::Reject> {
        v.check_vehicle_state(self, l)
    }
}

/// The side's end of one device: state in, commands out, status in. Not
/// a `lanes::RxLane`: a device's `seq` is its own count (any start, kept
/// across runs), not the run's step index the lanes' sequence maps and
/// recording taps are sized and keyed by.
#[derive(Debug)]
pub struct DeviceLink<S, I, O, St> {
    state: I,
    command: O,
    status: St,
    validator: DeviceValidator,
    limits: DeviceLimits,
    timeout_s: f64,
    newest: Option<S>,
    /// Run time of the read that accepted `newest`.
    fresh_at_s: Option<f64>,
    lifecycle: Lifecycle,
    /// The command sequence: +1 per write (a restarted side activates
    /// again, and a device resets its validation on activation).
    seq: u64,
    states_received: u64,
    receive_errors: u64,
    commands_sent: u64,
    send_errors: u64,
    stale: bool,
    stale_steps: u64,
    stale_trips: u64,
    /// The driver heard last (a new one resets validation).
    driver_pid: Option<u32>,
    /// Preallocated so a restart of the driver records its pid without
    /// allocating in the loop; pids beyond it are not recorded.
    pids: Vec<u32>,
    activation_s: f64,
    name: String,
    /// The wheel motor's peak torque: a command is clamped to it, so a
    /// write returns what the motor applies (`WheelHardware::write`).
    motor_limit_nm: f64,
}

/// At most this many driver pids are kept (the first and its restarts).
const MAX_PIDS: usize = 16;

impl<S: DeviceState, I: Inbox<S>, O, St: Inbox<DeviceStatusSample>> DeviceLink<S, I, O, St> {
    /// `namespace` only names the device in messages.
    pub fn new(ports: (I, O, St), timeout_s: f64, namespace: &str) -> Self {
        let (state, command, status) = ports;
        Self {
            state,
            command,
            status,
            validator: DeviceValidator::new(),
            limits: DeviceLimits::default(),
            timeout_s,
            newest: None,
            fresh_at_s: None,
            lifecycle: Lifecycle::Unconfigured,
            seq: 0,
            states_received: 0,
            receive_errors: 0,
            commands_sent: 0,
            send_errors: 0,
            stale: false,
            stale_steps: 0,
            stale_trips: 0,
            driver_pid: None,
            pids: Vec::with_capacity(MAX_PIDS),
            activation_s: 0.0,
            name: service_name(namespace, S::KIND.status_service()),
            motor_limit_nm: f64::INFINITY,
        }
    }

    /// Clamps the wheel's torque commands to the motor's peak (a device
    /// beyond its peak applies the peak; a lab's motor may take less).
    #[must_use]
    pub fn with_motor_limit(mut self, nm: f64) -> Self {
        self.motor_limit_nm = nm.abs();
        self
    }

    /// Takes the device's heartbeats: its lifecycle, and a new pid (a
    /// restarted driver, counting from 1 on a new clock) resets validation.
    fn drain_status(&mut self) {
        while let Ok(Some(st)) = self.status.receive() {
            if st.device != S::KIND.to_wire() {
                continue;
            }
            if self.driver_pid != Some(st.pid) {
                if self.driver_pid.is_some() {
                    self.validator.reset();
                }
                self.driver_pid = Some(st.pid);
                if self.pids.len() < MAX_PIDS {
                    self.pids.push(st.pid);
                }
            }
            if let Some(l) = Lifecycle::from_wire(st.lifecycle) {
                self.lifecycle = l;
            }
        }
    }

    /// Drains everything queued; returns the newest valid state if it is
    /// fresh at run time `t_s` and the device is active.
    fn take_newest(&mut self, t_s: f64) -> Option<S> {
        self.drain_status();
        loop {
            match self.state.receive() {
                Ok(Some(s)) => {
                    self.states_received += 1;
                    if s.check(&mut self.validator, &self.limits).is_ok() {
                        self.newest = Some(s);
                        self.fresh_at_s = Some(t_s);
                    }
                }
                Ok(None) => break,
                Err(_) => {
                    self.receive_errors += 1;
                    break;
                }
            }
        }
        let fresh = self.fresh_at_s.is_some_and(|at| t_s - at <= self.timeout_s)
            && self.lifecycle == Lifecycle::Active;
        if !fresh {
            self.stale_steps += 1;
            if !self.stale {
                self.stale_trips += 1;
            }
        }
        self.stale = !fresh;
        self.newest.filter(|_| fresh)
    }

    /// The echo of the newest state: (seq, stamp).
    fn echo(&self) -> (u64, u64) {
        self.newest.map_or((0, 0), |s| (s.seq(), s.stamp_ns()))
    }

    fn safe_flags(&self) -> u32 {
        if self.stale {
            command_flags::SAFE_STATE
        } else {
            0
        }
    }

    fn record(&self) -> DeviceRecord {
        let v = self.validator.validator();
        DeviceRecord {
            device: S::KIND,
            states_received: self.states_received,
            states_accepted: v.accepted(),
            rejected: v.counts().into(),
            receive_errors: self.receive_errors,
            commands_sent: self.commands_sent,
            send_errors: self.send_errors,
            stale_steps: self.stale_steps,
            stale_trips: self.stale_trips,
            driver_pids: self.pids.clone(),
            activation_s: self.activation_s,
        }
    }

    fn published(&mut self, sent: bool) {
        if sent {
            self.commands_sent += 1;
        } else {
            self.send_errors += 1;
        }
    }

    /// Sends `request` (a `seq` 0 command) every 10 ms until the device's
    /// heartbeat says `want`, or `timeout`.
    fn request_until<C: Copy>(
        &mut self,
        request: impl Fn(u64) -> C,
        want: Lifecycle,
        timeout: Duration,
    ) -> Result<f64, RuntimeError>
    where
        O: Outbox<C>,
    {
        let began = Instant::now();
        let mut said = false;
        loop {
            self.drain_status();
            // A device that left (finalized) is as inactive as it gets.
            let done = want == Lifecycle::Inactive && self.lifecycle == Lifecycle::Finalized;
            if self.lifecycle == want || done {
                return Ok(began.elapsed().as_secs_f64());
            }
            if signals::stop_requested() {
                return Err(RuntimeError::Interrupted);
            }
            if began.elapsed() >= timeout {
                return Err(RuntimeError::Timeout {
                    what: format!(
                        "the {} device to report {} on {} (last heard: {}): start its \
                         driver, or `telepass plant --role {}`, or set [hardware] {} = \"model\"",
                        S::KIND,
                        want,
                        self.name,
                        if self.driver_pid.is_none() {
                            "nothing".to_string()
                        } else {
                            self.lifecycle.to_string()
                        },
                        S::KIND,
                        S::KIND
                    ),
                    waited_s: began.elapsed().as_secs_f64(),
                });
            }
            if !said && began.elapsed() >= Duration::from_millis(500) {
                eprintln!(
                    "{}: waiting for the {} device to report {want} on {} (asked on its command service)",
                    S::KIND.side(),
                    S::KIND,
                    self.name
                );
                said = true;
            }
            Outbox::<C>::connect(&mut self.command);
            self.status.connect();
            let _ = self.command.publish(request(rt::now_ns()));
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Device samples rejected so far.
    pub fn hardware_rejected_total(&self) -> u64 {
        self.validator.validator().counts().total()
    }

    fn connect<C>(&mut self)
    where
        O: Outbox<C>,
    {
        self.state.connect();
        self.status.connect();
        Outbox::<C>::connect(&mut self.command);
    }
}

/// The wheel as a device.
pub type DeviceWheel<I, O, St> = DeviceLink<WheelStateSample, I, O, St>;
/// The vehicle as a device.
pub type DeviceVehicle<I, O, St> = DeviceLink<VehicleStateSample, I, O, St>;

fn wheel_request(lifecycle: Lifecycle) -> impl Fn(u64) -> WheelCommandSample {
    move |t_send_ns| WheelCommandSample {
        t_send_ns,
        request: lifecycle.to_wire(),
        flags: command_flags::SAFE_STATE,
        ..WheelCommandSample::default()
    }
}

fn vehicle_request(lifecycle: Lifecycle) -> impl Fn(u64) -> VehicleCommandSample {
    move |t_send_ns| VehicleCommandSample {
        t_send_ns,
        request: lifecycle.to_wire(),
        flags: command_flags::SAFE_STATE,
        ..VehicleCommandSample::default()
    }
}

impl<I, O, St> WheelHardware for DeviceWheel<I, O, St>
where
    I: Inbox<WheelStateSample>,
    O: Outbox<WheelCommandSample>,
    St: Inbox<DeviceStatusSample>,
{
    #[inline]
    fn read(&mut self, t_s: f64, _dt_s: f64) -> Option<WheelReading> {
        let s = self.take_newest(t_s)?;
        let measured = s.flags & protocol::device::state_flags::HUMAN_TORQUE != 0;
        Some(WheelReading {
            x_rad: s.x_rad,
            v_rad_s: s.v_rad_s,
            human_torque_nm: measured.then_some(s.human_torque_nm),
        })
    }

    #[inline]
    fn write(&mut self, motor_torque_nm: f64, _dt_s: f64) -> f64 {
        // The side validated it; a non-finite torque still goes out as none.
        let torque = plant::limited(motor_torque_nm, self.motor_limit_nm);
        self.seq += 1;
        let (state_seq, state_stamp_ns) = self.echo();
        let c = WheelCommandSample {
            seq: self.seq,
            t_send_ns: rt::now_ns(),
            state_seq,
            state_stamp_ns,
            motor_torque_nm: torque,
            request: Lifecycle::Active.to_wire(),
            flags: self.safe_flags(),
        };
        let sent = self.command.publish(c);
        self.published(sent);
        // What the motor applies, if it does as commanded (the device says
        // what it did in its next state).
        torque
    }
}

impl<I, O, St> VehicleHardware for DeviceVehicle<I, O, St>
where
    I: Inbox<VehicleStateSample>,
    O: Outbox<VehicleCommandSample>,
    St: Inbox<DeviceStatusSample>,
{
    #[inline]
    fn read(&mut self, t_s: f64) -> Option<VehicleReading> {
        let s = self.take_newest(t_s)?;
        Some(VehicleReading {
            x_a_rad: s.x_a_rad,
            v_a_rad_s: s.v_a_rad_s,
            load_cell_lbf: s.load_cell_lbf,
            speed_m_s: s.speed_m_s,
        })
    }

    #[inline]
    fn write(&mut self, steering_rad: f64, speed_m_s: f64) {
        // The side validated them; a non-finite setpoint still goes out as
        // the contract's hold (the angle last sensed) and stop.
        let steering_rad = if steering_rad.is_finite() {
            steering_rad
        } else {
            self.newest.map_or(0.0, |s| s.x_a_rad)
        };
        let speed_m_s = if speed_m_s.is_finite() {
            speed_m_s
        } else {
            0.0
        };
        self.seq += 1;
        let (state_seq, state_stamp_ns) = self.echo();
        let c = VehicleCommandSample {
            seq: self.seq,
            t_send_ns: rt::now_ns(),
            state_seq,
            state_stamp_ns,
            steering_rad,
            speed_m_s,
            request: Lifecycle::Active.to_wire(),
            flags: self.safe_flags(),
        };
        let sent = self.command.publish(c);
        self.published(sent);
    }
}

/// The lifecycle and account of a device link, for both devices.
macro_rules! device_link {
    ($link:ident, $state:ty, $cmd:ty, $request:ident) => {
        impl<I, O, St> HardwareIo for $link<I, O, St>
        where
            I: Inbox<$state>,
            O: Outbox<$cmd>,
            St: Inbox<DeviceStatusSample>,
        {
            fn connect_hardware(&mut self) {
                self.connect::<$cmd>();
            }
            fn hardware_rejected(&self) -> u64 {
                self.hardware_rejected_total()
            }
            fn activate(&mut self, timeout: Duration) -> Result<(), RuntimeError> {
                self.activation_s =
                    self.request_until($request(Lifecycle::Active), Lifecycle::Active, timeout)?;
                Ok(())
            }
            fn deactivate(&mut self) {
                // Best effort: a device that is gone times out on its own.
                let _ = self.request_until(
                    $request(Lifecycle::Inactive),
                    Lifecycle::Inactive,
                    Duration::from_millis(200),
                );
            }
            fn hardware_record(&self) -> Option<DeviceRecord> {
                Some(self.record())
            }
        }
    };
}

device_link!(
    DeviceWheel,
    WheelStateSample,
    WheelCommandSample,
    wheel_request
);
device_link!(
    DeviceVehicle,
    VehicleStateSample,
    VehicleCommandSample,
    vehicle_request
);

/// The wheel on iceoryx2.
pub type IoxWheel = DeviceWheel<
    IoxInbox<WheelStateSample>,
    IoxOutbox<WheelCommandSample>,
    IoxInbox<DeviceStatusSample>,
>;
/// The vehicle on iceoryx2.
pub type IoxVehicle = DeviceVehicle<
    IoxInbox<VehicleStateSample>,
    IoxOutbox<VehicleCommandSample>,
    IoxInbox<DeviceStatusSample>,
>;

type IoxPorts<S, C> = (IoxInbox<S>, IoxOutbox<C>, IoxInbox<DeviceStatusSample>);

fn iox_ports<S, C>(
    node: &IoxNode,
    namespace: &str,
    kind: DeviceKind,
) -> Result<IoxPorts<S, C>, RuntimeError>
where
    S: core::fmt::Debug + iceoryx2::prelude::ZeroCopySend + Copy + 'static,
    C: core::fmt::Debug + iceoryx2::prelude::ZeroCopySend + Copy + 'static,
{
    Ok((
        inbox_of(node, namespace, kind.state_service(), &ServiceQos::DATA)?,
        outbox_of(node, namespace, kind.command_service(), &ServiceQos::DATA)?,
        inbox_of(node, namespace, kind.status_service(), &ServiceQos::STATUS)?,
    ))
}

/// The master's wheel device in `namespace`, on the side's `node`.
pub fn iox_wheel(
    node: &IoxNode,
    namespace: &str,
    timeout_s: f64,
    motor_limit_nm: f64,
) -> Result<IoxWheel, RuntimeError> {
    Ok(DeviceLink::new(
        iox_ports(node, namespace, DeviceKind::Wheel)?,
        timeout_s,
        namespace,
    )
    .with_motor_limit(motor_limit_nm))
}

/// The slave's vehicle device in `namespace`.
pub fn iox_vehicle(
    node: &IoxNode,
    namespace: &str,
    timeout_s: f64,
) -> Result<IoxVehicle, RuntimeError> {
    Ok(DeviceLink::new(
        iox_ports(node, namespace, DeviceKind::Vehicle)?,
        timeout_s,
        namespace,
    ))
}

#[cfg(test)]
mod conformance;
#[cfg(test)]
mod tests;
