//! A real-time process from start to end, over iceoryx2: open the node and
//! ports, build the role's work, start the writer thread (before the loop
//! thread takes SCHED_FIFO, so it does not inherit it), apply the real-time
//! settings, wait for the start, run [`crate::process_loop::run`], then
//! write the result, the sequence accounting and let the writer finish the
//! CSV and `.hlog`.

use crate::writer::{CsvRows, RowDrain, Writer, WriterEnd, WriterSpec, wall_time_of};
use config::Experiment;
use protocol::{CommandSample, DeviceKind, FeedbackSample, Hop, ProcState, Role, TelemetryFrame};
use recording::{Recorder, RecordingMeta};
use results::files::{result_path, write_json_atomic};
use results::result::{ProcessResult, RowsRecord, RtRecord};
use results::seqfile::{Direction, SeqFile};
use rt::{CpuDmaLatency, Monotonic, RtRequest};
use serde::Serialize;
use telemetry::Hist;
use telemetry::live::live;
use telemetry::loop_timing::LoopRecorder;
use telemetry::ring::ring;
use telemetry::seqmap::SeqMap;
use telemetry::tap::{StepRow, TapRx};
use teleop::Device;

use crate::codec::{FromWire, ToWire, wire_mode};
use crate::control::{Beat, Control, Ctl, Start};
use crate::device::HardwareIo;
use crate::iox::{self, IoxInbox, IoxNode, IoxOutbox};
use crate::plant::{Plant, PlantModel, VehiclePlant, WheelPlant};
use crate::process_loop::{self, LoopEnd, LoopSpec, Schedule, Work};
use crate::shim::{LinkDirection, Shim};
use crate::side::{Side, SidePorts};
use crate::{ProcessOpts, RuntimeError};
use rt::signals;
use std::time::Duration;

/// How long before a release the shim stops sleeping and spins. Timer
/// wake-ups on a stock kernel in a VM land 15-100 µs late (p50-p99);
/// spinning this window makes the release error the spin loop's (≈ 1 µs),
/// at the cost of up to this much CPU per release on the shim's core.
pub const RELEASE_SPIN_NS: u64 = 100_000;
/// The steady-state window opens after this much run time of cycles.
const WARMUP_S: f64 = 0.5;
/// The telemetry ring holds this many seconds of rows: the writer may
/// stall this long (a slow disk) before rows are dropped.
const RING_S: f64 = 8.0;

/// Ring slots for `hz` events a second over [`RING_S`].
fn ring_len(hz: f64) -> usize {
    (hz * RING_S).ceil().max(64.0) as usize
}

/// Opens the process's recording (before the loop: a file that cannot be
/// created stops the start, nothing half-starts).
fn recorder(
    path: &std::path::Path,
    role: Role,
    exp: &Experiment,
    opts: &ProcessOpts,
) -> Result<Recorder, RuntimeError> {
    Ok(Recorder::create(
        path,
        RecordingMeta {
            role,
            incarnation: opts.incarnation,
            mode: opts.pc,
            namespace: opts.namespace.clone(),
            config_toml: exp.resolved_toml(),
        },
    )?)
}

/// The loop period in whole ns, rounded as the simulator rounds it.
pub fn period_ns(hz: f64) -> Result<u64, RuntimeError> {
    config::period_ns(hz).ok_or(RuntimeError::Rate { hz })
}

