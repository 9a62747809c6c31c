//! Hardware in the loop: the wheel and the vehicle as device processes
//! (`telepass run --hil` starts `telepass plant` for each), and a rogue
//! device played by this test on the real services.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use protocol::device::state_flags;
use protocol::{
    DeviceKind, DeviceStatusSample, Lifecycle, Role, ServiceQos, WheelCommandSample,
    WheelStateSample, open_publisher, open_subscriber, publish,
};
use serde_json::Value;
use testkit::*;

/// One HIL test at a time: each runs five or six real-time processes, and
/// four at once on two cores starve the plants (measured in CI: the
/// in-process comparison 6 % off, the kill's safe state from a starvation
/// stretch before it), which tests the machine's load, not the runtime.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    SERIAL
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

fn result(out: &std::path::Path, pc: &str, file: &str) -> Value {
    let path = out.join(pc).join("processes").join(file);
    serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap()
}

/// Against the same run with the models inside the sides. The plants run
/// the same models on the run's timeline, so what differs is the device's
/// one-step I/O delay: the wheel is sensed at one master step and its
/// state used at the next, its torque computed there and applied from the
/// plant's next cycle. Undisturbed, the master's rows lag by one step of
/// wheel motion, v_max · dt (0.13 mrad here), and the delayed torque moves
/// the trajectory a little more: measured 0.19 mrad (off) and 0.50 mrad
/// (ptdpc) on an idle machine. A plant cycle delayed past the master's
/// next step makes it a two-step delay now and then: with four such tests
/// on two cores 6.0 mrad, under the whole CI suite 12.9 mrad. Against the
/// in-process run the trace's largest difference is printed, and what is
/// asserted is the metrics within runtime_vs_sim's ±5 % (measured 0.1–1 %),
/// every sample taken, and the safe state only where a starved plant
/// missed its deadline; the pointwise bound, the one-cycle delay exactly,
/// is `a_wheel_plant_run_is_its_in_process_twin_bit_for_bit` below.
#[test]
fn a_hil_run_matches_the_in_process_run() {
    let _serial = one_at_a_time();
    let dir = scratch("hil_match");
    let config = det_config(&dir, 3.0, &[]);
    let runs: Vec<_> = [("inproc", false), ("hil", true)]
        .into_iter()
        .map(|(name, hil)| {
            let out = dir.join(name);
            let namespace = ns(&format!("hil_match_{name}"));
            // Both of the preset's modes (off, ptdpc): no --pc.
            let mut args = vec![
                "run",
                "--config",
                config.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
                "--namespace",
                &namespace,
            ];
            if hil {
                args.push("--hil");
            }
            let o = telepass(&args);
            assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
            assert!(leftovers(&namespace).is_empty());
            out
        })
        .collect();
    let (inproc, hil) = (&runs[0], &runs[1]);
    for pc in ["off", "ptdpc"] {
        let (h, a) = csv_rows(&inproc.join(pc).join("master.csv"));
        let (_, b) = csv_rows(&hil.join(pc).join("master.csv"));
        let (x, wd) = (col(&h, "x_m_rad"), col(&h, "watchdog"));
        assert!(b.len() >= 2900, "{pc}: {} master rows", b.len());
        let worst = a
            .iter()
            .zip(&b)
            .map(|(p, q)| (p[x] - q[x]).abs())
            .fold(0.0, f64::max);
        println!("{pc}: x_m differs from the in-process run by at most {worst} rad");
        // No link watchdog ever; the device's safe state only where the
        // plant missed its deadline by the device timeout (a starved
        // plant: the side is right to stop), and then the rows and the
        // side's account agree.
        let bits = |bit: u8| b.iter().filter(|r| (r[wd] as u8) & bit != 0).count();
        let device_stale = bits(teleop::hardware::DEVICE_STALE);
        assert_eq!(bits(teleop::hardware::LINK_STALE), 0, "{pc}: link watchdog");
        assert!(
            device_stale * 20 <= b.len(),
            "{pc}: {device_stale} stale rows"
        );
        // The plants took every command and the sides every state.
        let wheel = result(hil, pc, "wheel-0.json");
        let plant = &wheel["plant"];
        assert_eq!(plant["rejected"]["non_finite"], 0);
        assert!(
            plant["commands_accepted"].as_u64().unwrap() >= 2900,
            "{plant}"
        );
        assert!(
            plant["sense_to_actuate"]["percentiles_us"]["count"]
                .as_u64()
                .unwrap()
                >= 2900
        );
        let master = result(hil, pc, "master-0.json");
        let device = &master["device"];
        assert_eq!(device["device"], "wheel");
        assert_eq!(device["stale_steps"], device_stale as u64, "{device}");
        assert_eq!(device["states_received"], device["states_accepted"]);
        // Every process of the hil run, devices and plants alike, runs
        // its steady state without an allocation or a page fault of its own.
        for role in ["master", "slave", "wheel", "vehicle", "shim"] {
            let r = result(hil, pc, &format!("{role}-0.json"));
            for key in ["steady_state_allocs", "steady_state_system_allocs"] {
                assert_eq!(r[key], 0, "{pc} {role} {key}");
            }
            assert_eq!(r["steady_state_minor_faults"], 0, "{pc} {role}");
        }
        let vehicle = result(hil, pc, "slave-0.json")["device"].clone();
        assert!(vehicle["stale_steps"].as_u64().unwrap() <= 1, "{vehicle}");
    }
    let (ra, rb) = (report(inproc), report(hil));
    for (p, q) in ra["runs"]
        .as_array()
        .unwrap()
        .iter()
        .zip(rb["runs"].as_array().unwrap())
    {
        for key in ["human_effort_nms", "iae_command_rad_s", "iae_actual_rad_s"] {
            let (a, b) = (p[key].as_f64().unwrap(), q[key].as_f64().unwrap());
            assert!(
                (b - a).abs() <= 0.05 * a.abs(),
                "{} {key}: {a} vs {b}",
                p["pc"]
            );
        }
    }
}

