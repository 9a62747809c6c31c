//! Loop jitter of the runtime's 1 kHz master loop against rt-tests' `cyclictest`.
//!
//! Cases:
//! - `system`: the real thing. A full `telepass run` (shim, slave and master
//!   processes, the embedded paper preset, ptdpc) with `cyclictest` started
//!   beside it for the same stretch, on the master's core, one priority below
//!   the master. The master's wake-up latency comes from its own result file
//!   (`processes/master-0.json`), cyclictest's from its histogram: both
//!   measured at the same time under the same conditions.
//! - `monitor`: the same `system` rounds, alternately with `telepass monitor`
//!   attached (in tmux, 80×24, 250 ms refresh, unpinned, as a user runs it)
//!   and without: the master's wake-up with vs without, pooled and per pair
//!   of rounds, beside each round's cyclictest.
//! - `viewer`: the same, alternately with the live Foxglove server
//!   (`telepass run --foxglove`) and the official npm client
//!   (`tests/foxglove/check_live.mjs`, subscribed to every channel for the
//!   whole run) attached and without: the writers publish every row and
//!   sample, the server serves them, the loops must not notice.
//! - `idle`, `stress_other_core`, `stress_same_core`: the one process loop
//!   (`runtime::process_loop::run` with the master's `Side` work over the real
//!   `MasterSide`, its telemetry ring and writer thread, on in-memory ports with
//!   a spring echoing feedback) on a thread set up as the master sets itself
//!   up, alternated in rounds with cyclictest at the same priority and core,
//!   without load and with `stress-ng` on the other or the same core.
//!
//! Both sets of latencies go into per-µs histograms, truncated as cyclictest
//! truncates, so both sets of percentiles come out of one function; overruns
//! are wake-ups a whole period or more late, for both. The bench holds
//! `/dev/cpu_dma_latency` at 0 µs for the whole run, as cyclictest does (the
//! runtime holds it too, `realtime.cpu_dma_latency_us`); `--no-pm-qos` runs
//! without (cyclictest with `--laptop`).
//!
//! `cargo bench --bench loop_jitter` (about 20 s per tool per case), `-- --quick`
//! (about 3 s), `-- --secs N`, `-- --case NAME` (system, monitor, viewer, reference, or a loop case), `-- --no-pm-qos`. Writes
//! target/telepass-bench/loop_jitter.json and .hlog files. Needs root (or
//! RLIMIT_RTPRIO/MEMLOCK) for real figures; without them it still runs and
//! says what was not applied.

use std::cell::Cell;
use std::path::Path;
use std::rc::Rc;
use std::time::{Duration, Instant, SystemTime};

use anyhow::{Context as _, Result, anyhow, bail};
use iceoryx2::prelude::{Node, ipc};
use protocol::{
    CommandSample, ControlCommand, ControlSample, FeedbackSample, Hop, Role, SERVICE_CONTROL,
    ServiceQos, WirePcMode,
};
use ptdpc::PcMode;
use results::result::ProcessResult;
use rt::{CpuDmaLatency, HlogWriter, Monotonic, RtApplied, RtRequest};
use runtime::codec::wire_mode;
use runtime::control::{Detached, Start};
use runtime::mem::FnInbox;
use runtime::port::Outbox;
use runtime::process::loop_spec;
use runtime::process_loop::{self, Work};
use runtime::side::{Side, SidePorts};
use runtime::writer::{CsvRows, Writer, WriterSpec};
use serde_json::{Value, json};
use telemetry::HistDump;
use telemetry::loop_timing::LoopRecorder;
use telemetry::ring::ring;
use teleop::MasterSide;
use testkit::bench::{self, CtRound, Stress, UsHist};

const PERIOD_NS: u64 = 1_000_000;

/// What watches a `system` round's run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Attach {
    Nothing,
    /// `telepass monitor` in tmux.
    Monitor,
    /// `--foxglove` on the run and the npm client subscribed to everything.
    Viewer,
}
const INTERVAL_US: u64 = PERIOD_NS / 1_000;
/// The loop thread's stack: room for the 256 KiB prefault plus the margin rt keeps.
const LOOP_STACK_BYTES: usize = 2 * 1024 * 1024;
/// Spring the echoed feedback follows (lbf per rad), so the master's
/// passivity controller has work to do every cycle.
const FEEDBACK_SPRING_LBF_PER_RAD: f64 = 20.0;

#[derive(Debug, Clone)]
struct Settings {
    secs: u64,
    rounds: u64,
    /// The concurrent cases (system, reference): many short rounds, each with
    /// fresh phases of both loops' grids against the VM's timers.
    pair_secs: u64,
    pair_rounds: u64,
    priority: u8,
    core: usize,
    pm_qos: bool,
}

/// One measured stretch of one tool.
struct Sample {
    us: UsHist,
    /// Deadlines the loop's overrun policy skipped (telepass only).
    missed: Option<u64>,
    exec: Option<HistDump>,
    extra: Value,
}

impl Sample {
    fn from_ct(c: CtRound) -> Self {
        Self {
            us: c.us,
            missed: None,
            exec: None,
            extra: json!({"histogram_total": c.total}),
        }
    }
}

/// Publishes nothing: keeps the newest command for the echo.
struct Echo(Rc<Cell<Option<CommandSample>>>);

impl Outbox<CommandSample> for Echo {
    #[inline]
    fn publish(&mut self, v: CommandSample) -> bool {
        self.0.set(Some(v));
        true
    }
}

