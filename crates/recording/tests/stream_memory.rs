//! Reading a recording holds a record at a time, not the file: the heap a
//! stream of a recording needs at its peak is the same for 10 chunks and
//! for 40, while reading the same file whole grows with it. Measured by
//! cause — live heap bytes counted by this binary's allocator — not by the
//! clock or the resident set.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use std::alloc::{GlobalAlloc, Layout, System};
use std::ops::ControlFlow;
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering::Relaxed};

use protocol::{AnySample, CommandSample, Hop, Role};
use ptdpc::PcMode;
use recording::{Item, Recorder, RecordingMeta, read, stream};
use telemetry::tap::{SampleEvent, TapEnd};

/// The system allocator, counting live bytes and their peak.
struct Counting;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

fn grew(n: usize) {
    let now = LIVE.fetch_add(n, Relaxed) + n;
    PEAK.fetch_max(now, Relaxed);
}

// SAFETY: every call is forwarded to `System` unchanged; only counters are
// added around it.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(l) };
        if !p.is_null() {
            grew(l.size());
        }
        p
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) };
        LIVE.fetch_sub(l.size(), Relaxed);
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, new: usize) -> *mut u8 {
        let q = unsafe { System.realloc(p, l, new) };
        if !q.is_null() {
            LIVE.fetch_sub(l.size(), Relaxed);
            grew(new);
        }
        q
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

/// Live heap bytes `f` added at its peak.
fn peak_of<T>(f: impl FnOnce() -> T) -> (usize, T) {
    let base = LIVE.load(Relaxed);
    PEAK.store(base, Relaxed);
    let out = f();
    (PEAK.load(Relaxed) - base, out)
}

const PER_CHUNK: u64 = 2_000;

/// `chunks` closed chunks of received commands and master rows, as a
/// process writes them.
fn write(path: &Path, chunks: u64) {
    let meta = RecordingMeta {
        role: Role::Master,
        incarnation: 0,
        mode: PcMode::Ptdpc,
        namespace: "t".into(),
        config_toml: "seed = 1\n".into(),
    };
    let mut r = Recorder::create(path, meta).unwrap();
    for k in 1..=chunks * PER_CHUNK {
        let ev = SampleEvent {
            t_ns: k * 1_000_000,
            accepted: true,
            sample: AnySample::Command(CommandSample {
                seq: k,
                x_m_rad: (k as f64 * 1e-3).sin(),
                v_m_rad_s: (k as f64 * 1e-3).cos(),
                ..Default::default()
            }),
        };
        r.sample(Hop::ShimToMaster, TapEnd::Received, &ev);
        let row = teleop::MasterRow {
            t_s: k as f64 * 1e-3,
            ..Default::default()
        };
        r.row(k * 1_000_000, k, &row);
        if k % PER_CHUNK == 0 {
            r.close_chunk();
        }
    }
    r.finish(&[]).unwrap();
}

/// (peak heap of a stream, its message bytes, peak heap of a whole read).
fn measure(path: &Path) -> (usize, u64, usize) {
    let mut bytes = 0u64;
    let (streamed, end) = peak_of(|| {
        stream(path, |item| -> Result<_, recording::RecordingError> {
            if let Item::Message { message, .. } = item {
                bytes += message.data.len() as u64;
            }
            Ok(ControlFlow::Continue(()))
        })
        .unwrap()
    });
    assert_eq!(end.damage, None);
    assert!(end.messages > 0);
    let (whole, rec) = peak_of(|| read(path).unwrap());
    assert_eq!(rec.messages.len() as u64, end.messages);
    drop(rec);
    (streamed, bytes, whole)
}

#[test]
fn a_stream_holds_a_window_whatever_the_length_of_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let (short, long) = (dir.path().join("short.mcap"), dir.path().join("long.mcap"));
    write(&short, 10);
    write(&long, 40);
    let (s_peak, s_bytes, s_whole) = measure(&short);
    let (l_peak, l_bytes, l_whole) = measure(&long);
    let report = format!(
        "short: {s_bytes} message bytes, stream peak {s_peak} B, whole read {s_whole} B; \
         long: {l_bytes} message bytes, stream peak {l_peak} B, whole read {l_whole} B"
    );
    eprintln!("{report}");
    // The counter sees the file when it is held: a whole read grows with it.
    assert!(
        l_whole > 3 * s_whole && l_whole as u64 > l_bytes,
        "{report}"
    );
    // A stream does not: four times the file, the same peak (a read buffer,
    // a record, the channels), and far below the messages it passed.
    assert!(l_peak <= s_peak + 64 * 1024, "{report}");
    assert!(l_peak < 2 << 20, "{report}");
    assert!((l_peak as u64) * 20 < l_bytes, "{report}");
}
