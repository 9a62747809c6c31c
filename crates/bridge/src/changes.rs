//! When a discovery is due: the checks the bridge makes every 100 ms
//! (iceoryx2's service folder, the peers, the peers' offers on the Zenoh
//! carrier's liveliness key). Each is cheap; the discovery itself runs on
//! its own thread ([`crate::discovery`]).

use std::collections::BTreeSet;
use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use iceoryx2::prelude::SemanticString;
use zenoh::Wait;

use crate::error::{BridgeError, one_line};

/// The Zenoh carrier's liveliness key of every peer's offers.
const OFFERS_KEY: &str = "iox2/v1/offer/*/*/*";

/// What one check saw.
#[derive(Debug, Default)]
pub(crate) struct Check {
    /// Why a discovery is due, if it is.
    pub why: Option<&'static str>,
    pub came: Vec<String>,
    pub gone: Vec<String>,
}

/// The state the checks compare against.
pub(crate) struct Changes {
    dir: PathBuf,
    hashes: Vec<String>,
    listing: Vec<OsString>,
    pub peers: BTreeSet<String>,
    offers: Arc<AtomicBool>,
    _offers: zenoh::pubsub::Subscriber<()>,
}

impl Changes {
    /// Watches `namespace`'s services of these hashes (the ones the bridge
    /// may carry: another service of the namespace, a process's `stats`
    /// say, appearing is no reason to discover) and `session`'s peers.
    pub(crate) fn watch(
        namespace: &str,
        session: &zenoh::Session,
        hashes: Vec<String>,
    ) -> Result<Self, BridgeError> {
        let dir = services_dir(namespace)?;
        let offers = Arc::new(AtomicBool::new(true));
        let flag = offers.clone();
        let sub = session
            .liveliness()
            .declare_subscriber(OFFERS_KEY)
            .callback(move |_| flag.store(true, Ordering::Relaxed))
            .wait()
            .map_err(|e| BridgeError::Session(one_line(&e.to_string())))?;
        Ok(Self {
            listing: folder_listing(&dir, &hashes),
            dir,
            hashes,
            peers: BTreeSet::new(),
            offers,
            _offers: sub,
        })
    }

    /// Compares with the last check.
    pub(crate) fn check(&mut self, session: &zenoh::Session) -> Check {
        let listing = folder_listing(&self.dir, &self.hashes);
        let peers: BTreeSet<String> = session
            .info()
            .peers_zid()
            .wait()
            .map(|z| z.to_string())
            .collect();
        let why = if listing != self.listing {
            Some("local services")
        } else if peers != self.peers {
            Some("peers")
        } else if self.offers.swap(false, Ordering::Relaxed) {
            Some("peer offers")
        } else {
            None
        };
        let check = Check {
            why,
            came: peers.difference(&self.peers).cloned().collect(),
            gone: self.peers.difference(&peers).cloned().collect(),
        };
        self.listing = listing;
        self.peers = peers;
        check
    }
}

/// iceoryx2's folder of service files (under the namespace's root path).
fn services_dir(namespace: &str) -> Result<PathBuf, BridgeError> {
    let config = protocol::ipc_config(namespace)?;
    let root = String::from_utf8_lossy(config.global.root_path().as_bytes()).into_owned();
    Ok(PathBuf::from(root).join("services"))
}

/// The names in `dir` of the services of these hashes, sorted.
fn folder_listing(dir: &Path, hashes: &[String]) -> Vec<OsString> {
    let mut names: Vec<_> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.file_name())
        .filter(|n| {
            let n = n.to_string_lossy();
            hashes.iter().any(|h| n.contains(h.as_str()))
        })
        .collect();
    names.sort();
    names
}