/// `ticks` cycles of the one loop (master work, in-memory ports) on a thread
/// set up as the master process sets itself up.
fn loop_round(
    exp: &config::Experiment,
    ticks: u64,
    req: &RtRequest,
    dir: &Path,
) -> Result<(Sample, RtApplied)> {
    let exp = exp.clone();
    let req = req.clone();
    let dir = dir.to_path_buf();
    let h = std::thread::Builder::new()
        .name("loop_jitter".into())
        .stack_size(LOOP_STACK_BYTES)
        .spawn(move || -> Result<(Sample, RtApplied)> {
            let last = Rc::new(Cell::new(None::<CommandSample>));
            let seen = last.clone();
            let mut seq = 0u64;
            let feedback = move || {
                let c = seen.take()?;
                seq += 1;
                Some(FeedbackSample {
                    seq,
                    t_send_ns: c.t_send_ns,
                    f_s_lbf: FEEDBACK_SPRING_LBF_PER_RAD * c.x_m_rad,
                    pc_mode: WirePcMode::Ptdpc.to_wire(),
                    ..Default::default()
                })
            };
            let (rows_tx, rows_rx) = ring((exp.master_hz * 8.0) as usize);
            let mut work = Side::new(
                MasterSide::new(&exp, PcMode::Ptdpc)?,
                SidePorts {
                    rx: FnInbox(feedback),
                    rx_hop: Hop::ShimToMaster,
                    rx_seq_capacity: ticks + 1024,
                    tx: Echo(last),
                    tx_hop: Hop::MasterToShim,
                    tx_seq_capacity: ticks + 1024,
                },
                wire_mode(PcMode::Ptdpc),
                "feedback_e2e",
                Some(rows_tx),
            )?;
            let mut timing = LoopRecorder::new("master")?;
            let layout = work.counters();
            let (side, reader) = {
                let mut hists: Vec<_> = timing.hists_mut().into_iter().collect();
                hists.extend(process_loop::Work::hists_mut(&mut work));
                telemetry::live::live(&mut hists, layout)?
            };
            let writer = Writer::start(
                WriterSpec {
                    role: Role::Master,
                    incarnation: 0,
                    dir: dir.clone(),
                    flush_interval_s: exp.output.flush_interval_s,
                    stats_interval_s: exp.runtime.stats_interval_s,
                    live_interval_s: exp.runtime.hlog_interval_s,
                    // No IPC in this case: the system case has the real one.
                    stats: None,
                    recording: None,
                    taps: Vec::new(),
                    frames: None,
                    rt: RtRequest {
                        core: exp.realtime.writer_core,
                        ..RtRequest::default()
                    },
                },
                reader,
                Some(Box::new(CsvRows::open(rows_rx, dir.join("master-0.csv"))?)),
            )?;
            let applied = rt::apply(&req);
            let opts = runtime::ProcessOpts::new(PcMode::Ptdpc, "bench", &dir);
            let spec = loop_spec(Role::Master, &exp, &opts)?;
            let start = Start {
                run_id: 1,
                start_at_ns: rt::now_ns() + 20 * PERIOD_NS,
                duration_ns: ticks * PERIOD_NS,
            };
            writer.started(start.start_at_ns);
            process_loop::run(&spec, &start, &mut Monotonic, &mut Detached, &mut work, &mut timing, Some(&side));
            side.close();
            let end = writer.finish();
            let t = timing.dump();
            Ok((
                Sample {
                    us: UsHist::from_ns_buckets(&t.wakeup_latency.buckets),
                    missed: Some(t.missed_deadlines),
                    exec: Some(t.exec_time),
                    extra: json!({"rows_written": end.rows_written, "rows_dropped": end.rows_dropped}),
                },
                applied,
            ))
        })
        .context("spawn loop thread")?;
    h.join().map_err(|_| anyhow!("loop thread panicked"))?
}

