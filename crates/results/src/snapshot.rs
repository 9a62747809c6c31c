//! `<role>-snapshot.json`: a process's newest live figures, rewritten by its
//! writer every live interval and read by `telepass soak` while it runs.

use std::collections::BTreeMap;

use protocol::{Counters, Role};
use rt::Percentiles;
use serde::{Deserialize, Serialize};

/// One snapshot. Written through `serde_json::Value` (see [`Snapshot::write`])
/// so its keys stay in the sorted order the file has always had.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Snapshot {
    pub role: Role,
    pub pid: u32,
    pub incarnation: u32,
    /// Written after the loop ended.
    #[serde(rename = "final")]
    pub last: bool,
    /// Since the writer's start, s.
    pub t_s: f64,
    /// Live intervals written so far.
    pub intervals: u64,
    pub counters: Counters,
    pub rows_written: u64,
    pub rows_dropped: u64,
    pub rss_kib: Option<u64>,
    /// At the start of the steady state (the second snapshot).
    pub rss_kib_start: Option<u64>,
    pub rss_kib_max: Option<u64>,
    /// The loop thread's minor faults since the steady state began.
    pub rt_minor_faults: Option<u64>,
    /// Each histogram's whole-run percentiles, by histogram name.
    pub hists_us: BTreeMap<String, Percentiles>,
}

impl Snapshot {
    /// Writes the snapshot atomically (see [`crate::files::write_json_atomic`]).
    pub fn write(&self, path: &std::path::Path) -> Result<(), crate::ResultsError> {
        let v = serde_json::to_value(self).map_err(|source| crate::ResultsError::Json {
            path: path.to_path_buf(),
            source,
        })?;
        crate::files::write_json_atomic(path, &v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A slave's snapshot as the writer wrote it before the counters were
    /// typed (one histogram kept).
    const SLAVE: &str = r#"{
  "counters": {
    "cycles": 40,
    "missed_deadlines": 0,
    "rejected": 6720,
    "shim_to_slave_duplicates": 0,
    "shim_to_slave_received": 7334,
    "shim_to_slave_rejected": 6720,
    "shim_to_slave_reordered": 6720,
    "slave_to_shim_sent": 40
  },
  "final": true,
  "hists_us": {
    "command_e2e": {
      "count": 39,
      "max": 107675.647,
      "mean": 90133.00512820514,
      "min": 68616.192,
      "p50": 90570.751,
      "p90": 102563.839,
      "p99": 107675.647,
      "p999": 107675.647,
      "p9999": 107675.647
    }
  },
  "incarnation": 0,
  "intervals": 4,
  "pid": 12097,
  "role": "slave",
  "rows_dropped": 0,
  "rows_written": 40,
  "rss_kib": 88164,
  "rss_kib_max": 88164,
  "rss_kib_start": 88152,
  "rt_minor_faults": 0,
  "t_s": 8.003935045
}"#;

    #[test]
    fn a_snapshot_reads_back_and_writes_the_same_bytes() {
        let s: Snapshot = serde_json::from_str(SLAVE).unwrap();
        assert_eq!(s.counters.cycles, 40);
        let rx = s.counters.received.get(protocol::Hop::ShimToSlave).unwrap();
        assert_eq!((rx.received, rx.reordered), (7334, 6720));
        assert_eq!(s.counters.sent.get(protocol::Hop::SlaveToShim), Some(&40));
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("slave-snapshot.json");
        s.write(&path).unwrap();
        assert_eq!(
            std::fs::read_to_string(&path).unwrap(),
            format!("{SLAVE}\n")
        );
    }
}
