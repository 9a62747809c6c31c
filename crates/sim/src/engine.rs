//! Event loop on a virtual clock.
//!
//! At each instant, in this order: samples whose link delay has elapsed land
//! in their receiver's mailbox (newest sequence wins; an older one is
//! rejected as the real-time validator would); then the slave steps if due;
//! then the master steps if due. Each side sees a mailbox only at its own
//! step, which is the zero-order hold of a periodic loop.
//!
//! The engine is generic over the scenario (`teleop::Scenario`): the two
//! devices, their rows and the metrics accumulator. It monomorphises to
//! the same loop for each, so the vehicle runs as fast as before.

use config::{Experiment, ScenarioKind};
use link::{DelayLine, LinkError, LinkModel, LinkStats, Verdict};
use plant::PlantError;
use ptdpc::PcMode;
use std::time::Instant;
use teleop::{Accumulate, CommandIn, Device, FeedbackIn, Scenario, Vehicle};

pub use link::{BACKWARD_STREAM, FORWARD_STREAM};

#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("plant model: {0}")]
    Plant(#[from] PlantError),
    #[error("link model: {0}")]
    Link(#[from] LinkError),
    #[error(
        "rates must give a period of at least 1 ns (master {master_hz} Hz, slave {slave_hz} Hz)"
    )]
    Rate { master_hz: f64, slave_hz: f64 },
    #[error("the config describes scenario {got}, not {expected}")]
    Scenario {
        expected: ScenarioKind,
        got: ScenarioKind,
    },
}

/// One simulated run of scenario `S` (the vehicle by default).
#[derive(Debug, Clone)]
pub struct SimRun<S: Scenario = Vehicle> {
    pub mode: PcMode,
    pub master: Vec<S::MasterRow>,
    pub slave: Vec<S::SlaveRow>,
    pub metrics: S::Metrics,
    pub forward: LinkStats,
    pub backward: LinkStats,
    /// Samples a receiver refused because their sequence went backwards.
    pub rejected_forward: u64,
    pub rejected_backward: u64,
    pub simulated_s: f64,
    pub wall_s: f64,
}

/// Runs the vehicle experiment once with the given passivity mode. With
/// `record` false, no telemetry rows are kept (sweeps need only the
/// metrics). A config of another scenario is an error.
pub fn simulate(exp: &Experiment, mode: PcMode, record: bool) -> Result<SimRun, SimError> {
    simulate_as::<Vehicle>(exp, mode, record)
}

/// Runs scenario `S` once; the config must describe `S`.
pub fn simulate_as<S: Scenario>(
    exp: &Experiment,
    mode: PcMode,
    record: bool,
) -> Result<SimRun<S>, SimError> {
    simulate_with_progress::<S>(exp, mode, record, &mut |_| {})
}

/// As [`simulate_as`], calling `progress(fraction)` about a hundred times.
pub fn simulate_with_progress<S: Scenario>(
    exp: &Experiment,
    mode: PcMode,
    record: bool,
    progress: &mut dyn FnMut(f64),
) -> Result<SimRun<S>, SimError> {
    if exp.scenario != S::KIND {
        return Err(SimError::Scenario {
            expected: S::KIND,
            got: exp.scenario,
        });
    }
    let master = S::master(exp, mode)?;
    let slave = S::slave(exp, mode)?;
    run_pair::<S, _, _>(
        exp,
        mode,
        master,
        slave,
        S::accumulator(exp),
        record,
        progress,
    )
}

