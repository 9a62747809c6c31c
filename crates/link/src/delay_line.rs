//! [`DelayLine`]: samples in flight, released when due.
//!
//! Storage is one `Vec` whose capacity is reserved at construction and never
//! exceeded (a push into a full line is refused and counted), kept sorted by
//! sequence number. Pushes arrive in send order, so insertion is almost always
//! an append; lookups are linear scans, which at the intended sizes (hundreds
//! to a few thousand samples) cost microseconds and never allocate.
//!
//! Release schedule of the next event (ns, on the caller's clock):
//! - without relay: its due time; under `Fifo` the oldest held sample goes
//!   first, at max(its due, the previous release);
//! - with relay period P: the first tick k*P (anchored at 0) at or after the
//!   earliest due sample, and after the last tick already served (one sample
//!   per tick). At a tick, of all samples due by then, only the newest is
//!   released; the older ones are superseded.

use crate::model::{LinkParams, ReorderPolicy};

/// Per-direction accounting. Invariants (checked in tests):
/// `sent() = lost_by_model + pushed` and
/// `pushed = delivered + overflow + dropped_late + superseded + in_flight`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkStats {
    /// Push attempts, including refused (overflow) ones.
    pub pushed: u64,
    pub delivered: u64,
    /// Refused because the line was full.
    pub overflow: u64,
    /// Dropped by `DropLate` because a newer sample was already released.
    pub dropped_late: u64,
    /// Discarded by the relay because a newer sample was due at the same tick.
    pub superseded: u64,
    /// Held right now.
    pub in_flight: u64,
    /// Lost by the loss model (never pushed), see [`DelayLine::record_lost`].
    pub lost_by_model: u64,
}

impl LinkStats {
    /// Samples offered to the link: lost by the model or pushed.
    pub fn sent(&self) -> u64 {
        self.lost_by_model + self.pushed
    }

    /// Whether every pushed sample is accounted for exactly once.
    pub fn is_balanced(&self) -> bool {
        self.pushed
            == self.delivered + self.overflow + self.dropped_late + self.superseded + self.in_flight
    }
}

/// One released sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Delivery<T> {
    pub seq: u64,
    pub item: T,
    pub sent_ns: u64,
    /// When the model said it arrives.
    pub due_ns: u64,
    /// Its scheduled release: the due time, the FIFO release time or the relay
    /// tick. Never later than the `now_ns` of the `pop_due` that returned it.
    pub released_at_tick_ns: u64,
    pub requested_delay_ns: u64,
}

#[derive(Debug, Clone, Copy)]
struct Entry<T> {
    seq: u64,
    sent_ns: u64,
    due_ns: u64,
    requested_delay_ns: u64,
    item: T,
}

/// Fixed-capacity holding area for samples in flight.
#[derive(Debug, Clone)]
pub struct DelayLine<T: Copy> {
    /// Sorted by `seq` (equal seqs in push order); `len() <= capacity`.
    held: Vec<Entry<T>>,
    /// Earliest `due_ns` among `held`, kept up to date so that polling an
    /// idle line (the simulator and the shim poll every cycle) is O(1).
    earliest_due_ns: Option<u64>,
    /// [`Self::schedule`] as of the last change: the simulator and the shim
    /// poll every cycle, and with a relay the schedule costs a division.
    next_due_ns: Option<u64>,
    capacity: usize,
    policy: ReorderPolicy,
    relay_period_ns: Option<u64>,
    /// Scheduled time of the last release (for FIFO's monotone schedule).
    last_release_ns: Option<u64>,
    /// Last relay tick served (released or dropped at).
    last_tick_ns: Option<u64>,
    max_released_seq: Option<u64>,
    stats: LinkStats,
}

fn ceil_to_multiple(t_ns: u64, period_ns: u64) -> u64 {
    t_ns.div_ceil(period_ns).saturating_mul(period_ns)
}

impl<T: Copy> DelayLine<T> {
    /// Reserves room for `params.capacity` samples; nothing allocates later.
    /// Expects validated params (a relay period below 1 ns is taken as 1 ns).
    pub fn new(params: &LinkParams) -> Self {
        Self {
            held: Vec::with_capacity(params.capacity),
            earliest_due_ns: None,
            next_due_ns: None,
            capacity: params.capacity,
            policy: params.reorder,
            relay_period_ns: params
                .relay_period_s
                .map(|p_s| crate::secs_to_ns(p_s).max(1)),
            last_release_ns: None,
            last_tick_ns: None,
            max_released_seq: None,
            stats: LinkStats::default(),
        }
    }

    /// Holds `item` until `due_ns`. Refuses it (returning it) when full.
    pub fn push(
        &mut self,
        seq: u64,
        sent_ns: u64,
        due_ns: u64,
        requested_delay_ns: u64,
        item: T,
    ) -> Result<(), T> {
        self.stats.pushed += 1;
        if self.held.len() >= self.capacity {
            self.stats.overflow += 1;
            return Err(item);
        }
        let entry = Entry {
            seq,
            sent_ns,
            due_ns,
            requested_delay_ns,
            item,
        };
        // Pushes come in send order, so this is almost always an append; the
        // search (and `insert`, which below capacity never reallocates) is
        // for the rare caller that pushes out of order.
        let at_front = if self.held.last().is_none_or(|e| e.seq <= seq) {
            self.held.push(entry);
            self.held.len() == 1
        } else {
            let idx = self.held.partition_point(|e| e.seq <= seq);
            self.held.insert(idx, entry);
            idx == 0
        };
        let earliest = Some(self.earliest_due_ns.map_or(due_ns, |e| e.min(due_ns)));
        // The schedule reads only the earliest due time and (FIFO) the front.
        if at_front || earliest != self.earliest_due_ns {
            self.earliest_due_ns = earliest;
            self.next_due_ns = self.schedule();
        }
        Ok(())
    }

