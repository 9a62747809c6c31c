//! `telepass plant`: the simulated wheel or vehicle served over the device
//! protocol as a real-time process of its own, with the duties of every
//! driver: a lifecycle that follows the side's requests, validation of
//! every command, its own command watchdog (a stale command → no torque;
//! hold the steering and stop), its heartbeat on `device/{kind}/status`,
//! and sensing → actuation measured on its own clock.
//!
//! It runs the one process loop on its own grid (`[hardware] wheel_hz` or
//! `vehicle_hz`, `phase_us` after the run's instants). Before the start it
//! answers lifecycle requests and publishes its resting state, so a side
//! can activate it before the run. Each cycle: take the commands, read the
//! model's sensors and publish them, then actuate the newest valid command
//! (the one computed from the previous state: the one-step I/O delay of
//! any device) over the period.

use iceoryx2::prelude::ZeroCopySend;
use protocol::device::state_flags;
use protocol::{
    Counters, DeviceKind, DeviceLimits, DeviceStatusSample, DeviceValidator, Lifecycle, ProcState,
    Reject, ServiceQos, VehicleCommandSample, VehicleStateSample, WheelCommandSample,
    WheelStateSample,
};
use results::result::PlantRecord;
use rt::Clock;
use telemetry::Hist;
use telemetry::hist::{HistDump, MAX_E2E_NS};
use teleop::hardware::{SimVehicle, SimWheel, VehicleHardware, WheelHardware};

use crate::RuntimeError;
use crate::control::Start;
use crate::iox::{IoxInbox, IoxNode, IoxOutbox, inbox_of, outbox_of};
use crate::port::{Inbox, Outbox};
use crate::process_loop::{Ctx, Work};

/// The device's heartbeat period.
const STATUS_PERIOD_NS: u64 = 50_000_000;
/// Before the start the resting state goes out this often.
const IDLE_STATE_PERIOD_NS: u64 = 10_000_000;

/// A simulated device: its model and how its samples look.
pub trait PlantModel {
    type State: Copy + Default;
    type Command: Copy;
    const KIND: DeviceKind;
    /// The sensors at run time `t_s` (the model moves to it).
    fn sense(&mut self, t_s: f64, dt_s: f64) -> Self::State;
    /// The sensors without moving the model (before the start).
    fn at_rest(&self) -> Self::State;
    /// Actuates `cmd` over `dt_s`, or the safe state (None).
    fn actuate(&mut self, cmd: Option<&Self::Command>, dt_s: f64);
    fn check(v: &mut DeviceValidator, c: &Self::Command, l: &DeviceLimits) -> Result<(), Reject>;
    /// (seq, request, state_stamp_ns) of a command.
    fn header(c: &Self::Command) -> (u64, u32, u64);
    fn stamp(s: &mut Self::State, seq: u64, stamp_ns: u64, flags: u64);
}

/// The wheel with the operator model's hand on it (`teleop::SimWheel`).
#[derive(Debug)]
pub struct WheelPlant {
    wheel: SimWheel,
    /// The torque the motor applies now.
    applied_nm: f64,
}

impl WheelPlant {
    pub fn new(wheel: SimWheel) -> Self {
        Self {
            wheel,
            applied_nm: 0.0,
        }
    }
}

impl PlantModel for WheelPlant {
    type State = WheelStateSample;
    type Command = WheelCommandSample;
    const KIND: DeviceKind = DeviceKind::Wheel;

    fn sense(&mut self, t_s: f64, dt_s: f64) -> WheelStateSample {
        // The simulated wheel always reads.
        let r = self.wheel.read(t_s, dt_s).unwrap_or_default();
        WheelStateSample {
            x_rad: r.x_rad,
            v_rad_s: r.v_rad_s,
            human_torque_nm: r.human_torque_nm.unwrap_or(0.0),
            motor_torque_nm: self.applied_nm,
            flags: if r.human_torque_nm.is_some() {
                state_flags::HUMAN_TORQUE
            } else {
                0
            },
            ..WheelStateSample::default()
        }
    }

    fn at_rest(&self) -> WheelStateSample {
        let r = self.wheel.at_rest();
        WheelStateSample {
            x_rad: r.x_rad,
            v_rad_s: r.v_rad_s,
            ..WheelStateSample::default()
        }
    }

    fn actuate(&mut self, cmd: Option<&WheelCommandSample>, dt_s: f64) {
        let torque = cmd.map_or(0.0, |c| c.motor_torque_nm);
        self.applied_nm = self.wheel.write(torque, dt_s);
    }

    fn check(
        v: &mut DeviceValidator,
        c: &WheelCommandSample,
        l: &DeviceLimits,
    ) -> Result<(), Reject> {
        v.check_wheel_command(c, l)
    }

