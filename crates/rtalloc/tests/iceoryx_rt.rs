//! An iceoryx2 loan_uninit → write_payload → send → receive loop under the
//! global `RtAlloc`: after warm-up, no allocation reaches `System` and no
//! page is faulted in.
// Test code without libtest (`harness = false`): unwrap is the assertion.
#![allow(clippy::unwrap_used)]

use rtalloc::{PoolConfig, RtAlloc, thread_allocs};

use protocol::{
    CommandSample, Hop, ServiceQos, TestNamespace, make_node, open_publisher, open_subscriber,
};

#[global_allocator]
static ALLOC: RtAlloc = RtAlloc::new();

const WARM_UP: u64 = 5_000;
const ITERATIONS: u64 = 10_000;

/// Minor page faults of the calling thread (RUSAGE_THREAD excludes the
/// harness's other threads).
fn minor_faults() -> i64 {
    let mut ru = std::mem::MaybeUninit::<libc::rusage>::zeroed();
    // SAFETY: `ru` is a valid out-pointer for getrusage.
    let rc = unsafe { libc::getrusage(libc::RUSAGE_THREAD, ru.as_mut_ptr()) };
    assert_eq!(rc, 0);
    // SAFETY: initialised by the successful call (and zeroed before).
    unsafe { ru.assume_init() }.ru_minflt
}

fn steady_state_loop_is_pool_only_and_fault_free() {
    ALLOC.reserve(&PoolConfig::default()).unwrap();

    // Dropped last: removes the namespace's files and fails if any is left.
    let ns = TestNamespace::new(format!("tp_rtalloc_loop_{}", std::process::id()));
    let node = make_node(&ns, "loop").unwrap();
    let hop = Hop::ShimToSlave.service();
    let publisher = open_publisher::<CommandSample>(&node, &ns, hop, &ServiceQos::DATA).unwrap();
    let subscriber = open_subscriber::<CommandSample>(&node, &ns, hop, &ServiceQos::DATA).unwrap();

    // One cycle: everything a relay does per sample. Returns the seq read back.
    let cycle = |seq: u64| -> u64 {
        let sample = publisher
            .loan_uninit()
            .unwrap()
            .write_payload(CommandSample {
                seq,
                x_m_rad: 0.1,
                ..Default::default()
            });
        sample.send().unwrap();
        let got = subscriber.receive().unwrap().map(|s| s.payload().seq);
        got.unwrap_or(u64::MAX)
    };

    // Warm-up cycles through every shared-memory chunk and queue slot
    // (buffer 512 ≪ 5000), so all pages the loop touches are resident.
    for seq in 0..WARM_UP {
        assert_eq!(cycle(seq), seq);
    }

    let (s0, t0, f0) = (ALLOC.stats(), thread_allocs(), minor_faults());
    let mut mismatches = 0u64;
    for seq in WARM_UP..WARM_UP + ITERATIONS {
        mismatches += u64::from(cycle(seq) != seq);
    }
    let (s1, t1, f1) = (ALLOC.stats(), thread_allocs(), minor_faults());
    let d = s1.since(&s0);
    eprintln!(
        "{ITERATIONS} iterations: thread allocs {}, {d:?}, minor faults {}",
        t1 - t0,
        f1 - f0
    );

    assert_eq!(mismatches, 0);
    assert_eq!(d.fallbacks(), 0, "no allocation reached System");
    // iceoryx2 0.10: exactly one small allocation per loan, freed in send.
    assert_eq!(d.allocs, ITERATIONS);
    assert_eq!(t1 - t0, ITERATIONS, "all of them on this thread");
    assert_eq!((d.pool_hits, d.pool_frees), (ITERATIONS, ITERATIONS));
    assert_eq!(d.reallocs, 0);
    assert_eq!(f1 - f0, 0, "no page faults after warm-up");

    // Control: the counter does see faults. 64 fresh pages (a large request:
    // System, mmap-backed) fault on first write.
    let mut pages: Vec<u8> = Vec::with_capacity(64 * 4096);
    let f2 = minor_faults();
    for i in 0..64 {
        pages.spare_capacity_mut()[i * 4096].write(1);
    }
    assert!(minor_faults() - f2 >= 32, "fault counter is live");
}

/// `harness = false`: no libtest threads run beside the measured code.
fn main() {
    steady_state_loop_is_pool_only_and_fault_free();
    println!("test steady_state_loop_is_pool_only_and_fault_free ... ok");
}
