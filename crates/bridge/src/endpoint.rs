//! Endpoints in Zenoh's syntax, `<scheme>/<host>:<port>`, e.g.
//! `tcp/10.0.0.1:7447` or `tls/[fd00::1]:7447`. Only the schemes the bridge
//! is meant to use are accepted: plain TCP and TLS over TCP. The check here
//! catches the common mistakes with a plain reason; Zenoh's own parser
//! then checks the rest (metadata after `?`, configuration after `#`).

use std::net::IpAddr;
use std::str::FromStr;

use crate::error::BridgeError;

/// How the link is carried.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scheme {
    /// Unauthenticated, unencrypted.
    Tcp,
    /// TLS over TCP; with `[bridge] tls_*` configured, mutually authenticated.
    Tls,
}

/// One checked endpoint.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Endpoint {
    pub scheme: Scheme,
    pub host: String,
    pub port: u16,
    /// As given (what Zenoh is handed).
    pub text: String,
}

impl Endpoint {
    /// Parses `text` given to `flag` (`--listen` or `--connect`).
    pub fn parse(flag: &'static str, text: &str) -> Result<Self, BridgeError> {
        let bad = |reason: &str| BridgeError::Endpoint {
            flag,
            value: text.to_string(),
            reason: reason.to_string(),
        };
        let (scheme, rest) = text
            .split_once('/')
            .ok_or_else(|| bad("expected <scheme>/<host>:<port>, e.g. tcp/10.0.0.1:7447"))?;
        let scheme = match scheme {
            "tcp" => Scheme::Tcp,
            "tls" => Scheme::Tls,
            other => {
                return Err(bad(&format!(
                    "scheme {other:?} is not supported (use tcp or tls)"
                )));
            }
        };
        // Metadata (`?`) and per-endpoint configuration (`#`) follow the address.
        let address = rest.split(['?', '#']).next().unwrap_or("");
        let (host, port) = address
            .rsplit_once(':')
            .ok_or_else(|| bad("missing :<port>"))?;
        let port: u16 = port
            .parse()
            .map_err(|_| bad(&format!("port {port:?} is not a number in 0..=65535")))?;
        let host = host.trim_start_matches('[').trim_end_matches(']');
        if host.is_empty() {
            return Err(bad("missing host"));
        }
        let is_ip = IpAddr::from_str(host).is_ok();
        let is_name = host
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'.');
        if !is_ip && !is_name {
            return Err(bad(&format!(
                "host {host:?} is neither an address nor a name"
            )));
        }
        if flag == "--connect" && port == 0 {
            return Err(bad("cannot connect to port 0"));
        }
        // Zenoh's own parse, where the build has Zenoh (feature `link`).
        #[cfg(feature = "link")]
        zenoh::config::EndPoint::from_str(text).map_err(|e| {
            bad(&format!(
                "not a Zenoh endpoint: {}",
                crate::error::one_line(&e.to_string())
            ))
        })?;
        Ok(Self {
            scheme,
            host: host.to_string(),
            port,
            text: text.to_string(),
        })
    }
}

impl std::fmt::Display for Endpoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.text)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(text: &str) -> String {
        Endpoint::parse("--connect", text).unwrap_err().to_string()
    }

    #[test]
    fn good_endpoints_parse() {
        let e = Endpoint::parse("--connect", "tcp/10.0.0.1:7447").unwrap();
        assert_eq!(
            (e.scheme, e.host.as_str(), e.port),
            (Scheme::Tcp, "10.0.0.1", 7447)
        );
        let e = Endpoint::parse("--listen", "tls/[::1]:0").unwrap();
        assert_eq!((e.scheme, e.host.as_str(), e.port), (Scheme::Tls, "::1", 0));
        let e = Endpoint::parse("--connect", "tcp/host-b.local:7447").unwrap();
        assert_eq!(e.host, "host-b.local");
    }

    #[test]
    fn bad_endpoints_say_why_on_one_line() {
        for (text, why) in [
            ("10.0.0.1:7447", "expected <scheme>/<host>:<port>"),
            ("udp/10.0.0.1:7447", "scheme \"udp\" is not supported"),
            ("tcp/10.0.0.1", "missing :<port>"),
            ("tcp/10.0.0.1:74470", "port \"74470\" is not a number"),
            ("tcp/:7447", "missing host"),
            ("tcp/a b:7447", "neither an address nor a name"),
            ("tcp/10.0.0.1:0", "cannot connect to port 0"),
        ] {
            let e = err(text);
            assert!(e.starts_with(&format!("--connect {text:?}: ")), "{e}");
            assert!(e.contains(why), "{text}: {e}");
            assert!(!e.contains('\n'), "{e}");
        }
    }
}
