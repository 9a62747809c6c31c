//! `TelemetryFrame`: what a process's writer thread (never its loop)
//! publishes on `{namespace}/telemetry` for live viewers: the messages of
//! its recording (rows, tapped samples, interval statistics, the resolved
//! config), each as the JSON the MCAP recording holds. A message longer than
//! one frame is cut into consecutive frames (`offset`, `total_len`); `seq`
//! counts a publisher's frames, so a reader sees what it lost.

use iceoryx2::prelude::ZeroCopySend;

use crate::layout::{FieldDoc, WireLayout};

/// Payload bytes per frame: the frame is 4 KiB, header included. A row or
/// a sample fits one; the config takes a few.
pub const FRAME_BYTES: usize = 4048;

/// One frame (a message or a fragment of one).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("telepass::TelemetryFrame::v1")]
pub struct TelemetryFrame {
    /// The publisher's frame counter, from 1: a gap is frames lost.
    pub seq: u64,
    /// The message's log time (the recording's), CLOCK_MONOTONIC ns.
    pub log_time_ns: u64,
    /// [`FrameKind`].
    pub kind: u32,
    /// The publisher's `Role`.
    pub role: u32,
    pub incarnation: u32,
    /// The publisher's `WirePcMode`.
    pub pc_mode: u32,
    /// `Hop::to_wire` of a sample (0 otherwise).
    pub hop: u32,
    /// The whole message's length.
    pub total_len: u32,
    /// Where this fragment starts in the message.
    pub offset: u32,
    /// Bytes of `bytes` used.
    pub len: u32,
    pub bytes: [u8; FRAME_BYTES],
}

impl Default for TelemetryFrame {
    fn default() -> Self {
        Self::ZERO
    }
}

impl TelemetryFrame {
    /// A frame of zeroes.
    pub const ZERO: TelemetryFrame = TelemetryFrame {
        seq: 0,
        log_time_ns: 0,
        kind: 0,
        role: 0,
        incarnation: 0,
        pc_mode: 0,
        hop: 0,
        total_len: 0,
        offset: 0,
        len: 0,
        bytes: [0; FRAME_BYTES],
    };

    /// The used part of `bytes` (empty if `len` is out of range).
    pub fn payload(&self) -> &[u8] {
        self.bytes.get(..self.len as usize).unwrap_or_default()
    }
}

macro_rules! fields {
    ($($f:ident : $ty:literal [$unit:literal] $doc:literal),+ $(,)?) => {
        &[$(FieldDoc {
            name: stringify!($f),
            ty: $ty,
            offset: core::mem::offset_of!(TelemetryFrame, $f),
            size: core::mem::size_of_val(&TelemetryFrame::ZERO.$f),
            unit: $unit,
            doc: $doc,
        }),+]
    };
}

impl WireLayout for TelemetryFrame {
    const TYPE_NAME: &'static str = "telepass::TelemetryFrame::v1";
    const SIZE: usize = core::mem::size_of::<TelemetryFrame>();
    const ALIGN: usize = core::mem::align_of::<TelemetryFrame>();
    const FIELDS: &'static [FieldDoc] = fields![
        seq: "u64" ["count"] "The publisher's frame counter from 1; a gap is frames lost (a slow reader).",
        log_time_ns: "u64" ["ns"] "The message's log time in the MCAP recording (CLOCK_MONOTONIC).",
        kind: "u32" ["enum"] "1 row, 2 sample as sent, 3 sample as received, 4 interval statistics, 5 resolved config.",
        role: "u32" ["enum"] "The publisher's role (as `StatusSample::role`).",
        incarnation: "u32" ["count"] "The publisher's incarnation (0, +1 per restart).",
        pc_mode: "u32" ["enum"] "Passivity mode: 0 off, 1 ptdpc, 2 tdpa.",
        hop: "u32" ["enum"] "Samples: the hop (1..=6 as in `StatsSample`); 0 otherwise.",
        total_len: "u32" ["bytes"] "Length of the whole message (JSON, as in the recording).",
        offset: "u32" ["bytes"] "Where this frame's bytes start in the message (a message longer than a frame spans consecutive frames).",
        len: "u32" ["bytes"] "Bytes of `bytes` used.",
        bytes: "[u8; 4048]" ["-"] "The message's bytes from `offset`: UTF-8 JSON.",
    ];
}