/// The run's start command, as the supervisor publishes it.
fn wait_start(node: &Node<ipc::Service>, ns: &str, timeout: Duration) -> Result<u64> {
    let sub = protocol::open_subscriber::<ControlSample>(
        node,
        ns,
        SERVICE_CONTROL,
        &ServiceQos::CONTROL,
    )?;
    let until = Instant::now() + timeout;
    while Instant::now() < until {
        while let Ok(Some(s)) = sub.receive() {
            let c = *s.payload();
            if c.command == ControlCommand::Start.to_wire() {
                return Ok(c.start_at_ns);
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    bail!("no start command in {timeout:?}")
}

/// One `telepass run` with cyclictest beside its master for the same stretch.
fn system_round(
    bin: &Path,
    config: Option<&Path>,
    s: &Settings,
    secs: u64,
    round: u64,
    dir: &Path,
    attach: Attach,
) -> Result<(Sample, Sample, ProcessResult)> {
    let monitor = attach == Attach::Monitor;
    let ns = format!(
        "lj_{}_{round}{}",
        std::process::id(),
        match attach {
            Attach::Nothing => "",
            Attach::Monitor => "m",
            Attach::Viewer => "v",
        }
    );
    let out = dir.join(format!("run{round}"));
    // Our node watches the control service before the run exists.
    let node = protocol::make_node(&ns, "loop_jitter")?;
    let mut cmd = std::process::Command::new(bin);
    cmd.args([
        "run",
        "--pc",
        "ptdpc",
        "--duration",
        &format!("{secs}s"),
        "--namespace",
        &ns,
    ])
    .arg("--out")
    .arg(&out);
    if let Some(c) = config {
        cmd.arg("--config").arg(c);
    }
    let viewer = attach == Attach::Viewer;
    if viewer {
        cmd.args(["--foxglove", "127.0.0.1:0"]);
    }
    let mut run = cmd
        .stdout(if viewer {
            std::process::Stdio::piped()
        } else {
            std::process::Stdio::null()
        })
        .stderr(std::process::Stdio::inherit())
        .spawn()
        .context("spawn telepass run")?;
    // The server's address line (its readiness signal); the rest of the
    // run's stdout is drained so the run never blocks on it.
    let (url_tx, url_rx) = std::sync::mpsc::channel();
    let drain = run.stdout.take().map(|out| {
        std::thread::spawn(move || {
            use std::io::BufRead as _;
            for line in std::io::BufReader::new(out).lines().map_while(Result::ok) {
                if let Some((_, rest)) = line.split_once("on ws://") {
                    let _ = url_tx.send(format!("ws://{}", rest.split(' ').next().unwrap_or("")));
                }
            }
        })
    });
    let start_at = match wait_start(&node, &ns, Duration::from_secs(30)) {
        Ok(t) => t,
        Err(e) => {
            let _ = run.kill();
            let _ = run.wait();
            return Err(e);
        }
    };
    // Only the start was needed: the run cleans its namespace at the end.
    drop(node);
    // The npm client, subscribed to every channel for the whole run.
    let client = if viewer {
        let url = url_rx
            .recv_timeout(Duration::from_secs(10))
            .context("the viewer's address line")?;
        let child = std::process::Command::new("node")
            .current_dir(testkit::root().join("tests/foxglove"))
            .args(["check_live.mjs", &url, "--topics", "/ptdpc/master/rows"])
            .args(["--window-s", &secs.to_string()])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .context("start the npm client (node)")?;
        Some(child)
    } else {
        None
    };
    // The dashboard as a user runs it: in a terminal (tmux, 80×24),
    // unpinned, refreshing every 250 ms for the whole run.
    let tmux = monitor.then(|| format!("lj_monitor_{}_{round}", std::process::id()));
    if let Some(session) = &tmux {
        let started = std::process::Command::new("tmux")
            .args(["new-session", "-d", "-s", session, "-x", "80", "-y", "24"])
            .arg(format!(
                "{} monitor --namespace {ns} --interval 250ms",
                bin.display()
            ))
            .status()
            .context("start tmux for the monitor")?;
        if !started.success() {
            let _ = run.kill();
            let _ = run.wait();
            bail!("tmux could not start the monitor");
        }
    }
    // cyclictest runs the master's whole stretch (its own phase is its own).
    let lead = 5 * PERIOD_NS;
    let _ = rt::sleep_until_ns(start_at.saturating_sub(lead));
    let args = bench::cyclictest_args(
        s.priority - 1,
        s.core,
        INTERVAL_US,
        &["-l", &(secs * 1000).to_string()],
        s.pm_qos,
    );
    let ct = bench::spawn_cyclictest(&args)?;
    let status = run.wait().context("wait for telepass run")?;
    let ct = bench::finish_cyclictest(ct)?;
    if let Some(mut c) = client {
        let _ = c.kill();
        let _ = c.wait();
    }
    if let Some(d) = drain {
        let _ = d.join();
    }
    if let Some(session) = &tmux {
        // The monitor leaves on the hangup and drops its node; clean the
        // namespace only once it is gone, or its files would stay behind.
        let pid = bench::cmd_out("tmux", &["display", "-p", "-t", session, "#{pane_pid}"]);
        let _ = std::process::Command::new("tmux")
            .args(["kill-session", "-t", session])
            .status();
        if let Some(pid) = pid.as_deref().map(str::trim).filter(|p| !p.is_empty()) {
            let proc_dir = Path::new("/proc").join(pid);
            let deadline = Instant::now() + Duration::from_secs(5);
            while proc_dir.exists() && Instant::now() < deadline {
                std::thread::sleep(Duration::from_millis(10));
            }
        }
    }
    let _ = protocol::cleanup_namespace(&ns);
    if !status.success() {
        bail!("telepass run exited with {status}");
    }
    let master: ProcessResult = results::read_json(&out.join("ptdpc/processes/master-0.json"))?;
    let t = &master.loop_timing;
    let tp = Sample {
        us: UsHist::from_ns_buckets(&t.wakeup_latency.buckets),
        missed: Some(t.missed_deadlines),
        exec: Some(t.exec_time.clone()),
        extra: json!({"cycles_by_master": t.cycles}),
    };
    Ok((tp, Sample::from_ct(ct), master))
}

struct Case {
    name: &'static str,
    load: Option<usize>,
    describe: &'static str,
}

fn summary(us: &UsHist) -> Value {
    us.summary()
}

fn path_json(name: &str, smp: &Sample) -> Value {
    let exec = smp
        .exec
        .as_ref()
        .map(|e| bench::pcts_json(&e.percentiles_us));
    json!({
        "tool": name,
        "wakeup_us": summary(&smp.us),
        "cycles": smp.us.count(),
        "overruns": smp.us.late_ge(INTERVAL_US),
        "missed_deadlines": smp.missed,
        "histogram_overflows": smp.us.overflows,
        "exec_time_us": exec,
        "extra": smp.extra,
    })
}

fn ratio(a: Option<f64>, b: Option<f64>) -> Value {
    match (a, b) {
        (Some(a), Some(b)) if b > 0.0 => json!((a / b * 1000.0).round() / 1000.0),
        _ => Value::Null,
    }
}

fn get_f(v: &Value, key: &str) -> Option<f64> {
    v.get(key).and_then(Value::as_f64)
}

fn fmt_opt(v: Option<f64>, prec: usize) -> String {
    v.map_or_else(|| "-".into(), |x| format!("{x:.prec$}"))
}

fn ratios(tp: &UsHist, ct: &UsHist) -> Value {
    let (a, b) = (tp.summary(), ct.summary());
    let mut m: serde_json::Map<String, Value> = ["p50", "p99", "p999", "max"]
        .iter()
        .map(|k| (k.to_string(), ratio(get_f(&a, k), get_f(&b, k))))
        .collect();
    m.insert(
        "overruns".into(),
        json!([tp.late_ge(INTERVAL_US), ct.late_ge(INTERVAL_US)]),
    );
    Value::Object(m)
}

/// The rounds' histograms pooled.
fn pooled(pairs: &[(UsHist, UsHist)]) -> (UsHist, UsHist) {
    let (mut a, mut b) = (UsHist::new(), UsHist::new());
    for (x, y) in pairs {
        a.merge(x);
        b.merge(y);
    }
    (a, b)
}

/// Median, min and max over rounds of the per-round ratio of `key`.
fn ratio_spread(pairs: &[(UsHist, UsHist)], key: &str) -> Value {
    let mut r: Vec<f64> = pairs
        .iter()
        .filter_map(|(a, b)| {
            let (x, y) = (get_f(&a.summary(), key)?, get_f(&b.summary(), key)?);
            (y > 0.0).then_some(x / y)
        })
        .collect();
    r.sort_by(f64::total_cmp);
    if r.is_empty() {
        return Value::Null;
    }
    let med = if r.len() % 2 == 1 {
        r[r.len() / 2]
    } else {
        (r[r.len() / 2 - 1] + r[r.len() / 2]) / 2.0
    };
    let round3 = |v: f64| (v * 1000.0).round() / 1000.0;
    json!({"median": round3(med), "min": round3(r[0]), "max": round3(r[r.len() - 1]), "rounds": r.len()})
}

/// A concurrent case: pooled paths and ratios, the spread of per-round
/// ratios, and one .hlog interval per round per path.
fn pair_json(
    pairs: &[(UsHist, UsHist)],
    (na, nb): (&str, &str),
    out_dir: &Path,
    case: &str,
    start: SystemTime,
) -> Result<Value> {
    let mut la = HlogWriter::new(out_dir.join(format!("loop_jitter_{case}_{na}.hlog")), start)?;
    let mut lb = HlogWriter::new(out_dir.join(format!("loop_jitter_{case}_{nb}.hlog")), start)?;
    // One interval per round (the .hlog's time axis counts rounds).
    for (i, (a, b)) in pairs.iter().enumerate() {
        la.write_interval(&a.to_hdr(na)?, i as f64, 1.0, Some(na))?;
        lb.write_interval(&b.to_hdr(nb)?, i as f64, 1.0, Some(nb))?;
    }
    la.flush()?;
    lb.flush()?;
    let (a, b) = pooled(pairs);
    Ok(json!({
        "paths": {
            na: {"wakeup_us": a.summary(), "cycles": a.count(), "overruns": a.late_ge(INTERVAL_US)},
            nb: {"wakeup_us": b.summary(), "cycles": b.count(), "overruns": b.late_ge(INTERVAL_US)},
        },
        "ratios": ratios(&a, &b),
        "per_round_ratio": {
            "p50": ratio_spread(pairs, "p50"),
            "p99": ratio_spread(pairs, "p99"),
            "p999": ratio_spread(pairs, "p999"),
        },
        "hlog": [format!("loop_jitter_{case}_{na}.hlog"), format!("loop_jitter_{case}_{nb}.hlog")],
    }))
}

fn print_table(rows: &[(String, &UsHist, &UsHist)]) {
    println!(
        "{:<22} {:>16} {:>16} {:>16} {:>18} {:>10}",
        "wake-up µs t/c (ratio)", "p50", "p99", "p99.9", "max", "overruns"
    );
    for (name, tp, ct) in rows {
        let (a, b) = (tp.summary(), ct.summary());
        let cell = |k: &str| {
            format!(
                "{}/{} ({})",
                fmt_opt(get_f(&a, k), 0),
                fmt_opt(get_f(&b, k), 0),
                ratio(get_f(&a, k), get_f(&b, k))
                    .as_f64()
                    .map_or("-".into(), |r| format!("{r:.2}"))
            )
        };
        println!(
            "{:<22} {:>16} {:>16} {:>16} {:>18} {:>10}",
            name,
            cell("p50"),
            cell("p99"),
            cell("p999"),
            cell("max"),
            format!("{}/{}", tp.late_ge(INTERVAL_US), ct.late_ge(INTERVAL_US))
        );
    }
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let cli = Cli::parse(&args)?;
    let exp = match &cli.config_path {
        Some(p) => config::Experiment::load(p).map_err(|e| anyhow!("{e}"))?,
        None => config::Experiment::embedded_default().context("embedded preset")?,
    };
    let settings = Settings::new(&exp, &cli);
    let (have_ct, have_stress) = find_tools();
    let pm_hold = hold_cpu_dma_latency(cli.pm_qos);
    let mut bench = Bench::new(exp, settings, cli.config_path, have_ct, have_stress)?;
    let only_case = cli.only_case.as_deref();

    // ---- system: the real master beside cyclictest, at the same time; and
    // reference: cyclictest beside cyclictest under the same protocol, the
    // noise floor of any such comparison on this machine.
    if only_case.is_none_or(|c| c == "system") {
        bench.system_case()?;
    }
    // ---- monitor: the same system rounds, alternately with `telepass
    // monitor` attached and without; the master's wake-up with vs without
    // (each also against its cyclictest beside, the round's noise floor).
    if only_case.is_none_or(|c| c == "monitor") {
        bench.monitor_case()?;
    }
    // ---- viewer: the same, with the Foxglove server and a client.
    if only_case.is_none_or(|c| c == "viewer") {
        bench.viewer_case()?;
    }
    if have_ct && only_case.is_none_or(|c| c == "reference" || c == "system") {
        bench.reference_case()?;
    }
    // ---- the one loop on in-memory ports, alternated with cyclictest.
    for case in &loop_cases(bench.other_core, bench.settings.core) {
        if only_case.is_some_and(|c| c != case.name) {
            continue;
        }
        bench.loop_case(case)?;
    }
    let pm_held = pm_hold.is_ok();
    drop(pm_hold);
    bench.write_summary(pm_held)
}

/// The command line.
struct Cli {
    pm_qos: bool,
    secs: u64,
    pair_secs: u64,
    only_case: Option<String>,
    config_path: Option<std::path::PathBuf>,
}

impl Cli {
    fn parse(args: &[String]) -> Result<Self> {
        let quick = args.iter().any(|a| a == "--quick");
        let pm_qos = !args.iter().any(|a| a == "--no-pm-qos");
        let secs = match args.iter().position(|a| a == "--secs") {
            Some(i) => args
                .get(i + 1)
                .and_then(|v| v.parse::<u64>().ok())
                .filter(|&v| v > 0)
                .ok_or_else(|| anyhow!("--secs needs a positive whole number of seconds"))?,
            None if quick => 3,
            None => 20,
        };
        // The concurrent cases' total length (`--pair-secs`, default 60 s).
        let pair_secs = match args.iter().position(|a| a == "--pair-secs") {
            Some(i) => args
                .get(i + 1)
                .and_then(|v| v.parse::<u64>().ok())
                .filter(|&v| v >= 3)
                .ok_or_else(|| anyhow!("--pair-secs needs a whole number of seconds ≥ 3"))?,
            None if quick => 3,
            None => 60,
        };
        let only_case = args
            .iter()
            .position(|a| a == "--case")
            .and_then(|i| args.get(i + 1).cloned());
        // `--config FILE`: the system case runs `telepass run --config FILE`
        // (default: the embedded paper preset); the loop cases use its values too.
        let config_path = args
            .iter()
            .position(|a| a == "--config")
            .and_then(|i| args.get(i + 1))
            .map(std::path::PathBuf::from);
        Ok(Self {
            pm_qos,
            secs,
            pair_secs,
            only_case,
            config_path,
        })
    }
}

impl Settings {
    fn new(exp: &config::Experiment, cli: &Cli) -> Self {
        let (secs, pair_secs) = (cli.secs, cli.pair_secs);
        Self {
            secs,
            rounds: secs.clamp(1, 4),
            pair_secs: pair_secs / pair_secs.div_ceil(5).clamp(3, 24),
            pair_rounds: pair_secs.div_ceil(5).clamp(3, 24),
            priority: exp.realtime.master_priority,
            core: exp
                .realtime
                .master_core
                .unwrap_or(bench::online_cpus().saturating_sub(1)),
            pm_qos: cli.pm_qos,
        }
    }

    /// cyclictest at `priority` on the loop's core, 1 kHz, run for `length`.
    fn ct_args(&self, priority: u8, length: &[&str]) -> Vec<String> {
        bench::cyclictest_args(priority, self.core, INTERVAL_US, length, self.pm_qos)
    }
}

/// Whether cyclictest and stress-ng are installed (says how to get them
/// when not).
fn find_tools() -> (bool, bool) {
    let have_ct = bench::has_cmd("cyclictest");
    let have_stress = bench::has_cmd("stress-ng");
    if !have_ct || !have_stress {
        println!(
            "loop_jitter: cyclictest or stress-ng not found; install with `apt-get install rt-tests stress-ng` \
             (Debian/Ubuntu). Measuring what can be measured without them."
        );
    }
    (have_ct, have_stress)
}

/// `/dev/cpu_dma_latency` held at 0 µs for the whole run (unless
/// `--no-pm-qos`); says why when it is not.
fn hold_cpu_dma_latency(pm_qos: bool) -> Result<CpuDmaLatency, String> {
    let pm_hold = if pm_qos {
        CpuDmaLatency::hold(0)
    } else {
        Err("disabled by --no-pm-qos (cyclictest run with --laptop)".into())
    };
    if let Err(why) = &pm_hold {
        println!("loop_jitter: cpu_dma_latency not held: {why}");
    }
    pm_hold
}

/// The loop cases: without load, and with stress-ng on the other or on the
/// loop's core.
fn loop_cases(other_core: usize, core: usize) -> [Case; 3] {
    [
        Case {
            name: "idle",
            load: None,
            describe: "no load",
        },
        Case {
            name: "stress_other_core",
            load: Some(other_core),
            describe: "stress-ng --cpu 1 on the other core",
        },
        Case {
            name: "stress_same_core",
            load: Some(core),
            describe: "stress-ng --cpu 1 on the loop's core",
        },
    ]
}

/// What every case runs with, and what the cases add up to.
struct Bench {
    exp: config::Experiment,
    settings: Settings,
    config_path: Option<std::path::PathBuf>,
    other_core: usize,
    /// The loop thread's real-time setup, as the master's.
    req: RtRequest,
    ticks_per_round: u64,
    have_ct: bool,
    have_stress: bool,
    out_dir: std::path::PathBuf,
    scratch: tempfile::TempDir,
    bench_start: SystemTime,
    t0: Instant,
    cases_json: serde_json::Map<String, Value>,
    /// The summary table's rows: case, telepass, cyclictest.
    table: Vec<(String, UsHist, UsHist)>,
    /// The first loop round's real-time setup, as applied.
    applied_json: Value,
}

impl Bench {
    fn new(
        exp: config::Experiment,
        settings: Settings,
        config_path: Option<std::path::PathBuf>,
        have_ct: bool,
        have_stress: bool,
    ) -> Result<Self> {
        let other_core = if settings.core == 0 { 1 } else { 0 };
        let req = RtRequest {
            core: Some(settings.core),
            priority: Some(settings.priority),
            mlockall: exp.realtime.mlockall,
            prefault_stack_kib: exp.realtime.prefault_stack_kib,
        };
        let ticks_per_round = settings.secs * 1_000 / settings.rounds;
        let out_dir = bench::out_dir()?;
        let scratch = tempfile::Builder::new()
            .prefix("telepass-loop-jitter-")
            .tempdir()?;
        Ok(Self {
            exp,
            settings,
            config_path,
            other_core,
            req,
            ticks_per_round,
            have_ct,
            have_stress,
            out_dir,
            scratch,
            bench_start: SystemTime::now(),
            t0: Instant::now(),
            cases_json: serde_json::Map::new(),
            table: Vec::new(),
            applied_json: Value::Null,
        })
    }

    /// One `telepass run` of `pair_secs` with cyclictest beside its master;
    /// `attach`: what watches it.
    fn system_round(
        &self,
        bin: &Path,
        round: u64,
        attach: Attach,
    ) -> Result<(Sample, Sample, ProcessResult)> {
        system_round(
            bin,
            self.config_path.as_deref(),
            &self.settings,
            self.settings.pair_secs,
            round,
            self.scratch.path(),
            attach,
        )
    }

    /// A concurrent case's figures ([`pair_json`], then `extra` in order)
    /// under `case` in the JSON, and its pooled row `label` in the table.
    fn add_pair_case(
        &mut self,
        case: &str,
        names: (&str, &str),
        pairs: &[(UsHist, UsHist)],
        label: &str,
        extra: Vec<(&str, Value)>,
    ) -> Result<()> {
        let mut v = pair_json(pairs, names, &self.out_dir, case, self.bench_start)?;
        for (key, value) in extra {
            v[key] = value;
        }
        self.cases_json.insert(case.into(), v);
        let (a, b) = pooled(pairs);
        self.table.push((label.into(), a, b));
        Ok(())
    }

    /// `system`: `telepass run` rounds, each with cyclictest beside the master.
    fn system_case(&mut self) -> Result<()> {
        let s = &self.settings;
        println!(
            "\n== system: `telepass run` ({}, ptdpc) with cyclictest -p {} -a {} beside the \
             master (SCHED_FIFO {}, core {}); {} rounds of {} s, each with fresh grid phases",
            self.exp.origin,
            s.priority - 1,
            s.core,
            s.priority,
            s.core,
            s.pair_rounds,
            s.pair_secs,
        );
        if !self.have_ct {
            self.cases_json.insert(
                "system".into(),
                json!({"skipped": "cyclictest not installed"}),
            );
            return Ok(());
        }
        let bin = bench::telepass_binary()?;
        let mut pairs = Vec::new();
        let mut rounds = Vec::new();
        let mut realtime = Value::Null;
        for round in 0..self.settings.pair_rounds {
            let (tp, ct, master) = self.system_round(&bin, round, Attach::Nothing)?;
            print_table(&[(format!("  round {round}"), &tp.us, &ct.us)]);
            rounds.push(json!({
                "round": round,
                "telepass": path_json("telepass master", &tp),
                "cyclictest": path_json("cyclictest", &ct),
                "ratios": ratios(&tp.us, &ct.us),
            }));
            realtime = serde_json::to_value(&master.realtime)?;
            pairs.push((tp.us, ct.us));
        }
        let s = &self.settings;
        let cmd = format!(
            "cyclictest {}",
            s.ct_args(s.priority - 1, &["-l", "N"]).join(" ")
        );
        self.add_pair_case(
            "system",
            ("telepass", "cyclictest"),
            &pairs,
            "system",
            vec![
                ("load", json!("a full telepass run (shim, slave, master)")),
                ("cyclictest_cmd", json!(cmd)),
                ("master_realtime", realtime),
                ("rounds", json!(rounds)),
            ],
        )
    }

    /// `monitor`: system rounds alternately without and with `telepass
    /// monitor` attached.
    fn monitor_case(&mut self) -> Result<()> {
        println!(
            "\n== monitor: system rounds alternately with and without `telepass monitor` \
             (tmux 80×24, 250 ms, unpinned) attached; {} rounds of {} s",
            2 * self.settings.pair_rounds,
            self.settings.pair_secs,
        );
        if !self.have_ct || !bench::has_cmd("tmux") {
            self.cases_json.insert(
                "monitor".into(),
                json!({"skipped": "cyclictest or tmux not installed"}),
            );
            return Ok(());
        }
        self.attached_case("monitor", Attach::Monitor)
    }

    /// `viewer`: as `monitor`, with the Foxglove server beside the run and
    /// the npm client subscribed to every channel.
    fn viewer_case(&mut self) -> Result<()> {
        println!(
            "\n== viewer: system rounds alternately with and without `--foxglove` and the npm \
             client (tests/foxglove/check_live.mjs, every channel) attached; {} rounds of {} s",
            2 * self.settings.pair_rounds,
            self.settings.pair_secs,
        );
        let client = testkit::root().join("tests/foxglove/node_modules/@foxglove/ws-protocol");
        if !self.have_ct || !bench::has_cmd("node") || !client.exists() {
            self.cases_json.insert(
                "viewer".into(),
                json!({"skipped": "cyclictest, node or `npm ci --prefix tests/foxglove` missing"}),
            );
            return Ok(());
        }
        self.attached_case("viewer", Attach::Viewer)
    }

    /// Rounds alternately without and with `attach`.
    fn attached_case(&mut self, case: &str, attach: Attach) -> Result<()> {
        let bin = bench::telepass_binary()?;
        let (mut with, mut without) = (Vec::new(), Vec::new());
        for round in 0..2 * self.settings.pair_rounds {
            let attached = round % 2 == 1;
            let a = if attached { attach } else { Attach::Nothing };
            let (tp, ct, _) = self.system_round(&bin, round, a)?;
            let label = if attached { "with" } else { "without" };
            print_table(&[(format!("  round {round} {label}"), &tp.us, &ct.us)]);
            if attached {
                with.push((tp.us, ct.us));
            } else {
                without.push((tp.us, ct.us));
            }
        }
        self.add_attached_case(case, &with, &without)
    }

    /// An attached case's JSON (with, without, the master with vs without,
    /// cyclictest with vs without) and its two table rows.
    fn add_attached_case(
        &mut self,
        case: &str,
        with: &[(UsHist, UsHist)],
        without: &[(UsHist, UsHist)],
    ) -> Result<()> {
        let (mw, cw) = pooled(with);
        let (mo, co) = pooled(without);
        let masters: Vec<(UsHist, UsHist)> = with
            .iter()
            .zip(without)
            .map(|((a, _), (b, _))| (a.clone(), b.clone()))
            .collect();
        let (out_dir, bench_start) = (&self.out_dir, self.bench_start);
        let v = json!({
            format!("with_{case}"): pair_json(with, ("telepass", "cyclictest"), out_dir, &format!("{case}_with"), bench_start)?,
            format!("without_{case}"): pair_json(without, ("telepass", "cyclictest"), out_dir, &format!("{case}_without"), bench_start)?,
            "master_with_vs_without": {
                "ratios": ratios(&mw, &mo),
                "per_round_pair_ratio": {
                    "p50": ratio_spread(&masters, "p50"),
                    "p99": ratio_spread(&masters, "p99"),
                },
            },
            "cyclictest_with_vs_without": ratios(&cw, &co),
        });
        println!("  pooled, master with {case} / master without:");
        print_table(&[
            ("master w/wo".into(), &mw, &mo),
            ("cyclictest w/wo".into(), &cw, &co),
        ]);
        self.cases_json.insert(case.into(), v);
        self.table.push((format!("{case}: with"), mw, cw));
        self.table.push((format!("{case}: without"), mo, co));
        Ok(())
    }

    /// `reference`: cyclictest beside cyclictest, as in the system case.
    fn reference_case(&mut self) -> Result<()> {
        let s = &self.settings;
        println!(
            "\n== reference: cyclictest -p {} beside cyclictest -p {} on core {}; {} rounds of {} s",
            s.priority,
            s.priority - 1,
            s.core,
            s.pair_rounds,
            s.pair_secs
        );
        let mut pairs = Vec::new();
        for round in 0..s.pair_rounds {
            let (a, b) = reference_round(s, round)?;
            print_table(&[(format!("  round {round}"), &a.us, &b.us)]);
            pairs.push((a.us, b.us));
        }
        self.add_pair_case(
            "reference",
            ("cyclictest_a", "cyclictest_b"),
            &pairs,
            "reference (c/c)",
            vec![(
                "load",
                json!("two cyclictests, same core, priorities as the system case"),
            )],
        )
    }

    /// A loop case: the one loop and cyclictest in alternate rounds, under
    /// the case's load.
    fn loop_case(&mut self, case: &Case) -> Result<()> {
        if case.load.is_some() && !self.have_stress {
            self.cases_json.insert(
                case.name.into(),
                json!({"skipped": "stress-ng not installed"}),
            );
            return Ok(());
        }
        println!(
            "\n== {} (the one loop, in-memory ports; {})",
            case.name, case.describe
        );
        let _stress = match case.load {
            Some(cpu) => {
                let s = Stress::start(cpu, self.settings.secs * 2 + 30)?;
                std::thread::sleep(Duration::from_millis(300));
                Some(s)
            }
            None => None,
        };
        let foreign = bench::foreign_rt_threads();
        if !foreign.is_empty() {
            println!(
                "warning: other real-time threads compete with both loops: {}",
                foreign.join(", ")
            );
        }
        let mut acc = LoopRounds::new(&self.out_dir, case.name, self.bench_start)?;
        for round in 0..self.settings.rounds {
            self.loop_case_round(round, &mut acc)?;
        }
        let (v, tp_all, ct_all) = acc.finish(case)?;
        self.cases_json.insert(case.name.into(), v);
        self.table.push((case.name.into(), tp_all, ct_all));
        Ok(())
    }

    /// One round of a loop case: the loop for `ticks_per_round` cycles,
    /// then (when installed) cyclictest for as many.
    fn loop_case_round(&mut self, round: u64, acc: &mut LoopRounds) -> Result<()> {
        let t0 = self.t0;
        let r0 = t0.elapsed().as_secs_f64();
        let (tp, applied) = loop_round(
            &self.exp,
            self.ticks_per_round,
            &self.req,
            self.scratch.path(),
        )?;
        let r1 = t0.elapsed().as_secs_f64();
        acc.tp_log
            .write_interval(&tp.us.to_hdr("telepass")?, r0, r1 - r0, Some("telepass"))?;
        if self.applied_json.is_null() {
            for what in &applied.not_applied {
                println!("telepass: warning: not applied: {what}");
            }
            self.applied_json = serde_json::to_value(&applied)?;
        }
        let mut rj = json!({"round": round, "telepass": path_json("telepass loop", &tp)});
        if self.have_ct {
            let r2 = t0.elapsed().as_secs_f64();
            let s = &self.settings;
            let args = s.ct_args(s.priority, &["-l", &self.ticks_per_round.to_string()]);
            let ct = bench::finish_cyclictest(bench::spawn_cyclictest(&args)?)?;
            let r3 = t0.elapsed().as_secs_f64();
            acc.ct_log.write_interval(
                &ct.us.to_hdr("cyclictest")?,
                r2,
                r3 - r2,
                Some("cyclictest"),
            )?;
            acc.ct_all.merge(&ct.us);
            rj["cyclictest"] = path_json("cyclictest", &Sample::from_ct(ct));
        }
        acc.tp_all.merge(&tp.us);
        acc.missed += tp.missed.unwrap_or(0);
        acc.exec_parts.extend(tp.exec);
        acc.rounds.push(rj);
        Ok(())
    }

    /// The summary table and `loop_jitter.json`.
    fn write_summary(self, pm_held: bool) -> Result<()> {
        println!(
            "\nsummary (wake-up latency, telepass / cyclictest; overruns: wake-ups ≥ 1 period late):"
        );
        let rows: Vec<(String, &UsHist, &UsHist)> = self
            .table
            .iter()
            .map(|(n, a, b)| (n.clone(), a, b))
            .collect();
        print_table(&rows);
        let settings = &self.settings;
        let doc = json!({
            "bench": "loop_jitter",
            "date": bench::utc_now(),
            "machine": bench::machine(json!({})),
            "settings": {
                "priority": settings.priority,
                "core": settings.core,
                "other_core": self.other_core,
                "interval_us": INTERVAL_US,
                "secs_per_tool_per_case": settings.secs,
                "rounds": settings.rounds,
                "cpu_dma_latency_held_0us": pm_held,
            },
            "tools": {"cyclictest": self.have_ct, "stress_ng": self.have_stress},
            "realtime": self.applied_json,
            "cases": Value::Object(self.cases_json),
        });
        let json_path = self.out_dir.join("loop_jitter.json");
        std::fs::write(&json_path, serde_json::to_string_pretty(&doc)? + "\n")
            .with_context(|| format!("write {}", json_path.display()))?;
        println!(
            "\nwrote {} (and .hlog files) in {:.0} s",
            json_path.display(),
            self.t0.elapsed().as_secs_f64()
        );
        Ok(())
    }
}

/// cyclictest at the loop's priority beside another one below it on the
/// same core, started a fresh, arbitrary phase apart.
fn reference_round(s: &Settings, round: u64) -> Result<(CtRound, CtRound)> {
    let loops = (s.pair_secs * 1000).to_string();
    let a = bench::spawn_cyclictest(&s.ct_args(s.priority, &["-l", &loops]))?;
    // A fresh, arbitrary phase between the two grids each round.
    std::thread::sleep(Duration::from_micros(137 + 331 * (round % 3) + 29 * round));
    let b = bench::spawn_cyclictest(&s.ct_args(s.priority - 1, &["-l", &loops]))?;
    Ok((bench::finish_cyclictest(a)?, bench::finish_cyclictest(b)?))
}

/// A loop case's rounds added up: both tools pooled, the loop's execution
/// times and skipped deadlines, one `.hlog` interval per round per tool,
/// each round's JSON.
struct LoopRounds {
    tp_all: UsHist,
    ct_all: UsHist,
    exec_parts: Vec<HistDump>,
    missed: u64,
    tp_log: HlogWriter,
    ct_log: HlogWriter,
    rounds: Vec<Value>,
}

impl LoopRounds {
    fn new(out_dir: &Path, case: &str, bench_start: SystemTime) -> Result<Self> {
        let (tp_all, ct_all) = (UsHist::new(), UsHist::new());
        let exec_parts: Vec<HistDump> = Vec::new();
        let missed = 0;
        let tp_log = HlogWriter::new(
            out_dir.join(format!("loop_jitter_{case}_telepass.hlog")),
            bench_start,
        )?;
        let ct_log = HlogWriter::new(
            out_dir.join(format!("loop_jitter_{case}_cyclictest.hlog")),
            bench_start,
        )?;
        Ok(Self {
            tp_all,
            ct_all,
            exec_parts,
            missed,
            tp_log,
            ct_log,
            rounds: Vec::new(),
        })
    }

    /// Flushes the `.hlog`s; returns the case's JSON and both pooled
    /// histograms.
    fn finish(mut self, case: &Case) -> Result<(Value, UsHist, UsHist)> {
        self.tp_log.flush()?;
        self.ct_log.flush()?;
        let exec = HistDump::merge(&self.exec_parts.iter().collect::<Vec<_>>())?
            .map(|d| bench::pcts_json(&d.percentiles_us));
        let (tp_all, ct_all, missed) = (&self.tp_all, &self.ct_all, self.missed);
        let v = json!({
            "load": case.describe,
            "load_cpu": case.load,
            "paths": {
                "telepass": json!({"wakeup_us": tp_all.summary(), "cycles": tp_all.count(), "overruns": tp_all.late_ge(INTERVAL_US), "missed_deadlines": missed}),
                "cyclictest": json!({"wakeup_us": ct_all.summary(), "cycles": ct_all.count(), "overruns": ct_all.late_ge(INTERVAL_US)}),
            },
            "ratios": ratios(tp_all, ct_all),
            "exec_time_us": exec,
            "rounds": self.rounds,
        });
        Ok((v, self.tp_all, self.ct_all))
    }
}
