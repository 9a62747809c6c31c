//! Live frames: what the writer hands a recording (rows, tapped samples,
//! interval statistics, the resolved config), also published on
//! `{namespace}/telemetry` as `protocol::TelemetryFrame`s for live viewers,
//! in the recording's JSON (`recording::channels`, the one definition).
//!
//! Only the writer thread touches them, never the loop. Nothing is encoded
//! while no viewer is subscribed: the subscriber count is read once a flush.
//! And they never hold the writer up: each flush gives the live frames a
//! budget of time ([`Frames::refresh`]); a row or sample past it is shed,
//! its frame's `seq` skipped, so a viewer counts it lost and says so, and
//! the CSV, the recording and the interval statistics stay on time (a
//! writer encoding every message for a viewer on a loaded machine fell
//! seconds behind and published no statistics at all).

use protocol::{FrameKind, Hop, Role, StatsSample, TelemetryFrame, WirePcMode, split_message};
use ptdpc::PcMode;
use recording::{Recorder, channels};
use serde::Serialize;
use serde_json::Value;
use telemetry::tap::{SampleEvent, TapEnd};

/// The config goes out again this often while a viewer is subscribed, so
/// one that attaches mid-run has it within a second.
const CONFIG_EVERY_NS: u64 = 1_000_000_000;

/// At most this thinning (every 16th row or sample) while over budget.
const MAX_STRIDE: u64 = 16;

/// Rows, and a sent and a received stream for each hop (wire 1..=6).
const STREAMS: usize = 1 + 2 * 7;

/// Where the frames go (the process's iceoryx2 publisher).
pub trait FrameSink {
    /// Whether a viewer is subscribed now.
    fn wanted(&self) -> bool;
    /// False when the frame could not be published.
    fn send(&mut self, f: &TelemetryFrame) -> bool;
}

/// Opens the sink inside the writer thread (an iceoryx2 node belongs to the
/// thread that made it). An error is reported once and the writer goes on
/// without publishing.
pub type FrameFactory = Box<dyn FnOnce() -> Result<Box<dyn FrameSink>, String> + Send>;

/// What the writer needs to publish frames.
pub struct FrameSpec {
    pub mode: PcMode,
    /// The resolved config (TOML), as a recording attaches it.
    pub config_toml: String,
    pub open: FrameFactory,
}

impl std::fmt::Debug for FrameSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FrameSpec")
            .field("mode", &self.mode)
            .finish_non_exhaustive()
    }
}

/// The writer's live publisher.
pub struct Frames {
    sink: Box<dyn FrameSink>,
    head: Box<TelemetryFrame>,
    mode: PcMode,
    config: Vec<u8>,
    wanted: bool,
    next_config_ns: u64,
    /// This flush's budget, in the writer thread's CPU time spent encoding
    /// and publishing rows and samples (`rt::thread_cpu_ns`): past it, the
    /// rest are shed.
    budget_ns: u64,
    spent_ns: u64,
    /// The last flush ran out of budget.
    over: bool,
    /// While flushes run out of budget, only every `stride`-th row or
    /// sample goes (doubling up to [`MAX_STRIDE`], halving back once one
    /// does not): every topic thinned alike rather than the last drained
    /// starved.
    stride: u64,
    /// Rows or samples each stream (rows; a tap) offered this flush: the
    /// first of each always goes, so a 5 Hz stream is never thinned away.
    this_flush: [u64; STREAMS],
    /// Whether a viewer was ever subscribed.
    pub ever_wanted: bool,
    /// Messages (rows, samples, statistics, the config) and the frames
    /// they took.
    pub messages: u64,
    pub frames: u64,
    /// Frames iceoryx2 refused (no sample to loan).
    pub refused: u64,
    /// Rows and samples shed (past a flush's budget), one frame each.
    pub shed: u64,
}

impl std::fmt::Debug for Frames {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Frames")
            .field("wanted", &self.wanted)
            .field("seq", &self.head.seq)
            .field("refused", &self.refused)
            .field("shed", &self.shed)
            .finish_non_exhaustive()
    }
}

impl Frames {
    pub fn new(
        sink: Box<dyn FrameSink>,
        role: Role,
        incarnation: u32,
        mode: PcMode,
        config_toml: &str,
    ) -> Self {
        let mut head = Box::new(TelemetryFrame {
            seq: 1,
            role: role.to_wire(),
            incarnation,
            pc_mode: WirePcMode::from(mode).to_wire(),
            ..TelemetryFrame::ZERO
        });
        head.kind = FrameKind::Config.to_wire();
        let config = channels::config_json(role, incarnation, mode, config_toml);
        Self {
            sink,
            head,
            mode,
            config: channels::to_bytes(&config),
            wanted: false,
            next_config_ns: 0,
            budget_ns: u64::MAX,
            spent_ns: 0,
            over: false,
            stride: 1,
            this_flush: [0; STREAMS],
            ever_wanted: false,
            messages: 0,
            frames: 0,
            refused: 0,
            shed: 0,
        }
    }

