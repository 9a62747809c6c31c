//! Which heap allocations does iceoryx2 0.10 make per sample?
//!
//! An independent recording allocator (not `RtAlloc`) logs the size/align of
//! every allocation and deallocation made by the armed thread, phase by
//! phase: `loan_uninit`, `write_payload`, `send`, `receive`, drop of the
//! received sample.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use protocol::{CommandSample, Hop, ServiceQos, make_node, open_publisher, open_subscriber};

const MAX_RECORDS: usize = 16;

thread_local! {
    static ARMED: Cell<bool> = const { Cell::new(false) };
    static ALLOCS: Cell<[(usize, usize); MAX_RECORDS]> = const { Cell::new([(0, 0); MAX_RECORDS]) };
    static N_ALLOCS: Cell<usize> = const { Cell::new(0) };
    static N_FREES: Cell<usize> = const { Cell::new(0) };
}

struct Recorder;

fn armed() -> bool {
    ARMED.try_with(Cell::get).unwrap_or(false)
}

unsafe impl GlobalAlloc for Recorder {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if armed() {
            let n = N_ALLOCS.get();
            if n < MAX_RECORDS {
                let mut a = ALLOCS.get();
                a[n] = (layout.size(), layout.align());
                ALLOCS.set(a);
            }
            N_ALLOCS.set(n + 1);
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        if armed() {
            N_FREES.set(N_FREES.get() + 1);
        }
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if armed() {
            N_ALLOCS.set(N_ALLOCS.get() + 1);
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static A: Recorder = Recorder;

/// (allocation layouts, number of deallocations) made while running `f`.
fn record<R>(f: impl FnOnce() -> R) -> (R, Vec<(usize, usize)>, usize) {
    N_ALLOCS.set(0);
    N_FREES.set(0);
    ARMED.set(true);
    let r = f();
    ARMED.set(false);
    let n = N_ALLOCS.get();
    let layouts = ALLOCS.get()[..n.min(MAX_RECORDS)].to_vec();
    (r, layouts, N_FREES.get())
}

#[test]
fn one_small_allocation_per_loan_none_in_send_or_receive() {
    let ns = format!("tp_rtalloc_census_{}", std::process::id());
    let node = make_node(&ns, "census").unwrap();
    let hop = Hop::MasterToShim.service();
    let publisher = open_publisher::<CommandSample>(&node, &ns, hop, &ServiceQos::DATA).unwrap();
    let subscriber = open_subscriber::<CommandSample>(&node, &ns, hop, &ServiceQos::DATA).unwrap();

    // Warm up: connections and lazily created state settle on first use.
    for seq in 0..100 {
        let s = publisher.loan_uninit().unwrap();
        s.write_payload(CommandSample {
            seq,
            ..Default::default()
        })
        .send()
        .unwrap();
        while subscriber.receive().unwrap().is_some() {}
    }

    for seq in 100..110 {
        let (uninit, loan_allocs, loan_frees) = record(|| publisher.loan_uninit().unwrap());
        let (sample, write_allocs, _) = record(|| {
            uninit.write_payload(CommandSample {
                seq,
                ..Default::default()
            })
        });
        let (_, send_allocs, send_frees) = record(|| sample.send().unwrap());
        let (received, recv_allocs, recv_frees) = record(|| subscriber.receive().unwrap());
        assert_eq!(received.as_ref().map(|s| s.payload().seq), Some(seq));
        let (_, drop_allocs, drop_frees) = record(|| drop(received));

        if seq == 100 {
            eprintln!(
                "iceoryx2 census: loan_uninit allocs {loan_allocs:?} frees {loan_frees}; \
                 write_payload allocs {write_allocs:?}; send allocs {send_allocs:?} \
                 frees {send_frees}; receive allocs {recv_allocs:?} frees {recv_frees}; \
                 drop(sample) allocs {drop_allocs:?} frees {drop_frees}"
            );
        }
        assert_eq!(
            loan_allocs.len(),
            1,
            "exactly one allocation per loan_uninit"
        );
        let (size, align) = loan_allocs[0];
        assert!(
            size <= rtalloc::MAX_BLOCK && align <= 16,
            "the loan's allocation ({size} B, align {align}) fits an RtAlloc class"
        );
        assert_eq!(loan_frees, 0);
        assert!(write_allocs.is_empty());
        assert!(send_allocs.is_empty(), "send does not allocate");
        assert_eq!(send_frees, 1, "send releases the loan's allocation");
        assert!(recv_allocs.is_empty(), "receive does not allocate");
        assert_eq!(recv_frees, 0);
        assert!(drop_allocs.is_empty());
        assert_eq!(drop_frees, 0);
    }
}