/// When each role wakes and steps: the master on its period; the slave
/// and the shim on their poll grids (`realtime.slave_poll_us`,
/// `shim_poll_us`), shifted `realtime.poll_offset_us` after the master's
/// deadlines. The slave steps every `period / poll` ticks (a poll that
/// does not divide its period polls only at the steps).
pub fn schedule_for(role: Role, exp: &Experiment) -> Result<Schedule, RuntimeError> {
    let r = &exp.realtime;
    let offset = r.poll_offset_us.saturating_mul(1_000);
    Ok(match role {
        Role::Master => Schedule {
            tick_ns: period_ns(exp.master_hz)?,
            phase_ns: 0,
            step_every: 1,
        },
        Role::Slave => {
            let step = period_ns(exp.slave_hz)?;
            let poll = r.slave_poll_us.saturating_mul(1_000).max(1);
            let tick = if step > poll && step.is_multiple_of(poll) {
                poll
            } else {
                step
            };
            Schedule {
                tick_ns: tick,
                phase_ns: offset,
                step_every: step / tick,
            }
        }
        Role::Wheel | Role::Vehicle => Schedule {
            tick_ns: period_ns(if role == Role::Wheel {
                exp.hardware.wheel_hz
            } else {
                exp.hardware.vehicle_hz
            })?,
            phase_ns: exp.hardware.phase_us.saturating_mul(1_000),
            step_every: 1,
        },
        Role::Shim | Role::Supervisor | Role::Bridge => Schedule {
            tick_ns: r.shim_poll_us.saturating_mul(1_000).max(1),
            phase_ns: offset,
            step_every: 1,
        },
    })
}

/// The loop spec of `role`.
pub fn loop_spec(
    role: Role,
    exp: &Experiment,
    opts: &ProcessOpts,
) -> Result<LoopSpec, RuntimeError> {
    let schedule = schedule_for(role, exp)?;
    let step_s = schedule.step_ns() as f64 * 1e-9;
    Ok(LoopSpec {
        schedule,
        overrun: match exp.realtime.overrun_policy {
            config::OverrunPolicy::Skip => rt::OverrunPolicy::Skip,
            config::OverrunPolicy::CatchUp => rt::OverrunPolicy::CatchUp,
        },
        warmup_cycles: ((WARMUP_S / step_s).ceil() as u64).max(2),
        spin_ns: RELEASE_SPIN_NS,
        counts_system_allocs: opts.alloc.is_some(),
    })
}

/// Runs a side process (`role` master or slave) over any device. The
/// runtime knows no scenario: the caller picks the device (the CLI does,
/// from the config's `[scenario] kind` and `[hardware]`, through
/// `teleop::with_scenario!`) and builds it on the process's node (a device
/// process's ports live there).
pub fn run_side<D>(
    exp: &Experiment,
    opts: &ProcessOpts,
    role: Role,
    make: impl FnOnce(&IoxNode) -> Result<D, RuntimeError>,
) -> Result<ProcessResult, RuntimeError>
where
    D: Device + HardwareIo,
    D::In: FromWire,
    D::Out: ToWire,
    D::Row: Serialize + Send + teleop::Probes + 'static,
{
    let [m_rx, m_tx, s_rx, s_tx] = Hop::of_sides(exp.deploy.shim.has_shim());
    let (rx_hop, tx_hop, own_hz, peer_hz, e2e) = match role {
        Role::Master => (m_rx, m_tx, exp.master_hz, exp.slave_hz, "feedback_e2e"),
        Role::Slave => (s_rx, s_tx, exp.slave_hz, exp.master_hz, "command_e2e"),
        _ => return Err(RuntimeError::Other(format!("{role} is not a side"))),
    };
    let mut shell = Shell::open(role, exp, opts)?;
    let ns = opts.namespace.as_str();
    let ports = SidePorts {
        rx: iox::inbox::<<D::In as FromWire>::Wire>(&shell.node, ns, rx_hop)?,
        rx_hop,
        rx_seq_capacity: SeqMap::capacity_for(opts.duration_s, peer_hz),
        tx: iox::outbox::<<D::Out as ToWire>::Wire>(&shell.node, ns, tx_hop)?,
        tx_hop,
        tx_seq_capacity: SeqMap::capacity_for(opts.duration_s, own_hz),
    };
    let with_rows = exp.output.telemetry || opts.record.is_some();
    let (producer, drain): (_, Option<Box<dyn RowDrain>>) = if with_rows {
        let (p, c) = ring::<StepRow<D::Row>>(ring_len(own_hz));
        let csv = result_path(&opts.result_dir, role, opts.incarnation, "csv");
        (Some(p), Some(Box::new(CsvRows::open(c, csv)?)))
    } else {
        (None, None)
    };
    let mut dev = make(&shell.node)?;
    // Before `Ready`: the run starts only with the hardware active.
    dev.activate(Duration::from_secs_f64(
        exp.runtime.startup_timeout_s.max(0.0),
    ))?;
    let mut work = Side::new(dev, ports, wire_mode(opts.pc), e2e, producer)?;
    // Tapped always: for the recording, if any, and for live viewers.
    let taps = vec![
        work.rx.tap(ring_len(peer_hz)),
        work.tx.tap(ring_len(own_hz)),
    ];
    let recording = match &opts.record {
        Some(path) => Some(recorder(path, role, exp, opts)?),
        None => None,
    };
    let spec = loop_spec(role, exp, opts)?;
    let ran = shell.execute(exp, opts, &spec, &mut work, drain, (recording, taps));
    work.device_mut().deactivate();
    let ran = ran?;
    let mut result = ran.result(&shell, opts, &spec);
    result.device = work.device().hardware_record();
    result.rx = vec![work.rx.dump()];
    result.tx = vec![work.tx.stats.clone()];
    result.e2e = Some(work.e2e_dump());
    result.round_trip = work.round_trip_dump();
    result.watchdog_trips = work.watchdog_trips;
    result.rows = with_rows.then(|| ran.rows_record(role, opts, exp));
    let seqs = SeqFile {
        role,
        incarnation: opts.incarnation,
        pid: std::process::id(),
        tx: vec![work.tx.sent.dump(tx_hop.name())],
        rx: vec![work.rx.stats.seen.dump(rx_hop.name())],
        link: Vec::new(),
        live: Some(ran.writer.live.clone()),
    };
    write_results(opts, &result, &seqs)?;
    shell.close(opts);
    Ok(result)
}

