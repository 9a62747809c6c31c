//! Per-sequence accounting: which sequence numbers a port saw, allocation-free.
//!
//! A [`SeqMap`] is a bitmap over `1..=capacity`, allocated and written before
//! the loop (so marking a bit never faults a page), plus a duplicate counter
//! (the bit was already set) and a reorder counter (below the highest seq
//! seen and not a duplicate). At the end of a run it becomes a [`SeqSet`]: the
//! set bits as run-length ranges, small when the set is mostly contiguous,
//! written into the process's `.seq.json` and compared by the soak.

use serde::{Deserialize, Serialize};

/// Bitmap of seen sequence numbers with duplicate and reorder counters.
#[derive(Debug, Clone)]
pub struct SeqMap {
    words: Vec<u64>,
    capacity: u64,
    count: u64,
    max_seen: u64,
    duplicates: u64,
    reordered: u64,
    /// Seqs 0 or above `capacity`: not recorded (the run was longer than
    /// pre-allocated for, or a rogue sequence number).
    beyond: u64,
}

/// What [`SeqMap::mark`] found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mark {
    /// First time, in order (above every seq seen before).
    New,
    /// First time, but below the highest seq seen.
    Reordered,
    Duplicate,
    /// 0 or above the capacity: counted, not recorded.
    Beyond,
}

impl SeqMap {
    /// Room for seqs `1..=capacity`, every page written now.
    pub fn new(capacity: u64) -> Self {
        let n_words = usize::try_from(capacity / 64 + 1).unwrap_or(usize::MAX / 8);
        let mut words = vec![0u64; n_words];
        // A zeroed allocation's pages are mapped lazily, on first touch: in
        // the loop. Write one word per page now (an opaque value, so the
        // store is not elided as redundant).
        for w in words.iter_mut().step_by(512) {
            *w = std::hint::black_box(0);
        }
        Self {
            words,
            capacity,
            count: 0,
            max_seen: 0,
            duplicates: 0,
            reordered: 0,
            beyond: 0,
        }
    }

    /// Capacity for a run of `duration_s` at `hz` with slack for rounding,
    /// a late start command and a run slightly longer than announced.
    pub fn capacity_for(duration_s: f64, hz: f64) -> u64 {
        let n = (duration_s.max(0.0) * hz * 1.01).ceil();
        if n.is_finite() && n < 1e12 {
            n as u64 + 1024
        } else {
            1 << 20
        }
    }

    /// Records one sighting of `seq`. No allocation, O(1).
    #[inline]
    pub fn mark(&mut self, seq: u64) -> Mark {
        if seq == 0 || seq > self.capacity {
            self.beyond += 1;
            return Mark::Beyond;
        }
        let (w, bit) = ((seq / 64) as usize, 1u64 << (seq % 64));
        let Some(word) = self.words.get_mut(w) else {
            self.beyond += 1;
            return Mark::Beyond;
        };
        if *word & bit != 0 {
            self.duplicates += 1;
            return Mark::Duplicate;
        }
        *word |= bit;
        self.count += 1;
        if seq < self.max_seen {
            self.reordered += 1;
            Mark::Reordered
        } else {
            self.max_seen = seq;
            Mark::New
        }
    }

    #[inline]
    pub fn contains(&self, seq: u64) -> bool {
        self.words
            .get((seq / 64) as usize)
            .is_some_and(|w| w & (1 << (seq % 64)) != 0)
    }

    /// Distinct seqs recorded.
    pub fn count(&self) -> u64 {
        self.count
    }

    pub fn duplicates(&self) -> u64 {
        self.duplicates
    }

    pub fn reordered(&self) -> u64 {
        self.reordered
    }

    pub fn beyond(&self) -> u64 {
        self.beyond
    }

    pub fn max_seen(&self) -> u64 {
        self.max_seen
    }

    /// The set bits as ranges (after the run: allocates).
    pub fn to_set(&self) -> SeqSet {
        let mut ranges: Vec<[u64; 2]> = Vec::new();
        for (wi, &word) in self.words.iter().enumerate() {
            let mut w = word;
            while w != 0 {
                let tz = u64::from(w.trailing_zeros());
                let seq = wi as u64 * 64 + tz;
                match ranges.last_mut() {
                    Some(r) if r[1] + 1 == seq => r[1] = seq,
                    _ => ranges.push([seq, seq]),
                }
                w &= w - 1;
            }
        }
        SeqSet { ranges }
    }

