//! What a crossing's own iceoryx2 subscriber loses: while the data path
//! waits (a send held by a peer that stopped reading, a thread off the
//! CPU), the local publisher keeps publishing, and once the subscriber's
//! queue is full it overwrites the oldest sample. iceoryx2 0.10 tells
//! neither side; these samples are never stamped, so no peer counts them
//! between the bridges either.
//!
//! A hop's samples carry their `seq` (`protocol::hop_seq`), so the data
//! path sees the gaps in what it takes. A gap is not yet a loss: the
//! publisher may have skipped a step (a missed deadline), the shim's model
//! dropped it, or it comes later (the shim reorders). An overflow leaves
//! the queue full: the sample taken right after its gap has `capacity - 1`
//! newer ones queued behind it, so at least that many receives in a row
//! find a sample. A gap followed by fewer before the queue is empty is no
//! overflow and is forgotten; one followed by that many is suspect, and
//! what of it is still not taken [`SETTLE_NS`] later (or when the bridge
//! stops) is told: seqs that may hold lost samples (`telepass account`
//! knows which of them were published). Nothing here allocates but a
//! suspect gap (an overflow's).

/// Gaps waiting for their run to tell (beyond, the oldest is confirmed
/// early: a run that long is long past one queue).
const PENDING: usize = 8;
/// The seqs whose takes are remembered (8 s at 1 kHz).
const WINDOW: u64 = 8192;
const WORDS: usize = (WINDOW / 64) as usize;
/// A hop's samples come out of order (the shim's jittered delay reorders
/// them: up to 0.2 s in rt-config/soak.toml): a seq of a confirmed gap not
/// taken this long after is lost.
const SETTLE_NS: u64 = 2_000_000_000;

/// What a service's backlog may have lost: seq ranges, and its queue length.
#[derive(Debug, Default)]
pub(crate) struct Overflowed {
    pub capacity: u64,
    pub ranges: Vec<(u64, u64)>,
}

/// One crossing's watch on the seqs it takes.
#[derive(Debug)]
pub(crate) struct Backlog {
    /// The subscriber's queue length.
    capacity: u64,
    /// The highest seq taken.
    max: Option<u64>,
    /// Bit `s % WINDOW`: seq `s` of `(max - WINDOW, max]` was taken.
    taken: [u64; WORDS],
    /// Receives in a row that found a sample.
    run: u64,
    /// Gaps `(first, last seq missing, run when seen)`.
    pending: [(u64, u64, u64); PENDING],
    n_pending: usize,
    /// Gaps that came with a full queue `(first, last, when confirmed)`:
    /// what of them is still not taken once they settle is lost.
    suspects: Vec<(u64, u64, u64)>,
}

impl Backlog {
    pub(crate) fn new(capacity: usize) -> Self {
        Self {
            capacity: capacity.max(1) as u64,
            max: None,
            taken: [0; WORDS],
            run: 0,
            pending: [(0, 0, 0); PENDING],
            n_pending: 0,
            suspects: Vec::new(),
        }
    }

    fn bit(s: u64) -> (usize, u64) {
        (((s % WINDOW) / 64) as usize, 1 << (s % 64))
    }

    fn was_taken(&self, s: u64) -> bool {
        let (w, m) = Self::bit(s);
        match self.max {
            Some(max) if s <= max && max - s < WINDOW => self.taken[w] & m != 0,
            _ => false,
        }
    }

    fn mark(&mut self, s: u64, on: bool) {
        let (w, m) = Self::bit(s);
        if on {
            self.taken[w] |= m;
        } else {
            self.taken[w] &= !m;
        }
    }

    /// A receive found the queue empty at `now_ns`: no gap pending was an
    /// overflow; settled suspects are told to `lost(first, last)`.
    pub(crate) fn empty(&mut self, now_ns: u64, lost: impl FnMut(u64, u64)) {
        self.run = 0;
        self.n_pending = 0;
        self.settle(Some(now_ns), lost);
    }

    /// A sample `seq` was taken at `now_ns`.
    pub(crate) fn taken(&mut self, seq: u64, now_ns: u64, mut lost: impl FnMut(u64, u64)) {
        self.run += 1;
        match self.max {
            Some(max) if seq > max => {
                if seq - max >= WINDOW {
                    self.taken = [0; WORDS];
                } else {
                    (max + 1..seq).for_each(|s| self.mark(s, false));
                }
                if seq > max + 1 {
                    if self.n_pending == PENDING {
                        let (a, b, _) = self.pending[0];
                        self.suspects.push((a, b, now_ns));
                        self.pending.copy_within(1.., 0);
                        self.n_pending -= 1;
                    }
                    self.pending[self.n_pending] = (max + 1, seq - 1, self.run);
                    self.n_pending += 1;
                }
                self.max = Some(seq);
            }
            // Out of order: a gap filled.
            Some(max) if max - seq < WINDOW => {}
            // None yet, or far below (another run): start again.
            _ => {
                self.settle(None, &mut lost);
                self.taken = [0; WORDS];
                self.n_pending = 0;
                self.max = Some(seq);
            }
        }
        self.mark(seq, true);
        let full = self.capacity - 1;
        let mut kept = 0;
        for i in 0..self.n_pending {
            let (a, b, at) = self.pending[i];
            if self.run - at >= full {
                self.suspects.push((a, b, now_ns));
            } else {
                self.pending[kept] = self.pending[i];
                kept += 1;
            }
        }
        self.n_pending = kept;
        self.settle(Some(now_ns), lost);
    }