/// kill -9 of the wheel plant: within `runtime.device_timeout_s` the
/// master has no valid state and holds its safe state (no torque; the
/// row's watchdog bit 1); the supervisor restarts the plant, whose new
/// pid resets the master's validation, and the first command activates it
/// again: the master leaves its safe state.
#[test]
fn a_killed_wheel_plant_puts_the_master_safe_until_it_is_back() {
    let _serial = one_at_a_time();
    let dir = scratch("hil_kill_plant");
    let config = det_config(&dir, 4.0, &[]);
    let out = dir.join("out");
    let namespace = ns("hil_kill_plant");
    let watcher = Watcher::new(&namespace);
    let run = spawn_run_with(&config, &out, &namespace, "ptdpc", &["--hil"]);
    let start_at = start_at_ns(watcher.node(), &namespace);
    let victim = watcher.running(Role::Wheel, 1);
    sleep_until_mono(start_at + 1_500_000_000);
    signal(victim.pid, libc::SIGKILL);
    let killed_s = (rt::now_ns() - start_at) as f64 * 1e-9;
    drop(watcher);
    let o = wait_output(run);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stdout));
    let report = report(&out);
    let faults = report["faults"].as_array().unwrap();
    assert_eq!(faults.len(), 1, "{faults:?}");
    assert_eq!(faults[0]["process"], "wheel");
    let (h, rows) = csv_rows(&out.join("ptdpc/master.csv"));
    let (t, wd) = (col(&h, "t_s"), col(&h, "watchdog"));
    let device_stale = |r: &Vec<f64>| (r[wd] as u8) & teleop::hardware::DEVICE_STALE != 0;
    let first = rows.iter().find(|r| device_stale(r)).unwrap();
    let timeout_s = 0.05; // runtime.device_timeout_s, the default
    assert!(
        first[t] > killed_s - 0.01 && first[t] <= killed_s + timeout_s + 0.002,
        "killed at {killed_s} s, safe from {} s",
        first[t]
    );
    let last = rows.iter().rev().find(|r| device_stale(r)).unwrap();
    assert!(last[t] < 3.9, "the master never left its safe state");
    assert!(!device_stale(rows.last().unwrap()));
    let master = result(&out, "ptdpc", "master-0.json");
    assert_eq!(master["device"]["stale_trips"], 1, "{}", master["device"]);
    assert_eq!(master["device"]["driver_pids"].as_array().unwrap().len(), 2);
    assert!(leftovers(&namespace).is_empty());
}