    /// The counters and the set, as written into the `.seq.json`.
    pub fn dump(&self, name: &str) -> SeqDump {
        SeqDump {
            name: name.to_string(),
            count: self.count,
            max_seen: self.max_seen,
            duplicates: self.duplicates,
            reordered: self.reordered,
            beyond: self.beyond,
            set: self.to_set(),
        }
    }
}

/// A set of sequence numbers as sorted, disjoint, non-adjacent inclusive
/// ranges `[first, last]`.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct SeqSet {
    pub ranges: Vec<[u64; 2]>,
}

impl SeqSet {
    /// From any seqs (sorted or not, repeats ignored).
    pub fn from_seqs(seqs: impl IntoIterator<Item = u64>) -> Self {
        let mut v: Vec<u64> = seqs.into_iter().collect();
        v.sort_unstable();
        v.dedup();
        let mut ranges: Vec<[u64; 2]> = Vec::new();
        for s in v {
            match ranges.last_mut() {
                Some(r) if r[1] + 1 == s => r[1] = s,
                _ => ranges.push([s, s]),
            }
        }
        Self { ranges }
    }

    pub fn len(&self) -> u64 {
        self.ranges.iter().map(|[a, b]| b - a + 1).sum()
    }

    pub fn is_empty(&self) -> bool {
        self.ranges.is_empty()
    }

    /// Binary search over the ranges.
    pub fn contains(&self, seq: u64) -> bool {
        let i = self.ranges.partition_point(|r| r[1] < seq);
        self.ranges.get(i).is_some_and(|r| r[0] <= seq)
    }

    pub fn max(&self) -> Option<u64> {
        self.ranges.last().map(|r| r[1])
    }

    /// Every seq, ascending.
    pub fn iter(&self) -> impl Iterator<Item = u64> + '_ {
        self.ranges.iter().flat_map(|&[a, b]| a..=b)
    }
}

/// One [`SeqMap`] after the run.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SeqDump {
    pub name: String,
    pub count: u64,
    pub max_seen: u64,
    pub duplicates: u64,
    pub reordered: u64,
    pub beyond: u64,
    pub set: SeqSet,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn marks_new_duplicate_reordered_and_beyond() {
        let mut m = SeqMap::new(200);
        assert_eq!(m.mark(1), Mark::New);
        assert_eq!(m.mark(2), Mark::New);
        assert_eq!(m.mark(5), Mark::New);
        assert_eq!(m.mark(4), Mark::Reordered);
        assert_eq!(m.mark(5), Mark::Duplicate);
        assert_eq!(m.mark(4), Mark::Duplicate);
        assert_eq!(m.mark(0), Mark::Beyond);
        assert_eq!(m.mark(201), Mark::Beyond);
        assert_eq!(m.mark(200), Mark::New);
        assert_eq!(
            (m.count(), m.duplicates(), m.reordered(), m.beyond()),
            (5, 2, 1, 2)
        );
        assert!(m.contains(4) && !m.contains(3) && m.contains(200));
        assert_eq!(m.to_set().ranges, vec![[1, 2], [4, 5], [200, 200]]);
    }

    #[test]
    fn ranges_round_trip_across_word_boundaries() {
        let seqs: Vec<u64> = (60..70).chain(127..=129).chain([1000]).collect();
        let mut m = SeqMap::new(2000);
        for &s in &seqs {
            m.mark(s);
        }
        let set = m.to_set();
        assert_eq!(set, SeqSet::from_seqs(seqs.iter().rev().copied()));
        assert_eq!(set.ranges, vec![[60, 69], [127, 129], [1000, 1000]]);
        assert_eq!(set.len(), 14);
        assert_eq!(set.iter().collect::<Vec<_>>(), seqs);
        for s in 0..1100 {
            assert_eq!(set.contains(s), m.contains(s), "{s}");
        }
        let json = serde_json::to_string(&set).unwrap();
        assert_eq!(json, "[[60,69],[127,129],[1000,1000]]");
    }
}