type IoxShim = Shim<
    CommandSample,
    FeedbackSample,
    IoxInbox<CommandSample>,
    IoxOutbox<CommandSample>,
    IoxInbox<FeedbackSample>,
    IoxOutbox<FeedbackSample>,
>;

/// Runs the shim process.
pub fn run_shim(exp: &Experiment, opts: &ProcessOpts) -> Result<ProcessResult, RuntimeError> {
    let role = Role::Shim;
    if !exp.deploy.shim.has_shim() {
        return Err(RuntimeError::Other(
            "deploy.shim = \"none\": this deployment has no shim".into(),
        ));
    }
    let mut shell = Shell::open(role, exp, opts)?;
    let (node, ns) = (&shell.node, opts.namespace.as_str());
    let mut work: IoxShim = Shim {
        forward: LinkDirection::new(
            Direction::Forward,
            (
                iox::inbox(node, ns, Hop::MasterToShim)?,
                iox::outbox(node, ns, Hop::ShimToSlave)?,
            ),
            &exp.link_forward,
            exp.seed,
            link::FORWARD_STREAM,
            SeqMap::capacity_for(opts.duration_s, exp.master_hz),
        )?,
        backward: LinkDirection::new(
            Direction::Backward,
            (
                iox::inbox(node, ns, Hop::SlaveToShim)?,
                iox::outbox(node, ns, Hop::ShimToMaster)?,
            ),
            &exp.link_backward,
            exp.seed,
            link::BACKWARD_STREAM,
            SeqMap::capacity_for(opts.duration_s, exp.slave_hz),
        )?,
    };
    let (f, b) = (&mut work.forward, &mut work.backward);
    let taps = vec![
        f.rx.tap(ring_len(exp.master_hz)),
        f.tx.tap(ring_len(exp.master_hz)),
        b.rx.tap(ring_len(exp.slave_hz)),
        b.tx.tap(ring_len(exp.slave_hz)),
    ];
    let recording = match &opts.record {
        Some(path) => Some(recorder(path, role, exp, opts)?),
        None => None,
    };
    let spec = loop_spec(role, exp, opts)?;
    let ran = shell.execute(exp, opts, &spec, &mut work, None, (recording, taps))?;
    let mut result = ran.result(&shell, opts, &spec);
    let (link, shim) = work.finish();
    result.rx = vec![work.forward.rx.dump(), work.backward.rx.dump()];
    result.tx = vec![
        work.forward.tx.stats.clone(),
        work.backward.tx.stats.clone(),
    ];
    result.shim = Some(shim);
    let seqs = SeqFile {
        role,
        incarnation: opts.incarnation,
        pid: std::process::id(),
        tx: vec![
            work.forward.tx.sent.dump(Hop::ShimToSlave.name()),
            work.backward.tx.sent.dump(Hop::ShimToMaster.name()),
        ],
        rx: vec![
            work.forward.rx.stats.seen.dump(Hop::MasterToShim.name()),
            work.backward.rx.stats.seen.dump(Hop::SlaveToShim.name()),
        ],
        link,
        live: Some(ran.writer.live.clone()),
    };
    write_results(opts, &result, &seqs)?;
    shell.close(opts);
    Ok(result)
}

