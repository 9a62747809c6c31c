//! A lock-free single-producer single-consumer ring of `Copy` values: how
//! telemetry rows leave a real-time loop. The loop pushes (one slot write and
//! two atomic operations, never a wait: a full ring counts the value as
//! dropped), a writer thread pops in batches.
//!
//! All slots are allocated and written at construction, so pushing never
//! allocates and never faults a page. Capacity is a power of two.

use std::cell::UnsafeCell;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};

struct Shared<T> {
    slots: Box<[UnsafeCell<T>]>,
    mask: usize,
    /// Next slot the producer writes (only the producer stores it).
    head: AtomicUsize,
    /// Next slot the consumer reads (only the consumer stores it).
    tail: AtomicUsize,
    dropped: AtomicU64,
    pushed: AtomicU64,
}

// SAFETY: a slot is written only by the producer while it lies in
// `[head, tail + capacity)` (free) and read only by the consumer while it lies
// in `[tail, head)` (filled); `head` is published with Release after the
// write and read with Acquire before the read, and `tail` likewise the other
// way, so no slot is accessed by both at once.
unsafe impl<T: Send> Sync for Shared<T> {}

/// The producing end (the loop thread). Not `Clone`: one producer.
pub struct Producer<T> {
    shared: Arc<Shared<T>>,
}

/// The consuming end (the writer thread).
pub struct Consumer<T> {
    shared: Arc<Shared<T>>,
}

impl<T> std::fmt::Debug for Producer<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Producer")
            .field("capacity", &(self.shared.mask + 1))
            .finish()
    }
}

impl<T> std::fmt::Debug for Consumer<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Consumer")
            .field("capacity", &(self.shared.mask + 1))
            .finish()
    }
}

/// A ring of at least `min_capacity` slots (rounded up to a power of two,
/// at least 2), every slot written now.
pub fn ring<T: Copy + Default + Send>(min_capacity: usize) -> (Producer<T>, Consumer<T>) {
    let cap = min_capacity.max(2).next_power_of_two();
    let slots: Box<[UnsafeCell<T>]> = (0..cap).map(|_| UnsafeCell::new(T::default())).collect();
    let shared = Arc::new(Shared {
        slots,
        mask: cap - 1,
        head: AtomicUsize::new(0),
        tail: AtomicUsize::new(0),
        dropped: AtomicU64::new(0),
        pushed: AtomicU64::new(0),
    });
    (
        Producer {
            shared: shared.clone(),
        },
        Consumer { shared },
    )
}

impl<T: Copy> Producer<T> {
    /// Appends `v`; false (and counted as dropped) when the ring is full.
    #[inline]
    pub fn push(&mut self, v: T) -> bool {
        let s = &*self.shared;
        let head = s.head.load(Ordering::Relaxed);
        let tail = s.tail.load(Ordering::Acquire);
        if head.wrapping_sub(tail) > s.mask {
            s.dropped.fetch_add(1, Ordering::Relaxed);
            return false;
        }
        if let Some(cell) = s.slots.get(head & s.mask) {
            // SAFETY: the slot is free (see `Shared`): the consumer is done
            // with it (tail Acquire) and will not read it before `head` moves.
            unsafe { *cell.get() = v };
        }
        s.head.store(head.wrapping_add(1), Ordering::Release);
        s.pushed.fetch_add(1, Ordering::Relaxed);
        true
    }

    /// Values refused because the ring was full.
    pub fn dropped(&self) -> u64 {
        self.shared.dropped.load(Ordering::Relaxed)
    }

    pub fn capacity(&self) -> usize {
        self.shared.mask + 1
    }
}