    /// Once a flush: is a viewer subscribed? While one is, the config goes
    /// out every [`CONFIG_EVERY_NS`], and rows and samples until this
    /// flush's encoding has cost `budget_ns` of this thread's CPU time (the
    /// CSV's and the recording's own work is not counted: a recording slow
    /// to compress does not thin the live frames by itself; a writer that
    /// has fallen behind, with more rows per flush, does).
    pub fn refresh(&mut self, now_ns: u64, budget_ns: u64) {
        self.budget_ns = budget_ns;
        self.spent_ns = 0;
        self.stride = if self.over {
            (self.stride * 2).min(MAX_STRIDE)
        } else {
            (self.stride / 2).max(1)
        };
        self.over = false;
        self.this_flush = [0; STREAMS];
        let was = self.wanted;
        self.wanted = self.sink.wanted();
        self.ever_wanted |= self.wanted;
        if self.wanted && (!was || now_ns >= self.next_config_ns) {
            self.next_config_ns = now_ns.saturating_add(CONFIG_EVERY_NS);
            let config = std::mem::take(&mut self.config);
            self.send_bytes(FrameKind::Config, None, now_ns, &config);
            self.config = config;
        }
    }

    pub fn wanted(&self) -> bool {
        self.wanted
    }

    pub fn mode(&self) -> PcMode {
        self.mode
    }

    /// Past this flush's budget: the message is shed, its one frame's seq
    /// skipped (a row or a sample always fits one frame).
    fn over_budget(&mut self, stream: usize) -> bool {
        let Some(n) = self.this_flush.get_mut(stream) else {
            return false;
        };
        *n += 1;
        if *n == 1 {
            return false;
        }
        let thinned = !n.is_multiple_of(self.stride);
        if !thinned && self.spent_ns < self.budget_ns {
            return false;
        }
        self.over |= !thinned;
        self.head.seq = self.head.seq.wrapping_add(1);
        self.shed += 1;
        true
    }

    /// Whether a viewer takes this stream's next message (else it is shed,
    /// or nobody is subscribed).
    fn admit(&mut self, stream: usize) -> bool {
        self.wanted && !self.over_budget(stream)
    }

    /// One row to the recording (if any) and the live frames (if a viewer
    /// takes it), encoded once for both.
    pub fn row<R: Serialize + Default>(
        live: Option<&mut Self>,
        rec: Option<&mut Recorder>,
        wake_ns: u64,
        step: u64,
        row: &R,
    ) {
        let live = live.and_then(|f| f.admit(0).then_some(f));
        if live.is_none() && rec.is_none() {
            return;
        }
        let t0 = live.is_some().then(rt::thread_cpu_ns);
        let message = channels::to_bytes(&channels::row_json(wake_ns, step, row));
        let encoded = t0.map(|t0| rt::thread_cpu_ns().saturating_sub(t0));
        if let Some(r) = rec {
            r.row_encoded::<R>(wake_ns, &message);
        }
        if let Some(f) = live {
            f.send_timed(FrameKind::Row, None, wake_ns, &message, encoded);
        }
    }

    /// One tapped sample to the recording and the live frames, likewise.
    pub fn sample(
        live: Option<&mut Self>,
        rec: Option<&mut Recorder>,
        hop: Hop,
        end: TapEnd,
        ev: &SampleEvent,
    ) {
        let stream = 1 + 2 * hop.to_wire() as usize + usize::from(end == TapEnd::Received);
        let live = live.and_then(|f| f.admit(stream).then_some(f));
        if live.is_none() && rec.is_none() {
            return;
        }
        let t0 = live.is_some().then(rt::thread_cpu_ns);
        let v = channels::sample_json(&ev.sample, end, ev.t_ns, ev.accepted);
        let message = channels::to_bytes(&v);
        let encoded = t0.map(|t0| rt::thread_cpu_ns().saturating_sub(t0));
        if let Some(r) = rec {
            r.sample_encoded(hop, end, ev.t_ns, &message);
        }
        if let Some(f) = live {
            let kind = match end {
                TapEnd::Sent => FrameKind::Sent,
                TapEnd::Received => FrameKind::Received,
            };
            f.send_timed(kind, Some(hop), ev.t_ns, &message, encoded);
        }
    }

    pub fn stats(&mut self, s: &StatsSample) {
        if self.wanted
            && let Ok(v) = serde_json::to_value(s)
        {
            self.send(FrameKind::Stats, None, s.t_ns, &v);
        }
    }

    /// Publishes a row or sample, charging the budget with its encoding
    /// (`encoded_ns`) and the publish; the recording's write is not charged.
    fn send_timed(
        &mut self,
        kind: FrameKind,
        hop: Option<Hop>,
        log_time_ns: u64,
        message: &[u8],
        encoded_ns: Option<u64>,
    ) {
        let t0 = rt::thread_cpu_ns();
        self.send_bytes(kind, hop, log_time_ns, message);
        let sent_ns = rt::thread_cpu_ns().saturating_sub(t0);
        self.spent_ns += sent_ns + encoded_ns.unwrap_or(0);
    }

