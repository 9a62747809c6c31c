//! Recordings: one MCAP file per process (`--record`), merged into one per
//! run by the supervisor, read back for `telepass plot` and `replay`.
//!
//! Layout (every message JSON, every schema a JSON Schema, so Foxglove and
//! PlotJuggler open and plot any field without plugins):
//!
//! | topic | schema | log time | what |
//! |---|---|---|---|
//! | `/{mode}/{hop}/sent` | `telepass.CommandSample` / `FeedbackSample` | the sample's last transmission stamp | every sample as it was published |
//! | `/{mode}/{hop}/received` | the same, plus `rx_ns`, `accepted` | the receive time | every sample as it was received, rejected ones included |
//! | `/{mode}/{role}/rows` | `telepass.{role}.row` | the step's wake time | the telemetry row of every step, plus `wake_ns` and `step` |
//! | `/{mode}/{role}/stats` | `telepass.StatsSample` | when published | the interval statistics the monitor shows |
//!
//! `mode` is the passivity mode (`off`, `ptdpc`, `tdpa`); each channel's
//! metadata names the `role`, `incarnation` and `mode` of the process that
//! wrote it (a restarted process writes channels of its own). The resolved
//! config is the attachment `config.toml`; each process adds a metadata
//! record `telepass.process` when it starts and `telepass.end` (counts, and
//! whether anything was dropped) when it ends.
//!
//! The writer closes a zstd chunk every [`CHUNK_S`]; a process killed with
//! `kill -9` leaves a file readable up to its last complete chunk (no
//! summary: readers scan it linearly, `mcap recover` rebuilds the index).

pub mod channels;
mod error;
mod merge;
mod out;
mod read;
mod stream;

pub use channels::{rows_topic, sample_topic, stats_topic};
pub use error::RecordingError;
pub use merge::{MergeReport, merge};
pub use out::{Recorder, RecordingMeta};
pub use read::{AttachmentData, Message, Recording, read};
pub use stream::{AttachmentRef, Channel, Ended, Item, MessageRef, RECORD_LIMIT, stream};

/// A chunk is closed (and reaches the disk) at least this often.
pub const CHUNK_S: f64 = 1.0;
/// The attachment holding the resolved config.
pub const CONFIG_ATTACHMENT: &str = "config.toml";
/// Metadata written at a process's start and end.
pub const META_PROCESS: &str = "telepass.process";
pub const META_END: &str = "telepass.end";

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::{AnySample, CommandSample, Hop, Role};
    use ptdpc::PcMode;
    use telemetry::tap::{SampleEvent, TapEnd};

    fn meta(role: Role, incarnation: u32) -> RecordingMeta {
        RecordingMeta {
            role,
            incarnation,
            mode: PcMode::Off,
            namespace: "t".into(),
            config_toml: "seed = 1\n".into(),
        }
    }

    /// `n` sent samples, one closed chunk each 100 up to 2500.
    fn write(path: &std::path::Path, role: Role, incarnation: u32, n: u64, finish: bool) -> u64 {
        let mut r = Recorder::create(path, meta(role, incarnation)).unwrap();
        for k in 1..=n {
            let ev = SampleEvent {
                t_ns: k,
                accepted: true,
                sample: AnySample::Command(CommandSample {
                    seq: k,
                    x_m_rad: k as f64 * 0.1,
                    ..Default::default()
                }),
            };
            r.sample(Hop::MasterToShim, TapEnd::Sent, &ev);
            // Chunks of 100 up to 2500; after that one long open chunk.
            if k % 100 == 0 && k <= 2500 {
                r.close_chunk();
            }
        }
        let len_before_finish = std::fs::metadata(path).unwrap().len();
        if finish {
            r.finish(&[]).unwrap();
        } else {
            // As a kill -9 leaves it: what reached the disk, no summary.
            std::mem::forget(r);
        }
        len_before_finish
    }

    #[test]
    fn a_killed_writer_leaves_every_closed_chunk_readable() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("m.mcap");
        // 37 500 samples in the open chunk: its first bytes reach the file,
        // as they would in a process killed mid-chunk.
        write(&p, Role::Master, 0, 40_000, false);
        let got = read(&p).unwrap();
        assert_eq!(got.messages.len(), 2500, "{}", got.describe());
        assert!(got.damage.is_some());
        let last: serde_json::Value = serde_json::from_slice(&got.messages[199].data).unwrap();
        assert_eq!(last["seq"], 200);
        assert_eq!(last["x_m_rad"], 20.0);
        let last: serde_json::Value = serde_json::from_slice(&got.messages[2499].data).unwrap();
        assert_eq!(last["seq"], 2500);
        assert!(got.attachment(CONFIG_ATTACHMENT).is_some());
    }

    #[test]
    fn damage_is_reported_with_what_could_be_read() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("m.mcap");
        write(&p, Role::Master, 0, 300, true);
        let mut bytes = std::fs::read(&p).unwrap();
        // Cut in the middle of the file: some chunks survive.
        bytes.truncate(bytes.len() / 2);
        std::fs::write(&p, &bytes).unwrap();
        let got = read(&p).unwrap();
        assert!(got.messages.len() < 300);
        assert!(got.damage.is_some(), "{}", got.describe());
        std::fs::write(&p, b"not a recording").unwrap();
        let e = read(&p).unwrap_err().to_string();
        assert!(
            e.contains("m.mcap") && e.contains("not an MCAP file"),
            "{e}"
        );
    }

    #[test]
    fn merge_keeps_every_process_and_names_the_damaged_one() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("master-0.mcap");
        let b = dir.path().join("shim-0.mcap");
        write(&a, Role::Master, 0, 120, true);
        write(&b, Role::Shim, 0, 250, false);
        let out = dir.path().join("run.mcap");
        let rep = merge(&[a, b], &out).unwrap();
        assert_eq!(rep.messages, 120 + 200);
        assert_eq!(rep.inputs[0].damage, None);
        assert!(rep.inputs[1].damage.is_some());
        let got = read(&out).unwrap();
        assert_eq!(got.damage, None);
        assert_eq!(got.messages.len(), 320);
        // One channel per writer (metadata names the role), one config.
        let roles: Vec<&str> = got
            .channels
            .values()
            .filter_map(|c| c.meta("role"))
            .collect();
        assert_eq!(roles, ["master", "shim"]);
        assert_eq!(
            got.attachments
                .iter()
                .filter(|a| a.name == CONFIG_ATTACHMENT)
                .count(),
            1
        );
        assert!(got.metadata_named("telepass.merge").next().is_some());
    }
}