    /// Counts a sample the loss model dropped, so one struct holds the whole
    /// direction's accounting.
    pub fn record_lost(&mut self) {
        self.stats.lost_by_model += 1;
    }

    /// The earliest time anything may be released (a wake-up at this time may
    /// also only drop a late sample).
    pub fn next_due_ns(&self) -> Option<u64> {
        self.next_due_ns
    }

    /// Computes [`Self::next_due_ns`] from the held samples and the release
    /// history; called after every change to either.
    fn schedule(&self) -> Option<u64> {
        let earliest_ns = match self.policy {
            ReorderPolicy::Fifo => self.held.first()?.due_ns,
            ReorderPolicy::DeliverAll | ReorderPolicy::DropLate => self.earliest_due_ns?,
        };
        Some(match self.relay_period_ns {
            None => match self.policy {
                ReorderPolicy::Fifo => earliest_ns.max(self.last_release_ns.unwrap_or(0)),
                ReorderPolicy::DeliverAll | ReorderPolicy::DropLate => earliest_ns,
            },
            Some(p_ns) => {
                let tick_ns = ceil_to_multiple(earliest_ns, p_ns);
                match self.last_tick_ns {
                    Some(last_ns) => tick_ns.max(last_ns.saturating_add(p_ns)),
                    None => tick_ns,
                }
            }
        })
    }

    /// Releases the next sample scheduled at or before `now_ns`, if any. Call
    /// repeatedly until `None`. Late and superseded samples met on the way
    /// are discarded and counted.
    pub fn pop_due(&mut self, now_ns: u64) -> Option<Delivery<T>> {
        loop {
            let at_ns = self.next_due_ns?;
            if at_ns > now_ns {
                return None;
            }
            let entry = match self.relay_period_ns {
                None => self.take_next(),
                Some(_) => {
                    let entry = self.take_newest_due_by(at_ns);
                    self.last_tick_ns = Some(at_ns);
                    self.refresh_earliest();
                    entry
                }
            };
            let Some(entry) = entry else {
                self.next_due_ns = self.schedule();
                return None;
            };
            let late = self.max_released_seq.is_some_and(|m| entry.seq <= m);
            if late && self.policy == ReorderPolicy::DropLate {
                self.stats.dropped_late += 1;
                self.next_due_ns = self.schedule();
                continue;
            }
            self.stats.delivered += 1;
            self.last_release_ns = Some(at_ns);
            self.next_due_ns = self.schedule();
            self.max_released_seq = Some(
                self.max_released_seq
                    .map_or(entry.seq, |m| m.max(entry.seq)),
            );
            return Some(Delivery {
                seq: entry.seq,
                item: entry.item,
                sent_ns: entry.sent_ns,
                due_ns: entry.due_ns,
                released_at_tick_ns: at_ns,
                requested_delay_ns: entry.requested_delay_ns,
            });
        }
    }

    /// Without relay: removes the sample to release next (FIFO: the oldest;
    /// otherwise the earliest due, ties by seq).
    fn take_next(&mut self) -> Option<Entry<T>> {
        let idx = match self.policy {
            ReorderPolicy::Fifo => 0,
            ReorderPolicy::DeliverAll | ReorderPolicy::DropLate => {
                // `min_by_key` keeps the first minimum, i.e. the lowest seq.
                self.held
                    .iter()
                    .enumerate()
                    .min_by_key(|(_, e)| e.due_ns)?
                    .0
            }
        };
        let entry = (idx < self.held.len()).then(|| self.held.remove(idx));
        self.refresh_earliest();
        entry
    }

    fn refresh_earliest(&mut self) {
        self.earliest_due_ns = self.held.iter().map(|e| e.due_ns).min();
    }

    /// With relay, at tick `tick_ns`: removes every sample due by the tick and
    /// returns the newest of them, counting the others as superseded. Under
    /// FIFO a sample counts as due only once all older ones are due too.
    fn take_newest_due_by(&mut self, tick_ns: u64) -> Option<Entry<T>> {
        let newest = match self.policy {
            ReorderPolicy::Fifo => {
                // Length of the prefix whose running max due is <= tick.
                let n_due = self
                    .held
                    .iter()
                    .position(|e| e.due_ns > tick_ns)
                    .unwrap_or(self.held.len());
                let newest = *self.held.get(n_due.checked_sub(1)?)?;
                self.held.drain(..n_due);
                self.stats.superseded += n_due as u64 - 1;
                newest
            }
            ReorderPolicy::DeliverAll | ReorderPolicy::DropLate => {
                let idx = self.held.iter().rposition(|e| e.due_ns <= tick_ns)?;
                let newest = self.held[idx];
                let before = self.held.len();
                self.held.retain(|e| e.due_ns > tick_ns);
                self.stats.superseded += (before - self.held.len()) as u64 - 1;
                newest
            }
        };
        Some(newest)
    }

    /// Accounting so far, with the current number held.
    pub fn stats(&self) -> LinkStats {
        LinkStats {
            in_flight: self.held.len() as u64,
            ..self.stats
        }
    }

    /// Samples held now.
    pub fn len(&self) -> usize {
        self.held.len()
    }

    pub fn is_empty(&self) -> bool {
        self.held.is_empty()
    }

    /// The fixed capacity from the params.
    pub fn capacity(&self) -> usize {
        self.capacity
    }
}

#[cfg(test)]
mod tests;