    fn header(c: &WheelCommandSample) -> (u64, u32, u64) {
        (c.seq, c.request, c.state_stamp_ns)
    }

    fn stamp(s: &mut WheelStateSample, seq: u64, stamp_ns: u64, flags: u64) {
        s.seq = seq;
        s.stamp_ns = stamp_ns;
        s.flags |= flags;
    }
}

/// The vehicle (`teleop::SimVehicle`).
#[derive(Debug)]
pub struct VehiclePlant {
    vehicle: SimVehicle,
    /// The steering angle last sensed, held in the safe state.
    x_a_rad: f64,
}

impl VehiclePlant {
    pub fn new(vehicle: SimVehicle) -> Self {
        Self {
            vehicle,
            x_a_rad: 0.0,
        }
    }
}

impl PlantModel for VehiclePlant {
    type State = VehicleStateSample;
    type Command = VehicleCommandSample;
    const KIND: DeviceKind = DeviceKind::Vehicle;

    fn sense(&mut self, t_s: f64, _dt_s: f64) -> VehicleStateSample {
        let r = self.vehicle.read(t_s).unwrap_or_default();
        self.x_a_rad = r.x_a_rad;
        VehicleStateSample {
            x_a_rad: r.x_a_rad,
            v_a_rad_s: r.v_a_rad_s,
            load_cell_lbf: r.load_cell_lbf,
            speed_m_s: r.speed_m_s,
            ..VehicleStateSample::default()
        }
    }

    fn at_rest(&self) -> VehicleStateSample {
        let s = self.vehicle.steering().state();
        VehicleStateSample {
            x_a_rad: s.x_a_rad,
            v_a_rad_s: s.v_a_rad_s,
            speed_m_s: s.speed_m_s,
            ..VehicleStateSample::default()
        }
    }

    fn actuate(&mut self, cmd: Option<&VehicleCommandSample>, _dt_s: f64) {
        match cmd {
            Some(c) => self.vehicle.write(c.steering_rad, c.speed_m_s),
            None => self.vehicle.write(self.x_a_rad, 0.0),
        }
    }

    fn check(
        v: &mut DeviceValidator,
        c: &VehicleCommandSample,
        l: &DeviceLimits,
    ) -> Result<(), Reject> {
        v.check_vehicle_command(c, l)
    }

    fn header(c: &VehicleCommandSample) -> (u64, u32, u64) {
        (c.seq, c.request, c.state_stamp_ns)
    }

    fn stamp(s: &mut VehicleStateSample, seq: u64, stamp_ns: u64, flags: u64) {
        s.seq = seq;
        s.stamp_ns = stamp_ns;
        s.flags |= flags;
    }
}

/// A plant's ports.
#[derive(Debug)]
pub struct PlantPorts<I, O, St> {
    pub command: I,
    pub state: O,
    pub status: St,
}

/// A plant's ports on iceoryx2.
pub type IoxPlantPorts<M> = PlantPorts<
    IoxInbox<<M as PlantModel>::Command>,
    IoxOutbox<<M as PlantModel>::State>,
    IoxOutbox<DeviceStatusSample>,
>;

/// The device's end of `M::KIND`'s services in `namespace` (the side's
/// end is `crate::device`'s).
pub fn iox_ports<M>(node: &IoxNode, namespace: &str) -> Result<IoxPlantPorts<M>, RuntimeError>
where
    M: PlantModel,
    M::Command: core::fmt::Debug + ZeroCopySend + 'static,
    M::State: core::fmt::Debug + ZeroCopySend + 'static,
{
    let kind = M::KIND;
    let state = outbox_of(node, namespace, kind.state_service(), &ServiceQos::DATA)?;
    // One device per namespace: a side takes the newest state of whoever
    // publishes, so a second device would interleave two wheels' readings.
    // Counted after this one's publisher exists, so of two starting at once
    // neither goes on alone unseen.
    let publishers = protocol::publisher_count::<M::State>(
        node,
        namespace,
        kind.state_service(),
        &ServiceQos::DATA,
    )?;
    if publishers > 1 {
        return Err(RuntimeError::DeviceTaken {
            service: protocol::service_name(namespace, kind.state_service()),
            others: publishers - 1,
        });
    }
    Ok(PlantPorts {
        command: inbox_of(node, namespace, kind.command_service(), &ServiceQos::DATA)?,
        state,
        status: outbox_of(node, namespace, kind.status_service(), &ServiceQos::STATUS)?,
    })
}

