//! When the bridges of a two-host deployment let a run start.
//!
//! A bridge that has just seen a process appear discovers (opens or
//! re-offers services) and carries the new services only after that (its
//! discovery runs beside its data path, which it no longer holds). So the
//! starter does not count a bridge as ready on its first `Ready` beat, as
//! it once did, but waits until every bridge's newest beat is `Ready` and
//! fresh, and has stayed so, with the other processes ready, for a hold
//! time: a bridge says `Starting` until nothing changed for 200 ms after
//! the last discovery that changed what it carries; one that stopped
//! beating goes stale.

/// A bridge beats every 100 ms; a newer beat than this is expected.
pub const FRESH_NS: u64 = 150_000_000;
/// How long everything must have been ready before the start is issued:
/// a bridge notices a process's new services at its next check (within
/// 100 ms), then discovers (tens of ms, more under load), and only then
/// says `Starting` until it has settled.
pub const HOLD_NS: u64 = 400_000_000;

#[derive(Debug, Clone, Copy)]
struct Heard {
    pid: u32,
    ready: bool,
    at_ns: u64,
}

/// The bridges' newest heartbeats, and since when all has been ready.
#[derive(Debug, Default)]
pub struct BridgeWatch {
    need: usize,
    heard: Vec<Heard>,
    settled_since_ns: Option<u64>,
}

impl BridgeWatch {
    /// Waits for `need` bridges (0: a one-host deployment, nothing to wait for).
    pub fn new(need: usize) -> Self {
        Self {
            need,
            ..Self::default()
        }
    }

    /// A bridge's heartbeat, `ready` if it said `Ready`.
    pub fn heard(&mut self, pid: u32, ready: bool, now_ns: u64) {
        match self.heard.iter_mut().find(|h| h.pid == pid) {
            Some(h) => {
                h.ready = ready;
                h.at_ns = now_ns;
            }
            None => self.heard.push(Heard {
                pid,
                ready,
                at_ns: now_ns,
            }),
        }
    }

    /// Whether the run may start now, given whether the processes it waits
    /// for are ready.
    pub fn settled(&mut self, others_ready: bool, now_ns: u64) -> bool {
        if self.need == 0 {
            return others_ready;
        }
        let fresh = self
            .heard
            .iter()
            .filter(|h| h.ready && now_ns.saturating_sub(h.at_ns) <= FRESH_NS)
            .count();
        if !others_ready || fresh < self.need {
            self.settled_since_ns = None;
            return false;
        }
        let since = *self.settled_since_ns.get_or_insert(now_ns);
        now_ns - since >= HOLD_NS
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    /// Both bridges beat every 100 ms from `from` to `to` (exclusive).
    fn beats(w: &mut BridgeWatch, from: u64, to: u64, ready: bool) {
        let mut t = from;
        while t < to {
            w.heard(10, ready, t);
            w.heard(20, ready, t + 3 * MS);
            t += 100 * MS;
        }
    }

    #[test]
    fn one_host_needs_no_bridge() {
        let mut w = BridgeWatch::new(0);
        assert!(!w.settled(false, 0));
        assert!(w.settled(true, 0));
    }

    #[test]
    fn ready_bridges_start_only_after_the_hold() {
        let mut w = BridgeWatch::new(2);
        beats(&mut w, 0, 100 * MS, true);
        assert!(!w.settled(true, 5 * MS));
        beats(&mut w, 100 * MS, 500 * MS, true);
        assert!(!w.settled(true, 5 * MS + HOLD_NS - 1));
        assert!(w.settled(true, 5 * MS + HOLD_NS));
    }

    #[test]
    fn the_hold_counts_from_when_the_processes_are_ready_too() {
        let mut w = BridgeWatch::new(2);
        beats(&mut w, 0, 1000 * MS, true);
        assert!(!w.settled(false, 500 * MS));
        assert!(!w.settled(true, 505 * MS));
        assert!(!w.settled(true, 505 * MS + HOLD_NS - 1));
        assert!(w.settled(true, 505 * MS + HOLD_NS));
    }

    #[test]
    fn one_bridge_is_not_enough() {
        let mut w = BridgeWatch::new(2);
        for t in (0..1000).step_by(100) {
            w.heard(10, true, t * MS);
            assert!(!w.settled(true, t * MS + MS));
        }
    }

    #[test]
    fn a_settling_bridge_restarts_the_hold() {
        let mut w = BridgeWatch::new(2);
        beats(&mut w, 0, 300 * MS, true);
        assert!(!w.settled(true, 10 * MS));
        // Bridge 20 discovers after a change: says Starting, then Ready again.
        w.heard(20, false, 310 * MS);
        assert!(!w.settled(true, 311 * MS));
        beats(&mut w, 400 * MS, 1200 * MS, true);
        assert!(!w.settled(true, 404 * MS));
        assert!(!w.settled(true, 404 * MS + HOLD_NS - 1));
        assert!(w.settled(true, 404 * MS + HOLD_NS));
    }

    #[test]
    fn a_silent_bridge_goes_stale() {
        let mut w = BridgeWatch::new(2);
        w.heard(10, true, 0);
        w.heard(20, true, 0);
        assert!(!w.settled(true, 0));
        // No beat from either since: both are stale past FRESH_NS, and the
        // hold restarts when they are heard again.
        assert!(!w.settled(true, FRESH_NS + 1));
        beats(&mut w, 200 * MS, 2000 * MS, true);
        assert!(!w.settled(true, 204 * MS));
        assert!(w.settled(true, 204 * MS + HOLD_NS));
    }

    #[test]
    fn a_restarted_bridge_counts_once_it_beats() {
        let mut w = BridgeWatch::new(2);
        beats(&mut w, 0, 300 * MS, true);
        // Bridge 20 dies after its beat at 203 ms; 30 takes its place at 600 ms.
        let mut t = 300 * MS;
        while t < 2000 * MS {
            w.heard(10, true, t);
            if t >= 600 * MS {
                w.heard(30, true, t + MS);
            }
            let want = t + MS >= 601 * MS + HOLD_NS;
            assert_eq!(w.settled(true, t + MS), want, "at {} ms", t / MS);
            t += 100 * MS;
        }
    }
}
