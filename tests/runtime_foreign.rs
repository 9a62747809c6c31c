//! A foreign subscriber, written only against the documented wire layout
//! (protocol/LAYOUT.md: type name, field order, offsets), reads live
//! command samples from a running master. It does not use
//! `protocol::CommandSample`, as a C++ or Python client would not.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use testkit::*;

use iceoryx2::prelude::{NodeBuilder, ServiceName, ZeroCopySend, ipc};
use protocol::Role;
use std::time::{Duration, Instant};

/// `telepass::CommandSample::v1`, 72 bytes, align 8, as LAYOUT.md documents it.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
struct ForeignCommand {
    seq: u64,
    t_send_ns: u64,
    x_m_rad: f64,
    v_m_rad_s: f64,
    energy_in_j: f64,
    shim_rx_ns: u64,
    shim_tx_ns: u64,
    requested_delay_ns: u64,
    pc_mode: u32,
    flags: u32,
}

// SAFETY: plain old data with the documented layout (asserted below); the
// type name is the documented versioned name, so iceoryx2 matches the service.
unsafe impl ZeroCopySend for ForeignCommand {
    unsafe fn type_name() -> &'static str {
        "telepass::CommandSample::v1"
    }
}

#[test]
fn foreign_subscriber_reads_live_commands() {
    assert_eq!(size_of::<ForeignCommand>(), 72);
    assert_eq!(std::mem::offset_of!(ForeignCommand, pc_mode), 64);

    let dir = scratch("foreign");
    let config = det_config(&dir, 3.0, &[]);
    let namespace = ns("foreign");
    let watcher = Watcher::new(&namespace);
    let run = spawn_run(&config, &dir.join("out"), &namespace, "ptdpc");
    watcher.running(Role::Master, 100);

    // Only the documented pieces: the namespace's iceoryx2 config (prefix),
    // `{namespace}/command/master_to_shim`, the type name and the layout.
    let config = protocol::ipc_config(&namespace).unwrap();
    let node = NodeBuilder::new()
        .config(&config)
        .create::<ipc::Service>()
        .unwrap();
    let name = ServiceName::new(&format!("{namespace}/command/master_to_shim")).unwrap();
    let service = node
        .service_builder(&name)
        .publish_subscribe::<ForeignCommand>()
        .open()
        .unwrap();
    let sub = service
        .subscriber_builder()
        .buffer_size(64)
        .create()
        .unwrap();

    let mut got: Vec<(ForeignCommand, u64)> = Vec::new();
    let began = Instant::now();
    while got.len() < 200 {
        while let Some(s) = sub.receive().unwrap() {
            got.push((*s.payload(), now_ns()));
        }
        assert!(
            began.elapsed() < Duration::from_secs(10),
            "only {} samples",
            got.len()
        );
        std::thread::sleep(Duration::from_millis(1));
    }
    drop(sub);
    let o = wait_output(run);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stdout));

    for w in got.windows(2) {
        assert!(
            w[1].0.seq > w[0].0.seq,
            "seq {} then {}",
            w[0].0.seq,
            w[1].0.seq
        );
        assert!(w[1].0.t_send_ns > w[0].0.t_send_ns);
    }
    // A 1 kHz stream: consecutive sequence numbers are 1 ms apart on average.
    let (first, last) = (&got[0].0, &got[got.len() - 1].0);
    let span_ms = (last.t_send_ns - first.t_send_ns) as f64 * 1e-6;
    let per_seq = span_ms / (last.seq - first.seq) as f64;
    assert!((per_seq - 1.0).abs() < 0.05, "{per_seq} ms per sample");
    for (c, rx_ns) in &got {
        assert!(c.t_send_ns <= *rx_ns, "sent in the future");
        assert!(c.x_m_rad.is_finite() && c.x_m_rad.abs() < 1.0, "{c:?}");
        assert!(c.v_m_rad_s.is_finite(), "{c:?}");
        assert_eq!(c.pc_mode, 1, "ptdpc on the wire");
        // Straight from the master: no shim stamps yet.
        assert_eq!(
            (c.shim_rx_ns, c.shim_tx_ns, c.requested_delay_ns),
            (0, 0, 0)
        );
    }
    // The wheel moves (the operator follows the swerve).
    assert!(got.iter().any(|(c, _)| c.x_m_rad.abs() > 1e-4));
}
