//! From what arrives on iceoryx2 to what a viewer gets: a telemetry frame
//! (or several, for a long message) or a heartbeat becomes one message on
//! the recording's topic, with the recording's schema and JSON
//! (`recording::channels`). No Foxglove here, so it is tested without it.

use std::collections::BTreeMap;

use protocol::{FrameKind, Hop, Role, StatusSample, TelemetryFrame, WirePcMode};
use ptdpc::PcMode;
use recording::channels;
use serde_json::Value;
use telemetry::tap::TapEnd;

/// One message for a viewer.
#[derive(Debug, Clone, PartialEq)]
pub struct Message {
    pub topic: String,
    pub kind: Kind,
    pub role: Role,
    pub mode: Option<PcMode>,
    pub log_time_ns: u64,
    pub json: Vec<u8>,
}

/// What a message is, for its channel's schema.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Row,
    Sample(Hop, TapEnd),
    Stats,
    Config,
    Status,
}

impl Message {
    /// Its channel's schema name and JSON Schema: asked once per channel,
    /// when its first message comes (a row channel's from that row).
    pub fn schema(&self) -> (String, Value) {
        match self.kind {
            Kind::Row => {
                let v = serde_json::from_slice(&self.json).unwrap_or(Value::Null);
                (
                    channels::row_schema_name(self.role),
                    channels::row_schema(self.role, &v),
                )
            }
            Kind::Sample(hop, end) => channels::sample_schema(hop, end),
            Kind::Stats => (channels::STATS_SCHEMA.into(), channels::stats_schema()),
            Kind::Config => (channels::CONFIG_SCHEMA.into(), channels::config_schema()),
            Kind::Status => (channels::STATUS_SCHEMA.into(), channels::status_schema()),
        }
    }
}

/// Why a frame was not turned into a message (counted, said once a second).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Skip {
    /// Kind, role, mode or hop out of range.
    Header,
    /// Not JSON, or not the JSON its kind carries.
    Json,
    /// A fragment whose predecessors were lost.
    Fragment,
}

/// One publisher's frames: (role, incarnation, mode) identify it. The mode
/// too: one mode's process may still be publishing its last rows while
/// the next mode's, same role and incarnation, has begun, and their seqs
/// interleaved would read as thousands of frames lost.
type Publisher = (u32, u32, u32);

#[derive(Debug, Default)]
struct Pending {
    next_seq: u64,
    message: Vec<u8>,
    /// A fragment was lost: the rest of this message is ignored.
    broken: bool,
}

/// Reassembles frames and counts what was lost.
#[derive(Debug, Default)]
pub struct Frames {
    pending: BTreeMap<Publisher, Pending>,
    /// Frames lost per role (seq gaps: the viewer fell behind, or the
    /// writer shed them past its flush's budget).
    pub lost: BTreeMap<Role, u64>,
    pub skipped: BTreeMap<Skip, u64>,
}

impl Frames {
    /// The message `f` completes, if any.
    pub fn push(&mut self, f: &TelemetryFrame) -> Option<Message> {
        let key = (f.role, f.incarnation, f.pc_mode);
        let p = self.pending.entry(key).or_default();
        if p.next_seq != 0 && f.seq > p.next_seq {
            let role = Role::from_wire(f.role).unwrap_or(Role::Supervisor);
            *self.lost.entry(role).or_default() += f.seq - p.next_seq;
        }
        // A new incarnation under the same key (after a restart) starts at 1.
        p.next_seq = f.seq.wrapping_add(1);
        let total = f.total_len as usize;
        if f.offset == 0 {
            p.message.clear();
            p.broken = false;
        } else if p.broken {
            return None;
        } else if p.message.len() != f.offset as usize {
            p.message.clear();
            p.broken = true;
            *self.skipped.entry(Skip::Fragment).or_default() += 1;
            return None;
        }
        p.message.extend_from_slice(f.payload());
        if p.message.len() < total {
            return None;
        }
        let json = std::mem::take(&mut p.message);
        match message_of(f, json) {
            Ok(m) => Some(m),
            Err(why) => {
                *self.skipped.entry(why).or_default() += 1;
                None
            }
        }
    }
}

