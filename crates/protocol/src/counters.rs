//! The live counters of one process, typed: what its loop stores every
//! cycle, what its writer puts in `<role>-snapshot.json` (`"counters"`) and
//! in its `stats` samples, and what `telepass soak` reads back.
//!
//! In a file they keep their flat names (`cycles`, `master_to_shim_sent`,
//! `slave_to_shim_received`, `forward_lost`, …): those are an interface.
//! [`Counters::visit`] is the one place that lists the counters and their
//! order, [`CounterName`]'s `Display` the one place that spells them. A
//! `StatsSample` carries a few of them per hop in numbered slots;
//! [`StatsSample::sent`] and [`StatsSample::received`] find a hop's.

use std::collections::BTreeMap;
use std::fmt;

use serde::ser::SerializeMap;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::samples::StatsSample;
use crate::services::{Direction, Hop};

/// What one receiving lane counted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RxCounts {
    /// Samples taken from the port, valid or not.
    pub received: u64,
    pub duplicates: u64,
    /// Below the highest sequence number already seen.
    pub reordered: u64,
    /// Refused by the validator.
    pub rejected: u64,
}

impl RxCounts {
    fn visit(&mut self, f: &mut impl FnMut(&'static str, &mut u64)) {
        f("received", &mut self.received);
        f("duplicates", &mut self.duplicates);
        f("reordered", &mut self.reordered);
        f("rejected", &mut self.rejected);
    }
}

/// What one direction of the shim's link did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkCounts {
    /// Accepted by the shim and given to the link model.
    pub offered: u64,
    /// Lost by the model.
    pub lost: u64,
    /// Refused by a full delay line.
    pub overflow: u64,
    /// Held in the delay line now.
    pub in_flight: u64,
}

impl LinkCounts {
    fn visit(&mut self, f: &mut impl FnMut(&'static str, &mut u64)) {
        f("offered", &mut self.offered);
        f("lost", &mut self.lost);
        f("overflow", &mut self.overflow);
        f("in_flight", &mut self.in_flight);
    }
}

/// A value for each hop a process has, indexed by [`Hop`] (iterated in
/// `Hop::ALL` order).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PerHop<T>([Option<T>; Hop::ALL.len()]);

impl<T: Copy> Default for PerHop<T> {
    fn default() -> Self {
        Self([None; Hop::ALL.len()])
    }
}

impl<T> PerHop<T> {
    pub fn get(&self, hop: Hop) -> Option<&T> {
        self.0[hop as usize].as_ref()
    }

    pub fn insert(&mut self, hop: Hop, v: T) {
        self.0[hop as usize] = Some(v);
    }

    /// The hops present, in `Hop::ALL` order.
    pub fn iter(&self) -> impl Iterator<Item = (Hop, &T)> {
        Hop::ALL
            .into_iter()
            .zip(&self.0)
            .filter_map(|(h, v)| Some((h, v.as_ref()?)))
    }

    fn iter_mut(&mut self) -> impl Iterator<Item = (Hop, &mut T)> {
        Hop::ALL
            .into_iter()
            .zip(&mut self.0)
            .filter_map(|(h, v)| Some((h, v.as_mut()?)))
    }
}

/// Every live counter of one process. The hops and link directions present
/// are the ones the process has; a counter it lacks is not in its files.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counters {
    /// Loop cycles (steps) so far.
    pub cycles: u64,
    pub missed_deadlines: u64,
    /// Samples rejected by validation, all inputs.
    pub rejected: u64,
    /// Per hop the process publishes on: samples sent.
    pub sent: PerHop<u64>,
    /// Per hop it subscribes to.
    pub received: PerHop<RxCounts>,
    /// The shim's link.
    pub forward: Option<LinkCounts>,
    pub backward: Option<LinkCounts>,
}

