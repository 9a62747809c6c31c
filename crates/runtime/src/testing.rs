//! What the loop's tests share (`process_loop/tests.rs` and
//! `tests/loop_alloc.rs`): the roles' work built on given ports, samples a
//! scripted peer sends, and one loop run on a scripted clock with its live
//! side attached. Built for this crate's unit tests and, with the feature
//! `testing`, for its integration tests; not part of the runtime's API.

use protocol::{CommandSample, FeedbackSample, Hop, Role, WirePcMode};
use ptdpc::PcMode;
use results::seqfile::Direction;
use rt::Clock;
use telemetry::loop_timing::LoopRecorder;
use telemetry::ring::Producer;
use telemetry::tap::StepRow;
use teleop::{MasterRow, MasterSide, SlaveRow, SlaveSide};

use crate::codec::wire_mode;
use crate::control::{Control, Start};
use crate::port::{Inbox, Outbox};
use crate::process::loop_spec;
use crate::process_loop::{self, LoopEnd, Work};
use crate::shim::{LinkDirection, Shim};
use crate::side::{Side, SidePorts};
use crate::{ProcessOpts, RuntimeError};

/// The loop tests' run start (1 s on the clock).
pub const T0: u64 = 1_000_000_000;

/// `rt-config/deterministic.toml`, as embedded.
pub fn experiment() -> Result<config::Experiment, RuntimeError> {
    config::Experiment::embedded("deterministic").map_err(|e| RuntimeError::Other(e.to_string()))
}

/// A run of `duration_s` starting at [`T0`].
pub fn start(duration_s: f64) -> Start {
    Start {
        run_id: 7,
        start_at_ns: T0,
        duration_ns: (duration_s * 1e9) as u64,
    }
}

/// Feedback as a PTDPC slave sends it.
pub fn feedback(seq: u64, t_send_ns: u64, f_s_lbf: f64) -> FeedbackSample {
    FeedbackSample {
        seq,
        t_send_ns,
        f_s_lbf,
        pc_mode: WirePcMode::Ptdpc.to_wire(),
        ..Default::default()
    }
}

/// A command as a PTDPC master sends it.
pub fn command(seq: u64, t_send_ns: u64, x_m_rad: f64) -> CommandSample {
    CommandSample {
        seq,
        t_send_ns,
        x_m_rad,
        pc_mode: WirePcMode::Ptdpc.to_wire(),
        ..Default::default()
    }
}

/// The master's work (PTDPC) on `rx` (feedback from the shim) and `tx`
/// (commands to it), each lane keeping `caps` sequence numbers (rx, tx),
/// rows into `rows`.
pub fn master<I, O>(
    exp: &config::Experiment,
    (rx, tx): (I, O),
    caps: (u64, u64),
    rows: Option<Producer<StepRow<MasterRow>>>,
) -> Result<Side<MasterSide, I, O>, RuntimeError>
where
    I: Inbox<FeedbackSample>,
    O: Outbox<CommandSample>,
{
    let ports = SidePorts {
        rx,
        rx_hop: Hop::ShimToMaster,
        rx_seq_capacity: caps.0,
        tx,
        tx_hop: Hop::MasterToShim,
        tx_seq_capacity: caps.1,
    };
    let dev = MasterSide::new(exp, PcMode::Ptdpc)?;
    Side::new(dev, ports, wire_mode(PcMode::Ptdpc), "feedback_e2e", rows)
}

/// The slave's work (PTDPC), as [`master`] for the other side.
pub fn slave<I, O>(
    exp: &config::Experiment,
    (rx, tx): (I, O),
    caps: (u64, u64),
    rows: Option<Producer<StepRow<SlaveRow>>>,
) -> Result<Side<SlaveSide, I, O>, RuntimeError>
where
    I: Inbox<CommandSample>,
    O: Outbox<FeedbackSample>,
{
    let ports = SidePorts {
        rx,
        rx_hop: Hop::ShimToSlave,
        rx_seq_capacity: caps.0,
        tx,
        tx_hop: Hop::SlaveToShim,
        tx_seq_capacity: caps.1,
    };
    let dev = SlaveSide::new(exp, PcMode::Ptdpc)?;
    Side::new(dev, ports, wire_mode(PcMode::Ptdpc), "command_e2e", rows)
}

/// The shim's work: the experiment's two link directions on `fwd` (commands
/// in, out) and `bwd` (feedback in, out), keeping `caps` sequence numbers
/// (forward, backward).
#[allow(clippy::type_complexity)]
pub fn shim<I1, O1, I2, O2>(
    exp: &config::Experiment,
    fwd: (I1, O1),
    bwd: (I2, O2),
    caps: (u64, u64),
) -> Result<Shim<CommandSample, FeedbackSample, I1, O1, I2, O2>, RuntimeError>
where
    I1: Inbox<CommandSample>,
    O1: Outbox<CommandSample>,
    I2: Inbox<FeedbackSample>,
    O2: Outbox<FeedbackSample>,
{
    Ok(Shim {
        forward: LinkDirection::new(
            Direction::Forward,
            fwd,
            &exp.link_forward,
            exp.seed,
            link::FORWARD_STREAM,
            caps.0,
        )?,
        backward: LinkDirection::new(
            Direction::Backward,
            bwd,
            &exp.link_backward,
            exp.seed,
            link::BACKWARD_STREAM,
            caps.1,
        )?,
    })
}

/// One loop of `role` over `work` from `start` on `clock` and `ctl`, as a
/// process runs it: the role's schedule from the deterministic experiment
/// and `opts`, its loop timing, and the live side with the timing's and the
/// work's histograms. The loop's end and timing.
pub fn run_loop<C: Clock, K: Control, W: Work>(
    role: Role,
    opts: &ProcessOpts,
    (clock, ctl): (&mut C, &mut K),
    work: &mut W,
    start: &Start,
) -> Result<(LoopEnd, LoopRecorder), RuntimeError> {
    let spec = loop_spec(role, &experiment()?, opts)?;
    let mut timing = LoopRecorder::new(role.name())?;
    let layout = work.counters();
    let (side, _reader) = {
        let mut hists: Vec<_> = timing.hists_mut().into_iter().collect();
        hists.extend(work.hists_mut());
        telemetry::live::live(&mut hists, layout)?
    };
    let end = process_loop::run(&spec, start, clock, ctl, work, &mut timing, Some(&side));
    Ok((end, timing))
}
