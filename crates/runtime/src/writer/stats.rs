//! The interval statistics a process publishes for monitors
//! (`protocol::StatsSample` on `{namespace}/stats`), built by the writer
//! thread from the live counters, the interval histograms and the rows'
//! probe columns.

use protocol::{Counters, Hop, Role, StatsSample, pack_name, stats_flags};
use rt::LatencyHistogram;

use crate::writer::rows::ProbeStat;

/// Where the interval statistics go (the process's iceoryx2 publisher).
pub trait StatsSink {
    fn publish(&mut self, s: &StatsSample);
}

/// Opens the sink inside the writer thread (an iceoryx2 node belongs to the
/// thread that made it). An error is reported once and the writer goes on
/// without publishing.
pub type StatsFactory = Box<dyn FnOnce() -> Result<Box<dyn StatsSink>, String> + Send>;

/// One interval histogram, summarised.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct Summary {
    pub p50_us: f64,
    pub p99_us: f64,
    pub max_us: f64,
    pub count: u64,
}

impl Summary {
    pub fn of(h: &LatencyHistogram) -> Self {
        let hh = h.histogram();
        let q = |x: f64| hh.value_at_quantile(x) as f64 / 1e3;
        Self {
            p50_us: q(0.5),
            p99_us: q(0.99),
            max_us: hh.max() as f64 / 1e3,
            count: h.count(),
        }
    }
}

/// The interval's histograms by what they measure.
#[derive(Debug, Default)]
pub(crate) struct IntervalHists {
    pub wake: Option<Summary>,
    pub exec: Option<Summary>,
    pub rx: Vec<(Hop, Summary)>,
    pub fwd_delay_error: Option<Summary>,
    pub bwd_delay_error: Option<Summary>,
    pub round_trip: Option<Summary>,
    pub e2e: Option<Summary>,
}

impl IntervalHists {
    /// Sorts the summaries by their histograms' names (the recorders' naming scheme).
    pub fn of(role: Role, hists: &[(String, Summary)]) -> Self {
        let mut v = Self::default();
        let (wake, exec) = (
            format!("{}_wakeup_latency", role.name()),
            format!("{}_exec_time", role.name()),
        );
        for (n, h) in hists {
            let h = *h;
            if *n == wake {
                v.wake = Some(h);
            } else if *n == exec {
                v.exec = Some(h);
            } else if n == "forward_delay_error" {
                v.fwd_delay_error = Some(h);
            } else if n == "backward_delay_error" {
                v.bwd_delay_error = Some(h);
            } else if n == "round_trip" {
                v.round_trip = Some(h);
            } else if n.ends_with("_e2e") {
                v.e2e = Some(h);
            } else if let Some(hop) = n.strip_suffix("_latency").and_then(Hop::from_name) {
                v.rx.push((hop, h));
            }
        }
        v
    }
}

fn p50(h: Option<Summary>) -> f64 {
    h.filter(|h| h.count > 0).map_or(f64::NAN, |h| h.p50_us)
}

fn p99(h: Option<Summary>) -> f64 {
    h.filter(|h| h.count > 0).map_or(f64::NAN, |h| h.p99_us)
}

fn max_us(h: Option<Summary>) -> f64 {
    h.filter(|h| h.count > 0).map_or(f64::NAN, |h| h.max_us)
}

/// What the sample is built from.
#[derive(Debug)]
pub(crate) struct StatsInput {
    pub role: Role,
    pub incarnation: u32,
    pub t_ns: u64,
    pub run_t_s: f64,
    pub interval_s: f64,
    pub cycles_in_interval: u64,
    pub counters: Counters,
    pub hists: IntervalHists,
    pub probes: [ProbeStat; 4],
    pub rows: (u64, u64),
    pub rss_kib: Option<u64>,
    pub last: bool,
}

pub(crate) fn build(i: &StatsInput) -> StatsSample {
    let c = &i.counters;
    // Slots in `Hop::ALL` order: the shim's forward hop before its backward one.
    let lat = |h: Hop| i.hists.rx.iter().find(|(x, _)| *x == h).map(|(_, l)| *l);
    let rxs = |k: usize| -> (u32, u64, u64, f64, f64) {
        match c.received.iter().nth(k) {
            Some((h, r)) => (
                h.to_wire(),
                r.received,
                r.rejected,
                p50(lat(h)),
                p99(lat(h)),
            ),
            None => (0, 0, 0, f64::NAN, f64::NAN),
        }
    };
    let (r0, r1) = (rxs(0), rxs(1));
    let txs = |k: usize| {
        c.sent
            .iter()
            .nth(k)
            .map_or((0, 0), |(h, n)| (h.to_wire(), *n))
    };
    let (t0, t1) = (txs(0), txs(1));
    let (fwd, bwd) = (
        c.forward.unwrap_or_default(),
        c.backward.unwrap_or_default(),
    );
    let p = &i.probes;
    StatsSample {
        t_ns: i.t_ns,
        run_t_s: i.run_t_s,
        interval_s: i.interval_s,
        pid: std::process::id(),
        role: i.role.to_wire(),
        incarnation: i.incarnation,
        flags: if i.last { stats_flags::FINAL } else { 0 },
        cycles: c.cycles,
        missed_deadlines: c.missed_deadlines,
        rejected: c.rejected,
        rate_hz: if i.interval_s > 0.0 {
            i.cycles_in_interval as f64 / i.interval_s
        } else {
            0.0
        },
        wake_p50_us: p50(i.hists.wake),
        wake_p99_us: p99(i.hists.wake),
        wake_max_us: max_us(i.hists.wake),
        exec_p99_us: p99(i.hists.exec),
        rx0_hop: r0.0,
        rx1_hop: r1.0,
        rx0_received: r0.1,
        rx0_rejected: r0.2,
        rx0_latency_p50_us: r0.3,
        rx0_latency_p99_us: r0.4,
        rx1_received: r1.1,
        rx1_rejected: r1.2,
        rx1_latency_p50_us: r1.3,
        rx1_latency_p99_us: r1.4,
        tx0_hop: t0.0,
        tx1_hop: t1.0,
        tx0_sent: t0.1,
        tx1_sent: t1.1,
        fwd_offered: fwd.offered,
        fwd_lost: fwd.lost,
        fwd_in_flight: fwd.in_flight,
        fwd_delay_error_p99_us: p99(i.hists.fwd_delay_error),
        bwd_offered: bwd.offered,
        bwd_lost: bwd.lost,
        bwd_in_flight: bwd.in_flight,
        bwd_delay_error_p99_us: p99(i.hists.bwd_delay_error),
        round_trip_p50_us: p50(i.hists.round_trip),
        e2e_p50_us: p50(i.hists.e2e),
        e2e_p99_us: p99(i.hists.e2e),
        rows_written: i.rows.0,
        rows_dropped: i.rows.1,
        rss_kib: i.rss_kib.unwrap_or(0),
        probe0_name: pack_name(p[0].name),
        probe0_last: p[0].last,
        probe0_min: p[0].min,
        probe0_max: p[0].max,
        probe1_name: pack_name(p[1].name),
        probe1_last: p[1].last,
        probe1_min: p[1].min,
        probe1_max: p[1].max,
        probe2_name: pack_name(p[2].name),
        probe2_last: p[2].last,
        probe2_min: p[2].min,
        probe2_max: p[2].max,
        probe3_name: pack_name(p[3].name),
        probe3_last: p[3].last,
        probe3_min: p[3].min,
        probe3_max: p[3].max,
    }
}
