//! The plant on in-memory ports: lifecycle, validation, its own watchdog.

use super::*;
use crate::mem::{MemInbox, MemOutbox, channel};
use crate::process_loop::StepTick;
use rt::ManualClock;

type Wheel = Plant<
    WheelPlant,
    MemInbox<WheelCommandSample>,
    MemOutbox<WheelStateSample>,
    MemOutbox<DeviceStatusSample>,
>;

struct Rig {
    plant: Wheel,
    commands: MemOutbox<WheelCommandSample>,
    states: MemInbox<WheelStateSample>,
    status: MemInbox<DeviceStatusSample>,
}

fn rig() -> Rig {
    let exp = config::Experiment::embedded("paper").unwrap();
    let (commands, cmd_in) = channel(64);
    let (state_out, states) = channel(4096);
    let (status_out, status) = channel(4096);
    let ports = PlantPorts {
        command: cmd_in,
        state: state_out,
        status: status_out,
    };
    let model = WheelPlant::new(SimWheel::new(&exp).unwrap());
    Rig {
        plant: Plant::new(model, ports, 0.05).unwrap(),
        commands,
        states,
        status,
    }
}

fn request(t_send_ns: u64, lifecycle: Lifecycle) -> WheelCommandSample {
    WheelCommandSample {
        t_send_ns,
        request: lifecycle.to_wire(),
        ..WheelCommandSample::default()
    }
}

fn torque(seq: u64, t_send_ns: u64, nm: f64) -> WheelCommandSample {
    WheelCommandSample {
        seq,
        t_send_ns,
        motor_torque_nm: nm,
        request: Lifecycle::Active.to_wire(),
        ..WheelCommandSample::default()
    }
}

/// One 1 ms cycle at `k` (ms).
fn cycle(plant: &mut Wheel, k: u64) {
    let mut clock = ManualClock::new(k * 1_000_000);
    plant.on_wake(&mut Ctx {
        clock: &mut clock,
        woke_ns: k * 1_000_000,
        start_at_ns: 0,
        step: Some(StepTick {
            index: k,
            deadline_ns: k * 1_000_000,
            t_s: k as f64 * 1e-3,
            dt_s: 1e-3,
            missed: 0,
        }),
    });
}

#[test]
fn inactive_until_asked_then_active_and_says_so() {
    let mut r = rig();
    r.plant.before_start(1);
    assert_eq!(r.status.take_all().last().unwrap().lifecycle, 1);
    assert_eq!(r.states.take_all().len(), 1, "the resting state goes out");
    r.commands.publish(request(5, Lifecycle::Active));
    r.plant.before_start(2);
    assert_eq!(r.plant.lifecycle(), Lifecycle::Active);
    assert_eq!(r.status.take_all().last().unwrap().lifecycle, 2, "at once");
    r.commands.publish(request(6, Lifecycle::Inactive));
    r.plant.before_start(3);
    assert_eq!(r.plant.lifecycle(), Lifecycle::Inactive);
}

#[test]
fn the_torque_is_applied_while_commands_are_fresh_and_zero_after_its_timeout() {
    let mut r = rig();
    r.commands.publish(request(1, Lifecycle::Active));
    r.plant.before_start(0);
    r.plant.on_start(
        &Start {
            run_id: 1,
            start_at_ns: 0,
            duration_ns: 1,
        },
        0,
    );
    for k in 0..100 {
        r.commands.publish(torque(k + 1, k * 1_000_000 + 10, 2.0));
        cycle(&mut r.plant, k);
    }
    let states = r.states.take_all();
    // The state after the first cycle shows the torque the motor applies.
    assert_eq!(states.last().unwrap().motor_torque_nm, 2.0);
    assert_eq!(states.last().unwrap().flags & state_flags::DEVICE_SAFE, 0);
    // Silence: within the timeout the torque stays, past it it is zero.
    for k in 100..200 {
        cycle(&mut r.plant, k);
    }
    let states = r.states.take_all();
    let safe: Vec<_> = states
        .iter()
        .map(|s| s.flags & state_flags::DEVICE_SAFE != 0)
        .collect();
    let first_safe = safe.iter().position(|s| *s).unwrap();
    assert!(
        (49..=52).contains(&first_safe),
        "safe after {first_safe} ms"
    );
    assert!(
        states[first_safe + 1..]
            .iter()
            .all(|s| s.motor_torque_nm == 0.0)
    );
    assert_eq!(r.plant.record().watchdog_trips, 1);
    // A fresh command ends it.
    r.commands.publish(torque(101, 300_000_000, 1.0));
    cycle(&mut r.plant, 200);
    cycle(&mut r.plant, 201);
    assert_eq!(r.states.take_all().last().unwrap().motor_torque_nm, 1.0);
}