/// Where a counter sits, which is what its flat name says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CounterName {
    /// `cycles`, `missed_deadlines`, `rejected`.
    Loop(&'static str),
    /// `<hop>_sent`.
    Sent(Hop),
    /// `<hop>_received`, `_duplicates`, `_reordered`, `_rejected`.
    Rx(Hop, &'static str),
    /// `<direction>_offered`, `_lost`, `_overflow`, `_in_flight`.
    Link(Direction, &'static str),
}

impl fmt::Display for CounterName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CounterName::Loop(n) => f.write_str(n),
            CounterName::Sent(h) => write!(f, "{}_sent", h.name()),
            CounterName::Rx(h, n) => write!(f, "{}_{n}", h.name()),
            CounterName::Link(d, n) => write!(f, "{}_{n}", d.name()),
        }
    }
}

impl CounterName {
    /// The counter `name` spells, if any process can have it.
    pub fn parse(name: &str) -> Option<CounterName> {
        let mut every = Counters::default();
        for h in Hop::ALL {
            every.sent.insert(h, 0);
            every.received.insert(h, RxCounts::default());
        }
        every.forward = Some(LinkCounts::default());
        every.backward = Some(LinkCounts::default());
        let mut found = None;
        every.visit(&mut |n, _| {
            if found.is_none() && n.to_string() == name {
                found = Some(n);
            }
        });
        found
    }
}

impl Counters {
    pub fn link(&self, d: Direction) -> Option<&LinkCounts> {
        match d {
            Direction::Forward => self.forward.as_ref(),
            Direction::Backward => self.backward.as_ref(),
        }
    }

    pub fn insert_link(&mut self, d: Direction, l: LinkCounts) {
        match d {
            Direction::Forward => self.forward = Some(l),
            Direction::Backward => self.backward = Some(l),
        }
    }

    /// Every counter present, always in the same order (the loop stores and
    /// the writer loads them in it); allocates nothing.
    pub fn visit(&mut self, f: &mut impl FnMut(CounterName, &mut u64)) {
        f(CounterName::Loop("cycles"), &mut self.cycles);
        f(
            CounterName::Loop("missed_deadlines"),
            &mut self.missed_deadlines,
        );
        f(CounterName::Loop("rejected"), &mut self.rejected);
        for (h, n) in self.sent.iter_mut() {
            f(CounterName::Sent(h), n);
        }
        for (h, rx) in self.received.iter_mut() {
            rx.visit(&mut |n, v| f(CounterName::Rx(h, n), v));
        }
        for (d, link) in [
            (Direction::Forward, &mut self.forward),
            (Direction::Backward, &mut self.backward),
        ] {
            if let Some(l) = link {
                l.visit(&mut |n, v| f(CounterName::Link(d, n), v));
            }
        }
    }

    /// Sets counter `name` (adding its hop or direction if absent).
    pub fn set(&mut self, name: CounterName, value: u64) {
        match name {
            CounterName::Loop(_) => {}
            CounterName::Sent(h) if self.sent.get(h).is_none() => self.sent.insert(h, 0),
            CounterName::Rx(h, _) if self.received.get(h).is_none() => {
                self.received.insert(h, RxCounts::default());
            }
            CounterName::Link(Direction::Forward, _) => {
                self.forward.get_or_insert_default();
            }
            CounterName::Link(Direction::Backward, _) => {
                self.backward.get_or_insert_default();
            }
            _ => {}
        }
        self.visit(&mut |n, v| {
            if n == name {
                *v = value;
            }
        });
    }
}

/// As a flat object of the counters' names.
impl Serialize for Counters {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut entries = Vec::new();
        let mut c = *self;
        c.visit(&mut |n, v| entries.push((n.to_string(), *v)));
        let mut m = s.serialize_map(Some(entries.len()))?;
        for (k, v) in &entries {
            m.serialize_entry(k, v)?;
        }
        m.end()
    }
}

/// A receiving lane as a stats sample carries it (the interval's latency,
/// the run's counts).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RxSlot {
    pub received: u64,
    pub rejected: u64,
    pub latency_p50_us: f64,
    pub latency_p99_us: f64,
}

