//! A replay holds a window, not the recording: a master recorded as the
//! writer thread writes it (each row before the samples it used, a chunk
//! closed every 500 steps) replays bit for bit, and the most rows and
//! samples it held at once is the same small number for 1 000 steps and
//! for 8 000. Counted by cause (what the lanes hold), not by the clock.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use std::path::Path;

use protocol::{AnySample, FeedbackSample, Hop, Role};
use ptdpc::PcMode;
use recording::{Recorder, RecordingMeta};
use runtime::codec::{FromWire, ToWire};
use telemetry::tap::{SampleEvent, TapEnd};
use teleop::{FeedbackIn, Scenario, Vehicle};

const CONFIG: &str = include_str!("../../../rt-config/deterministic.toml");
const PERIOD_NS: u64 = 1_000_000;

/// `steps` master steps into `path`, each fed the newest of two samples
/// received since the previous step (one rejected, one accepted), and the
/// command it sent if `sent`.
fn record(path: &Path, steps: u64, sent: bool) {
    let exp = config::Experiment::parse(CONFIG, "deterministic.toml", Path::new(".")).unwrap();
    assert_eq!(exp.scenario, config::ScenarioKind::Vehicle);
    let pc = PcMode::Ptdpc;
    let mut dev = Vehicle::master(&exp, pc).unwrap();
    let step_s = runtime::process::schedule_for(Role::Master, &exp)
        .unwrap()
        .step_ns() as f64
        * 1e-9;
    let meta = RecordingMeta {
        role: Role::Master,
        incarnation: 0,
        mode: pc,
        namespace: "t".into(),
        config_toml: CONFIG.into(),
    };
    let mut r = Recorder::create(path, meta).unwrap();
    for k in 1..=steps {
        let wake = k * PERIOD_NS;
        let fb = FeedbackSample {
            seq: k,
            f_s_lbf: (k as f64 * 7e-3).sin() * 20.0,
            x_a_rad: (k as f64 * 1e-3).sin() * 0.2,
            ..Default::default()
        };
        let junk = FeedbackSample { f_s_lbf: 1e6, ..fb };
        let (row, out) = dev.step(k as f64 * step_s, step_s, Some(&FeedbackIn::from_wire(&fb)));
        // As the writer thread writes them: the rows it drained, then the
        // samples the taps hold (those the rows used among them).
        r.row(wake, k, &row);
        if sent {
            let ev = SampleEvent {
                t_ns: wake,
                accepted: true,
                sample: AnySample::Command(out.to_wire(1)),
            };
            r.sample(Hop::MasterToShim, TapEnd::Sent, &ev);
        }
        for (t_ns, accepted, s) in [(wake - PERIOD_NS / 2, false, junk), (wake - 1, true, fb)] {
            let ev = SampleEvent {
                t_ns,
                accepted,
                sample: AnySample::Feedback(s),
            };
            r.sample(Hop::ShimToMaster, TapEnd::Received, &ev);
        }
        if k % 500 == 0 {
            r.close_chunk();
        }
    }
    r.finish(&[("complete", "true".into())]).unwrap();
}

#[test]
fn a_replay_holds_the_same_window_for_a_short_and_a_long_recording() {
    let dir = tempfile::tempdir().unwrap();
    let mut peaks = Vec::new();
    for steps in [1_000, 8_000] {
        let file = dir.path().join(format!("master-{steps}.mcap"));
        record(&file, steps, false);
        let rep = replay::replay(&file).unwrap().whole(&file).unwrap();
        assert_eq!(
            rep.verdict(),
            format!("replay matches: {steps} master rows, 0 slave rows")
        );
        assert_eq!(
            rep.read.messages,
            3 * steps,
            "rows and samples: {:?}",
            rep.read
        );
        peaks.push(rep.held_peak);
    }
    // A row waits for the first sample after its wake: itself, and the
    // sample that lets it run.
    eprintln!("held at most {peaks:?} rows and samples");
    assert_eq!(peaks[0], peaks[1], "{peaks:?}");
    assert!(peaks[1] <= 4, "{peaks:?}");
}

/// Not a check: a soak-sized recording (540 000 steps, as many master rows
/// as a 10-minute soak) for measuring `telepass replay` and `plot`:
/// `TELEPASS_LONG_MCAP=/tmp/synthetic.mcap cargo test -p replay --test window -- --ignored`
/// (`TELEPASS_LONG_STEPS` for another length).
#[test]
#[ignore = "writes a soak-sized recording for measurements"]
fn write_a_long_recording() {
    let path = std::env::var_os("TELEPASS_LONG_MCAP").expect("TELEPASS_LONG_MCAP=FILE.mcap");
    let steps = std::env::var("TELEPASS_LONG_STEPS").map_or(540_000, |s| s.parse().unwrap());
    record(Path::new(&path), steps, true);
}