/// Runs `telepass plant --role wheel|vehicle`: the simulated device of
/// `exp` on the device protocol in `opts.namespace`, for the run it is
/// started with (`opts.run_id`) or, by hand, for the next start command.
pub fn run_plant(
    exp: &Experiment,
    opts: &ProcessOpts,
    kind: DeviceKind,
) -> Result<ProcessResult, RuntimeError> {
    let mut shell = Shell::open(kind.plant_role(), exp, opts)?;
    let h = &exp.hardware;
    let result = match kind {
        DeviceKind::Wheel => {
            let model = WheelPlant::new(teleop::hardware::SimWheel::new(exp)?);
            serve(&mut shell, exp, opts, model, h.wheel_command_timeout_s)?
        }
        DeviceKind::Vehicle => {
            let model = VehiclePlant::new(teleop::hardware::SimVehicle::new(exp)?);
            serve(&mut shell, exp, opts, model, h.vehicle_command_timeout_s)?
        }
    };
    shell.close(opts);
    Ok(result)
}

/// One plant's run on the process's node: its loop, then its result.
fn serve<M>(
    shell: &mut Shell,
    exp: &Experiment,
    opts: &ProcessOpts,
    model: M,
    command_timeout_s: f64,
) -> Result<ProcessResult, RuntimeError>
where
    M: PlantModel,
    M::Command: core::fmt::Debug + iceoryx2::prelude::ZeroCopySend + 'static,
    M::State: core::fmt::Debug + iceoryx2::prelude::ZeroCopySend + 'static,
{
    let spec = loop_spec(shell.role, exp, opts)?;
    let ports = crate::plant::iox_ports::<M>(&shell.node, &opts.namespace)?;
    let mut work = Plant::new(model, ports, command_timeout_s)?;
    let ran = shell.execute(exp, opts, &spec, &mut work, None, (None, Vec::new()));
    work.finalize(rt::now_ns(), spec.schedule.step_ns() as f64 * 1e-9);
    let ran = ran?;
    let mut result = ran.result(shell, opts, &spec);
    result.plant = Some(work.record());
    let seqs = SeqFile {
        role: shell.role,
        incarnation: opts.incarnation,
        pid: std::process::id(),
        tx: Vec::new(),
        rx: Vec::new(),
        link: Vec::new(),
        live: Some(ran.writer.live.clone()),
    };
    write_results(opts, &result, &seqs)?;
    Ok(result)
}

