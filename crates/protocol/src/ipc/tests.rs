use super::*;
use crate::cleanup::TestNamespace;
use crate::samples::{CommandSample, ControlSample, FeedbackSample};
use crate::services::{Hop, SERVICE_CONTROL};
use iceoryx2::port::update_connections::UpdateConnections;

/// A namespace no other test (or concurrent `cargo test`) uses, cleaned
/// (and checked to be empty) when the guard drops: bind it before the nodes.
fn ns(test: &str) -> TestNamespace {
    TestNamespace::new(format!("tp_test_{}_{test}", std::process::id()))
}

fn bytes_of<T: Copy>(v: &T) -> &[u8] {
    // SAFETY: the sample types are `repr(C)` plain data without padding
    // (checked at compile time), so all bytes are initialised.
    unsafe { core::slice::from_raw_parts((v as *const T).cast::<u8>(), size_of::<T>()) }
}

fn command(seq: u64) -> CommandSample {
    CommandSample {
        seq,
        t_send_ns: 123_456_789,
        x_m_rad: 0.25,
        v_m_rad_s: -1.5,
        energy_in_j: 0.125,
        shim_rx_ns: 11,
        shim_tx_ns: 22,
        requested_delay_ns: 33,
        pc_mode: 2,
        flags: 0b101,
    }
}

#[test]
fn prefix_is_a_valid_distinct_file_name() {
    let a = namespace_prefix("run/a b").unwrap();
    let b = namespace_prefix("run_a_b").unwrap();
    assert!(a.starts_with("tp_run_a_b_"));
    assert_ne!(a, b, "sanitised twins must not collide");
    assert!(FileName::new(a.as_bytes()).is_ok());
    let long = namespace_prefix(&"x".repeat(1000)).unwrap();
    assert!(long.len() <= 3 + 40 + 1 + 16 + 1);
    assert!(matches!(
        namespace_prefix(""),
        Err(ProtocolError::EmptyNamespace)
    ));
    assert_eq!(
        ipc_config("q").unwrap().global.prefix.as_str(),
        namespace_prefix("q").unwrap()
    );
}

#[test]
fn node_has_signal_handling_disabled() {
    let ns = ns("sig");
    let node = make_node(&ns, "sig_node").unwrap();
    assert_eq!(node.signal_handling_mode(), SignalHandlingMode::Disabled);
    let too_long = "n".repeat(NodeName::max_len() + 1);
    assert!(matches!(
        make_node(&ns, &too_long),
        Err(ProtocolError::InvalidNodeName { .. })
    ));
}

#[test]
fn round_trip_identical_bytes() {
    let ns = ns("round_trip");
    let node = make_node(&ns, "rt").unwrap();
    let hop = Hop::MasterToShim.service();
    let publisher = open_publisher::<CommandSample>(&node, &ns, hop, &ServiceQos::DATA).unwrap();
    let subscriber = open_subscriber::<CommandSample>(&node, &ns, hop, &ServiceQos::DATA).unwrap();

    let sent = command(7);
    let sample = publisher.loan_uninit().unwrap().write_payload(sent);
    assert_eq!(sample.send().unwrap(), 1, "one subscriber connected");

    let got = subscriber.receive().unwrap().expect("sample delivered");
    assert_eq!(bytes_of(got.payload()), bytes_of(&sent));
    assert!(subscriber.receive().unwrap().is_none());
}

#[test]
fn buffer_holds_a_burst_in_order() {
    let ns = ns("burst");
    let node = make_node(&ns, "burst").unwrap();
    let hop = Hop::SlaveToShim.service();
    let p = open_publisher::<FeedbackSample>(&node, &ns, hop, &ServiceQos::DATA).unwrap();
    let s = open_subscriber::<FeedbackSample>(&node, &ns, hop, &ServiceQos::DATA).unwrap();
    for seq in 0..DATA_BUFFER as u64 {
        let fb = FeedbackSample {
            seq,
            ..Default::default()
        };
        p.loan_uninit().unwrap().write_payload(fb).send().unwrap();
    }
    let mut expected = 0;
    while let Some(sample) = s.receive().unwrap() {
        assert_eq!(sample.payload().seq, expected);
        expected += 1;
    }
    assert_eq!(expected, DATA_BUFFER as u64, "a 0.5 s stall loses nothing");
}

#[test]
fn second_publisher_can_attach() {
    let ns = ns("rogue");
    let node = make_node(&ns, "rogue").unwrap();
    let hop = Hop::ShimToSlave.service();
    let _legit = open_publisher::<CommandSample>(&node, &ns, hop, &ServiceQos::DATA).unwrap();
    let rogue = open_publisher::<CommandSample>(&node, &ns, hop, &ServiceQos::DATA).unwrap();
    let sub = open_subscriber::<CommandSample>(&node, &ns, hop, &ServiceQos::DATA).unwrap();
    rogue.send_copy(command(1)).unwrap();
    assert_eq!(sub.receive().unwrap().map(|s| s.payload().seq), Some(1));
}

