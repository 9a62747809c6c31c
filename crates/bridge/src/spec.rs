//! What one bridge carries and how: the spec the command line builds, its
//! consistency checks, and the services a placement needs carried. Kept
//! apart from the loop so the command line and `deploy` can check a bridge's
//! arguments in a build without the Zenoh link (the `link` feature).

use std::path::PathBuf;

use crate::endpoint::{Endpoint, Scheme};
use crate::error::BridgeError;

/// The three files of mutual TLS.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TlsFiles {
    pub root_ca: PathBuf,
    pub cert: PathBuf,
    pub key: PathBuf,
}

/// What one bridge process carries, and how.
#[derive(Debug, Clone)]
pub struct BridgeSpec {
    pub namespace: String,
    pub listen: Vec<Endpoint>,
    pub connect: Vec<Endpoint>,
    pub zenoh_config: Option<PathBuf>,
    pub tls: Option<TlsFiles>,
    pub poll_us: u64,
    pub status_interval_s: f64,
    /// The services (full names) this deployment needs carried: the bridge
    /// reports `Ready` on `status` only once it carries all of them and a
    /// peer is connected (the start handshake waits for that).
    pub required: Vec<String>,
    /// Where the bridge (and the Zenoh threads it starts) runs: a CPU
    /// (None: any) and a nice value (SCHED_OTHER).
    pub core: Option<usize>,
    pub nice: i32,
}

/// The services a deployment needs carried: the hops that cross between the
/// hosts for this placement, the heartbeats and the start/stop commands.
pub fn required_services(namespace: &str, hops: &[protocol::Hop]) -> Vec<String> {
    hops.iter()
        .map(|h| h.service())
        .chain([protocol::SERVICE_STATUS, protocol::SERVICE_CONTROL])
        .map(|s| protocol::service_name(namespace, s))
        .collect()
}

impl BridgeSpec {
    /// The endpoints agree with the TLS setting: `tls/` needs certificates
    /// (from `[bridge]` or the Zenoh file), and with certificates configured
    /// a plain `tcp/` endpoint would bypass them.
    pub fn check(&self) -> Result<(), BridgeError> {
        if self.listen.is_empty() && self.connect.is_empty() {
            return Err(BridgeError::NoEndpoint);
        }
        let all = self
            .listen
            .iter()
            .map(|e| ("--listen", e))
            .chain(self.connect.iter().map(|e| ("--connect", e)));
        for (flag, e) in all {
            let bad = |reason: &str| BridgeError::Endpoint {
                flag,
                value: e.text.clone(),
                reason: reason.to_string(),
            };
            match (e.scheme, self.tls.is_some()) {
                (Scheme::Tcp, true) => {
                    return Err(bad(
                        "mutual TLS is configured ([bridge] tls_*): use a tls/ endpoint",
                    ));
                }
                (Scheme::Tls, false) if self.zenoh_config.is_none() => {
                    return Err(bad(
                        "a tls/ endpoint needs [bridge] tls_root_ca, tls_cert and tls_key in --config",
                    ));
                }
                _ => {}
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(listen: &[&str], connect: &[&str], tls: bool) -> BridgeSpec {
        BridgeSpec {
            namespace: "t".into(),
            listen: listen
                .iter()
                .map(|t| Endpoint::parse("--listen", t).unwrap())
                .collect(),
            connect: connect
                .iter()
                .map(|t| Endpoint::parse("--connect", t).unwrap())
                .collect(),
            zenoh_config: None,
            tls: tls.then(|| TlsFiles {
                root_ca: "ca.pem".into(),
                cert: "c.pem".into(),
                key: "k.pem".into(),
            }),
            poll_us: 500,
            status_interval_s: 2.0,
            required: Vec::new(),
            core: None,
            nice: 0,
        }
    }

    #[test]
    fn endpoints_must_agree_with_tls() {
        assert!(matches!(
            spec(&[], &[], false).check(),
            Err(BridgeError::NoEndpoint)
        ));
        spec(&["tcp/0.0.0.0:7447"], &[], false).check().unwrap();
        spec(&[], &["tls/10.0.0.1:7447"], true).check().unwrap();
        let e = spec(&[], &["tcp/10.0.0.1:7447"], true).check().unwrap_err();
        assert!(e.to_string().contains("use a tls/ endpoint"), "{e}");
        let e = spec(&["tls/0.0.0.0:7447"], &[], false).check().unwrap_err();
        assert!(e.to_string().contains("needs [bridge] tls_root_ca"), "{e}");
    }
}