fn write_results(
    opts: &ProcessOpts,
    result: &ProcessResult,
    seqs: &SeqFile,
) -> Result<(), RuntimeError> {
    let dir = &opts.result_dir;
    let (role, inc) = (result.role, opts.incarnation);
    let seq_path = result_path(dir, role, inc, "seq.json");
    let text = serde_json::to_string(seqs).map_err(|source| RuntimeError::Json {
        path: seq_path.clone(),
        source,
    })?;
    std::fs::write(&seq_path, text + "\n").map_err(|e| RuntimeError::io(&seq_path, e))?;
    // The result last: its presence tells the supervisor the rest is there.
    write_json_atomic(&result_path(dir, role, inc, "json"), result)?;
    Ok(())
}

/// A process's node and control plane.
struct Shell {
    role: Role,
    node: iceoryx2::prelude::Node<iceoryx2::prelude::ipc::Service>,
    cleaned: usize,
    ctl: Ctl,
}

/// What a finished loop leaves for the result.
struct Ran {
    start: Start,
    end: LoopEnd,
    timing: LoopRecorder,
    realtime: RtRecord,
    writer: WriterEnd,
    wall_start_unix_s: f64,
}

impl Shell {
    /// Signal handler, result folder, stale-resource cleanup, node, control plane.
    fn open(role: Role, exp: &Experiment, opts: &ProcessOpts) -> Result<Self, RuntimeError> {
        for sig in signals::install() {
            eprintln!("{role}: warning: could not install a {sig} handler");
        }
        std::fs::create_dir_all(&opts.result_dir)
            .map_err(|e| RuntimeError::io(&opts.result_dir, e))?;
        // A peer (or this role's previous incarnation) may have crashed and
        // left its node and ports behind; remove them before opening services.
        let report = protocol::cleanup_dead_nodes(&opts.namespace)?;
        if report.failed > 0 {
            eprintln!(
                "{role}: warning: {} dead iceoryx2 node(s) could not be cleaned up",
                report.failed
            );
        }
        let name = format!("{}_{}", role.name(), std::process::id());
        let node = protocol::make_node(&opts.namespace, &name)?;
        let ctl = Ctl::open(&node, &opts.namespace, role, exp.runtime.heartbeat_hz)?;
        Ok(Self {
            role,
            node,
            cleaned: report.cleaned,
            ctl,
        })
    }

    /// Drops the node; the last process of a namespace to leave (started by
    /// hand, no supervisor to clean up after it) removes what iceoryx2
    /// leaves behind. With peers still running this does nothing.
    fn close(self, opts: &ProcessOpts) {
        drop(self.ctl);
        drop(self.node);
        if let Err(e) = protocol::cleanup_namespace(&opts.namespace) {
            eprintln!("{}: warning: namespace cleanup: {e}", self.role);
        }
    }