/// The plant's work in the loop.
#[derive(Debug)]
pub struct Plant<M: PlantModel, I, O, St> {
    model: M,
    ports: PlantPorts<I, O, St>,
    validator: DeviceValidator,
    limits: DeviceLimits,
    lifecycle: Lifecycle,
    timeout_ns: u64,
    newest: Option<M::Command>,
    /// When the watchdog last heard a valid command (or the activation).
    heard_ns: u64,
    safe: bool,
    state_seq: u64,
    next_status_ns: u64,
    next_idle_state_ns: u64,
    pid: u32,
    /// The loop's first cycle: sense → actuate counts only states sensed
    /// from it on (a command computed from the resting state published
    /// while waiting for the start measures the wait).
    loop_from_ns: u64,
    pub sense_to_actuate: Hist,
    /// Valid commands taken in this cycle's drain; the stamp of the state
    /// last published.
    fresh: u32,
    published_ns: u64,
    /// Cycles out of lockstep with the side (see `on_wake`), and the
    /// first one's step index.
    out_of_step: u64,
    first_out_of_step: Option<u64>,
    states_sent: u64,
    commands_received: u64,
    requests: u64,
    watchdog_trips: u64,
    safe_cycles: u64,
}

impl<M, I, O, St> Plant<M, I, O, St>
where
    M: PlantModel,
    I: Inbox<M::Command>,
    O: Outbox<M::State>,
    St: Outbox<DeviceStatusSample>,
{
    /// A configured device: `inactive` until a side asks for `active`.
    pub fn new(
        model: M,
        ports: PlantPorts<I, O, St>,
        command_timeout_s: f64,
    ) -> Result<Self, RuntimeError> {
        Ok(Self {
            model,
            ports,
            validator: DeviceValidator::new(),
            limits: DeviceLimits::default(),
            lifecycle: Lifecycle::Inactive,
            timeout_ns: (command_timeout_s.max(0.0) * 1e9) as u64,
            newest: None,
            heard_ns: 0,
            safe: true,
            state_seq: 0,
            next_status_ns: 0,
            next_idle_state_ns: 0,
            pid: std::process::id(),
            loop_from_ns: u64::MAX,
            sense_to_actuate: Hist::new("sense_to_actuate", MAX_E2E_NS)?,
            fresh: 0,
            published_ns: 0,
            out_of_step: 0,
            first_out_of_step: None,
            states_sent: 0,
            commands_received: 0,
            requests: 0,
            watchdog_trips: 0,
            safe_cycles: 0,
        })
    }

    pub fn lifecycle(&self) -> Lifecycle {
        self.lifecycle
    }

    fn go(&mut self, to: Lifecycle, now_ns: u64) {
        if to == Lifecycle::Active && self.lifecycle != Lifecycle::Active {
            self.heard_ns = now_ns;
        }
        if to != self.lifecycle {
            self.lifecycle = to;
            self.next_status_ns = now_ns; // say it at once
        }
    }

    /// Takes every queued command: a `seq` 0 request changes the lifecycle
    /// (activation starts a new session: validation and the watchdog begin
    /// again); any other command is validated and, if valid, is the newest.
    fn drain(&mut self, now_ns: u64) {
        while let Ok(Some(c)) = self.ports.command.receive() {
            self.commands_received += 1;
            let (seq, request, state_stamp) = M::header(&c);
            let asked = Lifecycle::from_wire(request).filter(|_| request != 0);
            if seq == 0 {
                self.requests += 1;
                match asked {
                    Some(Lifecycle::Active) => {
                        self.validator.reset();
                        self.newest = None;
                        self.go(Lifecycle::Active, now_ns);
                    }
                    Some(Lifecycle::Inactive) => self.go(Lifecycle::Inactive, now_ns),
                    _ => {}
                }
                continue;
            }
            if M::check(&mut self.validator, &c, &self.limits).is_err() {
                continue;
            }
            match asked {
                Some(Lifecycle::Inactive) => {
                    self.go(Lifecycle::Inactive, now_ns);
                    continue;
                }
                // Restarted mid-run (inactive again), it comes back on the
                // next valid command.
                Some(Lifecycle::Active) => self.go(Lifecycle::Active, now_ns),
                _ => {}
            }
            self.newest = Some(c);
            self.fresh = self.fresh.saturating_add(1);
            self.heard_ns = now_ns;
            if state_stamp >= self.loop_from_ns {
                self.sense_to_actuate
                    .record(now_ns.saturating_sub(state_stamp));
            }
        }
    }

    fn heartbeat(&mut self, now_ns: u64) {
        if now_ns < self.next_status_ns {
            return;
        }
        self.next_status_ns = now_ns.saturating_add(STATUS_PERIOD_NS);
        let v = self.validator.validator();
        let _ = self.ports.status.publish(DeviceStatusSample {
            t_ns: now_ns,
            state_seq: self.state_seq,
            commands: v.accepted(),
            rejected: v.counts().total(),
            watchdog_trips: self.watchdog_trips,
            pid: self.pid,
            device: M::KIND.to_wire(),
            lifecycle: self.lifecycle.to_wire(),
            flags: u32::from(self.safe && self.lifecycle == Lifecycle::Active),
        });
    }

    fn publish_state(&mut self, mut s: M::State, now_ns: u64) {
        self.state_seq += 1;
        let flags = if self.safe {
            state_flags::DEVICE_SAFE
        } else {
            0
        };
        M::stamp(&mut s, self.state_seq, now_ns, flags);
        self.published_ns = now_ns;
        if self.ports.state.publish(s) {
            self.states_sent += 1;
        }
    }

    /// At the end: the hardware to its safe state and a `finalized`
    /// heartbeat, as every driver leaves.
    pub fn finalize(&mut self, now_ns: u64, dt_s: f64) {
        self.model.actuate(None, dt_s);
        self.lifecycle = Lifecycle::Finalized;
        self.next_status_ns = now_ns;
        self.heartbeat(now_ns);
    }

    /// The plant's account for its result file.
    pub fn record(&self) -> PlantRecord {
        let v = self.validator.validator();
        PlantRecord {
            device: M::KIND,
            states_sent: self.states_sent,
            commands_received: self.commands_received,
            commands_accepted: v.accepted(),
            rejected: v.counts().into(),
            requests: self.requests,
            watchdog_trips: self.watchdog_trips,
            safe_cycles: self.safe_cycles,
            sense_to_actuate: HistDump::of(self.sense_to_actuate.cum()),
            out_of_step: self.out_of_step,
            first_out_of_step: self.first_out_of_step,
        }
    }
}

