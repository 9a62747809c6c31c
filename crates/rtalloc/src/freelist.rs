//! A lock-free LIFO of block indices (Treiber stack) for one size class.
//!
//! The head packs `index + 1` (0 = empty) in the low 32 bits and a generation
//! tag in the high 32 bits; every successful push or pop bumps the tag, so a
//! pop that read a stale `next` cannot succeed after the head went A→B→A
//! (ABA). The links live in a side array of atomics, never inside the user's
//! block, so reading a link of a block another thread just took is a benign
//! atomic read, not a data race on user memory.

use core::sync::atomic::{AtomicU32, AtomicU64, Ordering};

const EMPTY: u32 = 0;

#[inline]
const fn pack(tag: u32, index_plus_one: u32) -> u64 {
    ((tag as u64) << 32) | index_plus_one as u64
}

#[inline]
fn unpack(head: u64) -> (u32, u32) {
    // Truncation is the point: split the two packed halves.
    ((head >> 32) as u32, head as u32)
}

/// The free list of one class. `links` has one entry per block.
#[derive(Debug)]
pub(crate) struct FreeList {
    head: AtomicU64,
}

impl FreeList {
    pub(crate) const fn new() -> Self {
        Self {
            head: AtomicU64::new(pack(0, EMPTY)),
        }
    }

    /// Links every block `0..n` into the list (`0` first). Called once,
    /// before the class is published to other threads.
    pub(crate) fn init(&self, links: &[AtomicU32]) {
        let n = links.len();
        for (i, link) in links.iter().enumerate() {
            // Block i points at i+1; the last one ends the list. `n` fits in
            // u32 (checked by the caller), so these casts do not truncate.
            let next = if i + 1 < n { (i + 2) as u32 } else { EMPTY };
            link.store(next, Ordering::Relaxed);
        }
        let first = if n > 0 { 1 } else { EMPTY };
        self.head.store(pack(0, first), Ordering::Release);
    }

    /// Takes a free block index, or `None` when the class is exhausted.
    #[inline]
    pub(crate) fn pop(&self, links: &[AtomicU32]) -> Option<usize> {
        let mut head = self.head.load(Ordering::Acquire);
        loop {
            let (tag, top) = unpack(head);
            if top == EMPTY {
                return None;
            }
            let index = (top - 1) as usize;
            // May be stale if another thread races us; the tag makes the CAS fail then.
            let next = links.get(index)?.load(Ordering::Relaxed);
            match self.head.compare_exchange_weak(
                head,
                pack(tag.wrapping_add(1), next),
                Ordering::AcqRel,
                Ordering::Acquire,
            ) {
                Ok(_) => return Some(index),
                Err(now) => head = now,
            }
        }
    }

    /// Returns block `index` to the list.
    #[inline]
    pub(crate) fn push(&self, links: &[AtomicU32], index: usize) {
        let Some(link) = links.get(index) else {
            return; // not ours: the caller checked the range, so unreachable
        };
        // index < links.len() ≤ u32::MAX - 1, so index + 1 fits.
        let me = (index + 1) as u32;
        let mut head = self.head.load(Ordering::Relaxed);
        loop {
            let (tag, top) = unpack(head);
            link.store(top, Ordering::Relaxed);
            // Release publishes the link store to the next popper.
            match self.head.compare_exchange_weak(
                head,
                pack(tag.wrapping_add(1), me),
                Ordering::Release,
                Ordering::Relaxed,
            ) {
                Ok(_) => return,
                Err(now) => head = now,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn links(n: usize) -> Vec<AtomicU32> {
        (0..n).map(|_| AtomicU32::new(0)).collect()
    }

    #[test]
    fn pops_every_block_once_then_empty() {
        let (l, f) = (links(4), FreeList::new());
        f.init(&l);
        let got: Vec<_> = (0..4).map(|_| f.pop(&l).unwrap()).collect();
        assert_eq!(got, vec![0, 1, 2, 3]);
        assert_eq!(f.pop(&l), None);
    }

    #[test]
    fn push_is_lifo_and_recycles() {
        let (l, f) = (links(3), FreeList::new());
        f.init(&l);
        let a = f.pop(&l).unwrap();
        let b = f.pop(&l).unwrap();
        f.push(&l, a);
        f.push(&l, b);
        assert_eq!(f.pop(&l), Some(b));
        assert_eq!(f.pop(&l), Some(a));
        assert_eq!(f.pop(&l), Some(2));
        assert_eq!(f.pop(&l), None);
    }

    #[test]
    fn tag_advances_on_every_operation() {
        let (l, f) = (links(1), FreeList::new());
        f.init(&l);
        let before = unpack(f.head.load(Ordering::Relaxed)).0;
        let i = f.pop(&l).unwrap();
        f.push(&l, i);
        // Same top (A→empty→A) but a different tag: a stale CAS would fail.
        let (tag, top) = unpack(f.head.load(Ordering::Relaxed));
        assert_eq!((tag, top), (before.wrapping_add(2), 1));
    }

    #[test]
    fn empty_list_pops_none() {
        let (l, f) = (links(0), FreeList::new());
        f.init(&l);
        assert_eq!(f.pop(&l), None);
    }
}