    /// Everything from the writer's start to its end around one loop.
    fn execute<W: Work>(
        &mut self,
        exp: &Experiment,
        opts: &ProcessOpts,
        spec: &LoopSpec,
        work: &mut W,
        rows: Option<Box<dyn RowDrain>>,
        (recording, taps): (Option<Recorder>, Vec<TapRx>),
    ) -> Result<Ran, RuntimeError> {
        let role = self.role;
        let mut timing = LoopRecorder::new(role.name())?;
        let layout = work.counters();
        let (side, reader) = {
            let mut hists: Vec<&mut Hist> = timing.hists_mut().into_iter().collect();
            hists.extend(work.hists_mut());
            live(&mut hists, layout)?
        };
        let r = &exp.realtime;
        let writer = Writer::start(
            WriterSpec {
                role,
                incarnation: opts.incarnation,
                dir: opts.result_dir.clone(),
                flush_interval_s: exp.output.flush_interval_s,
                stats_interval_s: exp.runtime.stats_interval_s,
                live_interval_s: opts
                    .live_interval_s
                    .unwrap_or(exp.runtime.hlog_interval_s)
                    .max(exp.runtime.stats_interval_s),
                stats: Some(stats_publisher(&opts.namespace, role)),
                recording,
                taps,
                frames: Some(crate::writer::FrameSpec {
                    mode: opts.pc,
                    config_toml: exp.resolved_toml(),
                    open: frame_publisher(&opts.namespace, role),
                }),
                rt: RtRequest {
                    core: r.writer_core,
                    priority: (r.writer_priority > 0).then_some(r.writer_priority),
                    mlockall: false,
                    prefault_stack_kib: 0,
                },
            },
            reader,
            rows,
        )?;
        // After the writer exists: it must not inherit the loop's priority.
        let (mut realtime, _dma) = apply_rt(role, exp);
        self.ctl.flags = rt_flags(&realtime);
        let (start, _leader) = self.ctl.wait_for_start(
            &self.node,
            opts,
            &exp.deploy,
            exp.runtime.startup_timeout_s,
            &mut |now| work.before_start(now),
        )?;
        let wall_start = wall_time_of(start.start_at_ns);
        writer.started(start.start_at_ns);
        let end = process_loop::run(
            spec,
            &start,
            &mut Monotonic,
            &mut self.ctl,
            work,
            &mut timing,
            Some(&side),
        );
        side.close();
        let wend = writer.finish();
        for e in &wend.errors {
            eprintln!("{role}: warning: {e}");
        }
        realtime.writer = Some(wend.rt.clone());
        self.ctl.beat(&Beat {
            t_ns: rt::now_ns(),
            state: ProcState::Done,
            cycles: timing.cycles(),
            missed: timing.missed(),
            rejected: 0,
        });
        Ok(Ran {
            start,
            end,
            timing,
            realtime,
            writer: wend,
            wall_start_unix_s: wall_start
                .duration_since(std::time::SystemTime::UNIX_EPOCH)
                .map_or(0.0, |d| d.as_secs_f64()),
        })
    }
}

impl Ran {
    fn result(&self, shell: &Shell, opts: &ProcessOpts, spec: &LoopSpec) -> ProcessResult {
        let step_s = spec.schedule.step_ns() as f64 * 1e-9;
        let s = &self.end.steady;
        ProcessResult {
            role: shell.role,
            pid: std::process::id(),
            incarnation: opts.incarnation,
            run_id: self.start.run_id,
            pc: opts.pc,
            namespace: opts.namespace.clone(),
            start_at_ns: self.start.start_at_ns,
            duration_ns: self.start.duration_ns,
            joined_at_s: self.end.joined_index as f64 * step_s,
            last_step_t_s: self.end.last_step.map_or(0.0, |k| k as f64 * step_s),
            stopped_by: self.end.stopped_by,
            cleaned_dead_nodes: shell.cleaned,
            realtime: self.realtime.clone(),
            loop_timing: self.timing.dump(),
            rx: Vec::new(),
            tx: Vec::new(),
            e2e: None,
            round_trip: None,
            shim: None,
            steady_state_cycles: s.cycles,
            steady_state_allocs: s.allocs,
            steady_state_ipc_allocs: s.ipc_allocs,
            steady_state_system_allocs: s.system_allocs,
            steady_state_minor_faults: s.minor_faults,
            rows: None,
            watchdog_trips: 0,
            wall_start_unix_s: self.wall_start_unix_s,
            recording: self.writer.recording.clone(),
            viewer_frames: self.writer.viewer_frames,
            device: None,
            plant: None,
        }
    }

    fn rows_record(&self, role: Role, opts: &ProcessOpts, exp: &Experiment) -> RowsRecord {
        let file = result_path(&opts.result_dir, role, opts.incarnation, "csv");
        RowsRecord {
            file: file
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default(),
            written: self.writer.rows_written,
            dropped: self.writer.rows_dropped,
            ring_capacity: self.writer.ring_capacity,
            flush_interval_s: exp.output.flush_interval_s,
        }
    }
}