#[test]
fn invalid_commands_are_counted_and_never_actuated() {
    let mut r = rig();
    r.commands.publish(request(1, Lifecycle::Active));
    r.plant.before_start(0);
    r.commands.publish(torque(5, 10, 1.0));
    r.commands.publish(torque(6, 11, f64::NAN));
    r.commands.publish(torque(7, 12, 1000.0));
    r.commands.publish(torque(5, 13, 3.0)); // replayed
    r.commands.publish(torque(4, 14, 3.0)); // backwards
    r.commands.publish(torque(8, 9, 3.0)); // the side's clock backwards
    cycle(&mut r.plant, 0);
    cycle(&mut r.plant, 1);
    assert_eq!(r.states.take_all().last().unwrap().motor_torque_nm, 1.0);
    let rec = r.plant.record();
    assert_eq!(
        (rec.commands_received, rec.commands_accepted, rec.requests),
        (7, 1, 1)
    );
    assert_eq!(r.plant.rejected(), 5);
}

#[test]
fn sense_to_actuate_counts_only_states_sensed_in_the_loop() {
    let mut r = rig();
    r.commands.publish(request(1, Lifecycle::Active));
    r.plant.before_start(1_000);
    let resting = r.states.take_all()[0];
    r.plant.on_start(
        &Start {
            run_id: 1,
            start_at_ns: 5_000_000,
            duration_ns: 1,
        },
        5_000_000,
    );
    // The first command answers the resting state sensed before the start:
    // its age is the wait for the start, not the loop's latency.
    r.commands.publish(WheelCommandSample {
        state_stamp_ns: resting.stamp_ns,
        ..torque(1, 10, 0.5)
    });
    cycle(&mut r.plant, 6);
    assert_eq!(r.plant.sense_to_actuate.cum().count(), 0);
    let sensed = *r.states.take_all().last().unwrap();
    r.commands.publish(WheelCommandSample {
        state_stamp_ns: sensed.stamp_ns,
        ..torque(2, 11, 0.5)
    });
    cycle(&mut r.plant, 7);
    assert_eq!(r.plant.sense_to_actuate.cum().count(), 1);
}

#[test]
fn it_leaves_finalized_at_rest() {
    let mut r = rig();
    r.commands.publish(request(1, Lifecycle::Active));
    r.plant.before_start(0);
    r.plant.finalize(10, 1e-3);
    assert_eq!(r.status.take_all().last().unwrap().lifecycle, 3);
    assert_eq!(r.plant.lifecycle(), Lifecycle::Finalized);
}

#[test]
fn a_cycle_without_exactly_one_answer_to_its_last_state_is_out_of_step() {
    let mut r = rig();
    r.commands.publish(request(1, Lifecycle::Active));
    r.plant.before_start(1_000);
    let mut last = r.states.take_all()[0];
    let answer = |last: &WheelStateSample, seq: u64| WheelCommandSample {
        state_stamp_ns: last.stamp_ns,
        ..torque(seq, seq, 0.1)
    };
    // Lockstep: each cycle takes one command, computed from the state the
    // cycle before published.
    for k in 1..=3 {
        r.commands.publish(answer(&last, k));
        cycle(&mut r.plant, k);
        last = *r.states.take_all().last().unwrap();
    }
    assert_eq!(r.plant.record().out_of_step, 0);
    // Cycle 4: no command came (the side's step was late).
    cycle(&mut r.plant, 4);
    last = *r.states.take_all().last().unwrap();
    // Cycle 5: two commands, the second from an older state.
    r.commands.publish(answer(&last, 5));
    r.commands.publish(WheelCommandSample {
        state_stamp_ns: last.stamp_ns - 1_000_000,
        ..torque(6, 6, 0.1)
    });
    cycle(&mut r.plant, 5);
    last = *r.states.take_all().last().unwrap();
    // Cycle 6: one, but it answers a state two cycles old.
    r.commands.publish(WheelCommandSample {
        state_stamp_ns: last.stamp_ns - 1_000_000,
        ..torque(7, 7, 0.1)
    });
    cycle(&mut r.plant, 6);
    last = *r.states.take_all().last().unwrap();
    r.commands.publish(answer(&last, 8));
    cycle(&mut r.plant, 7);
    let rec = r.plant.record();
    assert_eq!((rec.out_of_step, rec.first_out_of_step), (3, Some(4)));
}