fn message_of(f: &TelemetryFrame, json: Vec<u8>) -> Result<Message, Skip> {
    let kind = FrameKind::from_wire(f.kind).ok_or(Skip::Header)?;
    let role = Role::from_wire(f.role).ok_or(Skip::Header)?;
    let mode: PcMode = WirePcMode::from_wire(f.pc_mode).ok_or(Skip::Header)?.into();
    let hop = || Hop::from_wire(f.hop).ok_or(Skip::Header);
    // An object, or nothing reaches a viewer. Only its ends are checked:
    // the writers encode with serde_json, and 4000 messages a second must
    // pass a debug build of this thread too.
    if json.first() != Some(&b'{') || json.last() != Some(&b'}') {
        return Err(Skip::Json);
    }
    let (topic, kind) = match kind {
        FrameKind::Row => (channels::rows_topic(mode, role), Kind::Row),
        FrameKind::Sent | FrameKind::Received => {
            let end = if kind == FrameKind::Sent {
                TapEnd::Sent
            } else {
                TapEnd::Received
            };
            let hop = hop()?;
            (
                channels::sample_topic(mode, hop, end),
                Kind::Sample(hop, end),
            )
        }
        FrameKind::Stats => (channels::stats_topic(mode, role), Kind::Stats),
        FrameKind::Config => (channels::CONFIG_TOPIC.to_string(), Kind::Config),
    };
    Ok(Message {
        topic,
        kind,
        role,
        mode: Some(mode),
        log_time_ns: f.log_time_ns,
        json,
    })
}

/// A heartbeat as a message on `/status/{role}`.
pub fn status_message(s: &StatusSample) -> Option<Message> {
    let role = Role::from_wire(s.role)?;
    Some(Message {
        topic: channels::status_topic(role),
        kind: Kind::Status,
        role,
        mode: None,
        log_time_ns: s.t_ns,
        json: serde_json::to_vec(s).ok()?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::split_message;

    fn head(kind: FrameKind, seq: u64) -> TelemetryFrame {
        TelemetryFrame {
            seq,
            kind: kind.to_wire(),
            role: Role::Master.to_wire(),
            pc_mode: WirePcMode::Ptdpc.to_wire(),
            log_time_ns: 42,
            ..TelemetryFrame::ZERO
        }
    }

    #[test]
    fn a_row_frame_is_a_row_on_the_recordings_topic() {
        let json = br#"{"t_s":0.5,"wake_ns":3,"step":1}"#;
        let mut frames = Frames::default();
        let mut got = Vec::new();
        split_message(&head(FrameKind::Row, 1), json, |f| {
            got.extend(frames.push(f));
        });
        let m = &got[0];
        assert_eq!(m.topic, "/ptdpc/master/rows");
        let (name, schema) = m.schema();
        assert_eq!(name, "telepass.master.row");
        assert_eq!(schema["properties"]["t_s"]["type"], "number");
        assert_eq!((m.log_time_ns, m.json.as_slice()), (42, &json[..]));
    }

    #[test]
    fn long_messages_are_joined_and_gaps_counted() {
        let toml = "k = 1\n".repeat(2000);
        let v = channels::config_json(Role::Master, 0, PcMode::Ptdpc, &toml);
        let msg = channels::to_bytes(&v);
        let mut frames = Frames::default();
        let mut parts = Vec::new();
        split_message(&head(FrameKind::Config, 1), &msg, |f| parts.push(*f));
        assert!(parts.len() > 2);
        let got: Vec<Message> = parts.iter().filter_map(|f| frames.push(f)).collect();
        assert_eq!(got.len(), 1);
        assert_eq!(got[0].topic, "/config");
        assert_eq!(got[0].json, msg);
        // The same message again with its second frame lost: nothing half
        // made comes out, and the loss is counted.
        let seq0 = parts.len() as u64 + 1;
        let mut again = Vec::new();
        split_message(&head(FrameKind::Config, seq0), &msg, |f| again.push(*f));
        again.remove(1);
        assert!(again.iter().all(|f| frames.push(f).is_none()));
        assert_eq!(frames.lost[&Role::Master], 1);
        assert_eq!(frames.skipped[&Skip::Fragment], 1);
    }

    #[test]
    fn garbage_is_skipped_not_served() {
        let mut frames = Frames::default();
        let mut bad = head(FrameKind::Row, 1);
        split_message(&bad, b"not json", |f| assert!(frames.push(f).is_none()));
        bad.kind = 99;
        bad.seq = 2;
        split_message(&bad, b"{}", |f| assert!(frames.push(f).is_none()));
        assert_eq!(frames.skipped[&Skip::Json], 1);
        assert_eq!(frames.skipped[&Skip::Header], 1);
        let s = StatusSample {
            role: Role::Slave.to_wire(),
            t_ns: 5,
            ..Default::default()
        };
        let m = status_message(&s).unwrap();
        assert_eq!(m.topic, "/status/slave");
        let v: Value = serde_json::from_slice(&m.json).unwrap();
        assert_eq!(v["t_ns"], 5);
    }
}