impl StatsSample {
    /// Samples the process sent on `hop`, if it publishes on it.
    pub fn sent(&self, hop: Hop) -> Option<u64> {
        [(self.tx0_hop, self.tx0_sent), (self.tx1_hop, self.tx1_sent)]
            .into_iter()
            .find(|(h, _)| *h == hop.to_wire())
            .map(|(_, n)| n)
    }

    /// The process's lane on `hop`, if it subscribes to it.
    pub fn received(&self, hop: Hop) -> Option<RxSlot> {
        let slot = |h: u32, received, rejected, latency_p50_us, latency_p99_us| {
            (h == hop.to_wire()).then_some(RxSlot {
                received,
                rejected,
                latency_p50_us,
                latency_p99_us,
            })
        };
        slot(
            self.rx0_hop,
            self.rx0_received,
            self.rx0_rejected,
            self.rx0_latency_p50_us,
            self.rx0_latency_p99_us,
        )
        .or_else(|| {
            slot(
                self.rx1_hop,
                self.rx1_received,
                self.rx1_rejected,
                self.rx1_latency_p50_us,
                self.rx1_latency_p99_us,
            )
        })
    }
}

/// From the flat object; names no process has are ignored (a newer
/// writer's), an absent counter reads 0 as before.
impl<'de> Deserialize<'de> for Counters {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let flat = BTreeMap::<String, u64>::deserialize(d)?;
        let mut c = Counters::default();
        for (k, v) in flat {
            if let Some(n) = CounterName::parse(&k) {
                c.set(n, v);
            }
        }
        Ok(c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shim() -> Counters {
        let mut c = Counters {
            cycles: 7,
            missed_deadlines: 1,
            rejected: 2,
            forward: Some(LinkCounts {
                offered: 10,
                lost: 1,
                overflow: 0,
                in_flight: 3,
            }),
            backward: Some(LinkCounts::default()),
            ..Counters::default()
        };
        c.sent.insert(Hop::ShimToSlave, 6);
        c.sent.insert(Hop::ShimToMaster, 0);
        c.received.insert(
            Hop::MasterToShim,
            RxCounts {
                received: 10,
                duplicates: 0,
                reordered: 4,
                rejected: 2,
            },
        );
        c.received.insert(Hop::SlaveToShim, RxCounts::default());
        c
    }

    #[test]
    fn flat_names_as_they_always_were() {
        let v = serde_json::to_value(shim()).unwrap();
        let keys: Vec<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
        assert_eq!(
            keys,
            [
                "backward_in_flight",
                "backward_lost",
                "backward_offered",
                "backward_overflow",
                "cycles",
                "forward_in_flight",
                "forward_lost",
                "forward_offered",
                "forward_overflow",
                "master_to_shim_duplicates",
                "master_to_shim_received",
                "master_to_shim_rejected",
                "master_to_shim_reordered",
                "missed_deadlines",
                "rejected",
                "shim_to_master_sent",
                "shim_to_slave_sent",
                "slave_to_shim_duplicates",
                "slave_to_shim_received",
                "slave_to_shim_rejected",
                "slave_to_shim_reordered",
            ]
        );
        assert_eq!(v["master_to_shim_reordered"], 4);
        assert_eq!(v["forward_in_flight"], 3);
        assert_eq!(serde_json::from_value::<Counters>(v).unwrap(), shim());
    }

    #[test]
    fn names_parse_back_and_unknown_ones_are_ignored() {
        let mut every = Vec::new();
        shim().visit(&mut |n, _| every.push(n));
        for n in every {
            assert_eq!(CounterName::parse(&n.to_string()), Some(n));
        }
        assert_eq!(CounterName::parse("master_to_shim_lost"), None);
        let c: Counters =
            serde_json::from_str(r#"{"cycles": 3, "later_counter": 9, "master_to_slave_sent": 2}"#)
                .unwrap();
        assert_eq!((c.cycles, c.sent.get(Hop::MasterToSlave)), (3, Some(&2)));
        assert_eq!(c.received.iter().count(), 0);
    }

    #[test]
    fn per_hop_is_indexed_by_hop() {
        for (i, h) in Hop::ALL.into_iter().enumerate() {
            assert_eq!(h as usize, i);
        }
    }
}