impl<M, I, O, St> Work for Plant<M, I, O, St>
where
    M: PlantModel,
    I: Inbox<M::Command>,
    O: Outbox<M::State>,
    St: Outbox<DeviceStatusSample>,
{
    fn before_start(&mut self, now_ns: u64) {
        self.drain(now_ns);
        self.heartbeat(now_ns);
        if now_ns >= self.next_idle_state_ns {
            self.next_idle_state_ns = now_ns.saturating_add(IDLE_STATE_PERIOD_NS);
            let s = self.model.at_rest();
            self.publish_state(s, now_ns);
        }
    }

    fn on_start(&mut self, _start: &Start, now_ns: u64) {
        // The watchdog counts from the start, not from the activation.
        self.heard_ns = now_ns;
        self.loop_from_ns = now_ns;
    }

    #[inline]
    fn on_wake<C: Clock>(&mut self, ctx: &mut Ctx<'_, C>) {
        let now = ctx.woke_ns;
        self.fresh = 0;
        self.drain(now);
        if let Some(step) = ctx.step {
            let active = self.lifecycle == Lifecycle::Active;
            // In step with its side: exactly one new command, computed from
            // the state this plant published last cycle. None (the side's
            // step came after this cycle, or was missed) or two (this cycle
            // came after the side's next step) means a step of the side
            // read a state a cycle older or newer than in lockstep.
            let answers = self.newest.as_ref().map(|c| M::header(c).2);
            let in_step = self.fresh == 1 && answers == Some(self.published_ns);
            if active && !in_step {
                self.out_of_step += 1;
                self.first_out_of_step.get_or_insert(step.index);
            }
            let stale =
                now.saturating_sub(self.heard_ns) > self.timeout_ns || self.newest.is_none();
            let safe = !active || stale;
            if active && safe {
                self.safe_cycles += 1;
                if !self.safe {
                    self.watchdog_trips += 1;
                }
            }
            self.safe = safe;
            let s = self.model.sense(step.t_s, step.dt_s);
            self.publish_state(s, ctx.clock.now_ns());
            let cmd = if safe { None } else { self.newest.as_ref() };
            self.model.actuate(cmd, step.dt_s);
        }
        self.heartbeat(now);
    }

    fn state(&self) -> ProcState {
        if self.safe && self.lifecycle == Lifecycle::Active {
            ProcState::SafeState
        } else {
            ProcState::Running
        }
    }

    fn rejected(&self) -> u64 {
        self.validator.validator().counts().total()
    }

    fn counters(&self) -> Counters {
        Counters::default()
    }

    fn hists_mut(&mut self) -> Vec<&mut Hist> {
        vec![&mut self.sense_to_actuate]
    }

    fn connect(&mut self) {
        self.ports.command.connect();
        self.ports.state.connect();
        self.ports.status.connect();
    }
}

#[cfg(test)]
mod tests;