    /// Tells what the settled suspects (all, with `None`) still miss.
    fn settle(&mut self, now_ns: Option<u64>, mut lost: impl FnMut(u64, u64)) {
        if self.suspects.is_empty() {
            return;
        }
        let max = self.max.unwrap_or(0);
        let mut i = 0;
        while i < self.suspects.len() {
            let (a, b, when) = self.suspects[i];
            let due = now_ns.is_none_or(|t| t.saturating_sub(when) >= SETTLE_NS)
                || max.saturating_sub(a) + 1 >= WINDOW;
            if !due {
                i += 1;
                continue;
            }
            self.suspects.swap_remove(i);
            let mut from = None;
            for s in a..=b {
                match (self.was_taken(s), from) {
                    (false, None) => from = Some(s),
                    (true, Some(f)) => {
                        lost(f, s - 1);
                        from = None;
                    }
                    _ => {}
                }
            }
            if let Some(f) = from {
                lost(f, b);
            }
        }
    }

    /// At the end: every suspect told as it stands.
    pub(crate) fn flush(&mut self, lost: impl FnMut(u64, u64)) {
        self.settle(None, lost);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const LATER: u64 = SETTLE_NS + 1;

    fn take(b: &mut Backlog, seqs: impl IntoIterator<Item = u64>) -> Vec<(u64, u64)> {
        let mut out = Vec::new();
        for s in seqs {
            b.taken(s, 0, |x, y| out.push((x, y)));
        }
        out
    }

    fn settled(b: &mut Backlog) -> Vec<(u64, u64)> {
        let mut out = Vec::new();
        b.empty(LATER, |x, y| out.push((x, y)));
        out
    }

    #[test]
    fn a_gap_followed_by_a_full_queue_is_told_once_settled() {
        let mut b = Backlog::new(4);
        assert!(take(&mut b, 1..=5).is_empty());
        b.empty(0, |_, _| panic!());
        // The data path was held: 6..=9 overwritten, 10..=13 queued.
        assert!(take(&mut b, 10..=13).is_empty());
        assert_eq!(settled(&mut b), vec![(6, 9)]);
        assert!(take(&mut b, 14..=20).is_empty());
        assert!(settled(&mut b).is_empty());
    }

    #[test]
    fn a_gap_the_queue_did_not_fill_behind_is_no_overflow() {
        let mut b = Backlog::new(4);
        take(&mut b, 1..=5);
        b.empty(0, |_, _| panic!());
        // A missed step: 6 never published, 7 and 8 found, then empty.
        assert!(take(&mut b, [7, 8]).is_empty());
        assert!(settled(&mut b).is_empty());
    }

    #[test]
    fn what_comes_out_of_order_is_not_lost() {
        let mut b = Backlog::new(3);
        // Full queue behind the gap 4..=7, then 5 and 6 arrive late.
        take(&mut b, [1, 2, 3, 8, 9, 10, 5, 6]);
        assert_eq!(settled(&mut b), vec![(4, 4), (7, 7)]);
    }

    #[test]
    fn a_gap_mid_drain_counts_from_where_it_was_seen() {
        let mut b = Backlog::new(3);
        // 4 and 5 skipped while the send of 3 waited; 6, 7 queued: not yet
        // a full queue of 3 behind the gap.
        take(&mut b, [1, 2, 3, 6, 7]);
        assert!(settled(&mut b).is_empty());
        take(&mut b, [10, 11, 12]);
        assert_eq!(settled(&mut b), vec![(8, 9)]);
    }

    #[test]
    fn a_queue_of_one_tells_every_gap_at_the_end() {
        let mut b = Backlog::new(1);
        assert!(take(&mut b, [1, 3, 4, 8]).is_empty());
        let mut out = Vec::new();
        b.flush(|x, y| out.push((x, y)));
        assert_eq!(out, vec![(2, 2), (5, 7)]);
        b.flush(|_, _| panic!("told twice"));
    }

    #[test]
    fn another_run_far_below_starts_again() {
        let mut b = Backlog::new(1);
        take(&mut b, [WINDOW * 3, WINDOW * 3 + 2]);
        let mut out = Vec::new();
        // The suspect is told as it stands, then the count starts at 1.
        b.taken(1, 0, |x, y| out.push((x, y)));
        assert_eq!(out, vec![(WINDOW * 3 + 1, WINDOW * 3 + 1)]);
        assert!(take(&mut b, [2, 3]).is_empty());
        b.flush(|_, _| panic!("nothing pending"));
    }
}
