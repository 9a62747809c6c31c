//! Rogue publishers on both receiving hops at once (shim → master feedback
//! and shim → slave commands) write NaN, infinities, huge values and
//! plausible values under sequence numbers that jump backwards. Every one is
//! counted in the hop's `rejected`, per reason, and none reaches an actuator:
//! the master's held feedback force and the slave's commanded angle never
//! show them.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use testkit::*;

use protocol::{
    CommandSample, FeedbackSample, Role, SERVICE_SHIM_TO_MASTER, SERVICE_SHIM_TO_SLAVE, ServiceQos,
};

/// Above any legitimate sequence number, so a wrongly accepted rogue sample
/// would also make every later legitimate one "backwards" (and show up).
const HIGH_SEQ: u64 = u64::MAX / 2;

#[test]
fn garbage_on_master_and_slave_hops_is_counted_and_never_used() {
    let dir = scratch("rogue2");
    let config = det_config(&dir, 3.0, &[]);
    let out = dir.join("out");
    let namespace = ns("rogue2");
    let watcher = Watcher::new(&namespace);
    let run = spawn_run(&config, &out, &namespace, "ptdpc");
    // Both receivers running and past the 0.1 s link delay.
    watcher.running(Role::Slave, 3);
    watcher.running(Role::Master, 700);
    let node = protocol::make_node(&namespace, "rogue2").unwrap();
    let fb = protocol::open_publisher::<FeedbackSample>(
        &node,
        &namespace,
        SERVICE_SHIM_TO_MASTER,
        &ServiceQos::DATA,
    )
    .unwrap();
    let cmd = protocol::open_publisher::<CommandSample>(
        &node,
        &namespace,
        SERVICE_SHIM_TO_SLAVE,
        &ServiceQos::DATA,
    )
    .unwrap();
    let f0 = FeedbackSample {
        seq: HIGH_SEQ,
        t_send_ns: 1,
        pc_mode: 1,
        ..Default::default()
    };
    let c0 = CommandSample {
        seq: HIGH_SEQ,
        t_send_ns: 1,
        pc_mode: 1,
        ..Default::default()
    };
    for i in 0..5u64 {
        let seq = HIGH_SEQ + i;
        let bad_fb = [
            FeedbackSample {
                f_s_lbf: f64::NAN,
                seq,
                ..f0
            },
            FeedbackSample {
                energy_in_j: f64::NEG_INFINITY,
                seq,
                ..f0
            },
            FeedbackSample {
                f_s_lbf: 1.0e12,
                seq,
                ..f0
            },
            // In range (the load cell reads ±250 lbf) but a replay of a
            // sequence number older than any the master accepted (feedback
            // seq is the slave's step index + 1, still single digits here).
            FeedbackSample {
                f_s_lbf: 290.0,
                seq: 0,
                ..f0
            },
        ];
        for s in bad_fb {
            assert!(fb.send_copy(s).unwrap() >= 1, "master not connected");
        }
        let bad_cmd = [
            CommandSample {
                v_m_rad_s: f64::NAN,
                seq,
                ..c0
            },
            CommandSample {
                x_m_rad: f64::INFINITY,
                seq,
                ..c0
            },
            CommandSample {
                x_m_rad: -1.0e12,
                seq,
                ..c0
            },
            CommandSample {
                x_m_rad: 3.0,
                seq: 1 + i,
                ..c0
            },
        ];
        for s in bad_cmd {
            assert!(cmd.send_copy(s).unwrap() >= 1, "slave not connected");
        }
    }
    // Keep the rogue ports until the run ends: a subscriber drops the queue
    // of a publisher that went away before it drained it.
    let o = wait_output(run);
    drop((fb, cmd, node, watcher));
    // Our node outlived the run, so the supervisor left the namespace to us.
    let c = protocol::cleanup_namespace(&namespace).unwrap();
    assert_eq!(c.remaining_nodes, 0, "{c:?}");
    assert_eq!(leftovers(&namespace), Vec::<std::path::PathBuf>::new());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stdout));

    let r = report(&out);
    for hop in ["shim_to_master", "shim_to_slave"] {
        let h = &r["runs"][0]["timing"]["hops"][hop];
        assert_eq!(h["rejected"], 20, "{hop}: {h}");
        assert_eq!(h["rejects"]["non_finite"], 10, "{hop}: {h}");
        assert_eq!(h["rejects"]["out_of_range"], 5, "{hop}: {h}");
        assert_eq!(h["rejects"]["seq_backwards"], 5, "{hop}: {h}");
        // The legitimate stream was untouched by the rogue one.
        assert_eq!(h["delivered"], h["sent"], "{hop}: {h}");
    }

    // Master: the held feedback force (lbf, before the passivity
    // controller) stays a plausible road force; the 290 lbf replay and the
    // 1e12 never show.
    let (h, rows) = csv_rows(&out.join("ptdpc/master.csv"));
    let f_mc = col(&h, "f_mc");
    assert!(rows.len() > 2500);
    for row in &rows {
        assert!(row.iter().all(|v| v.is_finite()), "{row:?}");
        assert!(
            row[f_mc].abs() < 200.0,
            "rogue force reached the master: {row:?}"
        );
    }
    // Slave: the commanded angle stays within the swerve (0.25 × 2/3 rad).
    let (h, rows) = csv_rows(&out.join("ptdpc/slave.csv"));
    let x = col(&h, "x_sc_without_pc_rad");
    for row in &rows {
        assert!(row.iter().all(|v| v.is_finite()), "{row:?}");
        assert!(row[x].abs() < 0.3, "rogue angle reached the slave: {row:?}");
    }
}
