//! A rogue publisher on the shim → slave service sends NaN, infinite,
//! out-of-range and backwards-sequence commands: the slave drops and counts
//! each one, and none reaches its step (the telemetry never shows them).

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

mod runtime_util;
use runtime_util::*;

use protocol::{CommandSample, Role, SERVICE_SHIM_TO_SLAVE, ServiceQos};

#[test]
fn rogue_commands_are_rejected_and_never_used() {
    let dir = scratch("rogue");
    let config = det_config(&dir, 3.0, &[]);
    let out = dir.join("out");
    let namespace = ns("rogue");
    let watcher = Watcher::new(&namespace);
    let run = spawn_run(&config, &out, &namespace, "ptdpc");
    // Slave running and past the 0.1 s link delay (its validator has seen
    // sequence numbers in the hundreds by step 3).
    watcher.running(Role::Slave, 3);
    let node = protocol::make_node(&namespace, "rogue").unwrap();
    let rogue = protocol::open_publisher::<CommandSample>(
        &node,
        &namespace,
        SERVICE_SHIM_TO_SLAVE,
        &ServiceQos::DATA,
    )
    .unwrap();
    let base = CommandSample {
        seq: u64::MAX / 2,
        t_send_ns: 1,
        pc_mode: 1,
        ..Default::default()
    };
    let mut sent = 0;
    for i in 0..5u64 {
        let bad = [
            CommandSample {
                x_m_rad: f64::NAN,
                seq: base.seq + i,
                ..base
            },
            CommandSample {
                v_m_rad_s: f64::INFINITY,
                seq: base.seq + i,
                ..base
            },
            CommandSample {
                x_m_rad: 1.0e9,
                seq: base.seq + i,
                ..base
            },
            // Valid values but an old sequence number: a replay.
            CommandSample {
                x_m_rad: 3.0,
                seq: 1 + i,
                ..base
            },
        ];
        for s in bad {
            assert!(rogue.send_copy(s).unwrap() >= 1, "slave not connected");
            sent += 1;
        }
    }
    assert_eq!(sent, 20);
    let o = wait_output(run);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stdout));

    let r = report(&out);
    let hop = &r["runs"][0]["timing"]["hops"]["shim_to_slave"];
    assert_eq!(hop["rejected"], 20, "{hop}");
    assert_eq!(hop["rejects"]["non_finite"], 10, "{hop}");
    assert_eq!(hop["rejects"]["out_of_range"], 5, "{hop}");
    assert_eq!(hop["rejects"]["seq_backwards"], 5, "{hop}");
    // Every legitimate command still got through.
    assert_eq!(hop["delivered"], hop["sent"], "{hop}");

    // No step saw a rogue value: the commanded angle stays within the
    // swerve (0.25 rad × 2/3), finite everywhere.
    let (h, rows) = csv_rows(&out.join("ptdpc/slave.csv"));
    let x = col(&h, "x_sc_without_pc_rad");
    assert!(!rows.is_empty());
    for row in &rows {
        assert!(row.iter().all(|v| v.is_finite()), "{row:?}");
        assert!(row[x].abs() < 0.3, "rogue angle reached the slave: {row:?}");
    }
}