// The fields must tile the frame (no implicit padding in shared memory).
const _: () = assert!(core::mem::size_of::<TelemetryFrame>() == 8 * 2 + 4 * 8 + FRAME_BYTES);
const _: () = assert!(core::mem::size_of::<TelemetryFrame>() == 4096);

/// `TelemetryFrame::kind`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[repr(u32)]
pub enum FrameKind {
    Row = 1,
    Sent = 2,
    Received = 3,
    Stats = 4,
    Config = 5,
}

names::names!(FrameKind {
    Row => "row",
    Sent => "sent",
    Received => "received",
    Stats => "stats",
    Config => "config",
});

impl FrameKind {
    pub const fn to_wire(self) -> u32 {
        self as u32
    }

    pub const fn from_wire(v: u32) -> Option<Self> {
        match v {
            1 => Some(Self::Row),
            2 => Some(Self::Sent),
            3 => Some(Self::Received),
            4 => Some(Self::Stats),
            5 => Some(Self::Config),
            _ => None,
        }
    }
}

/// Cuts `message` into frames stamped from `head` (its `seq` is the first
/// frame's; the caller's counter moves on by the count) and hands each to
/// `send`. An empty message is one empty frame.
pub fn split_message(head: &TelemetryFrame, message: &[u8], mut send: impl FnMut(&TelemetryFrame)) {
    let total = u32::try_from(message.len()).unwrap_or(u32::MAX);
    let mut f = *head;
    f.total_len = total;
    let mut offset = 0usize;
    loop {
        let end = (offset + FRAME_BYTES).min(message.len());
        let part = message.get(offset..end).unwrap_or_default();
        f.offset = u32::try_from(offset).unwrap_or(u32::MAX);
        f.len = part.len() as u32;
        f.bytes[..part.len()].copy_from_slice(part);
        send(&f);
        f.seq = f.seq.wrapping_add(1);
        offset = end;
        if offset >= message.len() {
            return;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout_is_stable() {
        assert_eq!(core::mem::offset_of!(TelemetryFrame, seq), 0);
        assert_eq!(core::mem::offset_of!(TelemetryFrame, kind), 16);
        assert_eq!(core::mem::offset_of!(TelemetryFrame, len), 44);
        assert_eq!(core::mem::offset_of!(TelemetryFrame, bytes), 48);
        let total: usize = TelemetryFrame::FIELDS.iter().map(|f| f.size).sum();
        assert_eq!(total, TelemetryFrame::SIZE);
        // SAFETY: `type_name` only returns the literal from `#[type_name]`.
        let tn = unsafe { <TelemetryFrame as ZeroCopySend>::type_name() };
        assert_eq!(tn, TelemetryFrame::TYPE_NAME);
        for k in [1, 2, 3, 4, 5] {
            assert_eq!(FrameKind::from_wire(k).map(FrameKind::to_wire), Some(k));
        }
        assert_eq!(FrameKind::from_wire(0), None);
    }

    #[test]
    fn a_long_message_spans_consecutive_frames() {
        let msg: Vec<u8> = (0..FRAME_BYTES * 2 + 10).map(|i| (i % 251) as u8).collect();
        let head = TelemetryFrame {
            seq: 7,
            ..Default::default()
        };
        let mut got = Vec::new();
        split_message(&head, &msg, |f| got.push(*f));
        assert_eq!(got.len(), 3);
        assert_eq!(got.iter().map(|f| f.seq).collect::<Vec<_>>(), [7, 8, 9]);
        let joined: Vec<u8> = got.iter().flat_map(|f| f.payload().to_vec()).collect();
        assert_eq!(joined, msg);
        assert!(got.iter().all(|f| f.total_len as usize == msg.len()));
        let mut one = Vec::new();
        split_message(&head, b"", |f| one.push(*f));
        assert_eq!((one.len(), one[0].len), (1, 0));
    }
}