/// Opens, inside the writer thread, a node of its own and the `stats`
/// publisher (an iceoryx2 node belongs to the thread that made it).
fn stats_publisher(namespace: &str, role: Role) -> crate::writer::StatsFactory {
    let ns = namespace.to_string();
    Box::new(move || {
        let name = format!("{}_{}_stats", role.name(), std::process::id());
        let node = protocol::make_node(&ns, &name).map_err(|e| e.to_string())?;
        let publisher = protocol::open_publisher::<protocol::StatsSample>(
            &node,
            &ns,
            protocol::SERVICE_STATS,
            &protocol::ServiceQos::STATS,
        )
        .map_err(|e| e.to_string())?;
        Ok(Box::new(StatsPublisher {
            publisher,
            _node: node,
        }) as Box<dyn crate::writer::StatsSink>)
    })
}

/// The writer thread's `stats` publisher and the node it lives on.
struct StatsPublisher {
    publisher: crate::iox::Pub<protocol::StatsSample>,
    _node: iceoryx2::prelude::Node<iceoryx2::prelude::ipc::Service>,
}

impl crate::writer::StatsSink for StatsPublisher {
    fn publish(&mut self, s: &protocol::StatsSample) {
        // A lost interval is only a gap in a monitor's view.
        let _ = crate::iox::publish(&self.publisher, *s);
    }
}

/// Opens, inside the writer thread, a node of its own and the `telemetry`
/// publisher for live viewers.
fn frame_publisher(namespace: &str, role: Role) -> crate::writer::FrameFactory {
    let ns = namespace.to_string();
    Box::new(move || {
        let name = format!("{}_{}_frames", role.name(), std::process::id());
        let node = protocol::make_node(&ns, &name).map_err(|e| e.to_string())?;
        let (publisher, service) = protocol::open_publisher_with_service::<TelemetryFrame>(
            &node,
            &ns,
            protocol::SERVICE_TELEMETRY,
            &protocol::ServiceQos::TELEMETRY,
        )
        .map_err(|e| e.to_string())?;
        Ok(Box::new(FramePublisher {
            publisher,
            service,
            _node: node,
        }) as Box<dyn crate::writer::FrameSink>)
    })
}

/// The writer thread's `telemetry` publisher, its service (whose dynamic
/// config counts the viewers) and the node they live on.
struct FramePublisher {
    publisher: crate::iox::Pub<TelemetryFrame>,
    service: protocol::PubSubService<TelemetryFrame>,
    _node: iceoryx2::prelude::Node<iceoryx2::prelude::ipc::Service>,
}

impl crate::writer::FrameSink for FramePublisher {
    fn wanted(&self) -> bool {
        use iceoryx2::prelude::PortFactory as _;
        self.service.dynamic_config().number_of_subscribers() > 0
    }

    fn send(&mut self, f: &TelemetryFrame) -> bool {
        crate::iox::publish(&self.publisher, *f)
    }
}

/// Applies the config's pinning, priority and memory locking to the calling
/// thread, and holds `/dev/cpu_dma_latency`; warns once on stderr for each
/// thing the kernel refused. The returned guard holds the latency request.
fn apply_rt(role: Role, exp: &Experiment) -> (RtRecord, Option<CpuDmaLatency>) {
    let r = &exp.realtime;
    let (core, priority) = match role {
        Role::Master => (r.master_core, r.master_priority),
        Role::Slave => (r.slave_core, r.slave_priority),
        Role::Shim | Role::Supervisor | Role::Bridge => (r.shim_core, r.shim_priority),
        Role::Wheel => (
            exp.hardware.wheel_core.or(r.shim_core),
            exp.hardware.plant_priority,
        ),
        Role::Vehicle => (
            exp.hardware.vehicle_core.or(r.slave_core),
            exp.hardware.plant_priority,
        ),
    };
    let req = RtRequest {
        core,
        priority: Some(priority),
        mlockall: r.mlockall,
        prefault_stack_kib: r.prefault_stack_kib,
    };
    let got = rt::apply(&req);
    let mut not_applied = got.not_applied;
    let dma = match u32::try_from(r.cpu_dma_latency_us) {
        Ok(us) => match CpuDmaLatency::hold(us) {
            Ok(g) => Some(g),
            Err(e) => {
                not_applied.push(format!("cpu_dma_latency {us} µs: {e}"));
                None
            }
        },
        Err(_) => None,
    };
    for what in &not_applied {
        eprintln!("{role}: warning: not applied: {what}; {}", effect(what));
    }
    let rec = RtRecord {
        requested_core: core,
        requested_priority: Some(priority),
        requested_mlockall: r.mlockall,
        policy: got.policy,
        priority: got.priority,
        core: got.core,
        mlockall: got.mlockall,
        stack_prefaulted_kib: got.stack_prefaulted_kib,
        cpu_dma_latency_us: dma.as_ref().map(CpuDmaLatency::requested_us),
        writer: None,
        not_applied,
    };
    (rec, dma)
}

