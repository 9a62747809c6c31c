//! The device link on in-memory ports: freshness by run time, validation,
//! the lifecycle, a restarted driver, and what goes out.

use super::*;
use crate::mem::{MemInbox, MemOutbox, channel};

type Wheel = DeviceWheel<
    MemInbox<WheelStateSample>,
    MemOutbox<WheelCommandSample>,
    MemInbox<DeviceStatusSample>,
>;

struct Rig {
    wheel: Wheel,
    states: MemOutbox<WheelStateSample>,
    commands: MemInbox<WheelCommandSample>,
    status: MemOutbox<DeviceStatusSample>,
}

fn rig(timeout_s: f64) -> Rig {
    let (states, state_in) = channel(64);
    let (cmd_out, commands) = channel(64);
    let (status, status_in) = channel(64);
    Rig {
        wheel: DeviceLink::new((state_in, cmd_out, status_in), timeout_s, "t"),
        states,
        commands,
        status,
    }
}

fn status(pid: u32, lifecycle: Lifecycle) -> DeviceStatusSample {
    DeviceStatusSample {
        pid,
        device: DeviceKind::Wheel.to_wire(),
        lifecycle: lifecycle.to_wire(),
        ..DeviceStatusSample::default()
    }
}

fn state(seq: u64, x_rad: f64) -> WheelStateSample {
    WheelStateSample {
        seq,
        stamp_ns: seq * 1000,
        x_rad,
        ..WheelStateSample::default()
    }
}

#[test]
fn a_fresh_valid_state_of_an_active_device_is_read() {
    let mut r = rig(0.05);
    r.status.publish(status(7, Lifecycle::Active));
    r.states.publish(state(1, 0.1));
    r.states.publish(state(2, 0.2));
    let got = r.wheel.read(0.0, 0.001).unwrap();
    assert_eq!(got.x_rad, 0.2, "the newest");
    assert_eq!(got.human_torque_nm, None, "flag bit 0 clear: no rim sensor");
    // Held while fresh, gone once older than the timeout.
    assert_eq!(r.wheel.read(0.05, 0.001).unwrap().x_rad, 0.2);
    assert!(r.wheel.read(0.051, 0.001).is_none());
    let rec = r.wheel.record();
    assert_eq!(
        (rec.states_accepted, rec.stale_steps, rec.stale_trips),
        (2, 1, 1)
    );
}

#[test]
fn nothing_is_read_from_a_device_that_is_not_active() {
    let mut r = rig(0.05);
    r.states.publish(state(1, 0.1));
    assert!(r.wheel.read(0.0, 0.001).is_none(), "no heartbeat yet");
    r.status.publish(status(7, Lifecycle::Inactive));
    r.states.publish(state(2, 0.1));
    assert!(r.wheel.read(0.001, 0.001).is_none(), "inactive");
    r.status.publish(status(7, Lifecycle::Active));
    r.states.publish(state(3, 0.1));
    assert!(r.wheel.read(0.002, 0.001).is_some());
}

#[test]
fn invalid_states_are_counted_and_never_read() {
    let mut r = rig(0.05);
    r.status.publish(status(7, Lifecycle::Active));
    r.states.publish(state(5, 0.1));
    r.states.publish(state(6, f64::NAN));
    r.states.publish(state(7, 10.0));
    r.states.publish(state(5, 0.3)); // replayed
    r.states.publish(state(4, 0.3)); // backwards
    assert_eq!(r.wheel.read(0.0, 0.001).unwrap().x_rad, 0.1);
    let rec = r.wheel.record();
    assert_eq!(rec.states_received, 5);
    assert_eq!(rec.states_accepted, 1);
    let j = rec.rejected;
    assert_eq!(
        (j.non_finite, j.out_of_range, j.duplicate, j.seq_backwards),
        (1, 1, 1, 1)
    );
    assert_eq!(r.wheel.hardware_rejected_total(), 4);
}

#[test]
fn a_restarted_driver_counts_from_one_again() {
    let mut r = rig(0.05);
    r.status.publish(status(7, Lifecycle::Active));
    r.states.publish(state(100, 0.1));
    assert!(r.wheel.read(0.0, 0.001).is_some());
    r.status.publish(status(8, Lifecycle::Active));
    r.states.publish(state(1, 0.2));
    assert_eq!(r.wheel.read(0.001, 0.001).unwrap().x_rad, 0.2);
    assert_eq!(r.wheel.record().driver_pids, vec![7, 8]);
}

#[test]
fn each_write_is_one_command_echoing_the_state_and_asking_for_active() {
    let mut r = rig(0.05);
    r.status.publish(status(7, Lifecycle::Active));
    r.states.publish(state(3, 0.1));
    r.wheel.read(0.0, 0.001);
    assert_eq!(r.wheel.write(1.5, 0.001), 1.5);
    assert_eq!(r.wheel.write(f64::NAN, 0.001), 0.0);
    let c = r.commands.take_all();
    assert_eq!(c.len(), 2);
    assert_eq!((c[0].seq, c[1].seq), (1, 2));
    assert_eq!((c[0].state_seq, c[0].state_stamp_ns), (3, 3000));
    assert_eq!(c[0].motor_torque_nm, 1.5);
    assert_eq!(c[1].motor_torque_nm, 0.0);
    assert!(c[1].t_send_ns > c[0].t_send_ns);
    assert!(c.iter().all(|c| c.request == Lifecycle::Active.to_wire()));
    assert!(c.iter().all(|c| c.flags == 0));
    // Stale: the command says the side is safe.
    r.wheel.read(1.0, 0.001);
    r.wheel.write(0.0, 0.001);
    assert_eq!(r.commands.take_all()[0].flags, command_flags::SAFE_STATE);
}

#[test]
fn activation_asks_until_the_heartbeat_says_active_or_times_out() {
    let mut r = rig(0.05);
    let err = r
        .wheel
        .request_until(
            wheel_request(Lifecycle::Active),
            Lifecycle::Active,
            Duration::from_millis(30),
        )
        .unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("t/device/wheel/status"), "{msg}");
    assert!(msg.contains("telepass plant --role wheel"), "{msg}");
    let asked = r.commands.take_all();
    assert!(!asked.is_empty());
    assert!(
        asked
            .iter()
            .all(|c| c.seq == 0 && c.request == 2 && c.motor_torque_nm == 0.0)
    );
    r.status.publish(status(7, Lifecycle::Active));
    assert!(
        r.wheel
            .request_until(
                wheel_request(Lifecycle::Active),
                Lifecycle::Active,
                Duration::from_millis(30),
            )
            .is_ok()
    );
}

#[test]
fn a_driver_restarted_more_often_than_recorded_still_resets_once_per_restart() {
    let mut r = rig(0.05);
    for pid in 1..=20u32 {
        r.status.publish(status(pid, Lifecycle::Active));
        r.states.publish(state(u64::from(100 - pid), 0.1));
        assert!(
            r.wheel.read(f64::from(pid) * 1e-3, 1e-3).is_some(),
            "pid {pid}"
        );
        // The same driver again: its stream must keep advancing.
        r.status.publish(status(pid, Lifecycle::Active));
        r.states.publish(state(u64::from(100 - pid), 0.1));
        r.wheel.read(f64::from(pid) * 1e-3, 1e-3);
    }
    let rec = r.wheel.record();
    assert_eq!(rec.driver_pids.len(), MAX_PIDS);
    assert_eq!(
        rec.rejected.duplicate, 20,
        "a repeat within one driver is rejected"
    );
}