    fn send(&mut self, kind: FrameKind, hop: Option<Hop>, log_time_ns: u64, v: &Value) {
        self.send_bytes(kind, hop, log_time_ns, &channels::to_bytes(v));
    }

    fn send_bytes(&mut self, kind: FrameKind, hop: Option<Hop>, log_time_ns: u64, msg: &[u8]) {
        self.head.kind = kind.to_wire();
        self.head.hop = hop.map_or(0, Hop::to_wire);
        self.head.log_time_ns = log_time_ns;
        let (sink, refused) = (&mut self.sink, &mut self.refused);
        let mut sent = 0u64;
        split_message(&self.head, msg, |f| {
            sent += 1;
            if !sink.send(f) {
                *refused += 1;
            }
        });
        self.head.seq = self.head.seq.wrapping_add(sent);
        self.messages += 1;
        self.frames += sent;
    }

    /// The account for the process's result (None: no viewer ever came).
    pub fn account(&self) -> Option<results::result::ViewerFrames> {
        self.ever_wanted.then_some(results::result::ViewerFrames {
            messages: self.messages,
            frames: self.frames,
            shed: self.shed,
            refused: self.refused,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::{Arc, Mutex};

    struct Collect(Arc<Mutex<Vec<TelemetryFrame>>>, bool);
    impl FrameSink for Collect {
        fn wanted(&self) -> bool {
            self.1
        }
        fn send(&mut self, f: &TelemetryFrame) -> bool {
            self.0.lock().unwrap().push(*f);
            true
        }
    }

    fn frames(wanted: bool) -> (Frames, Arc<Mutex<Vec<TelemetryFrame>>>) {
        let got = Arc::new(Mutex::new(Vec::new()));
        let sink = Box::new(Collect(got.clone(), wanted));
        let f = Frames::new(sink, Role::Master, 2, PcMode::Ptdpc, &"x".repeat(5000));
        (f, got)
    }

    #[derive(Serialize, Default)]
    struct Row {
        t_s: f64,
    }

    #[test]
    fn nothing_is_sent_until_a_viewer_is_subscribed() {
        let (mut f, got) = frames(false);
        f.refresh(10, u64::MAX);
        Frames::row(Some(&mut f), None, 5, 0, &Row { t_s: 0.0 });
        assert!(got.lock().unwrap().is_empty());
    }

    #[test]
    fn frames_carry_the_recordings_json_with_a_gapless_seq() {
        let (mut f, got) = frames(true);
        f.refresh(10, u64::MAX);
        Frames::row(Some(&mut f), None, 5, 3, &Row { t_s: 0.25 });
        let got = got.lock().unwrap();
        // The config (5 kB: two frames), then the row.
        assert_eq!(got.len(), 3);
        assert_eq!(got.iter().map(|f| f.seq).collect::<Vec<_>>(), [1, 2, 3]);
        assert_eq!(FrameKind::from_wire(got[0].kind), Some(FrameKind::Config));
        assert!(got[0].total_len as usize > protocol::FRAME_BYTES);
        let row = &got[2];
        assert_eq!(FrameKind::from_wire(row.kind), Some(FrameKind::Row));
        assert_eq!((row.role, row.incarnation, row.log_time_ns), (1, 2, 5));
        let v: Value = serde_json::from_slice(row.payload()).unwrap();
        assert_eq!(v, channels::row_json(5, 3, &Row { t_s: 0.25 }));
    }

    #[test]
    fn past_the_budget_rows_are_shed_as_seq_gaps() {
        let (mut f, got) = frames(true);
        // A budget already spent: the config goes, the rows do not.
        // The first row of a flush always goes.
        f.refresh(0, 0);
        Frames::row(Some(&mut f), None, 5, 3, &Row { t_s: 0.25 });
        Frames::row(Some(&mut f), None, 6, 4, &Row { t_s: 0.5 });
        Frames::row(Some(&mut f), None, 7, 5, &Row { t_s: 0.75 });
        assert_eq!(f.shed, 2);
        // The next flush, after one over budget: every second row.
        f.refresh(1, u64::MAX);
        for step in 0..4 {
            Frames::row(Some(&mut f), None, 8, 6 + step, &Row { t_s: 1.0 });
        }
        assert_eq!(f.shed, 3);
        // Within budget again: every row.
        f.refresh(2, u64::MAX);
        Frames::row(Some(&mut f), None, 9, 7, &Row { t_s: 1.25 });
        Frames::row(Some(&mut f), None, 9, 8, &Row { t_s: 1.5 });
        let got = got.lock().unwrap();
        // config 1-2, row 3, shed 4-5; row 6, 7, shed 8, row 9; rows 10, 11.
        assert_eq!(
            got.iter().map(|f| f.seq).collect::<Vec<_>>(),
            [1, 2, 3, 6, 7, 9, 10, 11]
        );
    }
}