/// What the loop loses when the setting `what` (an `RtApplied::not_applied`
/// entry) is missing: the reason alone does not tell a user whether the run
/// is still worth anything.
fn effect(what: &str) -> &'static str {
    if what.starts_with("SCHED_FIFO") {
        "the loop runs time-shared (SCHED_OTHER): any busy process can delay its cycles"
    } else if what.starts_with("mlockall") {
        "memory stays pageable: a page fault can stall a cycle"
    } else if what.starts_with("pin to core") {
        "the loop may migrate between cores"
    } else if what.starts_with("cpu_dma_latency") {
        "idle CPUs may sleep deeply and wake the loop late"
    } else if what.starts_with("stack prefault") {
        "a deeper call than prefaulted may page-fault in the loop"
    } else {
        "timing may be worse than configured"
    }
}

fn rt_flags(r: &RtRecord) -> u32 {
    let mut f = 0;
    if r.policy == "SCHED_FIFO" {
        f |= protocol::status_flags::SCHED_FIFO;
    }
    if r.mlockall {
        f |= protocol::status_flags::MEMORY_LOCKED;
    }
    f
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_real_time_warning_says_what_the_loop_loses() {
        let fallback = effect("something new");
        for what in [
            "SCHED_FIFO 80: EPERM",
            "mlockall: ENOMEM",
            "pin to core 3: core not in this thread's allowed set",
            "cpu_dma_latency 0 µs: /dev/cpu_dma_latency: denied",
            "stack prefault 256 KiB: only 8 KiB",
        ] {
            assert_ne!(effect(what), fallback, "{what}");
        }
    }

    #[test]
    fn period_matches_the_simulator() {
        assert_eq!(period_ns(1000.0).unwrap(), 1_000_000);
        assert_eq!(period_ns(5.0).unwrap(), 200_000_000);
        assert!(period_ns(0.0).is_err());
        assert!(period_ns(f64::NAN).is_err());
        assert!(period_ns(1e12).is_err());
    }

    #[test]
    fn schedules_of_the_paper_rates() {
        let exp = config::Experiment::embedded_default().unwrap();
        let m = schedule_for(Role::Master, &exp).unwrap();
        assert_eq!((m.tick_ns, m.step_every), (1_000_000, 1));
        let r = &exp.realtime;
        let (poll, off) = (r.slave_poll_us * 1000, r.poll_offset_us * 1000);
        let s = schedule_for(Role::Slave, &exp).unwrap();
        assert_eq!(
            (s.tick_ns, s.phase_ns, s.step_ns()),
            (poll, off, 200_000_000)
        );
        assert_eq!(s.step_every, 200_000_000 / poll);
        let sh = schedule_for(Role::Shim, &exp).unwrap();
        assert_eq!((sh.tick_ns, sh.phase_ns), (r.shim_poll_us * 1000, off));
        // A poll that does not divide the step period: polls only at steps.
        let odd = exp
            .with_overrides(&[("realtime.slave_poll_us".into(), "300".into())])
            .unwrap();
        let s = schedule_for(Role::Slave, &odd).unwrap();
        assert_eq!((s.tick_ns, s.step_every), (200_000_000, 1));
    }
}
