//! What every telemetry row and every metrics accumulator offers, so the
//! simulator, the supervisor's collection and the safe-state accounting
//! work over any scenario's rows.

use serde::Serialize;
use serde::de::DeserializeOwned;

/// One telemetry row: its fields are the CSV's columns.
pub trait Row:
    Copy + Default + PartialEq + std::fmt::Debug + Serialize + DeserializeOwned + Send + 'static
{
    /// Run time of the step (s).
    fn t_s(&self) -> f64;
    /// 1 while this side's watchdog held its safe state on the step.
    fn watchdog(&self) -> u8;
}

/// The four columns of a row type a live monitor shows (the passivity
/// observer and controller first), by name and value.
pub trait Probes {
    const PROBES: [&'static str; 4];
    fn probe_values(&self) -> [f64; 4];
}

/// Metrics accumulated row by row, without allocation.
///
/// Rows are fed in time order; at equal times the slave's row comes
/// before the master's (the simulator's order at a shared instant), so an
/// accumulator may pair the two sides' rows of one instant.
pub trait Accumulate<M, S> {
    type Metrics;
    fn on_master(&mut self, r: &M, dt_s: f64);
    fn on_slave(&mut self, r: &S, dt_s: f64);
    fn finish(&self) -> Self::Metrics;
}

/// Feeds two time-ordered row sequences to `acc` merged in the
/// simulator's order (by time; the slave first at equal times).
pub fn feed<M: Row, S: Row, A: Accumulate<M, S>>(
    acc: &mut A,
    master: &[M],
    master_dt_s: f64,
    slave: &[S],
    slave_dt_s: f64,
) {
    let (mut i, mut j) = (0, 0);
    while i < master.len() || j < slave.len() {
        let slave_next = match (master.get(i), slave.get(j)) {
            (Some(m), Some(s)) => s.t_s() <= m.t_s(),
            (None, Some(_)) => true,
            _ => false,
        };
        if slave_next {
            acc.on_slave(&slave[j], slave_dt_s);
            j += 1;
        } else {
            acc.on_master(&master[i], master_dt_s);
            i += 1;
        }
    }
}

/// `n / d`, 0 for `d = 0`.
pub(crate) fn fraction(n: u64, d: u64) -> f64 {
    if d == 0 { 0.0 } else { n as f64 / d as f64 }
}
