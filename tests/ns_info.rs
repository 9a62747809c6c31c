//! `telepass ns-info`: what a foreign client needs to find a namespace's
//! services (the iceoryx2 `global.prefix`, the service names, their type
//! names and sizes), checked against the protocol crate itself.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use testkit::telepass;

use protocol::{CommandSample, ControlSample, FeedbackSample, StatusSample, WireLayout};

#[test]
fn ns_info_json_names_the_prefix_services_and_type_names() {
    let o = telepass(&["ns-info", "--namespace", "demo", "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["namespace"], "demo");
    assert_eq!(v["prefix"], protocol::namespace_prefix("demo").unwrap());
    let services = v["services"].as_array().unwrap();
    let find = |name: &str| {
        services
            .iter()
            .find(|s| s["name"] == format!("demo/{name}"))
            .unwrap_or_else(|| panic!("no demo/{name} in {v}"))
    };
    for (service, type_name, size) in [
        (
            "command/master_to_slave",
            CommandSample::TYPE_NAME,
            size_of::<CommandSample>(),
        ),
        (
            "feedback/slave_to_master",
            FeedbackSample::TYPE_NAME,
            size_of::<FeedbackSample>(),
        ),
        (
            "command/master_to_shim",
            CommandSample::TYPE_NAME,
            size_of::<CommandSample>(),
        ),
        (
            "feedback/shim_to_master",
            FeedbackSample::TYPE_NAME,
            size_of::<FeedbackSample>(),
        ),
        ("status", StatusSample::TYPE_NAME, size_of::<StatusSample>()),
        (
            "control",
            ControlSample::TYPE_NAME,
            size_of::<ControlSample>(),
        ),
    ] {
        let s = find(service);
        assert_eq!(s["type_name"], type_name, "{s}");
        assert_eq!(s["size"], size as u64, "{s}");
    }
    assert_eq!(
        find("feedback/slave_to_master")["type_name"],
        "telepass::FeedbackSample::v2"
    );

    let text = telepass(&["ns-info", "--namespace", "demo"]);
    let text = String::from_utf8_lossy(&text.stdout);
    assert!(text.contains(v["prefix"].as_str().unwrap()), "{text}");
}

#[test]
fn a_bad_namespace_is_one_line_and_a_non_zero_exit() {
    let o = telepass(&["ns-info", "--namespace", "no spaces"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("--namespace"), "{err}");
}