/// kill -9 of the master: the plant's own watchdog (`[hardware]
/// wheel_command_timeout_s`, 50 ms) puts the motor at zero torque; this
/// test reads the plant's state service and times it from the kill.
#[test]
fn a_killed_master_leaves_the_wheel_without_torque_within_the_plants_timeout() {
    let _serial = one_at_a_time();
    let dir = scratch("hil_kill_master");
    let config = det_config(&dir, 4.0, &[]);
    let out = dir.join("out");
    let namespace = ns("hil_kill_master");
    let watcher = Watcher::new(&namespace);
    let run = spawn_run_with(&config, &out, &namespace, "ptdpc", &["--hil"]);
    let states = open_subscriber::<WheelStateSample>(
        watcher.node(),
        &namespace,
        DeviceKind::Wheel.state_service(),
        &ServiceQos::DATA,
    )
    .unwrap();
    let start_at = start_at_ns(watcher.node(), &namespace);
    let victim = watcher.running(Role::Master, 1);
    sleep_until_mono(start_at + 1_500_000_000);
    while let Ok(Some(_)) = states.receive() {}
    signal(victim.pid, libc::SIGKILL);
    let killed_ns = rt::now_ns();
    let mut safe_after_s = None;
    let began = Instant::now();
    while safe_after_s.is_none() && began.elapsed() < Duration::from_secs(2) {
        while let Ok(Some(s)) = states.receive() {
            let s = *s.payload();
            let safe = s.flags & state_flags::DEVICE_SAFE != 0;
            if s.stamp_ns > killed_ns && safe && s.motor_torque_nm == 0.0 {
                safe_after_s = Some((s.stamp_ns - killed_ns) as f64 * 1e-9);
                break;
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    drop(states);
    drop(watcher);
    let o = wait_output(run);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stdout));
    let safe_after_s = safe_after_s.expect("the wheel never went safe after the master's kill");
    // Its timeout, plus the cycle that notices it (1 ms) and scheduling.
    assert!(
        safe_after_s <= 0.05 + 0.005,
        "safe {safe_after_s} s after the kill"
    );
    let wheel = result(&out, "ptdpc", "wheel-0.json");
    assert!(wheel["plant"]["watchdog_trips"].as_u64().unwrap() >= 1);
    assert!(leftovers(&namespace).is_empty());
}

/// This test is the wheel device: active, answering with states of which
/// some are garbage (NaN, out of range, a replayed and a backwards seq, a
/// clock gone back). Every bad one is rejected and counted by the master,
/// and every command it receives is finite and within the motor's limit.
#[test]
fn a_rogue_wheel_device_is_rejected_and_the_commands_stay_bounded() {
    let _serial = one_at_a_time();
    let dir = scratch("hil_rogue");
    let config = det_config(&dir, 2.0, &[]);
    let mut text = std::fs::read_to_string(&config).unwrap();
    text.push_str("\n[hardware]\nwheel = \"device\"\n");
    std::fs::write(&config, text).unwrap();
    let out = dir.join("out");
    let namespace = ns("hil_rogue");
    let watcher = Watcher::new(&namespace);
    let node = watcher.node();
    let state = open_publisher::<WheelStateSample>(
        node,
        &namespace,
        DeviceKind::Wheel.state_service(),
        &ServiceQos::DATA,
    )
    .unwrap();
    let status = open_publisher::<DeviceStatusSample>(
        node,
        &namespace,
        DeviceKind::Wheel.status_service(),
        &ServiceQos::STATUS,
    )
    .unwrap();
    let commands = open_subscriber::<WheelCommandSample>(
        node,
        &namespace,
        DeviceKind::Wheel.command_service(),
        &ServiceQos::DATA,
    )
    .unwrap();
    let run = spawn_run_with(&config, &out, &namespace, "ptdpc", &[]);
    let (mut seq, mut sent_bad, mut received) = (0u64, [0u64; 4], Vec::new());
    let began = Instant::now();
    let mut activated = false;
    let mut last_status = Instant::now() - Duration::from_secs(1);
    let mut last_command = Instant::now();
    // Until the run is over: its end is its duration after the start.
    while began.elapsed() < Duration::from_secs(30) {
        if last_status.elapsed() >= Duration::from_millis(20) {
            publish(
                &status,
                DeviceStatusSample {
                    t_ns: rt::now_ns(),
                    pid: std::process::id(),
                    device: DeviceKind::Wheel.to_wire(),
                    lifecycle: Lifecycle::Active.to_wire(),
                    ..DeviceStatusSample::default()
                },
            );
            last_status = Instant::now();
        }
        while let Ok(Some(c)) = commands.receive() {
            let c = *c.payload();
            activated |= c.seq == 0 && c.request == Lifecycle::Active.to_wire();
            if c.seq > 0 {
                received.push(c.motor_torque_nm);
                last_command = Instant::now();
            }
        }
        // States only while the master's loop commands: every one is then
        // read (a backlog before the start could overflow the buffer).
        if !received.is_empty() {
            seq += 1;
            let mut s = WheelStateSample {
                seq,
                stamp_ns: rt::now_ns(),
                x_rad: 0.01 * (seq % 100) as f64,
                v_rad_s: 0.1,
                ..WheelStateSample::default()
            };
            // One bad sample in ten, of four kinds in turn.
            if seq % 10 == 5 {
                let kind = (seq / 10 % 4) as usize;
                match kind {
                    0 => s.x_rad = f64::NAN,
                    1 => s.v_rad_s = 1e6,
                    2 => s.seq = seq - 1, // replayed
                    _ => s.stamp_ns = 1,  // the clock went back
                }
                sent_bad[kind] += 1;
            }
            publish(&state, s);
        }
        std::thread::sleep(Duration::from_millis(1));
        // The master's loop is over (no command for 0.2 s, 200 steps): what
        // is sent now is read by no one.
        if !received.is_empty() && last_command.elapsed() > Duration::from_millis(200) {
            break;
        }
    }
    drop((state, status, commands));
    drop(watcher);
    let o = wait_output(run);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(activated, "the master never asked for active");
    assert!(received.len() >= 1500, "{} commands", received.len());
    assert!(received.iter().all(|t| t.is_finite() && t.abs() <= 5.2));
    let device = result(&out, "ptdpc", "master-0.json")["device"].clone();
    // Every bad state the master read is counted by its reason; those sent
    // in the last 0.2 s (at most 200, one bad in ten, four kinds in turn:
    // at most 6 of a kind) may have come after the master's last step.
    let r = &device["rejected"];
    for (key, sent) in ["non_finite", "out_of_range", "duplicate", "seq_backwards"]
        .iter()
        .zip(sent_bad)
    {
        let got = r[key].as_u64().unwrap();
        assert!(
            sent >= 10 && (sent - 6..=sent).contains(&got),
            "{key}: sent {sent}, {device}"
        );
    }
    assert!(leftovers(&namespace).is_empty());
}

/// A recording of a --hil run replays: the sides' rows hold the readings
/// their steps used (the devices' states), and every other column is
/// computed again from them and the samples the lanes received, bit for
/// bit (`replay::recorded`). A model in the device's place would diverge:
/// the same recording replayed with `[hardware] wheel = "model"` in its
/// config is what the old refusal guarded against.
#[test]
fn a_hil_recording_replays_bit_for_bit() {
    let _serial = one_at_a_time();
    let dir = scratch("hil_replay");
    let config = det_config(&dir, 1.0, &[]);
    let out = dir.join("out");
    let file = dir.join("run.mcap");
    let namespace = ns("hil_replay");
    let o = run_with(
        &config,
        &out,
        &namespace,
        "ptdpc",
        &["--hil", "--record", file.to_str().unwrap()],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // The resolved config the processes recorded says what ran.
    let master = result(&out, "ptdpc", "master-0.json");
    assert_eq!(master["device"]["device"], "wheel");
    let r = telepass(&["replay", file.to_str().unwrap()]);
    let said = String::from_utf8_lossy(&r.stdout);
    assert!(
        r.status.success(),
        "{said}{}",
        String::from_utf8_lossy(&r.stderr)
    );
    // Both sides re-run: a 1 s run at 1 kHz and 5 Hz.
    let verdict = said
        .lines()
        .find_map(|l| l.split_once("replay matches: "))
        .map(|(_, v)| v.to_string())
        .unwrap_or_else(|| panic!("no verdict:\n{said}"));
    let count = |what: &str| -> u64 {
        verdict
            .split(", ")
            .find_map(|p| p.strip_suffix(what))
            .and_then(|n| n.trim().parse().ok())
            .unwrap_or(0)
    };
    eprintln!("replay: {verdict}");
    // Every row the run wrote is replayed (a loaded machine misses steps:
    // 742 of 1000 were written once beside stress-ng, a 32 ms stall).
    let written = |role: &str| {
        result(&out, "ptdpc", &format!("{role}-0.json"))["rows"]["written"]
            .as_u64()
            .unwrap()
    };
    assert_eq!(count(" master rows"), written("master"), "{verdict}");
    assert_eq!(count(" slave rows"), written("slave"), "{verdict}");
    assert!(
        count(" master rows") >= 500 && count(" slave rows") >= 2,
        "{verdict}"
    );
    assert!(leftovers(&namespace).is_empty());
}

/// One device per namespace: a second wheel plant beside a waiting one is
/// refused before it publishes a state, naming the service, and the first
/// is untouched (its heartbeat goes on).
#[test]
fn a_second_wheel_device_in_a_namespace_is_refused() {
    let _serial = one_at_a_time();
    let dir = scratch("hil_two_plants");
    let config = det_config(&dir, 2.0, &[]);
    let namespace = ns("hil_two_plants");
    let watcher = Watcher::new(&namespace);
    let plant = |incarnation: &str| {
        Command::new(bin())
            .args(["plant", "--role", "wheel", "--namespace", &namespace])
            .arg("--config")
            .arg(&config)
            .arg("--result-dir")
            .arg(dir.path().join(incarnation))
            .args(["--incarnation", incarnation])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
    let first = KillOnDrop(Some(plant("0")));
    let first_beat = watcher.wait_for(Role::Wheel, Duration::from_secs(30), |_| true);
    // Refused at once: a plant that went on would wait for a start.
    let mut second = KillOnDrop(Some(plant("1")));
    let began = Instant::now();
    while second.0.as_mut().unwrap().try_wait().unwrap().is_none() {
        assert!(
            began.elapsed() < Duration::from_secs(15),
            "the second plant was not refused"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    let second = second.wait();
    let said = String::from_utf8_lossy(&second.stderr);
    assert!(!second.status.success(), "the second plant ran:\n{said}");
    assert!(
        said.contains("device/wheel/state already has 1 other publisher(s)"),
        "{said}"
    );
    // The first still beats, from its own pid.
    let later = watcher.wait_for(Role::Wheel, Duration::from_secs(5), |st| {
        st.t_ns > first_beat.t_ns + 100_000_000
    });
    assert_eq!(later.pid, first_beat.pid);
    drop(first);
    drop(watcher);
    assert!(leftovers(&namespace).is_empty());
}

/// The one-step I/O delay, exactly: a run whose wheel is `telepass plant`
/// and the same run with the wheel's model read one cycle late in process
/// (`[hardware] wheel = "model_late"`: `teleop::hardware::OneCycleLate`)
/// are one computation while every plant cycle lands between two master
/// steps: the plant's cycle k senses the wheel moved under the torque it
/// applied since cycle k-1, the master reads that state at step k+1, and
/// the torque it writes there the plant applies from cycle k+1. Their
/// master rows are then equal bit for bit. A cycle that came late (the
/// plant's state after the next master step, the master's command after
/// the plant's next cycle, or a missed step) gives a step an older or newer
/// state, and from there the runs may part: no row before the first cycle
/// the plant counts out of step may differ. A late cycle while the torque
/// is still zero (before the first feedback) changes nothing, so one need
/// not part them.
#[test]
fn a_wheel_plant_run_is_its_in_process_twin_bit_for_bit() {
    let _serial = one_at_a_time();
    let dir = scratch("hil_twin");
    let base = std::fs::read_to_string(det_config(&dir, 3.0, &[])).unwrap();
    let write = |name: &str, wheel: &str| {
        let path = dir.join(format!("{name}.toml"));
        std::fs::write(&path, format!("{base}\n[hardware]\nwheel = \"{wheel}\"\n")).unwrap();
        path
    };
    let (twin_cfg, plant_cfg) = (write("twin", "model_late"), write("plant", "device"));
    let twin_ns = ns("hil_twin_a");
    let o = run_with(&twin_cfg, &dir.join("twin"), &twin_ns, "ptdpc", &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // The wheel as its own process, started first; the run waits for it.
    let plant_ns = ns("hil_twin_b");
    let plant = KillOnDrop(Some(
        Command::new(bin())
            .args(["plant", "--role", "wheel", "--namespace", &plant_ns])
            .arg("--config")
            .arg(&plant_cfg)
            .arg("--result-dir")
            .arg(dir.join("wheel"))
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    ));
    let o = run_with(&plant_cfg, &dir.join("hil"), &plant_ns, "ptdpc", &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let p = plant.wait();
    assert!(p.status.success(), "{}", String::from_utf8_lossy(&p.stderr));
    let (h, a) = csv_rows(&dir.join("twin/ptdpc/master.csv"));
    let (h2, b) = csv_rows(&dir.join("hil/ptdpc/master.csv"));
    assert_eq!(h, h2);
    // 3 s at 1 kHz, less what a loaded machine made either master miss.
    assert!(
        a.len() >= 1500 && b.len() >= 1500,
        "{} / {} rows",
        a.len(),
        b.len()
    );
    let same = |p: &[f64], q: &[f64]| p.iter().zip(q).all(|(x, y)| x.to_bits() == y.to_bits());
    let first_apart = a.iter().zip(&b).position(|(p, q)| !same(p, q));
    // The plant's own account says where the lockstep broke first: the
    // first cycle (step index, the master's row) that did not take exactly
    // one command computed from the state it published the cycle before.
    // Cycle k out of step means master step k read a state one cycle newer
    // (its command missed cycle k) or step k+1 one older (cycle k came
    // after it): the rows before k are one computation.
    let wheel: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("wheel/wheel-0.json")).unwrap())
            .unwrap();
    let plant = &wheel["plant"];
    let out_of_step = plant["out_of_step"].as_u64().unwrap();
    let first_late = plant["first_out_of_step"].as_u64();
    let n = a.len().min(b.len());
    if let Some(k) = first_apart {
        let cols: Vec<String> = h
            .iter()
            .enumerate()
            .filter(|(i, _)| a[k][*i].to_bits() != b[k][*i].to_bits())
            .map(|(i, name)| format!("{name} {} vs {}", a[k][i], b[k][i]))
            .collect();
        eprintln!("first difference, row {k}: {}", cols.join(", "));
    }
    eprintln!(
        "twin vs plant: rows 0..{} of {n} equal bit for bit; plant cycles out of step \
         {out_of_step}, the first at step {first_late:?}; sensing → actuation {}",
        first_apart.unwrap_or(n),
        plant["sense_to_actuate"]["percentiles_us"]
    );
    // A step either master missed shows as the rows' t_s apart (its row is
    // the next step's): the in-process twin has no plant to count it.
    let t_col = h.iter().position(|c| c == "t_s").unwrap();
    let first_missed = a.iter().zip(&b).position(|(p, q)| p[t_col] != q[t_col]);
    if let Some(k) = first_apart {
        assert!(
            first_late.is_some_and(|late| late as usize <= k) || first_missed == Some(k),
            "the runs part at row {k} though the plant and the master were in lockstep until \
             step {first_late:?} and no step was missed before it"
        );
    }
    assert!(leftovers(&twin_ns).is_empty() && leftovers(&plant_ns).is_empty());
}
