//! The Zenoh configuration of a bridge.
//!
//! Whatever a `--zenoh-config` file says, the bridge then sets:
//! - `mode = "peer"` and the given listen/connect endpoints, and no
//!   scouting at all (multicast and gossip off): it talks to the endpoints
//!   it was given and to no one else;
//! - a listen endpoint that cannot be opened fails the start (no silent
//!   retry on a typo'd address); connect endpoints are retried in the
//!   background, 250 ms at first and at most every second, also after a
//!   session was lost;
//! - a 4 s lease, so a dead peer is noticed within seconds rather than
//!   Zenoh's default 10 s;
//! - Zenoh's low-latency transport: each frame is written to the socket
//!   from the thread that sends it instead of being handed to a writer
//!   task (a thread hop each way; Zenoh alone 34 µs lower at p50 per round
//!   trip in `benches/bridge_latency.rs`, which runs it on both); it has
//!   no priorities, so QoS is off;
//! - with TLS files: `transport.link.tls` with the CA, this host's
//!   certificate and key for both listening and connecting, and
//!   `enable_mtls`: a peer without a certificate signed by the CA is refused
//!   during the handshake, before any Zenoh message.

use std::path::Path;
use std::time::Duration;

use serde_json::{Value, json};

use crate::endpoint::Endpoint;
use crate::error::{BridgeError, one_line};
use crate::spec::TlsFiles;

/// Zenoh's lease: a peer silent this long is dropped (and, as the bridge
/// knows, a bridge frozen this long has been dropped by its peers).
pub(crate) const LEASE: Duration = Duration::from_secs(4);

/// The session configuration for these endpoints.
pub fn build(
    file: Option<&Path>,
    listen: &[Endpoint],
    connect: &[Endpoint],
    tls: Option<&TlsFiles>,
) -> Result<zenoh::Config, BridgeError> {
    let mut config = match file {
        Some(path) => zenoh::Config::from_file(path).map_err(|e| BridgeError::ZenohConfig {
            path: path.to_path_buf(),
            reason: one_line(&e.to_string()),
        })?,
        None => zenoh::Config::default(),
    };
    let texts = |e: &[Endpoint]| Value::from(e.iter().map(|e| e.text.clone()).collect::<Vec<_>>());
    let mut keys: Vec<(&str, Value)> = vec![
        ("mode", json!("peer")),
        ("scouting/multicast/enabled", json!(false)),
        ("scouting/gossip/enabled", json!(false)),
        ("listen/endpoints", texts(listen)),
        ("listen/timeout_ms", json!(0)),
        ("listen/exit_on_failure", json!(true)),
        ("connect/endpoints", texts(connect)),
        ("connect/timeout_ms", json!(-1)),
        ("connect/exit_on_failure", json!(false)),
        (
            "connect/retry",
            json!({ "period_init_ms": 250, "period_max_ms": 1000, "period_increase_factor": 2.0 }),
        ),
        ("transport/link/tx/lease", json!(LEASE.as_millis() as u64)),
        // No writer task; and no priorities, hence no QoS.
        ("transport/unicast/lowlatency", json!(true)),
        ("transport/unicast/qos/enabled", json!(false)),
    ];
    if let Some(t) = tls {
        let path = |p: &Path| json!(p.to_string_lossy());
        keys.extend([
            ("transport/link/tls/root_ca_certificate", path(&t.root_ca)),
            ("transport/link/tls/listen_certificate", path(&t.cert)),
            ("transport/link/tls/listen_private_key", path(&t.key)),
            ("transport/link/tls/connect_certificate", path(&t.cert)),
            ("transport/link/tls/connect_private_key", path(&t.key)),
            ("transport/link/tls/enable_mtls", json!(true)),
            // Peers are named by address in the endpoints; the CA decides
            // who is trusted, not a host name in the certificate.
            ("transport/link/tls/verify_name_on_connect", json!(false)),
        ]);
    }
    for (key, value) in keys {
        config
            .insert_json5(key, &value.to_string())
            .map_err(|e| BridgeError::ZenohKey {
                key: key.to_string(),
                reason: one_line(&e.to_string()),
            })?;
    }
    Ok(config)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ep(flag: &'static str, t: &str) -> Endpoint {
        Endpoint::parse(flag, t).unwrap()
    }

    #[test]
    fn explicit_endpoints_and_no_scouting() {
        let c = build(
            None,
            &[ep("--listen", "tcp/127.0.0.1:0")],
            &[ep("--connect", "tcp/127.0.0.1:7447")],
            None,
        )
        .unwrap();
        let get = |k: &str| c.get_json(k).unwrap();
        assert_eq!(get("scouting/multicast/enabled"), "false");
        assert_eq!(get("scouting/gossip/enabled"), "false");
        assert!(get("connect/endpoints").contains("tcp/127.0.0.1:7447"));
        assert!(get("listen/endpoints").contains("tcp/127.0.0.1:0"));
        assert_eq!(get("transport/unicast/lowlatency"), "true");
        assert_eq!(get("transport/unicast/qos/enabled"), "false");
    }

    #[test]
    fn a_bad_zenoh_file_is_named_in_one_line() {
        let dir = std::env::temp_dir().join(format!("tp_zcfg_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("bad.json5");
        std::fs::write(&path, "{ mode: \"peer\", nonsense_key: [1,\n").unwrap();
        let e = build(Some(&path), &[], &[], None).unwrap_err().to_string();
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(e.starts_with(&path.display().to_string()), "{e}");
        assert!(!e.contains('\n'), "{e}");
        let missing = dir.join("missing.json5");
        let e = build(Some(&missing), &[], &[], None)
            .unwrap_err()
            .to_string();
        assert!(e.contains("missing.json5"), "{e}");
    }
}