/// The loop itself, over any master and slave device and accumulator.
fn run_pair<S, M, Sl>(
    exp: &Experiment,
    mode: PcMode,
    mut master: M,
    mut slave: Sl,
    mut acc: S::Acc,
    record: bool,
    progress: &mut dyn FnMut(f64),
) -> Result<SimRun<S>, SimError>
where
    S: Scenario,
    M: Device<In = FeedbackIn, Out = teleop::CommandOut, Row = S::MasterRow>,
    Sl: Device<In = CommandIn, Out = teleop::FeedbackOut, Row = S::SlaveRow>,
{
    let started = Instant::now();
    // Integer ns, so the two loops' instants coincide exactly.
    let (Some(master_ns), Some(slave_ns)) = (
        config::period_ns(exp.master_hz),
        config::period_ns(exp.slave_hz),
    ) else {
        return Err(SimError::Rate {
            master_hz: exp.master_hz,
            slave_hz: exp.slave_hz,
        });
    };
    let duration_ns = (exp.duration_s * 1e9).round() as u64;
    let master_dt = master_ns as f64 * 1e-9;
    let slave_dt = slave_ns as f64 * 1e-9;

    let mut fwd_model = LinkModel::new(&exp.link_forward, exp.seed, FORWARD_STREAM)?;
    let mut bwd_model = LinkModel::new(&exp.link_backward, exp.seed, BACKWARD_STREAM)?;
    let mut fwd_line: DelayLine<CommandIn> = DelayLine::new(&exp.link_forward);
    let mut bwd_line: DelayLine<FeedbackIn> = DelayLine::new(&exp.link_backward);

    let capacity = |period: u64| {
        if record {
            (duration_ns / period + 1) as usize
        } else {
            0
        }
    };
    let mut master_rows = Vec::with_capacity(capacity(master_ns));
    let mut slave_rows = Vec::with_capacity(capacity(slave_ns));

    let (mut t_master, mut t_slave) = (0u64, 0u64);
    let (mut seq_cmd, mut seq_fb) = (0u64, 0u64);
    let mut cmd_box = Mailbox::default();
    let mut fb_box = Mailbox::default();
    let progress_every = (duration_ns / 100).max(1);
    let mut next_progress = progress_every;

    loop {
        let t = t_master.min(t_slave);
        if t >= duration_ns {
            break;
        }
        while let Some(d) = fwd_line.pop_due(t) {
            cmd_box.offer(d.seq, d.item);
        }
        while let Some(d) = bwd_line.pop_due(t) {
            fb_box.offer(d.seq, d.item);
        }
        // Through i64 (one instruction; u64 is a sequence): the same value.
        let t_s = i64::try_from(t).map_or(t as f64, |t| t as f64) * 1e-9;
        if t_slave == t {
            let (row, out) = slave.step(t_s, slave_dt, cmd_box.take().as_ref());
            acc.on_slave(&row, slave_dt);
            if record {
                slave_rows.push(row);
            }
            seq_fb += 1;
            let sample = FeedbackIn {
                f_s_lbf: out.f_s_lbf,
                x_a_rad: out.x_a_rad,
                v_a_rad_s: out.v_a_rad_s,
                energy_in_j: out.energy_in_j,
            };
            send(&mut bwd_model, &mut bwd_line, seq_fb, t, sample);
            t_slave += slave_ns;
        }
        if t_master == t {
            let (row, out) = master.step(t_s, master_dt, fb_box.take().as_ref());
            acc.on_master(&row, master_dt);
            if record {
                master_rows.push(row);
            }
            seq_cmd += 1;
            let sample = CommandIn {
                x_m_rad: out.x_m_rad,
                v_m_rad_s: out.v_m_rad_s,
                energy_in_j: out.energy_in_j,
            };
            send(&mut fwd_model, &mut fwd_line, seq_cmd, t, sample);
            t_master += master_ns;
        }
        if t >= next_progress {
            progress(t as f64 / duration_ns as f64);
            next_progress += progress_every;
        }
    }
    progress(1.0);

    Ok(SimRun {
        mode,
        master: master_rows,
        slave: slave_rows,
        metrics: acc.finish(),
        forward: fwd_line.stats(),
        backward: bwd_line.stats(),
        rejected_forward: cmd_box.rejected,
        rejected_backward: fb_box.rejected,
        simulated_s: duration_ns as f64 * 1e-9,
        wall_s: started.elapsed().as_secs_f64(),
    })
}

#[inline]
fn send<T: Copy>(model: &mut LinkModel, line: &mut DelayLine<T>, seq: u64, t_ns: u64, item: T) {
    match model.on_send(seq, t_ns) {
        Verdict::Deliver {
            at_ns,
            requested_delay_ns,
        } => {
            // A full line counts the overflow itself; the sample is lost.
            let _ = line.push(seq, t_ns, at_ns, requested_delay_ns, item);
        }
        Verdict::Lost => line.record_lost(),
    }
}

/// The newest delivered sample, waiting for its receiver's next step.
#[derive(Debug, Default)]
struct Mailbox<T> {
    item: Option<T>,
    last_seq: u64,
    rejected: u64,
}

impl<T: Copy> Mailbox<T> {
    fn offer(&mut self, seq: u64, item: T) {
        if seq > self.last_seq {
            self.last_seq = seq;
            self.item = Some(item);
        } else {
            self.rejected += 1;
        }
    }

    fn take(&mut self) -> Option<T> {
        self.item.take()
    }
}