#[test]
fn control_history_reaches_late_subscriber() {
    let ns = ns("control");
    let node = make_node(&ns, "sup").unwrap();
    let p =
        open_publisher::<ControlSample>(&node, &ns, SERVICE_CONTROL, &ServiceQos::CONTROL).unwrap();
    let start = ControlSample {
        run_id: 9,
        command: 1,
        clock_id: 3,
        start_at_ns: 5,
        duration_ns: 6,
        issued_ns: 4,
    };
    p.send_copy(start).unwrap();
    let late = open_subscriber::<ControlSample>(&node, &ns, SERVICE_CONTROL, &ServiceQos::CONTROL)
        .unwrap();
    // History is delivered when the publisher next updates its connections,
    // which happens on its next send/loan call.
    p.update_connections().unwrap();
    assert_eq!(late.receive().unwrap().map(|s| *s.payload()), Some(start));
}

#[test]
fn namespaces_do_not_see_each_other() {
    let (ns_a, ns_b) = (ns("iso_a"), ns("iso_b"));
    let node_a = make_node(&ns_a, "a").unwrap();
    let node_b = make_node(&ns_b, "b").unwrap();
    let hop = Hop::ShimToMaster.service();

    // Same full service name in both configs: only the prefix separates them.
    let shared_name = ServiceName::new("same/everywhere").unwrap();
    let _svc_a = node_a
        .service_builder(&shared_name)
        .publish_subscribe::<FeedbackSample>()
        .create()
        .unwrap();
    let in_b = node_b
        .service_builder(&shared_name)
        .publish_subscribe::<FeedbackSample>()
        .open();
    assert!(in_b.is_err(), "namespace B must not see A's service");

    // And through the helpers: a publisher in A, a subscriber in B.
    let pub_a = open_publisher::<FeedbackSample>(&node_a, &ns_a, hop, &ServiceQos::DATA).unwrap();
    let sub_b = open_subscriber::<FeedbackSample>(&node_b, &ns_b, hop, &ServiceQos::DATA).unwrap();
    assert_eq!(pub_a.send_copy(FeedbackSample::default()).unwrap(), 0);
    assert!(sub_b.receive().unwrap().is_none());
}

const CHILD_ENV: &str = "TELEPASS_PROTOCOL_DEAD_NODE_NS";
/// The helper's exit status: the parent knows the helper body ran to its
/// end, not libtest finding no test of that name (which exits 0).
const CHILD_EXIT: i32 = 42;

/// Not a test: the child process of `cleanup_removes_dead_node`, which runs
/// it with `--ignored --exact`. Creates a node and exits without dropping
/// it, leaving a dead node behind.
#[test]
#[ignore = "helper process of ipc::tests::cleanup_removes_dead_node, which runs it"]
fn dead_node_child() {
    let namespace = std::env::var(CHILD_ENV)
        .unwrap_or_else(|_| panic!("a helper process: run by cleanup_removes_dead_node"));
    let node = make_node(&namespace, "doomed").unwrap();
    let _p = open_publisher::<CommandSample>(
        &node,
        &namespace,
        Hop::MasterToShim.service(),
        &ServiceQos::DATA,
    )
    .unwrap();
    std::process::exit(CHILD_EXIT); // no destructors: resources stay behind
}

#[test]
fn cleanup_removes_dead_node() {
    let namespace = ns("dead");
    let status = std::process::Command::new(std::env::current_exe().unwrap())
        .args([
            "--ignored",
            "--exact",
            "ipc::tests::dead_node_child",
            "--nocapture",
        ])
        .env(CHILD_ENV, namespace.as_str())
        .status()
        .unwrap();
    assert_eq!(status.code(), Some(CHILD_EXIT), "the helper did not run");

    let mut dead = 0;
    Node::<ipc::Service>::list(&ipc_config(&namespace).unwrap(), |s| {
        if matches!(s, NodeState::Dead(_)) {
            dead += 1;
        }
        CallbackProgression::Continue
    })
    .unwrap();
    assert_eq!(dead, 1, "the child left one dead node");

    let report = cleanup_dead_nodes(&namespace).unwrap();
    assert_eq!(
        report,
        CleanupReport {
            cleaned: 1,
            failed: 0
        }
    );
    assert_eq!(cleanup_dead_nodes(&namespace).unwrap().cleaned, 0);
}