impl<T: Copy> Consumer<T> {
    /// Pops every value present now, oldest first, into `f`; returns how many.
    pub fn drain(&mut self, mut f: impl FnMut(&T)) -> usize {
        let s = &*self.shared;
        let tail = s.tail.load(Ordering::Relaxed);
        let head = s.head.load(Ordering::Acquire);
        let n = head.wrapping_sub(tail);
        for i in 0..n {
            if let Some(cell) = s.slots.get(tail.wrapping_add(i) & s.mask) {
                // SAFETY: filled slot (see `Shared`); the producer will not
                // write it before `tail` moves past it.
                f(unsafe { &*cell.get() });
            }
        }
        s.tail.store(head, Ordering::Release);
        n
    }

    /// Values refused because the ring was full.
    pub fn dropped(&self) -> u64 {
        self.shared.dropped.load(Ordering::Relaxed)
    }

    /// Values accepted so far.
    pub fn pushed(&self) -> u64 {
        self.shared.pushed.load(Ordering::Relaxed)
    }

    pub fn capacity(&self) -> usize {
        self.shared.mask + 1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn full_ring_drops_and_counts() {
        let (mut p, mut c) = ring::<u32>(3);
        assert_eq!(p.capacity(), 4);
        for v in 0..6 {
            p.push(v);
        }
        assert_eq!(p.dropped(), 2);
        let mut got = Vec::new();
        assert_eq!(c.drain(|v| got.push(*v)), 4);
        assert_eq!(got, [0, 1, 2, 3]);
        assert!(p.push(9));
        got.clear();
        c.drain(|v| got.push(*v));
        assert_eq!(got, [9]);
        assert_eq!(c.pushed(), 5);
    }

    #[test]
    fn two_threads_deliver_exactly_what_was_accepted_in_order() {
        let (mut p, mut c) = ring::<u64>(64);
        const N: u64 = 200_000;
        let producer = std::thread::spawn(move || {
            // The producer's own verdict on every value.
            let accepted: Vec<u64> = (1..=N).filter(|&v| p.push(v)).collect();
            (accepted, p.dropped())
        });
        let mut got = Vec::with_capacity(N as usize);
        while !producer.is_finished() {
            c.drain(|v| got.push(*v));
        }
        // Joined: every push happened before this drain.
        let (accepted, dropped) = producer.join().unwrap_or_default();
        c.drain(|v| got.push(*v));
        // What arrives is exactly what push accepted, oldest first: nothing
        // refused shows up, nothing accepted is lost or repeated.
        assert!(
            got == accepted,
            "{} received, {} accepted",
            got.len(),
            accepted.len()
        );
        // Every refusal is counted, once, on both ends.
        assert_eq!(dropped, N - accepted.len() as u64);
        assert_eq!(c.dropped(), dropped);
        assert_eq!(c.pushed(), accepted.len() as u64);
    }

    #[test]
    fn a_consumer_that_keeps_up_loses_nothing() {
        // The producer never has more than a ring's worth outstanding: it
        // pushes a full ring, then waits until the consumer has drained it.
        let (mut p, mut c) = ring::<u64>(64);
        let cap = p.capacity() as u64;
        const BATCHES: u64 = 1000;
        let (filled_tx, filled_rx) = std::sync::mpsc::sync_channel::<()>(0);
        let (drained_tx, drained_rx) = std::sync::mpsc::sync_channel::<()>(0);
        let producer = std::thread::spawn(move || {
            let mut refused = 0u64;
            for b in 0..BATCHES {
                for v in b * cap + 1..=(b + 1) * cap {
                    refused += u64::from(!p.push(v));
                }
                if filled_tx.send(()).is_err() || drained_rx.recv().is_err() {
                    break;
                }
            }
            (refused, p.dropped())
        });
        let mut got = Vec::new();
        for _ in 0..BATCHES {
            filled_rx.recv().unwrap_or_default();
            assert_eq!(c.drain(|v| got.push(*v)) as u64, cap);
            drained_tx.send(()).unwrap_or_default();
        }
        let (refused, dropped) = producer.join().unwrap_or((u64::MAX, u64::MAX));
        assert_eq!((refused, dropped, c.dropped()), (0, 0, 0));
        assert!(
            got.iter().copied().eq(1..=BATCHES * cap),
            "{} values",
            got.len()
        );
    }
}
